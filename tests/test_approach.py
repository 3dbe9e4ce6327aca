"""Stage 2 (approach OCP) checked by an independent re-simulation.

The OCP imposes the dynamics in implicit form at collocation stages; every check
below is made on the trajectory that scipy's solve_ivp (rtol 1e-10) integrates on
the explicit forward dynamics (Multibody.fd) under the plan's piecewise-constant
torques: contact point within 1 mm of the target and pose within 0.1 deg of the
plan (both are far tighter in practice, the bounds are the issue's), contact
velocity, momentum (linear, and robot + wheel angular) to 1e-8 relative, every
limit to 1e-6, every hard guideline at the simulated contact state.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dynamics import Multibody, codegen
from dynamics.store import STORE
from planner.approach import RATE_MARGIN, ApproachError, ApproachResult, ApproachSolver, plan_approach
from planner.pose import solve_pose
from planner.problem import Horizon, problem_from_file, replace, with_limits
from planner.resim import resimulate
from planner.vocabulary import Status

from conftest import PROBLEMS

TABLE1 = PROBLEMS / "table1_plan.yaml"


@pytest.fixture(scope="module")
def table1_plan():
    return problem_from_file(TABLE1)


def _tight(p):
    """Torque 0.5 N m (joints and wheel), rate 10 deg/s, 5 s: torque and rate limits become active."""
    robot = with_limits(p.robot, torque=(0.5, 0.5), wheel_torque=0.5, rate=(math.radians(10),) * 2)
    return replace(p, horizon=Horizon(5.0, 5.0, 40), robot=robot)


def _moving(p):
    """The target moves at constant velocity and reaches the problem's point at T = 8 s."""
    vt = np.array([0.01, -0.005])
    tg = dataclasses.replace(p.target, point=tuple(np.array(p.target.point) - 8.0 * vt), velocity=tuple(vt))
    return replace(p, target=tg, horizon=Horizon(8.0, 8.0, 40))


def _free_base(p):
    """No reaction wheel and an initial base rate of 0.1 deg/s: the base drifts while the arm moves."""
    robot = dataclasses.replace(p.robot, base=dataclasses.replace(p.robot.base, actuation="free"))
    v0 = list(p.state.v)
    v0[2] = math.radians(0.1)
    return replace(p, robot=robot, horizon=Horizon(8.0, 8.0, 40), state=dataclasses.replace(p.state, v=tuple(v0)))


CASES = {
    "fixed_T": lambda p: replace(p, horizon=Horizon(8.0, 8.0, 40)),
    "free_T": lambda p: p,  # the file's own horizon: t in [5, 20] s, 30 intervals
    "tight_limits": _tight,
    "moving_target": _moving,
    "free_base": _free_base,
}


_SOLVED: dict = {}


def solved(name, base):
    """Stage 1 then stage 2 (interpreted NLP; the compiled one is compared below) and the re-simulation."""
    if name not in _SOLVED:
        problem = CASES[name](base)
        mb = Multibody(problem.robot)
        pose = solve_pose(problem, mb)
        assert pose.success, pose.message
        res = ApproachSolver(mb, problem, compile=False).solve(problem, pose)
        sim = resimulate(mb, problem, res) if res.success else None
        _SOLVED[name] = (problem, mb, pose, res, sim)
    return _SOLVED[name]


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_resimulation_reaches_contact(name, table1_plan):
    problem, mb, pose, res, sim = solved(name, table1_plan)
    assert isinstance(res, ApproachResult)
    assert res.success and res.status is Status.SUCCESS, res.message
    assert sim.success, sim.message
    # the floors, and the much smaller errors this discretisation actually has
    assert sim.contact_error < 1e-3 and sim.pose_error_deg < 0.1
    assert sim.contact_error < 1e-6, sim.contact_error
    assert sim.pose_error_deg < 1e-4, sim.pose_error_deg
    assert sim.base_position_error < 1e-6
    # contact velocity relative to the target: approach speed along -normal, no tangential part
    tg = problem.target
    vrel = sim.contact_velocity
    n = np.array(tg.normal)
    assert abs(vrel @ n + tg.approach_speed) < 1e-6
    assert abs(vrel @ np.array([-n[1], n[0]])) < 1e-6
    assert np.allclose(res.target_point_T, np.array(tg.point) + np.array(tg.velocity) * res.T, atol=1e-15)


