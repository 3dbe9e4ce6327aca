"""The planning problem: a validated, immutable description read from a problem file.

A problem file (YAML) holds ``robot:`` and the sections below; every key is
checked once here, and a bad value stops the tool with one line naming the
file, the key, what was expected and what arrived (:class:`ConfigError`).

Sections (units in the key name where they are not SI)::

    state:        base_position_m [x, y], base_angle_deg, q_deg [n], base_velocity_m_s [vx, vy],
                  base_rate_deg_s, dq_deg_s [n] (the shared block, planner.blocks.read_state)
    target:       point_m [x, y], normal [-] (outward surface normal, normalised here),
                  velocity_m_s [vx, vy] (constant, optional), approach_speed_m_s (> 0)
    contact:      segment_m: [s_min, s_max] from the last joint along the last link, or "tip"
    impact:       impulse_Ns and optional duration_s, or force_N (the mean) and duration_s;
                  shape: half_sine (default) | rect, the pulse's time profile (planner.blocks.read_impact)
    guidelines:   normal_links / normal_impact {tolerance_deg, hard, weight}
                  cop / joint_at_cop {tolerance_m, hard, weight}
                  omega_bound {bound (scalar or n values), tolerance, hard, weight}
                  base_jump {bound_m_s, tolerance_m_s, hard, weight}
                  base_rate_jump {bound_deg_s, tolerance_deg_s, hard, weight}
    impact_mode:  mode: free | locked | ic2 (or a list of free/locked per joint),
                  torque_limit_Nm (IC2: peak |torque| of the pulse <= torque_limit_Nm, i.e.
                  |torque impulse| <= torque_limit_Nm * duration / peak_factor)
    limits:       joint_limits_deg [[lo, hi] x n], rate_limits_deg [n], torque_limits_Nm [n],
                  wheel_torque_limit_Nm; each defaults to the robot file's value and is
                  applied to the problem's robot (``problem.robot.actuators[i].limit`` is
                  the one torque limit every stage reads)
    base:         actuation: free | reaction_wheel (default: the robot's),
                  position: fixed | cm | free | {box: [[x_lo, x_hi], [y_lo, y_hi]]} (impact pose)
    horizon:      final_time_s (fixed) or t_min_s, t_max_s (free final time); intervals
    objective:    omega_weights [n], base_jump_weight, effort_weight, time_weight, smooth_weight,
                  pose_weight
    solver:       max_iter, tol, base_starts_deg, compile, stage2_max_iter
    robust:       uncertain, scenarios, seed, objective, alpha, evaluation_cases, evaluation_seed,
                  omega_bound_alpha (planner.robust_problem)
    collision:    clearance_m (m), radius_m (m: one number or per link name), base_box {size [lx, ly]
                  (or size_m), xyz [x, y] (or xyz_m)} (m, base frame), base (bool), exempt_s (s);
                  with target.shape (halfspace | sphere | box), target.radius_m, target.size_m
                  [along the surface, along the normal] (planner.collision, README "Collision")

Defaults are written out in :func:`problem_from_file`; every one is documented in
README.md ("Planning sections").
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from dynamics.errors import ConfigError
from dynamics.robot import Robot
from dynamics.schema import Node

from .blocks import PULSE_SHAPES as BLOCK_SHAPES
from .blocks import State, read_impact, read_state, renamed
from .config import ProblemFile
from .robust_problem import RobustSpec, read_robust

#: Guidelines whose residual is an equality (driven to zero within a tolerance).
EQUALITY_GUIDELINES = ("normal_links", "normal_impact", "cop")
#: Guidelines that bound a non-negative quantity from above.
BOUND_GUIDELINES = ("omega_bound", "base_jump", "base_rate_jump")
#: Design guidelines: fixed by the robot, reported, never optimised.
DESIGN_GUIDELINES = ("joint_at_cop",)

IMPACT_MODES = ("free", "locked", "ic2")
#: Time profiles of the impact pulse, and the ratio of each one's peak to its mean (= impulse /
#: duration): 1 for a rectangle, pi/2 for a half-sine (int_0^d sin(pi t/d) dt = 2d/pi).
PULSE_SHAPES = {"half_sine": math.pi / 2, "rect": 1.0}


@dataclass(frozen=True)
class Target:
    """Contact point on the target, in the inertial frame.

    ``normal`` is the target's outward unit surface normal: the impulse on the robot is
    ``impulse * normal``. At contact the robot's contact point moves with
    ``velocity - approach_speed * normal`` (into the target at ``approach_speed``).
    """

    point: tuple[float, float]
    normal: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    approach_speed: float = 0.0

    def point_at(self, t: float) -> tuple[float, float]:
        """Target point at time t (s): it moves at the constant ``velocity``."""
        return (self.point[0] + self.velocity[0] * t, self.point[1] + self.velocity[1] * t)


@dataclass(frozen=True)
class Contact:
    """Admissible contact segment on the last link: distances from its joint along its axis, m."""

    s_min: float
    s_max: float

    @property
    def tip_only(self) -> bool:
        return self.s_min == self.s_max


@dataclass(frozen=True)
class Impact:
    """The expected impact: impulse magnitude (N s), duration (s, NaN when not given) and the
    pulse's time profile ``shape`` (a key of :data:`PULSE_SHAPES`), which both the stage-1 IC2
    torque bound and the simulation check of a plan use."""

    impulse: float
    duration: float = math.nan
    shape: str = "half_sine"

    @property
    def peak_factor(self) -> float:
        """Peak force over mean force (impulse / duration) of the pulse shape, -."""
        return PULSE_SHAPES[self.shape]


@dataclass(frozen=True)
class Guideline:
    """One guideline: its tolerance (residual units), hard (constraint) or soft (penalised slack).

    ``bound`` is used by the bound-type guidelines (per joint for ``omega_bound``).
    """

    name: str
    tolerance: float
    hard: bool
    weight: float = 1.0e3
    bound: tuple[float, ...] = ()


@dataclass(frozen=True)
class ImpactMode:
    """Joint mode at impact: a tuple of free/locked per joint, or ic2 for all.

    ``torque_limit`` (N m) caps the IC2 torque impulses at ``torque_limit * duration``.
    """

    mode: str | tuple[str, ...] = "free"
    torque_limit: float = math.inf

    @property
    def is_ic2(self) -> bool:
        return self.mode == "ic2"

    def joint_modes(self, n: int) -> tuple[str, ...]:
        """The modes handed to :meth:`Multibody.impact` (IC2 joints are ``actuated``)."""
        if self.mode == "ic2":
            return ("actuated",) * n
        if isinstance(self.mode, str):
            return (self.mode,) * n
        return tuple(self.mode)


@dataclass(frozen=True)
class BasePlacement:
    """Where the impact pose may put the base CM.

    ``fixed``: at the initial base position. ``cm``: wherever puts the system CM where momentum
    conservation carries it by the end of the horizon (c0 + p0 / m_total * T, T the fixed horizon
    or the middle of [t_min, t_max]); exact for a free-floating robot with no external force.
    ``free``: anywhere. ``box``: within [[x_lo, x_hi], [y_lo, y_hi]] m.
    """

    position: str = "fixed"
    box: tuple[tuple[float, float], tuple[float, float]] | None = None


@dataclass(frozen=True)
class Horizon:
    """Approach horizon: fixed ``time`` (s) when t_min == t_max, else a free final time in [t_min, t_max]."""

    t_min: float
    t_max: float
    intervals: int = 40

    @property
    def fixed(self) -> bool:
        return self.t_min == self.t_max


@dataclass(frozen=True)
class Objective:
    """Objective weights.

    Stage 1: ``omega_weights`` on Omega~_i^2 per joint and ``base_jump_weight`` on
    (m_base |dv_base| / |P|)^2 (the base jump made non-dimensional like Omega~).
    Stage 2: ``effort`` on the integral of squared torques (1/(N m)^2 s), ``time`` on the
    final time (1/s), ``smooth`` on squared joint accelerations, ``pose`` on the terminal
    pose's squared distance from the stage-1 pose (1/rad^2).
    """

    omega_weights: tuple[float, ...]
    base_jump_weight: float = 1.0
    effort: float = 1.0e-3
    time: float = 0.0
    smooth: float = 0.0
    pose: float = 1.0


@dataclass(frozen=True)
class SolverOptions:
    """Ipopt and build options."""

    max_iter: int = 200
    tol: float = 1.0e-10
    base_starts_deg: tuple[float, ...] = (0.0, -45.0, 45.0)
    compile: bool = True
    stage2_max_iter: int = 500


@dataclass(frozen=True)
class PlanProblem:
    """Everything ``preimpact plan`` needs, validated. ``robot`` carries the problem's base actuation."""

    robot: Robot
    """The robot with the problem's base actuation and ``limits:`` applied."""
    source: str
    state: State
    """The state at t = 0 (``state:``)."""
    target: Target
    contact: Contact
    impact: Impact
    guidelines: dict[str, Guideline]
    impact_mode: ImpactMode
    base: BasePlacement
    horizon: Horizon
    objective: Objective
    solver: SolverOptions = field(default_factory=SolverOptions)
    #: The ``robust:`` section (planner.robust_problem), None when the file has none.
    robust: RobustSpec | None = None
    #: The ``collision:`` section as a :class:`planner.collision.CollisionModel` (planar shapes),
    #: None when the file has none: stage 2 then keeps no clearance.
    collision: object = None

    def clearance_window(self) -> float:
        """Fraction of the horizon at its end in which the contact link and its neighbour are not
        kept away from the target: ``collision.exempt_s``, else (2 clearance + the contact link's
        radius) / approach_speed, at least one interval, over the shortest final time t_min (stage
        2 and the re-simulation both apply this fraction of the actual final time, so that the
        window is at least that long for every final time in [t_min, t_max])."""
        col = self.collision
        if col is None:
            return 0.0
        T = self.horizon.t_min
        if col.exempt_time is not None:
            win = float(col.exempt_time)
        else:
            win = max((2.0 * col.clearance + col.link_radii[-1]) / self.target.approach_speed,
                      T / self.horizon.intervals)
        return min(1.0, win / T)

    def clearance_links(self) -> tuple[int, ...]:
        """Links (1-based) exempt from the target clearance near contact: the contact link, and the
        link before it, which ends at the contact link's joint (on the target surface at contact
        when the surface is a half-plane or a long enough box face: the contact link lies along it)."""
        n = self.robot.n
        return (n - 1, n) if n > 1 else (n,)

    @property
    def impulse_vector(self) -> tuple[float, float]:
        """Impulse on the robot, inertial (N s)."""
        n = self.target.normal
        return (self.impact.impulse * n[0], self.impact.impulse * n[1])

    @property
    def ic2_impulse_limit(self) -> float:
        """Largest admissible IC2 torque impulse, N m s (inf when unlimited).

        IC2's torques follow the contact force in time (eq. 53: tau = (r_CoP - r_P) x F), so a
        torque impulse dtau peaks at ``peak_factor * dtau / duration``; the peak, not the mean,
        must stay within ``impact_mode.torque_limit_Nm``.
        """
        if not math.isfinite(self.impact_mode.torque_limit):
            return math.inf
        return self.impact_mode.torque_limit * self.impact.duration / self.impact.peak_factor


