"""The spatial planning problem: a validated, immutable description of stage 1 for a spatial robot.

A spatial plan problem file holds ``robot:`` (a spatial robot, inline or a path) and the
sections below (README.md, "Spatial planning"); every key is checked here and a bad value
stops the tool with one line naming the file, the key, what was expected and what arrived::

    state:       base_position_m [x, y, z], base_rpy_deg [r, p, y] (or base_quaternion_xyzw),
                 q_deg [n], base_velocity_m_s [3] (world axes), base_angular_velocity_deg_s [3]
                 (world axes), dq_deg_s [n]; missing rates are 0, a missing q_deg is an error
    target:      point_m [x, y, z], normal [3] (outward surface normal, normalised here),
                 cone_half_angle_deg (admissible impulse directions about the normal; 0: along it),
                 velocity_m_s [3] (constant; the point is taken at base.time_s)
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
                 time_s (contact time: where momentum carries the system CM for ``cm``)
    objective:   omega_weights [n], base_jump_weight
    solver:      max_iter, tol, compile
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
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
SECTIONS = ("state", "target", "contact", "impact", "guidelines", "base", "objective", "solver")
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

    @property
    def q_min(self) -> np.ndarray:
        return np.array([l.q_min for l in self.robot.links])

    @property
    def q_max(self) -> np.ndarray:
        return np.array([l.q_max for l in self.robot.links])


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


def _target(node: Node | None, source: str, time: float) -> SpatialTarget:
    if node is None:
        raise _missing(source, "target", "a target section (point_m, normal)")
    node.mapping()
    node.reject("point", "(renamed point_m)")
    point = np.asarray(node.child("point_m").vector(3, "position"))
    nn = node.child("normal")
    nrm = np.asarray(nn.vector(3, unit="(a direction)", lo=-1e6, hi=1e6))
    if np.linalg.norm(nrm) < 1e-12:
        raise nn.error("a non-zero direction vector")
    cone = math.radians(_opt(node, "cone_half_angle_deg", 0.0, kind="angle", nonneg=True, hi=89.0))
    vel = np.asarray(node.child("velocity_m_s", [0.0] * 3).vector(3, "velocity"))
    node.reject("approach_speed", "in a stage-1 spatial plan (the spatial approach, stage 2, is not built yet)")
    node.done()
    at = point + vel * time
    return SpatialTarget(tuple(float(x) for x in at), tuple(float(x) for x in nrm / np.linalg.norm(nrm)), cone)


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


def _impact(node: Node | None, robot: SpatialRobot, source: str) -> tuple[float, float, tuple[str, ...]]:
    if node is None:
        raise _missing(source, "impact", "an impact section (impulse_Ns, or force_N and duration_s)")
    node.mapping()
    for old, new in (("impulse", "impulse_Ns"), ("force", "force_N"), ("duration", "duration_s")):
        node.reject(old, f"(renamed {new})")
    imp, force, dur = node.optional("impulse_Ns"), node.optional("force_N"), node.optional("duration_s")
    jn = node.child("joints", "free")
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
    return P, duration, modes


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


def _base(node: Node | None, source: str) -> SpatialBasePlacement:
    if node is None:
        return SpatialBasePlacement()
    node.mapping()
    node.reject("actuation", "in a spatial plan problem (the robot's base section sets it)")
    pos = node.child("position", "fixed")
    time = _opt(node, "time_s", 0.0, kind="time")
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
        return SpatialBasePlacement("box", box, time)
    return SpatialBasePlacement(pos.string(("fixed", "cm", "free")), None, time)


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
    base = _base(sec("base"), src)
    q0, v0 = _state(sec("state"), robot, src)
    target = _target(sec("target"), src, base.time)
    contact = _contact(sec("contact"), robot)
    P, duration, modes = _impact(sec("impact"), robot, src)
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
        so.done()
    cm = None
    if base.position == "cm":
        cm = tuple(float(x) for x in system_cm_target(robot, q0, v0, base.time))
    return SpatialPlanProblem(robot=robot, source=src, q0=q0, v0=v0, target=target, contact=contact, impulse=P,
                              duration=duration, joint_modes=modes, guidelines=gl, base=base,
                              omega_weights=tuple(weights), base_jump_weight=wb, max_iter=max_iter, tol=tol,
                              compile=comp, cm_target=cm)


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