@pytest.mark.parametrize("name", list(CASES))
def test_momentum_is_conserved(name, table1_plan):
    problem, mb, pose, res, sim = solved(name, table1_plan)
    assert sim.momentum_error <= 1e-8 and sim.angular_momentum_error <= 1e-8
    # the plan itself (collocation) keeps it to discretisation accuracy
    scale_p, scale_L = sim.momentum_scales
    m = res.momentum
    dp = np.subtract(m["linear_final_Ns"], m["linear_initial_Ns"])
    assert np.linalg.norm(dp) / scale_p < 1e-7
    assert abs(m["total_angular_final_Nms"] - m["angular_initial_Nms"]) / scale_L < 1e-7


@pytest.mark.parametrize("name", list(CASES))
def test_limits_and_guidelines_hold(name, table1_plan):
    problem, mb, pose, res, sim = solved(name, table1_plan)
    over = {k: v for k, v in sim.limit_excess.items() if v > 1e-6}
    assert not over, over
    for gname, rep in sim.guidelines.items():
        if rep.hard and rep.kind != "design":
            assert rep.met, (gname, rep.residual, rep.tolerance)


def test_tight_limits_are_active(table1_plan):
    """The limits test above can fail: here torque and rate limits are reached."""
    problem, mb, pose, res, sim = solved("tight_limits", table1_plan)
    assert np.max(np.abs(res.tau)) > 0.5 * (1 - 1e-3)
    assert np.max(np.abs(sim.v[3:])) > math.radians(10) * (1 - 2 * RATE_MARGIN)


def test_free_final_time(table1_plan):
    problem, mb, pose, res, sim = solved("free_T", table1_plan)
    hz = problem.horizon
    assert hz.t_min - 1e-9 <= res.T <= hz.t_max + 1e-9
    # the time weight drives T down: it is a decision, not the guess (the middle of the range)
    assert res.T < 0.5 * (hz.t_min + hz.t_max) - 1.0
    assert res.t[-1] == pytest.approx(res.T) and len(res.t) == hz.intervals + 1


def test_free_base_drift_is_compensated(table1_plan):
    """Without a wheel the base turns with the arm and with its initial spin, which stage 1 cannot
    know. The terminal pose is re-optimised: the base attitude ends several guideline bands
    (+-0.01 deg) away from the stage-1 pose and the arm takes the difference up, so that the last
    link's absolute angle (what normal_impact sees) is where the guidelines want it."""
    problem, mb, pose, res, sim = solved("free_base", table1_plan)
    assert "wheel" not in res.robot.actuator_names and res.tau.shape[0] == len(res.robot.actuators)
    d_base = math.degrees(sim.qT[2] - pose.q[2])
    d_last = math.degrees(np.sum(sim.qT[2:]) - np.sum(np.asarray(pose.q)[2:]))
    band = 2 * 0.01  # both poses lie in the normal_impact band, +-0.01 deg wide
    assert abs(d_base) > 2 * band and abs(d_last) <= band + 1e-6
    assert sim.guidelines["normal_impact"].met
    assert abs(res.momentum["angular_initial_Nms"]) > 1e-2  # the spin is real angular momentum, kept to the end
    # kept by the simulation to 1e-8 (test_momentum_is_conserved); by the collocated plan to its
    # discretisation error
    assert sim.angular_momentum_error <= 1e-8
    m = res.momentum
    assert abs(m["angular_final_Nms"] - m["angular_initial_Nms"]) < 1e-5 * abs(m["angular_initial_Nms"])


def test_result_fields(table1_plan):
    problem, mb, pose, res, sim = solved("fixed_T", table1_plan)
    N = problem.horizon.intervals
    nv = problem.robot.nv
    assert res.q.shape == (nv, N + 1) and res.v.shape == (nv, N + 1) and res.tau.shape == (3, N)
    tr = res.trajectory                     # labels from the robot
    assert tr.actuator_keys == ("wheel_Nm", "joint1_Nm", "joint2_Nm") and tr.q_keys[:3] == ("base_x_m", "base_y_m",
                                                                                         "base_theta_rad")
    np.testing.assert_array_equal(tr.q, res.q.T)
    assert np.allclose(res.q[:, 0], problem.state.q) and np.allclose(res.v[:, 0], problem.state.v)
    assert set(res.timings) >= {"build_s", "solve_s"} and res.iterations > 0
    assert res.ipopt_status == "Solve_Succeeded"
    assert np.linalg.norm(res.contact_point - res.target_point_T) < 1e-9
    assert problem.contact.s_min <= res.s <= problem.contact.s_max