# ---------------------------------------------------------------------- reading
def _opt_number(node: Node, name: str, default: float, **kw) -> float:
    sub = node.optional(name)
    return sub.number(**kw) if sub is not None else default


def _opt_bool(node: Node, name: str, default: bool) -> bool:
    sub = node.optional(name)
    return sub.boolean() if sub is not None else default


def _missing_section(source: str, key: str, expected: str) -> ConfigError:
    return ConfigError(source, key, expected, raw=f"expected {expected}, got nothing (missing required section)")


#: Keys of earlier versions of the plan sections (units now in the key, as in the spatial plan).
RENAMED = {
    "target": {"point": "point_m", "velocity": "velocity_m_s", "approach_speed": "approach_speed_m_s"},
    "contact": {"segment": "segment_m"},
    "horizon": {"time": "final_time_s", "t_min": "t_min_s", "t_max": "t_max_s"},
    "objective": {"effort": "effort_weight", "time": "time_weight", "smooth": "smooth_weight", "pose": "pose_weight"},
    "impact_mode": {"torque_limit": "torque_limit_Nm"},
    "limits": {"torque_limits": "torque_limits_Nm", "wheel_torque_limit": "wheel_torque_limit_Nm"},
}
RENAMED_GUIDELINE = {
    "cop": {"tolerance": "tolerance_m"}, "joint_at_cop": {"tolerance": "tolerance_m"},
    "base_jump": {"tolerance": "tolerance_m_s", "bound": "bound_m_s"},
    "base_rate_jump": {"tolerance": "tolerance_deg_s", "bound": "bound_deg_s"},
}

