"""One impulsive impact on a spatial robot, analysed exactly (``preimpact analyze`` on ``kind: spatial``).

The spatial twin of :mod:`planner.analysis`: :func:`spatial_impact_input` validates
the problem file's ``impact:`` section (with the same command-line overrides) into a
:class:`SpatialImpactInput`; :func:`analyze_spatial` evaluates the exact 3-D impulse
model (:meth:`dynamics.spatial.SpatialMultibody.impact`, IC2 by
:meth:`~dynamics.spatial.SpatialMultibody.ic2` or
:meth:`~dynamics.spatial.SpatialMultibody.ic2_ls`) and returns a
:class:`SpatialAnalysisResult` with :meth:`~SpatialAnalysisResult.table` and
:meth:`~SpatialAnalysisResult.to_dict`.

``impact:`` keys (SI unless the key says ``_deg``; README.md, "Spatial robots")::

    base_position      base frame origin, inertial, m (default [0, 0, 0])
    base_rpy_deg       base attitude, roll-pitch-yaw (R = Rz Ry Rx), deg (default 0)
    q_deg              joint angles, deg, n values (required)
    base_velocity      base origin velocity, BASE axes, m/s (default 0)
    base_rate_deg      base angular velocity, BASE axes, deg/s (default 0)
    rates_deg          joint rates, deg/s, n values (default 0)
    link               impacted link, 1..n (default n)
    at                 tip, cop (the link's CoP point, l_s = 0), best (the point of its
                       contact segment/capsule with the least reaction ratio), or
                       [x, y, z] in the link frame, m (required)
    direction          [dx, dy, dz], or s (the link's CoP impulse direction) (required)
    direction_axes     world (default) or link: the axes of a [dx, dy, dz] direction
    impulse            N s  (or force, N, with duration, s)
    force, duration
    joints             free | locked | ic2 | ls, or a list per joint of free, locked or
                       a number (actuated: torque impulse, N m s)
    regularization     mu of joints: ls, 1/m^2 (default 1e-2)
    base_impulse       wheels [Mx, My, Mz] (N m s) or thrusters [Px, Py, Pz, Mx, My, Mz]
                       (N s, N m s), base axes; default 0

``analysis:`` key: ``grid`` ([n_along, n_around] of the reaction-ratio map over the last
link's contact capsule and of the ``at: best`` search; default [41, 24]).

The reaction ratio of an impact is max_i |F_i| / |P| over the joints (Omega~ of the
worst joint; F_i the reaction impulse force at joint i).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from dynamics.errors import ConfigError
from dynamics.schema import RANGES, Node
from dynamics.spatial import SpatialRobot, parametric
from dynamics.spatial.cop import eq35_printed_l_n, link_cop

from .analysis import CLI, OPTIONS, _cli_floats, _number_or_text, impulse_magnitude, joint_mode_list
from .config import ProblemFile

JOINT_CHOICES = ("free", "locked", "ic2", "ls")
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
    at: str
    """How the point was given (tip, cop, best, or a point)."""
    point: tuple[float, float, float] | None
    """Impact point, link frame, m (None for ``best``: found by :func:`analyze_spatial`)."""
    direction: tuple[float, float, float]
    """Unit impulse direction, inertial."""
    magnitude: float
    """Impulse magnitude, N s."""
    joints: str | tuple[str, ...]
    """``ic2``, ``ls`` or one mode per joint (free, locked, actuated)."""
    dtau: tuple[float, ...]
    """Actuator impulses in ``robot.actuated`` order (N m s; N s for thruster forces)."""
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
def _cli_node(overrides: dict, name: str) -> Node | None:
    raw = overrides.get(name)
    if raw is None:
        return None
    option = OPTIONS[name]
    if name in ("angle_deg", "omega_bound"):
        raise ConfigError(CLI, option, f"no {option} for a spatial robot (give --direction DX,DY,DZ or s)", raw)
    if name == "q_deg":
        value: Any = _cli_floats(raw, option, "comma-separated joint angles in deg")
    elif name == "link":
        try:
            value = int(raw)
        except ValueError:
            raise ConfigError(CLI, option, "an integer link number", raw) from None
    elif name == "at":
        if raw in ("cop", "tip", "best"):
            value = raw
        else:
            value = _cli_floats(raw, option, "tip, cop, best, or a point X,Y,Z in m (link frame)")
    elif name == "direction":
        value = raw if raw == "s" else _cli_floats(raw, option, "a direction DX,DY,DZ or s")
    elif name == "impulse":
        xs = _cli_floats(raw, option, "a number")
        if len(xs) != 1:
            raise ConfigError(CLI, option, "a single number", raw)
        value = xs[0]
    elif name == "joints":
        value = raw if raw in JOINT_CHOICES else [_number_or_text(x.strip()) for x in raw.split(",")]
        if isinstance(value, list) and len(value) == 1:
            value = value[0]
    else:  # pragma: no cover - OPTIONS lists the names above
        raise KeyError(name)
    return Node(value, CLI, option)


def _quaternion(rpy) -> tuple[float, ...]:
    """x, y, z, w of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def spatial_impact_input(pf: ProblemFile, overrides: dict | None = None) -> SpatialImpactInput:
    """Validate a spatial problem file's ``impact:`` section with command-line overrides applied.

    Parameters
    ----------
    pf : ProblemFile
        With a spatial robot.
    overrides : dict, optional
        Option strings keyed as :data:`planner.analysis.OPTIONS`; ``angle_deg`` and
        ``omega_bound`` are planar only and raise.

    Raises
    ------
    ConfigError
        Naming the file (or the command line), the key (or option), what was expected and what arrived.
    """
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    robot: SpatialRobot = pf.robot
    n = robot.n
    cli = {name: _cli_node(overrides, name) for name in OPTIONS}
    sec = pf.section("impact")
    if sec is None:
        if cli["q_deg"] is None or cli["at"] is None:
            raise ConfigError(str(pf.path), "impact", "an impact section",
                              raw="expected an impact section (or --q-deg, --at, --direction and --impulse on the "
                                  "command line), got nothing (missing required section)")
        sec = Node({}, str(pf.path), "impact", pf.root.base_dir)
    sec.mapping()

    def pick(name: str, default: Any = None, *, required: bool = False) -> Node | None:
        node = sec.optional(name)
        if cli.get(name) is not None:
            return cli[name]
        if node is not None:
            return node
        if required:
            raise ConfigError(sec.source, sec._child_key(name), "this key",  # noqa: SLF001
                              raw="expected this required key, got nothing (missing required key)")
        return None if default is None else Node(default, sec.source, sec._child_key(name))  # noqa: SLF001

    sec.reject("angle_deg", "for a spatial robot (give direction: [dx, dy, dz] or s)")
    # configuration
    r_b = pick("base_position", [0.0, 0.0, 0.0]).vector(3, "position")
    rpy = pick("base_rpy_deg", [0.0, 0.0, 0.0]).vector(3, "angle")
    qn = pick("q_deg", required=True)
    if not isinstance(qn.value, list):
        raise qn.error(f"a list of {n} joint angles in deg")
    q_joints = qn.number_list("angle", length=n)
    for i, (a, link) in enumerate(zip(q_joints, robot.links)):
        if not math.radians(a) >= link.q_min - 1e-12 or not math.radians(a) <= link.q_max + 1e-12:
            raise qn.error(f"joint {i + 1} within its limits [{math.degrees(link.q_min):g}, "
                           f"{math.degrees(link.q_max):g}] deg", a)
    vb = pick("base_velocity", [0.0, 0.0, 0.0]).vector(3, "velocity")
    wb = pick("base_rate_deg", [0.0, 0.0, 0.0]).vector(3, "rate")
    rates = pick("rates_deg", [0.0] * n).number_list("rate", length=n)
    q = tuple(r_b) + _quaternion([math.radians(a) for a in rpy]) + tuple(math.radians(a) for a in q_joints)
    v = tuple(vb) + tuple(math.radians(x) for x in wb) + tuple(math.radians(x) for x in rates)

    # link and point
    ln = pick("link", n)
    if isinstance(ln.value, bool) or not isinstance(ln.value, int) or not 1 <= ln.value <= n:
        raise ln.error(f"a link number in 1..{n}")
    k = ln.value
    link = robot.links[k - 1]
    an = pick("at", required=True)
    cop = link_cop(link)
    if an.value in ("tip", "cop", "best"):
        at = an.value
        if at == "tip":
            point = tuple(link.contact_segment[1])
        elif at == "cop":
            if cop.rho == 0.0:
                raise an.error(f"tip, best or a point: link {k} ({link.name}) has no CoP (its CM lies on its "
                               "joint axis)")
            point = cop.point
        else:
            if k != n:
                raise an.error(f"tip, cop or a point for link {k} (best searches the last link, {n})")
            point = None
    elif isinstance(an.value, list):
        point = an.vector(3, "body_offset")
        at = "(" + ", ".join(f"{x:g}" for x in point) + ") m"
    else:
        raise an.error("tip, cop, best, or [x, y, z] in the link frame (m)")

    # direction
    dn = pick("direction", required=True)
    axes_node = sec.optional("direction_axes")
    axes = axes_node.string(("world", "link")) if axes_node is not None else "world"
    R_all = parametric(robot).fk(q=q, theta=robot.parameter_values())["R"]
    R_k = np.asarray(R_all)[:, 3 * k:3 * k + 3]
    if dn.value == "s":
        if cop.rho == 0.0:
            raise dn.error(f"a direction [dx, dy, dz]: link {k} ({link.name}) has no CoP direction s (its CM "
                           "lies on its joint axis)")
        if axes_node is not None:
            raise axes_node.error("no direction_axes with direction: s (s is the link's own direction)")
        u = R_k @ np.asarray(cop.direction)
    else:
        if not isinstance(dn.value, list):
            raise dn.error("a direction [dx, dy, dz] or s")
        d = np.asarray(dn.vector(3, unit="(a direction)", lo=-1e6, hi=1e6))
        size = float(np.linalg.norm(d))
        if not size > 0.0:
            raise dn.error("a non-zero direction [dx, dy, dz]")
        u = (R_k @ d if axes == "link" else d) / size

    # impulse
    imp_cli = cli["impulse"]
    magnitude, duration = impulse_magnitude(sec, imp_cli)

    # joints, actuator impulses
    jn = pick("joints", "free")
    joints, joint_dtau = _joints(jn, robot, k)
    mu_node = sec.optional("regularization")
    mu = DEFAULT_MU
    if mu_node is not None:
        if joints != "ls":
            raise mu_node.error("no regularization unless joints: ls")
        mu = mu_node.number("weight", unit="1/m^2", positive=True)
    base_dtau = _base_impulse(sec.optional("base_impulse"), robot, joints)

    ana = pf.section("analysis")
    grid = DEFAULT_GRID
    if ana is not None:
        ana.mapping()
        g = ana.optional("grid")
        ana.done()
        if g is not None:
            if not (isinstance(g.value, list) and len(g.value) == 2
                    and all(isinstance(x, int) and not isinstance(x, bool) and 1 <= x <= MAX_GRID for x in g.value)
                    and g.value[0] >= 3):
                raise g.error(f"[n_along, n_around]: two integers, n_along in 3..{MAX_GRID}, n_around in 1..{MAX_GRID}")
            grid = tuple(g.value)
    sec.done()
    return SpatialImpactInput(q=q, v=v, link=k, at=at, point=None if point is None else tuple(float(x) for x in point),
                              direction=tuple(float(x) for x in u), magnitude=magnitude, joints=joints,
                              dtau=base_dtau + joint_dtau, mu=mu, duration=duration, grid=grid, source=str(pf.path))


