"""The spatial planning problem: a validated, immutable description of stage 1 for a spatial robot.

A spatial plan problem file holds ``robot:`` (a spatial robot, inline or a path) and the
sections below (README.md, "Spatial planning"); every key is checked here and a bad value
stops the tool with one line naming the file, the key, what was expected and what arrived::

    state:       base_position_m [x, y, z], base_rpy_deg [r, p, y] (or base_quaternion_xyzw),
                 q_deg [n], base_velocity_m_s [3] (world axes), base_angular_velocity_deg_s [3]
                 (world axes), dq_deg_s [n]; missing rates are 0, a missing q_deg is an error
    target:      point_m [x, y, z] (at t = 0), normal [3] (outward surface normal, normalised here),
                 cone_half_angle_deg (admissible impulse directions about the normal; 0: along it),
                 velocity_m_s [3] (constant; stage 1 strikes point_m + velocity_m_s x the contact time),
                 approach_speed_m_s (stage 2: speed of the contact point relative to the target at
                 contact, along -normal; required for stage 2, no default), shape: none | sphere
                 (radius_m) | box (size_m) | halfspace (the target's body for the collision model)
    contact:     segment_m: [s_min, s_max] along the last link's contact segment from its start,
                 or "tip" (its end point); the capsule radius is the robot's contact_radius
    impact:      impulse_Ns, or force_N with duration_s; duration_s; joints: free | locked | a list
    guidelines:  normal_links / normal_impact {tolerance_deg, hard, weight}
                 cop {tolerance_m, hard, weight}
                 omega_bound {bound (one or n values), tolerance, hard, weight}
                 moment_bound {bound_m (one or n values), tolerance_m, hard, weight}
                 base_jump {bound_m_s, tolerance_m_s, hard, weight}
                 base_rate_jump {bound_deg_s, tolerance_deg_s, hard, weight}
                 joint_at_cop: accepted, reported not applicable (planar design guideline)
    base:        position: fixed | cm | free | {box_m: [[x_lo, x_hi], [y_lo, y_hi], [z_lo, z_hi]]},
                 attitude_tolerance_deg (the base attitude within it of the state's, per quaternion
                 component; default: free),
                 time_s (contact time of a stage-1-only file: where momentum carries the system CM
                 for ``cm``; with a horizon section the contact time is horizon.final_time_s)
    objective:   omega_weights [n], base_jump_weight
    solver:      max_iter, tol (stage 1's Ipopt), compile, ocp: ipopt | fatrop (stage 2)
    horizon:     final_time_s (the approach duration = the contact time; required for stage 2),
                 intervals (default 50, <= 400), stages (Radau stages, default 3, <= 5)
    approach:    pose_tolerance_deg (default 0.01), effort_weight (default 1), smooth_weight (1e-4)
    collision:   clearance_m, radius_m (one value or per link name), base_box {size, xyz}, base
                 (true: keep the links off the base box), exempt_s (planner.collision)
    controllers: the simulation check's IC2 controller, as in a spatial simulate file: run: [one of
                 ic2, ic2-couple, ic2-ls, ic2-hold, ...] and its settings (ic2: {mu, post, ...});
                 default: ic2 when the last link has a CoP, ic2-ls otherwise, default settings

The horizon, approach and collision keys and target.approach_speed_m_s / shape are those of the
spatial approach file (:func:`planner.spatial_approach.load_spatial_approach`), one key per quantity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dynamics.errors import ConfigError
from dynamics.schema import Node
from dynamics.spatial.model import SpatialRobot

from .blocks import read_state
from .config import ProblemFile

#: Equality guidelines (residual driven into [-tol, tol]) and bound guidelines (value <= bound + tol).
EQUALITY = ("normal_links", "normal_impact", "cop")
BOUNDS = ("omega_bound", "moment_bound", "base_jump", "base_rate_jump")
#: Planar guidelines with no 3-D meaning: accepted, reported not applicable.
NOT_APPLICABLE_ALWAYS = ("joint_at_cop",)
GUIDELINES = EQUALITY + BOUNDS + NOT_APPLICABLE_ALWAYS
#: Sections a spatial plan problem reads.
SECTIONS = ("state", "target", "contact", "impact", "guidelines", "base", "objective", "solver", "horizon",
            "approach", "collision", "controllers")
#: Impact pulse shapes of the simulation check (planner.spatial_simulation.SpatialPulse.shape).
SHAPES = ("rect", "half_sine")
#: Largest Ipopt iteration count (bounds the work of one solve).
MAX_ITERATIONS = 5000
JOINT_MODES = ("free", "locked")


@dataclass(frozen=True)
class SpatialTarget:
    """The struck point with its outward surface normal."""

    point: tuple[float, float, float]
    """Inertial point at contact, m (``point_m`` + ``velocity_m_s`` x ``base.time_s``)."""
    normal: tuple[float, float, float]
    """Outward unit surface normal (the impulse on the robot points along it), inertial."""
    cone_half_angle: float = 0.0
    """Half-angle of the admissible impulse directions about the normal, rad (0: along the normal)."""


@dataclass(frozen=True)
class SpatialContact:
    """Where the last link may be struck: a station on its contact segment (capsule axis)."""

    s_min: float
    """Smallest distance along the segment from its start, m."""
    s_max: float
    """Largest distance along the segment from its start, m."""


@dataclass(frozen=True)
class SpatialGuideline:
    """One guideline: tolerance (residual units, SI), hard (constraint) or soft (weighted slack)."""

    name: str
    tolerance: float
    hard: bool
    weight: float = 1.0e3
    bound: tuple[float, ...] = ()


@dataclass(frozen=True)
class SpatialBasePlacement:
    """Where the impact pose may put the base frame origin: fixed (at the state's), cm (the system
    CM where momentum conservation carries it by ``time``), free, or a box."""

    position: str = "fixed"
    box: tuple[tuple[float, float], ...] | None = None
    """[[x_lo, x_hi], [y_lo, y_hi], [z_lo, z_hi]], m (position ``box``)."""
    time: float = 0.0
    """Time from the state to contact, s (the ``cm`` placement and a moving target)."""
    attitude_tolerance: float | None = None
    """Largest base rotation from the state's attitude at the impact pose, rad, imposed per quaternion
    component (abs(q_i - q0_i) <= sin(tolerance / 2)); None: the attitude is free. A satellite's
    wheels can turn the base only so far during the approach: stage 2 needs a reachable attitude."""


@dataclass(frozen=True)
class SpatialPlanProblem:
    """Everything the spatial stage 1 needs, validated (SI units)."""

    robot: SpatialRobot
    source: str
    q0: tuple[float, ...]
    """Initial configuration (nq: position, unit quaternion x y z w, joints), m / rad."""
    v0: tuple[float, ...]
    """Initial velocity (nv, base velocities in base axes), m/s, rad/s."""
    target: SpatialTarget
    contact: SpatialContact
    impulse: float
    """Impulse magnitude, N s."""
    duration: float
    """Impact duration, s (nan when not given)."""
    joint_modes: tuple[str, ...]
    """free or locked per joint, during the impact."""
    guidelines: dict[str, SpatialGuideline]
    base: SpatialBasePlacement
    omega_weights: tuple[float, ...]
    base_jump_weight: float = 1.0
    max_iter: int = 200
    tol: float = 1.0e-10
    compile: bool = True
    cm_target: tuple[float, float, float] | None = None
    """System CM at contact (base position ``cm``): c0 + p0 / m_total * time, m; None otherwise."""
    notes: tuple[str, ...] = field(default_factory=tuple)
    # ---- stage 2 (the approach) and the simulation check; see SpatialStage2
    stage2: "SpatialStage2 | None" = None
    """The approach settings; None in a stage-1-only problem (no horizon section)."""
    impact_shape: str = "rect"
    """Pulse shape of the simulation check: ``rect`` or ``half_sine``."""
    check_controller: object = None
    """The simulation check's :class:`planner.spatial_controllers.SpatialController` (an IC2 kind);
    None: ``ic2`` when the last link has a CoP, ``ic2-ls`` otherwise."""

    @property
    def q_min(self) -> np.ndarray:
        return np.array([l.q_min for l in self.robot.links])

    @property
    def q_max(self) -> np.ndarray:
        return np.array([l.q_max for l in self.robot.links])


@dataclass(frozen=True)
class SpatialStage2:
    """The approach (stage 2) settings of a spatial plan problem (README "Spatial planning")."""

    final_time: float
    """Approach duration T = the contact time, s (``horizon.final_time_s``)."""
    approach_speed: float
    """Speed of the contact point relative to the target at contact, along -normal, m/s (required
    with a horizon section: no default)."""
    target_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Target velocity, inertial, m/s."""
    target_shape: str = "none"
    """Target body for the collision model: none, sphere, box or halfspace."""
    target_size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Sphere radius (first entry) or box edge lengths, m."""
    intervals: int = 50
    """Collocation intervals N."""
    stages: int = 3
    """Radau stages per interval."""
    pose_tolerance: float = math.radians(0.01)
    """Largest joint and attitude deviation from the impact pose at T, rad."""
    effort_weight: float = 1.0
    """Weight of the effort integral."""
    smooth_weight: float = 1.0e-4
    """Weight of the squared joint accelerations' integral."""
    collision: object = None
    """A :class:`planner.collision.CollisionModel` or None."""
    solver: str = "ipopt"
    """OCP solver: ipopt or fatrop (``solver.ocp``)."""


