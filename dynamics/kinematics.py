"""Planar forward kinematics and Jacobians of a free-floating serial chain.

Symbols: q = [x_b, y_b, theta_b, q_1 .. q_n] (base CM position and attitude in
the inertial frame, then relative joint angles), v = dq/dt. Body 0 is the
base, body i the i-th link. A body's frame origin is the base CM for body 0
and the link's own joint for a link; its x axis is the link axis.

Every function here takes CasADi SX (or MX) expressions and returns
expressions; the named ``casadi.Function`` objects are built in
:mod:`dynamics.multibody`. The robot's numbers may be floats (folded into the
graph) or SX symbols (:meth:`dynamics.robot.Robot.with_parameters`: the graph
is then a function of the robot parameter vector), so vectors of them are built
with ``vertcat``, never ``DM``.
"""

from __future__ import annotations

import casadi as ca

from .robot import Robot


def rot(theta):
    """2x2 rotation matrix of angle ``theta`` (rad)."""
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


def cross2(a, b):
    """z component of the cross product of two planar vectors."""
    return a[0] * b[1] - a[1] * b[0]


def body_angles(robot: Robot, q) -> list:
    """Absolute angle of every body: theta_0 = theta_b, theta_i = theta_{i-1} + q_i."""
    angles = [q[2]]
    for i in range(robot.n):
        angles.append(angles[-1] + q[3 + i])
    return angles


def body_origins(robot: Robot, q) -> list:
    """Frame origin of every body in the inertial frame (base CM, then joints 1..n)."""
    angles = body_angles(robot, q)
    origins = [q[0:2]]
    joint = q[0:2] + rot(angles[0]) @ ca.vertcat(*robot.base.mount)
    for i, link in enumerate(robot.links):
        origins.append(joint)
        joint = joint + rot(angles[i + 1]) @ ca.vertcat(link.joint_distance, 0.0)
    return origins


def body_point(robot: Robot, q, k: int, p_local):
    """Inertial position of the point ``p_local`` (body-k frame, m) of body k."""
    angles = body_angles(robot, q)
    return body_origins(robot, q)[k] + rot(angles[k]) @ p_local


def cm_local(robot: Robot, k: int):
    """CM of body k in its own frame (m): DM for a numeric robot, SX for a parametric one."""
    if k == 0:
        return ca.DM([0.0, 0.0])
    link = robot.links[k - 1]
    return ca.vertcat(link.cm, link.cm_offset)


def cm_positions(robot: Robot, q) -> list:
    """Inertial CM position of every body."""
    angles = body_angles(robot, q)
    origins = body_origins(robot, q)
    return [origins[k] + rot(angles[k]) @ cm_local(robot, k) for k in range(robot.n + 1)]


def tool_point(robot: Robot, q):
    """End of the last link's joint distance (the tool point), inertial frame."""
    last = robot.links[-1]
    return body_point(robot, q, robot.n, ca.vertcat(last.joint_distance, 0.0))


def point_jacobian(point, q):
    """Point Jacobian d point / d q (2 x nq); v_point = J v because v = dq/dt."""
    return ca.jacobian(point, q)


def angular_jacobian(robot: Robot, k: int) -> ca.DM:
    """Angular Jacobian of body k (1 x nv): omega_k = Jw v. Constant for a planar chain."""
    row = [0.0] * robot.nv
    row[2] = 1.0
    for i in range(k):
        row[3 + i] = 1.0
    return ca.DM(row).T
