"""The planning pipeline as a library call: :func:`plan` runs stage 1 (the impact pose,
:mod:`planner.pose`), stage 2 (the approach, :mod:`planner.approach`, verified by its
independent re-simulation, :mod:`planner.resim`) and the simulation check of the impact
(:func:`planner.simulation.verify_plan`), and returns one :class:`~planner.result.PlanResult`.

``preimpact plan`` (:mod:`planner.plan_cmd`) only parses its arguments, calls :func:`plan`,
prints and maps ``result.status`` to the exit code (``Status.exit_code``).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from .problem import PlanProblem, problem_from_file
from .result import PlanResult
from .vocabulary import Status


def plan(problem: PlanProblem | str | Path, *, verify: bool = True, stage1_only: bool = False) -> PlanResult:
    """Plan ``problem`` (a :class:`PlanProblem` or the path of a problem file).

    A spatial problem (a :class:`planner.spatial_problem.SpatialPlanProblem` or the path of a file
    whose robot is spatial) is planned by :func:`planner.spatial_plan.plan_spatial` and returns a
    :class:`planner.spatial_plan.SpatialPlanResult`.

    Stage 1, then (unless ``stage1_only`` or stage 1 failed) stage 2. A solved approach is a
    success only when its independent re-simulation (solve_ivp on the explicit dynamics under the
    planned torques) meets every hard guideline, the contact and the limits at the re-simulated
    final state; stage 2 re-solves with tightened margins until it does
    (:meth:`planner.approach.ApproachSolver.solve_verified`), else the plan is infeasible with
    what the re-simulation misses and by how much (NOT_VERIFIED). ``verify`` runs the simulation check of the
    impact, which strikes from the re-simulated final state at the approach's contact distance;
    a check whose IC2 pulse saturates an actuator makes the plan infeasible.

    Returns
    -------
    PlanResult
        ``status`` SUCCESS, INFEASIBLE (stage 1 or 2, or the simulation check's IC2 pulse saturates),
        NOT_VERIFIED (a solved approach that its independent re-simulation contradicts: the misses
        with their amounts) or FAILED (a solver failure that is not a proven infeasibility).
    """
    from .approach import plan_approach  # noqa: PLC0415 - CasADi graphs: imported when planning
    from .pose import numeric_multibody, solve_pose  # noqa: PLC0415
    from .simulation import verify_plan  # noqa: PLC0415
    from .spatial_plan import spatial_plan_for  # noqa: PLC0415

    spatial = spatial_plan_for(problem, verify=verify, stage1_only=stage1_only)
    if spatial is not None:   # a spatial robot: planner.spatial_plan.SpatialPlanResult
        return spatial
    if not isinstance(problem, PlanProblem):
        problem = problem_from_file(problem)
    t0 = time.perf_counter()
    mb = numeric_multibody(problem)
    pose = solve_pose(problem, mb)
    timings = {"stage1_s": time.perf_counter() - t0}
    notes: list[str] = []
    approach = None
    status, message = Status(pose.status), pose.message
    robust, target_pose = _robust(problem, mb, pose, notes, timings)
    if robust is not None and not robust.success and status is Status.SUCCESS:
        status, message = Status.FAILED, f"{pose.message}; but the robust pose failed: {robust.message}"
    if status is Status.SUCCESS and stage1_only:
        notes.append("stage 2 skipped (--stage1-only)")
    elif status is Status.SUCCESS:
        t1 = time.perf_counter()
        approach = plan_approach(mb, problem, target_pose)
        if approach.status is Status.SUCCESS and approach.get("verification") is None:
            _verify_unverified(mb, problem, approach)
        timings["stage2_s"] = time.perf_counter() - t1
        if approach.status is not Status.SUCCESS:
            status, message = Status(approach.status), f"stage 2 (approach): {approach.message}"
        else:
            clr = approach.resim.get("clearance")
            message = (f"{pose.message}; approach planned ({approach.message}) and verified by its "
                       f"re-simulation (every hard guideline met, contact error {approach.resim.contact_error:.2g} m"
                       + (f", least clearance {clr['min_clearance_m']:.3g} m ({clr['pair']}, required "
                          f"{clr['required_m']:.3g} m)" if clr else "") + ")")
            if robust is not None and robust.success:  # the robust pose as stage 2 flies it
                robust.evaluate_approach(problem, approach)
    verification = None
    if verify and status is Status.SUCCESS and approach is not None:
        t2 = time.perf_counter()
        verification = verify_plan(problem, mb, target_pose, approach)
        timings["verification_s"] = time.perf_counter() - t2
        sat = saturation(verification)
        if sat:
            status, message = Status.INFEASIBLE, f"{message}; but the simulation check contradicts it: {sat}"
    elif not verify and status is Status.SUCCESS and approach is not None:
        notes.append("simulation check skipped (--no-verify)")
    timings["total_s"] = time.perf_counter() - t0
    return PlanResult(status=status, success=status is Status.SUCCESS, message=message, problem=problem.source,
                      robot=problem.robot, pose=pose, approach=approach, notes=notes, timings=timings,
                      verification=verification, robust=robust)


def _robust(problem: PlanProblem, mb, pose, notes: list, timings: dict):
    """The robust pose (planner.robust) when the problem has a ``robust:`` section: (result or None,
    the pose stage 2 approaches: the robust one when it verified, else stage 1's)."""
    if problem.robust is None:
        return None, pose
    from .robust import solve_robust  # noqa: PLC0415

    t0 = time.perf_counter()
    robust = solve_robust(problem, pose, mb)
    timings["robust_s"] = time.perf_counter() - t0
    if robust.success:
        notes.append("stage 2 approaches the robust pose (robust.robust.pose); stage1 is the nominal pose")
        return robust, robust.pose
    return robust, pose


def _verify_unverified(mb, problem: PlanProblem, approach) -> None:
    """Re-simulate a solved approach that comes without a verdict (a stage 2 other than
    plan_approach's verified one): no re-solve; the plan fails when the re-simulation misses."""
    from . import resim  # noqa: PLC0415

    sim = resim.resimulate(mb, problem, approach)
    misses = resim.check(problem, sim)
    approach.resim = sim
    approach.verification = dict(verified=not misses, misses=misses, resolves=0,
                                 margins=dict(approach.get("margins") or {}), rounds=[])
    if misses:
        approach.update(success=False, status=Status.NOT_VERIFIED,
                        message="approach solved, but its independent re-simulation fails: "
                                + "; ".join(resim.describe(m) for m in misses))


def ic2_torque_check(verification) -> dict | None:
    """The IC2 torque part of the simulation check, in its JSON form (None when the check did not
    run IC2)."""
    ver = verification.to_dict() if hasattr(verification, "to_dict") else verification
    return (ver or {}).get("ic2_torque")


def saturation(verification) -> str:
    """What the simulation check's IC2 pulse saturates ("" when nothing): its commanded torques
    must stay within the limits, the plan having bounded the IC2 torque impulse at contact."""
    it = ic2_torque_check(verification)
    if not it:
        return ""
    ratio = math.nan if it.get("ratio") is None else float(it["ratio"])
    frac = float(it.get("saturated_fraction") or 0.0)
    if (math.isfinite(ratio) and ratio > 1.0) or frac > 0.0:
        return (f"its IC2 pulse peaks at {ratio:.6g} x the joint torque limit and saturates on "
                f"{100.0 * frac:.3g} % of the pulse samples")
    return ""


def plan_start(plan_result: PlanResult):
    """Where a plan strikes: ``(q, v, s, state)`` -- the approach's re-simulated final state (else
    its last node, else the stage-1 pose at rest), the contact distance along the last link (m;
    the approach's when there is one, else stage 1's) and a phrase naming the state."""
    import numpy as np  # noqa: PLC0415

    pose, ap = plan_result.pose, plan_result.approach
    nv = len(plan_result.robot.v_keys)
    if ap is not None and ap.get("resim") is not None and ap.resim.get("qT") is not None:
        q, v, state = np.asarray(ap.resim.qT, float), np.asarray(ap.resim.vT, float), "re-simulated final state"
    elif ap is not None and ap.get("q") is not None:
        q, v, state = np.asarray(ap.q, float)[:, -1], np.asarray(ap.v, float)[:, -1], "planned final node"
    else:
        q, v, state = np.asarray(pose.q, float), np.zeros(nv), "stage-1 pose at rest"
    s = float(ap.s) if ap is not None and ap.get("s") is not None else float(pose.s)
    return q, v, s, state


def load_plan(path: str | Path, robot) -> PlanResult:
    """A saved plan (:meth:`PlanResult.load`) for ``robot``, with the state it strikes from checked:
    finite coordinates and velocities and a contact distance on the last link. Raises ConfigError
    naming the plan file and the key (``simulate --plan`` reports it as bad input)."""
    import numpy as np  # noqa: PLC0415

    from dynamics.errors import ConfigError  # noqa: PLC0415

    res = PlanResult.load(path, robot)
    src = res.source
    ap = res.approach
    if ap is not None and ap.get("resim") is not None:
        where = ("resimulation.q_final", "resimulation.v_final")
    elif ap is not None and ap.get("q") is not None:
        where = ("stage2.trajectory", "stage2.trajectory")
    else:
        where = ("stage1.q", "stage1.q")
    q, v, s, _ = plan_start(res)
    for key, x in zip(where, (q, v)):
        if not np.all(np.isfinite(x)):
            raise ConfigError(src, key, f"{len(x)} finite numbers (a plan for robot {robot.name!r})",
                              raw=f"expected {len(x)} finite numbers (a plan for robot {robot.name!r}), got "
                                  f"{np.asarray(x).tolist()}")
    length = robot.links[-1].length
    if not 0.0 <= s <= length:
        key = "stage2.contact_s_m" if ap is not None and ap.get("s") is not None else "stage1.contact_s_m"
        raise ConfigError(src, key, f"a number in [0, {length:g}] m", s)
    return res
