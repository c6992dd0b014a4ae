"""``hybridgen view``: a collected square_d0 demo written as .rrd and read back with rerun's own reader."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import h5py
import numpy as np
import pytest

pytest.importorskip("rerun", reason="needs the [view] extra")

from hybridgen.cli import main  # noqa: E402
from hybridgen.errors import ConfigError, DatasetError  # noqa: E402
from hybridgen.report.rerun_view import export_rerun  # noqa: E402

KEYPOINTS = [  # keypoint 0 rides with the eef whatever its recorded object
    {"index": 0, "object": "gripper0_right_eef", "name": "grip site", "body_frame": [0.0, 0.0, 0.01]},
    {"index": 1, "object": "square_nut", "name": "nut handle", "body_frame": [0.05, -0.01, 0.005]},
    {"index": 2, "object": "square_peg", "name": "peg top", "body_frame": [0.0, 0.0, 0.05]},
]
SPLIT = 100  # steps labelled D before it, R from it
SHORT = 10  # steps kept for the rendering test
SKIP = {"rerun.controls.RowId", "log_time"}


def _trim(src: Path, dst: Path, steps: int) -> None:
    """Copy ``src`` keeping demo_0's first ``steps`` steps (attrs and env_args kept)."""
    with h5py.File(src, "r") as fi, h5py.File(dst, "w") as fo:
        data = fo.create_group("data")
        for k, v in fi["data"].attrs.items():
            data.attrs[k] = v
        g, go = fi["data/demo_0"], data.create_group("demo_0")
        for k, v in g.attrs.items():
            go.attrs[k] = v
        go.attrs["num_samples"] = steps

        def visit(path, obj):
            if isinstance(obj, h5py.Dataset):
                go.create_dataset(path, data=obj[()][:steps])

        g.visititems(visit)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The collected demo; a copy with stored (synthetic) agentview frames, D/R labels and source
    indices; a SHORT-step copy to render."""
    d = tmp_path_factory.mktemp("rerun_view")
    full = d / "full.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "1", "--out", str(full), "--seed", "0"]) == 0
    rich = d / "rich.hdf5"
    rich.write_bytes(full.read_bytes())
    with h5py.File(rich, "a") as f:
        g = f["data/demo_0"]
        n = len(g["actions"])
        frames = (np.arange(n)[:, None, None, None] + np.zeros((1, 12, 16, 3))).astype(np.uint8)
        g["obs"].create_dataset("agentview_image", data=frames)
        g["datagen_info"].create_dataset("pose_labels", data=np.array([b"D"] * SPLIT + [b"R"] * (n - SPLIT), "S1"))
        g.create_dataset("src_demo_inds", data=np.array([3, 1], dtype=np.int64))
    short = d / "short.hdf5"
    _trim(full, short, SHORT)
    kp = d / "keypoints.json"
    kp.write_text(json.dumps({"task": "square_d0", "keypoints": KEYPOINTS}))
    return {"full": full, "rich": rich, "short": short, "kp": kp, "dir": d}


def _read(path: Path) -> tuple[dict[str, dict[int, dict]], dict[str, dict]]:
    """(per entity: step -> row, per entity: the static row) of an .rrd, through rerun's reader."""
    from rerun.chunk import RrdReader

    steps: dict[str, dict[int, dict]] = defaultdict(dict)
    static: dict[str, dict] = defaultdict(dict)
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        cols = {n: batch.column(n).to_pylist() for n in batch.schema.names if n not in SKIP}
        for i in range(chunk.num_rows):
            row = {n: v[i] for n, v in cols.items()}
            if chunk.is_static:
                static[chunk.entity_path].update(row)
            else:
                steps[chunk.entity_path].setdefault(row["step"], {}).update(row)
    return steps, static


@pytest.fixture(scope="module")
def rich_rrd(files):
    out = files["dir"] / "rich.rrd"
    res = export_rerun(files["rich"], 0, out, keypoints=files["kp"])
    return res, _read(out)


