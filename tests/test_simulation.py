"""Time-domain simulation: Pinocchio cross-check of the reactions, conservation laws, the limit of
short pulses against the exact impulse model, the paper's Figs. 11-12 claims, compliant contact,
and bad inputs."""

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dynamics import ConfigError, planar_chain
from planner.friction import Friction
from planner.config import ProblemFile
from planner.scenario import scenario_from_problem
from planner.simulation import (ContactTarget, ForcePulse, Scenario, multibody, run_scenario, simulate_many,
                                verify_impact)
from planner.vocabulary import Phase

Q_FIG11 = (0.0, 0.0, 0.0, -math.pi / 2, math.pi / 2)
REST = (0.0,) * 5


def fig11(shape="rect", frame="space", s=1.0, t_end=0.8, **kw):
    pulse = ForcePulse(link=2, s=s, magnitude=100.0, duration=0.1, t0=0.5, shape=shape, frame=frame)
    return Scenario(q0=Q_FIG11, v0=REST, t_end=t_end, impact=pulse, **kw)


# ---------------------------------------------------------------------- Pinocchio
def pin_model(robot):
    """The same planar robot in Pinocchio: planar base joint at the base CM, revolute z joints."""
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    jid = model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(jid, pin.Inertia(robot.base.mass, np.zeros(3), np.diag([1.0, 1.0, robot.base.inertia])),
                            pin.SE3.Identity())
    parent, place = jid, pin.SE3(np.eye(3), np.array([*robot.base.mount, 0.0]))
    for i, link in enumerate(robot.links):
        jid = model.addJoint(parent, pin.JointModelRZ(), place, f"joint{i + 1}")
        model.appendBodyToJoint(jid, pin.Inertia(link.mass, np.array([link.cm, link.cm_offset, 0.0]),
                                                 np.diag([1.0, 1.0, link.inertia])), pin.SE3.Identity())
        parent, place = jid, pin.SE3(np.eye(3), np.array([link.joint_distance, 0.0, 0.0]))
    return model


def pin_state(q, v, vdot):
    """q_pin, v_pin = T(q) v, a_pin = T vdot + dT/dt v with T = blkdiag(R(th)^T, 1, I)."""
    th, w = q[2], v[2]
    c, s = math.cos(th), math.sin(th)
    Rt = np.array([[c, s], [-s, c]])
    dRt = w * np.array([[-s, c], [-c, -s]])
    qp = np.concatenate([q[0:2], [c, s], q[3:]])
    vp = np.concatenate([Rt @ v[0:2], v[2:]])
    ap = np.concatenate([Rt @ vdot[0:2] + dRt @ v[0:2], vdot[2:]])
    return qp, vp, ap


def test_reactions_match_pinocchio_joint_forces(table1):
    """Simulated N_local, joint moments and applied torques against pin.rnea with fext (data.f[i])."""
    sc = fig11(friction=Friction(model="smooth", coulomb=0.5, viscous=0.3, eps=0.05), t_end=0.7)
    res = run_scenario(table1, sc, "ic2")
    model = pin_model(table1)
    data = model.createData()
    k, p_local = 2, np.array([1.0, 0.0])
    idx = np.flatnonzero(res.phase != Phase.APPROACH)[::40]
    assert idx.size > 5 and np.ptp(res.v[4, idx]) > 0.5     # moving links, so velocity terms matter
    worst = 0.0
    for j in idx:
        q, v, vdot = res.q[:, j], res.v[:, j], res.vdot[:, j]
        qp, vp, ap = pin_state(q, v, vdot)
        theta_k = q[2] + q[3] + q[4]
        Rk = np.array([[math.cos(theta_k), -math.sin(theta_k)], [math.sin(theta_k), math.cos(theta_k)]])
        f_loc = np.array([*(Rk.T @ res.F[:, j]), 0.0])
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[k + 1] = pin.Force(f_loc, np.cross(np.array([*p_local, 0.0]), f_loc))
        tau_pin = pin.rnea(model, data, qp, vp, ap, fext)
        for i in range(table1.n):
            f = data.f[i + 2]
            worst = max(worst, np.abs(f.linear[0:2] - res.N_local[:, i, j]).max(),
                        abs(f.angular[2] - res.T_joint[i, j]))
        # the generalized forces: wheel torque on the base, motor torque minus friction at the joints
        tau_j = res.tau[1:, j] - res.tau_fric[:, j]
        worst = max(worst, np.abs(tau_pin[3:] - tau_j).max(), abs(tau_pin[2] - res.tau[0, j]),
                    np.abs(tau_pin[0:2]).max())
    assert worst < 1e-9


