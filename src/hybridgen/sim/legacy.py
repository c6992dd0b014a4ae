"""Model files from robosuite 1.2-1.4 in robosuite 1.5: the known renames, and what a rebuild keeps.

robomimic's and MimicGen's released datasets were recorded with robosuite 1.2-1.4. Their stored
model XML names the gripper ``gripper0_*`` (1.5: ``gripper0_right_*``, one gripper per arm), the
robot mount ``mount0_*`` with its meshes under ``assets/mounts/`` (1.5: ``fixed_mount0_*`` under
``assets/bases/``), and lacks the arm's base-frame site ``robot0_right_center`` that 1.5's
controllers read. Mapping those is often enough to load the file as it was recorded; where it is
not, :class:`~hybridgen.sim.env.SimEnv` rebuilds the scene from the current environment and takes
from the stored XML only what varies per scene (fixture poses) and what must match (the objects).

Pure XML work: nothing here imports robosuite or MuJoCo.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..errors import SimError

# (robosuite 1.4 name prefix, robosuite 1.5 name prefix); 1.5 prefixes are skipped as already current
NAME_PREFIXES: tuple[tuple[str, str], ...] = (("gripper0_", "gripper0_right_"), ("mount0_", "fixed_mount0_"))
_CURRENT_PREFIXES = ("gripper0_right_", "gripper0_left_", "fixed_mount0_")
# asset folders robosuite 1.5 moved: (1.4 path piece, 1.5 path piece)
ASSET_DIRS: tuple[tuple[str, str], ...] = (("/models/assets/mounts/", "/models/assets/bases/"),)
# sites robosuite 1.5 reads that 1.4 models lack: (site, body it sits in at the body origin)
ADDED_SITES: tuple[tuple[str, str], ...] = (("robot0_right_center", "robot0_link0"),)

ORIGINS = ("stored", "mapped", "rebuilt")


@dataclass(frozen=True)
class Upgrade:
    """A stored model XML with robosuite 1.4's names and asset folders mapped to 1.5's."""

    xml: str
    changes: tuple[str, ...]  # one line per kind of change; empty: nothing to map (a current file)


def parse(xml: str) -> ET.Element:
    """The XML's root, or SimError saying the stored model is not XML."""
    try:
        return ET.fromstring(xml)
    except ET.ParseError as exc:
        raise SimError(f"the stored model XML does not parse ({exc})") from None


def upgrade_model_xml(xml: str) -> Upgrade:
    """Map robosuite 1.2-1.4 names, asset folders and missing sites to what 1.5 expects."""
    root = parse(xml)
    renamed = {new: 0 for _, new in NAME_PREFIXES}
    moved = 0
    for elem in root.iter():
        for key, value in elem.attrib.items():
            if key == "file":
                new_path = _upgrade_path(value)
                moved += new_path != value
                elem.set(key, new_path)
                continue
            for old, new in NAME_PREFIXES:
                if value.startswith(old) and not value.startswith(_CURRENT_PREFIXES):
                    elem.set(key, new + value[len(old):])
                    renamed[new] += 1
                    break
    files = f"{moved} file{'s' * (moved != 1)}"
    changes = [f"asset paths {_folder(a)}/ -> {_folder(b)}/ ({files})" for a, b in ASSET_DIRS if moved]
    changes += [f"names {old}* -> {new}* ({renamed[new]})" for old, new in NAME_PREFIXES if renamed[new]]
    changes += _add_sites(root)
    if not changes:
        return Upgrade(xml, ())
    return Upgrade(ET.tostring(root, encoding="unicode"), tuple(changes))


def _folder(piece: str) -> str:
    return piece.strip("/").split("/")[-1]


def _upgrade_path(path: str) -> str:
    norm = path.replace("\\", "/")
    for old, new in ASSET_DIRS:
        if old in norm:
            return norm.replace(old, new)
    return path


def _add_sites(root: ET.Element) -> list[str]:
    """Add the sites 1.5 reads where the body they belong to exists but they do not (1.4 models)."""
    sites = {e.get("name") for e in root.iter("site")}
    bodies = {e.get("name"): e for e in root.iter("body")}
    added = []
    for site, body in ADDED_SITES:
        if site not in sites and body in bodies:
            attrs = {"name": site, "pos": "0 0 0", "size": "0.01", "rgba": "1 0.3 0.3 1", "group": "2"}
            bodies[body].insert(0, ET.Element("site", attrs))
            added.append(f"site {site} added to {body}")
    return added


def free_bodies(xml: str) -> list[str]:
    """Bodies with a free joint, in model order: the objects whose poses a flattened state holds."""
    out = []
    for body in parse(xml).iter("body"):
        for child in body:
            if child.tag == "freejoint" or (child.tag == "joint" and child.get("type") == "free"):
                out.append(str(body.get("name")))
                break
    return out


def body_pose(xml: str, body: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(pos, quat wxyz) of a body relative to its parent as stored, or None when it is absent."""
    elem = next((e for e in parse(xml).iter("body") if e.get("name") == body), None)
    if elem is None:
        return None
    for other in ("axisangle", "euler", "xyaxes", "zaxis"):
        if elem.get(other) is not None:
            raise SimError(f"stored body {body!r} gives its orientation as {other!r}; expected 'quat'")
    pos = np.array([float(v) for v in elem.get("pos", "0 0 0").split()])
    quat = np.array([float(v) for v in elem.get("quat", "1 0 0 0").split()])
    return pos, quat / np.linalg.norm(quat)


def object_mismatch(stored: list[str], current: list[str]) -> str | None:
    """What differs between the stored and the current object lists (None: the same, in order)."""
    if stored == current:
        return None
    missing = [n for n in current if n not in stored]
    extra = [n for n in stored if n not in current]
    if not missing and not extra:
        return f"the stored model orders its objects {stored}; this scene orders them {current}"
    parts = [f"the stored model has objects {stored}; this scene has {current}"]
    if missing:
        parts.append(f"missing from the file: {missing}")
    if extra:
        parts.append(f"not in this scene: {extra}")
    return "; ".join(parts)


def model_origin(stored_xml: str, live_xml: str) -> str:
    """How a simulator loaded ``stored_xml``, given its live XML after the restore.

    ``stored``: loaded as written; ``mapped``: loaded after :func:`upgrade_model_xml`; ``rebuilt``:
    the scene was rebuilt from the current environment (SimEnv keeps the live XML string identical to
    what it loaded, so the comparison is exact).
    """
    if not stored_xml:
        return "rebuilt"  # no stored model: the scene is the current environment's
    if live_xml == stored_xml:
        return "stored"
    if live_xml == upgrade_model_xml(stored_xml).xml:
        return "mapped"
    return "rebuilt"
