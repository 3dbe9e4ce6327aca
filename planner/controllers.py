"""Joint and reaction-wheel controllers of the simulated robot (symbolic, CasADi SX).

Every controller maps the loop context (state, measured contact force, phase of the impact,
references) to the actuator efforts ``tau`` in ``robot.actuated`` order. The expressions are
inlined in one closed-loop right-hand side (planner/simulation.py), so a controller costs no
Python call per integration step.

Kinds
-----
``free``     motors disengaged and wheel off: tau = 0.
``locked``   ideal brakes: the joint torques that keep every joint acceleration at zero
             (the robot moves as one rigid body); the wheel is off. Brakes are not saturated.
``pd``       PD hold of the actuated coordinates about the reference, tau = Kp e - Kd v.
``ctc``      model-based computed torque (eqs. 56-57) on the actuated coordinates. The base of a
             free-floating robot has unactuated coordinates u (x_b, y_b, and theta_b without a
             wheel), so eq. (57) is applied to the reduced model: with the desired actuated
             acceleration a* of eq. (56), the estimate gives a_u = -M^_uu^-1 (h^_u + M^_ua a*)
             and tau = M^_au a_u + M^_aa a* + h^_a (exact linearisation of the actuated
             coordinates when M^ = M, V^ = V), plus the friction compensation of eq. (54).
``ic2``      ``ctc`` outside the impact; while the force sensor on the impacted link reads the
             impact, the compensation torques of eqs. (51)-(53) plus the friction compensation
             (eq. 54) replace it (``during="replace"``, the paper's "as the impact occurs, the motor
             torques are given by (54)") or are added to it (``during="add"``). After the impact
             the ``post`` mode runs (see :class:`Controller`).

IC2 compensation laws (``law``), impact on link k with force F at the point r_IP:

``cop``        tau = z of (r_CoP,k - r_IP) x F at joints 1..k and the reaction wheel (eq. 53 with
               the remark after it; README "Conventions", IC2 torque sign). This is the exact torque
               that zeroes the normal reaction at joint k for a link turning about its joint.
``eq51``       the recursion of eq. (51): tau_k as in ``cop``; inwards, the force f that link i+1
               is estimated to send into link i at joint i+1 (its pivoting motion, including the
               centripetal load m w^2 rho of the spinning link and the along-axis part of F, which
               no torque at joint i+1 can cancel) gets tau_i = tau_{i+1} + z of (r_CoP,i - r_J,i+1) x f,
               which turns f into a force at link i's CoP; the wheel applies tau_1.
``reference``  per-step least-squares solve: the actuator efforts that minimise the sum of the squared
               Newton-Euler joint reaction forces for the current state and measured force (a
               reference for the closed forms, not a sensor-realistic law).

The IC2 laws use the estimate robot (masses, CMs and CoPs known by design, scaled by ``model_error``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca

from dynamics.errors import ConfigError
from dynamics.impulse import cop_point
from dynamics.kinematics import body_origins, body_point, cm_positions, cross2
from dynamics.robot import Link, Robot

KINDS = ("free", "locked", "pd", "ctc", "ic2")
IC2_LAWS = ("cop", "eq51", "reference")
POST_MODES = ("ctc", "damp", "absorb", "glide", "free")
DURING = ("replace", "add")

#: Names accepted wherever a controller is given as a string.
CONTROLLERS = {
    "free": dict(kind="free"),
    "locked": dict(kind="locked"),
    "pd": dict(kind="pd"),
    "ctc": dict(kind="ctc"),
    "ic2": dict(kind="ic2"),
    "ic2-cop": dict(kind="ic2", law="cop"),
    "ic2-eq51": dict(kind="ic2", law="eq51"),
    "ic2-ref": dict(kind="ic2", law="reference"),
    "ic2-hold": dict(kind="ic2", post="ctc"),
    "ic2-damp": dict(kind="ic2", post="damp"),
    "ic2-absorb": dict(kind="ic2", post="absorb"),
    "ic2-glide": dict(kind="ic2", post="glide"),
    "ic2-free": dict(kind="ic2", post="free"),
    "ic2-add": dict(kind="ic2", during="add"),
}


@dataclass(frozen=True)
class Controller:
    """A controller of the joints and the base actuators.

    Attributes
    ----------
    kind : str
        ``free``, ``locked``, ``pd``, ``ctc`` or ``ic2``.
    name : str
        Label in reports (defaults to ``kind``).
    wn, zeta : float
        Natural frequency (rad/s) and damping ratio of the CTC error dynamics (eq. 56:
        K_p = wn^2, K_d = 2 zeta wn).
    kp, kd : float
        PD gains, N m/rad and N m s/rad.
    model_error : float
        Relative error of the estimate M^, V^: every mass and inertia of the estimate robot is
        scaled by (1 + model_error).
    law : str
        IC2 compensation law: ``cop``, ``eq51`` or ``reference``.
    during : str
        ``replace`` (the CTC is suspended during the impact) or ``add``.
    post : str
        After the impact: ``ctc`` (switch back to the CTC holding the pre-impact reference: a stiff
        position hold), ``damp`` (gentle joint damping, torque -damping * qd_i at every joint, the
        wheel applying the joint-1 torque so the base does not turn), ``glide`` (a planned
        post-impact phase: the CTC tracks a reference that starts at the post-impact state and
        brings the actuated rates to rest exponentially with time constant ``glide_time``),
        ``absorb`` (the last joint's rate damped by one torque applied at every joint and the wheel,
        the eq. 53 pattern, so inboard bodies get no net torque) or ``free``.
    damping : float
        Joint damping of ``post="damp"``, N m s/rad.
    glide_time : float
        Time constant of ``post="glide"``, s.
    """

    kind: str = "ic2"
    name: str = ""
    wn: float = 5.0
    zeta: float = 1.0
    kp: float = 2000.0
    kd: float = 400.0
    model_error: float = 0.0
    law: str = "cop"
    during: str = "replace"
    post: str = "damp"
    damping: float = 0.5
    glide_time: float = 1.0
    source: str = "<Controller>"

    def __post_init__(self):
        def bad(key, expected, got):
            raise ConfigError(self.source, f"controllers.{key}", expected, got)

        if self.kind not in KINDS:
            bad("kind", "one of " + ", ".join(KINDS), self.kind)
        if self.law not in IC2_LAWS:
            bad("law", "one of " + ", ".join(IC2_LAWS), self.law)
        if self.post not in POST_MODES:
            bad("post", "one of " + ", ".join(POST_MODES), self.post)
        if self.during not in DURING:
            bad("during", "one of " + ", ".join(DURING), self.during)
        for key in ("wn", "zeta", "glide_time"):
            if not getattr(self, key) > 0:
                bad(key, "a positive number", getattr(self, key))
        for key in ("kp", "kd", "damping"):
            if not getattr(self, key) >= 0:
                bad(key, "a non-negative number", getattr(self, key))
        if not self.model_error > -1:
            bad("model_error", "a relative error > -1", self.model_error)
        if not self.name:
            object.__setattr__(self, "name", self.kind)

    @property
    def structure(self) -> tuple:
        """Everything that changes the generated code (cache key of the compiled loop)."""
        return (self.kind, self.wn, self.zeta, self.kp, self.kd, self.model_error, self.law, self.during,
                self.post, self.damping, self.glide_time)


def controller_from_name(name: str, source: str = "<controller>", key: str = "controller") -> Controller:
    """The controller called ``name`` (see :data:`CONTROLLERS`); ConfigError for an unknown name."""
    if not isinstance(name, str) or name not in CONTROLLERS:
        raise ConfigError(source, key, "one of " + ", ".join(CONTROLLERS), name)
    return Controller(name=name, source=source, **CONTROLLERS[name])


def as_controller(c, source: str = "<controller>") -> Controller:
    if isinstance(c, Controller):
        return c
    return controller_from_name(c, source)


def estimate_robot(robot: Robot, model_error: float) -> Robot:
    """The controller's model: every mass and inertia scaled by (1 + model_error)."""
    if model_error == 0.0:
        return robot
    s = 1.0 + model_error
    base = replace(robot.base, mass=robot.base.mass * s, inertia=robot.base.inertia * s)
    links = tuple(replace(l, mass=l.mass * s, inertia=l.inertia * s) for l in robot.links)
    return replace(robot, base=base, links=links, name=f"{robot.name}_estimate")


