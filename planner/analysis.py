"""One impulsive impact, analysed with the exact multibody model (``preimpact analyze``).

:func:`analyze` is the library call under the command: it reads a problem file's ``state:``
(the pre-impact state, :func:`planner.blocks.read_state`) and ``impact:`` sections (where,
which direction, how hard: :func:`planner.blocks.read_impact`, plus this command's
``joints`` and the base actuators' impulses), applies the command-line overrides to the same keys, and
returns an :class:`AnalysisResult` (planar robots, the exact model of
:meth:`dynamics.Multibody.impact_analysis`: velocity jumps, joint reaction impulses,
Omega~, eq. 7 beside it) or a :class:`planner.spatial_analysis.SpatialAnalysisResult`
(spatial robots). Both carry ``status``, ``message``, ``timings``, a text :meth:`table`
and :meth:`to_dict`, whose keys README "Outputs / analyze" lists.

``impact:`` keys of this command (the shared block's, README "impact: for analyze")::

    link               impacted link, 1..n or its name (default the last)
    point              tip, cop, best (spatial), a distance in m along the link axis, or
                       [x, y(, z)] in the link frame, m (required)
    angle_deg          planar: phi, counter-clockwise from the joint-to-CM line, deg
    direction          or a direction [dx, dy(, dz)] (spatial also s: the link's CoP direction)
    direction_axes     world (default) or link: the axes of ``direction``
    impulse_Ns         N s (or force_N, N, with duration_s, s; duration_s beside
    force_N            impulse_Ns only sets the mean force reported)
    duration_s
    joints             free | locked | ic2 (| ls spatial), or a list per joint of free,
                       locked or a number (actuated: torque impulse, N m s)
    torque_impulse_Nms base actuators' torque impulses by name ({wheel: 0.1}), N m s
    force_impulse_Ns   thrusters' force impulses by name ({thrust_x: 0.5}), N s; default 0
    regularization     spatial, joints: ls only: mu, 1/m^2

``analysis:`` keys: ``omega_bound`` (planar plots, Omega~ bound, default 0.4), ``grid``
(planar heat map [n_s, n_phi], default [81, 73]; spatial ratio map [n_along, n_around],
default [41, 24]).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import OptimizeResult

from dynamics.errors import ConfigError
from dynamics.impulse import cop_point
from dynamics.multibody import parametric
from dynamics.robot import Robot
from dynamics.schema import Node

from .blocks import RENAMED_IMPACT, ImpactBlock, State, read_impact, read_state, renamed
from .config import ProblemFile
from .vocabulary import Status, header

CLI = "<command line>"
"""Source named in errors about command-line options."""

#: Override name (the YAML key it replaces) -> its command-line option.
OPTIONS = {"q_deg": "--q-deg", "link": "--link", "point": "--point", "angle_deg": "--angle-deg",
           "direction": "--direction", "impulse_Ns": "--impulse", "joints": "--joints", "omega_bound": "--omega-bound"}
#: The section each override belongs to.
_SECTION_OF = {"q_deg": "state", "omega_bound": "analysis"}
#: Overrides that replace another file key of their section (they are alternatives).
_REPLACES = {"angle_deg": ("direction",), "direction": ("angle_deg",), "impulse_Ns": ("force_N",)}
#: The impact-block keys analyze reads (``shape``, ``start_s``, ``frame`` belong to simulate).
IMPACT_KEYS = ("link", "point", "angle_deg", "direction", "direction_axes", "impulse_Ns", "force_N", "duration_s")

DEFAULT_OMEGA_BOUND = 0.4
DEFAULT_GRID = (81, 73)


# --------------------------------------------------------------------------- command-line overrides
def _cli_floats(text: str, option: str, what: str) -> list[float]:
    try:
        values = [float(x) for x in text.replace(" ", "").split(",") if x != ""]
    except ValueError:
        raise ConfigError(CLI, option, what, text) from None
    if not values or not all(math.isfinite(x) for x in values):
        raise ConfigError(CLI, option, what, text)
    return values


def _number_or_text(text: str):
    """A per-joint entry of --joints: a torque impulse (number) or a mode name."""
    try:
        x = float(text)
    except ValueError:
        return text
    return x if math.isfinite(x) else text


def _override_value(name: str, raw: Any, spatial: bool) -> Any:
    """The YAML value an override stands for: strings are parsed as the command line writes them,
    other values (from the Python API) are taken as they are."""
    option = OPTIONS[name]
    if not isinstance(raw, str):
        return raw
    if spatial and name in ("angle_deg", "omega_bound"):
        raise ConfigError(CLI, option, f"no {option} for a spatial robot (give --direction DX,DY,DZ or s)", raw)
    dim = "X,Y,Z" if spatial else "X,Y"
    if name == "q_deg":
        return _cli_floats(raw, option, "comma-separated joint angles in deg")
    if name == "link":
        try:
            return int(raw)
        except ValueError:
            return raw                    # a link name
    if name == "point":
        if raw in ("tip", "cop", "best"):
            return raw
        xs = _cli_floats(raw, option, f"tip, cop{', best' if spatial else ''}, a distance in m along the link, "
                                      f"or a point {dim} in m (link frame)")
        return xs[0] if len(xs) == 1 else xs
    if name == "direction":
        if spatial and raw == "s":
            return raw
        return _cli_floats(raw, option, f"a direction D{dim.replace(',', ',D')}" + (" or s" if spatial else ""))
    if name in ("angle_deg", "impulse_Ns", "omega_bound"):
        xs = _cli_floats(raw, option, "a number")
        if len(xs) != 1:
            raise ConfigError(CLI, option, "a single number", raw)
        return xs[0]
    if name == "joints":
        value = raw if "," not in raw else [_number_or_text(x.strip()) for x in raw.split(",")]
        return value
    raise KeyError(name)  # pragma: no cover - OPTIONS lists the names above


class _Overridden(Node):
    """A section whose keys the command line may replace: an overridden key reads as a Node named
    after its option (errors say ``<command line>: --q-deg: ...``); the file keys it replaces
    (``direction`` for ``--angle-deg``...) are dropped, as if absent."""

    def __init__(self, node: Node, cli: dict[str, Node], drop: tuple[str, ...] = ()):
        value = {k: v for k, v in node.value.items() if k not in drop}
        value.update({k: n.value for k, n in cli.items()})
        super().__init__(value, node.source, node.key, node.base_dir)
        self._cli = cli

    def child(self, name, *default):
        if name in self._cli:
            self._used.add(name)
            return self._cli[name]
        return super().child(name, *default)

    def withdraw(self, name: str) -> None:
        """Take ``name`` out of the section (its reader has read it), so later readers see no such key."""
        self.value.pop(name, None)
        self._cli.pop(name, None)
        self._used.add(name)

    def optional(self, name):
        if name in self._cli:
            self._used.add(name)
            return self._cli[name]
        return super().optional(name)


def sections(pf: ProblemFile, overrides: dict | None) -> tuple[Node, Node, Node | None]:
    """The ``state:``, ``impact:`` and ``analysis:`` sections of ``pf`` with ``overrides`` applied.

    ``overrides`` maps the names of :data:`OPTIONS` (the YAML keys) to command-line strings or
    plain values; None entries are ignored. An override replaces the file's key
    (``angle_deg`` / ``direction`` and ``impulse_Ns`` / ``force_N`` replace each other).
    """
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    if "at" in overrides:
        raise ConfigError(CLI, "--at", "--point (the impact point's option and key were renamed to point)",
                          overrides["at"])
    unknown = sorted(set(overrides) - set(OPTIONS))
    if unknown:
        raise ValueError(f"unknown override {unknown[0]!r} (known: {', '.join(OPTIONS)})")
    spatial = pf.robot.kind == "spatial"
    if "angle_deg" in overrides and "direction" in overrides:
        raise ConfigError(CLI, "--direction", "either --angle-deg or --direction, not both", overrides["direction"])
    cli: dict[str, dict[str, Node]] = {"state": {}, "impact": {}, "analysis": {}}
    for name, raw in overrides.items():
        cli[_SECTION_OF.get(name, "impact")][name] = Node(_override_value(name, raw, spatial), CLI, OPTIONS[name])
    out = {}
    for name in ("impact", "state", "analysis"):
        node = pf.section(name)
        if node is None:
            if name == "impact" and "point" not in overrides:
                raise ConfigError(str(pf.path), "impact", "an impact section (or --point, --angle-deg or "
                                  "--direction, and --impulse on the command line)",
                                  raw="expected an impact section (or --point, --angle-deg or --direction, and "
                                      "--impulse on the command line), got nothing (missing required section)")
            if name == "state" and "q_deg" not in overrides:
                raise ConfigError(str(pf.path), "state", "a state section (at least q_deg, deg)",
                                  raw="expected a state section (at least q_deg, deg; or --q-deg on the command "
                                      "line), got nothing (missing required section)")
            if name == "analysis" and not cli[name]:
                out[name] = None
                continue
            node = Node({}, str(pf.path), name, pf.root.base_dir)
        node.mapping()
        drop = tuple(d for k in cli[name] for d in _REPLACES.get(k, ()))
        out[name] = _Overridden(node, cli[name], drop)
    return out["state"], out["impact"], out["analysis"]


# --------------------------------------------------------------------------- shared readers
def require(node: Node, key: str, expected: str) -> None:
    """Raise the missing-key error for ``key`` of ``node`` unless it is there."""
    if not node.has(key) or node.value[key] is None:
        raise ConfigError(node.source, f"{node.key}.{key}", expected,
                          raw=f"expected {expected}, got nothing (missing required key)")


def read_common(state_node: Node, impact_node: Node, robot) -> tuple[State, ImpactBlock, int]:
    """The state, the impact block and the impacted link (1-based) of an analysis, planar or spatial."""
    state = read_state(state_node, robot)
    renamed(impact_node, RENAMED_IMPACT)  # an old key is named before a missing new one
    require(impact_node, "point", "the impact point (tip, cop, a distance in m along the link, or a point in "
                                  "the link frame, m)")
    if not (impact_node.has("impulse_Ns") or impact_node.has("force_N")):
        raise ConfigError(impact_node.source, f"{impact_node.key}.impulse_Ns",
                          "impulse_Ns (N s) or force_N (N) with duration_s (s)",
                          raw="expected impulse_Ns (N s) or force_N (N) with duration_s (s), got nothing "
                              "(missing required key)")
    if impact_node.has("force_N") and not impact_node.has("impulse_Ns") and not impact_node.has("duration_s"):
        raise ConfigError(impact_node.source, f"{impact_node.key}.duration_s", "duration_s (s) together with force_N",
                          raw="expected duration_s (s) together with force_N, got nothing (missing required key: the "
                              "impulse is force_N x duration_s)")
    imp = read_impact(impact_node, robot, allow=IMPACT_KEYS)
    k = robot.n if imp.link is None else imp.link + 1
    return state, imp, k


def joint_modes(node: Node, robot, k: int) -> tuple[str | tuple[str, ...], tuple[float, ...]]:
    """``joints:`` of an analysis: one word for every joint (``free``, ``locked``, ``ic2``; spatial
    also ``ls``) or a list per joint of ``free``, ``locked`` or a number (that joint ``actuated``
    with that torque impulse, N m s). Returns the modes (``ic2``/``ls``, or one per joint) and the
    joints' torque impulses."""
    n = robot.n
    spatial = robot.kind == "spatial"
    choices = ("free", "locked", "ic2", "ls") if spatial else ("free", "locked", "ic2")
    if isinstance(node.value, str):
        mode = node.string(choices)
        if mode in ("ic2", "ls"):
            others = "free, locked or ls" if spatial else "free or locked"
            if robot.base.actuation == "free":
                raise node.error("free or locked for this robot (IC2 puts the same torque impulse on the base "
                                 "through a reaction wheel or thrusters; the base's actuation is free)")
            if mode == "ic2" and k != n:
                raise node.error(f"{others} for an impact on link {k} (IC2 compensates impacts on the last "
                                 f"link, {n})")
            if mode == "ic2" and spatial:
                from dynamics.spatial.cop import link_cop  # noqa: PLC0415

                if link_cop(robot.links[-1]).rho == 0.0:
                    raise node.error(f"free, locked or ls: the IC2 rule needs a CoP on the last link and "
                                     f"{robot.links[-1].name} has its CM on its joint axis")
            return mode, (0.0,) * n
        return (mode,) * n, (0.0,) * n
    if not isinstance(node.value, list):
        raise node.error(f"one of {', '.join(choices)}, or a list of {n} entries (free, locked, or a torque "
                         "impulse in N m s)")
    entries = list(node.items())
    if len(entries) != n:
        raise node.error(f"a list of {n} joint modes (free, locked, or a torque impulse in N m s)")
    modes, dtau = [], []
    for e in entries:
        if isinstance(e.value, str):
            modes.append(e.string(("free", "locked")))
            dtau.append(0.0)
        else:
            dtau.append(e.number("torque_impulse", unit="N m s (or free, locked)"))
            modes.append("actuated")
    return tuple(modes), tuple(dtau)


