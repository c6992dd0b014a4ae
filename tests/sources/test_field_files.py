"""Files from the field: robosuite-1.4 raw demos and MimicGen outputs load, prepare, replay and generate.

The files are written here (``field_files``) from two square_d1 demos collected in this run, so the
peg pose varies per demo and lives only in each demo's model XML.
"""

from __future__ import annotations

import re

import h5py
import numpy as np
import pytest

from hybridgen.cli import main
from hybridgen.dataset.hdf5 import DatasetWriter, load_sources
from hybridgen.dataset.validate import inspect, require, validate
from hybridgen.errors import DatasetError, SourceError
from hybridgen.generation.config import GenerationConfig
from hybridgen.generation.generate import generate
from hybridgen.sim import make_env
from hybridgen.sim.legacy import upgrade_model_xml
from hybridgen.sources.collect import collect
from hybridgen.sources.prepare import prepare, task_for

from .field_files import write_mimicgen_generated, write_raw_14, xml_14

pytestmark = pytest.mark.sim
TASK = "square_d1"


@pytest.fixture(scope="module")
def env():
    e = make_env(TASK)
    yield e
    e.close()


@pytest.fixture(scope="module")
def ours(tmp_path_factory, env):
    """Two scripted square_d1 demos as this tool writes them (robosuite 1.5.2)."""
    path = tmp_path_factory.mktemp("field") / "ours.hdf5"
    writer = DatasetWriter(path, env.env_args())
    collect(env, 2, seed=3, on_demo=writer.add)
    writer.close()
    return path


@pytest.fixture(scope="module")
def raw14(ours):
    return write_raw_14(ours, ours.with_name("raw14.hdf5"))


@pytest.fixture(scope="module")
def prepared14(raw14, env):
    out = raw14.with_name("prepared14.hdf5")
    return out, prepare(raw14, out, env)


def _same_records(a, b, tol: float) -> None:
    assert [d.name for d in a] == [d.name for d in b] and [len(d) for d in a] == [len(d) for d in b]
    for x, y in zip(a, b):
        np.testing.assert_allclose(x.eef_pose, y.eef_pose, atol=tol)
        np.testing.assert_allclose(x.target_pose, y.target_pose, atol=tol)
        np.testing.assert_allclose(x.gripper_action, y.gripper_action, atol=tol)
        assert sorted(x.object_poses) == sorted(y.object_poses)
        for k in x.object_poses:
            np.testing.assert_allclose(x.object_poses[k], y.object_poses[k], atol=tol)
        assert sorted(x.signals) == sorted(y.signals)
        for k in x.signals:
            np.testing.assert_array_equal(x.signals[k], y.signals[k])


def test_the_14_file_is_what_robosuite_14_writes(raw14):
    with h5py.File(raw14) as f:
        xml = str(f["data/demo_0"].attrs["model_file"])
    assert "/models/assets/mounts/meshes/rethink_mount/pedestal.stl" in xml
    assert 'name="gripper0_grip_site"' in xml and "robot0_right_center" not in xml and "gripper0_right_grip_site" not in xml
    up = upgrade_model_xml(xml)
    assert any("mounts/ -> bases/" in c for c in up.changes) and any("robot0_right_center" in c for c in up.changes)
    assert upgrade_model_xml(up.xml).changes == ()  # a current model needs nothing


def test_inspect_names_the_version_and_what_each_command_needs(raw14, capsys):
    s = inspect(raw14)
    assert s.robosuite == "1.4.1" and s.num_demos == 2 and s.successes == 2
    assert s.needs["prepare"] == [] and s.needs["replay"] == []
    assert "datagen_info/eef_pose" in s.needs["generate"] and "obs/object" in s.needs["train"]
    assert main(["inspect", str(raw14)]) == 0
    text = capsys.readouterr().out
    assert "robosuite: 1.4.1" in text and "hybridgen generate needs datagen_info; `hybridgen prepare` adds" in text
    assert main(["inspect", str(raw14), "--for", "generate"]) == 2
    assert re.search(r"data/demo_\d+/datagen_info/eef_pose: missing; `hybridgen generate` needs it", capsys.readouterr().err)


def test_prepare_maps_the_14_model_and_every_demo_reaches_success(ours, prepared14):
    out, report = prepared14
    assert report.robosuite == "1.4.1" and set(report.origins.values()) == {"mapped"}
    assert report.successes == report.demos == 2
    assert "2/2" in report.text() and "mapped" in report.text()
    _same_records(load_sources(ours), load_sources(out), 1e-6)
    s = validate(out)  # the prepared file meets the whole contract and loads as written
    assert s.needs["generate"] == [] and s.needs["train"] == []
    with h5py.File(out) as f:
        assert f["data/demo_0"].attrs["source_model"] == "mapped"
        assert "gripper0_right_grip_site" in str(f["data/demo_0"].attrs["model_file"])


