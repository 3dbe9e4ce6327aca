"""What ``plan`` verifies: the re-simulation gate on success, the tightened re-solve, and the
simulation check striking where the approach arrives with the problem's pulse shape.

Oracles: planner.resim (solve_ivp on the explicit forward dynamics, independent of the
collocation NLP), planner.guidelines.evaluate on fresh Functions, and the time-domain closed loop
of planner.simulation (IC2's commanded torques sampled through the pulse).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest
import yaml

from dynamics import Multibody
from dynamics.errors import ConfigError
from planner import approach as approach_module
from planner import guidelines as G
from planner import resim as resim_module
from planner.approach import GUIDELINE_MARGIN, MAX_MARGIN, ApproachSolver
from planner.cli import main
from planner.plan_cmd import report
from planner.planning import plan
from planner.pose import numeric_multibody, solve_pose
from planner.problem import ImpactMode, problem_from_file, replace, with_limits
from planner.simulation import ForcePulse, verify_impact, verify_plan
from planner.vocabulary import Status

from conftest import PROBLEMS
from pose_generators import generated_case

PLAN = PROBLEMS / "table1_plan.yaml"
TIP = PROBLEMS / "table1_tip.yaml"


# ---------------------------------------------------------------------- impact.shape
def _write(tmp_path, edit, name="p.yaml"):
    doc = yaml.safe_load(TIP.read_text())
    doc["robot"] = str(PROBLEMS / doc["robot"])
    edit(doc)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("value, match", [
    ("triangle", r"impact.shape: expected one of rect, half_sine, got 'triangle'"),
    (3, r"impact.shape: expected one of rect, half_sine, got 3"),
    (None, r"impact.shape: expected one of rect, half_sine"),
])
def test_bad_pulse_shape_is_rejected(tmp_path, value, match):
    path = _write(tmp_path, lambda d: d["impact"].update(shape=value))
    with pytest.raises(ConfigError, match=match):
        problem_from_file(path)


@pytest.mark.parametrize("shape, factor", [(None, math.pi / 2), ("half_sine", math.pi / 2), ("rect", 1.0)])
def test_ic2_bound_is_the_peak_of_the_pulse(tmp_path, shape, factor):
    """torque_limit bounds the pulse's peak: impulse bound = limit x duration / (peak / mean)."""
    def edit(d):
        d["impact_mode"] = {"mode": "ic2", "torque_limit_Nm": 30.0}
        if shape is not None:
            d["impact"]["shape"] = shape
    pb = problem_from_file(_write(tmp_path, edit))
    assert pb.impact.shape == (shape or "half_sine")
    assert pb.impact.peak_factor == factor
    assert pb.ic2_impulse_limit == pytest.approx(30.0 * 0.01 / factor, rel=1e-15)
    # the factor is the simulated pulse's own: peak x duration / impulse of a ForcePulse of that shape
    pulse = ForcePulse(link=2, s=1.0, magnitude=7.0, duration=0.01, shape=pb.impact.shape)
    assert pulse.magnitude * pulse.duration / pulse.impulse == pytest.approx(factor, rel=1e-15)


# ---------------------------------------------------------------------- IC2 torque at the bound
@pytest.fixture(scope="module")
def tip_ic2():
    """Tip impact under IC2: the torque impulse is fixed by the geometry, (l_cop - l) |P| at every
    actuator; the pose (unlimited IC2) and its largest torque impulse D."""
    tip = problem_from_file(TIP)
    pb = replace(tip, impact_mode=ImpactMode("ic2"), solver=dataclasses.replace(tip.solver, compile=False))
    mb = numeric_multibody(pb)
    pose = solve_pose(pb, mb)
    assert pose.success, pose.message
    return pb, mb, pose, float(np.max(np.abs(pose.dtau)))


def _with(pb, shape, torque_limit):
    return replace(pb, impact=dataclasses.replace(pb.impact, shape=shape),
                   impact_mode=ImpactMode("ic2", torque_limit=torque_limit))