def test_compiled_solver_is_cached_and_agrees(table1_plan, monkeypatch):
    problem, mb, pose, res, sim = solved("fixed_T", table1_plan)
    first = ApproachSolver(mb, problem, compile=True)

    def no_compiler(*args, **kwargs):
        raise AssertionError("build_library called although the compiled NLP is cached on disk")

    # The second build must load the library from disk, never reach the C compiler.
    monkeypatch.setattr(codegen, "build_library", no_compiler)
    monkeypatch.setattr(codegen, "compiler", no_compiler)
    again = ApproachSolver(mb, problem, compile=True)
    assert again.build_info["cached"]
    out = again.solve(problem, pose)
    assert out.success, out.message
    assert np.max(np.abs(out.q - res.q)) < 1e-6 and np.max(np.abs(out.tau - res.tau)) < 1e-4
    assert first.build_info["library"] == again.build_info["library"]
    # plan_approach (what `preimpact plan` calls) keeps the solver in memory
    a = plan_approach(mb, problem, pose)
    n_solvers = STORE.info()["approach_solver"]["entries"]
    b = plan_approach(mb, problem, pose)
    assert a.success and b.success and STORE.info()["approach_solver"]["entries"] == n_solvers
    assert np.array_equal(a.q, b.q)     # the same solver object, the same warm start: the same answer


@pytest.mark.slow
def test_infeasible_horizon_names_the_constraint(table1_plan):
    """2 s is too short for 1 N m torques (rates unlimited): the report names the torque limit."""
    robot = with_limits(table1_plan.robot, torque=(1.0, 1.0), wheel_torque=1.0, rate=(100.0, 100.0))
    problem = replace(table1_plan, horizon=Horizon(2.0, 2.0, 40), robot=robot)
    mb = Multibody(problem.robot)
    pose = solve_pose(problem, mb)
    res = ApproachSolver(mb, problem, compile=False).solve(problem, pose)
    assert not res.success and res.status is Status.INFEASIBLE
    assert res.message.startswith("approach infeasible: torque limit of ")
    assert "N m" in res.message and "Ipopt" in res.message
    top = res.violations[0]
    assert top["constraint"].startswith("torque:") and top["amount"] > 1e-3 and top["unit"] == "N m"


@pytest.mark.parametrize("pose, match", [
    (None, "needs a stage-1 pose"),
    ((np.zeros(4), 0.7), "5 finite values"),
    ((np.full(5, np.nan), 0.7), "5 finite values"),
    ((np.zeros(5), float("nan")), "finite s"),
])
def test_bad_pose_is_rejected(pose, match, table1_plan):
    problem = replace(table1_plan, horizon=Horizon(8.0, 8.0, 40))
    solver = ApproachSolver(Multibody(problem.robot), problem, compile=False)
    with pytest.raises(ApproachError, match=match):
        solver.solve(problem, pose)


def test_structure_mismatch_is_rejected(table1_plan):
    problem = replace(table1_plan, horizon=Horizon(8.0, 8.0, 40))
    solver = ApproachSolver(Multibody(problem.robot), problem, compile=False)
    other = replace(problem, horizon=Horizon(8.0, 8.0, 20))
    with pytest.raises(ApproachError, match="another problem structure"):
        solver.solve(other, (np.zeros(5), 0.7))


# ---------------------------------------------------------------------- other robots
_LINKS = [dict(mass=30, inertia=3.33, cm=0.3, joint_distance=1.0, length=1.0, torque_limit=50, rate_limit_deg=30),
          dict(mass=20, inertia=2.5, cm=0.3, joint_distance=0.8, length=0.8, torque_limit=50, rate_limit_deg=30),
          dict(mass=10, inertia=0.8, cm=0.25, joint_distance=0.6, length=0.6, torque_limit=20, rate_limit_deg=30)]
ROBOTS = {
    # name: (links, base actuation extras, initial joint angles (deg), impact pose joint angles (deg))
    "one_link_wheel": ([_LINKS[1]], {"actuation": "reaction_wheel"}, [30.0], [80.0]),
    "three_links_free_base": (_LINKS, {"actuation": "free"}, [30.0, 40.0, 30.0], [20.0, 90.0, -90.0]),
    "one_link_thrusters": ([_LINKS[1]], {"actuation": "thrusters", "thrust_limit": 5.0}, [30.0], [80.0]),
}


