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
        for name in f["data"]:  # MimicGen's default: one source for the whole episode
            assert len(set(f["data"][name]["src_demo_inds"][()].tolist())) == 1
    env.set_state(SimState(flat=states[0], model_xml=str(xml)))
    ok, dev = False, 0.0
    for t, a in enumerate(actions):
        dev = max(dev, float(np.abs(env.get_state().flat - states[t]).max()))
        env.step(a)
        ok |= env.is_success()
    assert ok
    assert dev <= 1e-9  # episodes start as a replay from states[0] does: the replay is exact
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


def test_prepare_rebuilds_the_per_step_record(source_file, tmp_path):
    bare = tmp_path / "bare.hdf5"
    with h5py.File(source_file) as src, h5py.File(bare, "w") as dst:
        src.copy(src["data"], dst, name="data")
        for name in dst["data"]:
            del dst["data"][name]["datagen_info"]
    out = tmp_path / "prepared.hdf5"
    assert main(["prepare", str(bare), "--task", "square_d0", "--out", str(out)]) == 0
    before, after = load_sources(source_file), load_sources(out)
    assert [len(d) for d in before] == [len(d) for d in after]
    for a, b in zip(before, after):
        assert np.abs(a.eef_pose - b.eef_pose).max() < 1e-9
        assert np.abs(a.target_pose - b.target_pose).max() < 1e-9
        assert np.abs(a.object_poses["square_nut"] - b.object_poses["square_nut"]).max() < 1e-9
        np.testing.assert_array_equal(a.signals["grasp"], b.signals["grasp"])


def test_prepare_converts_robosuite_14_controller_config():
    from hybridgen.sources.prepare import convert_env_args

    old = {"env_name": "NutAssemblySquare", "type": 1, "env_kwargs": {"controller_configs": {
        "type": "OSC_POSE", "input_max": 1, "input_min": -1, "output_max": [0.05] * 3 + [0.5] * 3,
        "output_min": [-0.05] * 3 + [-0.5] * 3, "kp": 150, "damping_ratio": 1, "impedance_mode": "fixed",
        "kp_limits": [0, 300], "damping_ratio_limits": [0, 10], "position_limits": None, "orientation_limits": None,
        "uncouple_pos_ori": True, "control_delta": True, "interpolation": None, "ramp_ratio": 0.2}}}
    new = convert_env_args(old)["env_kwargs"]["controller_configs"]
    assert new["type"] == "BASIC"
    assert new["body_parts"]["right"]["type"] == "OSC_POSE"
    assert new["body_parts"]["right"]["output_max"][0] == 0.05
