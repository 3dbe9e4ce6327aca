"""Recursive spatial dynamics of a free-floating chain, on CasADi expressions.

Body coordinates throughout (Featherstone; Pinocchio's local-frame algorithms):
each body's velocity, acceleration and force are 6-vectors in its own frame.

- Kinematics: pose of body i in its parent = joint placement * rotation q_i about the axis.
- RNEA (inverse dynamics): forward pass of velocities and accelerations, backward pass of the
  forces each joint transmits into its subtree; projected on the joint motion subspaces they
  are the generalized forces, and they ARE the joint reaction wrenches (Pinocchio's ``data.f``).
- CRBA: composite inertias give the mass matrix column by column.
- ABA: articulated inertias; a revolute joint's D_i is a scalar, so the only matrix solve is
  the base's 6x6 articulated inertia (an unrolled LDL^T, no pivoting).

The robot's numbers may be floats or SX symbols (:meth:`SpatialRobot.with_parameters`).
"""

from __future__ import annotations

import casadi as ca

from ..motion import ldl_solve, ldl_substitute
from .algebra import (Inertia, axis_angle, compose, force_act, force_cross, mat3, motion_cross, motion_inv,
                      quat_matrix, rpy_matrix, skew, vec3)
from .model import SpatialRobot


def placements(robot: SpatialRobot) -> list:
    """Pose of joint i's frame in its parent body's frame, i = 1..n (base mount, then each link's next)."""
    out = [(rpy_matrix(robot.base.mount_rpy), vec3(robot.base.mount_xyz))]
    for l in robot.links[:-1]:
        out.append((rpy_matrix(l.next_rpy), vec3(l.next_xyz)))
    return out


def tool_frame(robot: SpatialRobot):
    """Pose of the tool frame in the last link's frame."""
    l = robot.links[-1]
    return rpy_matrix(l.next_rpy), vec3(l.next_xyz)


def inertias(robot: SpatialRobot) -> list:
    """Spatial inertias of bodies 0..n, each in its own frame."""
    b = robot.base
    out = [Inertia(b.mass, vec3(b.cm), mat3(b.inertia))]
    out += [Inertia(l.mass, vec3(l.cm), mat3(l.inertia)) for l in robot.links]
    return out


def axes(robot: SpatialRobot) -> list:
    return [vec3(l.axis) for l in robot.links]


class Kinematics:
    """Poses of every body for one configuration q (expressions).

    Attributes
    ----------
    local : list of (R, p)
        Pose of body i in body i-1 (body 0: in the inertial frame).
    world : list of (R, p)
        Pose of body i in the inertial frame.
    """

    def __init__(self, robot: SpatialRobot, q):
        self.robot = robot
        n = robot.n
        self.axes = axes(robot)
        base = (quat_matrix(q[3:7]), q[0:3])
        self.local = [base]
        for i, (Rp, pp) in enumerate(placements(robot)):
            qi = q[7 + i]
            self.local.append((Rp @ axis_angle(self.axes[i], ca.cos(qi), ca.sin(qi)), pp))
        self.world = [base]
        for i in range(1, n + 1):
            self.world.append(compose(self.world[-1], self.local[i]))

    def point(self, k: int, p_local):
        """Inertial position of the point p_local of body k."""
        R, o = self.world[k]
        return o + R @ p_local

    def cm(self, k: int, inertia: Inertia):
        return self.point(k, inertia.c)

    def world_axis(self, i: int):
        """Axis of joint i (1..n) in the inertial frame."""
        return self.world[i][0] @ self.axes[i - 1]

    def point_jacobian(self, k: int, r):
        """Linear (3 x nv) and angular (3 x nv) Jacobians of the inertial point r fixed to body k:
        its velocity is J v, body k's angular velocity Jw v (inertial components)."""
        n = self.robot.n
        R0, p0 = self.world[0]
        J = [R0, -skew(r - p0) @ R0]
        Jw = [ca.SX.zeros(3, 3), R0]
        for i in range(1, n + 1):
            if i <= k:
                a = self.world_axis(i)
                J.append(ca.cross(a, r - self.world[i][1]))
                Jw.append(a)
            else:
                J.append(ca.SX.zeros(3, 1))
                Jw.append(ca.SX.zeros(3, 1))
        return ca.horzcat(*J), ca.horzcat(*Jw)


def _joint_motion(a):
    """Motion subspace of a revolute joint about the unit axis a through the frame origin."""
    return ca.vertcat(ca.SX.zeros(3, 1), a)


def external_local(kin: Kinematics, w_ext, k: int):
    """Body-k frame force of the inertial wrench w_ext[:, k] (force at body k's frame origin,
    moment about it)."""
    R = kin.world[k][0]
    return ca.vertcat(R.T @ w_ext[0:3, k], R.T @ w_ext[3:6, k])


