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
from pathlib import Path

import numpy as np

from dynamics.errors import ConfigError, excerpt
from dynamics.schema import load_json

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


def _num_list(x, src, key, n):
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(src, key, f"{n} numbers", x) from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ConfigError(src, key, f"{n} finite numbers", x if arr.size < 12 else f"array of shape {arr.shape}")
    return arr


def _state_rows(node, nv: int) -> np.ndarray:
    """``stage2.q`` or ``stage2.v`` of a plan result: nv lists of N finite numbers."""
    rows = node.value
    if not (isinstance(rows, list) and len(rows) == nv and rows and all(isinstance(r, list) for r in rows)
            and len({len(r) for r in rows}) == 1 and len(rows[0]) > 0):
        raise node.error(f"{nv} lists of equal length (one per coordinate)")
    try:
        arr = np.array(rows, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise node.error(f"{nv} lists of finite numbers") from None
    if not np.all(np.isfinite(arr)):
        raise node.error(f"{nv} lists of finite numbers")
    return arr


def _is_file(name: str) -> bool:
    try:
        return bool(name) and Path(name).is_file()
    except (OSError, ValueError):  # a name too long, or with a NUL byte
        return False


def apply_plan(path: str, robot, sc):
    """The scenario started from the plan's impact state (the approach's re-simulated final state,
    else its last node, else the stage-1 pose at rest) and with the impact at the plan's contact
    point on the last link (the approach's s when there is an approach, else stage 1's). Every
    error about the plan's values names the plan result file."""
    root = load_json(path, what="a readable plan result (JSON, from preimpact plan --out)")
    src = root.source
    if not isinstance(root.value, dict) or not isinstance(root.value.get("stage1"), dict):
        raise ConfigError(src, "stage1", "a preimpact plan result with a stage1 section",
                          raw="expected a preimpact plan result with a stage1 section, got "
                              + (f"a JSON {type(root.value).__name__}" if not isinstance(root.value, dict)
                                 else "no stage1 mapping"))
    data = root.value
    planned = data.get("robot")
    prob = data.get("problem")
    if isinstance(planned, dict) and isinstance(planned.get("fingerprint"), str):
        if planned["fingerprint"] != robot.fingerprint():
            raise ConfigError(src, "robot", f"a plan for robot {robot.name!r} ({robot.source})",
                              raw=f"expected a plan for robot {robot.name!r} ({robot.source}), got a plan for "
                                  f"robot {excerpt(planned.get('name'), 40)} with other parameters")
    elif isinstance(prob, str) and _is_file(prob):
        try:
            other = ProblemFile(prob).robot
        except ConfigError:
            other = None
        if other is not None and (other.name != robot.name or replace(other, source="") != replace(robot, source="")):
            raise ConfigError(src, "problem", f"a plan for robot {robot.name!r} ({robot.source})",
                              raw=f"expected a plan for robot {robot.name!r} ({robot.source}), got a plan for "
                                  f"robot {other.name!r} ({excerpt(prob)})")
    st1 = root.child("stage1")
    try:
        q_node = st1.child("pose").child("q_rad")
        s_node = st1.child("contact").child("s_m")
    except ConfigError:
        raise ConfigError(src, "stage1.pose.q_rad", "the plan's impact pose and contact point",
                          raw="expected the plan's impact pose and contact point, "
                              "got nothing (missing stage1.pose.q_rad or stage1.contact.s_m)") from None
    q_rad = q_node.value
    if not isinstance(q_rad, list) or len(q_rad) != robot.nv:
        raise ConfigError(src, "stage1.pose.q_rad", f"{robot.nv} coordinates (a plan for robot {robot.name!r})",
                          raw=f"expected {robot.nv} coordinates (a plan for robot {robot.name!r}), got "
                              + (f"{len(q_rad)} coordinates" if isinstance(q_rad, list) else excerpt(q_rad)))
    q = _num_list(q_rad, src, "stage1.pose.q_rad", robot.nv)
    v = np.zeros(robot.nv)
    st2 = data.get("stage2")
    if isinstance(st2, dict) and st2.get("q") is not None and st2.get("v") is not None:
        st2n = root.child("stage2")
        qq = _state_rows(st2n.child("q"), robot.nv)
        vv = _state_rows(st2n.child("v"), robot.nv)
        if vv.shape != qq.shape:
            raise st2n.child("v").error(f"the shape of stage2.q ({qq.shape[0]} x {qq.shape[1]})",
                                        f"{vv.shape[0]} x {vv.shape[1]}")
        q, v = qq[:, -1], vv[:, -1]
        if st2.get("s") is not None:
            s_node = st2n.child("s")
        rs = data.get("resimulation")
        if isinstance(rs, dict) and rs.get("qT") is not None:
            q = _num_list(rs["qT"], src, "resimulation.qT", robot.nv)
            v = _num_list(rs.get("vT"), src, "resimulation.vT", robot.nv)
    L = robot.links[-1].length
    s = s_node.number("body_offset", unit="m", lo=0.0, hi=L)
    link = robot.n
    if sc.is_pulse:
        new = replace(sc, q0=tuple(q), v0=tuple(v), impact=replace(sc.impact, link=link, s=float(s)))
    else:
        new = replace(sc, q0=tuple(q), v0=tuple(v), contact_link=link, contact_s=float(s))
    try:
        validate(robot, new)
    except ConfigError as exc:  # the plan's state is what changed: name the plan result
        raise ConfigError(src, "stage1", "a plan state the simulation accepts",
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