#: Collision shapes of the target (planner.collision.TARGET_SHAPES; repeated here so that reading a
#: problem file does not import CasADi: tests/test_collision_planar.py checks they agree).
TARGET_SHAPES = ("none", "sphere", "box", "halfspace")


def _target_shape(node: Node | None) -> tuple[Node | None, str, tuple[float, float, float]]:
    """``target.shape`` (the target's collision shape, planner.collision) with its size keys:
    (the shape's node or None, shape, (radius or side along the surface, 0, depth along the normal))."""
    if node is None:
        return None, "none", (0.0, 0.0, 0.0)
    shape_n = node.optional("shape")
    shape = shape_n.string(TARGET_SHAPES) if shape_n is not None else "none"
    size = (0.0, 0.0, 0.0)
    for key, want in (("radius_m", "sphere"), ("size_m", "box")):
        if node.has(key) and shape != want:
            raise node.child(key).error(f"no {key} unless target.shape is {want}")
    if shape == "sphere":
        size = (node.child("radius_m").number("length"), 0.0, 0.0)
    elif shape == "box":
        a, b = node.child("size_m").vector(2, "length")
        size = (a, 0.0, b)
    return shape_n, shape, size


def _collision(node: Node | None, robot: Robot, shape_node, shape: str, size, horizon: Horizon, source: str):
    """The ``collision:`` section: a :class:`planner.collision.CollisionModel` of the planar robot."""
    if node is None:
        if shape_node is not None:
            raise shape_node.error("a collision: section to use the target shape (without one no clearance is kept)")
        return None
    from . import collision as _col  # noqa: PLC0415 - CasADi: only for a collision: section
    node.mapping()
    clr = node.child("clearance_m", 0.0).number("body_offset", nonneg=True)
    r_n = node.optional("radius_m")
    radii = (0.0,) * robot.n
    if r_n is not None:
        if isinstance(r_n.value, dict):
            r_n.mapping()
            radii = tuple(r_n.child(name).number("body_offset", nonneg=True) if r_n.has(name) else 0.0
                          for name in robot.link_names)
            r_n.done()
        else:
            radii = (r_n.number("body_offset", nonneg=True),) * robot.n
    box, box_xyz = None, (0.0, 0.0)
    bb = node.optional("base_box")
    if bb is not None:
        bb.mapping()
        keys = [k for k in ("size", "size_m") if bb.has(k)]
        if len(keys) != 1:
            raise bb.error("size (or size_m): [lx, ly], the base rectangle's side lengths in m, once",
                           key=f"{bb.key}.size")
        box = bb.child(keys[0]).vector(2, "length")
        xk = [k for k in ("xyz", "xyz_m") if bb.has(k)]
        if len(xk) > 1:
            raise bb.child(xk[1]).error("one of xyz, xyz_m (the rectangle's centre in the base frame, m)")
        box_xyz = bb.child(xk[0]).vector(2, "body_offset") if xk else (0.0, 0.0)
        bb.done()
    base_on = node.child("base", True).boolean()
    ex_n = node.optional("exempt_s")
    exempt = ex_n.number("time", positive=True) if ex_n is not None else None
    node.done()
    if base_on and box is None:
        base_on = False       # a planar robot file has no base rectangle: only the problem's base_box
    model = _col.model_for(robot, clr, radii=radii, base_box=box if base_on else None, base_box_xyz=box_xyz,
                           target_shape=shape, target_size=size, exempt_time=exempt)
    if not model.size:
        raise node.error("at least one pair to keep apart: two links that are not adjacent, a base_box, or a "
                         "target.shape", got="no pair")
    rows = model.size * 3 * horizon.intervals
    if rows > MAX_CLEARANCE_ROWS:
        raise node.error(f"at most {MAX_CLEARANCE_ROWS} clearance constraints (pairs x 3 stages x "
                         f"horizon.intervals)", got=f"{model.size} pairs x 3 x {horizon.intervals} = {rows}")
    return model


