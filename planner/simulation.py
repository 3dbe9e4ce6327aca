"""Time-domain simulation of the free-floating robot through an impact.

The closed loop (plant forward dynamics + joint friction + saturation + controller + impact model
+ Newton-Euler reactions) is built once as CasADi SX expressions and wrapped in named Functions:

    rhs(t, x, p) -> xdot        out(t, x, p) -> vdot, tau, F, point, N, N_local, T, ...

The state x holds q, v, the LuGre bristle states (if any), the target body's state (compliant
contact), and two quadratures: the integral of every joint reaction force and of the applied
contact force, so reaction impulses come out of the integrator at its own accuracy.

The run is integrated piecewise: before the impact, during it, after it. For a prescribed force
pulse the pieces are [0, t0], [t0, t0 + d], [t0 + d, t_end]; for compliant contact the pieces end
at the events gap = 0 (touch, separation) and, for a spring-damper law, at the instant the contact
force would turn into tension. The phase (0 before, 1 during, 2 after) is a parameter of each piece:
it is what IC2's force sensor reports and where the rectangular pulse switches, so no integrator
ever steps across a discontinuity.

Integrators: ``cvodes`` (CasADi's SUNDIALS interface; the whole loop runs in compiled code) for
force pulses, ``scipy`` (solve_ivp, with events, for contact; the right-hand side is compiled to C
by dynamics/codegen.py when ``compiled``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from dataclasses import replace as replace_dc

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import OptimizeResult

from dynamics.errors import ConfigError, SolverError
from dynamics.store import STORE
from dynamics.impulse import contact_wrench
from dynamics.kinematics import body_angles, rot
from dynamics.multibody import Multibody
from dynamics.robot import Robot
from dynamics.schema import Literal

from .controllers import (Controller, LoopContext, as_controller, controller_torque, estimate_robot,
                          torque_limits)
from .friction import Friction, friction_estimate, friction_torque

SHAPES = ("rect", "half_sine")
FRAMES = ("space", "link")
CONTACT_LAWS = ("hunt_crossley", "spring_damper")
INTEGRATORS = ("auto", "cvodes", "scipy")


class SimulationError(SolverError):
    """The integrator failed."""


# ---------------------------------------------------------------------- scenario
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
        return self.t0 + self.duration


@dataclass(frozen=True)
class ContactTarget:
    """A free-floating target body met through a compliant contact.

    The target has a flat face whose outward normal is the -x axis of the target frame, at
    ``depth`` from its CM. The robot's contact point meets the face; the normal force follows the
    penetration delta (m) and its rate:

    * ``spring_damper``: F_n = max(0, k delta + c delta_dot),
    * ``hunt_crossley``: F_n = max(0, k delta^e (1 + c delta_dot))  (c in s/m),

    frictionless, so it acts along the face normal: +F_n n on the robot point, -F_n n on the target.

    Attributes
    ----------
    mass, inertia : float
        Target mass (kg) and inertia about its CM (kg m^2).
    position : tuple
        Target CM at t = 0 (inertial, m).
    angle : float
        Target attitude at t = 0, rad.
    velocity : tuple
        Target CM velocity (m/s).
    rate : float
        Target angular rate (rad/s).
    depth : float
        Distance from the target CM to its face, m.
    law : str
        ``hunt_crossley`` or ``spring_damper``.
    stiffness : float
        k, N/m (spring-damper) or N/m^e (Hunt-Crossley).
    damping : float
        c, N s/m (spring-damper) or s/m (Hunt-Crossley).
    exponent : float
        e of the Hunt-Crossley law (1.5 for Hertzian contact).
    """

    mass: float
    inertia: float
    position: tuple
    angle: float = 0.0
    velocity: tuple = (0.0, 0.0)
    rate: float = 0.0
    depth: float = 0.0
    law: str = "hunt_crossley"
    stiffness: float = 1e6
    damping: float = 0.2
    exponent: float = 1.5


@dataclass(frozen=True)
class Scenario:
    """One simulation run.

    Attributes
    ----------
    q0, v0 : tuple
        Initial state (nv each; m, rad, m/s, rad/s).
    t_end : float
        End time, s.
    impact : ForcePulse or ContactTarget
    contact_link, contact_s, contact_offset
        Robot contact point for a ContactTarget (link index, m along the axis, m lateral).
    friction : Friction
        Joint friction of the plant.
    saturate : bool
        Clip motor torques at the links' ``torque_limit`` and the wheel at ``wheel_torque_limit``.
    dt_out : float
        Output sample step, s (inside the impact window the step is at most duration / 200).
    rtol, atol : float
        Integrator tolerances.
    integrator : str
        ``auto`` (cvodes for a pulse, scipy for contact), ``cvodes`` or ``scipy``.
    method : str
        solve_ivp method for the scipy integrator.
    compiled : bool
        Compile the right-hand side to C (scipy integrator).
    q_ref : tuple or None
        Reference pose of the PD and CTC controllers (nv; its actuated entries are used); the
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
        return self.impact.link if self.is_pulse else self.contact_link

    @property
    def point_local(self) -> tuple[float, float]:
        if self.is_pulse:
            return (self.impact.s, self.impact.offset)
        return (self.contact_s, self.contact_offset)


def validate(robot: Robot, sc: Scenario) -> None:
    """Check a scenario against its robot; ConfigError naming the key on the first bad value."""
    src = sc.source

    def bad(key, expected, got):
        raise ConfigError(src, f"simulation.{key}", expected, got)

    for name in ("q0", "v0", "q_ref"):
        val = getattr(sc, name)
        if val is None and name == "q_ref":
            continue
        if len(val) != robot.nv or not all(math.isfinite(float(x)) for x in val):
            bad(name, f"{robot.nv} finite numbers (x_b, y_b, theta_b, q_1..q_{robot.n})", list(val))
    if not (math.isfinite(sc.t_end) and sc.t_end > 0):
        bad("t_end", "a positive time in s", sc.t_end)
    if not sc.dt_out > 0:
        bad("dt_out", "a positive time step in s", sc.dt_out)
    if sc.integrator not in INTEGRATORS:
        bad("integrator", "one of " + ", ".join(INTEGRATORS), sc.integrator)
    if not (sc.rtol > 0 and sc.atol > 0):
        bad("rtol", "positive tolerances", (sc.rtol, sc.atol))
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
            bad("impact.duration", "a positive duration in s", p.duration)
        if not (p.magnitude >= 0 and math.isfinite(p.magnitude)):
            bad("impact.force", "a non-negative force in N", p.magnitude)
        if not p.t0 >= 0:
            bad("impact.start", "a non-negative start time in s", p.t0)
        if p.t1 > sc.t_end + 1e-12:
            bad("impact.duration", f"a pulse that ends by t_end = {sc.t_end:g} s (start + duration)", p.duration)
        if p.shape not in SHAPES:
            bad("impact.shape", "one of " + ", ".join(SHAPES), p.shape)
        if p.frame not in FRAMES:
            bad("impact.frame", "one of " + ", ".join(FRAMES), p.frame)
        if p.direction is not None and (len(p.direction) != 2 or math.hypot(*p.direction) == 0):
            bad("impact.direction", "a non-zero 2-vector", p.direction)
    elif isinstance(sc.impact, ContactTarget):
        c = sc.impact
        for key in ("mass", "inertia", "stiffness", "exponent"):
            if not getattr(c, key) > 0:
                bad(f"target.{key}", "a positive number", getattr(c, key))
        if not c.damping >= 0:
            bad("target.damping", "a non-negative number", c.damping)
        if c.law not in CONTACT_LAWS:
            bad("target.law", "one of " + ", ".join(CONTACT_LAWS), c.law)
    else:
        bad("impact", "a ForcePulse or a ContactTarget", type(sc.impact).__name__)


