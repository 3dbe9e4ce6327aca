"""Starting points of the stage-1 search: one family of poses per sign pattern of the normal links.

The hard pose guidelines split the pose space into disjoint families. ``normal_links``
holds when each link's joint-CM line is at +90 or -90 deg from the previous one
(cos(a_i - a_{i-1}) = 0, a_i the absolute angle of link i's joint-CM line), and
``normal_impact`` when the last one is at +90 or -90 deg from the target normal. A
family is one choice of these signs: sigma_2..sigma_n (the sign pattern of the normal
links) and epsilon (the last link's orientation along the target surface), 2^n families
in all, disjoint for any tolerance below 90 deg. Within a family every absolute link
angle is fixed, so the chain from joint 1 to the contact point is a rigid shape of
fixed orientation: joint 1 sits at ``target - v(s)`` and only the contact distance s
and the base attitude theta_b are left. The base placement removes most of those:

* ``fixed`` base: joint 1 lies on the circle of radius |mount| around the base CM, so
  |w - s u_n| = |mount| with w = target - v_0 - base: a quadratic in s (0, 1 or 2
  roots on the admissible s interval), theta_b from the direction of w - s u_n.
* ``cm`` base: momentum puts the system CM at c*; the links' CMs are fixed relative to
  joint 1, so m_b R(theta_b) mount = M (w' - s u_n) with
  w' = target - v_0 - c* + sum_i m_i r_i / M: the same quadratic with radius
  |mount| m_b / M.
* ``free`` and ``box`` bases: s at the CoP (the objective's preference) and one start per
  family: theta_b at the first base attitude offset of ``solver.base_starts_deg`` (about the
  initial attitude, or about the attitude that puts the base nearest the box centre) whose
  start meets the geometric constraints, else the least violating of those and of the
  attitude that puts the base CM farthest out of the target. The attitude stays a variable
  of the NLP, so the start only has to be in the right family.

Each start built this way meets ``normal_links``, ``normal_impact`` and the contact at
the target exactly (and the CM placement, and ``cop`` when s is at the CoP), so the NLP
only has to settle what is left (bound guidelines, the outside constraint, joint limits).

A family is *pruned* (no start in the main search) only when it provably holds no pose
meeting the hard guidelines: a joint angle q_2..q_n outside its limits by more than the
normal-links tolerance allows (every 2 pi wrap considered), a joint 1..n-1 on the wrong
side of the target surface, or (fixed and cm bases) the reach equation missing on the
whole s interval, each by more than the largest change the tolerance bands can make
(:func:`_angle_slack`: every absolute link angle may move by at most
delta_impact + (n - i) delta_links, and a point moves by at most the lever arm times that).
With both angle guidelines hard, every family that can hold a feasible pose therefore
gets a start; the least-violation search uses a start of every family, pruned or not.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from .problem import PlanProblem

#: Absolute slack (m or rad) on the pruning tests, far above round-off, far below any tolerance.
PRUNE_SLACK = 1e-9


@dataclass
class Start:
    """One starting point of the stage-1 search."""

    label: str
    """Human-readable family and variant, e.g. ``links +-+, last link -, contact at 0.53 m``."""
    guess: dict
    """Initial values of the NLP blocks ``base_xy`` (m), ``theta_b`` (rad), ``qj`` (rad), ``s`` (m)."""
    pattern: tuple[int, ...]
    """(epsilon, sigma_2, ..., sigma_n): the last link's orientation and the normal-link signs."""
    pruned: str = ""
    """Why the family cannot hold a pose meeting the hard guidelines ('' when it may)."""
    violation: float = 0.0
    """How far the start is from the geometric constraints (outside, joint-1 limits, reach, box), m or rad."""


@dataclass
class Search:
    """Every start of the search, with the count of families and of pruned ones by reason."""

    starts: list[Start]
    families: int
    pruned: dict[str, int] = field(default_factory=dict)

    @property
    def candidates(self) -> list[Start]:
        """Starts of the families that may hold a feasible pose, those meeting the geometric
        constraints first (the main search solves them in this order)."""
        return sorted((s for s in self.starts if not s.pruned), key=lambda s: s.violation)

    def summary(self) -> str:
        """E.g. ``32 sign-pattern families, 20 pruned (14 outside, 6 reach), 14 starts``."""
        n_pruned = sum(self.pruned.values())
        why = ", ".join(f"{v} {k}" for k, v in sorted(self.pruned.items()))
        return (f"{self.families} sign-pattern families, {n_pruned} pruned" + (f" ({why})" if why else "")
                + f", {len(self.candidates)} start{'' if len(self.candidates) == 1 else 's'}")


