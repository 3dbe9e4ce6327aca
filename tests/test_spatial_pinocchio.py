"""The spatial dynamics against Pinocchio on 100 random chains (seeded generator).

Each chain (tests/spatial_cases.py) has 3-7 joints with random unit axes and
placements, full inertia tensors in random orientations, CMs off every axis,
a base CM off the base frame origin and a random base actuation. Its Pinocchio
twin is built from the same numbers with Pinocchio's own joint and inertia
types. Pinocchio's free-flyer q and v are the project's (README), so states pass
through unchanged; external wrenches are converted once (:func:`pin_fext`).
All chains of one size share one parametric SpatialMultibody (the robot's
numbers are its ``theta`` input), so this also proves that a new robot never
needs new code.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from dynamics.robot import inertia_tensor_problem
from dynamics.spatial import SpatialMultibody, parametric
from spatial_cases import pin_model, random_robot, random_state

TOL = 1e-9
SEEDS = range(100)


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def pin_fext(model, data, q, w):
    """Pinocchio's fext (joint-local, about the joint origin) of our inertial wrenches w (6 x n+1:
    force at the body frame origin, moment about it, inertial axes)."""
    pin.forwardKinematics(model, data, q)
    out = [pin.Force.Zero()]
    for k in range(1, model.njoints):
        R = data.oMi[k].rotation
        out.append(pin.Force(np.r_[R.T @ w[:3, k - 1], R.T @ w[3:, k - 1]]))
    return out


def case(seed):
    rng = np.random.default_rng(seed)
    robot = random_robot(rng)
    assert all(inertia_tensor_problem(b.inertia) is None for b in (robot.base, *robot.links))
    q, v, a = random_state(rng, robot)
    tau = rng.normal(size=len(robot.actuated)) * 10
    w = rng.normal(size=(6, robot.n + 1)) * 5
    return robot, q, v, a, tau, w


def evaluate(robot, f, **kw):
    mb = parametric(robot)
    return f(mb)(**kw, theta=robot.parameter_values())


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_random_chain_matches_pinocchio(seed):
    robot, q, v, a, tau, w = case(seed)
    model = pin_model(robot)
    data = model.createData()
    th = robot.parameter_values()
    mb = parametric(robot)

    M = np.array(mb.M(q=q, theta=th)["M"])
    Mp = pin.crba(model, data, q)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    assert rel(M, Mp) < TOL

    h = np.array(mb.h(q=q, v=v, theta=th)["h"]).ravel()
    assert rel(h, pin.nonLinearEffects(model, data, q, v)) < TOL

    fext = pin_fext(model, data, q, w)
    Q = np.zeros(robot.nv)
    Q[list(robot.actuated)] = tau
    vdot = np.array(mb.fd(q=q, v=v, tau=tau, w_ext=w, theta=th)["vdot"]).ravel()
    assert rel(vdot, pin.aba(model, data, q, v, Q, fext)) < TOL

    tau_id = pin.rnea(model, data, q, v, a, fext).copy()
    assert rel(np.array(mb.inverse_dynamics(q=q, v=v, vdot=a, w_ext=w, theta=th)["Q"]).ravel(), tau_id) < TOL
    res = np.array(mb.id_residual(q=q, v=v, vdot=a, tau=tau, w_ext=w, theta=th)["residual"]).ravel()
    assert rel(res, tau_id - Q) < TOL

    # Reaction wrenches: data.f[j] is what joint j transmits into its subtree, joint-local axes.
    out = mb.reactions(q=q, v=v, vdot=a, w_ext=w, theta=th)
    f_pin = np.array([data.f[j].vector for j in range(2, model.njoints)]).T
    assert rel(np.vstack([np.array(out["N_local"]), np.array(out["T_local"])]), f_pin) < TOL
    pin.forwardKinematics(model, data, q)  # rnea does not update data.oMi
    world = np.hstack([np.r_[data.oMi[j].rotation @ data.f[j].linear, data.oMi[j].rotation @ data.f[j].angular][:, None]
                       for j in range(2, model.njoints)])
    assert rel(np.vstack([np.array(out["N"]), np.array(out["T"])]), world) < TOL

    # Momentum about the inertial origin and kinetic energy.
    pin.computeCentroidalMomentum(model, data, q, v)
    c = pin.centerOfMass(model, data, q)
    mom = mb.momentum(q=q, v=v, theta=th)
    assert rel(np.array(mom["p"]).ravel(), data.hg.linear) < TOL
    assert rel(np.array(mom["L"]).ravel(), data.hg.angular + np.cross(c, data.hg.linear)) < TOL
    T = float(mb.energy(q=q, v=v, theta=th)["T"])
    assert abs(T - pin.computeKineticEnergy(model, data, q, v)) <= TOL * max(1.0, T)
    assert rel(np.array(mb.system_cm(q=q, theta=th)["c"]).ravel(), c) < TOL


@pytest.mark.parametrize("seed", range(0, 100, 10))
def test_frames_points_and_jacobians(seed):
    robot, q, v, *_ = case(seed)
    model = pin_model(robot)
    data = model.createData()
    mb = parametric(robot)
    th = robot.parameter_values()
    pin.forwardKinematics(model, data, q, v)
    pin.computeJointJacobians(model, data, q)
    fk = mb.fk(q=q, theta=th)
    for k in range(robot.n + 1):
        oMi = data.oMi[k + 1]
        assert rel(np.array(fk["R"])[:, 3 * k:3 * k + 3], oMi.rotation) < TOL
        assert rel(np.array(fk["origins"])[:, k], oMi.translation) < TOL
        p = np.array([0.3, -0.2, 0.7])
        out = mb.point(k)(q=q, p=p, theta=th)
        assert rel(np.array(out["r"]).ravel(), oMi.act(p)) < TOL
        # Point velocity and body angular velocity from Pinocchio's velocities.
        vel = data.v[k + 1]
        R = oMi.rotation
        assert rel(np.array(out["J"]) @ v, R @ (vel.linear + np.cross(vel.angular, p))) < TOL
        assert rel(np.array(out["Jw"]) @ v, R @ vel.angular) < TOL
    # dq/dt against Pinocchio's integrate along v (central difference).
    eps = 1e-6
    fdq = (pin.integrate(model, q, v * eps) - pin.integrate(model, q, -v * eps)) / (2 * eps)
    assert rel(np.array(mb.qdot(q=q, v=v, theta=th)["dq"]).ravel(), fdq) < 1e-7


@pytest.mark.parametrize("seed", range(0, 100, 20))
def test_generalized_jacobian_conserves_momentum(seed):
    """J* from zero momentum: solve Pinocchio's centroidal momentum matrix for the base velocity that
    keeps the momentum zero, then the point velocity from Pinocchio's kinematics must equal J* dq."""
    robot, q, v, *_ = case(seed)
    model = pin_model(robot)
    data = model.createData()
    mb = parametric(robot)
    th = robot.parameter_values()
    dqm = v[6:]
    Ag = pin.computeCentroidalMap(model, data, q)
    vb = np.linalg.solve(Ag[:, :6], -Ag[:, 6:] @ dqm)
    vv = np.r_[vb, dqm]
    pin.forwardKinematics(model, data, q, vv)
    p = np.array([0.1, 0.4, -0.3])
    k = robot.n
    J = np.array(mb.generalized_jacobian(k)(q=q, p=p, theta=th)["J_star"])
    R = data.oMi[k + 1].rotation
    vel = data.v[k + 1]
    assert rel(J @ dqm, np.r_[R @ (vel.linear + np.cross(vel.angular, p)), R @ vel.angular]) < TOL


