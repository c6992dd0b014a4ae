"""End to end in the real simulator: collect, generate, inspect, replay, resume (CLI)."""

import h5py
import numpy as np
import pytest

from hybridgen.cli import main
from hybridgen.config import GenerationConfig
from hybridgen.dataset.hdf5 import load_sources
from hybridgen.dataset.validate import validate
from hybridgen.generation.generate import generate
from hybridgen.sim import SimState, make_env

pytestmark = [pytest.mark.sim, pytest.mark.slow]


@pytest.fixture(scope="module")
def source_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("e2e") / "src.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "2", "--out", str(path), "--seed", "0"]) == 0
    return path


def test_collected_sources_are_valid_and_varied(source_file):
    s = validate(source_file)
    assert s.num_demos == 2 and s.successes == 2
    srcs = load_sources(source_file)
    assert len(srcs[0]) != len(srcs[1])  # not two copies
    sig = srcs[0].signals["grasp"]
    assert sig[0] == 0 and sig.max() == 1


def test_generate_three_successes_then_replay(source_file, tmp_path):
    out = tmp_path / "gen.hdf5"
    env = make_env("square_d0")
    cfg = GenerationConfig(task="square_d0", num=3, max_attempts=25, seed=0)
    stats = generate(env, load_sources(source_file), cfg, out, progress=False)
    assert stats.successes == 3, stats.as_dict()
    s = validate(out)
    assert s.num_demos == 3 and s.successes == 3
    with h5py.File(out) as f:
        g = f["data/demo_0"]
        states, actions, xml = g["states"][()], g["actions"][()], g.attrs["model_file"]
        assert list(g["src_demo_inds"][()]) and max(g["src_demo_inds"][()]) <= 1
    env.set_state(SimState(flat=states[0], model_xml=str(xml)))
    ok = False
    for a in actions:
        env.step(a)
        ok |= env.is_success()
    assert ok
    assert main(["inspect", str(out)]) == 0
    assert main(["replay", str(out), "--demo", "1"]) == 0


def test_cli_generate_resumes_where_it_stopped(source_file, tmp_path, capsys):
    out = tmp_path / "g.hdf5"
    base = ["generate", "--source", str(source_file), "--task", "square_d0", "--out", str(out), "--quiet"]
    assert main(base + ["--num", "1", "--max-attempts", "12"]) == 0
    with h5py.File(out) as f:
        first = len(f["data"])
    assert main(base + ["--num", "1"]) == 2  # exists: refuses without --resume
    assert "pass --resume" in capsys.readouterr().err
    assert main(base + ["--num", "2", "--max-attempts", "30", "--resume"]) == 0
    with h5py.File(out) as f:
        assert len(f["data"]) == 2 >= first
        attempts = [int(f["data"][k].attrs["attempt"]) for k in f["data"]]
    assert len(set(attempts)) == 2  # the resumed run did not redo attempt indices


def test_bad_input_errors_name_the_problem(tmp_path, capsys):
    bad = tmp_path / "bad.hdf5"
    with h5py.File(bad, "w") as f:
        f.create_group("data")
    assert main(["inspect", str(bad)]) == 2
    assert "missing attribute 'env_args'" in capsys.readouterr().err
    assert main(["collect", "--task", "square_d9", "-n", "1", "--out", str(tmp_path / "x.hdf5")]) == 2
    assert "unknown task 'square_d9'" in capsys.readouterr().err
