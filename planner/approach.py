"""Stage 2 of the planner: the approach trajectory from the initial state to contact.

The optimal control problem (OCP) runs the free-floating robot from its initial
state (base pose, joint angles, rates; the momentum follows from them) to
contact with the target at the final time T, under

* the free-floating dynamics in implicit (inverse-dynamics) form,
  ``M(q) vdot + h(q, v) - S^T tau = 0`` (Multibody.id_residual, no inverse of M),
  with the stage accelerations vdot as decision variables;
* joint angle, joint rate, joint torque and reaction-wheel torque limits;
* contact at T: the contact point [s, 0] of the last link on the target point
  (which may move at constant velocity), with relative velocity
  ``-approach_speed * normal`` (no tangential component);
* the pose guidelines of planner/guidelines.py at the terminal state, so that a
  base that drifted while the arm moved still meets them at contact. The
  terminal pose and the contact distance s are decision variables, warm-started
  from the stage-1 pose.

Discretisation: N intervals, piecewise-constant torques, and on every interval a
d-stage Radau IIA collocation (order 2d - 1; d = 3 gives order 5) written in
stage-derivative form: with stage accelerations A_j,

    V_j = v_k + h sum_l a_jl A_l,    Q_j = q_k + h c_j v_k + h^2 sum_l (a a)_jl A_l,
    id_residual(Q_j, V_j, A_j, tau_k) = 0,

and the next node is the last stage (c_d = 1). A re-simulation of the
piecewise-constant torques with scipy's solve_ivp on the explicit forward
dynamics (planner/resim.py) checks the result independently.

The NLP is an MX graph over a few SX kernels (Formulation.KERNELS): one collocation
stage's dynamics residual mapped N d times, the stage states being sparse linear maps
of the node states and stage accelerations, and the terminal conditions, each with its
own SX Jacobian and Lagrangian Hessian (a flat SX graph of the same NLP generates 40 MB
of C for N = 30). Compiled, only the kernels are C code (planner.kernels), cached on
disk by what they depend on: the robot's structure, the imposed and penalised
guidelines, the joint modes and the source of the modules that build them, not N or
the robot's numbers. Every number of the problem (the robot's masses, inertias and
lengths, initial state, target, speed, horizon, limits, weights, tolerances) is a
parameter or a bound, so one compiled library serves every problem and robot with the
same structure. The constraint Jacobian and the Hessian of the Lagrangian handed to
Ipopt chain the kernels' derivatives through the stage-input map and the terminal
variables (Formulation.hessian_function / jacobian_function; CasADi's AD for the
rest), about 10x fewer operations than CasADi's forward-over-reverse sweeps through
the mapped stage, same values.

When the problem is infeasible, a least-violation NLP (every limit, terminal
and guideline constraint with one slack per group, the dynamics kept exact) is
solved and the result names the violated constraint groups with their amounts.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from dynamics.errors import PreimpactError
from dynamics.store import STORE
from dynamics.multibody import Multibody, parametric

from . import guidelines as _gl
from .kernels import FLAGS, load_kernels, source_digest
from .problem import BOUND_GUIDELINES, DESIGN_GUIDELINES, PlanProblem
from .result import Result
from .series import TimeSeries
from .vocabulary import Status

#: Ipopt options for stage 2 (tuned: adaptive barrier, quiet).
IPOPT_OPTIONS = {"ipopt.mu_strategy": "adaptive", "ipopt.print_level": 0, "ipopt.sb": "yes",
                 "ipopt.linear_solver": "mumps", "print_time": False,
                 # Ipopt relaxes bounds by 1e-8 (relative) by default: a guideline at its tolerance
                 # would then miss it by 1e-8; keep the relaxation far below the tolerances.
                 "ipopt.bound_relax_factor": 1e-12}
#: Tried first: the warm start from stage 1 is close, so a small fixed barrier start and no
#: gradient scaling save iterations and the adaptive barrier's extra solves (benchmarks/planner.py
#: measures both). Ipopt's defaults push every variable 1e-2 into its bounds and start each bound
#: multiplier at 1: far from a warm start with mu = 1e-6 (the soft-guideline slacks alone then
#: start at 0.01 x their weight, and the first steps are cut short by the fraction-to-boundary
#: rule). Pushing the variables by 1e-8 (the inequality slacks keep Ipopt's 1e-2: 1e-8 there
#: doubles the iterations of the ill-conditioned free-base case) and starting the multipliers at
#: mu / slack keeps the guess and takes 7 instead of 13 iterations on problems/table1_plan.yaml at N = 50
#: (same optimum). When these fail, the solve is repeated with IPOPT_OPTIONS alone.
FAST_OPTIONS = {"ipopt.mu_strategy": "monotone", "ipopt.mu_init": 1e-6, "ipopt.nlp_scaling_method": "none",
                "ipopt.bound_mult_init_method": "mu-based", "ipopt.bound_push": 1e-8, "ipopt.bound_frac": 1e-8,
                # unset, these follow bound_push / bound_frac
                "ipopt.slack_bound_push": 1e-2, "ipopt.slack_bound_frac": 1e-2}

#: The NLP bounds joint rates at check points inside each interval (stages and midpoints); the
#: polynomial can bulge between them by a small fraction of the limit when the limit is active,
#: so the NLP holds the rates this fraction below the limit (re-simulation verifies the result;
#: a rate that still overshoots there gets a wider margin in the re-solve, like a guideline).
RATE_MARGIN = 1e-3
#: Hard guidelines are imposed this fraction inside their tolerance band, so that the independent
#: check (re-simulated state, fresh Functions) meets the tolerance itself, not tolerance + round-off.
#: When the re-simulation still misses one, :meth:`ApproachSolver.solve_verified` widens that
#: guideline's margin by the drift it saw and re-solves, at most MAX_RESOLVES times.
GUIDELINE_MARGIN = 1e-3
MAX_RESOLVES = 4
#: A re-solve holds the planned residual this many drifts (re-simulated - planned residual) inside
#: the tolerance; a margin beyond MAX_MARGIN of the band is not tried (the drift is the band's size).
DRIFT_SAFETY = 2.0
MAX_MARGIN = 0.9
#: A joint held more than this inside its angle limits (rad) is not tried: refine the mesh instead.
MAX_ANGLE_MARGIN = 1e-2
#: A clearance margin (m, added to the required clearance) beyond this multiple of the clearance
#: (at least 1 mm) is not tried: refine the mesh instead.
MAX_CLEARANCE_MARGIN = 0.5
#: When neither margins nor planning against the drift absorb the misses, the re-solve refines the
#: mesh: N -> k N intervals (k = 2 .. MAX_REFINE, from the drift and the stage order d + 1 of the
#: collocation, a conservative exponent: Radau IIA is of order 2d - 1 at the nodes), at most
#: MAX_INTERVALS; the drift then is measured on the new mesh afresh. The ratio of the drift to
#: REFINE_MARGIN of the band is the target of the choice of k.
REFINE_MARGIN = 0.5
MAX_REFINE = 4
MAX_INTERVALS = 1000



class ApproachError(PreimpactError):
    """The approach problem cannot be set up (bad pose guess, unsupported model)."""


# ---------------------------------------------------------------------- named blocks
class Blocks:
    """Named matrix blocks of one flat vector (column-major inside each block).

    The solver sees one vector; everything else addresses it by block name, so
    no code indexes the flat vector by stride.
    """

    def __init__(self, shapes: dict[str, tuple[int, int]]):
        self.shapes = dict(shapes)
        self.offsets: dict[str, int] = {}
        off = 0
        for name, (r, c) in self.shapes.items():
            self.offsets[name] = off
            off += r * c
        self.size = off

    def symbols(self, sym, name: str):
        """One flat symbol of class ``sym`` (ca.SX or ca.MX) and its named matrix blocks."""
        flat = sym.sym(name, self.size)
        cuts = [self.offsets[k] for k in self.shapes] + [self.size]
        parts = ca.vertsplit(flat, cuts) if self.shapes else []
        return flat, {k: ca.reshape(p, *self.shapes[k]) for k, p in zip(self.shapes, parts)}

    def flatten(self, exprs: dict) -> ca.MX | ca.SX:
        """vertcat of the blocks' expressions in layout order."""
        return ca.vertcat(*[ca.vec(exprs[k]) for k in self.shapes])

    def pack(self, values: dict, fill: float = 0.0) -> np.ndarray:
        """Flat numeric vector from named arrays (scalars broadcast; missing blocks get ``fill``)."""
        out = np.full(self.size, fill, dtype=float)
        for k, (r, c) in self.shapes.items():
            if k in values:
                val = np.asarray(values[k], dtype=float)
                if val.ndim == 1:  # a 1-D array is a column
                    val = val.reshape(-1, 1)
                out[self.offsets[k]:self.offsets[k] + r * c] = np.broadcast_to(val, (r, c)).ravel(order="F")
        return out

    def unpack(self, flat) -> dict[str, np.ndarray]:
        """Named arrays (r x c) from a flat numeric vector."""
        flat = np.asarray(flat, dtype=float).ravel()
        return {k: flat[self.offsets[k]:self.offsets[k] + r * c].reshape((r, c), order="F")
                for k, (r, c) in self.shapes.items()}


def radau(d: int) -> tuple[np.ndarray, np.ndarray]:
    """Radau IIA collocation nodes c (d) and Butcher matrix a (d x d) on [0, 1]."""
    c = np.array(ca.collocation_points(d, "radau"))
    a = np.zeros((d, d))
    for j in range(d):
        # Lagrange polynomial l_j on the nodes c; a_ij = int_0^{c_i} l_j.
        coef = np.poly1d([1.0])
        for m in range(d):
            if m != j:
                coef = coef * np.poly1d([1.0, -c[m]]) / (c[j] - c[m])
        integ = np.polyint(coef)
        a[:, j] = integ(c) - integ(0.0)
    return c, a


