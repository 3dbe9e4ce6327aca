"""Planning problems built from their answer: a random robot, a feasible impact pose, the target on it.

Shared by the property tests (tests/test_pose_search.py) and the benchmark
(benchmarks/pose_search.py). :func:`generated_case` draws, from a seeded numpy Generator:

* a robot of n links: base mass, inertia and mount; per link mass, length, joint distance
  (up to the length), CM along and (half the time) across the axis, inertia; the last
  link's inertia is drawn through its CoP so that the CoP lies on the link;
* an impact pose meeting the hard guidelines exactly: the joint-CM lines of successive
  links at +90 or -90 deg in a random sign pattern, the contact at the last link's CoP,
  the target normal perpendicular to the last joint-CM line, pointing to the robot's side
  (base CM and joints 1..n-1 at least ``margin`` outside the target surface; a pose that
  cannot be made so is drawn again);
* joint limits around the pose (sometimes the full circle, sometimes tight);
* the base placement consistent with the pose: ``fixed`` at its base position, ``cm``
  with an initial state (other joint angles, a base drift velocity) whose momentum carries
  the system CM to the pose's by the contact time, or ``free``.

The generating pose ``q``, ``s`` and its stage-1 objective (:func:`pose_objective`, from
fresh Multibody Functions, not from the NLP) come with the problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynamics import Multibody
from dynamics.robot import Base, Link, Robot
from planner import guidelines as G
from planner.blocks import State
from planner.problem import (BasePlacement, Contact, Guideline, Horizon, Impact, ImpactMode, Objective, PlanProblem,
                             SolverOptions, Target)

DEG = math.pi / 180
#: The contact time stage 1 assumes for the horizon below (middle of [t_min, t_max]), s.
T_MIN, T_MAX = 5.0, 20.0


@dataclass
class Case:
    """A generated problem and the pose it was built from."""

    problem: PlanProblem
    q: np.ndarray
    """Generating pose (m, rad), README ordering."""
    s: float
    """Generating contact distance (m)."""
    pattern: tuple[int, ...]
    """Normal-link signs sigma_2..sigma_n of the generating pose."""
    objective: float
    """Stage-1 objective at the generating pose."""
    mb: Multibody
    """Fresh Multibody Functions of the robot (independent of the planner's)."""


def wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def random_robot(rng: np.random.Generator, n: int) -> Robot:
    """A planar robot of n links with random numbers (see the module docstring)."""
    ang = rng.uniform(-math.pi, math.pi)
    base = Base(mass=float(rng.uniform(50.0, 400.0)), inertia=float(rng.uniform(5.0, 80.0)),
                mount=(float(rng.uniform(0.2, 0.8) * math.cos(ang)), float(rng.uniform(0.2, 0.8) * math.sin(ang))),
                actuation="reaction_wheel", wheel_torque_limit=50.0)
    links = []
    for i in range(n):
        length = float(rng.uniform(0.4, 1.2))
        cm = float(rng.uniform(0.25, 0.6) * length)
        off = float(rng.uniform(-0.15, 0.15) * length) if rng.random() < 0.5 else 0.0
        mass = float(rng.uniform(2.0, 30.0))
        jd = length if (i == n - 1 or rng.random() < 0.5) else float(rng.uniform(0.6, 1.0) * length)
        rho, cos_a = math.hypot(cm, off), cm / math.hypot(cm, off)
        if i == n - 1:  # CoP on the link: l_cop / cos(alpha) <= 0.95 length
            l_cop = rho + float(rng.uniform(0.15, 0.85)) * (0.95 * length * cos_a - rho)
            inertia = mass * rho * (l_cop - rho)
        else:
            inertia = mass * length ** 2 * float(rng.uniform(0.02, 0.12))
        links.append(Link(name=f"link{i + 1}", mass=mass, inertia=inertia, cm=cm, joint_distance=jd, length=length,
                          cm_offset=off, torque_limit=50.0, rate_limit=30.0 * DEG))
    return Robot(name=f"random{n}", base=base, links=tuple(links))


def pattern_pose(robot: Robot, theta_b: float, q1: float, pattern) -> np.ndarray:
    """Joint angles (rad) of the pose whose successive joint-CM lines turn by sigma_i 90 deg."""
    q = np.zeros(robot.n)
    q[0] = q1
    for i in range(1, robot.n):
        q[i] = wrap(pattern[i - 1] * math.pi / 2 + robot.links[i - 1].cm_angle - robot.links[i].cm_angle)
    return np.concatenate([[0.0, 0.0, theta_b], q])


def pose_objective(problem: PlanProblem, q, s, mb: Multibody) -> float:
    """Stage-1 objective at (q, s) from fresh Functions (soft guidelines' penalties included).

    sum_i w_i Omega~_i^2 + w_b (m_b |dv_b| / |P|)^2 + the soft guidelines' weighted excess;
    the centring term (1e-4 x squared residuals that are ~0 here) is left out.
    """
    ev = G.evaluate(problem, q, s, mb)
    rep, terms = ev.reports, ev.terms
    om = np.asarray(terms["omega"]).ravel()
    dv = np.asarray(terms["dv"]).ravel()
    P = problem.impact.impulse
    f = float(np.dot(problem.objective.omega_weights, om ** 2))
    f += problem.objective.base_jump_weight * (problem.robot.base.mass * math.hypot(dv[0], dv[1]) / P) ** 2
    for name, g in rep.items():
        if g.hard or g.kind == "design":
            continue
        w = problem.guidelines[name].weight
        if g.kind == "bound":  # the NLP's slack on value^2 <= (bound + tol)^2
            f += w * sum(max(0.0, r * r - (b + g.tolerance) ** 2) for r, b in zip(g.residual, g.bound))
        else:
            f += w * sum(max(0.0, abs(r) - g.tolerance) for r in g.residual)
    return f


def generated_case(seed: int, n: int, base: str = "cm", mode: str = "free", cop_hard: bool | None = None,
                   margin: float = 0.02, tol_deg: float = 0.01, perturb: float = 0.0, contact: str = "cop",
                   robot: Robot | None = None, limits: str = "random") -> Case:
    """A problem built from a random feasible impact pose (module docstring), reproducible from ``seed``.

    Parameters
    ----------
    base : {"cm", "fixed", "free", "box"}
        Base placement of the problem (consistent with the pose; ``box``: a random box around
        the pose's base position).
    mode : {"free", "ic2", "mixed"}
        Joint modes at impact; "mixed" locks a random non-empty subset of the joints (no
        Omega~ bound then: the reactions do not vanish).
    tol_deg : float
        Tolerance of the hard normal_links / normal_impact guidelines, deg.
    perturb : float in [0, 1)
        The pose's 90 deg angles (and the normal) are off by up to ``perturb * tol_deg``
        each, at random: a feasible pose inside the tolerance bands rather than at their
        centre (it probes the family pruning's margins).
    contact : {"cop", "tip"}
        Contact at the last link's CoP (free segment around it) or at its tip (tip-only segment).
    limits : {"random", "full"}
        Joint limits around the pose: 60 % full circle, 30 % 0.3-2.5 rad either side, 10 %
        tight (0.02-0.3 rad either side); or all the full circle.
    robot : Robot, optional
        Use this robot (its joint limits are redrawn around the pose) instead of a random one:
        many problems on one robot share one compiled NLP.
    """
    rng = np.random.default_rng(seed)
    dev = perturb * tol_deg * DEG
    given = robot
    while True:
        robot = given if given is not None else random_robot(rng, n)
        n = robot.n
        mb = Multibody(robot)
        for _ in range(50):
            pattern = tuple(int(x) for x in rng.choice([-1, 1], size=n - 1))
            q = pattern_pose(robot, float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(-math.pi, math.pi)),
                             pattern)
            q[4:] += rng.uniform(-dev, dev, size=n - 1)
            last = robot.links[-1]
            s = last.l_cop / math.cos(last.cm_angle) if contact == "cop" else last.length
            point = np.array(mb.point(n)(q, [s, 0.0])[0]).ravel()
            a_n = q[2] + sum(q[3:]) + last.cm_angle + rng.uniform(-dev, dev)
            nrm = np.array([-math.sin(a_n), math.cos(a_n)])
            origins = np.array(mb.fk(q)[0]).reshape(2, n, order="F")
            pts = [q[0:2]] + [origins[:, k] for k in range(n - 1)]
            sides = np.array([float(np.dot(p - point, nrm)) for p in pts])
            if np.all(sides >= margin):
                break
            if np.all(-sides >= margin):
                nrm = -nrm
                break
        else:
            continue
        break
    # Joint limits around the pose (a given robot keeps its own; the pose is wrapped into them).
    q_min, q_max = [], []
    for i in range(n if given is None else 0):
        qi = q[3 + i]
        r = rng.random()
        if r < 0.6 or limits == "full":
            lo, hi = -math.pi, math.pi
        elif r < 0.9:
            lo, hi = max(-math.pi, qi - rng.uniform(0.3, 2.5)), min(math.pi, qi + rng.uniform(0.3, 2.5))
        else:
            lo, hi = qi - rng.uniform(0.02, 0.3), qi + rng.uniform(0.02, 0.3)
        q_min.append(float(min(lo, qi))), q_max.append(float(max(hi, qi)))
    if given is None:
        links = tuple(Link(**{**l.__dict__, "q_min": lo, "q_max": hi})
                      for l, lo, hi in zip(robot.links, q_min, q_max))
        robot = Robot(name=robot.name, base=robot.base, links=links)
        mb = Multibody(robot)
    else:
        links = robot.links
        q_min, q_max = [l.q_min for l in links], [l.q_max for l in links]
        for i in range(n):
            a = q[3 + i] + 2 * math.pi * round((0.5 * (q_min[i] + q_max[i]) - q[3 + i]) / (2 * math.pi))
            q[3 + i] = min(max(a, q_min[i]), q_max[i])
    t_c = 0.5 * (T_MIN + T_MAX)
    # Initial state: other joint angles within the limits; the base placement consistent with the pose.
    qj0 = np.array([rng.uniform(lo, hi) for lo, hi in zip(q_min, q_max)])
    q0 = np.concatenate([q[0:2], [q[2] + rng.uniform(-0.3, 0.3)], qj0])
    v0 = np.zeros(robot.nv)
    if base == "cm":
        drift = rng.uniform(-0.01, 0.01, size=2)     # base and links translating together: p0 = M drift
        v0[0:2] = drift
        c_pose = np.array(mb.system_cm(q)).ravel()
        q0[0:2] += c_pose - drift * t_c - np.array(mb.system_cm(q0)).ravel()
    elif base == "fixed":
        q0[0:2] = q[0:2]
    placement = BasePlacement(base)
    if base == "box":  # a box around the pose's base position, the initial one elsewhere
        lo, hi = q[0:2] - rng.uniform(0.01, 0.3, size=2), q[0:2] + rng.uniform(0.01, 0.3, size=2)
        placement = BasePlacement("box", ((float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))))
    if cop_hard is None:
        cop_hard = bool(rng.random() < 0.5)
    last = robot.links[-1]
    if contact == "tip":
        seg = (last.length, last.length)
        cop_hard = False
    elif rng.random() < 0.5:
        seg = (0.0, last.length)
    else:
        seg = (max(0.0, s - rng.uniform(0.01, 0.3)), min(last.length, s + rng.uniform(0.01, 0.3)))
    gl = {
        "normal_links": Guideline("normal_links", math.sin(tol_deg * DEG), True),
        "normal_impact": Guideline("normal_impact", math.sin(tol_deg * DEG), True),
        "cop": Guideline("cop", 1e-4 if cop_hard else 1e-3, cop_hard),
    }
    if mode in ("free", "ic2") and contact == "cop":
        gl["omega_bound"] = Guideline("omega_bound", 0.0, True, bound=(0.05,) * n)
    if mode == "ic2":
        imode = ImpactMode("ic2")
    elif mode == "mixed":
        locked = rng.random(n) < 0.5
        locked[rng.integers(n)] = True
        imode = ImpactMode(tuple("locked" if x else "free" for x in locked))
    else:
        imode = ImpactMode("free")
    problem = PlanProblem(
        robot=robot, source=f"<generated seed {seed}, n {n}, base {base}, mode {mode}>",
        state=State(q=tuple(float(x) for x in q0), v=tuple(float(x) for x in v0)),
        target=Target(point=tuple(float(x) for x in point), normal=tuple(float(x) for x in nrm), approach_speed=0.05),
        contact=Contact(*seg), impact=Impact(1.0, 0.01), guidelines=gl, impact_mode=imode,
        base=placement, horizon=Horizon(T_MIN, T_MAX, 30),
        objective=Objective(omega_weights=(1.0,) * n), solver=SolverOptions())
    return Case(problem=problem, q=q, s=s, pattern=pattern, objective=pose_objective(problem, q, s, mb), mb=mb)


