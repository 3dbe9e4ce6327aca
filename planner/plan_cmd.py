"""``preimpact plan FILE``: the impact pose (stage 1) and the approach trajectory (stage 2).

Exit codes: 0 a plan that meets every hard guideline, verified by an independent
re-simulation of the approach (planner/resim.py), 2 bad input, 3 infeasible (the guidelines
that cannot be met are named with the least violation found, or what the re-simulation of the
approach misses and by how much), 1 a solver failure that is not a proven infeasibility.
"""

from __future__ import annotations

import importlib
import math
import sys
import time

import numpy as np

from .problem import PlanProblem, problem_from_file
from .result import STATUS_FAILED, STATUS_INFEASIBLE, STATUS_OK, PlanResult

EXIT_OK, EXIT_FAILED, EXIT_INFEASIBLE = 0, 1, 3


def add_arguments(p) -> None:
    p.add_argument("file", help="problem YAML file (robot, initial, target, contact, impact, guidelines, ...)")
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of the text report")
    p.add_argument("--out", metavar="DIR", help="write result.json and trajectory.csv into DIR")
    p.add_argument("--plot", metavar="DIR", help="write the impact-pose and trajectory figures (PNG) into DIR")
    p.add_argument("--no-verify", action="store_true",
                   help="skip the simulation check of the impact (the approach's re-simulation still decides success)")
    p.add_argument("--stage1-only", action="store_true", help="plan the impact pose only (no approach trajectory)")


def _stage2(problem: PlanProblem, mb, pose):
    """Run the approach OCP; returns (result or None, note or None)."""
    try:
        approach = importlib.import_module("planner.approach")
        plan_approach = approach.plan_approach
    except (ImportError, AttributeError) as exc:
        return None, f"stage 2 unavailable ({type(exc).__name__}: {exc}); the impact pose alone is reported"
    return plan_approach(mb, problem, pose), None


def _verify(problem: PlanProblem, mb, pose, approach) -> tuple[dict | None, str | None]:
    """Simulation check of the plan (planner.simulation), when that module offers one."""
    try:
        sim = importlib.import_module("planner.simulation")
    except ImportError as exc:
        return None, f"simulation check unavailable ({exc})"
    fn = getattr(sim, "verify_plan", None)
    if fn is None:
        return None, "simulation check not wired (planner.simulation has no verify_plan)"
    return fn(problem, mb, pose, approach), None


def _resim_unverified(mb, problem: PlanProblem, approach) -> None:
    """Re-simulate a solved approach that comes without a verification (a stage 2 other than
    plan_approach's verified one): no re-solve, the plan fails when the re-simulation misses."""
    from . import resim

    sim = resim.resimulate(mb, problem, approach)
    misses = resim.check(problem, sim)
    approach.resim = sim
    approach.verification = dict(verified=not misses, misses=misses, resolves=0,
                                 margins=dict(approach.get("margins") or {}), rounds=[])
    if misses:
        approach.update(success=False, status=1, message="approach solved, but its independent re-simulation fails: "
                        + "; ".join(resim.describe(m) for m in misses))