def _u(theta) -> np.ndarray:
    return np.array([math.cos(theta), math.sin(theta)])


def _rot(theta) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def wrap_into(angle: float, lo: float, hi: float) -> tuple[float, float]:
    """The 2 pi wrap of ``angle`` nearest the middle of [lo, hi] and how far it lies outside (0 inside).

    If any wrap lies in [lo, hi], the one nearest the middle does (the others are 2 pi away),
    and when none does it is the nearest to the interval.
    """
    mid = 0.5 * (lo + hi) if math.isfinite(lo) and math.isfinite(hi) else (lo if math.isfinite(lo) else
                                                                           hi if math.isfinite(hi) else 0.0)
    a = angle + 2.0 * math.pi * round((mid - angle) / (2.0 * math.pi))
    return a, max(lo - a, a - hi, 0.0)


def _hard_tol(problem: PlanProblem, name: str) -> float | None:
    """The angle (rad) a hard angle guideline lets its 90 deg move, None when it is soft or absent."""
    g = problem.guidelines.get(name)
    if g is None or not g.hard:
        return None
    return math.asin(min(g.tolerance, 1.0))


def _angle_slack(problem: PlanProblem) -> np.ndarray | None:
    """Largest change of each absolute link-axis angle within the hard angle tolerances (rad), or None.

    theta_i = a_n - sum_{k>i} (a_k - a_{k-1}) - alpha_i: each difference may move by
    delta_links and a_n by delta_impact. None (no pruning) unless both guidelines are hard.
    """
    d_links = _hard_tol(problem, "normal_links")
    d_imp = _hard_tol(problem, "normal_impact")
    n = problem.robot.n
    if d_imp is None or (n > 1 and d_links is None):
        return None
    d_links = d_links or 0.0
    return np.array([d_imp + (n - 1 - i) * d_links for i in range(n)])


def s_interval(problem: PlanProblem) -> tuple[float, float, bool]:
    """Admissible contact distances [s_lo, s_hi] (m) and whether a hard ``cop`` can be met on them.

    The contact segment, cut to the hard CoP band |s cos(alpha) - l_cop| <= tol when ``cop``
    is hard. An empty cut leaves the segment (and False): no pose meets ``cop`` then.
    """
    lo, hi = problem.contact.s_min, problem.contact.s_max
    g = problem.guidelines.get("cop")
    last = problem.robot.links[-1]
    ca_ = math.cos(last.cm_angle)
    if g is None or not g.hard or ca_ <= 1e-12:
        return lo, hi, True
    b_lo, b_hi = (last.l_cop - g.tolerance) / ca_, (last.l_cop + g.tolerance) / ca_
    if max(lo, b_lo) > min(hi, b_hi) + PRUNE_SLACK:
        return lo, hi, False
    return max(lo, b_lo), max(max(lo, b_lo), min(hi, b_hi)), True


def _circle_roots(w: np.ndarray, u: np.ndarray, rho: float, lo: float, hi: float) -> list[float]:
    """The s in [lo, hi] with |w - s u| = rho (u a unit vector)."""
    b = float(w @ u)
    disc = b * b - float(w @ w) + rho * rho
    if disc < 0.0:
        return []
    r = math.sqrt(disc)
    roots = [b - r] if r < 1e-12 else [b - r, b + r]
    return [min(max(x, lo), hi) for x in roots if lo - 1e-12 <= x <= hi + 1e-12]


def _circle_miss(w: np.ndarray, u: np.ndarray, rho: float, lo: float, hi: float) -> tuple[float, float]:
    """(min over s in [lo, hi] of | |w - s u| - rho |, an s reaching it)."""
    b = float(w @ u)
    cands = [lo, hi, min(max(b, lo), hi)]
    disc = b * b - float(w @ w) + rho * rho
    if disc >= 0.0:
        cands += [min(max(b + sg * math.sqrt(disc), lo), hi) for sg in (-1.0, 1.0)]
    best = min(cands, key=lambda s: abs(float(np.linalg.norm(w - s * u)) - rho))
    return abs(float(np.linalg.norm(w - best * u)) - rho), best


