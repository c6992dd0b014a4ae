"""Scripted Square expert on robosuite 1.4.1 (peer venv). Writes robomimic-format raw demos.

usage: python expert.py OUT.hdf5 NUM [SEED] [--probe]
"""
import json
import sys

import h5py
import numpy as np
import robosuite as suite
from robosuite.controllers import load_controller_config
import robosuite.utils.transform_utils as T


def yaw_of(quat_wxyz):
    w, x, y, z = quat_wxyz
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def rotz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


class Expert:
    def __init__(self, env, rng, noise=0.03, grasp_off=0.0):
        self.env, self.rng, self.noise, self.grasp_off = env, rng, noise, grasp_off

    def eef(self):
        sim = self.env.sim
        sid = self.env.robots[0].eef_site_id
        return np.array(sim.data.site_xpos[sid]), np.array(sim.data.site_xmat[sid]).reshape(3, 3)

    def nut(self):
        sim = self.env.sim
        bid = self.env.obj_body_id["SquareNut"]
        hid = sim.model.site_name2id("SquareNut_handle_site")
        return np.array(sim.data.body_xpos[bid]), np.array(sim.data.body_xquat[bid]), np.array(sim.data.site_xpos[hid])

    def peg(self):
        return np.array(self.env.sim.data.body_xpos[self.env.peg1_body_id])

    def act(self, pos_t, R_t, grip, gain=1.0):
        p, R = self.eef()
        a = np.zeros(7)
        a[:3] = np.clip((pos_t - p) / 0.05 * gain, -1, 1)
        err = T.quat2axisangle(T.mat2quat(R_t @ R.T))
        a[3:6] = np.clip(err / 0.5, -1, 1)
        a[:6] += self.rng.normal(0, self.noise, 6)
        a[:6] = np.clip(a[:6], -1, 1)
        a[6] = grip
        return a

    def run(self, record):
        env = self.env
        _, R0 = self.eef()
        npos, nq, hpos = self.nut()
        psi = yaw_of(nq)
        # gripper yaw candidates: psi + off (+pi); pick the smaller rotation
        th = wrap(psi + self.grasp_off)
        if abs(wrap(th + np.pi)) < abs(th):
            th = wrap(th + np.pi)
        Rg = rotz(th) @ R0
        dz = self.rng.uniform(0.0, 0.004)
        plan = []
        h_above = self.rng.uniform(0.08, 0.12)

        def go(target_fn, R_fn, grip, n, tol=None, gain=1.0):
            for _ in range(n):
                a = self.act(target_fn(), R_fn(), grip, gain)
                record(a)
                if tol is not None and np.linalg.norm(target_fn() - self.eef()[0]) < tol:
                    break

        hp = lambda: self.nut()[2]
        go(lambda: hp() + np.array([0, 0, h_above]), lambda: Rg, -1, 80, tol=0.01)
        go(lambda: hp() + np.array([0, 0, h_above]), lambda: Rg, -1, 10)
        go(lambda: hp() + np.array([0, 0, -0.005 + dz]), lambda: Rg, -1, 60, tol=0.004, gain=0.7)
        go(lambda: hp() + np.array([0, 0, -0.005 + dz]), lambda: Rg, -1, 5)
        hold = self.eef()[0]
        go(lambda: hold, lambda: Rg, 1, 12)
        lift = hold + np.array([0, 0, 0.15])
        go(lambda: lift, lambda: Rg, 1, 50, tol=0.01)
        # rotate so the nut's yaw aligns with the peg's (mod pi/2)
        psi_n = yaw_of(self.nut()[1])
        d = wrap(psi_n)
        d = d - np.round(d / (np.pi / 2)) * (np.pi / 2)
        Rc = rotz(-d) @ self.eef()[1]
        peg = self.peg()
        carry_z = peg[2] + 0.16

        def over_peg(z):
            def f():
                p = self.eef()[0]
                n = self.nut()[0]
                t = p + np.array([peg[0] - n[0], peg[1] - n[1], 0.0])
                t[2] = z
                return t
            return f

        go(over_peg(carry_z), lambda: Rc, 1, 120, tol=0.006)
        go(over_peg(carry_z), lambda: Rc, 1, 15)
        table_z = env.table_offset[2]
        go(over_peg(table_z + 0.10), lambda: Rc, 1, 40, tol=0.005, gain=0.6)
        go(over_peg(table_z + 0.10), lambda: Rc, 1, 10, gain=0.6)
        p = self.eef()[0]
        go(lambda: np.array([p[0], p[1], p[2] - 0.05]), lambda: Rc, 1, 20, gain=0.5)
        p = self.eef()[0]
        go(lambda: p, lambda: Rc, -1, 10)
        go(lambda: p + np.array([0, 0, 0.08]), lambda: Rc, -1, 20)


def make_env(horizon=500):
    cc = load_controller_config(default_controller="OSC_POSE")
    kw = dict(
        has_renderer=False, has_offscreen_renderer=False, ignore_done=True, use_object_obs=True,
        use_camera_obs=False, control_freq=20, controller_configs=cc, robots=["Panda"],
        camera_depths=False, camera_heights=84, camera_widths=84, reward_shaping=False,
        camera_names=[],
    )
    env = suite.make("NutAssemblySquare", horizon=horizon, **kw)
    meta = dict(env_name="NutAssemblySquare", env_version=suite.__version__, type=1, env_kwargs=dict(kw, horizon=horizon))
    return env, meta


def main():
    out, num = sys.argv[1], int(sys.argv[2])
    seed = int(sys.argv[3]) if len(sys.argv) > 3 and not sys.argv[3].startswith("--") else 0
    grasp_off = float([a for a in sys.argv if a.startswith("--off=")][0][6:]) if any(a.startswith("--off=") for a in sys.argv) else 0.0
    np.random.seed(seed)
    rng = np.random.default_rng(seed)
    env, meta = make_env()
    demos, tries = [], 0
    while len(demos) < num and tries < num * 4:
        tries += 1
        env.reset()
        xml = env.sim.model.get_xml()
        states, actions = [], []

        def record(a):
            states.append(np.array(env.sim.get_state().flatten()))
            actions.append(np.array(a))
            env.step(a)

        Expert(env, rng, grasp_off=grasp_off).run(record)
        ok = bool(env._check_success())
        print(f"try {tries}: len {len(actions)} success {ok}", flush=True)
        if ok:
            demos.append((xml, np.array(states), np.array(actions)))
    with h5py.File(out, "w") as f:
        g = f.create_group("data")
        total = 0
        for i, (xml, s, a) in enumerate(demos):
            d = g.create_group(f"demo_{i}")
            d.attrs["model_file"] = xml
            d.attrs["num_samples"] = len(a)
            d.create_dataset("states", data=s)
            d.create_dataset("actions", data=a)
            r = np.zeros(len(a)); r[-1] = 1
            d.create_dataset("rewards", data=r)
            d.create_dataset("dones", data=r.astype(np.int64))
            total += len(a)
        g.attrs["total"] = total
        g.attrs["env_args"] = json.dumps(meta, indent=4)
    print(f"{len(demos)}/{tries} successful, wrote {out}")


if __name__ == "__main__":
    main()
