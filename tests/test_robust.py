"""Robust impact poses (planner.robust): the risk over K scenarios inside the stage-1 NLP.

Oracles: the exact impulse model of a numeric Multibody built for each scenario's perturbed
robot (dynamics.multibody, one case at a time, numbers folded in), the nominal stage-1 solve,
and a fresh set of samples for the comparison of the two poses.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dynamics.multibody import Multibody
from planner import robust as R
from planner.pose import solve_pose
from planner.problem import BasePlacement, ImpactMode, problem_from_file, replace


@pytest.fixture(scope="module")
def table1():
    return problem_from_file("problems/table1_plan.yaml")


@pytest.fixture(scope="module")
def free_base(table1):
    """Table 1 with a thruster base that stage 1 may place anywhere (the base attitude is free)."""
    robot = dataclasses.replace(table1.robot, base=dataclasses.replace(table1.robot.base, actuation="thrusters"))
    return replace(table1, robot=robot, base=BasePlacement("free"))


def random_scenarios(problem, k, seed, along=0.02, across=0.01, direction_deg=5.0, rel=0.1, dq=0.01):
    """K scenarios with every kind of offset (uniform), for the oracle tests only."""
    rng = np.random.default_rng(seed)
    r = problem.robot
    th = np.tile(np.asarray(r.parameter_values(), dtype=float), (k, 1))
    for j, name in enumerate(r.parameter_names()):
        if name.endswith((".mass", ".inertia")):
            th[:, j] *= 1.0 + rng.uniform(-rel, rel, k)
    return R.Scenarios(rng.uniform(-along, along, k), rng.uniform(-across, across, k),
                       np.radians(rng.uniform(-direction_deg, direction_deg, k)),
                       problem.impact.impulse * (1.0 + rng.uniform(-0.2, 0.2, k)), th,
                       rng.uniform(-dq, dq, (k, r.nv)))


def oracle_omega(problem, q, s, sc):
    """Omega~ (K x n) case by case: a numeric Multibody of each scenario's robot (no theta input)."""
    r = problem.robot
    n = r.n
    modes = problem.impact_mode.joint_modes(n)
    out = []
    for k in range(sc.count):
        mb = Multibody(r.with_parameters(sc.theta[k]))
        c, si = math.cos(sc.direction_rad[k]), math.sin(sc.direction_rad[k])
        nx, ny = problem.target.normal
        P = sc.impulse_Ns[k] * np.array([c * nx - si * ny, si * nx + c * ny])
        qa = np.asarray(q, dtype=float) + sc.dq[k]
        p = np.array([s + sc.along_m[k], sc.across_m[k]])
        if problem.impact_mode.is_ic2:  # IC2 with exact knowledge of the case (as a campaign's cases)
            dtau = np.array(mb.ic2(qa, p, P)).ravel()
        else:
            dtau = np.zeros(len(r.actuated))
        res = mb.impact(n, modes)(q=qa, v=np.zeros(r.nv), p=p, P=P, dtau=dtau)
        N = np.array(res["N"])
        out.append([np.linalg.norm(N[:, i]) / np.linalg.norm(P) for i in range(n)])
    return np.array(out)


def oracle_risk(objective, alpha, c):
    """The risk measure written from its definition (CVaR as the mean of the worst (1 - alpha) share
    of the K costs, a fractional sample counted by its weight)."""
    if objective == "expected":
        return float(np.mean(np.sum(c, axis=1)))
    if objective == "worst_case":
        return float(np.max(c))
    z = np.sort(np.max(c, axis=1))[::-1]
    k = z.size
    tail = (1.0 - alpha) * k
    whole = int(math.floor(tail))
    return float((np.sum(z[:whole]) + (tail - whole) * (z[whole] if whole < k else 0.0)) / tail)


