"""The two YAML blocks every command shares: ``state:`` and ``impact:``.

``state:`` is a robot state (plan: the initial state; analyze: the pre-impact state;
simulate: the initial state); ``impact:`` is one impact (where, in which direction, how
hard, how long). Each key carries its unit (README "Problem file sections"). A key that
an earlier version used (``initial:``, ``x_b``, ``at``, ``impulse``...) is refused with a
message naming its replacement, never silently ignored.

The readers do not call ``node.done()``: a command reads its own extra keys from the same
node first (``allow``) and then calls it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynamics.errors import ConfigError
from dynamics.schema import Node

#: Old key -> the key that replaced it, per block (and at the top level).
RENAMED_TOP = {"initial": "state", "simulation.q_deg": "state.q_deg"}
RENAMED_STATE = {
    "x_b": "base_position_m", "y_b": "base_position_m", "theta_b_deg": "base_angle_deg",
    "base_position": "base_position_m", "base_velocity": "base_velocity_m_s", "base_rate_deg": "base_rate_deg_s",
    "rates_deg": "dq_deg_s", "v0": "base_velocity_m_s, base_rate_deg_s and dq_deg_s",
    "base_angular_velocity": "base_angular_velocity_deg_s",
}
RENAMED_IMPACT = {
    "at": "point", "offset": "point", "impulse": "impulse_Ns", "force": "force_N", "duration": "duration_s",
    "start": "start_s", "x_b": "state.base_position_m", "y_b": "state.base_position_m",
    "theta_b_deg": "state.base_angle_deg", "q_deg": "state.q_deg", "base_position": "state.base_position_m",
    "base_rpy_deg": "state.base_rpy_deg", "rates_deg": "state.dq_deg_s", "base_velocity": "state.base_velocity_m_s",
    "base_rate_deg": "state.base_rate_deg_s",
}
#: Output step keys of earlier versions.
RENAMED_STEP = {"dt_out": "output_step_s", "step": "output_step_s"}


def renamed(node: Node | None, table: dict[str, str], where: str | None = None) -> None:
    """Raise a ConfigError naming the new key when ``node`` holds a key of ``table``."""
    if node is None or not isinstance(node.value, dict):
        return
    for old, new in table.items():
        if old in node.value:
            key = f"{node.key}.{old}" if node.key else old
            target = new if "." in new or not (where or node.key) else f"{where or node.key}.{new}"
            raise ConfigError(node.source, key, f"the key {target}",
                              raw=f"this key was renamed: use {target} (units in the key; README "
                                  f"'Problem file sections')")


# ---------------------------------------------------------------------- state
@dataclass(frozen=True)
class State:
    """A robot state in model order and SI units."""

    q: tuple[float, ...]
    """Generalized coordinates (planar: x_b, y_b, theta_b, q_1..q_n in m and rad; spatial: base
    position, unit quaternion x, y, z, w, joint angles)."""
    v: tuple[float, ...]
    """Generalized velocities (planar: m/s, rad/s; spatial: base linear and angular velocity in
    BASE axes, then joint rates)."""


def _rpy_quaternion(rpy) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def _rotation(quat) -> np.ndarray:
    x, y, z, w = quat
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _check_joint_limits(node: Node, robot, q) -> None:
    for i, (x, link) in enumerate(zip(q, robot.links)):
        if not link.q_min <= x <= link.q_max:
            raise ConfigError(node.source, f"{node.key}[{i}]",
                              f"an angle within joint {robot.joint_names[i]}'s limits [{math.degrees(link.q_min):g}, "
                              f"{math.degrees(link.q_max):g}] deg", math.degrees(x))


def read_state(node: Node | None, robot, *, key: str = "state", require_q: bool = True,
               check_limits: bool = True) -> State:
    """Read a ``state:`` block for ``robot`` (planar or spatial); missing rates are 0.

    Planar keys: ``base_position_m [x, y]``, ``base_angle_deg``, ``q_deg [n]``,
    ``base_velocity_m_s [vx, vy]``, ``base_rate_deg_s``, ``dq_deg_s [n]``. Spatial keys:
    ``base_position_m [x, y, z]``, ``base_rpy_deg [roll, pitch, yaw]`` or
    ``base_quaternion_xyzw``, ``q_deg``, ``base_velocity_m_s`` and ``base_angular_velocity_deg_s``
    (world axes), ``dq_deg_s``. The caller calls ``node.done()``.
    """
    n = robot.n
    spatial = getattr(robot, "kind", "planar") == "spatial"
    if node is None:
        if require_q:
            raise ConfigError("<problem>", key, "a state section (at least q_deg)",
                              raw="expected a state section (at least q_deg), got nothing (missing required section)")
        node = Node({}, "<problem>", key)
    node.mapping()
    renamed(node, RENAMED_STATE)
    q_node = node.child("q_deg") if require_q else node.child("q_deg", [0.0] * n)
    qj = [math.radians(x) for x in q_node.number_list("angle", length=n)]
    if check_limits:
        _check_joint_limits(q_node, robot, qj)
    dq = [math.radians(x) for x in node.child("dq_deg_s", [0.0] * n).number_list("rate", length=n)]
    if not spatial:
        for k in ("base_rpy_deg", "base_quaternion_xyzw", "base_angular_velocity_deg_s"):
            node.reject(k, "for a planar robot (base_angle_deg, base_rate_deg_s)")
        pos = node.child("base_position_m", [0.0, 0.0]).vector(2, "position")
        th = math.radians(node.child("base_angle_deg", 0.0).number("angle"))
        vb = node.child("base_velocity_m_s", [0.0, 0.0]).vector(2, "velocity")
        wb = math.radians(node.child("base_rate_deg_s", 0.0).number("rate"))
        return State(q=(*pos, th, *qj), v=(*vb, wb, *dq))
    for k in ("base_angle_deg", "base_rate_deg_s"):
        node.reject(k, "for a spatial robot (base_rpy_deg, base_angular_velocity_deg_s)")
    pos = node.child("base_position_m", [0.0, 0.0, 0.0]).vector(3, "position")
    rpy = node.optional("base_rpy_deg")
    quat = node.optional("base_quaternion_xyzw")
    if rpy is not None and quat is not None:
        raise quat.error("either base_rpy_deg or base_quaternion_xyzw, not both")
    if quat is not None:
        qv = np.array(quat.vector(4, unit="(unitless)", lo=-1.0, hi=1.0))
        norm = float(np.linalg.norm(qv))
        if abs(norm - 1.0) > 1e-6:
            raise quat.error(f"a unit quaternion [x, y, z, w] (norm 1 within 1e-6; this one has norm {norm:.9g})")
        qv = qv / norm
    else:
        angles = rpy.vector(3, "angle") if rpy is not None else (0.0, 0.0, 0.0)
        qv = _rpy_quaternion([math.radians(a) for a in angles])
    R = _rotation(qv)
    v_world = np.array(node.child("base_velocity_m_s", [0.0, 0.0, 0.0]).vector(3, "velocity"))
    w_world = np.radians(node.child("base_angular_velocity_deg_s", [0.0, 0.0, 0.0]).vector(3, "rate"))
    # the model's base velocities are in base axes (Pinocchio's free-flyer convention)
    vb, wb = R.T @ v_world, R.T @ w_world
    return State(q=(*pos, *map(float, qv), *qj), v=(*map(float, vb), *map(float, wb), *dq))


# ---------------------------------------------------------------------- impact
@dataclass(frozen=True)
class PointSpec:
    """Where on the struck link the impact is: the keyword or the number as given."""

    kind: str
    """``tip``, ``cop``, ``best``, ``along`` (``value``: m from the link's joint along its axis)
    or ``local`` (``value``: [x, y(, z)] in the link frame, m)."""
    value: tuple[float, ...] = ()


@dataclass(frozen=True)
class ImpactBlock:
    """An ``impact:`` block as read (SI units; None where the key was absent)."""

    link: int | None
    """0-based index of the struck link (None: the last)."""
    point: PointSpec | None
    angle: float | None
    """Planar impact angle phi from the link's joint-to-CM line, counter-clockwise, rad."""
    direction: tuple[float, ...] | None
    """Unit direction of the impulse on the robot (``direction_axes`` frame)."""
    direction_axes: str
    """``world`` or ``link``."""
    impulse: float | None
    """Impulse magnitude, N s (``force_N`` x ``duration_s`` when a force was given)."""
    force: float | None
    """Force magnitude, N, when given."""
    duration: float | None
    """Duration, s."""
    shape: str | None
    """``rect`` or ``half_sine``."""
    start: float | None
    """Start time, s."""
    frame: str | None
    """``space`` (direction fixed in space) or ``link`` (turns with the link)."""


IMPACT_KEYS = ("link", "point", "angle_deg", "direction", "direction_axes", "impulse_Ns", "force_N", "duration_s",
               "shape", "start_s", "frame")
PULSE_SHAPES = ("rect", "half_sine")


def _link_index(node: Node, robot) -> int:
    v = node.value
    if isinstance(v, str):
        if v in robot.link_names:
            return robot.link_names.index(v)
        raise node.error(f"a link number 1..{robot.n} or a link name ({', '.join(robot.link_names)})")
    return node.integer(lo=1, hi=robot.n) - 1


def _point(node: Node, dim: int) -> PointSpec:
    v = node.value
    if isinstance(v, str):
        if v in ("tip", "cop", "best"):
            return PointSpec(v)
        raise node.error(f"tip, cop, best, a distance in m along the link, or [{', '.join('xyz'[:dim])}] in the "
                         f"link frame, m")
    if isinstance(v, list):
        return PointSpec("local", node.vector(dim, "body_offset"))
    return PointSpec("along", (node.number("body_offset"),))


def read_impact(node: Node | None, robot, *, require: tuple[str, ...] = (), allow: tuple[str, ...] = IMPACT_KEYS,
                key: str = "impact") -> ImpactBlock:
    """Read an ``impact:`` block; ``require`` names keys that must be there (``impulse_Ns`` means
    an impulse or a force with a duration), ``allow`` the keys this command accepts (others of
    :data:`IMPACT_KEYS` are refused with the reason). The caller calls ``node.done()``."""
    if node is None:
        raise ConfigError("<problem>", key, "an impact section",
                          raw="expected an impact section, got nothing (missing required section)")
    node.mapping()
    renamed(node, RENAMED_IMPACT)
    for k in IMPACT_KEYS:
        if k not in allow:
            node.reject(k, "in this command's impact section")
    spatial = getattr(robot, "kind", "planar") == "spatial"
    dim = 3 if spatial else 2
    for k in require:
        if k == "impulse_Ns":
            if not (node.has("impulse_Ns") or node.has("force_N")):
                raise node.error("impulse_Ns (N s), or force_N (N) with duration_s (s)", key=f"{node.key}.impulse_Ns")
        elif not node.has(k):
            raise node.error("this required key", key=f"{node.key}.{k}")

    def opt(name, fn):
        sub = node.optional(name) if name in allow else None
        return fn(sub) if sub is not None else None

    link = opt("link", lambda s: _link_index(s, robot))
    point = opt("point", lambda s: _point(s, dim))
    angle = opt("angle_deg", lambda s: math.radians(s.number("angle")))
    direction = None
    dnode = node.optional("direction") if "direction" in allow else None
    if dnode is not None:
        if angle is not None:
            raise dnode.error("either angle_deg or direction, not both")
        d = np.array(dnode.vector(dim, unit="(a direction)", lo=-1e6, hi=1e6))
        nrm = float(np.linalg.norm(d))
        if nrm < 1e-12:
            raise dnode.error("a non-zero direction vector")
        direction = tuple(float(x) for x in d / nrm)
    axes = (node.child("direction_axes", "world").string(("world", "link"))
            if "direction_axes" in allow else "world")
    imp = node.optional("impulse_Ns") if "impulse_Ns" in allow else None
    force = node.optional("force_N") if "force_N" in allow else None
    dur = opt("duration_s", lambda s: s.number("duration"))
    if imp is not None and force is not None:
        raise force.error("either impulse_Ns or force_N (with duration_s), not both")
    impulse = f = None
    if imp is not None:
        impulse = imp.number("impulse", positive=True)
    elif force is not None:
        f = force.number("force", positive=True)
        if dur is None:
            raise node.error("duration_s (s) together with force_N", key=f"{node.key}.duration_s")
        impulse = f * dur
    shape = opt("shape", lambda s: s.string(PULSE_SHAPES))
    start = opt("start_s", lambda s: s.number("time"))
    frame = opt("frame", lambda s: s.string(("space", "link")))
    return ImpactBlock(link, point, angle, direction, axes, impulse, f, dur, shape, start, frame)