def interpolation(c: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Matrix B (len(taus) x d): the velocity at the fraction tau of an interval is v_k + h B A.

    The velocity is the collocation polynomial whose derivative at the node c_l is the stage
    acceleration A_l: B_ml = int_0^tau_m of the Lagrange polynomial l_l (B = a at tau = c).
    """
    d = len(c)
    B = np.zeros((len(taus), d))
    for j in range(d):
        coef = np.poly1d([1.0])
        for m in range(d):
            if m != j:
                coef = coef * np.poly1d([1.0, -c[m]]) / (c[j] - c[m])
        b1 = np.polyint(coef)
        B[:, j] = b1(taus) - b1(0.0)
    return B


def rate_check_points(c: np.ndarray) -> np.ndarray:
    """Fractions of an interval where joint rates are bounded: the stages and the midpoints between
    them (a rate limit met at the stages alone can be exceeded in between)."""
    nodes = np.concatenate([[0.0], c])
    return np.sort(np.concatenate([c, 0.5 * (nodes[:-1] + nodes[1:])]))


def _sparse(a: np.ndarray) -> ca.DM:
    """A constant matrix with its zeros structural (a dense DM would couple every interval)."""
    return ca.sparsify(ca.DM(a))


# ---------------------------------------------------------------------- structure
@dataclass(frozen=True)
class Structure:
    """Everything that changes the NLP's graph (the rest are numbers: parameters and bounds)."""

    N: int
    d: int
    free_time: bool
    hard: tuple[str, ...]        # guidelines imposed as constraints
    soft: tuple[str, ...]        # guidelines penalised with an L1 slack
    least_violation: str = ""    # "" exact | "limits": limits and hard guidelines softened | "all": also contact
    dynamics: str = "implicit"   # "implicit" (id_residual) | "explicit_inv" (naive baseline: ca.inv(M))
    graph: str = "map"           # "map" (MX over a mapped SX interval) | "sx" (one flat SX graph)
    collision: tuple = ()        # the collision model's structure_key (pairs, base, target shape); () none


def structure_of(problem: PlanProblem, *, d: int = 3, least_violation: str = "", **kw) -> Structure:
    """The NLP structure that ``problem`` needs."""
    gl = [g for g in problem.guidelines.values() if g.name not in DESIGN_GUIDELINES]
    col = problem.collision.structure_key() if problem.collision is not None else ()
    return Structure(N=problem.horizon.intervals, d=d, free_time=not problem.horizon.fixed,
                     hard=tuple(g.name for g in gl if g.hard), soft=tuple(g.name for g in gl if not g.hard),
                     least_violation=least_violation, collision=col, **kw)


def _guideline_sizes(robot) -> dict[str, int]:
    n = robot.n
    return {"normal_links": max(n - 1, 0), "normal_impact": 1, "cop": 1, "omega_bound": n, "base_jump": 1,
            "base_rate_jump": 1}


def _guideline_expr(res: dict, name: str):
    """The residual the NLP constrains: the value for equality guidelines, the square for bound ones."""
    return res[f"{name}_sq"] if name in BOUND_GUIDELINES else res[name]


def _limit_groups(robot, contact: bool, collision=None) -> list[str]:
    """Constraint groups that the least-violation NLP softens, one slack each (one per collision pair)."""
    joints, acts = robot.joint_names, robot.actuator_names
    return ([f"torque:{a}" for a in acts] + [f"joint_angle:{j}" for j in joints] + [f"joint_rate:{j}" for j in joints]
            + (["contact_position", "contact_velocity"] if contact else [])
            + ([f"clearance:{p}" for p in collision.pair_names(robot)] if collision is not None else []))



class Formulation:
    """Layouts and (on demand) the symbolic NLP of one structure for one robot.

    The graph is built on the parametric model of the robot's structure
    (:func:`dynamics.multibody.parametric`): the robot's numbers are the parameter block
    ``robot`` (:meth:`Robot.parameter_values`), so the NLP and its compiled code serve every
    robot of that structure. ``mb`` (numeric) is kept for callers' numeric work.
    """

    def __init__(self, mb: Multibody, problem: PlanProblem, st: Structure):
        self.mb, self.problem, self.st = mb, problem, st
        robot = problem.robot
        self.robot = robot
        self.pmb = parametric(robot)
        self._sx_kernels: dict[str, ca.Function] = {}
        self._kernels: dict[str, ca.Function] = {}
        nv, nu, n, N, d = robot.nv, len(robot.actuated), robot.n, st.N, st.d
        self.nv, self.nu, self.n = nv, nu, n
        self.c, self.A = radau(d)
        # Joint angle and rate limits: at the interval's end through bounds on the node variables,
        # inside it through constraint rows at check points (the least-violation NLP softens them
        # all, so there the end point is a row too).
        end = [] if st.least_violation else [1.0]
        self.angle_taus = np.array([t for t in self.c if t not in end])
        self.rate_taus = np.array([t for t in rate_check_points(self.c) if t not in end])
        R, Ra = len(self.rate_taus), len(self.angle_taus)
        sizes = _guideline_sizes(robot)
        xs = {"q": (nv, N + 1), "v": (nv, N + 1), "a": (nv, d * N), "tau": (nu, N), "s": (1, 1)}
        if st.free_time:
            xs["T"] = (1, 1)
        for g in st.soft:
            xs[f"slack:{g}"] = (sizes[g], 1)
        soft_contact = st.least_violation == "all"
        #: IC2 mode: the torque impulses that IC2 applies at impact are bounded at the terminal pose
        #: (problem.ic2_impulse_limit, the pulse's peak within the torque limit), as in stage 1.
        self.ic2 = problem.impact_mode.is_ic2
        #: Collision model (planner.collision): the clearance at every collocation stage (the stages'
        #: last one is the next node), problem.clearance_window() of the horizon at its end exempt
        #: for the contact link and its neighbour against the target.
        self.col = problem.collision if st.collision else None
        self.lv_groups = (_limit_groups(robot, soft_contact, self.col) + [f"guideline:{g}" for g in st.hard]
                          + (["ic2_limit"] if self.ic2 else []) if st.least_violation else [])
        for g in self.lv_groups:
            xs[f"lv:{g}"] = (1, 1)
        self.x = Blocks(xs)
        ps = {"target": (2, 1), "target_vel": (2, 1), "normal": (2, 1), "speed": (1, 1), "impulse": (1, 1),
              "w_tau": (nu, 1), "w_time": (1, 1), "w_smooth": (1, 1), "w_pose": (1, 1), "q_pose": (n, 1),
              "robot": (robot.parameter_count, 1)}
        if not st.free_time:
            ps["T"] = (1, 1)
        for g in st.soft:
            ps[f"w:{g}"] = (1, 1)
        if st.least_violation:
            ps["lv_scale"] = (len(self.lv_groups), 1)
        if self.col is not None:
            ps["geometry"] = (self.col.parameter_count, 1)
        self.p = Blocks(ps)
        gs = {"dynamics": (nv, d * N), "continuity_q": (nv, N), "continuity_v": (nv, N)}
        if st.least_violation:
            for side in ("hi", "lo"):
                gs[f"torque_{side}"] = (nu, N)
                gs[f"joint_angle_{side}"] = (n, Ra * N)
                gs[f"joint_rate_{side}"] = (n, R * N)
                if soft_contact:
                    gs[f"contact_position_{side}"] = (2, 1)
                    gs[f"contact_velocity_{side}"] = (2, 1)
                for g in st.hard:
                    gs[f"guideline:{g}_{side}"] = (sizes[g], 1)
                if self.ic2:
                    gs[f"ic2_limit_{side}"] = (nu, 1)
            if not soft_contact:
                gs.update({"contact_position": (2, 1), "contact_velocity": (2, 1)})
        else:
            gs.update({"joint_angle": (n, Ra * N), "joint_rate": (n, R * N), "contact_position": (2, 1),
                       "contact_velocity": (2, 1)})
            for g in st.hard:
                gs[f"guideline:{g}"] = (sizes[g], 1)
            if self.ic2:
                gs["ic2_limit"] = (nu, 1)
        for g in st.soft:
            gs[f"soft:{g}_hi"] = (sizes[g], 1)
            if g not in BOUND_GUIDELINES:
                gs[f"soft:{g}_lo"] = (sizes[g], 1)
        if self.col is not None:
            gs["clearance"] = (self.col.size, d * N)
        self.g = Blocks(gs)

    # ------------------------------------------------------------------ graph
    # ------------------------------------------------------------------ kernels
    #: The SX kernels the NLP is made of (see :mod:`planner.kernels`): one collocation stage's
    #: dynamics residual, its Jacobian and its Lagrangian Hessian in the stage inputs
    #: z = (Q, V, A, tau); the terminal conditions, their Jacobian and Hessian in the terminal
    #: variables (q, v, s, T). The robot parameters are an input of each, never a variable.
    KERNELS = ("approach_stage", "approach_stage_jac", "approach_stage_hess", "approach_terminal",
               "approach_terminal_jac", "approach_terminal_hess")

    def kernel(self, name: str) -> ca.Function:
        """The SX kernel ``name`` (one of :data:`KERNELS`), built once."""
        if name not in self._sx_kernels:
            build = {"approach_stage": self.stage_function, "approach_terminal": self.terminal_function}
            if name in build:
                self._sx_kernels[name] = build[name]()
            else:
                base = self.kernel(name.rsplit("_", 1)[0])
                self._sx_kernels[name] = _derivative_kernel(base, name.rsplit("_", 1)[1])
        return self._sx_kernels[name]

    def use_kernels(self, kernels: dict[str, ca.Function]) -> None:
        """Build the NLP over these Functions (e.g. compiled externals) instead of the SX kernels."""
        self._kernels = dict(kernels)

    def _k(self, name: str) -> ca.Function:
        return self._kernels[name] if name in self._kernels else self.kernel(name)

    def stage_function(self) -> ca.Function:
        """SX Function of one collocation stage: the dynamics residual at (Q, V, A, tau) of the robot
        with parameters theta."""
        pmb, nv, nu = self.pmb, self.nv, self.nu
        q, v, a, tau = ca.SX.sym("q", nv), ca.SX.sym("v", nv), ca.SX.sym("a", nv), ca.SX.sym("tau", nu)
        if self.st.dynamics == "implicit":
            res = pmb.id_residual(q=q, v=v, vdot=a, tau=tau, w_ext=ca.DM.zeros(3, self.n + 1),
                                  **pmb.params_in)["residual"]
        else:  # the naive baseline: explicit forward dynamics through a symbolic inverse of M
            from dynamics import inertia as _in  # noqa: PLC0415 - baseline only
            M = _in.mass_matrix(pmb.model, q)
            res = a - ca.inv(M) @ (pmb.S.T @ tau - _in.nonlinear_effects(pmb.model, q, v))
        opts = {"cse": True} if self.st.dynamics == "implicit" else {}
        return ca.Function("approach_stage", [ca.vertcat(q, v, a, tau), pmb.theta], [res], ["z", "theta"],
                           ["residual"], opts)

    def terminal_names(self) -> list[str]:
        """The terminal conditions, in the order of the terminal kernel's output vector."""
        return ["position", "velocity"] + list(self.st.hard) + list(self.st.soft) + (["ic2_limit"] if self.ic2 else [])

    def terminal_function(self) -> ca.Function:
        """SX Function of the terminal conditions: contact position and velocity, guideline residuals,
        stacked in :meth:`terminal_names` order. Inputs: z = (q, v, s, T) (the terminal variables;
        T is a parameter when the horizon is fixed) and pt = (target, target_vel, normal, speed,
        impulse, theta)."""
        pmb, st, nv = self.pmb, self.st, self.nv
        qT, vT, s, T = ca.SX.sym("q", nv), ca.SX.sym("v", nv), ca.SX.sym("s"), ca.SX.sym("T")
        tgt, tv, nrm = ca.SX.sym("target", 2), ca.SX.sym("target_vel", 2), ca.SX.sym("normal", 2)
        speed, imp = ca.SX.sym("speed"), ca.SX.sym("impulse")
        pt = pmb.point(self.n)(q=qT, p=ca.vertcat(s, 0), **pmb.params_in)
        r_c, J_c = pt["r"], pt["J"]
        pos = r_c - (tgt + tv * T)
        # relative contact velocity must be -speed * normal: along the normal, no tangential part
        vel = J_c @ vT - (tv - speed * nrm)
        gres, terms = _gl.residual_expressions(pmb, self.problem, qT, s, normal=nrm, impulse=imp)
        outs = [pos, vel] + [_guideline_expr(gres, g) for g in list(st.hard) + list(st.soft)]
        if self.ic2:  # IC2's torque impulses at the contact, robot.actuated order (N m s)
            outs.append(terms["dtau"])
        opts = {"cse": True} if st.dynamics == "implicit" else {}
        return ca.Function("approach_terminal", [ca.vertcat(qT, vT, s, T), ca.vertcat(tgt, tv, nrm, speed, imp, pmb.theta)],
                           [ca.vertcat(*outs)], ["z", "pt"], ["y"], opts)

    def _terminal_sizes(self) -> dict[str, int]:
        sizes = _guideline_sizes(self.robot)
        return {"position": 2, "velocity": 2, **{g: sizes[g] for g in list(self.st.hard) + list(self.st.soft)},
                **({"ic2_limit": self.nu} if self.ic2 else {})}

    def nlp(self) -> dict:
        """The NLP dict {x, p, f, g} on casadi symbols (SX or MX, per the structure)."""
        st, robot = self.st, self.robot
        sym = ca.MX if st.graph == "map" else ca.SX
        X, x = self.x.symbols(sym, "x")
        P, p = self.p.symbols(sym, "p")
        N, d = st.N, st.d
        T = x["T"] if st.free_time else p["T"]
        h = T / N
        A, A2, c = self.A, self.A @ self.A, self.c
        eye = np.eye(N)
        # Stage values from the nodes and the stage accelerations, written as products with
        # block-diagonal constants (stage j of interval k is column d k + j).
        spread = _sparse(np.kron(eye, np.ones((1, d))))              # node k -> its d stages
        qk, vk = x["q"][:, :N], x["v"][:, :N]
        Qs = qk @ spread + h * vk @ _sparse(np.kron(eye, c[None, :])) + h**2 * x["a"] @ _sparse(np.kron(eye, A2.T))
        Vs = vk @ spread + h * x["a"] @ _sparse(np.kron(eye, A.T))
        q_next = qk + h * vk + h**2 * x["a"] @ _sparse(np.kron(eye, A2[-1, :][:, None]))
        v_next = vk + h * x["a"] @ _sparse(np.kron(eye, A[-1, :][:, None]))
        # N d stages, the robot parameters shared by all (a non-mapped input)
        Fm = self._k("approach_stage").map(N * d, [False, True], [False], {})
        Us = x["tau"] @ spread
        Z = ca.vertcat(Qs, Vs, x["a"], Us)
        res = Fm(Z, p["robot"])
        g = {"dynamics": res, "continuity_q": x["q"][:, 1:] - q_next, "continuity_v": x["v"][:, 1:] - v_next}
        qT, vT, s = x["q"][:, N], x["v"][:, N], x["s"]
        # The terminal conditions enter the rows below linearly, as the symbol Y (replaced by the
        # terminal kernel's value at the end): jacobian_function / hessian_function chain the
        # kernel's own derivatives through it.
        zt = ca.vertcat(qT, vT, s, T)
        pt = ca.vertcat(p["target"], p["target_vel"], p["normal"], p["speed"], p["impulse"], p["robot"])
        sizes = self._terminal_sizes()
        Y = sym.sym("y", sum(sizes.values()))
        cuts = np.cumsum([0] + list(sizes.values())).tolist()
        term = dict(zip(sizes, ca.vertsplit(Y, cuts)))
        pos, vel = term["position"], term["velocity"]
        gres = {f"{k}_sq" if k in BOUND_GUIDELINES else k: term[k] for k in list(st.hard) + list(st.soft)}
        R, Ra = len(self.rate_taus), len(self.angle_taus)
        Br = interpolation(c, self.rate_taus)
        Vr = vk @ _sparse(np.kron(eye, np.ones((1, R)))) + h * x["a"] @ _sparse(np.kron(eye, Br.T))
        Ba = interpolation(c, self.angle_taus) @ A  # the RK stage positions: B(tau) a, = a a at the stages
        Qa = (qk @ _sparse(np.kron(eye, np.ones((1, Ra)))) + h * vk @ _sparse(np.kron(eye, self.angle_taus[None, :]))
              + h**2 * x["a"] @ _sparse(np.kron(eye, Ba.T)))
        angles, rates = Qa[3:, :], Vr[3:, :]
        # Effort: piecewise-constant torques, so the integral is exact: h sum_k tau_k' W tau_k.
        f = h * ca.sum2(ca.sum1(ca.diag(p["w_tau"]) @ x["tau"] ** 2))
        f += p["w_time"] * T
        f += p["w_smooth"] * h * ca.sum2(ca.sum1(x["a"][3:, :] ** 2) @ _sparse(np.kron(eye, A[-1, :][:, None])))
        f += p["w_pose"] * ca.sumsqr(qT[3:] - p["q_pose"])
        if self.col is not None:
            # signed distances of every pair at the N d stages, at the stage times (a moving target)
            cf = self.collision_kernel().map(N * d, [False, True], [False], {})
            t_st = T * _sparse(((np.arange(N)[:, None] + c[None, :]) / N).reshape(1, -1))
            Zc, pc = ca.vertcat(Qs, t_st), ca.vertcat(p["robot"], p["geometry"])
            D = cf(Zc, pc)
            lin = None
            if st.least_violation:   # one slack per pair: D_p + e_p >= clearance
                e_col = ca.vertcat(*[x[f"lv:clearance:{nm}"] for nm in self.col.pair_names(robot)])
                lin = ca.repmat(e_col, 1, N * d)
            g["clearance"] = D if lin is None else D + lin
        for name in st.soft:
            e = x[f"slack:{name}"]
            gexpr = _guideline_expr(gres, name)
            g[f"soft:{name}_hi"] = gexpr - e
            if name not in BOUND_GUIDELINES:
                g[f"soft:{name}_lo"] = gexpr + e
            f += p[f"w:{name}"] * ca.sum1(e)
        if not st.least_violation:
            g.update({"joint_angle": angles, "joint_rate": rates, "contact_position": pos, "contact_velocity": vel})
            for name in st.hard:
                g[f"guideline:{name}"] = _guideline_expr(gres, name)
            if self.ic2:
                g["ic2_limit"] = term["ic2_limit"]
        else:
            # One slack per group bounds every element's excess; the objective sums them, scaled.
            lv = {k: x[f"lv:{k}"] for k in self.lv_groups}
            acts, joints = robot.actuator_names, robot.joint_names
            e_tau = ca.vertcat(*[lv[f"torque:{a}"] for a in acts])
            e_ang = ca.vertcat(*[lv[f"joint_angle:{j}"] for j in joints])
            e_rate = ca.vertcat(*[lv[f"joint_rate:{j}"] for j in joints])
            for side, sgn in (("hi", -1.0), ("lo", 1.0)):
                g[f"torque_{side}"] = x["tau"] + sgn * ca.repmat(e_tau, 1, N)
                g[f"joint_angle_{side}"] = angles + sgn * ca.repmat(e_ang, 1, Ra * N)
                g[f"joint_rate_{side}"] = rates + sgn * ca.repmat(e_rate, 1, R * N)
                if "contact_position" in lv:
                    g[f"contact_position_{side}"] = pos + sgn * lv["contact_position"]
                    g[f"contact_velocity_{side}"] = vel + sgn * lv["contact_velocity"]
                else:
                    g.update({"contact_position": pos, "contact_velocity": vel})
                for name in st.hard:
                    g[f"guideline:{name}_{side}"] = _guideline_expr(gres, name) + sgn * lv[f"guideline:{name}"]
                if self.ic2:
                    g[f"ic2_limit_{side}"] = term["ic2_limit"] + sgn * lv["ic2_limit"]
            lvv = ca.vertcat(*[lv[k] for k in self.lv_groups])
            f = ca.dot(lvv, 1.0 / p["lv_scale"]) + 1e-6 * f
        y = self._k("approach_terminal")(zt, pt)
        # kept for hessian_function / jacobian_function: the stage inputs Z and the terminal inputs
        # as expressions of the decision variables, and the rows before Y is replaced
        self._graph = {"X": X, "P": P, "Z": Z, "theta": p["robot"], "zt": zt, "pt": pt, "Y": Y, "y": y,
                       "f": f, "g": g}
        if self.col is not None:
            self._graph.update(Zc=Zc, pc=pc, col_lin=lin)
        gflat = self.g.flatten(g)
        f_x, g_x = ca.substitute([f, gflat], [Y], [y])
        return {"x": X, "p": P, "f": f_x, "g": g_x}

    def _rest_lagrangian(self, lam_f, lg: dict):
        """lam_f f + the multipliers times every row but the dynamics and the clearance (their own
        kernels' derivatives), as a function of X and Y."""
        gr = self._graph
        rest = lam_f * gr["f"]
        for k, e in gr["g"].items():
            if k not in ("dynamics", "clearance"):
                rest += ca.dot(ca.vec(lg[k]), ca.vec(e))
        return rest

    def collision_kernel(self, kind: str = "") -> ca.Function:
        """The collision distances of :mod:`planner.collision` at one stage, (z = [q; t], p = [theta;
        geometry]) -> d (one per pair), and with ``kind`` ``jac`` / ``hess`` its derivatives (as
        :func:`_derivative_kernel`); SX, built once per formulation."""
        name = f"collision_{kind}" if kind else "collision"
        if name not in self._sx_kernels:
            self._sx_kernels[name] = (self.col.function(self.robot) if not kind
                                      else _derivative_kernel(self.collision_kernel(), kind))
        return self._sx_kernels[name]

    def _collision_hessian(self, lg: dict):
        """Jzc' blockdiag(H_j) Jzc + d2/dx2 [nu' zc(x)] of the clearance rows (the dynamics' scheme)."""
        gr, st = self._graph, self.st
        X, P, Zc = gr["X"], gr["P"], gr["Zc"]
        nzc = Zc.shape[0]
        Hmap = self.collision_kernel("hess").map(st.N * st.d, [False, True, False], [False, False], {})
        Hm, Gm = Hmap(Zc, gr["pc"], lg["clearance"])
        zflat = ca.vec(Zc)
        Jz = ca.jacobian(zflat, X)
        nu = ca.MX.sym("nu", zflat.shape[0])
        H2 = ca.Function("h2c", [X, P, nu], [ca.hessian(ca.dot(nu, zflat), X)[0]])(X, P, ca.vec(Gm))
        return ca.mtimes([Jz.T, ca.diagcat(*ca.horzsplit(Hm, nzc)), Jz]) + H2

    def hessian_function(self) -> ca.Function:
        """Hessian of the Lagrangian assembled from the kernels' own SX Hessians.

        CasADi's own ``nlp_hess_l`` differentiates the mapped stage Function forward-over-reverse
        in 17 directions (15 000 instructions per stage for the Table 1 robot); the symbolic Hessian of
        lam' r(z) in the stage inputs z = (Q, V, A, tau) is 10x cheaper and has 36 nonzeros. With
        z(x) the (nearly linear) map from the decision variables to the stage inputs,

            d2/dx2 sum_j lam_j' r(z_j(x)) = Jz' blockdiag(H_j) Jz + d2/dx2 [nu' z(x)],  nu_j = dr/dz' lam_j,

        (the second term is non-zero only through h = T / N when T is free). The terminal
        conditions y(zt) enter the other rows linearly (through the symbol Y of :meth:`nlp`), so
        their part is Jzt' H_t(mu) Jzt with mu = dL/dY, from the terminal kernel's Hessian; the rest
        of the Lagrangian (objective, limit rows, continuity) keeps CasADi's AD. Same value as
        ``nlp_hess_l`` of :meth:`nlp` (tests/test_approach.py compares them); called after :meth:`nlp`.
        """
        gr, st = self._graph, self.st
        X, P, Z, Y = gr["X"], gr["P"], gr["Z"], gr["Y"]
        nz = Z.shape[0]
        lam_f = ca.MX.sym("lam_f")
        lam_g, lg = self.g.symbols(ca.MX, "lam_g")
        Hmap = self._k("approach_stage_hess").map(st.N * st.d, [False, True, False], [False, False], {})
        Hm, Gm = Hmap(Z, gr["theta"], lg["dynamics"])
        D = ca.diagcat(*ca.horzsplit(Hm, nz))
        zflat = ca.vec(Z)
        Jz = ca.jacobian(zflat, X)
        nu = ca.MX.sym("nu", zflat.shape[0])
        H2 = ca.Function("h2", [X, P, nu], [ca.hessian(ca.dot(nu, zflat), X)[0]])(X, P, ca.vec(Gm))
        rest = self._rest_lagrangian(lam_f, lg)
        mu = ca.gradient(rest, Y)
        if ca.jacobian(mu, ca.vertcat(X, Y)).nnz():
            raise ApproachError("the terminal conditions must enter the NLP rows linearly")
        Jt = ca.jacobian(gr["zt"], X)
        Ht, _ = self._k("approach_terminal_hess")(gr["zt"], gr["pt"], mu)
        H = ca.mtimes([Jz.T, D, Jz]) + H2 + ca.mtimes([Jt.T, Ht, Jt]) + ca.hessian(rest, X)[0]
        if self.col is not None:
            H = H + self._collision_hessian(lg)
        H = ca.substitute(ca.triu(H), Y, gr["y"])
        return ca.Function("nlp_hess_l", [X, P, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"],
                           ["triu_hess_gamma_x_x"])

    def jacobian_function(self) -> ca.Function:
        """Constraint Jacobian with the dynamics rows as blockdiag(dr/dz_j) Jz (per-stage SX Jacobians,
        9x cheaper than CasADi's 17 forward directions through the map) and the terminal conditions
        through the terminal kernel's Jacobian; the other rows keep CasADi's AD. Same value and
        sparsity as ``nlp_jac_g``; called after :meth:`nlp`."""
        gr, st = self._graph, self.st
        X, P, Z, Y = gr["X"], gr["P"], gr["Z"], gr["Y"]
        if next(iter(self.g.shapes)) != "dynamics":
            raise ApproachError("the dynamics rows must come first in the constraint layout")
        nz = Z.shape[0]
        Jmap = self._k("approach_stage_jac").map(st.N * st.d, [False, True], [False, False], {})
        Rm, Jm = Jmap(Z, gr["theta"])
        J_dyn = ca.diagcat(*ca.horzsplit(Jm, nz)) @ ca.jacobian(ca.vec(Z), X)
        rest = ca.vertcat(*[ca.vec(gr["g"][k]) for k in self.g.shapes if k not in ("dynamics", "clearance")])
        y, Jy = self._k("approach_terminal_jac")(gr["zt"], gr["pt"])
        J_rest = ca.jacobian(rest, X) + ca.jacobian(rest, Y) @ (Jy @ ca.jacobian(gr["zt"], X))
        g, J = ca.vertcat(ca.vec(Rm), rest), ca.vertcat(J_dyn, J_rest)
        if self.col is not None:
            # the clearance rows (the last block): blockdiag(dd/dzc_j) Jzc, plus the slacks' linear part
            if list(self.g.shapes)[-1] != "clearance":
                raise ApproachError("the clearance rows must come last in the constraint layout")
            Zc = gr["Zc"]
            Cm, JCm = self.collision_kernel("jac").map(st.N * st.d, [False, True], [False, False], {})(Zc, gr["pc"])
            J_col = ca.diagcat(*ca.horzsplit(JCm, Zc.shape[0])) @ ca.jacobian(ca.vec(Zc), X)
            if gr["col_lin"] is not None:
                Cm = Cm + gr["col_lin"]
                J_col = J_col + ca.jacobian(ca.vec(gr["col_lin"]), X)
            g, J = ca.vertcat(g, ca.vec(Cm)), ca.vertcat(J, J_col)
        g, J = ca.substitute([g, J], [Y], [y])
        return ca.Function("nlp_jac_g", [X, P], [g, J], ["x", "p"], ["g", "jac_g_x"])


def _derivative_kernel(f: ca.Function, kind: str) -> ca.Function:
    """The Jacobian (``jac``: (z, p) -> (f, df/dz)) or the Lagrangian Hessian (``hess``:
    (z, p, lam) -> (d2 lam'f / dz2, df/dz' lam)) of a kernel f(z, p), in SX, in its first input."""
    z, par = ca.SX.sym("z", f.nnz_in(0)), ca.SX.sym(f.name_in(1), f.nnz_in(1))
    r = f(z, par)
    names = f.name_in()
    if kind == "jac":
        return ca.Function(f"{f.name()}_jac", [z, par], [r, ca.jacobian(r, z)], names, [f.name_out(0), "jac"],
                           {"cse": True})
    lam = ca.SX.sym("lam", f.nnz_out(0))
    H, grad = ca.hessian(ca.dot(lam, r), z)
    return ca.Function(f"{f.name()}_hess", [z, par, lam], [H, grad], names + ["lam"], ["hess", "grad"], {"cse": True})


# ---------------------------------------------------------------------- compiled solvers
#: Stage-2 kernels by translation unit, with their compiler flags (:mod:`planner.kernels`): the
#: terminal Hessian (second derivatives of the impulse model when a bound guideline is imposed),
#: the terminal value and Jacobian, the collocation stage's Hessian, its value and Jacobian; on
#: two cores the largest compiles next to the three others (benchmarks/builds.py).
APPROACH_UNITS = ((("approach_terminal_hess",), FLAGS), (("approach_terminal", "approach_terminal_jac"), FLAGS),
                  (("approach_stage_hess",), FLAGS), (("approach_stage", "approach_stage_jac"), FLAGS))


def model_hash(problem: PlanProblem, st: Structure) -> str:
    """Key of the compiled kernels: what they depend on, the robot's structure (never its numbers:
    they are the ``robot`` parameter block), the imposed and penalised guidelines, the dynamics form,
    the joint modes, and the source of the modules that build them. Not the horizon N, the stages d,
    free or fixed time, or the least-violation mode: those only change the MX graph around them."""
    robot = problem.robot
    return source_digest("approach", robot.structure_key(), st.hard, st.soft, st.dynamics,
                         problem.impact_mode.joint_modes(robot.n), problem.impact_mode.is_ic2)


def build_solver(mb: Multibody, problem: PlanProblem, st: Structure, *, compile: bool = True, flags: str | None = None,
                 hessian: str = "exact", opts: dict | None = None) -> tuple[ca.Function, Formulation, dict]:
    """An Ipopt solver for the structure over compiled kernels (from the disk cache or compiled now),
    or interpreted.

    The NLP is an MX graph over the kernels of :class:`Formulation` (:data:`APPROACH_UNITS`); compiled,
    they are ``casadi.external`` Functions, and only they are C code. ``flags`` (optional) replaces
    every unit's compiler flags.

    Returns
    -------
    solver, formulation, info
        ``info``: ``{"build": s, "cached": bool, "compiled": bool, "library": paths or None,
        "kernels": planner.kernels.load_kernels info, "source": the NLP, "options": its options}``.
    """
    t0 = time.perf_counter()
    form = Formulation(mb, problem, st)
    o = dict(IPOPT_OPTIONS)
    if hessian != "exact":
        o["ipopt.hessian_approximation"] = "limited-memory"
    o.update(opts or {})
    info = {"cached": False, "compiled": False, "library": None}
    if compile:
        if st.graph != "map":
            raise ApproachError("only the mapped MX graph (graph='map') is compiled; use compile=False")
        units = APPROACH_UNITS if flags is None else tuple((names, flags) for names, _ in APPROACH_UNITS)
        tag = "approach"
        kern, kinfo = load_kernels(units, form.kernel, tag, model_hash(problem, st))
        form.use_kernels(kern)
        info.update(cached=kinfo["cached"], compiled=True, library=kinfo["libraries"], kernels=kinfo)
    nlp, oo = form.nlp(), dict(o)
    if st.graph == "map":
        oo["jac_g"] = form.jacobian_function()
        if hessian == "exact":
            oo["hess_lag"] = form.hessian_function()
    if compile:
        # The externals have no derivatives of their own; nothing reads the parameter multipliers.
        oo.update(no_nlp_grad=True, calc_lam_p=False)
    solver = ca.nlpsol("approach", "ipopt", nlp, oo)
    info["source"], info["options"] = nlp, oo
    info["build"] = time.perf_counter() - t0
    return solver, form, info


# ---------------------------------------------------------------------- numbers of one problem
def _pose_of(pose, problem: PlanProblem) -> tuple[np.ndarray, float]:
    nv = problem.robot.nv
    if pose is None:
        raise ApproachError("stage 2 needs a stage-1 pose (q, s) to warm-start the terminal pose")
    if isinstance(pose, tuple):
        q, s = pose
    else:
        q, s = getattr(pose, "q"), getattr(pose, "s")
    q = np.asarray(q, dtype=float).ravel()
    if q.size != nv or not np.all(np.isfinite(q)) or not math.isfinite(float(s)):
        raise ApproachError(f"stage-1 pose must give q with {nv} finite values and a finite s, got q={q}, s={s}")
    return q, float(s)


def _effort_weights(problem: PlanProblem) -> np.ndarray:
    """Weight of every actuator's squared torque in the effort integral (objective.effort_weight, 1/(N m)^2 s)."""
    return np.full(len(problem.robot.actuated), problem.objective.effort)


def _parameters(form: Formulation, problem: PlanProblem, q_pose: np.ndarray, T: float) -> np.ndarray:
    tg, ob = problem.target, problem.objective
    vals = {"target": tg.point, "target_vel": tg.velocity, "normal": tg.normal, "speed": tg.approach_speed,
            "impulse": problem.impact.impulse, "w_tau": _effort_weights(problem), "w_time": ob.time,
            "w_smooth": ob.smooth, "w_pose": ob.pose, "q_pose": q_pose[3:], "T": T,
            "robot": problem.robot.parameter_values()}
    for name in form.st.soft:
        vals[f"w:{name}"] = problem.guidelines[name].weight
    if form.st.least_violation:
        vals["lv_scale"] = _lv_scales(form, problem)
    if form.col is not None:
        vals["geometry"] = form.col.parameter_values(problem.robot, problem)
    return form.p.pack(vals)


def _lv_scales(form: Formulation, problem: PlanProblem) -> np.ndarray:
    """Natural size of each softened group: its limit, the approach speed, the guideline tolerance, ..."""
    robot = problem.robot
    out = []
    for g in form.lv_groups:
        kind, _, name = g.partition(":")
        if kind == "torque":
            L = robot.torque_limits[robot.actuator_names.index(name)]
            out.append(L if math.isfinite(L) else 1.0)
        elif kind == "joint_rate":
            r = robot.links[robot.joint_index(name)].rate_limit
            out.append(r if math.isfinite(r) else 1.0)
        elif kind == "joint_angle":
            out.append(math.radians(1.0))
        elif kind == "contact_position":
            out.append(1e-2)
        elif kind == "contact_velocity":
            out.append(problem.target.approach_speed)
        elif kind == "ic2_limit":
            lim = problem.ic2_impulse_limit
            out.append(lim if math.isfinite(lim) and lim > 0 else 1.0)
        elif kind == "clearance":
            out.append(max(problem.collision.clearance, 1e-2))
        else:  # guideline
            gl = problem.guidelines[name]
            out.append(max(gl.tolerance, 1e-3) * (max(gl.bound) if gl.bound else 1.0))
    return np.array(out)


def _bounds(form: Formulation, problem: PlanProblem, margins: dict | None = None,
            offsets: dict | None = None) -> tuple[np.ndarray, ...]:
    """lbx, ubx, lbg, ubg; ``margins`` (hard guideline name -> fraction of its band held free,
    ``joint_rate:<joint>`` -> fraction of that joint's rate limit) overrides GUIDELINE_MARGIN and
    RATE_MARGIN for the ones named."""
    st, robot, init = form.st, problem.robot, problem.state
    margins = margins or {}
    nv, N = form.nv, st.N
    R, Ra = len(form.rate_taus), len(form.angle_taus)
    inf = np.inf
    lq, uq = np.full((nv, N + 1), -inf), np.full((nv, N + 1), inf)
    lq[:, 0] = uq[:, 0] = init.q
    lv, uv = np.full((nv, N + 1), -inf), np.full((nv, N + 1), inf)
    lv[:, 0] = uv[:, 0] = init.v
    tl = np.array(robot.torque_limits, dtype=float)
    if st.least_violation:
        lt, ut = np.full((form.nu, N), -inf), np.full((form.nu, N), inf)
    else:
        lt, ut = np.tile(-tl[:, None], (1, N)), np.tile(tl[:, None], (1, N))
    if robot.base.actuation == "reaction_wheel" and robot.base.wheel_torque_limit == 0.0:
        lt[robot.actuated.index(2)] = ut[robot.actuated.index(2)] = 0.0
    lx = {"q": lq, "v": lv, "a": -inf, "tau": lt, "s": problem.contact.s_min}
    ux = {"q": uq, "v": uv, "a": inf, "tau": ut, "s": problem.contact.s_max}
    if st.free_time:
        lx["T"], ux["T"] = problem.horizon.t_min, problem.horizon.t_max
    for k in form.x.shapes:
        if k.startswith(("slack:", "lv:")):
            lx[k], ux[k] = 0.0, inf
    qlo = np.array([l.q_min for l in robot.links])[:, None]
    qhi = np.array([l.q_max for l in robot.links])[:, None]
    rate = np.array([[link.rate_limit * (1.0 - margins.get(f"joint_rate:{j}", RATE_MARGIN))]
                     for link, j in zip(robot.links, robot.joint_names)])
    # IC2 torque impulses at contact: held GUIDELINE_MARGIN (or margins["ic2_impulse"]) inside the limit
    ic2_lim = problem.ic2_impulse_limit * (1.0 - margins.get("ic2_impulse", GUIDELINE_MARGIN))
    # joint_angle:<joint> margins are absolute (rad): the NLP holds the angle that far inside its limits
    shrink = np.array([[margins.get(f"joint_angle:{j}", 0.0)] for j in robot.joint_names])
    qlo, qhi = qlo + shrink, qhi - shrink
    lg, ug = {}, {}
    for k in ("dynamics", "continuity_q", "continuity_v"):
        lg[k], ug[k] = 0.0, 0.0
    def gl_bounds(name):
        g = problem.guidelines[name]
        k = 1.0 - margins.get(name, GUIDELINE_MARGIN) if g.hard else 1.0
        if name in BOUND_GUIDELINES:
            return -inf, k * (np.array(g.bound) + g.tolerance) ** 2
        # an offset (the drift plan -> re-simulation) moves the band of the planned residual so that
        # the re-simulated one lands in the tolerance band
        off = np.asarray((offsets or {}).get(name, 0.0), dtype=float).reshape(-1, 1) if g.hard else 0.0
        return -k * g.tolerance - off, k * g.tolerance - off

    if not st.least_violation:
        lg["joint_angle"], ug["joint_angle"] = np.tile(qlo, (1, Ra * N)), np.tile(qhi, (1, Ra * N))
        lq[3:, 1:], uq[3:, 1:] = np.tile(qlo, (1, N)), np.tile(qhi, (1, N))
        lv[3:, 1:], uv[3:, 1:] = np.tile(-rate, (1, N)), np.tile(rate, (1, N))
        lg["joint_rate"], ug["joint_rate"] = np.tile(-rate, (1, R * N)), np.tile(rate, (1, R * N))
        lg["contact_position"] = ug["contact_position"] = 0.0
        lg["contact_velocity"] = ug["contact_velocity"] = 0.0
        for name in st.hard:
            lo, hi = gl_bounds(name)
            lg[f"guideline:{name}"], ug[f"guideline:{name}"] = lo, hi
        if form.ic2:
            lg["ic2_limit"], ug["ic2_limit"] = -ic2_lim, ic2_lim
    else:
        tlf = np.where(np.isfinite(tl), tl, inf)[:, None]
        pairs = {"torque": (np.tile(-tlf, (1, N)), np.tile(tlf, (1, N))),
                 "joint_angle": (np.tile(qlo, (1, Ra * N)), np.tile(qhi, (1, Ra * N))),
                 "joint_rate": (np.tile(-rate, (1, R * N)), np.tile(rate, (1, R * N)))}
        if "contact_position_hi" in form.g.shapes:
            pairs.update({"contact_position": (0.0, 0.0), "contact_velocity": (0.0, 0.0)})
        else:
            lg["contact_position"] = ug["contact_position"] = 0.0
            lg["contact_velocity"] = ug["contact_velocity"] = 0.0
        for name in st.hard:
            pairs[f"guideline:{name}"] = gl_bounds(name)
        if form.ic2:
            pairs["ic2_limit"] = (-ic2_lim, ic2_lim)
        for k, (lo, hi) in pairs.items():
            lg[f"{k}_hi"], ug[f"{k}_hi"] = -inf, hi
            lg[f"{k}_lo"], ug[f"{k}_lo"] = lo, inf
    for name in st.soft:
        lo, hi = gl_bounds(name)
        lg[f"soft:{name}_hi"], ug[f"soft:{name}_hi"] = -inf, hi
        if name not in BOUND_GUIDELINES:
            lg[f"soft:{name}_lo"], ug[f"soft:{name}_lo"] = lo, inf
    if form.col is not None:
        lg["clearance"], ug["clearance"] = _clearance_bounds(form, problem, margins.get("clearance", 0.0)), inf
    return form.x.pack(lx), form.x.pack(ux), form.g.pack(lg), form.g.pack(ug)


def _clearance_bounds(form: Formulation, problem: PlanProblem, margin: float) -> np.ndarray:
    """Lower bounds of the clearance rows (npairs x N d): the clearance plus ``margin`` (m; widened
    when the re-simulation dips below it between the stages), -inf for the target pairs of
    problem.clearance_links() at the stages in the last problem.clearance_window() of the horizon."""
    col, N, d = form.col, form.st.N, form.st.d
    frac = ((np.arange(N)[:, None] + np.asarray(form.c)[None, :]) / N).ravel()
    lo = np.full((col.size, N * d), col.clearance + margin)
    cut = 1.0 - problem.clearance_window()
    links = problem.clearance_links()
    for r, (kind, i, _j) in enumerate(col.pairs):
        if kind == "target" and i in links:
            lo[r, frac > cut - 1e-12] = -np.inf
    return lo


def initial_guess(mb: Multibody, problem: PlanProblem, form: Formulation, q_pose: np.ndarray, s_pose: float,
                  T: float) -> np.ndarray:
    """Warm start: angles by cubic Hermite from the initial state to the stage-1 pose (rest at T),
    the base placed so that the system CM drifts with the initial momentum (exact for linear
    momentum), stage accelerations by differences, torques by inverse dynamics, clipped."""
    robot, st = problem.robot, form.st
    N, d = st.N, st.d
    q0, v0 = np.array(problem.state.q), np.array(problem.state.v)
    m_tot = robot.total_mass
    p0 = np.array(mb.momentum(q0, v0)[0]).ravel()
    c0 = np.array(mb.system_cm(q0)).ravel()
    qf = q_pose.copy()
    # The base attitude has no limits: turn the short way to the stage-1 attitude.
    qf[2] = q0[2] + math.remainder(qf[2] - q0[2], 2.0 * math.pi)

    def q_at(t):
        u = np.clip(t / T, 0.0, 1.0)
        h00, h10, h01 = 2 * u**3 - 3 * u**2 + 1, (u**3 - 2 * u**2 + u) * T, -2 * u**3 + 3 * u**2
        q = (h00[None] * q0[:, None] + h10[None] * v0[:, None] + h01[None] * qf[:, None])
        z = q.copy()
        z[0:2] = 0.0
        off = np.array(mb.system_cm.map(z.shape[1])(z))
        q[0:2] = (c0[:, None] + p0[:, None] / m_tot * t[None]) - off
        return q

    tk = np.linspace(0.0, T, N + 1)
    ts = (tk[:-1, None] + np.asarray(form.c)[None, :] * (T / N)).ravel()
    eps = 1e-4 * T / N
    qk = q_at(tk)
    vk = (q_at(tk + eps) - q_at(tk - eps)) / (2 * eps)
    vk[:, 0] = v0
    qs = q_at(ts)
    vs = (q_at(ts + eps) - q_at(ts - eps)) / (2 * eps)
    acc = (q_at(ts + eps) - 2 * qs + q_at(ts - eps)) / eps**2
    w0 = np.zeros((3, robot.n + 1))
    Q = np.array(mb.inverse_dynamics.map(ts.size)(qs, vs, acc, np.tile(w0, (1, ts.size))))
    tau_s = Q[list(robot.actuated), :]
    tau = tau_s.reshape(len(robot.actuated), N, d).mean(axis=2)
    tl = np.array(robot.torque_limits, dtype=float)[:, None]
    tau = np.clip(tau, -tl, tl)
    vals = {"q": qk, "v": vk, "a": acc, "tau": tau, "s": s_pose}
    if st.free_time:
        vals["T"] = T
    return form.x.pack(vals)


# ---------------------------------------------------------------------- the result
class ApproachResult(Result):
    """Result of stage 2 (scipy OptimizeResult: attribute access to the keys).

    Attributes
    ----------
    status : planner.vocabulary.Status
        SUCCESS (solved; verified too after :meth:`ApproachSolver.solve_verified`), INFEASIBLE
        (the least-violation solve names what cannot be met), NOT_VERIFIED (solved, but the
        re-simulation contradicts it: ``verification.misses`` with the amounts), FAILED.
    success : bool
    message : str
    ipopt_status : str
    iterations : int
    timings : dict
        ``build_s``, ``solve_s``, ``prepare_s``, ``total_s``, ``resimulate_s``, ``least_violation_s``
        (s, those that ran) and ``cached``.
    robot : dynamics.Robot
        The planned robot (labels of every output).
    t : ndarray (N+1,)
        Node times, s.
    T : float
        Final time, s.
    q, v : ndarray (nv, N+1)
        Coordinates and velocities at the nodes (SI).
    tau : ndarray (n_act, N)
        Actuator torques (N m) and forces (N), constant on [t_k, t_k+1), ``robot.actuators`` order.
    a, t_stage : ndarray
        Accelerations at the collocation stages and their times.
    s : float
        Contact distance along the last link from its joint, m.
    contact_point, target_point_T : ndarray (2,)
        Contact point at T and the target point at T, inertial, m.
    contact_velocity_rel : ndarray (2,)
        Contact point velocity relative to the target at T, m/s.
    momentum : dict
        ``linear_initial_Ns``, ``angular_initial_Nms``, ``linear_final_Ns``, ``angular_final_Nms``,
        ``wheel_final_Nms`` (angular momentum the wheel took) and ``total_angular_final_Nms``.
    guidelines : dict
        Guideline name -> GuidelineReport at the planned terminal pose.
    violations : list of dict
        Least-violation groups (``constraint``, ``amount``, ``unit``, ``relative``) when infeasible.
    resim, verification
        After :meth:`ApproachSolver.solve_verified`: the last ResimResult and the verdict
        (``verified``, ``misses``, ``resolves``, ``margins``, ``rounds``, ``intervals``, ``offsets``).
    """

    @property
    def trajectory(self) -> TimeSeries:
        """The planned trajectory at the nodes; tau of interval k on row k, NaN on the last row
        (the torques are piecewise constant on the N intervals between the N+1 nodes)."""
        tau = np.asarray(self.tau, dtype=float)
        rows = np.vstack([tau.T, np.full((1, tau.shape[0]), np.nan)])
        return TimeSeries.of(self.robot, self.t, np.asarray(self.q).T, np.asarray(self.v).T, tau=rows)

    def to_dict(self) -> dict:
        """JSON form (README "Outputs", ``stage2.*``)."""
        robot = self.robot
        d = dict(status=Status(self.status).value, success=bool(self.success), message=self.message,
                 ipopt_status=self.get("ipopt_status"), iterations=self.get("iterations"),
                 timings=dict(self.get("timings", {})))
        if self.get("t") is not None:
            d.update(final_time_s=float(self.T), contact_s_m=float(self.s),
                     contact_point_m=np.asarray(self.contact_point).ravel().tolist(),
                     target_point_m=np.asarray(self.target_point_T).ravel().tolist(),
                     contact_velocity_rel_m_s=np.asarray(self.contact_velocity_rel).ravel().tolist(),
                     momentum=dict(self.momentum),
                     guidelines={k: g.to_dict() for k, g in (self.get("guidelines") or {}).items()},
                     trajectory=self.trajectory.to_dict())
            if self.get("clearance"):
                d["clearance"] = dict(self.clearance)
        d["violations"] = [dict(v, constraint=_public_group(v["constraint"], robot)) for v in self.get("violations") or []]
        return d


def _public_group(group: str, robot) -> str:
    """A least-violation group as the outputs name it (``torque:<actuator key>``)."""
    kind, _, name = group.partition(":")
    if kind == "torque" and name in robot.actuator_names:
        return f"torque:{robot.actuators[robot.actuator_names.index(name)].key}"
    return group


_IPOPT_SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def _report_violations(form: Formulation, problem: PlanProblem, xs: dict) -> list[dict]:
    out = []
    units = {"torque": "N m", "joint_angle": "rad", "joint_rate": "rad/s", "contact_position": "m",
             "contact_velocity": "m/s", "ic2_limit": "N m s", "clearance": "m"}
    scales = _lv_scales(form, problem)
    for g, sc in zip(form.lv_groups, scales):
        e = float(xs[f"lv:{g}"][0, 0])
        kind, _, name = g.partition(":")
        unit = units.get(kind, _gl.UNITS.get(name, "-"))
        if kind == "torque" and problem.robot.actuators[problem.robot.actuator_names.index(name)].unit == "N":
            unit = "N"                                   # a thruster force
        if kind == "guideline" and name in BOUND_GUIDELINES:
            unit += "^2"
        if e > 1e-6 * sc:
            out.append({"constraint": g, "amount": e, "unit": unit, "relative": e / sc})
    return sorted(out, key=lambda r: -r["relative"])


def _describe(v: dict, problem: PlanProblem) -> str:
    kind, _, name = v["constraint"].partition(":")
    amt = v["amount"]
    if kind == "torque":
        return f"{'force' if v['unit'] == 'N' else 'torque'} limit of {name} exceeded by {amt:.4g} {v['unit']}"
    if kind == "joint_rate":
        return f"rate limit of {name} exceeded by {math.degrees(amt):.4g} deg/s"
    if kind == "joint_angle":
        return f"angle limit of {name} exceeded by {math.degrees(amt):.4g} deg"
    if kind == "contact_position":
        return f"contact point misses the target by {amt:.4g} m (per axis)"
    if kind == "contact_velocity":
        return f"contact velocity misses -approach_speed*normal by {amt:.4g} m/s (per axis)"
    if kind == "ic2_limit":
        return (f"the IC2 torque impulse at contact exceeds its limit {problem.ic2_impulse_limit:.4g} N m s "
                f"by {amt:.4g} N m s")
    if kind == "clearance":
        return (f"the clearance of {name} misses {problem.collision.clearance:.4g} m by {amt:.4g} m "
                f"(least violation)")
    return f"guideline {name} misses its tolerance by {amt:.4g} {v['unit']}"


class ApproachSolver:
    """One compiled stage-2 solver for a problem structure; ``solve`` takes any numbers.

    Parameters
    ----------
    mb : Multibody
        Of ``problem.robot`` (the problem's base actuation).
    problem : PlanProblem
        Gives the structure (N, free or fixed T, which guidelines are hard or soft).
    compile : bool
        Compile the NLP's kernels to C (cached on disk by structure); False: interpreted.
    hessian : "exact" | "limited-memory"
    """

    def __init__(self, mb: Multibody, problem: PlanProblem, *, compile: bool | None = None, hessian: str = "exact",
                 d: int = 3, flags: str | None = None, fast: bool = True, **structure):
        self.mb, self.compile, self.hessian, self.flags, self.d = mb, compile, hessian, flags, d
        if compile is None:
            self.compile = problem.solver.compile
        self._structure_kw = structure
        self.st = structure_of(problem, d=d, **structure)
        s = problem.solver
        self._opts = {"ipopt.max_iter": s.stage2_max_iter, "ipopt.tol": max(s.tol, 1e-8)}
        first = dict(self._opts, **FAST_OPTIONS) if fast else self._opts
        self.solver, self.form, self.build_info = build_solver(mb, problem, self.st, compile=self.compile,
                                                               flags=flags, hessian=hessian, opts=first)
        self._robust = None if fast else self.solver
        self._fast = fast
        self._lv: dict = {}
        self._refined_solvers: dict = {}

    def _robust_solver(self) -> ca.Function:
        """The same NLP with Ipopt's adaptive barrier and gradient scaling (IPOPT_OPTIONS)."""
        if self._robust is None:
            o = dict(IPOPT_OPTIONS, **self._opts)
            if self.hessian != "exact":
                o["ipopt.hessian_approximation"] = "limited-memory"
            for k in ("hess_lag", "jac_g", "no_nlp_grad", "calc_lam_p"):  # the same structured derivatives
                if k in self.build_info.get("options", {}):
                    o[k] = self.build_info["options"][k]
            self._robust = ca.nlpsol("approach", "ipopt", self.build_info["source"], o)
        return self._robust

    def _lv_solver(self, problem, mode: str):
        if mode not in self._lv:
            st = structure_of(problem, d=self.d, least_violation=mode)
            self._lv[mode] = build_solver(self.mb, problem, st, compile=self.compile, flags=self.flags,
                                          hessian=self.hessian, opts={"ipopt.max_iter": 3000})
        return self._lv[mode]

    def solve(self, problem: PlanProblem, pose, *, x0: np.ndarray | None = None,
              least_violation_on_failure: bool = True, margins: dict | None = None,
              offsets: dict | None = None) -> ApproachResult:
        """Solve the approach OCP of ``problem`` warm-started from the stage-1 ``pose`` (.q, .s or (q, s)).

        ``x0`` replaces the warm start (a previous result's ``x``); ``margins`` (hard guideline
        name -> fraction of its tolerance band held free, ``joint_rate:<joint>`` -> fraction of
        the rate limit) replaces GUIDELINE_MARGIN and RATE_MARGIN for those named (the result's
        ``margins`` lists the ones used). The result is the OCP's answer alone:
        :meth:`solve_verified` also re-simulates it.
        """
        t0 = time.perf_counter()
        if structure_of(problem, d=self.d, **self._structure_kw) != self.st:
            raise ApproachError("this solver was built for another problem structure (N, horizon type, guidelines)")
        q_pose, s_pose = _pose_of(pose, problem)
        hz = problem.horizon
        T_guess = hz.t_min if hz.fixed else 0.5 * (hz.t_min + hz.t_max)
        form = self.form
        guess = initial_guess(self.mb, problem, form, q_pose, s_pose, T_guess) if x0 is None else x0
        pv = _parameters(form, problem, q_pose, T_guess)
        lbx, ubx, lbg, ubg = _bounds(form, problem, margins, offsets)
        guess = np.clip(guess, lbx, ubx)
        ts = time.perf_counter()
        solver = self.solver
        sol = solver(x0=guess, p=pv, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        retried = solver.stats()["return_status"] not in _IPOPT_SOLVED and self._robust is not self.solver
        if retried:
            solver = self._robust_solver()
            sol = solver(x0=guess, p=pv, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        t_solve = time.perf_counter() - ts
        stats = solver.stats()
        ipopt_status = stats["return_status"]
        x = np.array(sol["x"]).ravel()
        res = self._result(problem, form, x, pv, stats, float(sol["f"]))
        res.timings = {"build_s": self.build_info["build"], "cached": self.build_info["cached"],
                       "solve_s": t_solve, "prepare_s": ts - t0}
        res.retried_with_adaptive_barrier = retried
        res.x = x
        res.margins = {g: (margins or {}).get(g, GUIDELINE_MARGIN) for g in self.st.hard}
        res.margins.update({k: v for k, v in (margins or {}).items() if k.startswith(("joint_", "ic2_", "clearance"))})
        res.offsets = {k: np.asarray(v, dtype=float).ravel().copy() for k, v in (offsets or {}).items()}
        ok = ipopt_status in _IPOPT_SOLVED
        if ok:
            res.update(success=True, status=Status.SUCCESS, message=f"approach solved ({ipopt_status}, {res.iterations} iterations)",
                       violations=[])
        elif least_violation_on_failure:
            self._explain(problem, res, guess, q_pose, T_guess)
        else:
            res.update(success=False, status=Status.FAILED, message=f"approach not solved: Ipopt {ipopt_status}", violations=[])
        res.timings["total_s"] = time.perf_counter() - t0
        return res

    def solve_verified(self, problem: PlanProblem, pose, *, max_resolves: int = MAX_RESOLVES,
                       resimulate=None) -> ApproachResult:
        """:meth:`solve`, then the independent re-simulation (planner/resim.py) of the answer.

        While the re-simulated final state misses something, the OCP is re-solved, at most
        ``max_resolves`` times, in the first way that applies: (1) a missed hard guideline's
        margin widened by the drift the re-simulation showed, a joint rate's, angle's or the IC2
        torque impulse's margin by its excess (:func:`_tightened_margins`), from the previous
        answer; (2) a drift wider than the band planned against: the guideline's band shifted by
        the drift, the margin from its change between solves (:func:`_drift_compensation`);
        (3) the mesh refined to k N intervals (:func:`_refinement`, :func:`refined_guess`), unless
        the drift did not shrink at the last refinement. A plan whose re-simulation still misses
        something comes back with status Status.NOT_VERIFIED (success False: the plan is contradicted by its
        independent check, exit 3) and a message naming what it misses and by how much.

        ``resimulate`` replaces :func:`planner.resim.resimulate` (same signature; tests inject
        faults with it). The result gets ``resim`` (the last ResimResult) and ``verification``:
        ``verified``, ``misses`` (planner.resim.check's entries), ``resolves``, ``margins``,
        ``offsets`` (guideline -> drift planned against), ``intervals`` (of the final mesh) and
        ``rounds`` (margins, misses, Ipopt status, iterations and intervals of every solve).
        """
        from . import resim as _resim  # noqa: PLC0415 - resim imports this module's limits

        sim_fn = resimulate or _resim.resimulate
        res = self.solve(problem, pose)
        rounds: list[dict] = []
        t_solve, t_sim, note = res.timings["solve_s"], 0.0, ""
        misses: list[dict] = []
        solver, cur = self, problem          # the solver (mesh) of the current answer and its problem
        refined_from = None                  # (intervals, drift ratio) before the last refinement
        drifts: dict = {}                    # hard equality guideline -> drift of the last solve on this mesh
        while res.status is Status.SUCCESS:
            ts = time.perf_counter()
            sim = sim_fn(self.mb, problem, res)
            t_sim += time.perf_counter() - ts
            misses = _resim.check(problem, sim)
            res.resim = sim
            rounds.append(dict(margins=dict(res.margins), misses=misses, ipopt_status=res.ipopt_status,
                               iterations=res.iterations, intervals=solver.st.N))
            if not misses or len(rounds) > max_resolves:
                break
            margins, why = _tightened_margins(problem, res, sim, misses)
            offsets = res.offsets
            if margins is None:  # a drift larger than the band: plan against the drift itself
                margins, offsets, why2 = _drift_compensation(problem, res, sim, misses, drifts)
                why = why2 or why
            for name in solver.st.hard:
                if name not in BOUND_GUIDELINES:
                    drifts[name] = _drift(res, sim, name)
            if margins is None and any(m["kind"] == "clearance" for m in misses):
                # a dip between the stages wider than a clearance margin absorbs is no discretisation
                # error of the collocation (its stages keep the clearance): a finer mesh cannot help
                note = f"no re-solve: {why}"
                break
            worst = _drift_ratio(problem, res, sim, misses)
            k = 1 if margins is not None else _refinement(res, worst)
            if k > 1 and refined_from is not None and not worst <= 0.5 * refined_from[1]:
                note = (f"no re-solve: {why or 'the misses need a finer mesh'}; the drift did not shrink when the "
                        f"mesh was refined from {refined_from[0]} to {solver.st.N} intervals, so it is not the "
                        f"collocation's discretisation error")
                break
            if k > 1:
                n_new = solver.st.N * k
                refined_from = (solver.st.N, worst)
                if n_new > MAX_INTERVALS:
                    note = (f"no re-solve: the drift between plan and re-simulation needs {n_new} intervals "
                            f"(at most {MAX_INTERVALS})" + (f"; {why}" if why else ""))
                    break
                solver, cur = self._refined(problem, n_new)
                ts = time.perf_counter()
                x0 = refined_guess(self.mb, cur, solver.form, res, k)
                t_sim += time.perf_counter() - ts
                drifts = {}          # a new mesh, a new drift
                nxt = solver.solve(cur, pose, x0=x0, margins={k_: v for k_, v in res.margins.items()
                                                               if k_ not in solver.st.hard})
            elif margins is None:
                note = f"no re-solve: {why}"
                break
            else:
                nxt = solver.solve(cur, pose, x0=res.x, margins=margins, offsets=offsets)
            t_solve += nxt.timings["solve_s"]
            if nxt.status is not Status.SUCCESS:
                note = f"the re-solve {'on the refined mesh' if k > 1 else 'with tightened margins'} failed ({nxt.message})"
                rounds.append(dict(margins=dict(nxt.margins), misses=None, ipopt_status=nxt.ipopt_status,
                                   iterations=nxt.iterations, intervals=solver.st.N))
                break
            res = nxt
        if res.status is not Status.SUCCESS:      # the first solve failed: nothing to verify
            return res
        res.timings.update(solve_s=t_solve, resimulate_s=t_sim)
        n_re = sum(1 for r in rounds[1:] if r["misses"] is not None)
        res.verification = dict(verified=not misses, misses=misses, resolves=n_re, margins=dict(res.margins),
                                rounds=rounds, intervals=int(res.structure.N),
                                offsets={k: v.tolist() for k, v in res.offsets.items()})
        tight = ", ".join(_margin_phrase(k, v) for k, v in res.margins.items()
                          if k.startswith(("joint_rate:", "joint_angle:", "clearance")) or v != GUIDELINE_MARGIN)
        if res.offsets:
            tight = (f"planned against the re-simulation drift of {', '.join(res.offsets)}"
                     + (f", {tight}" if tight else ""))
        if res.structure.N != self.st.N:
            tight = f"mesh refined to {res.structure.N} intervals" + (f", {tight}" if tight else "")
        if misses:
            parts = [_resim.describe(m) for m in misses]
            if n_re:
                parts.append(f"after {n_re} re-solve(s) with tightened margins ({tight})")
            if note:
                parts.append(note)
            res.update(success=False, status=Status.NOT_VERIFIED,
                       message=f"approach solved ({res.ipopt_status}), but its independent re-simulation fails: "
                               + "; ".join(parts))
        elif n_re:
            res.message += f"; re-solved {n_re} time(s) with tightened margins ({tight}) until the re-simulation met them"
        return res

    def _refined(self, problem: PlanProblem, intervals: int):
        """(solver, problem) of ``problem`` on ``intervals`` intervals: same kernels (compiled ones come
        from the cache, N is not in their key), a new MX graph; built once per N."""
        from .problem import replace  # noqa: PLC0415

        if intervals not in self._refined_solvers:
            pb = replace(problem, horizon=replace(problem.horizon, intervals=intervals))
            self._refined_solvers[intervals] = (
                ApproachSolver(self.mb, pb, compile=self.compile, hessian=self.hessian, d=self.d, flags=self.flags,
                               fast=self._fast, **self._structure_kw), pb)
        return self._refined_solvers[intervals]

    def _explain(self, problem, res, guess, q_pose, T_guess):
        """Least-violation re-solve: which constraint group has to give, and by how much.

        First with the contact kept exact (limits and hard guidelines softened): "the horizon is
        too short for the torque limit" then reads as a torque excess. If even that fails (the
        target is out of reach, say), the contact conditions are softened too.
        """
        ts = time.perf_counter()
        base = self.form.x.unpack(guess)
        for mode in ("limits", "all"):
            solver, form, info = self._lv_solver(problem, mode)
            x0 = form.x.pack({k: v for k, v in base.items() if k in form.x.shapes})
            pv = _parameters(form, problem, q_pose, T_guess)
            lbx, ubx, lbg, ubg = _bounds(form, problem)
            sol = solver(x0=np.clip(x0, lbx, ubx), p=pv, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            st = solver.stats()["return_status"]
            if st in _IPOPT_SOLVED:
                break
        res.timings["least_violation_s"] = time.perf_counter() - ts
        res.least_violation_mode = mode
        xs = form.x.unpack(np.array(sol["x"]).ravel())
        viol = _report_violations(form, problem, xs)
        res.violations = viol
        res.least_violation_status = st
        first = res.ipopt_status
        if viol:
            parts = "; ".join(_describe(v, problem) for v in viol)
            res.update(success=False, status=Status.INFEASIBLE,
                       message=f"approach infeasible: {parts} (least-violation solve"
                               f"{' with the contact kept exact' if mode == 'limits' else ''}, Ipopt {st}; "
                               f"the exact problem stopped with {first})")
        else:
            res.update(success=False, status=Status.FAILED,
                       message=f"approach not solved (Ipopt {first}), although a least-violation solve "
                               f"needs no constraint to give (Ipopt {st}): retry with another horizon or guess")

    def _result(self, problem, form, x, pv, stats, fval) -> ApproachResult:
        mb, robot, st = self.mb, problem.robot, form.st
        xs = form.x.unpack(x)
        ps = form.p.unpack(pv)
        T = float(xs["T"][0, 0]) if st.free_time else float(ps["T"][0, 0])
        N = st.N
        t = np.linspace(0.0, T, N + 1)
        q, v, tau, s = xs["q"], xs["v"], xs["tau"], float(xs["s"][0, 0])
        r_c, J_c, _ = mb.point(robot.n)(q[:, -1], [s, 0.0])
        r_c = np.array(r_c).ravel()
        tg = problem.target
        tgt_T = np.array(tg.point_at(T))
        vrel = np.array(J_c @ v[:, -1]).ravel() - np.array(tg.velocity)
        p0, L0 = (np.array(z).ravel() for z in mb.momentum(q[:, 0], v[:, 0]))
        pT, LT = (np.array(z).ravel() for z in mb.momentum(q[:, -1], v[:, -1]))
        wheel = 0.0
        if robot.base.actuation == "reaction_wheel":  # the wheel takes -int tau_w dt of angular momentum
            wheel = -float(np.sum(tau[robot.actuated.index(2)]) * T / N)
        gl = _gl.evaluate(problem, q[:, -1], s, mb).reports
        clearance = None
        if problem.collision is not None:   # at the planned nodes (the re-simulation: on its dense grid)
            clearance = problem.collision.report_after(robot, t, q, problem.target,
                                                       (1.0 - problem.clearance_window()) * T,
                                                       exempt_links=problem.clearance_links())
        return ApproachResult(
            clearance=clearance,
            ipopt_status=stats["return_status"], iterations=int(stats["iter_count"]), t=t, T=T, q=q, v=v, tau=tau,
            a=xs["a"], t_stage=(t[:-1, None] + form.c[None, :] * T / N).ravel(), s=s, robot=robot,
            contact_point=r_c, target_point_T=tgt_T,
            contact_velocity_rel=vrel, objective=fval, structure=st,
            momentum={"linear_initial_Ns": p0.tolist(), "angular_initial_Nms": float(L0[0]),
                      "linear_final_Ns": pT.tolist(), "angular_final_Nms": float(LT[0]), "wheel_final_Nms": wheel,
                      "total_angular_final_Nms": float(LT[0]) + wheel},
            guidelines=gl)


def _tightened_margins(problem: PlanProblem, res, sim, misses: list[dict]) -> tuple[dict | None, str]:
    """Margins for a re-solve that absorb the drift the re-simulation showed, or (None, why not).

    For a missed hard guideline with planned residual r and re-simulated residual r_sim, the drift
    is |r_sim - r|; the new margin m holds the planned residual DRIFT_SAFETY drifts inside the
    band (equality: (1 - m) tol <= tol - 2 drift; bound: the NLP bounds the square, so
    sqrt(1 - m) (b + tol) <= b + tol - 2 drift), and at least doubles the old one. A joint rate
    that the re-simulation takes past its limit L by e (between the NLP's check points, held
    (1 - m) L) gets m' = 2 (m + e / L). None when a miss is neither (a joint angle or torque
    limit, the contact, the pose) or a margin would exceed MAX_MARGIN.
    """
    new = dict(res.margins)
    for m in misses:
        if not ((m["kind"] == "guideline" and m["name"] in new) or m["kind"] == "clearance"
                or (m["kind"] == "limit" and m["name"].startswith(("joint_rate:", "joint_angle:", "ic2_impulse")))):
            return None, f"{m['name']} is not a guideline or limit that a tighter margin can absorb"
    for m in misses:
        name = m["name"]
        if m["kind"] == "clearance":
            # the distance dips between the collocation stages: hold them 2 (margin + dip) farther apart
            margin = 2.0 * (new.get("clearance", 0.0) + m["amount"])
            if not margin <= MAX_CLEARANCE_MARGIN * max(problem.collision.clearance, 1e-3):
                return None, f"the clearance of {name} dips {m['amount']:.3g} m below the required one"
            new["clearance"] = margin
            continue
        if m["kind"] == "limit" and name.startswith("joint_angle:"):
            margin = 2.0 * (new.get(name, 0.0) + sim.limit_excess[name])
            if not margin <= MAX_ANGLE_MARGIN:
                return None, f"the angle of {name} overshoots its limit by {sim.limit_excess[name]:.3g} rad"
            new[name] = margin
            continue
        if m["kind"] == "limit" and name == "ic2_impulse":
            lim = problem.ic2_impulse_limit
            margin = 2.0 * (new.get(name, GUIDELINE_MARGIN) + sim.limit_excess[name] / lim)
            if not margin <= MAX_MARGIN:
                return None, f"the IC2 torque impulse overshoots its limit by {sim.limit_excess[name]:.3g} N m s"
            new[name] = margin
            continue
        if m["kind"] == "limit":
            L = problem.robot.links[problem.robot.joint_index(name.partition(":")[2])].rate_limit
            old = new.get(name, RATE_MARGIN)
            margin = 2.0 * (old + sim.limit_excess[name] / L)
            if not margin <= MAX_MARGIN:
                return None, f"the rate of {name} overshoots by {sim.limit_excess[name]:.3g} rad/s"
            new[name] = margin
            continue
        g = problem.guidelines[name]
        planned = np.asarray(res.guidelines[name].residual, dtype=float)
        drift = np.abs(np.asarray(sim.guidelines[name].residual, dtype=float) - planned)
        if name in BOUND_GUIDELINES:
            band = np.asarray(g.bound, dtype=float) + g.tolerance
            need = 1.0 - np.clip(1.0 - DRIFT_SAFETY * drift / np.maximum(band, 1e-300), 0.0, 1.0) ** 2
        else:
            need = DRIFT_SAFETY * drift / max(g.tolerance, 1e-300)
        margin = max(2.0 * new[name], float(np.max(need)))
        if not margin <= MAX_MARGIN:
            return None, (f"the drift of {name} between plan and re-simulation ({float(np.max(drift)):.3g} "
                          f"{_gl.UNITS.get(name, '-')}) needs a margin of {margin:.3g} of its tolerance band "
                          f"(at most {MAX_MARGIN:g})")
        new[name] = margin
    return new, ""


def _margin_phrase(name: str, value: float) -> str:
    if name == "clearance":
        return f"clearance {value:.3g} m above the required one"
    if name.startswith("joint_rate:"):
        return f"{name} {value:.3g} of its limit"
    if name.startswith("joint_angle:"):
        return f"{name} {value:.3g} rad inside its limits"
    return f"{name} {value:.3g} of its {'limit' if name == 'ic2_impulse' else 'band'}"


def _drift_ratio(problem: PlanProblem, res, sim, misses: list[dict]) -> float:
    """Largest DRIFT_SAFETY x |re-simulated - planned residual| / band over the missed hard guidelines."""
    worst = 0.0
    for m in misses:
        if m["kind"] != "guideline" or m["name"] not in res.guidelines:
            continue
        g = problem.guidelines[m["name"]]
        drift = np.abs(np.asarray(sim.guidelines[m["name"]].residual, float)
                       - np.asarray(res.guidelines[m["name"]].residual, float))
        band = (np.asarray(g.bound, float) + g.tolerance) if m["name"] in BOUND_GUIDELINES else g.tolerance
        worst = max(worst, float(np.max(DRIFT_SAFETY * drift / np.maximum(band, 1e-300))))
    return worst


def _drift(res, sim, name: str) -> np.ndarray:
    """Re-simulated minus planned residual of guideline ``name`` at the terminal state."""
    return (np.asarray(sim.guidelines[name].residual, dtype=float)
            - np.asarray(res.guidelines[name].residual, dtype=float))


def _drift_compensation(problem: PlanProblem, res, sim, misses: list[dict],
                        drifts: dict) -> tuple[dict | None, dict, str]:
    """Margins and offsets for a re-solve on the same mesh when the drift is wider than the band.

    The re-solve plans a missed equality guideline's residual r against the drift d = r_sim - r
    of this answer: its band becomes [-(1 - m) tol - d, (1 - m) tol - d], so that r + d, the
    re-simulated residual if the drift stays, is inside the tolerance. The drift does move with
    the answer: the margin m holds DRIFT_SAFETY x its change since the previous solve on this
    mesh (a quarter of the band before a change was seen). None (refine the mesh) when that
    change needs more than MAX_MARGIN, or a miss is of another kind than a guideline of this
    kind or a limit :func:`_tightened_margins` handles.
    """
    new, off = dict(res.margins), {k: v.copy() for k, v in res.offsets.items()}
    limits = [m for m in misses if m["kind"] in ("limit", "clearance")]
    if limits:
        lim_margins, why = _tightened_margins(problem, res, sim, limits)
        if lim_margins is None:
            return None, off, why
        new.update({k: v for k, v in lim_margins.items() if k not in problem.guidelines})
    for m in misses:
        if m["kind"] in ("limit", "clearance"):
            continue
        name = m["name"]
        if m["kind"] != "guideline" or name in BOUND_GUIDELINES or name not in res.guidelines:
            return None, off, f"{name} cannot be planned against the drift"
        tol = problem.guidelines[name].tolerance
        d = _drift(res, sim, name)
        if name in drifts:
            margin = max(new[name], DRIFT_SAFETY * float(np.max(np.abs(d - drifts[name]))) / max(tol, 1e-300))
        else:
            margin = max(new[name], 0.25)
        if not margin <= MAX_MARGIN:
            return None, off, (f"the drift of {name} between plan and re-simulation ({float(np.max(np.abs(d))):.3g} "
                               f"{_gl.UNITS.get(name, '-')}) changes by {float(np.max(np.abs(d - drifts[name]))):.3g} "
                               f"between re-solves: more than the band can absorb")
        new[name], off[name] = margin, d
    return new, off, ""


def _refinement(res, worst: float) -> int:
    """The factor k of a mesh refinement, when neither margins nor the drift compensation absorb
    the misses (a miss of the contact, of the terminal pose, a drift that changes by the band
    between re-solves: the collocation's discretisation error then is the size of the band). The error of a Radau
    IIA solution falls at least like h^(d+1) (the stage order; 2d - 1 at the nodes), so k is the
    smallest integer that brings the largest drift to a quarter of what REFINE_MARGIN absorbs
    (at least 2, at most MAX_REFINE). An integer k keeps the planned piecewise-constant torques
    representable on the new mesh (:func:`refined_guess`). ``worst``: :func:`_drift_ratio`.
    """
    ratio = worst / (0.25 * REFINE_MARGIN)
    order = res.structure.d + 1
    k = math.ceil(ratio ** (1.0 / order)) if ratio > 1.0 else 2
    return int(min(max(k, 2), MAX_REFINE))


def refined_guess(mb: Multibody, problem: PlanProblem, form: Formulation, res, k: int) -> np.ndarray:
    """Warm start on the mesh of k x as many intervals: the planned torques (each interval's held on
    its k sub-intervals) integrated from the initial state (solve_ivp on the explicit dynamics, as
    planner/resim.py does), the nodes and stage accelerations read off that trajectory, the contact
    distance and T of ``res``. Dynamically consistent up to the new mesh's own (smaller) error."""
    from scipy.integrate import solve_ivp  # noqa: PLC0415

    robot, st = problem.robot, form.st
    nv, d, c = robot.nv, st.d, np.asarray(form.c)
    tk, tau = np.asarray(res.t, float), np.asarray(res.tau, float)
    N = tau.shape[1]
    fd = mb.fd
    w0 = np.zeros((3, robot.n + 1))

    def acc(q, v, u):
        return np.asarray(fd(q, v, u, w0)).ravel()

    def rhs(_t, y, u):
        return np.concatenate([y[nv:], acc(y[:nv], y[nv:], u)])

    Q, V = np.zeros((nv, N * k + 1)), np.zeros((nv, N * k + 1))
    A = np.zeros((nv, d * N * k))
    y = np.concatenate([problem.state.q, problem.state.v])
    for K in range(N):
        t0, t1 = tk[K], tk[K + 1]
        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True,
                        args=(tau[:, K],))
        h = (t1 - t0) / k
        for j in range(k):
            i = K * k + j
            Q[:, i], V[:, i] = np.split(sol.sol(t0 + j * h) if j else y, 2)
            for l, cl in enumerate(c):
                z = sol.sol(min(t0 + (j + cl) * h, t1))
                A[:, d * i + l] = acc(z[:nv], z[nv:], tau[:, K])
        y = sol.y[:, -1]
    Q[:, -1], V[:, -1] = y[:nv], y[nv:]
    vals = {"q": Q, "v": V, "a": A, "tau": np.repeat(tau, k, axis=1), "s": res.s}
    if st.free_time:
        vals["T"] = res.T
    return form.x.pack(vals)


def plan_approach(mb: Multibody, problem: PlanProblem, pose, *, verify: bool = True, **kw) -> ApproachResult:
    """Stage 2: plan the approach of ``problem`` warm-started from the stage-1 ``pose``.

    With ``verify`` (the default) the answer is re-simulated and re-solved with tightened margins
    until the re-simulation meets every hard guideline (:meth:`ApproachSolver.solve_verified`).
    Keeps one :class:`ApproachSolver` per (robot, structure) in memory, and the compiled NLP on
    disk, so repeated calls only solve. ``kw`` goes to :class:`ApproachSolver`.
    """
    key = (mb.robot, structure_of(problem, d=kw.get("d", 3)), tuple(sorted(kw.items())),
           repr((problem.robot.base, problem.robot.links)), problem.solver,
           # the terminal kernel depends on the joint modes (impact model) and on IC2 (its torque-impulse row)
           problem.impact_mode.joint_modes(problem.robot.n), problem.impact_mode.is_ic2)
    solver = STORE.get("approach_solver", key, lambda: ApproachSolver(mb, problem, **kw))
    return solver.solve_verified(problem, pose) if verify else solver.solve(problem, pose)
