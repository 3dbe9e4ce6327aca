"""Stage 1: the impact pose NLP.

Decision variables (named blocks, see :class:`Blocks`): the base CM position
``base_xy`` (fixed by its bounds unless the problem frees it), the base attitude
``theta_b``, the joint angles ``qj``, the contact distance ``s`` on the last link,
and one non-negative slack per guideline residual (held at zero by its bounds
when the guideline is hard). Constraints: the contact point [s, 0] of the last
link coincides with the target point; the base CM and the inboard joints lie on
the outward side of the target's surface; each guideline residual
(:mod:`planner.guidelines`) stays within its tolerance up to its slack; in IC2
mode the torque impulses respect ``torque_limit * duration``.

Objective: sum_i w_i Omega~_i^2 with the exact multibody impulse model
(``Multibody.impact`` called on the symbols, eq. 9's Omega~ from the
Newton-Euler reaction impulses), plus w_b (m_b |dv_b| / |P|)^2, plus the soft
guidelines' weighted slacks, plus a small centring term on the equality
residuals so the pose sits in the middle of a tolerance band rather than at an
arbitrary point of it.

The NLP's structure depends only on the robot's structure (number of links, base
actuation) and the joint modes: every number of the problem (the robot's masses,
inertias and lengths, target, normal, impulse, tolerances, bounds, weights, hard or
soft) is a parameter or a bound. It is built once with SX; compiled, its kernels (one
copy's f, g, gradient, Jacobian and Hessian, :data:`POSE_UNITS`) are generated as C in
two files compiled in parallel and cached on disk by the structure
(:mod:`planner.kernels`), and the single-start and stacked NLPs are MX graphs over them.
One library serves every start, problem and robot of the structure.

Search (:mod:`planner.pose_starts`): one start in every family of sign patterns of the normal
links (x the last link's two orientations along the target surface) that is not proven to hold
no feasible pose; each start meets normal_links, normal_impact and the contact exactly.

Speed: Ipopt's own per-iteration and per-solve overhead dominates this small NLP, so the exact
formulation solves the starts in chunks of :data:`STACK_SIZE`: one NLP made of K independent
copies of the pose problem (a ``map`` of the single-start function over the copies,
block-diagonal derivatives, objectives summed), compiled once per robot structure whatever the
number of starts (the last chunk is padded with repeats; a chunk of at most :data:`SOLO_MAX`
starts is solved one start at a time instead). Because one infeasible copy would make Ipopt
declare the whole stack infeasible, the stacked pass is *elastic*: every hard guideline and the
geometric constraints get an l1-penalised slack (weight :data:`ELASTIC_WEIGHT`, an exact
penalty), so each copy either reaches a pose with zero slacks (a solution of the hard problem)
or its least violation. The candidate copies are re-verified independently exactly as a
single-start solve's, in order of objective, until the best and the runner-up are found; the
best is first re-solved alone on the hard problem (the stacked pass stops early: Ipopt scales
its objective down by the gradient of the 1e5 slack weights, so Omega~^2 ~ 1e-12 lies below its
stopping test). Once a verified pose's objective terms
are at their floor (:data:`OBJECTIVE_FLOOR`), the chunks not yet solved are skipped. If a
stacked solve does not converge, its starts are solved one at a time. The least-violation
re-solves for infeasible problems are stacked the same way. The ``naive`` formulation (the
benchmark baseline) is always one hard solve per start.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca
import numpy as np

from dynamics.errors import PreimpactError
from dynamics.store import STORE
from dynamics.kinematics import body_origins, body_point
from dynamics.multibody import Multibody, parametric

from . import guidelines as G
from .kernels import load_kernels, nlp_kernel_builder, nlp_kernel_units, source_digest, stacked_kernel_nlp, stacked_nlp
from .pose_starts import Search, search_starts
from .problem import BOUND_GUIDELINES, DESIGN_GUIDELINES, PlanProblem
from .result import PoseResult
from .vocabulary import Status

#: Weight of the centring term on equality residuals (dimensionless, small next to Omega~^2).
CENTRING_WEIGHT = 1e-4
#: Penalty on the slacks of the hard guidelines when they are relaxed to find the least violation.
RELAX_WEIGHT = 1e4
#: Penalty on the hard guidelines' slacks in the stacked elastic pass. Larger than RELAX_WEIGHT:
#: with 1e4 some copies stopped at a local minimum of objective + penalty with a slack open where
#: the hard solve from the same start met every guideline (and the free-base copies needed up to
#: 200 iterations); 1e5 matched the per-start outcome on the random targets tried.
ELASTIC_WEIGHT = 1e5
#: Ipopt options of the pose NLP (max_iter and tol come from the problem's solver section).
#: The adaptive barrier update took fewer iterations than the monotone one on the Table 1 problems.
#: No objective scaling below a gradient of 1e6: the soft guidelines' slack weights (1e3) alone
#: would make Ipopt scale the objective by 0.1, and Omega~^2 ~ 1e-12 then sits below its
#: stopping test (a CoP pose stopped at Omega~ ~ 1e-6 instead of ~ 1e-10).
IPOPT_OPTIONS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.acceptable_tol": 1e-8,
                 "ipopt.mu_strategy": "adaptive", "ipopt.bound_relax_factor": 1e-10,
                 "ipopt.nlp_scaling_max_gradient": 1e6}
#: Ipopt return statuses accepted as a converged solve.
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Options of the stacked elastic NLP on top of IPOPT_OPTIONS. No bound relaxation: the opened
#: slacks carry a weight of ELASTIC_WEIGHT, and a slack relaxed to -1e-10 below its bound would
#: lower the objective by ~1e-6 per slack, more than the whole objective of a CoP pose (~1e-7),
#: and so shift the pose within its tolerance band.
BATCH_OPTIONS = {"ipopt.bound_relax_factor": 0.0, "ipopt.nlp_scaling_max_gradient": 100.0}


class Blocks:
    """Named blocks of a stacked vector (decision variables, parameters or constraints).

    ``add`` registers a block and returns its symbol (or stores an expression); ``stack``
    returns the stacked vector; ``split`` maps a numeric stacked vector back to named arrays;
    ``pack`` builds a numeric stacked vector from named values. No caller indexes by position.
    """

    def __init__(self, kind: str = "x"):
        self.kind = kind
        self._items: list[tuple[str, object]] = []
        self._sizes: list[tuple[str, int]] = []  # sizes kept apart: numel() on SX is slow in a solve loop

    def add(self, name: str, size_or_expr) -> ca.SX:
        if isinstance(size_or_expr, int):
            expr = ca.SX.sym(f"{self.kind}_{name}", size_or_expr)
        else:
            expr = ca.reshape(ca.SX(size_or_expr), -1, 1)
        self._items.append((name, expr))
        self._sizes.append((name, int(expr.numel())))
        return expr

    def names(self) -> list[str]:
        return [n for n, _ in self._items]

    def size(self, name: str) -> int:
        return dict(self._sizes)[name]

    def stack(self) -> ca.SX:
        return ca.vertcat(*[e for _, e in self._items])

    def split(self, vec) -> dict[str, np.ndarray]:
        vec = np.asarray(vec, dtype=float).ravel()
        out, k = {}, 0
        for name, m in self._sizes:
            out[name] = vec[k:k + m]
            k += m
        return out

    def pack(self, values: dict, default: float = 0.0) -> np.ndarray:
        parts = []
        for name, m in self._sizes:
            v = np.asarray(values.get(name, default), dtype=float).ravel()
            parts.append(v if v.size == m else np.full(m, v[0]) if v.size == 1 else np.broadcast_to(v, (m,)))
        return np.concatenate(parts) if parts else np.zeros(0)


#: Slack blocks: one per guideline residual group plus the geometric constraints.
SLACKS = ("reach", "outside", "normal_links", "normal_impact", "cop", "omega_bound", "base_jump",
          "base_rate_jump", "ic2_limit")


@dataclass
class PoseNLP:
    """A built (and possibly compiled) stage-1 NLP for one robot and joint-mode set."""

    solver: ca.Function
    x: Blocks
    p: Blocks
    g: Blocks
    build_time: float
    compiled: bool
    cache_hit: bool
    #: The K-start stacked (elastic) NLP, exact formulation only; None for the naive one.
    batch: ca.Function | None = None
    #: Number of starts K the stacked NLP holds (its copies are split with :func:`_split_batch`).
    batch_size: int = 0
    #: The single-start objective f(x, p) mapped over the K copies (x: nx x K, f: 1 x K), to score them.
    objective: ca.Function | None = None
    #: Compiled kernels: :func:`planner.kernels.load_kernels`'s info (units, flags, sizes, times).
    build_info: dict | None = None


def structure_key(problem: PlanProblem) -> tuple:
    """What the pose NLP's graph depends on: the robot's structure and the joint modes, never its numbers
    (those are the ``robot`` parameter block)."""
    return (problem.robot.structure_key(), problem.impact_mode.joint_modes(problem.robot.n),
            problem.impact_mode.is_ic2)


def naive_impact_terms(problem: PlanProblem, q, s, P, robot=None) -> dict:
    """The impulse model written the naive way: dv = inv(M) G with M inverted symbolically.

    Same physics as :meth:`Multibody.impact` (free or IC2-actuated joints; locked joints need
    the constrained solve and are not offered here). Used only as the benchmark baseline.
    ``robot``: the robot the expressions use (default ``problem.robot``; a parametric stand-in
    in the NLP).
    """
    from dynamics.impulse import contact_wrench, effective_torque_impulse, ic2_torque_impulse
    from dynamics.inertia import mass_matrix
    from dynamics.kinematics import angular_jacobian, cm_positions
    from dynamics.reactions import backward_pass

    robot = problem.robot if robot is None else robot
    modes = problem.impact_mode.joint_modes(robot.n)
    if "locked" in modes:
        raise PoseError("the naive formulation does not model locked joints")
    p = ca.vertcat(s, 0)
    dtau = ic2_torque_impulse(robot, q, p, P) if problem.impact_mode.is_ic2 else ca.DM.zeros(len(robot.actuated))
    Jc = ca.jacobian(body_point(robot, q, robot.n, p), q)
    G = Jc.T @ P + effective_torque_impulse(robot, modes, dtau)
    dv = ca.inv(mass_matrix(robot, q)) @ G
    dvc = [ca.jacobian(c, q) @ dv for c in cm_positions(robot, q)]
    dw = [angular_jacobian(robot, b) @ dv for b in range(robot.n + 1)]
    N, _, T = backward_pass(robot, q, dvc, dw, contact_wrench(robot, q, robot.n, p, P))
    omega_sq = ca.vertcat(*[ca.dot(N[:, i], N[:, i]) for i in range(robot.n)]) / ca.dot(P, P)
    return dict(dv=dv, N=N, omega_sq=omega_sq, dtau=dtau, T=T)


def stage1_graph(problem: PlanProblem, pmb, *, naive=None) -> SimpleNamespace:
    """The blocks, rows and objective terms of stage 1 that the pose NLP (:func:`build_nlp`) and the
    robust NLP (:mod:`planner.robust`) share, on the parametric model ``pmb``.

    Returns a namespace with the blocks ``x``, ``p``, ``g`` (callers may append their own after these),
    the symbols ``q``, ``s``, ``normal``, ``impulse``, ``w_omega``, the guideline residuals ``res`` and
    impact terms ``terms`` (:func:`planner.guidelines.residual_expressions`), and ``f_rest``: the
    objective without the Omega~ term (base jump, slack penalties, centring). ``naive(q, s, normal,
    impulse)``, when given, supplies the impact terms (the baseline formulation).
    """
    robot = pmb.model
    n = robot.n
    x, p, g = Blocks("x"), Blocks("p"), Blocks("g")
    base_xy = x.add("base_xy", 2)
    theta_b = x.add("theta_b", 1)
    qj = x.add("qj", n)
    s = x.add("s", 1)
    sizes = dict(reach=2, outside=n, normal_links=max(n - 1, 0), normal_impact=1, cop=1, omega_bound=n,
                 base_jump=1, base_rate_jump=1, ic2_limit=len(robot.actuated) if problem.impact_mode.is_ic2 else 0)
    sl = {name: x.add(f"slack_{name}", sizes[name]) for name in SLACKS}

    target = p.add("target", 2)
    normal = p.add("normal", 2)
    impulse = p.add("impulse", 1)
    w_omega = p.add("w_omega", n)
    w_base = p.add("w_base", 1)
    w_slack = {name: p.add(f"w_{name}", 1) for name in SLACKS}
    w_centre = p.add("w_centre", 1)
    p_cm = p.add("cm_target", 2)
    p.add("robot", pmb.theta)

    q = ca.vertcat(base_xy, theta_b, qj)
    terms = naive(q, s, normal, impulse) if naive is not None else None
    res, terms = G.residual_expressions(pmb, problem, q, s, normal, impulse, terms=terms)
    contact = body_point(robot, q, n, ca.vertcat(s, 0))

    # Geometric constraints (hard unless relaxed): contact at the target, robot outside the target.
    g.add("reach_lo", contact - target + sl["reach"])
    g.add("reach_hi", contact - target - sl["reach"])
    origins = body_origins(robot, q)  # base CM, joints 1..n
    side = [ca.dot(origins[k] - target, normal) for k in range(n)]  # base CM and joints 1..n-1
    g.add("outside", ca.vertcat(*side) + sl["outside"])
    # System CM placement (active only for base position "cm"; infinite bounds otherwise).
    g.add("cm", pmb.system_cm(q=q, **pmb.params_in)["c"] - p_cm)
    # Equality-type guidelines: -tol <= r + slack and r - slack <= tol.
    for name in ("normal_links", "normal_impact", "cop"):
        r = res[name]
        if r.numel() == 0:
            continue
        g.add(f"{name}_lo", r + sl[name])
        g.add(f"{name}_hi", r - sl[name])
    # Bound-type guidelines on squared quantities: value^2 - slack <= (bound + tol)^2.
    for name in BOUND_GUIDELINES:
        g.add(name, res[f"{name}_sq"] - sl[name])
    if problem.impact_mode.is_ic2:
        g.add("ic2_limit_lo", terms["dtau"] + sl["ic2_limit"])
        g.add("ic2_limit_hi", terms["dtau"] - sl["ic2_limit"])

    f_rest = w_base * robot.base.mass ** 2 * res["base_jump_sq"] / impulse ** 2
    for name in SLACKS:
        if sl[name].numel():
            f_rest += w_slack[name] * ca.sum1(sl[name])
    f_rest += w_centre * (ca.sumsqr(res["normal_links"]) + ca.sumsqr(res["normal_impact"])
                          + ca.sumsqr(res["cop"]) / robot.links[-1].length ** 2)
    return SimpleNamespace(x=x, p=p, g=g, q=q, s=s, normal=normal, impulse=impulse, w_omega=w_omega, res=res,
                           terms=terms, f_rest=f_rest)


def build_nlp(problem: PlanProblem, mb: Multibody | None = None, *, compile: bool | None = None,
              formulation: str = "exact", stacked: bool = True) -> PoseNLP:
    """The stage-1 NLP for ``problem``'s robot and joint modes (in-memory and on-disk cached).

    The graph is built on :func:`dynamics.multibody.parametric`: the robot's numbers are the
    parameter block ``robot`` (packed by :func:`_bounds`), so the NLP and its compiled code serve
    every robot of the same structure (:func:`structure_key`).

    Parameters
    ----------
    mb : Multibody, optional
        Not used by the graph (kept for callers that hold the problem's numeric Multibody).
    compile : bool, optional
        Generate C and compile it (default: ``problem.solver.compile``); False interprets SX.
    formulation : {"exact", "naive"}
        ``exact``: Multibody.impact (LDL^T solve) called on the symbols. ``naive``: the
        benchmark baseline, :func:`naive_impact_terms` (M inverted symbolically).
    stacked : bool
        Exact formulation only: also build the K-start stacked elastic NLP (``batch``) that
        :func:`solve_pose` solves first. False: single-start NLP only (one solve per start,
        as the naive formulation always does; kept for benchmarks and comparisons).
    """
    compile = problem.solver.compile if compile is None else compile
    if formulation not in ("exact", "naive"):
        raise PoseError(f"formulation must be exact or naive, got {formulation!r}")
    # Ipopt options are part of the in-memory key; the compiled code (on disk) does not depend on them.
    n_starts = _n_starts(problem) if formulation == "exact" and stacked else 0
    key = structure_key(problem) + (compile, formulation, problem.solver.max_iter, problem.solver.tol, n_starts)
    if STORE.has("pose_nlp", key):
        nlp = STORE.get("pose_nlp", key, None)
        return PoseNLP(nlp.solver, nlp.x, nlp.p, nlp.g, 0.0, nlp.compiled, True, nlp.batch, nlp.batch_size,
                       nlp.objective, nlp.build_info)
    t0 = time.perf_counter()
    # The graph is built on the parametric model: the robot's numbers are the parameter block
    # "robot", so every robot of this structure shares the NLP and its compiled code.
    pmb = parametric(problem.robot)
    robot = pmb.model
    naive = (lambda q, s, normal, impulse: naive_impact_terms(problem, q, s, impulse * normal, robot)) \
        if formulation == "naive" else None
    gr = stage1_graph(problem, pmb, naive=naive)
    x, p, g = gr.x, gr.p, gr.g
    f = ca.dot(gr.w_omega, gr.res["omega_bound_sq"]) + gr.f_rest

    nlp = {"x": x.stack(), "p": p.stack(), "f": f, "g": g.stack()}
    opts = dict(IPOPT_OPTIONS, **{"ipopt.max_iter": problem.solver.max_iter, "ipopt.tol": problem.solver.tol})
    batch_opts = dict(opts, **BATCH_OPTIONS)
    compiled, hit, info = False, False, {}
    batch, objective = None, None
    if compile:
        lib_key = source_digest("pose", formulation, structure_key(problem))
        kern, info = load_kernels(POSE_UNITS, nlp_kernel_builder(nlp, "pose"), "pose", lib_key)
        solver = stacked_kernel_nlp(kern, nlp, 1, opts, "pose", "pose")
        if n_starts:
            batch = stacked_kernel_nlp(kern, nlp, n_starts, batch_opts, "pose_batch", "pose")
            xs, ps = ca.MX.sym("x", nlp["x"].numel(), n_starts), ca.MX.sym("p", nlp["p"].numel())
            fk = kern["pose_fg"].map(n_starts, [False, True], [False, False], {})(xs, ps)[0]
            objective = ca.Function("pose_objective", [xs, ps], [fk], ["x", "p"], ["f"])
        compiled, hit = True, info["cached"]
    else:
        solver = ca.nlpsol("pose", "ipopt", nlp, opts)
        if n_starts:
            batch = stacked_nlp(nlp, n_starts, batch_opts, "pose")
            objective = ca.Function("pose_objective", [nlp["x"], nlp["p"]], [f], ["x", "p"], ["f"]).map(
                n_starts, [False, True], [False], {})
    built = PoseNLP(solver, x, p, g, time.perf_counter() - t0, compiled, hit, batch, n_starts, objective, info)
    return STORE.get("pose_nlp", key, lambda: built)


#: Copies in the stacked NLP. The starts are solved in chunks of this many (the last chunk
#: padded with repeats), so the compiled stack depends on the robot's structure only, never on
#: how many families a problem's target leaves; see the README's stage-1 search section.
STACK_SIZE = 8


#: A chunk of at most this many starts is solved one start at a time on the hard problem
#: instead (the stack would be mostly padding; one start alone needs no elastic slacks).
SOLO_MAX = 2


def _n_starts(problem: PlanProblem) -> int:
    """Copies K of the stacked NLP (:data:`STACK_SIZE`; the search solves its starts in chunks of K)."""
    return STACK_SIZE





def _stack_batch(blocks: list[np.ndarray]) -> np.ndarray:
    """Numeric vectors of the K copies -> the stacked NLP's vector (copy k = column k)."""
    return np.concatenate([np.asarray(b, dtype=float).ravel() for b in blocks])


def _split_batch(vec, k: int) -> list[np.ndarray]:
    """The stacked NLP's vector -> the K copies' vectors (inverse of :func:`_stack_batch`)."""
    return list(np.asarray(vec, dtype=float).reshape(k, -1))


#: Stage-1 kernels by translation unit (planner.kernels.nlp_kernel_units: the Hessian alone, the rest together).
POSE_UNITS = nlp_kernel_units("pose")





# ---------------------------------------------------------------------- numbers
def _bounds(problem: PlanProblem, nlp: PoseNLP, relax: frozenset[str] = frozenset(), cm=None,
            weight: float = RELAX_WEIGHT):
    """lbx, ubx, lbg, ubg and the parameter vector for one solve.

    ``relax`` names the hard guidelines (and "reach"/"outside") whose slack is opened;
    ``cm`` is :func:`cm_target` when the caller has it already (computed here otherwise);
    ``weight`` is the penalty on the opened slacks.
    """
    gl = problem.guidelines
    links = problem.robot.links
    x0b = np.asarray(problem.state.q[0:2], dtype=float)
    if problem.base.position == "fixed":
        bxy_lo = bxy_hi = x0b
    elif problem.base.position in ("free", "cm"):
        bxy_lo, bxy_hi = np.full(2, -np.inf), np.full(2, np.inf)
    else:
        (xl, xh), (yl, yh) = problem.base.box
        bxy_lo, bxy_hi = np.array([xl, yl]), np.array([xh, yh])
    lbx = dict(base_xy=bxy_lo, theta_b=-np.inf, qj=np.array([l.q_min for l in links]), s=problem.contact.s_min)
    ubx = dict(base_xy=bxy_hi, theta_b=np.inf, qj=np.array([l.q_max for l in links]), s=problem.contact.s_max)
    weights = {}
    for name in SLACKS:
        present = name in gl or name in ("reach", "outside", "ic2_limit")
        soft = (name in gl and not gl[name].hard) or name in relax
        lbx[f"slack_{name}"] = 0.0
        # An absent guideline's slack is pinned at 0; its constraint rows get infinite bounds below.
        ubx[f"slack_{name}"] = np.inf if (present and soft) else 0.0
        if name in relax:
            weights[f"w_{name}"] = weight
        else:
            weights[f"w_{name}"] = gl[name].weight if name in gl else 0.0

    inf = np.inf
    lbg: dict = {"reach_lo": 0.0, "reach_hi": -inf, "outside": 0.0}
    ubg: dict = {"reach_lo": inf, "reach_hi": 0.0, "outside": inf}
    cm_on = problem.base.position == "cm"
    lbg["cm"], ubg["cm"] = (0.0, 0.0) if cm_on else (-inf, inf)
    for name in ("normal_links", "normal_impact", "cop"):
        tol = gl[name].tolerance if name in gl else inf
        lbg[f"{name}_lo"], ubg[f"{name}_lo"] = -tol, inf
        lbg[f"{name}_hi"], ubg[f"{name}_hi"] = -inf, tol
    for name in BOUND_GUIDELINES:
        lbg[name] = -inf
        ubg[name] = (np.asarray(gl[name].bound) + gl[name].tolerance) ** 2 if name in gl else inf
    if problem.impact_mode.is_ic2:
        lim_ic2 = problem.ic2_impulse_limit
        lbg["ic2_limit_lo"], ubg["ic2_limit_lo"] = -lim_ic2, inf
        lbg["ic2_limit_hi"], ubg["ic2_limit_hi"] = -inf, lim_ic2
    par = dict(target=problem.target.point_at(contact_time(problem)), normal=problem.target.normal,
               impulse=problem.impact.impulse,
               w_omega=problem.objective.omega_weights, w_base=problem.objective.base_jump_weight,
               w_centre=CENTRING_WEIGHT, cm_target=cm_target(problem) if cm is None else cm,
               robot=problem.robot.parameter_values(), **weights)
    return (nlp.x.pack(lbx), nlp.x.pack(ubx), nlp.g.pack(lbg), nlp.g.pack(ubg), nlp.p.pack(par))


def cm_target(problem: PlanProblem, mb: Multibody | None = None) -> np.ndarray:
    """Where momentum conservation puts the system CM at contact: c0 + p0 / m_total * T (m).

    T is the fixed horizon, or the middle of [t_min, t_max] for a free final time (stage 2
    re-optimises the terminal pose for the time it finds).
    """
    mb = mb if mb is not None else numeric_multibody(problem)
    q0, v0 = problem.state.q, problem.state.v
    c0 = np.array(mb.system_cm(q0)).ravel()
    p0 = np.array(mb.momentum(q0, v0)[0]).ravel()
    return c0 + p0 / problem.robot.total_mass * contact_time(problem)


def contact_time(problem: PlanProblem) -> float:
    """The contact time stage 1 assumes (s): the fixed horizon, or the middle of [t_min, t_max].

    It places a moving target (``target.velocity``) and the drifting system CM; stage 2
    re-optimises the terminal pose for the time it actually finds.
    """
    h = problem.horizon
    return h.t_min if h.fixed else 0.5 * (h.t_min + h.t_max)


def numeric_multibody(problem: PlanProblem) -> Multibody:
    """The numeric Multibody of ``problem.robot`` (its numbers folded in), built once per robot (STORE)."""
    return STORE.get("multibody_numeric", problem.robot, lambda: Multibody(problem.robot))


def search(problem: PlanProblem, mb: Multibody | None = None) -> Search:
    """Every start of the stage-1 search, one family per sign pattern (:mod:`planner.pose_starts`)."""
    mb = mb if mb is not None else numeric_multibody(problem)
    cm = cm_target(problem, mb) if problem.base.position == "cm" else None
    return search_starts(problem, np.asarray(problem.target.point_at(contact_time(problem)), dtype=float), cm)


def starting_points(problem: PlanProblem, mb: Multibody, *, complete: bool = False) -> list[tuple[str, dict]]:
    """(label, initial guess) of the main search: a start in every family not proven infeasible.

    ``complete``: also one start of every pruned family (the least-violation search).
    See :mod:`planner.pose_starts` for how the starts are built and why the pruning is safe.
    """
    found = search(problem, mb)
    return [(s.label, s.guess) for s in (found.starts if complete else found.candidates)]


def _solve_once(problem, nlp, x0, bounds):
    lbx, ubx, lbg, ubg, par = bounds
    t0 = time.perf_counter()
    sol = nlp.solver(x0=np.clip(x0, lbx, ubx), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=par)
    dt = time.perf_counter() - t0
    st = nlp.solver.stats()
    # Ipopt relaxes the bounds by bound_relax_factor, so a soft slack can end at -1e-10 and, with its
    # weight of 1e3, make the reported objective of a CoP pose -2e-7; as for the stacked copies, the
    # pose is the solution projected onto the bounds and its objective is evaluated there.
    x = np.clip(np.array(sol["x"]).ravel(), lbx, ubx)
    f = float(sol["f"])
    if nlp.objective is not None:
        f = float(np.array(nlp.objective(np.tile(x[:, None], (1, nlp.batch_size)), par)).ravel()[0])
    return dict(x=nlp.x.split(x), f=f, status=st["return_status"], iterations=int(st["iter_count"]), time=dt)


def _elastic_set(problem: PlanProblem) -> frozenset[str]:
    """Slacks opened in the stacked pass: every hard guideline, reach, outside (and the IC2 limit)."""
    hard = [k for k, g in problem.guidelines.items() if g.hard and k not in DESIGN_GUIDELINES]
    return frozenset(hard + ["reach", "outside"] + (["ic2_limit"] if problem.impact_mode.is_ic2 else []))


#: A stacked copy whose opened slacks all stay below this is verified as a candidate pose; the
#: others sit at a least violation (a slack that large can only come from an unmet constraint,
#: and the independent re-verification, not this screen, decides success).
ELASTIC_ZERO = 1e-6


def _stacked_runs(problem, nlp, starts, opened, weights, proj_bounds, cm, screen, stop=None):
    """Solve ``starts`` [(label, packed x0)] in chunks of the stacked elastic NLP.

    ``opened`` names the slacks opened in the stacked pass, ``weights`` their penalties;
    ``proj_bounds`` are the bounds of the problem the copies answer (the hard problem, or a
    relaxed one): each copy is projected onto them (slacks that must be closed back to 0: at
    most round-off for a copy that closed them) and scored with their parameters. A copy is a
    ``candidate`` when every slack in ``screen`` stayed below :data:`ELASTIC_ZERO`; the
    independent verification decides the rest. A chunk of at most :data:`SOLO_MAX` starts, or one
    whose stacked solve does not converge,
    is re-solved one start at a time on ``proj_bounds``. ``stop(runs)``, called after each
    chunk, ends the pass early when it returns True (the caller resumes with the rest if needed).

    Returns (runs [(label, run)] in the order of ``starts``, as many as were solved, Ipopt
    iterations, Ipopt solves).
    """
    k = nlp.batch_size
    lbx_h, ubx_h, _, _, par_h = proj_bounds
    elastic = None
    runs, iters, solves = [], 0, 0
    for c0 in range(0, len(starts), k):
        chunk = starts[c0:c0 + k]
        if len(chunk) <= SOLO_MAX:  # a stack would be mostly padding: solve these alone
            for label, g in chunk:
                run = _solve_once(problem, nlp, g, proj_bounds)
                iters += run["iterations"]
                solves += 1
                runs.append((label, dict(run, candidate=True)))
            if stop is not None and c0 + k < len(starts) and stop(runs):
                break
            continue
        if elastic is None:
            lbx, ubx, lbg, ubg, par = _bounds(problem, nlp, frozenset(opened), cm, ELASTIC_WEIGHT)
            named = nlp.p.split(par)
            for name, w in weights.items():
                named[f"w_{name}"] = np.full(named[f"w_{name}"].size, w)
            elastic = lbx, ubx, lbg, ubg, nlp.p.pack(named)
        lbx, ubx, lbg, ubg, par = elastic
        guesses = [np.clip(g, lbx, ubx) for _, g in chunk]
        guesses += [guesses[-1]] * (k - len(guesses))  # padding: repeats, dropped below
        t0 = time.perf_counter()
        sol = nlp.batch(x0=_stack_batch(guesses), lbx=_stack_batch([lbx] * k), ubx=_stack_batch([ubx] * k),
                        lbg=_stack_batch([lbg] * k), ubg=_stack_batch([ubg] * k), p=par)
        dt = time.perf_counter() - t0
        st = nlp.batch.stats()
        iters += int(st["iter_count"])
        solves += 1
        if st["return_status"] not in _CONVERGED:
            for label, g in chunk:
                run = _solve_once(problem, nlp, g, proj_bounds)
                iters += run["iterations"]
                solves += 1
                runs.append((label, dict(run, candidate=True)))
            continue
        raw = _split_batch(sol["x"], k)[:len(chunk)]
        copies = [np.clip(xk, lbx_h, ubx_h) for xk in raw]
        cols = copies + [copies[-1]] * (k - len(copies))
        f_proj = np.array(nlp.objective(np.column_stack(cols), par_h)).ravel()
        for (label, _), xk, xh, fk in zip(chunk, raw, copies, f_proj):
            sl = nlp.x.split(xk)
            worst = max([float(np.max(sl[f"slack_{name}"])) for name in screen if sl[f"slack_{name}"].size] + [0.0])
            runs.append((label, dict(x=nlp.x.split(xh), f=float(fk), status=st["return_status"],
                                     iterations=int(st["iter_count"]), time=dt, batched=True,
                                     candidate=worst <= ELASTIC_ZERO)))
        if stop is not None and c0 + k < len(starts) and stop(runs):
            break
    return runs, iters, solves


def _pose_result(problem, mb, run, label, timings) -> PoseResult:
    xs = run["x"]
    q = np.concatenate([xs["base_xy"], xs["theta_b"], xs["qj"]])
    s = float(xs["s"][0])
    ev = G.evaluate(problem, q, s, mb)
    rep, terms = ev.reports, ev.terms
    contact = np.array(mb.point(problem.robot.n)(q, [s, 0.0])[0]).ravel()
    tgt = np.asarray(problem.target.point_at(contact_time(problem)))
    reach = float(np.linalg.norm(contact - tgt))
    origins = np.array(mb.fk(q)[0]).reshape(2, problem.robot.n, order="F")
    side = [float(np.dot(np.asarray(c) - tgt, problem.target.normal))
            for c in [q[0:2]] + [origins[:, k] for k in range(problem.robot.n - 1)]]
    lim = problem.ic2_impulse_limit
    ic2_excess = float(np.max(np.abs(terms["dtau"]))) - lim if problem.impact_mode.is_ic2 else -math.inf
    geometric_ok = reach <= 1e-7 and min(side) >= -1e-7 and ic2_excess <= 1e-9
    hard_ok = all(r.met for r in rep.values() if r.hard)
    converged = run["status"] in _CONVERGED
    return PoseResult(
        success=bool(converged and geometric_ok and hard_ok), status=Status.SUCCESS, message="", robot=problem.robot,
        ipopt_status=run["status"], iterations=run["iterations"], timings=dict(timings), q=q, s=s, start=label,
        objective=run["f"], contact_point=contact, reach_error=reach, outside_margin=min(side),
        ic2_excess=ic2_excess, cop_distance=float(G.cop(problem.robot, s)), guidelines=rep,
        omega=terms["omega"].ravel(), omega_eq7=terms["omega_eq7"].ravel(), dv=terms["dv"].ravel(),
        dtau=terms["dtau"].ravel(), N=terms["N"], runner_up=None, violations=[], starts=[])


def _distinct_pose(qa, sa, qb, sb, tol: float = 1e-3) -> bool:
    d = np.asarray(qa, dtype=float) - np.asarray(qb, dtype=float)
    d[2:] = np.arctan2(np.sin(d[2:]), np.cos(d[2:]))
    return bool(np.max(np.abs(d)) > tol or abs(sa - sb) > tol)


def _run_pose(run) -> tuple[np.ndarray, float]:
    xs = run["x"]
    return np.concatenate([xs["base_xy"], xs["theta_b"], xs["qj"]]), float(xs["s"][0])


def _best_of(problem, mb, runs, timings, start_log, accept=None, polish=None):
    """Best and runner-up of the runs, verifying only the poses that can become either.

    Candidates (``run["candidate"]``, default True) are taken in order of objective: the first
    that passes the independent verification (and ``accept``, when given) is the best; after
    it, a candidate not distinct from the best cannot be the runner-up and is skipped; the
    next distinct one that passes is the runner-up. The same choice as verifying every run
    and sorting the successes. ``polish(run)`` (stacked runs only) re-solves a candidate alone
    from where the stacked pass left it; the polished pose is taken when it passes too.
    Returns (best or None, number of candidates).
    """
    accept = accept if accept is not None else (lambda r: r.success)
    order = sorted((i for i, (_, run) in enumerate(runs) if run.get("candidate", True)
                    and math.isfinite(run["f"])), key=lambda i: runs[i][1]["f"])
    best, rest = None, []
    for pos, i in enumerate(order):
        label, run = runs[i]
        r = None
        if polish is not None and run.get("batched"):
            fine = polish(run)
            if fine["status"] in _CONVERGED:
                r = _pose_result(problem, mb, fine, label, timings)
                r = r if accept(r) else None
        r = r if r is not None else _pose_result(problem, mb, run, label, timings)
        if accept(r):
            best, rest = r, order[pos + 1:]
            break
    if best is None:
        return None, len(order)
    for i in rest:
        label, run = runs[i]
        if not _distinct_pose(*_run_pose(run), best.q, best.s):
            continue
        r = _pose_result(problem, mb, run, label, timings)
        if accept(r):
            r.starts = start_log
            best.runner_up = r
            break
    best.starts = start_log
    return best, len(order)


def _design_misses(problem: PlanProblem, mb: Multibody) -> list:
    """Hard design guidelines the robot misses (constant: no pose can change them)."""
    rep = G.evaluate(problem, problem.state.q, problem.contact.s_max, mb).reports
    return [g for g in rep.values() if g.kind == "design" and g.hard and not g.met]


def solve_pose(problem: PlanProblem, mb: Multibody | None = None, *, compile: bool | None = None,
               formulation: str = "exact", stacked: bool = True) -> PoseResult:
    """Solve stage 1 over every sign-pattern family; the best pose, with the runner-up attached.

    The starts (:func:`search`) cover every family of the hard guidelines that is not proven
    empty; the exact formulation solves them in chunks of the stacked elastic NLP (module
    docstring), unless ``stacked`` is False; the naive one always solves one start at a time.

    Returns
    -------
    PoseResult
        ``status`` Status.SUCCESS when a start meets every hard guideline (checked
        independently), INFEASIBLE when none can (``violations`` then lists the guidelines and
        the least violation found with their slacks opened, over a start of every family),
        FAILED when the solver failed everywhere.
    """
    mb = mb if mb is not None else numeric_multibody(problem)
    nlp = build_nlp(problem, mb, compile=compile, formulation=formulation, stacked=stacked)
    timings = {"build_s": nlp.build_time, "solve_s": 0.0, "cache_hit": nlp.cache_hit, "compiled": nlp.compiled}
    t_solve = time.perf_counter()
    found = search(problem, mb)
    cm = cm_target(problem, mb)
    bounds = _bounds(problem, nlp, cm=cm)
    starts = [(s.label, nlp.x.pack(s.guess)) for s in found.candidates]
    runs, total_iter, solves = [], 0, 0
    if starts and nlp.batch is not None:
        relax = _elastic_set(problem)
        runs, total_iter, solves = _stacked_runs(problem, nlp, starts, relax, {k: ELASTIC_WEIGHT for k in relax},
                                                 bounds, cm, screen=relax, stop=lambda rs: _at_floor(problem, mb, rs))
        if len(runs) < len(starts) and not _at_floor(problem, mb, runs):  # (not expected) resume the rest
            more, it, ns = _stacked_runs(problem, nlp, starts[len(runs):], relax,
                                         {k: ELASTIC_WEIGHT for k in relax}, bounds, cm, screen=relax)
            runs, total_iter, solves = runs + more, total_iter + it, solves + ns
    elif starts:  # naive formulation or stacked=False: one hard solve per start
        for label, guess in starts:
            run = _solve_once(problem, nlp, guess, bounds)
            total_iter += run["iterations"]
            runs.append((label, run))
        solves = len(starts)
    start_log = [dict(start=lbl, ipopt_status=run["status"], iterations=run["iterations"], objective=run["f"],
                      time_s=run["time"], batched=run.get("batched", False)) for lbl, run in runs]

    def polish(run):
        # The stacked pass's objective is scaled down by its ELASTIC_WEIGHT gradients (Omega~ then
        # stops at ~1e-6): its best copy is re-solved alone on the hard problem.
        nonlocal total_iter, solves
        fine = _solve_once(problem, nlp, nlp.x.pack(run["x"]), bounds)
        total_iter, solves = total_iter + fine["iterations"], solves + 1
        return fine

    best, n_cand = _best_of(problem, mb, runs, timings, start_log, polish=polish) if runs else (None, 0)
    timings["solve_s"] = time.perf_counter() - t_solve
    # Design guidelines do not depend on the pose: any verified report has them.
    design = ([g for g in best.guidelines.values() if g.kind == "design" and g.hard and not g.met]
              if best is not None else _design_misses(problem, mb))
    if best is not None and not design:
        how = (f"stacked in chunks of {nlp.batch_size}, the best polished alone"
               if any(run.get("batched") for _, run in runs) else "one start at a time")
        early = "" if len(runs) == len(starts) else (f", the other {len(starts) - len(runs)} not needed: "
                                                      "the objective is at its floor")
        best.message = (f"impact pose found: {n_cand} of {len(runs)} starts solved met the hard guidelines "
                        f"({found.summary()}{early}; {solves} Ipopt solves, {how}; best and runner-up "
                        "verified)")
        best.timings = dict(timings)
        best.iterations_total = total_iter
        best.search = dict(families=found.families, pruned=dict(found.pruned), starts=len(starts), solves=solves)
        return best
    return _least_violation(problem, mb, nlp, found, timings, total_iter, design, start_log, runs, cm)


#: A verified pose whose objective terms (sum w_i Omega~_i^2 + the base-jump term, soft
#: guidelines all met) are at most this is a global minimum to that accuracy: they are >= 0 for
#: every pose. The search then skips the families it has not solved yet.
OBJECTIVE_FLOOR = 1e-12


def _floor_terms(problem: PlanProblem, r: PoseResult) -> float:
    """The objective's non-negative terms at a verified pose, from its independent report (inf if a soft guideline is missed)."""
    if not all(g.met for g in r.guidelines.values() if not g.hard and g.kind != "design"):
        return math.inf
    om = np.asarray(r.omega, dtype=float).ravel()
    dv = np.asarray(r.dv, dtype=float).ravel()
    f = float(np.dot(problem.objective.omega_weights, om ** 2))
    return f + problem.objective.base_jump_weight * (problem.robot.base.mass * math.hypot(dv[0], dv[1])
                                                       / problem.impact.impulse) ** 2


def _at_floor(problem: PlanProblem, mb: Multibody, runs) -> bool:
    """Whether the best candidate so far verifies with its objective at :data:`OBJECTIVE_FLOOR`."""
    cands = [(lbl, run) for lbl, run in runs if run.get("candidate", True) and math.isfinite(run["f"])]
    if not cands:
        return False
    label, run = min(cands, key=lambda lr: lr[1]["f"])
    r = _pose_result(problem, mb, run, label, {})
    return bool(r.success and _floor_terms(problem, r) <= OBJECTIVE_FLOOR)


#: Guidelines and constraints the family pruning relies on: with none of them relaxed a pruned
#: family still holds no admissible pose, so a relaxed re-solve needs no start there.
_PRUNING_BASIS = frozenset(["normal_links", "normal_impact", "cop", "reach", "outside"])


def _least_violation(problem, mb, nlp, found, timings, total_iter, design, start_log, runs, cm) -> PoseResult:
    """Re-solve with hard guidelines relaxed to find which cannot be met and by how much.

    First each hard guideline alone is relaxed (the others stay hard). Every such solve that
    meets the rest shows one way out; the primary report is the first of them in the order
    bound guidelines (Omega~, base jump: quantities to trade) before geometric ones, and the
    others are listed as ``alternatives``. When no single relaxation works, every hard guideline
    and the geometric constraints (reach, outside, IC2 limit) are relaxed together.

    The primary relaxation is searched as completely as the main search: a start of every
    family (pruned ones too, unless the relaxation leaves their pruning proof intact), in the
    stacked elastic NLP with the relaxed slacks at :data:`RELAX_WEIGHT` and the other hard
    guidelines elastic at :data:`ELASTIC_WEIGHT`; a copy that had to open one of those is no
    answer. The alternatives listed after it are searched from the unpruned families' starts
    (all families when every one was pruned).
    """
    t0 = time.perf_counter()
    hard = [k for k, g in problem.guidelines.items() if g.hard and k not in DESIGN_GUIDELINES]
    hard = [k for _, k in sorted(enumerate(hard), key=lambda ik: (ik[1] not in BOUND_GUIDELINES, ik[0]))]
    elastic = _elastic_set(problem)
    every_start = [(s.label, nlp.x.pack(s.guess)) for s in found.starts]
    cand_start = [(s.label, nlp.x.pack(s.guess)) for s in found.candidates]

    def relaxed_solve(relax, primary=True):
        nonlocal total_iter
        bounds = _bounds(problem, nlp, relax, cm)
        # The primary report searches every family its relaxation can reopen; the alternatives
        # after it only the unpruned ones (when there are any), to keep the report quick.
        starts = every_start if relax & _PRUNING_BASIS and (primary or not cand_start) else cand_start
        if not starts:
            return None
        if nlp.batch is not None:
            opened = elastic | relax
            weights = {k: (RELAX_WEIGHT if k in relax else ELASTIC_WEIGHT) for k in opened}
            rs, it, _ = _stacked_runs(problem, nlp, starts, opened, weights, bounds, cm, screen=opened - relax)
            total_iter += it
        else:
            rs = []
            for label, guess in starts:
                run = _solve_once(problem, nlp, guess, bounds)
                total_iter += run["iterations"]
                rs.append((label, run))
        rs = [(lbl, run) for lbl, run in rs if run["status"] in _CONVERGED]

        def others_ok(r):
            ok = all(g.met for k, g in r.guidelines.items() if g.hard and k not in relax and
                     k not in DESIGN_GUIDELINES)
            ok &= "reach" in relax or r.reach_error <= 1e-7
            ok &= "outside" in relax or r.outside_margin >= -1e-7
            return bool(ok)

        best, _ = _best_of(problem, mb, rs, timings, start_log, accept=others_ok)
        if best is not None:
            best.runner_up = None
        return best

    single = []
    for h in hard:
        r = relaxed_solve(frozenset([h]), primary=not single)
        if r is not None and r.success and not design:
            # The relaxed solve met everything: the strict solves failed numerically, not on feasibility.
            r.update(message="impact pose found (after a relaxed re-solve)", starts=start_log,
                     timings=dict(timings, relax_s=time.perf_counter() - t0), iterations_total=total_iter)
            return r
        if r is not None:
            single.append((frozenset([h]), r))
    chosen = single[0] if single else None
    if chosen is None:
        every = frozenset(hard) | elastic
        r = relaxed_solve(every)
        chosen = (every, r) if r is not None else None
    timings = dict(timings, relax_s=time.perf_counter() - t0)
    if chosen is None:
        if runs:
            label, run = min(runs, key=lambda lr: lr[1]["f"] if math.isfinite(lr[1]["f"]) else math.inf)
        else:
            label, guess = every_start[0]
            run = dict(x=nlp.x.split(guess), f=math.nan, status="not solved", iterations=0, time=0.0)
        base = _pose_result(problem, mb, run, label, timings)
        base.update(success=False, status=Status.FAILED, timings=timings, iterations_total=total_iter,
                    starts=start_log,
                    message="the pose NLP did not converge from any start, even with the guidelines relaxed "
                            f"(last Ipopt status: {base.ipopt_status}; {found.summary()})")
        return base
    alternatives = []
    for rl, alt in single[1:]:
        (name,) = rl
        g = alt.guidelines[name]
        alternatives.append(dict(name=name, violation=g.violation, residual=g.residual, unit=g.unit,
                                 q=np.asarray(alt.q).tolist(), contact_s_m=alt.s))
    relax, r = chosen
    r.starts = start_log
    r.relaxed = sorted(relax)
    viol = []
    for k, g in r.guidelines.items():
        if g.hard and not g.met:
            viol.append(dict(name=k, violation=g.violation, residual=g.residual, bound=g.bound,
                             tolerance=g.tolerance, unit=g.unit))
    for g in design:
        viol.append(dict(name=g.name, violation=g.violation, residual=g.residual, bound=[], tolerance=g.tolerance,
                         unit=g.unit, note="design guideline: the robot's geometry fixes it"))
    if r.reach_error > 1e-7:
        viol.append(dict(name="reach", violation=r.reach_error, unit="m", note="target point out of reach"))
    if r.outside_margin < -1e-7:
        viol.append(dict(name="outside", violation=-r.outside_margin, unit="m",
                         note="the robot would have to be inside the target"))
    if problem.impact_mode.is_ic2 and r.ic2_excess > 1e-9:
        viol.append(dict(name="ic2_limit", violation=r.ic2_excess, unit="N m s"))
    if not viol:
        # The relaxed solve met everything: the strict solves failed numerically, not on feasibility.
        r.update(status=Status.SUCCESS, success=True, message="impact pose found (after a relaxed re-solve)",
                 timings=timings, iterations_total=total_iter)
        return r
    names = ", ".join(f"{v['name']} (least violation {v['violation']:.3g} {v['unit']})" for v in viol)
    msg = f"no impact pose meets the hard guidelines: {names}"
    if alternatives:
        msg += "; or else relax " + " or ".join(f"{a['name']} (least violation {a['violation']:.3g} {a['unit']})"
                                                 for a in alternatives)
    msg += f" (searched {found.summary()})"
    r.update(success=False, status=Status.INFEASIBLE, violations=viol, alternatives=alternatives, timings=timings,
             iterations_total=total_iter, message=msg)
    return r


class PoseError(PreimpactError):
    """Stage 1 could not be set up (e.g. no compiler and compile requested)."""
