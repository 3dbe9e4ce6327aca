"""Starting points of the spatial stage-1 search: one family per branch sign pattern of the arm.

The arm's inverse-kinematics branches (shoulder, elbow and wrist flips of a 7-DOF arm,
elbow up/down of a planar chain) are the sign patterns of its *branch joints*: every joint
i >= 2 whose axis is not along the line from joint i-1 to joint i (a "pitch" joint; a joint
turning about that line, a "roll" joint, only moves the arm along its redundancy). The
sign of a branch joint's angle splits the joint space into two disjoint halves; a family
is one choice of half for every branch joint, and its NLP keeps the joint inside that half
by its bounds ([q_min, 0] or [0, q_max]). The families therefore partition the admissible
joint space: the union of their feasible sets is the whole feasible set, and no branch is
left out. Each family is solved with the last link's contact direction in both senses
(epsilon = +-1: the impulse along +s or -s for a link with a CoP, the struck side of the
capsule otherwise), and with each end cap of the contact segment that the admissible range
reaches (contact modes, :mod:`planner.spatial_pose`): up to 4 * 2^k starts for k branch joints.

A family is pruned only when it provably holds no admissible pose: a branch joint whose
half of the range lies outside its joint limits (a half-range of zero width). Nothing else
is pruned: the base attitude, base position and the other joints are free in every family.

Each start puts the branch joints at +-|q| (the state's angle when it lies inside
[20, 160] deg in magnitude, 90 deg otherwise, clipped into the half-range), the other joints
at the state's angles, and then the base: its attitude is the rotation nearest the state's
that turns the last link's contact direction (s, or the capsule side) onto the target
normal times epsilon (side contacts), or the capsule's axis into the target (caps), and its position (free and box bases) the one that puts the contact
point on the target (clipped into a box). A fixed or cm base keeps its position (the state's,
or the one that puts the system CM at its momentum target), and the NLP closes the reach.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from .spatial_problem import SpatialPlanProblem, matrix_quat, quat_matrix

#: Largest number of branch joints searched completely (2^(k+1) starts); more is refused.
MAX_BRANCH_JOINTS = 8


@dataclass
class SpatialStart:
    """One starting point: the NLP's initial blocks and the family's joint bounds."""

    label: str
    guess: dict
    """Initial values of the NLP blocks base_pos, quat, qj, s, d."""
    q_lo: np.ndarray
    q_hi: np.ndarray
    """The family's joint bounds (rad): a branch joint restricted to its half-range."""
    pattern: tuple[int, ...]
    """(epsilon, sign of each branch joint)."""
    mode: str = "side"
    """Contact mode: ``side`` (the capsule tangent to the target plane), ``far_cap`` or ``near_cap``
    (struck on the cap at the segment's end or start)."""


@dataclass
class SpatialSearch:
    starts: list[SpatialStart]
    families: int
    branch_joints: tuple[int, ...]
    """0-based indices of the branch joints."""
    pruned: dict[str, int] = field(default_factory=dict)

    def summary(self) -> str:
        n_pruned = sum(self.pruned.values())
        names = ", ".join(str(j + 1) for j in self.branch_joints) or "none"
        return (f"{self.families} branch families (branch joints {names}), {n_pruned} pruned, "
                f"{len(self.starts)} starts (side contact in both senses and each reachable cap)")


def chain_frames(robot, qj) -> list[tuple[np.ndarray, np.ndarray]]:
    """Poses (R, o) of the links in the base frame (numeric forward kinematics for the starts)."""
    from .spatial_problem import _rotation  # noqa: PLC0415

    R = _rotation(robot.base.mount_rpy)
    o = np.asarray(robot.base.mount_xyz, float)
    out = []
    for l, q in zip(robot.links, qj):
        a = np.asarray(l.axis, float) / np.linalg.norm(l.axis)
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        Rq = np.eye(3) + math.sin(q) * K + (1 - math.cos(q)) * K @ K
        R = R @ Rq
        out.append((R.copy(), o.copy()))
        o = o + R @ np.asarray(l.next_xyz, float)
        R = R @ _rotation(l.next_rpy)
    return out


def branch_joints(robot) -> tuple[int, ...]:
    """0-based indices of the branch joints (module docstring): i >= 1 whose axis is not along the
    offset from joint i-1 to joint i (both in link i-1's frame)."""
    from .spatial_problem import _rotation  # noqa: PLC0415

    out = []
    for i in range(1, robot.n):
        prev = robot.links[i - 1]
        off = np.asarray(prev.next_xyz, float)
        axis = _rotation(prev.next_rpy) @ (np.asarray(robot.links[i].axis, float) / np.linalg.norm(robot.links[i].axis))
        if np.linalg.norm(off) < 1e-9 or np.linalg.norm(np.cross(axis, off / np.linalg.norm(off))) > 1e-6:
            out.append(i)
    return tuple(out)


def _rotation_between(u, v) -> np.ndarray:
    """The smallest rotation taking the unit vector u onto the unit vector v."""
    u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
    c = float(u @ v)
    w = np.cross(u, v)
    sn = np.linalg.norm(w)
    if sn < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(u, np.eye(3)[int(np.argmin(np.abs(u)))])
        perp /= np.linalg.norm(perp)
        return 2 * np.outer(perp, perp) - np.eye(3)
    k = w / sn
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + sn * K + (1 - c) * K @ K