def plan(problem: PlanProblem, *, stage1_only: bool = False, verify: bool = True) -> PlanResult:
    """Plan ``problem``: stage 1 then (unless ``stage1_only`` or infeasible) stage 2.

    A solved approach is a success only when its independent re-simulation (planner/resim.py:
    solve_ivp on the explicit dynamics under the planned torques) meets every hard guideline, the
    contact and the limits at the re-simulated final state; stage 2 re-solves with tightened
    guideline margins until it does (planner.approach.ApproachSolver.solve_verified), else the
    plan is infeasible (status 1, exit 3) with what the re-simulation misses and by how much.
    ``verify`` runs the simulation check of the impact (planner.simulation.verify_plan), which
    strikes from the re-simulated final state at the approach's contact distance s; a check whose
    IC2 pulse saturates a joint torque makes the plan infeasible (status 1), although stage 2 bounds
    the IC2 torque impulse at its contact (the peak-corrected problem.ic2_impulse_limit).

    Returns
    -------
    PlanResult
        status 0 ok, 1 infeasible (stage 1 or 2, or a re-simulation that misses), 2 solver failure.
    """
    from .pose import _mb_for, solve_pose

    t0 = time.perf_counter()
    mb = _mb_for(problem)
    pose = solve_pose(problem, mb)
    notes: list[str] = []
    approach = None
    status, message = pose.status, pose.message
    timings = {"stage1": dict(pose.timings)}
    robust, target_pose = _robust(problem, mb, pose, notes, timings)
    if robust is not None and not robust.success and pose.status == STATUS_OK:
        status, message = STATUS_FAILED, f"{pose.message}; but the robust pose failed: {robust.message}"
    if status == STATUS_OK and not stage1_only:
        approach, note = _stage2(problem, mb, target_pose)
        if note:
            notes.append(note)
        if approach is not None:
            if approach.status == 0 and approach.get("verification") is None:
                _resim_unverified(mb, problem, approach)
            timings["stage2"] = dict(approach.get("timings", {}))
            if approach.status != 0:
                status = STATUS_INFEASIBLE if approach.status == 1 else STATUS_FAILED
                message = f"stage 2 (approach): {approach.message}"
            else:
                sim = approach.resim
                message = (f"{pose.message}; approach planned ({approach.message}) and verified by its "
                           f"re-simulation (every hard guideline met, contact error {sim.contact_error:.2g} m)")
                if robust is not None and robust.success:  # the robust pose as stage 2 flies it
                    robust.evaluate_approach(problem, approach)
    elif stage1_only:
        notes.append("stage 2 skipped (--stage1-only)")
    verification = None
    # The check simulates the impact from the approach's re-simulated final state (or the pose at
    # rest when stage 2 is unavailable); --stage1-only keeps the command quick and skips it.
    if verify and status == STATUS_OK and not stage1_only:
        verification, note = _verify(problem, mb, target_pose, approach)
        if note:
            notes.append(note)
        sat = _saturation(verification)
        if sat:
            status, message = STATUS_INFEASIBLE, f"{message}; but the simulation check contradicts it: {sat}"
    timings["total"] = time.perf_counter() - t0
    return PlanResult(status=status, success=status == STATUS_OK, message=message, problem=problem.source,
                      pose=pose, approach=approach, notes=notes, timings=timings, verification=verification,
                      q_names=_q_names(problem), robot=problem.robot, robust=robust)


def _robust(problem: PlanProblem, mb, pose, notes: list, timings: dict):
    """The robust pose (planner.robust) when the problem has a ``robust:`` section: (result or None,
    the pose stage 2 approaches: the robust one when it verified, else stage 1's)."""
    if problem.robust is None:
        return None, pose
    from .robust import solve_robust

    robust = solve_robust(problem, pose, mb)
    timings["robust"] = dict(robust.timings)
    if robust.success:
        notes.append("stage 2 approaches the robust pose (robust.robust.pose); stage1 is the nominal pose")
        return robust, robust.pose
    return robust, pose


def _saturation(verification: dict | None) -> str:
    """What the simulation check's IC2 pulse saturates ("" when nothing): its commanded torques
    must stay within the limits, the plan having bounded the IC2 torque impulse at contact."""
    it = (verification or {}).get("ic2_torque")
    if not it:
        return ""
    ratio, frac = float(it.get("ratio", math.nan)), float(it.get("saturated_fraction", 0.0))
    if (math.isfinite(ratio) and ratio > 1.0) or frac > 0.0:
        return (f"its IC2 pulse peaks at {ratio:.6g} x the joint torque limit and saturates on "
                f"{100.0 * frac:.3g} % of the pulse samples")
    return ""


def _q_names(problem: PlanProblem) -> list[str]:
    return ["x_b", "y_b", "theta_b"] + [f"q{i + 1}" for i in range(problem.robot.n)]


# ---------------------------------------------------------------------- report
def _fmt(xs, f="{:.4g}") -> str:
    return "[" + ", ".join(f.format(float(x)) for x in np.ravel(xs)) + "]"


