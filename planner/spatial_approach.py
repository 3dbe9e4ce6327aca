"""Stage 2 for spatial robots: the approach of a free-floating 3-D robot from its initial state to contact.

The optimal control problem (OCP) runs the robot (a 6-DOF base carrying a chain of revolute joints,
:mod:`dynamics.spatial`) from its initial state to contact with a moving target at the fixed final
time T, under

* the free-floating dynamics in implicit form, ``ID(q, v, vdot) - S^T tau = 0`` (the RNEA residual
  ``SpatialMultibody.id_residual``: no inverse of M), stage accelerations being decision variables;
* the base actuators of ``robot.actuators`` (reaction wheels, thrusters, or none for a free base)
  and the joint motors, each within its limit; joint angle and rate limits;
* contact at T: the contact point (on the last link's contact capsule, at the distance s along its
  segment, a decision variable, on the capsule surface facing the target) on the target point
  (point + velocity T), with relative velocity ``-approach_speed * normal``;
* the terminal pose: every joint angle within ``pose_tolerance`` (rad) of the given impact pose and
  the base attitude within that angle of the pose's attitude. The base position is not imposed:
  without thrusters it follows from the initial momentum (the system CM drifts at constant
  velocity), and the contact condition fixes it; the result reports its distance from the pose's;
* optionally (:mod:`planner.collision`) a clearance between the links, the base and the target.

Discretisation: N intervals of h = T / N, piecewise-constant torques, and on each interval a d-stage
Radau IIA collocation (order 2d - 1) in stage-derivative form. Joint angles and all velocities are
linear in the node values and the stage accelerations A_j (V_j = v_k + h sum_l a_jl A_l, joint
angles Q_j = q_k + h c_j v_k + h^2 sum_l (a a)_jl A_l); the base position and quaternion follow
the nonlinear kinematics ``dq/dt = qdot(q, v)`` (body-axes velocities), so their stage values are
decision variables with the collocation equations ``Qb_j = qb_k + h sum_l a_jl qdot_b(Q_l, V_l)``.
The quaternion is renormalised at every node (``q_{k+1} = Qb_d / |Qb_d|``, the projection that keeps
it on the unit sphere without an extra, redundant norm constraint); in between, the rotation of a
stage quaternion is that of its normalised value (``quat_matrix`` is homogeneous).

The NLP is ordered stage by stage, as Fatrop's structure detection needs ([x_0, u_0, x_1, ..., x_N]
with x_k = (q_k, v_k, s) and u_k = (A, Qb, tau) of interval k; per stage, the gap-closing rows
``x_{k+1} - F(x_k, u_k)`` first, then that stage's path rows), so one NLP serves Ipopt and Fatrop
(``solver.ocp``). It is an MX graph over one SX kernel (one collocation stage: the RNEA residual and
the base configuration rate) mapped over the N d stages and a small terminal kernel; the robot's
numbers are the parameter block ``theta`` (:meth:`SpatialRobot.parameter_values`), so another mass
reuses the built solver and the compiled kernels (one per structure: :func:`structure_key`).

An independent re-simulation (:mod:`planner.spatial_resim`) integrates the planned torques on the
explicit forward dynamics (articulated bodies) with scipy's solve_ivp; a plan is verified only when
it meets the contact, pose, momentum and limit checks there. When the OCP fails, a least-violation
NLP (every limit and terminal group softened by one slack) names what has to give and by how much.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np
from scipy.optimize import OptimizeResult

from dynamics.errors import PreimpactError
from dynamics.spatial import dynamics as _sdy
from dynamics.spatial.multibody import SpatialMultibody, parametric
from dynamics.store import STORE

from .approach import interpolation, radau, rate_check_points
from .series import TimeSeries
from .vocabulary import Status

#: Bounds on the inputs that scale the work: intervals and collocation stages.
MAX_INTERVALS = 400
MAX_STAGES = 5
#: Joint rates are held this fraction inside their limits at the check points (the collocation
#: polynomial may bulge between them; the re-simulation checks a dense grid).
RATE_MARGIN = 1e-3
#: When the re-simulation contradicts a plan, the mesh is refined (N -> 2 N) at most this often.
MAX_REFINEMENTS = 2
#: Re-solves with wider joint angle / rate margins before the mesh is refined.
MAX_MARGIN_RESOLVES = 3
#: Ipopt's options for the approach (quiet; Ipopt relaxes bounds by 1e-8 by default: keep that
#: far below the limits' tolerance of the re-simulation).
IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.linear_solver": "mumps",
                 "ipopt.mu_strategy": "adaptive", "ipopt.bound_relax_factor": 1e-12}
FATROP_OPTIONS = {"fatrop.print_level": 0, "print_time": False}
#: Ipopt started from a solution of the same NLP with slightly other bounds (a re-solve with wider
#: margins): the multipliers are kept and the barrier starts small, so it takes a few iterations.
IPOPT_WARM_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                      "ipopt.warm_start_slack_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9,
                      "ipopt.mu_init": 1e-6}
SOLVERS = ("ipopt", "fatrop")
#: C flags of the stage kernel's library. -O1 runs its direct Hessian about 1.8 times faster but
#: compiles it about 12 times slower (5.6 s against 67 s for its 1.8 MB of C on the loaded 2-core
#: machine), and Ipopt's own linear algebra dominates the solve: -O0, as planner.kernels.FLAGS.
STAGE_FLAGS = "-O0"
#: How each kernel's Hessian is generated (:func:`derivative_kernels`): the stage and terminal kernels'
#: direct SX Hessians are short enough to compile in seconds (the stage's: 76 000 instructions); the
#: collision distances' (27 pairs, the base box's candidate points) would be about 500 000, and the
#: NLP leaves their curvature out (COLLISION_CURVATURE): none.
HESSIAN = {"spatial_approach_stage": "direct", "spatial_approach_terminal": "direct", "spatial_collision": "none",
           "spatial_collision_a": "none", "spatial_collision_b": "none"}
#: Whether the clearance rows' curvature enters Ipopt's Lagrangian Hessian. Without it the collision
#: kernel needs first derivatives only: the capsule-box distances make its Hessian (as Hessian-vector
#: products) about 6 times the cost of its Jacobian per call, and compiling it 2.6 times the cold
#: build (290 s against 112 s on the loaded machine, README "Spatial approach"). The NLP, its constraint Jacobian and so its KKT points are unchanged; only the Newton
#: matrix omits the terms lam_c * d2(distance)/dq2, which vanish wherever the clearance is inactive
#: (lam_c = 0) and are small where a link slides along an obstacle.
COLLISION_CURVATURE = False


class SpatialApproachError(PreimpactError):
    """The spatial approach problem cannot be set up (bad sizes, unknown solver, bad pose)."""


# ---------------------------------------------------------------------- problem
@dataclass(frozen=True)
class SpatialTarget:
    """The point the contact point must meet at T, moving at constant velocity."""

    point: tuple
    """Target point at t = 0, inertial frame, m."""
    velocity: tuple = (0.0, 0.0, 0.0)
    """Target velocity, inertial frame, m/s."""
    normal: tuple = (0.0, 0.0, 1.0)
    """Unit outward normal of the target surface at the point (the robot approaches along -normal)."""
    approach_speed: float = 0.05
    """Speed of the contact point relative to the target at contact, m/s, along -normal."""

    def point_at(self, t: float) -> np.ndarray:
        return np.asarray(self.point, float) + t * np.asarray(self.velocity, float)


@dataclass(frozen=True)
class SpatialApproachProblem:
    """Numbers of one spatial approach (every field SI; see the module docstring)."""

    robot: object
    """The :class:`dynamics.spatial.model.SpatialRobot` (limits and actuators from it)."""
    q0: tuple
    """Initial configuration (nq: base position m, unit quaternion x y z w, joint angles rad)."""
    v0: tuple
    """Initial velocity (nv: base velocity m/s and angular velocity rad/s in base axes, joint rates rad/s)."""
    target: SpatialTarget
    """The target point, its velocity, normal and the approach speed."""
    pose: tuple
    """Terminal (impact) pose, nq values in ``robot.q_names`` order (the base position is reported,
    not imposed)."""
    final_time: float = 3.0
    """Duration of the approach T, s."""
    intervals: int = 50
    """Collocation intervals N."""
    stages: int = 3
    """Radau stages d per interval."""
    pose_tolerance: float = 1e-4
    """Largest joint angle and base attitude deviation from the pose at T, rad."""
    effort_weight: float = 1.0
    """Weight of the effort integral sum_i tau_i^2 dt in the objective, 1/(N^2 m^2 s) (N for thrusters)."""
    smooth_weight: float = 1e-4
    """Weight of the integral of the squared joint accelerations, s^3/rad^2."""
    collision: object = None
    """A :class:`planner.collision.CollisionModel` or None (no clearance constraints)."""
    solver: str = "ipopt"
    """``ipopt`` or ``fatrop``."""
    tol: float = 1e-8
    """Solver tolerance."""
    max_iter: int = 500
    """Solver iteration limit."""

    def __post_init__(self):
        r = self.robot
        for name, vec, size in (("q0", self.q0, r.nq), ("v0", self.v0, r.nv), ("pose", self.pose, r.nq)):
            a = np.asarray(vec, float).ravel()
            if a.size != size or not np.all(np.isfinite(a)):
                raise SpatialApproachError(f"spatial approach: {name} must have {size} finite values "
                                           f"({', '.join(r.q_names if name != 'v0' else r.v_names)}), got {a.size}")
        qn = np.linalg.norm(np.asarray(self.q0, float)[3:7])
        if not abs(qn - 1.0) < 1e-9:
            raise SpatialApproachError(f"spatial approach: the initial base quaternion must be a unit one, |q| = {qn:.12g}")
        if not (isinstance(self.intervals, int) and 1 <= self.intervals <= MAX_INTERVALS):
            raise SpatialApproachError(f"spatial approach: intervals must be an integer in 1..{MAX_INTERVALS}, "
                                       f"got {self.intervals!r}")
        if not (isinstance(self.stages, int) and 1 <= self.stages <= MAX_STAGES):
            raise SpatialApproachError(f"spatial approach: stages must be an integer in 1..{MAX_STAGES}, got {self.stages!r}")
        if not (math.isfinite(self.final_time) and self.final_time > 0):
            raise SpatialApproachError(f"spatial approach: final_time must be > 0 s, got {self.final_time!r}")
        if self.solver not in SOLVERS:
            raise SpatialApproachError(f"spatial approach: solver.ocp must be one of {', '.join(SOLVERS)}, "
                                       f"got {self.solver!r}")
        nrm = np.asarray(self.target.normal, float)
        if not abs(np.linalg.norm(nrm) - 1.0) < 1e-9:
            raise SpatialApproachError("spatial approach: target normal must be a unit vector")

    def pose_keyed(self) -> dict:
        """The pose as {q name: value}."""
        return dict(zip(self.robot.q_names, (float(x) for x in self.pose)))


def pose_from_mapping(robot, values: dict) -> np.ndarray:
    """A pose array in ``robot.q_names`` order from a mapping keyed by those names (missing: error)."""
    missing = [k for k in robot.q_names if k not in values]
    if missing:
        raise SpatialApproachError(f"the terminal pose lacks {', '.join(missing)} (keys: robot.q_names)")
    extra = [k for k in values if k not in robot.q_names]
    if extra:
        raise SpatialApproachError(f"the terminal pose has unknown coordinates {', '.join(extra)}")
    return np.array([float(values[k]) for k in robot.q_names])


def structure_key(problem: SpatialApproachProblem, lv: bool = False) -> tuple:
    """What the NLP graph depends on (never the robot's numbers, the target, T or the limits)."""
    col = problem.collision.structure_key() if problem.collision is not None else None
    return ("spatial_approach", problem.robot.structure_key(), problem.intervals, problem.stages, col, lv)


# ---------------------------------------------------------------------- stage-wise layout
class StageLayout:
    """Variables [x_0, u_0, x_1, u_1, ..., x_N] with named parts; pack/unpack by name."""

    def __init__(self, N: int, xparts: dict, uparts: dict, extra: dict | None = None):
        self.N, self.xparts, self.uparts, self.extra = N, dict(xparts), dict(uparts), dict(extra or {})
        self.nx = sum(self.xparts.values())
        self.nu = sum(self.uparts.values())
        self.size = (N + 1) * self.nx + N * self.nu + sum(self.extra.values())

    def _x_off(self, k):
        return k * (self.nx + self.nu)

    def symbols(self):
        X = [ca.MX.sym(f"x{k}", self.nx) for k in range(self.N + 1)]
        U = [ca.MX.sym(f"u{k}", self.nu) for k in range(self.N)]
        E = {k: ca.MX.sym(k, n) for k, n in self.extra.items()}
        flat = []
        for k in range(self.N):
            flat += [X[k], U[k]]
        flat.append(X[self.N])
        flat += list(E.values())
        return ca.vertcat(*flat), X, U, E

    @staticmethod
    def split(v, parts: dict) -> dict:
        out, off = {}, 0
        for name, n in parts.items():
            out[name] = v[off:off + n]
            off += n
        return out

    def pack(self, xs: dict, us: dict, extra: dict | None = None) -> np.ndarray:
        """xs: name -> (n, N+1) arrays; us: name -> (n, N) arrays."""
        out = np.zeros(self.size)
        for k in range(self.N + 1):
            o = self._x_off(k)
            for name, n in self.xparts.items():
                out[o:o + n] = np.asarray(xs[name], float)[:, k] if np.ndim(xs[name]) == 2 else xs[name]
                o += n
            if k < self.N:
                for name, n in self.uparts.items():
                    out[o:o + n] = np.asarray(us[name], float)[:, k] if np.ndim(us[name]) == 2 else us[name]
                    o += n
        o = (self.N + 1) * self.nx + self.N * self.nu
        for name, n in self.extra.items():
            out[o:o + n] = (extra or {}).get(name, 0.0)
            o += n
        return out

    def unpack(self, flat) -> tuple[dict, dict, dict]:
        flat = np.asarray(flat, float).ravel()
        xs = {k: np.zeros((n, self.N + 1)) for k, n in self.xparts.items()}
        us = {k: np.zeros((n, self.N)) for k, n in self.uparts.items()}
        for k in range(self.N + 1):
            o = self._x_off(k)
            for name, n in self.xparts.items():
                xs[name][:, k] = flat[o:o + n]
                o += n
            if k < self.N:
                for name, n in self.uparts.items():
                    us[name][:, k] = flat[o:o + n]
                    o += n
        o = (self.N + 1) * self.nx + self.N * self.nu
        ex = {}
        for name, n in self.extra.items():
            ex[name] = flat[o:o + n].copy()
            o += n
        return xs, us, ex


def _quat_error(p, q):
    """Vector part of conj(p) (x) q (x y z w): zero iff p and q are the same rotation; its norm is
    sin(angle / 2) of the rotation between them."""
    pv, pw, qv, qw = p[0:3], p[3], q[0:3], q[3]
    return pw * qv - qw * pv - ca.cross(pv, qv)


# ---------------------------------------------------------------------- formulation
class Formulation:
    """The stage-ordered NLP of one structure (see the module docstring).

    ``lv``: the least-violation variant (every limit and terminal group softened by one slack,
    the dynamics exact; Ipopt only).
    """

    def __init__(self, problem: SpatialApproachProblem, *, lv: bool = False, dynamics: str = "implicit"):
        robot = problem.robot
        self.problem, self.robot, self.lv, self.dynamics = problem, robot, lv, dynamics
        self.pmb = parametric(robot) if dynamics == "implicit" else SpatialMultibody(robot, parametric=True)
        self.N, self.d = problem.intervals, problem.stages
        self.nq, self.nv, self.n = robot.nq, robot.nv, robot.n
        self.na = len(robot.actuators)
        self.c, self.A = radau(self.d)
        self.col = problem.collision
        N, d, nq, nv, na = self.N, self.d, self.nq, self.nv, self.na
        self.angle_taus = np.array([t for t in self.c if t != 1.0])
        self.rate_taus = np.array([t for t in rate_check_points(self.c) if t != 1.0])
        self.groups = self._groups() if lv else []
        self.layout = StageLayout(N, {"q": nq, "v": nv, "s": 1}, {"a": nv * d, "qb": 7 * d, "tau": na},
                                  {"lv": len(self.groups)} if lv else None)
        ncol = self.col.size if self.col is not None else 0
        self.ncol = ncol
        self.p_parts = {"theta": robot.parameter_count, "T": 1, "target": 3, "target_vel": 3, "normal": 3,
                        "speed": 1, "pose_q": self.n, "pose_quat": 4, "w_tau": na, "w_smooth": 1,
                        "seg": 6, "contact_radius": 1}
        if self.col is not None:
            self.p_parts["geometry"] = self.col.parameter_count
        if lv:
            self.p_parts["lv_scale"] = len(self.groups)
        self.np_ = sum(self.p_parts.values())
        self.collision_curvature = COLLISION_CURVATURE

    # ---------------------------------------------------------------- groups (least violation)
    def _groups(self) -> list[str]:
        r = self.robot
        g = [f"torque:{a.name}" for a in r.actuators if math.isfinite(a.limit)]
        g += [f"joint_angle:{j}" for j in r.joint_names] + [f"joint_rate:{j}" for j in r.joint_names
                                                             if math.isfinite(r.links[r.joint_index(j)].rate_limit)]
        g += ["contact_position", "contact_velocity"] + [f"pose:{j}" for j in r.joint_names] + ["pose:attitude"]
        if self.problem.collision is not None:
            g += ["clearance"]
        return g

    # ---------------------------------------------------------------- kernels
    def stage_function(self) -> ca.Function:
        """SX kernel of one collocation stage: z = (Q, V, A, tau), theta -> (dynamics residual,
        base configuration rate)."""
        pmb, nq, nv, na = self.pmb, self.nq, self.nv, self.na
        Q, V, Acc, tau = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("a", nv), ca.SX.sym("tau", na)
        w0 = ca.DM.zeros(6, self.n + 1)
        if self.dynamics == "implicit":
            res = pmb.id_residual(q=Q, v=V, vdot=Acc, tau=tau, w_ext=w0, theta=pmb.theta)["residual"]
        else:  # the naive baseline: explicit forward dynamics through a symbolic inverse of M
            kin = _sdy.Kinematics(pmb.model, Q)
            M = _sdy.crba(pmb.model, kin)
            h, _ = _sdy.rnea(pmb.model, kin, V, ca.SX.zeros(nv))
            res = Acc - ca.inv(M) @ (pmb.S.T @ tau - h)
        qd = _sdy.configuration_rate(Q, V)[0:7]
        return ca.Function("spatial_approach_stage", [ca.vertcat(Q, V, Acc, tau), pmb.theta], [ca.vertcat(res, qd)],
                           ["z", "theta"], ["y"], {"cse": True})

    def terminal_function(self) -> ca.Function:
        """SX kernel of the terminal conditions: (q, v, s), pt -> contact position error (3), contact
        velocity error (3), joint pose error (n), attitude error (3)."""
        pmb, nq, nv, n = self.pmb, self.nq, self.nv, self.n
        q, v, s = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("s")
        theta, T = pmb.theta, ca.SX.sym("T")
        tgt, tv, nrm, speed = ca.SX.sym("target", 3), ca.SX.sym("target_vel", 3), ca.SX.sym("normal", 3), ca.SX.sym("speed")
        pq, pquat, seg, rho = ca.SX.sym("pose_q", n), ca.SX.sym("pose_quat", 4), ca.SX.sym("seg", 6), ca.SX.sym("rho")
        kin = _sdy.Kinematics(pmb.model, q)
        a, b = seg[0:3], seg[3:6]
        u = (b - a) / ca.norm_2(b - a)
        R = kin.world[n][0]
        p_local = a + s * u - rho * (R.T @ nrm)   # the capsule surface point facing the target
        r_c = kin.point(n, p_local)
        J, _ = kin.point_jacobian(n, r_c)
        pos = r_c - (tgt + tv * T)
        vel = J @ v - (tv - speed * nrm)
        ej = q[7:] - pq
        ea = _quat_error(pquat, q[3:7])
        pt = ca.vertcat(theta, T, tgt, tv, nrm, speed, pq, pquat, seg, rho)
        return ca.Function("spatial_approach_terminal", [ca.vertcat(q, v, s), pt], [ca.vertcat(pos, vel, ej, ea)],
                           ["z", "pt"], ["y"], {"cse": True})

    def contact_point_function(self) -> ca.Function:
        """(q, v, s, normal, seg, rho, theta) -> inertial contact point r_c (m) and its velocity (m/s)."""
        pmb, n = self.pmb, self.n
        q, v, s, nrm = ca.SX.sym("q", self.nq), ca.SX.sym("v", self.nv), ca.SX.sym("s"), ca.SX.sym("normal", 3)
        seg, rho = ca.SX.sym("seg", 6), ca.SX.sym("rho")
        kin = _sdy.Kinematics(pmb.model, q)
        a, b = seg[0:3], seg[3:6]
        R = kin.world[n][0]
        p_local = a + s * (b - a) / ca.norm_2(b - a) - rho * (R.T @ nrm)
        r_c = kin.point(n, p_local)
        J, _ = kin.point_jacobian(n, r_c)
        return ca.Function("contact_point", [q, v, s, nrm, seg, rho, pmb.theta], [r_c, J @ v],
                           ["q", "v", "s", "normal", "seg", "rho", "theta"], ["r", "v_point"])

    # ---------------------------------------------------------------- the NLP
    def nlp(self, stage_fn: ca.Function | None = None, terminal_fn: ca.Function | None = None,
            collision_fn: ca.Function | None = None) -> dict:
        """{x, p, f, g} and the row layout (``self.rows``: name, slice, lower, upper bound kinds)."""
        N, d, nq, nv, na, n = self.N, self.d, self.nq, self.nv, self.na, self.n
        stage_fn = stage_fn or self.stage_function()
        terminal_fn = terminal_fn or self.terminal_function()
        X, Xs, Us, E = self.layout.symbols()
        P = ca.MX.sym("p", self.np_)
        p = StageLayout.split(P, self.p_parts)
        T = p["T"]
        h = T / N
        A, A2, c = self.A, self.A @ self.A, self.c
        xs = [StageLayout.split(x, self.layout.xparts) for x in Xs]
        us = [StageLayout.split(u, self.layout.uparts) for u in Us]
        q = ca.horzcat(*[x["q"] for x in xs])
        v = ca.horzcat(*[x["v"] for x in xs])
        acc = ca.horzcat(*[ca.reshape(u["a"], nv, d) for u in us])       # nv x dN, stage-major per interval
        qb = ca.horzcat(*[ca.reshape(u["qb"], 7, d) for u in us])        # 7 x dN
        tau = ca.horzcat(*[u["tau"] for u in us])                         # na x N
        eye = np.eye(N)
        sp = lambda m: ca.sparsify(ca.DM(m))  # noqa: E731
        spread = sp(np.kron(eye, np.ones((1, d))))
        qk, vk = q[:, :N], v[:, :N]
        Vs = vk @ spread + h * acc @ sp(np.kron(eye, A.T))
        Qj = qk[7:, :] @ spread + h * vk[6:, :] @ sp(np.kron(eye, c[None, :])) + h**2 * acc[6:, :] @ sp(np.kron(eye, A2.T))
        Qs = ca.vertcat(qb, Qj)
        Fm = stage_fn.map(N * d, [False, True], [False], {})
        Zs = ca.vertcat(Qs, Vs, acc, tau @ spread)
        # The stage outputs enter every row linearly, through the symbol Y (replaced by the mapped
        # kernel at the end): hessian_function / jacobian_function chain the kernel's own derivatives.
        Y = ca.MX.sym("y", stage_fn.nnz_out(0), N * d)
        res, qdb = Y[:nv, :], Y[nv:, :]
        kin = qb - (qk[:7, :] @ spread + h * qdb @ sp(np.kron(eye, A.T)))
        qb_end = qb @ sp(np.kron(eye, np.eye(d)[:, -1:]))                # 7 x N: the last stage
        quat = qb_end[3:7, :]
        quat_n = quat / ca.repmat(ca.sqrt(ca.sum1(quat**2)), 4, 1)
        qj_next = qk[7:, :] + h * vk[6:, :] + h**2 * acc[6:, :] @ sp(np.kron(eye, A2[-1, :][:, None]))
        v_next = vk + h * acc @ sp(np.kron(eye, A[-1, :][:, None]))
        q_next = ca.vertcat(qb_end[0:3, :], quat_n, qj_next)
        # joint angles at the stages inside an interval and rates at check points (the end point is a node)
        Ra, Rr = len(self.angle_taus), len(self.rate_taus)
        if Ra:
            Ba = interpolation(c, self.angle_taus) @ A
            Qa = (qk[7:, :] @ sp(np.kron(eye, np.ones((1, Ra)))) + h * vk[6:, :] @ sp(np.kron(eye, self.angle_taus[None, :]))
                  + h**2 * acc[6:, :] @ sp(np.kron(eye, Ba.T)))
        Br = interpolation(c, self.rate_taus)
        Vr = vk[6:, :] @ sp(np.kron(eye, np.ones((1, Rr)))) + h * acc[6:, :] @ sp(np.kron(eye, Br.T))
        # collision rows at the nodes k = 1..N (k = 0 is the given initial state)
        if self.col is not None:
            cf = collision_fn or self.col.function(self.robot)
            t_nodes = h * ca.DM(np.arange(1, N + 1)[None, :])
            D = cf.map(N, [False, True], [False], {})(ca.vertcat(q[:, 1:], t_nodes),
                                                     ca.vertcat(p["theta"], p["geometry"]))   # ncol x N
            if not self.collision_curvature:
                # the rows see the distances through the symbol Dc (replaced at the end): their
                # curvature stays out of hessian_function; jacobian_function chains dD/dX
                Dc, D_expr = ca.MX.sym("dcol", D.shape[0], D.shape[1]), D
                D = Dc
        # objective: effort (squared torques), smoothness of the joint motion
        f = h * ca.sum2(ca.sum1(ca.diag(p["w_tau"]) @ tau**2))
        f += p["w_smooth"] * h * ca.sum2(ca.sum1(acc[6:, :]**2) @ sp(np.kron(eye, A[-1, :][:, None])))
        pt = ca.vertcat(p["theta"], T, p["target"], p["target_vel"], p["normal"], p["speed"], p["pose_q"],
                        p["pose_quat"], p["seg"], p["contact_radius"])
        yT = terminal_fn(ca.vertcat(q[:, N], v[:, N], xs[N]["s"]), pt)
        # rows: (name, stage, expression); stage N holds the terminal rows
        rows = []
        for k in range(N):
            cols = slice(k * d, (k + 1) * d)
            rows.append(("gap", k, ca.vertcat(Xs[k + 1] - ca.vertcat(q_next[:, k], v_next[:, k], xs[k]["s"]))))
            rows.append(("dynamics", k, ca.vec(res[:, cols])))
            rows.append(("kinematics", k, ca.vec(kin[:, cols])))
            if Ra:
                rows.append(("joint_angle", k, ca.vec(Qa[:, k * Ra:(k + 1) * Ra])))
            rows.append(("joint_rate", k, ca.vec(Vr[:, k * Rr:(k + 1) * Rr])))
            if self.col is not None and k >= 1:
                rows.append(("clearance", k, D[:, k - 1]))
        rows.append(("contact_position", N, yT[0:3]))
        rows.append(("contact_velocity", N, yT[3:6]))
        rows.append(("pose_joint", N, yT[6:6 + n]))
        rows.append(("pose_attitude", N, yT[6 + n:9 + n]))
        if self.col is not None:
            rows.append(("clearance", N, D[:, N - 1]))
        if self.lv:
            rows, f = self._soften(rows, f, X, E["lv"], p, q, v, tau)
        self.rows = []
        off, g = 0, []
        for name, k, e in rows:
            self.rows.append((name, k, slice(off, off + e.shape[0])))
            off += e.shape[0]
            g.append(e)
        self.ng = off
        gflat = ca.vertcat(*g)
        y = Fm(Zs, p["theta"])
        self._graph = {"X": X, "P": P, "Z": Zs, "Y": Y, "y": y, "f": f, "g": gflat, "theta": p["theta"],
                       "stage_fn": stage_fn, "Dc": None}
        syms, vals = [Y], [y]
        if self.col is not None and not self.collision_curvature:
            self._graph.update(Dc=Dc, D=D_expr)
            syms, vals = [Y, Dc], [y, D_expr]
        f_x, g_x = ca.substitute([f, gflat], syms, vals)
        return {"x": X, "p": P, "f": f_x, "g": g_x}

    def hessian_function(self, stage_hess: ca.Function) -> ca.Function:
        """Hessian of the Lagrangian with the stage part from the kernel's own Hessian (one call per
        stage): with z(X) the linear map to the stage inputs and mu = dL/dY (Y enters linearly),
        H = Jz' blockdiag(H_j(mu_j)) Jz + d2/dX2 of the rest (CasADi's AD). Ipopt only (``hess_lag``)."""
        gr = self._graph
        X, P, Z, Y = gr["X"], gr["P"], gr["Z"], gr["Y"]
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.ng)
        rest = lam_f * gr["f"] + ca.dot(lam_g, gr["g"])
        mu = ca.reshape(ca.gradient(rest, Y), Y.shape[0], Y.shape[1])
        if ca.depends_on(mu, ca.vertcat(X, ca.vec(Y))):   # a dependency test: cheap at any N
            raise SpatialApproachError("the stage outputs must enter the NLP rows linearly")
        nz = Z.shape[0]
        Hm = stage_hess.map(self.N * self.d, [False, True, False], [False], {})(Z, gr["theta"], mu)
        D = ca.diagcat(*ca.horzsplit(Hm, nz))
        Jz = ca.jacobian(ca.vec(Z), X)
        H = ca.mtimes([Jz.T, D, Jz]) + ca.hessian(rest, X)[0]
        H = ca.substitute(ca.triu(H), Y, gr["y"])
        if gr["Dc"] is not None and ca.depends_on(H, ca.vec(gr["Dc"])):
            raise SpatialApproachError("the clearance rows must enter the NLP linearly in the distances")
        return ca.Function("nlp_hess_l", [X, P, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"],
                           ["triu_hess_gamma_x_x"])

    def jacobian_function(self, stage_jac: ca.Function) -> ca.Function:
        """Constraint Jacobian: dg/dX|_Y + dg/dY blockdiag(dy_j/dz) Jz (one kernel Jacobian per stage)."""
        gr = self._graph
        X, P, Z, Y = gr["X"], gr["P"], gr["Z"], gr["Y"]
        nz = Z.shape[0]
        ny = gr["Y"].shape[0]
        Jm = stage_jac.map(self.N * self.d, [False, True, True], [False, True], {})(Z, gr["theta"], ca.DM.zeros(ny, 1))[0]
        Jy = ca.diagcat(*ca.horzsplit(Jm, nz)) @ ca.jacobian(ca.vec(Z), X)
        J = ca.jacobian(gr["g"], X) + ca.jacobian(gr["g"], ca.vec(Y)) @ Jy
        syms, vals = [Y], [gr["y"]]
        if gr["Dc"] is not None:   # the distances' Jacobian (the collision kernel's, per node)
            Dc = ca.vec(gr["Dc"])
            J = J + ca.jacobian(gr["g"], Dc) @ ca.jacobian(ca.vec(gr["D"]), X)
            syms, vals = [Y, gr["Dc"]], [gr["y"], gr["D"]]
        g, J = ca.substitute([gr["g"], J], syms, vals)
        return ca.Function("nlp_jac_g", [X, P], [g, J], ["x", "p"], ["g", "jac_g_x"])

    def _soften(self, rows, f, X, e, p, q, v, tau):
        """Least violation: the box bounds of torques, joint angles and rates become rows, and every
        limit or terminal row gets its group's slack on both sides (objective: the scaled slacks)."""
        r = self.robot
        gi = {g: i for i, g in enumerate(self.groups)}
        out = []
        for name, k, ex in rows:
            if name in ("gap", "dynamics", "kinematics"):
                out.append((name, k, ex))
                continue
            out.append((name + "_hi", k, ex - self._slack(name, e, gi, ex.shape[0])))
            out.append((name + "_lo", k, ex + self._slack(name, e, gi, ex.shape[0])))
        acts = [i for i, a in enumerate(r.actuators) if math.isfinite(a.limit)]
        if acts:
            st = ca.vertcat(*[e[gi[f"torque:{r.actuators[i].name}"]] for i in acts])
            for k in range(self.N):
                tk = ca.vertcat(*[tau[i, k] for i in acts])
                out.append(("torque_hi", k, tk - st))
                out.append(("torque_lo", k, tk + st))
        for k in range(1, self.N + 1):
            sq = ca.vertcat(*[e[gi[f"joint_angle:{j}"]] for j in r.joint_names])
            out.append(("node_angle_hi", k, q[7:, k] - sq))
            out.append(("node_angle_lo", k, q[7:, k] + sq))
            rl = [i for i, l in enumerate(r.links) if math.isfinite(l.rate_limit)]
            if rl:
                sr = ca.vertcat(*[e[gi[f"joint_rate:{r.joint_names[i]}"]] for i in rl])
                vv = ca.vertcat(*[v[6 + i, k] for i in rl])
                out.append(("node_rate_hi", k, vv - sr))
                out.append(("node_rate_lo", k, vv + sr))
        f = ca.dot(e, 1.0 / p["lv_scale"]) + 1e-6 * f
        return out, f

    def _slack(self, name, e, gi, size):
        r = self.robot
        if name == "joint_angle":
            per = ca.vertcat(*[e[gi[f"joint_angle:{j}"]] for j in r.joint_names])
            return ca.repmat(per, size // self.n, 1)
        if name == "joint_rate":
            per = ca.vertcat(*[e[gi[f"joint_rate:{j}"]] if f"joint_rate:{j}" in gi else 0 for j in r.joint_names])
            return ca.repmat(per, size // self.n, 1)
        if name == "pose_joint":
            return ca.vertcat(*[e[gi[f"pose:{j}"]] for j in r.joint_names])
        if name == "pose_attitude":
            return ca.repmat(e[gi["pose:attitude"]], 3, 1)
        return ca.repmat(e[gi[name]], size, 1)

    # ---------------------------------------------------------------- numbers
    def parameters(self, problem: SpatialApproachProblem) -> np.ndarray:
        r, tg = problem.robot, problem.target
        lims = np.array([a.limit for a in r.actuators])
        seg = r.links[-1].contact_segment
        vals = {"theta": r.parameter_values(), "T": problem.final_time, "target": tg.point, "target_vel": tg.velocity,
                "normal": tg.normal, "speed": tg.approach_speed, "pose_q": problem.pose[7:],
                "pose_quat": problem.pose[3:7], "w_tau": np.full(len(lims), problem.effort_weight),
                "w_smooth": problem.smooth_weight, "seg": list(seg[0]) + list(seg[1]),
                "contact_radius": r.links[-1].contact_radius}
        if self.col is not None:
            vals["geometry"] = self.col.parameter_values(r, problem)
        if self.lv:
            vals["lv_scale"] = self.lv_scales(problem)
        out = []
        for k, nn in self.p_parts.items():
            a = np.asarray(vals[k], float).ravel()
            if a.size != nn:
                raise SpatialApproachError(f"parameter block {k} needs {nn} values, got {a.size}")
            out.append(a)
        return np.concatenate(out)

    def lv_scales(self, problem) -> np.ndarray:
        r = problem.robot
        out = []
        for g in self.groups:
            kind, _, name = g.partition(":")
            if kind == "torque":
                out.append(next(a.limit for a in r.actuators if a.name == name))
            elif kind == "joint_rate":
                out.append(r.links[r.joint_index(name)].rate_limit)
            elif kind in ("joint_angle", "pose"):
                out.append(math.radians(1.0))
            elif kind == "contact_position":
                out.append(1e-2)
            elif kind == "contact_velocity":
                out.append(problem.target.approach_speed)
            else:
                out.append(1e-2)
        return np.array(out, float)

    def bounds(self, problem: SpatialApproachProblem, margins: dict | None = None):
        """lbx, ubx, lbg, ubg. ``margins``: ``joint_angle:<joint>`` (rad held inside the angle limits)
        and ``joint_rate:<joint>`` (fraction of the rate limit held free, instead of RATE_MARGIN),
        ``clearance`` (m kept at the nodes beyond the problem's clearance)."""
        r, N, d, nq, nv = problem.robot, self.N, self.d, self.nq, self.nv
        margins = margins or {}
        inf = np.inf
        L = float(np.linalg.norm(np.subtract(*r.links[-1].contact_segment[::-1])))
        shrink = np.array([margins.get(f"joint_angle:{j}", 0.0) for j in r.joint_names])
        qlo = np.array([l.q_min for l in r.links]) + shrink
        qhi = np.array([l.q_max for l in r.links]) - shrink
        rate = np.array([l.rate_limit * (1.0 - margins.get(f"joint_rate:{j}", RATE_MARGIN))
                         for j, l in zip(r.joint_names, r.links)])
        tl = np.array([a.limit for a in r.actuators])
        lq, uq = np.full((nq, N + 1), -inf), np.full((nq, N + 1), inf)
        lv_, uv_ = np.full((nv, N + 1), -inf), np.full((nv, N + 1), inf)
        lq[:, 0] = uq[:, 0] = problem.q0
        lv_[:, 0] = uv_[:, 0] = problem.v0
        if not self.lv:
            lq[7:, 1:], uq[7:, 1:] = qlo[:, None], qhi[:, None]
            lv_[6:, 1:], uv_[6:, 1:] = -rate[:, None], rate[:, None]
            lt, ut = np.tile(-tl[:, None], (1, N)), np.tile(tl[:, None], (1, N))
        else:
            lt, ut = np.full((self.na, N), -inf), np.full((self.na, N), inf)
        # quaternion components and stage base poses are unbounded (they are tied by the kinematics)
        xs_l = {"q": lq, "v": lv_, "s": np.zeros((1, N + 1))}
        xs_u = {"q": uq, "v": uv_, "s": np.full((1, N + 1), L)}
        us_l = {"a": np.full((nv * d, N), -inf), "qb": np.full((7 * d, N), -inf), "tau": lt}
        us_u = {"a": np.full((nv * d, N), inf), "qb": np.full((7 * d, N), inf), "tau": ut}
        lbx = self.layout.pack(xs_l, us_l, {"lv": 0.0})
        ubx = self.layout.pack(xs_u, us_u, {"lv": inf})
        tol = problem.pose_tolerance
        att = math.sin(0.5 * tol)
        clr = self.col.clearance + margins.get("clearance", 0.0) if self.col is not None else 0.0
        lbg, ubg = np.zeros(self.ng), np.zeros(self.ng)
        for name, k, sl in self.rows:
            base, _, side = name.rpartition("_") if name.endswith(("_hi", "_lo")) else (name, "", "")
            size = sl.stop - sl.start
            if base in ("gap", "dynamics", "kinematics", "contact_position", "contact_velocity"):
                lo, hi = np.zeros(size), np.zeros(size)
            elif base == "joint_angle":
                reps = size // self.n
                lo, hi = np.tile(qlo, reps), np.tile(qhi, reps)
            elif base == "joint_rate":
                reps = size // self.n
                lo, hi = np.tile(-rate, reps), np.tile(rate, reps)
            elif base == "pose_joint":
                lo, hi = np.full(size, -tol), np.full(size, tol)
            elif base == "pose_attitude":
                lo, hi = np.full(size, -att), np.full(size, att)
            elif base == "clearance":
                lo, hi = np.full(size, clr), np.full(size, inf)
                tk = k * problem.final_time / N
                lo[self.col.exempt_mask(r, [tk], problem)[:, 0]] = -inf
            elif base == "torque":
                a = [x.limit for x in r.actuators if math.isfinite(x.limit)]
                lo, hi = -np.array(a), np.array(a)
            elif base == "node_angle":
                lo, hi = qlo, qhi
            elif base == "node_rate":
                rr = np.array([x for x in rate if math.isfinite(x)])
                lo, hi = -rr, rr
            else:
                raise SpatialApproachError(f"no bounds for row group {name}")
            if side == "hi":
                lo = np.full(size, -inf)
            elif side == "lo":
                hi = np.full(size, inf)
            lbg[sl], ubg[sl] = lo, hi
        return lbx, ubx, lbg, ubg

    def equality(self, lbg, ubg) -> list[bool]:
        return [bool(a == b) for a, b in zip(lbg, ubg)]


# ---------------------------------------------------------------------- warm start
def initial_guess(problem: SpatialApproachProblem, form: Formulation) -> np.ndarray:
    """Joint angles by a cubic from the initial state to the pose (rest at T), the base attitude by
    slerp to the pose's, the base position so that the system CM drifts with the initial linear
    momentum; velocities, stage accelerations and the base stage poses from those curves; torques
    by inverse dynamics (clipped at their limits); s at the middle of the contact segment."""
    robot = problem.robot
    N, d, c = form.N, form.d, form.c
    T = problem.final_time
    mb = numeric_multibody(robot)
    q0, v0, qf = (np.asarray(a, float) for a in (problem.q0, problem.v0, problem.pose))
    theta = robot.parameter_values()
    p0 = np.array(mb.momentum(q0, v0, theta)[0]).ravel()
    c0 = np.array(mb.system_cm(q0, theta)).ravel()
    m = robot.total_mass
    qa, qb_ = q0[3:7], qf[3:7].copy()
    if np.dot(qa, qb_) < 0:
        qb_ = -qb_

    def q_at(t):
        u = np.clip(np.atleast_1d(t) / T, 0.0, 1.0)
        h00, h10, h01 = 2 * u**3 - 3 * u**2 + 1, (u**3 - 2 * u**2 + u) * T, -2 * u**3 + 3 * u**2
        qj = h00[None] * q0[7:, None] + h10[None] * v0[6:, None] + h01[None] * qf[7:, None]
        quat = (1 - h01)[None] * qa[:, None] + h01[None] * qb_[:, None]
        quat /= np.linalg.norm(quat, axis=0, keepdims=True)
        Q = np.vstack([np.zeros((3, u.size)), quat, qj])
        off = np.array(mb.system_cm.map(u.size)(Q, theta))
        Q[0:3] = c0[:, None] + p0[:, None] / m * np.atleast_1d(t)[None] - off
        return Q

    def v_of(Q, Qd):  # body-axes base velocities from dq/dt
        V = np.zeros((robot.nv, Q.shape[1]))
        for i in range(Q.shape[1]):
            x, y, z, w = Q[3:7, i]
            R = _rot(Q[3:7, i])
            V[0:3, i] = R.T @ Qd[0:3, i]
            dq = Qd[3:7, i]
            # omega_body = 2 conj(q) (x) dq
            V[3:6, i] = 2 * np.array([w * dq[0] - x * dq[3] - y * dq[2] + z * dq[1],
                                      w * dq[1] - y * dq[3] - z * dq[0] + x * dq[2],
                                      w * dq[2] - z * dq[3] - x * dq[1] + y * dq[0]])
            V[6:, i] = Qd[7:, i]
        return V

    tk = np.linspace(0.0, T, N + 1)
    ts = (tk[:-1, None] + c[None, :] * (T / N)).ravel()
    eps = 1e-5 * T
    def qv(t):
        Q = q_at(t)
        V = v_of(Q, (q_at(t + eps) - q_at(t - eps)) / (2 * eps))
        return Q, V
    Qk, Vk = qv(tk)
    Vk[:, 0] = v0
    Qs, Vs = qv(ts)
    acc = (qv(ts + eps)[1] - qv(ts - eps)[1]) / (2 * eps)
    w0 = np.zeros((6, robot.n + 1))
    Qf = np.array(mb.inverse_dynamics.map(ts.size)(Qs, Vs, acc, np.tile(w0, (1, ts.size)), theta))
    act = [a.index for a in robot.actuators]
    tau = Qf[act, :].reshape(len(act), N, d).mean(axis=2)
    tl = np.array([a.limit for a in robot.actuators])[:, None]
    tau = np.clip(tau, -tl, tl)
    L = float(np.linalg.norm(np.subtract(*robot.links[-1].contact_segment[::-1])))
    xs = {"q": Qk, "v": Vk, "s": np.full((1, N + 1), 0.5 * L)}
    us = {"a": np.vstack([acc[:, j::d] for j in range(d)]),
          "qb": np.vstack([Qs[0:7, j::d] for j in range(d)]), "tau": tau}
    return form.layout.pack(xs, us)


def _rot(quat):
    x, y, z, w = quat
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def numeric_multibody(robot) -> SpatialMultibody:
    """The parametric multibody of ``robot``'s structure (its Functions take ``theta`` last)."""
    return parametric(robot)


# ---------------------------------------------------------------------- the solver
_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def _solved(solver: ca.Function) -> bool:
    st = solver.stats()
    if "return_status" in st and st["return_status"] in _OK:
        return True
    return bool(st.get("success", False))


class SpatialApproachResult(OptimizeResult):
    """Result of the spatial approach (scipy OptimizeResult: attribute access to the keys).

    Keys: success, status (:class:`planner.vocabulary.Status`), message, solver (ipopt | fatrop),
    solver_status, iterations, timings (``<stage>_s``), trajectory (:class:`planner.series.TimeSeries`
    at the nodes; tau piecewise constant, the last row repeating the last interval), t (N+1, s),
    q (nq x N+1), v (nv x N+1), tau (na x N), contact_s_m, contact_point_m, target_point_m (at T),
    contact_velocity_m_s (relative to the target), base_position_offset_m (base position at T minus
    the pose's), quaternion_norm_error (largest ||q_k| - 1| over the nodes), objective, violations
    (least-violation groups when infeasible), clearance (:mod:`planner.collision` report or None),
    verification (:class:`planner.spatial_resim.SpatialResimResult` or None), misses (what the
    re-simulation contradicts), x (the decision vector).
    """

    def to_dict(self) -> dict:
        out = {"status": Status(self.status).value, "message": self.message, "solver": self.solver,
               "iterations": int(self.iterations), "final_time_s": float(self.t[-1]),
               "contact_s_m": float(self.contact_s_m), "contact_point_m": list(map(float, self.contact_point_m)),
               "timings": {k: float(v) for k, v in self.timings.items()}}
        if self.get("clearance"):
            out["clearance"] = self.clearance
        if self.get("violations"):
            out["violations"] = self.violations
        return out


class SpatialApproachSolver:
    """The built NLP of one structure with its solver(s); :meth:`solve` takes any numbers."""

    def __init__(self, problem: SpatialApproachProblem, *, compile: bool = False, dynamics: str = "implicit"):
        t0 = time.perf_counter()
        self.problem0, self.compile, self.dynamics = problem, compile, dynamics
        self.form = Formulation(problem, dynamics=dynamics)
        kernels = self._kernels(self.form) if compile else self._interpreted(self.form)
        self.kernels = kernels
        self.nlp = self.form.nlp(kernels.get("stage"), kernels.get("terminal"), kernels.get("collision"))
        #: Ipopt takes the constraint Jacobian and the Lagrangian Hessian assembled from the stage
        #: kernel's own derivatives (one call per stage); Fatrop differentiates the NLP itself.
        self.ipopt_derivatives = {"jac_g": self.form.jacobian_function(kernels["stage_jac"]),
                                  "hess_lag": self.form.hessian_function(kernels["stage_hess"])}
        self._solvers: dict = {}
        self._lv = None
        self.build_info = {"build_s": time.perf_counter() - t0, "compiled": bool(compile),
                           "kernels": kernels.get("info")}

    # kernels compiled to C with the derivative functions CasADi's AD asks for (planner.kernels)
    def _kernels(self, form: Formulation) -> dict:
        from .kernels import FLAGS, load_kernels, source_digest  # noqa: PLC0415

        builds = {"spatial_approach_stage": form.stage_function, "spatial_approach_terminal": form.terminal_function}
        if form.col is not None:
            # the distances in two kernels (pairs before and after split_point), compiled in parallel:
            # the single one took the longest to compile, on one core
            cut = form.col.split_point()
            col_names = ["spatial_collision_a", "spatial_collision_b"] if 0 < cut < form.col.size else ["spatial_collision"]
            parts = dict(zip(col_names, (slice(0, cut), slice(cut, None)))) if len(col_names) == 2 else {}
            for nm in col_names:
                builds[nm] = (lambda nm=nm: form.col.function(form.robot, parts.get(nm), nm))
        funcs: dict = {}

        def build(name):
            base_name = name
            for pre in ("jac_adj1_", "adj1_", "jac_", "hvp_", "hess_"):
                if name.startswith(pre):
                    base_name = name[len(pre):]
                    break
            if base_name not in funcs:
                funcs[base_name] = derivative_kernels(builds[base_name](), hessian=HESSIAN[base_name])
            pre = name[:len(name) - len(base_name)]
            return funcs[base_name][pre]

        # a derivative is looked up in the library of the Function it differentiates: one unit per
        # kernel; the collision kernel has its own key (the dynamics do not depend on the pairs)
        def unit(k):
            return ((k, f"jac_{k}", f"adj1_{k}", f"jac_adj1_{k}", f"hess_{k}"),
                    STAGE_FLAGS if k == "spatial_approach_stage" else FLAGS)

        digest = _module_digest()
        key = source_digest("spatial_approach", form.robot.structure_key(), form.dynamics, digest)
        kern, info = load_kernels([unit("spatial_approach_stage"), unit("spatial_approach_terminal")], build,
                                  "sappr", key)
        if form.col is not None:
            ck, cinfo = load_kernels([unit(nm) for nm in col_names], build, "sappr_col",
                                     source_digest("spatial_collision", form.robot.structure_key(),
                                                   form.col.structure_key(), digest))
            kern.update(ck)
            info = dict(info, compiled=info["compiled"] + cinfo["compiled"], cached=info["cached"] and cinfo["cached"],
                        compile=info["compile"] + cinfo["compile"], generate=info["generate"] + cinfo["generate"],
                        libraries=info["libraries"] + cinfo["libraries"],
                        bytes={**info["bytes"], **{f"collision_{i}": b for i, b in cinfo["bytes"].items()}})
        out = {"stage": kern["spatial_approach_stage"], "stage_jac": kern["jac_spatial_approach_stage"],
               "stage_hess": kern["hess_spatial_approach_stage"], "terminal": kern["spatial_approach_terminal"],
               "info": info}
        if form.col is not None:
            ks = [kern[nm] for nm in col_names]
            z, p = ca.MX.sym("z", ks[0].sparsity_in(0)), ca.MX.sym("p", ks[0].sparsity_in(1))
            out["collision"] = ks[0] if len(ks) == 1 else ca.Function(
                "spatial_collision", [z, p], [ca.vertcat(*[k(z, p) for k in ks])], ["z", "p"], ["d"])
        return out

    @staticmethod
    def _interpreted(form: Formulation) -> dict:
        d = derivative_kernels(form.stage_function())
        return {"stage": d[""], "stage_jac": d["jac_"], "stage_hess": d["hess_"], "info": None}

    def solver(self, name: str, lbg, ubg, *, warm: bool = False) -> ca.Function:
        """The NLP solver ``name`` (built once per name); ``warm``: Ipopt started from a previous
        primal-dual solution (:data:`IPOPT_WARM_OPTIONS`)."""
        key = f"{name}-warm" if warm and name == "ipopt" else name
        if key not in self._solvers:
            t0 = time.perf_counter()
            if name == "ipopt":
                o = dict(IPOPT_OPTIONS, **(IPOPT_WARM_OPTIONS if key != name else {}))
                o.update({"ipopt.tol": self.problem0.tol, "ipopt.max_iter": self.problem0.max_iter})
                o.update(self.ipopt_derivatives)
                o["calc_lam_p"] = False
                s = ca.nlpsol("spatial_approach", "ipopt", self.nlp, o)
            else:
                o = dict(FATROP_OPTIONS, structure_detection="auto", equality=self.form.equality(lbg, ubg))
                o["fatrop.tol"] = self.problem0.tol
                o["fatrop.max_iter"] = self.problem0.max_iter
                s = ca.nlpsol("spatial_approach", "fatrop", self.nlp, o)
            self._solvers[key] = s
            self.build_info[f"{key}_build_s"] = time.perf_counter() - t0
        return self._solvers[key]

    def solve(self, problem: SpatialApproachProblem, *, solver: str | None = None, x0=None,
              least_violation: bool = True, margins: dict | None = None,
              warm: SpatialApproachResult | None = None) -> SpatialApproachResult:
        """Solve ``problem`` (same structure as the built one) from the initial guess, or ``x0``, or
        (Ipopt) from the primal-dual solution of the result ``warm`` of the same structure."""
        t0 = time.perf_counter()
        if structure_key(problem) != structure_key(self.problem0):
            raise SpatialApproachError("this solver was built for another structure (robot structure, N, d, collision pairs)")
        name = solver or problem.solver
        form = self.form
        pv = form.parameters(problem)
        lbx, ubx, lbg, ubg = form.bounds(problem, margins)
        use_warm = warm is not None and name == "ipopt" and warm.get("lam_g") is not None
        S = self.solver(name, lbg, ubg, warm=use_warm)
        if use_warm:
            x0 = warm.x
        guess = initial_guess(problem, form) if x0 is None else np.asarray(x0, float)
        guess = np.clip(guess, lbx, ubx)
        duals = {"lam_x0": warm.lam_x, "lam_g0": warm.lam_g} if use_warm else {}
        tg = time.perf_counter()
        sol = S(x0=guess, p=pv, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **duals)
        t_solve = time.perf_counter() - tg
        st = S.stats()
        x = np.array(sol["x"]).ravel()
        ok = _solved(S)
        res = self._result(problem, x, pv)
        res.update(solver=name, solver_status=str(st.get("return_status", st.get("success"))),
                   iterations=int(st.get("iter_count", -1)), objective=float(sol["f"]), x=x,
                   lam_x=np.array(sol["lam_x"]).ravel(), lam_g=np.array(sol["lam_g"]).ravel(), warm_start=use_warm,
                   timings={"solve_s": t_solve, "guess_s": tg - t0})
        gvals = np.array(sol["g"]).ravel()
        viol = float(np.max(np.concatenate([lbg - gvals, gvals - ubg, [0.0]])))
        res.constraint_violation = viol
        if ok and viol < 1e-6:
            res.update(success=True, status=Status.SUCCESS, message=f"approach planned ({name}, {res.iterations} iterations)")
        else:
            res.update(success=False, status=Status.FAILED,
                       message=f"approach not solved ({name}: {res.solver_status}, constraint violation {viol:.3g})")
            if least_violation:
                self._explain(problem, res, guess)
        res.timings["total_s"] = time.perf_counter() - t0
        return res

    def _explain(self, problem, res, guess):
        """Least-violation re-solve (Ipopt): which group has to give, and by how much."""
        t0 = time.perf_counter()
        if self._lv is None:
            f = Formulation(self.problem0, lv=True, dynamics=self.dynamics)
            k = self.kernels
            nlp = f.nlp(k.get("stage"), k.get("terminal"), k.get("collision"))
            o = dict(IPOPT_OPTIONS, **{"ipopt.max_iter": 3000, "ipopt.tol": 1e-8})
            o.update(jac_g=f.jacobian_function(k["stage_jac"]), hess_lag=f.hessian_function(k["stage_hess"]),
                     calc_lam_p=False)
            self._lv = (f, ca.nlpsol("spatial_approach_lv", "ipopt", nlp, o))
        f, S = self._lv
        xs, us, _ = self.form.layout.unpack(guess)
        x0 = f.layout.pack(xs, us, {"lv": 1.0})
        lbx, ubx, lbg, ubg = f.bounds(problem)
        sol = S(x0=np.clip(x0, lbx, ubx), p=f.parameters(problem), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        _, _, ex = f.layout.unpack(np.array(sol["x"]).ravel())
        scales = f.lv_scales(problem)
        viol = []
        for g, e, sc in zip(f.groups, ex["lv"], scales):
            if e > 1e-6 * sc:
                viol.append({"constraint": g, "amount": float(e), "unit": _unit(g), "relative": float(e / sc)})
        viol.sort(key=lambda r: -r["relative"])
        res.violations = viol
        res.timings["least_violation_s"] = time.perf_counter() - t0
        if viol:
            res.update(status=Status.INFEASIBLE,
                       message="approach infeasible: " + "; ".join(describe_violation(v) for v in viol)
                       + f" (least-violation solve, Ipopt {S.stats()['return_status']}; the exact problem stopped with "
                       f"{res.solver_status})")
        else:
            res.message += ("; a least-violation solve needs no constraint to give: retry with another horizon or "
                            "warm start")

    def _result(self, problem, x, pv) -> SpatialApproachResult:
        form, robot = self.form, problem.robot
        xs, us, _ = form.layout.unpack(x)
        N = form.N
        T = problem.final_time
        t = np.linspace(0.0, T, N + 1)
        q, v, tau = xs["q"], xs["v"], us["tau"]
        s = float(xs["s"][0, -1])
        cp = _contact_fn(form)
        seg = robot.links[-1].contact_segment
        r_c, v_c = cp(q[:, -1], v[:, -1], s, problem.target.normal, list(seg[0]) + list(seg[1]),
                      robot.links[-1].contact_radius, robot.parameter_values())
        r_c, v_c = np.array(r_c).ravel(), np.array(v_c).ravel()
        tau_rows = np.hstack([tau, tau[:, -1:]]).T
        series = TimeSeries.of(robot, t, q.T, v.T, tau_rows)
        out = SpatialApproachResult(
            t=t, q=q, v=v, tau=tau, trajectory=series, contact_s_m=s, contact_point_m=r_c,
            target_point_m=problem.target.point_at(T), contact_velocity_m_s=v_c - np.asarray(problem.target.velocity),
            base_position_offset_m=q[0:3, -1] - np.asarray(problem.pose[0:3]),
            quaternion_norm_error=float(np.max(np.abs(np.linalg.norm(q[3:7], axis=0) - 1.0))),
            violations=[], clearance=None, verification=None, misses=[])
        if form.col is not None:
            out.clearance = form.col.report(robot, t, q, problem)
        return out


def derivative_kernels(f: ca.Function, chunk: int = 4, hessian: str = "direct") -> dict[str, ca.Function]:
    """``f(z, p)`` with the derivative Functions CasADi's AD looks up in a compiled library by name
    (``jac_<f>``, ``adj1_<f>``, ``jac_adj1_<f>``): first and second derivatives in z only.

    The second input p (the robot's numbers, the target, the geometry) is a parameter of every NLP
    built on f, never a decision variable, so its derivative blocks are declared structurally zero:
    CasADi's own ``f.reverse(1).jacobian()`` would differentiate through the 149 robot parameters
    as well (a code several times larger, compiled for nothing). Parametric sensitivities of the
    NLP are therefore not available (nothing asks for them).

    ``hessian``: ``direct``, the SX Hessian of lam' f in z (one straight-line kernel sharing the
    forward and reverse sweeps over all directions, with the exact sparsity: the stage kernel's
    Hessian has 335 non-zeros in its upper triangle where the column-wise product keeps 24 dense
    columns); ``hvp``, Hessian-vector products in ``chunk`` directions mapped over the non-zero
    columns (a code of a size independent of the number of columns: for kernels whose direct
    Hessian is too long to compile); ``none``, a structurally zero second derivative, for a kernel
    whose curvature the NLP leaves out of its Hessian (the collision distances: COLLISION_CURVATURE;
    Fatrop, which differentiates the NLP itself through the compiled libraries, then omits it as
    well; interpreted, compile=False, it differentiates the distances exactly).
    """
    name = f.name()
    z, par = ca.SX.sym(f.name_in(0), f.sparsity_in(0)), ca.SX.sym(f.name_in(1), f.sparsity_in(1))
    y = f(z, par)
    ny, nz, npar = y.shape[0], z.shape[0], par.shape[0]
    out = ca.SX.sym("out_" + f.name_out(0), ny)
    adj = ca.SX.sym("adj_" + f.name_out(0), ny)
    J = ca.jacobian(y, z)
    Z = lambda r, c: ca.SX(r, c)  # noqa: E731 - a structurally zero block
    jac = ca.Function("jac_" + name, [z, par, out], [J, Z(ny, npar)], f.jacobian().name_in(), f.jacobian().name_out(),
                      {"cse": True})
    g = ca.jtimes(y, z, adj, True)   # one reverse sweep: 56 000 instructions for the collision kernel, 195 000 as J' adj
    rev = f.reverse(1)
    # reverse-mode outputs must have the inputs' (dense) sparsity; the zeros are explicit there
    adj1 = ca.Function("adj1_" + name, [z, par, out, adj], [ca.densify(g), ca.densify(Z(npar, 1))], rev.name_in(),
                       rev.name_out(), {"cse": True})
    zm, pm, om, am = ca.MX.sym("z", nz), ca.MX.sym("p", npar), ca.MX.sym("out", ny), ca.MX.sym("adj", ny)
    out_k = {"": f, "jac_": jac, "adj1_": adj1}
    if hessian == "direct":
        lam = ca.SX.sym("lam", ny)
        Hs = ca.hessian(ca.dot(lam, y), z)[0]
        hess = ca.Function("hess_" + name, [z, par, lam], [Hs], [f.name_in(0), f.name_in(1), "lam"], ["hess"],
                           {"cse": True})
        Hm = hess(zm, pm, am)
    elif hessian in ("hvp", "none"):
        if hessian == "hvp":
            hvp, cols = hvp_kernel(f, chunk)
            out_k["hvp_"] = hvp
            Hm = hessian_from_hvp(hvp, cols, zm, pm, am)
        else:
            Hm = ca.MX(nz, nz)
        hess = ca.Function("hess_" + name, [zm, pm, am], [Hm], [f.name_in(0), f.name_in(1), "lam"], ["hess"])
    else:
        raise SpatialApproachError(f"derivative_kernels: hessian must be direct, hvp or none, got {hessian!r}")
    # jac_adj1 as an MX Function over the Hessian kernel and the Jacobian kernel (short C functions)
    o1, o2 = ca.MX.sym("out_adj_z", nz), ca.MX.sym("out_adj_p", npar)
    Jm = jac(zm, pm, om)[0]
    M0 = lambda r, c: ca.MX(r, c)  # noqa: E731
    jrev = rev.jacobian()
    jac_adj1 = ca.Function("jac_adj1_" + name, [zm, pm, om, am, o1, o2],
                           [Hm, M0(nz, npar), M0(nz, ny), Jm.T, M0(npar, nz), M0(npar, npar), M0(npar, ny),
                            M0(npar, ny)], jrev.name_in(), jrev.name_out())
    out_k.update(jac_adj1_=jac_adj1, hess_=hess)
    return out_k


def hvp_kernel(f: ca.Function, chunk: int = 4) -> tuple[ca.Function, list[int]]:
    """SX kernel (z, p, lam, D) -> H D, the Hessian of lam' f(z, p) in z times ``chunk`` directions,
    and the columns of H that are not structurally zero (the inputs f is nonlinear in)."""
    z, par, lam = ca.SX.sym("z", f.nnz_in(0)), ca.SX.sym("p", f.nnz_in(1)), ca.SX.sym("lam", f.nnz_out(0))
    g = ca.gradient(ca.dot(lam, f(z, par)), z)
    sp = ca.jacobian_sparsity(g, z)
    nz_ = z.shape[0]
    rows = [set(sp.row()[sp.colind()[j]:sp.colind()[j + 1]]) for j in range(nz_)]
    cols = [j for j in range(nz_) if rows[j]]
    # A column j whose diagonal entry is structurally zero and whose other entries all lie in computed
    # columns is their transpose (H is symmetric): e.g. the stage accelerations, which the RNEA
    # residual is linear in (only their cross terms with the joint angles are non-zero).
    for j in sorted(cols, key=lambda j: len(rows[j])):
        if j not in rows[j] and all(i in cols and i != j for i in rows[j]):
            if all(j not in rows[i] or i in cols for i in rows[j]):
                cols.remove(j)
    Dm = ca.SX.sym("D", z.shape[0], chunk)
    return ca.Function("hvp_" + f.name(), [z, par, lam, Dm], [ca.jtimes(g, z, Dm)], ["z", "p", "lam", "D"], ["HD"],
                       {"cse": True}), cols


def hessian_from_hvp(hvp: ca.Function, cols: list[int], z, par, lam):
    """The Hessian (nz x nz, MX) from the Hessian-vector kernel mapped over the non-zero columns."""
    nz, chunk = hvp.size1_in(0), hvp.size2_in(3)
    ncol = len(cols) + (-len(cols) % chunk)
    E = np.zeros((nz, ncol))
    for i, j in enumerate(cols):
        E[j, i] = 1.0
    HD = hvp.map(ncol // chunk)(z, par, lam, ca.DM(E))
    place = np.zeros((ncol, nz))
    for i, j in enumerate(cols):
        place[i, j] = 1.0
    H = HD @ ca.sparsify(ca.DM(place))
    skipped = np.ones(nz)
    skipped[cols] = 0.0
    # the skipped columns from the computed rows: H[cols, j] = H[j, cols]'
    Sel = ca.sparsify(ca.DM(np.diag(skipped)))
    return H + (Sel @ H).T


def _contact_fn(form: Formulation) -> ca.Function:
    return STORE.get("spatial_contact_point", form.robot.structure_key(), form.contact_point_function)


def _module_digest() -> str:
    import hashlib  # noqa: PLC0415
    from pathlib import Path  # noqa: PLC0415

    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for f in ("spatial_approach.py", "collision.py"):
        p = here / f
        if p.exists():
            h.update(p.read_bytes())
    for p in sorted((here.parent / "dynamics" / "spatial").glob("*.py")):
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _unit(group: str) -> str:
    kind, _, name = group.partition(":")
    if kind == "torque":
        return "N" if name.startswith("thrust_") and "torque" not in name else "N m"
    return {"joint_angle": "rad", "joint_rate": "rad/s", "contact_position": "m", "contact_velocity": "m/s",
            "pose": "rad", "clearance": "m"}.get(kind, "-")


def describe_violation(v: dict) -> str:
    """One phrase for one least-violation group."""
    kind, _, name = v["constraint"].partition(":")
    amt = v["amount"]
    if kind == "torque":
        return f"torque limit of {name} exceeded by {amt:.4g} {v['unit']}"
    if kind == "joint_rate":
        return f"rate limit of joint {name} exceeded by {math.degrees(amt):.4g} deg/s"
    if kind == "joint_angle":
        return f"angle limit of joint {name} exceeded by {math.degrees(amt):.4g} deg"
    if kind == "contact_position":
        return f"contact point misses the target by {amt:.4g} m (per axis)"
    if kind == "contact_velocity":
        return f"contact velocity misses -approach_speed*normal by {amt:.4g} m/s (per axis)"
    if kind == "pose" and name == "attitude":
        return f"base attitude misses the pose's by {math.degrees(2 * math.asin(min(amt, 1.0))):.4g} deg (per axis) beyond its tolerance"
    if kind == "pose":
        return f"joint {name} misses the pose by {math.degrees(amt):.4g} deg beyond its tolerance"
    if kind == "clearance":
        return f"the collision clearance is missed by {amt:.4g} m"
    return f"{v['constraint']} violated by {amt:.4g}"


def solver_for(problem: SpatialApproachProblem, **kw) -> SpatialApproachSolver:
    """The solver of ``problem``'s structure, built once per process (dynamics.store)."""
    key = (structure_key(problem), tuple(sorted(kw.items())))
    return STORE.get("spatial_approach_solver", key, lambda: SpatialApproachSolver(problem, **kw))


def plan_spatial_approach(problem: SpatialApproachProblem, pose=None, *, verify: bool = True,
                          compile: bool = True, solver: str | None = None) -> SpatialApproachResult:
    """Plan the approach of ``problem`` to the terminal ``pose`` (nq values in robot.q_names order, or
    a mapping keyed by them; None: ``problem.pose``), then re-simulate it (``verify``).

    The status is SUCCESS only when the re-simulation meets every check
    (:func:`planner.spatial_resim.check`); NOT_VERIFIED lists what it contradicts.
    """
    if pose is not None:
        arr = pose_from_mapping(problem.robot, pose) if isinstance(pose, dict) else np.asarray(pose, float).ravel()
        problem = replace(problem, pose=tuple(arr))
    from . import spatial_resim  # noqa: PLC0415

    t_start = time.perf_counter()
    refinements, margins, resolves, x_prev = [], {}, 0, None
    while True:
        t0 = time.perf_counter()
        S = solver_for(problem, compile=compile)
        res = S.solve(problem, solver=solver, margins=margins, warm=x_prev)
        res.margins = dict(margins)
        res.timings["build_s"] = time.perf_counter() - t0 - res.timings["total_s"]
        if not (verify and res.status == Status.SUCCESS):
            break
        sim = spatial_resim.resimulate(problem, res)
        misses = spatial_resim.check(problem, res, sim)
        res.verification, res.misses = sim, misses
        res.timings["resimulate_s"] = sim.timings["simulate_s"]
        if not misses:
            res.message += "; verified by re-simulation" + (f" (mesh refined to N = {problem.intervals})"
                                                             if refinements else "")
            break
        # A joint that rides its angle or rate limit overshoots it between the check points by the
        # polynomial's bulge: hold it that much (twice) inside and re-solve on the same mesh, at most
        # MAX_MARGIN_RESOLVES times; any other miss is the collocation's discretisation error:
        # refine the mesh (the kernels do not depend on N: no compilation), at most MAX_REFINEMENTS times.
        # The same for a clearance that dips between the nodes (the rows hold it at the nodes only):
        # the nodes keep that much more (twice) clearance.
        if all((m["kind"] == "limit" and m["name"].startswith(("joint_angle:", "joint_rate:")))
               or m["kind"] == "clearance" for m in misses) and resolves < MAX_MARGIN_RESOLVES:
            resolves += 1
            x_prev = res  # the same mesh: start from the plan (and its multipliers) that was nearly right
            for m in misses:
                if m["kind"] == "clearance":
                    margins["clearance"] = 2.0 * (margins.get("clearance", 0.0) + m["amount"])
                elif m["name"].startswith("joint_angle:"):
                    margins[m["name"]] = 2.0 * (margins.get(m["name"], 0.0) + m["value"])
                else:
                    j = problem.robot.joint_index(m["name"].partition(":")[2])
                    lim = problem.robot.links[j].rate_limit
                    margins[m["name"]] = min(0.5, 2.0 * (margins.get(m["name"], RATE_MARGIN) + m["value"] / lim))
            continue
        if len(refinements) >= MAX_REFINEMENTS or 2 * problem.intervals > MAX_INTERVALS:
            res.update(success=False, status=Status.NOT_VERIFIED,
                       message="the re-simulation contradicts the plan: "
                               + "; ".join(spatial_resim.describe(m) for m in misses)
                               + (f" (after refining the mesh to N = {problem.intervals})" if refinements else ""))
            break
        refinements.append(problem.intervals)
        problem = replace(problem, intervals=2 * problem.intervals)
        x_prev = None
    res.refinements = refinements
    res.margin_resolves = resolves
    res.timings["plan_s"] = time.perf_counter() - t_start
    return res


# ---------------------------------------------------------------------- problem files
#: Sections of a spatial approach problem file (problems/spatial_iiwa_approach.yaml).
APPROACH_SECTIONS = ("robot", "state", "pose", "target", "horizon", "approach", "collision", "solver")


def terminal_pose(robot, q0, v0, joints, quat, final_time: float) -> np.ndarray:
    """The full pose (nq) for the joint angles and base attitude at T: the base position that puts the
    system CM where the initial linear momentum carries it (c(T) = c(0) + p T / m), as it must be
    without thrusters."""
    mb = numeric_multibody(robot)
    theta = robot.parameter_values()
    q0, v0 = np.asarray(q0, float), np.asarray(v0, float)
    p0 = np.array(mb.momentum(q0, v0, theta)[0]).ravel()
    c0 = np.array(mb.system_cm(q0, theta)).ravel()
    q = np.concatenate([np.zeros(3), np.asarray(quat, float) / np.linalg.norm(quat), np.asarray(joints, float)])
    off = np.array(mb.system_cm(q, theta)).ravel()
    q[0:3] = c0 + p0 / robot.total_mass * final_time - off
    return q


def contact_point_at(problem: SpatialApproachProblem, q, s: float) -> np.ndarray:
    """Inertial contact point of the configuration q at the distance s along the contact segment."""
    form = Formulation(problem)
    robot = problem.robot
    seg = robot.links[-1].contact_segment
    r, _ = _contact_fn(form)(q, np.zeros(robot.nv), s, problem.target.normal, list(seg[0]) + list(seg[1]),
                             robot.links[-1].contact_radius, robot.parameter_values())
    return np.array(r).ravel()


def load_spatial_approach(path) -> SpatialApproachProblem:
    """Read a spatial approach problem file (README "Spatial approach"): one-line ConfigErrors."""
    from pathlib import Path  # noqa: PLC0415

    from dynamics.errors import ConfigError, excerpt  # noqa: PLC0415
    from dynamics.robot import robot_from_root  # noqa: PLC0415
    from dynamics.schema import Node, load_yaml  # noqa: PLC0415

    from . import blocks  # noqa: PLC0415
    from . import collision as _col  # noqa: PLC0415

    root = load_yaml(path).mapping()
    src = str(path)
    for key in root.value:
        if key not in APPROACH_SECTIONS:
            raise ConfigError(src, root._child_key(key), f"a known section ({', '.join(APPROACH_SECTIONS)})",  # noqa: SLF001
                              raw=f"expected a known section ({', '.join(APPROACH_SECTIONS)}), got {excerpt(key, 40)}")
    robot = robot_from_root(root)
    if getattr(robot, "kind", "planar") != "spatial":
        raise ConfigError(src, "robot.kind", "a spatial robot", "planar")
    sn = root.optional("state")
    st = blocks.read_state(sn, robot)
    sn.done()
    hz = root.child("horizon", {}).mapping()
    T = hz.child("final_time_s", 3.0).number("time", positive=True)
    N = hz.child("intervals", 50).integer(lo=1, hi=MAX_INTERVALS)
    d = hz.child("stages", 3).integer(lo=1, hi=MAX_STAGES)
    hz.done()
    pn = root.child("pose").mapping()
    qj = [math.radians(x) for x in pn.child("q_deg").number_list("angle", length=robot.n)]
    if pn.has("base_quaternion_xyzw"):
        quat = np.array(pn.child("base_quaternion_xyzw").vector(4, unit="-", lo=-1, hi=1))
        if not np.linalg.norm(quat) > 1e-6:
            raise pn.child("base_quaternion_xyzw").error("a non-zero quaternion x, y, z, w")
    else:
        quat = blocks._rpy_quaternion(np.radians(pn.child("base_rpy_deg", [0.0, 0.0, 0.0]).vector(3, "angle")))  # noqa: SLF001
    s_c = pn.child("contact_s_m", 0.0).number("body_offset", nonneg=True)
    pn.done()
    pose = terminal_pose(robot, st.q, st.v, qj, quat, T)
    tn = root.child("target").mapping()
    vel = tn.child("velocity_m_s", [0.0, 0.0, 0.0]).vector(3, "velocity")
    nrm_n = tn.child("normal")
    nrm = np.array(nrm_n.vector(3, unit="-", lo=-1e6, hi=1e6))
    if not np.linalg.norm(nrm) > 1e-12:
        raise nrm_n.error("a non-zero normal (normalised on loading)")
    nrm = nrm / np.linalg.norm(nrm)
    speed = tn.child("approach_speed_m_s").number("velocity", positive=True)
    pt_n = tn.optional("point_m")
    shape_n = tn.optional("shape")
    shape = shape_n.string(_col.TARGET_SHAPES) if shape_n else "none"
    size = (0.0, 0.0, 0.0)
    if shape == "sphere":
        size = (tn.child("radius_m").number("length"), 0.0, 0.0)
    elif shape == "box":
        size = tn.child("size_m").vector(3, "length")
    tn.done()
    an = root.child("approach", {}).mapping()
    tol = math.radians(an.child("pose_tolerance_deg", 0.01).number("angle", positive=True))
    w_e = an.child("effort_weight", 1.0).number("weight")
    w_s = an.child("smooth_weight", 1e-4).number("weight")
    an.done()
    sv = root.child("solver", {}).mapping()
    ocp = sv.child("ocp", "ipopt").string(SOLVERS)
    stol = sv.child("tol", 1e-8).number("tolerance", positive=True)
    iters = sv.child("max_iter", 500).integer(lo=1, hi=100000)
    sv.done()
    seg = robot.links[-1].contact_segment
    L = float(np.linalg.norm(np.subtract(seg[1], seg[0])))
    if s_c > L:
        raise ConfigError(src, "pose.contact_s_m", f"a distance along the contact segment in [0, {L:.4g}] m", s_c)
    target0 = SpatialTarget(point=(0.0, 0.0, 0.0), velocity=tuple(vel), normal=tuple(nrm), approach_speed=speed)
    prob = SpatialApproachProblem(robot=robot, q0=st.q, v0=st.v, target=target0, pose=tuple(pose), final_time=T,
                                  intervals=N, stages=d, pose_tolerance=tol, effort_weight=w_e, smooth_weight=w_s,
                                  solver=ocp, tol=stol, max_iter=iters)
    if pt_n is not None:
        point = np.array(pt_n.vector(3, "position"))
    else:  # the target point where the pose puts the contact point at T (moving back to t = 0)
        point = contact_point_at(prob, pose, s_c) - np.asarray(vel) * T
    prob = replace(prob, target=replace(target0, point=tuple(point)))
    from .spatial_problem import read_collision  # noqa: PLC0415

    model = read_collision(root.optional("collision"), robot, shape, size)
    if model is not None:
        prob = replace(prob, collision=model)
    del Node, Path
    return prob
