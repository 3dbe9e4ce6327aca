"""Stage 1, the impact pose: regression on the optimal poses, checked independently of the NLP.

Independent checks use a fresh Multibody (not the one inside the NLP), the closed forms of
the paper (eq. 7, eq. 12) and a velocity-jump solve written here with numpy: M dv = J^T P
(+ S^T dtau), and the joint reactions from the momentum balance of the outboard links
(N_i = sum_{k >= i} m_k dv_cm,k - P), not from the library's backward pass.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dynamics import Multibody, codegen
from planner import pose as P
from planner.problem import BasePlacement, ImpactMode, Target, problem_from_file, replace
from planner.vocabulary import Status

from conftest import PROBLEMS
from pose_generators import reactions_numpy

DEG = math.pi / 180


@pytest.fixture(scope="module")
def plan_problem():
    return problem_from_file(PROBLEMS / "table1_plan.yaml")


@pytest.fixture(scope="module")
def tip_problem():
    return problem_from_file(PROBLEMS / "table1_tip.yaml")


@pytest.fixture(scope="module")
def fresh_mb(plan_problem):
    return Multibody(plan_problem.robot)


def wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


def link_angle(q, k):
    """Absolute angle of link k: theta_b + q_1 + ... + q_k."""
    return q[2] + sum(q[3:3 + k])


def independent_reactions(mb, robot, q, s, Pvec, dtau=None):
    """Omega~ per joint and dv from numpy (free joints): tests/pose_generators.reactions_numpy."""
    return reactions_numpy(mb, robot, q, s, np.asarray(Pvec, float), dtau, with_dv=True)


def test_table1_cop_pose(plan_problem, fresh_mb):
    """Segment containing the CoP, free joints: contact at the CoP, q2 = 90 deg, normal impact, zero reactions."""
    pb = plan_problem
    res = P.solve_pose(pb)
    assert res.success and res.status is Status.SUCCESS, res.message
    q = np.asarray(res.q)
    l_cop = 0.3 + 2.5 / (20 * 0.3)                         # eq. (12), Table 1 link 2
    assert abs(res.s - l_cop) < 1e-3 and abs(res.s - 0.7167) < 1e-3
    assert abs(abs(wrap(q[4])) - math.pi / 2) < 0.1 * DEG
    # Normal impact: the impulse direction is perpendicular to link 2's axis.
    th2 = link_angle(q, 2)
    n = np.asarray(pb.target.normal)
    angle = math.degrees(math.acos(abs(np.dot([math.cos(th2), math.sin(th2)], n))))
    assert abs(angle - 90.0) < 0.1
    # The contact point is the target point, and the system CM is where momentum keeps it.
    r = np.array(fresh_mb.point(2)(q, [res.s, 0.0])[0]).ravel()
    assert np.allclose(r, pb.target.point, atol=1e-7)
    c0 = np.array(fresh_mb.system_cm(pb.state.q)).ravel()
    assert np.allclose(np.array(fresh_mb.system_cm(q)).ravel(), c0, atol=1e-7)
    # Exact Omega~ at both joints, evaluated independently of the NLP.
    om, dv = independent_reactions(fresh_mb, pb.robot, q, res.s, np.asarray(pb.impulse_vector))
    assert np.all(om <= 1e-6) and np.all(np.asarray(res.omega) <= 1e-6)
    out = fresh_mb.impact(2, "free")(q=q, v=np.zeros(5), p=[res.s, 0], P=pb.impulse_vector, dtau=np.zeros(3))
    assert np.all(np.array(out["omega"]) <= 1e-6)
    # Nothing inboard moves (CoP impact on a free-floating chain): base and joint 1 rates unchanged.
    assert np.max(np.abs(dv[:4])) < 1e-6
    # Every guideline is reported; the design one cannot be met by Table 1 (joint 2 at 1.0 m, CoP 0.67 m).
    assert res.guidelines["joint_at_cop"].residual == pytest.approx([1.0 - (0.3 + 3.33 / 9.0)], abs=1e-12)
    assert not res.guidelines["joint_at_cop"].met
    # Every family of sign patterns was considered; the pose's own (q2 = +90 deg) was solved.
    assert res.search["families"] == 4 and sum(res.search["pruned"].values()) + res.search["starts"] >= 4
    assert res.start.startswith("links +,")


def test_tip_only_pose(tip_problem, fresh_mb):
    """Tip-only contact: normal links and normal impact hold; Omega~ equals the impact analysis at that pose."""
    pb = tip_problem
    res = P.solve_pose(pb)
    assert res.success, res.message
    q = np.asarray(res.q)
    assert res.s == pytest.approx(1.0, abs=1e-12)
    assert abs(abs(wrap(q[4])) - math.pi / 2) <= 0.0101 * DEG
    th2 = link_angle(q, 2)
    n = np.asarray(pb.target.normal)
    phi = math.acos(np.clip(np.dot([math.cos(th2), math.sin(th2)], -n), -1, 1))
    assert abs(math.degrees(phi) - 90) <= 0.0101
    om, _ = independent_reactions(fresh_mb, pb.robot, q, 1.0, n * pb.impact.impulse)
    assert np.allclose(res.omega, om, rtol=1e-9, atol=1e-12)
    out = fresh_mb.impact(2, "free")(q=q, v=np.zeros(5), p=[1.0, 0], P=n, dtau=np.zeros(3))
    assert np.allclose(res.omega, np.array(out["omega"]).ravel(), rtol=1e-12)
    assert np.all(om > 0.3)                                 # away from the CoP the reactions cannot vanish
    # eq. (7) beside it: single link 2 on a fixed pivot, hit at l = 1.0 m.
    link = pb.robot.links[1]
    c = 1.0 * link.cm * link.mass / (link.inertia + link.mass * link.cm**2)       # eq. (8) at l = 1 m
    w7 = math.sqrt(1.0 + (c * c - 2.0 * c) * math.sin(phi) ** 2)                  # eq. (7) written out
    assert res.omega_eq7[1] == pytest.approx(w7, rel=1e-9)
    # With normal links the joint-2 reaction is along link 1: joint 1 sees it as an axial load
    # (eq. 7 fixed-pivot chain gives the same value at both joints).
    assert res.omega_eq7[0] == pytest.approx(res.omega_eq7[1], rel=1e-6)


def test_tip_ic2_torque_impulse(tip_problem, fresh_mb):
    """IC2 at the tip: torque impulse (l_cop - l) x normal impulse at every joint and the wheel; reactions vanish."""
    pb = replace(tip_problem, impact_mode=ImpactMode("ic2"))
    res = P.solve_pose(pb)
    assert res.success, res.message
    q = np.asarray(res.q)
    th2 = link_angle(q, 2)
    Pvec = np.asarray(pb.impulse_vector)
    p_perp = np.dot(Pvec, [-math.sin(th2), math.cos(th2)])  # impulse component normal to link 2
    expected = (pb.robot.links[1].l_cop - 1.0) * p_perp
    assert pb.robot.actuated == (2, 3, 4)                   # wheel, joint 1, joint 2
    assert np.allclose(res.dtau, expected, rtol=1e-10, atol=1e-14)
    assert abs(expected) == pytest.approx(0.2833, abs=1e-4)
    om, dv = independent_reactions(fresh_mb, pb.robot, q, 1.0, Pvec, dtau=res.dtau)
    # Not exactly 0: the base-jump term (~282, flat to 1e-7 over the 0.01 deg bands) places the
    # pose up to ~4e-4 deg from exactly normal, which leaves Omega~ ~1e-6 (0.3 without IC2).
    assert np.all(om < 1e-5) and np.allclose(res.omega, om, rtol=1e-6, atol=1e-12)
    assert np.max(np.abs(dv[:4])) < 1e-6                    # only link 2 moves; the wheel takes the momentum


def test_locked_joints_react_as_one_rigid_body(tip_problem, fresh_mb):
    """All joints locked: the robot is one rigid body; Omega~ from the rigid-body impulse response."""
    pb = replace(tip_problem, impact_mode=ImpactMode("locked"))
    res = P.solve_pose(pb)
    assert res.success, res.message
    q, robot = np.asarray(res.q), pb.robot
    Pvec = np.asarray(pb.impulse_vector)
    masses = [robot.base.mass] + [l.mass for l in robot.links]
    inertias = [robot.base.inertia] + [l.inertia for l in robot.links]
    cms = np.array(fresh_mb.fk(q)[1]).reshape(2, robot.n + 1, order="F").T
    c = np.average(cms, axis=0, weights=masses)
    I = sum(Ik + m * np.sum((ck - c) ** 2) for m, Ik, ck in zip(masses, inertias, cms))
    r = np.asarray(res.contact_point) - c
    dw = (r[0] * Pvec[1] - r[1] * Pvec[0]) / I
    dvc = [Pvec / sum(masses) + dw * np.array([-(ck - c)[1], (ck - c)[0]]) for ck in cms]
    om = [np.linalg.norm(sum(masses[k] * dvc[k] for k in range(i, robot.n + 1)) - Pvec) for i in (1, 2)]
    assert np.allclose(res.omega, om, rtol=1e-9)
    assert np.all(np.asarray(res.omega) > np.asarray(P.solve_pose(tip_problem).omega))   # locking hurts here


def test_ic2_torque_limit_is_a_constraint(tip_problem):
    """An IC2 torque limit below (l_cop - l) |P| cannot allow a normal tip impact: infeasible, limit held."""
    pb = replace(tip_problem, impact_mode=ImpactMode("ic2", torque_limit=10.0))   # half-sine peak 10 N m, 0.01 s
    assert pb.ic2_impulse_limit == pytest.approx(0.1 / (math.pi / 2), rel=1e-14)
    res = P.solve_pose(pb)
    assert res.status is Status.INFEASIBLE and not res.success
    assert np.max(np.abs(res.dtau)) <= pb.ic2_impulse_limit + 1e-9
    names = [v["name"] for v in res.violations]
    assert "normal_impact" in names and "normal_impact" in res.message


def test_unreachable_omega_bound_reports_least_violation(tip_problem):
    """Tip-only contact, free joints, Omega~ <= 1e-3: infeasible; the least Omega~ is the tip plan's."""
    pb = problem_from_file(PROBLEMS / "infeasible_bound.yaml")
    res = P.solve_pose(pb)
    assert res.status is Status.INFEASIBLE
    assert [v["name"] for v in res.violations] == ["omega_bound"]
    best = P.solve_pose(tip_problem)             # same pose family with no bound: the least Omega~ there
    assert np.allclose(res.violations[0]["residual"], best.omega, rtol=1e-5)
    assert res.violations[0]["violation"] == pytest.approx(max(best.omega) - 1e-3, rel=1e-5)
    assert res.guidelines["normal_links"].met and res.guidelines["normal_impact"].met


