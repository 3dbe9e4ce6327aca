"""Controllers of the simulated spatial robot (symbolic, CasADi SX), the 3-D twins of
:mod:`planner.controllers`.

Every controller maps the loop context (state, the force the sensor on the struck link
measures, the phase of the impact, references) to the actuator efforts ``tau`` in
``robot.actuators`` order (3-axis wheels or thrusters on the base, then the joint motors).
The expressions are inlined in one closed-loop right-hand side (planner/spatial_simulation.py).

Kinds
-----
``free``     motors disengaged, wheels off: tau = 0.
``locked``   the joints held still. ``lock="constraint"`` (default): ideal brakes, the joint
             torques that keep every joint acceleration at zero (the robot moves as one rigid
             body; brakes are not saturated). ``lock="pd"``: a stiff PD (``lock_kp``,
             ``lock_kd``) on the initial joint angles. The wheels are off.
``pd``       PD hold of the actuated coordinates about the reference: tau = -kp e - kd (v - v_d),
             the attitude error e of the base (wheels) the vector part of the error quaternion.
``ctc``      computed torque (eqs. 56-57) on the actuated coordinates, reduced through the
             unactuated base coordinates: with the desired actuated acceleration
             a* = a_d - kd (v_a - v_d) - kp e (eq. 56), the estimate gives
             a_u = -M^_uu^-1 (h^_u + M^_ua a*) and tau = M^_au a_u + M^_aa a* + h^_a (eq. 57).
``ic2``      ``ctc`` outside the impact; while the force sensor on the struck link reads the
             impact, the compensation torques replace it (``during="replace"``, eq. 54 without
             friction) or are added to it (``during="add"``); after it the ``post`` mode.

IC2 laws (``law``), for the measured force F at the contact point p of the struck link:

``couple``   the closed-form spatial rule of :mod:`dynamics.spatial.ic2` applied to F (it is
             linear in the impulse, so the torque is the same map of the force): the couple N*
             that turns the last link about its own axis force-free, each motor supplying N*.a_k
             and the 3-axis wheels R_0^T N* (the planar eq. 53 for parallel axes). Last link
             only, and the link needs its CM off its axis (a CoP).
``ls``       the regularised least-squares map of :mod:`dynamics.spatial.ic2` (every actuator,
             min sum |F_i|^2 + mu |tau|^2 per unit of F), any link.

Post modes: ``ctc`` (hold the pre-impact reference), ``damp`` (-damping qd_i at every joint,
the wheels taking joint 1's torque off the base), ``glide`` (the CTC on a reference starting
at the post-impact state whose rates decay with ``glide_time``), ``free``.

References move as the initial state's rates: joints q_d = q_0 + v_0 t, the base attitude
R_d = R_0 exp([w_0] t) (w_0 its body rates), the base origin r_d = r_0 + R_0 v_0 t (thrusters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca

from dynamics.errors import ConfigError
from dynamics.motion import ldl_solve
from dynamics.spatial.algebra import quat_matrix

KINDS = ("free", "locked", "pd", "ctc", "ic2")
LAWS = ("couple", "ls")
POST_MODES = ("ctc", "damp", "glide", "free")
DURING = ("replace", "add")
LOCKS = ("constraint", "pd")

#: Names accepted wherever a spatial controller is given as a string.
CONTROLLERS = {
    "free": dict(kind="free"),
    "locked": dict(kind="locked"),
    "locked-pd": dict(kind="locked", lock="pd"),
    "pd": dict(kind="pd"),
    "ctc": dict(kind="ctc"),
    "ic2": dict(kind="ic2"),
    "ic2-couple": dict(kind="ic2", law="couple"),
    "ic2-ls": dict(kind="ic2", law="ls"),
    "ic2-hold": dict(kind="ic2", post="ctc"),
    "ic2-damp": dict(kind="ic2", post="damp"),
    "ic2-glide": dict(kind="ic2", post="glide"),
    "ic2-free": dict(kind="ic2", post="free"),
    "ic2-add": dict(kind="ic2", during="add"),
}

#: The numbers of a controller, passed to the compiled loop as parameters (no rebuild when they change).
GAINS = ("wn", "zeta", "kp", "kd", "lock_kp", "lock_kd", "damping", "glide_time", "mu")


@dataclass(frozen=True)
class SpatialController:
    """A controller of the joints and the base actuators of a spatial robot.

    Attributes
    ----------
    kind : str
        ``free``, ``locked``, ``pd``, ``ctc`` or ``ic2``.
    name : str
        Label in reports (defaults to ``kind``).
    wn, zeta : float
        CTC error dynamics (eq. 56): K_p = wn^2 (1/s^2), K_d = 2 zeta wn (1/s); wn in rad/s.
    kp, kd : float
        PD gains, N m/rad and N m s/rad (N/m, N s/m for thruster forces).
    lock : str
        ``constraint`` (ideal brakes) or ``pd`` (stiff PD) for ``kind="locked"``.
    lock_kp, lock_kd : float
        Gains of ``lock="pd"``, N m/rad and N m s/rad.
    model_error : float
        Relative error of the controller's model: every mass and inertia of the estimate is
        scaled by (1 + model_error).
    law : str
        IC2 law, ``couple`` or ``ls``.
    mu : float
        Regularisation of ``law="ls"``, 1/m^2 (weighs N m against N).
    during : str
        ``replace`` or ``add``.
    post : str
        ``ctc``, ``damp``, ``glide`` or ``free``.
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
    lock: str = "constraint"
    lock_kp: float = 1e5
    lock_kd: float = 2e3
    model_error: float = 0.0
    law: str = "couple"
    mu: float = 0.01
    during: str = "replace"
    post: str = "damp"
    damping: float = 0.5
    glide_time: float = 1.0
    source: str = "<SpatialController>"

    def __post_init__(self):
        def bad(key, expected, got):
            raise ConfigError(self.source, f"controllers.{key}", expected, got)

        for key, choices in (("kind", KINDS), ("law", LAWS), ("post", POST_MODES), ("during", DURING),
                             ("lock", LOCKS)):
            if getattr(self, key) not in choices:
                bad(key, "one of " + ", ".join(choices), getattr(self, key))
        for key in ("wn", "zeta", "glide_time", "mu"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                bad(key, "a positive number", v)
        for key in ("kp", "kd", "lock_kp", "lock_kd", "damping"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                bad(key, "a non-negative number", v)
        if not (isinstance(self.model_error, (int, float)) and -1 < self.model_error <= 10):
            bad("model_error", "a relative error in (-1, 10]", self.model_error)
        if not self.name:
            object.__setattr__(self, "name", self.kind)

    @property
    def structure(self) -> tuple:
        """What changes the closed loop's graph (the gains are parameters)."""
        return (self.kind, self.lock, self.law, self.during, self.post)

    def gains(self) -> dict:
        return {g: float(getattr(self, g)) for g in GAINS}


def controller_from_name(name, source: str = "<controller>", key: str = "controller", **settings) -> SpatialController:
    """The spatial controller called ``name`` (:data:`CONTROLLERS`); ConfigError for an unknown name."""
    if not isinstance(name, str) or name not in CONTROLLERS:
        raise ConfigError(source, key, "one of " + ", ".join(CONTROLLERS), name)
    base = CONTROLLERS[name]
    return SpatialController(name=name, source=source, **{**settings.get(base["kind"], {}), **base})


def as_controller(c, source: str = "<controller>") -> SpatialController:
    if isinstance(c, SpatialController):
        return c
    return controller_from_name(c, source)


def estimate_theta(robot, model_error: float) -> list[float]:
    """The controller's model: the robot parameter vector with every mass and inertia entry scaled."""
    theta = list(robot.parameter_values())
    if model_error == 0.0:
        return theta
    s = 1.0 + model_error
    for i, name in enumerate(robot.parameter_names()):
        field_ = name.split(".")[-1]
        if field_ == "mass" or field_.startswith("I"):
            theta[i] *= s
    return theta


# ---------------------------------------------------------------------- quaternion helpers (SX)
def quat_mul(a, b):
    """Hamilton product of quaternions [x, y, z, w]."""
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    return ca.vertcat(aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                      aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def quat_conj(a):
    return ca.vertcat(-a[0], -a[1], -a[2], a[3])


def quat_exp(phi):
    """Unit quaternion of the rotation vector phi (smooth at 0)."""
    th = ca.sqrt(ca.dot(phi, phi) + 1e-30)
    return ca.vertcat(ca.sin(th / 2) / th * phi, ca.cos(th / 2))


def attitude_error(quat, quat_d):
    """Body-axes attitude error 2 w_e vec(q_e), q_e = conj(q_d) (x) q (sin of the error angle
    times its axis: smooth, zero at q = q_d, the rotation vector for small errors)."""
    qn = quat / ca.norm_2(quat)
    e = quat_mul(quat_conj(quat_d), qn)
    return 2 * e[3] * e[0:3]


# ---------------------------------------------------------------------- loop context
@dataclass
class SpatialLoopContext:
    """Symbols the controller expressions are built from (one closed loop).

    ``ref`` holds the reference parameters (SX): for each of ``hold`` and ``glide``,
    ``<r>_qj``, ``<r>_vj`` (joints), ``<r>_quat``, ``<r>_w`` (base attitude, body rates),
    ``<r>_pos``, ``<r>_vel`` (base origin, world velocity) and ``<r>_t`` (reference time);
    ``gains`` the controller's numbers (:data:`GAINS`).
    """

    robot: object
    mb: object
    theta: object
    theta_est: object
    t: object
    q: object
    v: object
    phase: object
    link: int
    p_local: object
    F: object
    w_ext: object
    ref: dict = field(default_factory=dict)
    gains: dict = field(default_factory=dict)

    @property
    def act(self) -> list[int]:
        return list(self.robot.actuated)


def _reference(ctx: SpatialLoopContext, which: str, c: SpatialController):
    """Desired (e_pos, e_vel, a_d) per actuated coordinate (robot.actuated order): position
    error, velocity error and desired acceleration of the reference ``hold`` or ``glide``."""
    r, g, ref = ctx.robot, ctx.gains, ctx.ref
    dt = ctx.t - ref[f"{which}_t"]
    if which == "hold":
        s, sd, sdd = dt, 1.0, 0.0
    else:
        T = g["glide_time"]
        e = ca.exp(-dt / T)
        s, sd, sdd = T * (1 - e), e, -e / T
    q, v = ctx.q, ctx.v
    R = quat_matrix(q[3:7])
    w = v[3:6]
    # joints
    qj_d = ref[f"{which}_qj"] + ref[f"{which}_vj"] * s
    ej = q[7:] - qj_d
    evj = v[6:] - ref[f"{which}_vj"] * sd
    adj = ref[f"{which}_vj"] * sdd
    # base attitude (body rates along a fixed body axis: exact exponential)
    wref = ref[f"{which}_w"]
    quat_d = quat_mul(ref[f"{which}_quat"], quat_exp(wref * s))
    eR = attitude_error(q[3:7], quat_d)
    ew = w - wref * sd
    aw = wref * sdd
    # base origin (thrusters): world reference, errors in base axes
    vw = ref[f"{which}_vel"]
    ep = R.T @ (q[0:3] - (ref[f"{which}_pos"] + vw * s))
    vb_d = R.T @ (vw * sd)
    ev = v[0:3] - vb_d
    av = R.T @ (vw * sdd) - ca.cross(w, vb_d)
    e_pos, e_vel, a_d = [], [], []
    for d in r.actuated:
        if d < 3:
            e_pos.append(ep[d]), e_vel.append(ev[d]), a_d.append(av[d])
        elif d < 6:
            e_pos.append(eR[d - 3]), e_vel.append(ew[d - 3]), a_d.append(aw[d - 3])
        else:
            e_pos.append(ej[d - 6]), e_vel.append(evj[d - 6]), a_d.append(adj[d - 6])
    return ca.vertcat(*e_pos), ca.vertcat(*e_vel), ca.vertcat(*a_d)


def ctc_torque(c: SpatialController, ctx: SpatialLoopContext, which: str = "hold"):
    """Eqs. (56)-(57) on the actuated coordinates, reduced through the unactuated base coordinates."""
    act = ctx.act
    un = [j for j in range(ctx.robot.nv) if j not in act]
    wn, zeta = ctx.gains["wn"], ctx.gains["zeta"]
    e, ev, ad = _reference(ctx, which, c)
    a_star = ad - 2 * zeta * wn * ev - wn**2 * e
    M = ctx.mb.M(ctx.q, ctx.theta_est)
    h = ctx.mb.h(ctx.q, ctx.v, ctx.theta_est)
    if un:
        a_u = -ldl_solve(M[un, un], h[un] + M[un, act] @ a_star)
        return M[act, un] @ a_u + M[act, act] @ a_star + h[act]
    return M @ a_star + h


def pd_torque(c: SpatialController, ctx: SpatialLoopContext):
    e, ev, _ = _reference(ctx, "hold", c)
    return -ctx.gains["kp"] * e - ctx.gains["kd"] * ev


def _joint_vector(robot, joint_values, base_torque=None):
    """Actuator vector from per-joint values; wheel (or thruster torque) rows get ``base_torque``
    (base axes, 3) or 0, thruster forces 0."""
    out = []
    for d in robot.actuated:
        if d >= 6:
            out.append(joint_values[d - 6])
        elif d >= 3 and base_torque is not None:
            out.append(base_torque[d - 3])
        else:
            out.append(0)
    return ca.vertcat(*out)


def locked_torque(c: SpatialController, ctx: SpatialLoopContext):
    """Ideal brakes: joint accelerations zero, the base moving with the rigid robot (wheels off);
    or the stiff PD of ``lock="pd"``."""
    r = ctx.robot
    if c.lock == "pd":
        qj0 = ctx.ref["hold_qj"]
        tj = [-ctx.gains["lock_kp"] * (ctx.q[7 + i] - qj0[i]) - ctx.gains["lock_kd"] * ctx.v[6 + i] for i in range(r.n)]
        return _joint_vector(r, tj)
    base, joints = list(range(6)), list(range(6, r.nv))
    # Q_ext - h at zero acceleration (the plant's model: brakes are physical, not estimated).
    rhs = -ctx.mb.inverse_dynamics(ctx.q, ctx.v, ca.SX.zeros(r.nv), ctx.w_ext, ctx.theta)
    M = ctx.mb.M(ctx.q, ctx.theta)
    a_b = ldl_solve(M[base, base], rhs[base])
    tj = M[joints, base] @ a_b - rhs[joints]
    return _joint_vector(r, [tj[i] for i in range(r.n)])


def ic2_torque(c: SpatialController, ctx: SpatialLoopContext):
    """The compensation efforts of law ``c.law`` for the measured force F at p_local (see the module docstring)."""
    if c.law == "couple":
        return ctx.mb.ic2(ctx.q, ctx.p_local, ctx.F, ctx.theta_est)[0]
    out = ctx.mb.ic2_ls(ctx.link)(ctx.q, ctx.v, ctx.p_local, ctx.F, ctx.gains["mu"], ctx.theta_est)
    return out[0]


def damp_torque(c: SpatialController, ctx: SpatialLoopContext):
    """-damping qd_i at every joint; the wheels apply joint 1's torque about its axis (base axes),
    so the base gets no net torque from it."""
    r = ctx.robot
    tj = [-ctx.gains["damping"] * ctx.v[6 + i] for i in range(r.n)]
    fk = ctx.mb.fk(ctx.q, ctx.theta_est)
    R0 = fk[0][:, 0:3]
    a1 = fk[2][:, 0]
    return _joint_vector(r, tj, base_torque=tj[0] * (R0.T @ a1))


def controller_torque(c: SpatialController, ctx: SpatialLoopContext):
    """Actuator efforts (robot.actuators order) of ``c``, and whether the motors saturate them."""
    n_act = len(ctx.act)
    if c.kind == "free":
        return ca.SX.zeros(n_act), True
    if c.kind == "locked":
        return locked_torque(c, ctx), False
    if c.kind == "pd":
        return pd_torque(c, ctx), True
    hold = ctc_torque(c, ctx, "hold")
    if c.kind == "ctc":
        return hold, True
    during = ic2_torque(c, ctx)
    if c.during == "add":
        during = during + hold
    post = {"ctc": lambda: hold, "damp": lambda: damp_torque(c, ctx),
            "glide": lambda: ctc_torque(c, ctx, "glide"), "free": lambda: ca.SX.zeros(n_act)}[c.post]()
    return ca.if_else(ctx.phase < 0.5, hold, ca.if_else(ctx.phase < 1.5, during, post)), True


# ---------------------------------------------------------------------- problem-file section
#: Per-kind settings a problem file's ``controllers:`` section may give, with their units.
SETTINGS = {
    "ctc": {"wn": "rad/s", "zeta": "-", "model_error": "-"},
    "pd": {"kp": "N m/rad", "kd": "N m s/rad"},
    "locked": {"lock": "-", "lock_kp": "N m/rad", "lock_kd": "N m s/rad"},
    "ic2": {"law": "-", "mu": "1/m^2", "during": "-", "post": "-", "damping": "N m s/rad", "glide_time": "s",
            "wn": "rad/s", "zeta": "-", "model_error": "-"},
}
_CHOICES = {"law": LAWS, "during": DURING, "post": POST_MODES, "lock": LOCKS}


def controllers_from_node(node, names=None, default=("free", "ic2")) -> list[SpatialController]:
    """Controllers named by a spatial ``controllers:`` section (``run: [...]``) or by ``names``."""
    from .controllers import read_controllers_section  # noqa: PLC0415

    run, settings, source = read_controllers_section(node, CONTROLLERS, SETTINGS, _CHOICES, default)
    if names is not None:
        run = list(names)
    return [controller_from_name(nm, source, **settings) for nm in run]
