"""Stage 1 for spatial robots: the 3-D impact-pose NLP.

Decision variables (named :class:`planner.pose.Blocks`-style blocks of one copy): the base frame
origin ``base_pos`` (3, m; fixed by its bounds unless the problem frees it), the base attitude
``quat`` (unit quaternion x y z w: four numbers with the norm constraint |quat|^2 = 1, no
singular parametrisation), the joint angles ``qj`` (n, rad), the contact station ``s`` (m along
the last link's contact segment from its start), the impulse direction ``d`` (unit 3-vector:
fixed to the target normal by its bounds, or free inside the cone of half-angle alpha:
d . normal >= cos alpha, |d|^2 = 1), and one non-negative slack per guideline residual (held at
zero by its bounds when the guideline is hard).

Contact geometry: the struck point is C = a + s e - r R_n^T nu in the last link's frame (a the
segment start, e its unit direction, r the capsule radius, nu the target's outward normal, R_n
the link's attitude): the point of the capsule facing the target. C meets the target point
(``reach``); the base CM and joints 1..n-1 lie on the outward side of the target plane
(``outside``). The capsule must touch the plane without crossing it, which happens in one of three
*contact modes*, each a family of the search: on its side (the axis tangent to the plane,
e . nu = 0, s anywhere on the admissible range), on the cap at the segment's far end (s at the
end, e . nu <= 0) or at its near end (s = 0, e . nu >= 0) where the admissible range reaches
them. Writing the modes apart keeps the constraints independent at a cap (a single "both ends
outside" condition is implied by the reach there and made Ipopt's multipliers blow up).

The impulse P = |P| d acts at C. The exact spatial impulse model (:func:`dynamics.spatial.impulse.
impact_response`: M dv = J_C^T P, locked joints by their constraint rows, reactions by the RNEA on
the impulses) is written on the parametric model, so the robot's numbers are the parameter block
``robot`` (:meth:`SpatialRobot.parameter_values`) and a changed mass, inertia or length never
recompiles. Guidelines (README, "Spatial planning"):

==============  ==========================================================  =====
normal_links    n_{i-1} . n_i for successive links that both have a CoP       -
                (n_i: the unit radial direction from joint i's axis to the
                link's CM, world axes; planar: cos between joint-CM lines)
normal_impact   [d . n_last, d . t_last]: the impulse normal to the last       -
                link's radial line and to its axis, i.e. along s
cop             [C . n - l_n, C . t - l_t] (link frame; l_n, l_t of            m
                :mod:`dynamics.spatial.cop`): the impact on the CoP line;
                with no zero-reaction CoP (I^c_st != 0) only the l_n row
omega_bound     Omega~_i = |F_i| / |P| per joint (force part of the            -
                reaction impulse wrench)
moment_bound    |N_i - (N_i . a_i) a_i| / |P| per joint: bearing moment        m
base_jump       |dv| of the base CM                                            m/s
base_rate_jump  |d omega| of the base                                          rad/s
==============  ==========================================================  =====

``normal_links``, ``normal_impact`` and ``cop`` need the links concerned to have a CoP (CM off
the joint axis); where they do not (the flange of a 7-DOF arm) the guideline is reported as not
applicable and the objective, the exact reactions, is minimised alone. The objective is planar
stage 1's: sum_i w_i Omega~_i^2 + w_b (m_b |dv_b| / |P|)^2 + the soft guidelines' weighted slacks
+ a small centring term on the equality residuals.

Compilation and search as in :mod:`planner.pose`: the single copy's f, g and derivatives are SX
kernels compiled through :func:`planner.kernels.load_kernels` (cached on disk by the structure:
joint count, base actuation, joint modes, which guidelines apply); the starts
(:mod:`planner.spatial_pose_starts`, one per branch family) are solved in stacked chunks of
:data:`STACK_SIZE` copies of an elastic NLP (hard guidelines l1-penalised at
:data:`ELASTIC_WEIGHT`) when the last link has a zero-reaction CoP (the search can then stop at
the objective floor), one at a time otherwise; the best copies are verified independently
(numeric Functions with the numbers folded in, CoP from :mod:`dynamics.spatial.cop`) and
polished alone on the hard problem, and a best pose on a branch boundary is continued into the
neighbouring family. No start meeting the hard guidelines: every start is re-solved with them
relaxed and the least violation names each guideline or constraint and its amount.
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.optimize import OptimizeResult

from dynamics.errors import PreimpactError
from dynamics.spatial import SpatialMultibody, parametric
from dynamics.spatial import dynamics as _dy
from dynamics.spatial import impulse as _imp
from dynamics.spatial.algebra import vec3
from dynamics.spatial.cop import link_cop
from dynamics.store import STORE

from .kernels import load_kernels, nlp_kernel_builder, nlp_kernel_units, source_digest, stacked_kernel_nlp, stacked_nlp
from .spatial_pose_starts import SpatialSearch, search_starts
from .spatial_problem import (
    BOUNDS,
    EQUALITY,
    NOT_APPLICABLE_ALWAYS,
    SpatialPlanProblem,
    quat_matrix,
)
from .vocabulary import Status

CENTRING_WEIGHT = 1e-4
RELAX_WEIGHT = 1e4
ELASTIC_WEIGHT = 1e5
STACK_SIZE = 8
SOLO_MAX = 2
OBJECTIVE_FLOOR = 1e-12
IPOPT_OPTIONS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.acceptable_tol": 1e-8,
                 "ipopt.mu_strategy": "adaptive", "ipopt.bound_relax_factor": 1e-10,
                 "ipopt.nlp_scaling_max_gradient": 1e6}
BATCH_OPTIONS = {"ipopt.bound_relax_factor": 0.0, "ipopt.nlp_scaling_max_gradient": 100.0}
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Slack groups: the geometric constraints, then the guidelines.
SLACKS = ("reach", "outside", "tangency", "normal_links", "normal_impact", "cop", "omega_bound", "moment_bound", "base_jump",
          "base_rate_jump")
#: The geometric constraints (slacks opened in the elastic and least-violation passes).
GEOMETRIC = frozenset({"reach", "outside", "tangency"})
UNITS = {"normal_links": "", "normal_impact": "", "cop": "m", "omega_bound": "", "moment_bound": "m",
         "base_jump": "m_s", "base_rate_jump": "rad_s"}


class SpatialPoseError(PreimpactError):
    """The spatial stage 1 could not be set up."""


# ---------------------------------------------------------------------- applicability
def _has_cop(link) -> bool:
    return link_cop(link).rho > 0.0


def link_cops(robot) -> list:
    """:func:`dynamics.spatial.cop.link_cop` of every link (memoised per robot)."""
    return STORE.get("spatial_link_cops", robot.fingerprint(), lambda: [link_cop(l) for l in robot.links])


def applicability(problem: SpatialPlanProblem) -> dict:
    """Which guideline rows exist for this robot (part of the structure key): the normal-link
    pairs of links that both have a CoP, and whether the last link has a CoP (and a zero-reaction
    one, I^c_st = 0). Guidelines asked for but without rows are reported not applicable."""
    links = problem.robot.links
    cops = link_cops(problem.robot)
    pairs = tuple(i for i in range(1, len(links)) if cops[i].rho > 0 and cops[i - 1].rho > 0)
    last = cops[-1]
    return dict(pairs=pairs, last_cop=last.rho > 0, last_exact=bool(last.rho > 0 and last.exists))


def not_applicable(problem: SpatialPlanProblem) -> dict[str, str]:
    """Guidelines of the problem that have no meaning for this robot, with the reason."""
    app = applicability(problem)
    out = {}
    last = problem.robot.links[-1].name
    for name in problem.guidelines:
        if name in NOT_APPLICABLE_ALWAYS:
            out[name] = "a planar design guideline (joint i-1 at link i-1's CoP) with no 3-D counterpart"
        elif name == "normal_links" and not app["pairs"]:
            out[name] = "no two successive links both have their CM off their joint axis"
        elif name in ("normal_impact", "cop") and not app["last_cop"]:
            out[name] = (f"the last link ({last}) has its CM on its joint axis: no CoP, not even a zero-force "
                         "plane; the exact reactions are minimised instead")
    return out


def geometry(problem: SpatialPlanProblem) -> dict:
    """Numeric contact geometry and CoP of the last link (for the starts and the reports)."""
    robot = problem.robot
    last = robot.links[-1]
    a, b = (np.asarray(x, float) for x in last.contact_segment)
    L = float(np.linalg.norm(b - a))
    e = (b - a) / L if L > 1e-12 else np.zeros(3)
    c = link_cop(last)
    R = np.asarray(c.frame)
    has = c.rho > 0
    s_cop = float((np.asarray(c.point) - a) @ e) if has and L > 1e-12 else 0.0
    mb = SpatialMultibody(robot)

    def cm_base(qj):
        q = np.r_[0, 0, 0, 0, 0, 0, 1, qj]
        return np.array(mb.system_cm(q)).ravel()

    return dict(a=a, b=b, e=e, length=L, radius=float(last.contact_radius), has_cop=has, s_dir=R[:, 1] if has else None,
                axis=np.asarray(last.axis, float) / np.linalg.norm(last.axis), s_cop=s_cop, cop=c, cm_base=cm_base)


# ---------------------------------------------------------------------- the NLP
class Blocks:
    """Named blocks of a stacked vector; ``split``/``pack`` map numbers to and from names."""

    def __init__(self, kind: str):
        self.kind = kind
        self._items: list = []
        self._sizes: list = []

    def add(self, name: str, size_or_expr):
        expr = ca.SX.sym(f"{self.kind}_{name}", size_or_expr) if isinstance(size_or_expr, int) else \
            ca.reshape(ca.SX(size_or_expr), -1, 1)
        self._items.append((name, expr))
        self._sizes.append((name, int(expr.numel())))
        return expr

    def names(self) -> list[str]:
        return [n for n, _ in self._sizes]

    def size(self, name: str) -> int:
        return dict(self._sizes)[name]

    def stack(self):
        return ca.vertcat(*[e for _, e in self._items])

    def split(self, vec) -> dict:
        vec = np.asarray(vec, float).ravel()
        out, k = {}, 0
        for name, m in self._sizes:
            out[name] = vec[k:k + m]
            k += m
        return out

    def pack(self, values: dict, default: float = 0.0) -> np.ndarray:
        parts = []
        for name, m in self._sizes:
            v = np.asarray(values.get(name, default), float).ravel()
            parts.append(v if v.size == m else np.full(m, v[0]) if v.size == 1 else np.broadcast_to(v, (m,)))
        return np.concatenate(parts) if parts else np.zeros(0)


def _unit(v):
    return v / ca.norm_2(v)


def _cop_sym(link):
    """Symbolic n, s, t (link frame), l_n, l_t of a link of the parametric model."""
    t = _unit(vec3(link.axis))
    r = vec3(link.cm)
    r_t = ca.dot(r, t)
    radial = r - r_t * t
    rho = ca.norm_2(radial)
    n = radial / rho
    s = ca.cross(t, n)
    Ic = ca.vertcat(*[ca.horzcat(*row) for row in link.inertia])
    I_tt = ca.dot(t, Ic @ t)
    I_nt = ca.dot(n, Ic @ t)
    m = link.mass
    return n, s, t, rho + I_tt / (m * rho), r_t - I_nt / (m * rho)


def pose_expressions(problem: SpatialPlanProblem, model, q, s, d, P_mag, nrm, seg_a, seg_b, radius,
                     formulation: str = "explicit", dv_free=None) -> dict:
    """Every quantity of the pose as expressions of the symbols (or numbers) given.

    ``model``: the parametric model (symbols) or the numeric robot. ``formulation``:
    ``implicit`` (``dv_free``, the velocity jumps of the DOFs that are not locked, are decision
    variables and ``impulse_eq`` = the RNEA's generalized impulse at those DOFs must vanish:
    M dv - J_C^T P = 0 written as one O(n) Newton-Euler pass, which also gives the reactions),
    ``explicit`` (:func:`dynamics.spatial.impulse.impact_response`: the LDL^T solve in the graph)
    or ``naive`` (M inverted symbolically). Returns the contact point (world and link frame),
    the outside distances, the system CM, the impact terms and the guideline residuals (bound
    ones squared, under ``<name>_sq``).
    """
    n = model.n
    app = applicability(problem)
    kin = _dy.Kinematics(model, q)
    Rn, on = kin.world[n]
    L = ca.norm_2(seg_b - seg_a)
    e = (seg_b - seg_a) / ca.fmax(L, 1e-12)
    C_local = seg_a + s * e - radius * (Rn.T @ nrm)
    C = on + Rn @ C_local
    P = P_mag * d
    modes = problem.joint_modes
    nact = len(problem.robot.actuated)
    impulse_eq = ca.SX.zeros(0, 1)
    if formulation == "naive":
        terms = _naive_impact(model, kin, n, C_local, P, modes)
    elif formulation == "implicit":
        free = free_dofs(model.n, modes)
        dv = ca.SX.zeros(model.nv)
        for i, j in enumerate(free):
            dv[j] = dv_free[i]
        w = ca.SX.zeros(6, n + 1)
        w[0:3, n] = P
        w[3:6, n] = ca.cross(C - on, P)
        tau, f = _dy.rnea(model, kin, ca.SX.zeros(model.nv), dv, w)
        impulse_eq = tau[free]
        Nw = ca.horzcat(*[kin.world[i][0] @ f[i][0:3] for i in range(1, n + 1)])
        Tw = ca.horzcat(*[kin.world[i][0] @ f[i][3:6] for i in range(1, n + 1)])
        terms = dict(dv=dv, N=Nw, T=Tw, lam=ca.vertcat(*[tau[6 + i] if modes[i] == "locked" else 0 for i in range(n)]))
    else:
        terms = _imp.impact_response(model, kin, ca.SX.zeros(model.nv), n, C_local, P, ca.SX.zeros(nact), modes)
    dv, N, T = terms["dv"], terms["N"], terms["T"]
    PP = P_mag ** 2
    omega_sq = ca.vertcat(*[ca.sumsqr(N[:, i]) for i in range(n)]) / PP
    moment_sq = []
    for i in range(1, n + 1):
        a = kin.world_axis(i)
        a = a / ca.norm_2(a)
        Ti = T[:, i - 1]
        Tb = Ti - ca.dot(Ti, a) * a
        moment_sq.append(ca.sumsqr(Tb) / PP)
    base_cm = vec3(model.base.cm)
    dv_cm = dv[0:3] + ca.cross(dv[3:6], base_cm)
    # guideline residuals
    radial = []
    for i, link in enumerate(model.links):
        if i in app["pairs"] or i + 1 in app["pairs"] or (i == n - 1 and app["last_cop"]):
            nl, sl, tl, l_n, l_t = _cop_sym(link)
            radial.append((kin.world[i + 1][0] @ nl, nl, sl, tl, l_n, l_t))
        else:
            radial.append(None)
    nlinks = ca.vertcat(*[ca.dot(radial[i - 1][0], radial[i][0]) for i in app["pairs"]]) if app["pairs"] \
        else ca.SX.zeros(0, 1)
    if app["last_cop"]:
        _, nl, sl, tl, l_n, l_t = radial[-1]
        t_w = Rn @ tl
        nimp = ca.vertcat(ca.dot(d, radial[-1][0]), ca.dot(d, t_w))
        cop = ca.vertcat(ca.dot(C_local, nl) - l_n, ca.dot(C_local, tl) - l_t) if app["last_exact"] \
            else ca.vertcat(ca.dot(C_local, nl) - l_n)
    else:
        nimp, cop = ca.SX.zeros(0, 1), ca.SX.zeros(0, 1)
    origins = [kin.point(0, base_cm)] + [kin.world[i][1] for i in range(1, n)]
    # distances along the normal from the inertial origin; the NLP subtracts the target's
    outside = ca.vertcat(*[ca.dot(o, nrm) for o in origins])
    # the capsule's axis against the target plane: 0 for a side contact (tangent), <= 0 at the
    # far end's cap, >= 0 at the near end's cap (bounds by contact mode, see bounds())
    tangency = ca.dot(Rn @ e, nrm)
    sys_cm = _dy.system_cm(model, kin)
    return dict(C=C, C_local=C_local, outside_raw=outside, tangency=tangency, impulse_eq=impulse_eq, cm=sys_cm, dv=dv, N=N, T=T, lam=terms["lam"],
                omega_sq=omega_sq, moment_sq=ca.vertcat(*moment_sq), base_jump_sq=ca.sumsqr(dv_cm),
                base_rate_jump_sq=ca.sumsqr(dv[3:6]), normal_links=nlinks, normal_impact=nimp, cop=cop, length=L,
                dv_base_world=ca.vertcat(kin.world[0][0] @ dv_cm, kin.world[0][0] @ dv[3:6]))


def free_dofs(n: int, modes) -> list[int]:
    """Indices into v of the DOFs whose velocity jumps (the base's six and every joint not locked)."""
    return [i for i in range(6 + n) if i < 6 or modes[i - 6] != "locked"]


def _naive_impact(model, kin, k, p_local, P, modes) -> dict:
    """The impulse model written the naive way (benchmark baseline): M inverted symbolically,
    reactions by the same Newton-Euler recursion."""
    M = _dy.crba(model, kin)
    C = kin.point(k, p_local)
    J, _ = kin.point_jacobian(k, C)
    rhs = J.T @ P
    free = [i for i in range(model.nv) if i < 6 or modes[i - 6] != "locked"]
    dv_f = ca.inv(M[free, free]) @ rhs[free]
    dv = ca.SX.zeros(model.nv)
    for i, j in enumerate(free):
        dv[j] = dv_f[i]
    w = ca.SX.zeros(6, model.n + 1)
    w[0:3, k] = P
    w[3:6, k] = ca.cross(C - kin.world[k][1], P)
    _, f = _dy.rnea(model, kin, ca.SX.zeros(model.nv), dv, w)
    N = ca.horzcat(*[kin.world[i][0] @ f[i][0:3] for i in range(1, model.n + 1)])
    T = ca.horzcat(*[kin.world[i][0] @ f[i][3:6] for i in range(1, model.n + 1)])
    return dict(dv=dv, N=N, T=T, lam=ca.SX.zeros(model.n))


@dataclass
class SpatialPoseNLP:
    solver: ca.Function
    x: Blocks
    p: Blocks
    g: Blocks
    build_time: float
    compiled: bool
    cache_hit: bool
    batch: ca.Function | None = None
    batch_size: int = 0
    build_info: dict | None = None
    formulation: str = "explicit"
    #: (x, p) -> (f, g) of one copy.
    fg: ca.Function | None = None


def structure_key(problem: SpatialPlanProblem) -> tuple:
    """What the graph depends on: the robot's structure, the joint modes and which guideline rows
    exist (never the numbers: those are parameters)."""
    app = applicability(problem)
    return (problem.robot.structure_key(), problem.joint_modes, app["pairs"], app["last_cop"], app["last_exact"])


def _digest(*parts) -> str:
    h = hashlib.sha256(source_digest(*parts).encode())
    here = Path(__file__).resolve()
    for path in [here, here.parent / "spatial_problem.py", *sorted((here.parents[1] / "dynamics" / "spatial").glob("*.py"))]:
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


FORMULATIONS = ("implicit", "explicit", "naive")


def build_nlp(problem: SpatialPlanProblem, *, compile: bool | None = None, formulation: str = "explicit",
              stacked: bool = True) -> SpatialPoseNLP:
    """The stage-1 NLP for ``problem``'s structure (in-memory and, compiled, on-disk cached).

    ``formulation``: ``explicit`` (default: the LDL^T impulse solve of
    :mod:`dynamics.spatial.impulse` inside the graph), ``implicit`` (the velocity jumps are
    variables and the impulse equations constraints, :func:`pose_expressions`; smaller kernels,
    more iterations: benchmarks/spatial_plan.py), both compiled with stacked starts, or
    ``naive`` (the benchmark baseline: M inverted symbolically, one big SX graph handed to
    nlpsol, one solve per start, no kernels, no stacking).
    """
    if formulation not in FORMULATIONS:
        raise SpatialPoseError(f"formulation must be one of {', '.join(FORMULATIONS)}, got {formulation!r}")
    compile = problem.compile if compile is None else compile
    if formulation == "naive":
        compile, stacked = False, False
    k_stack = STACK_SIZE if stacked else 0
    key = structure_key(problem) + (compile, formulation, problem.max_iter, problem.tol, k_stack)
    if STORE.has("spatial_pose_nlp", key):
        m = STORE.get("spatial_pose_nlp", key, lambda: None)
        return SpatialPoseNLP(m.solver, m.x, m.p, m.g, 0.0, m.compiled, True, m.batch, m.batch_size, m.build_info,
                              formulation, m.fg)
    t0 = time.perf_counter()
    pmb = parametric(problem.robot)
    model = pmb.model
    n = model.n
    app = applicability(problem)
    x, p, g = Blocks("x"), Blocks("p"), Blocks("g")
    base_pos = x.add("base_pos", 3)
    quat = x.add("quat", 4)
    qj = x.add("qj", n)
    s = x.add("s", 1)
    d = x.add("d", 3)
    dv_free = x.add("dv", len(free_dofs(n, problem.joint_modes))) if formulation == "implicit" else None
    sizes = dict(reach=3, outside=n, tangency=1, normal_links=len(app["pairs"]), normal_impact=2 if app["last_cop"] else 0,
                 cop=(2 if app["last_exact"] else 1) if app["last_cop"] else 0, omega_bound=n, moment_bound=n,
                 base_jump=1, base_rate_jump=1)
    sl = {k: x.add(f"slack_{k}", sizes[k]) for k in SLACKS}
    target = p.add("target", 3)
    nrm = p.add("normal", 3)
    cos_cone = p.add("cos_cone", 1)
    P_mag = p.add("impulse", 1)
    seg_a = p.add("seg_a", 3)
    seg_b = p.add("seg_b", 3)
    radius = p.add("radius", 1)
    w_omega = p.add("w_omega", n)
    w_base = p.add("w_base", 1)
    w_sl = {k: p.add(f"w_{k}", 1) for k in SLACKS}
    w_centre = p.add("w_centre", 1)
    cm_t = p.add("cm_target", 3)
    p.add("robot", pmb.theta)
    q = ca.vertcat(base_pos, quat, qj)
    ex = pose_expressions(problem, model, q, s, d, P_mag, nrm, seg_a, seg_b, radius, formulation, dv_free)
    g.add("reach_lo", ex["C"] - target + sl["reach"])
    g.add("reach_hi", ex["C"] - target - sl["reach"])
    g.add("outside", ex["outside_raw"] - ca.dot(target, nrm) + sl["outside"])
    g.add("tangency_lo", ex["tangency"] + sl["tangency"])
    g.add("tangency_hi", ex["tangency"] - sl["tangency"])
    g.add("impulse_eq", ex["impulse_eq"])
    g.add("quat_norm", ca.sumsqr(quat) - 1)
    g.add("d_norm", ca.sumsqr(d) - 1)
    g.add("cone", ca.dot(d, nrm) - cos_cone)
    g.add("cm", ex["cm"] - cm_t)
    for name in EQUALITY:
        if sizes[name]:
            g.add(f"{name}_lo", ex[name] + sl[name])
            g.add(f"{name}_hi", ex[name] - sl[name])
    g.add("omega_bound", ex["omega_sq"] - sl["omega_bound"])
    g.add("moment_bound", ex["moment_sq"] - sl["moment_bound"])
    g.add("base_jump", ex["base_jump_sq"] - sl["base_jump"])
    g.add("base_rate_jump", ex["base_rate_jump_sq"] - sl["base_rate_jump"])
    f = ca.dot(w_omega, ex["omega_sq"]) + w_base * model.base.mass ** 2 * ex["base_jump_sq"] / P_mag ** 2
    for k in SLACKS:
        if sizes[k]:
            f += w_sl[k] * ca.sum1(sl[k])
    f += w_centre * (ca.sumsqr(ex["normal_links"]) + ca.sumsqr(ex["normal_impact"])
                     + ca.sumsqr(ex["cop"]) / ca.fmax(ex["length"], 1e-3) ** 2)
    nlp = {"x": x.stack(), "p": p.stack(), "f": f, "g": g.stack()}
    opts = dict(IPOPT_OPTIONS, **{"ipopt.max_iter": problem.max_iter, "ipopt.tol": problem.tol})
    batch_opts = dict(opts, **BATCH_OPTIONS)
    info, hit, batch = {}, False, None
    if compile:
        kern, info = load_kernels(UNITS_C, nlp_kernel_builder(nlp, "spose"), "spose", _digest("spatial_pose", structure_key(problem), formulation))
        solver = stacked_kernel_nlp(kern, nlp, 1, opts, "spose", "spose")
        if k_stack:
            batch = stacked_kernel_nlp(kern, nlp, k_stack, batch_opts, "spose_batch", "spose")
        hit = info["cached"]
        fg = kern["spose_fg"]
    else:
        fg = ca.Function("spose_fg", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])
        solver = ca.nlpsol("spose", "ipopt", nlp, opts)
        if k_stack:
            batch = stacked_nlp(nlp, k_stack, batch_opts, "spose")
    built = SpatialPoseNLP(solver, x, p, g, time.perf_counter() - t0, compile, hit, batch, k_stack, info, formulation, fg)
    return STORE.get("spatial_pose_nlp", key, lambda: built)