@pytest.mark.parametrize("shape", ["half_sine", "rect"])
def test_check_at_the_stage1_bound_does_not_saturate(tip_ic2, shape):
    """The torque limit set so that stage 1's bound is active (D = bound to 1e-9): stage 1 finds the
    pose, and the time-domain IC2 of the same pulse peaks at the limit without exceeding it."""
    pb, mb, _, D = tip_ic2
    d = pb.impact.duration
    factor = {"half_sine": math.pi / 2, "rect": 1.0}[shape]
    p = _with(pb, shape, D * factor / d * (1 + 1e-9))
    pose = solve_pose(p, mb)
    assert pose.success, pose.message
    lim = p.ic2_impulse_limit
    assert lim * (1 - 1e-7) <= np.max(np.abs(pose.dtau)) <= lim * (1 + 1e-12)          # the bound is active
    ver = verify_plan(p, mb, pose, None)
    assert ver["state"] == "stage-1 pose at rest" and ver["shape"] == shape
    it = ver["ic2_torque"]
    assert it["saturated_fraction"] == 0.0
    assert ver.runs["ic2"].metrics.saturated_fraction == 0.0
    assert it["ratio"] >= 1.0 - 1e-6 and it["ratio"] <= 1.0     # reaches the limit, does not pass it
    np.testing.assert_allclose(it["peak_commanded"], it["predicted_peak"], rtol=1e-6)
    assert list(it["limit"]) == [pytest.approx(p.impact_mode.torque_limit, rel=1e-15)] * 3


def test_mean_torque_bound_saturates_the_half_sine(tip_ic2):
    """The old bound (mean torque = impulse / duration within the limit) admits this pose with the
    limit at D / d; the half-sine then asks pi/2 of the limit and saturates on about a third of the
    pulse samples, and the report says so. Stage 1 now rejects that limit."""
    pb, mb, pose, D = tip_ic2
    d = pb.impact.duration
    p = _with(pb, "half_sine", D / d * (1 + 1e-9))
    ver = verify_plan(p, mb, pose, None)
    it = ver["ic2_torque"]
    assert it["ratio"] == pytest.approx(math.pi / 2, rel=1e-4)
    # sin(pi t / d) > 2 / pi on the middle 1 - 2 asin(2/pi) / pi = 56 % of the pulse
    assert it["saturated_fraction"] == pytest.approx(1 - 2 * math.asin(2 / math.pi) / math.pi, abs=0.06)
    assert solve_pose(p, mb).status is Status.INFEASIBLE                     # the peak bound: infeasible at this limit


# ---------------------------------------------------------------------- the check strikes where the approach arrives
@pytest.fixture(scope="module")
def table1_planned():
    problem = problem_from_file(PLAN)
    return problem, plan(problem)


def test_check_strikes_at_the_resimulated_final_state_and_approach_s(table1_planned):
    problem, res = table1_planned
    assert res.success, res.message
    ap, ver = res.approach, res.verification
    assert ver["state"] == "re-simulated final state"
    assert ver.contact_s_m == ap.s and abs(ap.s - res.pose.s) > 1e-4            # stage 2 moved the contact
    np.testing.assert_array_equal(ver.q, ap.resim.qT)
    np.testing.assert_array_equal(ver.v, ap.resim.vT)
    # Striking at stage 1's s (the CoP) made IC2 and free joints almost the same run; at the
    # approach's s the free joints carry a reaction that IC2 removes.
    old = verify_impact(problem.robot, ap.resim.qT, ap.resim.vT, 2, float(res.pose.s), problem.impulse_vector,
                        ver.duration_s)
    old_red = 1 - old["ic2"].metrics.peak("impact") / old["free"].metrics.peak("impact")
    assert max(old_red) < 0.05 and min(ver.peak_reaction_reduction) > 0.5
    # IC2's commanded peak through the moving contact is the impulse model's at the struck state
    it = ver["ic2_torque"]
    assert it["saturated_fraction"] == 0.0
    np.testing.assert_allclose(it["peak_commanded"], it["predicted_peak"], rtol=1e-4)
    assert list(it["limit"]) == [50.0, 50.0, 50.0]
    assert it["ratio"] == pytest.approx(max(it["peak_commanded"]) / 50.0, rel=1e-15)
    # JSON: every per-actuator entry keyed by <actuator>_<unit>, per-joint ones by joint name
    d = ver.to_dict()
    keys = [a.key for a in problem.robot.actuators]
    assert list(d["ic2_torque"]["peak_commanded"]) == keys == list(d["ic2_torque"]["limit"])
    assert list(d["peak_reaction_reduction"]) == list(problem.robot.joint_names)
    assert list(d["q"]) == list(problem.robot.q_keys) and d["contact_s_m"] == ap.s
    assert set(d["controllers"]["ic2"]["metrics"]) >= {"omega_tilde", "peak_reaction_impact_N", "saturated_fraction"}
    text = report(res, problem)
    assert "from the re-simulated final state" in text and f"s = {ap.s:.6f} m" in text
    assert "re-simulation (solve_ivp DOP853" in text and "): verified" in text


