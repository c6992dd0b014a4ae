"""SDF backends: analytic values, voxel interpolation error, proxy points."""

from __future__ import annotations

import numpy as np

from hybridgen.planning import AnalyticSDF, VoxelSDF

from planning_helpers import build_scene


def test_analytic_box_and_plane_distances():
    scene = build_scene()
    sdf = AnalyticSDF(scene.model, scene.data, scene.obstacle_geoms)
    pts = np.array([[0.5, 0.0, 0.35], [0.5, 0.22, 0.35], [0.5, 0.0, 0.52], [1.5, 1.5, 0.2]])
    assert np.allclose(sdf(pts), [-0.05, 0.10, 0.05, 0.2], atol=1e-9)


def test_voxel_matches_analytic_within_a_voxel():
    scene = build_scene()
    sdf = AnalyticSDF(scene.model, scene.data, scene.obstacle_geoms)
    vox = VoxelSDF(sdf, np.array([0.3, -0.3, 0.1]), np.array([0.7, 0.3, 0.6]), 0.01)
    pts = np.random.default_rng(0).uniform([0.3, -0.3, 0.1], [0.7, 0.3, 0.6], (2000, 3))
    assert np.abs(vox(pts) - sdf(pts)).max() < 0.01
    outside = np.array([[2.0, 0.0, 0.3]])
    assert np.allclose(vox(outside), sdf(outside))


def test_proxy_points_cover_gripper_and_held_object():
    plain, held = build_scene(), build_scene(held=True)
    p, h = plain.proxy_points(0.01), held.proxy_points(0.01)
    assert len(h) > len(p) > 20
    assert np.abs(p).max() < 0.1  # in the EE frame, around the grip site
    assert len(plain.moving_geoms) == 3 and len(held.moving_geoms) == 4