#: Kernel translation units (planner.kernels.nlp_kernel_units: the Hessian alone, the rest together).
UNITS_C = nlp_kernel_units("spose")








# ---------------------------------------------------------------------- numbers
def bounds(problem: SpatialPlanProblem, nlp: SpatialPoseNLP, start, relax=frozenset(), weight=RELAX_WEIGHT):
    """lbx, ubx, lbg, ubg, parameters for one copy from ``start`` (its family's joint bounds).

    ``relax``: names of hard guidelines (and ``reach``/``outside``) whose slacks are opened at ``weight``."""
    gl = problem.guidelines
    inf = np.inf
    pos0 = np.asarray(problem.q0[0:3], float)
    bp = problem.base
    if bp.position == "fixed":
        plo = phi = pos0
    elif bp.position == "box":
        plo, phi = np.array([b[0] for b in bp.box]), np.array([b[1] for b in bp.box])
    else:
        plo, phi = np.full(3, -inf), np.full(3, inf)
    nrm = np.asarray(problem.target.normal, float)
    cone = problem.target.cone_half_angle > 0
    L = float(np.linalg.norm(np.subtract(*problem.robot.links[-1].contact_segment)))
    s_lo, s_hi = {"side": (problem.contact.s_min, problem.contact.s_max), "near_cap": (0.0, 0.0),
                  "far_cap": (L, L)}[start.mode]
    qlo, qhi = -1.05, 1.05
    if bp.attitude_tolerance is not None:   # base.attitude_tolerance_deg: a box about the state's quaternion
        q0 = np.asarray(problem.q0[3:7], float)
        qlo, qhi = q0 - math.sin(bp.attitude_tolerance / 2), q0 + math.sin(bp.attitude_tolerance / 2)
    lbx = dict(base_pos=plo, quat=qlo, qj=start.q_lo, s=s_lo, d=-1.0 if cone else nrm, dv=-inf)
    ubx = dict(base_pos=phi, quat=qhi, qj=start.q_hi, s=s_hi, d=1.0 if cone else nrm, dv=inf)
    weights = {}
    for k in SLACKS:
        present = k in gl or k in ("reach", "outside", "tangency")
        soft = (k in gl and not gl[k].hard) or k in relax
        lbx[f"slack_{k}"] = 0.0
        ubx[f"slack_{k}"] = inf if (present and soft) else 0.0
        weights[f"w_{k}"] = weight if k in relax else (gl[k].weight if k in gl else 0.0)
    lbg = {"reach_lo": 0.0, "reach_hi": -inf, "outside": 0.0, "quat_norm": 0.0, "d_norm": 0.0, "cone": 0.0,
           "impulse_eq": 0.0}
    ubg = {"reach_lo": inf, "reach_hi": 0.0, "outside": inf, "quat_norm": 0.0, "d_norm": 0.0, "cone": inf,
           "impulse_eq": 0.0}
    # tangency rows: t + slack >= 0 and t - slack <= 0 (side), only the second (far cap), only the first (near cap)
    lbg["tangency_lo"], ubg["tangency_lo"] = (-inf if start.mode == "far_cap" else 0.0), inf
    lbg["tangency_hi"], ubg["tangency_hi"] = -inf, (inf if start.mode == "near_cap" else 0.0)
    on = bp.position == "cm"
    lbg["cm"], ubg["cm"] = (0.0, 0.0) if on else (-inf, inf)
    for k in EQUALITY:
        tol = gl[k].tolerance if k in gl else inf
        lbg[f"{k}_lo"], ubg[f"{k}_lo"] = -tol, inf
        lbg[f"{k}_hi"], ubg[f"{k}_hi"] = -inf, tol
    for k in BOUNDS:
        lbg[k] = -inf
        ubg[k] = (np.asarray(gl[k].bound) + gl[k].tolerance) ** 2 if k in gl else inf
    geo = problem.robot.links[-1].contact_segment
    par = dict(target=problem.target.point, normal=nrm, cos_cone=math.cos(problem.target.cone_half_angle),
               impulse=problem.impulse, seg_a=geo[0], seg_b=geo[1], radius=problem.robot.links[-1].contact_radius,
               w_omega=problem.omega_weights, w_base=problem.base_jump_weight, w_centre=CENTRING_WEIGHT,
               cm_target=problem.cm_target if problem.cm_target is not None else np.zeros(3),
               robot=problem.robot.parameter_values(), **weights)
    return nlp.x.pack(lbx), nlp.x.pack(ubx), nlp.g.pack(lbg), nlp.g.pack(ubg), nlp.p.pack(par)


