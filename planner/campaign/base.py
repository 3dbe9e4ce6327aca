"""The base problem of a campaign: its nominal impact, bounds and time-domain pulse.

A campaign names one base problem (``campaign.base``):

* a plan problem (``target:``/``contact:`` sections): it is planned first (``planner.plan``);
  the nominal impact is the struck state of its simulation check (the approach's re-simulated
  final state, with its velocity) at the approach's contact point, the problem's impulse
  vector, joint modes, duration and pulse shape; the bounds are its guidelines' bounds.
* an analysis problem (``impact:`` section, planar or spatial): its impact as ``analyze`` reads it.
* a simulation problem (``simulation:`` with a pulse impact): its pulse as an impulse
  (force x duration x shape factor) at its initial state; its start time is the time-domain
  cases' nominal start.

Everything this module knows about other commands' files goes through their public readers,
so that it is the one place to adapt when those change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dynamics.errors import ConfigError

from .cases import NominalImpact

#: Lead time before the pulse in the time-domain cases when the base problem gives no start, s.
LEAD_S = 0.02


@dataclass(frozen=True)
class Base:
    """A resolved base problem."""

    kind: str
    """``plan``, ``analysis`` or ``simulation``."""
    path: Path
    nominal: NominalImpact
    shape: str = "half_sine"
    """Pulse shape of the time-domain cases (``rect`` or ``half_sine``)."""
    plan: object = None
    """The PlanResult for a plan base (None otherwise)."""
    description: str = ""


def _plan_bounds(problem) -> dict:
    """The bounds of the plan's guidelines that a campaign checks: Omega~ per joint and the base jump."""
    out = {}
    for name, g in problem.guidelines.items():
        b = getattr(g, "bound", None)
        if b is None:
            continue
        b = np.atleast_1d(np.asarray(b, float))
        if b.size and np.all(np.isfinite(b)):
            out[name] = tuple(float(x) for x in b)
    return out


def from_plan_problem(path: Path, source: str) -> Base:
    from planner.planning import plan  # noqa: PLC0415
    from planner.problem import problem_from_file  # noqa: PLC0415

    problem = problem_from_file(path)
    return _from_plan(problem, plan(problem), path, source)


def from_plan_result(path: Path, source: str) -> Base:
    """A saved plan (``result.json`` of ``preimpact plan --out``): its recorded problem file gives
    the robot, impact and bounds; the saved pose and struck state are used as they are (no re-plan)."""
    from planner.problem import problem_from_file  # noqa: PLC0415
    from planner.result import PlanResult  # noqa: PLC0415

    result = PlanResult.load(path)
    problem_path = Path(str(result.problem))
    if not problem_path.is_file():
        raise ConfigError(str(path), "problem", "the path of the plan's problem file (it gives the robot, the impact "
                          "and the bounds)", str(problem_path))
    return _from_plan(problem_from_file(problem_path), result, path, source)


def _from_plan(problem, result, path: Path, source: str) -> Base:
    if not result.success:
        raise ConfigError(source, "campaign.base", "a plan that meets its hard guidelines (a campaign perturbs a "
                          "feasible plan)", raw=f"expected a plan that meets its hard guidelines, got {path.name}: "
                          f"{' '.join(str(result.message).split())[:300]}")
    robot = problem.robot
    ver = result.get("verification") or {}
    if ver.get("q") is not None:
        # a saved plan holds the struck state keyed by the robot's coordinate names
        q, v = (np.asarray([x[k] for k in keys] if isinstance(x, dict) else x, float)
                for x, keys in ((ver["q"], robot.q_keys), (ver["v"], robot.v_keys)))
        s = float(ver["contact_s_m"])
    else:
        q, v, s = np.asarray(result.pose.q, float), np.zeros(robot.nv), float(result.pose.s)
    P = np.asarray(problem.impulse_vector, float)
    mode = problem.impact_mode
    joints = "ic2" if mode.is_ic2 else mode.joint_modes(robot.n)
    dur = float(getattr(problem.impact, "duration", math.nan))
    nom = NominalImpact(robot, tuple(q), tuple(v), robot.n, (s, 0.0), tuple(P / np.linalg.norm(P)),
                        float(np.linalg.norm(P)), joints=joints, duration_s=dur if math.isfinite(dur) and dur > 0 else 0.01,
                        start_s=LEAD_S, approach_speed_m_s=float(problem.target.approach_speed) or None,
                        bounds=_plan_bounds(problem), source=str(path))
    return Base("plan", path, nom, shape=problem.impact.shape, plan=result,
                description=f"plan {path.name}: contact s = {s:.6g} m on link {robot.n}, |P| = {nom.impulse_Ns:g} N s")


