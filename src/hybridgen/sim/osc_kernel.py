"""robosuite's OSC_POSE torque law for one physics substep, as one compiled numba call.

``OperationalSpaceController.run_controller`` spends most of its time in ~30 small numpy calls
around three numba kernels (``orientation_error``, ``opspace_matrices``, ``nullspace_torques``).
:func:`osc_substep` does the same arithmetic inside numba and calls robosuite's own compiled
kernels, so one substep is one Python call. It is bit for bit robosuite's because

* the elementwise steps are single IEEE operations (numba compiles without fast-math: no
  reassociation, no fused multiply-add), in robosuite's order;
* the matrix-vector products are BLAS ``dgemv`` calls on the same shapes and layouts as
  robosuite's ``np.dot`` (numba's BLAS, scipy's OpenBLAS, gives the same bits as numpy's for these
  shapes; ``tests/sim/test_fast_osc.py`` compares whole trajectories on the machine it runs on and
  ``bench/generation.py`` reports ``fast_identical``);
* robosuite's kernels see the layouts robosuite gives them: C-ordered Jacobians and an F-ordered
  arm mass matrix (``M[idx, :][:, idx]``). Another layout is another compiled specialization and
  another BLAS call, with other rounding.

numba caches the compiled kernel beside this file (a first run on a machine compiles it: seconds).
The cache does not notice a change in robosuite's kernels; robosuite is pinned (1.5.2), and after an
upgrade of it, delete ``__pycache__/osc_kernel.*``.

One shortcut: robosuite subtracts the base-centre site's velocity from the grip site's. Callers use
this kernel only for a fixed base, whose Jacobian is zero, so that velocity is a zero vector and is
left out (only the sign of a zero could differ; nothing downstream divides by it).
"""

from __future__ import annotations

import numba
import numpy as np
from robosuite.utils.control_utils import nullspace_torques, opspace_matrices, orientation_error


@numba.njit(cache=True)
def osc_substep(jacp, jacr, mass_full, qpos, qvel, qfrc_bias, ref_pos, ref_ori, qpos_idx, qvel_idx,  # noqa: ANN001, ANN201, PLR0913
                goal_pos, goal_ori, kp, kd, initial_joint, lo, hi, act_idx, ctrl, j_full, j_pos, j_ori, mass):
    """Arm torques of robosuite's OSC (fixed impedance, uncoupled), clipped into ``ctrl[act_idx]``.

    ``jacp`` / ``jacr`` (3, nv) and ``mass_full`` (nv, nv) are MuJoCo's grip-site Jacobians and
    full mass matrix after ``mj_step1``; ``ref_pos`` (3,) / ``ref_ori`` (3, 3) the grip site's
    pose; ``goal_*`` the world goal; ``j_full`` (6, n), ``j_pos`` / ``j_ori`` (3, n) and ``mass``
    (n, n, Fortran order) are scratch buffers in robosuite's layouts.
    """
    n = qvel_idx.shape[0]
    for c in range(n):
        for r in range(3):
            j_pos[r, c] = jacp[r, qvel_idx[c]]
            j_ori[r, c] = jacr[r, qvel_idx[c]]
            j_full[r, c] = j_pos[r, c]
            j_full[r + 3, c] = j_ori[r, c]
        for r in range(n):
            mass[r, c] = mass_full[qvel_idx[r], qvel_idx[c]]

    ori_error = orientation_error(goal_ori, ref_ori)
    vel_pos_error = -np.dot(jacp, qvel)
    vel_ori_error = -np.dot(jacr, qvel)
    desired_force = np.multiply(goal_pos - ref_pos, kp[0:3]) + np.multiply(vel_pos_error, kd[0:3])
    desired_torque = np.multiply(ori_error, kp[3:6]) + np.multiply(vel_ori_error, kd[3:6])

    _, lambda_pos, lambda_ori, nullspace = opspace_matrices(mass, j_full, j_pos, j_ori)
    wrench = np.concatenate((np.dot(lambda_pos, desired_force), np.dot(lambda_ori, desired_torque)))
    torques = np.dot(j_full.T, wrench) + qfrc_bias[qvel_idx]
    torques += nullspace_torques(mass, nullspace, initial_joint, qpos[qpos_idx], qvel[qvel_idx])
    for k in range(n):  # np.clip's result for every non-NaN torque
        ctrl[act_idx[k]] = min(max(torques[k], lo[k]), hi[k])