def test_success_json_carries_the_resimulation(table1_planned):
    _, res = table1_planned
    d = json.loads(res.to_json())
    r = d["resimulation"]
    assert d["success"] and r["verified"] and r["misses"] == [] and r["resolves"] == 0
    assert r["margins"] == {"guidelines": {g: GUIDELINE_MARGIN for g in ("normal_links", "normal_impact", "omega_bound")}}
    assert r["contact_error_m"] < 1e-6 and all(g["met"] for g in r["guidelines"].values() if g["hard"]
                                              and g["kind"] != "design")
    assert "verified by its re-simulation" in d["message"]


#: what the re-simulation reports (changes to a passing one), kind and name of the miss, its amount, the phrase
CHECK_CASES = [
    ({"contact_error": 2e-3}, "contact", "contact_position", 1e-3, r"misses the target by 0.002 m \(> 0.001 m\)"),
    ({"contact_velocity_error": 1e-3}, "contact", "contact_velocity", 5e-4,
     r"contact velocity is 0.001 m/s off -approach_speed x normal \(> 0.0005 m/s\)"),
    ({"pose_error_deg": 0.25}, "pose", "terminal_pose", 0.15, r"pose is 0.25 deg from the planned one \(> 0.1 deg\)"),
    ({"limit_excess": {"joint_angle:joint1": 1e-3}}, "limit", "joint_angle:joint1", 1e-3 - 1e-6,
     r"limit joint_angle:joint1 exceeded by 0.001 rad in the re-simulation"),
    ({"limit_excess": {"torque:wheel": 0.5}}, "limit", "torque:wheel", 0.5 - 1e-6, r"limit torque:wheel exceeded by 0.5 N m"),
    ({"success": False, "message": "step size too small"}, "integration", "solve_ivp", None,
     r"the re-simulation failed \(step size too small\)"),
]


@pytest.mark.parametrize("change, kind, name, amount, phrase", CHECK_CASES)
def test_resimulation_check_names_each_miss(table1_planned, change, kind, name, amount, phrase):
    problem, res = table1_planned
    sim = res.approach.resim
    assert resim_module.check(problem, sim) == []
    bad = resim_module.ResimResult(dict(sim))
    for k, v in change.items():
        bad[k] = dict(sim.limit_excess, **v) if k == "limit_excess" else v
    misses = resim_module.check(problem, bad)
    assert [(m["kind"], m["name"]) for m in misses] == [(kind, name)]
    if amount is not None:
        assert misses[0]["amount"] == pytest.approx(amount, rel=1e-12)
    assert re.search(phrase, resim_module.describe(misses[0])), resim_module.describe(misses[0])


# ---------------------------------------------------------------------- fault injection on the re-simulation
def _biased_resim(delta: float):
    """resimulate, then the last joint angle of the final state off by ``delta`` rad (a systematic
    integration error), the guidelines re-evaluated there."""
    real = resim_module.resimulate

    def fake(mb, problem, plan, **kw):
        sim = real(mb, problem, plan, **kw)
        qT = np.array(sim.qT, dtype=float)
        qT[-1] += delta
        gl = G.evaluate(problem, qT, float(plan.s), mb).reports
        sim.update(qT=qT, guidelines=gl)
        return sim
    return fake


def _erratic_resim(delta: float):
    """Like :func:`_biased_resim`, -delta first, the bias flipping its sign at every call: not a drift
    that stays."""
    calls, up, down = [], _biased_resim(delta), _biased_resim(-delta)

    def fake(mb, problem, plan, **kw):
        calls.append(1)
        return (down if len(calls) % 2 else up)(mb, problem, plan, **kw)
    return fake


#: bias (rad), exit code, re-solves, what the report must say
FAULTS = [
    # inside the band: the margin widened by twice the drift absorbs it
    (-4e-5, 0, 1, r"re-solved 1 time\(s\) with tightened margins \(normal_\w+ 0.4\d+ of its band"),
    # a drift that stays, wider than the band: the re-solve plans against it
    (-3e-4, 0, 1, r"re-solved 1 time\(s\) with tightened margins \(planned against the re-simulation drift of "
                  r"normal_links, normal_impact, normal_links 0.25 of its band, normal_impact 0.25 of its band"),
    (6e-4, 0, 1, r"re-solved 1 time\(s\) with tightened margins \(planned against the re-simulation drift of "
                 r"normal_links, normal_impact, normal_links 0.25 of its band, normal_impact 0.25 of its band"),
]


