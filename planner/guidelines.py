"""Guideline residuals of an impact pose, symbolic (CasADi SX/MX) and numeric.

The same expressions build the stage-1 NLP, the stage-2 terminal constraints and
the independent check of a result, so a guideline means one thing everywhere.

Pose variables: ``q`` (nv: x_b, y_b, theta_b, q_1..q_n; README.md's ordering) and
``s`` (m), the contact point [s, 0] in the last link's frame. The impulse on the
robot is ``P = impulse * normal`` (target's outward unit normal).

Residuals (each a column vector; "equality" ones are driven into [-tol, tol],
"bound" ones must satisfy value <= bound + tol):

=================  ======================================================  ========
name               residual                                                 unit
=================  ======================================================  ========
normal_links       cos of the angle between successive joint-CM lines        -
                   (links i-1, i for i = 2..n; 0 when normal)
normal_impact      cos of the angle between P and the last link's            -
                   joint-CM line (0 for a normal impact, eq. 7's phi = 90)
cop                s - l_cop of the last link (eq. 12)                      m
joint_at_cop       joint_distance_{i-1} - l_cop_{i-1}, i = 2..n (design,    m
                   constant: the pose cannot change it)
omega_bound        Omega~_i (exact multibody, eq. 9) per joint              -
base_jump          |dv| of the base CM                                       m/s
base_rate_jump     |d omega| of the base                                     rad/s
=================  ======================================================  ========
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from dynamics.multibody import Multibody

from .problem import BOUND_GUIDELINES, DESIGN_GUIDELINES, PlanProblem


def link_line_angles(robot, q) -> list:
    """Absolute angle (rad) of each link's joint-CM line: theta_i + cm_angle_i."""
    th = q[2]
    out = []
    for i, link in enumerate(robot.links):
        th = th + q[3 + i]
        out.append(th + link.cm_angle)
    return out


def normal_links(robot, q):
    """cos of the relative angle between successive links' joint-CM lines (n-1 values)."""
    a = link_line_angles(robot, q)
    return ca.vertcat(*[ca.cos(a[i] - a[i - 1]) for i in range(1, robot.n)]) if robot.n > 1 else ca.DM.zeros(0, 1)


def normal_impact(robot, q, normal):
    """cos of the angle between the impulse direction and the last link's joint-CM line (1 value)."""
    a = link_line_angles(robot, q)[-1]
    return ca.cos(a) * normal[0] + ca.sin(a) * normal[1]


def cop(robot, s):
    """Distance of the impact line from the last link's CoP along its joint-CM line, m (eq. 12).

    The contact point [s, 0] lies on the link axis. An impulse normal to the
    joint-CM line acts along a line that crosses the joint-CM line at
    s cos(cm_angle), so that crossing, not s itself, must sit at l_cop
    (README "Conventions", joint-to-CM line and CoP). For a CM on the axis
    this is s - l_cop.
    """
    last = robot.links[-1]
    return s * (last.cm / last.rho) - last.l_cop  # cos(cm_angle) = cm / rho


def joint_at_cop(robot) -> np.ndarray:
    """Design residual joint_distance_{i-1} - l_cop_{i-1} for joints 2..n, m (numeric)."""
    return np.array([robot.links[i - 1].joint_distance - robot.links[i - 1].l_cop for i in range(1, robot.n)])


def impulse_vector(problem: PlanProblem, normal=None, impulse=None):
    """P = impulse * normal (N s); ``normal``/``impulse`` may be symbols (stage-1 parameters)."""
    nrm = ca.DM(problem.target.normal) if normal is None else normal
    mag = problem.impact.impulse if impulse is None else impulse
    return mag * nrm


def impact_terms(mb: Multibody, problem: PlanProblem, q, s, P) -> dict:
    """Exact impulsive impact at [s, 0] of the last link (Multibody.impact called on q, s, P).

    Works on symbols (returns expressions) and on numbers (returns DM). A parametric ``mb``
    gets its own parameter symbols (the result is then a function of ``mb.theta``). Returns a dict with
    ``dv`` (nv), ``N`` (2 x n, N s), ``omega_sq`` (n, Omega~_i^2), ``dtau`` (torque impulses in
    robot.actuated order: the IC2 ones in ic2 mode, else zeros), ``lam`` and ``omega_eq7_sq``.
    Omega~^2 is returned rather than Omega~ because the square root is not differentiable at
    the zero that a CoP impact reaches.
    """
    robot = problem.robot
    n = robot.n
    p = ca.vertcat(s, 0)
    modes = problem.impact_mode.joint_modes(n)
    if problem.impact_mode.is_ic2:
        dtau = mb.ic2(q=q, p=p, P=P, **mb.params_in)["dtau"]
    else:
        dtau = ca.DM.zeros(len(robot.actuated))
    v0 = ca.DM.zeros(robot.nv)  # the impulse response does not depend on the pre-impact velocity
    out = mb.impact(n, modes)(q=q, v=v0, p=p, P=P, dtau=dtau, **mb.params_in)
    N = out["N"]
    PP = ca.dot(P, P)
    omega_sq = ca.vertcat(*[ca.dot(N[:, i], N[:, i]) for i in range(n)]) / PP
    return dict(dv=out["dv"], N=N, omega_sq=omega_sq, dtau=dtau, lam=out["lam"], T=out["T"],
                omega_eq7=out["omega_eq7"], omega=out["omega"])