def base_impulse(sec: Node, robot, joints) -> tuple[float, ...]:
    """The base actuators' impulses of an ``impact:`` section, in ``robot.actuators`` order:
    ``torque_impulse_Nms`` (wheels, thruster torques, N m s) and ``force_impulse_Ns`` (thruster
    forces, N s), each an object keyed by the actuator's name (the output keys of the same
    quantities); absent actuators are 0. The joints' torque impulses come from ``joints``."""
    renamed(sec, {"base_impulse": "torque_impulse_Nms (wheels, N m s) and force_impulse_Ns (thrusters, N s), "
                                  "objects keyed by the actuator's name"}, "impact")
    base = robot.actuators[:len(robot.actuators) - robot.n]
    values = {a.name: 0.0 for a in base}
    for key, unit, kind in (("torque_impulse_Nms", "Nm", "torque_impulse"), ("force_impulse_Ns", "N", "impulse")):
        node = sec.optional(key)
        if node is None:
            continue
        if not base:
            raise node.error(f"no {key}: the robot's base has no actuators (actuation: free)")
        if joints in ("ic2", "ls"):
            raise node.error(f"no {key} with joints: {joints} (it sets the base impulses)")
        names = [a.name for a in base if a.unit == unit]
        if not isinstance(node.value, dict):
            raise node.error(f"a mapping from base actuator name ({', '.join(names) or 'none here'}) to its impulse")
        for name in node.value:
            if name not in names:
                raise ConfigError(node.source, f"{node.key}.{name}",
                                  f"a base actuator of this robot with a {unit} unit ({', '.join(names) or 'none'}; "
                                  "a joint's torque impulse is given in joints)", name)
            values[name] = node.child(name).number(kind)
    return tuple(values[a.name] for a in base)