@pytest.mark.parametrize("mode", ["free", "locked", "ic2"])
def test_kernel_matches_case_by_case_model(free_base, mode):
    problem = replace(free_base, impact_mode=ImpactMode(mode if mode != "locked" else ("free", "locked")))
    sc = random_scenarios(problem, 12, seed=3)
    q = np.array([0.1, -0.2, 0.3, 0.5, 1.4])
    got = R.omega_tilde(problem, q, 0.6, sc)
    np.testing.assert_allclose(got, oracle_omega(problem, q, 0.6, sc), rtol=0, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("objective", R.OBJECTIVES)
def test_robust_objective_equals_independent_evaluation(free_base, objective):
    nominal = solve_pose(free_base)
    sc = random_scenarios(free_base, 16, seed=7)
    alpha = 0.8
    best, log = R.solve_robust_pose(free_base, nominal, sc, objective, alpha)
    assert best is not None, log
    w = np.asarray(free_base.objective.omega_weights)
    c = w * oracle_omega(free_base, best.pose.q, best.pose.s, sc) ** 2
    indep = oracle_risk(objective, alpha, c)
    assert best.nlp_risk == pytest.approx(indep, rel=0, abs=1e-9)
    assert best.risk == pytest.approx(indep, rel=0, abs=1e-12)
    # a local improvement of the nominal pose: never worse on its own scenarios
    c0 = w * oracle_omega(free_base, nominal.q, nominal.s, sc) ** 2
    assert indep <= oracle_risk(objective, alpha, c0) + 1e-12


@pytest.mark.parametrize("objective", R.OBJECTIVES)
def test_one_nominal_scenario_gives_the_stage1_pose(table1, objective):
    nominal = solve_pose(table1)
    best, log = R.solve_robust_pose(table1, nominal, R.Scenarios.nominal(table1), objective, 0.9)
    assert best is not None, log
    np.testing.assert_allclose(best.pose.q, nominal.q, rtol=0, atol=1e-6)
    assert best.pose.s == pytest.approx(nominal.s, abs=1e-6)
    np.testing.assert_allclose(best.pose.omega, nominal.omega, rtol=0, atol=1e-6)


def test_new_samples_reuse_the_built_nlp(free_base):
    nominal = solve_pose(free_base)
    R.solve_robust_pose(free_base, nominal, random_scenarios(free_base, 8, seed=1), "worst_case")
    nlp = R.build_robust_nlp(free_base, 8, "worst_case")
    assert nlp.build_time == 0.0  # stored: another seed or robot numbers only change parameters
    heavier = replace(free_base, robot=free_base.robot.with_parameters(
        np.asarray(free_base.robot.parameter_values()) * 1.05))
    assert R.build_robust_nlp(heavier, 8, "worst_case").build_time == 0.0


def test_cvar_form_of_the_omega_bound_holds_on_the_scenarios(free_base):
    """CVaR_beta(max_i Omega~_i^2 / b_i^2) <= 1 over the scenarios, so at least a share beta of them
    meets every bound, checked on the solved pose with the case-by-case oracle."""
    gl = dict(free_base.guidelines)
    gl["omega_bound"] = dataclasses.replace(gl["omega_bound"], bound=(0.04, 0.06))
    problem = replace(free_base, guidelines=gl)
    nominal = solve_pose(problem)
    sc = random_scenarios(problem, 24, seed=11, along=0.02, across=0.0, direction_deg=2.0, rel=0.05, dq=0.0)
    beta = 0.8
    om0 = oracle_omega(problem, nominal.q, nominal.s, sc)
    assert R.bound_cvar(problem, beta, om0) > 1.0  # the nominal pose misses it: the constraint acts
    best, log = R.solve_robust_pose(problem, nominal, sc, "expected", bound_alpha=beta)
    assert best is not None, log
    om = oracle_omega(problem, best.pose.q, best.pose.s, sc)
    z = np.max(om ** 2 / np.array([0.04, 0.06]) ** 2, axis=1)
    assert oracle_risk("cvar", beta, z[:, None]) <= 1.0 + 1e-9
    assert np.mean(np.all(om <= np.array([0.04, 0.06]) + 1e-9, axis=1)) >= beta


# ---------------------------------------------------------------------- the robust: section
def _write(tmp_path, robust: dict, drop=()):
    import shutil

    import yaml

    with open("problems/table1_plan.yaml") as fh:
        tree = yaml.safe_load(fh)
    tree["robust"] = robust
    for key in drop:
        tree["guidelines"].pop(key)
    shutil.copy("problems/table1_planar.yaml", tmp_path / "table1_planar.yaml")
    path = tmp_path / "robust.yaml"
    path.write_text(yaml.safe_dump(tree, sort_keys=False))
    return path


UNCERTAIN = {"contact_along_m": {"dist": "uniform", "low": -0.02, "high": 0.02}}

BAD_SECTIONS = [
    ({"uncertain": UNCERTAIN, "objective": "median"}, (), r"robust\.objective: expected one of expected, "
                                                          r"worst_case, cvar, got 'median'"),
    ({"uncertain": UNCERTAIN, "scenarios": 257}, (), r"robust\.scenarios: expected an integer in \[1, 256\]"),
    ({"uncertain": UNCERTAIN, "scenarios": 0}, (), r"robust\.scenarios: expected an integer >= 1"),
    ({"uncertain": UNCERTAIN, "objective": "expected", "alpha": 0.9}, (), r"robust\.alpha: expected no alpha "
                                                                          r"unless objective is cvar"),
    ({"uncertain": UNCERTAIN, "alpha": 1.0}, (), r"robust\.alpha: expected a CVaR level alpha strictly between"),
    ({"uncertain": UNCERTAIN, "seed": 3, "evaluation_seed": 3}, (), r"robust\.evaluation_seed: expected a seed "
                                                                    r"other than robust\.seed = 3"),
    ({"uncertain": UNCERTAIN, "evaluation_cases": 10 ** 6}, (), r"robust\.evaluation_cases: expected an integer "
                                                                r"in \[1, 200000\]"),
    ({"uncertain": UNCERTAIN, "seed": -1}, (), r"robust\.seed: expected an integer >= 0"),
    ({"uncertain": UNCERTAIN, "omega_bound_alpha": 0.9}, ("omega_bound",),
     r"robust\.omega_bound_alpha: expected no omega_bound_alpha without a guidelines\.omega_bound"),
    ({"scenarios": 8}, (), r"robust\.uncertain: expected this required key"),
]


@pytest.mark.parametrize("section, drop, match", BAD_SECTIONS)
def test_bad_robust_section(tmp_path, section, drop, match):
    from dynamics.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        problem_from_file(_write(tmp_path, section, drop))


BAD_UNCERTAIN = [
    ({"contact_along_m": {"dist": "normal", "mean": 0.0, "sd": -0.01}},
     r"robust\.uncertain\.contact_along_m\.sd: expected a non-negative spread"),
    ({"contact_along_m": {"dist": "uniform", "low": 0.02, "high": -0.02}},
     r"robust\.uncertain\.contact_along_m: expected low <= high"),
    ({"direction_deg": {"dist": "cauchy", "low": -5, "high": 5}}, r"robust\.uncertain\.direction_deg\.dist: expected "
                                                                  r"one of uniform, normal, truncnormal, grid"),
    ({"robot": {"links[2].mass": {"dist": "uniform", "rel": 0.1}}},
     r"robust\.uncertain\.robot\.'links\[2\]\.mass': expected a robot parameter name"),
    ({"start_s": {"dist": "normal", "sd": 0.002}}, r"robust\.uncertain\.start_s: expected an input of the impulsive "
                                                   r"stage 1 .*got start_s \(the impact timing acts in the time"),
    ({"target_mass_rel": {"dist": "uniform", "rel": 0.1}}, r"robust\.uncertain\.target_mass_rel: expected an input "
                                                           r"of the impulsive stage 1"),
]


@pytest.mark.parametrize("uncertain, match", BAD_UNCERTAIN)
def test_bad_uncertain_mapping(tmp_path, uncertain, match):
    from dynamics.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        problem_from_file(_write(tmp_path, {"uncertain": uncertain}))


def test_unknown_key_of_the_section(tmp_path):
    from dynamics.errors import ConfigError

    with pytest.raises(ConfigError, match=r"robust\.scenario: expected one of the known keys"):
        problem_from_file(_write(tmp_path, {"uncertain": UNCERTAIN, "scenario": 8}))


def test_kernel_matches_the_campaign_evaluator(free_base):
    """The robust NLP's scenario kernel and the campaign's case evaluator (two implementations of
    the perturbed impact) agree on the same campaign samples, free and IC2 joints."""
    from planner import uncertainty

    spec = {"contact_along_m": {"dist": "uniform", "low": -0.02, "high": 0.02},
            "contact_across_m": {"dist": "normal", "sd": 0.005}, "direction_deg": {"dist": "uniform", "low": -5,
                                                                                  "high": 5},
            "impulse_rel": {"dist": "uniform", "rel": 0.2}, "q_deg": {"dist": "normal", "sd": 0.5},
            "robot": {"links[1].mass": {"dist": "uniform", "rel": 0.1}, "links[1].cm": {"dist": "uniform", "rel": 0.05},
                      "base.inertia": {"dist": "uniform", "rel": 0.1}}}
    for mode in ("free", "ic2"):
        problem = replace(free_base, impact_mode=ImpactMode(mode), solver=replace(free_base.solver, compile=False))
        u = uncertainty.parse(spec, problem.robot)
        samples = u.sample(50, 4)
        q = np.array([0.1, -0.2, 0.3, 0.5, 1.4])
        ours = R.omega_tilde(problem, q, 0.6, R.Scenarios.from_samples(problem, samples))
        theirs = R.evaluate(problem, q, 0.6, samples)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)


