"""Source selection: the selection strategies, rigid-grasp and grasp-consensus filters."""

import numpy as np
import pytest

from hybridgen import geometry as G
from hybridgen.dataset.hdf5 import SourceDemo
from hybridgen.generation.attempt import attempt_seed
from hybridgen.errors import ConfigError
from hybridgen.generation.config import GenerationConfig
from hybridgen.generation.selection import STRATEGIES, Poses, make_strategy, select


def _at(ref: np.ndarray, held: np.ndarray | None = None) -> Poses:
    return Poses(np.eye(4), ref, held)


def test_nearest_picks_among_top_k_only():
    cands = [_at(G.make_pose([x, 0, 0], np.eye(3))) for x in (0.0, 0.1, 0.2, 0.3, 0.4)]
    rng = np.random.default_rng(0)
    picks = {select(make_strategy("nearest_object"), cands[0], cands, rng, top_k=3) for _ in range(300)}
    assert picks == {0, 1, 2}
    picks = {select(make_strategy("random"), cands[0], cands, rng) for _ in range(300)}
    assert picks == {0, 1, 2, 3, 4}


def test_nearest_counts_rotation():
    cands = [_at(G.make_pose([0.0, 0, 0], G.rot_z(1.0))), _at(G.make_pose([0.05, 0, 0], np.eye(3)))]
    assert select(make_strategy("nearest_object"), _at(np.eye(4)), cands, np.random.default_rng(0), top_k=1) == 1


def test_nearest_robot_compares_the_hand_not_the_object():
    hands = [G.make_pose([x, 0, 0], np.eye(3)) for x in (0.3, 0.0, 0.1)]
    cands = [Poses(h, G.make_pose([-x, 0, 0], np.eye(3))) for h, x in zip(hands, (0.0, 0.5, 0.5))]
    d = make_strategy("nearest_robot").distances(Poses(np.eye(4), np.eye(4)), cands)
    np.testing.assert_allclose(d, [0.3, 0.0, 0.1], atol=1e-12)


def test_every_registered_strategy_is_selectable_and_unknown_names_are_refused():
    assert set(STRATEGIES) == {"random", "nearest_object", "nearest_robot", "grt"}
    with pytest.raises(ConfigError, match="'nearest_banana'"):
        make_strategy("nearest_banana")
    with pytest.raises(ConfigError, match="selection='nearest_banana'"):
        GenerationConfig(selection="nearest_banana")


def test_attempt_seeds_are_distinct_and_stable():
    seeds = [attempt_seed(0, i) for i in range(1000)]
    assert len(set(seeds)) == 1000
    assert attempt_seed(0, 5) == attempt_seed(0, 5) != attempt_seed(1, 5)


def test_grt_ranks_by_relative_grasp_and_adds_the_place_term():
    peg = G.make_pose([0.2, 0.0, 0.0], np.eye(3))
    # the same relative grasp (held 5 cm above the target) recorded at three places, one other grasp
    srcs = [_at(G.make_pose([x, 0, 0], np.eye(3)), G.make_pose([x, 0, 0.05], np.eye(3))) for x in (0.0, 0.1, 0.2)]
    srcs.append(_at(peg, G.make_pose([0.2, 0.03, 0.05], np.eye(3))))
    now = _at(peg, G.make_pose([0.2, 0, 0.05], np.eye(3)))
    np.testing.assert_allclose(make_strategy("grt").distances(now, srcs), [0, 0, 0, 0.03], atol=1e-12)
    d = make_strategy("grt", place_weight=1.0).distances(now, srcs)
    np.testing.assert_allclose(d, [0.2, 0.1, 0.0, 0.03], atol=1e-12)
    assert select(make_strategy("grt", 1.0), now, srcs, np.random.default_rng(0), top_k=1) == 2
    # nothing held: GRT is nearest-object
    free = make_strategy("grt", 1.0).distances(_at(peg), srcs)
    np.testing.assert_allclose(free, make_strategy("nearest_object").distances(_at(peg), srcs), atol=1e-12)


def _carried(n: int, slip_at: int | None, slip=(0.03, 0.35)) -> SourceDemo:
    """A demo whose hand moves along x holding the nut; from ``slip_at`` the nut has slid and turned in the hand."""
    eef = np.stack([G.make_pose([0.01 * t, 0, 0.1], np.eye(3)) for t in range(n)])
    grasp = np.stack([G.make_pose([0, 0, -0.02], np.eye(3)) for _ in range(n)])
    if slip_at is not None:
        grasp[slip_at:] = G.make_pose([slip[0], 0, -0.02], G.rot_z(slip[1]))
    nut = eef @ grasp
    grip = np.ones((n, 1))
    return SourceDemo("d", np.zeros((n, 7)), np.zeros((n, 3)), "", eef, eef, grip,
                      {"square_nut": nut, "square_peg": np.repeat(np.eye(4)[None], n, axis=0)}, {})


def test_grasp_drift_measures_slip_in_the_hand_and_ignores_open_steps():
    from hybridgen.generation.transforms import grasp_drift

    rigid = _carried(30, None)
    assert max(grasp_drift(rigid.eef_pose, rigid.object_poses["square_nut"], rigid.gripper_action[:, 0] > 0)) < 1e-12
    slipped = _carried(30, 20)
    dp, da = grasp_drift(slipped.eef_pose, slipped.object_poses["square_nut"], slipped.gripper_action[:, 0] > 0)
    assert abs(dp - 0.03) < 1e-9 and abs(da - 0.35) < 1e-9
    open_after = slipped.gripper_action[:, 0] > 0
    open_after[20:] = False  # released before the object moved: not a slip
    assert max(grasp_drift(slipped.eef_pose, slipped.object_poses["square_nut"], open_after)) < 1e-12