def read_grid(node: Node | None, default: tuple[int, int], lo: tuple[int, int], hi: int, expected: str) -> tuple[int, int]:
    """``analysis.grid``: two integers, the first in lo[0]..hi, the second in lo[1]..hi."""
    if node is None:
        return default
    g = node.value
    if not (isinstance(g, list) and len(g) == 2 and all(isinstance(x, int) and not isinstance(x, bool) for x in g)
            and lo[0] <= g[0] <= hi and lo[1] <= g[1] <= hi):
        raise node.error(expected)
    return tuple(g)


def named(names, values) -> dict:
    """``{name: value}`` of a vector over named items (VOCAB: an object keyed by the name)."""
    return {nm: (v.tolist() if isinstance(v, np.ndarray) else v) for nm, v in zip(names, values)}


def finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def actuator_entries(robot, dtau, duration: float) -> dict:
    """Applied actuator impulses keyed by actuator name: ``torque_impulse_Nms`` (motors, wheels),
    ``force_impulse_Ns`` (thrusters), and their means over ``duration`` (None without one)."""
    acts = robot.actuators
    torque = {a.name: float(x) for a, x in zip(acts, dtau) if a.unit == "Nm"}
    force = {a.name: float(x) for a, x in zip(acts, dtau) if a.unit == "N"}
    fin = math.isfinite(duration)
    out = {"torque_impulse_Nms": torque, "mean_torque_Nm": {k: x / duration for k, x in torque.items()} if fin else None}
    if force:
        out["force_impulse_Ns"] = force
        out["mean_force_N"] = {k: x / duration for k, x in force.items()} if fin else None
    return out


