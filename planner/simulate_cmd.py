"""``preimpact simulate FILE``: simulate the impact under several controllers and compare them.

The problem file's ``state:`` gives the initial state, ``impact:`` the impact (force pulse or
compliant contact), ``simulation:`` the plant and the integrator, ``controllers:`` the
controllers to run and their settings. ``--plan result.json`` (written by ``preimpact plan
--out``) replaces the initial state and the impact point by the plan's. The work is
:func:`planner.simulation.simulate`; this module parses the arguments and prints.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace

from dynamics.errors import ConfigError

from .config import ProblemFile
from .controllers import CONTROLLERS
from .result import dumps
from .simulation import simulate, validate

ALL = ("free", "locked", "ctc", "ic2", "ic2-hold")


def add_arguments(p) -> None:
    p.add_argument("file", help="problem YAML file with robot, state, impact and simulation sections")
    p.add_argument("--plan", metavar="RESULT_JSON",
                   help="start from a plan's impact state and point (preimpact plan --out)")
    p.add_argument("--controller", metavar="NAME",
                   help="free|locked|pd|ctc|ic2 (or a variant: " + ", ".join(k for k in CONTROLLERS if "-" in k)
                   + "), a comma-separated list, or 'all' (" + ", ".join(ALL)
                   + "); default: the file's controllers.run")
    p.add_argument("--json", action="store_true", help="print the result as JSON (README 'Outputs / simulate')")
    p.add_argument("--plot", metavar="DIR", help="write reactions.png, torques.png and base.png into DIR")
    p.add_argument("--animate", metavar="DIR", help="write an animation of each run (GIF; MP4 too with ffmpeg) into DIR")


def _controller_names(arg: str | None):
    if arg is None:
        return None
    names = list(ALL) if arg == "all" else [a.strip() for a in arg.split(",")]
    for nm in names:
        if nm not in CONTROLLERS:
            raise ConfigError("<command line>", "--controller", "one of " + ", ".join(CONTROLLERS) + " or all", nm)
    return names


def apply_plan(path: str, robot, sc):
    """The scenario started from the plan's impact state (the approach's re-simulated final state,
    else its last node, else the stage-1 pose at rest) and with the impact at the plan's contact
    point on the last link (the approach's s when there is an approach, else stage 1's): the state
    ``plan``'s own simulation check strikes from (:func:`planner.planning.plan_start`). The plan is
    read by :func:`planner.planning.load_plan`; every error about it names the plan result file."""
    from .planning import load_plan, plan_start  # noqa: PLC0415

    res = load_plan(path, robot)
    q, v, s, _ = plan_start(res)
    link = robot.n
    if sc.is_pulse:
        new = replace(sc, q0=tuple(map(float, q)), v0=tuple(map(float, v)),
                      impact=replace(sc.impact, link=link, s=float(s)))
    else:
        new = replace(sc, q0=tuple(map(float, q)), v0=tuple(map(float, v)), contact_link=link, contact_s=float(s))
    try:
        validate(robot, new)
    except ConfigError as exc:  # the plan's state is what changed: name the plan result
        raise ConfigError(res.source, "stage1", "a plan state the simulation accepts",
                          raw=f"expected a plan state the simulation accepts, got one that it rejects ({exc})") from None
    return new


def table(robot, runs: dict) -> list[str]:
    """The side-by-side report: one row per metric and joint or actuator, one column per controller."""
    names = list(runs)
    w = max(12, *(len(n) + 2 for n in names))
    lines = [f"{'metric':<40}" + "".join(f"{n:>{w}}" for n in names)]

    def row(label, vals):
        lines.append(f"{label:<40}" + "".join(f"{float(v):>{w}.4g}" for v in vals))

    ms = {k: r.metrics for k, r in runs.items()}
    for j, joint in enumerate(robot.joint_names):
        row(f"peak |N| {joint} during impact (N)", [ms[k].peak("impact")[j] for k in names])
        row(f"peak |N| {joint} after impact (N)", [ms[k].peak("post_impact")[j] for k in names])
        row(f"peak |N| {joint} whole run (N)", [ms[k].peak("total")[j] for k in names])
        row(f"|reaction impulse| {joint} (N s)", [ms[k].reaction_impulse_magnitude_Ns[j] for k in names])
        row(f"omega_tilde {joint} (eq. 9)", [ms[k].omega_tilde[j] for k in names])
    for j, axis in enumerate("xy"):
        row(f"base velocity jump {axis} (m/s)", [ms[k].base_velocity_jump_m_s[j] for k in names])
    row("base rate jump (rad/s)", [ms[k].base_rate_jump_rad_s for k in names])
    for j, a in enumerate(robot.actuators):
        unit = "N m" if a.unit == "Nm" else a.unit
        row(f"peak |{a.name}| ({unit})", [ms[k].peak_torque[j] for k in names])
    row("share of impact samples saturated", [ms[k].saturated_fraction for k in names])
    if ms[names[0]].separation_velocity_m_s is not None:
        row("separation velocity (m/s)", [ms[k].separation_velocity_m_s for k in names])
        row("contact duration (s)", [ms[k].contact_duration_s for k in names])
    row("simulated s per wall s", [_speed(runs[k]) for k in names])
    return lines


def _speed(res) -> float:
    wall = res.timings["integrate_s"] + res.timings["outputs_s"]
    return (res.t[-1] - res.t[0]) / wall if wall > 0 else math.inf


def _progress(line: str) -> None:
    print(f"preimpact simulate: {line}", file=sys.stderr, flush=True)


def run(args) -> int:
    pf = ProblemFile(args.file, spatial_ok=True)
    if getattr(pf.robot, "kind", "planar") == "spatial":
        from .spatial_simulate_cmd import run as run_spatial  # noqa: PLC0415

        return run_spatial(pf, args)
    result = simulate(pf, _controller_names(args.controller), args.plan, progress=_progress)
    if not result.success:
        raise ConfigError(result.file, "impact", "a run with an impact", result.message)
    robot, runs, sc = result.robot, result.runs, result.scenario
    if args.json:
        print(dumps(result.to_dict()))
    else:
        print(f"preimpact simulate: {result.file} (robot {robot.name!r}); {sc.describe(robot)}")
        w = runs[next(iter(runs))].impact_window_s
        print(f"impact window {w[0]:.6g} .. {w[1]:.6g} s, run 0 .. {sc.t_end:g} s")
        print("\n".join(table(robot, runs)))
        if "free" in runs:
            free = runs["free"].metrics
            for name, r in runs.items():
                if name == "free":
                    continue
                red = 1 - r.metrics.peak("impact") / free.peak("impact")
                tot = 1 - r.metrics.peak("total") / free.peak("total")
                print(f"{name} vs free: peak reaction during impact {_pct(red)}, whole run {_pct(tot)} lower")
    if args.plot:
        from .simulation_plots import plot_runs  # noqa: PLC0415 - matplotlib only when asked

        paths = plot_runs(robot, runs, args.plot, title=f"({robot.name})")
        if not args.json:
            print("wrote " + ", ".join(str(p) for p in paths))
    if getattr(args, "animate", None):
        from .animation import animate_run  # noqa: PLC0415 - matplotlib only when asked

        paths = [animate_run(robot, r, sc, args.animate, name) for name, r in runs.items()]
        print("wrote " + ", ".join(str(p) for p in paths), file=sys.stderr if args.json else sys.stdout)
    return 0


def _pct(xs) -> str:
    return "[" + ", ".join(f"{100 * x:.1f} %" for x in xs) + "]"
