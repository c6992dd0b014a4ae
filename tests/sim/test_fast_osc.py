"""The fast OSC step is robosuite's step, bit for bit; off, SimEnv steps with robosuite's own loop.

Two envs of the same task start from the same reset: one steps with robosuite's ``env.step``
(``fast_osc=False``), one with :class:`hybridgen.sim.fast_osc.FastOSC`. After every step of a
varied action sequence (saturated deltas, rotations, gripper closing and opening) the MuJoCo
state, the controls, the grip-site and object poses, the observation and robosuite's observable
timers must be exactly equal (difference 0.0, not a tolerance).
"""

import numpy as np
import pytest

from hybridgen.sim import make_env
from hybridgen.sim.fast_osc import FastOSC, unsupported

pytestmark = pytest.mark.sim


def _actions(n: int, seed: int) -> np.ndarray:
    """Deltas in [-1.5, 1.5] (the controller clips past 1), gripper closing / opening in 20-step blocks."""
    rng = np.random.default_rng(seed)
    acts = rng.uniform(-1.5, 1.5, size=(n, 7))
    acts[::7, :6] = 0.0  # some pure-gripper steps
    acts[:, 6] = np.where((np.arange(n) // 20) % 2 == 0, -1.0, 1.0)
    acts[::5, 6] = 0.0  # the gripper command holds
    return acts


def _timers(env) -> list:
    return [(o._time_since_last_sample, o._sampled) for o in env.env._observables.values()]


def _compare(ref, fast, obs: bool = True) -> tuple[float, bool]:
    """Largest absolute difference over what a recorded step reads, and whether all of it is bit-equal
    (robosuite's observable timers included)."""
    observed = ref.observation() if obs else {}
    pairs = [
        (ref.flat_state(), fast.flat_state()),
        (ref.mj_data.ctrl, fast.mj_data.ctrl),
        (ref.mj_data.qacc, fast.mj_data.qacc),
        (ref.eef_pose(), fast.eef_pose()),
        (ref.joint_positions(), fast.joint_positions()),
        *((ref.object_poses()[k], fast.object_poses()[k]) for k in ref.task.objects),
        *((observed[k], fast.observation()[k]) for k in observed),
    ]
    worst = max(float(np.max(np.abs(np.asarray(a, float) - np.asarray(b, float)))) for a, b in pairs)
    same = all(np.array_equal(a, b) for a, b in pairs) and _timers(ref) == _timers(fast)
    return worst, same


def _assert_same(ref, fast, where: str, obs: bool = True) -> None:
    worst, same = _compare(ref, fast, obs)
    assert worst == 0.0 and same, f"{where}: max |difference| {worst:.3g}, bit-equal {same}"


@pytest.fixture(scope="module")
def pair():
    ref, fast = make_env("square_d0", fast_osc=False), make_env("square_d0")
    yield ref, fast
    ref.close()
    fast.close()


def test_default_is_fast_and_off_is_robosuites_step(pair, monkeypatch):
    ref, fast = pair
    assert ref._fast is None and isinstance(fast._fast, FastOSC)
    calls = {"ref": 0, "fast": 0}
    for name, env in (("ref", ref), ("fast", fast)):
        orig = env.env.step

        def spy(action, _orig=orig, _name=name):
            calls[_name] += 1
            return _orig(action)

        monkeypatch.setattr(env.env, "step", spy)
    ref.reset(1)
    fast.reset(1)
    ref.step(np.zeros(7))
    fast.step(np.zeros(7))
    assert calls == {"ref": 1, "fast": 0}


def test_100_steps_bit_for_bit(pair):
    ref, fast = pair
    ref.reset(5)
    fast.reset(5)
    # not the observation right after a reset: robosuite computes its object-to-eef entries from an
    # observation cache that still holds the env's previous scene (two robosuite envs differ there too)
    _assert_same(ref, fast, "reset", obs=False)
    start, openings = fast.joint_positions(), []
    for k, a in enumerate(_actions(100, seed=2)):
        ref.step(a)
        fast.step(a)
        _assert_same(ref, fast, f"step {k}")
        openings.append(fast.gripper_opening())
    assert np.linalg.norm(fast.joint_positions() - start) > 0.3  # the arm moved (rad, 7 joints)
    assert max(openings) - min(openings) > 0.02  # the gripper closed and opened (m)


def test_restored_mid_episode_state_continues_bit_for_bit(pair):
    """set_state rebuilds robosuite's controllers: the fast path rebinds to the new ones."""
    ref, fast = pair
    ref.reset(9)
    fast.reset(9)
    acts = _actions(60, seed=4)
    for a in acts[:30]:
        ref.step(a)
        fast.step(a)
    state = fast.get_state()
    for env in (ref, fast):
        env.set_state(state)
    _assert_same(ref, fast, "restored", obs=False)
    for k, a in enumerate(acts[30:]):
        ref.step(a)
        fast.step(a)
        _assert_same(ref, fast, f"step {30 + k} after restore")


def _lockstep(ref, fast, scene: int, n: int, seed: int) -> None:  # noqa: ANN001 - two SimEnvs
    """Reset both to ``scene`` and step the same ``n`` actions, asserting equality after each."""
    ref.reset(scene)
    fast.reset(scene)
    for k, a in enumerate(_actions(n, seed=seed)):
        ref.step(a)
        fast.step(a)
        _assert_same(ref, fast, f"step {k}")


def test_table_task_bit_for_bit():
    """A HybridTable scene (procedural objects, other observables) takes the fast path too."""
    ref, fast = make_env("threading_d0", fast_osc=False), make_env("threading_d0")
    assert unsupported(fast.env) is None and fast._fast is not None
    _lockstep(ref, fast, scene=3, n=40, seed=6)
    ref.close()
    fast.close()


def test_uncovered_controller_steps_with_robosuite():
    """A controller setting the fast law does not implement (coupled pos/ori) is named; SimEnv keeps robosuite's step."""
    from hybridgen.sim.env import controller_config

    cfg = controller_config()
    cfg["body_parts"]["right"]["uncouple_pos_ori"] = False
    env = make_env("square_d0", controller_configs=cfg)
    assert "uncoupled" in unsupported(env.env)
    assert env._fast is None
    with pytest.raises(ValueError, match="uncoupled"):
        FastOSC(env.env)
    env.reset(0)
    env.step(np.zeros(7))
    env.close()


def test_observables_off_the_shared_clock_update_every_substep(pair):
    """One observable at 10 Hz (the others at 20): the clock falls back to robosuite's pass per substep."""
    ref, fast = pair
    for env in (ref, fast):
        env.env.modify_observable("robot0_eef_pos", "sampling_rate", 10)
    try:
        _lockstep(ref, fast, scene=2, n=30, seed=8)
        assert fast._fast._clock._shared is None
    finally:
        for env in (ref, fast):
            env.env.modify_observable("robot0_eef_pos", "sampling_rate", 20)
