"""``--symmetry``: segments carried in a symmetric reference object's best-fitting frame."""

from dataclasses import replace

import numpy as np
import pytest

from hybridgen import geometry as G
from hybridgen.dataset.hdf5 import SourceDemo
from hybridgen.errors import TaskError
from hybridgen.generation.config import GenerationConfig
from hybridgen.generation.selection import Poses, make_strategy, symmetric_distances
from hybridgen.generation.transforms import least_stitch, object_centric, symmetric_frames
from hybridgen.tasks import get_task


def _yaw(p: np.ndarray) -> float:
    return float(np.arctan2(p[1, 0], p[0, 0]))


def test_frames_are_turns_about_the_objects_own_z_and_the_first_is_the_pose_itself():
    frame = G.make_pose([0.3, -0.2, 0.9], G.axisangle_to_mat(np.array([0.1, -0.2, 0.7])))
    f = symmetric_frames(frame, 4)
    assert f.shape == (4, 4, 4) and np.array_equal(f[0], frame)
    for j in range(4):
        local = G.pose_inv(frame) @ f[j]
        np.testing.assert_allclose(local[:3, 3], 0.0, atol=1e-12)  # same origin
        np.testing.assert_allclose(local[:3, :3], G.rot_z(j * np.pi / 2), atol=1e-12)
    # a group: one more quarter turn of the last frame is the first again
    np.testing.assert_allclose(f[3] @ G.make_pose(np.zeros(3), G.rot_z(np.pi / 2)), frame, atol=1e-12)
    assert np.array_equal(symmetric_frames(frame, 1)[0], frame)


def test_the_least_stitch_frame_never_turns_the_hand_more_than_half_a_sector():
    rng = np.random.default_rng(0)
    worst_plain = worst_sym = 0.0
    for _ in range(300):
        src_ref = G.make_pose([0.2, 0.1, 0.8], G.rot_z(rng.uniform(0, 2 * np.pi)))
        cur_ref = G.make_pose(rng.uniform(-0.2, 0.2, 3), G.rot_z(rng.uniform(0, 2 * np.pi)))
        # the source's first target: straight above its peg, gripper down, any yaw
        down = np.diag([1.0, -1.0, -1.0])
        first = G.make_pose(src_ref[:3, 3] + [0, 0, 0.1], G.rot_z(rng.uniform(0, 2 * np.pi)) @ down)[None]
        hand = G.make_pose(cur_ref[:3, 3] + [0, 0, 0.1], G.rot_z(rng.uniform(0, 2 * np.pi)) @ down)
        frames = symmetric_frames(cur_ref, 4)
        carried = np.stack([object_centric(first, src_ref, f)[0] for f in frames])
        j = least_stitch(carried, hand)
        worst_sym = max(worst_sym, G.rotation_angle(carried[j][:3, :3], hand[:3, :3]))
        worst_plain = max(worst_plain, G.rotation_angle(carried[0][:3, :3], hand[:3, :3]))
        # every frame keeps the target where it was relative to that frame
        np.testing.assert_allclose(G.pose_inv(frames[j]) @ carried[j], G.pose_inv(src_ref) @ first[0], atol=1e-9)
    assert worst_sym <= np.pi / 4 + 1e-9
    assert worst_plain > np.pi * 0.9  # without the symmetry, turns up to half a circle


def test_selection_distance_is_the_least_over_frames():
    peg = G.make_pose([0.2, 0.0, 0.8], np.eye(3))
    nut_src = G.make_pose([0.25, 0.0, 0.9], np.eye(3))
    # today's nut is where the source's was, seen from the peg turned a quarter: the same fit
    quarter = G.make_pose(np.zeros(3), G.rot_z(np.pi / 2))
    now = Poses(np.eye(4), peg, peg @ quarter @ G.pose_inv(peg) @ nut_src)
    src = [Poses(np.eye(4), peg, nut_src)]
    grt = make_strategy("grt")
    assert grt.distances(now, src)[0] == pytest.approx(0.05 * np.sqrt(2) + np.pi / 2, abs=1e-9)
    assert symmetric_distances(grt, now, src, symmetric_frames(peg, 4))[0] == pytest.approx(0.0, abs=1e-9)
    assert symmetric_distances(make_strategy("random"), now, src, symmetric_frames(peg, 4)) is None
    d_obj = symmetric_distances(make_strategy("nearest_object"), Poses(np.eye(4), peg @ quarter), src,
                                symmetric_frames(peg @ quarter, 4))
    assert d_obj[0] == pytest.approx(0.0, abs=1e-9)


def test_declared_symmetries_and_bad_declarations():
    for name in ("square_d0", "square_d1", "square_d2"):
        assert get_task(name).symmetry == {"square_peg": 4}
    assert get_task("threading_d0").symmetry == {}
    assert "square_peg 4-fold" in get_task("square_d1").summary()
    with pytest.raises(TaskError, match=r"symmetry\['banana'\]"):
        replace(get_task("square_d1"), symmetry={"banana": 4})
    with pytest.raises(TaskError, match=r"symmetry\['square_peg'\] = 0"):
        replace(get_task("square_d1"), symmetry={"square_peg": 0})
    assert GenerationConfig().symmetry is False  # MimicGen's and the paper's default


def test_the_square_peg_is_a_centred_square_in_the_simulator_and_a_segment_lands_turned_by_quarters():
    from hybridgen.generation.attempt import choose_segment
    from hybridgen.sim import make_env

    env = make_env("square_d1")
    try:
        env.reset(3)
        m = env.mj_model
        bid = env.body_id("peg1")
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == bid]
        assert geoms and all(abs(m.geom_size[g][0] - m.geom_size[g][1]) < 1e-12 for g in geoms)
        assert all(np.abs(m.geom_pos[g]).max() < 1e-12 for g in geoms)  # centred on the body: z is its axis

        peg_now, hand = env.object_pose("square_peg"), env.eef_pose()
        n, src_peg = 12, G.make_pose([0.1, 0.0, 0.82], np.eye(3))
        turns_sym, turns_plain = [], []
        for yaw in np.linspace(0, 2 * np.pi, 8, endpoint=False):
            first = G.make_pose(src_peg[:3, 3] + [0, 0, 0.12], G.rot_z(yaw) @ hand[:3, :3])
            tgt = np.repeat(first[None], n, axis=0)
            src = SourceDemo("d", np.zeros((n, 7)), np.zeros((n, 3)), "", tgt, tgt, np.ones((n, 1)),
                             {"square_nut": tgt, "square_peg": np.repeat(src_peg[None], n, axis=0)}, {})
            for sym, out in ((True, turns_sym), (False, turns_plain)):
                cfg = GenerationConfig(task="square_d1", symmetry=sym)
                seg = choose_segment(env, [src], [[(0, 2), (2, n)]], 1, cfg, np.random.default_rng(0), source=0)
                out.append(G.rotation_angle(seg.targets[0][:3, :3], hand[:3, :3]))
                rel = G.pose_inv(peg_now) @ seg.targets[0]
                # the carried target sits above the peg's axis, turned by a whole number of quarters
                np.testing.assert_allclose(rel[:2, 3], 0.0, atol=1e-9)
                q = (_yaw(rel) - _yaw(G.pose_inv(src_peg) @ first)) / (np.pi / 2)
                assert abs(q - round(q)) < 1e-9 and (sym or round(q) % 4 == 0)
        assert max(turns_sym) <= np.pi / 4 + 1e-6 and max(turns_plain) > np.pi * 0.7
    finally:
        env.close()
