"""``preimpact plan`` for a spatial robot: impact pose, approach, re-simulation and the IC2 check.

:func:`plan_spatial` is the library entry (``planner.plan`` dispatches spatial problems here) and
:func:`run_spatial_plan` the command (called by :mod:`planner.plan_cmd` for spatial robots):

1. stage 1, the 3-D impact pose (:func:`planner.spatial_pose.solve_spatial_pose`);
2. stage 2, the approach OCP (:func:`planner.spatial_approach.plan_spatial_approach`) from the
   problem's ``state:`` to contact at T = ``horizon.final_time_s``: the terminal pose is stage 1's
   joints and base attitude (the base position follows from momentum,
   :func:`planner.spatial_approach.terminal_pose`; its distance from stage 1's ``cm`` placement is
   reported), the target point is stage 1's contact point at T moved back to t = 0 along the target
   velocity, the approach along -normal at ``target.approach_speed_m_s``;
3. the approach's independent re-simulation (inside ``plan_spatial_approach``) and every stage-1
   guideline re-evaluated by the exact impulse model at the re-simulated final state;
4. the simulation check (skipped by ``--no-verify``): the impulse struck, as a pulse of the problem's
   duration and shape, at the re-simulated final state under IC2 (the couple rule when the last link
   has a CoP, the regularised least-squares map otherwise), with the hard guidelines measured on the
   simulated impulses and every actuator's peak torque against its limit.

The plan is a success only when every step met everything; a plan that its re-simulation or its
simulation check contradicts is ``Status.NOT_VERIFIED`` (exit 3) with what misses and by how much; an
infeasible stage 1 or approach is ``INFEASIBLE`` with the least-violation report.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import OptimizeResult

from dynamics.errors import ConfigError

from .spatial_problem import SpatialPlanProblem, spatial_problem_from_file
from .vocabulary import Kind, Status, header

EXIT_BAD_INPUT = 2
#: Simulated time after the pulse in the simulation check, in pulse durations (the post-impact peaks).
POST_PULSES = 1.0
#: Peak of the pulse force over its mean (impulse / duration) for each shape.
PEAK_FACTOR = {"rect": 1.0, "half_sine": math.pi / 2}
#: Slack on a guideline re-evaluated at the re-simulated final state (the pose tolerance moves it).
RESIM_SLACK = 1e-9


def _fmt(xs, f="{:.4g}") -> str:
    return "[" + ", ".join(f.format(float(x)) for x in np.ravel(xs)) + "]"


def _floats(xs) -> list[float]:
    return [float(x) for x in np.ravel(xs)]


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _guideline_dict(reports: dict) -> dict:
    """The stage-1 JSON form of evaluate()'s guideline reports (units in the keys)."""
    from .spatial_pose import guideline_dict  # noqa: PLC0415

    return guideline_dict(reports)


