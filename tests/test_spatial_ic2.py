"""Spatial IC2 (physics notes, "Spatial IC2"): the closed-form couple rule and the regularised
least-squares actuator impulse, checked against Pinocchio's impulse response, conservation,
the planar IC2 (a planar robot written as a spatial one) and the normal equations."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dynamics import Multibody
from dynamics.spatial import SpatialMultibody
from dynamics.spatial.cop import eq35_printed_l_n, link_cop
from dynamics.spatial.model import from_planar
from spatial_cases import random_robot, random_state
from test_spatial_impulse import reference

TOL = 1e-9


def arr(x):
    return np.array(x, dtype=float)


def case(seed, actuation):
    rng = np.random.default_rng(900 + seed)
    robot = random_robot(rng, actuation=actuation)
    q, v, _ = random_state(rng, robot)
    link = robot.links[-1]
    a, b = np.zeros(3), np.array(link.next_xyz)
    p = a + rng.uniform(0, 1) * (b - a) + rng.normal(size=3) * 0.05
    return rng, robot, SpatialMultibody(robot), q, v, p


@pytest.mark.slow
@pytest.mark.parametrize("seed,actuation", [(s, a) for s in range(6) for a in ("reaction_wheels", "thrusters")])
def test_ic2_zeroes_every_joint_force_and_leaves_only_the_uncompensable_part(seed, actuation):
    rng, robot, mb, q, v, p = case(seed, actuation)
    n = robot.n
    P = rng.normal(size=3) * 10
    rule = mb.ic2(q=q, p=p, P=P)
    s, P_s = arr(rule["s"]).ravel(), arr(rule["P_s"]).ravel()
    assert abs(np.linalg.norm(s) - 1) < 1e-12 and np.allclose(P_s, (P @ s) * s, atol=1e-12 * 10)
    dtau = arr(rule["dtau"]).ravel()
    imp = mb.impact(n, "actuated")
    # P along s: no force at any joint, the inboard bodies do not move (Pinocchio's KKT + RNEA)
    dv, f, tau, *_ = reference(robot, q, v, n, p, P_s, arr(mb.ic2(q=q, p=p, P=P_s)["dtau"]).ravel(),
                               ("actuated",) * n)
    assert np.abs(f[0:3]).max() <= TOL * 10
    assert np.abs(dv[:5 + n]).max() <= TOL * 10
    # any P: what remains is the free-joint response to P - P_s at the CoP point X
    out = imp(q=q, v=v, p=p, P=P, dtau=dtau)
    ref = mb.impact(n, "free")(q=q, v=v, p=arr(rule["cop"]).ravel(), P=P - P_s, dtau=np.zeros(len(robot.actuated)))
    assert np.allclose(arr(out["N"]), arr(ref["N"]), atol=TOL * 10)
    # each motor supplies the axial part of the couple; the wheels (or the thruster torques) the couple
    couple = arr(rule["couple"]).ravel()
    axes = arr(mb.fk(q)[2])
    R0 = arr(mb.fk(q)[0])[:, 0:3]
    base = dict(zip(robot.actuated, dtau))
    assert np.allclose([base[6 + i] for i in range(n)], couple @ axes, atol=1e-12 * 100)
    assert np.allclose([base[d] for d in (3, 4, 5)], R0.T @ couple, atol=1e-12 * 100)
    if actuation == "thrusters":
        assert [base[d] for d in (0, 1, 2)] == [0, 0, 0]
    # conservation: dp = P; dL about the origin = r_C x P + the wheel couple on the base
    C = arr(out["point"]).ravel()
    assert np.allclose(arr(out["dp"]).ravel(), P, atol=TOL * 10)
    assert np.allclose(arr(out["dL"]).ravel(), np.cross(C, P) + couple, atol=TOL * 100)


def test_ic2_of_a_planar_robot_as_spatial_is_the_planar_ic2(table1):
    """Table 1 (reaction wheel) written as a spatial robot: IC2 torque impulses, reactions and jumps to 1e-12."""
    rng = np.random.default_rng(7)
    robot = table1
    n = robot.n
    sp = from_planar(robot)
    mp, ms = Multibody(robot), SpatialMultibody(sp)
    for _ in range(5):
        q = np.r_[rng.normal(size=2), rng.uniform(-3, 3), rng.uniform(-2, 2, n)]
        th = q[2]
        qs = np.r_[q[0], q[1], 0.0, 0.0, 0.0, np.sin(th / 2), np.cos(th / 2), q[3:]]
        p2 = np.r_[rng.uniform(0, robot.links[-1].length), rng.uniform(-0.1, 0.1)]
        P2 = rng.normal(size=2) * 5
        dp = arr(mp.ic2(q=q, p=p2, P=P2)["dtau"]).ravel()
        ds = arr(ms.ic2(q=qs, p=np.r_[p2, 0.0], P=np.r_[P2, 0.0])["dtau"]).ravel()
        # spatial order wheel_x, wheel_y, wheel_z, joints; planar wheel, joints
        assert np.abs(ds[0:2]).max() <= 1e-12 and np.allclose(ds[2:], dp, rtol=1e-12, atol=1e-12)
        vp = np.zeros(3 + n)
        ap = mp.impact_analysis(n, "ic2")(q=q, v=vp, p=p2, P=P2, dtau=np.zeros(len(robot.actuated)))
        asp = ms.impact(n, "actuated")(q=qs, v=np.zeros(sp.nv), p=np.r_[p2, 0.0], P=np.r_[P2, 0.0], dtau=ds)
        assert np.allclose(arr(asp["N_local"])[0:2], arr(ap["N_local"]), atol=1e-12)
        assert np.allclose(arr(asp["dv"]).ravel()[6:], arr(ap["dv"]).ravel()[3:], atol=1e-12)
        assert abs(float(asp["dv"][5]) - float(ap["dv"][2])) <= 1e-12


@pytest.mark.parametrize("seed", range(4))
def test_least_squares_meets_its_normal_equations_and_beats_ic2(seed):
    rng, robot, mb, q, v, p = case(seed, "reaction_wheels")
    n, nact = robot.n, len(robot.actuated)
    P = rng.normal(size=3) * 10
    imp = mb.impact(n, "actuated")

    def forces(dtau):
        return arr(imp(q=q, v=v, p=p, P=P, dtau=dtau)["N"]).ravel(order="F")

    F0 = forces(np.zeros(nact))
    G = np.column_stack([forces(e) - F0 for e in np.eye(nact)])   # affine: exact columns
    ls = mb.ic2_ls(n)
    for mu in (1e-4, 1e-1):
        out = ls(q=q, v=v, p=p, P=P, mu=mu)
        x = arr(out["dtau"]).ravel()
        ref = np.linalg.solve(G.T @ G + mu * np.eye(nact), -G.T @ F0)
        assert np.allclose(x, ref, rtol=1e-8, atol=1e-9)
        assert np.allclose(arr(out["N"]).ravel(order="F"), forces(x), atol=1e-9)
        assert float(out["objective"]) == pytest.approx(np.sum(forces(x) ** 2), rel=1e-9, abs=1e-12)
        assert float(out["objective_free"]) == pytest.approx(np.sum(F0 ** 2), rel=1e-9)
        x_ic2 = arr(mb.ic2(q=q, p=p, P=P)["dtau"]).ravel()
        cost = lambda y: np.sum(forces(y) ** 2) + mu * y @ y  # noqa: E731
        assert cost(x) <= cost(x_ic2) + 1e-9 and cost(x) <= cost(np.zeros(nact)) + 1e-9
    # more regularisation, smaller impulses
    small = arr(ls(q=q, v=v, p=p, P=P, mu=1.0)["dtau"]).ravel()
    assert np.linalg.norm(small) <= np.linalg.norm(x) + 1e-12


def test_ic2_has_no_answer_for_a_cm_on_the_last_axis():
    rng, robot, mb, q, v, p = case(0, "reaction_wheels")
    last = dataclasses.replace(robot.links[-1], cm=tuple(0.3 * np.array(robot.links[-1].axis)))
    robot = dataclasses.replace(robot, links=robot.links[:-1] + (last,))
    out = SpatialMultibody(robot).ic2(q=q, p=p, P=[1.0, 2.0, 3.0])
    assert np.isnan(arr(out["dtau"])).all()


def test_printed_eq35_is_off_by_rho_and_leaves_a_reaction(table1):
    """Eq. (35) printed with I^o_tt puts the plane rho beyond the corrected one; a fixed-pivot impact there
    leaves a joint force (Table 1's link 2 in 3-D: F/P = 0.419)."""
    sp = from_planar(table1)
    for link in sp.links:
        c = link_cop(link)
        assert eq35_printed_l_n(link) == pytest.approx(c.l_n + c.rho, rel=1e-12)
    link = sp.links[1]
    c = link_cop(link)
    m, rho = link.mass, c.rho
    I_o = link.inertia[2][2] + m * rho ** 2
    for l_n, expect in ((c.l_n, 0.0), (eq35_printed_l_n(link), 0.419)):
        w = l_n / I_o                      # unit impulse normal to the joint-CM line, fixed pivot
        assert abs(m * rho * w - 1.0) == pytest.approx(expect, abs=5e-4)


@pytest.mark.parametrize("seed", range(5))
def test_corrected_l_n_is_the_eq34_closed_form_and_meets_the_corrected_eq35(seed):
    """dynamics.percussion's closed forms (eq. 34, the corrected eq. 35) agree with link_cop's l_n; the printed
    form with I^o_tt is l_n + rho and fails the corrected eq. (35) by m rho^2 / m = rho^2."""
    import dynamics.percussion as pc  # noqa: PLC0415

    rng = np.random.default_rng(40 + seed)
    link = random_robot(rng, n=3).links[1]
    c = link_cop(link)
    R = np.asarray(c.frame)
    r_b = R.T @ np.asarray(link.cm)
    r_p = np.r_[r_b[0], r_b[1], 0.0]                     # the CM projected on the {ns} plane
    I_o = np.asarray(pc.parallel_axis_3d(R.T @ np.asarray(link.inertia) @ R, link.mass, r_p))
    l34 = np.asarray(pc.l_cop_3d(I_o, link.mass, r_p)).ravel()
    assert abs(l34[0] - c.l_n) <= 1e-12 * c.l_n and abs(l34[1]) <= 1e-12
    for l_n, residual in ((c.l_n, 0.0), (eq35_printed_l_n(link), c.rho ** 2)):
        res = pc.cop_residuals_3d(I_o, link.mass, r_p, [l_n, 0, 0], [l_n, 0, 0], [0, 1, 0])
        assert float(res.eq35) == pytest.approx(residual, abs=1e-12)
