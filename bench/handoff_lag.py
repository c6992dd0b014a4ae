"""How far the hand trails its target where a replanned (R) run hands over to an expert (D) run.

Reads generated or source HDF5 files (their ``datagen_info``: pose labels, eef and target poses) and
prints, per file, the hand's lag behind its target at each R->D hand-off and the target's speed over
the 3 steps before it, beside the same inside D runs. A planner path at constant speed (1 cm/step)
leaves the OSC arm 3-4 cm behind where the expert's segment begins; ``--planner-ease`` brings it to rest.

    python bench/handoff_lag.py FILE.hdf5 [FILE.hdf5 ...]

Last line: RESULT <file stem>_handoff_lag_mm=<x> ... (medians)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import h5py
import numpy as np


def handoff_lags(path: Path) -> dict[str, np.ndarray]:
    """Lag (m) and target speed (m/step) at R->D hand-offs and at every D step, over all demos."""
    out: dict[str, list[float]] = {"lag_handoff": [], "speed_handoff": [], "lag_d": [], "speed_d": []}
    with h5py.File(path, "r") as f:
        for name in f["data"]:
            g = f["data"][name]["datagen_info"]
            if "pose_labels" not in g:
                raise SystemExit(f"{path}: demo {name} has no datagen_info/pose_labels (run `hybridgen analyze` first)")
            lab = g["pose_labels"][()]
            eef, tgt = g["eef_pose"][()][:, :3, 3], g["target_pose"][()][:, :3, 3]
            lag = np.linalg.norm(tgt - eef, axis=1)
            speed = np.concatenate([[0.0], np.linalg.norm(np.diff(tgt, axis=0), axis=1)])
            for i in np.flatnonzero((lab[:-1] == b"R") & (lab[1:] == b"D")) + 1:
                out["lag_handoff"].append(float(lag[i]))
                out["speed_handoff"].append(float(speed[max(i - 3, 0):i].mean()))
            d = lab == b"D"
            out["lag_d"] += lag[d].tolist()
            out["speed_d"] += speed[d].tolist()
    return {k: np.asarray(v) for k, v in out.items()}


def _med_mm(x: np.ndarray) -> float:
    return float(1e3 * np.median(x)) if len(x) else float("nan")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", nargs="+", type=Path)
    args = p.parse_args()
    print(f"{'file':<48} {'hand-offs':>9} {'lag mm':>7} {'speed mm/step':>13} | {'D lag mm':>8} {'D speed':>7}")
    result = []
    for path in args.files:
        r = handoff_lags(path)
        label = "/".join(path.parts[-3:])
        print(f"{label:<48} {len(r['lag_handoff']):>9} {_med_mm(r['lag_handoff']):7.1f} {_med_mm(r['speed_handoff']):13.1f} | "
              f"{_med_mm(r['lag_d']):8.1f} {_med_mm(r['speed_d']):7.1f}")
        key = "_".join(path.parts[-3:-1]).replace(".", "_") or path.stem
        result.append(f"{key}_handoff_lag_mm={_med_mm(r['lag_handoff']):.1f}")
    print("RESULT " + " ".join(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