@pytest.mark.slow
@settings(max_examples=8, deadline=None)
@given(n=st.integers(2, 3), seed=st.integers(0, 10_000), ctrl=st.sampled_from(["free", "ic2-eq51", "ctc", "pd"]))
def test_reactions_match_pinocchio_on_random_chains(n, seed, ctrl):
    """Random chains (CM offsets, non-tip joints), random moving states and a pulse that follows the link."""
    rng = np.random.default_rng(seed)
    robot = planar_chain(rng.uniform(2, 30, n), rng.uniform(0.2, 3, n), rng.uniform(0.2, 0.5, n),
                         rng.uniform(0.6, 1.2, n), cm_offsets=rng.uniform(-0.1, 0.1, n),
                         base_mass=rng.uniform(50, 400), base_inertia=rng.uniform(5, 60),
                         mount=tuple(rng.uniform(-0.5, 0.5, 2)), actuation="reaction_wheel")
    q0 = tuple(np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-2, 2, n)]))
    v0 = tuple(rng.uniform(-0.3, 0.3, 3 + n))
    pulse = ForcePulse(link=n, s=float(rng.uniform(0, robot.links[-1].length)), magnitude=50.0, duration=0.02,
                       t0=0.01, angle=float(rng.uniform(0.3, 2.8)), frame="link", shape="half_sine")
    res = run_scenario(robot, Scenario(q0=q0, v0=v0, t_end=0.05, impact=pulse, saturate=False), ctrl)
    model, p_local = pin_model(robot), np.array([pulse.s, 0.0])
    data = model.createData()
    worst = 0.0
    for j in range(0, res.t.size, 7):
        q, v, vdot = res.q[:, j], res.v[:, j], res.vdot[:, j]
        qp, vp, ap = pin_state(q, v, vdot)
        th = q[2] + q[3:].sum()
        Rk = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        f_loc = np.array([*(Rk.T @ res.F[:, j]), 0.0])
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[n + 1] = pin.Force(f_loc, np.cross(np.array([*p_local, 0.0]), f_loc))
        tau_pin = pin.rnea(model, data, qp, vp, ap, fext)
        for i in range(n):
            worst = max(worst, np.abs(data.f[i + 2].linear[0:2] - res.N_local[:, i, j]).max())
        worst = max(worst, np.abs(tau_pin[3:] - res.tau[1:, j]).max(), abs(tau_pin[2] - res.tau[0, j]))
    assert worst < 1e-8 * max(1.0, np.abs(res.N_local).max(), np.abs(res.tau).max())


def test_force_frames(table1):
    """frame=link keeps the force at its angle to the link; frame=space keeps its inertial direction."""
    for frame in ("link", "space"):
        pulse = ForcePulse(link=2, s=1.0, magnitude=100.0, duration=0.1, t0=0.5, angle=1.2, frame=frame)
        res = run_scenario(table1, Scenario(q0=Q_FIG11, v0=REST, t_end=0.6, impact=pulse), "free")
        sel = res.phase == Phase.IMPACT
        th = res.q[2] + res.q[3] + res.q[4]
        rel = np.arctan2(res.F[1, sel], res.F[0, sel]) - th[sel]
        absolute = np.arctan2(res.F[1, sel], res.F[0, sel])
        assert np.ptp(th[sel]) > 0.05                      # the link turns during the pulse
        if frame == "link":
            assert np.allclose(rel, 1.2, atol=1e-12)
        else:
            assert np.allclose(absolute, th[sel][0] + 1.2, atol=1e-12)
        assert np.allclose(np.linalg.norm(res.F[:, sel], axis=0), 100.0, rtol=1e-13, atol=0)
    # an inertial direction overrides the angle
    pulse = ForcePulse(link=2, s=1.0, magnitude=10.0, duration=0.1, t0=0.0, direction=(3.0, 4.0))
    res = run_scenario(table1, Scenario(q0=Q_FIG11, v0=REST, t_end=0.1, impact=pulse), "free")
    assert np.allclose(res.metrics.applied_impulse_Ns, [0.6, 0.8], atol=1e-9)