def pose_lines(problem: PlanProblem, pose, title: str) -> list[str]:
    """Text block describing one impact pose."""
    q = np.asarray(pose.q)
    last = problem.robot.links[-1]
    deg = [math.degrees(math.atan2(math.sin(a), math.cos(a))) for a in q[2:]]
    out = [f"{title} ({pose.start}): Ipopt {pose.ipopt_status}, {pose.iterations} iterations, "
           f"objective {pose.objective:.6g}",
           f"  base CM ({q[0]:.6f}, {q[1]:.6f}) m, theta_b {deg[0]:.4f} deg, q {_fmt(deg[1:], '{:.4f}')} deg",
           f"  contact s = {pose.s:.6f} m on {last.name} (CoP at {last.l_cop:.6f} m, distance "
           f"{pose.cop_distance:+.3e} m), point ({pose.contact_point[0]:.6f}, {pose.contact_point[1]:.6f}) m"]
    return out


def report(result: PlanResult, problem: PlanProblem) -> str:
    """The text report ``preimpact plan`` prints."""
    pose = result.pose
    mode = problem.impact_mode.mode
    lines = [f"preimpact plan: {problem.source} (robot {problem.robot.name!r}, {problem.robot.n} links, "
             f"impact mode {mode if isinstance(mode, str) else ', '.join(mode)})"]
    status = {STATUS_OK: "OK", STATUS_INFEASIBLE: "INFEASIBLE", STATUS_FAILED: "FAILED"}[result.status]
    lines.append(f"status: {status}: {result.message}")
    t = pose.timings
    lines.append(f"stage 1 (impact pose): build {t['build'] * 1e3:.1f} ms "
                 f"({'compiled' if t.get('compiled') else 'interpreted'}{', cached' if t.get('cache_hit') else ''}), "
                 f"solve {t['solve'] * 1e3:.1f} ms over {len(pose.get('starts', []))} starts, "
                 f"{pose.get('iterations_total', pose.iterations)} iterations in all")
    lines += pose_lines(problem, pose, "  best" if pose.status == STATUS_OK else "  least-violation pose")
    lines.append(f"  {'guideline':<16}{'residual':>26}{'tolerance':>12}{'bound':>16}  {'hard':<5} met")
    for name, g in pose.guidelines.items():
        b = _fmt(g.bound) if g.bound else ""
        lines.append(f"  {name:<16}{_fmt(g.residual, '{:.3e}'):>26}{g.tolerance:>12.3g}{b:>16}  "
                     f"{'hard' if g.hard else 'soft':<5} {'yes' if g.met else 'NO'}"
                     + ("  (design: the pose cannot change it)" if g.kind == "design" else ""))
    lines.append(f"  {'joint':<8}{'Omega~ exact':>14}{'eq. (7)':>12}")
    for i, (w, w7) in enumerate(zip(np.ravel(pose.omega), np.ravel(pose.omega_eq7))):
        lines.append(f"  {i + 1:<8}{w:>14.4e}{w7:>12.4e}")
    dv = np.ravel(pose.dv)
    lines.append(f"  base velocity jump {_fmt(dv[0:2], '{:.3e}')} m/s, {dv[2]:.3e} rad/s")
    if problem.impact_mode.is_ic2:
        lim = problem.ic2_impulse_limit
        lines.append(f"  IC2 torque impulses {_fmt(pose.dtau, '{:.4e}')} N m s (limit {lim:.4g}"
                     + (f" = {problem.impact_mode.torque_limit:.4g} N m peak x {problem.impact.duration:.4g} s / "
                        f"{problem.impact.peak_factor:.4g} ({problem.impact.shape})" if math.isfinite(lim) else "")
                     + ")")
    if pose.get("violations"):
        lines.append("  could not be met:")
        for v in pose.violations:
            lines.append(f"    {v['name']}: least violation {v['violation']:.4g} {v['unit']}"
                         + (f" (residual {_fmt(v['residual'], '{:.4g}')})" if "residual" in v else "")
                         + (f" - {v['note']}" if v.get("note") else ""))
    for a in pose.get("alternatives", []):
        lines.append(f"    or relax {a['name']} instead: least violation {a['violation']:.4g} {a['unit']}")
    ru = pose.get("runner_up")
    if ru is not None:
        lines += pose_lines(problem, ru, "  runner-up")
        lines.append(f"    Omega~ {_fmt(ru.omega, '{:.3e}')}")
    elif pose.status == STATUS_OK:
        lines.append("  runner-up: no second distinct pose met the hard guidelines")
    if result.get("robust") is not None:
        lines += result.robust.report_lines(problem)
    ap = result.approach
    if ap is not None:
        at = ap.get("timings", {})
        lines.append(f"stage 2 (approach): {'OK' if ap.status == 0 else 'FAILED'}: {ap.message}")
        lines.append(f"  Ipopt {ap.get('ipopt_status')}, {ap.get('iterations')} iterations, build "
                     f"{at.get('build', float('nan')):.2f} s, solve {at.get('solve', float('nan')):.2f} s, "
                     f"T = {float(ap.get('T', float('nan'))):.4g} s")
        if ap.get("contact_point") is not None:
            lines.append(f"  contact point at T {_fmt(ap.contact_point, '{:.6f}')} m, target "
                         f"{_fmt(ap.get('target_point_T', []), '{:.6f}')} m, relative velocity "
                         f"{_fmt(ap.get('contact_velocity_rel', []), '{:.4g}')} m/s")
        for name, g in (ap.get("guidelines") or {}).items():
            if hasattr(g, "residual"):
                lines.append(f"  terminal {name:<16}{_fmt(g.residual, '{:.3e}'):>26}  "
                             f"{'hard' if g.hard else 'soft':<5} {'yes' if g.met else 'NO'}")
        for v in ap.get("violations") or []:
            lines.append(f"  could not be met: {v}")
        lines += resim_lines(ap)
    ver = result.get("verification")
    if ver:
        lines += ver.report_lines()
    for n in result.notes:
        lines.append(f"note: {n}")
    return "\n".join(lines)