def reactions_numpy(mb: Multibody, robot: Robot, q, s, Pvec, dtau=None, modes=None, *, with_dv: bool = False):
    """Omega~ per joint from numpy, not from the library's impulse model or backward pass.

    Free (and IC2-actuated) joints: dv = M^-1 (J^T P + S^T dtau). Locked joints: the locked
    coordinates' velocity jumps are 0 and the rest solve the reduced system. Then
    N_i = sum_{k >= i} m_k dv_cm,k - P (momentum balance of the links outboard of joint i).
    Returns Omega~ (n,), and with ``with_dv`` also the velocity jump dv.
    """
    q = np.asarray(q, float)
    M = np.array(mb.M(q))
    _, J, _ = mb.point(robot.n)(q, [s, 0.0])
    G_ = np.array(J).T @ np.asarray(Pvec, float)
    if dtau is not None:
        for j, dof in enumerate(robot.actuated):
            G_[dof] += dtau[j]
    free = [k for k in range(robot.nv) if k < 3 or modes is None or modes[k - 3] != "locked"]
    dv = np.zeros(robot.nv)
    dv[free] = np.linalg.solve(M[np.ix_(free, free)], G_[free])
    omegas = []
    for i in range(1, robot.n + 1):
        mom = np.zeros(2)
        for k in range(i, robot.n + 1):
            link = robot.links[k - 1]
            _, Jc, _ = mb.point(k)(q, [link.cm, link.cm_offset])
            mom += link.mass * (np.array(Jc) @ dv)
        omegas.append(np.linalg.norm(mom - Pvec) / np.linalg.norm(Pvec))
    return (np.array(omegas), dv) if with_dv else np.array(omegas)


