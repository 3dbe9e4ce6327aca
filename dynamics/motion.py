"""Equations of motion: actuation, external wrenches, forward and inverse dynamics.

    M(q) vdot + h(q, v) = S^T tau + Q_ext,    Q_ext = sum_k J_k^T w_k

S (n_act x nv) selects the actuated generalized coordinates: the joints, plus
theta_b for a reaction-wheel base, plus x_b, y_b, theta_b for a thruster base.
w_k = [F_x, F_y, M_z] is an external wrench on body k, force applied at the
body's frame origin (base CM, or the link's joint) and moment about that
origin, inertial components.
"""

from __future__ import annotations

import casadi as ca

from .kinematics import angular_jacobian, body_origins
from .robot import Robot


def selection_matrix(robot: Robot) -> ca.DM:
    """S: tau (n_act) -> generalized force S^T tau (nv)."""
    S = ca.DM.zeros(len(robot.actuated), robot.nv)
    for r, c in enumerate(robot.actuated):
        S[r, c] = 1.0
    return S


def generalized_wrench_force(robot: Robot, q, w_ext):
    """Generalized force of body wrenches w_ext (3 x (n+1))."""
    Q = 0
    for k, o in enumerate(body_origins(robot, q)):
        Jo = ca.jacobian(o, q)
        Q = Q + Jo.T @ w_ext[0:2, k] + angular_jacobian(robot, k).T * w_ext[2, k]
    return Q


def ldl_factor(A):
    """Unrolled LDL^T of a symmetric positive definite matrix: (L as nested lists, D).

    Unrolled on SX so that the generated code is a short straight line with
    no pivoting or branching (M is always SPD).
    """
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    D = [None] * n
    for j in range(n):
        D[j] = A[j, j] - sum((L[j][k] ** 2 * D[k] for k in range(j)), 0)
        for i in range(j + 1, n):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)), 0)) / D[j]
    return L, D


def ldl_substitute(factor, b):
    """x with L D L^T x = b, for the factor of :func:`ldl_factor` (forward, diagonal, backward)."""
    L, D = factor
    n = len(D)
    y = [None] * n
    for i in range(n):
        y[i] = b[i] - sum((L[i][k] * y[k] for k in range(i)), 0)
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = y[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), 0)
    return ca.vertcat(*x)


def ldl_solve(A, b):
    """Solve A x = b for symmetric positive definite A by an unrolled LDL^T (:func:`ldl_factor`)."""
    return ldl_substitute(ldl_factor(A), b)
