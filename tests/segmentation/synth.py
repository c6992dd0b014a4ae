"""A kinematic Square demo with known phase boundaries (no simulator)."""

from __future__ import annotations

import numpy as np

from hybridgen.segmentation import DemoRecord

PEG = np.array([0.23, 0.10, 0.85])
NUT0 = np.array([-0.10, 0.15, 0.83])  # resting: 2 cm below the peg body origin, as in robosuite
HANDLE = np.array([0.054, 0.0, 0.0])
# phase boundaries (steps)
CLOSE, LIFT, DESCEND, OPEN, END = 30, 45, 125, 165, 190
GRASP_LAG = 5  # the grasp signal fires this many steps after the close command (fingers closing)


def pose(p: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = p
    return out


def lerp(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    return a + (b - a) * (np.arange(n)[:, None] / max(1, n - 1))


def square_demo() -> DemoRecord:
    """Approach (R), close on the handle (D), lift + carry to 15.5 cm above the peg origin (R),
    lower onto the peg (D once within 3 cm), open (D), retreat (R)."""
    above = PEG + [0, 0, 0.155]
    lifted = np.array([NUT0[0], NUT0[1], above[2]])
    inserted = PEG + [0, 0, 0.0]
    nut = np.concatenate([
        np.repeat(NUT0[None], LIFT, 0),
        lerp(NUT0, lifted, 20),
        lerp(lifted, above, DESCEND - LIFT - 20),
        lerp(above, inserted, OPEN - DESCEND),
        np.repeat(inserted[None], END - OPEN, 0),
    ])
    eef = nut + HANDLE
    start = NUT0 + HANDLE + [0, 0, 0.25]
    eef[:CLOSE] = lerp(start, NUT0 + HANDLE, CLOSE)
    eef[OPEN:] = lerp(inserted + HANDLE, inserted + HANDLE + [0, 0, 0.2], END - OPEN)
    grip = np.where((np.arange(END) >= CLOSE) & (np.arange(END) < OPEN), 1.0, -1.0)
    peg = np.repeat(pose(PEG)[None], END, 0)
    return DemoRecord(
        eef_pose=np.stack([pose(p) for p in eef]),
        object_poses={"square_nut": np.stack([pose(p) for p in nut]), "square_peg": peg},
        gripper_action=grip[:, None],
        name="synthetic",
    )


def write_source(path, records: dict[str, DemoRecord]) -> None:
    """A robomimic-layout source file holding ``records`` (states: step index, 1 column)."""
    import h5py

    with h5py.File(path, "w") as f:
        for name, rec in records.items():
            g = f.create_group(f"data/{name}")
            n = len(rec)
            g.create_dataset("actions", data=np.zeros((n, 7)))
            g.create_dataset("states", data=np.arange(n, dtype=float)[:, None])
            g.attrs["model_file"] = "<mujoco/>"
            dg = g.create_group("datagen_info")
            dg.create_dataset("eef_pose", data=rec.eef_pose)
            dg.create_dataset("target_pose", data=rec.eef_pose)
            dg.create_dataset("gripper_action", data=rec.gripper_action[:, None])
            for k, v in rec.object_poses.items():
                dg.create_dataset(f"object_poses/{k}", data=v)
            grasp = ((np.arange(n) >= CLOSE + GRASP_LAG) & (np.arange(n) < OPEN)).astype(np.int64)
            dg.create_dataset("subtask_term_signals/grasp", data=grasp)
