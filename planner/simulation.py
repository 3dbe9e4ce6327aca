"""Time-domain simulation of the free-floating robot through an impact.

The closed loop (plant forward dynamics + joint friction + saturation + controller + impact model
+ Newton-Euler reactions) is built once as CasADi SX expressions and wrapped in named Functions:

    rhs(t, x, p) -> xdot        out(t, x, p) -> vdot, tau, F, point, N, N_local, T, ...

The state x holds q, v, the LuGre bristle states (if any), the target body's state (compliant
contact, planner/contact.py), and two quadratures: the integral of every joint reaction force and
of the applied contact force, so reaction impulses come out of the integrator at its own accuracy.

The run is integrated piecewise: before the impact, during it, after it. For a prescribed force
pulse the pieces are [0, t0], [t0, t0 + d], [t0 + d, t_end]; for compliant contact the pieces end
at the events gap = 0 (touch, separation) and, for a spring-damper law, at the instant the contact
force would turn into tension. The phase (before, during, after: :class:`~planner.vocabulary.Phase`
``approach``, ``impact``, ``post_impact``) is a parameter of each piece: it is what IC2's force
sensor reports and where the rectangular pulse switches, so no integrator ever steps across a
discontinuity.

Integrators: ``cvodes`` (CasADi's SUNDIALS interface; the whole loop runs in compiled code) for
force pulses, ``scipy`` (solve_ivp, with events, for contact; the right-hand side is compiled to C
by dynamics/codegen.py when ``compiled``).

:func:`simulate` runs a problem file's scenario under its controllers (``preimpact simulate``);
:func:`run_scenario` one :class:`~planner.scenario.Scenario` under one controller;
:func:`verify_plan` the simulation check of a plan.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace as replace_dc

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import OptimizeResult

from dynamics.errors import ConfigError, SolverError
from dynamics.impulse import contact_wrench
from dynamics.kinematics import body_angles, rot
from dynamics.multibody import Multibody
from dynamics.robot import Robot
from dynamics.store import STORE

from . import contact
from .contact import ContactTarget
from .controllers import Controller, LoopContext, as_controller, controller_torque, estimate_robot
from .friction import Friction, friction_estimate, friction_torque
from .scenario import SHAPES, ForcePulse, Scenario, pulse_magnitude, scenario_from_problem, validate
from .series import TimeSeries
from .simulation_metrics import compute as compute_metrics, impact_window
from .vocabulary import Phase, Status, header

__all__ = ["ContactTarget", "ForcePulse", "Scenario", "SimulationError", "SimulationResult", "SimulationRuns",
           "ImpactCheck", "simulate", "run_scenario", "simulate_many", "verify_impact", "verify_plan",
           "check_work", "work_estimate", "validate"]

#: The phase of a sample by the closed loop's phase parameter (0, 1, 2).
PHASES = (Phase.APPROACH, Phase.IMPACT, Phase.POST_IMPACT)


class SimulationError(SolverError):
    """The integrator failed."""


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

    def set(self, vec: np.ndarray, name: str, value) -> None:
        a, b = self.parts[name]
        vec[a:b] = value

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
        tgt = None if pulse else X.add("target", contact.TARGET_STATES)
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
            law = contact.contact_law({name: P.add(name, 1) for name in contact.PARAMETERS}, q, v, tgt,
                                      mb.point(link)(q, p_local)[0])
            F, tgt_dot = law.force, law.target_dot
            extra = {"gap": law.gap, "fn_raw": law.force_raw, "sep_vel": law.separation_velocity}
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
            tau = ca.vertcat(*[tau_cmd[i] if math.isinf(l) else ca.fmin(ca.fmax(tau_cmd[i], -l), l)
                               for i, l in enumerate(robot.torque_limits)])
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
    """One run: its time histories and impact metrics.

    Attributes
    ----------
    controller : str
        Name of the controller.
    status : Status
        ``success``, or ``failed`` when the run never reached the impact (``message`` says so).
    success : bool
    message : str
    series : TimeSeries
        t, q, v, tau, the inertial joint reactions and the phase of every sample, labelled by the
        robot (``robot.q_keys``, ``v_keys``, actuator keys, joint names).
    metrics : SimulationMetrics
        What the run says about the impact (planner/simulation_metrics.py).
    impact_window_s : tuple or None
        First and last time of the first impact window, s.
    timings : dict
        ``build_s``, ``integrator_setup_s``, ``integrate_s``, ``outputs_s`` (wall time, s).
    nfev : int
        Right-hand-side evaluations.
    t, phase, q, v, vdot, tau, tau_cmd, tau_fric, F, point, N, N_local, T_joint, p, L, energy, x
        The raw channels, one column per sample (SI; ``N`` and ``N_local`` are (2, n, samples),
        ``phase`` holds :class:`~planner.vocabulary.Phase` members); ``target`` and ``gap`` for a
        compliant contact.
    """

    def peak_commanded_impact(self) -> np.ndarray:
        """Per actuator, the largest commanded effort |tau_cmd| during the impact (before saturation)."""
        during = self.phase == Phase.IMPACT
        cmd = np.atleast_2d(np.asarray(self.tau_cmd))
        if not during.any() or cmd.size == 0:
            return np.full(cmd.shape[0], math.nan)
        return np.abs(cmd[:, during]).max(axis=1)

    def to_dict(self) -> dict:
        """JSON form (README "Outputs / simulate": ``controllers.<controller>``)."""
        w = self.impact_window_s
        return {"status": self.status.value, "message": self.message,
                "impact_window_s": None if w is None else [float(w[0]), float(w[1])],
                "metrics": self.metrics.to_dict(), "timings": {k: float(v) for k, v in self.timings.items()}}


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
    """Output samples of one run of ``sc`` (the pulse window sampled at min(output step, duration / 200))."""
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
        what = (f"t_end = {sc.t_end:g} s at output_step_s = {sc.dt_out:g} s: {est['samples']:.3g} samples per run x "
                f"{runs} run{'s' if runs > 1 else ''}, about {_gib(est['memory'])} and {est['time']:.3g} s")
        raise ConfigError(sc.source, key, "a run within the limits",
                          raw=f"expected a run within {_gib(MAX_MEMORY)} and {MAX_TIME:g} s (estimated), got {what}; "
                              "shorten t_end or raise output_step_s")
    return est


def run_scenario(robot: Robot, sc: Scenario, controller: str | Controller = "ic2") -> SimulationResult:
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
    timings["build_s"] = time.perf_counter() - tic
    tic = time.perf_counter()
    runner = (_PulseRun if sc.is_pulse else _ContactRun)(robot, sc, ctrl, loop, integ)
    segs = runner.run()
    timings["integrator_setup_s"] = runner.setup
    timings["integrate_s"] = time.perf_counter() - tic - runner.setup
    tic = time.perf_counter()
    res = _assemble(robot, sc, ctrl, loop, segs)
    timings["outputs_s"] = time.perf_counter() - tic
    res["timings"] = timings
    res["nfev"] = runner.nfev
    return res


def simulate_many(robot: Robot, sc: Scenario, controllers) -> dict[str, SimulationResult]:
    """:func:`run_scenario` for several controllers (names or Controller objects), keyed by name."""
    out = {}
    for c in controllers:
        ctrl = as_controller(c, sc.source)
        out[ctrl.name] = run_scenario(robot, sc, ctrl)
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
            vals["target"] = sc.impact.initial_state()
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
        vals = tg.parameters()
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
    q, v = x[slice(*X.parts["q"])], x[slice(*X.parts["v"])]
    phase_of = np.array([PHASES[int(k)] for k in phase], dtype=object)
    has_target = X.has("target")
    metrics = compute_metrics(robot, t=t, phase=phase, N=N, N_local=N_local, IN=x[slice(*X.parts["IN"])],
                              IF=x[slice(*X.parts["IF"])], p_lin=o["p_lin"], v=v, tau=o["tau"], tau_cmd=o["tau_cmd"],
                              energy=o["E"].ravel(), limited=loop.limited,
                              separation=o["sep_vel"].ravel() if has_target else None)
    win = impact_window(phase == 1)
    status, message = (Status.SUCCESS, "ok") if win else (Status.FAILED, "no contact during the run")
    series = TimeSeries.of(robot, t, q.T, v.T, tau=o["tau"].T, reactions=N.transpose(2, 1, 0), phase=phase_of)
    res = SimulationResult(success=status.ok, status=status, message=message, controller=ctrl.name, series=series,
                           metrics=metrics,
                           impact_window_s=None if win is None else (float(t[win[0]]), float(t[win[1]])),
                           t=t, phase=phase_of, q=q, v=v, vdot=o["vdot"], tau=o["tau"], tau_cmd=o["tau_cmd"],
                           tau_fric=o["tau_fric"], F=o["F"], point=o["point"], N=N, N_local=N_local,
                           T_joint=_unflatten(o["T"], n)[0], p=o["p_lin"], L=o["L"].ravel(), energy=o["E"].ravel(),
                           x=x)
    if has_target:
        res["target"] = x[slice(*X.parts["target"])]
        res["gap"] = o["gap"].ravel()
    return res


def _unflatten(a, n):
    """(2, n*N) as returned by Function.map -> (2, n, N)."""
    a = np.asarray(a)
    N = a.shape[1] // n
    return a.reshape(a.shape[0], N, n).transpose(0, 2, 1)


# ---------------------------------------------------------------------- problem files
class SimulationRuns(OptimizeResult):
    """The runs of one problem file under several controllers (``preimpact simulate``).

    Attributes
    ----------
    file : str
        The problem file.
    robot : Robot
    scenario : Scenario
        What was simulated (after ``plan`` replaced the state and the point).
    plan : str or None
        The plan result the scenario started from.
    runs : dict
        Controller name -> :class:`SimulationResult`, in the order run.
    status : Status
        ``success`` when every run reached the impact, else ``failed``.
    message : str
    timings : dict
        ``scenario_s`` (reading the file and the plan), ``runs_s`` (all runs), s.
    """

    def to_dict(self) -> dict:
        """JSON form, :func:`planner.vocabulary.header` first (README "Outputs / simulate")."""
        return {**header("simulation"), "file": self.file, "robot": self.robot.name,
                "scenario": self.scenario.describe(self.robot), "plan": self.plan, "status": self.status.value,
                "message": self.message, "controllers": {k: r.to_dict() for k, r in self.runs.items()},
                "timings": {k: float(v) for k, v in self.timings.items()}}


def simulate(problem, controllers=None, plan=None, *, progress=None) -> SimulationRuns:
    """Simulate a problem file's impact under its controllers (a spatial robot's file goes to
    :func:`planner.spatial_simulation.simulate_problem`, which returns a ``SpatialSimulationRuns``).

    Parameters
    ----------
    problem : ProblemFile, str or Path
        A problem file with ``robot:``, ``state:``, ``impact:`` and ``simulation:`` (and optionally
        ``controllers:``); README "simulation:".
    controllers : sequence of str or Controller, optional
        Controllers to run (names as ``--controller``, with the file's settings of their kind);
        default: the file's ``controllers.run``.
    plan : str or Path, optional
        A plan result (``preimpact plan --out``): the run starts from its impact state and
        strikes its contact point.
    progress : callable, optional
        Called with a line of text before each run when the estimated time is long.

    Returns
    -------
    SimulationRuns

    Raises
    ------
    ConfigError
        Bad input (naming the file and key), or runs whose estimated cost is out of bounds.
    SimulationError
        An integrator failed.
    """
    from .config import ProblemFile  # noqa: PLC0415
    from .controllers import controllers_from_node  # noqa: PLC0415

    tic = time.perf_counter()
    pf = problem if isinstance(problem, ProblemFile) else ProblemFile(problem, spatial_ok=True)
    robot = pf.robot
    if getattr(robot, "kind", "planar") == "spatial":
        from .spatial_simulation import simulate_problem  # noqa: PLC0415

        return simulate_problem(pf, controllers, plan)
    sc = scenario_from_problem(pf)
    given = list(controllers) if controllers is not None else None
    if given is not None and all(isinstance(c, Controller) for c in given):
        controllers_from_node(pf.section("controllers"))      # the section is still checked
        ctrls = given
    else:
        ctrls = controllers_from_node(pf.section("controllers"), given)
    if plan is not None:
        # the plan reader lives with the simulate command (planner/simulate_cmd.py)
        from .simulate_cmd import apply_plan  # noqa: PLC0415

        sc = apply_plan(str(plan), robot, sc)
    est = check_work(robot, sc, runs=len(ctrls))
    loud = progress is not None and est["time"] > PROGRESS_AFTER
    if loud:
        progress(f"{len(ctrls)} runs of {est['samples']:.3g} samples each, estimated {est['time']:.0f} s")
    t_scenario = time.perf_counter() - tic
    runs = {}
    for i, c in enumerate(ctrls):
        if loud:
            progress(f"run {i + 1} of {len(ctrls)} ({c.name})")
        runs[c.name] = run_scenario(robot, sc, c)
    failed = [k for k, r in runs.items() if not r.success]
    status = Status.FAILED if failed else Status.SUCCESS
    message = (f"{', '.join(failed)}: {runs[failed[0]].message}" if failed
               else f"{len(runs)} run{'s' if len(runs) > 1 else ''} through the impact")
    return SimulationRuns(file=str(pf.path), robot=robot, scenario=sc, plan=None if plan is None else str(plan),
                          runs=runs, status=status, success=status.ok, message=message,
                          timings={"scenario_s": t_scenario, "runs_s": time.perf_counter() - tic - t_scenario})


# ---------------------------------------------------------------------- planner hook
def verify_impact(robot: Robot, q, v, link: int, s: float, impulse_vector, duration: float,
                  controllers=("ic2", "free"), *, shape: str = "half_sine", frame: str = "space",
                  post_time: float | None = None, offset: float = 0.0, saturate: bool = True,
                  source: str = "<plan>") -> dict[str, SimulationResult]:
    """Simulate a planned impact under several controllers; the runs by controller name.

    The impact is a pulse of the given impulse (inertial, N s) and ``shape`` (``half_sine`` or
    ``rect``) at the point [s, offset] of ``link``, starting at t = 0 from state (q, v) and lasting
    ``duration`` s, followed by ``post_time`` s (default max(0.2 s, 5 durations)). ``saturate``
    applies ``robot.torque_limits`` (a short, stiff pulse can ask IC2 for more than the motors
    give: see :meth:`SimulationResult.peak_commanded_impact` and the ``saturated_fraction`` metric).
    """
    P = np.asarray(impulse_vector, float).ravel()
    if P.size != 2 or not np.all(np.isfinite(P)) or np.linalg.norm(P) == 0:
        raise ConfigError(source, "impulse_vector", "a non-zero 2-vector in N s", list(P))
    if not (isinstance(duration, (int, float)) and duration > 0):
        raise ConfigError(source, "duration", "a positive duration in s", duration)
    if shape not in SHAPES:
        raise ConfigError(source, "shape", "one of " + ", ".join(SHAPES), shape)
    post = post_time if post_time is not None else max(0.2, 5 * duration)
    pulse = ForcePulse(link=link, s=s, magnitude=pulse_magnitude(float(np.linalg.norm(P)), duration, shape),
                       duration=duration, t0=0.0, direction=tuple(P), shape=shape, frame=frame, offset=offset)
    # 20 samples per pulse (at least): a half-sine's peak (t = d/2) is a sample.
    sc = Scenario(q0=tuple(np.ravel(q)), v0=tuple(np.ravel(v)), t_end=duration + post, impact=pulse,
                  dt_out=min(1e-3, duration / 20), saturate=saturate, source=source)
    return simulate_many(robot, sc, controllers)


class ImpactCheck(OptimizeResult):
    """The simulation check of a plan (:func:`verify_plan`), embedded in its result as ``verification``.

    Attributes
    ----------
    runs : dict
        Controller name -> :class:`SimulationResult` of the struck plan.
    robot : Robot
        The robot with the check's saturation levels.
    duration_s, shape, contact_s_m : float, str, float
        The pulse and where it strikes the last link (m from its joint).
    state : str
        Which state was struck (``re-simulated final state``, ``planned final node``, ``stage-1 pose at rest``).
    q, v : ndarray
        The struck state.
    peak_reaction_reduction : ndarray or None
        Per joint, 1 - peak |N_i| during the impact under ic2 / under free joints.
    ic2_torque : dict or None
        With an ``ic2`` run: ``peak_commanded`` (per actuator, the largest commanded effort during
        the pulse), ``limit`` (the saturation level), ``ratio`` (max peak / limit),
        ``saturated_fraction``, ``predicted_peak`` (peak factor x |IC2 torque impulse of the
        impulse model at the struck state| / duration), ``stage1_torque_impulse_limit_Nms``.
    """

    def to_dict(self) -> dict:
        """JSON form (README "Outputs / plan": ``verification``)."""
        robot = self.robot
        keys = [a.key for a in robot.actuators]

        def per(names, a):
            return {k: _num(x) for k, x in zip(names, np.asarray(a, float).tolist())}

        red = self.peak_reaction_reduction
        out = {"duration_s": self.duration_s, "shape": self.shape, "state": self.state,
               "contact_s_m": self.contact_s_m, "q": per(robot.q_keys, self.q), "v": per(robot.v_keys, self.v),
               "controllers": {k: {"status": r.status.value, "message": r.message, "metrics": r.metrics.to_dict()}
                               for k, r in self.runs.items()},
               "peak_reaction_reduction": None if red is None else per(robot.joint_names, red)}
        it = self.ic2_torque
        out["ic2_torque"] = None if it is None else {
            "peak_commanded": per(keys, it["peak_commanded"]), "limit": per(keys, it["limit"]),
            "ratio": _num(it["ratio"]), "saturated_fraction": _num(it["saturated_fraction"]),
            "predicted_peak": per(keys, it["predicted_peak"]),
            "stage1_torque_impulse_limit_Nms": _num(it["stage1_torque_impulse_limit_Nms"])}
        return out

    def report_lines(self) -> list[str]:
        """The text block of the plan report."""
        shape = {"half_sine": "half-sine", "rect": "rectangular"}.get(self.shape, self.shape)
        out = [f"simulation check ({shape} pulse of {self.duration_s * 1e3:.3g} ms at s = {self.contact_s_m:.6f} m, "
               f"from the {self.state}):"]
        for name, r in self.runs.items():
            out.append(f"  {name:<6} peak |N| during impact {_fmt(r.metrics.peak('impact'), '{:.4g}')} N, "
                       f"omega_tilde {_fmt(r.metrics.omega_tilde, '{:.3g}')}")
        if self.peak_reaction_reduction is not None:
            out.append(f"  IC2 reduction of the peak reaction vs free joints "
                       f"{_fmt(self.peak_reaction_reduction, '{:.3g}')}")
        it = self.ic2_torque
        if it:
            out.append(f"  IC2 peak torque {_fmt(it['peak_commanded'], '{:.4g}')} against the limit "
                       f"{_fmt(it['limit'], '{:.4g}')} ({', '.join(a.key for a in self.robot.actuators)}; ratio "
                       f"{it['ratio']:.6g}; the impulse model predicts {_fmt(it['predicted_peak'], '{:.4g}')}), "
                       f"saturated on {100 * it['saturated_fraction']:.3g} % of the pulse samples")
        return out


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _fmt(xs, f="{:.4g}") -> str:
    return "[" + ", ".join(f.format(float(x)) for x in np.ravel(xs)) + "]"


def check_robot(problem) -> Robot:
    """The robot whose ``torque_limits`` the plan's simulation check saturates at.

    The problem's robot's limits (``limits:`` applied to it: joint torques and the wheel, each
    defaulting to the robot file's), and in ``ic2`` mode every torque actuator (unit N m) capped at
    ``impact_mode.torque_limit_Nm``, the peak IC2 torque that stage 1 bounds (the min of the two).
    Thruster forces keep the robot file's ``thrust_limit``.
    """
    # the one limit source: the problem's robot carries its limits: section (robot.actuators)
    robot = problem.robot
    cap = problem.impact_mode.torque_limit if problem.impact_mode.is_ic2 else math.inf
    links = tuple(replace_dc(lk, torque_limit=min(float(lk.torque_limit), cap)) for lk in robot.links)
    base = replace_dc(robot.base, wheel_torque_limit=min(float(robot.base.wheel_torque_limit), cap))
    if robot.links == links and robot.base == base:
        return robot
    return replace_dc(robot, links=links, base=base)


def verify_plan(problem, mb, pose, approach, controllers=("ic2", "free")) -> ImpactCheck:
    """The simulation check ``preimpact plan`` runs on a finished plan (see :func:`verify_impact`).

    It strikes where the approach arrives: from the re-simulated final state (``approach.resim``,
    planner/resim.py) when there is one, else from the approach's last node, else (no stage 2) from
    the stage-1 pose at rest; at the contact distance s of that approach (stage 1's without one).
    The pulse is the problem's impulse, ``impact.shape`` and ``impact.duration`` (10 ms when the
    problem gives none). Efforts saturate at :func:`check_robot`'s ``torque_limits``.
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
    checked = check_robot(problem)
    runs = verify_impact(checked, q, v, robot.n, s, problem.impulse_vector, d, controllers, shape=shape,
                         source=str(getattr(problem, "source", "<plan>")))
    red = None
    if "ic2" in runs and "free" in runs:
        a, b = runs["ic2"].metrics.peak("impact"), runs["free"].metrics.peak("impact")
        red = np.array([1 - x / y if y > 0 else math.nan for x, y in zip(a, b)])
    it = None
    if "ic2" in runs:
        peak = runs["ic2"].peak_commanded_impact()
        limits = np.array(checked.torque_limits)
        ratios = [p / L for p, L in zip(peak, limits) if math.isfinite(L) and L > 0]
        # The impulse model's IC2 torque impulse at the struck state, spread over the pulse's shape:
        # what the time-domain peak should be (eq. 53 in impulse form).
        mbf = mb if mb is not None else multibody(robot)
        dtau = np.abs(np.array(mbf.ic2(q, [s, 0.0], list(problem.impulse_vector))).ravel())
        it = {"peak_commanded": peak, "limit": limits, "ratio": max(ratios) if ratios else math.nan,
              "saturated_fraction": float(runs["ic2"].metrics.saturated_fraction),
              "predicted_peak": problem.impact.peak_factor * dtau / d,
              "stage1_torque_impulse_limit_Nms": problem.ic2_impulse_limit}
    failed = [k for k, r in runs.items() if not r.success]
    status = Status.FAILED if failed else Status.SUCCESS
    return ImpactCheck(runs=runs, robot=checked, duration_s=d, shape=shape, state=state, contact_s_m=s, q=q, v=v,
                       peak_reaction_reduction=red, ic2_torque=it, status=status, success=status.ok,
                       message="ok" if not failed else f"{', '.join(failed)}: no contact during the run")
