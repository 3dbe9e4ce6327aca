"""Physical properties of the planar free-floating dynamics.

Each test checks one Function against something computed another way:
the mass matrix against the Hessian of the body-by-body kinetic energy, h
against the Lagrangian d/dt(dT/dv) - dT/dq built by CasADi from that energy,
and the equations of motion against conservation laws along simulated
trajectories (scipy ``solve_ivp``, DOP853, rtol 1e-11): momentum of a free
base under joint torques, energy without torques, momentum rate equal to the
external force, reaction-wheel torque equal to the rate of the angular
momentum, and the generalized Jacobian at zero momentum.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from dynamics import Multibody, planar_chain

from dynamics_strategies import robots

RTOL_SIM = 1e-11
ATOL_SIM = 1e-12
DRIFT = 1e-8


# ----------------------------------------------------------------- helpers
def rand_state(rng, robot):
    q = np.r_[rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi, robot.nv - 2)]
    v = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-2, 2, robot.nv - 2)]
    return q, v


def arr(x) -> np.ndarray:
    return np.array(x, dtype=float).squeeze()


class SmoothTorques:
    """tau_j(t) = sum_k a_jk sin(w_jk t + phi_jk): smooth, with a closed-form integral."""

    def __init__(self, rng, n, amp=5.0, terms=3):
        self.a = rng.uniform(-amp, amp, (n, terms))
        self.w = rng.uniform(0.3, 2.0, (n, terms))
        self.phi = rng.uniform(0, 2 * np.pi, (n, terms))

    def __call__(self, t):
        return (self.a * np.sin(self.w * t + self.phi)).sum(axis=1)

    def integral(self, t):
        return (self.a / self.w * (np.cos(self.phi) - np.cos(self.w * t + self.phi))).sum(axis=1)


def simulate(mb, q0, v0, tau_of_t, w_ext=None, t_end=10.0, extra=None, n_extra=0, n_out=41):
    """Integrate (q, v) (and ``n_extra`` quadratures d/dt = extra(t, q, v)) with DOP853 at rtol 1e-11."""
    nv = mb.robot.nv
    w = np.zeros((3, mb.robot.n + 1)) if w_ext is None else w_ext

    def rhs(t, y):
        q, v = y[:nv], y[nv:2 * nv]
        wk = w(t, q) if callable(w) else w
        vdot = arr(mb.fd(q, v, tau_of_t(t), wk))
        dy = [v, vdot]
        if n_extra:
            dy.append(extra(t, q, v))
        return np.concatenate(dy)

    y0 = np.r_[q0, v0, np.zeros(n_extra)]
    ts = np.linspace(0.0, t_end, n_out)
    sol = solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=RTOL_SIM, atol=ATOL_SIM, t_eval=ts,
                    dense_output=True)
    assert sol.success, sol.message
    return sol


def momentum(mb, q, v):
    p, L = mb.momentum(q, v)
    return arr(p), float(L)


# -------------------------------------------------- mass matrix and h
@settings(max_examples=30, deadline=None)
@given(robot=robots(), seed=st.integers(0, 2**32 - 1))
def test_mass_matrix_is_spd_and_the_energy_hessian(robot, seed):
    mb = Multibody(robot)
    qs, vs = ca.SX.sym("q", robot.nv), ca.SX.sym("v", robot.nv)
    E = mb.energy(qs, vs)
    hess = ca.Function("energy_hessian", [qs, vs], [ca.hessian(E, vs)[0]], ["q", "v"], ["H"])
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q, v = rand_state(rng, robot)
        M = np.array(mb.M(q))
        assert np.abs(M - M.T).max() <= 1e-15 * np.abs(M).max()
        assert np.linalg.eigvalsh(M).min() > 0
        H = np.array(hess(q, v))
        assert np.abs(M - H).max() <= 1e-12 * np.abs(M).max()
        # T is quadratic in v: 1/2 v^T M v is the energy itself.
        assert abs(0.5 * v @ M @ v - float(mb.energy(q, v))) <= 1e-12 * float(mb.energy(q, v))


def test_mass_matrix_matches_finite_differences_of_energy(table1_mb):
    """M_ij from central second differences of the numeric energy (no symbolic differentiation)."""
    rng = np.random.default_rng(3)
    q, v = rand_state(rng, table1_mb.robot)
    # T is exactly quadratic in v, so the second differences are exact for any step: a large step keeps
    # the round-off (~1e-16 T / eps^2) at ~1e-15 of M, where eps = 1e-3 left it at ~3e-11.
    nv, eps = len(v), 0.1
    E = lambda vv: float(table1_mb.energy(q, vv))  # noqa: E731
    H = np.zeros((nv, nv))
    for i in range(nv):
        for j in range(nv):
            ei, ej = np.eye(nv)[i] * eps, np.eye(nv)[j] * eps
            H[i, j] = (E(v + ei + ej) - E(v + ei - ej) - E(v - ei + ej) + E(v - ei - ej)) / (4 * eps**2)
    M = np.array(table1_mb.M(q))
    assert np.abs(H - M).max() <= 1e-12 * np.abs(M).max()


@settings(max_examples=30, deadline=None)
@given(robot=robots(), seed=st.integers(0, 2**32 - 1))
def test_h_is_the_lagrangian_velocity_term(robot, seed):
    """h = d/dt(dT/dv) - dT/dq at vdot = 0, i.e. (d^2T/dv dq) v - dT/dq, from the energy alone."""
    mb = Multibody(robot)
    qs, vs = ca.SX.sym("q", robot.nv), ca.SX.sym("v", robot.nv)
    E = mb.energy(qs, vs)
    dTdv = ca.gradient(E, vs)
    h_lag = ca.Function("h_lagrange", [qs, vs], [ca.jacobian(dTdv, qs) @ vs - ca.gradient(E, qs)], ["q", "v"], ["h"])
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q, v = rand_state(rng, robot)
        h, ref = arr(mb.h(q, v)), arr(h_lag(q, v))
        assert np.abs(h - ref).max() <= 1e-10 * max(np.abs(ref).max(), 1e-3)


# ---------------------------------------------- consistency of the Functions
@settings(max_examples=30, deadline=None)
@given(robot=robots(), seed=st.integers(0, 2**32 - 1))
def test_fd_id_residual_and_inverse_dynamics_agree(robot, seed):
    mb = Multibody(robot)
    rng = np.random.default_rng(seed)
    q, v = rand_state(rng, robot)
    tau = rng.uniform(-50, 50, len(robot.actuated))
    w = rng.uniform(-30, 30, (3, robot.n + 1))
    vdot = arr(mb.fd(q, v, tau, w))
    M = np.array(mb.M(q))
    scale = np.abs(M).max() * max(np.abs(vdot).max(), 1.0)
    assert np.abs(arr(mb.id_residual(q, v, vdot, tau, w))).max() <= 1e-10 * scale
    Q = arr(mb.inverse_dynamics(q, v, vdot, w))
    assert np.abs(Q - np.array(mb.S).T @ tau).max() <= 1e-10 * scale
    # Unactuated DOFs get no generalized force: what moves them is only h and Q_ext.
    unact = [i for i in range(robot.nv) if i not in robot.actuated]
    assert np.abs(Q[unact]).max(initial=0.0) <= 1e-10 * scale


@settings(max_examples=30, deadline=None)
@given(robot=robots(), seed=st.integers(0, 2**32 - 1))
def test_momentum_rate_equals_external_and_base_actuation(robot, seed):
    """dp/dt = sum F_k (+ thrust), dL/dt = sum (o_k x F_k + M_k) (+ base torque, + r_b x thrust).

    Joint torques are internal and must drop out; dp/dt and dL/dt are taken as the
    exact time derivative of mb.momentum along (v, vdot = fd(...)).
    """
    mb = Multibody(robot)
    qs, vs, ad = (ca.SX.sym(nm, robot.nv) for nm in "qva")
    p, L = mb.momentum(qs, vs)
    PL = ca.vertcat(p, L)
    rate = ca.Function("momentum_rate", [qs, vs, ad], [ca.jtimes(PL, qs, vs) + ca.jtimes(PL, vs, ad)],
                       ["q", "v", "vdot"], ["pL_dot"])
    rng = np.random.default_rng(seed)
    q, v = rand_state(rng, robot)
    tau = rng.uniform(-50, 50, len(robot.actuated))
    w = rng.uniform(-30, 30, (3, robot.n + 1))
    vdot = arr(mb.fd(q, v, tau, w))
    origins = np.c_[q[:2], np.array(mb.fk(q)[0])]
    F = w[:2].sum(axis=1)
    Mz = sum(o[0] * f[1] - o[1] * f[0] for o, f in zip(origins.T, w[:2].T)) + w[2].sum()
    base = dict(zip(robot.actuated, tau))
    thrust = np.array([base.get(0, 0.0), base.get(1, 0.0)])
    F = F + thrust
    Mz += base.get(2, 0.0) + q[0] * thrust[1] - q[1] * thrust[0]
    got = arr(rate(q, v, vdot))
    ref = np.r_[F, Mz]
    assert np.abs(got - ref).max() <= 1e-9 * max(np.abs(ref).max(), np.abs(tau).max())


# ------------------------------------------------------------- simulations
@pytest.fixture(scope="module")
def free_chain():
    """A free-floating 3-link chain with lateral CM offsets and an off-centre mount."""
    robot = planar_chain([30.0, 20.0, 8.0], [3.33, 2.5, 0.4], [0.3, 0.35, 0.25], [1.0, 0.8, 0.6],
                         base_mass=300.0, base_inertia=50.0, mount=(0.5, 0.3), cm_offsets=[0.05, -0.08, 0.02],
                         actuation="free", name="free3")
    return Multibody(robot)


@pytest.mark.slow
def test_free_base_conserves_momentum_under_joint_torques(free_chain):
    mb = free_chain
    rng = np.random.default_rng(11)
    q0, v0 = rand_state(rng, mb.robot)
    torques = SmoothTorques(rng, mb.robot.n)
    sol = simulate(mb, q0, v0, torques)
    nv = mb.robot.nv
    p0, L0 = momentum(mb, q0, v0)
    drift_p = max(np.abs(momentum(mb, y[:nv], y[nv:])[0] - p0).max() for y in sol.y.T) / np.abs(p0).max()
    drift_L = max(abs(momentum(mb, y[:nv], y[nv:])[1] - L0) for y in sol.y.T) / abs(L0)
    assert drift_p <= DRIFT and drift_L <= DRIFT, (drift_p, drift_L)
    # The torques did work: the energy is not conserved, so the test does exercise them.
    E = [float(mb.energy(y[:nv], y[nv:])) for y in sol.y.T]
    assert max(E) - min(E) > 1e-2 * E[0]


def test_free_base_conserves_energy_without_torques(free_chain):
    mb = free_chain
    rng = np.random.default_rng(12)
    q0, v0 = rand_state(rng, mb.robot)
    sol = simulate(mb, q0, v0, lambda t: np.zeros(mb.robot.n))
    nv = mb.robot.nv
    E = np.array([float(mb.energy(y[:nv], y[nv:])) for y in sol.y.T])
    assert np.abs(E - E[0]).max() / E[0] <= DRIFT
    # ... while the joints really moved (the chain is not frozen).
    assert np.ptp(sol.y[3:nv], axis=1).min() > 0.1


def test_trajectory_satisfies_the_implicit_dynamics(free_chain):
    """id_residual vanishes along the trajectory with vdot from differentiating the computed v(t).

    vdot comes from central differences of the dense output, not from fd, so this checks
    the integrated motion against M vdot + h = S^T tau without re-using fd's solve.
    """
    mb = free_chain
    rng = np.random.default_rng(13)
    q0, v0 = rand_state(rng, mb.robot)
    torques = SmoothTorques(rng, mb.robot.n)
    sol = simulate(mb, q0, v0, torques, t_end=3.0)
    nv, dt = mb.robot.nv, 1e-4
    w0 = np.zeros((3, mb.robot.n + 1))
    for t in np.linspace(0.2, 2.8, 9):
        y = sol.sol(t)
        vdot = (sol.sol(t + dt)[nv:] - sol.sol(t - dt)[nv:]) / (2 * dt)
        res = arr(mb.id_residual(y[:nv], y[nv:], vdot, torques(t), w0))
        scale = np.abs(np.array(mb.M(y[:nv])) @ vdot).max() + np.abs(torques(t)).max()
        assert np.abs(res).max() <= 1e-6 * scale


def test_generalized_jacobian_predicts_point_velocity_at_zero_momentum(free_chain):
    mb = free_chain
    r = mb.robot
    rng = np.random.default_rng(14)
    q0, _ = rand_state(rng, r)
    vm = rng.uniform(-1, 1, r.n)
    # Base velocity that zeroes p and L (momentum is linear in v).
    A = np.column_stack([np.r_[momentum(mb, q0, e)[0], momentum(mb, q0, e)[1]] for e in np.eye(r.nv)])
    vb = -np.linalg.solve(A[:, :3], A[:, 3:] @ vm)
    v0 = np.r_[vb, vm]
    torques = SmoothTorques(rng, r.n)
    sol = simulate(mb, q0, v0, torques, t_end=5.0, n_out=11)
    points = [(r.n, np.array([r.links[-1].joint_distance, 0.0])), (1, np.array([0.4, 0.1])), (0, np.array([0.2, -0.3]))]
    worst = 0.0
    for y in sol.y.T:
        q, v = y[:r.nv], y[r.nv:]
        for k, p in points:
            J = np.array(mb.point(k)(q, p)[1])
            Jstar = np.array(mb.generalized_jacobian(k)(q, p))
            v_true = J @ v
            worst = max(worst, np.abs(Jstar @ v[3:] - v_true).max() / np.abs(v_true).max())
    assert worst <= 1e-8
    # With the base velocity left out (base held still), the prediction would be wrong.
    q, v = sol.y[:r.nv, -1], sol.y[r.nv:, -1]
    J = np.array(mb.point(r.n)(q, points[0][1])[1])
    assert np.abs(J[:, 3:] @ v[3:] - J @ v).max() > 1e-3


@pytest.mark.slow
def test_constant_force_on_a_link_changes_momentum_by_its_impulse(free_chain):
    """A constant inertial force F at a point of link 2: p(t) = p0 + F t, L(t) = L0 + int r_p x F dt."""
    mb = free_chain
    r = mb.robot
    k, p_local, F = 2, np.array([0.6, 0.05]), np.array([12.0, -7.0])
    point = mb.point(k)

    def wrench(t, q):
        w = np.zeros((3, r.n + 1))
        arm = arr(point(q, p_local)[0]) - np.array(mb.fk(q)[0])[:, k - 1]
        w[:2, k] = F
        w[2, k] = arm[0] * F[1] - arm[1] * F[0]
        return w

    def moment_about_origin(t, q, v):
        rp = arr(point(q, p_local)[0])
        return np.array([rp[0] * F[1] - rp[1] * F[0]])

    rng = np.random.default_rng(15)
    q0, v0 = rand_state(rng, r)
    torques = SmoothTorques(rng, r.n)
    sol = simulate(mb, q0, v0, torques, w_ext=wrench, t_end=5.0, extra=moment_about_origin, n_extra=1, n_out=11)
    p0, L0 = momentum(mb, q0, v0)
    nv = r.nv
    for t, y in zip(sol.t, sol.y.T):
        p, L = momentum(mb, y[:nv], y[nv:2 * nv])
        assert np.abs(p - (p0 + F * t)).max() <= DRIFT * np.abs(p0 + F * t).max()
        assert abs(L - (L0 + y[2 * nv])) <= DRIFT * max(abs(L), abs(L0))
    assert abs(sol.y[2 * nv, -1]) > 1.0  # the moment really changed L


def test_reaction_wheel_torque_changes_angular_momentum_by_its_integral():
    robot = planar_chain([30.0, 20.0], [3.33, 2.5], [0.3, 0.3], [1.0, 1.0], actuation="reaction_wheel")
    mb = Multibody(robot)
    assert robot.actuated[0] == 2
    rng = np.random.default_rng(16)
    q0, v0 = rand_state(rng, robot)
    torques = SmoothTorques(rng, len(robot.actuated))
    sol = simulate(mb, q0, v0, torques, t_end=10.0, n_out=21)
    p0, L0 = momentum(mb, q0, v0)
    nv = robot.nv
    worst_p = worst_L = 0.0
    for t, y in zip(sol.t, sol.y.T):
        p, L = momentum(mb, y[:nv], y[nv:])
        expected = L0 + torques.integral(t)[0]
        worst_L = max(worst_L, abs(L - expected) / max(abs(expected), abs(L0)))
        worst_p = max(worst_p, np.abs(p - p0).max() / np.abs(p0).max())
    assert worst_L <= DRIFT and worst_p <= DRIFT, (worst_L, worst_p)
    assert np.ptp([torques.integral(t)[0] for t in sol.t]) > 1.0