@pytest.mark.parametrize("delta, rc_want, resolves, match", FAULTS)
def test_resimulation_fault_tightens_or_exits_3(capsys, monkeypatch, tmp_path, delta, rc_want, resolves, match):
    """A re-simulated final state off by a bias: a small one is absorbed by one re-solve with the
    guideline's margin widened by twice the drift; one larger than the tolerance band by one
    re-solve whose band is moved by the drift (the fault stays, so the re-simulation then lands
    inside: what a systematic discretisation error does)."""
    monkeypatch.setattr(resim_module, "resimulate", _biased_resim(delta))
    out_dir = tmp_path / "out"
    rc = main(["plan", str(PLAN), "--no-verify", "--out", str(out_dir)])
    cap = capsys.readouterr()
    assert rc == rc_want, cap.out + cap.err
    d = json.loads((out_dir / "result.json").read_text())
    r = d["resimulation"]
    assert r["resolves"] == resolves and r["verified"] == (rc_want == 0)
    first = r["rounds"][0]["misses"]
    assert first and {m["kind"] for m in first} == {"guideline"}
    assert all(m["amount"] > 0 for m in first)
    if rc_want == 0:
        assert d["success"] and r["misses"] == []
        name = first[0]["name"]
        margin = r["margins"]["guidelines"][name]
        assert margin > 2 * GUIDELINE_MARGIN and margin <= MAX_MARGIN
        assert all(g["met"] for g in r["guidelines"].values() if g["hard"] and g["kind"] != "design")
        assert re.search(match, cap.out), cap.out
    else:
        assert not d["success"] and d["status"] == "not_verified"
        err = cap.err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("preimpact: not verified: stage 2 (approach)")
        assert "independent re-simulation fails" in err[0]
        assert re.search(r"no re-solve: the drift of normal_\w+ between plan and re-simulation \(\S+ -\) "
                         r"needs a margin of \d\.\d+ of its tolerance band \(at most 0.9\)", err[0]), err[0]
        assert re.search(match, err[0]), err[0]
        miss = r["misses"][0]
        g = r["guidelines"][miss["name"]]
        assert miss["amount"] == pytest.approx(max(abs(x) for x in g["residual"]) - g["tolerance"], rel=1e-12)
        assert "NOT verified" in cap.out and "misses: hard guideline" in cap.out


@pytest.mark.slow
def test_erratic_resimulation_fault_exits_3(capsys, monkeypatch, tmp_path):
    """A fault of 3e-4 rad that flips its sign at every re-simulation: planning against the drift
    cannot follow it, nor can a finer mesh (the drift does not shrink): exit 3 naming the guideline
    it misses, by how much, and why no re-solve is tried."""
    monkeypatch.setattr(resim_module, "resimulate", _erratic_resim(3e-4))
    out_dir = tmp_path / "out"
    rc = main(["plan", str(PLAN), "--no-verify", "--out", str(out_dir)])
    cap = capsys.readouterr()
    assert rc == 3, cap.out + cap.err
    d = json.loads((out_dir / "result.json").read_text())
    r = d["resimulation"]
    assert not d["success"] and d["status"] == "not_verified" and not r["verified"] and r["resolves"] >= 2
    assert any(rd["intervals"] > r["rounds"][0]["intervals"] for rd in r["rounds"])     # a refinement was tried
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("preimpact: not verified: stage 2 (approach)")
    assert "independent re-simulation fails" in err[0]
    assert re.search(r"hard guideline normal_links misses its tolerance 0.0001745 by 0.000\d+", err[0]), err[0]
    assert re.search(r"no re-solve: .*the drift did not shrink when the mesh was refined from \d+ to \d+ intervals",
                     err[0]), err[0]
    miss = r["misses"][0]
    g = r["guidelines"][miss["name"]]
    assert miss["amount"] == pytest.approx(max(abs(x) for x in g["residual"]) - g["tolerance"], rel=1e-12)
    assert "NOT verified" in cap.out and "misses: hard guideline" in cap.out


# ---------------------------------------------------------------------- a 4-link robot, real discretisation error
_LINKS = [dict(mass=30, inertia=3.33, cm=0.3, joint_distance=1.0, length=1.0, torque_limit=50, rate_limit_deg=60),
          dict(mass=20, inertia=2.5, cm=0.3, joint_distance=0.8, length=0.8, torque_limit=50, rate_limit_deg=60),
          dict(mass=10, inertia=0.8, cm=0.25, joint_distance=0.6, length=0.6, torque_limit=20, rate_limit_deg=60),
          dict(mass=5, inertia=0.2, cm=0.2, joint_distance=0.5, length=0.5, torque_limit=20, rate_limit_deg=60)]