def rnea(robot: SpatialRobot, kin: Kinematics, v, vdot, w_ext=None):
    """Recursive Newton-Euler: generalized forces (nv) and the wrench f_i (body-i frame, about
    joint i) that body i-1 sends into the subtree i..n, for i = 0..n (f_0: the base's whole
    generalized force)."""
    n = robot.n
    I = inertias(robot)
    vel = [v[0:6]]
    acc = [vdot[0:6]]
    for i in range(1, n + 1):
        S = _joint_motion(kin.axes[i - 1])
        vi = motion_inv(kin.local[i], vel[i - 1]) + S * v[5 + i]
        ai = motion_inv(kin.local[i], acc[i - 1]) + S * vdot[5 + i] + motion_cross(vi, S * v[5 + i])
        vel.append(vi)
        acc.append(ai)
    f = []
    for k in range(n + 1):
        fk = I[k].apply(acc[k]) + force_cross(vel[k], I[k].apply(vel[k]))
        if w_ext is not None:
            fk = fk - external_local(kin, w_ext, k)
        f.append(fk)
    for i in range(n, 0, -1):
        f[i - 1] = f[i - 1] + force_act(kin.local[i], f[i])
    tau = [f[0]] + [ca.dot(kin.axes[i - 1], f[i][3:6]) for i in range(1, n + 1)]
    return ca.vertcat(*tau), f


def _sym3(A):
    """The symmetric part of a 3x3 expression, built from its upper triangle (fewer operations
    downstream than carrying both halves)."""
    return ca.vertcat(ca.horzcat(A[0, 0], A[0, 1], A[0, 2]), ca.horzcat(A[0, 1], A[1, 1], A[1, 2]),
                      ca.horzcat(A[0, 2], A[1, 2], A[2, 2]))


def crba(robot: SpatialRobot, kin: Kinematics):
    """Mass matrix (nv x nv) by composite rigid bodies.

    A composite of rigid bodies is itself a rigid-body inertia, so it is carried as
    (m, h = m c, I_O about the frame origin) and moved to the parent frame in closed form:
    h' = R h + m p, I_O' = R I_O R^T - m [p]^2 - [p][R h] - [R h][p] (10 numbers, not 6x6).
    """
    n, nv = robot.n, robot.nv
    comp = []
    for I in inertias(robot):
        C = skew(I.c)
        comp.append([I.m, I.m * I.c, _sym3(I.Ic - I.m * (C @ C))])
    for i in range(n, 0, -1):
        R, p = kin.local[i]
        m, h, IO = comp[i]
        Rh = R @ h
        P, H = skew(p), skew(Rh)
        IOp = _sym3(R @ IO @ R.T - m * (P @ P) - P @ H - H @ P)
        mp, hp, IOpar = comp[i - 1]
        comp[i - 1] = [mp + m, hp + Rh + m * p, IOpar + IOp]
    M = ca.SX.zeros(nv, nv)
    m0, h0, I0 = comp[0]
    H0 = skew(h0)
    M[0:6, 0:6] = ca.vertcat(ca.horzcat(m0 * ca.SX.eye(3), -H0), ca.horzcat(H0, I0))
    for i in range(1, n + 1):
        a = kin.axes[i - 1]
        m, h, IO = comp[i]
        F = ca.vertcat(ca.cross(a, h), IO @ a)
        M[5 + i, 5 + i] = ca.dot(a, F[3:6])
        for j in range(i, 0, -1):
            F = force_act(kin.local[j], F)
            if j > 1:
                M[4 + j, 5 + i] = M[5 + i, 4 + j] = ca.dot(kin.axes[j - 2], F[3:6])
        M[0:6, 5 + i] = F
        M[5 + i, 0:6] = F.T
    return M


def _blocks(I: Inertia):
    """(A, B, C) blocks of a rigid body's 6x6 inertia [[A, B], [B^T, C]] ([linear; angular])."""
    Cc = skew(I.c)
    return [I.m * ca.SX.eye(3), -I.m * Cc, _sym3(I.Ic - I.m * (Cc @ Cc))]


def _blocks_to_parent(pose, blocks):
    """X^T [[A, B], [B^T, C]] X for the motion transform X of ``pose``, block by block:
    A' = R A R^T, B' = R B R^T, C' = R C R^T; then [[A', B' - A'[p]], [., C' + [p](B' - A'[p]) - B'^T [p]]]."""
    R, p = pose
    A, B, C = blocks
    Ap, Bp, Cp = _sym3(R @ A @ R.T), R @ B @ R.T, _sym3(R @ C @ R.T)
    P = skew(p)
    TR = Bp - Ap @ P
    return [Ap, TR, _sym3(Cp + P @ TR - Bp.T @ P)]


def _blocks_apply(blocks, m):
    A, B, C = blocks
    return ca.vertcat(A @ m[0:3] + B @ m[3:6], B.T @ m[0:3] + C @ m[3:6])