def _robot_problem(tmp_path, name):
    """A problem whose target is where the chosen pose puts the last link's CoP (CM where momentum
    conservation keeps it), with a normal impact; the pose is the warm start."""
    import yaml  # noqa: PLC0415

    links, base, q0, qp = ROBOTS[name]
    n = len(links)
    doc = {"robot": {"name": name, "base": {"mass": 300, "inertia": 50, "mount": [0.5, 0.0], **base},
                     "links": links},
           "state": {"q_deg": q0},
           "target": {"point_m": [0.0, 0.0], "normal": [1.0, 0.0], "approach_speed_m_s": 0.05},
           "impact": {"impulse_Ns": 1.0},
           "guidelines": {"normal_impact": {"tolerance_deg": 0.01, "hard": True},
                          "cop": {"tolerance_m": 1e-3, "hard": False}},
           "horizon": {"final_time_s": 8.0, "intervals": 40}}
    if n > 1:
        doc["guidelines"]["normal_links"] = {"tolerance_deg": 0.01, "hard": True}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc))
    problem = problem_from_file(path)
    mb = Multibody(problem.robot)
    c0 = np.array(mb.system_cm(problem.state.q)).ravel()
    q = np.concatenate([[0.0, 0.0, 0.0], np.radians(qp)])
    q[:2] += c0 - np.array(mb.system_cm(q)).ravel()
    s = problem.robot.links[-1].l_cop
    r = np.array(mb.point(n)(q, [s, 0.0])[0]).ravel()
    th = float(np.sum(q[2:]))
    tg = dataclasses.replace(problem.target, point=tuple(r), normal=(math.sin(th), -math.cos(th)))
    return replace(problem, target=tg), mb, (q, s)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ROBOTS))
def test_other_robots(name, tmp_path):
    problem, mb, pose = _robot_problem(tmp_path, name)
    res = ApproachSolver(mb, problem, compile=False).solve(problem, pose)
    assert res.success, res.message
    sim = resimulate(mb, problem, res)
    assert sim.contact_error < 1e-6 and sim.pose_error_deg < 1e-4
    assert sim.momentum_error <= 1e-8  # with thrusters: p(t) - p0 = int F dt
    if problem.robot.base.actuation != "thrusters":
        assert sim.angular_momentum_error <= 1e-8
    assert all(v <= 1e-6 for v in sim.limit_excess.values()), sim.limit_excess
    assert all(g.met for g in sim.guidelines.values() if g.hard)
    tr = res.trajectory                       # labelled by the robot: one tau column per actuator
    assert tr.actuator_keys == tuple(a.key for a in problem.robot.actuators)
    assert np.isnan(tr.tau[-1]).all() and np.array_equal(tr.tau[:-1].T, res.tau)


@pytest.mark.parametrize("name", ["free_T", "fixed_T", "free_base"])
def test_structured_derivatives_equal_casadi_ad(name, table1_plan):
    """The NLP's hand-assembled Hessian of the Lagrangian and constraint Jacobian (per-stage SX
    derivatives chained through the stage-input map) have CasADi's own AD sparsity and values."""
    import casadi as ca  # noqa: PLC0415

    from planner.approach import Formulation, structure_of  # noqa: PLC0415

    problem = CASES[name](table1_plan)
    problem = replace(problem, horizon=Horizon(problem.horizon.t_min, problem.horizon.t_max, 6))
    mb = Multibody(problem.robot)
    form = Formulation(mb, problem, structure_of(problem))
    raw = ca.nlpsol("ad", "ipopt", form.nlp(), {"ipopt.print_level": 0, "print_time": False})
    H_ad, J_ad = raw.get_function("nlp_hess_l"), raw.get_function("nlp_jac_g")
    H, J = form.hessian_function(), form.jacobian_function()
    assert H.sparsity_out(0) == H_ad.sparsity_out(0) and J.sparsity_out(1) == J_ad.sparsity_out(1)
    rng = np.random.default_rng(7)
    for _ in range(3):
        x = form.x.pack({k: rng.normal(size=sh) for k, sh in form.x.shapes.items()})
        if "T" in form.x.shapes:  # a positive horizon, away from 1 so that h = T / N matters
            x = form.x.pack(dict(form.x.unpack(x), T=rng.uniform(5.0, 20.0)))
        p = rng.normal(size=form.p.size)
        lam_f, lam_g = rng.uniform(0.1, 2.0), rng.normal(size=form.g.size)
        h_ad, h = (np.array(f(x, p, lam_f, lam_g).nonzeros()) for f in (H_ad, H))
        assert np.max(np.abs(h - h_ad)) <= 1e-12 * max(1.0, np.max(np.abs(h_ad)))
        (g_ad, j_ad), (g, j) = J_ad(x, p), J(x, p)
        assert np.max(np.abs(np.array(j.nonzeros()) - j_ad.nonzeros())) <= 1e-12 * max(1.0, float(ca.norm_inf(j_ad)))
        np.testing.assert_allclose(np.array(g).ravel(), np.array(g_ad).ravel(), rtol=0, atol=1e-12 * max(1.0, float(ca.norm_inf(g_ad))))
