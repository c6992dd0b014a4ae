"""Does robosuite 1.4.1 (real MimicGen's) track a MimicGen target stream like robosuite 1.5.2 (ours)?

The same Panda OSC_POSE waypoint streams run in NutAssemblySquare under both versions, each in its own
interpreter (this file runs itself under ``--peer-python``), with MimicGen's action rule
(``target_pose_to_action``: the delta from the current grip-site pose, clipped by the controller's
0.05 m / 0.5 rad output limits), no action noise, no initialisation noise, the nuts parked out of reach.
Streams: 10 cm descents at 0.5 / 1 / 2 cm per step, and a 25 cm six-step transit (MimicGen's five
interpolation steps plus the endpoint) followed by a 10 cm descent. The lag is |target - hand| after
each control step. On 1.5.2 it also runs our ``SimEnv`` (FastOSC step) on square_d1.

    python bench/mimicgen_peer/tracking_lag.py --peer-python $PEER/venv/bin/python

The peer interpreter needs only robosuite==1.4.1, mujoco==2.3.2 and numpy<2 (README step 1 builds one).
Last line: RESULT max_lag_diff_mm=<x> max_lag_diff_ours_mm=<x> descent_lag_1cm_mm=<x>
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np

DOWN = np.array([0.0, 0.0, -1.0])


def streams() -> dict[str, list[np.ndarray]]:
    """name -> target offsets from the start position (orientation held)."""
    out = {}
    for n in (20, 10, 5):
        out[f"descend 10 cm in {n} steps"] = [DOWN * 0.10 * (i + 1) / n for i in range(n)] + [DOWN * 0.10] * 15
    a = np.array([0.15, 0.20, 0.0])
    transit = [a * (i + 1) / 6 for i in range(6)]
    out["transit 25 cm in 6 steps, descend"] = transit + [a + DOWN * 0.10 * (i + 1) / 10 for i in range(10)] + [
        a + DOWN * 0.10] * 15
    return out


class Arm:
    """robosuite's NutAssemblySquare under whichever robosuite is importable, or our SimEnv."""

    def __init__(self, ours: bool):
        import robosuite

        self.old, self.ours = robosuite.__version__.startswith("1.4"), ours
        kw = dict(robots="Panda", has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False,
                  control_freq=20, initialization_noise=None, ignore_done=True, horizon=10000, hard_reset=False)
        if ours:
            from hybridgen.sim import make_env

            self.sim = make_env("square_d1", initialization_noise=None)
            self.env = self.sim.env
            ctrl = self.env.robots[0].composite_controller.get_controller("right")
            site = ctrl.ref_name
        elif self.old:
            from robosuite.controllers import load_controller_config

            kw["controller_configs"] = load_controller_config(default_controller="OSC_POSE")
            self.env = robosuite.make("NutAssemblySquare", **kw)
            ctrl = self.env.robots[0].controller
            site = ctrl.eef_name
        else:
            kw["controller_configs"] = robosuite.load_composite_controller_config(controller="BASIC", robot="Panda")
            self.env = robosuite.make("NutAssemblySquare", **kw)
            ctrl = self.env.robots[0].composite_controller.get_controller("right")
            site = ctrl.ref_name
        self.site = self.env.sim.model.site_name2id(site)
        self.max_dpos, self.max_drot = float(ctrl.output_max[0]), float(ctrl.output_max[3])

    def reset(self) -> None:
        if self.ours:
            self.sim.reset(0)
        else:
            self.env.reset()
        for nut in self.env.nuts:  # out of the hand's way
            q = self.env.sim.data.get_joint_qpos(nut.joints[0]).copy()
            q[:3] = [0.3, 0.6 if "Square" in nut.name else -0.6, 0.9]
            self.env.sim.data.set_joint_qpos(nut.joints[0], q)
        self.env.sim.forward()

    def eef(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.env.sim.data
        return np.array(d.site_xpos[self.site]), np.array(d.site_xmat[self.site]).reshape(3, 3)

    def step(self, p_tgt: np.ndarray, r_tgt: np.ndarray) -> None:
        import robosuite.utils.transform_utils as T

        p, r = self.eef()
        dp = np.clip((p_tgt - p) / self.max_dpos, -1, 1)
        dr = np.clip(T.quat2axisangle(T.mat2quat(r_tgt @ r.T)) / self.max_drot, -1, 1)
        action = np.concatenate([dp, dr, [-1.0]])
        (self.sim if self.ours else self.env).step(action)


def lags(ours: bool) -> dict[str, list[float]]:
    """Stream name -> lag (m) after each step."""
    arm, res = Arm(ours), {}
    for name, offsets in streams().items():
        arm.reset()
        p0, r0 = arm.eef()
        for _ in range(10):  # settle on the start pose
            arm.step(p0, r0)
        p0, r0 = arm.eef()
        out = []
        for off in offsets:
            arm.step(p0 + off, r0)
            out.append(float(np.linalg.norm(p0 + off - arm.eef()[0])))
        res[name] = out
    return res


def child() -> None:
    import robosuite

    ours = "--ours" in sys.argv
    print(json.dumps({"version": robosuite.__version__ + (" (our SimEnv)" if ours else ""), "lags": lags(ours)}))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--peer-python", required=True, help="an interpreter with robosuite 1.4.1 / mujoco 2.3.2")
    a = p.parse_args()
    runs = []
    for py, extra in ((a.peer_python, []), (sys.executable, []), (sys.executable, ["--ours"])):
        out = subprocess.run([py, __file__, "--child", *extra], capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"{py} {__file__} --child failed:\n{out.stderr[-2000:]}")
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    ref, new, ours = runs
    print(f"{'stream':<36} {'max lag ' + ref['version']:>16} {'max lag ' + new['version']:>16} "
          f"{'max |diff|':>10} {'ours |diff|':>11}  (mm)")
    diff, diff_ours = 0.0, 0.0
    for name in streams():
        r, n, o = (np.array(x["lags"][name]) * 1000 for x in runs)
        d, do = float(np.abs(r - n).max()), float(np.abs(r - o).max())
        diff, diff_ours = max(diff, d), max(diff_ours, do)
        print(f"{name:<36} {r.max():>16.1f} {n.max():>16.1f} {d:>10.2f} {do:>11.2f}")
    one_cm = float(np.max(ref["lags"]["descend 10 cm in 10 steps"]) * 1000)
    print(f"RESULT max_lag_diff_mm={diff:.3f} max_lag_diff_ours_mm={diff_ours:.3f} descent_lag_1cm_mm={one_cm:.1f}")
    return 0


if __name__ == "__main__":
    if "--child" in sys.argv:
        child()
    else:
        sys.exit(main())
