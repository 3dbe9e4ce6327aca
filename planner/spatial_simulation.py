"""Time-domain simulation of a spatial free-floating robot through an impact.

The 3-D twin of :mod:`planner.simulation`. The closed loop (the parametric spatial dynamics of
:mod:`dynamics.spatial.multibody`, saturation, a controller of :mod:`planner.spatial_controllers`,
the impact and the Newton-Euler joint reactions) is built once per robot structure as CasADi SX
expressions and wrapped in named Functions, one per phase of the run (0 before, 1 during,
2 after the impact; :class:`SpatialClosedLoop` says which phases share one):

    ssim_rhs<k>(t, x, p) -> xdot (, quad in the impact)     ssim_out<k>(t, x, p) -> y (vdot, tau, F, N, T, ...)

The robot's numbers (``theta``, and the controller's estimate ``theta_est``), the gains, the
references, the pulse and the target are all in ``p``: another robot of the same structure, a
new mass or a new gain reuses the built loop.

State x: q (7 + n: base position, unit quaternion x y z w, joints), v (6 + n: base velocities
in BASE axes, joint rates), the target body (compliant contact: CM position, unit quaternion,
CM velocity in world axes, angular velocity in target axes), and three quadratures: the
integrals of every joint reaction force and moment (world axes) and of the contact force, so
reaction impulses come out of the integrator at its own accuracy.

Quaternions keep their unit norm: the rate 1/2 q (x) [w; 0] preserves it exactly, the
integrator's error is pulled back by a term k (1 - |q|^2) q (k = 1/s, a drift of 1e-9 decays
in about a second and is never stiff), and every segment starts from renormalised quaternions
(:data:`QUAT_GAIN`; tests/test_spatial_simulation.py measures the drift).

Impacts:

* a **force pulse** (rect or half-sine, magnitude in N) at a point of a link, its direction
  fixed in space or turning with the link;
* **compliant contact** between a sphere of radius r_c around a point of a link and a
  free-floating rigid target (a sphere or a box): normal force Hunt-Crossley
  F_n = k delta^e (1 + c delta') or spring-damper F_n = k delta + c delta' (both >= 0),
  optional regularised Coulomb friction F_t = -mu F_n v_t / sqrt(|v_t|^2 + v_s^2) (inside the
  friction cone), both applied at the same contact point on the robot and (opposite) on the
  target, so the robot + target momentum is conserved.

The run is integrated piecewise with CVODES (before, during, after the impact); for contact
the pieces end at the touch and separation events (and, for a spring-damper law, where the
force would turn into tension), located by bisection on short re-integrations, so no
integrator steps across a discontinuity. The phase (0 before, 1 during, 2 after) is a
parameter of each piece: what IC2's force sensor reports.
"""

from __future__ import annotations

import ctypes
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import OptimizeResult

from dynamics.errors import ConfigError, SolverError
from dynamics.spatial.algebra import quat_matrix
from dynamics.spatial.cop import link_cop
from dynamics.spatial.multibody import parametric
from dynamics.store import STORE

from .series import TimeSeries
from .simulation import _Struct  # named slices of one symbolic vector, as in the planar simulator
from .spatial_controllers import (
    GAINS,
    SpatialController,
    SpatialLoopContext,
    as_controller,
    controller_torque,
    estimate_theta,
)
from .vocabulary import Phase, Status

SHAPES = ("rect", "half_sine")
FRAMES = ("space", "link")
CONTACT_LAWS = ("hunt_crossley", "spring_damper")
TARGET_SHAPES = ("sphere", "box")
METHODS = ("auto", "adams", "bdf")
#: Rate (1/s) at which a quaternion's norm error is pulled back to 0 inside a segment.
QUAT_GAIN = 1.0
#: Output step inside a closed contact, s (at most; the run's step when smaller).
CONTACT_STEP = 1e-4
#: Output samples per mapped call of the output Function.
OUT_BLOCK = 128
#: Phases of a run: 0 before the impact, 1 during it, 2 after it (a parameter of each segment).
PHASES = (0, 1, 2)


class SimulationError(SolverError):
    """The integrator failed."""


# ---------------------------------------------------------------------- scenario
@dataclass(frozen=True)
class SpatialPulse:
    """A prescribed impact force on a spatial robot.

    Attributes
    ----------
    link : int
        Struck link, 1..n.
    point : tuple
        Point of application in the link frame, m.
    force : float
        Force magnitude, N (the peak of a half-sine).
    duration : float
        Pulse duration, s.
    direction : tuple
        Unit direction of the force on the robot at the start, in ``direction_axes``.
    direction_axes : str
        ``world`` or ``link`` (the struck link's axes at the start).
    start : float
        Start time, s.
    shape : str
        ``rect`` or ``half_sine``.
    frame : str
        ``space``: the direction stays fixed in space; ``link``: it turns with the link.
    """

    link: int
    point: tuple
    force: float
    duration: float
    direction: tuple = (0.0, 0.0, -1.0)
    direction_axes: str = "world"
    start: float = 0.0
    shape: str = "rect"
    frame: str = "space"

    @property
    def impulse(self) -> float:
        """Magnitude of the applied impulse, N s."""
        return self.force * self.duration * (2 / math.pi if self.shape == "half_sine" else 1.0)

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class SpatialTarget:
    """A free-floating rigid target met through a compliant contact.

    Attributes
    ----------
    mass : float
        kg.
    inertia : tuple
        Inertia tensor about the CM, target axes, kg m^2.
    position : tuple
        CM at t = 0, world, m.
    quaternion : tuple
        Attitude at t = 0 (x, y, z, w), target-to-world.
    velocity : tuple
        CM velocity at t = 0, world, m/s.
    angular_velocity : tuple
        Angular velocity at t = 0, world axes, rad/s.
    shape : str
        ``sphere`` (``radius``) or ``box`` (``half_extents``, target axes, centred on the CM).
    radius : float
        Sphere radius, m.
    half_extents : tuple
        Box half sizes, m.
    law : str
        ``hunt_crossley`` or ``spring_damper``.
    stiffness : float
        k, N/m^e (Hunt-Crossley) or N/m.
    damping : float
        c, s/m (Hunt-Crossley) or N s/m.
    exponent : float
        e of the Hunt-Crossley law.
    friction : float
        Coulomb coefficient mu (0: frictionless).
    slip_velocity : float
        Regularisation velocity v_s of the friction law, m/s.
    """

    mass: float
    inertia: tuple
    position: tuple
    quaternion: tuple = (0.0, 0.0, 0.0, 1.0)
    velocity: tuple = (0.0, 0.0, 0.0)
    angular_velocity: tuple = (0.0, 0.0, 0.0)
    shape: str = "sphere"
    radius: float = 0.1
    half_extents: tuple = (0.1, 0.1, 0.1)
    law: str = "hunt_crossley"
    stiffness: float = 1e6
    damping: float = 0.2
    exponent: float = 1.5
    friction: float = 0.0
    slip_velocity: float = 1e-3


@dataclass(frozen=True)
class SpatialScenario:
    """One simulation run of a spatial robot.

    Attributes
    ----------
    q0, v0 : tuple
        Initial state, model order (nq = 7 + n, nv = 6 + n; SI, base velocities in base axes).
    t_end : float
        End time, s.
    impact : SpatialPulse or SpatialTarget
    contact_link : int or None
        Robot link that meets the target (1..n), contact only.
    contact_point : tuple or None
        Centre of the robot's contact sphere in that link's frame, m.
    contact_radius : float
        Radius of the robot's contact sphere, m.
    saturate : bool
        Clip the motors at their torque limits (``robot.actuators``' limits).
    output_step : float
        Output sample step, s (inside a pulse at most duration / 200, inside a contact at most
        :data:`CONTACT_STEP`).
    rtol, atol : float
        CVODES tolerances.
    method : str
        ``adams`` (functional iteration, no Jacobian: for the non-stiff loops), ``bdf`` (Newton
        iteration: stiff PD gains on light wrist links, compliant contact) or ``auto`` (bdf for
        ``pd``, ``locked-pd`` and compliant contact, adams otherwise).
    compiled : bool
        Run the compiled C right-hand side and outputs (when a compiler is there; else the SX
        virtual machine).
    source : str
        File the scenario came from (named in error messages).
    """

    q0: tuple
    v0: tuple
    t_end: float
    impact: SpatialPulse | SpatialTarget
    contact_link: int | None = None
    contact_point: tuple | None = None
    contact_radius: float = 0.0
    saturate: bool = True
    output_step: float = 1e-3
    rtol: float = 1e-9
    atol: float = 1e-10
    method: str = "auto"
    compiled: bool = True
    source: str = "<SpatialScenario>"

    @property
    def is_pulse(self) -> bool:
        return isinstance(self.impact, SpatialPulse)

    @property
    def link(self) -> int:
        return self.impact.link if self.is_pulse else self.contact_link

    @property
    def point_local(self) -> tuple:
        return tuple(self.impact.point) if self.is_pulse else tuple(self.contact_point)