# ---------------------------------------------------------------------- the simulation check
class SpatialImpactCheck(OptimizeResult):
    """The simulation check of a spatial plan (scipy OptimizeResult).

    Attributes
    ----------
    status : Status
        SUCCESS when every hard guideline and actuator limit is met on the simulated impact,
        NOT_VERIFIED otherwise, FAILED when the simulation failed.
    message : str
    controller : str
        ``ic2`` (couple rule) or ``ic2-ls``.
    q, v : ndarray
        The struck state (the re-simulated final state of the approach).
    contact_s_m : float
    point_local : ndarray (3)
        Struck point in the last link's frame, m.
    direction : ndarray (3)
        Unit impulse direction (stage 1's), world.
    impulse_Ns, duration_s : float
    shape : str
    run : planner.spatial_simulation.SpatialSimulationResult
    predicted_peak_N : ndarray (n)
        Stage 1's impulse-model reaction per joint x peak factor / duration.
    guidelines : dict
        name -> {residual, bound, tolerance, met, violation} on the simulated impulses.
    torque : dict
        peak (per actuator, during the pulse), limit, ratio, saturated_fraction, met.
    misses : list of dict
        What the check contradicts (empty when met).
    """

    def to_dict(self, robot) -> dict:
        from .spatial_simulation import metrics_dict  # noqa: PLC0415

        keys = [a.key for a in robot.actuators]
        jn = robot.joint_names
        tq = self.torque
        return {"status": Status(self.status).value, "message": self.message, "controller": self.controller,
                "state": "re-simulated final state", "duration_s": float(self.duration_s), "shape": self.shape,
                "impulse_Ns": float(self.impulse_Ns), "impulse_direction": _floats(self.direction),
                "contact_s_m": float(self.contact_s_m), "point_local_m": _floats(self.point_local),
                "q": dict(zip(robot.q_keys, _floats(self.q))), "v": dict(zip(robot.v_keys, _floats(self.v))),
                "metrics": metrics_dict(robot, self.run.metrics) if self.get("run") is not None else None,
                "predicted_peak_reaction_N": dict(zip(jn, map(_num, self.predicted_peak_N))),
                "guidelines": {k: dict(g) for k, g in self.guidelines.items()},
                "torque": {"peak_commanded": dict(zip(keys, map(_num, tq["peak_commanded"]))),
                           "limit": dict(zip(keys, map(_num, tq["limit"]))), "ratio": _num(tq["ratio"]),
                           "saturated_fraction": float(tq["saturated_fraction"]), "met": bool(tq["met"])},
                "misses": list(self.misses), "timings": {k: float(v) for k, v in self.timings.items()}}

    def report_lines(self, robot) -> list[str]:
        law = f"{self.controller}" + (f" with mu {self.mu:g} 1/m^2" if self.get("mu") is not None else "")
        out = [f"simulation check ({law}, {self.shape} pulse of {self.duration_s * 1e3:.3g} ms, "
               f"{self.impulse_Ns:g} N s at {self.contact_s_m:.6f} m along {robot.links[-1].name}, from the "
               f"re-simulated final state): {'met' if self.status == Status.SUCCESS else 'NOT met'}: {self.message}"]
        if self.get("run") is None:
            return out
        m = self.run.metrics
        out.append(f"  {'joint':<10}{'peak |F| N':>12}{'predicted N':>13}{'Omega~ sim':>12}{'Omega~ stage 1':>16}")
        for i, nm in enumerate(robot.joint_names):
            out.append(f"  {nm:<10}{m['peak_reaction_impact_N'][i]:>12.4g}{self.predicted_peak_N[i]:>13.4g}"
                       f"{m['omega_tilde'][i]:>12.4g}{self.stage1_omega[i]:>16.4g}")
        for name, g in self.guidelines.items():
            out.append(f"  {name:<16}{_fmt(g['residual'], '{:.4e}')}  bound {_fmt(g['bound'], '{:.4g}')}  "
                       f"{'yes' if g['met'] else 'NO'}")
        tq = self.torque
        acts = robot.actuators
        wheels = [i for i, a in enumerate(acts) if a.name.startswith("wheel")]
        if wheels:
            out.append("  wheel peak torque during the pulse " + ", ".join(
                f"{acts[i].name} {tq['peak_commanded'][i]:.4g}" for i in wheels) + " N m (commanded), limit "
                + ", ".join(f"{tq['limit'][i]:.4g}" for i in wheels) + " N m")
        out.append(f"  actuators: largest commanded / limit {tq['ratio']:.4g}, saturated on "
                   f"{100 * tq['saturated_fraction']:.3g} % of the pulse samples")
        return out


def _check_controller(robot) -> str:
    from .spatial_pose import _has_cop  # noqa: PLC0415

    return "ic2" if _has_cop(robot.links[-1]) else "ic2-ls"