# ---------------------------------------------------------------------- conservation
@pytest.mark.parametrize("shape", ["rect", "half_sine"])
def test_momentum_and_energy_without_control(table1, shape):
    v0 = (0.01, -0.02, 0.03, 0.2, -0.1)
    pulse = ForcePulse(link=2, s=0.9, magnitude=80.0, duration=0.05, t0=0.2, shape=shape, angle=1.2)
    sc = Scenario(q0=(0.1, 0.2, 0.3, -1.0, 1.4), v0=v0, t_end=0.5, impact=pulse, rtol=1e-11, atol=1e-12)
    res = run_scenario(table1, sc, "free")
    p, E, L = res.p, res.energy, res.L
    for ph in (Phase.APPROACH, Phase.POST_IMPACT):
        sel = res.phase == ph
        assert np.abs(p[:, sel] - p[:, sel][:, :1]).max() < 1e-9
        assert np.abs(L[sel] - L[sel][0]).max() < 1e-9
        assert np.abs(E[sel] - E[sel][0]).max() < 1e-9 * E[sel][0]
    jump = p[:, res.phase == Phase.POST_IMPACT][:, 0] - p[:, res.phase == Phase.APPROACH][:, -1]
    assert np.linalg.norm(jump - res.metrics.applied_impulse_Ns) < 1e-9
    assert abs(np.linalg.norm(jump) - pulse.impulse) < 1e-8 * pulse.impulse
    assert res.metrics.kinetic_energy_change_J > 1e-3       # the pulse does work


def test_ic2_keeps_linear_momentum_jump_equal_to_impulse(table1):
    """Motor and wheel torques are internal or pure moments: they cannot change linear momentum."""
    res = run_scenario(table1, fig11(), "ic2")
    m = res.metrics
    assert np.allclose(m.momentum_jump_Ns, m.applied_impulse_Ns, atol=1e-8)
    assert np.allclose(m.applied_impulse_Ns, [0.0, 10.0], atol=1e-8)


# ---------------------------------------------------------------------- impulse limit
@pytest.mark.parametrize("s", [0.4, 0.7167, 1.0])
@pytest.mark.parametrize("ctrl,modes", [("free", "free"), ("locked", "locked"), ("ic2", "actuated")])
def test_short_pulse_tends_to_exact_impulse_model(table1, table1_mb, s, ctrl, modes):
    """1 ms stiff pulse: the integral of the simulated reactions and the velocity jump against
    Multibody.impact (for IC2, with the torque impulses of Multibody.ic2) to 1 % of the impulse."""
    q0 = np.array([0.0, 0.0, 0.2, -1.5, 1.6])
    v0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    d, P = 1e-3, np.array([-2.0, 9.0])
    pulse = ForcePulse(link=2, s=s, magnitude=np.linalg.norm(P) / d, duration=d, t0=0.0, direction=tuple(P))
    # unsaturated: 9 kN for 1 ms asks IC2 for several hundred N m
    res = run_scenario(table1, Scenario(q0=tuple(q0), v0=tuple(v0), t_end=d, impact=pulse, saturate=False), ctrl)
    p = np.array([s, 0.0])
    dtau = np.asarray(table1_mb.ic2(q0, p, P)).ravel() if ctrl == "ic2" else np.zeros(len(table1.actuated))
    ref = table1_mb.impact(2, modes)(q=q0, v=v0, p=p, P=P, dtau=dtau)
    N_ref = np.asarray(ref["N"])
    N_sim = res.metrics.reaction_impulse_Ns.T
    Pn = np.linalg.norm(P)
    assert np.abs(N_sim - N_ref).max() < 0.01 * Pn
    dv_sim = res.v[:, -1] - v0
    assert np.abs(dv_sim - np.asarray(ref["dv"]).ravel()).max() < 0.01 * np.abs(np.asarray(ref["dv"])).max() + 1e-12
    if ctrl == "free" and abs(s - 0.7167) > 0.01:
        rel = np.linalg.norm(N_sim - N_ref) / np.linalg.norm(N_ref)
        assert rel < 0.01