def _joints(node: Node, robot: SpatialRobot, k: int):
    n = robot.n
    if isinstance(node.value, str):
        mode = node.string(JOINT_CHOICES)
        if mode in ("ic2", "ls"):
            if robot.base.actuation == "free":
                raise node.error("free or locked for this robot (IC2 needs reaction wheels or thrusters on the "
                                 "base; its actuation is free)")
            if mode == "ic2" and k != n:
                raise node.error(f"free, locked or ls for an impact on link {k} (the IC2 rule compensates impacts "
                                 f"on the last link, {n})")
            if mode == "ic2" and link_cop(robot.links[-1]).rho == 0.0:
                raise node.error(f"free, locked or ls: the IC2 rule needs a CoP on the last link and "
                                 f"{robot.links[-1].name} has its CM on its joint axis")
            return mode, (0.0,) * n
        return (mode,) * n, (0.0,) * n
    return joint_mode_list(node, n, JOINT_CHOICES)


def _base_impulse(node: Node | None, robot: SpatialRobot, joints) -> tuple[float, ...]:
    act = robot.base.actuation
    count = {"free": 0, "reaction_wheels": 3, "thrusters": 6}[act]
    if node is None:
        return (0.0,) * count
    if act == "free":
        raise node.error("no base_impulse: the robot's base has no actuators (actuation: free)")
    if joints in ("ic2", "ls"):
        raise node.error(f"no base_impulse with joints: {joints} (it sets the base impulses)")
    hi = RANGES["torque_impulse"].hi
    if act == "reaction_wheels":
        return node.vector(3, "torque_impulse")
    return node.vector(6, unit="N s, N m s", lo=-hi, hi=hi)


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


