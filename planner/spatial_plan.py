"""``preimpact plan`` for a spatial robot: stage 1 (the 3-D impact pose) and its report.

Called by :mod:`planner.plan_cmd` when the problem's robot is spatial. The spatial approach
(stage 2) is not built yet: without ``--stage1-only`` the command says so in one line and
exits 2. Exit codes otherwise derive from :class:`planner.vocabulary.Status`.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from .spatial_pose import SpatialPoseResult, solve_spatial_pose
from .spatial_problem import SpatialPlanProblem, spatial_problem_from_file
from .vocabulary import Kind, Status, header

EXIT_BAD_INPUT = 2


def _fmt(xs, f="{:.4g}") -> str:
    return "[" + ", ".join(f.format(float(x)) for x in np.ravel(xs)) + "]"


def report(problem: SpatialPlanProblem, res: SpatialPoseResult) -> str:
    """The text report of a spatial stage 1."""
    r = problem.robot
    ev = res.check
    modes = set(problem.joint_modes)
    lines = [f"preimpact plan: {problem.source} (robot {r.name!r}, spatial, {r.n} joints on a free-floating base, "
             f"joints {'/'.join(sorted(modes))} at impact)",
             f"status: {res.status.value}: {res.message}"]
    t = res.timings
    lines.append(f"stage 1 (impact pose): build {t['build'] * 1e3:.1f} ms "
                 f"({'compiled' if t.get('compiled') else 'interpreted'}{', cached' if t.get('cache_hit') else ''}), "
                 f"solve {t['solve'] * 1e3:.1f} ms, {res.get('iterations_total', res.iterations)} Ipopt iterations "
                 f"in {res.get('search', {}).get('solves', '?')} solves")
    q = np.asarray(res.q)
    lines.append(f"  best ({res.start}): Ipopt {res.ipopt_status}, objective {res.objective:.6g}")
    lines.append(f"  base position {_fmt(q[0:3], '{:.6f}')} m, quaternion xyzw {_fmt(q[3:7], '{:.6f}')}")
    lines.append("  joints " + ", ".join(f"{nm} {math.degrees(a):.4f}" for nm, a in zip(r.joint_names, q[7:])) + " deg")
    lines.append(f"  contact s = {res.s:.6f} m on {r.links[-1].name}'s contact segment, point "
                 f"{_fmt(ev['contact_point'], '{:.6f}')} m (reach error {ev['reach_error']:.2e} m, outside margin "
                 f"{ev['outside_margin']:.3g} m)")
    lines.append(f"  impulse {problem.impulse:g} N s along {_fmt(res.direction, '{:.6f}')} "
                 f"({math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(res.direction, problem.target.normal)))))):.4g}"
                 f" deg from the target normal; cone {math.degrees(problem.target.cone_half_angle):g} deg)")
    lines.append(f"  {'guideline':<16}{'residual':>40}{'tolerance':>12}{'bound':>14}  {'hard':<5} met")
    for name, g in ev["guidelines"].items():
        if not g["applicable"]:
            lines.append(f"  {name:<16}not applicable: {g['reason']}")
            continue
        lines.append(f"  {name:<16}{_fmt(g['residual'], '{:.3e}'):>40}{g['tolerance']:>12.3g}"
                     f"{_fmt(g['bound']) if g['bound'] else '':>14}  {'hard' if g['hard'] else 'soft':<5} "
                     f"{'yes' if g['met'] else 'NO'}")
    lines.append(f"  {'joint':<10}{'omega_tilde':>12}{'bearing moment / |P| m':>24}  reaction impulse N s (world)")
    for i, nm in enumerate(r.joint_names):
        lines.append(f"  {nm:<10}{ev['omega'][i]:>12.4e}{ev['moment'][i]:>24.4e}  {_fmt(ev['N'][:, i], '{:.4e}')}")
    dvb = ev["dv_base_world"]
    lines.append(f"  base velocity jump {_fmt(dvb[0:3], '{:.3e}')} m/s, angular velocity jump {_fmt(dvb[3:6], '{:.3e}')} "
                 "rad/s (world axes)")
    for v in res.get("violations") or []:
        lines.append(f"  could not be met: {v['name']}: least violation {v['violation']:.4g} {v.get('unit', '')}"
                     + (f" - {v['note']}" if v.get("note") else ""))
    ru = res.get("runner_up")
    if ru is not None:
        lines.append(f"  runner-up ({ru.start}): objective {ru.objective:.6g}, omega_tilde {_fmt(ru.check['omega'], '{:.3e}')}")
    elif res.status == Status.SUCCESS:
        lines.append("  runner-up: no second distinct pose met the hard guidelines")
    lines.append("note: stage 2 skipped (--stage1-only)")
    return "\n".join(lines)


def to_dict(problem: SpatialPlanProblem, res: SpatialPoseResult) -> dict:
    """The JSON document of a spatial stage 1 (VOCAB keys, the shared header first)."""
    return {**header(Kind.PLAN), "problem": problem.source, "robot": problem.robot.name, "spatial": True,
            "status": res.status.value, "success": bool(res.success), "message": res.message,
            "stage1": res.to_dict(problem.robot), "stage2": None, "notes": ["stage 2 skipped (--stage1-only)"]}


def run_spatial_plan(args) -> int:
    """``preimpact plan FILE`` for a spatial robot; returns the exit code."""
    if not getattr(args, "stage1_only", False):
        print("preimpact: the spatial approach (stage 2) is not built yet: run `preimpact plan FILE --stage1-only` "
              "for the 3-D impact pose", file=sys.stderr)
        return EXIT_BAD_INPUT
    for opt in ("plot", "animate"):
        if getattr(args, opt, None):
            print(f"preimpact: --{opt} is not built for spatial plans yet", file=sys.stderr)
            return EXIT_BAD_INPUT
    problem = spatial_problem_from_file(args.file)
    res = solve_spatial_pose(problem)
    doc = to_dict(problem, res)
    if getattr(args, "json", False):
        print(json.dumps(doc, indent=2, allow_nan=True, default=float))
    else:
        print(report(problem, res))
    if getattr(args, "out", None):
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        path = out / "result.json"
        path.write_text(json.dumps(doc, indent=2, default=float) + "\n")
        print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    if res.status != Status.SUCCESS:
        print(f"preimpact: {res.status.value}: {res.message}", file=sys.stderr)
    return res.status.exit_code
