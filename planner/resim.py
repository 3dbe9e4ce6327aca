"""Independent re-simulation of a planned approach.

The approach OCP (planner/approach.py) imposes the dynamics in implicit form
(M vdot + h - S^T tau = 0 at collocation stages). Here the optimal
piecewise-constant torques are applied to the explicit forward dynamics
(Multibody.fd, an LDL^T solve of M vdot = S^T tau - h) and integrated with
scipy's ``solve_ivp`` at tight tolerances, interval by interval (the torque
jumps at the nodes, so each interval is a smooth initial value problem started
from where the previous one ended, never from the plan's nodes).

What the result reports, each computed from the simulated trajectory alone:

* contact point at T against the target point at T, and the pose (every
  generalized coordinate, angles in deg) against the plan's terminal pose;
* contact velocity relative to the target against -approach_speed * normal;
* linear momentum and angular momentum (robot plus the wheel's share,
  -int tau_wheel dt) against their initial values, relative to the largest
  body momentum on the trajectory (the initial momentum may be zero);
* the largest excess over each limit (joint angle, rate, torque) on a dense
  time grid (the torques are checked on the plan itself, they are its input);
* the guidelines (planner/guidelines.evaluate) at the simulated contact state;
* with a ``collision:`` section, the least clearance on the dense grid (the pair and the time),
  the contact link and its neighbour against the target not counted in the last
  ``problem.clearance_window()`` of the horizon (as stage 2 exempts them).
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from dynamics.kinematics import cm_positions
from dynamics.multibody import Multibody

from . import guidelines as _gl
from .problem import PlanProblem
from .result import Result
from .series import TimeSeries
from .vocabulary import Status


class ResimResult(Result):
    """Re-simulation of an approach (scipy OptimizeResult).

    Keys: status (Status.SUCCESS, or FAILED when solve_ivp failed on an interval), success,
    message, robot, trajectory (TimeSeries on the dense grid, with the applied torques), t (dense
    grid, s), q, v (nv x len(t)), qT, vT (simulated terminal state), contact_point (m),
    contact_error (m, norm),
    pose_error_deg (max over theta_b and the joints, deg), base_position_error (m),
    contact_velocity_error (m/s), momentum_error (relative, linear), angular_momentum_error
    (relative, robot + wheel; NaN with thrusters), limit_excess {``joint_angle:<joint>`` (rad),
    ``joint_rate:<joint>`` (rad/s), ``torque:<actuator>`` (N m or N): largest excess, <= 0 when
    respected; in IC2 mode ``ic2_impulse``: the largest |IC2 torque impulse| at the re-simulated
    contact minus problem.ic2_impulse_limit, N m s},
    guidelines (name -> GuidelineReport at the simulated contact), clearance (None, or
    planner.collision's report on the dense grid: ``min_clearance_m``, ``pair``, ``t_s``,
    ``required_m``, ``exempt_window_s``), nfev, timings, settings
    (solve_ivp method, rtol, atol). :func:`check` turns it into the list of what the plan misses.
    """

    def to_dict(self) -> dict:
        """JSON form (README "Outputs", ``resimulation.*`` besides the verdict's keys)."""
        robot = self.robot
        return dict(
            status=Status(self.status).value, message=self.message, settings=dict(self.settings),
            contact_error_m=self.contact_error, pose_error_deg=self.pose_error_deg,
            base_position_error_m=self.base_position_error,
            final_velocity_error=dict(zip(robot.v_keys, np.abs(np.asarray(self.velocity_errors, float)).tolist())),
            contact_velocity_error_m_s=self.contact_velocity_error, momentum_error=self.momentum_error,
            angular_momentum_error=self.angular_momentum_error, limit_excess=limit_excess_dict(self.limit_excess, robot),
            guidelines={k: g.to_dict() for k, g in self.guidelines.items()},
            q_final=dict(zip(robot.q_keys, np.asarray(self.qT, float).tolist())),
            v_final=dict(zip(robot.v_keys, np.asarray(self.vT, float).tolist())), nfev=int(self.nfev),
            timings=dict(self.timings), **({"clearance": dict(self.clearance)} if self.get("clearance") else {}))


#: JSON key of each kind of limit in ``limit_excess`` (README "Outputs").
_LIMIT_KEYS = {"joint_angle": "joint_angle_rad", "joint_rate": "joint_rate_rad_s"}


def limit_excess_dict(excess: dict, robot) -> dict:
    """``limit_excess`` as JSON: ``joint_angle_rad`` and ``joint_rate_rad_s`` by joint, ``torque``
    by actuator key (``joint1_Nm``, ``thrust_x_N``), ``ic2_impulse_Nms``."""
    keys = {a.name: a.key for a in robot.actuators}
    out: dict = {}
    for name, value in excess.items():
        kind, _, who = name.partition(":")
        if kind == "torque":
            out.setdefault("torque", {})[keys[who]] = value
        elif kind in _LIMIT_KEYS:
            out.setdefault(_LIMIT_KEYS[kind], {})[who] = value
        else:
            out[f"{kind}_Nms"] = value
    return out


def margins_dict(margins: dict) -> dict:
    """A solve's margins as JSON: ``guidelines`` (fraction of each hard guideline's band held free),
    ``joint_rate`` (fraction of each joint's rate limit), ``joint_angle_rad`` (rad inside the angle
    limits), ``ic2_impulse`` (fraction of the IC2 torque-impulse limit)."""
    out: dict = {}
    for name, value in margins.items():
        kind, _, who = name.partition(":")
        if kind == "joint_rate":
            out.setdefault("joint_rate", {})[who] = value
        elif kind == "joint_angle":
            out.setdefault("joint_angle_rad", {})[who] = value
        elif name == "ic2_impulse":
            out["ic2_impulse"] = value
        elif name == "clearance":
            out["clearance_m"] = value
        else:
            out.setdefault("guidelines", {})[name] = value
    return out


def _unnest(d: dict, table: dict) -> dict:
    """Inverse of :func:`limit_excess_dict` / :func:`margins_dict`: ``{"<kind>:<name>": value}``."""
    out: dict = {}
    for key, value in (d or {}).items():
        if isinstance(value, dict):
            kind = table.get(key, key)
            out.update({(f"{kind}:{k}" if kind else k): v for k, v in value.items()})
        else:
            out[table.get(key, key)] = value
    return out


def limit_excess_from_dict(d: dict, robot) -> dict:
    """Inverse of :func:`limit_excess_dict`."""
    names = {a.key: a.name for a in robot.actuators}
    out = _unnest({k: v for k, v in d.items() if k != "torque"},
                  {"joint_angle_rad": "joint_angle", "joint_rate_rad_s": "joint_rate", "ic2_impulse_Nms": "ic2_impulse"})
    out.update({f"torque:{names[k]}": v for k, v in (d.get("torque") or {}).items()})
    return out


def margins_from_dict(d: dict) -> dict:
    """Inverse of :func:`margins_dict`."""
    return _unnest(d, {"guidelines": "", "joint_rate": "joint_rate", "joint_angle_rad": "joint_angle",
                       "clearance_m": "clearance"})


def verification_from_dict(d: dict) -> dict:
    """Inverse of :func:`verification_dict` (the keys of the ``resimulation`` JSON it wrote)."""
    return dict(verified=bool(d["verified"]), misses=list(d["misses"]), resolves=int(d["resolves"]),
                margins=margins_from_dict(d.get("margins") or {}), intervals=d.get("intervals"),
                offsets=dict(d.get("offsets") or {}),
                rounds=[dict(r, margins=margins_from_dict(r.get("margins") or {})) for r in d.get("rounds") or []])


def resim_from_dict(d: dict, robot) -> ResimResult:
    """A :class:`ResimResult` from its :meth:`~ResimResult.to_dict` form (the trajectory is not saved)."""
    from .guidelines import GuidelineReport  # noqa: PLC0415

    def num(x):
        return math.nan if x is None else float(x)

    return ResimResult(
        status=Status(d["status"]), success=Status(d["status"]) is Status.SUCCESS, message=d["message"], robot=robot,
        settings=dict(d.get("settings") or {}), contact_error=num(d["contact_error_m"]),
        pose_error_deg=num(d["pose_error_deg"]), base_position_error=num(d["base_position_error_m"]),
        velocity_errors=np.array([num(d["final_velocity_error"][k]) for k in robot.v_keys]),
        velocity_error=max((num(x) for x in d["final_velocity_error"].values()), default=math.nan),
        contact_velocity_error=num(d["contact_velocity_error_m_s"]), momentum_error=num(d["momentum_error"]),
        angular_momentum_error=num(d["angular_momentum_error"]),
        limit_excess={k: num(v) for k, v in limit_excess_from_dict(d["limit_excess"], robot).items()},
        guidelines={k: GuidelineReport.from_dict(k, g) for k, g in (d.get("guidelines") or {}).items()},
        qT=np.array([num(d["q_final"][k]) for k in robot.q_keys]),
        vT=np.array([num(d["v_final"][k]) for k in robot.v_keys]), nfev=int(d["nfev"]),
        timings=dict(d.get("timings") or {}), clearance=dict(d["clearance"]) if d.get("clearance") else None)


def verification_dict(verification: dict) -> dict:
    """The verdict of :meth:`~planner.approach.ApproachSolver.solve_verified` as JSON."""
    v = verification
    return dict(verified=bool(v["verified"]), misses=list(v["misses"]), resolves=int(v["resolves"]),
                margins=margins_dict(v["margins"]), intervals=v.get("intervals"),
                offsets=dict(v.get("offsets") or {}),
                rounds=[dict(margins=margins_dict(r["margins"]), misses=r["misses"], ipopt_status=r["ipopt_status"],
                             iterations=r["iterations"], intervals=r.get("intervals")) for r in v.get("rounds", [])])


def _body_momentum_scales(mb: Multibody):
    """Function (q, v) -> (sum_k m_k |v_k|, sum_k |I_k w_k| + m_k |c_k x v_k|): momentum scales."""
    robot, q, v = mb.robot, mb.q, mb.v
    masses = [robot.base.mass] + [l.mass for l in robot.links]
    inertias = [robot.base.inertia] + [l.inertia for l in robot.links]
    lin, ang = 0, 0
    rates = [v[2]]
    for i in range(robot.n):
        rates.append(rates[-1] + v[3 + i])
    for k, c in enumerate(cm_positions(robot, q)):
        vc = ca.jacobian(c, q) @ v
        lin = lin + masses[k] * ca.norm_2(vc)
        ang = ang + ca.fabs(inertias[k] * rates[k]) + masses[k] * ca.fabs(c[0] * vc[1] - c[1] * vc[0])
    return ca.Function("momentum_scales", [q, v], [lin, ang], ["q", "v"], ["linear", "angular"])


def integrate_piecewise(rhs, tk, tau, y, *, method: str, rtol: float, atol: float, dense: int):
    """solve_ivp over the intervals [tk[k], tk[k+1]] with the input ``tau[:, k]`` held on each
    (``rhs(t, y, u)``), restarted at every knot: returns t and Y (the knots' first time and ``dense``
    samples per interval), the final state, the evaluation count, and success with its message (a
    failure stops at the interval that failed)."""
    ts, ys, nfev, ok, msg = [tk[:1]], [y[:, None]], 0, True, "ok"
    for k in range(len(tk) - 1):
        sol = solve_ivp(rhs, (tk[k], tk[k + 1]), y, method=method, rtol=rtol, atol=atol, dense_output=True,
                        args=(tau[:, k],))
        nfev += sol.nfev
        if not sol.success:
            ok, msg = False, f"solve_ivp failed on interval {k}: {sol.message}"
            break
        tt = np.linspace(tk[k], tk[k + 1], dense + 1)[1:]
        ts.append(tt)
        ys.append(sol.sol(tt))
        y = sol.y[:, -1]
    return np.concatenate(ts), np.hstack(ys), y, nfev, ok, msg


def resimulate(mb: Multibody, problem: PlanProblem, plan, *, rtol: float = 1e-10, atol: float = 1e-12,
               method: str = "DOP853", dense: int = 20) -> ResimResult:
    """Integrate the plan's piecewise-constant torques on the explicit forward dynamics.

    Parameters
    ----------
    mb : Multibody
        Of ``problem.robot``.
    plan : ApproachResult
        Gives t (node times, s), tau (n_act x N) and s, the terminal pose and wheel torque.
    rtol, atol : float
        solve_ivp tolerances.
    dense : int
        Points per interval at which the limits are checked.
    """
    t0 = time.perf_counter()
    robot = problem.robot
    nv, n = robot.nv, robot.n
    fd = mb.fd
    w0 = np.zeros((3, n + 1))
    tk = np.asarray(plan.t, dtype=float)
    tau = np.asarray(plan.tau, dtype=float)
    y = np.concatenate([problem.state.q, problem.state.v])

    def rhs(_t, y, u):
        q, v = y[:nv], y[nv:]
        return np.concatenate([v, np.asarray(fd(q, v, u, w0)).ravel()])

    t, Y, y, nfev, ok, msg = integrate_piecewise(rhs, tk, tau, y, method=method, rtol=rtol, atol=atol, dense=dense)
    q, v = Y[:nv], Y[nv:]
    qT, vT = y[:nv], y[nv:]
    s = float(plan.s)
    r_c, J_c, _ = mb.point(n)(qT, [s, 0.0])
    r_c = np.array(r_c).ravel()
    T = float(tk[-1])
    target_T = np.array(problem.target.point_at(T))
    tg = problem.target
    vrel = np.array(J_c @ vT).ravel() - np.array(tg.velocity)
    want = -tg.approach_speed * np.array(tg.normal)

    # Momentum: linear is conserved exactly (no external force); the wheel takes -int tau_w dt of
    # angular momentum, so robot + wheel is conserved. Thrusters change the linear momentum by
    # int F dt (exactly, F piecewise constant); their angular momentum is not checked (NaN).
    mom = mb.momentum.map(t.size)
    p, L = (np.array(z) for z in mom(q, v))
    idx = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, tau.shape[1] - 1)

    def integral(u):  # exact integral of a piecewise-constant input from 0 to each t
        cum = np.concatenate([[0.0], np.cumsum(u * np.diff(tk))])
        return cum[idx] + u[idx] * (t - tk[idx])

    wheel = np.zeros_like(t)
    if robot.base.actuation == "reaction_wheel":
        wheel = -integral(tau[robot.actuated.index(2)])
    elif robot.base.actuation == "thrusters":
        p = p - np.vstack([integral(tau[0]), integral(tau[1])])
    Ltot = L.ravel() + wheel
    sc_lin, sc_ang = (np.array(z).ravel() for z in _body_momentum_scales(mb).map(t.size)(q, v))
    lin_scale = max(float(np.max(sc_lin)), 1e-300)
    ang_scale = max(float(np.max(sc_ang)), 1e-300)
    p_err = float(np.max(np.linalg.norm(p - p[:, :1], axis=0))) / lin_scale
    L_err = float(np.max(np.abs(Ltot - Ltot[0]))) / ang_scale
    if robot.base.actuation == "thrusters":
        L_err = float("nan")

    excess = {}
    for i, (link, joint) in enumerate(zip(robot.links, robot.joint_names)):
        qa = q[3 + i]
        excess[f"joint_angle:{joint}"] = float(max(np.max(qa - link.q_max), np.max(link.q_min - qa)))
        excess[f"joint_rate:{joint}"] = float(np.max(np.abs(v[3 + i])) - link.rate_limit)
    for j, act in enumerate(robot.actuators):
        excess[f"torque:{act.name}"] = float(np.max(np.abs(tau[j])) - act.limit)

    qplan = np.asarray(plan.q)[:, -1]
    ev = _gl.evaluate(problem, qT, s, mb)
    gl, terms = ev.reports, ev.terms
    if problem.impact_mode.is_ic2 and terms is not None:
        # IC2's torque impulses at the re-simulated contact against stage 1's (peak-corrected) bound
        lim_ic2 = problem.ic2_impulse_limit
        excess["ic2_impulse"] = float(np.max(np.abs(np.asarray(terms["dtau"], float)))) - lim_ic2
    tau_rows = tau[:, idx].T
    clearance = None
    if problem.collision is not None:
        clearance = problem.collision.report_after(robot, t, q, problem.target,
                                                   (1.0 - problem.clearance_window()) * T,
                                                   exempt_links=problem.clearance_links())
    return ResimResult(
        clearance=clearance,
        status=Status.SUCCESS if ok else Status.FAILED, trajectory=TimeSeries.of(robot, t, q.T, v.T, tau=tau_rows),
        success=ok, message=msg, t=t, q=q, v=v, qT=qT, vT=vT, contact_point=r_c, target_point_T=target_T,
        contact_error=float(np.linalg.norm(r_c - target_T)),
        plan_contact_error=float(np.linalg.norm(r_c - np.asarray(plan.contact_point))),
        pose_error_deg=float(np.max(np.abs(np.degrees(qT[2:] - qplan[2:])))),
        base_position_error=float(np.linalg.norm(qT[:2] - qplan[:2])),
        velocity_error=float(np.max(np.abs(vT - np.asarray(plan.v)[:, -1]))),
        velocity_errors=vT - np.asarray(plan.v)[:, -1],
        contact_velocity=vrel, contact_velocity_error=float(np.linalg.norm(vrel - want)),
        momentum_error=p_err, angular_momentum_error=L_err, momentum_scales=(lin_scale, ang_scale),
        limit_excess=excess, guidelines=gl, nfev=nfev, robot=robot, timings={"simulate_s": time.perf_counter() - t0},
        contact_velocity_target=want, T=T, settings=dict(method=method, rtol=rtol, atol=atol))