def aba(robot: SpatialRobot, kin: Kinematics, v, Q, w_ext=None):
    """Forward dynamics vdot (nv) for the generalized force Q (nv) and external wrenches.

    Articulated inertias are carried as their three 3x3 blocks and moved to the parent in
    closed form (:func:`_blocks_to_parent`); a revolute joint's D_i is a scalar.
    """
    n = robot.n
    I = inertias(robot)
    S = [None] + [_joint_motion(kin.axes[i - 1]) for i in range(1, n + 1)]
    vel = [v[0:6]]
    c = [None]
    for i in range(1, n + 1):
        vi = motion_inv(kin.local[i], vel[i - 1]) + S[i] * v[5 + i]
        vel.append(vi)
        c.append(motion_cross(vi, S[i] * v[5 + i]))
    IA = [_blocks(Ik) for Ik in I]
    pA = [force_cross(vel[k], I[k].apply(vel[k])) for k in range(n + 1)]
    if w_ext is not None:
        pA = [pA[k] - external_local(kin, w_ext, k) for k in range(n + 1)]
    pA[0] = pA[0] - Q[0:6]
    U, D, u = [None] * (n + 1), [None] * (n + 1), [None] * (n + 1)
    for i in range(n, 0, -1):
        a = kin.axes[i - 1]
        A, B, C = IA[i]
        U[i] = ca.vertcat(B @ a, C @ a)
        D[i] = ca.dot(a, U[i][3:6])
        u[i] = Q[5 + i] - ca.dot(a, pA[i][3:6])
        Ul, Ua = U[i][0:3], U[i][3:6]
        Ia = [_sym3(A - (Ul @ Ul.T) / D[i]), B - (Ul @ Ua.T) / D[i], _sym3(C - (Ua @ Ua.T) / D[i])]
        pa = pA[i] + _blocks_apply(Ia, c[i]) + U[i] * (u[i] / D[i])
        Pb = _blocks_to_parent(kin.local[i], Ia)
        IA[i - 1] = [IA[i - 1][k] + Pb[k] for k in range(3)]
        pA[i - 1] = pA[i - 1] + force_act(kin.local[i], pa)
    A0, B0, C0 = IA[0]
    acc = [ldl_solve(ca.vertcat(ca.horzcat(A0, B0), ca.horzcat(B0.T, C0)), -pA[0])]
    qdd = []
    for i in range(1, n + 1):
        ai = motion_inv(kin.local[i], acc[i - 1]) + c[i]
        qi = (u[i] - ca.dot(U[i], ai)) / D[i]
        acc.append(ai + S[i] * qi)
        qdd.append(qi)
    return ca.vertcat(acc[0], *qdd)


def body_velocities(robot: SpatialRobot, kin: Kinematics, v) -> list:
    """Spatial velocity of every body in its own frame."""
    vel = [v[0:6]]
    for i in range(1, robot.n + 1):
        vel.append(motion_inv(kin.local[i], vel[i - 1]) + _joint_motion(kin.axes[i - 1]) * v[5 + i])
    return vel


def momentum(robot: SpatialRobot, kin: Kinematics, v):
    """Linear momentum and angular momentum about the inertial origin, inertial axes."""
    p = 0
    L = 0
    for k, (Ik, vk) in enumerate(zip(inertias(robot), body_velocities(robot, kin, v))):
        R, o = kin.world[k]
        h = Ik.apply(vk)  # about body k's origin, body axes
        pk = R @ h[0:3]
        p = p + pk
        L = L + R @ h[3:6] + ca.cross(o, pk)
    return p, L


def kinetic_energy(robot: SpatialRobot, kin: Kinematics, v):
    """Sum over bodies of 1/2 m |v_cm|^2 + 1/2 w^T Ic w."""
    T = 0
    for Ik, vk in zip(inertias(robot), body_velocities(robot, kin, v)):
        w = vk[3:6]
        vc = vk[0:3] + ca.cross(w, Ik.c)
        T = T + 0.5 * Ik.m * ca.dot(vc, vc) + 0.5 * ca.dot(w, Ik.Ic @ w)
    return T


def system_cm(robot: SpatialRobot, kin: Kinematics):
    I = inertias(robot)
    total = sum(Ik.m for Ik in I)
    return sum(Ik.m * kin.cm(k, Ik) for k, Ik in enumerate(I)) / total


def configuration_rate(q, v):
    """dq/dt for q = [r, quaternion (x, y, z, w), joints] and body-axes base velocities."""
    R = quat_matrix(q[3:7])
    x, y, z, w = q[3], q[4], q[5], q[6]
    wx, wy, wz = v[3], v[4], v[5]
    # d quat / dt = 1/2 quat (x) [omega, 0], omega in body axes
    dquat = 0.5 * ca.vertcat(w * wx + y * wz - z * wy, w * wy + z * wx - x * wz, w * wz + x * wy - y * wx,
                             -(x * wx + y * wy + z * wz))
    return ca.vertcat(R @ v[0:3], dquat, v[6:])


def ldl_solve_columns(factor, B):
    """Solve A X = B column by column with the factor of :func:`dynamics.motion.ldl_factor`."""
    return ca.horzcat(*[ldl_substitute(factor, B[:, c]) for c in range(B.shape[1])])
