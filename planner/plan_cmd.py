"""``preimpact plan FILE``: the impact pose (stage 1) and the approach trajectory (stage 2).

The work is :func:`planner.planning.plan`; this module parses the arguments, prints the
report (or the JSON) and maps ``result.status`` to the exit code (``Status.exit_code``):
0 a plan that meets every hard guideline, verified by an independent re-simulation of the
approach, 2 bad input, 3 infeasible (the guidelines that cannot be met are named with the least
violation found) or not verified (what the re-simulation of the approach misses and by how much), 1 a solver
failure that is not a proven infeasibility.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from .planning import ic2_torque_check, plan
from .problem import PlanProblem, problem_from_file
from .result import PlanResult
from .vocabulary import Status


def add_arguments(p) -> None:
    p.add_argument("file", help="problem YAML file (robot, state, target, contact, impact, guidelines, ...)")
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of the text report")
    p.add_argument("--out", metavar="DIR", help="write result.json and trajectory.csv into DIR")
    p.add_argument("--plot", metavar="DIR", help="write the impact-pose and trajectory figures (PNG) into DIR")
    p.add_argument("--animate", metavar="DIR",
                   help="write an animation of the approach and the impact into DIR (approach.gif; .mp4 too with ffmpeg)")
    p.add_argument("--no-verify", action="store_true",
                   help="skip the simulation check of the impact (the approach's re-simulation still decides success)")
    p.add_argument("--stage1-only", action="store_true", help="plan the impact pose only (no approach trajectory)")


# ---------------------------------------------------------------------- report
def _fmt(xs, f="{:.4g}") -> str:
    return "[" + ", ".join(f.format(float(x)) for x in np.ravel(xs)) + "]"


def _q_text(robot, q) -> str:
    """A pose as ``<name> <value> <unit>``: positions in m, angles in deg (wrapped to (-180, 180])."""
    parts = []
    for name, unit, x in zip(robot.q_names, robot.q_units, np.ravel(q)):
        if unit == "rad":
            parts.append(f"{name} {math.degrees(math.atan2(math.sin(x), math.cos(x))):.4f} deg")
        else:
            parts.append(f"{name} {x:.6f} {unit}")
    return ", ".join(parts)


def _named(names, values, f="{:.4g}") -> str:
    return ", ".join(f"{n} {f.format(float(x))}" for n, x in zip(names, np.ravel(values)))


def pose_lines(problem: PlanProblem, pose, title: str) -> list[str]:
    """Text block describing one impact pose."""
    robot = problem.robot
    last = robot.links[-1]
    return [f"{title} ({pose.start}): Ipopt {pose.ipopt_status}, {pose.iterations} iterations, "
            f"objective {pose.objective:.6g}",
            f"  pose: {_q_text(robot, pose.q)}",
            f"  contact at {pose.s:.6f} m along {last.name} (CoP at {last.l_cop:.6f} m, distance "
            f"{pose.cop_distance:+.3e} m), point ({pose.contact_point[0]:.6f}, {pose.contact_point[1]:.6f}) m"]


_STATUS_WORD = {Status.SUCCESS: "OK", Status.INFEASIBLE: "INFEASIBLE", Status.FAILED: "FAILED",
                Status.NOT_VERIFIED: "NOT VERIFIED", Status.SKIPPED: "SKIPPED"}


def report(result: PlanResult, problem: PlanProblem) -> str:
    """The text report ``preimpact plan`` prints."""
    robot = problem.robot
    pose = result.pose
    mode = problem.impact_mode.mode
    lines = [f"preimpact plan: {problem.source} (robot {robot.name!r}, {robot.n} links, "
             f"impact mode {mode if isinstance(mode, str) else ', '.join(mode)})"]
    lines.append(f"status: {_STATUS_WORD[Status(result.status)]}: {result.message}")
    t = pose.timings
    lines.append(f"stage 1 (impact pose): build {t['build_s'] * 1e3:.1f} ms "
                 f"({'compiled' if t.get('compiled') else 'interpreted'}{', cached' if t.get('cache_hit') else ''}), "
                 f"solve {t['solve_s'] * 1e3:.1f} ms over {len(pose.get('starts', []))} starts, "
                 f"{pose.get('iterations_total', pose.iterations)} iterations in all")
    lines += pose_lines(problem, pose, "  best" if pose.status is Status.SUCCESS else "  least-violation pose")
    lines.append(f"  {'guideline':<16}{'residual':>26}{'tolerance':>12}{'bound':>16}  {'hard':<5} met")
    for name, g in pose.guidelines.items():
        b = _fmt(g.bound) if g.bound else ""
        lines.append(f"  {name:<16}{_fmt(g.residual, '{:.3e}'):>26}{g.tolerance:>12.3g}{b:>16}  "
                     f"{'hard' if g.hard else 'soft':<5} {'yes' if g.met else 'NO'}"
                     + ("  (design: the pose cannot change it)" if g.kind == "design" else ""))
    lines.append(f"  {'joint':<8}{'Omega~ exact':>14}{'eq. (7)':>12}")
    for name, w, w7 in zip(robot.joint_names, np.ravel(pose.omega), np.ravel(pose.omega_eq7)):
        lines.append(f"  {name:<8}{w:>14.4e}{w7:>12.4e}")
    dv = np.ravel(pose.dv)
    lines.append(f"  base velocity jump {_fmt(dv[0:2], '{:.3e}')} m/s, base rate jump {dv[2]:.3e} rad/s")
    if problem.impact_mode.is_ic2:
        lim = problem.ic2_impulse_limit
        lines.append(f"  IC2 torque impulses {_named(robot.actuator_names, pose.dtau, '{:.4e}')} N m s (limit {lim:.4g}"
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
        lines.append(f"    Omega~ {_named(robot.joint_names, ru.omega, '{:.3e}')}")
    elif pose.status is Status.SUCCESS:
        lines.append("  runner-up: no second distinct pose met the hard guidelines")
    if result.get("robust") is not None:
        lines += result.robust.report_lines(problem)
    ap = result.approach
    if ap is not None:
        at = ap.get("timings", {})
        lines.append(f"stage 2 (approach): {_STATUS_WORD[Status(ap.status)]}: {ap.message}")
        lines.append(f"  Ipopt {ap.get('ipopt_status')}, {ap.get('iterations')} iterations, build "
                     f"{at.get('build_s', float('nan')):.2f} s, solve {at.get('solve_s', float('nan')):.2f} s, "
                     f"final time {float(ap.get('T', float('nan'))):.4g} s")
        if ap.get("contact_point") is not None:
            lines.append(f"  contact point at the final time {_fmt(ap.contact_point, '{:.6f}')} m, target "
                         f"{_fmt(ap.get('target_point_T', []), '{:.6f}')} m, relative velocity "
                         f"{_fmt(ap.get('contact_velocity_rel', []), '{:.4g}')} m/s")
        if ap.get("clearance"):
            lines.append("  " + clearance_text(ap.clearance, "planned clearance (nodes)", problem))
        for name, g in (ap.get("guidelines") or {}).items():
            lines.append(f"  terminal {name:<16}{_fmt(g.residual, '{:.3e}'):>26}  "
                         f"{'hard' if g.hard else 'soft':<5} {'yes' if g.met else 'NO'}")
        for v in ap.get("violations") or []:
            lines.append(f"  could not be met: {v['constraint']} by {v['amount']:.4g} {v['unit']}")
        lines += resim_lines(ap)
    lines += verification_lines(result.get("verification"), robot)
    for n in result.notes:
        lines.append(f"note: {n}")
    return "\n".join(lines)


def _g(d, *names, default=None):
    for n in names:
        if isinstance(d, dict) and d.get(n) is not None:
            return d[n]
    return default


def verification_lines(verification, robot) -> list[str]:
    """Text block of the plan's simulation check (planner.simulation.verify_plan): the check's own
    ``report_lines()`` when it has them, else read from its JSON form."""
    if hasattr(verification, "report_lines"):
        return list(verification.report_lines())
    ver = verification.to_dict() if hasattr(verification, "to_dict") else verification
    if not ver:
        return []
    shape = _g(ver, "shape", default="?")
    shape = {"half_sine": "half-sine", "rect": "rectangular"}.get(shape, shape)
    dur = float(_g(ver, "duration_s", "duration", default=math.nan))
    s = float(_g(ver, "contact_s_m", "s", default=math.nan))
    out = [f"simulation check ({shape} pulse of {dur * 1e3:.3g} ms at {s:.6f} m along the last link, "
           f"from the {_g(ver, 'state', default='?')}):"]
    for name, m in (_g(ver, "controllers", default={}) or {}).items():
        peak = _g(m, "peak_impact_N", "peak_reaction_impact_N", "peak_impact", default={})
        om = _g(m, "omega_tilde", "omega", default={})
        out.append(f"  {name:<6} peak |N| during impact {_fmt(_vals(peak, robot.joint_names), '{:.4g}')} N, "
                   f"Omega~ {_fmt(_vals(om, robot.joint_names), '{:.3g}')}")
    red = _g(ver, "reduction", "peak_reduction")
    if red is not None:
        out.append(f"  IC2 reduction of the peak reaction vs free joints {_fmt(_vals(red, robot.joint_names), '{:.3g}')}")
    it = ic2_torque_check(ver)
    if it:
        names = robot.actuator_names
        peak = _vals(_g(it, "peak_Nm", "peak", default=[]), names)
        limit = _vals(_g(it, "limit_Nm", "limit", default=[]), names)
        pred = _vals(_g(it, "predicted_peak_Nm", "predicted_peak", default=[]), names)
        ratio = float(_g(it, "ratio", default=math.nan))
        frac = float(_g(it, "saturated_fraction", default=0.0))
        out.append(f"  IC2 peak torque {_fmt(peak, '{:.4g}')} N m against the limit {_fmt(limit, '{:.4g}')} N m "
                   f"(ratio {ratio:.6g}; the impulse model predicts {_fmt(pred, '{:.4g}')}), saturated on "
                   f"{100 * frac:.3g} % of the pulse samples")
    return out


def _vals(x, names) -> list[float]:
    """A per-joint or per-actuator value as a list, whether it came keyed by name or as a list."""
    if isinstance(x, dict):
        return [math.nan if x.get(n) is None else float(x[n]) for n in names if n in x] or \
            [math.nan if v is None else float(v) for v in x.values()]
    return [math.nan if v is None else float(v) for v in (x or [])]


def resim_lines(ap) -> list[str]:
    """Text block of the approach's re-simulation and what it verified."""
    from .resim import describe  # noqa: PLC0415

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
    if sim.get("clearance"):
        out.append("    " + clearance_text(sim.clearance, "re-simulated clearance (dense grid)"))
    for m in ver["misses"]:
        out.append(f"    misses: {describe(m)}")
    return out


