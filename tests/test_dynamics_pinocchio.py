"""Cross-check of the CasADi planar dynamics against Pinocchio.

The same robot is built a second time as a Pinocchio model: a
``JointModelPlanar`` root whose frame sits at the base CM, then one revolute
joint about z per link (``JointModelRZ`` or ``JointModelRevoluteUnaligned``
with axis z). Pinocchio's planar joint has q = [x, y, cos th, sin th] and a
velocity v = [vx, vy, omega] in the joint's LOCAL frame, while our base
velocity is the inertial velocity of the base CM, so the two velocity vectors
differ by the map written once below (:func:`pin_velocity_map`).

Derivation (v our velocity, v_p Pinocchio's, R = R(theta_b)):

    v_p = T v,   T = blkdiag(R^T, 1, I_n),   a_p = dv_p/dt = T vdot + Tdot v

Kinetic energy 1/2 v_p^T M_p v_p = 1/2 v^T (T^T M_p T) v, so M = T^T M_p T.
Generalized forces are dual to the velocities (the power Q^T v = Q_p^T v_p),
so Q = T^T Q_p, and projecting M_p a_p + h_p = Q_p with T^T gives

    T^T M_p T vdot + T^T (M_p Tdot v + h_p) = Q   ->   h = T^T (M_p Tdot v + h_p)

and forward dynamics vdot = T^-1 (a_p - Tdot v). T is orthogonal, so the
actuator forces map as Q_p = T^-T Q = T Q.

External wrenches: Pinocchio's ``fext[j]`` is a spatial force on joint j's
body in that joint's LOCAL frame, about the joint origin. Ours is inertial
[Fx, Fy, Mz] at the body's frame origin, which is the same point (base CM for
the planar joint, the link's own joint for a link), so only the force rotates.
A force at a point of a link is built independently on each side (ours from
the inertial lever arm, Pinocchio's from the local point).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dynamics import Multibody

from dynamics_strategies import fin, robots

TOL = 1e-9


# --------------------------------------------------------------------- model
def pin_model(robot, revolute: str = "RZ") -> pin.Model:
    """Pinocchio model of a planar ``robot`` (gravity zero, planar joint frame at the base CM).

    Parameters
    ----------
    robot : dynamics.Robot
    revolute : {"RZ", "unaligned"}
        Which Pinocchio joint type models the revolute joints (both about z).
    """
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    b = robot.base
    # The x/y principal inertias never enter planar motion; give them plausible values only.
    parent = model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(parent, pin.Inertia(b.mass, np.zeros(3), np.diag([b.inertia] * 3)), pin.SE3.Identity())
    place = np.array([b.mount[0], b.mount[1], 0.0])
    for i, link in enumerate(robot.links):
        joint = pin.JointModelRZ() if revolute == "RZ" else pin.JointModelRevoluteUnaligned(np.array([0.0, 0.0, 1.0]))
        parent = model.addJoint(parent, joint, pin.SE3(np.eye(3), place), f"joint{i + 1}")
        lever = np.array([link.cm, link.cm_offset, 0.0])
        model.appendBodyToJoint(parent, pin.Inertia(link.mass, lever, np.diag([link.inertia] * 3)), pin.SE3.Identity())
        place = np.array([link.joint_distance, 0.0, 0.0])
    return model


def rot2(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def pin_configuration(q: np.ndarray) -> np.ndarray:
    """Our q = [x, y, th, q_1..q_n] -> Pinocchio's [x, y, cos th, sin th, q_1..q_n]."""
    return np.r_[q[:2], np.cos(q[2]), np.sin(q[2]), q[3:]]


