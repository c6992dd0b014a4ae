"""Small raw-MuJoCo scenes (helpers) for the planner tests: a free 'gripper' (with an optional held rod) and a box."""

from __future__ import annotations

import mujoco
import numpy as np
from hybridgen import geometry as G
from hybridgen.planning import PlanningScene

DOWN = np.diag([1.0, -1.0, -1.0])  # grip-site z pointing down

XML = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <geom name="obstacle" type="box" pos="0.5 0 0.35" size="0.05 0.12 0.12"/>
    <body name="gripper0_hand" pos="0.5 -0.25 0.35" quat="0 1 0 0">
      <freejoint/>
      <site name="grip_site"/>
      <geom name="gripper0_palm" type="box" pos="0 0 -0.06" size="0.02 0.05 0.02"/>
      <geom name="gripper0_finger_l" type="box" pos="0 0.03 -0.02" size="0.01 0.01 0.02"/>
      <geom name="gripper0_finger_r" type="box" pos="0 -0.03 -0.02" size="0.01 0.01 0.02"/>
      {held}
    </body>
  </worldbody>
</mujoco>"""
ROD = '<body name="rod"><geom name="rod" type="capsule" pos="0 0 0.0" size="0.01 0.04"/></body>'


def build_scene(held: bool = False) -> PlanningScene:
    """Gripper at (0.5, -0.25, 0.35) pointing down, a 10x24x24 cm box in the way, Panda base at the origin."""
    model = mujoco.MjModel.from_xml_string(XML.format(held=ROD if held else ""))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return PlanningScene.from_mujoco(
        model, data, ee_site="grip_site", robot_base=None, gripper_prefix="gripper0_",
        held_bodies=["rod"] if held else (), base_pose=np.eye(4),
    )


def pose(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    return G.make_pose(np.array([x, y, z]), G.rot_z(yaw) @ DOWN)