def clearance_text(c: dict, what: str, problem: PlanProblem | None = None) -> str:
    """One line of a collision report (planner.collision): the least clearance, its pair and time."""
    exempt = ""
    if problem is not None and problem.collision is not None:
        names = [problem.robot.link_names[i - 1] for i in problem.clearance_links()]
        exempt = f"; {' and '.join(names)} may touch the target in the last {c['exempt_window_s']:.3g} s"
    return (f"{what}: least {c['min_clearance_m']:.4g} m between {c['pair']} at t = {c['t_s']:.4g} s "
            f"(required {c['required_m']:.4g} m{exempt})")


def run(args) -> int:
    from .config import ProblemFile  # noqa: PLC0415

    if getattr(ProblemFile(args.file, spatial_ok=True).robot, "kind", "planar") == "spatial":
        from .spatial_plan import run_spatial_plan  # noqa: PLC0415

        return run_spatial_plan(args)
    problem = problem_from_file(args.file)
    result = plan(problem, stage1_only=args.stage1_only, verify=not args.no_verify)
    if args.json:
        print(result.to_json())
    else:
        print(report(result, problem))
    if args.out:
        for p in result.save(args.out):
            print(f"wrote {p}", file=sys.stderr if args.json else sys.stdout)
    if args.plot:
        from .plan_plots import plot_plan  # noqa: PLC0415 - matplotlib only when plotting

        for p in plot_plan(result, problem, args.plot):
            print(f"wrote {p}", file=sys.stderr if args.json else sys.stdout)
    if args.animate:
        from .plan_plots import animate_plan_result  # noqa: PLC0415 - matplotlib only when animating

        paths = animate_plan_result(result, problem, args.animate)
        for p in paths:
            print(f"wrote {p}", file=sys.stderr if args.json else sys.stdout)
        if not paths:
            print("note: no approach to animate (stage 2 did not run)", file=sys.stderr if args.json else sys.stdout)
    status = Status(result.status)
    if status is Status.INFEASIBLE:
        print(f"preimpact: infeasible: {result.message}", file=sys.stderr)
    elif status is Status.NOT_VERIFIED:
        print(f"preimpact: not verified: {result.message}", file=sys.stderr)
    elif status is not Status.SUCCESS:
        print(f"preimpact: solver failure: {result.message}", file=sys.stderr)
    return status.exit_code