def residual_expressions(mb: Multibody, problem: PlanProblem, q, s, normal=None, impulse=None,
                         terms: dict | None = None) -> tuple[dict, dict]:
    """Residual of every pose guideline (symbolic or numeric) and the impact terms.

    Returns ``(residuals, terms)``: residuals keyed by guideline name, terms from
    :func:`impact_terms` (or the ``terms`` given, e.g. from another impulse formulation).

    Bound-type guidelines give the squared quantity under ``<name>_sq`` as well (smooth at 0),
    which the NLP constrains against the squared bound.
    """
    robot = mb.model  # the problem's robot, or its parametric stand-in
    nrm = ca.DM(problem.target.normal) if normal is None else normal
    P = impulse_vector(problem, nrm, impulse)
    t = impact_terms(mb, problem, q, s, P) if terms is None else terms
    dv = t["dv"]
    res = {
        "normal_links": normal_links(robot, q),
        "normal_impact": normal_impact(robot, q, nrm),
        "cop": cop(robot, s),
        "omega_bound_sq": t["omega_sq"],
        "base_jump_sq": dv[0] ** 2 + dv[1] ** 2,
        "base_rate_jump_sq": dv[2] ** 2,
    }
    return res, t


@dataclass(frozen=True)
class GuidelineReport:
    """One guideline's outcome at a pose."""

    name: str
    residual: tuple[float, ...]
    """Residual values, in ``unit`` (one per joint pair, joint, or a single value)."""
    tolerance: float
    """Tolerance on the residual, in ``unit``."""
    hard: bool
    met: bool
    bound: tuple[float, ...]
    """Bound of a bound-type guideline, in ``unit`` (empty otherwise)."""
    unit: str
    """Unit of residual, tolerance and bound (``-``, ``m``, ``m/s``, ``rad/s``)."""
    kind: str
    """``equality``, ``bound`` or ``design``."""

    @property
    def violation(self) -> float:
        """Largest amount by which the guideline misses its tolerance (0 when met)."""
        if self.kind == "bound":
            return max([0.0] + [r - b - self.tolerance for r, b in zip(self.residual, self.bound)])
        return max([0.0] + [abs(r) - self.tolerance for r in self.residual])

    def to_dict(self) -> dict:
        """JSON form (README "Outputs", ``stage1.guidelines.<guideline>``)."""
        return dict(kind=self.kind, residual=list(self.residual), tolerance=self.tolerance,
                    bound=list(self.bound), unit=self.unit, hard=self.hard, met=self.met, violation=self.violation)

    @classmethod
    def from_dict(cls, name: str, d: dict) -> "GuidelineReport":
        """Inverse of :meth:`to_dict` (a JSON null residual, i.e. a non-finite one, reads as NaN)."""
        def nums(xs):
            return tuple(math.nan if x is None else float(x) for x in xs)
        return cls(name, nums(d["residual"]), math.nan if d["tolerance"] is None else float(d["tolerance"]),
                   bool(d["hard"]), bool(d["met"]), nums(d.get("bound") or ()), str(d["unit"]), str(d["kind"]))


@dataclass(frozen=True)
class Evaluation:
    """What :func:`evaluate` found at a pose: the guideline reports and the impact terms."""

    reports: dict[str, GuidelineReport]
    """Guideline name -> report, for every guideline of the problem."""
    terms: dict[str, np.ndarray]
    """Numeric impact terms of :func:`impact_terms` (``dv``, ``N``, ``dtau``, ``omega``...)."""


UNITS = {"normal_links": "-", "normal_impact": "-", "cop": "m", "joint_at_cop": "m", "omega_bound": "-",
         "base_jump": "m/s", "base_rate_jump": "rad/s"}


def evaluate(problem: PlanProblem, q, s, mb: Multibody | None = None, *, slack: float = 1e-9) -> Evaluation:
    """Numeric residual of every guideline in ``problem`` at the pose (q, s).

    Evaluated from numeric Multibody Functions (the robot's numbers folded in; built here
    unless given), not from the NLP, so it checks a solver's answer independently. ``slack`` absorbs round-off in the ``met`` test.

    Returns
    -------
    Evaluation
        ``reports`` (name -> :class:`GuidelineReport`) and ``terms`` (numeric impact terms).
    """
    mb = mb if mb is not None else Multibody(problem.robot)
    q = ca.DM(np.asarray(q, dtype=float))
    res, terms = residual_expressions(mb, problem, q, float(s))
    num = {k: np.array(ca.DM(v)).ravel() for k, v in res.items()}
    out: dict = {}
    for name, g in problem.guidelines.items():
        if name in DESIGN_GUIDELINES:
            r = joint_at_cop(problem.robot)
            kind, bound = "design", []
        elif name in BOUND_GUIDELINES:
            r = np.sqrt(np.maximum(num[f"{name}_sq"], 0.0))
            kind, bound = "bound", list(g.bound)
        else:
            r = num[name]
            kind, bound = "equality", []
        r = tuple(float(x) for x in r)
        bound = tuple(float(b) for b in bound)
        if kind == "bound":
            met = all(x <= b + g.tolerance + slack for x, b in zip(r, bound))
        else:
            met = all(abs(x) <= g.tolerance + slack for x in r)
        out[name] = GuidelineReport(name, r, g.tolerance, g.hard, met, bound, UNITS[name], kind)
    return Evaluation(out, {k: np.array(ca.DM(v)) for k, v in terms.items()})