def _h5(path: Path, key: str) -> np.ndarray:
    with h5py.File(path, "r") as f:
        return f[f"data/demo_0/{key}"][()]


def test_every_step_is_logged_with_the_eef_and_target_positions(files, rich_rrd):
    res, (steps, static) = rich_rrd
    eef, target = _h5(files["rich"], "datagen_info/eef_pose"), _h5(files["rich"], "datagen_info/target_pose")
    n = len(eef)
    assert res.steps == n and "stored obs" in res.frames and res.keypoints == 3
    for entity in ("/world/eef", "/world/target", "/action/gripper", "/signals/grasp", "/labels/pose_label",
                   "/world/objects/square_nut", "/world/objects/square_peg", "/world/keypoints", "/camera/agentview"):
        assert sorted(steps[entity]) == list(range(n)), entity
    for t in (0, 57, n - 1):
        np.testing.assert_allclose(steps["/world/eef"][t]["Points3D:positions"][0], eef[t, :3, 3], atol=1e-6)
        np.testing.assert_allclose(steps["/world/target"][t]["Points3D:positions"][0], target[t, :3, 3], atol=1e-6)
        assert steps["/world/eef"][t]["time"].total_seconds() == pytest.approx(t / 20)
    np.testing.assert_allclose(static["/world/eef_path"]["LineStrips3D:strips"][0], eef[:, :3, 3], atol=1e-6)
    np.testing.assert_allclose(static["/world/target_path"]["LineStrips3D:strips"][0], target[:, :3, 3], atol=1e-6)


def test_object_poses_gripper_and_signals_match_the_file(files, rich_rrd):
    _, (steps, _) = rich_rrd
    nut = _h5(files["rich"], "datagen_info/object_poses/square_nut")
    grip = _h5(files["rich"], "datagen_info/gripper_action")[:, 0]
    grasp = _h5(files["rich"], "datagen_info/subtask_term_signals/grasp")
    for t in (0, 150, len(nut) - 1):
        row = steps["/world/objects/square_nut"][t]
        np.testing.assert_allclose(row["Transform3D:translation"][0], nut[t, :3, 3], atol=1e-6)
        # rerun stores mat3x3 column-major
        np.testing.assert_allclose(np.reshape(row["Transform3D:mat3x3"][0], (3, 3)).T, nut[t, :3, :3], atol=1e-6)
        assert steps["/action/gripper"][t]["Scalars:scalars"] == [grip[t]]
        assert steps["/signals/grasp"][t]["Scalars:scalars"] == [float(grasp[t])]


def test_stored_frames_come_through_with_their_shape(rich_rrd):
    _, (steps, _) = rich_rrd
    assert "/camera/robot0_eye_in_hand" not in steps  # only what the file holds
    for t in (0, 200):
        row = steps["/camera/agentview"][t]
        fmt = row["Image:format"][0]
        assert (fmt["height"], fmt["width"]) == (12, 16)
        img = np.asarray(row["Image:buffer"][0], dtype=np.uint8).reshape(12, 16, 3)
        assert (img == t).all()


def test_labels_and_the_demo_text(rich_rrd):
    _, (steps, static) = rich_rrd
    labels = steps["/labels/pose_label"]
    assert labels[SPLIT - 1]["Scalars:scalars"] == [0.0] and labels[SPLIT]["Scalars:scalars"] == [1.0]
    segments = steps["/labels/segments"]
    assert sorted(segments) == [0, SPLIT]
    assert segments[SPLIT]["TextLog:text"] == [f"R from step {SPLIT}"]
    text = static["/demo"]["TextDocument:text"][0]
    assert "success: True" in text and "[3, 1]" in text and "demo_0" in text and "seed" in text