def test_zero_spread_section_gives_the_stage1_pose(tmp_path):
    from planner.plan_cmd import plan

    path = _write(tmp_path, {"uncertain": {"contact_along_m": {"dist": "uniform", "low": 0.0, "high": 0.0}},
                             "scenarios": 1, "objective": "expected", "evaluation_cases": 100})
    problem = problem_from_file(path)
    result = plan(problem, stage1_only=True)
    rob = result.robust
    assert rob.success, rob.message
    np.testing.assert_allclose(rob.pose.q, result.pose.q, rtol=0, atol=1e-6)
    assert rob.pose.s == pytest.approx(result.pose.s, abs=1e-6)
    assert rob.robust["omega_tilde_p99"]["joint1"] == pytest.approx(rob.nominal["omega_tilde_p99"]["joint1"], abs=1e-6)


@pytest.fixture(scope="module")
def shipped():
    from planner.plan_cmd import plan

    problem = problem_from_file("problems/table1_robust.yaml")
    return problem, plan(problem, stage1_only=True)


def test_shipped_example_robust_pose_lowers_the_p99(shipped):
    """problems/table1_robust.yaml: on the same 10000 fresh samples (seed 2) the robust pose's 99th
    percentile of Omega~ is below the nominal pose's at both joints (README, "Robust plans")."""
    problem, result = shipped
    rob = result.robust
    assert result.success and rob.success, rob.message
    for j in problem.robot.joint_names:
        assert rob.robust["omega_tilde_p99"][j] < rob.nominal["omega_tilde_p99"][j]
    assert rob.robust["risk"] < rob.nominal["risk"]
    # the figures the README states (deterministic: fixed seeds)
    assert rob.nominal["omega_tilde_p99"]["joint1"] == pytest.approx(0.1002, abs=5e-5)
    assert rob.robust["omega_tilde_p99"]["joint1"] == pytest.approx(0.07524, abs=5e-5)
    assert rob.nominal["omega_tilde_p99"]["joint2"] == pytest.approx(0.1120, abs=5e-5)
    assert rob.robust["omega_tilde_p99"]["joint2"] == pytest.approx(0.1056, abs=5e-5)
    # the robust pose is stage-1 feasible on the nominal impact
    assert rob.pose.success and all(g.met for g in rob.pose.guidelines.values() if g.hard)