def _four_links(tmp_path, T, N):
    """4 links, normal_links and normal_impact hard at 0.01 deg, the target where the pose
    q = (20, 90, -90, 90) deg puts the last link's CoP (system CM as at t = 0), normal impact;
    few intervals, so the collocation's discretisation error is of the size of the tolerance."""
    doc = {"robot": {"name": "four_links", "base": {"mass": 300, "inertia": 50, "mount": [0.5, 0.0],
                                                      "actuation": "reaction_wheel"}, "links": _LINKS},
           "state": {"q_deg": [30.0, 40.0, 30.0, 20.0]},
           "target": {"point_m": [0.0, 0.0], "normal": [1.0, 0.0], "approach_speed_m_s": 0.05},
           "impact": {"impulse_Ns": 1.0},
           "guidelines": {"normal_impact": {"tolerance_deg": 0.01, "hard": True},
                          "normal_links": {"tolerance_deg": 0.01, "hard": True},
                          "cop": {"tolerance_m": 1e-3, "hard": False}},
           "horizon": {"final_time_s": T, "intervals": N}, "solver": {"compile": False}}
    path = tmp_path / "four.yaml"
    path.write_text(yaml.safe_dump(doc))
    problem = problem_from_file(path)
    mb = Multibody(problem.robot)
    c0 = np.array(mb.system_cm(problem.state.q)).ravel()
    q = np.concatenate([[0.0, 0.0, 0.0], np.radians([20.0, 90.0, -90.0, 90.0])])
    q[:2] += c0 - np.array(mb.system_cm(q)).ravel()
    s = problem.robot.links[-1].l_cop
    r = np.array(mb.point(4)(q, [s, 0.0])[0]).ravel()
    th = float(np.sum(q[2:]))
    tg = dataclasses.replace(problem.target, point=tuple(r), normal=(math.sin(th), -math.cos(th)))
    return replace(problem, target=tg), mb, (q, s)


def test_four_links_tightened_resolve_meets_the_tolerance(tmp_path):
    """T = 6 s, 20 intervals: the plan holds normal_links at (1 - 1e-3) of 0.01 deg, its
    re-simulation lands just outside (the issue's situation); one re-solve with the margin widened
    by the drift is re-simulated inside."""
    problem, mb, pose = _four_links(tmp_path, 6.0, 20)
    solver = ApproachSolver(mb, problem, compile=False)
    first = solver.solve(problem, pose)
    assert first.success
    sim = resim_module.resimulate(mb, problem, first)
    miss = resim_module.check(problem, sim)
    assert [m["name"] for m in miss] == ["normal_links"]
    tol = problem.guidelines["normal_links"].tolerance
    assert 0 < miss[0]["amount"] < 0.05 * tol                     # just outside, as the issue saw
    res = solver.solve_verified(problem, pose)
    assert res.success and res.status is Status.SUCCESS, res.message
    v = res.verification
    assert v["verified"] and v["resolves"] == 1 and v["rounds"][0]["misses"][0]["name"] == "normal_links"
    assert GUIDELINE_MARGIN < v["margins"]["normal_links"] < 0.5 and v["margins"]["normal_impact"] == GUIDELINE_MARGIN
    again = resim_module.resimulate(mb, problem, res)              # independent of the loop's own call
    assert all(abs(x) <= tol for x in again.guidelines["normal_links"].residual)
    assert resim_module.check(problem, again) == []


def test_four_links_too_coarse_is_planned_against_its_drift(tmp_path):
    """T = 4 s, 6 intervals: the drift is larger than the whole tolerance band (and a rate limit is
    passed between the check points): no margin can absorb it, so the re-solve plans the terminal
    residuals against the drift the re-simulation measured (or refines the mesh); the independent
    re-simulation of the answer meets every hard guideline."""
    problem, mb, pose = _four_links(tmp_path, 4.0, 6)
    solver = ApproachSolver(mb, problem, compile=False)
    first = solver.solve(problem, pose)
    miss0 = resim_module.check(problem, resim_module.resimulate(mb, problem, first))
    names = {m["name"] for m in miss0}
    assert "normal_links" in names and any(n.startswith("joint_rate:") for n in names)
    assert approach_module._tightened_margins(problem, first, resim_module.resimulate(mb, problem, first),
                                              miss0)[0] is None
    res = solver.solve_verified(problem, pose)
    assert res.success and res.status is Status.SUCCESS, res.message
    v = res.verification
    assert v["verified"] and v["rounds"][0]["intervals"] == 6 and v["resolves"] >= 1
    assert "normal_links" in v["offsets"] or v["intervals"] > 6
    assert v["intervals"] % 6 == 0 and res.tau.shape[1] == v["intervals"]
    again = resim_module.resimulate(mb, problem, res)
    assert resim_module.check(problem, again) == []
    tol = problem.guidelines["normal_links"].tolerance
    assert np.max(np.abs(again.guidelines["normal_links"].residual)) <= tol
    assert "planned against the re-simulation drift of" in res.message or "mesh refined to" in res.message