def _guess(problem, nlp, start) -> np.ndarray:
    """The start's blocks; the implicit formulation's velocity jumps from the exact impact there."""
    g = dict(start.guess)
    if "dv" in nlp.x.names():
        q = np.r_[g["base_pos"], g["quat"], g["qj"]]
        ev = evaluate(problem, q, float(g["s"]), g["d"])
        g["dv"] = ev["dv"][free_dofs(problem.robot.n, problem.joint_modes)]
    return nlp.x.pack(g)


def _solve_once(nlp, x0, b) -> dict:
    lbx, ubx, lbg, ubg, par = b
    t0 = time.perf_counter()
    sol = nlp.solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=par)
    st = nlp.solver.stats()
    return dict(x=np.array(sol["x"]).ravel(), f=float(sol["f"]), status=st.get("return_status", "?"),
                iterations=int(st.get("iter_count", 0)), time=time.perf_counter() - t0)


def _solve_stack(nlp, x0s, bs) -> list[dict]:
    """One stacked elastic solve of K copies (padded with repeats); per-copy results."""
    k = nlp.batch_size
    pad = k - len(x0s)
    x0s, bs = list(x0s) + [x0s[-1]] * pad, list(bs) + [bs[-1]] * pad
    cat = [np.concatenate([b[j] for b in bs]) for j in range(4)]
    t0 = time.perf_counter()
    sol = nlp.batch(x0=np.concatenate(x0s), lbx=cat[0], ubx=cat[1], lbg=cat[2], ubg=cat[3], p=bs[0][4])
    st = nlp.batch.stats()
    xs = np.array(sol["x"]).ravel().reshape(k, -1)
    elapsed = time.perf_counter() - t0
    return [dict(x=xs[i], f=math.nan, status=st.get("return_status", "?"), iterations=int(st.get("iter_count", 0)),
                 time=elapsed / k, batched=True) for i in range(k - pad)]