def test_short_pulse_converges_linearly(table1, table1_mb):
    """Halving the pulse duration halves the gap to the impulse model (the configuration drift is O(d))."""
    q0 = np.array([0.0, 0.0, 0.0, -math.pi / 2, math.pi / 2])
    P, p = np.array([0.0, 10.0]), np.array([1.0, 0.0])
    N_ref = np.asarray(table1_mb.impact(2, "free")(q=q0, v=np.zeros(5), p=p, P=P, dtau=np.zeros(3))["N"])
    gaps = []
    for d in (4e-3, 2e-3, 1e-3):
        pulse = ForcePulse(link=2, s=1.0, magnitude=10.0 / d, duration=d, direction=(0.0, 1.0))
        res = run_scenario(table1, Scenario(q0=tuple(q0), v0=REST, t_end=d, impact=pulse), "free")
        gaps.append(np.abs(res.metrics.reaction_impulse_Ns.T - N_ref).max())
    assert gaps[2] < 0.01 * 10.0
    # first-order convergence: halving the pulse halves the gap
    ratios = [gaps[0] / gaps[1], gaps[1] / gaps[2]]
    assert all(1.7 < r < 2.3 for r in ratios), ratios


# ---------------------------------------------------------------------- Fig. 11
@pytest.fixture(scope="module")
def fig11_runs(table1):
    runs = {}
    for shape in ("rect", "half_sine"):
        for frame in ("space", "link"):
            runs[shape, frame] = simulate_many(table1, fig11(shape, frame), ["free", "ic2", "ic2-hold", "ctc"])
    return runs


@pytest.mark.parametrize("shape", ["rect", "half_sine"])
@pytest.mark.parametrize("frame", ["space", "link"])
def test_fig11_ic2_cuts_peak_reactions_during_the_impact(fig11_runs, shape, frame):
    runs = fig11_runs[shape, frame]
    free, ic2 = runs["free"].metrics, runs["ic2"].metrics
    red = 1 - np.array(ic2.peak("impact")) / np.array(free.peak("impact"))
    assert np.all(red >= 0.80), red
    # the free-joint peaks are those of a 100 N force at the tip (a third of the force or more)
    assert np.all(np.array(free.peak("impact")) > 25.0)


@pytest.mark.parametrize("shape", ["rect", "half_sine"])
def test_fig11_post_impact_modes(fig11_runs, shape):
    runs = fig11_runs[shape, "space"]
    free, ic2, hold, ctc = (runs[k].metrics for k in ("free", "ic2", "ic2-hold", "ctc"))
    # gentle damping after the impact: no larger than free joints over the same window ...
    assert np.all(np.array(ic2.peak("post_impact")) <= np.array(free.peak("post_impact")))
    # ... and the whole run stays at least 60 % below free joints
    assert np.all(np.array(ic2.peak("total")) <= 0.4 * np.array(free.peak("total")))
    # a stiff position hold after IC2 sends more through the joints than free joints did
    assert np.all(np.array(hold.peak("post_impact")) > np.array(free.peak("post_impact")))
    assert np.all(np.array(ctc.peak("post_impact")) > np.array(free.peak("post_impact")))


def test_long_post_impact_window(table1):
    """Over 2.5 s after the impact, free links keep loading the joints (more than the impact did);
    IC2 with its gentle post-impact damping stays below them, and a CTC added during the impact
    (instead of replacing it, eq. 54) spoils the compensation."""
    runs = simulate_many(table1, fig11(t_end=3.0), ["free", "ic2", "ic2-add"])
    free, ic2, add = (runs[k].metrics for k in ("free", "ic2", "ic2-add"))
    assert np.all(np.array(free.peak("post_impact")) > np.array(free.peak("impact")))
    assert np.all(np.array(ic2.peak("post_impact")) < 0.5 * np.array(free.peak("post_impact")))
    assert np.all(np.array(ic2.peak("total")) <= 0.4 * np.array(free.peak("total")))
    assert np.all(np.array(add.peak("impact")) > 3 * np.array(ic2.peak("impact")))


def test_fig11_wheel_applies_joint1_torque(fig11_runs, table1):
    res = fig11_runs["rect", "space"]["ic2"]
    sel = res.phase == Phase.IMPACT
    assert res.series.actuator_keys == ("wheel_Nm", "joint1_Nm", "joint2_Nm")
    assert np.abs(res.tau[0, sel] - res.tau[1, sel]).max() < 1e-12
    # eq. (53): at the start of the pulse, tau = (l_cop - l) F at every joint
    expected = (table1.links[1].l_cop - 1.0) * 100.0
    first = np.flatnonzero(sel)[0]
    assert np.allclose(res.tau[:, first], expected, atol=1e-9)