def impact_check(problem: SpatialPlanProblem, pose, q, v, s: float) -> SpatialImpactCheck:
    """Strike the state (q, v) at the station s with stage 1's impulse under IC2 (see the module doc)."""
    from .spatial_simulation import SimulationError, SpatialPulse, SpatialScenario, simulate  # noqa: PLC0415

    robot = problem.robot
    t0 = time.perf_counter()
    from .spatial_pose import evaluate  # noqa: PLC0415

    ev = evaluate(problem, q, s, pose.direction)
    p_local = ev["contact_local"]
    dur = problem.duration if math.isfinite(problem.duration) else 0.005
    shape = problem.impact_shape
    force = problem.impulse / dur * PEAK_FACTOR[shape]
    ctrl = problem.check_controller if problem.check_controller is not None else _check_controller(robot)
    pulse = SpatialPulse(link=robot.n, point=tuple(_floats(p_local)), force=force, duration=dur,
                         direction=tuple(_floats(pose.direction)), direction_axes="world", start=0.0, shape=shape,
                         frame="space")
    sc = SpatialScenario(q0=tuple(_floats(q)), v0=tuple(_floats(v)), t_end=dur * (1.0 + POST_PULSES), impact=pulse,
                         output_step=min(1e-3, dur / 200), source=problem.source, compiled=problem.compile)
    stage1_omega = np.asarray(pose.check["omega"], float)
    predicted = stage1_omega * problem.impulse / dur * PEAK_FACTOR[shape]
    na = len(robot.actuators)
    mu = getattr(ctrl, "mu", None) if not isinstance(ctrl, str) else None
    base = dict(controller=getattr(ctrl, "name", ctrl), mu=mu, q=np.asarray(q, float), v=np.asarray(v, float), contact_s_m=float(s),
                point_local=np.asarray(p_local), direction=np.asarray(pose.direction), impulse_Ns=problem.impulse,
                duration_s=dur, shape=shape, predicted_peak_N=predicted, stage1_omega=stage1_omega, guidelines={},
                torque=dict(peak=np.full(na, math.nan), peak_commanded=np.full(na, math.nan),
                            limit=np.array(robot.torque_limits, float), ratio=math.nan, saturated_fraction=0.0,
                            met=False))
    try:
        run = simulate(robot, sc, ctrl)
    except SimulationError as exc:
        return SpatialImpactCheck(status=Status.FAILED, success=False, message=f"the simulation failed: {exc}",
                                  run=None, misses=[dict(kind="integration", name="simulation", message=str(exc))],
                                  timings={"total_s": time.perf_counter() - t0}, **base)
    m = run.metrics
    misses = []
    gls = {}
    R0 = None
    from .spatial_problem import quat_matrix  # noqa: PLC0415

    win = m["window"]
    ia = win[0] if win is not None else 0
    R0 = quat_matrix(run.q[3:7, ia])
    dw = np.asarray(m["base_angular_velocity_jump_rad_s"], float)
    dv_cm = np.asarray(m["base_velocity_jump_m_s"], float) + np.cross(dw, R0 @ np.asarray(robot.base.cm, float))
    P_sim = float(np.linalg.norm(m["applied_impulse_Ns"]))
    sim_values = {"omega_bound": np.asarray(m["omega_tilde"], float),
                  "base_jump": np.array([np.linalg.norm(dv_cm)]), "base_rate_jump": np.array([np.linalg.norm(dw)])}
    for name, g in problem.guidelines.items():
        if name not in sim_values or not g.hard:
            continue
        r = sim_values[name]
        viol = float(max([0.0] + [x - bb - g.tolerance for x, bb in zip(r, g.bound)]))
        met = bool(np.all(np.isfinite(r)) and viol <= 0.0)
        gls[name] = dict(residual=_floats(r), bound=list(g.bound), tolerance=g.tolerance, met=met, violation=viol)
        if not met:
            misses.append(dict(kind="guideline", name=name, amount=viol, unit={"omega_bound": "-", "base_jump": "m/s",
                                                                               "base_rate_jump": "rad/s"}[name]))
    during = run.phase == 1
    lim = np.array(robot.torque_limits, float)
    cmd = np.abs(run.tau_cmd[:, during]).max(axis=1) if run.tau_cmd.size and during.any() else np.zeros(na)
    ratio = float(np.max(cmd / lim)) if na else 0.0
    tmet = bool(ratio <= 1.0 + 1e-12)
    if not tmet:
        k = int(np.argmax(cmd / lim))
        misses.append(dict(kind="limit", name=f"torque:{robot.actuators[k].key}", amount=float(cmd[k] - lim[k]),
                           unit=robot.actuators[k].unit))
    base["torque"] = dict(peak=np.asarray(m["peak_torque_impact"], float), peak_commanded=cmd, limit=lim, ratio=ratio,
                          saturated_fraction=float(m["saturated_fraction"]), met=tmet)
    base["guidelines"] = gls
    if misses:
        msg = "the simulated impact misses: " + "; ".join(_describe_check_miss(x) for x in misses)
        status = Status.NOT_VERIFIED
    else:
        msg = (f"every hard guideline and actuator limit met on the simulated impact (applied impulse "
               f"{P_sim:.6g} N s)")
        status = Status.SUCCESS
    return SpatialImpactCheck(status=status, success=status == Status.SUCCESS, message=msg, run=run, misses=misses,
                              timings={"total_s": time.perf_counter() - t0}, **base)


def _describe_check_miss(m: dict) -> str:
    if m["kind"] == "limit":
        return f"{m['name']} exceeds its limit by {m['amount']:.4g} {m['unit']}"
    if m["kind"] == "integration":
        return f"the simulation failed ({m.get('message')})"
    return f"{m['name']} exceeds its bound by {m['amount']:.4g} {m['unit']}"