def legacy_search(problem: PlanProblem, mb: Multibody):
    """The search stage 1 had before issue 8 (the baseline): q_2..q_n all +90 or all -90 deg.

    Elbow up / elbow down x the base attitude offsets; joint 1 turned so that the contact
    point points from joint 1 towards the target, s at the CoP; the base moved to put the
    system CM on its target for the ``cm`` placement. Returned as a
    :class:`planner.pose_starts.Search` so that it can stand in for :func:`planner.pose.search`.
    """
    from planner import pose as P
    from planner.pose_starts import Search, Start

    robot, n = problem.robot, problem.robot.n
    q0 = np.asarray(problem.state.q, dtype=float)
    q_lo = np.array([l.q_min for l in robot.links])
    q_hi = np.array([l.q_max for l in robot.links])
    last = robot.links[-1]
    s0 = float(np.clip(last.l_cop / math.cos(last.cm_angle), problem.contact.s_min, problem.contact.s_max))
    xy = q0[0:2].copy()
    if problem.base.position == "box":
        xy = np.clip(xy, [b[0] for b in problem.base.box], [b[1] for b in problem.base.box])
    tgt = np.asarray(problem.target.point_at(P.contact_time(problem)))
    on_cm = problem.base.position == "cm"
    cmt = P.cm_target(problem, mb)
    starts = []
    for label, sign in ((("elbow up", 1.0), ("elbow down", -1.0)) if n > 1 else (("single link", 1.0),)):
        for off in problem.solver.base_starts_deg:
            qj = np.zeros(n)
            qj[1:] = sign * math.pi / 2
            qj = np.clip(qj, q_lo + 1e-6, q_hi - 1e-6)
            q = np.concatenate([xy, [q0[2] + math.radians(off)], qj])
            if on_cm:
                q[0:2] += cmt - np.array(mb.system_cm(q)).ravel()
            r = np.array(mb.point(n)(q, [s0, 0.0])[0]).ravel()
            j1 = np.array(mb.point(0)(q, list(robot.base.mount))[0]).ravel()
            turn = q[3] + math.atan2(tgt[1] - j1[1], tgt[0] - j1[0]) - math.atan2(r[1] - j1[1], r[0] - j1[0])
            q[3] = min(max(wrap(turn), q_lo[0] + 1e-6), q_hi[0] - 1e-6)
            if on_cm:
                q[0:2] += cmt - np.array(mb.system_cm(q)).ravel()
            starts.append(Start(label=f"{label}, base {off:+g} deg", pattern=(), pruned="",
                                guess=dict(base_xy=q[0:2].copy(), theta_b=float(q[2]), qj=q[3:].copy(), s=s0)))
    return Search(starts=starts, families=2 if n > 1 else 1)


def legacy_finds(problem: PlanProblem, mb: Multibody) -> bool:
    """Whether a start of :func:`legacy_search`, solved alone on the hard problem, reaches a pose
    that passes the independent verification (the old main search, one solve per start)."""
    from planner import pose as P

    nlp = P.build_nlp(problem, mb, stacked=False)
    bounds = P._bounds(problem, nlp)
    for st in legacy_search(problem, mb).starts:
        run = P._solve_once(problem, nlp, nlp.x.pack(st.guess), bounds)
        if run["status"] in P._CONVERGED and P._pose_result(problem, mb, run, st.label, {}).success:
            return True
    return False
