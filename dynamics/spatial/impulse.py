"""The exact impulsive impact on a link of a free-floating spatial chain (physics notes, 3-D).

The configuration is frozen and the velocities jump:

    M dv = J_C^T P + S^T dtau (+ E^T lam),   E dv = 0 for the locked joints,

J_C the linear point Jacobian of the impact point C (inertial axes). Joint modes:
``free`` (no torque impulse), ``actuated`` (the given dtau entry is applied) or
``locked`` (the joint rate does not jump; lam is the brake impulse). Base actuators
(reaction wheels, thrusters) apply their dtau entries. The reaction impulse at
joint i is the 6-D wrench body i-1 sends into links i..n, obtained by the RNEA on
the impulses (zero velocity, accelerations replaced by dv, the impulse as the
external wrench): F_i = sum_{k>=i} m_k dv_ck - P and
N_i = sum_{k>=i} [I_k dw_k + (r_ck - r_ji) x m_k dv_ck] - (r_C - r_ji) x P.
"""

from __future__ import annotations

import casadi as ca

from ..motion import ldl_solve
from . import dynamics as _dy

JOINT_MODES = ("free", "locked", "actuated")


def impact_response(robot, kin, v, k: int, p, P, dtau, modes) -> dict:
    """Expressions of the impact of the impulse P (inertial, N s) at the point p (body-k frame, m).

    Returns a dict: dv, N, N_local, T, T_local (3 x n reaction impulses), lam (one per joint:
    the brake impulse of a locked joint, 0 otherwise), T_before, T_after (J), dp, dL (momentum
    jumps; L about the inertial origin), dv_base_world (base origin velocity and angular velocity
    jumps, inertial axes), point (inertial impact point).
    """
    n, nv = robot.n, robot.nv
    M = _dy.crba(robot, kin)
    C = kin.point(k, p)
    J, _ = kin.point_jacobian(k, C)
    act = list(robot.actuated)
    applied = ca.SX.zeros(nv)
    for r, d in enumerate(act):
        if d < 6 or modes[d - 6] == "actuated":
            applied[d] = dtau[r]
    rhs = J.T @ P + applied
    free = [d for d in range(nv) if d < 6 or modes[d - 6] != "locked"]
    Mff = M[free, free]
    dv_f = ldl_solve(Mff, rhs[free])
    dv = ca.SX.zeros(nv)
    for i, d in enumerate(free):
        dv[d] = dv_f[i]
    lam_all = M @ dv - rhs  # the brake impulses at the locked rows, zero elsewhere
    lam = ca.vertcat(*[lam_all[6 + i] if modes[i] == "locked" else 0 for i in range(n)])
    w = ca.SX.zeros(6, n + 1)
    w[0:3, k] = P
    w[3:6, k] = ca.cross(C - kin.world[k][1], P)
    _, f = _dy.rnea(robot, kin, ca.SX.zeros(nv), dv, w)
    N, Nl, T, Tl = [], [], [], []
    for i in range(1, n + 1):
        R = kin.world[i][0]
        Nl.append(f[i][0:3])
        Tl.append(f[i][3:6])
        N.append(R @ f[i][0:3])
        T.append(R @ f[i][3:6])
    v1 = v + dv
    p0, L0 = _dy.momentum(robot, kin, v)
    p1, L1 = _dy.momentum(robot, kin, v1)
    R0 = kin.world[0][0]
    return {"dv": dv, "N": ca.horzcat(*N), "N_local": ca.horzcat(*Nl), "T": ca.horzcat(*T),
            "T_local": ca.horzcat(*Tl), "lam": lam,
            "T_before": _dy.kinetic_energy(robot, kin, v), "T_after": _dy.kinetic_energy(robot, kin, v1),
            "dp": p1 - p0, "dL": L1 - L0, "dv_base_world": ca.vertcat(R0 @ dv[0:3], R0 @ dv[3:6]), "point": C}


IMPACT_OUTPUTS = ("dv", "N", "N_local", "T", "T_local", "lam", "T_before", "T_after", "dp", "dL",
                  "dv_base_world", "point")