# ---------------------------------------------------------------------- the result
class SpatialPlanResult(OptimizeResult):
    """What :func:`plan_spatial` (``planner.plan`` on a spatial problem) produced.

    Attributes
    ----------
    status : Status
        SUCCESS (verified), INFEASIBLE, NOT_VERIFIED or FAILED; ``status.exit_code`` is the CLI's.
    success : bool
    message : str
    problem : str
        Problem file.
    robot : dynamics.spatial.model.SpatialRobot
    pose : planner.spatial_pose.SpatialPoseResult
        Stage 1.
    approach : planner.spatial_approach.SpatialApproachResult or None
        Stage 2 (its ``verification`` the re-simulation), None when it did not run.
    final_check : dict or None
        :func:`planner.spatial_pose.evaluate` at the re-simulated final state (the stage-1 guidelines there).
    verification : SpatialImpactCheck or None
        The simulation check, None when skipped.
    base_position_difference_m : ndarray (3) or None
        Base position of the approach's terminal pose (from momentum) minus stage 1's.
    approach_problem : planner.spatial_approach.SpatialApproachProblem or None
        The approach stage 2 solved (target at t = 0, terminal pose, collision model).
    notes : list of str
    timings : dict
        ``stage1_s``, ``stage2_s``, ``verification_s``, ``total_s``.
    """

    def to_dict(self) -> dict:
        if self.get("document") is not None:   # loaded from result.json
            return self.document
        from .result import jsonable  # noqa: PLC0415

        r = self.robot
        d = {**header(Kind.PLAN), "problem": self.problem, "robot": r.name, "spatial": True,
             "status": Status(self.status).value, "success": bool(self.success), "message": self.message,
             "notes": list(self.notes), "timings": {k: float(v) for k, v in self.timings.items()},
             "stage1": self.pose.to_dict(r), "stage2": None, "resimulation": None, "verification": None}
        ap = self.approach
        if ap is not None:
            d["stage2"] = stage2_dict(r, ap, self.get("base_position_difference_m"))
            if ap.get("verification") is not None:
                d["resimulation"] = resim_dict(r, ap, self.get("final_check"))
        if self.get("verification") is not None:
            d["verification"] = self.verification.to_dict(r)
        return jsonable(d)

    def to_json(self) -> str:
        from .result import dumps  # noqa: PLC0415

        return dumps(self.to_dict())

    def save(self, out_dir) -> list[Path]:
        """Write ``result.json`` and (when stage 2 ran) ``trajectory.csv`` into ``out_dir``."""
        from .outputs import atomic_write_text  # noqa: PLC0415

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = [atomic_write_text(out / "result.json", self.to_json() + "\n")]
        traj = self.trajectory
        if traj is not None:
            paths.append(traj.to_csv(out / "trajectory.csv"))
        return paths

    @property
    def trajectory(self):
        """The approach at the nodes (:class:`planner.series.TimeSeries`), or None."""
        if self.get("_trajectory") is not None:
            return self._trajectory
        ap = self.get("approach")
        return ap.trajectory if ap is not None and ap.get("trajectory") is not None else None

    @classmethod
    def load(cls, path, robot=None) -> "SpatialPlanResult":
        """Read a plan written by :meth:`save` (``result.json`` or its directory; ``trajectory.csv``
        beside it when stage 2 ran). The pose, the contact, the impulse direction, the re-simulated
        final state and the trajectory come back as arrays; ``to_dict()`` is the saved document.
        ConfigError names the file and the key when something is missing or does not fit."""
        from dynamics.schema import load_json  # noqa: PLC0415

        from .series import TimeSeries  # noqa: PLC0415

        p = Path(path)
        if p.is_dir():
            p = p / "result.json"
        src = str(p)
        d = load_json(p, what="a readable plan result (JSON, from preimpact plan --out)").value
        if not isinstance(d, dict) or d.get("kind") != Kind.PLAN.value or not d.get("spatial"):
            raise ConfigError(src, "kind", "a spatial preimpact plan result (kind plan, spatial true)",
                              raw="expected a spatial preimpact plan result (kind plan, spatial true), got "
                                  + (f"kind {d.get('kind')!r}" if isinstance(d, dict) else "another JSON document"))
        if robot is None:
            robot = spatial_problem_from_file(d["problem"]).robot
        if d.get("robot") != robot.name:
            raise ConfigError(src, "robot", f"a plan for robot {robot.name!r}", d.get("robot"))
        key = "stage1"
        try:
            s1 = d["stage1"]
            q = np.array([s1["q"][k] for k in robot.q_keys], float)
            out = cls(status=Status(d["status"]), success=bool(d["success"]), message=d["message"],
                      problem=d["problem"], robot=robot, notes=list(d.get("notes") or []),
                      timings=dict(d.get("timings") or {}), document=d, q=q, contact_s_m=float(s1["contact_s_m"]),
                      direction=np.array(s1["impulse_direction"], float), approach=None, _trajectory=None)
            rs = d.get("resimulation")
            if rs is not None:
                key = "resimulation"
                out.q_final = np.array([rs["q_final"][k] for k in robot.q_keys], float)
                out.v_final = np.array([rs["v_final"][k] for k in robot.v_keys], float)
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(src, key, "the keys preimpact plan --out writes",
                              raw=f"expected the keys preimpact plan --out writes, got a document without {exc}") from None
        csv = p.parent / "trajectory.csv"
        if d.get("stage2") is not None and csv.is_file():
            out._trajectory = TimeSeries.from_csv(csv, robot)
        return out


