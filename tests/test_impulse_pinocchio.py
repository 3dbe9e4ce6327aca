"""The exact impulse model against an independent computation with Pinocchio.

Pinocchio builds the same robot (a planar root joint at the base CM, then one
revolute-z joint per link). The impulsive velocity jump is solved with
Pinocchio's own mass matrix (CRBA) and joint Jacobians, locked joints by a
KKT system; the reaction impulses then come from Pinocchio's recursive
Newton-Euler pass, which at zero velocity and with the velocity jump in
place of the acceleration and the impulse in place of the external force
gives in ``data.f[j]`` the spatial impulse that joint j transmits from its
parent into its subtree, in joint j's frame (the link frame: x along the
link, y normal) about the joint point. That is our ``N_local`` (force) and
``T`` (moment).

Velocity convention: Pinocchio's planar joint velocity is in its local frame,
ours is the inertial base CM velocity: v_pin = T v with
T = blkdiag(R(theta_b)^T, 1, I_n); generalized impulses map the same way
(T is orthogonal).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dynamics import Multibody
from impact_strategies import finite, robots, rot, states


def build(robot) -> pin.Model:
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    b = robot.base
    jid = model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "base")
    # Only I_zz enters planar motion; the other principal moments are placeholders.
    model.appendBodyToJoint(jid, pin.Inertia(b.mass, np.zeros(3), np.diag([1.0, 1.0, b.inertia])), pin.SE3.Identity())
    placement = np.array([b.mount[0], b.mount[1], 0.0])
    for i, link in enumerate(robot.links):
        jid = model.addJoint(jid, pin.JointModelRZ(), pin.SE3(np.eye(3), placement), f"joint{i + 1}")
        inertia = pin.Inertia(link.mass, np.array([link.cm, link.cm_offset, 0.0]), np.diag([1.0, 1.0, link.inertia]))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        placement = np.array([link.joint_distance, 0.0, 0.0])
    return model


def pin_impulse(robot, q, k, p_local, P, modes, dtau):
    """Velocity jump (our convention), reaction impulses (2 x n local), joint moments (n) and Pinocchio's tau."""
    model = build(robot)
    data = model.createData()
    qp = np.r_[q[:2], math.cos(q[2]), math.sin(q[2]), q[3:]]
    M = pin.crba(model, data, qp)
    M = np.triu(M) + np.triu(M, 1).T
    pin.computeJointJacobians(model, data, qp)
    jid = k + 1                                         # joint 0 is the universe, 1 the planar base
    J = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL)
    R = data.oMi[jid].rotation
    p3 = np.array([p_local[0], p_local[1], 0.0])
    J_point = R @ (J[:3] - pin.skew(p3) @ J[3:])       # inertial velocity of the impact point
    P3 = np.array([P[0], P[1], 0.0])
    G = J_point.T @ P3
    Rb = rot(q[2])
    for r, dof in enumerate(robot.actuated):            # actuator impulses, mapped to Pinocchio's velocities
        if dof >= 3 and modes[dof - 3] != "actuated":
            continue
        e = np.zeros(robot.nv)
        e[dof] = dtau[r]
        G += np.r_[Rb.T @ e[:2], e[2:]]
    locked = [3 + i for i, m in enumerate(modes) if m == "locked"]
    E = np.zeros((len(locked), robot.nv))
    for r, c in enumerate(locked):
        E[r, c] = 1.0
    kkt = np.block([[M, E.T], [E, np.zeros((len(locked), len(locked)))]])
    dv_pin = np.linalg.solve(kkt, np.r_[G, np.zeros(len(locked))])[:robot.nv]
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    P_local = R.T @ P3
    fext[jid] = pin.Force(P_local, np.cross(p3, P_local))
    tau = pin.rnea(model, data, qp, np.zeros(robot.nv), dv_pin, fext)
    N_local = np.array([data.f[i + 2].linear[:2] for i in range(robot.n)]).T
    T = np.array([data.f[i + 2].angular[2] for i in range(robot.n)])
    dv = np.r_[Rb @ dv_pin[:2], dv_pin[2:]]
    return dv, N_local, T, tau, np.array(data.f[1].linear), np.array(data.f[1].angular)