def test_a_model_that_cannot_be_mapped_is_rebuilt_with_its_stored_peg(ours, tmp_path, env):
    broken = write_raw_14(ours, tmp_path / "broken.hdf5", xml=lambda x: xml_14(x).replace("link0.stl", "link0_v13.stl"))
    report = prepare(broken, tmp_path / "p.hdf5", env)
    assert set(report.origins.values()) == {"rebuilt"} and report.successes == 2
    assert "rebuilt" in report.text()
    _same_records(load_sources(ours), load_sources(tmp_path / "p.hdf5"), 1e-6)  # pegs moved per demo as stored


def test_mismatched_states_or_objects_are_clear_errors_naming_the_demo(ours, tmp_path, env):
    short = write_raw_14(ours, tmp_path / "short.hdf5")
    with h5py.File(short, "a") as f:
        states = f["data/demo_0/states"][()]
        del f["data/demo_0/states"]
        f["data/demo_0/states"] = states[:, :-1]
    with pytest.raises(SourceError, match=r"short.hdf5: data/demo_0: .*44 numbers.* has 45 \(time 1 \+ qpos 23 \+ qvel 21\)"):
        prepare(short, tmp_path / "a.hdf5", env)
    other = write_raw_14(ours, tmp_path / "other.hdf5",
                         xml=lambda x: xml_14(x).replace("RoundNut_main", "Bolt_main").replace("link0.stl", "gone.stl"))
    with pytest.raises(SourceError, match=r"other.hdf5: data/demo_0: .*missing from the file: \['RoundNut_main'\].*not in this scene: \['Bolt_main'\]"):
        prepare(other, tmp_path / "b.hdf5", env)
    renamed = write_raw_14(ours, tmp_path / "renamed.hdf5", xml=lambda x: xml_14(x).replace("RoundNut_main", "Bolt_main"))
    with pytest.raises(SourceError, match=r"renamed.hdf5: data/demo_0: .*not in this scene: \['Bolt_main'\]"):
        prepare(renamed, tmp_path / "c.hdf5", env)  # the mapped model loads, but it is not this scene


def test_replay_of_the_14_file_reports_how_many_reach_success(raw14, capsys):
    code = main(["replay", str(raw14), "--task", TASK, "--all"])
    out = capsys.readouterr().out
    assert "(robosuite 1.4.1 file; model mapped)" in out
    n = int(re.search(r"(\d)/2 demos replay to success", out).group(1))
    assert n == 2 and code == 0


def test_mimicgen_output_inspects_and_its_datagen_info_is_read_as_ours(ours, prepared14, env, tmp_path, capsys):
    mg = write_mimicgen_generated(ours, tmp_path / "mg.hdf5")
    s = inspect(mg)
    assert s.missing == {"rewards": 2, "dones": 2} and s.needs["generate"] == []
    assert s.needs["train"] == ["rewards", "dones"]
    assert main(["inspect", str(mg)]) == 0
    assert "rewards (2 demos), dones (2 demos)" in capsys.readouterr().out
    with pytest.raises(DatasetError, match=r"data/demo_0/rewards: missing; `hybridgen train` needs it \(`hybridgen prepare` adds"):
        require(mg, "train")
    _same_records(load_sources(mg), load_sources(prepared14[0]), 1e-6)  # MimicGen's record == what prepare computes
    assert task_for({"env_name": "Square_D1"}) == "square_d1" and task_for({"env_name": "NutAssemblySquare"}) == "square_d0"
    cfg = GenerationConfig(task=TASK, num=1, max_attempts=2, seed=0)
    stats = generate(env, load_sources(mg), cfg, tmp_path / "gen.hdf5", progress=False)
    assert stats.as_dict()["attempts"] >= 1
    validate(tmp_path / "gen.hdf5")
    assert 'name="right_eef_target"' in env.model_xml()  # new scenes are robosuite 1.5's, not the sources' 1.4 model
    with h5py.File(tmp_path / "gen.hdf5") as f:
        assert all('name="right_eef_target"' in str(f["data"][n].attrs["model_file"]) for n in f["data"])


def test_analyze_labels_a_mimicgen_file_whose_model_is_robosuite_14(ours, tmp_path, capsys):
    mg = write_mimicgen_generated(ours, tmp_path / "mg.hdf5")
    assert main(["analyze", str(mg), "--task", TASK, "--contacts"]) == 0
    assert "labels written" in capsys.readouterr().out
    assert all("pose_labels" in s.extra for s in load_sources(mg))