def stage2_dict(robot, ap, base_diff) -> dict:
    """JSON form of the approach (SpatialApproachResult.to_dict() plus the plan's report keys)."""
    d = ap.to_dict()
    acts = robot.actuators
    keys = [a.key for a in acts]
    tau = np.atleast_2d(np.asarray(ap.tau, float))
    peak = np.abs(tau).max(axis=1) if tau.size else np.zeros(len(acts))
    lim = np.array(robot.torque_limits, float)
    d.update(success=bool(ap.success), objective=_num(ap.get("objective", math.nan)),
             target_point_m=_floats(ap.get("target_point_m", [])),
             contact_velocity_m_s=_floats(ap.get("contact_velocity_m_s", [])),
             base_position_offset_m=_floats(ap.get("base_position_offset_m", [])),
             base_position_difference_m=None if base_diff is None else _floats(base_diff),
             peak_torque=dict(zip(keys, map(_num, peak))), torque_limit=dict(zip(keys, map(_num, lim))),
             refinements=[int(x) for x in ap.get("refinements", [])])
    if ap.get("trajectory") is not None:
        d["trajectory"] = ap.trajectory.to_dict()
    return d


def _limit_excess(robot, excess: dict) -> dict:
    """The re-simulation's limit excesses as planar plan's JSON nests them (SI, <= 0 when respected)."""
    keys = {a.name: a.key for a in robot.actuators}
    out: dict = {"joint_angle_rad": {}, "joint_rate_rad_s": {}, "torque": {}}
    for name, v in excess.items():
        kind, _, item = name.partition(":")
        group = {"joint_angle": "joint_angle_rad", "joint_rate": "joint_rate_rad_s", "torque": "torque"}[kind]
        out[group][keys.get(item, item) if kind == "torque" else item] = float(v)
    return out


def resim_dict(robot, ap, final_check) -> dict:
    """JSON form of the approach's re-simulation and the stage-1 guidelines at its final state."""
    sim = ap.verification
    misses = ap.get("misses") or []
    d = {"verified": not misses, "status": "success" if sim.success else "failed", "message": sim.message,
         "misses": [{k: (v if isinstance(v, str) else _num(v)) for k, v in m.items()} for m in misses],
         "contact_error_m": float(sim.contact_error_m), "contact_velocity_error_m_s": float(sim.contact_velocity_error_m_s),
         "pose_error_deg": math.degrees(sim.pose_error_rad), "attitude_error_deg": math.degrees(sim.attitude_error_rad),
         "momentum_error": _num(sim.momentum_error), "angular_momentum_error": _num(sim.angular_momentum_error),
         "limit_excess": _limit_excess(robot, sim.limit_excess),
         "q_final": dict(zip(robot.q_keys, _floats(sim.qT))), "v_final": dict(zip(robot.v_keys, _floats(sim.vT))),
         "nfev": int(sim.get("nfev", 0)), "timings": {k: float(v) for k, v in sim.timings.items()},
         "settings": dict(sim.get("settings", {}))}
    if sim.get("clearance"):
        d["clearance"] = sim.clearance
    if final_check is not None:
        d["guidelines"] = _guideline_dict(final_check["guidelines"])
        d["omega_tilde"] = dict(zip(robot.joint_names, _floats(final_check["omega"])))
        d["reach_error_m"] = float(final_check["reach_error"])
    return d