# --------------------------------------------------------------------------- planar input
@dataclass(frozen=True)
class ImpactInput:
    """A validated planar impact: everything :func:`evaluate` needs, in SI units."""

    q: tuple[float, ...]
    """Generalized coordinates [x_b, y_b, theta_b, q_1..q_n] (m, rad)."""
    v: tuple[float, ...]
    """Pre-impact velocities dq/dt (m/s, rad/s)."""
    link: int
    """Impacted link, 1..n."""
    point: tuple[float, float]
    """Impact point in the link's frame (x along the axis from the joint, y normal), m."""
    point_kind: str
    """How the point was given: ``tip``, ``cop``, ``along`` (a distance) or ``local`` ([x, y])."""
    impulse: tuple[float, float]
    """Impact impulse on the robot, inertial frame, N s."""
    joints: str | tuple[str, ...]
    """``ic2`` or one mode per joint (``free``, ``locked``, ``actuated``)."""
    dtau: tuple[float, ...]
    """Actuator impulses in ``robot.actuators`` order (N m s, N s for thruster forces)."""
    duration: float = math.nan
    """Impact duration, s (NaN when not given): reports the mean force."""
    omega_bound: float = DEFAULT_OMEGA_BOUND
    """Omega~ bound of the feasible-impact plot (dimensionless)."""
    grid: tuple[int, int] = DEFAULT_GRID
    """Heat-map grid: points along the last link x impact angles."""
    source: str = "<input>"