#: Most clearance constraints of a stage-2 NLP (collision pairs x collocation points): each is a
#: row of the NLP, whose solve time grows with their count.
MAX_CLEARANCE_ROWS = 100_000


def _target(node: Node | None, source: str) -> Target:
    if node is None:
        raise _missing_section(source, "target", "a target section (point_m, normal, approach_speed_m_s)")
    node.mapping()
    renamed(node, RENAMED["target"])
    point = node.child("point_m").vector(2, "position")
    nrm_node = node.child("normal")
    nrm = nrm_node.vector(2, unit="(a direction)", lo=-1e6, hi=1e6)
    norm = math.hypot(*nrm)
    if norm < 1e-12:
        raise nrm_node.error("a non-zero direction vector")
    vel = node.child("velocity_m_s", [0.0, 0.0]).vector(2, "velocity")
    speed = node.child("approach_speed_m_s").number("velocity", positive=True)
    node.done()
    return Target(point=point, normal=(nrm[0] / norm, nrm[1] / norm), velocity=vel, approach_speed=speed)


def _contact(node: Node | None, robot: Robot) -> Contact:
    last = robot.links[-1]
    if node is None:
        return Contact(0.0, last.length)
    node.mapping()
    renamed(node, RENAMED["contact"])
    seg = node.child("segment_m")
    node.done()
    if seg.value == "tip":
        return Contact(last.length, last.length)
    if isinstance(seg.value, str):
        raise seg.error('"tip" or [s_min, s_max] in m')
    lo, hi = seg.vector(2, "body_offset")
    if not (0.0 <= lo <= hi <= last.length):
        raise seg.error(f"[s_min, s_max] in m with 0 <= s_min <= s_max <= the last link's length {last.length:g}")
    return Contact(lo, hi)


