"""The recorder only records: the executor steps, then reports the outcome (MimicGen's success rule)."""

import numpy as np

from hybridgen import geometry as G
from hybridgen.dataset.record import Recorder
from hybridgen.execution import execute


class FakeSim:
    """A one-axis robot that is 'solved' once past x = 0.1; counts what was called."""

    def __init__(self):
        self.x, self.calls = 0.0, []

    def model_xml(self) -> str:
        return "<mujoco/>"

    def eef_pose(self) -> np.ndarray:
        return G.make_pose([self.x, 0.0, 0.0], np.eye(3))

    def flat_state(self) -> np.ndarray:
        return np.array([0.0, self.x])

    def action_to_target(self, action, current):
        return G.make_pose(current[:3, 3] + [action[0], 0.0, 0.0], np.eye(3))

    def object_poses(self):
        return {"cube": np.eye(4)}

    def term_signals(self):
        return {"grasp": int(self.x > 0.05)}

    def low_dim_obs(self):
        return {"robot0_eef_pos": np.array([self.x, 0.0, 0.0])}

    def step(self, action) -> dict:
        self.calls.append("step")
        self.x += float(action[0])
        return {}

    def is_success(self) -> bool:
        self.calls.append("success")
        return self.x > 0.1


def test_record_logs_the_pre_step_state_and_never_steps():
    sim = FakeSim()
    rec = Recorder(sim)
    rec.record(np.array([0.06, 0, 0, 0, 0, 0, 1.0]))
    assert sim.calls == [] and len(rec.episode) == 1 and rec.episode.rewards == []
    assert rec.episode.states[0][1] == 0.0 and rec.episode.target_pose[0][0, 3] == 0.06
    assert rec.episode.gripper_action == [1.0]


def test_execute_records_steps_then_counts_success_as_the_or_over_steps():
    sim = FakeSim()
    rec = Recorder(sim)
    oks = [execute(sim, rec, np.array([dx, 0, 0, 0, 0, 0, -1.0])) for dx in (0.06, 0.06, -0.06)]
    assert oks == [False, True, False] and sim.calls == ["step", "success"] * 3
    ep = rec.episode
    assert ep.rewards == [0.0, 1.0, 0.0] and rec.success_any and ep.success
    assert [s[1] for s in ep.states] == [0.0, 0.06, 0.12] and ep.signals["grasp"] == [0, 1, 1]
    assert ep.arrays()["dones"].tolist() == [0, 0, 1]