def test_shipped_example_json_and_report(shipped):
    from planner.plan_cmd import report

    problem, result = shipped
    d = result.to_dict()["robust"]
    assert d["status"] == "success" and d["scenarios"] == 64 and d["evaluation_cases"] == 10000
    for side in ("nominal", "robust"):
        assert list(d[side]["pose"]["q"]) == list(problem.robot.q_keys)
        for key in ("omega_tilde", "omega_tilde_mean", "omega_tilde_p50", "omega_tilde_p90", "omega_tilde_p99",
                    "omega_tilde_max", "exceed_probability"):
            assert list(d[side][key]) == list(problem.robot.joint_names)
    text = report(result, problem)
    assert "robust pose (cvar, alpha 0.9 over 64 scenarios, seed 1): success" in text


@pytest.mark.slow
def test_shipped_example_full_plan_keeps_the_robust_margin():
    """The whole plan: stage 2 approaches the robust pose, its re-simulation verifies, and the impact it
    flies (re-simulated final pose, the approach's s) keeps the lower p99 on the same fresh samples."""
    from planner.plan_cmd import plan

    problem = problem_from_file("problems/table1_robust.yaml")
    result = plan(problem, verify=False)
    assert result.success, result.message
    rob = result.robust
    assert rob.approach is not None
    q_T = np.asarray(result.approach.resim.qT)
    # stage 2 re-optimises the terminal pose within the guidelines: near the robust attitude, far from stage 1's
    np.testing.assert_allclose(q_T[2:], rob.pose.q[2:], atol=math.radians(2.0))
    assert abs(q_T[2] - result.pose.q[2]) > math.radians(30.0)
    for j in problem.robot.joint_names:
        assert rob.approach["omega_tilde_p99"][j] < rob.nominal["omega_tilde_p99"][j]
    assert result.to_dict()["robust"]["approach"]["pose"]["contact_s_m"] == pytest.approx(float(result.approach["s"]))