def _polish(f, link, inp: SpatialImpactInput, pts, j: int, r0: float):
    """Refine the grid's least-ratio point on the capsule surface (bounded Nelder-Mead over the
    station and the angle; a bounded scalar search along a plain segment), never worse than the grid."""
    from scipy.optimize import minimize, minimize_scalar  # noqa: PLC0415

    n_u, n_w = inp.grid
    a, b = (np.asarray(x, float) for x in link.contact_segment)
    P = inp.impulse

    def ratio(x) -> float:
        u, w = float(np.clip(x[0], 0, 1)), float(x[1]) if len(x) > 1 else 0.0
        p = _capsule_point(a, b, link.contact_radius, u, w)
        return float(f(inp.q, inp.v, p, P, inp.dtau, inp.mu)[-1])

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


class _Model:
    """The Functions one analysis uses: the parametric model of the robot's structure (its numbers
    are the ``theta`` input, so another robot of the same structure reuses every Function)."""

    def __init__(self, robot: SpatialRobot):
        self.robot = robot
        self.mb = parametric(robot)
        self.theta = ca.DM(robot.parameter_values())

    def response(self, k: int, joints):
        """(q, v, p, P, dtau, mu) -> impact outputs + dtau_applied, for the mode ``joints``."""
        mb, n, th = self.mb, self.robot.n, self.theta
        q, v = ca.MX.sym("q", self.robot.nq), ca.MX.sym("v", self.robot.nv)
        p, P = ca.MX.sym("p", 3), ca.MX.sym("P", 3)
        dtau, mu = ca.MX.sym("dtau", len(self.robot.actuated)), ca.MX.sym("mu")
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
            mask = [1.0 if d < 6 or modes[d - 6] == "actuated" else 0.0 for d in self.robot.actuated]
            applied = ca.DM(mask) * applied
        F = out["N"]
        ratio = ca.mmax(ca.sqrt(ca.sum1(F * F))) / ca.norm_2(P)
        return ca.Function("spatial_analysis", [q, v, p, P, dtau, mu], [out[nm] for nm in names] + [applied, ratio],
                           ["q", "v", "p", "P", "dtau", "mu"], names + ["dtau_applied", "ratio"])


