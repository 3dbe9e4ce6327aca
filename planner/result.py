"""Result objects of the planner and their JSON / CSV forms.

:class:`PoseResult` is stage 1's answer (one impact pose); :class:`PlanResult`
gathers stage 1, stage 2 (the approach trajectory, when it ran) and the
overall status that ``preimpact plan`` turns into its exit code.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
from scipy.optimize import OptimizeResult

from .outputs import atomic_open, atomic_write_text

#: Plan status codes (also the meaning of PlanResult.status).
STATUS_OK, STATUS_INFEASIBLE, STATUS_FAILED = 0, 1, 2


def jsonable(x):
    """Numbers, arrays and nested containers as plain JSON types; inf and nan become None (JSON null)."""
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
    return x


def dumps(obj, **kw) -> str:
    """``json.dumps`` of :func:`jsonable` ``obj`` (indent 2); never writes NaN or Infinity."""
    kw.setdefault("indent", 2)
    return json.dumps(jsonable(obj), allow_nan=False, **kw)


class PoseResult(OptimizeResult):
    """Stage-1 impact pose.

    Attributes
    ----------
    success : bool
        Every hard guideline met, checked independently of the NLP.
    status : int
        0 ok, 1 infeasible (hard guidelines cannot be met), 2 solver failure.
    message : str
    ipopt_status : str
        Ipopt's return status of the chosen start.
    iterations : int
        Ipopt iterations of the chosen start (``iterations_total`` over every start).
    timings : dict
        ``build`` (s, NLP build and compile or cache load), ``solve`` (s, all starts).
    q : ndarray
        Impact pose, nv (m, rad), README ordering.
    s : float
        Contact point distance from the last joint along the last link, m.
    start : str
        Label of the starting point that produced this pose.
    objective : float
    contact_point : ndarray
        Inertial contact point, m.
    cop_distance : float
        Distance of the impact line from the CoP along the last link's joint-CM line (s - l_cop for a CM on the axis), m.
    guidelines : dict
        name -> GuidelineReport (residuals evaluated with fresh Multibody Functions).
    omega, omega_eq7 : ndarray
        Exact multibody Omega~ per joint and eq. (7)'s fixed-pivot value beside it.
    dv : ndarray
        Velocity jump, nv (base velocity jump = dv[:3]).
    dtau : ndarray
        Torque impulses (robot.actuated order), N m s: IC2's in ic2 mode, else zeros.
    runner_up : PoseResult or None
        Best distinct pose from another start.
    violations : list of dict
        When infeasible: guideline name, least violation found, unit.
    alternatives : list of dict
        When infeasible: other hard guidelines whose relaxation alone would also do, with
        their least violation.
    starts : list of dict
        Every start: label, Ipopt status, iterations, objective, time (s).
    """

    def summary_dict(self) -> dict:
        """JSON-ready dict of the pose (degrees for angles, as the report shows them)."""
        q = np.asarray(self.q, dtype=float)
        d = dict(
            status=int(self.status), success=bool(self.success), message=self.message,
            ipopt_status=self.ipopt_status, iterations=int(self.iterations),
            iterations_total=int(self.get("iterations_total", self.iterations)), timings=dict(self.timings),
            start=self.start, objective=float(self.objective),
            pose=dict(base_position_m=q[0:2].tolist(), base_angle_deg=math.degrees(_wrap(q[2])),
                      q_deg=[math.degrees(_wrap(x)) for x in q[3:]], q_rad=q.tolist()),
            contact=dict(s_m=float(self.s), point_m=np.asarray(self.contact_point).ravel().tolist(),
                         cop_distance_m=float(self.cop_distance)),
            guidelines={k: g.to_dict() for k, g in self.guidelines.items()},
            omega=np.asarray(self.omega).ravel().tolist(), omega_eq7=np.asarray(self.omega_eq7).ravel().tolist(),
            base_velocity_jump=dict(linear_m_s=np.asarray(self.dv).ravel()[0:2].tolist(),
                                    angular_rad_s=float(np.asarray(self.dv).ravel()[2])),
            velocity_jump=np.asarray(self.dv).ravel().tolist(),
            torque_impulses=np.asarray(self.dtau).ravel().tolist(),
            violations=list(self.get("violations", [])),
            alternatives=list(self.get("alternatives", [])),
            starts=list(self.get("starts", [])),
        )
        return jsonable(d)


class PlanResult(OptimizeResult):
    """What ``preimpact plan`` produced.

    Attributes
    ----------
    status : int
        0 ok, 1 infeasible, 2 failure (see ``message``).
    success : bool
    message : str
    problem : str
        Problem file.
    robot : dynamics.Robot
        The planned robot (JSON: its name and :meth:`~dynamics.Robot.fingerprint`).
    pose : PoseResult
        Stage 1 (best pose; ``pose.runner_up`` the second).
    approach : OptimizeResult or None
        Stage 2 (planner.approach's ApproachResult), None when it did not run.
    notes : list of str
        E.g. "stage 2 unavailable: ...".
    timings : dict
        build/solve per stage, s.
    verification : ImpactCheck or None
        planner.simulation.verify_plan's result (time-domain impact under IC2 and free joints,
        struck from the re-simulated final state at the approach's s).
    robust : planner.robust.RobustResult or None
        The robust pose beside the nominal one (a ``robust:`` section only); stage 2 then
        approaches the robust pose.

    The approach's independent re-simulation (``approach.resim``, ``approach.verification``) goes
    to JSON as ``resimulation`` (:func:`resim_dict`); ``success`` requires it to be verified.
    """

    def to_dict(self) -> dict:
        d = dict(status=int(self.status), success=bool(self.success), message=self.message,
                 problem=self.problem, notes=list(self.notes), timings=self.timings,
                 robot=dict(name=self.robot.name, fingerprint=self.robot.fingerprint()) if self.get("robot") else None,
                 stage1=self.pose.summary_dict(),
                 stage1_runner_up=self.pose.runner_up.summary_dict() if self.pose.get("runner_up") else None)
        d["stage2"] = approach_dict(self.approach) if self.approach is not None else None
        d["resimulation"] = resim_dict(self.approach) if self.approach is not None else None
        ver = self.get("verification")
        d["verification"] = ver.to_dict() if ver is not None else None
        d["robust"] = self.robust.to_dict() if self.get("robust") is not None else None
        return jsonable(d)

    def to_json(self) -> str:
        return dumps(self.to_dict())

    def write(self, out_dir: str | Path) -> list[Path]:
        """Write result.json and (when stage 2 ran) trajectory.csv into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = [atomic_write_text(out / "result.json", self.to_json() + "\n")]
        if self.approach is not None and self.approach.get("t") is not None:
            p = out / "trajectory.csv"
            write_trajectory_csv(self.approach, p, names=self.get("q_names"))
            paths.append(p)
        return paths


_APPROACH_KEYS = ("success", "status", "message", "ipopt_status", "iterations", "timings", "T", "s",
                  "contact_point", "target_point_T", "contact_velocity_rel", "momentum", "guidelines", "violations")


def approach_dict(res) -> dict:
    """The stage-2 result as a JSON-ready dict (the scalar facts and the trajectory arrays)."""
    d = {k: res.get(k) for k in _APPROACH_KEYS if res.get(k) is not None}
    if isinstance(d.get("guidelines"), dict):
        d["guidelines"] = {k: (g.to_dict() if hasattr(g, "to_dict") else g) for k, g in d["guidelines"].items()}
    for k in ("t", "q", "v", "tau"):
        if res.get(k) is not None:
            d[k] = np.asarray(res[k]).tolist()
    return jsonable(d)


def resim_dict(res) -> dict | None:
    """The re-simulation of a stage-2 result and its verdict, JSON-ready; None when there is none."""
    sim, ver = res.get("resim"), res.get("verification")
    if sim is None or ver is None:
        return None
    d = dict(verified=bool(ver["verified"]), misses=ver["misses"], resolves=int(ver["resolves"]),
             margins=ver["margins"], rounds=ver["rounds"], settings=sim.get("settings"),
             contact_error_m=sim.contact_error, pose_error_deg=sim.pose_error_deg,
             base_position_error_m=sim.base_position_error, velocity_error=sim.velocity_error,
             contact_velocity_error_m_s=sim.contact_velocity_error, momentum_error=sim.momentum_error,
             angular_momentum_error=sim.angular_momentum_error, limit_excess=sim.limit_excess,
             guidelines={k: g.to_dict() for k, g in sim.guidelines.items()}, qT=sim.qT, vT=sim.vT, nfev=sim.nfev,
             timings=sim.timings)
    return jsonable(d)


def write_trajectory_csv(res, path: Path, names=None) -> None:
    """Columns t, q..., v..., tau... (tau of interval k on the row of node k; blank on the last)."""
    t = np.asarray(res["t"]).ravel()
    q = np.atleast_2d(np.asarray(res["q"]))
    v = np.atleast_2d(np.asarray(res["v"]))
    tau = np.atleast_2d(np.asarray(res["tau"])) if res.get("tau") is not None else np.zeros((0, len(t) - 1))
    nv = q.shape[0]
    qn = list(res.get("q_names") or names or [f"q{i}" for i in range(nv)])
    tn = list(res.get("tau_names") or [f"tau{i}" for i in range(tau.shape[0])])
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s"] + [f"{n}" for n in qn] + [f"d{n}" for n in qn] + tn)
        for k in range(len(t)):
            taus = [f"{x:.12g}" for x in tau[:, k]] if k < tau.shape[1] else [""] * tau.shape[0]
            w.writerow([f"{t[k]:.12g}"] + [f"{x:.12g}" for x in q[:, k]] + [f"{x:.12g}" for x in v[:, k]] + taus)


def _wrap(a: float) -> float:
    """Angle wrapped into (-pi, pi]."""
    return float(math.atan2(math.sin(a), math.cos(a)))