def test_refined_guess_is_the_planned_trajectory_on_the_finer_mesh(tmp_path):
    """The warm start of a refinement: the planned torques held on k sub-intervals; its nodes are
    the re-simulated trajectory (solve_ivp), so the last node is the re-simulated final state, and
    only the stage rows of the finer mesh carry a (small) collocation defect."""
    problem, mb, pose = _four_links(tmp_path, 4.0, 6)
    res = ApproachSolver(mb, problem, compile=False).solve(problem, pose)
    sim = resim_module.resimulate(mb, problem, res)
    fine, pb = ApproachSolver(mb, problem, compile=False)._refined(problem, 18)
    x0 = approach_module.refined_guess(mb, pb, fine.form, res, 3)
    xs = fine.form.x.unpack(x0)
    np.testing.assert_allclose(xs["q"][:, -1], sim.qT, atol=1e-8)
    np.testing.assert_allclose(xs["v"][:, -1], sim.vT, atol=1e-8)
    np.testing.assert_array_equal(xs["tau"], np.repeat(res.tau, 3, axis=1))
    g = fine.form.g.unpack(np.array(ca_eval(fine, pb, pose, x0)).ravel())
    # the nodes are an exact trajectory; the stage rows carry the finer mesh's own collocation error
    assert np.max(np.abs(g["continuity_q"])) < 1e-6 and np.max(np.abs(g["continuity_v"])) < 1e-6
    assert np.max(np.abs(g["dynamics"])) < 1e-5 * np.max(problem.robot.torque_limits)


def ca_eval(solver, problem, pose, x):
    """The constraint rows of the solver's NLP at x (fresh casadi Function of its source)."""
    import casadi as ca  # noqa: PLC0415

    nlp = solver.build_info["source"]
    q_pose, _ = approach_module._pose_of(pose, problem)
    pv = approach_module._parameters(solver.form, problem, q_pose, problem.horizon.t_min)
    return ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])(x, pv)


# ---------------------------------------------------------------------- IC2 torque impulse at the approach's contact
@pytest.fixture(scope="module")
def ic2_free_contact():
    """IC2, soft CoP guideline: the stage-1 pose has an IC2 torque impulse of ~1e-8 N m s, but the
    approach (no IC2 torque limit) ends with its contact s moved off the CoP (IC2 impulse D ~ 1e-3)."""
    case = generated_case(5, 3, base="cm", mode="ic2", cop_hard=False, limits="full")
    pb = replace(case.problem, solver=dataclasses.replace(case.problem.solver, compile=False))
    pose = solve_pose(pb, case.mb)
    assert pose.success, pose.message
    free = ApproachSolver(case.mb, pb, compile=False).solve(pb, pose)
    assert free.success, free.message
    D = float(np.max(np.abs(np.array(case.mb.ic2(free.q[:, -1], [free.s, 0.0], list(pb.impulse_vector))))))
    return case, pb, pose, D


def _ic2_limited(pb, impulse_limit):
    return replace(pb, impact_mode=ImpactMode("ic2", torque_limit=impulse_limit * pb.impact.peak_factor
                                              / pb.impact.duration))


@pytest.mark.slow
def test_approach_bounds_the_ic2_torque_impulse_at_contact(ic2_free_contact):
    """With the IC2 torque limit set so that stage 1's bound is D / 2 (the pose meets it by far),
    the approach's terminal IC2 torque impulse (fresh Multibody Function at its q, s) is held
    (1 - m) x the bound, m the margin (GUIDELINE_MARGIN, or wider after a re-solve), and the
    constraint is active; the re-simulated contact meets it too; the limit is a bound of the NLP
    (same kernels: same cache key)."""
    case, pb, pose, D = ic2_free_contact
    assert D > 1e3 * np.max(np.abs(pose.dtau))               # the approach moved s off the pose's
    p2 = _ic2_limited(pb, 0.5 * D)
    lim = p2.ic2_impulse_limit
    assert approach_module.model_hash(p2, approach_module.structure_of(p2)) == \
        approach_module.model_hash(pb, approach_module.structure_of(pb))
    res = ApproachSolver(case.mb, p2, compile=False).solve_verified(p2, pose)
    assert res.success, res.message
    m = res.margins.get("ic2_impulse", GUIDELINE_MARGIN)      # widened when the re-simulation drifted past it
    assert GUIDELINE_MARGIN <= m <= MAX_MARGIN
    dtau = np.abs(np.array(case.mb.ic2(res.q[:, -1], [res.s, 0.0], list(p2.impulse_vector))).ravel())
    assert np.max(dtau) <= lim * (1 - m) * (1 + 1e-7)
    assert np.max(dtau) >= lim * (1 - m) * (1 - 1e-5)      # active: the bound moved s
    sim = resim_module.resimulate(case.mb, p2, res)
    assert sim.limit_excess["ic2_impulse"] <= resim_module.LIMIT_TOLERANCE
    assert resim_module.check(p2, sim) == []


