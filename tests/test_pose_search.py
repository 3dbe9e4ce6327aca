"""Stage 1's search is complete: problems built from a feasible pose are solved, never reported infeasible.

Every problem here is generated from its answer (tests/pose_generators.py): a random robot of
2-6 links, a random impact pose meeting the hard guidelines (links normal in a random sign
pattern, impact normal to the last link, contact at its CoP), the target placed on it and the
base placement made consistent with it. The planner must then succeed with an objective no
worse than the generating pose's, and its pose is checked with numpy and fresh Multibody
Functions, not with the NLP. The generated problems span many structures (2-6 links, free,
IC2 and partly locked joints), each its own compiled build, so their stage-1 NLP is interpreted
here (``solver.compile: false``); the compiled path is the same NLP, run by the zig-zag CLI
tests below and by tests/test_pose.py.
"""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import guidelines as G
from planner import pose as P
from planner import resim as resim_module
from planner.cli import main
from planner.planning import plan
from planner.pose_starts import search_starts, wrap_into
from planner.problem import Guideline, Target, problem_from_file, replace
from planner.vocabulary import Status

from conftest import PROBLEMS
from pose_generators import generated_case, legacy_finds, reactions_numpy

ZIGZAG = PROBLEMS / "zigzag3_plan.yaml"
DEG = math.pi / 180


def interpreted(problem):
    return replace(problem, solver=replace(problem.solver, compile=False))


def family_of(case):
    """(epsilon, sigma...) of the generating pose: last-link orientation and normal-link signs."""
    pb, q = case.problem, case.q
    last = pb.robot.links[-1]
    a_n = q[2] + sum(q[3:]) + last.cm_angle
    phi = math.atan2(pb.target.normal[1], pb.target.normal[0])
    return (1 if math.sin(a_n - phi) > 0 else -1,) + tuple(case.pattern)


def check_pose(case, res, *, omega_tiny: bool):
    """Independent checks of a stage-1 pose against the generated problem."""
    pb, mb, n = case.problem, case.mb, case.problem.robot.n
    q, s = np.asarray(res.q, float), float(res.s)
    tgt = np.asarray(pb.target.point_at(P.contact_time(pb)))
    nrm = np.asarray(pb.target.normal)
    contact = np.array(mb.point(n)(q, [s, 0.0])[0]).ravel()
    assert np.linalg.norm(contact - tgt) <= 1e-7
    origins = np.array(mb.fk(q)[0]).reshape(2, n, order="F")
    for p in [q[0:2]] + [origins[:, k] for k in range(n - 1)]:
        assert np.dot(p - tgt, nrm) >= -1e-7                                # robot outside the target
    assert pb.contact.s_min - 1e-9 <= s <= pb.contact.s_max + 1e-9
    for i in range(n):
        assert pb.robot.links[i].q_min - 1e-9 <= q[3 + i] <= pb.robot.links[i].q_max + 1e-9
    # Normal links and normal impact from the joint-CM line angles written out here.
    lines = np.cumsum(q[2:])[1:] + np.array([l.cm_angle for l in pb.robot.links])
    tol_l, tol_i = pb.guidelines["normal_links"].tolerance, pb.guidelines["normal_impact"].tolerance
    assert np.all(np.abs(np.cos(np.diff(lines))) <= tol_l + 1e-9)
    assert abs(math.cos(lines[-1]) * nrm[0] + math.sin(lines[-1]) * nrm[1]) <= tol_i + 1e-9
    if pb.base.position == "cm":
        assert np.allclose(np.array(mb.system_cm(q)).ravel(), P.cm_target(pb, mb), atol=1e-7)
    if pb.base.position == "fixed":
        assert np.allclose(q[0:2], pb.state.q[0:2], atol=1e-12)
    if pb.base.position == "box":
        (xl, xh), (yl, yh) = pb.base.box
        assert xl - 1e-9 <= q[0] <= xh + 1e-9 and yl - 1e-9 <= q[1] <= yh + 1e-9
    modes = pb.impact_mode.joint_modes(n)
    dtau = np.asarray(res.dtau).ravel() if pb.impact_mode.is_ic2 else None
    om = reactions_numpy(mb, pb.robot, q, s, np.asarray(pb.impulse_vector), dtau=dtau, modes=modes)
    assert np.allclose(om, res.omega, rtol=1e-6, atol=1e-10)
    if "omega_bound" in pb.guidelines:
        assert np.all(om <= np.asarray(pb.guidelines["omega_bound"].bound) + 1e-9)
    if omega_tiny:
        assert np.all(om <= 1e-6), om                                        # exact reactions vanish
    # No worse than the pose the problem was built from (the planner's objective is Ipopt's,
    # whose bound relaxation may put soft slacks ~1e-10 below 0: hence the absolute slack).
    assert res.objective <= case.objective + 1e-6 * abs(case.objective) + 1e-6


