"""Independent re-simulation of a planned spatial approach (the spatial twin of planner/resim.py).

The spatial approach OCP (planner/spatial_approach.py) imposes the dynamics in implicit form (the
RNEA residual at collocation stages) and the base kinematics by collocation with node
renormalisation. Here the planned piecewise-constant torques drive the EXPLICIT forward dynamics
(``SpatialMultibody.fd``: articulated bodies, a different algorithm from the RNEA the plan used)
and the exact configuration rate ``dq/dt = qdot(q, v)``, integrated by scipy's ``solve_ivp``
(DOP853, rtol 1e-10, atol 1e-12) interval by interval from the initial state (never from the plan's
nodes). The state also carries the momentum the actuators exchange with the outside: the wheels'
angular momentum (their torque, base axes, reacts on the wheel: dh_w/dt = -R_b tau_w) and the
thrusters' impulse (dP/dt = R_b F, dL/dt = r_b x R_b F + R_b tau_t about the inertial origin), so
that robot + wheels - thruster impulse is constant for every base.

Checks (:func:`check`), each on the simulated trajectory alone: the contact point at T within
:data:`CONTACT_TOLERANCE` of the target point at T; the contact velocity within
:data:`CONTACT_VELOCITY_TOLERANCE` x approach_speed of ``-approach_speed * normal``; every joint
and the base attitude within the pose tolerance + :data:`POSE_TOLERANCE_DEG` of the impact pose;
linear and angular momentum conservation within :data:`MOMENTUM_TOLERANCE` (relative to the
largest sum of the bodies' momenta on the trajectory); joint angle and rate limits on a dense grid
and the torques of the plan within :data:`LIMIT_TOLERANCE`; and, with a collision model, the
clearance on the dense grid at least :data:`CLEARANCE_FRACTION` of the required one (the OCP imposes
it at the nodes).
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np
from scipy.optimize import OptimizeResult

from dynamics.spatial import dynamics as _sdy
from dynamics.spatial.multibody import parametric
from dynamics.store import STORE

from .resim import integrate_piecewise

CONTACT_TOLERANCE = 1e-3
CONTACT_VELOCITY_TOLERANCE = 1e-2
POSE_TOLERANCE_DEG = 0.1
MOMENTUM_TOLERANCE = 1e-7
LIMIT_TOLERANCE = 1e-6
CLEARANCE_FRACTION = 0.5


class SpatialResimResult(OptimizeResult):
    """Re-simulation of a spatial approach (scipy OptimizeResult).

    Keys: success, message, t (dense grid, s), q (nq x len(t)), v, qT, vT, contact_point_m,
    contact_error_m, contact_velocity_error_m_s, pose_error_rad (largest joint deviation from the
    pose), attitude_error_rad (angle between the simulated and the pose's base attitude),
    momentum_error, angular_momentum_error (relative), momentum_scales, quaternion_norm_error,
    limit_excess {name: largest excess, SI; <= 0 when respected}, clearance (collision report on the
    dense grid, or None), nfev, timings, settings.
    """


def _scales_fn(robot):
    """(q, v, theta) -> (sum_k m_k |v_ck|, sum_k |R_k I_k w_k| + m_k |c_k x v_ck|): momentum scales."""
    def build():
        pmb = parametric(robot)
        m = pmb.model
        q, v = pmb.q, pmb.v
        kin = _sdy.Kinematics(m, q)
        lin, ang = 0, 0
        for k, (I, vb) in enumerate(zip(_sdy.inertias(m), _sdy.body_velocities(m, kin, v))):
            R, _ = kin.world[k]
            w = vb[3:6]
            vc = R @ (vb[0:3] + ca.cross(w, I.c))
            c = kin.cm(k, I)
            lin = lin + I.m * ca.norm_2(vc)
            ang = ang + ca.norm_2(R @ (I.Ic @ w)) + I.m * ca.norm_2(ca.cross(c, vc))
        return ca.Function("momentum_scales", [q, v, pmb.theta], [lin, ang], ["q", "v", "theta"], ["linear", "angular"])
    return STORE.get("spatial_momentum_scales", robot.structure_key(), build)


def resimulate(problem, plan, *, rtol: float = 1e-10, atol: float = 1e-12, method: str = "DOP853",
               dense: int = 10) -> SpatialResimResult:
    """Integrate the plan's piecewise-constant torques (``plan.t``, ``plan.tau``) from the initial state."""
    t0 = time.perf_counter()
    robot = problem.robot
    nq, nv, n = robot.nq, robot.nv, robot.n
    pmb = parametric(robot)
    theta = np.asarray(robot.parameter_values())
    fd, qdot = pmb.fd, pmb.qdot
    w0 = np.zeros((6, n + 1))
    acts = robot.actuators
    wheel_rows = [j for j, a in enumerate(acts) if a.name.startswith("wheel_")]
    force_rows = [j for j, a in enumerate(acts) if a.name.startswith("thrust_") and "torque" not in a.name]
    ttorque_rows = [j for j, a in enumerate(acts) if a.name.startswith("thrust_torque_")]
    tk = np.asarray(plan.t, float)
    tau = np.asarray(plan.tau, float)

    def rhs(_t, y, u):
        q, v = y[:nq], y[nq:nq + nv]
        R = _rot(q[3:7])
        dy = np.zeros_like(y)
        dy[:nq] = np.asarray(qdot(q, v, theta)).ravel()
        dy[nq:nq + nv] = np.asarray(fd(q, v, u, w0, theta)).ravel()
        o = nq + nv
        if wheel_rows:
            dy[o:o + 3] = -R @ u[wheel_rows]
        if force_rows:
            F = R @ u[force_rows]
            dy[o + 3:o + 6] = F
            dy[o + 6:o + 9] = np.cross(q[0:3], F) + R @ u[ttorque_rows]
        return dy

    y = np.concatenate([problem.q0, problem.v0, np.zeros(9)])
    t, Y, y, nfev, ok, msg = integrate_piecewise(rhs, tk, tau, y, method=method, rtol=rtol, atol=atol, dense=dense)
    q, v, ext = Y[:nq], Y[nq:nq + nv], Y[nq + nv:]
    qT, vT = y[:nq], y[nq:nq + nv]
    # contact at T (the plan's s)
    from .spatial_approach import Formulation  # noqa: PLC0415

    seg = robot.links[-1].contact_segment
    cp = STORE.get("spatial_contact_point", robot.structure_key(),
                   lambda: Formulation(problem).contact_point_function())
    r_c, v_c = cp(qT, vT, plan.contact_s_m, problem.target.normal, list(seg[0]) + list(seg[1]),
                  robot.links[-1].contact_radius, theta)
    r_c, v_c = np.array(r_c).ravel(), np.array(v_c).ravel()
    T = float(tk[-1])
    tg = problem.target
    want = np.asarray(tg.velocity) - tg.approach_speed * np.asarray(tg.normal)
    # momentum: robot + wheels - thruster impulse is constant
    mom = pmb.momentum.map(t.size)
    p, L = (np.array(z) for z in mom(q, v, theta))
    p_tot = p - ext[3:6]
    L_tot = L + ext[0:3] - ext[6:9]
    sl, sa = (np.array(z).ravel() for z in _scales_fn(robot).map(t.size)(q, v, theta))
    lin_scale, ang_scale = max(float(np.max(sl)), 1e-300), max(float(np.max(sa)), 1e-300)
    p_err = float(np.max(np.linalg.norm(p_tot - p_tot[:, :1], axis=0))) / lin_scale
    L_err = float(np.max(np.linalg.norm(L_tot - L_tot[:, :1], axis=0))) / ang_scale
    excess = {}
    for i, link in enumerate(robot.links):
        qa = q[7 + i]
        excess[f"joint_angle:{link.joint}"] = float(max(np.max(qa - link.q_max), np.max(link.q_min - qa)))
        if math.isfinite(link.rate_limit):
            excess[f"joint_rate:{link.joint}"] = float(np.max(np.abs(v[6 + i])) - link.rate_limit)
    for j, a in enumerate(acts):
        if math.isfinite(a.limit):
            excess[f"torque:{a.name}"] = float(np.max(np.abs(tau[j])) - a.limit)
    pose = np.asarray(problem.pose, float)
    e_att = _quat_angle(pose[3:7], qT[3:7])
    clearance = None
    if problem.collision is not None:
        clearance = problem.collision.report(robot, t, q, problem)
    return SpatialResimResult(
        success=ok, message=msg, t=t, q=q, v=v, qT=qT, vT=vT, contact_point_m=r_c, target_point_m=tg.point_at(T),
        contact_error_m=float(np.linalg.norm(r_c - tg.point_at(T))), contact_velocity_m_s=v_c - np.asarray(tg.velocity),
        contact_velocity_error_m_s=float(np.linalg.norm(v_c - want)),
        pose_error_rad=float(np.max(np.abs(qT[7:] - pose[7:]))), attitude_error_rad=e_att,
        momentum_error=p_err, angular_momentum_error=L_err, momentum_scales=(lin_scale, ang_scale),
        quaternion_norm_error=float(np.max(np.abs(np.linalg.norm(q[3:7], axis=0) - 1.0))),
        limit_excess=excess, clearance=clearance, nfev=nfev, timings={"simulate_s": time.perf_counter() - t0},
        settings=dict(method=method, rtol=rtol, atol=atol))


def _rot(quat):
    x, y, z, w = np.asarray(quat, float) / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _quat_angle(p, q) -> float:
    """Rotation angle between the attitudes of two quaternions, rad."""
    p, q = np.asarray(p, float) / np.linalg.norm(p), np.asarray(q, float) / np.linalg.norm(q)
    return float(2.0 * math.acos(min(1.0, abs(float(np.dot(p, q))))))


def check(problem, plan, sim: SpatialResimResult) -> list[dict]:
    """What the re-simulation contradicts; an empty list when the plan is verified."""
    if not sim.success:
        return [dict(kind="integration", name="solve_ivp", amount=math.nan, unit="-", message=sim.message)]
    out = []

    def miss(kind, name, value, tol, unit):
        if not value <= tol:
            out.append(dict(kind=kind, name=name, amount=value - tol, value=value, tolerance=tol, unit=unit))

    miss("contact", "contact_position", sim.contact_error_m, CONTACT_TOLERANCE, "m")
    miss("contact", "contact_velocity", sim.contact_velocity_error_m_s,
         CONTACT_VELOCITY_TOLERANCE * problem.target.approach_speed, "m/s")
    pose_tol = problem.pose_tolerance + math.radians(POSE_TOLERANCE_DEG)
    miss("pose", "joints", sim.pose_error_rad, pose_tol, "rad")
    miss("pose", "attitude", sim.attitude_error_rad, 2.0 * pose_tol, "rad")
    miss("momentum", "linear", sim.momentum_error, MOMENTUM_TOLERANCE, "-")
    miss("momentum", "angular", sim.angular_momentum_error, MOMENTUM_TOLERANCE, "-")
    for name, e in sim.limit_excess.items():
        miss("limit", name, e, LIMIT_TOLERANCE, "SI")
    if sim.clearance is not None and problem.collision is not None:
        need = CLEARANCE_FRACTION * problem.collision.clearance
        miss("clearance", sim.clearance["pair"], need - sim.clearance["min_clearance_m"], 0.0, "m")
    return out


def describe(m: dict) -> str:
    """One phrase for one entry of :func:`check`."""
    if m["kind"] == "integration":
        return f"the re-simulation failed ({m.get('message')})"
    if m["kind"] == "clearance":
        return f"the clearance of {m['name']} falls {m['amount']:.3g} m below half the required one between the nodes"
    return (f"{m['kind']} {m['name']} is {m['value']:.4g} {m['unit']} (tolerance {m['tolerance']:.4g} {m['unit']})")