def test_moving_target_is_met_where_it_will_be(plan_problem):
    """A target moving at constant velocity is struck where it is at the contact time stage 1 assumes."""
    pb = plan_problem
    T = P.contact_time(pb)
    assert T == pytest.approx(0.5 * (pb.horizon.t_min + pb.horizon.t_max))
    vel = (0.01, -0.02)
    start = (pb.target.point[0] - vel[0] * T, pb.target.point[1] - vel[1] * T)
    moving = replace(pb, target=replace(pb.target, point=start, velocity=vel))
    a, b = P.solve_pose(pb), P.solve_pose(moving)
    assert b.success and np.allclose(b.contact_point, pb.target.point, atol=1e-7)
    assert np.allclose(a.q, b.q, atol=1e-6)


def test_runner_up_is_a_distinct_valid_pose(plan_problem, fresh_mb):
    """With the base free to be placed, starts reach distinct poses: best and runner-up both valid."""
    pb = replace(plan_problem, base=BasePlacement("free"))
    res = P.solve_pose(pb)
    ru = res.runner_up
    assert res.success and ru is not None and ru.success
    assert ru.objective >= res.objective - 1e-12
    d = np.asarray(ru.q) - np.asarray(res.q)
    assert np.max(np.abs(np.arctan2(np.sin(d[2:]), np.cos(d[2:])))) > 1e-3 or np.max(np.abs(d[:2])) > 1e-3
    for r in (res, ru):
        om, _ = independent_reactions(fresh_mb, pb.robot, r.q, r.s, np.asarray(pb.impulse_vector))
        assert np.all(om < 1e-6)