def impact_input(pf: ProblemFile, overrides: dict | None = None) -> ImpactInput:
    """Validate a planar problem file's ``state:``, ``impact:`` and ``analysis:`` sections with
    ``overrides`` applied (see :func:`sections`).

    Raises
    ------
    ConfigError
        Naming the file (or the command line), the key (or option), what was expected and what arrived.
    """
    robot = pf.robot
    state_node, sec, ana = sections(pf, overrides)
    state, imp, k = read_common(state_node, sec, robot)
    link = robot.links[k - 1]
    point = _planar_point(sec.child("point"), robot, k)
    if imp.angle is None and imp.direction is None:
        require(sec, "angle_deg", "angle_deg (deg from the joint-to-CM line) or direction ([dx, dy])")
    theta_k = state.q[2] + sum(state.q[3:3 + k])
    if imp.angle is not None:
        a = theta_k + link.cm_angle + imp.angle
        u = (math.cos(a), math.sin(a))
    elif imp.direction_axes == "link":
        c, s = math.cos(theta_k), math.sin(theta_k)
        u = (c * imp.direction[0] - s * imp.direction[1], s * imp.direction[0] + c * imp.direction[1])
    else:
        u = imp.direction
    duration = imp.duration if imp.duration is not None else math.nan
    joints, joint_dtau = joint_modes(sec.child("joints", "free"), robot, k)
    dtau = base_impulse(sec, robot, joints) + joint_dtau
    bound, grid = DEFAULT_OMEGA_BOUND, DEFAULT_GRID
    if ana is not None:
        b = ana.optional("omega_bound")
        grid = read_grid(ana.optional("grid"), DEFAULT_GRID, (5, 5), 1001, "[n_s, n_phi]: two integers in 5..1001")
        ana.done()
        if b is not None:
            bound = b.number("ratio", unit="(Omega~ bound)", positive=True, hi=1.0)
    sec.done()
    state_node.done()
    return ImpactInput(q=state.q, v=state.v, link=k, point=point[0], point_kind=point[1],
                       impulse=(imp.impulse * u[0], imp.impulse * u[1]), joints=joints, dtau=dtau,
                       duration=duration, omega_bound=bound, grid=grid, source=str(pf.path))


