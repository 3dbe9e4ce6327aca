"""Joint reactions by a Newton-Euler backward pass.

The force that body i-1 sends through joint i into link i is what the
outboard sub-chain {i..n} needs beyond the external forces acting on it:

    N_i = sum_{k >= i} (m_k a_k - F_k)

and the moment it sends about the joint point J_i,

    T_i = sum_{k >= i} [I_k alpha_k + (c_k - J_i) x m_k a_k] - [M_k + (o_k - J_i) x F_k].

For a revolute joint T_i is what the motor (and friction) supplies: the
bearing carries N_i only. The same pass works on impulses: replace the
accelerations by velocity jumps and the forces by impulses.
"""

from __future__ import annotations

import casadi as ca

from .kinematics import body_angles, body_origins, cm_positions, cross2, rot
from .robot import Robot


def backward_pass(robot: Robot, q, a_cm: list, alpha: list, w_ext):
    """Reaction forces and moments at every joint.

    Parameters
    ----------
    a_cm : list of 2-vectors
        CM acceleration (or velocity jump) of each body 0..n, inertial.
    alpha : list of scalars
        Angular acceleration (or angular-velocity jump) of each body.
    w_ext : (3, n+1) expression
        External wrench (or wrench impulse) on each body at its frame origin.

    Returns
    -------
    N : (2, n) inertial reaction force on link i from body i-1
    N_local : (2, n) the same in link i's frame (x along the link, y normal)
    T : (1, n) moment about joint i carried by joint i
    """
    masses = [robot.base.mass] + [l.mass for l in robot.links]
    inertias = [robot.base.inertia] + [l.inertia for l in robot.links]
    origins = body_origins(robot, q)
    cms = cm_positions(robot, q)
    angles = body_angles(robot, q)
    Ns, Nl, Ts = [], [], []
    for i in range(1, robot.n + 1):
        J = origins[i]
        N = 0
        T = 0
        for k in range(i, robot.n + 1):
            F = w_ext[0:2, k]
            N = N + masses[k] * a_cm[k] - F
            T = T + inertias[k] * alpha[k] + cross2(cms[k] - J, masses[k] * a_cm[k]) \
                - w_ext[2, k] - cross2(origins[k] - J, F)
        Ns.append(N)
        Nl.append(rot(angles[i]).T @ N)
        Ts.append(T)
    return ca.horzcat(*Ns), ca.horzcat(*Nl), ca.horzcat(*Ts)