# ---------------------------------------------------------------------- the pipeline
def require_stage2(problem: SpatialPlanProblem) -> None:
    """Stage 2 needs the horizon section (a one-line ConfigError otherwise)."""
    if problem.stage2 is None:
        exp = "a horizon section with final_time_s (the approach duration, s) for stage 2 (or run with --stage1-only)"
        raise ConfigError(problem.source, "horizon", exp, raw=f"expected {exp}, got no horizon section")


def approach_problem(problem: SpatialPlanProblem, pose):
    """The spatial approach problem of stage 1's pose (module docstring, step 2)."""
    from .spatial_approach import SpatialApproachProblem, SpatialTarget, terminal_pose  # noqa: PLC0415

    st = problem.stage2
    robot = problem.robot
    T = st.final_time
    q = np.asarray(pose.q, float)
    full = terminal_pose(robot, problem.q0, problem.v0, q[7:], q[3:7], T)
    vel = np.asarray(st.target_velocity, float)
    point0 = np.asarray(pose.check["contact_point"], float) - vel * T
    target = SpatialTarget(point=tuple(_floats(point0)), velocity=tuple(_floats(vel)),
                           normal=tuple(problem.target.normal), approach_speed=st.approach_speed)
    ap = SpatialApproachProblem(robot=robot, q0=problem.q0, v0=problem.v0, target=target, pose=tuple(_floats(full)),
                                final_time=T, intervals=st.intervals, stages=st.stages, pose_tolerance=st.pose_tolerance,
                                effort_weight=st.effort_weight, smooth_weight=st.smooth_weight, collision=st.collision,
                                solver=st.solver)
    return ap, full[0:3] - q[0:3]


def plan_spatial(problem: SpatialPlanProblem | str | Path, *, verify: bool = True,
                 stage1_only: bool = False) -> SpatialPlanResult:
    """Plan a spatial problem end to end (module docstring); returns a :class:`SpatialPlanResult`."""
    from .spatial_approach import plan_spatial_approach  # noqa: PLC0415
    from .spatial_pose import evaluate, solve_spatial_pose  # noqa: PLC0415

    if not isinstance(problem, SpatialPlanProblem):
        problem = spatial_problem_from_file(problem)
    if not stage1_only:
        require_stage2(problem)
    t_all = time.perf_counter()
    pose = solve_spatial_pose(problem)
    timings = {"stage1_s": time.perf_counter() - t_all}
    notes: list[str] = []
    out = SpatialPlanResult(status=Status(pose.status), success=False, message=pose.message, problem=problem.source,
                            robot=problem.robot, pose=pose, approach=None, final_check=None, verification=None,
                            base_position_difference_m=None, notes=notes, timings=timings, approach_problem=None)
    if pose.status != Status.SUCCESS or stage1_only:
        if stage1_only:
            notes.append("stage 2 skipped (--stage1-only)")
        out.update(success=pose.status == Status.SUCCESS, message=f"stage 1: {pose.message}")
        timings["total_s"] = time.perf_counter() - t_all
        return out
    t1 = time.perf_counter()
    ap_problem, base_diff = approach_problem(problem, pose)
    ap = plan_spatial_approach(ap_problem, compile=problem.compile)
    timings["stage2_s"] = time.perf_counter() - t1
    out.update(approach=ap, base_position_difference_m=base_diff, approach_problem=ap_problem)
    status, msgs = Status(ap.status), [f"stage 1: {pose.message}", f"stage 2: {ap.message}"]
    if status == Status.SUCCESS:
        sim = ap.verification
        s_ap = float(ap.contact_s_m)
        fc = evaluate(problem, sim.qT, s_ap, pose.direction)
        out.final_check = fc
        missed = [(k, g) for k, g in fc["guidelines"].items() if g["hard"] and g["applicable"]
                  and not g["violation"] <= RESIM_SLACK]
        if missed:
            status = Status.NOT_VERIFIED
            msgs.append("the re-simulated final state misses " + "; ".join(
                f"{k} by {g['violation']:.4g} {g['unit'] or '(-)'}" for k, g in missed))
        if verify:
            t2 = time.perf_counter()
            chk = impact_check(problem, pose, sim.qT, sim.vT, s_ap)
            timings["verification_s"] = time.perf_counter() - t2
            out.verification = chk
            msgs.append(f"simulation check: {chk.message}")
            if chk.status != Status.SUCCESS and status == Status.SUCCESS:
                status = Status(chk.status)
        else:
            notes.append("simulation check skipped (--no-verify)")
    timings["total_s"] = time.perf_counter() - t_all
    out.update(status=status, success=status == Status.SUCCESS, message="; ".join(msgs))
    return out