def _planar_point(node: Node, robot: Robot, k: int) -> tuple[tuple[float, float], str]:
    link = robot.links[k - 1]
    where = f"link {k} (0..{link.length:g} m from its joint along the axis)"
    if node.value == "cop":
        c = np.array(cop_point(robot, k)).ravel()
        if c[0] > link.length + 1e-12:
            raise node.error(f"a point on {where}; its CoP is beyond the link, at {c[0]:.4g} m")
        return (float(c[0]), float(c[1])), "cop"
    if node.value == "tip":
        return (link.length, 0.0), "tip"
    if isinstance(node.value, list):
        (x, y), kind = node.vector(2, "body_offset"), "local"
    elif isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        x, y, kind = node.number("body_offset"), 0.0, "along"
    else:
        raise node.error("tip, cop, a distance in m along the link axis, or [x, y] in the link frame (m) "
                         "(best: spatial robots only)")
    if not 0.0 <= x <= link.length:
        raise node.error(f"a point on {where}", node.value)
    return (x, y), kind


# --------------------------------------------------------------------------- planar result
class AnalysisResult(OptimizeResult):
    """The exact impulsive response of one planar impact (SI units; README "Conventions").

    Attributes
    ----------
    status : Status
        ``success`` (the model was evaluated; bad input raises instead).
    message : str
    timings : dict
        ``read_s`` (validating the input), ``evaluate_s`` (the impulse model), s.
    robot : Robot
    input : ImpactInput
    point : ndarray (2,)
        Impact point, inertial, m.
    impulse : ndarray (2,)
        Impulse P on the robot, inertial, N s.
    modes : tuple of str
        Mode of each joint (``actuated`` for IC2).
    dv : ndarray (nv,)
        Velocity jump: base CM velocity (m/s, inertial), base rate and joint rates (rad/s).
    N, N_local : ndarray (2, n)
        Reaction impulse on link i through joint i, inertial and in link i's frame, N s.
    T : ndarray (n,)
        Moment impulse carried by each joint, N m s: the motor's torque impulse, a brake's, or 0 if free.
    omega, omega_eq7 : ndarray (n,)
        Omega~ = |N_i| / |P| at every joint, exact and by eq. (7) applied link by link (fixed pivots).
    lam : ndarray (n,)
        Brake impulses of locked joints, N m s.
    dtau : ndarray
        Actuator impulses applied, ``robot.actuators`` order.
    kinetic_energy_before, kinetic_energy_after : float
        J.
    dp : ndarray (2,)
        Linear momentum jump, N s.
    dL : float
        Angular momentum jump about the inertial origin, N m s.
    c_id, phi, r_tilde, omega_single : float
        C_ID (eq. 8; NaN along the joint-to-CM line), the impact angle from that line (rad), the
        offset from the CoP (eq. 36/40) and eq. (7) for the impacted link alone on a fixed joint.
    files : tuple of str
        Plot files written.
    """

    @property
    def impulse_norm(self) -> float:
        return float(np.linalg.norm(self.impulse))

    def to_dict(self) -> dict:
        """The JSON of ``preimpact analyze --json`` (README "Outputs / analyze")."""
        r, inp = self.robot, self.input
        k = inp.link
        link = r.links[k - 1]
        joints = r.joint_names
        mode = {"ic2": "ic2"}.get(inp.joints if isinstance(inp.joints, str) else "", None)
        return {
            **header("analysis"), "status": Status(self.status).value, "message": self.message,
            "timings": dict(self.timings), "file": inp.source, "robot": r.name, "robot_kind": "planar",
            "q": named(r.q_keys, inp.q), "v": named(r.v_keys, inp.v),
            "impact": {
                "link": r.link_names[k - 1], "point": inp.point_kind, "point_local_m": list(inp.point),
                "point_m": self.point.tolist(), "direction": (self.impulse / self.impulse_norm).tolist(),
                "impulse_Ns": self.impulse_norm, "impulse_vector_Ns": self.impulse.tolist(),
                "duration_s": finite_or_none(inp.duration), "angle_deg": math.degrees(self.phi),
                "c_id": finite_or_none(self.c_id), "r_tilde": finite_or_none(self.r_tilde),
                "omega_tilde_eq7_single": float(self.omega_single), "l_cop_m": link.l_cop, "c_md": link.c_md,
            },
            "joint_modes": named(joints, [mode or m for m in self.modes]),
            "omega_tilde": named(joints, self.omega.tolist()),
            "omega_tilde_max": float(self.omega.max()),
            "omega_tilde_eq7": named(joints, self.omega_eq7.tolist()),
            "reaction_impulse_Ns": named(joints, self.N.T.tolist()),
            "reaction_impulse_local_Ns": named(joints, self.N_local.T.tolist()),
            "axial_moment_impulse_Nms": named(joints, self.T.tolist()),
            "brake_impulse_Nms": named(joints, self.lam.tolist()),
            "joint_rate_jump_rad_s": named(joints, self.dv[3:].tolist()),
            "v_jump": named(r.v_keys, self.dv.tolist()),
            "base_velocity_jump_m_s": self.dv[0:2].tolist(), "base_rate_jump_rad_s": float(self.dv[2]),
            **actuator_entries(r, self.dtau, inp.duration),
            "momentum_jump_Ns": self.dp.tolist(), "angular_momentum_jump_Nms": float(self.dL),
            "kinetic_energy_before_J": self.kinetic_energy_before, "kinetic_energy_after_J": self.kinetic_energy_after,
            "kinetic_energy_change_J": self.kinetic_energy_after - self.kinetic_energy_before,
            "files": list(self.files),
        }

    def table(self) -> str:
        """The report printed by ``preimpact analyze``."""
        r, inp = self.robot, self.input
        k = inp.link
        link = r.links[k - 1]
        q = inp.q
        joints_deg = ", ".join(f"{math.degrees(a):g}" for a in q[3:])
        rest = "at rest" if not any(inp.v) else "v = [" + ", ".join(f"{x:.4g}" for x in inp.v) + "] (m/s, rad/s)"
        mode = "IC2 (every joint and the base: the same torque impulse)" if inp.joints == "ic2" else \
            ", ".join(f"{nm}: {m}" for nm, m in zip(r.joint_names, self.modes))
        c_id = f"{self.c_id:.4f}" if math.isfinite(self.c_id) else "undefined (impulse along the joint-CM line)"
        r_t = f"{self.r_tilde:.4f}" if math.isfinite(self.r_tilde) else "-"
        given = {"along": f"{inp.point[0]:g} m", "local": f"({inp.point[0]:g}, {inp.point[1]:g}) m"}.get(
            inp.point_kind, inp.point_kind)
        lines = [
            f"impact analysis: robot {r.name!r} ({inp.source})",
            f"  pose: base ({q[0]:g}, {q[1]:g}) m, {math.degrees(q[2]):g} deg; joints [{joints_deg}] deg; {rest}",
            f"  impact on link {k} ({r.link_names[k - 1]}) at {given} (link frame ({inp.point[0]:.4f}, "
            f"{inp.point[1]:.4f}) m, inertial ({self.point[0]:.4f}, {self.point[1]:.4f}) m)",
            f"  impulse {self.impulse_norm:.4g} N s along ({self.impulse[0] / self.impulse_norm:.4f}, "
            f"{self.impulse[1] / self.impulse_norm:.4f}), phi = {math.degrees(self.phi):.2f} deg from the "
            "joint-CM line" + (f"; mean force {self.impulse_norm / inp.duration:.4g} N over {inp.duration:g} s"
                               if math.isfinite(inp.duration) else ""),
            f"  link {k}: l_cop = {link.l_cop:.4f} m, C_MD = {link.c_md:.4f}; C_ID = {c_id}, r~ = {r_t}; "
            f"eq. (7) for link {k} alone: Omega~ = {self.omega_single:.4f}",
            f"  joints: {mode}",
            "",
            f"  {'joint':>8} {'mode':>9} {'N_x local':>11} {'N_y local':>11} {'Omega~':>9} {'Omega~':>9} "
            f"{'torque imp.':>12} {'rate jump':>11}",
            f"  {'':>8} {'':>9} {'N s':>11} {'N s':>11} {'exact':>9} {'eq. (7)':>9} {'N m s':>12} {'rad/s':>11}",
        ]
        shown = ("ic2",) * r.n if inp.joints == "ic2" else self.modes
        for i, nm in enumerate(r.joint_names):
            lines.append(f"  {nm:>8} {shown[i]:>9} {self.N_local[0, i]:>11.4e} {self.N_local[1, i]:>11.4e} "
                         f"{self.omega[i]:>9.4f} {self.omega_eq7[i]:>9.4f} {self.T[i]:>12.4e} {self.dv[3 + i]:>11.4e}")
        lines += [
            "",
            f"  base velocity jump: ({self.dv[0]:.4e}, {self.dv[1]:.4e}) m/s, rate {self.dv[2]:.4e} rad/s",
        ]
        nb = len(self.dtau) - r.n
        if nb:
            base = ", ".join(f"{a.name} {x:.4e}" for a, x in zip(r.actuators[:nb], self.dtau[:nb]))
            lines.append(f"  base actuator impulses: {base} (N s / N m s)")
        lines += [
            f"  momentum jump: linear ({self.dp[0]:.4e}, {self.dp[1]:.4e}) N s, angular about the origin "
            f"{self.dL:.4e} N m s",
            f"  kinetic energy: {self.kinetic_energy_before:.6g} J before, {self.kinetic_energy_after:.6g} J after "
            f"(change {self.kinetic_energy_after - self.kinetic_energy_before:+.4e} J)",
            "  eq. (7) column: each link on a fixed joint (the paper's quasi-static assumption); "
            "exact: free-floating multibody impulse model",
        ]
        return "\n".join(lines)