# ---------------------------------------------------------------------- independent check
def evaluate(problem: SpatialPlanProblem, q, s: float, d, *, slack: float = 1e-9) -> dict:
    """Every guideline and geometric residual at the pose, from numeric Functions (the robot's
    numbers folded in: :class:`SpatialMultibody` non-parametric, the CoP from
    :func:`dynamics.spatial.cop.link_cop`), independent of the NLP's graph."""
    robot = problem.robot
    n = robot.n
    q = np.asarray(q, float).copy()
    q[3:7] /= np.linalg.norm(q[3:7])
    d = np.asarray(d, float)
    mb = _numeric_mb(robot)
    fk = mb.fk(q)
    Rs = np.array(fk[0])
    Rw = [Rs[:, 3 * i:3 * i + 3] for i in range(n + 1)]
    origins = np.array(fk[1])
    last = robot.links[-1]
    a, b = (np.asarray(x, float) for x in last.contact_segment)
    L = float(np.linalg.norm(b - a))
    e = (b - a) / L if L > 1e-12 else np.zeros(3)
    nrm = np.asarray(problem.target.normal, float)
    Rn, on = Rw[n], origins[:, n]
    C_local = a + s * e - last.contact_radius * Rn.T @ nrm
    C = on + Rn @ C_local
    P = problem.impulse * d
    out = mb.impact(n, problem.joint_modes)(q=q, v=np.zeros(robot.nv), p=C_local, P=P, dtau=np.zeros(len(robot.actuated)))
    N, T, dv = np.array(out["N"]), np.array(out["T"]), np.array(out["dv"]).ravel()
    axes = np.array(fk[2])
    omega = np.linalg.norm(N, axis=0) / problem.impulse
    moment = np.array([np.linalg.norm(T[:, i] - (T[:, i] @ axes[:, i]) * axes[:, i]) for i in range(n)]) / problem.impulse
    cmb = np.asarray(robot.base.cm, float)
    dv_cm = dv[0:3] + np.cross(dv[3:6], cmb)
    R0 = Rw[0]
    res: dict = {}
    app = applicability(problem)
    cops = link_cops(robot)

    def radial(i):
        return Rw[i + 1] @ np.asarray(cops[i].frame)[:, 0]

    res["normal_links"] = [float(radial(i - 1) @ radial(i)) for i in app["pairs"]]
    if app["last_cop"]:
        c = cops[-1]
        F = np.asarray(c.frame)
        res["normal_impact"] = [float(d @ (Rn @ F[:, 0])), float(d @ (Rn @ F[:, 2]))]
        res["cop"] = [float(C_local @ F[:, 0] - c.l_n)] + ([float(C_local @ F[:, 2] - c.l_t)] if c.exists else [])
    else:
        res["normal_impact"], res["cop"] = [], []
    res["omega_bound"] = [float(x) for x in omega]
    res["moment_bound"] = [float(x) for x in moment]
    res["base_jump"] = [float(np.linalg.norm(dv_cm))]
    res["base_rate_jump"] = [float(np.linalg.norm(dv[3:6]))]
    reports = {}
    na = not_applicable(problem)
    for name, g in problem.guidelines.items():
        if name in na:
            reports[name] = dict(name=name, applicable=False, reason=na[name], hard=g.hard, met=True, residual=[],
                                 violation=0.0)
            continue
        r = res[name]
        if name in BOUNDS:
            viol = max([0.0] + [x - bb - g.tolerance for x, bb in zip(r, g.bound)])
        else:
            viol = max([0.0] + [abs(x) - g.tolerance for x in r])
        reports[name] = dict(name=name, applicable=True, residual=r, tolerance=g.tolerance, bound=list(g.bound),
                             hard=g.hard, met=viol <= slack, violation=viol, unit=UNITS[name])
    cm_base = R0 @ cmb + q[0:3]
    side = [float((cm_base - problem.target.point) @ nrm)] + [float((origins[:, i] - problem.target.point) @ nrm)
                                                              for i in range(1, n)]
    ends = [float((on + Rn @ x - problem.target.point) @ nrm) - last.contact_radius for x in (a, b)]
    sys_cm = np.array(mb.system_cm(q)).ravel()
    cm_err = float(np.linalg.norm(sys_cm - problem.cm_target)) if problem.cm_target is not None else 0.0
    qj = q[7:]
    lim = float(max(0.0, np.max(problem.q_min - qj), np.max(qj - problem.q_max)))
    cone_excess = float(max(0.0, math.acos(max(-1.0, min(1.0, float(d @ nrm) / np.linalg.norm(d))))
                            - problem.target.cone_half_angle))
    return dict(guidelines=reports, contact_point=C, contact_local=C_local, reach_error=float(np.linalg.norm(C - problem.target.point)),
                outside_margin=float(min(side + ends)), cm_error=cm_err, limit_excess=lim, cone_excess=cone_excess,
                omega=omega, moment=moment, N=N, T=T, dv=dv, dv_base_world=np.r_[R0 @ dv_cm, R0 @ dv[3:6]],
                lam=np.array(out["lam"]).ravel(), direction=d)