# ---------------------------------------------------------------------- building the starts
@pytest.mark.parametrize("angle, lo, hi, want, out", [
    (0.5, -math.pi, math.pi, 0.5, 0.0),
    (0.5 + 2 * math.pi, -math.pi, math.pi, 0.5, 0.0),
    (-3.0, 0.0, 2 * math.pi, -3.0 + 2 * math.pi, 0.0),          # a wrap brings it inside
    (1.0, -0.5, 0.5, 1.0, 0.5),                                  # no wrap inside: nearest, 0.5 out
    (-2.0, 2.5, 5.0, -2.0 + 2 * math.pi, 0.0),
    (3.5, -4.0, 4.0, 3.5 - 2 * math.pi, 0.0),                    # both inside: the one nearer the middle
])
def test_wrap_into(angle, lo, hi, want, out):
    a, o = wrap_into(angle, lo, hi)
    assert a == pytest.approx(want, abs=1e-12) and o == pytest.approx(out, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10 ** 6), n=st.integers(2, 6), base=st.sampled_from(["cm", "fixed", "free"]),
       tol_deg=st.sampled_from([0.01, 2.0]), perturb=st.sampled_from([0.0, 0.95]),
       contact=st.sampled_from(["cop", "tip"]))
@pytest.mark.slow
def test_generating_family_is_never_pruned(seed, n, base, tol_deg, perturb, contact):
    """The family of a feasible pose always gets a start, also for a pose at the edge of wide
    tolerance bands (the pruning margins); for a fixed or CM-placed base with the pose at the
    bands' centre, one start *is* the generating pose, and every start of an unpruned family
    meets normal_links."""
    case = generated_case(seed, n, base=base, tol_deg=tol_deg, perturb=perturb, contact=contact)
    pb = case.problem
    found = search_starts(pb, np.asarray(pb.target.point), P.cm_target(pb, case.mb))
    assert found.families == 2 ** n
    fam = [s for s in found.starts if s.pattern == family_of(case)]
    assert fam and not fam[0].pruned, (fam[0].pruned if fam else "no start")
    assert len({s.pattern for s in found.starts}) == 2 ** n                    # every family is represented
    if base != "free" and perturb == 0.0:
        dist = []
        for s in fam:
            g = s.guess
            d = np.concatenate([g["base_xy"], [g["theta_b"]], g["qj"]]) - case.q
            d[2:] = np.arctan2(np.sin(d[2:]), np.cos(d[2:]))
            dist.append(max(np.max(np.abs(d)), abs(g["s"] - case.s)))
        assert min(dist) < 1e-9
    for s in found.candidates:
        g = s.guess
        q = np.concatenate([g["base_xy"], [g["theta_b"]], g["qj"]])
        rep = G.evaluate(pb, q, g["s"], case.mb).reports
        # normal_impact too, unless joint 1's limits clipped q_1 (a fixed or CM-placed base fixes it)
        assert rep["normal_links"].met, s.label


# ---------------------------------------------------------------------- stage 1 on generated problems
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10 ** 6), n=st.integers(2, 6), base=st.sampled_from(["cm", "fixed", "free", "box"]),
       mode=st.sampled_from(["free", "free", "ic2", "mixed"]), perturb=st.sampled_from([0.0, 0.0, 0.9]))