# ---------------------------------------------------------------------- loop context
@dataclass
class LoopContext:
    """Symbols and models the controller expressions are built from (one closed loop).

    Attributes
    ----------
    robot, est : Robot
        The plant and the controller's estimate.
    mb, mb_est : Multibody
        Their Functions (called on SX symbols, i.e. inlined).
    t, q, v : SX
        Time (s), state.
    phase : SX
        0 before the impact, 1 while the force sensor reads the impact, 2 after it.
    F : SX (2)
        Measured contact force on the robot (inertial, N) at the point ``p_local`` of ``link``.
    w_ext : SX (3 x n+1)
        The external wrench on the bodies (the plant's).
    tau_fric : SX (n)
        The plant's joint friction torques (opposing the rates), N m.
    n_fr : SX (n)
        Friction compensation torques of eq. (54), N m.
    ref : dict of SX
        ``qa0``, ``va0`` (n_act): the pre-impact reference q_d(t) = qa0 + va0 t;
        ``qs``, ``vs``, ``ts``: the actuated state at the end of the impact and its time (glide).
    """

    robot: Robot
    est: Robot
    mb: object
    mb_est: object
    t: object
    q: object
    v: object
    phase: object
    link: int
    p_local: object
    F: object
    w_ext: object
    tau_fric: object
    n_fr: object
    ref: dict = field(default_factory=dict)

    @property
    def act(self) -> tuple[int, ...]:
        return self.robot.actuated