def _numeric_mb(robot) -> SpatialMultibody:
    """The numeric (numbers folded in) model of ``robot``, independent of the NLP's parametric graph."""
    return STORE.get("spatial_multibody_numeric", robot.fingerprint(), lambda: SpatialMultibody(robot))


def _verified(ev: dict) -> bool:
    ok = all(r["met"] for r in ev["guidelines"].values() if r["hard"])
    return bool(ok and ev["reach_error"] <= 1e-7 and ev["outside_margin"] >= -1e-7 and ev["cm_error"] <= 1e-7
                and ev["limit_excess"] <= 1e-9 and ev["cone_excess"] <= 1e-7)


def _floor_terms(problem, ev) -> float:
    if not all(r["met"] for r in ev["guidelines"].values() if not r["hard"]):
        return math.inf
    f = float(np.dot(problem.omega_weights, ev["omega"] ** 2))
    dv = ev["dv_base_world"][0:3]
    return f + problem.base_jump_weight * (problem.robot.base.mass * np.linalg.norm(dv) / problem.impulse) ** 2


# ---------------------------------------------------------------------- result
def guideline_dict(reports: dict) -> dict:
    """The JSON form of :func:`evaluate`'s guideline reports (units in the keys)."""
    gl = {}
    for k, r in reports.items():
        if not r["applicable"]:
            gl[k] = dict(applicable=False, reason=r["reason"], hard=r["hard"])
            continue
        u = f"_{r['unit']}" if r["unit"] else ""
        gl[k] = {"applicable": True, f"residual{u}": r["residual"], f"tolerance{u}": r["tolerance"],
                 f"bound{u}": r["bound"], "hard": r["hard"], "met": r["met"], f"violation{u}": r["violation"]}
    return gl