def search_starts(problem: PlanProblem, target: np.ndarray, cm_star: np.ndarray | None) -> Search:
    """Every family's starts (module docstring), pruned families marked.

    Parameters
    ----------
    target : (2,) array
        Where the contact point must be (m): the target point at the contact time.
    cm_star : (2,) array or None
        The system CM at contact (m), for the ``cm`` base placement.
    """
    robot, n = problem.robot, problem.robot.n
    q_min, q_max = [l.q_min for l in robot.links], [l.q_max for l in robot.links]
    links = robot.links
    nrm = np.asarray(problem.target.normal, dtype=float)
    phi = math.atan2(nrm[1], nrm[0])
    alpha = np.array([l.cm_angle for l in links])
    d = np.array([l.joint_distance for l in links])
    mount = np.asarray(robot.base.mount, dtype=float)
    m_links = np.array([l.mass for l in links])
    M, m_b = robot.total_mass, robot.base.mass
    q0 = np.asarray(problem.state.q, dtype=float)
    mode = problem.base.position
    slack = _angle_slack(problem)
    d_links = _hard_tol(problem, "normal_links")
    s_lo, s_hi, cop_ok = s_interval(problem)
    last = links[-1]
    s_cop = last.l_cop / math.cos(last.cm_angle) if math.cos(last.cm_angle) > 1e-12 else s_hi
    s_pref = min(max(s_cop, s_lo), s_hi)
    offsets = [math.radians(o) for o in problem.solver.base_starts_deg]
    if mode == "fixed":
        base_fixed = q0[0:2].copy()
    elif mode == "box":
        (xl, xh), (yl, yh) = problem.base.box
        box_lo, box_hi = np.array([xl, yl]), np.array([xh, yh])
        base_fixed = np.clip(q0[0:2], box_lo, box_hi)
    else:
        base_fixed = None

    starts: list[Start] = []
    pruned: dict[str, int] = {}
    families = 0
    for eps in (1, -1):
        for sig in itertools.product((1, -1), repeat=n - 1):
            families += 1
            pattern = (eps,) + sig
            a = np.zeros(n)
            a[n - 1] = phi + eps * math.pi / 2
            for i in range(n - 1, 0, -1):
                a[i - 1] = a[i] - sig[i - 1] * math.pi / 2
            theta = a - alpha
            why = "" if cop_ok else "cop"
            # Joints 2..n: fixed by the pattern up to the normal-links tolerance.
            qj = np.zeros(n)
            for i in range(1, n):
                qi, out = wrap_into(theta[i] - theta[i - 1], q_min[i], q_max[i])
                if d_links is not None and out > d_links + PRUNE_SLACK and not why:
                    why = "joint limits"
                qj[i] = min(max(qi, q_min[i]), q_max[i])
            un = _u(theta[n - 1])
            v0 = sum((d[i] * _u(theta[i]) for i in range(n - 1)), np.zeros(2))
            # Joints 1..n-1 outside the target: side_k(s) = -s un.n - sum_{i=k}^{n-2} d_i u_i.n.
            if slack is not None and not why:
                for k in range(n - 1):
                    rest = -sum(d[i] * float(_u(theta[i]) @ nrm) for i in range(k, n - 1))
                    side = max(rest - s * float(un @ nrm) for s in (s_lo, s_hi))
                    bound = s_hi * slack[n - 1] + sum(d[i] * slack[i] for i in range(k, n - 1))
                    if side + bound < -PRUNE_SLACK:
                        why = "outside"
                        break
            # Per base placement: (label suffix, s, theta_b) variants.
            variants: list[tuple[str, float, float]] = []
            if mode in ("fixed", "cm"):
                if mode == "fixed":
                    w = np.asarray(target) - v0 - base_fixed
                    rho = float(np.linalg.norm(mount))
                    w_slack = 0.0 if slack is None else (s_hi * slack[n - 1]
                                                         + sum(d[i] * slack[i] for i in range(n - 1)))
                else:
                    r = []
                    for i, link in enumerate(links):
                        ri = sum((d[k] * _u(theta[k]) for k in range(i)), np.zeros(2))
                        r.append(ri + _rot(theta[i]) @ np.array([link.cm, link.cm_offset]))
                    w = np.asarray(target) - v0 - np.asarray(cm_star) + sum(mi * ri for mi, ri in zip(m_links, r)) / M
                    rho = float(np.linalg.norm(mount)) * m_b / M
                    w_slack = 0.0
                    if slack is not None:
                        w_slack = s_hi * slack[n - 1] + sum(d[i] * slack[i] for i in range(n - 1))
                        w_slack += sum(m_links[i] / M * (sum(d[k] * slack[k] for k in range(i))
                                                         + links[i].rho * slack[i]) for i in range(n))
                if rho < 1e-12:  # joint 1 at the base CM: theta_b is free, s is fixed by the reach alone
                    miss, s_best = _circle_miss(w, un, 0.0, s_lo, s_hi)
                    variants = [(f"base {math.degrees(o):+g} deg", s_best, q0[2] + o) for o in offsets]
                else:
                    roots = _circle_roots(w, un, rho, s_lo, s_hi)
                    miss, s_best = _circle_miss(w, un, rho, s_lo, s_hi)
                    if slack is not None and not roots and miss > w_slack + PRUNE_SLACK and not why:
                        why = "reach"
                    for s in (roots or [s_best]):
                        dd = w - s * un
                        variants.append((f"contact at {s:.4g} m", s, math.atan2(dd[1], dd[0]) - math.atan2(mount[1], mount[0])))
            else:
                j1 = np.asarray(target) - v0 - s_pref * un
                if mode == "box":
                    c = 0.5 * (box_lo + box_hi)
                    dd = j1 - c
                    centre = math.atan2(dd[1], dd[0]) - math.atan2(mount[1], mount[0]) if np.any(dd) else q0[2]
                else:
                    centre = q0[2]
                # The attitude that puts the base CM farthest out of the target, after the offsets.
                out_most = math.atan2(-nrm[1], -nrm[0]) - math.atan2(mount[1], mount[0])
                variants = [(f"base {math.degrees(o):+g} deg", s_pref, centre + o) for o in offsets]
                variants.append(("base farthest out", s_pref, out_most))
            fam = (f"links {''.join('+' if x > 0 else '-' for x in sig)}, " if n > 1 else "") + \
                f"last link {'+' if eps > 0 else '-'}"
            family = []
            for suffix, s, th_b in variants:
                q1, out = wrap_into(theta[0] - th_b, q_min[0], q_max[0])
                if out > 0.0:
                    q1 = min(max(q1, q_min[0]), q_max[0])
                    if mode in ("free", "box"):  # the base turns instead of joint 1
                        th_b, out = theta[0] - q1, 0.0
                qj[0] = q1
                j1 = np.asarray(target) - v0 - s * un
                base = base_fixed.copy() if mode == "fixed" else j1 - _rot(th_b) @ mount
                # How far the start is from meeting the geometric constraints (0: it meets them).
                joints = [j1 + sum((d[i] * _u(theta[i]) for i in range(k)), np.zeros(2)) for k in range(n - 1)]
                sides = [float((p - np.asarray(target)) @ nrm) for p in [base] + joints]
                viol = max(0.0, -min(sides)) + out
                if mode == "box":
                    viol += float(np.linalg.norm(base - np.clip(base, box_lo, box_hi)))
                if mode in ("fixed", "cm"):
                    viol += abs(float(np.linalg.norm(w - s * un)) - rho)
                family.append(Start(label=f"{fam}, {suffix}", pattern=pattern, pruned=why, violation=viol,
                                    guess=dict(base_xy=base, theta_b=float(th_b), qj=qj.copy(), s=float(s))))
            if mode in ("free", "box"):
                # The attitude is a free variable: one start per family, the first offset whose start
                # meets the geometric constraints (else the least violating one).
                family = [min(family, key=lambda st: st.violation)]
            if why:
                pruned[why] = pruned.get(why, 0) + 1
                family = family[:1]  # one start of a pruned family, for the least-violation search
            starts.extend(family)
    return Search(starts=starts, families=families, pruned=pruned)