#: What the re-simulated final state must meet besides the hard guidelines (their own tolerances):
#: the contact point within this distance of the target point (m), the contact velocity within
#: this fraction of the approach speed of -approach_speed * normal, the pose within this angle of
#: the planned terminal pose (deg), the joint angle and rate limits and the torque limits within
#: this excess (SI: rad, rad/s, N m or N).
CONTACT_TOLERANCE = 1e-3
CONTACT_VELOCITY_TOLERANCE = 1e-2
POSE_TOLERANCE_DEG = 0.1
LIMIT_TOLERANCE = 1e-6
#: The re-simulated clearance may fall this far below the required one (m).
CLEARANCE_TOLERANCE = 1e-6


def check(problem: PlanProblem, sim: ResimResult) -> list[dict]:
    """What the re-simulation ``sim`` of a plan misses; an empty list when the plan is verified.

    Every hard (non-design) guideline of ``problem`` at the re-simulated contact state within its
    tolerance, the contact point within :data:`CONTACT_TOLERANCE` of the target, the contact
    velocity within :data:`CONTACT_VELOCITY_TOLERANCE` x approach_speed of its prescribed value,
    the pose within :data:`POSE_TOLERANCE_DEG` of the planned one, every limit within
    :data:`LIMIT_TOLERANCE`, the clearance (with a ``collision:`` section) on the dense grid
    within :data:`CLEARANCE_TOLERANCE` of the required one.

    Returns
    -------
    list of dict
        One per miss: ``kind`` (guideline, contact, pose, limit, clearance (``name`` the pair, ``t_s``
        where it is least), integration), ``name``, ``amount``
        (by how much the tolerance is missed, in ``unit``), ``unit``, ``tolerance`` and, for
        guidelines, ``residual`` (re-simulated values) and ``bound``.
    """
    if not sim.success:
        return [dict(kind="integration", name="solve_ivp", amount=math.nan, unit="-", tolerance=0.0,
                     message=sim.message)]
    out = []
    units = {f"torque:{a.name}": "N" if a.unit == "N" else "N m" for a in problem.robot.actuators}
    for name, rep in sim.guidelines.items():
        if rep.hard and rep.kind != "design" and not rep.met:
            out.append(dict(kind="guideline", name=name, amount=rep.violation, unit=rep.unit, tolerance=rep.tolerance,
                            residual=list(rep.residual), bound=list(rep.bound)))
    if not sim.contact_error <= CONTACT_TOLERANCE:
        out.append(dict(kind="contact", name="contact_position", amount=sim.contact_error - CONTACT_TOLERANCE,
                        unit="m", tolerance=CONTACT_TOLERANCE, residual=[sim.contact_error]))
    v_tol = CONTACT_VELOCITY_TOLERANCE * problem.target.approach_speed
    if not sim.contact_velocity_error <= v_tol:
        out.append(dict(kind="contact", name="contact_velocity", amount=sim.contact_velocity_error - v_tol,
                        unit="m/s", tolerance=v_tol, residual=[sim.contact_velocity_error]))
    if not sim.pose_error_deg <= POSE_TOLERANCE_DEG:
        out.append(dict(kind="pose", name="terminal_pose", amount=sim.pose_error_deg - POSE_TOLERANCE_DEG,
                        unit="deg", tolerance=POSE_TOLERANCE_DEG, residual=[sim.pose_error_deg]))
    for name, e in sim.limit_excess.items():
        if not e <= LIMIT_TOLERANCE:
            kind = name.partition(":")[0]
            unit = {"joint_angle": "rad", "joint_rate": "rad/s", "ic2_impulse": "N m s"}.get(kind, units.get(name, "N m"))
            out.append(dict(kind="limit", name=name, amount=e - LIMIT_TOLERANCE, unit=unit, tolerance=LIMIT_TOLERANCE,
                            residual=[e]))
    c = sim.get("clearance")
    if c and not c["min_clearance_m"] >= c["required_m"] - CLEARANCE_TOLERANCE:
        out.append(dict(kind="clearance", name=c["pair"], amount=c["required_m"] - c["min_clearance_m"], unit="m",
                        tolerance=CLEARANCE_TOLERANCE, residual=[c["min_clearance_m"]], t_s=c["t_s"]))
    return out