def test_keypoints_are_placed_through_their_body_frames(files, rich_rrd):
    _, (steps, _) = rich_rrd
    eef = _h5(files["rich"], "datagen_info/eef_pose")
    nut = _h5(files["rich"], "datagen_info/object_poses/square_nut")
    peg = _h5(files["rich"], "datagen_info/object_poses/square_peg")
    for t in (0, 120, len(eef) - 1):
        row = steps["/world/keypoints"][t]
        got = np.asarray(row["Points3D:positions"])
        assert got.shape == (3, 3) and row["Points3D:class_ids"] == [0, 1, 2]
        for i, pose in enumerate((eef, nut, peg)):
            want = pose[t, :3, :3] @ np.asarray(KEYPOINTS[i]["body_frame"]) + pose[t, :3, 3]
            np.testing.assert_allclose(got[i], want, atol=1e-6)


def test_frames_are_rendered_from_the_states_when_the_file_has_none(files):
    out = files["dir"] / "short.rrd"
    assert main(["view", str(files["short"]), "--demo", "0", "--out", str(out), "--render", "24"]) == 0
    steps, static = _read(out)
    assert "rendered at 24x24" in static["/demo"]["TextDocument:text"][0]
    assert "/labels/pose_label" not in steps  # the collected file has no labels yet
    for cam in ("agentview", "robot0_eye_in_hand"):
        rows = steps[f"/camera/{cam}"]
        assert sorted(rows) == list(range(SHORT))
        img = np.asarray(rows[SHORT - 1]["Image:buffer"][0], dtype=np.uint8).reshape(24, 24, 3)
        assert img.std() > 5  # a real scene, not a blank frame
    assert not out.with_name(out.name + ".tmp").exists()


def test_cli_prints_what_it_wrote(files, capsys):
    out = files["dir"] / "cli.rrd"
    assert main(["view", str(files["rich"]), "--demo", "0", "--out", str(out)]) == 0
    assert f"demo_0: {len(_h5(files['rich'], 'actions'))} steps" in capsys.readouterr().out and out.is_file()


def test_a_missing_demo_lists_the_demos(files, capsys):
    with pytest.raises(DatasetError, match=r"no demo 7 \(data/demo_7\); the file has: demo_0"):
        export_rerun(files["full"], 7, files["dir"] / "x.rrd")
    assert main(["view", str(files["full"]), "--demo", "7", "--out", str(files["dir"] / "x.rrd")]) == 2
    assert "no demo 7" in capsys.readouterr().err
    assert not (files["dir"] / "x.rrd").exists()


def test_missing_datagen_info_says_prepare_adds_it(files, tmp_path):
    bare = tmp_path / "bare.hdf5"
    bare.write_bytes(files["short"].read_bytes())
    with h5py.File(bare, "a") as f:
        del f["data/demo_0/datagen_info"]
    with pytest.raises(DatasetError, match=r"data/demo_0/datagen_info: missing.*hybridgen prepare"):
        export_rerun(bare, 0, tmp_path / "x.rrd")


def test_bad_labels_keypoints_and_options_are_named(files, tmp_path):
    bad = tmp_path / "bad.hdf5"
    bad.write_bytes(files["short"].read_bytes())
    with h5py.File(bad, "a") as f:
        f["data/demo_0/datagen_info"].create_dataset("pose_labels", data=np.array([b"D"] * (SHORT - 1) + [b"X"], "S1"))
    with pytest.raises(DatasetError, match=rf"pose_labels\[{SHORT - 1}\]: label 'X'; expected 'D' or 'R'"):
        export_rerun(bad, 0, tmp_path / "x.rrd")
    kp = tmp_path / "kp.json"
    kp.write_text(json.dumps({"keypoints": [*KEYPOINTS[:2], {**KEYPOINTS[2], "object": "round_peg"}]}))
    with pytest.raises(DatasetError, match=r"keypoint 2 is on 'round_peg'.*only \['square_nut', 'square_peg'\]"):
        export_rerun(files["short"], 0, tmp_path / "x.rrd", keypoints=kp)
    with pytest.raises(ConfigError, match="--render 4"):
        export_rerun(files["short"], 0, tmp_path / "x.rrd", render=4)
    with pytest.raises(DatasetError, match="no such file"):
        export_rerun(tmp_path / "nope.hdf5", 0, tmp_path / "x.rrd")
    assert not (tmp_path / "x.rrd").exists()