@pytest.mark.slow
def test_ic2_limit_no_pose_can_meet_is_named(ic2_free_contact):
    """The contact held 5 cm beyond the CoP (IC2 then needs about 0.05 |P| N m s, eq. 53) and a bound
    of 1e-3 N m s: stage 2 alone (warm-started from the pose) reports the IC2 torque impulse limit,
    with its excess, from the least-violation solve."""
    case, pb, pose, D = ic2_free_contact
    s_off = float(pose.s) + 0.05
    p2 = replace(_ic2_limited(pb, 1e-3), contact=dataclasses.replace(pb.contact, s_min=s_off, s_max=s_off))
    res = ApproachSolver(case.mb, p2, compile=False).solve(p2, pose)
    assert res.status is Status.INFEASIBLE and not res.success
    viol = {v["constraint"]: v for v in res.violations}
    assert "ic2_limit" in viol, res.message
    assert viol["ic2_limit"]["amount"] > 0.01 and viol["ic2_limit"]["unit"] == "N m s"
    assert "IC2 torque impulse at contact exceeds its limit" in res.message


def test_resim_check_names_an_ic2_impulse_over_the_limit(ic2_free_contact):
    """The unlimited approach checked against a bound of D / 2: the re-simulation's check names
    ic2_impulse with the excess D - D / 2 (within the re-simulation drift)."""
    case, pb, pose, D = ic2_free_contact
    free = ApproachSolver(case.mb, pb, compile=False).solve(pb, pose)
    p2 = _ic2_limited(pb, 0.5 * D)
    miss = [m for m in resim_module.check(p2, resim_module.resimulate(case.mb, p2, free)) if m["name"] == "ic2_impulse"]
    assert len(miss) == 1 and miss[0]["residual"][0] == pytest.approx(0.5 * D, rel=0.05)
    assert "IC2 torque impulse at the re-simulated contact exceeds its limit" in resim_module.describe(miss[0])


@pytest.mark.slow
def test_plan_whose_check_saturates_is_not_a_success(ic2_free_contact, monkeypatch):
    """The full plan with the bound at D / 2 succeeds and its simulation check does not saturate;
    the same plan whose check saturates (a stand-in verify_plan reporting the 1.57 peak of the
    mean bound) is infeasible, with the ratio and the saturated share in the message."""
    case, pb, pose, D = ic2_free_contact
    p2 = _ic2_limited(pb, 0.5 * D)
    ok = plan(p2)
    assert ok.status is Status.SUCCESS and ok.success, ok.message
    it = ok.verification["ic2_torque"]
    assert it["ratio"] <= 1.0 and it["saturated_fraction"] == 0.0
    import planner.simulation as sim_module  # noqa: PLC0415
    real = sim_module.verify_plan

    def saturating(*a, **kw):
        out = real(*a, **kw)
        out["ic2_torque"] = dict(out["ic2_torque"], ratio=math.pi / 2, saturated_fraction=0.35)
        return out

    monkeypatch.setattr(sim_module, "verify_plan", saturating)
    bad = plan(p2)
    assert bad.status is Status.INFEASIBLE and not bad.success
    assert "the simulation check contradicts it: its IC2 pulse peaks at 1.5708 x the joint torque limit and " \
           "saturates on 35 % of the pulse samples" in bad.message


def test_plan_approach_without_verification_is_resimulated(monkeypatch):
    """A stage 2 that returns an unverified answer (plan_approach(verify=False)) is re-simulated by
    plan() itself; a fault there fails the plan."""
    real = approach_module.plan_approach
    monkeypatch.setattr(approach_module, "plan_approach",
                        lambda mb, problem, pose, **kw: real(mb, problem, pose, verify=False, **kw))
    problem = problem_from_file(PLAN)
    ok = plan(problem, verify=False)
    assert ok.success and ok.approach.verification["verified"] and ok.approach.verification["rounds"] == []
    monkeypatch.setattr(resim_module, "resimulate", _biased_resim(-3e-4))
    bad = plan(problem, verify=False)
    assert bad.status is Status.NOT_VERIFIED and not bad.success and "independent re-simulation fails" in bad.message