@dataclass(frozen=True, eq=False)
class SpatialAnalysisResult:
    """The exact impulsive response of one spatial impact (SI units; README.md, "Spatial robots")."""

    robot: SpatialRobot
    input: SpatialImpactInput
    point_local: np.ndarray
    """Impact point, link frame, m."""
    point: np.ndarray
    """Impact point, inertial, m."""
    impulse: np.ndarray
    """Impulse on the robot, inertial, N s."""
    modes: tuple[str, ...]
    dv: np.ndarray
    """Velocity jump (nv): base origin velocity and angular velocity (base axes), joint rates."""
    dv_base_world: np.ndarray
    """Base origin velocity jump and angular velocity jump, inertial axes (6)."""
    N: np.ndarray
    """Reaction impulse force at each joint, inertial (3 x n), N s."""
    N_local: np.ndarray
    """The same in joint axes (3 x n)."""
    T: np.ndarray
    """Reaction moment impulse about each joint origin, inertial (3 x n), N m s."""
    T_local: np.ndarray
    """The same in joint axes (3 x n): the axial part is the motor's (or brake's) impulse."""
    axial: np.ndarray
    """Axial moment impulse per joint (motor, brake, 0 if free), N m s."""
    bearing: np.ndarray
    """|moment impulse normal to the axis| per joint (carried by the bearing), N m s."""
    omega: np.ndarray
    """|F_i| / |P| per joint."""
    lam: np.ndarray
    dtau: np.ndarray
    """Actuator impulses applied, ``robot.actuated`` order."""
    T_before: float
    T_after: float
    dp: np.ndarray
    dL: np.ndarray
    """Momentum jumps (L about the inertial origin)."""
    grid_points: np.ndarray
    """3 x m points of the last link's contact capsule (link frame) of the ratio map."""
    grid_ratio: np.ndarray
    """Reaction ratio at each grid point (same impulse direction and mode)."""
    best_point: np.ndarray
    """Grid point of the least ratio, link frame (last link)."""
    best_ratio: float
    pose: dict
    """fk outputs at q (origins, tool, axes, R), for the plot."""
    files: tuple[str, ...] = field(default=())

    @property
    def impulse_norm(self) -> float:
        return float(np.linalg.norm(self.impulse))

    @property
    def ratio(self) -> float:
        return float(self.omega.max())

    def cop_rows(self) -> list[dict]:
        out = []
        for i, link in enumerate(self.robot.links):
            c = link_cop(link)
            fin = (lambda x: float(x) if math.isfinite(x) else None)  # noqa: E731
            out.append({"link": i + 1, "name": link.name, "rho_m": c.rho, "r_t_m": c.r_t,
                        "I_st_kgm2": fin(c.I_st), "cop_exists": c.exists,
                        "l_n_m": fin(c.l_n), "l_n_eq35_printed_m": fin(eq35_printed_l_n(link)), "l_t_m": fin(c.l_t),
                        "point_local_m": [fin(x) for x in c.point], "direction_local": list(c.direction)})
        return out

    def to_dict(self) -> dict:
        """JSON-ready dictionary (keys follow the planar analysis; README.md, "Spatial robots")."""
        r, inp = self.robot, self.input
        fin = (lambda x: None if not math.isfinite(x) else float(x))  # noqa: E731
        joints = []
        for i in range(r.n):
            joints.append({
                "joint": i + 1, "name": r.links[i].joint, "mode": self.modes[i],
                "reaction_Ns": self.N[:, i].tolist(), "reaction_local_Ns": self.N_local[:, i].tolist(),
                "moment_Nms": self.T[:, i].tolist(), "moment_local_Nms": self.T_local[:, i].tolist(),
                "axial_moment_Nms": float(self.axial[i]), "bearing_moment_Nms": float(self.bearing[i]),
                "omega_tilde": float(self.omega[i]), "brake_impulse_Nms": float(self.lam[i]),
                "rate_jump_rad_s": float(self.dv[6 + i]),
            })
        dur = inp.duration
        act = {nm: float(x) for nm, x in zip(r.actuator_names, self.dtau)}
        return {
            "robot": r.name, "file": inp.source, "kind": "spatial", "q": list(inp.q), "v": list(inp.v),
            "impact": {"link": inp.link, "at": inp.at, "point_local_m": self.point_local.tolist(),
                       "point_m": self.point.tolist(), "impulse_Ns": self.impulse.tolist(),
                       "impulse_magnitude_Ns": self.impulse_norm, "duration_s": fin(dur),
                       "reaction_ratio": self.ratio},
            "joint_modes": inp.joints if isinstance(inp.joints, str) else list(self.modes),
            "joints": joints,
            "base": {"velocity_jump_m_s": self.dv_base_world[0:3].tolist(),
                     "angular_velocity_jump_rad_s": self.dv_base_world[3:6].tolist(),
                     "velocity_jump_base_axes_m_s": self.dv[0:3].tolist(),
                     "angular_velocity_jump_base_axes_rad_s": self.dv[3:6].tolist()},
            "actuator_impulses": act,
            "actuator_mean_torques": ({nm: x / dur for nm, x in act.items()} if math.isfinite(dur) else None),
            "momentum": {"linear_jump_Ns": self.dp.tolist(), "angular_jump_Nms": self.dL.tolist()},
            "energy": {"before_J": self.T_before, "after_J": self.T_after, "change_J": self.T_after - self.T_before},
            "cop": self.cop_rows(),
            "best_point": {"link": r.n, "point_local_m": self.best_point.tolist(), "reaction_ratio": self.best_ratio,
                           "grid": list(inp.grid)},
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
            inp.joints if isinstance(inp.joints, str) else "", ", ".join(f"{i + 1}: {m}" for i, m in enumerate(self.modes)))
        lines = [
            f"impact analysis: robot {r.name!r} ({inp.source}), spatial, {r.n} joints",
            f"  pose: base at {vec(inp.q[0:3], 'g')} m, quaternion {vec(inp.q[3:7], '.4g')}; joints [{qd}] deg; {rest}",
            f"  impact on link {k} ({link.name}) at {inp.at}: link frame {vec(self.point_local)} m, "
            f"inertial {vec(self.point)} m",
            f"  impulse {self.impulse_norm:.4g} N s along {vec(u)} (inertial)"
            + (f"; mean force {self.impulse_norm / inp.duration:.4g} N over {inp.duration:g} s"
               if math.isfinite(inp.duration) else ""),
            f"  joints: {mode}",
        ]
        c = link_cop(link)
        if c.rho == 0.0:
            lines.append(f"  link {k} has NO CoP: its CM lies on its joint axis (no zero-force plane either); "
                         + ("the impact point is the least-ratio point of its contact surface (at: best)"
                            if inp.at == "best" else "see the least-ratio point below (at: best)"))
        else:
            lines.append(f"  link {k} CoP: rho = {c.rho:.4g} m, I^c_st = {c.I_st:.3g} kg m^2 -> "
                         + ("a zero-reaction line exists" if c.exists else "no zero-reaction line (zero-force plane only)")
                         + f"; l_n = {c.l_n:.4f} m (eq. 35 as printed, with I^o_tt: {eq35_printed_l_n(link):.4f} m), "
                         f"l_t = {c.l_t:.4f} m, s = {vec(c.direction, '.3f')} (link axes)")
        lines += [
            "",
            f"  {'joint':>5} {'mode':>8} {'F world':>30} {'F joint axes':>30} {'|F|/|P|':>8} "
            f"{'axial mom.':>11} {'bearing mom.':>12} {'rate jump':>11}",
            f"  {'':>5} {'':>8} {'N s':>30} {'N s':>30} {'':>8} {'N m s':>11} {'N m s':>12} {'rad/s':>11}",
        ]
        shown = (inp.joints,) * r.n if isinstance(inp.joints, str) else self.modes
        for i in range(r.n):
            lines.append(f"  {i + 1:>5} {shown[i]:>8} {vec(self.N[:, i], '.3e'):>30} {vec(self.N_local[:, i], '.3e'):>30} "
                         f"{self.omega[i]:>8.4f} {self.axial[i]:>11.3e} {self.bearing[i]:>12.3e} {self.dv[6 + i]:>11.3e}")
        lines += [
            "",
            f"  base velocity jump (inertial axes): {vec(self.dv_base_world[0:3], '.4e')} m/s, "
            f"angular {vec(self.dv_base_world[3:6], '.4e')} rad/s",
        ]
        base_act = [(nm, x) for nm, x in zip(r.actuator_names, self.dtau) if nm.startswith(("wheel_", "thrust_"))]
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
            f"  kinetic energy: {self.T_before:.6g} J before, {self.T_after:.6g} J after "
            f"(change {self.T_after - self.T_before:+.4e} J)",
            f"  reaction ratio max |F_i|/|P| = {self.ratio:.4f}; least over link {r.n}'s contact "
            f"{'capsule' if r.links[-1].contact_radius > 0 else 'segment'} ({inp.grid[0]} x "
            f"{inp.grid[1] if r.links[-1].contact_radius > 0 else 1} grid, polished; same direction and joints): "
            f"{self.best_ratio:.4f} at {vec(self.best_point)} m (link frame)",
        ]
        return "\n".join(lines)