def _impact(node: Node | None, robot: Robot, source: str) -> Impact:
    if node is None:
        raise _missing_section(source, "impact", "an impact section (impulse_Ns, or force_N and duration_s)")
    imp = read_impact(node, robot, require=("impulse_Ns",), allow=("impulse_Ns", "force_N", "duration_s", "shape"))
    if node.has("shape") and node.value.get("shape") is None:  # "shape:" written without a value
        node.child("shape").string(BLOCK_SHAPES)
    node.done()
    duration = imp.duration if imp.duration is not None else math.nan
    return Impact(imp.impulse, duration, imp.shape or "half_sine")


_GUIDELINE_DEFAULTS = {
    # name: (tolerance key, kind of quantity (schema.RANGES), default tolerance, default hard)
    "normal_links": ("tolerance_deg", "angle", 0.01, True),
    "normal_impact": ("tolerance_deg", "angle", 0.01, True),
    "cop": ("tolerance_m", "body_offset", 1e-4, False),
    "joint_at_cop": ("tolerance_m", "body_offset", 1e-3, False),
    "omega_bound": ("tolerance", "ratio", 0.0, True),
    "base_jump": ("tolerance_m_s", "velocity", 0.0, True),
    "base_rate_jump": ("tolerance_deg_s", "rate", 0.0, True),
}
#: Bound key, kind and scale to SI of the bound-type guidelines.
_GUIDELINE_BOUNDS = {"omega_bound": ("bound", "ratio", 1.0), "base_jump": ("bound_m_s", "velocity", 1.0),
                     "base_rate_jump": ("bound_deg_s", "rate", math.pi / 180)}


