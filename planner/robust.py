"""Robust impact poses: stage 1 planned against sampled uncertainty (issue 13, item 4).

The nominal stage-1 pose (:func:`planner.pose.solve_pose`) drives Omega~ to zero at the CoP
of the *nominal* robot for the *nominal* impact. When the contact point, the impulse
direction, the robot's numbers or the pre-impact state are uncertain, the reaction that
actually develops is that of a perturbed impact. This module re-plans the pose against K
sampled scenarios of that uncertainty, inside the stage-1 NLP:

* the pose variables, the geometric constraints (contact at the target, robot outside it,
  system CM placement) and every guideline are stage 1's, evaluated on the nominal
  scenario: the hard guidelines stay hard there, soft ones keep their penalised slacks;
* the nominal sum w_i Omega~_i^2 of the objective is replaced by a risk measure of the
  scenario costs c_ik = w_i Omega~_ik^2 (Omega~ of joint i in scenario k, exact multibody
  impulse model, eq. 9):

  ``expected``    (1/K) sum_k sum_i c_ik  (the mean of stage 1's cost over the scenarios);
  ``worst_case``  max_ik c_ik, through an epigraph variable t >= c_ik;
  ``cvar``        CVaR_alpha of max_i c_ik (Rockafellar-Uryasev): eta + sum_k u_k / ((1 - alpha) K)
                  with u_k >= c_ik - eta, u_k >= 0.

Each scenario is one column of a parameter matrix (contact offset along and across the last
link, rotation of the impulse direction, impulse magnitude, the robot parameter vector theta
and a configuration offset dq): the scenario kernel is one SX Function of (q, s, scenario)
built on the parametric multibody model (:func:`dynamics.multibody.parametric`) and mapped
over the K columns, so new samples or a perturbed robot never rebuild or recompile anything.
The solve starts from the nominal optimum and from its runner-up (another family's pose),
so it is a local improvement of stage 1; the robust pose is then re-verified independently
(:func:`planner.guidelines.evaluate` through :func:`planner.pose._pose_result`) on the
nominal scenario, and both poses are evaluated on a fresh set of samples.

Why the nominal CoP pose is often robust already (paper Sec. 3, eq. 7): for one link on its
joint, Omega~^2 = cos^2 phi + (C_ID - 1)^2 sin^2 phi with C_ID - 1 = C_MD r~ (eq. 40): an
even function of the impact point's offset from the CoP and of the direction error about
phi = 90 deg, so symmetric errors in the contact point and the direction leave the CoP the
best contact point, and the cos^2 phi share of a direction error is not compensable by any
pose (Sec. 3.1). l_cop = rho + I_c / (m rho) (eq. 12) is not linear in the mass, so a
spread of the struck link's mass and inertia moves the best contact slightly (outboard for
Table 1's link 2). What a robust pose mostly trades is a freedom the nominal objective
does not see: when the nominal optimum is a family of poses with Omega~ = 0 (a free base:
any base attitude), their reactions off the CoP differ, because the inboard joints and the
base take the reaction that leaves joint n differently (README, "Robust plans").
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import OptimizeResult

from dynamics.errors import PreimpactError
from dynamics.multibody import Multibody, parametric
from dynamics.store import STORE

from .problem import PlanProblem
from .robust_problem import MAX_SCENARIOS, OBJECTIVES, RobustSpec


class RobustError(PreimpactError):
    """The robust pose NLP could not be set up."""


@dataclass(frozen=True)
class Scenarios:
    """K impact scenarios as arrays (SI): what the robust NLP takes as parameters.

    Attributes
    ----------
    along_m, across_m : ndarray (K,)
        Offset of the actual contact point from the planned [s, 0], along the last link's axis
        and normal to it (its local x and y), m.
    direction_rad : ndarray (K,)
        Rotation of the impulse direction from the planned one (target normal), rad, ccw.
    impulse_Ns : ndarray (K,)
        Impulse magnitude, N s (Omega~ does not depend on it; the base jump does).
    theta : ndarray (K, 4 + 6 n)
        Robot parameter vector of each scenario (:meth:`Robot.parameter_values` order).
    dq : ndarray (K, nv)
        Offset of the pre-impact configuration from the planned pose (m, rad).
    """

    along_m: np.ndarray
    across_m: np.ndarray
    direction_rad: np.ndarray
    impulse_Ns: np.ndarray
    theta: np.ndarray
    dq: np.ndarray

    @property
    def count(self) -> int:
        return int(np.asarray(self.along_m).size)

    @classmethod
    def nominal(cls, problem: PlanProblem, k: int = 1) -> "Scenarios":
        """k copies of the nominal scenario (no offsets, the problem's robot and impulse)."""
        r = problem.robot
        z = np.zeros(k)
        return cls(z, z.copy(), z.copy(), np.full(k, problem.impact.impulse),
                   np.tile(np.asarray(r.parameter_values(), dtype=float), (k, 1)), np.zeros((k, r.nv)))

    @classmethod
    def from_samples(cls, problem: PlanProblem, samples) -> "Scenarios":
        """The scenarios of :class:`planner.uncertainty.Samples` (the campaign's columns, SI): contact
        offsets, direction error, |P| (1 + impulse_rel), the perturbed robot and joint-angle deviations."""
        r = problem.robot
        n = samples.n
        dq = np.zeros((n, r.nv))
        dq[:, r.nv - r.n:] = samples.q_deviation(r.n)
        return cls(np.array(samples.get("contact_along_m"), dtype=float),
                   np.array(samples.get("contact_across_m"), dtype=float),
                   np.array(samples.get("direction_error_rad"), dtype=float),
                   problem.impact.impulse * (1.0 + np.array(samples.get("impulse_rel"), dtype=float)),
                   np.array(samples.theta(), dtype=float), dq)

    def validate(self, problem: PlanProblem) -> "Scenarios":
        """The arrays as float arrays of consistent shapes (RobustError otherwise)."""
        k = self.count
        r = problem.robot
        shapes = dict(along_m=(k,), across_m=(k,), direction_rad=(k,), impulse_Ns=(k,),
                      theta=(k, r.parameter_count), dq=(k, r.nv))
        out = {}
        for f in _FIELDS:
            a = np.asarray(getattr(self, f), dtype=float)
            if a.shape != shapes[f]:
                raise RobustError(f"scenario array {f} must have shape {shapes[f]}, got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise RobustError(f"scenario array {f} holds non-finite values")
            out[f] = a
        return Scenarios(**out)


_FIELDS = ("along_m", "across_m", "direction_rad", "impulse_Ns", "theta", "dq")


# ---------------------------------------------------------------------- the scenario kernel
def _scenario_blocks(problem: PlanProblem):
    from .pose import Blocks

    r = problem.robot
    b = Blocks("scenario")
    for name, size in (("along", 1), ("across", 1), ("direction", 1), ("impulse", 1), ("dq", r.nv),
                       ("theta", r.parameter_count)):
        b.add(name, size)
    return b


def pack_scenarios(problem: PlanProblem, sc: Scenarios) -> np.ndarray:
    """The scenario parameter matrix (scenario size x K) of the kernel, column k = scenario k."""
    blocks = _scenario_blocks(problem)
    cols = [blocks.pack(dict(along=sc.along_m[k], across=sc.across_m[k], direction=sc.direction_rad[k],
                             impulse=sc.impulse_Ns[k], dq=sc.dq[k], theta=sc.theta[k]))
            for k in range(sc.count)]
    return np.column_stack(cols) if cols else np.zeros((blocks.stack().numel(), 0))


def scenario_kernel(problem: PlanProblem) -> ca.Function:
    """The scenario kernel of ``problem``'s structure (:func:`_build_kernel`), built once per structure."""
    from .pose import structure_key

    return STORE.get("robust_scenario_kernel", structure_key(problem), lambda: _build_kernel(problem))


def _build_kernel(problem: PlanProblem) -> ca.Function:
    """SX Function ``robust_scenario``: (q, s, normal, scenario) -> omega_sq (n).

    The actual impact of one scenario: configuration q + dq, contact point [s + along, across]
    in the last link's frame, impulse ``impulse`` along the planned direction ``normal``
    rotated by ``direction``, the scenario's robot numbers theta. In ``ic2`` mode the joints
    apply IC2's torque impulses (eq. 53) for the actual robot, contact point and impulse, as a
    campaign's cases do (:mod:`planner.campaign.cases`): IC2 with exact knowledge of the impact.
    Omega~_i^2 of every joint (squared: smooth at the zero a CoP impact reaches).
    """
    pmb = parametric(problem.robot)
    r = pmb.model
    n, nv = r.n, r.nv
    blocks = _scenario_blocks(problem)
    sc = blocks.stack()
    parts = dict(zip(blocks.names(), ca.vertsplit(sc, np.cumsum([0] + [blocks.size(k) for k in blocks.names()])
                                                    .tolist())))
    q, s = ca.SX.sym("q", nv), ca.SX.sym("s")
    normal = ca.SX.sym("normal", 2)
    c, sn = ca.cos(parts["direction"]), ca.sin(parts["direction"])
    u = ca.vertcat(c * normal[0] - sn * normal[1], sn * normal[0] + c * normal[1])
    P = parts["impulse"] * u
    qa = q + parts["dq"]
    p = ca.vertcat(s + parts["along"], parts["across"])
    modes = problem.impact_mode.joint_modes(n)
    if problem.impact_mode.is_ic2:
        dtau = pmb.ic2(q=qa, p=p, P=P, theta=parts["theta"])["dtau"]
    else:
        dtau = ca.DM.zeros(len(r.actuated))
    out = pmb.impact(n, modes)(q=qa, v=ca.DM.zeros(nv), p=p, P=P, dtau=dtau, theta=parts["theta"])
    N = out["N"]
    omega_sq = ca.vertcat(*[ca.dot(N[:, i], N[:, i]) for i in range(n)]) / ca.dot(P, P)
    return ca.Function("robust_scenario", [q, s, normal, sc], [omega_sq], ["q", "s", "normal", "scenario"],
                       ["omega_sq"], {"cse": True})


def omega_tilde(problem: PlanProblem, q, s: float, sc: Scenarios) -> np.ndarray:
    """Omega~ (K x n) of every scenario at the pose (q, s): the scenario kernel mapped over K."""
    k = sc.count
    f = scenario_kernel(problem).map(k)
    om2 = f(np.asarray(q, dtype=float), float(s), np.asarray(problem.target.normal, dtype=float),
            pack_scenarios(problem, sc))
    return np.sqrt(np.maximum(np.array(om2).reshape(problem.robot.n, k, order="F").T, 0.0))


def risk(objective: str, alpha: float, c: np.ndarray) -> float:
    """The risk measure of scenario costs ``c`` (K x n, c_ik = w_i Omega~_ik^2), numerically.

    ``expected``: mean over k of sum_i c_ik; ``worst_case``: max; ``cvar``: CVaR_alpha of
    max_i c_ik by the Rockafellar-Uryasev formula minimised over eta exactly (eta at one of
    the sample values).
    """
    c = np.atleast_2d(np.asarray(c, dtype=float))
    if objective == "expected":
        return float(np.mean(np.sum(c, axis=1)))
    if objective == "worst_case":
        return float(np.max(c))
    z = np.max(c, axis=1)
    k = z.size
    return float(min(e + np.sum(np.maximum(z - e, 0.0)) / ((1.0 - alpha) * k) for e in z))


# ---------------------------------------------------------------------- the NLP
@dataclass
class RobustNLP:
    """The robust pose NLP for one robot structure, joint modes, K and risk measure."""

    solver: ca.Function
    x: object  # planner.pose.Blocks of the decision variables
    p: object
    g: object
    k: int
    objective: str
    build_time: float
    #: (x, p) -> the risk term alone (the robust objective without penalties and the base term)
    risk_term: ca.Function
    #: Whether the CVaR form of omega_bound is imposed (variables eta_bound, u_bound).
    bound_cvar: bool = False
    #: (x, p) -> CVaR_beta of max_i Omega~_ik^2 / b_i^2 (0 without the CVaR bound).
    bound_term: ca.Function | None = None


def build_robust_nlp(problem: PlanProblem, k: int, objective: str, bound_cvar: bool = False) -> RobustNLP:
    """The robust NLP of ``problem``'s structure for K scenarios and one risk measure, built once
    (:data:`dynamics.store.STORE`); the samples, the robot's numbers and the target are parameters.
    ``bound_cvar``: also the CVaR form of the omega_bound guideline over the scenarios."""
    from .pose import structure_key

    key = structure_key(problem) + (k, objective, bound_cvar, problem.solver.max_iter, problem.solver.tol)
    if not STORE.has("robust_nlp", key):
        return STORE.get("robust_nlp", key, lambda: _build_nlp(problem, k, objective, bound_cvar))
    nlp = STORE.get("robust_nlp", key, None)
    return RobustNLP(nlp.solver, nlp.x, nlp.p, nlp.g, nlp.k, nlp.objective, 0.0, nlp.risk_term, nlp.bound_cvar,
                     nlp.bound_term)


def _build_nlp(problem: PlanProblem, k: int, objective: str, bound_cvar: bool) -> RobustNLP:
    """The stage-1 NLP with its nominal Omega~ term replaced by the risk over K scenarios.

    The decision, parameter and constraint blocks carry stage 1's names (so stage 1's bounds,
    :func:`planner.pose._bounds`, apply unchanged) plus ``t`` (worst_case) or ``eta``, ``u``
    (cvar) and the scenario parameters ``scenarios`` (K columns).
    """
    from .pose import IPOPT_OPTIONS, stage1_graph

    if objective not in OBJECTIVES:
        raise RobustError(f"robust objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if not 1 <= k <= MAX_SCENARIOS:
        raise RobustError(f"the robust NLP takes 1..{MAX_SCENARIOS} scenarios, got {k}")
    t0 = time.perf_counter()
    pmb = parametric(problem.robot)
    robot = pmb.model
    n = robot.n
    ns = _scenario_blocks(problem).stack().numel()
    # ---- stage 1's blocks, rows and objective (planner.pose.stage1_graph), then the robust ones
    gr = stage1_graph(problem, pmb)
    x, p, g, f_rest = gr.x, gr.p, gr.g, gr.f_rest
    if objective == "worst_case":
        x.add("t", 1)
    elif objective == "cvar":
        x.add("eta", 1)
        x.add("u", k)
    if bound_cvar:
        x.add("eta_bound", 1)
        x.add("u_bound", k)
    p.add("alpha", 1)
    p.add("scenarios", ns * k)
    p.add("bound_sq", n)
    p.add("bound_alpha", 1)
    # The nominal part is one SX Function; the scenarios enter through the mapped kernel (MX).
    xs, ps = x.stack(), p.stack()
    nominal = ca.Function("robust_nominal", [xs, ps], [f_rest, g.stack()], ["x", "p"], ["f", "g"], {"cse": True})
    X, Pm = ca.MX.sym("x", xs.numel()), ca.MX.sym("p", ps.numel())
    xv, pv = _split_mx(x, X), _split_mx(p, Pm)
    f0, g0 = nominal(X, Pm)
    qm = ca.vertcat(xv["base_xy"], xv["theta_b"], xv["qj"])
    om2 = scenario_kernel(problem).map(k)(qm, xv["s"], pv["normal"], ca.reshape(pv["scenarios"], ns, k))
    C = ca.repmat(pv["w_omega"], 1, k) * om2  # n x K scenario costs c_ik
    rows = []
    if objective == "expected":
        r_term = ca.sum1(ca.sum2(C)) / k
    elif objective == "worst_case":
        r_term = xv["t"]
        rows.append(ca.vec(C - xv["t"]))
    else:
        r_term = xv["eta"] + ca.sum1(xv["u"]) / ((1.0 - pv["alpha"]) * k)
        rows.append(ca.vec(C - xv["eta"] - ca.repmat(ca.reshape(xv["u"], 1, k), n, 1)))
    bound_term = ca.MX(0)
    if bound_cvar:
        # CVaR_beta of max_i Omega~_ik^2 / b_i^2 <= 1: at least a share beta of the scenarios meets every
        # bound (CVaR bounds the beta-quantile from above), a convex, smooth stand-in for the chance constraint.
        ratio = om2 / ca.repmat(pv["bound_sq"], 1, k)
        ub = xv["u_bound"]
        rows.append(ca.vec(ratio - xv["eta_bound"] - ca.repmat(ca.reshape(ub, 1, k), n, 1)))
        bound_term = xv["eta_bound"] + ca.sum1(ub) / ((1.0 - pv["bound_alpha"]) * k)
        rows.append(bound_term - 1.0)
    gm = ca.vertcat(g0, *rows)
    opts = dict(IPOPT_OPTIONS, **{"ipopt.max_iter": problem.solver.max_iter, "ipopt.tol": problem.solver.tol})
    solver = ca.nlpsol("robust_pose", "ipopt", {"x": X, "p": Pm, "f": f0 + r_term, "g": gm}, opts)
    risk_term = ca.Function("robust_risk", [X, Pm], [r_term], ["x", "p"], ["risk"])
    bound_fn = ca.Function("robust_bound_cvar", [X, Pm], [bound_term], ["x", "p"], ["cvar"])
    return RobustNLP(solver, x, p, g, k, objective, time.perf_counter() - t0, risk_term, bound_cvar, bound_fn)


def _split_mx(blocks, vec) -> dict:
    out, i = {}, 0
    for name in blocks.names():
        m = blocks.size(name)
        out[name] = vec[i:i + m]
        i += m
    return out


def _bounds(problem: PlanProblem, nlp: RobustNLP, sc: Scenarios, alpha: float, cm=None,
            bound_alpha: float | None = None):
    """lbx, ubx, lbg, ubg, p: stage 1's (:func:`planner.pose._bounds`) plus the robust blocks."""
    from .pose import _bounds as stage1_bounds

    lbx, ubx, lbg, ubg, par = stage1_bounds(problem, nlp, cm=cm)
    lo, hi, pv = nlp.x.split(lbx), nlp.x.split(ubx), nlp.p.split(par)
    for name, (a, b) in dict(t=(0.0, np.inf), eta=(-np.inf, np.inf), u=(0.0, np.inf), eta_bound=(-np.inf, np.inf),
                             u_bound=(0.0, np.inf)).items():
        if name in lo:
            lo[name], hi[name] = np.full(lo[name].size, a), np.full(hi[name].size, b)
    pv["alpha"] = np.array([alpha])
    g = problem.guidelines.get("omega_bound")
    pv["bound_sq"] = (np.asarray(g.bound) + g.tolerance) ** 2 if g is not None else np.ones(problem.robot.n)
    pv["bound_alpha"] = np.array([bound_alpha if bound_alpha is not None else 0.5])
    pv["scenarios"] = pack_scenarios(problem, sc).ravel(order="F")
    extra = {"expected": 0, "worst_case": problem.robot.n * nlp.k, "cvar": problem.robot.n * nlp.k}[nlp.objective]
    if nlp.bound_cvar:
        extra += problem.robot.n * nlp.k + 1
    lbg = np.concatenate([lbg, np.full(extra, -np.inf)])
    ubg = np.concatenate([ubg, np.zeros(extra)])
    return nlp.x.pack(lo), nlp.x.pack(hi), lbg, ubg, nlp.p.pack(pv)


def _guess(problem: PlanProblem, nlp: RobustNLP, sc: Scenarios, q, s: float, alpha: float,
           bound_alpha: float | None) -> np.ndarray:
    """Decision vector at the pose (q, s): slacks closed, t / eta, u at the scenarios' values there."""
    q = np.asarray(q, dtype=float)
    w = np.asarray(problem.objective.omega_weights, dtype=float)
    om2 = omega_tilde(problem, q, s, sc) ** 2
    c = w * om2
    z = np.max(c, axis=1)
    vals = dict(base_xy=q[0:2], theta_b=q[2], qj=q[3:], s=s, t=float(np.max(c)))
    if nlp.objective == "cvar":
        eta = float(np.quantile(z, alpha))
        vals.update(eta=eta, u=np.maximum(z - eta, 0.0))
    if nlp.bound_cvar:
        zb = np.max(om2 / _bound_sq(problem), axis=1)
        eta = float(np.quantile(zb, bound_alpha))
        vals.update(eta_bound=eta, u_bound=np.maximum(zb - eta, 0.0))
    return nlp.x.pack(vals)


def _bound_sq(problem: PlanProblem) -> np.ndarray:
    """(bound_i + tolerance)^2 of the omega_bound guideline, per joint."""
    g = problem.guidelines["omega_bound"]
    return (np.asarray(g.bound, dtype=float) + g.tolerance) ** 2


def bound_cvar(problem: PlanProblem, beta: float, omega: np.ndarray) -> float:
    """CVaR_beta of max_i Omega~_ik^2 / (bound_i + tolerance)^2 over the K rows of ``omega`` (K x n), numerically."""
    return risk("cvar", beta, omega ** 2 / _bound_sq(problem))


@dataclass
class RobustSolve:
    """One robust NLP solve: the verified pose and what it cost."""

    pose: object  # planner.result.PoseResult, verified on the nominal scenario
    start: str
    ipopt_status: str
    iterations: int
    objective: float
    risk: float
    time: float
    #: The NLP's own value of its risk term at the solution (t, eta + sum u / ((1 - alpha) K), or the mean).
    nlp_risk: float


def solve_robust_pose(problem: PlanProblem, nominal, sc: Scenarios, objective: str, alpha: float = 0.9,
                      mb: Multibody | None = None, *,
                      bound_alpha: float | None = None) -> tuple[RobustSolve | None, list[dict]]:
    """Minimise the risk of Omega~ over the scenarios ``sc`` from the nominal stage-1 pose.

    Starts: the nominal optimum (``nominal``, a verified :class:`planner.result.PoseResult`)
    and its runner-up when it has one (the best pose of another family). Each converged solve
    is verified on the nominal scenario by stage 1's own check (every hard guideline, the
    contact, the robot outside the target); the verified one of least objective is returned
    (None when none verifies), with the log of every start.
    """
    from .pose import _CONVERGED, _pose_result, cm_target, numeric_multibody

    sc = sc.validate(problem)
    mb = mb if mb is not None else numeric_multibody(problem)
    if bound_alpha is not None and "omega_bound" not in problem.guidelines:
        raise RobustError("the CVaR form of omega_bound needs an omega_bound guideline")
    nlp = build_robust_nlp(problem, sc.count, objective, bound_alpha is not None)
    bounds = _bounds(problem, nlp, sc, alpha, cm=cm_target(problem, mb), bound_alpha=bound_alpha)
    lbx, ubx, lbg, ubg, par = bounds
    starts = [("nominal", nominal)]
    if nominal.get("runner_up") is not None:
        starts.append(("runner-up", nominal.runner_up))
    best, log = None, []
    w = np.asarray(problem.objective.omega_weights, dtype=float)
    for label, pose in starts:
        x0 = np.clip(_guess(problem, nlp, sc, pose.q, pose.s, alpha, bound_alpha), lbx, ubx)
        t0 = time.perf_counter()
        sol = nlp.solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=par)
        dt = time.perf_counter() - t0
        st = nlp.solver.stats()
        xopt = np.clip(np.array(sol["x"]).ravel(), lbx, ubx)
        xs = nlp.x.split(xopt)
        run = dict(x=xs, f=float(sol["f"]), status=st["return_status"], iterations=int(st["iter_count"]), time=dt)
        r = _pose_result(problem, mb, run, f"robust from {label} ({pose.start})", {})
        om = omega_tilde(problem, r.q, r.s, sc)
        rk = risk(objective, alpha, w * om ** 2)
        own = float(nlp.risk_term(xopt, par))
        ok = bool(run["status"] in _CONVERGED and r.success)
        entry = dict(start=label, ipopt_status=run["status"], iterations=run["iterations"], objective=run["f"],
                     risk=rk, time_s=dt)
        if bound_alpha is not None:
            # checked on the pose itself, not on the NLP's eta and u
            entry["bound_cvar"] = bound_cvar(problem, bound_alpha, om)
            ok = ok and entry["bound_cvar"] <= 1.0 + 1e-9
        entry["verified"] = ok
        log.append(entry)
        if ok and (best is None or run["f"] < best.objective):
            best = RobustSolve(r, label, run["status"], run["iterations"], run["f"], rk, dt, own)
    return best, log


# ---------------------------------------------------------------------- the robust plan
#: Percentiles of Omega~ reported for each pose on the fresh samples (%).
PERCENTILES = (50, 90, 99)
#: Bootstrap resamples of the fresh samples for the interval of the p99 difference.
BOOTSTRAP = 1000


def p99_difference_interval(om_a: np.ndarray, om_b: np.ndarray, seed: int, level: float = 0.95) -> np.ndarray:
    """Paired bootstrap interval (n x 2) of p99(om_a) - p99(om_b) per joint, the two poses evaluated on the
    same M samples (rows): the cases are resampled together, :data:`BOOTSTRAP` times (``seed``)."""
    rng = np.random.default_rng([int(seed), 99])
    m, n = om_a.shape
    both = np.hstack([om_a, om_b])  # one percentile call per resample for both poses
    diffs = np.empty((BOOTSTRAP, n))
    for b in range(BOOTSTRAP):
        p = np.percentile(both[rng.integers(0, m, m)], 99, axis=0)
        diffs[b] = p[:n] - p[n:]
    tail = 100.0 * (1.0 - level) / 2.0
    return np.percentile(diffs, [tail, 100.0 - tail], axis=0).T


#: Cases per mapped call of the campaign's case kernel in the fresh evaluation (one mapped Function
#: per robot structure whatever M: the last call is padded).
EVALUATION_BATCH = 1024


def evaluate(problem: PlanProblem, q, s: float, samples) -> np.ndarray:
    """Omega~ (M x n) of the pose (q, s) on the campaign samples ``samples``, by the campaign's case
    evaluator (:mod:`planner.campaign.cases`): the same physics as a ``preimpact campaign`` of that
    pose, and an implementation independent of this module's scenario kernel."""
    from .campaign.cases import NominalImpact
    from .campaign.cases import evaluate as evaluate_cases

    r = problem.robot
    modes = "ic2" if problem.impact_mode.is_ic2 else problem.impact_mode.joint_modes(r.n)
    nom = NominalImpact(robot=r, q=tuple(float(x) for x in q), v=(0.0,) * r.nv, link=r.n, point_m=(float(s), 0.0),
                        direction=tuple(problem.target.normal), impulse_Ns=problem.impact.impulse, joints=modes,
                        source=problem.source)
    # CasADi's virtual machine: 10000 cases of the 2-link robot take 0.18 s there against 0.15 s
    # compiled, which would first cost a C build on a cold cache.
    res = evaluate_cases(nom, samples, batch=EVALUATION_BATCH, compile=False)
    return np.asarray(res.omega_tilde, dtype=float)


def _per_joint(robot, values) -> dict:
    return {name: float(v) for name, v in zip(robot.joint_names, np.ravel(values))}


def pose_summary(problem: PlanProblem, q, s: float, train: Scenarios, objective: str, alpha: float,
                 om_fresh: np.ndarray) -> dict:
    """One pose's side of the report: the pose (q, s), Omega~ of the nominal impact there, the risk over
    the K optimisation scenarios, and the statistics of Omega~ over the fresh samples ``om_fresh`` (M x n)."""
    r = problem.robot
    w = np.asarray(problem.objective.omega_weights, dtype=float)
    q = np.asarray(q, dtype=float)
    out = dict(pose=dict(q=dict(zip(r.q_keys, q.tolist())), contact_s_m=float(s)),
               omega_tilde=_per_joint(r, omega_tilde(problem, q, s, Scenarios.nominal(problem))[0]),
               risk=risk(objective, alpha, w * omega_tilde(problem, q, s, train) ** 2),
               omega_tilde_mean=_per_joint(r, np.mean(om_fresh, axis=0)))
    for pc in PERCENTILES:
        out[f"omega_tilde_p{pc}"] = _per_joint(r, np.percentile(om_fresh, pc, axis=0))
    out["omega_tilde_max"] = _per_joint(r, np.max(om_fresh, axis=0))
    g = problem.guidelines.get("omega_bound")
    out["exceed_probability"] = (_per_joint(r, np.mean(om_fresh > np.asarray(g.bound) + g.tolerance, axis=0))
                                 if g is not None else None)
    return out


class RobustResult(OptimizeResult):
    """A robust plan's stage 1: the nominal and the robust pose side by side.

    Attributes
    ----------
    status : planner.vocabulary.Status
        ``success`` (a robust pose verified on the nominal scenario), ``failed`` (no start
        verified: ``message`` says why), ``skipped`` (stage 1 found no nominal pose).
    success : bool
    message : str
    objective, alpha, scenarios, seed, evaluation_cases, evaluation_seed
        The :class:`planner.robust_problem.RobustSpec` that was solved.
    pose : planner.result.PoseResult or None
        The robust pose, verified like a stage-1 pose (stage 2 approaches it).
    nominal, robust : dict
        :func:`pose_summary` of the nominal stage-1 pose and of the robust one, evaluated on the
        same K scenarios and the same M fresh samples.
    p99_reduction : dict
        Per joint, 1 - robust p99 / nominal p99 on the fresh samples.
    p99_difference_ci95 : dict
        Per joint, [lo, hi]: 95 % paired bootstrap interval of nominal p99 - robust p99
        (:func:`p99_difference_interval`); above zero, the robust pose's p99 is lower beyond the
        sampling noise of M cases.
    approach : dict or None
        The same summary of the impact stage 2 plans for the robust pose (its re-simulated final
        pose and contact distance), once :meth:`evaluate_approach` ran; None otherwise.
    samples : tuple
        (K scenarios, M fresh :class:`planner.uncertainty.Samples`), kept for :meth:`evaluate_approach`.
    starts : list of dict
        Every robust solve: ``start``, ``ipopt_status``, ``iterations``, ``objective``, ``risk``,
        ``time_s``, ``verified``.
    timings : dict
        ``sample_s``, ``build_s``, ``solve_s``, ``evaluate_s``.
    """

    def evaluate_approach(self, problem: PlanProblem, approach) -> None:
        """Evaluate the impact stage 2 actually plans, the re-simulated final pose at the approach's
        contact distance (both within the guidelines' bands of the robust pose), on the same K
        scenarios and fresh samples: ``approach`` (a :func:`pose_summary`, None until called)."""
        train, fresh = self.samples
        q, s = np.asarray(approach.resim.qT, dtype=float), float(approach["s"])
        self["approach"] = pose_summary(problem, q, s, train, self.objective, self.alpha,
                                        evaluate(problem, q, s, fresh))

    def to_dict(self) -> dict:
        from .result import jsonable

        keys = ("objective", "alpha", "scenarios", "seed", "evaluation_cases", "evaluation_seed", "omega_bound_alpha",
                "nominal", "robust", "approach", "p99_reduction", "p99_difference_ci95", "starts", "timings")
        d = dict(status=str(self.status), success=bool(self.success), message=self.message)
        d.update({k: self.get(k) for k in keys})
        return jsonable(d)

    def report_lines(self, problem: PlanProblem) -> list[str]:
        """The side-by-side text block of ``preimpact plan``."""
        lines = [f"robust pose ({self.objective}{f', alpha {self.alpha:g}' if self.objective == 'cvar' else ''} "
                 f"over {self.scenarios} scenarios, seed {self.seed}): {self.status}: {self.message}"]
        if not self.get("robust"):
            return lines
        nom, rob = self.nominal, self.robust
        keys = problem.robot.q_keys
        lines.append(f"  {'':<26}{'nominal':>14}{'robust':>14}")
        for k in keys:
            f = (lambda x: f"{math.degrees(x):.4f} deg") if k.endswith("_rad") else (lambda x: f"{x:.6f} m")
            lines.append(f"  {k:<26}{f(nom['pose']['q'][k]):>14}{f(rob['pose']['q'][k]):>14}")
        lines.append(f"  {'contact_s_m':<26}{nom['pose']['contact_s_m']:>14.6f}{rob['pose']['contact_s_m']:>14.6f}")
        lines.append(f"  {'risk (K scenarios)':<26}{nom['risk']:>14.4e}{rob['risk']:>14.4e}")
        lines.append(f"  Omega~ on {self.evaluation_cases} fresh samples (seed {self.evaluation_seed}), per joint:")
        rows = [("nominal", nom), ("robust", rob)] + ([("approach", self.approach)] if self.get("approach") else [])
        for j in problem.robot.joint_names:
            for i, (label, side) in enumerate(rows):
                lines.append(f"    {j if i == 0 else '':<10}{label:<9}" + "  ".join(
                    f"{lab} {side[key][j]:.4g}" for lab, key in _STAT_COLUMNS)
                    + (f"  P(> bound) {side['exceed_probability'][j]:.4g}" if side["exceed_probability"] else ""))
        if self.get("p99_difference_ci95"):
            lines.append("  p99 nominal - robust, 95 % paired bootstrap interval: " + ", ".join(
                f"{j} [{lo:.3g}, {hi:.3g}]" for j, (lo, hi) in self.p99_difference_ci95.items()))
        if self.get("approach"):
            lines.append(f"  (approach: the impact stage 2 plans for the robust pose, at s = "
                         f"{self.approach['pose']['contact_s_m']:.6f} m from its re-simulated final state)")
        return lines


_STAT_COLUMNS = (("nominal impact", "omega_tilde"), ("mean", "omega_tilde_mean"), ("p50", "omega_tilde_p50"),
                 ("p90", "omega_tilde_p90"), ("p99", "omega_tilde_p99"), ("max", "omega_tilde_max"))


def solve_robust(problem: PlanProblem, nominal, mb: Multibody | None = None, *,
                 spec: RobustSpec | None = None) -> RobustResult:
    """The robust pose of ``problem`` (its ``robust:`` section, or ``spec``) from the stage-1 ``nominal``.

    The K optimisation scenarios and the M fresh evaluation samples are drawn from the spec's
    uncertainty with its two seeds (:meth:`planner.uncertainty.Uncertainty.sample`); both poses
    are evaluated on the same K scenarios and on the same M fresh samples.
    """
    from .vocabulary import Status

    spec = spec if spec is not None else problem.robust
    if spec is None:
        raise RobustError("the problem has no robust: section")
    t0 = time.perf_counter()
    train = Scenarios.from_samples(problem, spec.uncertain.sample(spec.scenarios, spec.seed))
    fresh = spec.uncertain.sample(spec.evaluation_cases, spec.evaluation_seed)
    t_sample = time.perf_counter() - t0
    head = dict(objective=spec.objective, alpha=spec.alpha, scenarios=train.count, seed=spec.seed,
                evaluation_cases=fresh.n, evaluation_seed=spec.evaluation_seed,
                omega_bound_alpha=spec.omega_bound_alpha)
    if not nominal.success:
        return RobustResult(status=Status.SKIPPED, success=False, pose=None, nominal=None, robust=None,
                            p99_reduction=None, starts=[], timings=dict(sample_s=t_sample),
                            message="no nominal impact pose: the robust pose needs stage 1's as its start", **head)
    t1 = time.perf_counter()
    nlp = build_robust_nlp(problem, train.count, spec.objective, spec.omega_bound_alpha is not None)
    best, log = solve_robust_pose(problem, nominal, train, spec.objective, spec.alpha, mb,
                                  bound_alpha=spec.omega_bound_alpha)
    t_solve = time.perf_counter() - t1
    t2 = time.perf_counter()
    om_nom = evaluate(problem, nominal.q, nominal.s, fresh)
    nom = pose_summary(problem, nominal.q, nominal.s, train, spec.objective, spec.alpha, om_nom)
    timings = dict(sample_s=t_sample, build_s=nlp.build_time, solve_s=t_solve - nlp.build_time)
    if best is None:
        timings["evaluate_s"] = time.perf_counter() - t2
        why = "; ".join(f"from the {e['start']} pose: Ipopt {e['ipopt_status']}"
                        + ("" if e["ipopt_status"] not in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
                           else ", but the pose fails stage 1's verification on the nominal scenario") for e in log)
        return RobustResult(status=Status.FAILED, success=False, pose=None, nominal=nom, robust=None,
                            p99_reduction=None, starts=log, timings=timings,
                            message=f"no robust pose verified ({why})", **head)
    om_rob = evaluate(problem, best.pose.q, best.pose.s, fresh)
    rob = pose_summary(problem, best.pose.q, best.pose.s, train, spec.objective, spec.alpha, om_rob)
    red = {j: (1.0 - rob["omega_tilde_p99"][j] / nom["omega_tilde_p99"][j]) if nom["omega_tilde_p99"][j] > 0
           else 0.0 for j in problem.robot.joint_names}
    ci = dict(zip(problem.robot.joint_names,
                  p99_difference_interval(om_nom, om_rob, spec.evaluation_seed).tolist()))
    timings["evaluate_s"] = time.perf_counter() - t2  # the two evaluations and the bootstrap
    worst_n = max(nom["omega_tilde_p99"].values())
    worst_r = max(rob["omega_tilde_p99"].values())
    msg = (f"robust pose verified on the nominal scenario (from the {best.start} pose, Ipopt {best.ipopt_status}, "
           f"{best.iterations} iterations); risk over the {train.count} scenarios {nom['risk']:.4g} -> "
           f"{rob['risk']:.4g}; largest 99th-percentile Omega~ on {fresh.n} fresh samples "
           f"{worst_n:.4g} (nominal) -> {worst_r:.4g} (robust)")
    return RobustResult(status=Status.SUCCESS, success=True, pose=best.pose, nominal=nom, robust=rob,
                        p99_reduction=red, p99_difference_ci95=ci, starts=log, timings=timings, message=msg,
                        approach=None,
                        samples=(train, fresh), **head)