class SpatialPoseResult(OptimizeResult):
    """Spatial stage-1 impact pose.

    Attributes
    ----------
    status : Status
    success : bool
        Every hard guideline and geometric constraint met, checked by :func:`evaluate`.
    message : str
    q : ndarray (nq)
        The impact configuration (base position, unit quaternion x y z w, joints), m / rad.
    s : float
        Contact station along the last link's contact segment, m.
    direction : ndarray (3)
        Unit impulse direction, inertial.
    check : dict
        :func:`evaluate` at the pose (residuals, reactions, base jumps).
    start, ipopt_status, iterations, objective, runner_up, starts, search, timings, not_applicable
    """

    def to_dict(self, robot) -> dict:
        ev = self.check
        keys = robot.q_keys
        jn = robot.joint_names
        gl = guideline_dict(ev["guidelines"])
        out = {"status": self.status.value, "success": bool(self.success), "message": self.message,
               "q": dict(zip(keys, [float(x) for x in self.q])),
               "contact_s_m": float(self.s), "contact_point_m": [float(x) for x in ev["contact_point"]],
               "impulse_Ns": float(self.impulse), "impulse_direction": [float(x) for x in self.direction],
               "omega_tilde": dict(zip(jn, [float(x) for x in ev["omega"]])),
               "bearing_moment_ratio_m": dict(zip(jn, [float(x) for x in ev["moment"]])),
               "reaction_impulse_Ns": {j: [float(x) for x in ev["N"][:, i]] for i, j in enumerate(jn)},
               "base_velocity_jump_m_s": [float(x) for x in ev["dv_base_world"][0:3]],
               "base_angular_velocity_jump_rad_s": [float(x) for x in ev["dv_base_world"][3:6]],
               "joint_rate_jump_rad_s": dict(zip(jn, [float(x) for x in ev["dv"][6:]])),
               "guidelines": gl, "reach_error_m": ev["reach_error"], "outside_margin_m": ev["outside_margin"],
               "start": self.start, "ipopt_status": self.ipopt_status, "iterations": int(self.iterations),
               "iterations_total": int(self.get("iterations_total", self.iterations)), "objective": float(self.objective),
               "search": self.get("search", {}),
               "timings": {f"{k}_s": float(v) for k, v in self.timings.items() if isinstance(v, float)}}
        if self.get("violations"):
            out["violations"] = self.violations
        ru = self.get("runner_up")
        if ru is not None:
            out["runner_up"] = {"start": ru.start, "q": dict(zip(keys, [float(x) for x in ru.q])),
                                "contact_s_m": float(ru.s), "objective": float(ru.objective),
                                "omega_tilde": dict(zip(jn, [float(x) for x in ru.check["omega"]]))}
        return out