def _guidelines(node: Node | None, robot: Robot) -> dict[str, Guideline]:
    out: dict[str, Guideline] = {}
    if node is None:
        return out
    node.mapping()
    for name, (tkey, unit, tdef, hdef) in _GUIDELINE_DEFAULTS.items():
        g = node.optional(name)
        if g is None or g.value is False:  # "cop: false" switches a guideline off
            continue
        if g.value is True:  # "normal_links: true" takes every default
            g = Node({}, g.source, g.key, g.base_dir)
        g.mapping()
        renamed(g, RENAMED_GUIDELINE.get(name, {}))
        tol = _opt_number(g, tkey, tdef, kind=unit, nonneg=True)
        if tkey == "tolerance_deg_s":
            tol = math.radians(tol)
        if tkey == "tolerance_deg":
            if tol >= 90.0:
                raise g.child(tkey).error("a tolerance below 90 deg")
            # Angle residuals are cosines of angles that should be 90 deg: |cos(90 +- d)| = sin d.
            tol = math.sin(math.radians(tol))
        hard = _opt_bool(g, "hard", hdef)
        weight = _opt_number(g, "weight", 1.0e3, kind="weight", positive=True)
        bound: tuple[float, ...] = ()
        if name in BOUND_GUIDELINES:
            bkey, kind, scale = _GUIDELINE_BOUNDS[name]
            b = g.child(bkey)
            if name == "omega_bound" and isinstance(b.value, list):
                bound = b.number_list(kind, length=robot.n, nonneg=True)
            else:
                bound = (b.number(kind, nonneg=True),) * (robot.n if name == "omega_bound" else 1)
            bound = tuple(scale * x for x in bound)
        g.done()
        out[name] = Guideline(name=name, tolerance=tol, hard=hard, weight=weight, bound=bound)
    node.done()
    return out


def _impact_mode(node: Node | None, robot: Robot, impact: Impact) -> ImpactMode:
    if node is None:
        return ImpactMode()
    node.mapping()
    renamed(node, RENAMED["impact_mode"])
    m = node.child("mode", "free")
    tl = node.optional("torque_limit_Nm")
    node.done()
    if isinstance(m.value, list):
        modes = tuple(x.string(("free", "locked")) for x in m.items())
        if len(modes) != robot.n:
            raise m.error(f"a list of {robot.n} joint modes (free or locked)")
        mode: str | tuple[str, ...] = modes
    else:
        mode = m.string(IMPACT_MODES)
    limit = tl.number("torque", positive=True) if tl is not None else math.inf
    if tl is not None and mode != "ic2":
        raise tl.error("no torque_limit_Nm unless mode is ic2 (it limits the IC2 torque impulses)")
    if math.isfinite(limit) and not math.isfinite(impact.duration):
        raise ConfigError(node.source, "impact.duration_s", "the impact duration (s): the IC2 torque limit needs it",
                          raw="expected the impact duration_s in s (the IC2 torque limit needs it), "
                              "got nothing (missing required key)")
    return ImpactMode(mode=mode, torque_limit=limit)


def with_limits(robot: Robot, *, q_min=None, q_max=None, rate=None, torque=None, wheel_torque=None,
                thrust=None) -> Robot:
    """``robot`` with other limits: joint angles ``q_min``/``q_max`` (rad, n each), joint ``rate``
    (rad/s, n), joint ``torque`` (N m, n), ``wheel_torque`` (N m; also the thruster base's torque)
    and ``thrust`` (N) -- None keeps the robot's. The actuators' limits (``robot.actuators``,
    ``robot.torque_limits``) follow, so every stage reads one source."""
    links = list(robot.links)
    for i, link in enumerate(links):
        ch = {}
        for field_, vals in (("q_min", q_min), ("q_max", q_max), ("rate_limit", rate), ("torque_limit", torque)):
            if vals is not None and float(vals[i]) != getattr(link, field_):
                ch[field_] = float(vals[i])
        if ch:
            links[i] = dataclasses.replace(link, **ch)
    base = robot.base
    ch = {}
    if wheel_torque is not None and float(wheel_torque) != base.wheel_torque_limit:
        ch["wheel_torque_limit"] = float(wheel_torque)
    if thrust is not None and float(thrust) != base.thrust_limit:
        ch["thrust_limit"] = float(thrust)
    if ch:
        base = dataclasses.replace(base, **ch)
    if tuple(links) == robot.links and base == robot.base:
        return robot
    return dataclasses.replace(robot, links=tuple(links), base=base)


