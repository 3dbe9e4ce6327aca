"""Controllers: each law checked against what it must do, by closed forms or an independent model."""

import dataclasses
import math

import numpy as np
import pytest

from dynamics import ConfigError
from planner.controllers import Controller, controller_from_name, estimate_robot
from planner.friction import Friction
from planner.simulation import ForcePulse, Scenario, multibody, run_scenario
from planner.vocabulary import Phase

Q0 = (0.0, 0.0, 0.0, -math.pi / 2, math.pi / 2)
REST = (0.0,) * 5


def pulse_scenario(t_end=0.8, **kw):
    pulse = ForcePulse(link=2, s=1.0, magnitude=100.0, duration=0.1, t0=0.5)
    return Scenario(q0=Q0, v0=REST, t_end=t_end, impact=pulse, **kw)


def quiet_scenario(q0, v0=REST, t_end=1.0, **kw):
    """No force: a zero-magnitude pulse at the very end."""
    pulse = ForcePulse(link=2, s=1.0, magnitude=0.0, duration=1e-3, t0=t_end - 1e-3)
    return Scenario(q0=q0, v0=v0, t_end=t_end, impact=pulse, **kw)


def test_free_applies_nothing(table1):
    res = run_scenario(table1, pulse_scenario(), "free")
    assert np.all(res.tau == 0.0)


def test_locked_holds_the_joints_and_moves_as_one_rigid_body(table1, table1_mb):
    res = run_scenario(table1, pulse_scenario(t_end=0.7), "locked")
    assert np.abs(res.v[3:]).max() < 1e-9 and np.abs(res.q[3:] - np.array(Q0[3:]).reshape(-1, 1)).max() < 1e-9
    # rigid body: the base velocity jump over the pulse equals the locked impulse model's (the
    # configuration barely changes during 0.1 s of a 350 kg body's motion)
    P = res.metrics.applied_impulse_Ns
    ref = table1_mb.impact(2, "locked")(q=np.array(Q0), v=np.zeros(5), p=[1.0, 0.0], P=P, dtau=np.zeros(3))
    dv_ref = np.asarray(ref["dv"]).ravel()[:3]
    assert np.abs(np.array([*res.metrics.base_velocity_jump_m_s, res.metrics.base_rate_jump_rad_s]) - dv_ref).max() < 0.02 * np.abs(dv_ref).max()
    # the brake torques are what the locked-joint model's Lagrange multipliers say, over the window
    sel = res.phase == Phase.IMPACT
    imp = np.trapezoid(res.tau[1:, sel], res.t[sel], axis=1)
    assert np.allclose(imp, np.asarray(ref["lam"]).ravel(), rtol=0.02)


def test_ctc_gives_the_prescribed_error_dynamics(table1):
    """With M^ = M, eq. (57) makes every actuated error obey e'' + 2 zeta wn e' + wn^2 e = 0:
    e(t) = e0 (1 + wn t) exp(-wn t) for zeta = 1, started away from the reference with zero rate."""
    q0 = np.array(Q0)
    ctrl = Controller("ctc", wn=4.0, zeta=1.0)
    sc = quiet_scenario(tuple(q0), t_end=1.0, saturate=False)
    # the reference is the initial pose; start 0.05 rad away from it on every actuated coordinate
    start = q0 + np.array([0.0, 0.0, 0.05, 0.05, -0.05])
    sc = dataclasses.replace(sc, q0=tuple(start), q_ref=tuple(q0))
    res = run_scenario(table1, sc, ctrl)
    t = res.t
    e_expected = np.outer(np.array([0.05, 0.05, -0.05]), (1 + 4.0 * t) * np.exp(-4.0 * t))
    e = res.q[2:] - q0[2:].reshape(-1, 1)
    assert np.abs(e - e_expected).max() < 1e-6
    # a wrong model (masses and inertias 30 % high) no longer gives the prescribed dynamics
    bad = run_scenario(table1, sc, dataclasses.replace(ctrl, model_error=0.3))
    e_bad = bad.q[2:] - q0[2:].reshape(-1, 1)
    assert np.abs(e_bad - e_expected).max() > 1e-4


def test_pd_torque_law(table1):
    ctrl = Controller("pd", kp=300.0, kd=40.0)
    res = run_scenario(table1, pulse_scenario(t_end=0.7, saturate=False), ctrl)
    act = list(table1.actuated)
    e = np.array(Q0)[act].reshape(-1, 1) - res.q[act]
    expected = 300.0 * e - 40.0 * res.v[act]
    assert np.abs(res.tau - expected).max() < 1e-9
    assert np.abs(res.tau).max() > 1.0