def stage1_result(problem: SpatialPlanProblem, pose) -> SpatialPlanResult:
    """The plan result of a stage 1 alone (what ``--stage1-only`` reports)."""
    return SpatialPlanResult(status=Status(pose.status), success=pose.status == Status.SUCCESS,
                             message=f"stage 1: {pose.message}", problem=problem.source, robot=problem.robot, pose=pose,
                             approach=None, final_check=None, verification=None, base_position_difference_m=None,
                             notes=["stage 2 skipped (--stage1-only)"], timings={}, approach_problem=None)


def to_dict(problem: SpatialPlanProblem, pose) -> dict:
    """The JSON document of a stage 1 alone (:func:`stage1_result`)."""
    return stage1_result(problem, pose).to_dict()


def spatial_plan_for(problem, *, verify: bool = True, stage1_only: bool = False):
    """``planner.plan``'s dispatch: a :class:`SpatialPlanResult` for a spatial problem (or the path of a
    spatial problem file), None for anything else."""
    if isinstance(problem, SpatialPlanProblem):
        return plan_spatial(problem, verify=verify, stage1_only=stage1_only)
    if isinstance(problem, (str, Path)):
        from .config import ProblemFile  # noqa: PLC0415

        if getattr(ProblemFile(problem, spatial_ok=True).robot, "kind", "planar") == "spatial":
            return plan_spatial(problem, verify=verify, stage1_only=stage1_only)
    return None