def contact_direction(problem: SpatialPlanProblem, geometry: dict) -> np.ndarray:
    """Link-frame direction the start turns onto the target normal: the CoP's s for a link with
    a CoP, else the capsule side (the link-frame axis least aligned with the segment, made normal
    to it), or the segment direction for a tool point."""
    if geometry["has_cop"]:
        return np.asarray(geometry["s_dir"], float)
    e = np.asarray(geometry["e"], float)
    if np.linalg.norm(e) < 1e-12:
        return np.asarray(geometry["axis"], float)
    hint = np.eye(3)[int(np.argmin(np.abs(e)))]
    side = hint - (hint @ e) * e
    return side / np.linalg.norm(side)


def search_starts(problem: SpatialPlanProblem, geometry: dict) -> SpatialSearch:
    """Every start of the search (module docstring)."""
    robot = problem.robot
    bj = branch_joints(robot)
    if len(bj) > MAX_BRANCH_JOINTS:
        from .spatial_pose import SpatialPoseError  # noqa: PLC0415

        raise SpatialPoseError(f"{len(bj)} branch joints: at most {MAX_BRANCH_JOINTS} are searched completely "
                               f"(2^(k+1) starts)")
    q0 = np.asarray(problem.q0, float)
    qj0 = q0[7:]
    lo, hi = problem.q_min, problem.q_max
    nrm = np.asarray(problem.target.normal, float)
    target = np.asarray(problem.target.point, float)
    R0 = quat_matrix(q0[3:7])
    # contact station: the CoP's (the objective's preference) when the link has one, else mid-segment
    s_lo, s_hi = problem.contact.s_min, problem.contact.s_max
    s0 = float(np.clip(geometry["s_cop"], s_lo, s_hi)) if geometry["has_cop"] else 0.5 * (s_lo + s_hi)
    a_seg, e = np.asarray(geometry["a"], float), np.asarray(geometry["e"], float)
    u_local = contact_direction(problem, geometry)
    starts, pruned, families = [], {}, 0
    for signs in itertools.product((1, -1), repeat=len(bj)):
        families += 1
        qlo, qhi = lo.copy(), hi.copy()
        qj = qj0.copy()
        empty = False
        for j, sg in zip(bj, signs):
            if sg > 0:
                qlo[j] = max(lo[j], 0.0)
            else:
                qhi[j] = min(hi[j], 0.0)
            if qhi[j] - qlo[j] <= 1e-9:
                empty = True
                break
            mag = abs(qj0[j]) if math.radians(20) <= abs(qj0[j]) <= math.radians(160) else math.pi / 2
            width = qhi[j] - qlo[j]
            qj[j] = float(np.clip(sg * mag, qlo[j] + 0.05 * width, qhi[j] - 0.05 * width))
        if empty:
            pruned["joint limits"] = pruned.get("joint limits", 0) + 1
            continue
        frames = chain_frames(robot, qj)
        Rn_b, on_b = frames[-1]
        L = geometry["length"]
        variants = [("side", 1, s0, u_local), ("side", -1, s0, u_local)]
        if L > 1e-12 and s_hi >= L - 1e-12:
            variants.append(("far_cap", 1, L, e))  # the far end's axis points into the target: e . nu < 0
        if L > 1e-12 and s_lo <= 1e-12:
            variants.append(("near_cap", 1, 0.0, -e))
        if L <= 1e-12:
            variants = [("far_cap", 1, 0.0, u_local)]
        for mode, eps, s_start, u in variants:
            # the base attitude nearest the state's that turns the contact direction u onto -eps * normal
            # for a cap (the axis into the target) and onto eps * normal for a side contact
            u_world0 = R0 @ Rn_b @ u
            R = _rotation_between(u_world0, (-nrm if mode != "side" else eps * nrm)) @ R0
            c_b = on_b + Rn_b @ (a_seg + s_start * e)  # the contact segment point, base frame
            pos = q0[0:3].copy()
            if problem.base.position in ("free", "box"):
                pos = target + geometry["radius"] * nrm - R @ c_b
                if problem.base.position == "box":
                    pos = np.clip(pos, [b[0] for b in problem.base.box], [b[1] for b in problem.base.box])
            elif problem.base.position == "cm":
                pos = np.asarray(problem.cm_target, float) - R @ geometry["cm_base"](qj)
            quat = matrix_quat(R)
            sig = "".join("+" if sg > 0 else "-" for sg in signs) or "(none)"
            guess = dict(base_pos=pos, quat=quat, qj=qj, s=s_start, d=nrm)
            how = f"side, sense {'+' if eps > 0 else '-'}" if mode == "side" else mode.replace("_", " ")
            starts.append(SpatialStart(label=f"branches {sig}, {how}", guess=guess, q_lo=qlo, q_hi=qhi,
                                       pattern=(eps, *signs), mode=mode))
    return SpatialSearch(starts, families, bj, pruned)
