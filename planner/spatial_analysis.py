"""One impulsive impact on a spatial robot, analysed exactly (``preimpact analyze`` on ``kind: spatial``).

The spatial twin of :mod:`planner.analysis`, with its readers (``state:``, ``impact:``,
``joints``, the base actuators' impulses, the command-line overrides) and its output keys where the
quantity is the same: :func:`spatial_impact_input` validates the sections into a
:class:`SpatialImpactInput`; :func:`evaluate_spatial` evaluates the exact 3-D impulse model
(:meth:`dynamics.spatial.SpatialMultibody.impact`, IC2 by
:meth:`~dynamics.spatial.SpatialMultibody.ic2` or :meth:`~dynamics.spatial.SpatialMultibody.ic2_ls`)
and returns a :class:`SpatialAnalysisResult`. Use :func:`planner.analysis.analyze`, which
dispatches here for a spatial robot.

Spatial specifics of ``impact:`` (README "Spatial analysis walk-through"): ``point: best``
(the point of the last link's contact capsule with the least reaction ratio), ``point: cop``
(the link's CoP point, l_s = 0), ``direction: s`` (the link's CoP impulse direction),
``joints: ls`` with ``regularization`` (mu, 1/m^2, default 1e-2), ``torque_impulse_Nms``
(``wheel_x..z`` or ``thrust_torque_x..z``) and ``force_impulse_Ns`` (``thrust_x..z``), base axes. No
``angle_deg``. ``analysis:`` key: ``grid`` ([n_along, n_around] of the reaction-ratio map
and of the ``best`` search; default [41, 24]).

The reaction ratio of an impact is max_i |F_i| / |P| over the joints (Omega~ of the
worst joint, ``omega_tilde_max``; F_i the reaction impulse force at joint i).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import OptimizeResult

from dynamics.errors import ConfigError
from dynamics.spatial import SpatialRobot, parametric
from dynamics.spatial.cop import eq35_printed_l_n, link_cop
from dynamics.store import STORE

from .analysis import (actuator_entries, base_impulse, finite_or_none, joint_modes, named, read_common, read_grid,
                       sections)
from .config import ProblemFile
from .vocabulary import Status, header

DEFAULT_GRID = (41, 24)
DEFAULT_MU = 1e-2
MAX_GRID = 201
"""Bound of each grid dimension (the map is one mapped call over n_along x n_around points)."""


@dataclass(frozen=True)
class SpatialImpactInput:
    """A validated spatial impact, SI units."""

    q: tuple[float, ...]
    """[r_b (3), quaternion x y z w (4), q_1..q_n] (m, rad)."""
    v: tuple[float, ...]
    """[v_b (3, base axes), omega_b (3, base axes), dq_1..dq_n] (m/s, rad/s)."""
    link: int
    """Impacted link, 1..n."""
    point_kind: str
    """How the point was given: ``tip``, ``cop``, ``best`` or ``local`` ([x, y, z])."""
    point: tuple[float, float, float] | None
    """Impact point, link frame, m (None for ``best``: found by :func:`evaluate_spatial`)."""
    direction: tuple[float, float, float]
    """Unit impulse direction, inertial."""
    magnitude: float
    """Impulse magnitude, N s."""
    joints: str | tuple[str, ...]
    """``ic2``, ``ls`` or one mode per joint (free, locked, actuated)."""
    dtau: tuple[float, ...]
    """Actuator impulses in ``robot.actuators`` order (N m s; N s for thruster forces)."""
    mu: float = DEFAULT_MU
    """Regularisation of ``joints: ls``, 1/m^2."""
    duration: float = math.nan
    """Impact duration, s (NaN: not given): reports mean force and torques."""
    grid: tuple[int, int] = DEFAULT_GRID
    """Map / best-point grid: stations along the contact segment x angles around it."""
    source: str = "<input>"

    @property
    def impulse(self) -> np.ndarray:
        return self.magnitude * np.asarray(self.direction)


# --------------------------------------------------------------------------- parsing
def spatial_impact_input(pf: ProblemFile, overrides: dict | None = None) -> SpatialImpactInput:
    """Validate a spatial problem file's ``state:``, ``impact:`` and ``analysis:`` sections with
    ``overrides`` applied (:func:`planner.analysis.sections`; ``angle_deg`` and ``omega_bound``
    are planar only and raise).

    Raises
    ------
    ConfigError
        Naming the file (or the command line), the key (or option), what was expected and what arrived.
    """
    robot: SpatialRobot = pf.robot
    n = robot.n
    state_node, sec, ana = sections(pf, overrides)
    sec.reject("angle_deg", "for a spatial robot (give direction: [dx, dy, dz] or s)")
    # direction: s is this command's own word: read it here, the block reads a vector
    dn = sec.optional("direction")
    along_s = dn is not None and dn.value == "s"
    if along_s:
        sec.withdraw("direction")
    state, imp, k = read_common(state_node, sec, robot)
    link = robot.links[k - 1]
    cop = link_cop(link)
    pn = sec.child("point")
    spec = imp.point
    if spec.kind == "tip":
        point = tuple(link.contact_segment[1])
    elif spec.kind == "cop":
        if cop.rho == 0.0:
            raise pn.error(f"tip, best or a point: link {k} ({link.name}) has no CoP (its CM lies on its "
                           "joint axis)")
        point = cop.point
    elif spec.kind == "best":
        if k != n:
            raise pn.error(f"tip, cop or a point for link {k} (best searches the last link, {n})")
        point = None
    elif spec.kind == "local":
        point = spec.value
    else:
        raise pn.error("tip, cop, best, or [x, y, z] in the link frame (m)")

    R_all = parametric(robot).fk(q=state.q, theta=robot.parameter_values())["R"]
    R_k = np.asarray(R_all)[:, 3 * k:3 * k + 3]
    axes_node = sec.optional("direction_axes")
    if along_s:
        if cop.rho == 0.0:
            raise dn.error(f"a direction [dx, dy, dz]: link {k} ({link.name}) has no CoP direction s (its CM "
                           "lies on its joint axis)")
        if axes_node is not None:
            raise axes_node.error("no direction_axes with direction: s (s is the link's own direction)")
        u = R_k @ np.asarray(cop.direction)
    elif imp.direction is None:
        raise ConfigError(sec.source, f"{sec.key}.direction", "a direction [dx, dy, dz] or s",
                          raw="expected a direction [dx, dy, dz] or s, got nothing (missing required key)")
    else:
        d = np.asarray(imp.direction)
        u = R_k @ d if imp.direction_axes == "link" else d

    joints, joint_dtau = joint_modes(sec.child("joints", "free"), robot, k)
    mu_node = sec.optional("regularization")
    mu = DEFAULT_MU
    if mu_node is not None:
        if joints != "ls":
            raise mu_node.error("no regularization unless joints: ls")
        mu = mu_node.number("weight", unit="1/m^2", positive=True)
    base_dtau = base_impulse(sec, robot, joints)
    grid = DEFAULT_GRID
    if ana is not None:
        grid = read_grid(ana.optional("grid"), DEFAULT_GRID, (3, 1), MAX_GRID,
                         f"[n_along, n_around]: two integers, n_along in 3..{MAX_GRID}, n_around in 1..{MAX_GRID}")
        ana.done()
    sec.done()
    state_node.done()
    return SpatialImpactInput(q=state.q, v=state.v, link=k, point_kind=spec.kind,
                              point=None if point is None else tuple(float(x) for x in point),
                              direction=tuple(float(x) for x in u), magnitude=imp.impulse, joints=joints,
                              dtau=base_dtau + joint_dtau, mu=mu,
                              duration=imp.duration if imp.duration is not None else math.nan, grid=grid,
                              source=str(pf.path))


# --------------------------------------------------------------------------- evaluation
def _capsule_points(link, grid) -> np.ndarray:
    """3 x (n_along n_around) points on the contact capsule's surface (its segment when radius 0)."""
    a, b = (np.asarray(x, float) for x in link.contact_segment)
    n_u, n_w = grid
    r = link.contact_radius
    axis = b - a
    e1, e2 = _ring_axes(axis)
    us = np.linspace(0.0, 1.0, n_u)
    ws = np.linspace(0.0, 2 * math.pi, n_w, endpoint=False) if r > 0 else np.zeros(1)
    pts = [a + u * axis + r * (math.cos(w) * e1 + math.sin(w) * e2) for w in ws for u in us]
    return np.array(pts).T


