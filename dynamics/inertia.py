"""Mass matrix, velocity-product terms, momentum and kinetic energy.

M(q) = sum_k m_k Jv_k^T Jv_k + I_k Jw_k^T Jw_k, with Jv_k the CM Jacobian of
body k and Jw_k its (constant, planar) angular Jacobian. The Coriolis and
centrifugal vector is h(q, v) = sum_k m_k Jv_k^T (dJv_k/dt v): for a planar
chain the angular Jacobians are constant and a scalar inertia has no
gyroscopic term, so this is the whole of h.
"""

from __future__ import annotations

import casadi as ca

from .kinematics import angular_jacobian, cm_positions, cross2
from .robot import Robot


def _bodies(robot: Robot):
    masses = [robot.base.mass] + [l.mass for l in robot.links]
    inertias = [robot.base.inertia] + [l.inertia for l in robot.links]
    return masses, inertias


def cm_jacobians(robot: Robot, q) -> list:
    """CM Jacobian (2 x nv) of every body."""
    return [ca.jacobian(c, q) for c in cm_positions(robot, q)]


def mass_matrix(robot: Robot, q):
    """Joint-space inertia matrix M(q) (nv x nv)."""
    masses, inertias = _bodies(robot)
    M = ca.SX.zeros(robot.nv, robot.nv) if isinstance(q, ca.SX) else ca.MX.zeros(robot.nv, robot.nv)
    for k, Jv in enumerate(cm_jacobians(robot, q)):
        Jw = angular_jacobian(robot, k)
        M = M + masses[k] * (Jv.T @ Jv) + inertias[k] * (Jw.T @ Jw)
    return M


def nonlinear_effects(robot: Robot, q, v):
    """Coriolis/centrifugal generalized force h(q, v) (no gravity in orbit)."""
    masses, _ = _bodies(robot)
    Jvs = cm_jacobians(robot, q)
    h = 0
    for m, Jv in zip(masses, Jvs):
        h = h + m * (Jv.T @ ca.jtimes(Jv @ v, q, v))
    return h


def momentum(robot: Robot, q, v):
    """Linear momentum (2) and angular momentum about the inertial origin (1) of the whole system."""
    masses, inertias = _bodies(robot)
    cms = cm_positions(robot, q)
    p = 0
    L = 0
    for k, (m, I, c) in enumerate(zip(masses, inertias, cms)):
        vc = ca.jacobian(c, q) @ v
        w = angular_jacobian(robot, k) @ v
        p = p + m * vc
        L = L + I * w + m * cross2(c, vc)
    return p, L


def kinetic_energy(robot: Robot, q, v):
    """Kinetic energy, J, summed body by body (independent of M's assembly)."""
    masses, inertias = _bodies(robot)
    T = 0
    for k, (m, I, c) in enumerate(zip(masses, inertias, cm_positions(robot, q))):
        vc = ca.jacobian(c, q) @ v
        w = angular_jacobian(robot, k) @ v
        T = T + 0.5 * m * ca.dot(vc, vc) + 0.5 * I * w**2
    return T


def system_cm(robot: Robot, q):
    """Position of the whole system's CM (2)."""
    masses, _ = _bodies(robot)
    cms = cm_positions(robot, q)
    return sum(m * c for m, c in zip(masses, cms)) / sum(masses)