def _joint_vector(robot: Robot, joint_values, wheel_value=None):
    """Actuator vector (robot.actuated order) from per-joint values; base DOFs get wheel_value or 0."""
    out = []
    for dof in robot.actuated:
        if dof >= 3:
            out.append(joint_values[dof - 3])
        elif dof == 2 and wheel_value is not None:
            out.append(wheel_value)
        else:
            out.append(0)
    return ca.vertcat(*out)


def _fric_comp(ctx: LoopContext):
    return _joint_vector(ctx.robot, [ctx.n_fr[i] for i in range(ctx.robot.n)])


def ctc_torque(c: Controller, ctx: LoopContext, qd, vd, ad):
    """Eqs. (56)-(57) on the actuated coordinates, reduced through the unactuated base coordinates."""
    act = list(ctx.act)
    un = [j for j in range(ctx.robot.nv) if j not in act]
    q, v = ctx.q, ctx.v
    kp, kd = c.wn**2, 2 * c.zeta * c.wn
    a_star = ad + kd * (vd - v[act]) + kp * (qd - q[act])
    M = ctx.mb_est.M(q)
    h = ctx.mb_est.h(q, v)
    if un:
        a_u = -ca.solve(M[un, un], h[un] + M[un, act] @ a_star)
        tau = M[act, un] @ a_u + M[act, act] @ a_star + h[act]
    else:
        tau = M @ a_star + h
    return tau + _fric_comp(ctx)


def _reference_hold(ctx: LoopContext):
    qa0, va0 = ctx.ref["qa0"], ctx.ref["va0"]
    return qa0 + va0 * ctx.t, va0, ca.SX.zeros(len(ctx.act))


def _reference_glide(c: Controller, ctx: LoopContext):
    qs, vs, ts = ctx.ref["qs"], ctx.ref["vs"], ctx.ref["ts"]
    e = ca.exp(-(ctx.t - ts) / c.glide_time)
    return qs + vs * c.glide_time * (1 - e), vs * e, -vs * e / c.glide_time


def locked_torque(ctx: LoopContext):
    """Ideal brake torques: joint accelerations zero, the base moving with the rigid robot."""
    r = ctx.robot
    base = [0, 1, 2]
    joints = list(range(3, r.nv))
    zero = ca.SX.zeros(r.nv)
    # Q_ext - h (with the joints' own friction) at zero acceleration, from the plant's inverse dynamics.
    rhs = -ctx.mb.inverse_dynamics(ctx.q, ctx.v, zero, ctx.w_ext)
    M = ctx.mb.M(ctx.q)
    a_b = ca.solve(M[base, base], rhs[base])
    tau_j = M[joints, base] @ a_b - rhs[joints] + ctx.tau_fric
    return _joint_vector(r, [tau_j[i] for i in range(r.n)])