def from_analysis_problem(path: Path, pf) -> Base:
    robot = pf.robot
    if getattr(robot, "kind", "planar") == "spatial":
        from planner.spatial_analysis import evaluate_spatial, spatial_impact_input  # noqa: PLC0415

        inp = spatial_impact_input(pf, {})
        if inp.joints == "ls":
            raise ConfigError(str(path), "impact.joints", "free, locked, ic2 or a list of modes for a campaign "
                              "(ls is a per-case optimisation)", "ls")
        # point: best is the analysis's search over the contact capsule: the campaign perturbs its answer
        point = tuple(float(x) for x in (inp.point if inp.point is not None else
                                         evaluate_spatial(robot, inp).point_local))
    else:
        from planner.analysis import impact_input  # noqa: PLC0415

        inp = impact_input(pf, {})
        point = tuple(float(x) for x in inp.point)
    P = np.asarray(inp.impulse, float)
    dur = float(getattr(inp, "duration", math.nan))
    joints = inp.joints
    if isinstance(joints, str) and joints not in ("ic2", "free", "locked", "actuated"):
        raise ConfigError(str(path), "impact.joints", "free, locked, ic2 or a list of modes for a campaign", joints)
    dtau = tuple(float(x) for x in inp.dtau) if getattr(inp, "dtau", None) is not None else None
    nom = NominalImpact(robot, tuple(float(x) for x in inp.q), tuple(float(x) for x in inp.v), int(inp.link), point,
                        tuple(P / np.linalg.norm(P)), float(np.linalg.norm(P)), joints=joints, dtau_Nms=dtau,
                        duration_s=dur if math.isfinite(dur) and dur > 0 else None, start_s=LEAD_S, source=str(path))
    return Base("analysis", path, nom, shape="rect",
                description=f"analysis {path.name}: link {inp.link}, |P| = {nom.impulse_Ns:g} N s")


def from_simulation_problem(path: Path, pf) -> Base:
    from planner.scenario import scenario_from_problem  # noqa: PLC0415

    robot = pf.robot
    sc = scenario_from_problem(pf)
    if not sc.is_pulse:
        raise ConfigError(str(path), "simulation.impact.type", "pulse for a campaign base (a prescribed impulse)",
                          "contact")
    pulse = sc.impact
    if pulse.direction is not None:
        u = np.asarray(pulse.direction, float)
    else:
        ang = float(np.asarray(sc.q0)[2] + np.sum(np.asarray(sc.q0)[3:3 + pulse.link]) + pulse.angle)
        u = np.array([math.cos(ang), math.sin(ang)])
    nom = NominalImpact(robot, tuple(sc.q0), tuple(sc.v0), pulse.link, (pulse.s, pulse.offset),
                        tuple(u / np.linalg.norm(u)), float(pulse.impulse), joints="free", duration_s=pulse.duration,
                        start_s=pulse.t0, source=str(path))
    return Base("simulation", path, nom, shape=pulse.shape,
                description=f"simulation {path.name}: pulse of {pulse.impulse:g} N s on link {pulse.link}")


def load_base(path: Path, source: str) -> Base:
    """The base problem at ``path``: a plan, analysis or simulation problem file, or a saved plan
    (``result.json``)."""
    from planner.config import ProblemFile  # noqa: PLC0415

    path = Path(path)
    if not path.is_file():
        raise ConfigError(source, "campaign.base", "the path of a plan, analysis or simulation problem file relative "
                          "to the campaign file", str(path))
    if path.suffix == ".json":
        return from_plan_result(path, source)
    pf = ProblemFile(path, spatial_ok=True)
    sections = set(pf.sections())
    if {"target", "contact"} & sections:
        return from_plan_problem(path, source)
    if "simulation" in sections:
        return from_simulation_problem(path, pf)
    if "impact" in sections:
        return from_analysis_problem(path, pf)
    raise ConfigError(source, "campaign.base", "a problem file with a plan (target:, contact:), an impact: or a "
                      "simulation: section", raw=f"expected a problem file with a plan (target:, contact:), an "
                      f"impact: or a simulation: section, got {path.name} with {sorted(sections) or 'none'}")
