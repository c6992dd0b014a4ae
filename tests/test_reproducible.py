"""The tool's output is pinned: the same config and seed write the same demos, commit after commit.

Two checks. On any machine, generating twice from the same config and seed writes bit-identical
demos. And on a CPU whose digests are recorded below, the demos match them: a change that moves
code must not move a single action or state; a change that is *meant* to change generation updates
them in its own commit and says why. Digests are per CPU kind because the floating-point results
are: an AMD host without AVX-512 wrote other (equally valid) demos from the same seed than the
earlier sessions' host. Neither numba's target CPU (NUMBA_CPU_NAME=generic) nor OpenBLAS's core
type changed them here; numpy's CPU-dispatched SIMD loops are the likely cause, not proven. On a kind
not listed, the earlier host's digests apply, unless the scripted sources (which no generator
touches) already differ: then the host's arithmetic differs and the comparison is skipped, naming
the digests to record.
"""

import hashlib
import platform

import h5py
import numpy as np
import pytest

from hybridgen.cli import main

pytestmark = [pytest.mark.sim, pytest.mark.slow]

# sha256 of every demo's actions and states, rounded to 1e-7 (see _digest).
# History on the first CPU kind: the architecture refactor (issue 13) kept all four; stage 1 / stage 2 changed
# once, on purpose, when `hybridgen run`'s default execution became the paper's for both methods (issue 14).
# Stage 1 changed again when the planner stopped refusing R runs whose ends are OSC targets beyond the arm's
# reach. Stage 2 and mimicgen changed when MimicGen's stitch became noise-free (issue 14: its configs have
# apply_noise_during_interpolation false); stage 1 does not stitch on square and kept its digest. That
# change was made on an AMD host, so the first kind has no stage 2 / mimicgen digest after it (None: not
# compared there until a session on that kind records them).
GOLDEN = {
    "AuthenticAMD AMD EPYC avx2": {
        "source": "08f3421fd8c297c7",
        "stage1": "634c513726d32496",  # e733393d07981899 before fixtures were drawn once per scene
        "stage2": "bc24cf2f589b5979",
        "mimicgen": "e101d674e6a67c34",
    },
    "default": {  # the CPU kind of the sessions before 2026-12-22 (not recorded by name)
        "source": "fc08f7aaa312759b",
        "stage1": None,  # ae438794d3e983fa before fixtures were drawn once per scene; not re-recorded there
        "stage2": None,
        "mimicgen": None,
    },
}


def cpu_kind() -> str:
    """'vendor model simd' from /proc/cpuinfo: what decides the floating-point results here."""
    info = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                k, _, v = line.partition(":")
                info.setdefault(k.strip(), v.strip())
    except OSError:
        return platform.processor() or "unknown"
    flags = info.get("flags", "").split()
    simd = "avx512f" if "avx512f" in flags else "avx2" if "avx2" in flags else "sse"
    return f"{info.get('vendor_id', '?')} {info.get('model name', '?')} {simd}"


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
    for name in ("mg.hdf5", "mg_again.hdf5"):
        gen = ["generate", "--source", str(src), "--task", "square_d1", "--num", "2", "--out", str(d / name), "--seed", "3"]
        assert main(gen) == 0
    return d


def test_the_same_config_and_seed_write_the_same_demos_twice(run_dir):
    first, again = _digest(run_dir / "mg.hdf5"), _digest(run_dir / "mg_again.hdf5")
    assert first == again


def test_demos_match_the_digests_recorded_for_this_cpu_kind(run_dir):
    got = {
        "source": _digest(run_dir / "src.hdf5"),
        "stage1": _digest(run_dir / "run" / "stage1.hdf5"),
        "stage2": _digest(run_dir / "run" / "stage2.hdf5"),
        "mimicgen": _digest(run_dir / "mg.hdf5"),
    }
    kind = cpu_kind()
    want = GOLDEN.get(kind, GOLDEN["default"])
    if kind not in GOLDEN and got["source"] != want["source"]:
        # the scripted sources do not go through the generators: on an unrecorded CPU kind a different source
        # digest says this host's floating point differs, not that generation changed
        pytest.skip(f"CPU kind {kind!r} is not recorded and its arithmetic differs (source {got['source']}); "
                    f"record its digests: {got}")
    recorded = {k: v for k, v in want.items() if v is not None}
    assert {k: got[k] for k in recorded} == recorded, f"CPU kind {cpu_kind()!r}; all digests here: {got}"
