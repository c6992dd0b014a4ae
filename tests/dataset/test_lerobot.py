"""`hybridgen export-lerobot`: a robomimic file as a LeRobot v3.0 dataset, read back with pyarrow and ffmpeg.

The synthetic files are written by the project's own writer (fast, exact values to compare);
one module-scoped fixture collects two real Square demos with camera images (``sim``).
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from hybridgen.cli import main
from hybridgen.dataset.hdf5 import write_dataset
from hybridgen.dataset.lerobot import QUANTILES, export_lerobot, video_key
from hybridgen.dataset.record import Episode
from hybridgen.errors import ConfigError, DatasetError

pa = pytest.importorskip("pyarrow", reason="needs the [lerobot] extra")
pq = pytest.importorskip("pyarrow.parquet")

LENGTHS = (30, 45, 12)
OBS_DIMS = {"robot0_eef_pos": 3, "robot0_eef_quat": 4, "robot0_gripper_qpos": 2, "object": 14}
CAMS = ("agentview_image", "robot0_eye_in_hand_image")
SIZE = 32
TASK = "pick up the square nut and place it onto the square peg"  # square_d0's description


def _frame(t: int, cam: int) -> np.ndarray:
    """A smooth picture with a moving square: h264 keeps it within a few grey levels."""
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    img = np.stack([x * 6, y * 6, np.full_like(x, 60 + 40 * cam)], axis=-1).astype(np.int64)
    p = t % (SIZE - 8)
    img[p:p + 8, p:p + 8] = 250
    return np.clip(img, 0, 255).astype(np.uint8)


def _episode(rng, n: int, images: bool) -> Episode:
    ep = Episode(model_xml="<mujoco/>")
    for t in range(n):
        ep.states.append(rng.normal(size=10))
        ep.actions.append(rng.uniform(-1, 1, 7))
        ep.rewards.append(float(t == n - 1))
        ep.eef_pose.append(np.eye(4))
        ep.target_pose.append(np.eye(4))
        ep.gripper_action.append(-1.0)
        for key, d in OBS_DIMS.items():
            ep.obs.setdefault(key, []).append(rng.normal(size=d))
        if images:
            for c, key in enumerate(CAMS):
                ep.obs.setdefault(key, []).append(_frame(t + 7 * n, c))
    ep.success = True
    return ep


def _env_args(**kwargs) -> dict:
    return {"env_name": "NutAssemblySquare", "type": 1, "hybridgen_task": "square_d0",
            "env_kwargs": {"robots": ["Panda"], **kwargs}}


def _write(path, images: bool = True, env_args: dict | None = None, lengths=LENGTHS):
    rng = np.random.default_rng(0)
    write_dataset(path, [_episode(rng, n, images) for n in lengths], env_args or _env_args(control_freq=20))
    return path


@pytest.fixture(scope="module")
def src(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("lerobot") / "src.hdf5")


@pytest.fixture(scope="module")
def exported(src, tmp_path_factory):
    out = tmp_path_factory.mktemp("lerobot_out") / "ds"
    return export_lerobot(src, out, videos=True), out


def _demos(path) -> list[dict[str, np.ndarray]]:
    with h5py.File(path, "r") as f:
        return [{k: f[f"data/demo_{i}/{k}"][()] for k in ("actions", "rewards", "dones", *(f"obs/{o}" for o in (*OBS_DIMS, *CAMS)))
                 if k in f[f"data/demo_{i}"]} for i in range(len(f["data"]))]


def _data(out) -> dict[str, np.ndarray]:
    table = pq.read_table(out / "data/chunk-000/file-000.parquet")
    return {name: np.stack(col.to_numpy(zero_copy_only=False)) if pa.types.is_fixed_size_list(col.type)
            else col.to_numpy() for name, col in zip(table.column_names, table.columns)}


def _episodes(out) -> list[dict]:
    return pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pylist()


def test_the_layout_is_lerobots_v3(exported):
    _, out = exported
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert files == ["README.md", "data/chunk-000/file-000.parquet", "meta/episodes/chunk-000/file-000.parquet",
                     "meta/info.json", "meta/stats.json", "meta/tasks.parquet",
                     "videos/observation.images.agentview/chunk-000/file-000.mp4",
                     "videos/observation.images.robot0_eye_in_hand/chunk-000/file-000.mp4"]
    assert not list(out.parent.glob(".ds.*"))  # the temporary folder was renamed, not left beside it


def test_rows_are_the_demos_steps(src, exported):
    res, out = exported
    data, demos = _data(out), _demos(src)
    assert len(data["index"]) == sum(LENGTHS) == res.frames
    np.testing.assert_allclose(data["action"], np.concatenate([d["actions"] for d in demos]), atol=1e-6)
    state = np.concatenate([np.concatenate([d[f"obs/{k}"] for k in OBS_DIMS], axis=1) for d in demos])
    np.testing.assert_allclose(data["observation.state"], state, atol=1e-6)
    np.testing.assert_allclose(data["next.reward"], np.concatenate([d["rewards"] for d in demos]))
    np.testing.assert_array_equal(data["next.done"], np.concatenate([d["dones"] for d in demos]) > 0)
    assert data["action"].dtype == np.float32 and data["next.done"].dtype == bool
    np.testing.assert_array_equal(data["episode_index"], np.repeat(np.arange(len(LENGTHS)), LENGTHS))
    np.testing.assert_array_equal(data["frame_index"], np.concatenate([np.arange(n) for n in LENGTHS]))
    np.testing.assert_array_equal(data["index"], np.arange(sum(LENGTHS)))
    np.testing.assert_allclose(data["timestamp"], data["frame_index"] / 20, atol=1e-6)
    np.testing.assert_array_equal(data["task_index"], 0)


def test_the_parquet_types_are_lerobots_features(exported):
    _, out = exported
    schema = pq.read_schema(out / "data/chunk-000/file-000.parquet")
    assert schema.field("action").type == pa.list_(pa.float32(), 7)  # Sequence(length=7, float32)
    assert schema.field("observation.state").type == pa.list_(pa.float32(), sum(OBS_DIMS.values()))
    assert schema.field("timestamp").type == pa.float32()
    for key in ("frame_index", "episode_index", "index", "task_index"):
        assert schema.field(key).type == pa.int64()
    assert schema.field("next.done").type == pa.bool_()
    assert not any(n.startswith("observation.images") for n in schema.names)  # videos live in mp4


def test_the_episodes_table_points_into_the_data_and_videos(exported):
    _, out = exported
    eps = _episodes(out)
    starts = np.concatenate([[0], np.cumsum(LENGTHS)])
    assert [e["episode_index"] for e in eps] == [0, 1, 2]
    assert [e["length"] for e in eps] == list(LENGTHS)
    assert [e["dataset_from_index"] for e in eps] == list(starts[:-1])
    assert [e["dataset_to_index"] for e in eps] == list(starts[1:])
    assert all(e["tasks"] == [TASK] for e in eps)
    for e in eps:
        assert (e["data/chunk_index"], e["data/file_index"], e["meta/episodes/chunk_index"],
                e["meta/episodes/file_index"]) == (0, 0, 0, 0)
        for cam in CAMS:
            key = video_key(cam)
            assert (e[f"videos/{key}/chunk_index"], e[f"videos/{key}/file_index"]) == (0, 0)
            assert e[f"videos/{key}/from_timestamp"] == pytest.approx(e["dataset_from_index"] / 20)
            assert e[f"videos/{key}/to_timestamp"] == pytest.approx(e["dataset_to_index"] / 20)
    data = _data(out)
    first = eps[1]
    np.testing.assert_allclose(first["stats/action/mean"],
                               data["action"][first["dataset_from_index"]:first["dataset_to_index"]].mean(0), atol=1e-6)


def test_stats_are_numpys_on_the_exported_data(src, exported):
    _, out = exported
    stats = json.loads((out / "meta/stats.json").read_text())
    data = _data(out)
    for key, values in data.items():
        x = values.astype(np.float64).reshape(len(values), -1)
        s = stats[key]
        for name, want in (("mean", x.mean(0)), ("std", x.std(0)), ("min", x.min(0)), ("max", x.max(0))):
            np.testing.assert_allclose(s[name], want, atol=1e-6, err_msg=f"{key} {name}")
        for name, q in QUANTILES.items():
            np.testing.assert_allclose(s[name], np.quantile(x, q, axis=0), atol=1e-6, err_msg=f"{key} {name}")
        assert s["count"] == [sum(LENGTHS)]
    demos = _demos(src)
    for cam in CAMS:
        px = np.concatenate([d[f"obs/{cam}"] for d in demos]).reshape(-1, 3).astype(np.float64) / 255.0
        s = {k: np.asarray(v) for k, v in stats[video_key(cam)].items()}
        assert s["mean"].shape == (3, 1, 1)  # LeRobot's per-channel image stats
        for name, want in (("mean", px.mean(0)), ("std", px.std(0)), ("min", px.min(0)), ("max", px.max(0)),
                           *((k, np.quantile(px, q, axis=0)) for k, q in QUANTILES.items())):
            np.testing.assert_allclose(s[name].reshape(3), want, atol=1e-6, err_msg=f"{cam} {name}")


def test_info_json_describes_the_features(exported):
    _, out = exported
    info = json.loads((out / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0"
    assert (info["fps"], info["total_episodes"], info["total_frames"], info["total_tasks"]) == (20, 3, sum(LENGTHS), 1)
    assert info["robot_type"] == "panda"
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    assert info["splits"] == {"train": "0:3"}
    f = info["features"]
    names = f["observation.state"]["names"]
    assert f["observation.state"]["shape"] == [len(names)] == [sum(OBS_DIMS.values())]
    assert names[:9] == ["robot0_eef_pos.x", "robot0_eef_pos.y", "robot0_eef_pos.z", "robot0_eef_quat.x",
                         "robot0_eef_quat.y", "robot0_eef_quat.z", "robot0_eef_quat.w", "robot0_gripper_qpos.left",
                         "robot0_gripper_qpos.right"]
    assert names[9:] == [f"object.{i}" for i in range(14)]
    assert f["action"] == {"dtype": "float32", "shape": [7], "names": f["action"]["names"]}
    assert f["action"]["names"][-1] == "gripper"
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index", "next.reward", "next.done"):
        assert f[key]["shape"] == [1]
    for cam in CAMS:
        v = f[video_key(cam)]
        assert (v["dtype"], v["shape"], v["names"]) == ("video", [SIZE, SIZE, 3], ["height", "width", "channels"])
        assert v["info"]["video.fps"] == 20 and v["info"]["video.codec"] == "h264"


def test_tasks_parquet_is_indexed_by_the_task_text(exported):
    _, out = exported
    table = pq.read_table(out / "meta/tasks.parquet")
    assert table.column("task_index").to_pylist() == [0]
    assert table.column("__index_level_0__").to_pylist() == [TASK]
    meta = json.loads(table.schema.metadata[b"pandas"])
    assert meta["index_columns"] == ["__index_level_0__"]  # pandas.read_parquet makes it the index LeRobot looks up


def test_videos_hold_every_frame_in_order(src, exported):
    import imageio.v3 as iio

    _, out = exported
    demos = _demos(src)
    for cam in CAMS:
        frames = iio.imread(out / f"videos/{video_key(cam)}/chunk-000/file-000.mp4", plugin="FFMPEG")
        want = np.concatenate([d[f"obs/{cam}"] for d in demos])
        assert frames.shape == want.shape
        err = np.abs(frames.astype(np.int64) - want).mean(axis=(1, 2, 3))
        assert err.max() < 6, f"{cam}: frame {int(err.argmax())} off by {err.max():.1f} grey levels"


def test_without_videos_only_parquet_and_metadata_are_written(src, tmp_path):
    res = export_lerobot(src, tmp_path / "ds")
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert info["video_path"] is None and not (tmp_path / "ds/videos").exists()
    assert not any(v["dtype"] == "video" for v in info["features"].values())
    assert res.skipped_cameras == list(CAMS)
    assert "pass --videos" in res.text()


def test_fps_comes_from_control_freq_or_the_option(tmp_path):
    path = _write(tmp_path / "c10.hdf5", images=False, env_args=_env_args(control_freq=10), lengths=(5, 4))
    assert export_lerobot(path, tmp_path / "a").fps == 10
    assert json.loads((tmp_path / "a/meta/info.json").read_text())["fps"] == 10
    np.testing.assert_allclose(_data(tmp_path / "a")["timestamp"][:5], np.arange(5) / 10, atol=1e-6)
    assert export_lerobot(path, tmp_path / "b", fps=25).fps == 25
    bare = _write(tmp_path / "none.hdf5", images=False, env_args=_env_args(), lengths=(3,))
    assert export_lerobot(bare, tmp_path / "c").fps == 20  # robosuite's default control_freq


def test_a_file_without_rewards_has_no_next_columns(tmp_path):
    path = _write(tmp_path / "mg.hdf5", images=False, lengths=(6, 5))
    with h5py.File(path, "r+") as f:  # MimicGen's generated files lack rewards / dones
        for g in f["data"].values():
            del g["rewards"], g["dones"]
    export_lerobot(path, tmp_path / "ds")
    features = json.loads((tmp_path / "ds/meta/info.json").read_text())["features"]
    assert "next.reward" not in features and "next.done" not in features
    assert "next.reward" not in _data(tmp_path / "ds")


# --------------------------------------------------------------------------------------- bad input
def test_a_file_without_data_is_refused_naming_it(tmp_path):
    path = tmp_path / "empty.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("other")
    with pytest.raises(DatasetError, match=r"empty\.hdf5: /: missing group 'data'"):
        export_lerobot(path, tmp_path / "ds")
    assert not (tmp_path / "ds").exists()


def test_a_missing_obs_key_is_named(tmp_path):
    path = _write(tmp_path / "src.hdf5", images=False, lengths=(4, 4))
    with h5py.File(path, "r+") as f:
        del f["data/demo_1/obs/object"]
    with pytest.raises(DatasetError, match=r"data/demo_1/obs/object: missing dataset; observation.state needs it"):
        export_lerobot(path, tmp_path / "ds")
    assert not (tmp_path / "ds").exists()


def test_videos_without_images_name_the_camera_key(tmp_path):
    path = _write(tmp_path / "src.hdf5", images=False, lengths=(4,))
    with pytest.raises(DatasetError, match=r"data/demo_0/obs/agentview_image: missing dataset; --videos"):
        export_lerobot(path, tmp_path / "ds", videos=True)


def test_a_non_empty_out_needs_overwrite(src, tmp_path):
    out = tmp_path / "ds"
    export_lerobot(src, out, fps=10)
    with pytest.raises(ConfigError, match=r"--out .*ds: folder exists and is not empty; pass --overwrite"):
        export_lerobot(src, out)
    export_lerobot(src, out, overwrite=True)
    assert json.loads((out / "meta/info.json").read_text())["fps"] == 20  # replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]  # nothing left beside it


def test_overwrite_replaces_only_an_earlier_export(src, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(ConfigError, match=r"--out .*mine: not empty and not a LeRobot dataset"):
        export_lerobot(src, out, overwrite=True)
    assert (out / "keep.txt").read_text() == "mine"
    with pytest.raises(ConfigError, match=r"holds the input"):
        export_lerobot(src, src.parent, overwrite=True)


def test_a_failure_half_way_leaves_nothing(tmp_path):
    path = _write(tmp_path / "src.hdf5", images=False, lengths=(5, 5, 5))
    with h5py.File(path, "r+") as f:
        a = f["data/demo_2/actions"]
        a[3, 1] = np.nan
    with pytest.raises(DatasetError, match=r"data/demo_2/actions: step 3 is nan; expected finite values"):
        export_lerobot(path, tmp_path / "ds")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["src.hdf5"]


@pytest.mark.parametrize("kwargs, message", [
    ({"fps": 0}, r"--fps 0: expected a positive"),
    ({"repo_id": "no slash"}, r"--repo-id 'no slash': expected OWNER/NAME"),
])
def test_bad_options_are_refused(src, tmp_path, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        export_lerobot(src, tmp_path / "ds", **kwargs)
    assert not (tmp_path / "ds").exists()


def test_the_cli_exports_and_reports_errors(src, tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["export-lerobot", str(src), "--out", str(out), "--repo-id", "me/square", "--fps", "20"]) == 0
    text = capsys.readouterr().out
    assert "3 episodes, 87 frames at 20 fps" in text and "LeRobotDataset('me/square'" in text
    assert "me/square" in (out / "README.md").read_text()
    assert main(["export-lerobot", str(src), "--out", str(out)]) == 2
    assert "pass --overwrite" in capsys.readouterr().err


# ------------------------------------------------------------------------------ real collected demos
@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    path = tmp_path_factory.mktemp("collected") / "square.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "2", "--out", str(path), "--camera-obs", "32"]) == 0
    return path


@pytest.mark.sim
def test_real_collected_demos_export_with_videos(collected, tmp_path):
    res = export_lerobot(collected, tmp_path / "ds", videos=True)
    with h5py.File(collected, "r") as f:
        actions = np.concatenate([f[f"data/demo_{i}/actions"][()] for i in range(2)])
        eef = np.concatenate([f[f"data/demo_{i}/obs/robot0_eef_pos"][()] for i in range(2)])
    data = _data(tmp_path / "ds")
    assert res.episodes == 2 and len(data["index"]) == len(actions)
    np.testing.assert_allclose(data["action"], actions, atol=1e-6)
    np.testing.assert_allclose(data["observation.state"][:, :3], eef, atol=1e-6)
    assert data["next.done"][-1] and data["next.done"].sum() == 2  # each demo ends in success
    import imageio.v3 as iio

    for cam in CAMS:
        frames = iio.imread(tmp_path / f"ds/videos/{video_key(cam)}/chunk-000/file-000.mp4", plugin="FFMPEG")
        assert len(frames) == len(actions)