def evaluate(robot: Robot, inp: ImpactInput) -> AnalysisResult:
    """Evaluate the exact impulse model for ``inp`` on ``robot`` (the parametric Functions of its
    structure, shared through :data:`dynamics.store.STORE`)."""
    t0 = time.perf_counter()
    f = parametric(robot).impact_analysis(inp.link, inp.joints)
    out = f(q=inp.q, v=inp.v, p=inp.point, P=inp.impulse, dtau=inp.dtau, theta=robot.parameter_values())
    a = {key: np.array(val, dtype=float) for key, val in out.items()}
    modes = ("actuated",) * robot.n if inp.joints == "ic2" else tuple(inp.joints)
    return AnalysisResult(
        status=Status.SUCCESS, message="exact impulse model evaluated", timings={"evaluate_s": time.perf_counter() - t0},
        robot=robot, input=inp, point=a["point"].ravel(), impulse=np.array(inp.impulse, dtype=float), modes=modes,
        dv=a["dv"].ravel(), N=a["N"].reshape(2, robot.n), N_local=a["N_local"].reshape(2, robot.n),
        T=a["T"].ravel(), omega=a["omega"].ravel(), omega_eq7=a["omega_eq7"].ravel(), lam=a["lam"].ravel(),
        dtau=a["dtau_applied"].ravel(), kinetic_energy_before=a["T_before"].item(),
        kinetic_energy_after=a["T_after"].item(), dp=a["dp"].ravel(), dL=a["dL"].item(), c_id=a["c_id"].item(),
        phi=a["phi"].item(), r_tilde=a["r_tilde"].item(), omega_single=a["omega_single"].item(), files=())


