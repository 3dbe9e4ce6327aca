"""Result objects of the planner and their JSON / CSV forms.

:class:`PoseResult` is stage 1's answer (one impact pose); :class:`PlanResult` gathers
stage 1, stage 2 (:class:`~planner.approach.ApproachResult`, with its re-simulation
:class:`~planner.resim.ResimResult`) and the overall :class:`~planner.vocabulary.Status`
that ``preimpact plan`` turns into its exit code. ``PlanResult.save(dir)`` writes
``result.json`` and ``trajectory.csv``; ``PlanResult.load(path)`` reads them back (the
simulation check of ``simulate --plan`` starts from it). Every key is listed in README
"Outputs" (``plan``).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
from scipy.optimize import OptimizeResult
from dynamics.errors import ConfigError

from .outputs import atomic_write_text
from .vocabulary import SCHEMA_VERSION, Kind, Status, header


def jsonable(x):
    """Numbers, arrays, enums and nested containers as plain JSON types; inf and nan become None (JSON null)."""
    if isinstance(x, Status):
        return x.value
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if hasattr(x, "value") and isinstance(getattr(x, "value"), str) and hasattr(type(x), "__members__"):
        return x.value  # any other str enum (Phase, Kind)
    return x


def dumps(obj, **kw) -> str:
    """``json.dumps`` of :func:`jsonable` ``obj`` (indent 2); never writes NaN or Infinity."""
    kw.setdefault("indent", 2)
    return json.dumps(jsonable(obj), allow_nan=False, **kw)


def robot_fingerprint(robot) -> str:
    """Hash of what the dynamics of ``robot`` depend on: its structure (kind, links, base actuation)
    and its parameter vector (README "Robot parameter vector"); names and limits are not in it, so
    a plan made under a problem's ``limits:`` still matches the robot file it was planned for."""
    text = repr((robot.structure_key(), tuple(float(x) for x in robot.parameter_values())))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _by_name(names, values) -> dict:
    return dict(zip(names, np.asarray(values, dtype=float).ravel().tolist()))


def _values(d: dict, names, what: str) -> np.ndarray:
    """The entries of ``d`` in the order of ``names`` (KeyError naming the first one missing or not a number)."""
    if not isinstance(d, dict):
        raise KeyError(what)
    return np.array([_num(d.get(n, _MISSING), f"{what}.{n}") for n in names])


_MISSING = object()


def _num(x, key: str = "value") -> float:
    """A JSON number (null: NaN); KeyError(key) for anything else, so that the error names the key."""
    if x is None:
        return math.nan
    if x is _MISSING or isinstance(x, (bool, str, list, dict)):
        raise KeyError(key)
    try:
        return float(x)
    except (TypeError, ValueError):
        raise KeyError(key) from None


class Result(OptimizeResult):
    """Base of the planner's results: scipy's OptimizeResult (attribute access to the keys) with a
    short ``repr`` (scipy's recursive one fails on an empty nested dict and prints whole robots)."""

    def __repr__(self) -> str:
        status = self.get("status")
        head = f"{type(self).__name__}(status={getattr(status, 'value', status)!r}"
        if "message" in self:
            msg = str(self["message"])
            head += f", message={msg[:80] + '...' if len(msg) > 80 else msg!r}"
        return head + f", keys: {', '.join(sorted(k for k in self if k not in ('status', 'message')))})"