def test_ic2_compensation_closed_form_and_wheel(table1):
    """CoP law: tau = z of (r_CoP - r_IP) x F at every joint and the wheel, at every sample of the pulse."""
    res = run_scenario(table1, pulse_scenario(t_end=0.65), "ic2")
    mb = multibody(table1)
    sel = np.flatnonzero(res.phase == Phase.IMPACT)
    l_cop = table1.links[1].l_cop
    for j in sel[::20]:
        q = res.q[:, j]
        r_cop = np.asarray(mb.point(2)(q, [l_cop, 0.0])[0]).ravel()
        r_ip = np.asarray(mb.point(2)(q, [1.0, 0.0])[0]).ravel()
        d = r_cop - r_ip
        tau = d[0] * res.F[1, j] - d[1] * res.F[0, j]
        assert np.allclose(res.tau[:, j], tau, atol=1e-9)


def test_ic2_reference_law_minimises_reactions(table1):
    """The per-step least-squares law: perturbing its torques never lowers sum |N_i|^2."""
    res = run_scenario(table1, pulse_scenario(t_end=0.65), "ic2-ref")
    mb = multibody(table1)
    rng = np.random.default_rng(0)
    for j in np.flatnonzero(res.phase == Phase.IMPACT)[::25]:
        q, v = res.q[:, j], res.v[:, j]
        # the tip force as a wrench on link 2 at its joint: force, and its moment about the joint
        th = q[2] + q[3] + q[4]
        arm = np.array([math.cos(th), math.sin(th)])
        w = np.zeros((3, 3))
        w[0:2, 2] = res.F[:, j]
        w[2, 2] = arm[0] * res.F[1, j] - arm[1] * res.F[0, j]

        def cost(tau):
            vdot = mb.fd(q, v, tau, w)
            N = np.asarray(mb.reactions(q, v, vdot, w)[0])
            return float(np.sum(N**2))

        c0 = cost(res.tau[:, j])
        for _ in range(5):
            assert cost(res.tau[:, j] + rng.normal(scale=0.5, size=3)) >= c0 - 1e-9
        # and it is at least as good as the closed-form CoP law at this state
        assert c0 <= cost(np.full(3, _cop_tau(table1, mb, q, res.F[:, j]))) + 1e-9


def _cop_tau(robot, mb, q, F):
    l_cop = robot.links[1].l_cop
    d = np.asarray(mb.point(2)(q, [l_cop, 0.0])[0]).ravel() - np.asarray(mb.point(2)(q, [1.0, 0.0])[0]).ravel()
    return d[0] * F[1] - d[1] * F[0]


def test_ic2_without_the_wheel_is_not_enough(table1):
    """Physics notes: with the torque at the last joint only the reactions stay of free-joint order;
    the wheel (and the inboard joints) carrying the same torque is what removes them."""
    free = run_scenario(table1, pulse_scenario(t_end=0.65), "free").metrics.peak("impact")
    ic2 = run_scenario(table1, pulse_scenario(t_end=0.65), "ic2").metrics.peak("impact")
    r_nowheel = dataclasses.replace(table1, base=dataclasses.replace(table1.base, actuation="free"))
    nowheel = run_scenario(r_nowheel, pulse_scenario(t_end=0.65), "ic2").metrics.peak("impact")
    assert max(ic2) < 0.2 * min(free)
    assert nowheel[0] > 3 * ic2[0]          # joint 1's torque now spins the base and loads joint 1


def test_friction_compensation(table1):
    """Ideal compensation (eq. 54) makes IC2 with friction behave as IC2 without; free joints feel the friction."""
    fr = Friction(model="smooth", coulomb=2.0, viscous=1.0, eps=0.01)
    base = run_scenario(table1, pulse_scenario(t_end=0.65), "ic2")
    comp = run_scenario(table1, pulse_scenario(t_end=0.65, friction=fr), "ic2")
    upto = comp.phase != Phase.POST_IMPACT            # the post-impact damping mode does not compensate friction
    assert np.abs(comp.N[:, :, upto] - base.N[:, :, upto]).max() < 1e-6
    half = run_scenario(table1, pulse_scenario(t_end=0.65, friction=dataclasses.replace(fr, compensation=0.0)), "ic2")
    assert np.abs(half.N[:, :, upto] - base.N[:, :, upto]).max() > 0.1
    free0 = run_scenario(table1, pulse_scenario(t_end=0.65), "free")
    free1 = run_scenario(table1, pulse_scenario(t_end=0.65, friction=fr), "free")
    assert np.abs(free1.v[4, -1]) < np.abs(free0.v[4, -1])
    # LuGre: bristles deflect and the friction torque is bounded by the stiction level plus viscous
    lg = Friction(model="lugre", coulomb=2.0, stiction=3.0, viscous=1.0)
    res = run_scenario(table1, pulse_scenario(t_end=0.65, friction=lg), "free")
    rates = np.abs(res.v[3:])
    assert np.all(np.abs(res.tau_fric) <= 3.0 + 1.0 * rates + 30.0 * rates + 1e-6)
    assert np.abs(res.tau_fric).max() > 1.0