# ---------------------------------------------------------------------- Fig. 12
def test_fig12_torque_changes_sign_at_the_cop(table1):
    l_cop = table1.links[1].l_cop
    points = [0.4, 0.5, 0.6, l_cop, 0.8, 0.9, 1.0]
    mean_tau = []
    for s in points:
        res = run_scenario(table1, fig11(s=s, t_end=0.6), "ic2")
        sel = res.phase == Phase.IMPACT
        mean_tau.append(res.tau[:, sel].mean(axis=1))
    mean_tau = np.array(mean_tau)           # points x (wheel, joint1, joint2)
    i_cop = points.index(l_cop)
    scale = np.abs(mean_tau).max()
    assert np.all(mean_tau[:i_cop] > 0.05 * scale) and np.all(mean_tau[i_cop + 1:] < -0.05 * scale)
    assert np.abs(mean_tau[i_cop]).max() < 1e-6 * scale
    assert np.all(np.diff(mean_tau[:, 2]) < 0)       # monotone in the impact point
    # the mean torque follows (l_cop - s) * mean force (the link rotates only a little)
    assert np.allclose(mean_tau[:, 2], (l_cop - np.array(points)) * 100.0, rtol=0.01, atol=0.05)
    # with the eq. (51) recursion the joint-1 and wheel torque are not exactly zero at the CoP (the
    # spinning link 2 loads joint 2 along its axis) but small, and the sign still changes there
    eq51 = []
    for s in (0.6, l_cop, 0.8):
        res = run_scenario(table1, fig11(s=s, t_end=0.6), "ic2-eq51")
        eq51.append(res.tau[:, res.phase == Phase.IMPACT].mean(axis=1))
    eq51 = np.array(eq51)
    assert abs(eq51[1, 2]) < 1e-9 and 1e-3 * scale < np.abs(eq51[1, :2]).max() < 0.1 * scale
    assert np.all(eq51[0] > 0) and np.all(eq51[2] < 0)


def test_ic2_reactions_do_not_depend_on_the_impact_point(table1):
    """Under the CoP law the impacted link moves as if the force acted at its CoP, wherever it acts."""
    runs = [run_scenario(table1, fig11(s=s, t_end=0.65), "ic2") for s in (0.3, 0.7167, 1.0)]
    for r in runs[1:]:
        assert np.abs(r.N - runs[0].N).max() < 1e-6
        assert np.abs(r.q - runs[0].q).max() < 1e-9


# ---------------------------------------------------------------------- compliant contact
def contact_scenario(robot, law="hunt_crossley", damping=0.5, t_end=0.5):
    q0 = Q_FIG11
    tip = np.asarray(multibody(robot).fk(q0)[3]).ravel()
    target = ContactTarget(mass=50.0, inertia=5.0, position=(tip[0] + 0.1, tip[1] + 0.02 + 0.2), angle=math.pi / 2,
                           velocity=(0.0, -0.2), depth=0.2, law=law, stiffness=1e6 if law == "hunt_crossley" else 2e4,
                           damping=damping)
    return Scenario(q0=q0, v0=REST, t_end=t_end, impact=target, contact_link=2, contact_s=1.0)


def total_momentum(robot, res):
    target = res.target
    return res.p + 50.0 * target[3:5]


@pytest.mark.parametrize("law", ["hunt_crossley", "spring_damper"])
def test_contact_conserves_total_momentum_and_separates(table1, law):
    res = run_scenario(table1, contact_scenario(table1, law), "free")
    m = res.metrics
    ptot = total_momentum(table1, res)
    assert np.abs(ptot - ptot[:, :1]).max() < 1e-8
    ta, tb = res.impact_window_s
    assert abs(ta - 0.1) < 1e-6                         # 0.02 m gap closed at 0.2 m/s
    assert 0 < tb - ta < 0.2 and m.separation_velocity_m_s > 0
    # the robot received the impulse the target lost
    dp_target = 50.0 * (res.target[3:5, -1] - res.target[3:5, 0])
    assert np.allclose(-dp_target, m.applied_impulse_Ns, atol=1e-8)
    assert m.applied_impulse_Ns[1] < 0


def test_hunt_crossley_restitution(table1):
    """Hunt-Crossley with damping c: restitution e ~ 1 - 2 c v_in / 3 (small c v_in), whatever the masses."""
    for ctrl in ("free", "ic2"):
        res = run_scenario(table1, contact_scenario(table1, damping=0.3), ctrl)
        e = res.metrics.separation_velocity_m_s / 0.2
        assert abs(e - (1 - 2 * 0.3 * 0.2 / 3)) < 0.01