# --------------------------------------------------------------------------- the library call
def analyze(problem: ProblemFile | str | Path, overrides: dict | None = None):
    """Analyse the impact of a problem file (planar or spatial robot).

    Parameters
    ----------
    problem : ProblemFile, str or Path
        A loaded problem file or its path.
    overrides : dict, optional
        Values replacing the file's keys, keyed by the YAML key (``q_deg``, ``link``, ``point``,
        ``angle_deg``, ``direction``, ``impulse_Ns``, ``joints``, ``omega_bound``): command-line
        strings (``"-90,90"``) or plain values.

    Returns
    -------
    AnalysisResult or planner.spatial_analysis.SpatialAnalysisResult

    Raises
    ------
    ConfigError
        Bad input, naming the file (or the option), the key, what was expected and what arrived.
    """
    t0 = time.perf_counter()
    pf = problem if isinstance(problem, ProblemFile) else ProblemFile(problem, spatial_ok=True)
    if pf.robot.kind == "spatial":
        from .spatial_analysis import evaluate_spatial, spatial_impact_input  # noqa: PLC0415

        inp, evaluate_fn = spatial_impact_input(pf, overrides), evaluate_spatial
    else:
        inp, evaluate_fn = impact_input(pf, overrides), evaluate
    read_s = time.perf_counter() - t0
    res = evaluate_fn(pf.robot, inp)
    res.timings = {"read_s": read_s, **res.timings}
    return res