def _limits(node: Node | None, robot: Robot) -> Robot:
    """The robot with the ``limits:`` section applied (each key defaults to the robot file's value)."""
    if node is None:
        return robot
    kw: dict = {}
    node.mapping()
    renamed(node, RENAMED["limits"])
    jl = node.optional("joint_limits_deg")
    if jl is not None:
        rows = list(jl.items())
        if len(rows) != robot.n:
            raise jl.error(f"a list of {robot.n} [min, max] pairs in deg")
        q_min, q_max = [], []
        for row in rows:
            lo, hi = row.vector(2, "angle")
            if not lo < hi:
                raise row.error("[min, max] in deg with min < max")
            q_min.append(math.radians(lo))
            q_max.append(math.radians(hi))
        kw.update(q_min=q_min, q_max=q_max)
    rl = node.optional("rate_limits_deg")
    if rl is not None:
        kw["rate"] = [math.radians(x) for x in rl.number_list("rate", length=robot.n, positive=True)]
    tq = node.optional("torque_limits_Nm")
    if tq is not None:
        kw["torque"] = list(tq.number_list("torque", length=robot.n, positive=True))
    if robot.base.actuation != "reaction_wheel":
        node.reject("wheel_torque_limit_Nm", f"unless the base has a reaction wheel (its actuation is "
                                          f"{robot.base.actuation})")
    wt = node.optional("wheel_torque_limit_Nm")
    if wt is not None:
        kw["wheel_torque"] = wt.number("torque", positive=True)
    node.done()
    return with_limits(robot, **kw)


def _base(node: Node | None, robot: Robot) -> tuple[Robot, BasePlacement]:
    if node is None:
        return robot, BasePlacement()
    node.mapping()
    act = node.child("actuation", robot.base.actuation).string(("free", "reaction_wheel", "thrusters"))
    pos = node.child("position", "fixed")
    node.done()
    if isinstance(pos.value, dict):
        box_node = pos.child("box")
        pos.done()
        rows = list(box_node.items()) if isinstance(box_node.value, list) else []
        if len(rows) != 2:
            raise box_node.error("[[x_lo, x_hi], [y_lo, y_hi]] in m")
        box = tuple(r.vector(2, "position") for r in rows)
        for r, (lo, hi) in zip(rows, box):
            if not lo <= hi:
                raise r.error("[lo, hi] in m with lo <= hi")
        placement = BasePlacement("box", box)  # type: ignore[arg-type]
    else:
        placement = BasePlacement(pos.string(("fixed", "cm", "free")))
    if act != robot.base.actuation:
        robot = dataclasses.replace(robot, base=dataclasses.replace(robot.base, actuation=act))
    return robot, placement


#: Largest stage-2 ``horizon.intervals``: Table 1's stage 2 takes 9 s at 200 intervals (build 1.9 s,
#: 46 Ipopt iterations), 80 s at 480 (204 iterations) and did not finish in 300 s at 1000 (2 loaded
#: cores; README "Limits"): the iteration count grows with N.
MAX_INTERVALS = 200


def _horizon(node: Node | None) -> Horizon:
    if node is None:
        return Horizon(10.0, 10.0, 40)
    node.mapping()
    renamed(node, RENAMED["horizon"])
    t = node.optional("final_time_s")
    t_lo = node.optional("t_min_s")
    t_hi = node.optional("t_max_s")
    intervals = node.child("intervals", 40).integer(lo=2, hi=MAX_INTERVALS)
    node.done()
    if t is not None:
        if t_lo is not None or t_hi is not None:
            raise t.error("either final_time_s (fixed) or t_min_s and t_max_s (free final time), not both")
        T = t.number("time", positive=True)
        return Horizon(T, T, intervals)
    if t_lo is None or t_hi is None:
        raise node.error("final_time_s, or both t_min_s and t_max_s", key=f"{node.key}.final_time_s")
    lo = t_lo.number("time", positive=True)
    hi = t_hi.number("time", positive=True)
    if not lo <= hi:
        raise t_hi.error(f"t_max_s >= t_min_s = {lo:g} s")
    return Horizon(lo, hi, intervals)