def resim_lines(ap) -> list[str]:
    """Text block of the approach's re-simulation and what it verified."""
    sim, ver = ap.get("resim"), ap.get("verification")
    if sim is None or ver is None:
        return []
    st = sim.get("settings", {})
    out = [f"  re-simulation (solve_ivp {st.get('method', '?')}, rtol {st.get('rtol', float('nan')):.0e}, explicit "
           f"dynamics, planned torques): {'verified' if ver['verified'] else 'NOT verified'}"
           + (f" after {ver['resolves']} re-solve(s) with tightened margins" if ver["resolves"] else ""),
           f"    contact error {sim.contact_error:.3g} m, pose error {sim.pose_error_deg:.3g} deg, "
           f"momentum error {sim.momentum_error:.2g} (linear) {sim.angular_momentum_error:.2g} (angular), "
           f"largest limit excess {max(sim.limit_excess.values(), default=float('nan')):.3g}"]
    for name, g in sim.guidelines.items():
        if g.hard and g.kind != "design":
            out.append(f"    re-simulated {name:<16}{_fmt(g.residual, '{:.4e}'):>26}  tolerance {g.tolerance:.4g}"
                       + (f" bound {_fmt(g.bound)}" if g.bound else "") + f"  {'yes' if g.met else 'NO'}")
    from .resim import describe

    for m in ver["misses"]:
        out.append(f"    misses: {describe(m)}")
    return out


def run(args) -> int:
    problem = problem_from_file(args.file)
    result = plan(problem, stage1_only=args.stage1_only, verify=not args.no_verify)
    if args.json:
        print(result.to_json())
    else:
        print(report(result, problem))
    if args.out:
        for p in result.write(args.out):
            print(f"wrote {p}", file=sys.stderr if args.json else sys.stdout)
    if args.plot:
        from .plan_plots import plot_plan

        for p in plot_plan(result, problem, args.plot):
            print(f"wrote {p}", file=sys.stderr if args.json else sys.stdout)
    if result.status == STATUS_INFEASIBLE:
        print(f"preimpact: infeasible: {result.message}", file=sys.stderr)
        return EXIT_INFEASIBLE
    if result.status != STATUS_OK:
        print(f"preimpact: solver failure: {result.message}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