def test_contact_ic2_cuts_reactions(table1):
    runs = simulate_many(table1, contact_scenario(table1), ["free", "ic2"])
    red = 1 - np.array(runs["ic2"].metrics.peak("impact")) / np.array(runs["free"].metrics.peak("impact"))
    assert np.all(red > 0.8)


# ---------------------------------------------------------------------- integrators, verify_impact
def test_integrators_agree(table1):
    a = run_scenario(table1, fig11(shape="half_sine", t_end=0.7), "ic2")
    b = run_scenario(table1, fig11(shape="half_sine", t_end=0.7, integrator="scipy", method="DOP853"), "ic2")
    assert np.allclose(a.metrics.peak("impact"), b.metrics.peak("impact"), rtol=1e-6)
    assert np.allclose(a.q[:, -1], b.q[:, -1], atol=1e-8)


def test_verify_impact_matches_impulse_model(table1, table1_mb):
    q = np.array([0.0, 0.0, 0.0, -math.pi / 2, math.pi / 2])
    out = verify_impact(table1, q, np.zeros(5), 2, 0.9, [0.0, 5.0], 1e-3, controllers=("free", "ic2"),
                        saturate=False)
    ref = np.asarray(table1_mb.impact(2, "free")(q=q, v=np.zeros(5), p=[0.9, 0.0], P=[0.0, 5.0],
                                                 dtau=np.zeros(3))["omega"]).ravel()
    free, ic2 = out["free"].metrics, out["ic2"].metrics
    assert np.allclose(free.omega_tilde, ref, atol=0.01)
    assert max(ic2.omega_tilde) < 0.01
    assert ic2.saturated_fraction > 0.5        # commanded beyond the limits (not clipped here)
    assert free.saturated_fraction == 0.0
    # the commanded peak during the pulse: the impulse model's IC2 torque impulse spread over the
    # 1 ms half-sine (peak = pi / 2 x mean)
    dtau = np.abs(np.asarray(table1_mb.ic2(q, [0.9, 0.0], [0.0, 5.0])).ravel())
    assert np.allclose(out["ic2"].peak_commanded_impact(), math.pi / 2 * dtau / 1e-3, rtol=0.02)
    # with the motors' 50 N m limits, IC2 cannot follow a 5 N s, 1 ms pulse
    sat = verify_impact(table1, q, np.zeros(5), 2, 0.9, [0.0, 5.0], 1e-3, controllers=("ic2",))
    assert sat["ic2"].metrics.saturated_fraction > 0.5 and max(sat["ic2"].metrics.omega_tilde) > 0.05
    assert np.abs(sat["ic2"].tau).max() <= 50.0 * (1 + 1e-12)


def test_other_robots_run(table1):
    """A three-link chain with a thruster base: CTC has no unactuated coordinates there."""
    r = planar_chain([10, 8, 5], [1.0, 0.6, 0.3], [0.4, 0.35, 0.3], [1.0, 0.9, 0.8], actuation="thrusters")
    pulse = ForcePulse(link=3, s=0.8, magnitude=20.0, duration=0.05, t0=0.1)
    sc = Scenario(q0=(0, 0, 0, -1.0, 1.2, 1.3), v0=(0,) * 6, t_end=0.3, impact=pulse)
    runs = simulate_many(r, sc, ["free", "ctc", "ic2"])
    assert all(x.success for x in runs.values())
    assert np.allclose(runs["free"].metrics.momentum_jump_Ns, runs["free"].metrics.applied_impulse_Ns, atol=1e-9)


# ---------------------------------------------------------------------- bad input
BAD = [
    (dict(duration=-0.1), "impact.duration_s.*positive duration"),
    (dict(duration=0.0), "impact.duration_s.*positive duration"),
    (dict(s=1.2), "impact.point.*\\[0, 1\\] m"),
    (dict(s=-0.1), "impact.point"),
    (dict(link=3), "impact.link.*1..2"),
    (dict(link=0), "impact.link"),
    (dict(shape="square"), "impact.shape.*rect, half_sine"),
    (dict(frame="body"), "impact.frame.*space, link"),
    (dict(magnitude=-5.0), "impact.force_N"),
    (dict(t0=0.75), "impact.duration_s.*ends by t_end"),
    (dict(direction=(0.0, 0.0)), "impact.direction"),
]