def _polish(f, link, inp: SpatialImpactInput, theta, pts, j: int, r0: float):
    """Refine the grid's least-ratio point on the capsule surface (bounded Nelder-Mead over the
    station and the angle; a bounded scalar search along a plain segment), never worse than the grid."""
    from scipy.optimize import minimize, minimize_scalar  # noqa: PLC0415

    n_u, n_w = inp.grid
    a, b = (np.asarray(x, float) for x in link.contact_segment)
    P = inp.impulse

    def ratio(x) -> float:
        u, w = float(np.clip(x[0], 0, 1)), float(x[1]) if len(x) > 1 else 0.0
        p = _capsule_point(a, b, link.contact_radius, u, w)
        return float(f(inp.q, inp.v, p, P, inp.dtau, inp.mu, theta)[-1])

    u0, w0 = (j % n_u) / (n_u - 1), 2 * math.pi * (j // n_u) / n_w
    if link.contact_radius > 0:
        res = minimize(ratio, [u0, w0], method="Nelder-Mead", bounds=[(0, 1), (w0 - math.pi, w0 + math.pi)],
                       options={"xatol": 1e-7, "fatol": 1e-12, "maxfev": 400})
        x, r = res.x, float(res.fun)
    else:
        h = 1.0 / (n_u - 1)
        res = minimize_scalar(lambda u: ratio([u]), bounds=(max(0.0, u0 - h), min(1.0, u0 + h)), method="bounded",
                              options={"xatol": 1e-9})
        x, r = [res.x, 0.0], float(res.fun)
    if not r < r0:
        return pts[:, j], float(r0)
    return _capsule_point(a, b, link.contact_radius, float(np.clip(x[0], 0, 1)), float(x[1])), r


def _capsule_point(a, b, radius, u, w) -> np.ndarray:
    e1, e2 = _ring_axes(b - a)
    return a + u * (b - a) + radius * (math.cos(w) * e1 + math.sin(w) * e2)


def _ring_axes(axis):
    e1 = np.cross(axis, [1.0, 0.0, 0.0])
    if np.linalg.norm(e1) < 1e-9 * np.linalg.norm(axis):
        e1 = np.cross(axis, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis / np.linalg.norm(axis), e1)


def _response(robot: SpatialRobot, k: int, joints) -> ca.Function:
    """(q, v, p, P, dtau, mu, theta) -> impact outputs + dtau_applied + ratio, for the mode ``joints``:
    built once per structure, link and mode (:data:`dynamics.store.STORE`); the robot's numbers
    are the ``theta`` input."""
    key = (robot.structure_key(), k, joints)
    return STORE.get("spatial_analysis", key, lambda: _build_response(robot, k, joints))


def _build_response(robot: SpatialRobot, k: int, joints) -> ca.Function:
    mb, n = parametric(robot), robot.n
    q, v = ca.MX.sym("q", robot.nq), ca.MX.sym("v", robot.nv)
    p, P = ca.MX.sym("p", 3), ca.MX.sym("P", 3)
    dtau, mu = ca.MX.sym("dtau", len(robot.actuated)), ca.MX.sym("mu")
    th = ca.MX.sym("theta", len(robot.parameter_values()))
    names = list(mb.impact(k, "free").name_out())
    if joints == "ls":
        out = mb.ic2_ls(k)(q=q, v=v, p=p, P=P, mu=mu, theta=th)
        applied = out["dtau"]
    else:
        if joints == "ic2":
            applied = dtau + mb.ic2(q=q, p=p, P=P, theta=th)["dtau"]
            modes = ("actuated",) * n
        else:
            modes = joints
            applied = dtau
        out = mb.impact(k, modes)(q=q, v=v, p=p, P=P, dtau=applied, theta=th)
        mask = [1.0 if d < 6 or modes[d - 6] == "actuated" else 0.0 for d in robot.actuated]
        applied = ca.DM(mask) * applied
    F = out["N"]
    ratio = ca.mmax(ca.sqrt(ca.sum1(F * F))) / ca.norm_2(P)
    return ca.Function("spatial_analysis", [q, v, p, P, dtau, mu, th], [out[nm] for nm in names] + [applied, ratio],
                       ["q", "v", "p", "P", "dtau", "mu", "theta"], names + ["dtau_applied", "ratio"])


class SpatialAnalysisResult(OptimizeResult):
    """The exact impulsive response of one spatial impact (SI units; README "Spatial robots").

    Attributes
    ----------
    status : Status
        ``success`` (bad input raises instead).
    message : str
    timings : dict
        ``read_s``, ``evaluate_s`` (the impact, the ratio map and its polish), s.
    robot : SpatialRobot
    input : SpatialImpactInput
    point_local, point : ndarray (3,)
        Impact point in the link frame and inertial, m.
    impulse : ndarray (3,)
        Impulse on the robot, inertial, N s.
    modes : tuple of str
    dv : ndarray (nv,)
        Velocity jump: base origin velocity and angular velocity (base axes), joint rates.
    dv_base_world : ndarray (6,)
        Base origin velocity jump and angular velocity jump, inertial axes.
    N, N_local : ndarray (3, n)
        Reaction impulse force at each joint, inertial and in joint axes, N s.
    T, T_local : ndarray (3, n)
        Reaction moment impulse about each joint origin, inertial and in joint axes, N m s.
    axial, bearing : ndarray (n,)
        Axial moment impulse per joint (motor, brake, 0 if free) and |moment impulse normal to the
        axis| (carried by the bearing), N m s.
    omega : ndarray (n,)
        |F_i| / |P| per joint.
    lam : ndarray (n,)
        Brake impulses, N m s.
    dtau : ndarray
        Actuator impulses applied, ``robot.actuators`` order.
    kinetic_energy_before, kinetic_energy_after : float
        J.
    dp, dL : ndarray (3,)
        Momentum jumps (L about the inertial origin), N s and N m s.
    grid_points : ndarray (3, m)
        Points of the last link's contact capsule (link frame) of the ratio map.
    grid_ratio : ndarray (m,)
        Reaction ratio at each grid point (same impulse direction and mode).
    best_point : ndarray (3,)
        Least-ratio point, link frame (last link), and ``best_ratio`` its ratio.
    pose : dict
        fk outputs at q (origins, tool, axes, R), for the plot.
    files : tuple of str
    """

    @property
    def impulse_norm(self) -> float:
        return float(np.linalg.norm(self.impulse))

    @property
    def ratio(self) -> float:
        return float(self.omega.max())

    def cop_rows(self) -> dict:
        """Per link name: its 3-D CoP (``dynamics.spatial.cop``)."""
        out = {}
        for link in self.robot.links:
            c = link_cop(link)
            out[link.name] = {"rho_m": c.rho, "r_t_m": c.r_t, "i_st_kgm2": finite_or_none(c.I_st),
                              "exists": c.exists, "l_n_m": finite_or_none(c.l_n),
                              "l_n_eq35_printed_m": finite_or_none(eq35_printed_l_n(link)),
                              "l_t_m": finite_or_none(c.l_t),
                              "point_local_m": [finite_or_none(x) for x in c.point],
                              "direction_local": list(c.direction)}
        return out

    def to_dict(self) -> dict:
        """The JSON of ``preimpact analyze --json`` (README "Outputs / analyze"; the planar keys
        where the quantity is the same)."""
        r, inp = self.robot, self.input
        joints = r.joint_names
        word = inp.joints if isinstance(inp.joints, str) else None
        return {
            **header("analysis"), "status": Status(self.status).value, "message": self.message,
            "timings": dict(self.timings), "file": inp.source, "robot": r.name, "robot_kind": "spatial",
            "q": named(r.q_keys, inp.q), "v": named(r.v_keys, inp.v),
            "impact": {"link": r.link_names[inp.link - 1], "point": inp.point_kind,
                       "point_local_m": self.point_local.tolist(), "point_m": self.point.tolist(),
                       "direction": (self.impulse / self.impulse_norm).tolist(), "impulse_Ns": self.impulse_norm,
                       "impulse_vector_Ns": self.impulse.tolist(), "duration_s": finite_or_none(inp.duration)},
            "joint_modes": named(joints, [word or m for m in self.modes]),
            "omega_tilde": named(joints, self.omega.tolist()),
            "omega_tilde_max": self.ratio,
            "reaction_impulse_Ns": named(joints, self.N.T.tolist()),
            "reaction_impulse_local_Ns": named(joints, self.N_local.T.tolist()),
            "moment_impulse_Nms": named(joints, self.T.T.tolist()),
            "moment_impulse_local_Nms": named(joints, self.T_local.T.tolist()),
            "axial_moment_impulse_Nms": named(joints, self.axial.tolist()),
            "bearing_moment_impulse_Nms": named(joints, self.bearing.tolist()),
            "brake_impulse_Nms": named(joints, self.lam.tolist()),
            "joint_rate_jump_rad_s": named(joints, self.dv[6:].tolist()),
            "v_jump": named(r.v_keys, self.dv.tolist()),
            "base_velocity_jump_m_s": self.dv_base_world[0:3].tolist(),
            "base_angular_velocity_jump_rad_s": self.dv_base_world[3:6].tolist(),
            **actuator_entries(r, self.dtau, inp.duration),
            "momentum_jump_Ns": self.dp.tolist(), "angular_momentum_jump_Nms": self.dL.tolist(),
            "kinetic_energy_before_J": self.kinetic_energy_before, "kinetic_energy_after_J": self.kinetic_energy_after,
            "kinetic_energy_change_J": self.kinetic_energy_after - self.kinetic_energy_before,
            "cop": self.cop_rows(),
            "best_point": {"link": r.link_names[-1], "point_local_m": self.best_point.tolist(),
                           "omega_tilde_max": self.best_ratio, "grid": list(inp.grid)},
            "files": list(self.files),
        }

    def table(self) -> str:
        """The report printed by ``preimpact analyze`` for a spatial robot."""
        r, inp = self.robot, self.input
        k = inp.link
        link = r.links[k - 1]
        qd = ", ".join(f"{math.degrees(a):g}" for a in inp.q[7:])
        rest = "at rest" if not any(inp.v) else "moving (v = [" + ", ".join(f"{x:.3g}" for x in inp.v) + "])"
        u = self.impulse / self.impulse_norm
        vec = (lambda x, f=".4f": "(" + ", ".join(f"{y:{f}}" for y in x) + ")")  # noqa: E731
        mode = {"ic2": "IC2 (closed-form couple rule: motors N*.a_k, base wheels N*)",
                "ls": f"least-squares actuator impulses (regularization {inp.mu:g} 1/m^2)"}.get(
            inp.joints if isinstance(inp.joints, str) else "", ", ".join(f"{nm}: {m}" for nm, m in zip(r.joint_names, self.modes)))
        lines = [
            f"impact analysis: robot {r.name!r} ({inp.source}), spatial, {r.n} joints",
            f"  pose: base at {vec(inp.q[0:3], 'g')} m, quaternion {vec(inp.q[3:7], '.4g')}; joints [{qd}] deg; {rest}",
            f"  impact on link {k} ({link.name}) at {inp.point_kind if inp.point_kind != 'local' else 'a point'}: link frame {vec(self.point_local)} m, "
            f"inertial {vec(self.point)} m",
            f"  impulse {self.impulse_norm:.4g} N s along {vec(u)} (inertial)"
            + (f"; mean force {self.impulse_norm / inp.duration:.4g} N over {inp.duration:g} s"
               if math.isfinite(inp.duration) else ""),
            f"  joints: {mode}",
        ]
        c = link_cop(link)
        if c.rho == 0.0:
            lines.append(f"  link {k} has NO CoP: its CM lies on its joint axis (no zero-force plane either); "
                         + ("the impact point is the least-ratio point of its contact surface (point: best)"
                            if inp.point_kind == "best" else "see the least-ratio point below (point: best)"))
        else:
            lines.append(f"  link {k} CoP: rho = {c.rho:.4g} m, I^c_st = {c.I_st:.3g} kg m^2 -> "
                         + ("a zero-reaction line exists" if c.exists else "no zero-reaction line (zero-force plane only)")
                         + f"; l_n = {c.l_n:.4f} m (eq. 35 as printed, with I^o_tt: {eq35_printed_l_n(link):.4f} m), "
                         f"l_t = {c.l_t:.4f} m, s = {vec(c.direction, '.3f')} (link axes)")
        w = max(5, *map(len, r.joint_names))
        lines += [
            "",
            f"  {'joint':>{w}} {'mode':>8} {'F world':>30} {'F joint axes':>30} {'|F|/|P|':>8} "
            f"{'axial mom.':>11} {'bearing mom.':>12} {'rate jump':>11}",
            f"  {'':>{w}} {'':>8} {'N s':>30} {'N s':>30} {'':>8} {'N m s':>11} {'N m s':>12} {'rad/s':>11}",
        ]
        shown = (inp.joints,) * r.n if isinstance(inp.joints, str) else self.modes
        for i, nm in enumerate(r.joint_names):
            lines.append(f"  {nm:>{w}} {shown[i]:>8} {vec(self.N[:, i], '.3e'):>30} {vec(self.N_local[:, i], '.3e'):>30} "
                         f"{self.omega[i]:>8.4f} {self.axial[i]:>11.3e} {self.bearing[i]:>12.3e} {self.dv[6 + i]:>11.3e}")
        lines += [
            "",
            f"  base velocity jump (inertial axes): {vec(self.dv_base_world[0:3], '.4e')} m/s, "
            f"angular {vec(self.dv_base_world[3:6], '.4e')} rad/s",
        ]
        base_act = [(a.name, x) for a, x in zip(r.actuators, self.dtau) if a.index < 6]
        if base_act:
            lines.append("  base actuator impulses: " + ", ".join(f"{nm} {x:.4e}" for nm, x in base_act)
                         + " (N m s / N s, base axes)")
        if math.isfinite(inp.duration) and isinstance(inp.joints, str) and inp.joints in ("ic2", "ls"):
            lim = [l.torque_limit for l in r.links]
            worst = max(abs(x) / inp.duration / L for x, L in zip(self.dtau[-r.n:], lim)) if all(
                math.isfinite(L) for L in lim) else math.nan
            lines.append(f"  mean joint torques over {inp.duration:g} s: "
                         + ", ".join(f"{x / inp.duration:.4g}" for x in self.dtau[-r.n:]) + " N m"
                         + (f" (largest |torque| / limit: {worst:.2f})" if math.isfinite(worst) else ""))
        lines += [
            f"  momentum jump: linear {vec(self.dp, '.4e')} N s, angular about the origin {vec(self.dL, '.4e')} N m s",
            f"  kinetic energy: {self.kinetic_energy_before:.6g} J before, {self.kinetic_energy_after:.6g} J after "
            f"(change {self.kinetic_energy_after - self.kinetic_energy_before:+.4e} J)",
            f"  reaction ratio max |F_i|/|P| = {self.ratio:.4f}; least over link {r.n}'s contact "
            f"{'capsule' if r.links[-1].contact_radius > 0 else 'segment'} ({inp.grid[0]} x "
            f"{inp.grid[1] if r.links[-1].contact_radius > 0 else 1} grid, polished; same direction and joints): "
            f"{self.best_ratio:.4f} at {vec(self.best_point)} m (link frame)",
        ]
        return "\n".join(lines)


def evaluate_spatial(robot: SpatialRobot, inp: SpatialImpactInput) -> SpatialAnalysisResult:
    """Evaluate the exact 3-D impulse model for ``inp`` and scan the last link for the least reaction ratio."""
    t0 = time.perf_counter()
    n, k = robot.n, inp.link
    P = inp.impulse
    theta = np.asarray(robot.parameter_values(), float)
    # The map over the last link's capsule: one mapped call (same direction and joint modes).
    f_last = _response(robot, n, inp.joints)
    pts = _capsule_points(robot.links[-1], inp.grid)
    m = pts.shape[1]

    def tile(x):
        return np.tile(np.asarray(x, float)[:, None], m)

    ratios = np.array(f_last.map(m)(tile(inp.q), tile(inp.v), pts, tile(P), tile(inp.dtau), inp.mu,
                                    tile(theta))[-1]).ravel()
    j = int(np.nanargmin(ratios))
    best, best_ratio = _polish(f_last, robot.links[-1], inp, theta, pts, j, ratios[j])
    point_local = best if inp.point is None else np.asarray(inp.point)
    f = f_last if k == n else _response(robot, k, inp.joints)
    out = dict(zip(f.name_out(), f(inp.q, inp.v, point_local, P, inp.dtau, inp.mu, theta)))
    a = {key: np.array(val, dtype=float) for key, val in out.items()}
    N, Tl = a["N"].reshape(3, n), a["T_local"].reshape(3, n)
    ax = np.array([np.asarray(l.axis) / np.linalg.norm(l.axis) for l in robot.links]).T
    axial = np.sum(Tl * ax, axis=0)
    bearing = np.linalg.norm(Tl - ax * axial, axis=0)
    pose = {nm: np.array(x) for nm, x in parametric(robot).fk(q=inp.q, theta=theta).items()}
    modes = ("actuated",) * n if isinstance(inp.joints, str) else tuple(inp.joints)
    return SpatialAnalysisResult(
        status=Status.SUCCESS, message="exact impulse model evaluated", timings={"evaluate_s": time.perf_counter() - t0},
        robot=robot, input=inp, point_local=point_local, point=a["point"].ravel(), impulse=P, modes=modes,
        dv=a["dv"].ravel(), dv_base_world=a["dv_base_world"].ravel(), N=N, N_local=a["N_local"].reshape(3, n),
        T=a["T"].reshape(3, n), T_local=Tl, axial=axial, bearing=bearing,
        omega=np.linalg.norm(N, axis=0) / np.linalg.norm(P), lam=a["lam"].ravel(), dtau=a["dtau_applied"].ravel(),
        kinetic_energy_before=a["T_before"].item(), kinetic_energy_after=a["T_after"].item(), dp=a["dp"].ravel(),
        dL=a["dL"].ravel(), grid_points=pts, grid_ratio=ratios, best_point=best, best_ratio=best_ratio, pose=pose,
        files=())