def pin_velocity_map(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """T(q) and dT/dt with v_pin = T v (our inertial base CM velocity -> planar-joint local velocity).

    T = blkdiag(R(th)^T, 1, I_n); dT/dt = blkdiag(omega dR^T/dth, 0, 0) with omega = v[2].
    """
    th, om = q[2], v[2]
    T = np.eye(len(v))
    T[:2, :2] = rot2(th).T
    Td = np.zeros((len(v), len(v)))
    Td[:2, :2] = om * np.array([[-np.sin(th), np.cos(th)], [-np.cos(th), -np.sin(th)]])
    return T, Td


def pin_forces(robot, q: np.ndarray, w_ext: np.ndarray, point_forces=()) -> "pin.StdVec_Force":
    """Pinocchio fext (one pin.Force per joint, local frame, about the joint origin).

    ``w_ext`` (3 x n+1) is converted by rotating its force into each body's frame;
    each ``(k, p_local, F_inertial)`` in ``point_forces`` adds a force applied at a
    point of body k given in that body's frame.
    """
    angles = q[2] + np.r_[0.0, np.cumsum(q[3:])]
    fext = pin.StdVec_Force()
    fext.append(pin.Force.Zero())  # universe
    for k in range(robot.n + 1):
        f = rot2(angles[k]).T @ w_ext[:2, k]
        fext.append(pin.Force(np.array([f[0], f[1], 0.0]), np.array([0.0, 0.0, w_ext[2, k]])))
    for k, p_local, F in point_forces:
        f = rot2(angles[k]).T @ F
        moment = p_local[0] * f[1] - p_local[1] * f[0]
        fext[k + 1] = fext[k + 1] + pin.Force(np.array([f[0], f[1], 0.0]), np.array([0.0, 0.0, moment]))
    return fext


def ours_point_wrench(mb: Multibody, q, w_ext, point_forces=()) -> np.ndarray:
    """Add point forces to our inertial w_ext: F at the origin plus the moment of its lever arm."""
    w = np.array(w_ext, dtype=float).copy()
    for k, p_local, F in point_forces:
        r_point = np.array(mb.point(k)(q, p_local)[0]).ravel()
        origin = q[:2] if k == 0 else np.array(mb.fk(q)[0])[:, k - 1]
        arm = r_point - origin
        w[:2, k] += F
        w[2, k] += arm[0] * F[1] - arm[1] * F[0]
    return w


def rel_err(a, b, floor: float = 1e-3) -> float:
    """max |a - b| / max |b|, b the Pinocchio reference.

    A result that is zero in exact arithmetic (h at a pure base translation, say) is
    round-off on both sides, so the denominator is floored at ``floor`` (SI units):
    below it the check becomes an absolute one at TOL * floor = 1e-12.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), floor))


# ----------------------------------------------------------- the comparison
class Pair:
    """One robot, as ours (CasADi) and as Pinocchio's."""

    def __init__(self, robot, revolute="RZ"):
        self.robot = robot
        self.mb = Multibody(robot)
        self.model = pin_model(robot, revolute)
        self.data = self.model.createData()

    def compare(self, q, v, tau, w_ext, point_forces=()) -> dict[str, float]:
        r, mb, model, data = self.robot, self.mb, self.model, self.data
        qp = pin_configuration(q)
        T, Td = pin_velocity_map(q, v)
        vp = T @ v
        Mp = pin.crba(model, data, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T  # crba fills the upper triangle
        hp = pin.nonLinearEffects(model, data, qp, vp)
        M = np.array(mb.M(q))
        h = np.array(mb.h(q, v)).ravel()

        S = np.array(mb.S)
        Q_act = S.T @ tau
        fext = pin_forces(r, q, w_ext, point_forces)
        ap = pin.aba(model, data, qp, vp, T @ Q_act, fext)
        vdot_pin = np.linalg.solve(T, ap - Td @ v)
        vdot = np.array(mb.fd(q, v, tau, ours_point_wrench(mb, q, w_ext, point_forces))).ravel()
        return {"M": rel_err(M, T.T @ Mp @ T), "h": rel_err(h, T.T @ (Mp @ Td @ v + hp)),
                "fd": rel_err(vdot, vdot_pin)}


_PAIRS: dict = {}


def pair_for(robot, revolute="RZ") -> Pair:
    key = (robot, revolute)
    if key not in _PAIRS:
        _PAIRS[key] = Pair(robot, revolute)
    return _PAIRS[key]


# ----------------------------------------------------------- strategies


def vec(n, lo, hi):
    return st.lists(st.floats(lo, hi, **fin), min_size=n, max_size=n).map(np.array)


@st.composite
def states(draw, robot):
    nv, n = robot.nv, robot.n
    q = np.r_[draw(vec(2, -5.0, 5.0)), draw(vec(nv - 2, -np.pi, np.pi))]
    v = np.r_[draw(vec(2, -2.0, 2.0)), draw(vec(nv - 2, -3.0, 3.0))]
    tau = draw(vec(len(robot.actuated), -60.0, 60.0))
    w_ext = draw(vec(3 * (n + 1), -40.0, 40.0)).reshape(3, n + 1)
    k = draw(st.integers(1, n))
    link = robot.links[k - 1]
    p_local = np.array([draw(st.floats(0.0, link.length, **fin)), draw(st.floats(-0.2, 0.2, **fin))])
    point = (k, p_local, draw(vec(2, -100.0, 100.0)))
    return q, v, tau, w_ext, (point,)


WORST: dict[str, float] = {}


def _check(errs: dict[str, float]) -> None:
    for key, e in errs.items():
        WORST[key] = max(WORST.get(key, 0.0), e)
    assert max(errs.values()) <= TOL, errs


# ----------------------------------------------------------- tests
def test_velocity_map_is_the_planar_joint_kinematics():
    """v_pin = T v: integrating Pinocchio's local velocity reproduces our inertial base motion."""
    model = pin.Model()
    model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "base")
    q = np.array([0.3, -0.2, 0.7])
    v = np.array([0.4, -1.1, 0.9])
    dt = 1e-6
    T, _ = pin_velocity_map(q, v)
    qp_next = pin.integrate(model, pin_configuration(q), T @ v * dt)
    # A straight step of our inertial velocity moves the base CM by v dt (to first order).
    assert np.allclose(qp_next[:2], q[:2] + v[:2] * dt, atol=1e-11, rtol=0)
    assert np.isclose(np.arctan2(qp_next[3], qp_next[2]), q[2] + v[2] * dt, atol=1e-12, rtol=0)


def test_tdot_is_the_derivative_of_t():
    q, v = np.array([0.1, 0.2, 0.8, 0.3]), np.array([0.5, -0.4, 1.3, 0.2])
    eps = 1e-6
    Tp, _ = pin_velocity_map(q + eps * v, v)
    Tm, _ = pin_velocity_map(q - eps * v, v)
    _, Td = pin_velocity_map(q, v)
    assert np.allclose((Tp - Tm) / (2 * eps), Td, atol=1e-9, rtol=0)


@pytest.mark.parametrize("revolute", ["RZ", "unaligned"])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_table1_matches_pinocchio(table1, revolute, data):
    pair = pair_for(table1, revolute)
    q, v, tau, w_ext, points = data.draw(states(table1))
    _check(pair.compare(q, v, tau, w_ext, points))


@pytest.mark.slow
@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_random_chains_match_pinocchio(data):
    robot = data.draw(robots())
    revolute = data.draw(st.sampled_from(["RZ", "unaligned"]))
    pair = Pair(robot, revolute)
    for _ in range(3):
        q, v, tau, w_ext, points = data.draw(states(robot))
        _check(pair.compare(q, v, tau, w_ext, points))


def test_nonzero_external_force_changes_the_answer(table1):
    """Guard against a comparison that ignores fext on both sides: a point force must change vdot."""
    pair = pair_for(table1)
    rng = np.random.default_rng(1)
    q, v = rng.normal(size=table1.nq), rng.normal(size=table1.nv)
    tau = rng.normal(size=len(table1.actuated))
    zero = np.zeros((3, table1.n + 1))
    point = ((2, np.array([0.8, 0.05]), np.array([30.0, -70.0])),)
    a0 = np.array(pair.mb.fd(q, v, tau, zero)).ravel()
    a1 = np.array(pair.mb.fd(q, v, tau, ours_point_wrench(pair.mb, q, zero, point))).ravel()
    assert np.abs(a1 - a0).max() > 1e-2
    assert max(pair.compare(q, v, tau, zero, point).values()) <= TOL