class PoseResult(Result):
    """Stage-1 impact pose.

    Attributes
    ----------
    status : planner.vocabulary.Status
        SUCCESS, INFEASIBLE (hard guidelines cannot be met: ``violations``) or FAILED.
    success : bool
        Every hard guideline met, checked independently of the NLP.
    message : str
    robot : dynamics.Robot
        The planned robot (labels of the outputs).
    ipopt_status : str
        Ipopt's return status of the chosen start.
    iterations : int
        Ipopt iterations of the chosen start (``iterations_total`` over every start).
    timings : dict
        ``build_s`` (NLP build and compile or cache load), ``solve_s`` (all starts), ``relax_s``
        (the least-violation search, when it ran), ``cache_hit``, ``compiled``.
    q : ndarray
        Impact pose, nv (m, rad), ``robot.q_names`` order.
    s : float
        Contact point distance from the last joint along the last link, m.
    start : str
        Label of the starting point that produced this pose.
    objective : float
    contact_point : ndarray
        Inertial contact point, m.
    cop_distance : float
        Distance of the impact line from the CoP along the last link's joint-CM line (s - l_cop
        for a CM on the axis), m.
    guidelines : dict
        name -> GuidelineReport (residuals evaluated with fresh Multibody Functions).
    omega, omega_eq7 : ndarray
        Exact multibody Omega~ per joint and eq. (7)'s fixed-pivot value beside it.
    N : ndarray (2, n)
        Reaction impulse at each joint, inertial, N s.
    dv : ndarray
        Velocity jump, nv (base velocity jump = dv[:3]).
    dtau : ndarray
        Torque impulses (``robot.actuators`` order), N m s (N s for a thruster): IC2's in ic2
        mode, else zeros.
    runner_up : PoseResult or None
        Best distinct pose from another start.
    violations : list of dict
        When infeasible: guideline name, least violation found, unit.
    alternatives : list of dict
        When infeasible: other hard guidelines whose relaxation alone would also do, with
        their least violation.
    starts : list of dict
        Every start: ``start`` (label), ``ipopt_status``, ``iterations``, ``objective``, ``time_s``,
        ``batched``.
    """

    def to_dict(self) -> dict:
        """JSON form (README "Outputs", ``stage1.*``)."""
        robot = self.robot
        dv = np.asarray(self.dv, dtype=float).ravel()
        N = np.asarray(self.get("N", np.full((2, robot.n), np.nan)), dtype=float).reshape(2, robot.n)
        d = dict(
            status=Status(self.status).value, success=bool(self.success), message=self.message,
            ipopt_status=self.ipopt_status, iterations=int(self.iterations),
            iterations_total=int(self.get("iterations_total", self.iterations)), timings=dict(self.timings),
            start=self.start, objective=self.objective,
            q=_by_name(robot.q_keys, self.q),
            contact_s_m=float(self.s), contact_point_m=np.asarray(self.contact_point, float).ravel().tolist(),
            cop_distance_m=float(self.cop_distance),
            guidelines={k: g.to_dict() for k, g in self.guidelines.items()},
            omega_tilde=_by_name(robot.joint_names, self.omega),
            omega_tilde_eq7=_by_name(robot.joint_names, self.omega_eq7),
            reaction_impulse_Ns={j: N[:, i].tolist() for i, j in enumerate(robot.joint_names)},
            base_velocity_jump_m_s=dv[0:2].tolist(), base_rate_jump_rad_s=float(dv[2]),
            joint_rate_jump_rad_s=_by_name(robot.joint_names, dv[3:]),
            torque_impulse_Nms=_by_name(robot.actuator_names, self.dtau),
            violations=[dict(v) for v in self.get("violations", [])],
            alternatives=[_alternative(a, robot) for a in self.get("alternatives", [])],
            starts=[dict(r) for r in self.get("starts", [])],
        )
        return jsonable(d)

    @classmethod
    def from_dict(cls, d: dict, robot) -> "PoseResult":
        """Inverse of :meth:`to_dict` for ``robot`` (KeyError naming a missing key)."""
        from .guidelines import GuidelineReport  # noqa: PLC0415 - guidelines imports the problem module

        nj = robot.joint_names
        dv = np.concatenate([_values(dict(zip("xy", d["base_velocity_jump_m_s"])), "xy", "base_velocity_jump_m_s"),
                             [_num(d["base_rate_jump_rad_s"])], _values(d["joint_rate_jump_rad_s"], nj,
                                                                        "joint_rate_jump_rad_s")])
        react = d.get("reaction_impulse_Ns") or {}
        N = np.array([[_num(x) for x in react[j]] for j in nj]).T if all(j in react for j in nj) else None
        return cls(
            status=Status(d["status"]), success=bool(d["success"]), message=d["message"], robot=robot,
            ipopt_status=d["ipopt_status"], iterations=int(d["iterations"]),
            iterations_total=int(d.get("iterations_total", d["iterations"])), timings=dict(d.get("timings") or {}),
            start=d["start"], objective=_num(d["objective"]), q=_values(d["q"], robot.q_keys, "q"),
            s=_num(d.get("contact_s_m", _MISSING), "contact_s_m"), contact_point=np.array([_num(x) for x in d["contact_point_m"]]),
            cop_distance=_num(d["cop_distance_m"]),
            guidelines={k: GuidelineReport.from_dict(k, g) for k, g in (d.get("guidelines") or {}).items()},
            omega=_values(d["omega_tilde"], nj, "omega_tilde"),
            omega_eq7=_values(d["omega_tilde_eq7"], nj, "omega_tilde_eq7"), N=N, dv=dv,
            dtau=_values(d["torque_impulse_Nms"], robot.actuator_names, "torque_impulse_Nms"), runner_up=None,
            violations=list(d.get("violations") or []), alternatives=list(d.get("alternatives") or []),
            starts=list(d.get("starts") or []))