def test_a_robust_solve_that_does_not_converge_is_a_failure_that_says_why(shipped):
    from planner.robust import solve_robust
    from planner.vocabulary import Status

    problem, result = shipped
    starved = replace(problem, solver=replace(problem.solver, max_iter=1))
    rob = solve_robust(starved, result.pose)
    assert rob.status is Status.FAILED and not rob.success and rob.pose is None
    assert "no robust pose verified (from the nominal pose: Ipopt Maximum_Iterations_Exceeded" in rob.message
    assert rob.nominal is not None and rob.robust is None  # the nominal side is still evaluated
    assert rob.to_dict()["status"] == "failed"


def test_plot_draws_the_robust_pose(shipped, tmp_path):
    """impact_pose.png holds the robust pose: the same plan without its robust result draws another image."""
    import matplotlib.image as mpimg

    from planner.plan_plots import plot_plan
    from planner.result import PlanResult

    problem, result = shipped
    plot_plan(result, problem, tmp_path / "with")
    plot_plan(PlanResult({**result, "robust": None}), problem, tmp_path / "without")
    a = mpimg.imread(tmp_path / "with" / "impact_pose.png")
    b = mpimg.imread(tmp_path / "without" / "impact_pose.png")
    assert a.shape != b.shape or np.abs(a - b).max() > 0.1


def test_p99_interval_is_the_paired_bootstrap(shipped):
    """The interval brackets the measured difference and excludes zero on the example; recomputed
    from its definition with the same resampling stream it is reproduced exactly."""
    problem, result = shipped
    rob = result.robust
    for j in problem.robot.joint_names:
        lo, hi = rob.p99_difference_ci95[j]
        diff = rob.nominal["omega_tilde_p99"][j] - rob.robust["omega_tilde_p99"][j]
        assert 0.0 < lo <= diff <= hi
    rng = np.random.default_rng(3)
    a, b = rng.random((500, 2)), rng.random((500, 2)) * 0.9
    ci = R.p99_difference_interval(a, b, seed=5)
    draws = np.random.default_rng([5, 99])
    d = []
    for _ in range(R.BOOTSTRAP):
        idx = draws.integers(0, 500, 500)
        d.append(np.percentile(a[idx], 99, axis=0) - np.percentile(b[idx], 99, axis=0))
    np.testing.assert_allclose(ci, np.percentile(np.array(d), [2.5, 97.5], axis=0).T, rtol=0, atol=0)