def test_naive_formulation_finds_the_same_pose(plan_problem):
    """The benchmark's baseline (M inverted symbolically, interpreted) agrees with the exact one."""
    # Both solved to 1e-12: near the CoP pose the objective is ~1e-14 over a few microradians, so
    # at the default 1e-10 each solve stops ~5e-6 rad from the optimum along a path of its own
    # (the stacked exact solve and the per-start naive one differ by 4.5e-6, and the naive one
    # re-solved to 1e-12 moves 4.3e-6 while the exact one moves 2e-7). At 1e-12 the comparison
    # is between the formulations, not between two stopping points.
    tight = replace(plan_problem, solver=replace(plan_problem.solver, tol=1e-12))
    a = P.solve_pose(tight)
    b = P.solve_pose(tight, compile=False, formulation="naive")
    assert b.success and np.allclose(a.q, b.q, atol=1e-6) and a.s == pytest.approx(b.s, abs=1e-7)


def test_solver_options_reach_ipopt(plan_problem):
    """max_iter from the problem's solver section is honoured (not a cached solver's)."""
    P.solve_pose(plan_problem)
    short = replace(plan_problem, solver=replace(plan_problem.solver, max_iter=2))
    res = P.solve_pose(short)
    assert all(s["iterations"] <= 2 for s in res.starts)
    assert all(s["ipopt_status"] == "Maximum_Iterations_Exceeded" for s in res.starts)
    assert not res.success and res.status in (Status.INFEASIBLE, Status.FAILED)