def _alternative(a: dict, robot) -> dict:
    """An alternative relaxation with its pose keyed by ``robot.q_keys``."""
    out = dict(a)
    if isinstance(a.get("q"), (list, tuple, np.ndarray)):
        out["q"] = _by_name(robot.q_keys, a["q"])
    return out


class PlanResult(Result):
    """What ``preimpact plan`` (:func:`planner.plan`) produced.

    Attributes
    ----------
    status : planner.vocabulary.Status
        SUCCESS (a verified plan), INFEASIBLE (stage 1 or 2, or a simulation check that contradicts
        the plan), NOT_VERIFIED (an approach that its re-simulation contradicts) or FAILED (a solver
        failure); ``status.exit_code``
        is the CLI's exit code.
    success : bool
    message : str
    problem : str
        Problem file.
    robot : dynamics.Robot
        The planned robot, with the problem's base actuation and limits (JSON: its name and
        :func:`robot_fingerprint`).
    pose : PoseResult
        Stage 1 (best pose; ``pose.runner_up`` the second).
    approach : planner.approach.ApproachResult or None
        Stage 2, None when it did not run; ``approach.resim`` its independent re-simulation and
        ``approach.verification`` the verdict (JSON ``resimulation``).
    notes : list of str
        E.g. "stage 2 skipped (--stage1-only)".
    timings : dict
        ``stage1_s``, ``stage2_s``, ``verification_s``, ``total_s`` (s, those that ran).
    verification : planner.simulation.ImpactCheck, dict or None
        planner.simulation.verify_plan's result (time-domain impact under IC2 and free joints,
        struck from the re-simulated final state at the approach's s).
    robust : planner.robust.RobustResult or None
        The robust pose beside the nominal one (a ``robust:`` section only); stage 2 then
        approaches the robust pose.
    """

    def to_dict(self) -> dict:
        """JSON form: ``header("plan")`` first, then the keys of README "Outputs" (``plan``)."""
        from .resim import verification_dict  # noqa: PLC0415 - resim imports the approach, which imports this

        ap = self.approach
        d = dict(header(Kind.PLAN))
        d.update(status=Status(self.status).value, success=bool(self.success), message=self.message,
                 problem=self.problem, notes=list(self.notes), timings=dict(self.timings),
                 robot=dict(name=self.robot.name, fingerprint=robot_fingerprint(self.robot)),
                 stage1=self.pose.to_dict(),
                 stage1_runner_up=self.pose.runner_up.to_dict() if self.pose.get("runner_up") is not None else None,
                 stage2=ap.to_dict() if ap is not None else None, resimulation=None)
        if ap is not None and ap.get("resim") is not None and ap.get("verification") is not None:
            d["resimulation"] = dict(verification_dict(ap.verification), **ap.resim.to_dict())
        ver = self.get("verification")
        d["verification"] = ver.to_dict() if hasattr(ver, "to_dict") else ver
        d["robust"] = self.robust.to_dict() if self.get("robust") is not None else None
        return jsonable(d)

    def to_json(self) -> str:
        return dumps(self.to_dict())

    def save(self, out_dir: str | Path) -> list[Path]:
        """Write ``result.json`` and (when stage 2 ran) ``trajectory.csv`` into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = [atomic_write_text(out / "result.json", self.to_json() + "\n")]
        if self.approach is not None and self.approach.get("t") is not None:
            paths.append(self.approach.trajectory.to_csv(out / "trajectory.csv"))
        return paths

    @classmethod
    def load(cls, path: str | Path, robot=None) -> "PlanResult":
        """Read a plan written by :meth:`save` (``result.json`` or the directory holding it).

        ``robot`` is the robot the plan is for (checked against the recorded fingerprint); None
        reads it from the recorded problem file. The pose, the approach's trajectory (from
        ``result.json``; ``trajectory.csv`` when the JSON has none) and the re-simulated final
        state come back as arrays equal to the saved ones. Raises ConfigError naming the file and
        the key when something is missing or does not fit the robot.
        """
        from .approach import ApproachResult  # noqa: PLC0415
        from .series import TimeSeries  # noqa: PLC0415

        from dynamics.schema import load_json  # noqa: PLC0415

        p = Path(path)
        if p.is_dir() and (p / "result.json").is_file():
            p = p / "result.json"
        src = str(p)
        d = load_json(p, what="a readable plan result (JSON, from preimpact plan --out)").value
        if not isinstance(d, dict) or d.get("kind") != Kind.PLAN.value:
            got = f"kind {d.get('kind')!r}" if isinstance(d, dict) else f"a JSON {type(d).__name__}"
            raise ConfigError(src, "kind", "a preimpact plan result (kind plan)",
                              raw=f"expected a preimpact plan result (kind plan), got {got}")
        if d.get("schema_version") != SCHEMA_VERSION:
            raise ConfigError(src, "schema_version", f"schema_version {SCHEMA_VERSION}",
                              raw=f"expected schema_version {SCHEMA_VERSION} (written by this version of preimpact), "
                                  f"got {d.get('schema_version')!r}: re-run preimpact plan")
        if robot is None:
            from .problem import problem_from_file  # noqa: PLC0415

            robot = problem_from_file(d["problem"]).robot
        planned = d.get("robot") or {}
        if planned.get("fingerprint") != robot_fingerprint(robot):
            raise ConfigError(src, "robot", f"a plan for robot {robot.name!r} ({robot.source})",
                              raw=f"expected a plan for robot {robot.name!r} ({robot.source}), got a plan for "
                                  f"robot {planned.get('name')!r} with other parameters")
        key = "stage1"
        try:
            pose = PoseResult.from_dict(d["stage1"], robot)
            if d.get("stage1_runner_up"):
                key = "stage1_runner_up"
                pose.runner_up = PoseResult.from_dict(d["stage1_runner_up"], robot)
            approach = None
            st2 = d.get("stage2")
            if st2 is not None:
                key = "stage2"
                approach = ApproachResult(status=Status(st2["status"]), success=bool(st2["success"]),
                                          message=st2["message"], ipopt_status=st2.get("ipopt_status"),
                                          iterations=st2.get("iterations"), timings=dict(st2.get("timings") or {}),
                                          robot=robot, violations=list(st2.get("violations") or []))
                tr = st2.get("trajectory")
                if tr is not None:
                    key = "stage2.trajectory"
                    ts = _series_from_dict(tr, robot)
                elif (p.parent / "trajectory.csv").is_file():
                    ts = TimeSeries.from_csv(p.parent / "trajectory.csv", robot)
                else:
                    ts = None
                if ts is not None:
                    key = "stage2"
                    approach.update(t=ts.t, q=ts.q.T, v=ts.v.T, tau=ts.tau[:-1].T, T=_num(st2.get("final_time_s", _MISSING), "final_time_s"),
                                    s=_num(st2.get("contact_s_m", _MISSING), "contact_s_m"), contact_point=np.array(st2["contact_point_m"], float),
                                    target_point_T=np.array(st2["target_point_m"], float),
                                    contact_velocity_rel=np.array(st2["contact_velocity_rel_m_s"], float),
                                    momentum=dict(st2.get("momentum") or {}))
                if ts is not None:
                    from .guidelines import GuidelineReport  # noqa: PLC0415

                    approach.guidelines = {k: GuidelineReport.from_dict(k, g)
                                           for k, g in (st2.get("guidelines") or {}).items()}
                rs = d.get("resimulation")
                if rs is not None:
                    key = "resimulation"
                    from .resim import resim_from_dict, verification_from_dict  # noqa: PLC0415

                    _values(rs.get("q_final"), robot.q_keys, "q_final")     # named errors before the rest
                    _values(rs.get("v_final"), robot.v_keys, "v_final")
                    approach.resim = resim_from_dict(rs, robot)
                    approach.verification = verification_from_dict(rs)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            what = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
            raise ConfigError(src, key, f"a complete plan result for robot {robot.name!r}",
                              raw=f"expected a complete plan result for robot {robot.name!r} (written by "
                                  f"preimpact plan --out), got a {key} section without a valid {what!s}") from None
        return cls(status=Status(d["status"]), success=bool(d["success"]), message=d["message"],
                   problem=d.get("problem"), robot=robot, pose=pose, approach=approach,
                   notes=list(d.get("notes") or []), timings=dict(d.get("timings") or {}),
                   verification=d.get("verification"), source=src)


def _series_from_dict(tr: dict, robot):
    """A :class:`~planner.series.TimeSeries` from its ``to_dict`` form (null entries read as NaN)."""
    from .series import TimeSeries  # noqa: PLC0415

    def col(name):
        if name not in tr:
            raise KeyError(name)
        return [math.nan if x is None else float(x) for x in tr[name]]

    t = col("t_s")
    q = np.array([col(f"q_{k}") for k in robot.q_keys]).T.reshape(len(t), -1)
    v = np.array([col(f"v_{k}") for k in robot.v_keys]).T.reshape(len(t), -1)
    tau = np.array([col(f"tau_{a.key}") for a in robot.actuators]).T.reshape(len(t), -1)
    return TimeSeries.of(robot, t, q, v, tau=tau)
