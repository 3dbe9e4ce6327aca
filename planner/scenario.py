"""What one simulation run simulates: the initial state, the impact (a prescribed force pulse or
a compliant contact), the plant's friction and the integrator settings, and how a problem file
describes them (``state:``, ``impact:`` and ``simulation:``; README "simulation:").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dynamics.errors import ConfigError
from dynamics.robot import Robot

from .blocks import RENAMED_STEP, read_impact, read_state, renamed
from .contact import ContactTarget, target_from_node
from .friction import Friction, friction_from_node

SHAPES = ("rect", "half_sine")
FRAMES = ("space", "link")
INTEGRATORS = ("auto", "cvodes", "scipy")
METHODS = ("RK45", "DOP853", "LSODA", "Radau", "BDF")
IMPACT_TYPES = ("pulse", "contact")


@dataclass(frozen=True)
class ForcePulse:
    """A prescribed impact force (the paper's Sections 6.1-6.2).

    Attributes
    ----------
    link : int
        Impacted link (1..n).
    s : float
        Impact point along the link axis from the link's joint, m (point [s, offset] in the link frame).
    magnitude : float
        Force magnitude, N (the peak of a half-sine).
    duration : float
        Pulse duration d, s.
    t0 : float
        Start time, s.
    angle : float
        Force direction from the link axis at t0, counter-clockwise, rad (pi/2: normal, local +y).
        Ignored when ``direction`` is given.
    direction : tuple or None
        Inertial direction at t0 (any non-zero 2-vector); overrides ``angle``.
    shape : str
        ``rect`` or ``half_sine``.
    frame : str
        ``space``: the direction stays fixed in space from t0; ``link``: it turns with the link.
    offset : float
        Lateral offset of the impact point (local y), m.
    """

    link: int
    s: float
    magnitude: float
    duration: float
    t0: float = 0.0
    angle: float = math.pi / 2
    direction: tuple | None = None
    shape: str = "rect"
    frame: str = "space"
    offset: float = 0.0

    @property
    def impulse(self) -> float:
        """Magnitude of the applied impulse, N s."""
        return self.magnitude * self.duration * (2 / math.pi if self.shape == "half_sine" else 1.0)

    @property
    def t1(self) -> float:
        """End time, s."""
        return self.t0 + self.duration


def pulse_magnitude(impulse: float, duration: float, shape: str) -> float:
    """Force magnitude (N; a half-sine's peak) of a pulse of ``impulse`` N s over ``duration`` s."""
    return impulse / duration if shape == "rect" else impulse * math.pi / (2 * duration)


@dataclass(frozen=True)
class Scenario:
    """One simulation run.

    Attributes
    ----------
    q0, v0 : tuple
        Initial state (nq and nv entries; m, rad, m/s, rad/s, model order).
    t_end : float
        End time, s.
    impact : ForcePulse or ContactTarget
    contact_link, contact_s, contact_offset
        Robot contact point for a ContactTarget (link index, m along the axis, m lateral).
    friction : Friction
        Joint friction of the plant.
    saturate : bool
        Clip the actuator efforts at ``robot.torque_limits``.
    dt_out : float
        Output sample step, s (``simulation.output_step_s``; inside a pulse at most duration / 200).
    rtol, atol : float
        Integrator tolerances.
    integrator : str
        ``auto`` (cvodes for a pulse, scipy for contact), ``cvodes`` or ``scipy``.
    method : str
        solve_ivp method for the scipy integrator.
    compiled : bool
        Compile the right-hand side to C (scipy integrator).
    q_ref : tuple or None
        Reference pose of the PD and CTC controllers (its actuated entries are used); the
        reference moves as q_ref + v0 t. Default: q0.
    source : str
        File the scenario came from (named in error messages).
    """

    q0: tuple
    v0: tuple
    t_end: float
    impact: ForcePulse | ContactTarget
    contact_link: int | None = None
    contact_s: float | None = None
    contact_offset: float = 0.0
    friction: Friction = field(default_factory=Friction)
    saturate: bool = True
    dt_out: float = 1e-3
    rtol: float = 1e-9
    atol: float = 1e-10
    integrator: str = "auto"
    method: str = "DOP853"
    compiled: bool = True
    q_ref: tuple | None = None
    source: str = "<Scenario>"

    @property
    def is_pulse(self) -> bool:
        return isinstance(self.impact, ForcePulse)

    @property
    def link(self) -> int:
        """The struck link (1..n)."""
        return self.impact.link if self.is_pulse else self.contact_link

    @property
    def point_local(self) -> tuple[float, float]:
        """The struck point in the link frame, m."""
        if self.is_pulse:
            return (self.impact.s, self.impact.offset)
        return (self.contact_s, self.contact_offset)

    def describe(self, robot: Robot) -> str:
        """One line saying what is simulated."""
        imp = self.impact
        if self.is_pulse:
            d = (f"direction ({imp.direction[0]:g}, {imp.direction[1]:g})" if imp.direction is not None
                 else f"{math.degrees(imp.angle):g} deg from the link axis")
            return (f"{imp.shape} pulse {imp.magnitude:g} N for {imp.duration:g} s at t = {imp.t0:g} s on "
                    f"{robot.link_names[imp.link - 1]} at s = {imp.s:g} m, {d} ({imp.frame} frame)")
        return (f"compliant contact ({imp.law}) with a {imp.mass:g} kg target at {robot.link_names[self.link - 1]} "
                f"s = {self.point_local[0]:g} m")


def validate(robot: Robot, sc: Scenario) -> None:
    """Check a scenario against its robot; ConfigError naming the problem-file key of the first bad value."""
    src = sc.source

    def bad(key, expected, got):
        raise ConfigError(src, key, expected, got)

    for name, key, size in (("q0", "state", robot.nq), ("v0", "state", robot.nv), ("q_ref", "q_ref", robot.nq)):
        val = getattr(sc, name)
        if val is None and name == "q_ref":
            continue
        if len(val) != size or not all(math.isfinite(float(x)) for x in val):
            bad(key, f"{size} finite numbers ({', '.join(robot.q_keys if name != 'v0' else robot.v_keys)})",
                list(val))
    if not (math.isfinite(sc.t_end) and sc.t_end > 0):
        bad("simulation.t_end", "a positive time in s", sc.t_end)
    if not sc.dt_out > 0:
        bad("simulation.output_step_s", "a positive time step in s", sc.dt_out)
    if sc.integrator not in INTEGRATORS:
        bad("simulation.integrator", "one of " + ", ".join(INTEGRATORS), sc.integrator)
    if not (sc.rtol > 0 and sc.atol > 0):
        bad("simulation.rtol", "positive tolerances", (sc.rtol, sc.atol))
    link = sc.link
    if not (isinstance(link, int) and not isinstance(link, bool) and 1 <= link <= robot.n):
        bad("impact.link", f"a link index in 1..{robot.n}", link)
    L = robot.links[link - 1].length
    s = sc.point_local[0]
    if not (isinstance(s, (int, float)) and 0.0 <= s <= L):
        bad("impact.point", f"a distance along link {link} in [0, {L:g}] m", s)
    if isinstance(sc.impact, ForcePulse):
        p = sc.impact
        if not (p.duration > 0 and math.isfinite(p.duration)):
            bad("impact.duration_s", "a positive duration in s", p.duration)
        if not (p.magnitude >= 0 and math.isfinite(p.magnitude)):
            bad("impact.force_N", "a non-negative force in N", p.magnitude)
        if not p.t0 >= 0:
            bad("impact.start_s", "a non-negative start time in s", p.t0)
        if p.t1 > sc.t_end + 1e-12:
            bad("impact.duration_s", f"a pulse that ends by t_end = {sc.t_end:g} s (start_s + duration_s)",
                p.duration)
        if p.shape not in SHAPES:
            bad("impact.shape", "one of " + ", ".join(SHAPES), p.shape)
        if p.frame not in FRAMES:
            bad("impact.frame", "one of " + ", ".join(FRAMES), p.frame)
        if p.direction is not None and (len(p.direction) != 2 or math.hypot(*p.direction) == 0):
            bad("impact.direction", "a non-zero 2-vector", p.direction)
    elif isinstance(sc.impact, ContactTarget):
        for key, expected, got in sc.impact.problems():
            bad(f"impact.target.{key}", expected, got)
    else:
        bad("impact", "a ForcePulse or a ContactTarget", type(sc.impact).__name__)


# ---------------------------------------------------------------------- problem file
#: Keys of ``simulation:`` in earlier versions -> where they went.
RENAMED_SIMULATION = {
    "q_deg": "state.q_deg", "base_position": "state.base_position_m", "base_angle_deg": "state.base_angle_deg",
    "v0": "state.base_velocity_m_s, state.base_rate_deg_s and state.dq_deg_s", "target": "impact.target",
}
#: ``impact:`` keys that only a pulse takes.
PULSE_KEYS = ("angle_deg", "direction", "direction_axes", "impulse_Ns", "force_N", "duration_s", "start_s", "shape",
              "frame")


def _impact_point(node, spec, robot: Robot, link: int) -> tuple[float, float]:
    """``impact.point`` (read as ``spec``) as (s, offset) in the link frame, m."""
    pnode = node.child("point")
    hit = robot.links[link - 1]
    if spec.kind == "best":
        raise pnode.error("tip, cop, a distance in m along the link, or [x, y] in the link frame, m (best is for "
                          "plan and analyze)")
    if spec.kind == "tip":
        s, off = hit.length, 0.0
    elif spec.kind == "cop":
        # the CoP lies on the joint-CM line, off the axis when the CM is
        s, off = hit.l_cop * math.cos(hit.cm_angle), hit.l_cop * math.sin(hit.cm_angle)
    elif spec.kind == "along":
        s, off = spec.value[0], 0.0
    else:
        s, off = spec.value
    if not 0.0 <= s <= hit.length:
        raise pnode.error(f"a distance along link {link} in [0, {hit.length:g}] m, or tip, cop", s)
    return float(s), float(off)


def _pulse(node, imp, robot: Robot, link: int, s: float, offset: float, t_end: float) -> ForcePulse:
    """The ForcePulse of an ``impact:`` block ``imp`` (read from ``node``)."""
    hit = robot.links[link - 1]
    shape = imp.shape or "rect"
    # the file's angle is from the joint-CM line; ForcePulse's from the link axis
    angle = (imp.angle if imp.angle is not None else math.pi / 2) + hit.cm_angle
    direction = None
    if imp.direction is not None:
        if imp.direction_axes == "link":
            angle = math.atan2(imp.direction[1], imp.direction[0])
        else:
            direction = imp.direction
    magnitude = imp.force if imp.force is not None else pulse_magnitude(imp.impulse, imp.duration, shape)
    pulse = ForcePulse(link=link, s=s, offset=offset, magnitude=magnitude, duration=imp.duration,
                       t0=imp.start if imp.start is not None else 0.0, angle=angle, direction=direction, shape=shape,
                       frame=imp.frame or "space")
    if pulse.t1 > t_end + 1e-12:
        raise node.child("duration_s").error(f"a pulse that ends by t_end = {t_end:g} s "
                                             f"(start_s {pulse.t0:g} s + duration_s)")
    return pulse


def scenario_from_problem(pf) -> Scenario:
    """The scenario of a problem file (a :class:`~planner.config.ProblemFile`): ``state:`` (the
    initial state), ``impact:`` (the pulse or the contact) and ``simulation:`` (end time, output
    step, friction, saturation, integrator); README "simulation:"."""
    robot = pf.robot
    src = str(pf.path)
    # a null section is not a mapping (the error says so), a missing one is missing
    node = pf.root.child("simulation") if pf.root.has("simulation") else None
    if node is None:
        raise ConfigError(src, "simulation", "a simulation section (t_end, output_step_s, ...)",
                          raw="expected a simulation section (t_end, output_step_s, ...), "
                              "got nothing (missing required section)")
    node.mapping()
    renamed(node, RENAMED_SIMULATION)
    renamed(node, RENAMED_STEP)
    if node.has("impact"):
        raise ConfigError(src, "simulation.impact", "the impact at the top level",
                          raw="this section moved: use the top-level impact section (README 'simulation:')")
    if pf.section("state") is None:
        raise ConfigError(src, "state", "a state section (at least q_deg)",
                          raw="expected a state section (at least q_deg), got nothing (missing required section)")
    state_node = pf.section("state")
    state = read_state(state_node, robot)
    state_node.done()
    t_end = node.child("t_end").number("time", positive=True)
    dt_out = node.child("output_step_s", 1e-3).number("time", positive=True)
    imp = pf.section("impact")
    if imp is None:
        raise ConfigError(src, "impact", "an impact section (type, link, point, force_N, duration_s, ...)",
                          raw="expected an impact section (type, link, point, force_N, duration_s, ...), "
                              "got nothing (missing required section)")
    imp.mapping()
    kind = imp.child("type", "pulse").string(IMPACT_TYPES)
    if kind == "pulse":
        imp.reject("target", "for impact type pulse (a prescribed force; the target is for type contact)")
        block = read_impact(imp, robot, require=("point", "impulse_Ns", "duration_s"),
                            allow=("link", "point", *PULSE_KEYS))
    else:
        for key in PULSE_KEYS:
            imp.reject(key, "for impact type contact (the contact law sets the force; see impact.target)")
        block = read_impact(imp, robot, require=("point",), allow=("link", "point"))
    link = robot.n if block.link is None else block.link + 1
    s, offset = _impact_point(imp, block.point, robot, link)
    if kind == "pulse":
        impact = _pulse(imp, block, robot, link, s, offset, t_end)
        contact = {}
    else:
        impact = target_from_node(imp.child("target"))
        contact = dict(contact_link=link, contact_s=s, contact_offset=offset)
    imp.done()
    friction = friction_from_node(node.optional("friction"))
    sat = node.optional("saturate")
    integ = node.optional("integrator")
    meth = node.optional("method")
    rt, at = node.optional("rtol"), node.optional("atol")
    sc = Scenario(q0=state.q, v0=state.v, t_end=t_end, impact=impact, friction=friction,
                  saturate=sat.boolean() if sat else True, dt_out=dt_out,
                  integrator=integ.string(INTEGRATORS) if integ else "auto",
                  method=meth.string(METHODS) if meth else "DOP853",
                  rtol=rt.number("tolerance", positive=True) if rt else 1e-9,
                  atol=at.number("tolerance", positive=True) if at else 1e-10, source=src, **contact)
    node.done()
    validate(robot, sc)
    return sc