def _cop_world(est: Robot, q, i: int):
    return body_point(est, q, i, cop_point(est, i))


def ic2_torque(c: Controller, ctx: LoopContext):
    """Compensation torques of eqs. (51)-(53) for the measured force F at p_local of link k."""
    est, q, k, F = ctx.est, ctx.q, ctx.link, ctx.F
    r_ip = body_point(est, q, k, ctx.p_local)
    if c.law == "reference":
        return _reference_torque(ctx)
    tau = [0] * est.n
    tau[k - 1] = cross2(_cop_world(est, q, k) - r_ip, F)
    if c.law == "eq51":
        origins = body_origins(est, q)
        cms = cm_positions(est, q)
        angles_rate = [ctx.v[2] + sum(ctx.v[3 + j] for j in range(i)) for i in range(est.n + 1)]
        # Link k pivoting about its joint under F and tau_k; then inwards per eq. (51).
        load, at, tau_out = F, r_ip, 0
        for i in range(k, 0, -1):
            link: Link = est.links[i - 1]
            J = origins[i]
            rho = cms[i] - J
            I_o = link.inertia + link.mass * ca.dot(rho, rho)
            if i < k:
                tau[i - 1] = tau_out + cross2(_cop_world(est, q, i) - at, load)
            alpha = (tau[i - 1] - tau_out + cross2(at - J, load)) / I_o
            w = angles_rate[i]
            a_cm = alpha * ca.vertcat(-rho[1], rho[0]) - w**2 * rho
            N_i = link.mass * a_cm - load        # force from body i-1 into link i (estimated)
            load, at, tau_out = -N_i, J, tau[i - 1]
    else:
        for i in range(k - 1, 0, -1):
            tau[i - 1] = tau[k - 1]
    return _joint_vector(ctx.robot, tau, wheel_value=tau[0])


def _reference_torque(ctx: LoopContext):
    """Least-squares actuator efforts that minimise sum |N_i|^2 (Newton-Euler) for the current state."""
    mb, q, v, w = ctx.mb_est, ctx.q, ctx.v, ctx.w_ext
    n_act = len(ctx.act)
    tau = ca.SX.sym("tau_ls", n_act)
    fric = _joint_vector(ctx.robot, [-ctx.tau_fric[i] + ctx.n_fr[i] for i in range(ctx.robot.n)])
    vdot = mb.fd(q, v, tau + fric, w)
    N = ca.vec(mb.reactions(q, v, vdot, w)[0])
    A = ca.jacobian(N, tau)
    b = ca.substitute(N, tau, ca.SX.zeros(n_act))
    AtA = A.T @ A
    reg = 1e-12 * (ca.trace(AtA) + 1.0)
    return -ca.solve(AtA + reg * ca.SX.eye(n_act), A.T @ b)


def damp_torque(c: Controller, ctx: LoopContext):
    r = ctx.robot
    tj = [-c.damping * ctx.v[3 + i] for i in range(r.n)]
    return _joint_vector(r, tj, wheel_value=tj[0])


def absorb_torque(c: Controller, ctx: LoopContext):
    """Brake the last link's relative rate with one torque applied at every joint and the wheel, so
    the inboard bodies get no net torque (the IC2 pattern of eq. 53) and the wheel takes the momentum."""
    r = ctx.robot
    tj = -c.damping * ctx.v[3 + r.n - 1]
    return _joint_vector(r, [tj] * r.n, wheel_value=tj)