def _result(problem, nlp, run, label, timings) -> SpatialPoseResult:
    xs = nlp.x.split(run["x"])
    q = np.r_[xs["base_pos"], xs["quat"] / np.linalg.norm(xs["quat"]), xs["qj"]]
    d = xs["d"] / np.linalg.norm(xs["d"])
    ev = evaluate(problem, q, float(xs["s"][0]), d)
    ok = _verified(ev) and run["status"] in _CONVERGED
    return SpatialPoseResult(status=Status.SUCCESS if ok else Status.INFEASIBLE, success=ok, message="", q=q,
                             x_blocks={k: np.asarray(v).copy() for k, v in xs.items()},
                             s=float(xs["s"][0]), direction=d, impulse=problem.impulse, check=ev, start=label,
                             ipopt_status=run["status"], iterations=run["iterations"], objective=run["f"],
                             timings=dict(timings), not_applicable=not_applicable(problem))


def _distinct(a: SpatialPoseResult, b: SpatialPoseResult) -> bool:
    return bool(np.max(np.abs(np.asarray(a.q[7:]) - np.asarray(b.q[7:]))) > 1e-3 or abs(a.s - b.s) > 1e-4)


def solve_spatial_pose(problem: SpatialPlanProblem, *, compile: bool | None = None, formulation: str = "explicit",
                       stacked: bool = True) -> SpatialPoseResult:
    """Solve the spatial stage 1 over every branch family; the best verified pose, with the runner-up.

    Returns
    -------
    SpatialPoseResult
        ``status`` OK when a start meets every hard guideline (checked by :func:`evaluate`),
        INFEASIBLE when none can (``violations`` names each guideline or constraint and the least
        violation found with the hard ones relaxed), FAILED when Ipopt converged from no start.
    """
    nlp = build_nlp(problem, compile=compile, formulation=formulation, stacked=stacked)
    timings = {"build": nlp.build_time, "compiled": nlp.compiled, "cache_hit": nlp.cache_hit}
    t0 = time.perf_counter()
    geo = geometry(problem)
    found = search_starts(problem, geo)
    runs, total_iter, solves = [], 0, 0
    hard = frozenset(k for k, g in problem.guidelines.items() if g.hard and k in SLACKS) | GEOMETRIC
    hard_b = [bounds(problem, nlp, st) for st in found.starts]
    todo = list(range(len(found.starts)))
    # The stack runs as long as its slowest copy and pays off when the copies converge together and
    # the search can stop at the objective floor, i.e. when a zero-reaction CoP exists. Without one
    # (the iiwa's flange) the copies took 7 to 200 iterations each and the stack cost more than
    # solving them one at a time (README "Spatial planning").
    if nlp.batch is not None and len(found.starts) > SOLO_MAX and applicability(problem)["last_exact"]:
        el_b = [bounds(problem, nlp, st, hard, ELASTIC_WEIGHT) for st in found.starts]
        while todo:
            chunk, todo = todo[:nlp.batch_size], todo[nlp.batch_size:]
            rs = _solve_stack(nlp, [_guess(problem, nlp, found.starts[i]) for i in chunk], [el_b[i] for i in chunk])
            total_iter += rs[0]["iterations"]
            solves += 1
            if rs[0]["status"] not in _CONVERGED:
                # The stack runs as long as its slowest copy: when it does not converge, its copies are
                # re-solved alone on the hard problem from where it left them, and the starts not yet
                # solved one at a time (the same outcome per start as an unstacked search).
                for i, r in zip(chunk, rs):
                    fine = _solve_once(nlp, r["x"], hard_b[i])
                    total_iter += fine["iterations"]
                    solves += 1
                    runs.append((i, fine))
                break
            for i, r in zip(chunk, rs):
                r["f"] = _hard_objective(nlp, r["x"], hard_b[i])
                runs.append((i, r))
            if _at_floor(problem, nlp, runs, hard_b, timings):
                todo = []
    for i in todo:
        r = _solve_once(nlp, _guess(problem, nlp, found.starts[i]), hard_b[i])
        total_iter += r["iterations"]
        solves += 1
        runs.append((i, r))
        if r["status"] in _CONVERGED and _at_floor(problem, nlp, runs, hard_b, timings):
            break
    order = sorted((ir for ir in runs if math.isfinite(ir[1]["f"])), key=lambda ir: ir[1]["f"])
    best = None
    rest = []
    for pos, (i, run) in enumerate(order):
        label = found.starts[i].label
        cand = None
        if run.get("batched"):
            fine = _solve_once(nlp, run["x"], hard_b[i])
            total_iter += fine["iterations"]
            solves += 1
            cand = _result(problem, nlp, fine, label, timings)
            if not cand.success:
                cand = None
        if cand is None:
            cand = _result(problem, nlp, dict(run, status="Solve_Succeeded") if run.get("batched") and
                           run["status"] in _CONVERGED else run, label, timings)
        if cand.success:
            best, rest = cand, order[pos + 1:]
            best.family = found.starts[i]
            break
    if best is not None:
        best, extra_iter, extra_solves = _continue_across(problem, nlp, found, best, timings)
        total_iter, solves = total_iter + extra_iter, solves + extra_solves
    timings["solve"] = time.perf_counter() - t0
    log = [dict(start=found.starts[i].label, ipopt_status=r["status"], iterations=r["iterations"], objective=r["f"],
                batched=bool(r.get("batched"))) for i, r in runs]
    search = dict(families=found.families, pruned=sum(found.pruned.values()), starts=len(found.starts), solves=solves,
                  branch_joints=[j + 1 for j in found.branch_joints])
    if best is not None:
        for i, run in rest:
            r = _result(problem, nlp, run if not run.get("batched") else dict(run, status="Solve_Succeeded"),
                        found.starts[i].label, timings)
            if r.success and _distinct(r, best):
                best.runner_up = r
                break
        early = "" if len(runs) == len(found.starts) else \
            f", the other {len(found.starts) - len(runs)} not needed: the objective is at its floor"
        na = not_applicable(problem)
        best.update(message=f"impact pose found: {found.summary()}{early}; {solves} Ipopt solves; best verified "
                            "independently" + (f"; not applicable: {', '.join(na)}" if na else ""),
                    timings=dict(timings), iterations_total=total_iter, starts=log, search=search)
        return best
    return _least_violation(problem, nlp, found, timings, total_iter, solves, log, search)