def test_sources_whose_object_slipped_in_the_hand_are_not_selected_while_holding():
    from dataclasses import replace

    from hybridgen.generation.attempt import rigid_sources
    from hybridgen.generation.config import ExecutionConfig

    sources = [_carried(30, None), _carried(30, 10), _carried(30, 25, slip=(0.001, 0.5))]
    segs = [[(0, 5), (5, 30)]] * 3
    rigid = ExecutionConfig(max_grasp_drift=0.02, max_grasp_rot=15.0)
    carried = [(1, "square_nut")]
    assert rigid_sources(sources, segs, carried, rigid) == [0]  # slid 3 cm; turned 29 deg
    assert rigid_sources(sources, segs, [], rigid) == [0, 1, 2]  # nothing held: no test
    assert rigid_sources(sources, segs, carried, replace(rigid, max_grasp_drift=None)) == [0, 1, 2]
    assert rigid_sources(sources[1:], segs[1:], carried, rigid) == [0, 1]  # none rigid: keep all


def test_a_per_episode_choice_checks_every_carried_segment_it_will_execute():
    from hybridgen.generation.attempt import rigid_sources
    from hybridgen.generation.config import ExecutionConfig

    # MimicGen picks one source at subtask 0 for the episode: a slip in a later carry rules it out there too
    sources = [_carried(30, 25), _carried(30, None)]
    segs = [[(0, 5), (5, 20), (20, 30)]] * 2
    rigid = ExecutionConfig(max_grasp_drift=0.02)
    assert rigid_sources(sources, segs, [(1, "square_nut")], rigid) == [0, 1]
    assert rigid_sources(sources, segs, [(1, "square_nut"), (2, "square_nut")], rigid) == [1]


def _grasping(offset_x: float, close_at: int = 20, n: int = 30) -> SourceDemo:
    """A demo whose hand closes at ``close_at`` with its centre ``offset_x`` m from the nut's origin."""
    nut = np.repeat(G.make_pose([0.1, 0.2, 0.0], G.rot_z(0.7))[None], n, axis=0)
    eef = nut @ G.make_pose([offset_x, 0, 0], np.eye(3))
    grip = -np.ones((n, 1))
    grip[close_at:] = 1.0
    return SourceDemo("d", np.zeros((n, 7)), np.zeros((n, 3)), "", eef, eef, grip,
                      {"square_nut": nut, "square_peg": np.repeat(np.eye(4)[None], n, axis=0)}, {})


def test_grasp_consensus_drops_isolated_grasps_and_keeps_modes():
    from hybridgen.generation.attempt import close_offset, consensus_grasp_sources

    src = _grasping(0.055, close_at=12)
    assert np.allclose(close_offset(src, (0, 30), "square_nut"), [0.055, 0, 0], atol=1e-12)  # in the nut's frame
    # two modes (handle at 5.5 cm, a second way of holding at 2 cm) and one lucky tip grasp at 7.5 cm
    sources = [_grasping(x) for x in (0.055, 0.057, 0.054, 0.020, 0.022, 0.075)]
    segs = [[(0, 30), (30, 30)]] * len(sources)
    pool = list(range(len(sources)))
    assert consensus_grasp_sources(sources, segs, 0, "square_nut", pool, 0.005) == [0, 1, 2, 3, 4]
    assert consensus_grasp_sources(sources, segs, 0, None, pool, 0.005) == pool  # nothing grasped next
    assert consensus_grasp_sources(sources[3:], segs[3:], 0, "square_nut", [0, 2], 0.005) == [0, 2]  # too few to judge
    lone = [_grasping(x) for x in (0.02, 0.04, 0.06)]
    assert consensus_grasp_sources(lone, segs[:3], 0, "square_nut", [0, 1, 2], 0.005) == [0, 1, 2]  # no neighbours: all


def test_ties_at_the_kth_nearest_first_or_all():
    """A fixed reference object (the drawer) ties every source: "first" always takes the same k, "all" draws among every one."""
    from hybridgen.generation.selection import pick

    tied = np.zeros(6)
    firsts = {pick(tied, 6, np.random.default_rng(s), top_k=3) for s in range(200)}
    alls = {pick(tied, 6, np.random.default_rng(s), top_k=3, ties="all") for s in range(200)}
    assert firsts == {0, 1, 2} and alls == {0, 1, 2, 3, 4, 5}
    # ties at the 3rd nearest only: the two nearest always in, the tied third drawn among 3 and 5, never 1 or 4
    d = np.array([0.0, 0.5, 0.2, 0.3, 0.9, 0.3])
    assert {pick(d, 6, np.random.default_rng(s), 3, "all") for s in range(200)} == {0, 2, 3, 5}
    assert {pick(d, 6, np.random.default_rng(s), 3, "first") for s in range(200)} == {0, 2, 3}
    # one draw either way: the generator's stream after a pick is the same
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    pick(tied, 6, a, 3), pick(tied, 6, b, 3, "all")
    assert a.random() == b.random()
    with pytest.raises(ConfigError, match="selection_ties='some'"):
        GenerationConfig(selection_ties="some")