@pytest.mark.slow
def test_stage1_finds_a_pose_as_good_as_the_generating_one(seed, n, base, mode, perturb):
    """Stage 1 succeeds, with an objective no worse than the generating pose's, on every
    problem built from a feasible pose; the pose passes the independent checks and, with free
    joints at the CoP, its exact reactions vanish."""
    if mode == "mixed" and base in ("free", "box"):
        mode = "free"   # with the base free the family is a continuum: "no worse" is a local claim there
    case = generated_case(seed, n, base=base, mode=mode, perturb=perturb)
    res = P.solve_pose(interpreted(case.problem), case.mb)
    assert res.success and res.status is Status.SUCCESS, res.message
    check_pose(case, res, omega_tiny=mode in ("free", "ic2") and perturb == 0.0)


@pytest.mark.slow
@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10 ** 6), base=st.sampled_from(["cm", "fixed", "free"]))
def test_stage1_compiled_on_random_robots_of_one_structure(seed, base):
    """The shipped, compiled path on random 4-link robots: one build serves them all (the
    robot's numbers are parameters) and every generated problem is solved as above."""
    case = generated_case(seed, 4, base=base)
    res = P.solve_pose(case.problem, case.mb)
    assert res.timings["compiled"]
    assert res.success and res.status is Status.SUCCESS, res.message
    check_pose(case, res, omega_tiny=True)


@pytest.mark.slow
def test_the_two_pattern_search_missed_these_problems():
    """The baseline's starts (all +90 or all -90 deg), each solved alone on the hard problem,
    miss some of these problems: the generated set does exercise the sign patterns it never saw."""
    missed = 0
    for seed in range(6):
        case = generated_case(seed, 4, base="cm")
        if all(x == case.pattern[0] for x in case.pattern):
            continue
        pb = interpreted(case.problem)
        assert P.solve_pose(pb, case.mb).success
        missed += not legacy_finds(pb, case.mb)
    assert missed >= 1


# ---------------------------------------------------------------------- least violation
def test_least_violation_is_the_least_over_every_family():
    """Tip contact with an Omega~ bound no pose can meet: the reported pose has the least
    weighted sum of Omega~^2 among the poses of every family that meet the other hard
    guidelines (each family's start solved alone, bound removed, as the reference)."""
    case = generated_case(3, 3, base="cm", contact="tip")
    free_pb = interpreted(case.problem)                      # tip contact: no Omega~ bound generated
    assert "omega_bound" not in free_pb.guidelines
    pb = free_pb
    tight = replace(pb, guidelines=dict(pb.guidelines, omega_bound=Guideline("omega_bound", 0.0, True,
                                                                             bound=(1e-3,) * 3)))
    res = P.solve_pose(tight, case.mb)
    assert res.status is Status.INFEASIBLE and "omega_bound" in [v["name"] for v in res.violations], res.message
    assert "sign-pattern families" in res.message
    # Reference: every family's start (pruned ones too), one hard solve each, without the bound.
    nlp = P.build_nlp(free_pb, case.mb, stacked=False)
    bounds = P._bounds(free_pb, nlp)
    best = math.inf
    for label, guess in P.starting_points(free_pb, case.mb, complete=True):
        run = P._solve_once(free_pb, nlp, nlp.x.pack(guess), bounds)
        if run["status"] in P._CONVERGED:
            r = P._pose_result(free_pb, case.mb, run, label, {})
            if r.success:
                best = min(best, float(np.sum(np.asarray(r.omega) ** 2)))
    assert math.isfinite(best)
    om = reactions_numpy(case.mb, pb.robot, res.q, res.s, np.asarray(pb.impulse_vector))
    assert np.sum(om ** 2) <= best * (1 + 1e-6) + 1e-12
    assert res.violations[0]["violation"] == pytest.approx(np.max(om) - 1e-3, rel=1e-6)