@pytest.mark.parametrize("change,match", BAD)
def test_bad_pulse_is_a_config_error(table1, change, match):
    kw = dict(link=2, s=1.0, magnitude=100.0, duration=0.1, t0=0.5)
    kw.update(change)
    sc = Scenario(q0=Q_FIG11, v0=REST, t_end=0.8, impact=ForcePulse(**kw))
    with pytest.raises(ConfigError, match=match):
        run_scenario(table1, sc, "free")


@pytest.mark.parametrize("change,match", [
    (dict(q0=(0.0, 0.0, 0.0)), r"state: expected 5 finite numbers \(base_x_m, base_y_m, base_theta_rad, joint1_rad"),
    (dict(v0=(0.0,) * 6), r"state: expected 5 finite numbers \(base_x_m_s, .*joint2_rad_s\)"),
    (dict(t_end=-1.0), "simulation.t_end"),
    (dict(integrator="euler"), "simulation.integrator"),
    (dict(dt_out=0.0), "simulation.output_step_s"),
])
def test_bad_scenario_is_a_config_error(table1, change, match):
    sc = fig11(**{k: v for k, v in change.items() if k not in ("q0", "v0", "t_end")})
    sc = dataclasses.replace(sc, **change)
    with pytest.raises(ConfigError, match=match):
        run_scenario(table1, sc, "free")


@pytest.mark.parametrize("name", ["ic3", "IC2", "", "pid"])
def test_unknown_controller_is_a_config_error(table1, name):
    with pytest.raises(ConfigError, match="controller.*one of free, locked"):
        run_scenario(table1, fig11(), name)


@pytest.mark.parametrize("kw,match", [
    (dict(impulse_vector=[0.0, 0.0]), "impulse_vector"),
    (dict(duration=-1e-3), "duration"),
    (dict(s=1.5), "impact.point"),
])
def test_bad_verify_impact_input(table1, kw, match):
    args = dict(q=Q_FIG11, v=REST, link=2, s=1.0, impulse_vector=[0.0, 1.0], duration=1e-3)
    args.update(kw)
    with pytest.raises(ConfigError, match=match):
        verify_impact(table1, **args)


def offset_link_problem(tmp_path, impact):
    """A problem file for a two-link robot whose last CM is 0.1 m off the link axis."""
    import yaml

    links = [{"name": f"link{i + 1}", "mass": m, "inertia": I, "cm": 0.3, "cm_offset": o, "joint_distance": 1.0,
              "length": 1.0} for i, (m, I, o) in enumerate(((30.0, 3.33, 0.0), (20.0, 2.5, 0.1)))]
    data = {"robot": {"name": "offset", "kind": "planar",
                      "base": {"mass": 300.0, "inertia": 50.0, "mount": [0.5, 0.5], "actuation": "free"},
                      "links": links},
            "state": {"q_deg": [-90, 90]}, "impact": impact, "simulation": {"t_end": 0.002}}
    p = tmp_path / "offset.yaml"
    p.write_text(yaml.safe_dump(data))
    return ProblemFile(p)


def test_point_cop_and_angle_follow_the_joint_cm_line_of_an_offset_link(tmp_path):
    """`point: cop` on a link whose CM is off its axis is the true CoP (on the joint-CM line), and
    `angle_deg: 90` is normal to that line: a short pulse there leaves the joints unloaded, while
    the axis point at l_cop with a force normal to the axis does not."""
    impact = {"link": 2, "point": "cop", "angle_deg": 90, "force_N": 1000.0, "duration_s": 0.002}
    pf = offset_link_problem(tmp_path, impact)
    robot = pf.robot
    sc = scenario_from_problem(pf)
    last = robot.links[1]
    assert sc.impact.s == pytest.approx(last.l_cop * math.cos(last.cm_angle), abs=1e-15)
    assert sc.impact.offset == pytest.approx(last.l_cop * math.sin(last.cm_angle), abs=1e-15)
    at_cop = run_scenario(robot, sc, "free").metrics.omega_tilde
    axis = dict(impact, point=last.l_cop, angle_deg=90 - math.degrees(last.cm_angle))
    off_cop = run_scenario(robot, scenario_from_problem(offset_link_problem(tmp_path, axis)), "free").metrics.omega_tilde
    assert max(at_cop) < 0.01 and max(off_cop) > 0.05, (at_cop, off_cop)
    # the same point as [x, y] in the link frame, and a direction in link axes normal to the joint-CM line
    local = dict(impact, point=[sc.impact.s, sc.impact.offset])
    del local["angle_deg"]
    local.update(direction=[-math.sin(last.cm_angle), math.cos(last.cm_angle)], direction_axes="link")
    again = scenario_from_problem(offset_link_problem(tmp_path, local))
    assert (again.impact.s, again.impact.offset) == (sc.impact.s, sc.impact.offset)
    assert again.impact.angle == pytest.approx(sc.impact.angle, abs=1e-15)