def _objective(node: Node | None, robot: Robot) -> Objective:
    if node is None:
        return Objective(omega_weights=(1.0,) * robot.n)
    node.mapping()
    renamed(node, RENAMED["objective"])
    w = node.child("omega_weights", [1.0] * robot.n)
    weights = w.number_list("weight", length=robot.n)
    kw = {k: _opt_number(node, f"{k}_weight" if k != "base_jump_weight" else k, getattr(Objective, k), kind="weight")
          for k in ("base_jump_weight", "effort", "time", "smooth", "pose")}
    node.done()
    return Objective(omega_weights=weights, **kw)


#: Largest ``solver.max_iter`` / ``solver.stage2_max_iter`` (Ipopt iterations).
MAX_ITERATIONS = 5000
#: Most entries of ``solver.base_starts_deg``.
MAX_BASE_STARTS = 24


def _solver(node: Node | None) -> SolverOptions:
    if node is None:
        return SolverOptions()
    node.mapping()
    d = SolverOptions()
    # Iteration and start counts scale the solve time: an Ipopt iteration of the largest stage-2 NLP
    # (200 intervals) takes about 0.15 s, so 5000 iterations bound a solve to minutes, not hours.
    max_iter = node.child("max_iter", d.max_iter).integer(lo=1, hi=MAX_ITERATIONS)
    tol = _opt_number(node, "tol", d.tol, kind="tolerance", positive=True)
    starts_node = node.optional("base_starts_deg")
    starts = starts_node.number_list("angle") if starts_node is not None else d.base_starts_deg
    if not starts:
        raise starts_node.error("a non-empty list of base attitude offsets in deg")  # type: ignore[union-attr]
    if len(starts) > MAX_BASE_STARTS:
        raise starts_node.error(f"at most {MAX_BASE_STARTS} base attitude offsets in deg "  # type: ignore[union-attr]
                                f"(each one multiplies the starts of the pose search)", f"{len(starts)} offsets")
    comp = _opt_bool(node, "compile", d.compile)
    s2 = node.child("stage2_max_iter", d.stage2_max_iter).integer(lo=1, hi=MAX_ITERATIONS)
    node.done()
    return SolverOptions(max_iter=max_iter, tol=tol, base_starts_deg=tuple(starts), compile=comp, stage2_max_iter=s2)


def problem_from_file(path: str | Path) -> PlanProblem:
    """Read and validate a problem file.

    Raises
    ------
    ConfigError
        Naming the file, the key, what was expected and what arrived.
    """
    pf = ProblemFile(path)
    src = str(pf.path)
    sec = pf.section
    robot, placement = _base(sec("base"), pf.robot)
    robot = _limits(sec("limits"), robot)
    target_node = sec("target")
    shape_node, shape, size = _target_shape(target_node)
    target = _target(target_node, src)
    impact = _impact(sec("impact"), robot, src)
    guidelines = _guidelines(sec("guidelines"), robot)
    state_node = sec("state")
    if state_node is None:
        raise _missing_section(src, "state", "a state section (at least q_deg)")
    state = read_state(state_node, robot)
    state_node.done()
    horizon = _horizon(sec("horizon"))
    problem = PlanProblem(
        robot=robot, source=src, state=state, target=target,
        contact=_contact(sec("contact"), robot), impact=impact, guidelines=guidelines,
        impact_mode=_impact_mode(sec("impact_mode"), robot, impact),
        base=placement, horizon=horizon, objective=_objective(sec("objective"), robot),
        solver=_solver(sec("solver")), robust=read_robust(sec("robust"), robot, guidelines),
        collision=_collision(sec("collision"), robot, shape_node, shape, size, horizon, src))
    return problem


def replace(problem: PlanProblem, **changes) -> PlanProblem:
    """A copy of ``problem`` with some fields changed (tests, benchmarks, random targets)."""
    return dataclasses.replace(problem, **changes)