# ---------------------------------------------------------------------- the report
def report(problem: SpatialPlanProblem, res: SpatialPlanResult) -> str:
    """The text report of a spatial plan."""
    r = problem.robot
    pose = res.pose
    ev = pose.check
    modes = set(problem.joint_modes)
    lines = [f"preimpact plan: {problem.source} (robot {r.name!r}, spatial, {r.n} joints on a free-floating base, "
             f"joints {'/'.join(sorted(modes))} at impact)",
             f"status: {Status(res.status).value}: {res.message}"]
    t = pose.timings
    lines.append(f"stage 1 (impact pose): {pose.status.value}: build {t['build'] * 1e3:.1f} ms "
                 f"({'compiled' if t.get('compiled') else 'interpreted'}{', cached' if t.get('cache_hit') else ''}), "
                 f"solve {t['solve'] * 1e3:.1f} ms, {pose.get('iterations_total', pose.iterations)} Ipopt iterations "
                 f"in {pose.get('search', {}).get('solves', '?')} solves")
    q = np.asarray(pose.q)
    lines.append(f"  best ({pose.start}): Ipopt {pose.ipopt_status}, objective {pose.objective:.6g}")
    lines.append(f"  base position {_fmt(q[0:3], '{:.6f}')} m, quaternion xyzw {_fmt(q[3:7], '{:.6f}')}")
    lines.append("  joints " + ", ".join(f"{nm} {math.degrees(a):.4f}" for nm, a in zip(r.joint_names, q[7:])) + " deg")
    lines.append(f"  contact s = {pose.s:.6f} m on {r.links[-1].name}'s contact segment, point "
                 f"{_fmt(ev['contact_point'], '{:.6f}')} m (reach error {ev['reach_error']:.2e} m, outside margin "
                 f"{ev['outside_margin']:.3g} m)")
    lines.append(f"  impulse {problem.impulse:g} N s along {_fmt(pose.direction, '{:.6f}')} "
                 f"({math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(pose.direction, problem.target.normal)))))):.4g}"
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
    for v in pose.get("violations") or []:
        lines.append(f"  could not be met: {v['name']}: least violation {v['violation']:.4g} {v.get('unit', '')}"
                     + (f" - {v['note']}" if v.get("note") else ""))
    ru = pose.get("runner_up")
    if ru is not None:
        lines.append(f"  runner-up ({ru.start}): objective {ru.objective:.6g}, omega_tilde {_fmt(ru.check['omega'], '{:.3e}')}")
    elif pose.status == Status.SUCCESS:
        lines.append("  runner-up: no second distinct pose met the hard guidelines")
    ap = res.approach
    if ap is not None:
        lines += approach_lines(r, ap, res)
    if res.get("verification") is not None:
        lines += res.verification.report_lines(r)
    for n in res.notes:
        lines.append(f"note: {n}")
    return "\n".join(lines)


def approach_lines(robot, ap, res) -> list[str]:
    from .spatial_approach import describe_violation  # noqa: PLC0415

    at = ap.timings
    out = [f"stage 2 (approach): {Status(ap.status).value}: {ap.message}",
           f"  {ap.solver}, {ap.iterations} iterations, build {at.get('build_s', math.nan):.2f} s, solve "
           f"{at.get('solve_s', math.nan):.2f} s, objective {float(ap.get('objective', math.nan)):.6g}, final time "
           f"{float(ap.t[-1]):.4g} s, N = {len(ap.t) - 1}"]
    out.append(f"  contact s = {float(ap.contact_s_m):.6f} m (stage 1 {float(res.pose.s):.6f}), point "
               f"{_fmt(ap.contact_point_m, '{:.6f}')} m; base position at T minus stage 1's "
               f"{_fmt(res.base_position_difference_m, '{:.3e}')} m")
    cl = ap.get("clearance")
    if cl:
        out.append(f"  minimum clearance {cl['min_clearance_m']:.4g} m ({cl['pair']} at t = {cl['t_s']:.3g} s; "
                   f"required {cl['required_m']:.4g} m)")
    tau = np.atleast_2d(np.asarray(ap.tau, float))
    if tau.size:
        peak = np.abs(tau).max(axis=1)
        lim = np.array(robot.torque_limits, float)
        k = int(np.argmax(peak / lim))
        out.append("  peak torques " + ", ".join(f"{a.name} {p:.3g}" for a, p in zip(robot.actuators, peak))
                   + f"; nearest its limit: {robot.actuators[k].name} {peak[k]:.4g} of {lim[k]:.4g} "
                     f"({'N m' if robot.actuators[k].unit == 'Nm' else robot.actuators[k].unit})")
    for v in ap.get("violations") or []:
        out.append(f"  could not be met: {describe_violation(v)}")
    sim = ap.get("verification")
    if sim is not None:
        misses = ap.get("misses") or []
        out.append(f"  re-simulation (solve_ivp, explicit dynamics, planned torques): "
                   f"{'verified' if not misses else 'NOT verified'}: contact error {sim.contact_error_m:.3g} m, contact "
                   f"velocity error {sim.contact_velocity_error_m_s:.3g} m/s, pose error "
                   f"{math.degrees(sim.pose_error_rad):.3g} deg, attitude error {math.degrees(sim.attitude_error_rad):.3g} "
                   f"deg, momentum error {sim.momentum_error:.2g} (linear) {sim.angular_momentum_error:.2g} (angular), "
                   f"largest limit excess {max(sim.limit_excess.values(), default=math.nan):.3g}")
        fc = res.get("final_check")
        if fc is not None:
            for name, g in fc["guidelines"].items():
                if g["applicable"] and g["hard"]:
                    out.append(f"    re-simulated {name:<16}{_fmt(g['residual'], '{:.4e}')}  bound "
                               f"{_fmt(g['bound'], '{:.4g}')}  {'yes' if g['met'] else 'NO'}")
    return out


# ---------------------------------------------------------------------- the command
def run_spatial_plan(args) -> int:
    """``preimpact plan FILE`` for a spatial robot; returns the exit code."""
    problem = spatial_problem_from_file(args.file)
    stage1_only = bool(getattr(args, "stage1_only", False))
    if not stage1_only:
        require_stage2(problem)
    res = plan_spatial(problem, verify=not getattr(args, "no_verify", False), stage1_only=stage1_only)
    as_json = bool(getattr(args, "json", False))
    if as_json:
        print(res.to_json())
    else:
        print(report(problem, res))
    written: list[Path] = []
    if getattr(args, "out", None):
        written += res.save(args.out)
    if getattr(args, "plot", None):
        from .spatial_plan_plots import plot_spatial_plan  # noqa: PLC0415 - matplotlib only when plotting

        written += plot_spatial_plan(res, args.plot)
    if getattr(args, "animate", None):
        from .spatial_plan_plots import animate_spatial_plan  # noqa: PLC0415

        written += animate_spatial_plan(res, args.animate)
    for p in written:
        print(f"wrote {p}", file=sys.stderr if as_json else sys.stdout)
    if res.status != Status.SUCCESS:
        print(f"preimpact: {Status(res.status).value}: {res.message}", file=sys.stderr)
    return Status(res.status).exit_code

