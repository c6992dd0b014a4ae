"""Replay a demo's stored states in a simulator: its video for the VLM, its contacts.

Uses only the simulator seam (:class:`~hybridgen.sim.Simulator`: ``set_state``, ``render``,
``mj_model``/``mj_data``, ``body_id``), so any env that restores flattened robomimic states works.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SegmentationError
from ..vlm.media import Video
from .shapes import Box, extents_from_model

if TYPE_CHECKING:
    from ..sim.interface import Simulator

DEFAULT_FPS = 20.0  # robosuite control rate of the source demos


def replay(env: Simulator, states: Sequence[np.ndarray], model_xml: str | None = None) -> Iterator[int]:
    """Set each stored state in turn (yielding its step index)."""
    from ..sim.state import SimState

    for t, flat in enumerate(states):
        try:
            env.set_state(SimState(flat=np.asarray(flat), model_xml=model_xml or ""))
        except Exception as exc:  # restoring a foreign state can fail in assorted ways
            raise SegmentationError(f"step {t}: cannot restore the stored state ({type(exc).__name__}: {exc})") from exc
        yield t


def render_demo_video(env: Simulator, states: Sequence[np.ndarray], fps: float = DEFAULT_FPS, *,
                      model_xml: str | None = None, camera: str = "agentview", height: int = 256,
                      width: int = 256) -> Video:
    """The demo as the VLM sees it: one agentview frame per step at the control rate."""
    if len(states) == 0:
        raise SegmentationError("cannot render a video of a demo with no states")
    frames = [np.asarray(env.render(camera=camera, height=height, width=width).rgb, dtype=np.uint8)
              for _ in replay(env, states, model_xml)]
    return Video(np.stack(frames), fps=float(fps))


def _subtree(model, root: int) -> set[int]:  # noqa: ANN001
    bodies = {root}
    for b in range(model.nbody):
        if b != 0 and model.body_parentid[b] in bodies:
            bodies.add(b)
    return bodies


def contact_masks(env: Simulator, states: Sequence[np.ndarray], pairs: list[tuple[str, str]],
                  margin: float = 0.0, model_xml: str | None = None) -> dict[tuple[str, str], np.ndarray]:
    """Per pair, the steps where MuJoCo reports a contact (dist <= margin) between the two objects."""
    out = {p: np.zeros(len(states), dtype=bool) for p in pairs}
    trees: dict[str, set[int]] = {}
    for t in replay(env, states, model_xml):
        model, data = env.mj_model, env.mj_data
        if not trees:
            trees = {o: _subtree(model, env.body_id(o)) for p in pairs for o in p}
        for i in range(data.ncon):
            c = data.contact[i]
            if c.dist > margin:
                continue
            b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
            for a, b in pairs:
                if (b1 in trees[a] and b2 in trees[b]) or (b1 in trees[b] and b2 in trees[a]):
                    out[(a, b)][t] = True
    return out


def model_extents(env: Simulator, objects: Sequence[str], state: np.ndarray | None = None,
                  model_xml: str | None = None) -> dict[str, Box]:
    """Body-frame collision boxes of task objects read from the simulator's model."""
    if state is not None:
        for _ in replay(env, [state], model_xml):
            pass
    return {o: extents_from_model(env.mj_model, env.mj_data, env.body_id(o)) for o in objects}
