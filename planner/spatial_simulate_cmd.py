"""``preimpact simulate FILE`` for a spatial robot (planner/simulate_cmd.py dispatches here).

The problem file's ``state:`` block is the initial state, ``impact:`` the pulse (or, with
``simulation.type: contact``, the robot's contact point), ``simulation:`` the run and the
target, ``controllers:`` the controllers (README "Spatial simulation").
"""

from __future__ import annotations

import math
import sys

from dynamics.errors import ConfigError

from .result import dumps
from .spatial_controllers import CONTROLLERS
from .spatial_scenario import describe, scenario_from_problem  # noqa: F401 - the reader, re-exported
from .spatial_simulation import simulate_problem

ALL = ("free", "locked", "ctc", "ic2", "ic2-ls")


def controller_names(arg: str | None):
    """The ``--controller`` list (names, ``a,b``, or ``all``) for a spatial robot."""
    if arg is None:
        return None
    names = list(ALL) if arg == "all" else [a.strip() for a in arg.split(",")]
    for nm in names:
        if nm not in CONTROLLERS:
            raise ConfigError("<command line>", "--controller", "one of " + ", ".join(CONTROLLERS) + " or all", nm)
    return names


def table(robot, runs: dict) -> list[str]:
    names = list(runs)
    w = max(12, *(len(n) + 2 for n in names))
    lines = [f"{'metric':<40}" + "".join(f"{n:>{w}}" for n in names)]

    def row(label, vals):
        lines.append(f"{label:<40}" + "".join(f"{v:>{w}.4g}" for v in vals))

    for key, lab in (("peak_reaction_impact_N", "peak |F| during impact (N)"),
                     ("peak_reaction_post_impact_N", "peak |F| after impact (N)"),
                     ("peak_bearing_moment_impact_Nm", "peak bearing moment, impact (N m)"),
                     ("omega_tilde", "Omega~ (eq. 9)")):
        for j, jn in enumerate(robot.joint_names):
            row(f"{jn}: {lab}", [float(runs[n].metrics[key][j]) for n in names])
    for key, lab in (("base_velocity_jump_m_s", "base velocity jump {} (m/s)"),
                     ("base_angular_velocity_jump_rad_s", "base angular vel. jump {} (rad/s)")):
        for d, c in enumerate("xyz"):
            row(lab.format(c), [float(runs[n].metrics[key][d]) for n in names])
    for a, act in enumerate(robot.actuators):
        row(f"peak |{act.name}| ({act.unit.replace('Nm', 'N m')})", [float(runs[n].metrics["peak_torque"][a]) for n in names])
    row("samples saturated during impact", [float(runs[n].metrics["saturated_fraction"]) for n in names])
    row("simulated s per wall s", [_speed(runs[n]) for n in names])
    return lines


def _speed(res) -> float:
    wall = res.timings["integrate"] + res.timings["outputs"]
    return float((res.t[-1] - res.t[0]) / wall) if wall > 0 else math.inf


def run(pf, args) -> int:
    """The spatial branch of ``preimpact simulate``."""
    result = simulate_problem(pf, controller_names(args.controller), getattr(args, "plan", None))
    robot, runs, sc = result.robot, result.runs, result.scenario
    if args.json:
        print(dumps(result.to_dict()))
    else:
        print(f"preimpact simulate: {pf.path} (robot {robot.name!r}, spatial, {robot.n} joints); {describe(robot, sc)}")
        first = next(iter(runs.values()))
        if first.impact_window is not None:
            w = first.impact_window
            print(f"impact window {w[0]:.6g} .. {w[1]:.6g} s, run 0 .. {sc.t_end:g} s")
        else:
            print(f"no contact during the run (0 .. {sc.t_end:g} s)")
        print("\n".join(table(robot, runs)))
        if "free" in runs:
            for name, r in runs.items():
                if name == "free":
                    continue
                mine, free = r.metrics["peak_reaction_impact_N"], runs["free"].metrics["peak_reaction_impact_N"]
                red = [1 - a / b if b > 0 else math.nan for a, b in zip(mine, free)]
                print(f"{name} vs free: peak joint force during impact " + "[" +
                      ", ".join(f"{100 * x:.1f} %" for x in red) + "] lower")
    if getattr(args, "animate", None):
        from .animation import animate_run  # noqa: PLC0415 - matplotlib only when asked

        paths = [animate_run(robot, r, sc, args.animate, name) for name, r in runs.items()]
        if not args.json:
            print("wrote " + ", ".join(str(p) for p in paths))
        else:
            print("wrote " + ", ".join(str(p) for p in paths), file=sys.stderr)
    return result.status.exit_code