def test_rate_overshoot_between_check_points_tightens_the_rate_margin():
    """Rate limit 10 deg/s active (torque 0.5 N m, 5 s): a re-simulation whose rates bulge 0.2 %
    above the planned peak between the check points misses the limit; the re-solve holds that
    joint's rate 2 (m + e / L) below the limit, and the re-simulated rate stays within it."""
    base = problem_from_file(PLAN)
    robot = with_limits(base.robot, torque=(0.5, 0.5), wheel_torque=0.5, rate=(math.radians(10),) * 2)
    problem = replace(base, horizon=dataclasses.replace(base.horizon, t_min=5.0, t_max=5.0, intervals=20), robot=robot)
    mb = Multibody(problem.robot)
    pose = solve_pose(problem, mb)
    real = resim_module.resimulate
    bulge = 2e-3

    def fake(mb, problem, plan, **kw):
        sim = real(mb, problem, plan, **kw)
        for i, (link, joint) in enumerate(zip(problem.robot.links, problem.robot.joint_names)):
            sim.limit_excess[f"joint_rate:{joint}"] = float(np.max(np.abs(sim.v[3 + i]))) * (1 + bulge) - link.rate_limit
        return sim

    res = ApproachSolver(mb, problem, compile=False).solve_verified(problem, pose, resimulate=fake)
    assert res.success, res.message
    v = res.verification
    first = v["rounds"][0]["misses"]
    assert first and all(m["kind"] == "limit" and m["name"].startswith("joint_rate:") for m in first)
    assert v["resolves"] == 1 and v["misses"] == []
    for m in first:
        j = [f"joint_rate:{n}" for n in problem.robot.joint_names].index(m["name"])
        L = problem.robot.links[j].rate_limit
        want = 2 * (approach_module.RATE_MARGIN + m["residual"][0] / L)
        assert v["margins"][m["name"]] == pytest.approx(want, rel=1e-12)
        # the re-solved plan holds the rate that far inside (the real re-simulation confirms it)
        assert np.max(np.abs(res.resim.v[3 + j])) <= L * (1 - want) * (1 + 1e-6)
        assert np.max(np.abs(res.resim.v[3 + j])) >= L * (1 - want) * (1 - 1e-3)         # and the limit is active
    assert "joint_rate:" in res.message and "of its limit" in res.message


def _simulate_scenario():
    from planner.config import ProblemFile  # noqa: PLC0415
    from planner.scenario import scenario_from_problem  # noqa: PLC0415

    pf = ProblemFile(PROBLEMS / "table1_simulate.yaml")
    return pf.robot, scenario_from_problem(pf)


def test_simulate_plan_strikes_where_the_approach_arrives(table1_planned, tmp_path):
    """``simulate --plan result.json`` starts from the re-simulated final state and strikes at the
    approach's s, as the plan's own check does."""
    from planner.simulate_cmd import apply_plan  # noqa: PLC0415

    _, res = table1_planned
    path = tmp_path / "result.json"
    path.write_text(res.to_json())
    sc = apply_plan(str(path), *_simulate_scenario())
    assert sc.impact.s == res.approach.s == res.verification.contact_s_m
    np.testing.assert_array_equal(sc.q0, res.approach.resim.qT)
    np.testing.assert_array_equal(sc.v0, res.approach.resim.vT)


_NULL_JOINT = {"base_x_m": 0.0, "base_y_m": 0.0, "base_theta_rad": 0.0, "joint1_rad": None, "joint2_rad": 0.0}


@pytest.mark.parametrize("key, value, match", [
    ("resimulation", {"q_final": {"base_x_m": 0.0}}, r"resimulation: expected a complete plan result for robot "
                                                     r"'table1_planar' .*without a valid q_final.base_y_m"),
    ("resimulation", {"v_final": None}, r"resimulation: .*without a valid v_final"),
    ("resimulation", {"q_final": _NULL_JOINT}, r"bad.json: resimulation.q_final: expected 5 finite numbers"),
    ("stage2", {"contact_s_m": "far"}, r"bad.json: stage2: expected a complete plan result .*without a valid "
                                       r"contact_s_m"),
    ("stage2", {"contact_s_m": 1.5}, r"bad.json: stage2.contact_s_m: expected a number in \[0, 1\] m, got 1.5"),
])
def test_simulate_plan_bad_approach_entries(table1_planned, tmp_path, key, value, match):
    from planner.simulate_cmd import apply_plan  # noqa: PLC0415

    d = json.loads(table1_planned[1].to_json())
    d[key] = dict(d[key], **value)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match=match):
        apply_plan(str(bad), *_simulate_scenario())