def _continue_across(problem, nlp, found: SpatialSearch, best, timings):
    """A best pose with a branch joint on its family's 0 bound is a point of the neighbouring
    family too, where the descent may go on: re-solve it there (the joint's half flipped), warm
    from the pose, and keep the result when it verifies with a lower objective. Repeated while
    the pose lands on another boundary (at most once per branch joint)."""
    import dataclasses  # noqa: PLC0415

    iters = solves = 0
    for _ in found.branch_joints:
        fam = best.family
        qj = np.asarray(best.q[7:])
        on = [j for j in found.branch_joints if abs(qj[j]) < 1e-6 and (fam.q_lo[j] == 0.0 or fam.q_hi[j] == 0.0)]
        if not on:
            break
        lo, hi = fam.q_lo.copy(), fam.q_hi.copy()
        for j in on:
            if fam.q_lo[j] == 0.0:
                lo[j], hi[j] = problem.q_min[j], 0.0
            else:
                lo[j], hi[j] = 0.0, problem.q_max[j]
        if np.any(hi - lo <= 1e-9):
            break
        flipped = ", ".join(problem.robot.joint_names[j] for j in on)
        nb = dataclasses.replace(fam, q_lo=lo, q_hi=hi, label=f"{fam.label}, continued across {flipped} = 0")
        b = bounds(problem, nlp, nb)
        x0 = nlp.x.pack(dict(best.x_blocks))
        run = _solve_once(nlp, x0, b)
        iters, solves = iters + run["iterations"], solves + 1
        cand = _result(problem, nlp, run, nb.label, timings)
        if not (cand.success and cand.objective < best.objective - 1e-12):
            break
        cand.family = nb
        best = cand
    return best, iters, solves


def _hard_objective(nlp, x, b) -> float:
    """A stacked copy's objective with the hard problem's weights (inf when it needed a slack
    that the hard problem keeps at zero)."""
    xs, ub = nlp.x.split(x), nlp.x.split(b[1])
    for k in SLACKS:
        if np.any((xs[f"slack_{k}"] > 1e-8) & (ub[f"slack_{k}"] == 0.0)):
            return math.inf
    return float(nlp.fg(x, b[4])[0])


def _at_floor(problem, nlp, runs, hard_b, timings) -> bool:
    cands = [(i, r) for i, r in runs if math.isfinite(r["f"]) and (r.get("batched") or r["status"] in _CONVERGED)]
    if not cands:
        return False
    _, r = min(cands, key=lambda ir: ir[1]["f"])
    res = _result(problem, nlp, dict(r, status="Solve_Succeeded"), "", timings)
    return bool(res.success and _floor_terms(problem, res.check) <= OBJECTIVE_FLOOR)


def _least_violation(problem, nlp, found, timings, total_iter, solves, log, search) -> SpatialPoseResult:
    """Every hard guideline and the geometric constraints relaxed (l1 slacks at RELAX_WEIGHT),
    each start solved alone: the least violating pose names what cannot be met and by how much."""
    t0 = time.perf_counter()
    relax = frozenset(k for k, g in problem.guidelines.items() if g.hard and k in SLACKS) | GEOMETRIC
    best, best_v = None, math.inf
    for st in found.starts:
        b = bounds(problem, nlp, st, relax, RELAX_WEIGHT)
        run = _solve_once(nlp, _guess(problem, nlp, st), b)
        total_iter += run["iterations"]
        solves += 1
        if run["status"] not in _CONVERGED:
            continue
        r = _result(problem, nlp, run, st.label, timings)
        v = _violation_total(r.check)
        if v < best_v:
            best, best_v = r, v
    timings = dict(timings, relax=time.perf_counter() - t0)
    timings["solve"] = timings.get("solve", 0.0) + timings["relax"]
    search = dict(search, solves=solves)
    if best is None:
        st = found.starts[0] if found.starts else None
        if st is None:
            raise SpatialPoseError("no start: every branch family is pruned by the joint limits")
        run = dict(x=_guess(problem, nlp, st), f=math.nan, status="not solved", iterations=0)
        r = _result(problem, nlp, run, st.label, timings)
        r.update(status=Status.FAILED, success=False, timings=timings, iterations_total=total_iter, starts=log,
                 search=search, message=f"the pose NLP did not converge from any start, even relaxed ({found.summary()})")
        return r
    viol = []
    for k, g in best.check["guidelines"].items():
        if g["applicable"] and g["hard"] and not g["met"]:
            viol.append(dict(name=k, violation=g["violation"], unit=g["unit"]))
    ev = best.check
    if ev["reach_error"] > 1e-7:
        viol.append(dict(name="reach", violation=ev["reach_error"], unit="m", note="target point out of reach"))
    if ev["outside_margin"] < -1e-7:
        viol.append(dict(name="outside", violation=-ev["outside_margin"], unit="m",
                         note="the robot would have to be inside the target"))
    if not viol:
        best.update(status=Status.SUCCESS, success=True, message="impact pose found (after a relaxed re-solve)",
                    timings=timings, iterations_total=total_iter, starts=log, search=search)
        return best
    names = ", ".join(f"{v['name']} (least violation {v['violation']:.3g}{' ' + v['unit'] if v['unit'] else ''})"
                      for v in viol)
    best.update(status=Status.INFEASIBLE, success=False, violations=viol, timings=timings, iterations_total=total_iter,
                starts=log, search=search,
                message=f"no impact pose meets the hard guidelines: {names} (searched {found.summary()})")
    return best


def _violation_total(ev) -> float:
    v = sum(g["violation"] for g in ev["guidelines"].values() if g["applicable"] and g["hard"])
    return v + ev["reach_error"] + max(0.0, -ev["outside_margin"])


def pose_of(problem: SpatialPlanProblem, result: SpatialPoseResult) -> dict:
    """The pose keyed by the robot's configuration names."""
    return dict(zip(problem.robot.q_names, [float(x) for x in result.q]))


def world_rotation(result) -> np.ndarray:
    return quat_matrix(result.q[3:7])