def test_target_out_of_reach_prunes_every_family_and_reports_reach():
    """A target 20 m away: every family is pruned (reach) and the report names the reach."""
    pb = problem_from_file(PROBLEMS / "table1_plan.yaml")
    far = replace(pb, target=Target(point=(20.0, 0.0), normal=(-1.0, 0.0), approach_speed=0.05))
    found = P.search(far)
    assert found.candidates == [] and found.pruned.get("reach", 0) + found.pruned.get("outside", 0) == 4
    res = P.solve_pose(far)
    assert res.status is Status.INFEASIBLE and not res.success
    assert "reach" in [v["name"] for v in res.violations], res.message
    assert "4 sign-pattern families, 4 pruned" in res.message


# ---------------------------------------------------------------------- the zig-zag case of issue 8
def test_zigzag_stage1_cli(capsys):
    """`preimpact plan --stage1-only` exits 0 on the zig-zag pose (the shipped file, compiled);
    its exact reactions are <= 1e-6 of the impulse."""
    rc = main(["plan", str(ZIGZAG), "--stage1-only", "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err + out.out
    d = json.loads(out.out)["stage1"]
    q = np.array([d["q"][k] for k in ("base_x_m", "base_y_m", "base_theta_rad", "joint1_rad", "joint2_rad",
                                      "joint3_rad")])
    assert np.allclose(np.degrees(np.arctan2(np.sin(q[3:]), np.cos(q[3:]))), [30.0, 90.0, -90.0], atol=1e-3)
    pb = problem_from_file(ZIGZAG)
    from dynamics import Multibody

    mb = Multibody(pb.robot)
    om = reactions_numpy(mb, pb.robot, q, d["contact_s_m"], np.asarray(pb.impulse_vector))
    assert np.all(om <= 1e-6) and np.allclose(om, list(d["omega_tilde"].values()), rtol=1e-6, atol=1e-12)


def test_zigzag_was_infeasible_to_the_two_pattern_search():
    """The bug of issue 8, kept as a regression: no start of the baseline reaches the +- pose."""
    pb = interpreted(problem_from_file(ZIGZAG))
    assert not legacy_finds(pb, P.numeric_multibody(pb))


@pytest.mark.slow
def test_zigzag_full_plan_cli(capsys, tmp_path):
    """The full `preimpact plan` (stage 2, its re-simulation and the simulation check) exits 0 on
    the zig-zag case."""
    rc = main(["plan", str(ZIGZAG), "--out", str(tmp_path)])
    out = capsys.readouterr()
    assert rc == 0, out.err + out.out
    d = json.loads((tmp_path / "result.json").read_text())
    assert d["status"] == "success" and d["stage2"]["status"] == "success"


# ---------------------------------------------------------------------- full plans
@pytest.mark.parametrize("seed, n, limits", [
    (11, 2, "random"), (12, 3, "random"), (13, 4, "random"),
    (22, 4, "full"),          # was a strict xfail: the re-simulated pose missed the 0.01 deg bands
    (500, 5, "full"), (605, 6, "full"),
])
@pytest.mark.slow
def test_full_plan_on_generated_problems(seed, n, limits):
    """`plan` with stage 2 and the simulation check: status 0; the approach's re-simulated final
    state (planner.resim: solve_ivp under the planned torques) meets every hard guideline, on
    fresh Functions, and every limit; the re-simulated impact keeps Omega~ within its bound for
    both joint controllers."""
    case = generated_case(seed, n, base="cm", limits=limits)
    pb = interpreted(case.problem)
    res = plan(pb)
    assert res.status is Status.SUCCESS and res.success, res.message
    ap = res.approach
    sim = resim_module.resimulate(case.mb, pb, ap)              # independent of the loop's own call
    assert resim_module.check(pb, sim) == []
    rep = G.evaluate(pb, sim.qT, ap["s"], case.mb).reports
    assert all(g.met for g in rep.values() if g.hard), {k: g.residual for k, g in rep.items() if not g.met}
    bound = np.asarray(pb.guidelines["omega_bound"].bound)
    for name, run in res.verification.runs.items():
        assert np.all(run.metrics.omega_tilde <= bound), (name, run.metrics.omega_tilde)