def describe(miss: dict) -> str:
    """One phrase for one entry of :func:`check`."""
    k, name, amt, unit = miss["kind"], miss["name"], miss["amount"], miss["unit"]
    if k == "guideline":
        res = ", ".join(f"{x:.4g}" for x in miss["residual"])
        return (f"hard guideline {name} misses its tolerance {miss['tolerance']:.4g} by {amt:.3g} {unit} "
                f"(re-simulated residual [{res}]{', bound ' + str(miss['bound']) if miss.get('bound') else ''})")
    if k == "integration":
        return f"the re-simulation failed ({miss.get('message')})"
    if k == "contact" and name == "contact_velocity":
        return (f"the re-simulated contact velocity is {miss['residual'][0]:.3g} m/s off -approach_speed x normal "
                f"(> {miss['tolerance']:.3g} m/s)")
    if k == "contact":
        return f"the re-simulated contact point misses the target by {miss['residual'][0]:.3g} m (> {CONTACT_TOLERANCE:g} m)"
    if k == "pose":
        return (f"the re-simulated pose is {miss['residual'][0]:.3g} deg from the planned one "
                f"(> {POSE_TOLERANCE_DEG:g} deg)")
    if k == "clearance":
        return (f"the clearance of {name} is {miss['residual'][0]:.4g} m at t = {miss['t_s']:.4g} s in the "
                f"re-simulation: {amt:.3g} m below the required {miss['residual'][0] + amt:.4g} m")
    if name == "ic2_impulse":
        return (f"the IC2 torque impulse at the re-simulated contact exceeds its limit by "
                f"{miss['residual'][0]:.3g} {unit} (its pulse would saturate the joint torques)")
    return f"limit {name} exceeded by {miss['residual'][0]:.3g} {unit} in the re-simulation"