def compare(robot, q, v, k, p, P, joints, dtau):
    mb = Multibody(robot)
    out = mb.impact_analysis(k, joints)(q=q, v=v, p=p, P=P, dtau=dtau)
    applied = np.array(out["dtau_applied"]).ravel()
    if isinstance(joints, str):
        modes = ("actuated" if joints == "ic2" else joints,) * robot.n
    else:
        modes = tuple(joints)
    dv, N_local, T, tau, f_lin, f_ang = pin_impulse(robot, q, k, p, P, modes, applied)
    scale = 1.0 + np.abs(P).max() + np.abs(applied).max(initial=0.0)
    assert np.allclose(np.array(out["dv"]).ravel(), dv, atol=1e-9 * scale, rtol=0)
    assert np.allclose(np.array(out["N_local"]), N_local, atol=1e-9 * scale, rtol=0)
    assert np.allclose(np.array(out["T"]).ravel(), T, atol=1e-9 * scale, rtol=0)
    # Inertial reactions are the local ones rotated into the world by each link's absolute angle.
    N = np.array(out["N"])
    for i in range(robot.n):
        assert np.allclose(N[:, i], rot(q[2] + sum(q[3:4 + i])) @ N_local[:, i], atol=1e-9 * scale, rtol=0)
    # Joints that are free carry no moment; Pinocchio's tau is exactly the actuator (and brake) impulses:
    # an actuated joint's torque impulse, a locked joint's brake impulse (our lam), nothing at a free one.
    lam = np.array(out["lam"]).ravel()
    applied_at = dict(zip(robot.actuated, applied))
    for i, m in enumerate(modes):
        want = {"free": 0.0, "actuated": applied_at.get(3 + i, 0.0), "locked": lam[i]}[m]
        assert abs(tau[3 + i] - want) <= 1e-9 * (scale + abs(want)), (i, m, tau[3 + i], want)
        assert abs(T[i] - want) <= 1e-9 * (scale + abs(want)), (i, m, T[i], want)
    # The planar root transmits nothing beyond the base actuators: the whole robot's momentum jump is the impulse.
    if robot.base.actuation == "free":
        assert np.abs(np.r_[f_lin, f_ang]).max() <= 1e-9 * scale
    return out


@pytest.mark.parametrize("joints", ["free", "locked", "ic2", ("locked", "free"), ("free", "actuated")])
@pytest.mark.parametrize("at,angle_deg", [(0.25, 90.0), (0.7167, 60.0), (1.0, 120.0), (0.5, 10.0)])
def test_table1_reactions_match_pinocchio(table1, joints, at, angle_deg):
    q = np.array([0.4, -0.3, math.radians(20), math.radians(-90), math.radians(90)])
    v = np.array([0.01, -0.02, 0.03, 0.1, -0.2])
    theta = q[2] + q[3] + q[4]
    P = 6.0 * (rot(theta + math.radians(angle_deg)) @ [1.0, 0.0])
    compare(table1, q, v, 2, np.array([at, 0.0]), P, joints, np.array([0.0, 0.0, 1.5]))


@pytest.mark.parametrize("k", [1, 2])
def test_table1_impact_on_the_inboard_link_matches_pinocchio(table1, k):
    q = np.array([0.0, 0.0, 0.0, math.radians(-60), math.radians(75)])
    compare(table1, q, np.zeros(5), k, np.array([0.6, 0.02]), np.array([1.0, 3.0]), "free", np.zeros(3))


@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_random_chains_match_pinocchio(data):
    robot = data.draw(robots())
    q, v = data.draw(states(robot))
    k = data.draw(st.integers(1, robot.n))
    link = robot.links[k - 1]
    p = np.array([data.draw(st.floats(0, 1, **finite)) * link.length, data.draw(st.floats(-0.2, 0.2, **finite))])
    P = np.array([data.draw(st.floats(-20, 20, **finite)) for _ in range(2)])
    dtau = np.array([data.draw(st.floats(-3, 3, **finite)) for _ in robot.actuated])
    if k == robot.n and robot.base.actuation != "free" and data.draw(st.booleans()):
        joints = "ic2"
    else:
        joints = tuple(data.draw(st.sampled_from(("free", "locked", "actuated"))) for _ in range(robot.n))
    compare(robot, q, v, k, p, P, joints, dtau)