@pytest.mark.parametrize("seed", [1, 2])
def test_parametric_equals_folded(seed):
    """The folded-in (non-parametric) Functions give the parametric ones' values."""
    robot, q, v, a, tau, w = case(seed)
    mb, mp = SpatialMultibody(robot), parametric(robot)
    th = robot.parameter_values()
    assert rel(mb.fd(q, v, tau, w), mp.fd(q, v, tau, w, th)) < 1e-12
    assert rel(mb.M(q), mp.M(q, th)) < 1e-12
    for x, y in zip(mb.reactions(q, v, a, w), mp.reactions(q, v, a, w, th)):
        assert rel(x, y) < 1e-12


def test_parameter_vector_round_trip():
    robot, *_ = case(3)
    assert len(robot.parameter_names()) == robot.parameter_count == len(robot.parameter_values())
    again = robot.with_parameters(robot.parameter_values())
    assert again == robot
    assert again.structure_key() == ("spatial", robot.n, robot.base.actuation)
    with pytest.raises(ValueError, match="must have"):
        robot.with_parameters([1.0])


@pytest.mark.parametrize("seed", range(0, 100, 10))
def test_fd_derivatives_match_pinocchio(seed):
    """dvdot/dq, dvdot/dv, dvdot/dtau against Pinocchio's analytical ABA derivatives. Pinocchio
    differentiates along the tangent q (+) delta, so our d/dq (coordinates, quaternion included) is
    mapped by dq/ddelta = the (linear in v) configuration rate: qdot(q, e_i). Pinocchio holds
    fext fixed in the joint frames while ours are fixed in the inertial frame, so the q-derivative
    is compared without external wrenches; with them, against CasADi's AD of the ABA graph (a
    different algorithm from the RNEA-tangent formula under test)."""
    robot, q, v, a, tau, w = case(seed)
    model = pin_model(robot)
    data = model.createData()
    mb = parametric(robot)
    th = robot.parameter_values()
    Q = np.zeros(robot.nv)
    Q[list(robot.actuated)] = tau
    dq_ddelta = np.hstack([np.array(mb.qdot(q=q, v=e, theta=th)["dq"]) for e in np.eye(robot.nv)])
    zero = np.zeros_like(w)
    out = mb.fd_derivatives()(q=q, v=v, tau=tau, w_ext=zero, theta=th)
    ddq_dq, ddq_dv, ddq_dtau = pin.computeABADerivatives(model, data, q, v, Q)
    assert rel(np.array(out["vdot"]).ravel(), pin.aba(model, data, q, v, Q)) < TOL
    assert rel(np.array(out["dvdot_dq"]) @ dq_ddelta, ddq_dq) < TOL
    assert rel(np.array(out["dvdot_dv"]), ddq_dv) < TOL
    Minv = np.triu(ddq_dtau) + np.triu(ddq_dtau, 1).T
    assert rel(np.array(out["dvdot_dtau"]), Minv[:, list(robot.actuated)]) < TOL

    out = mb.fd_derivatives()(q=q, v=v, tau=tau, w_ext=w, theta=th)
    fext = pin_fext(model, data, q, w)
    _, ddq_dv, _ = pin.computeABADerivatives(model, data, q, v, Q, fext)
    assert rel(np.array(out["dvdot_dv"]), ddq_dv) < TOL
    vdot = mb.fd(mb.q, mb.v, mb.tau, mb.w_ext, mb.theta)
    ad = ca.Function("ad", [mb.q, mb.v, mb.tau, mb.w_ext, mb.theta], [ca.jacobian(vdot, mb.q)])(q, v, tau, w, th)
    assert rel(out["dvdot_dq"], ad) < TOL