def test_saturation_limits_torques(table1):
    r = dataclasses.replace(table1, links=tuple(dataclasses.replace(l, torque_limit=10.0) for l in table1.links),
                            base=dataclasses.replace(table1.base, wheel_torque_limit=10.0))
    assert r.torque_limits == (10.0, 10.0, 10.0)
    res = run_scenario(r, pulse_scenario(t_end=0.65), "ic2")
    assert np.abs(res.tau).max() <= 10.0 + 1e-12
    assert res.metrics.saturated_fraction > 0.9
    full = run_scenario(table1, pulse_scenario(t_end=0.65), "ic2")
    assert max(res.metrics.peak("impact")) > 2 * max(full.metrics.peak("impact"))


def test_estimate_robot_scales_masses(table1):
    est = estimate_robot(table1, 0.2)
    assert est.links[1].mass == pytest.approx(24.0) and est.base.inertia == pytest.approx(60.0)
    assert est.links[1].l_cop == pytest.approx(table1.links[1].l_cop, rel=1e-14)     # CoP depends on ratios only
    assert estimate_robot(table1, 0.0) is table1


@pytest.mark.parametrize("kw,match", [
    (dict(kind="pid"), "controllers.kind.*free, locked, pd, ctc, ic2"),
    (dict(law="magic"), "controllers.law.*cop, eq51, reference"),
    (dict(post="hover"), "controllers.post"),
    (dict(during="later"), "controllers.during"),
    (dict(wn=0.0), "controllers.wn.*positive"),
    (dict(kp=-1.0), "controllers.kp.*non-negative"),
    (dict(model_error=-1.0), "controllers.model_error"),
])
def test_bad_controller_settings(kw, match):
    with pytest.raises(ConfigError, match=match):
        Controller(**kw)


@pytest.mark.parametrize("name", ["ic3", "Free", "ic2-", "all"])
def test_unknown_controller_name(name):
    with pytest.raises(ConfigError, match="controller: expected one of"):
        controller_from_name(name)


@pytest.mark.parametrize("kw,match", [
    (dict(model="dahl"), "friction.model"),
    (dict(coulomb=-1.0), "friction.coulomb"),
    (dict(eps=0.0), "friction.eps"),
    (dict(model="lugre", coulomb=2.0, stiction=1.0), "friction.stiction"),
])
def test_bad_friction(kw, match):
    with pytest.raises(ConfigError, match=match):
        Friction(**kw)


def test_post_impact_glide_follows_its_planned_reference(table1):
    """glide: the CTC tracks v_a(t) = v_a(t1) exp(-(t - t1) / glide_time) from the end of the pulse, exactly
    when the model is right (the reference starts at the post-impact state, so the error stays zero)."""
    ctrl = Controller("ic2", post="glide", glide_time=0.4)
    res = run_scenario(table1, pulse_scenario(t_end=1.2, saturate=False), ctrl)
    post = np.flatnonzero(res.phase == Phase.POST_IMPACT)
    act = list(table1.actuated)
    t1, v1 = res.t[post[0]], res.v[act, post[0]]
    expected = np.outer(v1, np.exp(-(res.t[post] - t1) / 0.4))
    assert np.abs(v1).max() > 0.5
    assert np.abs(res.v[act][:, post] - expected).max() < 1e-6


def test_post_impact_damp_and_absorb_torques(table1):
    for post in ("damp", "absorb"):
        res = run_scenario(table1, pulse_scenario(t_end=0.8), Controller("ic2", post=post, damping=0.7))
        sel = res.phase == Phase.POST_IMPACT
        if post == "damp":
            expected = np.vstack([-0.7 * res.v[3], -0.7 * res.v[3], -0.7 * res.v[4]])
        else:
            expected = np.tile(-0.7 * res.v[4], (3, 1))
        assert np.abs(res.tau[:, sel] - expected[:, sel]).max() < 1e-12