# ---------------------------------------------------------------------- named vectors
class _Struct:
    """Named slices of one symbolic vector (states or parameters); no stride indexing."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.parts: dict[str, tuple[int, int]] = {}
        self.syms: list = []
        self.size = 0

    def add(self, name: str, n: int):
        s = ca.SX.sym(f"{self.prefix}_{name}", n)
        self.parts[name] = (self.size, self.size + n)
        self.syms.append(s)
        self.size += n
        return s

    def sym(self):
        return ca.vertcat(*self.syms) if self.syms else ca.SX(0, 1)

    def pack(self, values: dict) -> np.ndarray:
        out = np.zeros(self.size)
        for name, (a, b) in self.parts.items():
            if name in values:
                out[a:b] = np.broadcast_to(np.asarray(values[name], float).ravel(), (b - a,))
        return out

    def get(self, vec: np.ndarray, name: str) -> np.ndarray:
        a, b = self.parts[name]
        return np.asarray(vec)[a:b]

    def has(self, name: str) -> bool:
        return name in self.parts


# ---------------------------------------------------------------------- closed loop
def multibody(robot: Robot) -> Multibody:
    """One Multibody per robot (the Functions are built once)."""
    return STORE.get("multibody_numeric", robot, lambda: Multibody(robot))


class ClosedLoop:
    """The closed-loop Functions for one robot, controller, impact kind, friction model and link."""

    def __init__(self, robot: Robot, controller: Controller, *, pulse: bool, link: int, friction: Friction,
                 saturate: bool):
        self.robot, self.controller, self.pulse, self.link, self.friction = robot, controller, pulse, link, friction
        n, nv = robot.n, robot.nv
        n_act = len(robot.actuated)
        mb = multibody(robot)
        est = estimate_robot(robot, controller.model_error)
        mb_est = multibody(est)
        X = _Struct("x")
        q, v = X.add("q", nv), X.add("v", nv)
        z = X.add("z", n) if friction.n_states else None
        tgt = None if pulse else X.add("target", 6)
        X.add("IN", 2 * n)
        X.add("IF", 2)
        P = _Struct("p")
        phase = P.add("phase", 1)
        p_local = P.add("point", 2)
        ref = {"qa0": P.add("qa0", n_act), "va0": P.add("va0", n_act), "qs": P.add("qs", n_act),
               "vs": P.add("vs", n_act), "ts": P.add("ts", 1)}
        t = ca.SX.sym("t")
        angles = body_angles(robot, q)
        in_impact = ca.fabs(phase - 1) < 0.5
        extra = {}
        if pulse:
            t0, dur, mag = P.add("t0", 1), P.add("duration", 1), P.add("magnitude", 1)
            dir_space, ang = P.add("dir_space", 2), P.add("angle", 1)
            follow, half_sine = P.add("follow", 1), P.add("half_sine", 1)
            shape = ca.if_else(half_sine > 0.5, ca.sin(math.pi * (t - t0) / dur), 1.0)
            d_link = rot(angles[link]) @ ca.vertcat(ca.cos(ang), ca.sin(ang))
            direction = ca.if_else(follow > 0.5, d_link, dir_space)
            F = ca.if_else(in_impact, mag * shape, 0.0) * direction
        else:
            m_t, I_t, depth = P.add("t_mass", 1), P.add("t_inertia", 1), P.add("t_depth", 1)
            k_c, c_c, e_c, hc = P.add("k", 1), P.add("c", 1), P.add("e", 1), P.add("hunt_crossley", 1)
            c_t, th_t, vc_t, w_t = tgt[0:2], tgt[2], tgt[3:5], tgt[5]
            r_p = mb.point(link)(q, p_local)[0]
            nrm = rot(th_t) @ ca.DM([-1.0, 0.0])
            face = c_t + rot(th_t) @ ca.vertcat(-depth, 0)
            gap = ca.dot(nrm, r_p - face)
            pos = ca.vertcat(q, tgt[0:3])
            vel = ca.vertcat(v, tgt[3:6])
            gap_dot = ca.jtimes(gap, pos, vel)
            delta, delta_dot = -gap, -gap_dot
            dpos = ca.fmax(delta, 0)
            raw_sd = k_c * delta + c_c * delta_dot
            raw_hc = k_c * dpos**e_c * (1 + c_c * delta_dot)
            fn_raw = ca.if_else(hc > 0.5, raw_hc, raw_sd)
            fn = ca.if_else(delta > 0, ca.fmax(fn_raw, 0), 0)
            F = fn * nrm
            F_t = -F
            a_t = F_t / m_t
            alpha_t = (ca.cross(ca.vertcat(r_p - c_t, 0), ca.vertcat(F_t, 0))[2]) / I_t
            tgt_dot = ca.vertcat(vc_t, w_t, a_t, alpha_t)
            # relative normal velocity of the robot point away from the face (> 0: separating)
            extra = {"gap": gap, "fn_raw": fn_raw, "sep_vel": gap_dot}
        w_ext = contact_wrench(robot, q, link, p_local, F)
        tau_f, zdot = friction_torque(friction, v[3:], z)
        n_fr = friction_estimate(friction, v[3:], z)
        ctx = LoopContext(robot=robot, est=est, mb=mb, mb_est=mb_est, t=t, q=q, v=v, phase=phase, link=link,
                          p_local=p_local, F=F, w_ext=w_ext, tau_fric=tau_f, n_fr=n_fr, ref=ref)
        tau_cmd, sat = controller_torque(controller, ctx)
        # efforts that go through motors (brakes are not limited)
        self.limited = bool(sat)
        tau = tau_cmd
        if sat and saturate:
            lim = torque_limits(robot)
            tau = ca.vertcat(*[tau_cmd[i] if math.isinf(l) else ca.fmin(ca.fmax(tau_cmd[i], -l), l)
                               for i, l in enumerate(lim)])
        fric_gen = ca.vertcat(*[(-tau_f[dof - 3] if dof >= 3 else 0) for dof in robot.actuated])
        vdot = mb.fd(q, v, tau + fric_gen, w_ext)
        N, N_local, T = mb.reactions(q, v, vdot, w_ext)
        parts = [v, vdot]
        if z is not None:
            parts.append(zdot)
        if tgt is not None:
            parts.append(tgt_dot)
        parts += [ca.vec(N), F]
        xdot = ca.vertcat(*parts)
        x, p = X.sym(), P.sym()
        self.X, self.P = X, P
        self.rhs = ca.Function("sim_rhs", [t, x, p], [xdot], ["t", "x", "p"], ["xdot"])
        plin, L = mb.momentum(q, v)
        outs = {"vdot": vdot, "tau": tau, "tau_cmd": tau_cmd, "F": F, "point": mb.point(link)(q, p_local)[0],
                "N": N, "N_local": N_local, "T": T, "p_lin": plin, "L": L, "E": mb.energy(q, v), "tau_fric": tau_f}
        if not pulse:
            outs.update(extra)
            self.events = ca.Function("sim_events", [t, x, p], [ca.vertcat(extra["gap"], extra["fn_raw"])],
                                      ["t", "x", "p"], ["g"])
        self.out_names = list(outs)
        self.out = ca.Function("sim_out", [t, x, p], list(outs.values()), ["t", "x", "p"], self.out_names)
        # one flat column per sample: a single DM -> numpy conversion for a whole segment
        self.out_shapes = [tuple(e.shape) for e in outs.values()]
        self.out_flat = ca.Function("sim_out_flat", [t, x, p], [ca.vertcat(*[ca.vec(e) for e in outs.values()])],
                                    ["t", "x", "p"], ["y"])
        self.jac = ca.Function("sim_jac", [t, x, p], [ca.jacobian(xdot, x)], ["t", "x", "p"], ["J"])
        self._dae = {"t": t, "x": x, "p": p, "ode": xdot}
        self._compiled = None
        self._out_c = None
        self._maps: dict = {}
        self._integrators: dict = {}

    # -------------------------------------------------------------- integrators
    def outputs(self, compiled: bool):
        """The flat output Function, compiled to C when asked and a compiler is there."""
        if not compiled:
            return self.out_flat
        if self._out_c is None:
            from dynamics.codegen import CompileError, compile_function  # noqa: PLC0415
            try:
                tag = f"simout_{self.robot.name}_{self.controller.kind}".replace("-", "_")
                self._out_c = compile_function(self.out_flat, tag)
            except CompileError:
                self._out_c = self.out_flat
        return self._out_c

    def compiled(self):
        """(rhs, jac, events) compiled to C (cached on disk by dynamics.codegen)."""
        if self._compiled is None:
            from dynamics.codegen import compile_functions  # noqa: PLC0415 - only when C is wanted
            fs = [self.rhs, self.jac] + ([] if self.pulse else [self.events])
            tag = f"sim_{self.robot.name}_{self.controller.kind}".replace("-", "_")
            lib = compile_functions(fs, tag)
            self._compiled = (lib["sim_rhs"], lib["sim_jac"], lib.get("sim_events"))
        return self._compiled

    def cvodes(self, n_out: int, rtol: float, atol: float):
        """A cvodes integrator over the normalised segment time tau in [0, 1] with n_out + 1 outputs."""
        key = (n_out, rtol, atol)
        if key not in self._integrators:
            tau = ca.SX.sym("tau")
            ta, tb = ca.SX.sym("ta"), ca.SX.sym("tb")
            t = self._dae["t"]
            ode = ca.substitute(self._dae["ode"], t, ta + (tb - ta) * tau) * (tb - ta)
            p = ca.vertcat(self._dae["p"], ta, tb)
            dae = {"t": tau, "x": self._dae["x"], "p": p, "ode": ode}
            grid = list(np.linspace(0.0, 1.0, n_out + 1))
            opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200000,
                    # failures become one SimulationError line, not SUNDIALS' and CasADi's own prints
                    "disable_internal_warnings": True, "show_eval_warnings": False}
            self._integrators[key] = ca.integrator("sim_cvodes", "cvodes", dae, 0.0, grid, opts)
        return self._integrators[key]


def closed_loop(robot: Robot, controller: Controller, sc: Scenario) -> ClosedLoop:
    key = (robot, controller.structure, sc.is_pulse, sc.link, sc.friction, sc.saturate)
    return STORE.get("closed_loop", key, lambda: ClosedLoop(robot, controller, pulse=sc.is_pulse, link=sc.link,
                                                           friction=sc.friction, saturate=sc.saturate))


# ---------------------------------------------------------------------- result
class SimulationResult(OptimizeResult):
    """Time histories and metrics of one run (README.md, "Outputs", lists the keys)."""


def _segment_grid(ta: float, tb: float, dt: float) -> int:
    return max(2, int(math.ceil((tb - ta) / dt - 1e-9)))


# ---------------------------------------------------------------------- work bounds
#: Estimated memory of the held time histories, all runs of one command together, bytes.
MAX_MEMORY = 2 * 1024**3
#: Estimated wall time of one command's runs together, s.
MAX_TIME = 600.0
#: Above this estimated wall time (s) a progress line goes to stderr.
PROGRESS_AFTER = 5.0
#: Cost model, measured on the Table 1 robot (2 links) on a loaded 2-core machine (README, Limits):
#: resident memory 1.2-1.6 kB per output sample, i.e. about 4 copies of the 47 doubles a sample
#: holds (states and outputs), doubles per sample ~ 12 n + 24; wall time 27-72 us per output
#: sample, plus 2.7 ms per simulated second with free joints (a tumbling robot keeps the
#: integrator's steps short; controlled joints cost ~20x less).
BYTES_PER_DOUBLE_HELD = 8 * 4
SECONDS_PER_SAMPLE = 75e-6
SECONDS_PER_SIMULATED_SECOND = 3e-3


def samples_estimate(sc: Scenario) -> int:
    """Output samples of one run of ``sc`` (the pulse window sampled at min(dt_out, duration / 200))."""
    if sc.is_pulse:
        d = sc.impact.duration
        inner = (d / min(sc.dt_out, d / 200)) if d > 0 else 0.0
        return int(min(1e18, max(0.0, sc.t_end - d) / sc.dt_out + inner + 3))
    return int(min(1e18, sc.t_end / sc.dt_out + 3))  # the contact window's finer samples are few


def work_estimate(robot: Robot, sc: Scenario, runs: int = 1) -> dict:
    """Estimated cost of ``runs`` runs of ``sc``: samples (per run), memory (bytes, all runs held), time (s)."""
    samples = samples_estimate(sc)
    doubles = 12 * robot.n + 24
    memory = float(samples) * doubles * BYTES_PER_DOUBLE_HELD * runs
    seconds = (float(samples) * SECONDS_PER_SAMPLE * max(1.0, robot.n / 2)
               + sc.t_end * SECONDS_PER_SIMULATED_SECOND) * runs
    return {"samples": samples, "memory": memory, "time": seconds, "runs": runs}


def _gib(x: float) -> str:
    return f"{x / 1024**3:.3g} GiB"


def check_work(robot: Robot, sc: Scenario, runs: int = 1, key: str = "simulation.t_end") -> dict:
    """Refuse a simulation whose estimated memory or time exceeds :data:`MAX_MEMORY` / :data:`MAX_TIME`.

    Returns the estimate (see :func:`work_estimate`).

    Raises
    ------
    ConfigError
        Naming ``key``, the estimate and the limit, before any work starts.
    """
    est = work_estimate(robot, sc, runs)
    if est["memory"] > MAX_MEMORY or est["time"] > MAX_TIME:
        what = (f"t_end = {sc.t_end:g} s at dt_out = {sc.dt_out:g} s: {est['samples']:.3g} samples per run x "
                f"{runs} run{'s' if runs > 1 else ''}, about {_gib(est['memory'])} and {est['time']:.3g} s")
        raise ConfigError(sc.source, key, "a run within the limits",
                          raw=f"expected a run within {_gib(MAX_MEMORY)} and {MAX_TIME:g} s (estimated), got {what}; "
                              "shorten t_end or raise dt_out")
    return est


def simulate(robot: Robot, sc: Scenario, controller: str | Controller = "ic2") -> SimulationResult:
    """Simulate scenario ``sc`` under ``controller``; returns a :class:`SimulationResult`.

    Raises
    ------
    ConfigError
        On a scenario that does not fit the robot, or an unknown controller name.
    SimulationError
        When the integrator fails.
    """
    ctrl = as_controller(controller, sc.source)
    validate(robot, sc)
    check_work(robot, sc)
    timings = {}
    tic = time.perf_counter()
    loop = closed_loop(robot, ctrl, sc)
    integ = sc.integrator
    if integ == "auto":
        integ = "cvodes" if sc.is_pulse else "scipy"
    if integ == "cvodes" and not sc.is_pulse:
        raise ConfigError(sc.source, "simulation.integrator", "scipy for a compliant contact (events)", integ)
    if integ == "scipy" and sc.compiled:
        loop.compiled()
    loop.outputs(sc.compiled)
    timings["build"] = time.perf_counter() - tic
    tic = time.perf_counter()
    runner = _PulseRun if sc.is_pulse else _ContactRun
    runner_obj = runner(robot, sc, ctrl, loop, integ)
    segs = runner_obj.run()
    timings["integrator_setup"] = runner_obj.setup
    timings["integrate"] = time.perf_counter() - tic - runner_obj.setup
    tic = time.perf_counter()
    res = _assemble(robot, sc, ctrl, loop, segs)
    timings["outputs"] = time.perf_counter() - tic
    res["timings"] = timings
    res["nfev"] = runner_obj.nfev
    return res


def simulate_many(robot: Robot, sc: Scenario, controllers) -> dict[str, SimulationResult]:
    """simulate() for several controllers (names or Controller objects), keyed by name."""
    out = {}
    for c in controllers:
        ctrl = as_controller(c, sc.source)
        out[ctrl.name] = simulate(robot, sc, ctrl)
    return out


class _Run:
    """Piecewise integration; each segment is (phase, params, t array, x array (nx x N), nfev)."""

    def __init__(self, robot, sc, ctrl, loop: ClosedLoop, integ: str):
        self.robot, self.sc, self.ctrl, self.loop, self.integ = robot, sc, ctrl, loop, integ
        self.nfev = 0
        self.setup = 0.0          # integrator construction (once per output grid size), s
        act = list(robot.actuated)
        q0, v0 = np.asarray(sc.q0, float), np.asarray(sc.v0, float)
        self.act = act
        qr = np.asarray(sc.q_ref, float) if sc.q_ref is not None else q0
        self.base_params = {"point": sc.point_local, "qa0": qr[act], "va0": v0[act], "qs": q0[act],
                            "vs": v0[act], "ts": 0.0}
        X = loop.X
        vals = {"q": q0, "v": v0}
        if X.has("target"):
            tg = sc.impact
            vals["target"] = [tg.position[0], tg.position[1], tg.angle, tg.velocity[0], tg.velocity[1], tg.rate]
        self.x0 = X.pack(vals)

    def integrate(self, ta, tb, x0, pvec, dt, events=None):
        n_out = _segment_grid(ta, tb, dt)
        sc = self.sc
        if self.integ == "cvodes":
            tic = time.perf_counter()
            F = self.loop.cvodes(n_out, sc.rtol, sc.atol)
            self.setup += time.perf_counter() - tic
            try:
                sol = F(x0=x0, p=np.concatenate([pvec, [ta, tb]]))
            except RuntimeError as exc:
                last = str(exc).strip().splitlines()[-1] if str(exc).strip() else "cvodes error"
                raise SimulationError(f"cvodes failed between t = {ta:.6g} s and {tb:.6g} s: {last}") from None
            xs = np.asarray(sol["xf"])          # the grid starts at tau = 0: column 0 is x0
            ts = np.linspace(ta, tb, n_out + 1)
            stats = F.stats()
            self.nfev += int(stats.get("nfevals", 0))
            return ts, xs, None
        if sc.compiled:
            rhs_f, jac_f, ev_f = self.loop.compiled()
        else:
            rhs_f, jac_f, ev_f = self.loop.rhs, self.loop.jac, getattr(self.loop, "events", None)
        pv = ca.DM(pvec)

        def fun(t, x):
            return np.asarray(rhs_f(t, x, pv)).ravel()

        def jac(t, x):
            return np.asarray(jac_f(t, x, pv))

        evs = []
        if events:
            for idx, direction in events:
                def ev(t, x, _i=idx):
                    return float(ev_f(t, x, pv)[_i])
                ev.terminal = True
                ev.direction = direction
                evs.append(ev)
        kw = {"jac": jac} if sc.method in ("Radau", "BDF", "LSODA") else {}
        t_eval = np.linspace(ta, tb, n_out + 1)
        sol = solve_ivp(fun, (ta, tb), np.asarray(x0, float), method=sc.method, t_eval=t_eval, rtol=sc.rtol,
                        atol=sc.atol, events=evs or None, **kw)
        self.nfev += sol.nfev
        if sol.status < 0:
            raise SimulationError(f"integrator failed at t = {sol.t[-1] if sol.t.size else ta:.6g} s: {sol.message}")
        ts, xs = sol.t, sol.y
        hit = None
        if sol.status == 1:
            for j, te in enumerate(sol.t_events):
                if len(te):
                    hit = (j, float(te[0]), np.asarray(sol.y_events[j][0]))
            # keep the samples before the event and end exactly at it
            keep = ts < hit[1]
            ts = np.concatenate([ts[keep], [hit[1]]])
            xs = np.hstack([xs[:, keep], hit[2].reshape(-1, 1)])
        elif ts.size == 0 or ts[0] > ta:
            ts = np.concatenate([[ta], ts])
            xs = np.hstack([np.asarray(x0, float).reshape(-1, 1), xs])
        return ts, xs, hit

    def params(self, phase, **kw):
        vals = dict(self.base_params, phase=phase, **kw)
        return self.loop.P.pack(vals)

    def glide_params(self, x, t):
        X = self.loop.X
        q, v = X.get(x, "q"), X.get(x, "v")
        self.base_params.update(qs=q[self.act], vs=v[self.act], ts=t)


class _PulseRun(_Run):
    def run(self):
        sc, p = self.sc, self.sc.impact
        X = self.loop.X
        segs = []
        x = self.x0
        pulse_vals = {"t0": p.t0, "duration": p.duration, "magnitude": p.magnitude,
                      "half_sine": 1.0 if p.shape == "half_sine" else 0.0, "follow": 1.0 if p.frame == "link" else 0.0,
                      "angle": p.angle, "dir_space": (1.0, 0.0)}
        if p.t0 > 0:
            pv = self.params(0, **pulse_vals)
            ts, xs, _ = self.integrate(0.0, p.t0, x, pv, sc.dt_out)
            segs.append((0, pv, ts, xs))
            x = xs[:, -1]
        # the direction at t0, from the configuration at t0
        th = float(np.asarray(multibody(self.robot).fk(X.get(x, "q"))[2]).ravel()[p.link])
        if p.direction is not None:
            d = np.asarray(p.direction, float) / math.hypot(*p.direction)
            ang = math.atan2(d[1], d[0]) - th
        else:
            ang = p.angle
            d = np.array([math.cos(th + ang), math.sin(th + ang)])
        pulse_vals.update(angle=ang, dir_space=d)
        pv = self.params(1, **pulse_vals)
        ts, xs, _ = self.integrate(p.t0, p.t1, x, pv, min(sc.dt_out, p.duration / 200))
        segs.append((1, pv, ts, xs))
        x = xs[:, -1]
        if sc.t_end > p.t1 + 1e-12:
            self.glide_params(x, p.t1)
            pv = self.params(2, **pulse_vals)
            ts, xs, _ = self.integrate(p.t1, sc.t_end, x, pv, sc.dt_out)
            segs.append((2, pv, ts, xs))
        return segs


class _ContactRun(_Run):
    MAX_SEGMENTS = 40

    def run(self):
        sc, tg = self.sc, self.sc.impact
        vals = {"t_mass": tg.mass, "t_inertia": tg.inertia, "t_depth": tg.depth, "k": tg.stiffness,
                "c": tg.damping, "e": tg.exponent, "hunt_crossley": 1.0 if tg.law == "hunt_crossley" else 0.0}
        segs = []
        x, t, phase = self.x0, 0.0, 0
        dt_in = min(sc.dt_out, 1e-4)
        for _ in range(self.MAX_SEGMENTS):
            if t >= sc.t_end - 1e-12:
                break
            pv = self.params(phase, **vals)
            if phase == 1:
                # in contact: stop at separation (gap > 0) or when a spring-damper force turns to tension
                events = [(0, 1.0)] + ([(1, -1.0)] if tg.law == "spring_damper" else [])
                ts, xs, hit = self.integrate(t, sc.t_end, x, pv, dt_in, events)
            else:
                ts, xs, hit = self.integrate(t, sc.t_end, x, pv, sc.dt_out, [(0, -1.0)])
            segs.append((phase, pv, ts, xs))
            x, t = xs[:, -1], ts[-1]
            if hit is None:
                break
            if phase == 1:
                self.glide_params(x, t)
                phase = 2
            else:
                phase = 1
            # solve_ivp reports sign changes between steps only, so the next segment, which starts
            # on the event surface (gap = 0), does not stop at once
        return segs


#: Output samples evaluated per mapped call in _assemble (bounds the temporary memory of long runs).
OUT_CHUNK = 2048


def _assemble(robot: Robot, sc: Scenario, ctrl: Controller, loop: ClosedLoop, segs) -> SimulationResult:
    n = robot.n
    X = loop.X
    ts, xs, phases, outs = [], [], [], {k: [] for k in loop.out_names}
    out_f = loop.outputs(sc.compiled)
    for phase, pv, t_seg, x_seg in segs:
        # in chunks of OUT_CHUNK samples: a map over a whole long run holds its work arrays at once
        for a in range(0, t_seg.size, OUT_CHUNK):
            t, x = t_seg[a:a + OUT_CHUNK], x_seg[:, a:a + OUT_CHUNK]
            key = (id(out_f), t.size)
            if key not in loop._maps:
                loop._maps[key] = out_f.map(t.size)
            y = np.asarray(loop._maps[key](t.reshape(1, -1), x, pv))
            row = 0
            for k, (r, c) in zip(loop.out_names, loop.out_shapes):
                # column-major vec of an r x c output, per sample -> r x (c * samples), as Function.map lays it out
                blk = y[row:row + r * c]
                outs[k].append(blk.reshape(c, r, t.size).transpose(1, 2, 0).reshape(r, t.size * c) if c > 1 else blk)
                row += r * c
        t, x = t_seg, x_seg
        ts.append(t)
        xs.append(x)
        phases.append(np.full(t.size, phase))
    t = np.concatenate(ts)
    x = np.hstack(xs)
    phase = np.concatenate(phases)
    o = {k: np.hstack(v) for k, v in outs.items()}
    N = _unflatten(o["N"], n)
    N_local = _unflatten(o["N_local"], n)
    res = SimulationResult(success=True, status=0, message="ok", controller=ctrl.name, t=t, phase=phase,
                           q=x[slice(*X.parts["q"])],
                           v=x[slice(*X.parts["v"])], vdot=o["vdot"], tau=o["tau"], tau_cmd=o["tau_cmd"],
                           tau_names=list(robot.actuator_names), F=o["F"], point=o["point"], N=N, N_local=N_local,
                           T_joint=_unflatten(o["T"], n)[0], p=o["p_lin"], L=o["L"].ravel(), energy=o["E"].ravel(),
                           tau_fric=o["tau_fric"], x=x)
    IN, IF = x[slice(*X.parts["IN"])], x[slice(*X.parts["IF"])]
    if X.has("target"):
        res["target"] = x[slice(*X.parts["target"])]
        res["gap"] = o["gap"].ravel()
    imp = np.flatnonzero(phase == 1)
    if imp.size == 0:
        res.update(impact_window=None, metrics=_no_contact_metrics(robot), message="no contact during the run")
        return res
    # the first impact window: contiguous phase-1 samples
    a = imp[0]
    b = a
    while b + 1 < phase.size and phase[b + 1] == 1:
        b += 1
    res["impact_window"] = (float(t[a]), float(t[b]))
    mag = np.linalg.norm(N, axis=0)          # n x N
    post = phase == 2
    dP = IF[:, b] - IF[:, a]
    dIN = (IN[:, b] - IN[:, a]).reshape(2, n, order="F")
    Pn = float(np.linalg.norm(dP))
    m = {
        "peak_pre": _peak(mag, phase == 0),
        "peak_impact": _peak(mag, phase == 1),
        "peak_post": _peak(mag, post),
        "peak_total": mag.max(axis=1).tolist(),
        "peak_local_impact": np.abs(N_local[:, :, phase == 1]).max(axis=2).T.tolist(),
        "reaction_impulse": np.linalg.norm(dIN, axis=0).tolist(),
        "reaction_impulse_vec": dIN.T.tolist(),
        "omega": (np.linalg.norm(dIN, axis=0) / Pn).tolist() if Pn > 0 else [math.nan] * n,
        "applied_impulse": dP.tolist(),
        "momentum_jump": (o["p_lin"][:, b] - o["p_lin"][:, a]).tolist(),
        "base_dv": (res.v[0:3, b] - res.v[0:3, a]).tolist(),
        "peak_torque": np.abs(o["tau"]).max(axis=1).tolist() if o["tau"].size else [],
        "peak_torque_impact": np.abs(o["tau"][:, phase == 1]).max(axis=1).tolist() if o["tau"].size else [],
        "energy_change": float(o["E"].ravel()[b] - o["E"].ravel()[a]),
        "saturated_fraction": _saturated_fraction(robot, o["tau_cmd"][:, phase == 1]) if loop.limited else 0.0,
    }
    if X.has("target"):
        sep = np.flatnonzero((phase == 2) & (np.arange(phase.size) > b))
        m["separation_velocity"] = float(o["sep_vel"].ravel()[sep[0]]) if sep.size else math.nan
        m["contact_duration"] = float(t[b] - t[a])
    res["metrics"] = m
    return res


def _saturated_fraction(robot, tau_cmd) -> float:
    """Fraction of the impact-window samples where some commanded effort exceeds its limit."""
    if tau_cmd.size == 0:
        return 0.0
    lim = np.array(torque_limits(robot)).reshape(-1, 1)
    return float(np.mean(np.any(np.abs(tau_cmd) > lim * (1 + 1e-12), axis=0)))


def _no_contact_metrics(robot):
    nan = [math.nan] * robot.n
    return {"peak_pre": nan, "peak_impact": nan, "peak_post": nan, "peak_total": nan, "reaction_impulse": nan,
            "omega": nan, "applied_impulse": [0.0, 0.0], "base_dv": [0.0, 0.0, 0.0], "separation_velocity": math.nan}


def _peak(mag, mask):
    if not mask.any():
        return [math.nan] * mag.shape[0]
    return mag[:, mask].max(axis=1).tolist()


def _unflatten(a, n):
    """(2, n*N) as returned by Function.map -> (2, n, N)."""
    a = np.asarray(a)
    N = a.shape[1] // n
    return a.reshape(a.shape[0], N, n).transpose(0, 2, 1)


# ---------------------------------------------------------------------- planner hook
def verify_impact(robot: Robot, q, v, link: int, s: float, impulse_vector, duration: float,
                  controllers=("ic2", "free"), *, shape: str = "half_sine", frame: str = "space",
                  post_time: float | None = None, offset: float = 0.0, saturate: bool = True,
                  source: str = "<plan>") -> dict:
    """Simulate a planned impact under several controllers; the metrics of each, by name.

    The impact is a pulse of the given impulse (inertial, N s) and ``shape`` (``half_sine`` or
    ``rect``) at the point [s, offset] of ``link``, starting at t = 0 from state (q, v) and lasting
    ``duration`` s, followed by ``post_time`` s (default max(0.2 s, 5 durations)). ``saturate``
    applies the robot's torque limits (a short, stiff pulse can ask IC2 for more than the motors
    give: see the ``saturated_fraction`` metric). Besides the simulation metrics, each controller
    gets ``peak_torque_cmd_impact``: per actuator, the largest commanded effort during the pulse
    (before saturation), N m or N.
    """
    P = np.asarray(impulse_vector, float).ravel()
    if P.size != 2 or not np.all(np.isfinite(P)) or np.linalg.norm(P) == 0:
        raise ConfigError(source, "impulse_vector", "a non-zero 2-vector in N s", list(P))
    if not (isinstance(duration, (int, float)) and duration > 0):
        raise ConfigError(source, "duration", "a positive duration in s", duration)
    if shape not in SHAPES:
        raise ConfigError(source, "shape", "one of " + ", ".join(SHAPES), shape)
    Pn = float(np.linalg.norm(P))
    mag = Pn / duration if shape == "rect" else Pn * math.pi / (2 * duration)
    post = post_time if post_time is not None else max(0.2, 5 * duration)
    pulse = ForcePulse(link=link, s=s, magnitude=mag, duration=duration, t0=0.0, direction=tuple(P),
                       shape=shape, frame=frame, offset=offset)
    # 20 samples per pulse (at least): a half-sine's peak (t = d/2) is a sample.
    sc = Scenario(q0=tuple(np.ravel(q)), v0=tuple(np.ravel(v)), t_end=duration + post, impact=pulse,
                  dt_out=min(1e-3, duration / 20), saturate=saturate, source=source)
    out = {}
    for c in controllers:
        r = simulate(robot, sc, c)
        m = dict(r.metrics, success=bool(r.success))
        during = np.asarray(r.phase) == 1
        cmd = np.atleast_2d(np.asarray(r.tau_cmd))
        m["peak_torque_cmd_impact"] = (np.abs(cmd[:, during]).max(axis=1).tolist() if during.any() and cmd.size
                                       else [math.nan] * len(robot.actuated))
        out[r.controller] = m
    return out


def _check_limits(problem) -> list[float]:
    """Saturation level of every actuator (robot.actuated order) in the plan's simulation check.

    The problem's actuator limits (``limits:``, defaulting to the robot file's), and in ``ic2``
    mode at most ``impact_mode.torque_limit`` (the peak IC2 torque that stage 1 bounds).
    """
    robot, pl = problem.robot, problem.limits
    # as planner.approach.torque_limits (not imported: the check also runs when stage 2 is unavailable)
    lim = [float(pl.wheel_torque if i == 2 else robot.base.thrust_limit if i < 2 else pl.torque[i - 3])
           for i in robot.actuated]
    if problem.impact_mode.is_ic2:
        lim = [min(x, problem.impact_mode.torque_limit) for x in lim]
    return lim


def _check_robot(problem, limits: list[float]) -> Robot:
    """The problem's robot with the check's saturation levels (see :func:`_check_limits`)."""
    robot = problem.robot
    by_dof = dict(zip(robot.actuated, limits))
    links = tuple(replace_dc(l, torque_limit=by_dof.get(3 + i, l.torque_limit)) for i, l in enumerate(robot.links))
    base = robot.base
    if 2 in by_dof and base.actuation == "reaction_wheel":
        base = replace_dc(base, wheel_torque_limit=by_dof[2])
    if robot.links == links and robot.base == base:
        return robot
    return replace_dc(robot, links=links, base=base)


def verify_plan(problem, mb, pose, approach, controllers=("ic2", "free")) -> dict:
    """The simulation check ``preimpact plan`` runs on a finished plan (see :func:`verify_impact`).

    It strikes where the approach arrives: from the re-simulated final state (``approach.resim``,
    planner/resim.py) when there is one, else from the approach's last node, else (no stage 2) from
    the stage-1 pose at rest; at the contact distance s of that approach (stage 1's without one).
    The pulse is the problem's impulse, ``impact.shape`` and ``impact.duration`` (10 ms when the
    problem gives none). Torques saturate at :func:`_check_limits`.

    Returns
    -------
    dict
        ``controllers`` {name: metrics}, ``duration`` (s), ``shape``, ``state`` (which state was
        struck), ``s`` (m), ``q``, ``v`` (the struck state), ``reduction`` (per joint 1 -
        peak_impact(ic2) / peak_impact(free)), and with the ``ic2`` controller ``ic2_torque``:
        ``names``, ``peak`` (largest commanded IC2 effort during the pulse), ``limit`` (the
        saturation level), ``ratio`` (max peak / limit), ``saturated_fraction`` (share of pulse
        samples where some commanded effort exceeds its limit), ``predicted_peak`` (peak factor x
        |IC2 torque impulse of the impulse model at the struck state| / duration) and
        ``stage1_impulse_limit`` (N m s, the bound stage 1 imposed; inf without a torque limit).
    """
    robot = problem.robot
    resim = approach.get("resim") if approach is not None else None
    if resim is not None and resim.get("qT") is not None:
        q, v, state = np.asarray(resim["qT"], float), np.asarray(resim["vT"], float), "re-simulated final state"
    elif approach is not None and approach.get("q") is not None:
        q, v = np.asarray(approach["q"])[:, -1], np.asarray(approach["v"])[:, -1]
        state = "planned final node"
    else:
        q, v, state = np.asarray(pose.q, float), np.zeros(robot.nv), "stage-1 pose at rest"
    s = float(approach["s"]) if approach is not None and approach.get("s") is not None else float(pose.s)
    d = float(getattr(problem.impact, "duration", math.nan))
    if not (math.isfinite(d) and d > 0):
        d = 0.01
    shape = problem.impact.shape
    limits = _check_limits(problem)
    out = verify_impact(_check_robot(problem, limits), q, v, robot.n, s, problem.impulse_vector, d, controllers,
                        shape=shape, source=str(getattr(problem, "source", "<plan>")))
    red = None
    if "ic2" in out and "free" in out:
        red = [1 - a / b if b > 0 else math.nan for a, b in zip(out["ic2"]["peak_impact"], out["free"]["peak_impact"])]
    res = {"controllers": out, "duration": d, "shape": shape, "state": state, "s": s, "q": q.tolist(),
           "v": v.tolist(), "reduction": red}
    if "ic2" in out:
        peak = [float(x) for x in out["ic2"]["peak_torque_cmd_impact"]]
        ratios = [p / L for p, L in zip(peak, limits) if math.isfinite(L) and L > 0]
        # The impulse model's IC2 torque impulse at the struck state, spread over the pulse's shape:
        # what the time-domain peak should be (eq. 53 in impulse form, fresh Multibody Function).
        mbf = mb if mb is not None else Multibody(robot)
        dtau = np.abs(np.array(mbf.ic2(q, [s, 0.0], list(problem.impulse_vector))).ravel())
        res["ic2_torque"] = {
            "names": list(robot.actuator_names), "peak": peak, "limit": limits,
            "ratio": max(ratios) if ratios else math.nan,
            "saturated_fraction": float(out["ic2"].get("saturated_fraction", 0.0)),
            "predicted_peak": (problem.impact.peak_factor * dtau / d).tolist(),
            "stage1_impulse_limit": problem.ic2_impulse_limit}
    return res


# ---------------------------------------------------------------------- problem-file sections
def scenario_from_node(node, robot: Robot) -> Scenario:
    """The ``simulation:`` section of a problem file as a :class:`Scenario` (keys in readme-simulation.md)."""
    from .friction import FRICTION_MODELS  # noqa: PLC0415

    node.mapping()
    src = node.source
    n = robot.n
    qn = node.optional("q_deg")
    q_joints = [math.radians(x) for x in qn.number_list("angle", length=n)] if qn else [0.0] * n
    for i, (x, lk) in enumerate(zip(q_joints, robot.links)):
        if not lk.q_min - 1e-12 <= x <= lk.q_max + 1e-12:
            raise ConfigError(src, f"{qn.key}[{i}]", f"an angle within joint {i + 1}'s limits "
                              f"[{math.degrees(lk.q_min):g}, {math.degrees(lk.q_max):g}] deg", math.degrees(x))
    bp = node.optional("base_position")
    base_pos = bp.vector(2, "position") if bp else (0.0, 0.0)
    ba = node.optional("base_angle_deg")
    base_ang = math.radians(ba.number("angle")) if ba else 0.0
    vn = node.optional("v0")
    v0 = vn.number_list("rate_rad", unit="m/s, rad/s", length=robot.nv) if vn else (0.0,) * robot.nv
    t_end = node.child("t_end").number("time", positive=True)
    dtn = node.optional("dt_out")
    dt_out = dtn.number("time", positive=True) if dtn else 1e-3
    imp = node.child("impact").mapping()
    kind = imp.child("type", "pulse").string(("pulse", "contact"))
    link = imp.child("link", n).integer(lo=1, hi=n)
    pnode = imp.child("point")
    hit = robot.links[link - 1]
    off = imp.optional("offset")
    if pnode.value == "cop":
        # The CoP lies on the joint-CM line, off the axis when the CM is (physics notes).
        if off is not None:
            raise off.error("no offset with point: cop (the CoP fixes the lateral position)")
        s, offset = hit.l_cop * math.cos(hit.cm_angle), hit.l_cop * math.sin(hit.cm_angle)
    else:
        if isinstance(pnode.value, str) and not isinstance(pnode.value, Literal):
            raise pnode.error(f"a distance in m along link {link} from its joint, or cop")
        s = pnode.number("body_offset", unit="m (or cop)")
        if not 0.0 <= s <= hit.length:
            raise pnode.error(f"a distance along link {link} in [0, {hit.length:g}] m, or cop")
        offset = off.number("body_offset") if off else 0.0
    pulse_keys = ("direction", "angle_deg", "force", "duration", "start", "shape", "frame")
    if kind == "pulse":
        node.reject("target", "for impact type pulse (a prescribed force; the target is for type contact)")
        dn = imp.optional("direction")
        direction = dn.vector(2, unit="(any length)", lo=-1e6, hi=1e6) if dn else None
        if direction is not None and math.hypot(*direction) == 0:
            raise dn.error("a non-zero 2-vector")
        an = imp.optional("angle_deg")
        if dn is not None and an is not None:
            raise dn.error("either direction or angle_deg, not both (direction would override the angle)")
        # The file's angle is from the joint-CM line (as in analyze); ForcePulse takes it from the axis.
        angle = (math.radians(an.number("angle")) if an else math.pi / 2) + hit.cm_angle
        dur_node = imp.child("duration")
        impact = ForcePulse(link=link, s=s, offset=offset,
                            magnitude=imp.child("force").number("force", nonneg=True),
                            duration=dur_node.number("duration"),
                            t0=imp.child("start", 0.0).number("time"),
                            angle=angle, direction=direction,
                            shape=imp.child("shape", "rect").string(SHAPES),
                            frame=imp.child("frame", "space").string(FRAMES))
        imp.done()
        if impact.t1 > t_end + 1e-12:
            raise dur_node.error(f"a pulse that ends by t_end = {t_end:g} s (start {impact.t0:g} s + duration)")
        contact = {}
    else:
        for key in pulse_keys:
            imp.reject(key, "for impact type contact (the contact law sets the force; see simulation.target)")
        imp.done()
        tn = node.child("target").mapping()
        rate = tn.optional("rate_deg")
        an = tn.optional("angle_deg")
        vel = tn.optional("velocity")
        dep = tn.optional("depth")
        impact = ContactTarget(
            mass=tn.child("mass").number("mass"),
            inertia=tn.child("inertia").number("inertia"),
            position=tn.child("position").vector(2, "position"),
            angle=math.radians(an.number("angle")) if an else 0.0,
            velocity=vel.vector(2, "velocity") if vel else (0.0, 0.0),
            rate=math.radians(rate.number("rate")) if rate else 0.0,
            depth=dep.number("body_offset", nonneg=True) if dep else 0.0,
            law=tn.child("law", "hunt_crossley").string(CONTACT_LAWS),
            stiffness=tn.child("stiffness", 1e6).number("gain", unit="N/m or N/m^e", positive=True),
            damping=tn.child("damping", 0.2).number("gain", unit="N s/m or s/m"),
            exponent=tn.child("exponent", 1.5).number("ratio", positive=True, hi=10.0))
        tn.done()
        contact = dict(contact_link=link, contact_s=s, contact_offset=offset)
    fn = node.optional("friction")
    friction = Friction(source=src)
    if fn is not None:
        fn.mapping()
        model = fn.child("model", "smooth").string(FRICTION_MODELS)
        kw = {"model": model}
        keys = {  # key: (kind, unit, must be positive)
            "coulomb": ("torque", "N m", False), "viscous": ("gain", "N m s/rad", False),
            "eps": ("rate_rad", "rad/s", True), "stiction": ("torque", "N m", False),
            "stribeck": ("rate_rad", "rad/s", True), "sigma0": ("gain", "N m/rad", True),
            "sigma1": ("gain", "N m s/rad", True), "compensation": ("ratio", "-", False)}
        applies = {"none": (), "smooth": ("coulomb", "viscous", "eps", "compensation"),
                   "lugre": ("coulomb", "viscous", "stiction", "stribeck", "sigma0", "sigma1", "compensation")}
        for key, (kind, unit, pos) in keys.items():
            if key not in applies[model]:
                fn.reject(key, f"for friction model {model} (it uses {', '.join(applies[model]) or 'no parameters'})")
                continue
            c = fn.optional(key)
            if c is not None:
                kw[key] = c.number(kind, unit=unit, positive=pos, nonneg=True,
                                   hi=10.0 if key == "compensation" else None)
        fn.done()
        if model == "lugre" and kw.get("stiction", 0.0) < kw.get("coulomb", 0.0):
            key = fn.child("stiction", 0.0)
            raise key.error(f"a static level >= coulomb ({kw['coulomb']:g} N m) in N m")
        friction = Friction(source=src, **kw)
    sat = node.optional("saturate")
    integ = node.optional("integrator")
    meth = node.optional("method")
    rt, at = node.optional("rtol"), node.optional("atol")
    sc = Scenario(q0=(*base_pos, base_ang, *q_joints), v0=tuple(v0), t_end=t_end, impact=impact, friction=friction,
                  saturate=sat.boolean() if sat else True, dt_out=dt_out,
                  integrator=integ.string(INTEGRATORS) if integ else "auto",
                  method=meth.string(("RK45", "DOP853", "LSODA", "Radau", "BDF")) if meth else "DOP853",
                  rtol=rt.number("tolerance", positive=True) if rt else 1e-9,
                  atol=at.number("tolerance", positive=True) if at else 1e-10, source=src, **contact)
    node.done()
    validate(robot, sc)
    return sc