def analyze_spatial(robot: SpatialRobot, inp: SpatialImpactInput) -> SpatialAnalysisResult:
    """Evaluate the exact 3-D impulse model for ``inp`` and scan the last link for the least reaction ratio."""
    model = _Model(robot)
    n, k = robot.n, inp.link
    P = inp.impulse
    # The map over the last link's capsule: one mapped call (same direction and joint modes).
    f_last = model.response(n, inp.joints)
    pts = _capsule_points(robot.links[-1], inp.grid)
    m = pts.shape[1]
    ratios = np.array(f_last.map(m)(np.tile(np.array(inp.q)[:, None], m), np.tile(np.array(inp.v)[:, None], m), pts,
                                    np.tile(P[:, None], m), np.tile(np.array(inp.dtau)[:, None], m), inp.mu)[-1]).ravel()
    j = int(np.nanargmin(ratios))
    best, best_ratio = _polish(f_last, robot.links[-1], inp, pts, j, ratios[j])
    point_local = best if inp.point is None else np.asarray(inp.point)
    f = f_last if k == n else model.response(k, inp.joints)
    out = dict(zip(f.name_out(), f(inp.q, inp.v, point_local, P, inp.dtau, inp.mu)))
    a = {key: np.array(val, dtype=float) for key, val in out.items()}
    N, Tl = a["N"].reshape(3, n), a["T_local"].reshape(3, n)
    ax = np.array([np.asarray(l.axis) / np.linalg.norm(l.axis) for l in robot.links]).T
    axial = np.sum(Tl * ax, axis=0)
    bearing = np.linalg.norm(Tl - ax * axial, axis=0)
    pose = {nm: np.array(x) for nm, x in model.mb.fk(q=inp.q, theta=model.theta).items()}
    modes = ("actuated",) * n if isinstance(inp.joints, str) else tuple(inp.joints)
    return SpatialAnalysisResult(
        robot=robot, input=inp, point_local=point_local, point=a["point"].ravel(), impulse=P, modes=modes,
        dv=a["dv"].ravel(), dv_base_world=a["dv_base_world"].ravel(), N=N, N_local=a["N_local"].reshape(3, n),
        T=a["T"].reshape(3, n), T_local=Tl, axial=axial, bearing=bearing,
        omega=np.linalg.norm(N, axis=0) / np.linalg.norm(P), lam=a["lam"].ravel(), dtau=a["dtau_applied"].ravel(),
        T_before=a["T_before"].item(), T_after=a["T_after"].item(), dp=a["dp"].ravel(), dL=a["dL"].ravel(),
        grid_points=pts, grid_ratio=ratios, best_point=best, best_ratio=best_ratio, pose=pose)


def run_spatial(pf: ProblemFile, overrides: dict, args) -> int:
    """``preimpact analyze`` on a spatial problem file (table, ``--json``, ``--plot DIR``)."""
    import dataclasses  # noqa: PLC0415
    import json  # noqa: PLC0415
    import sys  # noqa: PLC0415
    from pathlib import Path  # noqa: PLC0415

    result = analyze_spatial(pf.robot, spatial_impact_input(pf, overrides))
    if args.plot:
        from .spatial_plots import write_spatial_plots  # noqa: PLC0415  (matplotlib only when asked for)

        files = write_spatial_plots(result, Path(args.plot))
        result = dataclasses.replace(result, files=tuple(str(f) for f in files))
    if args.json:
        json.dump(result.to_dict(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(result.table())
        for f in result.files:
            print(f"  wrote {f}")
    return 0