def _finite(xs, n=None) -> bool:
    try:
        a = np.asarray(xs, float)
    except (TypeError, ValueError):
        return False
    return a.ndim == 1 and (n is None or a.size == n) and bool(np.all(np.isfinite(a)))


def validate(robot, sc: SpatialScenario) -> None:
    """Check a scenario against its robot; ConfigError naming the key on the first bad value."""
    src = sc.source

    def bad(key, expected, got):
        raise ConfigError(src, key, expected, got)

    if not _finite(sc.q0, robot.nq):
        bad("state", f"{robot.nq} finite coordinates (base position, quaternion, {robot.n} joints)", list(sc.q0))
    if abs(float(np.linalg.norm(np.asarray(sc.q0[3:7], float))) - 1.0) > 1e-6:
        bad("state.base_quaternion_xyzw", "a unit quaternion", list(sc.q0[3:7]))
    if not _finite(sc.v0, robot.nv):
        bad("state", f"{robot.nv} finite velocities", list(sc.v0))
    if not (isinstance(sc.t_end, (int, float)) and math.isfinite(sc.t_end) and sc.t_end > 0):
        bad("simulation.t_end_s", "a positive time in s", sc.t_end)
    if not (isinstance(sc.output_step, (int, float)) and sc.output_step > 0):
        bad("simulation.output_step_s", "a positive time step in s", sc.output_step)
    if not (0 < sc.rtol < 1 and 0 < sc.atol < 1):
        bad("simulation.rtol", "tolerances in (0, 1)", (sc.rtol, sc.atol))
    if sc.method not in METHODS:
        bad("simulation.method", "one of " + ", ".join(METHODS), sc.method)
    link = sc.link
    if not (isinstance(link, int) and not isinstance(link, bool) and 1 <= link <= robot.n):
        bad("impact.link", f"a link index in 1..{robot.n}", link)
    if not _finite(sc.point_local, 3):
        bad("impact.point", "a point [x, y, z] in the link frame, m", sc.point_local)
    if sc.is_pulse:
        p = sc.impact
        if not (isinstance(p.duration, (int, float)) and math.isfinite(p.duration) and p.duration > 0):
            bad("impact.duration_s", "a positive duration in s", p.duration)
        if not (isinstance(p.force, (int, float)) and math.isfinite(p.force) and p.force >= 0):
            bad("impact.force_N", "a non-negative force in N", p.force)
        if not p.start >= 0:
            bad("impact.start_s", "a non-negative start time in s", p.start)
        if p.end > sc.t_end + 1e-12:
            bad("impact.duration_s", f"a pulse that ends by t_end_s = {sc.t_end:g} s (start + duration)", p.duration)
        if p.shape not in SHAPES:
            bad("impact.shape", "one of " + ", ".join(SHAPES), p.shape)
        if p.frame not in FRAMES:
            bad("impact.frame", "one of " + ", ".join(FRAMES), p.frame)
        if p.direction_axes not in ("world", "link"):
            bad("impact.direction_axes", "world or link", p.direction_axes)
        if not _finite(p.direction, 3) or np.linalg.norm(p.direction) < 1e-12:
            bad("impact.direction", "a non-zero 3-vector", p.direction)
    elif isinstance(sc.impact, SpatialTarget):
        tg = sc.impact
        if not tg.mass > 0:
            bad("target.mass_kg", "a positive mass", tg.mass)
        I = np.asarray(tg.inertia, float)
        if I.shape != (3, 3) or not np.all(np.isfinite(I)) or not np.allclose(I, I.T) or np.linalg.eigvalsh(I).min() <= 0:
            bad("target.inertia_kgm2", "a symmetric positive definite 3x3 tensor", tg.inertia)
        if abs(float(np.linalg.norm(np.asarray(tg.quaternion, float))) - 1.0) > 1e-6:
            bad("target.quaternion_xyzw", "a unit quaternion", list(tg.quaternion))
        for key in ("stiffness", "exponent"):
            if not getattr(tg, key) > 0:
                bad(f"target.{key}", "a positive number", getattr(tg, key))
        for key in ("damping", "friction"):
            if not getattr(tg, key) >= 0:
                bad(f"target.{key}", "a non-negative number", getattr(tg, key))
        if not tg.slip_velocity > 0:
            bad("target.slip_velocity_m_s", "a positive velocity", tg.slip_velocity)
        if tg.law not in CONTACT_LAWS:
            bad("target.law", "one of " + ", ".join(CONTACT_LAWS), tg.law)
        if tg.shape not in TARGET_SHAPES:
            bad("target.shape", "one of " + ", ".join(TARGET_SHAPES), tg.shape)
        if tg.shape == "sphere" and not tg.radius > 0:
            bad("target.radius_m", "a positive radius", tg.radius)
        if tg.shape == "box" and not (_finite(tg.half_extents, 3) and min(tg.half_extents) > 0):
            bad("target.size_m", "three positive box sizes", tg.half_extents)
        if not sc.contact_radius >= 0:
            bad("impact.radius_m", "a non-negative radius", sc.contact_radius)
    else:
        bad("impact", "a SpatialPulse or a SpatialTarget", type(sc.impact).__name__)


# ---------------------------------------------------------------------- work bounds
#: Estimated memory of the held time histories, all runs of one command together, bytes.
MAX_MEMORY = 2 * 1024**3
#: Estimated wall time of one command's runs together, s.
MAX_TIME = 600.0
#: Cost model (README "Spatial simulation"): about 4 copies of the doubles a sample holds
#: (states and outputs, ~ 40 n + 80), and the wall time per output sample and per simulated
#: second measured on the 13-DOF iiwa on a loaded 2-core machine (x 3 for margin).
BYTES_PER_DOUBLE_HELD = 8 * 4
SECONDS_PER_SAMPLE = 60e-6
SECONDS_PER_SIMULATED_SECOND = 0.1


def samples_estimate(sc: SpatialScenario) -> int:
    """Output samples of one run (the pulse window sampled at min(step, duration / 200))."""
    step = sc.output_step
    if sc.is_pulse:
        d = sc.impact.duration
        inner = d / min(step, d / 200)
        return int(min(1e18, max(0.0, sc.t_end - d) / step + inner + 3))
    return int(min(1e18, sc.t_end / step + 3 + 0.05 / min(step, CONTACT_STEP)))


def work_estimate(robot, sc: SpatialScenario, runs: int = 1) -> dict:
    """Estimated cost of ``runs`` runs: samples (per run), memory (bytes, all held), time (s)."""
    samples = samples_estimate(sc)
    doubles = 40 * robot.n + 80
    memory = float(samples) * doubles * BYTES_PER_DOUBLE_HELD * runs
    seconds = (float(samples) * SECONDS_PER_SAMPLE * max(1.0, robot.n / 7)
               + sc.t_end * SECONDS_PER_SIMULATED_SECOND * max(1.0, robot.n / 7)) * runs
    return {"samples": samples, "memory": memory, "time": seconds, "runs": runs}


def check_work(robot, sc: SpatialScenario, runs: int = 1, key: str = "simulation.t_end_s") -> dict:
    """Refuse a run whose estimated memory or time exceeds :data:`MAX_MEMORY` / :data:`MAX_TIME`
    (ConfigError naming ``key``, the estimate and the limit) before any work starts."""
    est = work_estimate(robot, sc, runs)
    if est["memory"] > MAX_MEMORY or est["time"] > MAX_TIME:
        what = (f"t_end_s = {sc.t_end:g} s at output_step_s = {sc.output_step:g} s: {est['samples']:.3g} samples per "
                f"run x {runs} run{'s' if runs > 1 else ''}, about {est['memory'] / 1024**3:.3g} GiB and "
                f"{est['time']:.3g} s")
        raise ConfigError(sc.source, key, "a run within the limits",
                          raw=f"expected a run within {MAX_MEMORY / 1024**3:.3g} GiB and {MAX_TIME:g} s (estimated), "
                              f"got {what}; shorten t_end_s or raise output_step_s")
    return est