def test_compiled_nlp_is_cached_on_disk(fresh_store, plan_problem, tmp_path, monkeypatch):
    """A second build with an empty in-memory cache loads the library from disk without compiling.

    Proven by the compiler being unavailable for the second build (not by timing it): any call to
    build_library raises, and the libraries on disk are the same files, untouched.
    """
    monkeypatch.setenv("PREIMPACT_CACHE", str(tmp_path))
    first = P.build_nlp(plan_problem)
    assert first.compiled and not first.cache_hit
    assert len(list(tmp_path.glob("pose_*.so"))) == len(P.POSE_UNITS)
    libs = {f: f.stat().st_mtime_ns for f in tmp_path.glob("*.so")}

    def no_compiler(*args, **kwargs):
        raise AssertionError("build_library called although the compiled NLP is cached on disk")

    monkeypatch.setattr(codegen, "build_library", no_compiler)
    monkeypatch.setattr(codegen, "compiler", no_compiler)
    fresh_store.clear()
    second = P.build_nlp(plan_problem)
    assert second.compiled and second.cache_hit
    assert {f: f.stat().st_mtime_ns for f in tmp_path.glob("*.so")} == libs


# ---------------------------------------------------------------- random targets
def _target_from_pose(mb, pb, th_b, q1, sign, s, tilt):
    """Target point and normal that the pose (th_b, q1, q2 = sign 90 deg, s) reaches, normal tilted by ``tilt``."""
    q = np.array([0.0, 0.0, th_b, q1, sign * math.pi / 2])
    c0 = np.array(mb.system_cm(pb.state.q)).ravel()
    q[0:2] += c0 - np.array(mb.system_cm(q)).ravel()
    point = np.array(mb.point(2)(q, [s, 0.0])[0]).ravel()
    th2 = link_angle(q, 2) + tilt
    nrm = np.array([-math.sin(th2), math.cos(th2)])
    j1 = np.array(mb.fk(q)[0]).reshape(2, 2, order="F")[:, 0]
    if np.dot(j1 - point, nrm) < 0:              # outward normal: towards the robot
        nrm = -nrm
    return q, point, nrm