# ---------------------------------------------------------------------- reading
def _missing(source: str, key: str, expected: str) -> ConfigError:
    return ConfigError(source, key, expected, raw=f"expected {expected}, got nothing (missing required section)")


def _opt(node: Node, name: str, default, **kw) -> float:
    sub = node.optional(name)
    return sub.number(**kw) if sub is not None else default


def _opt_bool(node: Node, name: str, default: bool) -> bool:
    sub = node.optional(name)
    return sub.boolean() if sub is not None else default


def _rotation(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def quat_matrix(quat) -> np.ndarray:
    """Rotation of the unit quaternion [x, y, z, w]."""
    x, y, z, w = np.asarray(quat, float) / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_quat(R) -> np.ndarray:
    """Unit quaternion [x, y, z, w] (w >= 0) of the rotation matrix R (Shepperd's method)."""
    R = np.asarray(R, float)
    tr = np.trace(R)
    k = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        w = math.sqrt(1 + tr) / 2
        q = [(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w), w]
    else:
        i, j, l = [(0, 1, 2), (1, 2, 0), (2, 0, 1)][k - 1]
        x = math.sqrt(max(1 + R[i, i] - R[j, j] - R[l, l], 0.0)) / 2
        qv = [0.0, 0.0, 0.0]
        qv[i] = x
        qv[j] = (R[j, i] + R[i, j]) / (4 * x)
        qv[l] = (R[l, i] + R[i, l]) / (4 * x)
        w = (R[l, j] - R[j, l]) / (4 * x)
        q = qv + [w]
    q = np.asarray(q)
    return q * (1 if q[3] >= 0 else -1) / np.linalg.norm(q)


def _state(node: Node | None, robot: SpatialRobot, source: str) -> tuple[tuple, tuple]:
    if node is None:
        raise _missing(source, "state", "a state section (at least q_deg)")
    st = read_state(node, robot)
    node.done()
    return tuple(float(x) for x in st.q), tuple(float(x) for x in st.v)


def _target(node: Node | None, source: str, time: float, stage2: bool) -> tuple[SpatialTarget, dict]:
    """The stage-1 target (its point at the contact time) and the stage-2 keys of the section."""
    if node is None:
        raise _missing(source, "target", "a target section (point_m, normal)")
    node.mapping()
    node.reject("point", "(renamed point_m)")
    node.reject("approach_speed", "(renamed approach_speed_m_s)")
    node.reject("velocity", "(renamed velocity_m_s)")
    point = np.asarray(node.child("point_m").vector(3, "position"))
    nn = node.child("normal")
    nrm = np.asarray(nn.vector(3, unit="(a direction)", lo=-1e6, hi=1e6))
    if np.linalg.norm(nrm) < 1e-12:
        raise nn.error("a non-zero direction vector")
    cone = math.radians(_opt(node, "cone_half_angle_deg", 0.0, kind="angle", nonneg=True, hi=89.0))
    vel = np.asarray(node.child("velocity_m_s", [0.0] * 3).vector(3, "velocity"))
    extra: dict = {"target_velocity": tuple(float(x) for x in vel)}
    sp = node.optional("approach_speed_m_s")
    if sp is not None:
        extra["approach_speed"] = sp.number("velocity", positive=True)
    elif stage2:
        exp = ("the approach speed in m/s (the contact point's speed relative to the target at contact, along "
               "-normal) for stage 2 (the horizon section)")
        raise ConfigError(source, f"{node.key}.approach_speed_m_s", exp, raw=f"expected {exp}, got nothing (missing "
                          "required key; no default)")
    from . import collision as _col  # noqa: PLC0415

    sh = node.optional("shape")
    shape = sh.string(_col.TARGET_SHAPES) if sh is not None else "none"
    size = (0.0, 0.0, 0.0)
    if shape == "sphere":
        size = (node.child("radius_m").number("length", positive=True), 0.0, 0.0)
    elif shape == "box":
        size = tuple(node.child("size_m").vector(3, "length", positive=True))
    extra.update(target_shape=shape, target_size=tuple(float(x) for x in size))
    node.done()
    at = point + vel * time
    return SpatialTarget(tuple(float(x) for x in at), tuple(float(x) for x in nrm / np.linalg.norm(nrm)), cone), extra


def _horizon(node: Node | None) -> dict | None:
    if node is None:
        return None
    from .spatial_approach import MAX_INTERVALS, MAX_STAGES  # noqa: PLC0415

    node.mapping()
    node.reject("T", "(renamed final_time_s)")
    node.reject("N", "(renamed intervals)")
    out = dict(final_time=node.child("final_time_s").number("time", positive=True),
               intervals=node.child("intervals", 50).integer(lo=1, hi=MAX_INTERVALS),
               stages=node.child("stages", 3).integer(lo=1, hi=MAX_STAGES))
    node.done()
    return out


def _approach(node: Node | None) -> dict:
    if node is None:
        return {}
    node.mapping()
    out = dict(pose_tolerance=math.radians(node.child("pose_tolerance_deg", 0.01).number("angle", positive=True)),
               effort_weight=node.child("effort_weight", 1.0).number("weight"),
               smooth_weight=node.child("smooth_weight", 1e-4).number("weight"))
    node.done()
    return out


def read_collision(node: Node | None, robot: SpatialRobot, shape: str, size) -> object:
    """The collision model of the ``collision:`` section (the keys of the spatial approach file)."""
    if node is None:
        return None
    from . import collision as _col  # noqa: PLC0415

    node.mapping()
    clr = node.child("clearance_m", 0.0).number("length", nonneg=True)
    r_n = node.optional("radius_m")
    radii = None
    if r_n is not None:
        if isinstance(r_n.value, dict):
            r_n.mapping()
            radii = tuple(r_n.child(name).number("body_offset", nonneg=True) if r_n.has(name) else l.collision_radius
                          for name, l in zip(robot.link_names, robot.links))
            r_n.done()
        else:
            radii = (r_n.number("body_offset", nonneg=True),) * robot.n
    ex_n = node.optional("exempt_s")
    box, box_xyz = robot.base.collision_box, robot.base.collision_box_xyz
    bb_n = node.optional("base_box")
    if bb_n is not None:   # the problem's base box replaces the robot file's
        from dynamics.spatial.loader import collision_box  # noqa: PLC0415

        cb = collision_box(bb_n)
        box, box_xyz = cb["collision_box"], cb["collision_box_xyz"]
    base_on = node.child("base", True).boolean()
    exempt = ex_n.number("time", nonneg=True) if ex_n is not None else None
    node.done()
    return _col.model_for(robot, clr, radii=radii, base_box=box if base_on else None, base_box_xyz=box_xyz,
                          target_shape=shape, target_size=size, exempt_time=exempt)


def segment_length(robot: SpatialRobot) -> float:
    a, b = (np.asarray(x, float) for x in robot.links[-1].contact_segment)
    return float(np.linalg.norm(b - a))


def _contact(node: Node | None, robot: SpatialRobot) -> SpatialContact:
    L = segment_length(robot)
    if node is None:
        return SpatialContact(0.0, L)
    node.mapping()
    node.reject("segment", "(renamed segment_m)")
    lk = node.optional("link")
    if lk is not None and lk.value not in (robot.n, robot.links[-1].name):
        raise lk.error(f"the last link ({robot.n} or {robot.links[-1].name!r}): the impact pose strikes the last link")
    seg = node.child("segment_m", [0.0, L])
    node.done()
    if seg.value == "tip":
        return SpatialContact(L, L)
    if isinstance(seg.value, str):
        raise seg.error('"tip" or [s_min, s_max] in m')
    lo, hi = seg.vector(2, "body_offset")
    if not (0.0 <= lo <= hi <= L + 1e-12):
        raise seg.error(f"[s_min, s_max] in m with 0 <= s_min <= s_max <= the contact segment's length {L:g}")
    return SpatialContact(lo, min(hi, L))


def _impact(node: Node | None, robot: SpatialRobot, source: str) -> tuple[float, float, tuple[str, ...], str]:
    if node is None:
        raise _missing(source, "impact", "an impact section (impulse_Ns, or force_N and duration_s)")
    node.mapping()
    for old, new in (("impulse", "impulse_Ns"), ("force", "force_N"), ("duration", "duration_s")):
        node.reject(old, f"(renamed {new})")
    imp, force, dur = node.optional("impulse_Ns"), node.optional("force_N"), node.optional("duration_s")
    jn = node.child("joints", "free")
    sh = node.optional("shape")
    shape = sh.string(SHAPES) if sh is not None else "rect"
    node.done()
    duration = dur.number("duration") if dur is not None else math.nan
    if imp is not None and force is not None:
        raise force.error("either impulse_Ns or force_N (with duration_s), not both")
    if imp is not None:
        P = imp.number("impulse", positive=True)
    elif force is not None:
        if dur is None:
            raise node.error("duration_s (s) together with force_N", key=f"{node.key}.duration_s")
        P = force.number("force", positive=True) * duration
    else:
        raise node.error("impulse_Ns (N s) or force_N (N) with duration_s (s)", key=f"{node.key}.impulse_Ns")
    if isinstance(jn.value, list):
        modes = tuple(x.string(JOINT_MODES) for x in jn.items())
        if len(modes) != robot.n:
            raise jn.error(f"a list of {robot.n} joint modes (free or locked)")
    else:
        if jn.value in ("ic2", "ls", "actuated"):
            raise jn.error("free or locked (the spatial IC2 pose planning is not built yet)")
        modes = (jn.string(JOINT_MODES),) * robot.n
    return P, duration, modes, shape


#: name: (tolerance key, tolerance kind, scale of the YAML value to SI, default tolerance, default hard,
#:        bound key, bound kind, bound scale)
_GL = {
    "normal_links": ("tolerance_deg", "angle", None, 0.01, True, None, None, 1.0),
    "normal_impact": ("tolerance_deg", "angle", None, 0.01, True, None, None, 1.0),
    "cop": ("tolerance_m", "body_offset", 1.0, 1e-4, False, None, None, 1.0),
    "joint_at_cop": ("tolerance_m", "body_offset", 1.0, 1e-3, False, None, None, 1.0),
    "omega_bound": ("tolerance", "ratio", 1.0, 0.0, True, "bound", "ratio", 1.0),
    "moment_bound": ("tolerance_m", "body_offset", 1.0, 0.0, True, "bound_m", "body_offset", 1.0),
    "base_jump": ("tolerance_m_s", "velocity", 1.0, 0.0, True, "bound_m_s", "velocity", 1.0),
    "base_rate_jump": ("tolerance_deg_s", "rate", math.pi / 180, 0.0, True, "bound_deg_s", "rate", math.pi / 180),
}


def _guidelines(node: Node | None, robot: SpatialRobot) -> dict[str, SpatialGuideline]:
    out: dict[str, SpatialGuideline] = {}
    if node is None:
        return out
    node.mapping()
    for name, (tkey, tkind, tscale, tdef, hdef, bkey, bkind, bscale) in _GL.items():
        g = node.optional(name)
        if g is None or g.value is False:
            continue
        if g.value is True:
            g = Node({}, g.source, g.key, g.base_dir)
        g.mapping()
        for old in ("tolerance", "bound") if name not in ("omega_bound",) else ():
            if old != tkey and old != bkey:
                g.reject(old, f"(for {name} the keys are {tkey}" + (f" and {bkey})" if bkey else ")"))
        tol = _opt(g, tkey, tdef, kind=tkind, nonneg=True)
        if tkey == "tolerance_deg":
            if tol >= 90.0:
                raise g.child(tkey).error("a tolerance below 90 deg")
            tol = math.sin(math.radians(tol))  # residuals are cosines of angles meant to be 90 deg
        else:
            tol *= tscale
        hard = _opt_bool(g, "hard", hdef)
        weight = _opt(g, "weight", 1.0e3, kind="weight", positive=True)
        bound: tuple[float, ...] = ()
        if bkey is not None:
            b = g.child(bkey)
            per_joint = name in ("omega_bound", "moment_bound")
            if per_joint and isinstance(b.value, list):
                bound = tuple(x * bscale for x in b.number_list(bkind, length=robot.n, nonneg=True))
            else:
                bound = (b.number(bkind, nonneg=True) * bscale,) * (robot.n if per_joint else 1)
        g.done()
        out[name] = SpatialGuideline(name, tol, hard, weight, bound)
    node.done()
    return out


def _base(node: Node | None, source: str, contact_time: float | None = None) -> SpatialBasePlacement:
    """``contact_time``: horizon.final_time_s when the file has a horizon (base.time_s is then refused:
    one key per quantity)."""
    if node is None:
        return SpatialBasePlacement(time=0.0 if contact_time is None else contact_time)
    node.mapping()
    node.reject("actuation", "in a spatial plan problem (the robot's base section sets it)")
    if contact_time is not None:
        node.reject("time_s", "with a horizon section (the contact time is horizon.final_time_s)")
    pos = node.child("position", "fixed")
    time = _opt(node, "time_s", 0.0, kind="time") if contact_time is None else contact_time
    at_n = node.optional("attitude_tolerance_deg")
    att = math.radians(at_n.number("angle", positive=True, hi=180.0)) if at_n is not None else None
    node.done()
    if isinstance(pos.value, dict):
        bn = pos.child("box_m")
        pos.done()
        rows = list(bn.items()) if isinstance(bn.value, list) else []
        if len(rows) != 3:
            raise bn.error("[[x_lo, x_hi], [y_lo, y_hi], [z_lo, z_hi]] in m")
        box = tuple(r.vector(2, "position") for r in rows)
        for r, (lo, hi) in zip(rows, box):
            if not lo <= hi:
                raise r.error("[lo, hi] in m with lo <= hi")
        return SpatialBasePlacement("box", box, time, att)
    return SpatialBasePlacement(pos.string(("fixed", "cm", "free")), None, time, att)


def _check_controller(node: Node | None):
    """The one IC2 controller of a ``controllers:`` section (the simulation check), or None."""
    if node is None:
        return None
    from .spatial_controllers import controllers_from_node  # noqa: PLC0415

    ctrls = controllers_from_node(node, default=("ic2",))
    if len(ctrls) != 1 or ctrls[0].kind != "ic2":
        got = ", ".join(c.name for c in ctrls)
        raise ConfigError(node.source, f"{node.key}.run", "one IC2 controller (ic2, ic2-couple, ic2-ls, ic2-hold, ...) "
                          "for the plan's simulation check", raw="expected one IC2 controller (ic2, ic2-couple, "
                          f"ic2-ls, ic2-hold, ...) for the plan's simulation check, got [{got}]")
    return ctrls[0]


def system_cm_target(robot: SpatialRobot, q0, v0, time: float) -> np.ndarray:
    """Where momentum conservation puts the system CM after ``time`` s: c0 + p0 / m_total * time."""
    from dynamics.spatial import SpatialMultibody  # noqa: PLC0415

    mb = SpatialMultibody(robot)
    c0 = np.array(mb.system_cm(q0)).ravel()
    p0 = np.array(mb.momentum(q0, v0)[0]).ravel()
    return c0 + p0 / robot.total_mass * time


def spatial_problem_from_pf(pf: ProblemFile) -> SpatialPlanProblem:
    """Validate the plan sections of a loaded spatial problem file."""
    src = str(pf.path)
    robot = pf.robot
    if getattr(robot, "kind", "planar") != "spatial":
        raise ConfigError(src, "robot.kind", "a spatial robot", "planar")
    for key in pf.sections():
        if key not in SECTIONS:
            raise ConfigError(src, key, "a section of a spatial plan problem (" + ", ".join(SECTIONS) + ")",
                              raw=f"expected a section of a spatial plan problem ({', '.join(SECTIONS)}), "
                                  f"got {key!r}" + (" (renamed state)" if key == "initial" else ""))
    sec = pf.section
    hz = _horizon(sec("horizon"))
    base = _base(sec("base"), src, None if hz is None else hz["final_time"])
    q0, v0 = _state(sec("state"), robot, src)
    target, t_extra = _target(sec("target"), src, base.time, hz is not None)
    contact = _contact(sec("contact"), robot)
    P, duration, modes, shape = _impact(sec("impact"), robot, src)
    stage2 = None
    if hz is None:
        for name in ("approach", "collision"):
            if sec(name) is not None:
                raise ConfigError(src, name, "a horizon section (final_time_s) with it (the approach, stage 2)",
                                  raw=f"expected a horizon section (final_time_s) with {name} (the approach, "
                                      "stage 2), got no horizon")
    else:
        col = read_collision(sec("collision"), robot, t_extra["target_shape"], t_extra["target_size"])
        stage2 = SpatialStage2(**hz, **t_extra, **_approach(sec("approach")), collision=col)
    gl = _guidelines(sec("guidelines"), robot)
    ob = sec("objective")
    weights, wb = (1.0,) * robot.n, 1.0
    if ob is not None:
        ob.mapping()
        weights = ob.child("omega_weights", [1.0] * robot.n).number_list("weight", length=robot.n)
        wb = _opt(ob, "base_jump_weight", 1.0, kind="weight")
        ob.done()
    so = sec("solver")
    max_iter, tol, comp = 200, 1e-10, True
    if so is not None:
        so.mapping()
        max_iter = so.child("max_iter", 200).integer(lo=1, hi=MAX_ITERATIONS)
        tol = _opt(so, "tol", 1e-10, kind="tolerance", positive=True)
        comp = _opt_bool(so, "compile", True)
        ocp = so.optional("ocp")
        if ocp is not None:
            from .spatial_approach import SOLVERS  # noqa: PLC0415

            name = ocp.string(SOLVERS)
            if stage2 is None:
                raise ocp.error("no solver.ocp without a horizon section (the approach, stage 2)")
            stage2 = replace(stage2, solver=name)
        so.done()
    cm = None
    if base.position == "cm":
        cm = tuple(float(x) for x in system_cm_target(robot, q0, v0, base.time))
    ctrl = _check_controller(sec("controllers"))
    return SpatialPlanProblem(robot=robot, source=src, q0=q0, v0=v0, target=target, contact=contact, impulse=P,
                              duration=duration, joint_modes=modes, guidelines=gl, base=base,
                              omega_weights=tuple(weights), base_jump_weight=wb, max_iter=max_iter, tol=tol,
                              compile=comp, cm_target=cm, stage2=stage2, impact_shape=shape,
                              check_controller=ctrl)


def spatial_problem_from_file(path: str | Path) -> SpatialPlanProblem:
    """Read and validate a spatial plan problem file (ConfigError naming file, key, expected, got)."""
    return spatial_problem_from_pf(ProblemFile(path, spatial_ok=True))


def from_planar_problem(problem) -> SpatialPlanProblem:
    """The spatial twin of a planar :class:`planner.problem.PlanProblem` (every axis along z).

    The robot is :func:`dynamics.spatial.model.from_planar`'s twin with the last link's contact
    segment [0, length] along its x axis; guidelines, weights, base placement and the CM target
    carry over unchanged (the planar CM target is computed by the planar planner's own code).
    Used by the planar-equivalence test and the benchmarks.
    """
    import dataclasses  # noqa: PLC0415

    from dynamics.spatial.model import from_planar  # noqa: PLC0415

    from .pose import cm_target  # noqa: PLC0415

    robot = from_planar(problem.robot)
    last = problem.robot.links[-1]
    links = robot.links[:-1] + (dataclasses.replace(robot.links[-1], contact=((0.0, 0.0, 0.0),
                                                                              (last.length, 0.0, 0.0))),)
    robot = dataclasses.replace(robot, links=links)  # the planar robot carries the problem's limits already
    state = problem.state
    q = state.q
    th = q[2]
    q0 = (q[0], q[1], 0.0, 0.0, 0.0, math.sin(th / 2), math.cos(th / 2), *q[3:])
    v = state.v
    c, s = math.cos(th), math.sin(th)
    v0 = (c * v[0] + s * v[1], -s * v[0] + c * v[1], 0.0, 0.0, 0.0, v[2], *v[3:])
    from .pose import contact_time  # noqa: PLC0415

    t = contact_time(problem)
    pt = problem.target.point_at(t)
    nrm = problem.target.normal
    gl = {}
    for name, g in problem.guidelines.items():
        bound = tuple(g.bound)
        gl[name] = SpatialGuideline(name, g.tolerance, g.hard, g.weight, bound)
    box = None
    if problem.base.position == "box":
        (xl, xh), (yl, yh) = problem.base.box
        box = ((xl, xh), (yl, yh), (0.0, 0.0))
    placement = SpatialBasePlacement(problem.base.position, box, t)
    cm = None
    if problem.base.position == "cm":
        cxy = np.asarray(cm_target(problem), float)
        cm = (float(cxy[0]), float(cxy[1]), 0.0)
    modes = problem.impact_mode.joint_modes(problem.robot.n)
    if problem.impact_mode.is_ic2:
        raise ValueError("the spatial pose planner models free and locked joints only")
    return SpatialPlanProblem(robot=robot, source=problem.source + " (spatial twin)", q0=q0, v0=v0,
                              target=SpatialTarget((pt[0], pt[1], 0.0), (nrm[0], nrm[1], 0.0), 0.0),
                              contact=SpatialContact(problem.contact.s_min, problem.contact.s_max),
                              impulse=problem.impact.impulse, duration=problem.impact.duration, joint_modes=modes,
                              guidelines=gl, base=placement, omega_weights=tuple(problem.objective.omega_weights),
                              base_jump_weight=problem.objective.base_jump_weight, max_iter=problem.solver.max_iter,
                              tol=problem.solver.tol, compile=problem.solver.compile, cm_target=cm)