def _quat_rate(quat, w_body):
    """d quat / dt = 1/2 quat (x) [w; 0] plus the norm-restoring term (module docstring)."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    wx, wy, wz = w_body[0], w_body[1], w_body[2]
    d = 0.5 * ca.vertcat(w * wx + y * wz - z * wy, w * wy + z * wx - x * wz, w * wz + x * wy - y * wx,
                         -(x * wx + y * wy + z * wz))
    return d + QUAT_GAIN * (1 - ca.dot(quat, quat)) * quat


def _inertia_sym(e):
    return ca.vertcat(ca.horzcat(e[0], e[3], e[4]), ca.horzcat(e[3], e[1], e[5]), ca.horzcat(e[4], e[5], e[2]))


# ---------------------------------------------------------------------- closed loop
class SpatialClosedLoop:
    """The closed-loop Functions for one robot structure, controller structure, impact kind and link."""

    def __init__(self, robot, controller: SpatialController, *, pulse: bool, link: int):
        self.robot, self.controller, self.pulse, self.link = robot, controller, pulse, link
        n, nq, nv = robot.n, robot.nq, robot.nv
        n_act = len(robot.actuators)
        mb = parametric(robot)
        self.mb = mb
        X = _Struct("x")
        q, v = X.add("q", nq), X.add("v", nv)
        tgt = None if pulse else X.add("target", 13)
        Q = _Struct("quad")
        Q.add("IN", 3 * n)
        Q.add("IT", 3 * n)
        Q.add("IF", 3)
        P = _Struct("p")
        phase = P.add("phase", 1)
        theta = P.add("theta", robot.parameter_count)
        theta_est = P.add("theta_est", robot.parameter_count)
        limits = P.add("limits", n_act)
        p_local = P.add("point", 3)
        gains = {g: P.add(g, 1) for g in GAINS}
        ref = {}
        for which in ("hold", "glide"):
            for name, size in (("qj", n), ("vj", n), ("quat", 4), ("w", 3), ("pos", 3), ("vel", 3), ("t", 1)):
                ref[f"{which}_{name}"] = P.add(f"{which}_{name}", size)
        t = ca.SX.sym("t")
        in_impact = ca.fabs(phase - 1) < 0.5
        fk = mb.fk(q, theta)
        Rk = fk[0][:, 3 * link:3 * link + 3]
        ok = fk[1][:, link]
        extra = {}
        if pulse:
            t0, dur, mag = P.add("t0", 1), P.add("duration", 1), P.add("magnitude", 1)
            dir_space, dir_link = P.add("dir_space", 3), P.add("dir_link", 3)
            follow, half_sine = P.add("follow", 1), P.add("half_sine", 1)
            shape = ca.if_else(half_sine > 0.5, ca.sin(math.pi * (t - t0) / dur), 1.0)
            direction = ca.if_else(follow > 0.5, Rk @ dir_link, dir_space)
            F = ca.if_else(in_impact, mag * shape, 0.0) * direction
            c_point = ok + Rk @ p_local
            sensor_point = p_local
        else:
            m_t, I_e = P.add("t_mass", 1), P.add("t_inertia", 6)
            is_box, t_rad, t_half = P.add("t_box", 1), P.add("t_radius", 1), P.add("t_half", 3)
            r_c = P.add("r_contact", 1)
            k_c, c_c, e_c, hc = P.add("k", 1), P.add("c", 1), P.add("e", 1), P.add("hunt_crossley", 1)
            mu, v_s = P.add("mu", 1), P.add("v_slip", 1)
            c_t, quat_t, vel_t, w_tb = tgt[0:3], tgt[3:7], tgt[7:10], tgt[10:13]
            R_t = quat_matrix(quat_t)
            p_w = ok + Rk @ p_local                      # centre of the robot's contact sphere
            d = p_w - c_t
            # sphere target
            dist = ca.sqrt(ca.dot(d, d) + 1e-30)
            n_sph, gap_sph = d / dist, dist - t_rad - r_c
            # box target: outside -> the closest point; inside -> the face of least depth
            pl = R_t.T @ d
            clamp = ca.fmin(ca.fmax(pl, -t_half), t_half)
            o = pl - clamp
            o2 = ca.dot(o, o)
            on = ca.sqrt(o2 + 1e-30)
            depth = t_half - ca.fabs(pl)
            e_ax = [ca.DM([1, 0, 0]), ca.DM([0, 1, 0]), ca.DM([0, 0, 1])]
            pick0 = ca.logic_and(depth[0] <= depth[1], depth[0] <= depth[2])
            pick1 = depth[1] <= depth[2]
            n_in = ca.if_else(pick0, ca.sign(pl[0]) * e_ax[0],
                              ca.if_else(pick1, ca.sign(pl[1]) * e_ax[1], ca.sign(pl[2]) * e_ax[2]))
            d_in = ca.if_else(pick0, depth[0], ca.if_else(pick1, depth[1], depth[2]))
            outside = o2 > 1e-24
            n_box = R_t @ ca.if_else(outside, o / on, n_in)
            gap_box = ca.if_else(outside, on, -d_in) - r_c
            nrm = ca.if_else(is_box > 0.5, n_box, n_sph)
            gap = ca.if_else(is_box > 0.5, gap_box, gap_sph)
            c_point = p_w - r_c * nrm                    # contact point (on the robot's sphere)
            # relative velocity of the two material points at the contact point
            _, J, _ = mb.point(link)(q, Rk.T @ (c_point - ok), theta)
            w_t = R_t @ w_tb
            v_rel = J @ v - (vel_t + ca.cross(w_t, c_point - c_t))
            gap_dot = ca.dot(nrm, v_rel)
            delta, delta_dot = -gap, -gap_dot
            raw_sd = k_c * delta + c_c * delta_dot
            raw_hc = k_c * ca.fmax(delta, 0) ** e_c * (1 + c_c * delta_dot)
            fn_raw = ca.if_else(hc > 0.5, raw_hc, raw_sd)
            fn = ca.if_else(delta > 0, ca.fmax(fn_raw, 0), 0)
            v_tan = v_rel - gap_dot * nrm
            F_fric = -mu * fn * v_tan / ca.sqrt(ca.dot(v_tan, v_tan) + v_s**2)
            F = fn * nrm + F_fric
            # the target: -F at the contact point
            I_t = _inertia_sym(I_e)
            M_tb = R_t.T @ ca.cross(c_point - c_t, -F)
            wdot_tb = ca.solve(I_t, M_tb - ca.cross(w_tb, I_t @ w_tb))
            tgt_dot = ca.vertcat(vel_t, _quat_rate(quat_t, w_tb), -F / m_t, wdot_tb)
            sensor_point = Rk.T @ (c_point - ok)
            p_t = m_t * vel_t
            L_t = ca.cross(c_t, p_t) + R_t @ (I_t @ w_tb)
            E_t = 0.5 * m_t * ca.dot(vel_t, vel_t) + 0.5 * ca.dot(w_tb, I_t @ w_tb)
            extra = {"gap": gap, "fn_raw": fn_raw, "sep_vel": gap_dot, "fn": fn, "p_target": p_t,
                     "L_target": L_t, "E_target": E_t}
        w_ext = ca.SX.zeros(6, n + 1)
        w_ext[0:3, link] = F
        w_ext[3:6, link] = ca.cross(c_point - ok, F)
        ctx = SpatialLoopContext(robot=robot, mb=mb, theta=theta, theta_est=theta_est, t=t, q=q, v=v, phase=phase,
                                 link=link, p_local=sensor_point, F=F, w_ext=w_ext, ref=ref, gains=gains)
        tau_cmd, sat = controller_torque(controller, ctx)
        self.limited = bool(sat)
        tau = ca.fmin(ca.fmax(tau_cmd, -limits), limits) if sat else tau_cmd
        vdot = mb.fd(q, v, tau, w_ext, theta)
        N, N_local, T, T_local = mb.reactions(q, v, vdot, w_ext, theta)
        qdot = mb.qdot(q, v, theta)
        qdot = ca.vertcat(qdot[0:3], _quat_rate(q[3:7], v[3:6]), qdot[7:])
        parts = [qdot, vdot]
        if tgt is not None:
            parts.append(tgt_dot)
        x, p = X.sym(), P.sym()
        self.X, self.P, self.Q = X, P, Q
        plin, L = mb.momentum(q, v, theta)
        outs = {"vdot": vdot, "tau": tau, "tau_cmd": tau_cmd, "F": F, "point": c_point, "N": N, "N_local": N_local,
                "T": T, "T_local": T_local, "p_lin": plin, "L": L, "E": mb.energy(q, v, theta),
                "axes": fk[2], "origins": fk[1]}
        if not pulse:
            outs.update(extra)
            self.events = ca.Function("ssim_events", [t, x, p], [ca.vertcat(extra["gap"], extra["fn_raw"])],
                                      ["t", "x", "p"], ["g"])
        self.out_names = list(outs)
        self.out_shapes = [tuple(e.shape) for e in outs.values()]
        ode_all, quad_all = ca.vertcat(*parts), ca.vertcat(ca.vec(N), ca.vec(T), F)
        y_all = ca.vertcat(*[ca.vec(e) for e in outs.values()])
        # One graph per phase (the phase is constant over a segment): SX if_else evaluates both of
        # its branches, so a single graph would run the impact law (the ic2-ls map: 3/4 of the
        # ic2-ls loop's operations) and the post-impact law at every step of every phase. With the
        # phase substituted the dead branches vanish, and outside the impact the pulse force and
        # the reaction quadratures too. ca.cse then merges the subexpressions that the dynamics,
        # the reactions, the contact kinematics and the controller share (30-40 % fewer operations).
        self.rhs, self.out_flat, self._dae = {}, {}, {}
        # Which graph serves each phase. Only IC2 acts differently before, during and after the
        # impact; for the others the phases differ by the pulse force and the quadratures alone,
        # so they share the rhs before and after, and one output graph (the phase a parameter
        # there: the outputs are evaluated once per sample, not per step) keeps their compile
        # time near the single graph's.
        ic2 = controller.kind == "ic2"
        self.rhs_of = {0: 0, 1: 1, 2: 2 if ic2 else 0}
        self.out_of = {0: 0, 1: 1, 2: 2} if ic2 else {0: 0, 1: 0, 2: 0}
        for k in sorted(set(self.rhs_of.values())):
            ode_k, quad_k = ca.substitute([ode_all, quad_all], [phase], [ca.SX(k)])
            if k == 1:
                ode_k, quad_k = ca.cse([ode_k, quad_k])
                self.rhs[k] = ca.Function(f"ssim_rhs{k}", [t, x, p], [ode_k, quad_k], ["t", "x", "p"], ["xdot", "quad"])
            else:
                ode_k, quad_k = ca.cse(ode_k), None
                self.rhs[k] = ca.Function(f"ssim_rhs{k}", [t, x, p], [ode_k], ["t", "x", "p"], ["xdot"])
            self._dae[k] = {"t": t, "x": x, "p": p, "ode": ode_k, "quad": quad_k}
        for k in sorted(set(self.out_of.values())):
            y_k = ca.substitute(y_all, phase, ca.SX(k)) if ic2 else y_all
            self.out_flat[k] = ca.Function(f"ssim_out{k}", [t, x, p], [ca.densify(ca.cse(y_k))], ["t", "x", "p"], ["y"])
        self._integrators: dict = {}
        self._maps: dict = {}
        self._compiled = None
        self._lib = None
        self._cmaps: dict = {}

    def _out_map(self, k: int):
        """The phase-``k`` output Function mapped over :data:`OUT_BLOCK` samples (the parameters shared)."""
        return self.out_flat[k].map(f"ssim_outmap{k}", "serial", OUT_BLOCK, [2], [])

    def compiled(self):
        """The per-phase rhs, outputs (and their maps) and the events compiled to C (one library per
        structure, cached on disk by :mod:`dynamics.codegen`), or None when no compiler is there.
        Also ``ssim_rhs<k>_fd``: the rhs with derivatives by forward differences (CVODES' Newton
        iteration needs its Jacobian; generating that as C code would take minutes on the 13-DOF
        robot)."""
        if self._compiled is None:
            from dynamics.codegen import CompileError  # noqa: PLC0415

            fs = list(self.rhs.values()) + list(self.out_flat.values()) + \
                [self._out_map(k) for k in self.out_flat] + ([] if self.pulse else [self.events])
            r = self.robot
            tag = "ssim_{}_{}_{}_{}".format(r.n, r.base.actuation, "_".join(self.controller.structure),
                                              "pulse" if self.pulse else "contact").replace("-", "_")
            try:
                lib = _library(fs, tag)
            except CompileError:
                self._compiled = {}
            else:
                self._lib = lib
                self._compiled = {f.name(): ca.external(f.name(), str(lib)) for f in fs}
                for k in self.rhs:
                    self._compiled[f"ssim_rhs{k}_fd"] = ca.external(f"ssim_rhs{k}", str(lib),
                                                                   {"enable_fd": True, "fd_method": "forward"})
        return self._compiled or None

    def functions(self, compiled: bool) -> dict:
        """The rhs, output and event Functions (``ssim_rhs<k>``, ``ssim_out<k>`` per phase k,
        ``ssim_events``): compiled when asked and a compiler is there."""
        lib = self.compiled() if compiled else None
        if lib:
            return lib
        out = {f"ssim_rhs{k}": f for k, f in self.rhs.items()}
        out.update({f"ssim_out{k}": f for k, f in self.out_flat.items()})
        if not self.pulse:
            out["ssim_events"] = self.events
        return out

    def cvodes(self, n_out: int, rtol: float, atol: float, *, method: str, phase: int, compiled: bool):
        """A CVODES integrator of phase ``phase`` over the normalised segment time s in [0, 1] with
        n_out + 1 outputs (the segment's ends ta, tb are the last two parameters). ``method``
        ``adams`` (functional iteration: no Jacobian) or ``bdf`` (Newton iteration); the reaction
        and force quadratures are integrated in the impact phase (1) only; ``compiled``: the
        right-hand side is the compiled C function (its Jacobian, for ``bdf``, by forward
        differences)."""
        key = (n_out, rtol, atol, method, phase, compiled)
        if key not in self._integrators:
            lib = self.compiled() if compiled else None
            quad = phase == 1
            if lib:
                # an MX call of the compiled rhs; the Jacobian (bdf) by forward differences along x
                s, x = ca.MX.sym("s"), ca.MX.sym("x", self.X.size)
                p, ta, tb = ca.MX.sym("p", self.P.size), ca.MX.sym("ta"), ca.MX.sym("tb")
                res = lib[f"ssim_rhs{self.rhs_of[phase]}_fd"](ta + (tb - ta) * s, x, p)
                xdot, qd = res if quad else (res, None)
                ode, qf = xdot * (tb - ta), (qd * (tb - ta) if quad else None)
            else:
                # SX expressions: the Jacobian is taken w.r.t. x only (an MX call would differentiate
                # w.r.t. the hundreds of parameters too)
                s, ta, tb = ca.SX.sym("s"), ca.SX.sym("ta"), ca.SX.sym("tb")
                d = self._dae[self.rhs_of[phase]]
                x, p, t = d["x"], d["p"], d["t"]
                ode = ca.substitute(d["ode"], t, ta + (tb - ta) * s) * (tb - ta)
                qf = ca.substitute(d["quad"], t, ta + (tb - ta) * s) * (tb - ta) if quad else None
            dae = {"t": s, "x": x, "p": ca.vertcat(p, ta, tb), "ode": ode}
            if quad:
                dae["quad"] = qf
            grid = list(np.linspace(0.0, 1.0, n_out + 1))
            opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 500000,
                    "disable_internal_warnings": True, "show_eval_warnings": False}
            if method == "adams":
                opts.update(linear_multistep_method="adams", nonlinear_solver_iteration="functional")
            self._integrators[key] = ca.integrator("ssim_cvodes", "cvodes", dae, 0.0, grid, opts)
        return self._integrators[key]

    def outputs(self, t: np.ndarray, x: np.ndarray, p: np.ndarray, compiled: bool, phase: int) -> np.ndarray:
        """The flat outputs of phase ``phase`` at the samples (columns of x): blocks of
        :data:`OUT_BLOCK` samples through one mapped call (compiled: a loop in C called through
        ctypes on numpy's buffers, no conversion of casadi matrices; the last block padded with its
        last sample)."""
        lib = self.compiled() if compiled else None
        phase = self.out_of[phase]
        fast = None
        if lib:
            fast = self._cmaps.get(phase)
            if fast is None:
                fast = self._cmaps[phase] = _CFunction.load(self._lib, f"ssim_outmap{phase}", self._out_map(phase)) or False
            f = fast or lib[f"ssim_outmap{phase}"]
        else:
            if phase not in self._maps:
                self._maps[phase] = self._out_map(phase)
            f = self._maps[phase]
        n_y = self.out_flat[phase].size1_out(0)
        n_pad = -(-t.size // OUT_BLOCK) * OUT_BLOCK
        tt = np.empty(n_pad)
        tt[:t.size], tt[t.size:] = t, t[-1]
        xx = np.empty((n_pad, x.shape[0]))              # sample-major: column blocks of x, contiguous
        xx[:t.size], xx[t.size:] = x.T, x[:, -1]
        pp = np.ascontiguousarray(p, float)
        y = np.empty((n_pad, n_y))
        for a in range(0, n_pad, OUT_BLOCK):
            if fast:
                fast(tt[a:a + OUT_BLOCK], xx[a:a + OUT_BLOCK], pp, out=y[a:a + OUT_BLOCK])
            else:
                y[a:a + OUT_BLOCK] = np.asarray(f(tt[a:a + OUT_BLOCK].reshape(1, -1), xx[a:a + OUT_BLOCK].T, pp)).T
        return y[:t.size].T


class _CFunction:
    """A compiled CasADi Function with dense inputs and outputs, called through ctypes on numpy
    buffers (column-major nonzeros: a C-ordered (samples, rows) array is the (rows, samples)
    matrix). casadi's own call converts every matrix element by element (about 0.1 us each), as
    long as evaluating the 13-DOF outputs themselves."""

    def __init__(self, fn, name, n_in, n_out, sizes):
        self.fn, self.name = fn, name
        sz_arg, sz_res, sz_iw, sz_w = sizes
        self.arg = (ctypes.c_void_p * max(sz_arg, n_in))()
        self.res = (ctypes.c_void_p * max(sz_res, n_out))()
        self.iw = np.zeros(max(1, sz_iw), np.int64)
        self.w = np.zeros(max(1, sz_w))
        self.iw_p, self.w_p = self.iw.ctypes.data, self.w.ctypes.data
        self.n_in = n_in

    @classmethod
    def load(cls, lib, name: str, f: ca.Function):
        """The symbol ``name`` of library ``lib`` (f: the Function it was generated from), or None
        when it cannot be called this way (then casadi's external is used)."""
        if not all(f.sparsity_in(i).is_dense() for i in range(f.n_in())) or \
                not all(f.sparsity_out(i).is_dense() for i in range(f.n_out())):
            return None
        try:
            dll = ctypes.CDLL(str(lib))
            fn, work = getattr(dll, name), getattr(dll, f"{name}_work")
        except (OSError, AttributeError):
            return None
        sizes = [ctypes.c_longlong() for _ in range(4)]
        work.argtypes = [ctypes.POINTER(ctypes.c_longlong)] * 4
        if work(*sizes):
            return None
        fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
        fn.restype = ctypes.c_int
        self = cls(fn, name, f.n_in(), f.n_out(), [s.value for s in sizes])
        self.sizes_in = [f.nnz_in(i) for i in range(f.n_in())]
        self.sizes_out = [f.nnz_out(i) for i in range(f.n_out())]
        return self

    def __call__(self, *args, out):
        keep = [np.ascontiguousarray(a, float) for a in args]
        for i, a in enumerate(keep):
            if a.size != self.sizes_in[i]:
                raise ValueError(f"{self.name}: input {i} has {a.size} values, expected {self.sizes_in[i]}")
            self.arg[i] = a.ctypes.data
        if not (out.flags.c_contiguous and out.size == self.sizes_out[0] and out.dtype == np.float64):
            raise ValueError(f"{self.name}: output buffer of {out.size} values, expected {self.sizes_out[0]}")
        self.res[0] = out.ctypes.data
        if self.fn(ctypes.addressof(self.arg), ctypes.addressof(self.res), self.iw_p, self.w_p, 0):
            raise SimulationError(f"{self.name} failed")
        return out


def _library(functions, tag: str):
    """Path of the compiled library of ``functions`` (built once, then from the disk cache), as
    :func:`dynamics.codegen.compile_functions` does; the path is needed to load the rhs twice."""
    import hashlib  # noqa: PLC0415
    import os  # noqa: PLC0415
    import tempfile  # noqa: PLC0415
    from pathlib import Path  # noqa: PLC0415

    from dynamics.codegen import build_library, cache_dir, lookup  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{tag}.c", {"with_header": False})
        for f in functions:
            cg.add(f)
        cg.generate(str(Path(tmp)) + os.sep)
        src = Path(tmp) / f"{tag}.c"
        flags = "-O1"
        digest = hashlib.sha256(src.read_bytes() + flags.encode() + ca.__version__.encode()).hexdigest()[:16]
        lib = cache_dir() / f"{tag}_{digest}.so"
        if not lookup(lib):
            lib = build_library(src, lib, flags=flags)
    return lib


def closed_loop(robot, controller: SpatialController, sc: SpatialScenario) -> SpatialClosedLoop:
    key = (robot.structure_key(), controller.structure, sc.is_pulse, sc.link)
    return STORE.get("spatial_closed_loop", key,
                     lambda: SpatialClosedLoop(robot, controller, pulse=sc.is_pulse, link=sc.link))


# ---------------------------------------------------------------------- result
class SpatialSimulationResult(OptimizeResult):
    """Time histories and metrics of one spatial run (README "Spatial simulation" lists the keys).

    Attributes
    ----------
    status : Status
    controller : str
    t : (N,) s; phase : (N,) 0 / 1 / 2
    q, v, vdot, tau, tau_cmd : (nq | nv | na, N)
    F, point : (3, N) contact force on the robot (N) and its point (m), world
    N, T : (3, n, N) joint reaction force (N) and moment about the joint (N m), world axes;
    N_local, T_local the same in link axes
    p, L, energy : robot momentum (N s, N m s about the world origin) and kinetic energy (J)
    target : (13, N) target state (contact only); p_target, L_target, energy_target
    series : :class:`planner.series.TimeSeries` (labels from the robot)
    metrics : dict (see :func:`metrics`)
    """

    def to_dict(self, robot) -> dict:
        """JSON form of the run (no time series): status, message, impact window, metrics, timings."""
        return {"controller": self.controller, "status": self.status.value, "message": self.message,
                "impact_window_s": None if self.impact_window is None else list(self.impact_window),
                "metrics": metrics_dict(robot, self.metrics),
                "timings": {f"{k}_s": float(v) for k, v in self.timings.items()}, "nfev": int(self.nfev)}


def _segment_samples(ta: float, tb: float, dt: float) -> int:
    return max(2, int(math.ceil((tb - ta) / dt - 1e-9)))


def simulate(robot, sc: SpatialScenario, controller: str | SpatialController = "ic2") -> SpatialSimulationResult:
    """Simulate ``sc`` under ``controller``; returns a :class:`SpatialSimulationResult`.

    Raises
    ------
    ConfigError
        On a scenario that does not fit the robot, an unknown controller name, or an IC2 law the
        struck link does not allow (``couple`` needs the last link with its CM off its axis).
    SimulationError
        When the integrator fails.
    """
    ctrl = as_controller(controller, sc.source)
    validate(robot, sc)
    check_controller(robot, ctrl, sc)
    check_work(robot, sc)
    timings = {}
    tic = time.perf_counter()
    loop = closed_loop(robot, ctrl, sc)
    if sc.compiled:
        loop.compiled()
    timings["build"] = time.perf_counter() - tic
    tic = time.perf_counter()
    runner = _Run(robot, sc, ctrl, loop)
    segs = runner.run_pulse() if sc.is_pulse else runner.run_contact()
    timings["integrator_setup"] = runner.setup
    timings["integrate"] = time.perf_counter() - tic - runner.setup
    tic = time.perf_counter()
    res = _assemble(robot, sc, ctrl, loop, segs)
    timings["outputs"] = time.perf_counter() - tic
    res["timings"] = timings
    res["nfev"] = runner.nfev
    res["njev"] = runner.njev
    return res


def simulate_many(robot, sc: SpatialScenario, controllers) -> dict:
    """:func:`simulate` for several controllers (names or objects), keyed by name."""
    out = {}
    for c in controllers:
        ctrl = as_controller(c, sc.source)
        out[ctrl.name] = simulate(robot, sc, ctrl)
    return out


class SpatialSimulationRuns(OptimizeResult):
    """The runs of one spatial problem file (what ``planner.simulate`` returns for a spatial robot).

    Attributes
    ----------
    file : str
        The problem file.
    robot : SpatialRobot
    scenario : SpatialScenario
    runs : dict
        Controller name -> :class:`SpatialSimulationResult`, in the order run.
    status : Status
        ``success`` when every run met the impact, else ``skipped`` (a contact never closed).
    message : str
    timings : dict
        ``scenario_s`` (reading the file), ``runs_s`` (all runs), s.
    """

    def to_dict(self) -> dict:
        """JSON form (README "Spatial simulation"): the header, file, robot, status, scenario and
        ``controllers: {<controller>: ...}``."""
        from .spatial_scenario import describe  # noqa: PLC0415 - the reader imports this module
        from .vocabulary import header  # noqa: PLC0415

        out = header("simulation")
        out.update({"file": self.file, "robot": self.robot.name, "status": self.status.value,
                    "scenario": describe(self.robot, self.scenario),
                    "controllers": {name: r.to_dict(self.robot) for name, r in self.runs.items()}})
        return out


def simulate_problem(pf, controllers=None, plan=None) -> SpatialSimulationRuns:
    """Simulate a spatial problem file under its controllers (``planner.simulate`` dispatches here).

    Parameters
    ----------
    pf : ProblemFile
        A spatial problem file with ``state:``, ``impact:``, ``simulation:`` (and optionally
        ``controllers:``).
    controllers : sequence of str or SpatialController, optional
        Default: the file's ``controllers.run``.
    plan : None
        Spatial plans cannot be read back by the simulator yet: a ConfigError when given.
    """
    from .spatial_controllers import controllers_from_node  # noqa: PLC0415
    from .spatial_scenario import scenario_from_problem  # noqa: PLC0415 - the reader imports this module

    tic = time.perf_counter()
    robot = pf.robot
    if plan is not None:
        raise ConfigError("<command line>", "--plan", "no --plan for a spatial robot (spatial plans are not yet "
                          "readable by simulate)", str(plan))
    sc = scenario_from_problem(pf)
    given = list(controllers) if controllers is not None else None
    if given is not None and all(isinstance(c, SpatialController) for c in given):
        controllers_from_node(pf.section("controllers"))      # the section is still checked
        ctrls = given
    else:
        ctrls = controllers_from_node(pf.section("controllers"), given)
    for c in ctrls:
        check_controller(robot, c, sc)
    check_work(robot, sc, runs=len(ctrls))
    t_scenario = time.perf_counter() - tic
    tic = time.perf_counter()
    runs = {c.name: simulate(robot, sc, c) for c in ctrls}
    ok = all(r.status.ok for r in runs.values())
    skipped = [n for n, r in runs.items() if not r.status.ok]
    return SpatialSimulationRuns(
        success=ok, status=Status.SUCCESS if ok else Status.SKIPPED,
        message="ok" if ok else f"no contact during the run under {', '.join(skipped)}", file=str(pf.path),
        robot=robot, scenario=sc, runs=runs,
        timings={"scenario_s": t_scenario, "runs_s": time.perf_counter() - tic})


def check_controller(robot, ctrl: SpatialController, sc: SpatialScenario) -> None:
    """The couple rule needs the impact on the last link and that link's CM off its axis."""
    if ctrl.kind == "ic2" and ctrl.law == "couple":
        if sc.link != robot.n:
            raise ConfigError(sc.source, "controllers.ic2.law", f"ls for an impact on link {sc.link} (the couple "
                              f"rule acts on the last link, {robot.n})", "couple")
        if link_cop(robot.links[-1]).rho == 0.0:
            raise ConfigError(sc.source, "controllers.ic2.law",
                              f"ls (ic2-ls): the last link ({robot.links[-1].name}) has its CM on its joint axis, "
                              "no CoP for the couple rule", "couple")


def _unit(q):
    q = np.array(q, float)
    q[3:7] /= np.linalg.norm(q[3:7])
    return q


class _Run:
    """Piecewise integration; each segment is (phase, params, t array, x array (nx x N))."""

    MAX_SEGMENTS = 40
    CHUNK = 256

    def __init__(self, robot, sc: SpatialScenario, ctrl: SpatialController, loop: SpatialClosedLoop):
        self.robot, self.sc, self.ctrl, self.loop = robot, sc, ctrl, loop
        self.nfev = 0
        self.njev = 0
        self.setup = 0.0
        stiff = ctrl.kind == "pd" or (ctrl.kind == "locked" and ctrl.lock == "pd")
        # a compliant contact couples the stiff contact law to the controller through the sensed force
        self.method = sc.method if sc.method != "auto" else ("bdf" if stiff or not sc.is_pulse else "adams")
        # IC2's post-impact damping (-c qd_i) is stiff on a light wrist: c / I reaches thousands
        # per second on the iiwa's (its decay, not the motion, would set the Adams step: 7080
        # steps of 0.17 ms over the 1.5 s run against 699 for BDF, same answer to 1e-8)
        self.method_after = "bdf" if (sc.method == "auto" and ctrl.kind == "ic2" and ctrl.post == "damp") \
            else self.method
        self.compiled = bool(sc.compiled)
        self.fns = loop.functions(self.compiled)
        q0, v0 = _unit(sc.q0), np.asarray(sc.v0, float)
        theta = robot.parameter_values()
        lim = np.array(robot.torque_limits, float) if sc.saturate else np.full(len(robot.actuators), np.inf)
        self.base = {"theta": theta, "theta_est": estimate_theta(robot, ctrl.model_error), "limits": lim,
                     "point": sc.point_local, **ctrl.gains()}
        self.base.update(self._reference("hold", q0, v0, 0.0))
        self.base.update(self._reference("glide", q0, v0, 0.0))
        X = loop.X
        vals = {"q": q0, "v": v0}
        if X.has("target"):
            tg = sc.impact
            qt = np.asarray(tg.quaternion, float)
            qt = qt / np.linalg.norm(qt)
            Rt = _rotation(qt)
            vals["target"] = np.r_[tg.position, qt, tg.velocity, Rt.T @ np.asarray(tg.angular_velocity, float)]
        self.x0 = X.pack(vals)

    def _reference(self, which, q, v, t) -> dict:
        R = _rotation(q[3:7])
        return {f"{which}_qj": q[7:], f"{which}_vj": v[6:], f"{which}_quat": q[3:7], f"{which}_w": v[3:6],
                f"{which}_pos": q[0:3], f"{which}_vel": R @ v[0:3], f"{which}_t": t}

    def params(self, phase, **kw) -> np.ndarray:
        return self.loop.P.pack(dict(self.base, phase=phase, **kw))

    def glide_from(self, x, t) -> None:
        X = self.loop.X
        self.base.update(self._reference("glide", X.get(x, "q"), X.get(x, "v"), t))

    def _renormalise(self, x) -> np.ndarray:
        x = np.array(x, float)
        X = self.loop.X
        a, _ = X.parts["q"]
        x[a + 3:a + 7] /= np.linalg.norm(x[a + 3:a + 7])
        if X.has("target"):
            a, _ = X.parts["target"]
            x[a + 3:a + 7] /= np.linalg.norm(x[a + 3:a + 7])
        return x

    def integrate(self, ta, tb, x0, q0, pvec, n_out):
        """States and quadratures at n_out + 1 equidistant times from ta to tb (column 0: x0, q0).
        The quadratures are integrated inside the impact only (phase 1, the first parameter):
        the metrics need them over the impact window, and elsewhere they would cost a second
        Newton-Euler pass per step."""
        sc = self.sc
        phase = int(round(float(pvec[0])))
        quad = phase == 1
        tic = time.perf_counter()
        F = self.loop.cvodes(n_out, sc.rtol, sc.atol, method=self.method_after if phase == 2 else self.method,
                             phase=phase, compiled=self.compiled)
        self.setup += time.perf_counter() - tic
        try:
            sol = F(x0=x0, p=np.concatenate([pvec, [ta, tb]]))
        except RuntimeError as exc:
            last = str(exc).strip().splitlines()[-1] if str(exc).strip() else "cvodes error"
            raise SimulationError(f"cvodes failed between t = {ta:.6g} s and {tb:.6g} s: {last}") from None
        st = F.stats()
        self.nfev += int(st.get("nfevals", 0))
        self.njev += int(st.get("n_call_jacF", 0))
        qf = np.asarray(sol["qf"]) if quad else np.zeros((len(q0), n_out + 1))
        return np.linspace(ta, tb, n_out + 1), np.asarray(sol["xf"]), qf + np.reshape(q0, (-1, 1))

    def segment(self, ta, tb, x0, q0, pvec, dt):
        """One integration over [ta, tb] (no events: a pulse's pieces)."""
        return self.integrate(ta, tb, self._renormalise(x0), q0, pvec, _segment_samples(ta, tb, dt))

    # -------------------------------------------------------------- pulse
    def run_pulse(self):
        sc, p = self.sc, self.sc.impact
        X, mb = self.loop.X, self.loop.mb
        segs = []
        x, qd = self.x0, np.zeros(self.loop.Q.size)
        d = np.asarray(p.direction, float) / np.linalg.norm(p.direction)
        vals = {"t0": p.start, "duration": p.duration, "magnitude": p.force,
                "half_sine": 1.0 if p.shape == "half_sine" else 0.0, "follow": 1.0 if p.frame == "link" else 0.0}
        if p.start > 0:
            pv = self.params(0, dir_space=d, dir_link=d, **vals)
            ts, xs, qs = self.segment(0.0, p.start, x, qd, pv, sc.output_step)
            segs.append((0, pv, ts, xs, qs))
            x, qd = xs[:, -1], qs[:, -1]
        # the direction at the start, from the configuration then
        R_all = np.asarray(mb.fk(X.get(x, "q"), self.base["theta"])[0])
        Rk = R_all[:, 3 * p.link:3 * p.link + 3]
        d_world = Rk @ d if p.direction_axes == "link" else d
        vals.update(dir_space=d_world, dir_link=Rk.T @ d_world)
        pv = self.params(1, **vals)
        ts, xs, qs = self.segment(p.start, p.end, x, qd, pv, min(sc.output_step, p.duration / 200))
        segs.append((1, pv, ts, xs, qs))
        x, qd = xs[:, -1], qs[:, -1]
        if sc.t_end > p.end + 1e-12:
            self.glide_from(x, p.end)
            pv = self.params(2, **vals)
            ts, xs, qs = self.segment(p.end, sc.t_end, x, qd, pv, sc.output_step)
            segs.append((2, pv, ts, xs, qs))
        return segs

    # -------------------------------------------------------------- contact
    def _events(self, ts, xs, pv):
        f = self.fns["ssim_events"].map(ts.size)
        return np.asarray(f(ts.reshape(1, -1), xs, pv))

    def _advance(self, ta, tb, x0, q0, pv, dt, events):
        """Integrate from ta towards tb in chunks of :attr:`CHUNK` samples; stop at the first event
        of ``events`` ((index, direction) pairs: -1 falling through 0, +1 rising). Returns
        (ts, xs, qs, hit) with the event sample last when ``hit``."""
        # whole chunks (the step a little below dt): every contact segment uses the same integrators
        n_total = -(-_segment_samples(ta, tb, dt) // self.CHUNK) * self.CHUNK
        step = (tb - ta) / n_total
        x = self._renormalise(x0)
        ts_all, xs_all, qs_all = [np.array([ta])], [x.reshape(-1, 1)], [np.reshape(q0, (-1, 1))]
        qd, k = np.asarray(q0, float), 0
        while k < n_total:
            m = min(self.CHUNK, n_total - k)
            t_a, t_b = ta + k * step, ta + (k + m) * step if k + m < n_total else tb
            ts, xs, qs = self.integrate(t_a, t_b, x, qd, pv, m)
            g = self._events(ts, xs, pv) if events else None
            for j in range(1, ts.size if events else 1):
                for idx, direction in events:
                    g0, g1 = g[idx, j - 1], g[idx, j]
                    if (direction < 0 and g0 > 0 >= g1) or (direction > 0 and g0 < 0 <= g1):
                        te, xe, qe = self._locate(ts[j - 1], ts[j], xs[:, j - 1], qs[:, j - 1], pv, idx, direction, g0, g1)
                        ts_all += [ts[1:j], np.array([te])]
                        xs_all += [xs[:, 1:j], xe.reshape(-1, 1)]
                        qs_all += [qs[:, 1:j], qe.reshape(-1, 1)]
                        return np.concatenate(ts_all), np.hstack(xs_all), np.hstack(qs_all), (idx, te)
            ts_all.append(ts[1:])
            xs_all.append(xs[:, 1:])
            qs_all.append(qs[:, 1:])
            x, qd, k = xs[:, -1], qs[:, -1], k + m
        return np.concatenate(ts_all), np.hstack(xs_all), np.hstack(qs_all), None

    def _locate(self, ta, tb, xa, qa, pv, idx, direction, ga, gb, tol=1e-12):
        """The event time in (ta, tb] by the Illinois variant of regula falsi on short
        re-integrations from ta; returns the bracket end on the event's far side (so the next
        segment starts past the surface), its state and quadratures."""
        sgn = 1.0 if direction < 0 else -1.0          # f = sgn g: > 0 before the event, <= 0 after
        lo, hi, flo, fhi = ta, tb, sgn * ga, sgn * gb
        best, side = None, 0
        for _ in range(100):
            if hi - lo <= tol * max(1.0, abs(hi)):
                break
            mid = hi - fhi * (hi - lo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
            w = hi - lo
            mid = min(max(mid, lo + 1e-3 * w), hi - 1e-3 * w)
            _, xs, qs = self.integrate(ta, mid, xa, qa, pv, 1)
            fm = sgn * float(np.asarray(self.fns["ssim_events"](mid, xs[:, -1], pv))[idx, 0])
            if fm <= 0:
                hi, fhi, best = mid, fm, (xs[:, -1], qs[:, -1])
                if side == -1:
                    flo *= 0.5
                side = -1
            else:
                lo, flo = mid, fm
                if side == 1:
                    fhi *= 0.5
                side = 1
        if best is None:
            _, xs, qs = self.integrate(ta, hi, xa, qa, pv, 1)
            best = (xs[:, -1], qs[:, -1])
        return hi, best[0], best[1]

    def run_contact(self):
        sc, tg = self.sc, self.sc.impact
        I = np.asarray(tg.inertia, float)
        vals = {"t_mass": tg.mass, "t_inertia": [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]],
                "t_box": 1.0 if tg.shape == "box" else 0.0, "t_radius": tg.radius, "t_half": tg.half_extents,
                "r_contact": sc.contact_radius, "k": tg.stiffness, "c": tg.damping, "e": tg.exponent,
                "hunt_crossley": 1.0 if tg.law == "hunt_crossley" else 0.0, "mu": tg.friction,
                "v_slip": tg.slip_velocity}
        segs = []
        x, qd, t = self.x0, np.zeros(self.loop.Q.size), 0.0
        pv0 = self.params(0, **vals)
        phase = 1 if float(np.asarray(self.fns["ssim_events"](0.0, x, pv0))[0, 0]) < 0 else 0
        dt_in = min(sc.output_step, CONTACT_STEP)
        for _ in range(self.MAX_SEGMENTS):
            if t >= sc.t_end - 1e-12:
                break
            pv = self.params(phase, **vals)
            if phase == 1:
                events = [(0, 1.0)] + ([(1, -1.0)] if tg.law == "spring_damper" else [])
                ts, xs, qs, hit = self._advance(t, sc.t_end, x, qd, pv, dt_in, events)
            else:
                ts, xs, qs, hit = self._advance(t, sc.t_end, x, qd, pv, sc.output_step, [(0, -1.0)])
            segs.append((phase, pv, ts, xs, qs))
            x, qd, t = xs[:, -1], qs[:, -1], ts[-1]
            if hit is None:
                break
            if phase == 1:
                self.glide_from(x, t)
                phase = 2
            else:
                phase = 1
        else:
            if t < sc.t_end - 1e-12:
                raise SimulationError(f"more than {self.MAX_SEGMENTS} contact events before t = {sc.t_end:g} s "
                                      f"(stopped at t = {t:.6g} s): the robot and the target chatter")
        return segs


def _rotation(quat) -> np.ndarray:
    x, y, z, w = np.asarray(quat, float) / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])




def _assemble(robot, sc, ctrl, loop: SpatialClosedLoop, segs) -> SpatialSimulationResult:
    n = robot.n
    X = loop.X
    ts, xs, qss, phases, outs = [], [], [], [], {k: [] for k in loop.out_names}
    for phase, pv, t_seg, x_seg, q_seg in segs:
        y = loop.outputs(t_seg, x_seg, pv, bool(sc.compiled), phase)
        row = 0
        for k, (r, c) in zip(loop.out_names, loop.out_shapes):
            blk = y[row:row + r * c]
            # column-major vec of an r x c output per sample -> (r, c, samples)
            outs[k].append(blk.reshape(c, r, t_seg.size).transpose(1, 0, 2))
            row += r * c
        ts.append(t_seg)
        xs.append(x_seg)
        qss.append(q_seg)
        phases.append(np.full(t_seg.size, phase))
    t = np.concatenate(ts)
    x = np.hstack(xs)
    quad = np.hstack(qss)
    Q = loop.Q
    phase = np.concatenate(phases)
    o = {k: np.concatenate(v, axis=2) for k, v in outs.items()}

    def vec(k):
        return o[k][:, 0, :]

    q, v = x[slice(*X.parts["q"])], x[slice(*X.parts["v"])]
    res = SpatialSimulationResult(
        success=True, status=Status.SUCCESS, message="ok", controller=ctrl.name, t=t, phase=phase, q=q, v=v,
        vdot=vec("vdot"), tau=vec("tau"), tau_cmd=vec("tau_cmd"), F=vec("F"), point=vec("point"),
        N=o["N"], N_local=o["N_local"], T=o["T"], T_local=o["T_local"], p=vec("p_lin"), L=vec("L"),
        energy=vec("E").ravel(), axes=o["axes"], origins=o["origins"], x=x,
        IN=quad[slice(*Q.parts["IN"])].reshape(3, n, -1, order="F"),
        IT=quad[slice(*Q.parts["IT"])].reshape(3, n, -1, order="F"), IF=quad[slice(*Q.parts["IF"])])
    if X.has("target"):
        res.update(target=x[slice(*X.parts["target"])], gap=vec("gap").ravel(), fn=vec("fn").ravel(),
                   p_target=vec("p_target"), L_target=vec("L_target"), energy_target=vec("E_target").ravel(),
                   sep_vel=vec("sep_vel").ravel())
    ph = np.where(phase == 0, Phase.APPROACH.value, np.where(phase == 1, Phase.IMPACT.value, Phase.POST_IMPACT.value))
    res["series"] = TimeSeries.of(robot, t, q.T, v.T, tau=res.tau.T, reactions=res.N.transpose(2, 1, 0), phase=ph,
                                  controller=ctrl.name)
    res["metrics"] = metrics(robot, res, limited=loop.limited)
    win = res["metrics"]["window"]
    res["impact_window"] = None if win is None else (float(t[win[0]]), float(t[win[1]]))
    if win is None:
        res.update(message="no contact during the run", status=Status.SKIPPED)
    return res


# ---------------------------------------------------------------------- metrics
def _window(mask: np.ndarray):
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return None
    a = b = int(idx[0])
    while b + 1 < mask.size and mask[b + 1]:
        b += 1
    return a, b


def _peak(mag, mask):
    if not mask.any():
        return np.full(mag.shape[0], math.nan)
    return mag[:, mask].max(axis=1)


def metrics(robot, res, *, limited: bool = True) -> dict:
    """Impact metrics of one run (SI arrays; :func:`metrics_dict` names them for JSON).

    During the impact means the first run of impact-phase samples; the impulses over it come
    from the integrator's quadratures."""
    n, na = robot.n, len(robot.actuators)
    phase, t = res.phase, res.t
    mag = np.linalg.norm(res.N, axis=0)                      # n x samples
    axes = res.axes                                          # 3 x n x samples (world)
    axial = np.einsum("ijk,ijk->jk", res.T, axes)
    bearing = np.linalg.norm(res.T - axial[None] * axes, axis=0)
    m = {"peak_reaction_pre_impact_N": _peak(mag, phase == 0), "peak_reaction_impact_N": _peak(mag, phase == 1),
         "peak_reaction_post_impact_N": _peak(mag, phase == 2), "peak_reaction_total_N": mag.max(axis=1),
         "peak_bearing_moment_impact_Nm": _peak(bearing, phase == 1),
         "peak_torque": np.abs(res.tau).max(axis=1) if res.tau.size else np.zeros(na)}
    win = _window(phase == 1)
    m["window"] = win
    nan3 = np.full(3, math.nan)
    if win is None:
        m.update(reaction_impulse_Ns=np.full((n, 3), math.nan), reaction_moment_impulse_Nms=np.full((n, 3), math.nan),
                 applied_impulse_Ns=np.zeros(3), momentum_jump_Ns=np.zeros(3), base_velocity_jump_m_s=nan3,
                 base_angular_velocity_jump_rad_s=nan3, joint_rate_jump_rad_s=np.full(n, math.nan),
                 peak_torque_impact=np.full(na, math.nan), kinetic_energy_change_J=math.nan, saturated_fraction=0.0,
                 omega_tilde=np.full(n, math.nan), reaction_impulse_magnitude_Ns=np.full(n, math.nan))
        return m
    a, b = win
    during = phase == 1
    dIN = (res.IN[:, :, b] - res.IN[:, :, a]).T
    dIT = (res.IT[:, :, b] - res.IT[:, :, a]).T
    P = res.IF[:, b] - res.IF[:, a]
    Pn = float(np.linalg.norm(P))

    def world_base(i):
        R = _rotation(res.q[3:7, i])
        return R @ res.v[0:3, i], R @ res.v[3:6, i]

    (va, wa), (vb, wb) = world_base(a), world_base(b)
    lim = np.array(robot.torque_limits).reshape(-1, 1)
    cmd = res.tau_cmd[:, during]
    m.update(
        reaction_impulse_Ns=dIN, reaction_moment_impulse_Nms=dIT,
        reaction_impulse_magnitude_Ns=np.linalg.norm(dIN, axis=1),
        omega_tilde=np.linalg.norm(dIN, axis=1) / Pn if Pn > 0 else np.full(n, math.nan),
        applied_impulse_Ns=P, momentum_jump_Ns=res.p[:, b] - res.p[:, a],
        base_velocity_jump_m_s=vb - va, base_angular_velocity_jump_rad_s=wb - wa,
        joint_rate_jump_rad_s=res.v[6:, b] - res.v[6:, a],
        peak_torque_impact=np.abs(res.tau[:, during]).max(axis=1) if res.tau.size else np.zeros(na),
        kinetic_energy_change_J=float(res.energy[b] - res.energy[a]),
        saturated_fraction=(float(np.mean(np.any(np.abs(cmd) > lim * (1 + 1e-12), axis=0)))
                            if limited and cmd.size else 0.0))
    if "gap" in res:
        after = np.flatnonzero((phase == 2) & (np.arange(phase.size) > b))
        m["separation_velocity_m_s"] = float(res.sep_vel[after[0]]) if after.size else math.nan
        m["contact_duration_s"] = float(t[b] - t[a])
        m["peak_contact_force_N"] = float(np.linalg.norm(res.F, axis=0).max())
    return m


def _num(x):
    if isinstance(x, (list, tuple)):
        return [_num(y) for y in x]
    x = float(x)
    return x if math.isfinite(x) else None


def metrics_dict(robot, m: dict) -> dict:
    """JSON form of :func:`metrics`: per-joint quantities keyed by joint name, per-actuator ones by
    ``<actuator>_<unit>``."""
    joints, acts = robot.joint_names, [a.key for a in robot.actuators]
    out = {}
    for key, val in m.items():
        if key == "window":
            continue
        arr = np.asarray(val, float)
        if arr.ndim >= 1 and arr.shape[0] == len(joints) and key not in ("peak_torque", "peak_torque_impact") \
                and key not in ("applied_impulse_Ns", "momentum_jump_Ns", "base_velocity_jump_m_s",
                                "base_angular_velocity_jump_rad_s"):
            out[key] = {j: _num(x) for j, x in zip(joints, arr.tolist())}
        elif key in ("peak_torque", "peak_torque_impact"):
            out[key] = {k: _num(x) for k, x in zip(acts, arr.tolist())}
        else:
            out[key] = _num(arr.tolist()) if arr.ndim else _num(float(arr))
    return out