@settings(max_examples=24, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(th_b=st.floats(-1.0, 1.0), q1=st.floats(-1.2, 1.2), sign=st.sampled_from([-1.0, 1.0]),
       s=st.floats(0.1, 1.0), tilt=st.sampled_from([0.0, 0.0, 0.0, 0.05]), bound=st.sampled_from([0.05, 0.5]))
@pytest.mark.slow
def test_random_targets_plan_or_report(plan_problem, fresh_mb, th_b, q1, sign, s, tilt, bound):
    """A plan meeting every hard guideline (checked independently), or a clear infeasibility report."""
    pb0 = plan_problem
    q_gen, point, nrm = _target_from_pose(fresh_mb, pb0, th_b, q1, sign, s, tilt)
    gl = dict(pb0.guidelines, omega_bound=replace(pb0.guidelines["omega_bound"], bound=(bound, bound)))
    pb = replace(pb0, target=Target(point=tuple(point), normal=tuple(nrm), approach_speed=0.05), guidelines=gl)
    res = P.solve_pose(pb)
    Pvec = nrm * pb.impact.impulse
    bounds = np.asarray(pb.guidelines["omega_bound"].bound)
    if res.success:
        q = np.asarray(res.q)
        r = np.array(fresh_mb.point(2)(q, [res.s, 0.0])[0]).ravel()
        assert np.allclose(r, point, atol=1e-7)
        assert pb.contact.s_min - 1e-9 <= res.s <= pb.contact.s_max + 1e-9
        tol_nl = pb.guidelines["normal_links"].tolerance
        assert abs(math.cos(q[4])) <= tol_nl + 1e-9
        th2 = link_angle(q, 2)
        assert abs(np.dot([math.cos(th2), math.sin(th2)], nrm)) <= pb.guidelines["normal_impact"].tolerance + 1e-9
        om, _ = independent_reactions(fresh_mb, pb.robot, q, res.s, Pvec)
        assert np.all(om <= bounds + 1e-9)
        assert np.allclose(om, res.omega, rtol=1e-8, atol=1e-12)
        assert all(l.q_min - 1e-9 <= q[3 + i] <= l.q_max + 1e-9 for i, l in enumerate(pb.robot.links))
    else:
        assert res.status is Status.INFEASIBLE, res.message
        assert res.violations and "no impact pose meets the hard guidelines" in res.message
        for v in res.violations:
            assert v["name"] in res.message and v["violation"] > 0
            if v["name"] == "omega_bound":      # the reported least violation is the pose's own, recomputed
                om, _ = independent_reactions(fresh_mb, pb.robot, res.q, res.s, Pvec)
                assert v["violation"] == pytest.approx(max(om - bounds), rel=1e-6, abs=1e-9)
        # The generating pose meets every geometric hard guideline exactly; if it also met the bound
        # (and lies within the joint limits), the planner had no reason to fail.
        om_gen, _ = independent_reactions(fresh_mb, pb.robot, q_gen, s, Pvec)
        assert tilt != 0.0 or np.any(om_gen > bound - 5e-3)


def test_cm_off_the_axis_puts_the_impact_line_through_the_true_cop(plan_problem):
    """Last link with a lateral CM offset: the CoP lies on the joint-CM line, off the axis the
    contact point lives on. The pose must put the impact line (normal to the joint-CM line)
    through it, which zeroes every reaction (physics notes, "A CM off the link axis")."""
    import dataclasses

    rob = plan_problem.robot
    last = dataclasses.replace(rob.links[-1], cm_offset=0.08)
    robot = dataclasses.replace(rob, links=rob.links[:-1] + (last,))
    pb = replace(plan_problem, robot=robot, base=BasePlacement("free"))
    res = P.solve_pose(pb)
    assert res.success, res.message
    mb = Multibody(robot)
    alpha = math.atan2(0.08, last.cm)
    # The impact line crosses the joint-CM line at s cos(alpha), which must be l_cop (eq. 12 with rho).
    rho = math.hypot(last.cm, 0.08)
    l_cop = rho + last.inertia / (last.mass * rho)
    assert abs(res.s * math.cos(alpha) - l_cop) < 1e-4
    assert abs(res.s - last.l_cop) > 1e-3          # not at l_cop along the axis
    om, _ = independent_reactions(mb, robot, res.q, res.s, np.asarray(pb.impulse_vector))
    assert np.all(om < 1e-6), om