def controller_torque(c: Controller, ctx: LoopContext):
    """Actuator efforts (robot.actuated order) of controller ``c``; and whether the plant saturates them."""
    n_act = len(ctx.act)
    if c.kind == "free":
        return ca.SX.zeros(n_act), True
    if c.kind == "locked":
        return locked_torque(ctx), False
    if c.kind == "pd":
        qd, vd, _ = _reference_hold(ctx)
        return c.kp * (qd - ctx.q[list(ctx.act)]) + c.kd * (vd - ctx.v[list(ctx.act)]), True
    hold = ctc_torque(c, ctx, *_reference_hold(ctx))
    if c.kind == "ctc":
        return hold, True
    during = ic2_torque(c, ctx) + _fric_comp(ctx)
    if c.during == "add":
        during = during + hold
    post = {"ctc": lambda: hold,
            "damp": lambda: damp_torque(c, ctx),
            "absorb": lambda: absorb_torque(c, ctx),
            "glide": lambda: ctc_torque(c, ctx, *_reference_glide(c, ctx)),
            "free": lambda: ca.SX.zeros(n_act)}[c.post]()
    tau = ca.if_else(ctx.phase < 0.5, hold, ca.if_else(ctx.phase < 1.5, during, post))
    return tau, True


# ---------------------------------------------------------------------- problem-file section
#: Per-kind settings a problem file's ``controllers:`` section may give, with their units
#: (``-`` for a choice among :data:`SETTING_CHOICES` or a dimensionless number).
SETTINGS = {
    "ctc": {"wn": "rad/s", "zeta": "-", "model_error": "-"},
    "pd": {"kp": "N m/rad", "kd": "N m s/rad"},
    "ic2": {"wn": "rad/s", "zeta": "-", "model_error": "-", "damping": "N m s/rad", "glide_time": "s",
            "law": "-", "during": "-", "post": "-"},
}
SETTING_CHOICES = {"law": IC2_LAWS, "during": DURING, "post": POST_MODES}


def read_controllers_section(node, registry, settings_table, choices, default) -> tuple[list[str], dict, str]:
    """Read a ``controllers:`` section (planar or spatial): ``run: [...]`` names from ``registry``
    (default ``default``) and, per kind of ``settings_table``, its settings (choices from
    ``choices``, numbers checked by kind). Returns (run, settings by kind, source)."""
    settings: dict[str, dict] = {}
    run = list(default)
    source = "<controllers>"
    if node is None:
        return run, settings, source
    node.mapping()
    source = node.source
    rn = node.optional("run")
    if rn is not None:
        run = [it.string(tuple(registry)) for it in rn.items()]
        if not run:
            raise rn.error("a non-empty list of controller names")
        if len(set(run)) != len(run):
            raise rn.error("a list of distinct controller names")
    for kind, keys in settings_table.items():
        kn = node.optional(kind)
        if kn is None:
            continue
        kn.mapping()
        vals = {}
        for key, unit in keys.items():
            c = kn.optional(key)
            if c is None:
                continue
            if key in choices:
                vals[key] = c.string(choices[key])
            elif key == "glide_time":
                vals[key] = c.number("duration")
            elif key in ("wn", "zeta", "mu"):
                vals[key] = c.number("gain", unit=unit, positive=True)
            elif key == "model_error":
                vals[key] = c.number("ratio", unit="(relative error)", lo=-0.99, hi=10.0)
            else:
                vals[key] = c.number("gain", unit=unit)
        kn.done()
        settings[kind] = vals
    node.done()
    return run, settings, source


def controllers_from_node(node, names=None) -> list[Controller]:
    """Controllers named by the ``controllers:`` section (``run: [...]``, default free and ic2), or by
    ``names`` (overriding ``run``), each with the settings of its kind (``ctc:``, ``pd:``, ``ic2:``)."""
    run, settings, source = read_controllers_section(node, CONTROLLERS, SETTINGS, SETTING_CHOICES, ("free", "ic2"))
    if names is not None:
        run = list(names)
    out = []
    for name in run:
        if name not in CONTROLLERS:
            raise ConfigError(source, "controller", "one of " + ", ".join(CONTROLLERS), name)
        base = CONTROLLERS[name]
        # a named variant (ic2-glide...) keeps its own choice over the file's setting
        kw = {**settings.get(base["kind"], {}), **base}
        out.append(Controller(name=name, source=source, **kw))
    return out
