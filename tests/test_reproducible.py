"""The tool's output is pinned: the same config and seed write the same demos, commit after commit.

The digests below were taken before the architecture refactor (issue 13); a change that moves code
must not move a single action or state. A change that is *meant* to change generation updates them
in its own commit and says why.
"""

import hashlib

import h5py
import numpy as np
import pytest

from hybridgen.cli import main

pytestmark = [pytest.mark.sim, pytest.mark.slow]

# sha256 of every demo's actions and states, rounded to 1e-7 (see _digest). The architecture refactor
# (issue 13) kept all four; stage 1 / stage 2 changed once, on purpose, when `hybridgen run`'s default
# execution became the paper's for both methods (issue 14). Stage 1 changed again when the planner stopped
# refusing R runs whose ends are OSC targets beyond the arm's reach (exhaustive q7 IK scan, unreachable
# ends pulled back to the nearest reachable pose: planning/kinematics.py, planning/replan.py).
GOLDEN = {
    "source": "fc08f7aaa312759b",
    "stage1": "ae438794d3e983fa",
    "stage2": "4eb5c0f40d96dfa8",
    "mimicgen": "327815c35eea9bc4",
}


def _digest(path) -> str:
    h = hashlib.sha256()
    with h5py.File(path, "r") as f:
        demos = sorted(f["data"], key=lambda k: int(k.split("_")[1]))
        for k in demos:
            for key in ("actions", "states"):
                h.update(np.round(np.asarray(f[f"data/{k}/{key}"]), 7).tobytes())
    return h.hexdigest()[:16]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("repro")
    src = d / "src.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "3", "--out", str(src), "--seed", "7"]) == 0
    args = ["run", "--task", "square_d1", "--out", str(d / "run"), "--source", str(src), "--stage1", "2", "--num", "2",
            "--seed", "3"]
    assert main(args) == 0
    gen = ["generate", "--source", str(src), "--task", "square_d1", "--num", "2", "--out", str(d / "mg.hdf5"), "--seed", "3"]
    assert main(gen) == 0
    return d


def test_same_config_and_seed_write_the_same_demos(run_dir):
    got = {
        "source": _digest(run_dir / "src.hdf5"),
        "stage1": _digest(run_dir / "run" / "stage1.hdf5"),
        "stage2": _digest(run_dir / "run" / "stage2.hdf5"),
        "mimicgen": _digest(run_dir / "mg.hdf5"),
    }
    assert got == GOLDEN