# ---------------------------------------------------------------------- the contact law alone
@pytest.mark.parametrize("law", ["spring_damper", "hunt_crossley"])
@pytest.mark.parametrize("delta,rate", [(1e-3, 0.2), (2e-3, -0.5), (-1e-3, 0.3), (1e-3, -50.0)])
def test_contact_law_closed_form(law, delta, rate):
    """A point at x = delta moving at +rate into a face at x = 0 (outward normal -x, target at rest):
    F = max(0, k d + c d') or max(0, k d^e (1 + c d')) along -x when d > 0, else 0; the target
    gets the opposite force and, for a point off its CM line, the moment of it."""
    import casadi as ca

    from planner import contact

    k, c, e = 2e4, (30.0 if law == "spring_damper" else 0.4), 1.5
    tgt = ContactTarget(mass=10.0, inertia=2.0, position=(0.3, 0.0), depth=0.3, law=law, stiffness=k, damping=c,
                        exponent=e)
    p = {n: ca.SX.sym(n) for n in contact.PARAMETERS}
    q, v = ca.SX.sym("q", 2), ca.SX.sym("v", 2)
    x_t = ca.SX.sym("x_t", contact.TARGET_STATES)
    r_p = q + ca.DM([0.0, 0.05])                               # 5 cm above the target's CM line
    law_ex = contact.contact_law(p, q, v, x_t, r_p)
    f = ca.Function("f", [q, v, x_t, *p.values()], [law_ex.force, law_ex.target_dot, law_ex.gap])
    F, xdot, gap = f([delta, 0.0], [rate, 0.0], tgt.initial_state(), *tgt.parameters().values())
    F, xdot = np.asarray(F).ravel(), np.asarray(xdot).ravel()
    if law == "spring_damper":
        fn = max(0.0, k * delta + c * rate) if delta > 0 else 0.0
    else:
        fn = max(0.0, k * delta**e * (1 + c * rate)) if delta > 0 else 0.0
    assert float(gap) == pytest.approx(-delta, abs=1e-15)
    np.testing.assert_allclose(F, [-fn, 0.0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(xdot[3:5], [fn / 10.0, 0.0], rtol=1e-12, atol=1e-12)
    # moment about the target CM of +fn x at (delta - 0.3, 0.05) from it: -0.05 fn
    assert xdot[5] == pytest.approx(-0.05 * fn / 2.0, rel=1e-12, abs=1e-12)


def test_plan_check_saturates_at_the_robots_actuator_limits(table1):
    """check_robot: the problem's limits (joint torques, wheel) on the robot's actuators, the IC2
    cap on every N m actuator, thruster forces untouched; Robot.torque_limits is what saturates."""
    from types import SimpleNamespace

    from planner.problem import with_limits
    from planner.simulation import check_robot

    def problem(robot, cap, ic2=True, torque=(30.0, 35.0), wheel=45.0):
        # a plan problem's robot carries its limits: section (planner.problem.with_limits)
        return SimpleNamespace(robot=with_limits(robot, torque=torque, wheel_torque=wheel),
                               impact_mode=SimpleNamespace(is_ic2=ic2, torque_limit=cap))

    assert check_robot(problem(table1, math.inf)).torque_limits == (45.0, 30.0, 35.0)
    assert check_robot(problem(table1, 32.0)).torque_limits == (32.0, 30.0, 32.0)
    assert check_robot(problem(table1, 32.0, ic2=False)).torque_limits == (45.0, 30.0, 35.0)
    thr = planar_chain([10, 8], [1.0, 0.6], [0.4, 0.35], [1.0, 0.9], actuation="thrusters")
    thr = dataclasses.replace(thr, base=dataclasses.replace(thr.base, thrust_limit=80.0))
    lim = check_robot(problem(thr, 20.0, torque=(50.0, 50.0), wheel=60.0)).actuators
    assert [(a.name, a.unit, a.limit) for a in lim] == [("thrust_x", "N", 80.0), ("thrust_y", "N", 80.0),
                                                         ("thrust_torque", "Nm", 20.0), ("joint1", "Nm", 20.0),
                                                         ("joint2", "Nm", 20.0)]
