"""Collision geometry and smooth signed distances as CasADi expressions (reusable by every planner).

Shapes:

* a link is a **capsule**: the segment from its joint to the next joint (the tool point on the last
  link), swept by a sphere of the link's ``collision_radius`` (m; YAML key per link, or from URDF
  collision geometry);
* the base is a **box** (``base.collision_box: {size: [lx, ly, lz], xyz: [x, y, z]}``: full side
  lengths and centre in the base frame, base axes);
* the target is a **sphere**, a **box** or a **half-space**, placed behind its contact point: the
  target surface passes through the target point with outward normal ``normal`` and the body lies
  on the -normal side (sphere centre ``point - R normal``; box with one face on the point, its
  other axes any two perpendicular to the normal; half-space ``(x - point) . normal <= 0``); it
  moves with the target's velocity.

Distances (signed: negative when the shapes overlap; exact where the expressions are smooth):

* :func:`segment_segment` (capsule-capsule): the closest points by Ericson's clamped
  alternation, each clamp a C1 smooth clamp (:func:`smooth_clamp01`: exact outside a band of
  :data:`SMOOTH_WIDTH` of the segment parameter at 0 and 1);
* :func:`point_segment` (capsule-sphere), the same clamp;
* :func:`capsule_halfspace`: exact, the smaller endpoint distance;
* :func:`capsule_box`: the box's signed distance (its exterior part with the same C1 smooth
  ``max(., 0)``) at every candidate point of the segment where the exterior distance can be
  smallest -- the ends, the 6 crossings of the box's face planes and the stationary point of each
  of the 26 quadratic pieces of the squared exterior distance -- and the least of them, which is the
  exact distance between the segment and the box when they do not overlap (the squared exterior
  distance along a segment is convex and piecewise quadratic; its minimum is an end, a crossing or
  a stationary point of one piece); with the 15 candidates where the overlap depth can be largest
  (an axis crossing, two axes equally deep) it is the exact signed distance inside as well.

Pairs (:func:`collision_pairs`): every two links that are not adjacent, except those whose
intermediate links are too short to ever hold them apart (the sum of the intermediate segment
lengths is below the two radii plus the clearance: an iiwa's wrist links 5 and 7); every link but
link 1 against the base box; every link against the target. **The contact rule:** the last (contact)
link is exempt from the target clearance during the final ``exempt_time`` seconds of the approach
(default: the time the contact point needs to cover 2 x the clearance at the approach speed, at
least one interval), because it must touch the target at T; the other links are not.

The planners impose ``distance >= clearance`` (problem key ``collision.clearance_m``) at the mesh
nodes; the re-simulation measures it on a dense grid.

**Planar robots** (:meth:`CollisionModel.function` of a planar robot) use the same distances in
the plane z = 0: a link is the capsule of the segment from its joint along its axis to
max(``length``, ``joint_distance``) (the link's physical extent and its next joint), the base is
a rectangle (``base_box`` of two side lengths, centre in the base frame; a box of depth
:data:`PLANAR_DEPTH` across the plane), the target a half-plane (``halfspace``), a circle
(``sphere``) or a rectangle (``box``: side along the surface, depth along the normal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

#: Width of the C1 blend of the smooth clamp / smooth max(., 0) (segment parameter, or m for the box).
SMOOTH_WIDTH = 1e-4
#: Half extent across the plane (z) of a planar robot's base and target boxes, m: every planar
#: point has z = 0, so the box's z faces never bind.
PLANAR_DEPTH = 1e3
#: Added under the square roots of distances so that their derivatives stay finite at zero (m^2).
SQRT_EPS = 1e-14


def smooth_max0(x, w: float = SMOOTH_WIDTH):
    """max(x, 0), C1: x^2-blend (x + w)^2 / (4 w) on |x| < w, exact outside."""
    return ca.if_else(x >= w, x, ca.if_else(x <= -w, 0 * x, (x + w) ** 2 / (4 * w)))


def smooth_clamp01(x, w: float = SMOOTH_WIDTH):
    """clamp(x, 0, 1), C1: exact outside bands of half-width w around 0 and 1."""
    return smooth_max0(x, w) - smooth_max0(x - 1, w)


def _dot(a, b):
    return ca.dot(a, b)


def point_segment(p, a, b):
    """Distance from the point p to the segment [a, b] (smooth clamp of the foot point)."""
    d = b - a
    t = smooth_clamp01(_dot(p - a, d) / _dot(d, d))
    e = a + t * d - p
    return ca.sqrt(_dot(e, e) + SQRT_EPS)


def segment_segment(p1, q1, p2, q2):
    """Distance between the segments [p1, q1] and [p2, q2] (Ericson's clamped alternation: s from
    the unconstrained optimum, t from s, s again from t, every clamp smooth)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    c, b = _dot(d1, r), _dot(d1, d2)
    den = ca.fmax(a * e - b * b, 1e-12 * a * e)   # parallel segments: any s; the alternation fixes it
    s = smooth_clamp01((b * f - c * e) / den)
    t = smooth_clamp01((b * s + f) / e)
    s = smooth_clamp01((b * t - c) / a)
    g = p1 + s * d1 - (p2 + t * d2)
    return ca.sqrt(_dot(g, g) + SQRT_EPS)


def capsule_capsule(p1, q1, r1, p2, q2, r2):
    return segment_segment(p1, q1, p2, q2) - r1 - r2


def capsule_sphere(a, b, r, centre, R):
    return point_segment(centre, a, b) - r - R


def capsule_halfspace(a, b, r, point, normal):
    """Signed distance of the capsule from the half-space (x - point) . normal <= 0 (exact)."""
    return ca.fmin(_dot(a - point, normal), _dot(b - point, normal)) - r


def box_sdf(x, half):
    """Signed distance of the point x (box frame) from the box |x_i| <= half_i: the exterior
    distance with a C1 max(., 0) per axis (exact outside bands of SMOOTH_WIDTH), minus the depth inside."""
    ex = [smooth_max0(ca.fabs(x[i]) - half[i]) for i in range(3)]
    outside = ca.sqrt(ex[0] ** 2 + ex[1] ** 2 + ex[2] ** 2 + SQRT_EPS)
    inside = ca.fmin(ca.fmax(ca.fmax(ca.fabs(x[0]) - half[0], ca.fabs(x[1]) - half[1]), ca.fabs(x[2]) - half[2]), 0)
    return outside + inside


def capsule_box(a, b, r, centre, R, half):
    """Signed distance of the capsule [a, b] (radius r) from the box (centre, axes R's columns,
    half extents ``half``): exact while they do not overlap (see the module docstring)."""
    A = R.T @ (a - centre)
    B = R.T @ (b - centre)
    d = B - A
    ts = [0.0, 1.0]
    for i in range(3):
        for sgn in (1.0, -1.0):
            ts.append((sgn * half[i] - A[i]) * d[i] / (d[i] ** 2 + 1e-30))
    import itertools  # noqa: PLC0415

    for signs in itertools.product((-1.0, 0.0, 1.0), repeat=3):
        if not any(signs):
            continue
        num, den = 0, 1e-30
        for i, sg in enumerate(signs):
            if sg:
                num = num + (sg * half[i] - A[i]) * d[i]
                den = den + d[i] ** 2
        ts.append(num / den)
    # inside the box the depth max_i(|x_i| - h_i) is convex along the segment, least where an x_i
    # crosses 0 or where two of its terms are equal: with these the overlap depth is exact as well
    for i in range(3):
        ts.append(-A[i] * d[i] / (d[i] ** 2 + 1e-30))
    for i, j in ((0, 1), (0, 2), (1, 2)):
        for si in (1.0, -1.0):
            for sj in (1.0, -1.0):
                k = si * d[i] - sj * d[j]
                ts.append((sj * A[j] - half[j] - si * A[i] + half[i]) * k / (k ** 2 + 1e-30))
    vals = []
    for t in ts:
        tc = ca.fmin(ca.fmax(t, 0.0), 1.0) if not isinstance(t, float) else t
        vals.append(box_sdf(A + tc * d, half))
    m = vals[0]
    for v in vals[1:]:
        m = ca.fmin(m, v)
    return m - r


def frame_from_normal(n):
    """A rotation whose third column is the unit vector n (the other two: any perpendicular pair,
    chosen continuously away from n = +-x)."""
    n = ca.vertcat(n[0], n[1], n[2])
    helper = ca.if_else(ca.fabs(n[0]) < 0.9, ca.vertcat(1, 0, 0), ca.vertcat(0, 1, 0))
    u = ca.cross(helper, n)
    u = u / ca.norm_2(u)
    w = ca.cross(n, u)
    return ca.horzcat(u, w, n)


# ---------------------------------------------------------------------- the model
TARGET_SHAPES = ("none", "sphere", "box", "halfspace")


@dataclass(frozen=True)
class CollisionModel:
    """Which shapes and pairs a planner keeps apart, and by how much."""

    clearance: float
    """Required distance between the surfaces of every pair, m (``collision.clearance_m``)."""
    link_radii: tuple
    """Capsule radius of every link, m."""
    base_box: tuple | None = None
    """Full side lengths of the base box (base axes), m; None: the base is not a collision shape."""
    base_box_xyz: tuple = (0.0, 0.0, 0.0)
    """Centre of the base box in the base frame, m."""
    target_shape: str = "none"
    """none | sphere | box | halfspace."""
    target_size: tuple = (0.0, 0.0, 0.0)
    """Sphere: (radius, -, -); box: full side lengths (along the two tangents and the normal), m."""
    exempt_time: float | None = None
    """Seconds before T in which the contact link is not kept away from the target (None: 2 x the
    clearance / approach speed, at least one interval)."""
    pairs: tuple = ()
    """(kind, i, j) with kind ``link`` (links i, j), ``base`` (link i and the base) or ``target``
    (link i and the target); 1-based link indices. :func:`collision_pairs` fills them."""

    @property
    def size(self) -> int:
        return len(self.pairs)

    def structure_key(self) -> tuple:
        return (self.pairs, self.base_box is not None, self.target_shape)

    @property
    def parameter_count(self) -> int:
        return len(self.link_radii) + 3 + 3 + 3 + 3 + 3 + 3

    def parameter_values(self, robot, problem=None) -> np.ndarray:
        """[radii, base box half extents, base box centre, target size, target point, target velocity,
        target normal] (theta is passed separately)."""
        tg = problem.target if problem is not None else None

        def v3(x):  # planar problems give 2-D vectors: z = 0
            x = np.asarray(x, float).ravel()
            return np.concatenate([x, np.zeros(3 - x.size)])

        box = v3(self.base_box if self.base_box is not None else (0.0, 0.0, 0.0)) / 2
        pt = v3(tg.point if tg else (0, 0, 0))
        vel = v3(tg.velocity if tg else (0, 0, 0))
        nrm = v3(tg.normal if tg else (0, 0, 1))
        return np.concatenate([np.asarray(self.link_radii, float), box, v3(self.base_box_xyz),
                               v3(self.target_size), pt, vel, nrm])

    def pair_names(self, robot) -> list[str]:
        names = robot.link_names
        out = []
        for kind, i, j in self.pairs:
            out.append(f"{names[i - 1]}-{names[j - 1]}" if kind == "link" else f"{names[i - 1]}-{kind}")
        return out

    def function(self, robot, part: slice | None = None, name: str = "spatial_collision") -> ca.Function:
        """SX Function (qt = [q; t], [theta; geometry]) -> signed distance of every pair (m), or of
        the pairs ``pairs[part]`` only (a kernel compiled in pieces: :func:`split_point`)."""
        if getattr(robot, "kind", "planar") != "spatial":
            return self._planar_function(robot)
        from dynamics.spatial import dynamics as _sdy  # noqa: PLC0415

        nq, n = robot.nq, robot.n
        qt = ca.SX.sym("qt", nq + 1)
        th = ca.SX.sym("theta", robot.parameter_count)
        geo = ca.SX.sym("geometry", self.parameter_count)
        model = robot.with_parameters(th)
        kin = _sdy.Kinematics(model, qt[:nq])
        t = qt[nq]
        rad = geo[0:n]
        half, bxyz, tsize = geo[n:n + 3], geo[n + 3:n + 6], geo[n + 6:n + 9]
        tpt, tvel, tnrm = geo[n + 9:n + 12], geo[n + 12:n + 15], geo[n + 15:n + 18]
        ends = []
        for k in range(1, n + 1):
            nxt = model.links[k - 1].next_xyz
            ends.append((kin.world[k][1], kin.point(k, ca.vertcat(*nxt))))
        R0, o0 = kin.world[0]
        centre_b = o0 + R0 @ bxyz
        p_t = tpt + t * tvel
        out = self._pair_distances(ends, rad, (centre_b, R0, half), p_t, tnrm, tsize,
                                   lambda: (frame_from_normal(tnrm), 0.5 * tsize), part)
        return ca.Function(name, [qt, ca.vertcat(th, geo)], [ca.vertcat(*out)], ["z", "p"], ["d"])

    def split_point(self) -> int:
        """Where to cut :attr:`pairs` into two kernels of about equal code (a box distance, with its
        candidate points, costs about ten capsule-capsule or half-space ones): the two compile in
        parallel."""
        cost = [10 if kind == "base" or (kind == "target" and self.target_shape == "box") else 1
                for kind, _i, _j in self.pairs]
        total, acc = sum(cost), 0
        for k, c in enumerate(cost):
            acc += c
            if 2 * acc >= total:
                return k + 1
        return len(cost)

    def _pair_distances(self, ends, rad, base, p_t, tnrm, tsize, target_box, part: slice | None = None) -> list:
        """The signed distance of every pair (:attr:`pairs`): ``ends[i - 1]`` the segment of link i's
        capsule of radius ``rad[i - 1]``, ``base`` the base box (centre, rotation, half sizes), the
        target at ``p_t`` with normal ``tnrm`` and size ``tsize``; ``target_box()`` the rotation and
        half sizes of a box target (its face on the point, centred behind it); ``part``: those pairs only."""
        out = []
        for kind, i, j in self.pairs[part or slice(None)]:
            a, b = ends[i - 1]
            if kind == "link":
                c, d = ends[j - 1]
                out.append(capsule_capsule(a, b, rad[i - 1], c, d, rad[j - 1]))
            elif kind == "base":
                out.append(capsule_box(a, b, rad[i - 1], *base))
            elif self.target_shape == "sphere":
                out.append(capsule_sphere(a, b, rad[i - 1], p_t - tsize[0] * tnrm, tsize[0]))
            elif self.target_shape == "halfspace":
                out.append(capsule_halfspace(a, b, rad[i - 1], p_t, tnrm))
            else:
                Rt, half_t = target_box()
                out.append(capsule_box(a, b, rad[i - 1], p_t - 0.5 * tsize[2] * tnrm, Rt, half_t))
        return out

    def _planar_function(self, robot) -> ca.Function:
        """The planar robot's distances: the 3-D ones of this module with every point at z = 0."""
        from dynamics.kinematics import body_angles, body_origins, rot  # noqa: PLC0415

        nq, n = robot.nq, robot.n
        qt = ca.SX.sym("qt", nq + 1)
        th = ca.SX.sym("theta", robot.parameter_count)
        geo = ca.SX.sym("geometry", self.parameter_count)
        model = robot.with_parameters(th)
        q, t = qt[:nq], qt[nq]
        rad = geo[0:n]
        half, bxyz, tsize = geo[n:n + 3], geo[n + 3:n + 6], geo[n + 6:n + 9]
        tpt, tvel, tnrm = geo[n + 9:n + 12], geo[n + 12:n + 15], geo[n + 15:n + 18]

        def p3(v):
            return ca.vertcat(v[0], v[1], 0)

        angles, origins = body_angles(model, q), body_origins(model, q)
        ends = []
        for k, link in enumerate(model.links, start=1):
            reach = ca.fmax(link.length, link.joint_distance)
            ends.append((p3(origins[k]), p3(origins[k] + rot(angles[k]) @ ca.vertcat(reach, 0))))
        c0, s0 = ca.cos(q[2]), ca.sin(q[2])
        R0 = ca.vertcat(ca.horzcat(c0, -s0, 0), ca.horzcat(s0, c0, 0), ca.horzcat(0, 0, 1))
        centre_b = p3(q[0:2] + rot(q[2]) @ bxyz[0:2])
        half_b = ca.vertcat(half[0], half[1], PLANAR_DEPTH)
        p_t = tpt + t * tvel
        # target rectangle axes: along the surface, across the plane, along the normal (det +1)
        Rt = ca.horzcat(ca.vertcat(-tnrm[1], tnrm[0], 0), ca.vertcat(0, 0, 1), tnrm)
        half_t = ca.vertcat(0.5 * tsize[0], PLANAR_DEPTH, 0.5 * tsize[2])
        out = self._pair_distances(ends, rad, (centre_b, R0, half_b), p_t, tnrm, tsize, lambda: (Rt, half_t))
        return ca.Function("planar_collision", [qt, ca.vertcat(th, geo)], [ca.vertcat(*out)], ["z", "p"], ["d"])

    def report_after(self, robot, t, q, target, exempt_after: float, exempt_links=None) -> dict:
        """:meth:`report` with the contact exemption given as a time: the target pairs of
        ``exempt_links`` (1-based; default the last link) are not counted after ``exempt_after``
        (s); ``target`` is the problem's target (planar or spatial)."""
        from types import SimpleNamespace  # noqa: PLC0415

        t = np.asarray(t, float)
        if not self.size:
            return {"min_clearance_m": math.inf, "pair": "", "t_s": 0.0, "required_m": self.clearance,
                    "exempt_window_s": 0.0}
        D = self.distances(robot, t, q, SimpleNamespace(target=target))
        links = (robot.n,) if exempt_links is None else tuple(exempt_links)
        for r, (kind, i, _j) in enumerate(self.pairs):
            if kind == "target" and i in links:
                D[r, t > exempt_after - 1e-12] = np.inf
        r, c = np.unravel_index(int(np.argmin(D)), D.shape)
        return {"min_clearance_m": float(D[r, c]), "pair": self.pair_names(robot)[r], "t_s": float(t[c]),
                "required_m": float(self.clearance), "exempt_window_s": float(t[-1] - exempt_after)}

    def exempt_window(self, problem) -> float:
        """Seconds before T in which the contact link-target pair is not constrained."""
        if self.exempt_time is not None:
            return float(self.exempt_time)
        h = problem.final_time / problem.intervals
        return max(2.0 * self.clearance / max(problem.target.approach_speed, 1e-9), h)

    def exempt_mask(self, robot, t, problem) -> np.ndarray:
        """(npairs, len(t)) booleans: True where a pair is not constrained."""
        t = np.asarray(t, float)
        m = np.zeros((self.size, t.size), bool)
        T = problem.final_time
        win = self.exempt_window(problem)
        for r, (kind, i, _j) in enumerate(self.pairs):
            if kind == "target" and i == robot.n:
                m[r] = t > T - win - 1e-12
        return m

    def distances(self, robot, t, q, problem) -> np.ndarray:
        """(npairs, len(t)) signed distances at the samples (q: nq x len(t))."""
        from dynamics.store import STORE  # noqa: PLC0415

        f = STORE.get("collision_function", (robot.structure_key(), self.structure_key()), lambda: self.function(robot))
        t = np.asarray(t, float)
        par = np.concatenate([robot.parameter_values(), self.parameter_values(robot, problem)])
        return np.array(f.map(t.size)(np.vstack([np.asarray(q, float), t[None, :]]), par))

    def report(self, robot, t, q, problem) -> dict:
        """The least clearance over the constrained samples: ``min_clearance_m``, ``pair``, ``t_s``,
        ``required_m``, ``exempt_window_s``."""
        if not self.size:
            return {"min_clearance_m": math.inf, "pair": "", "t_s": 0.0, "required_m": self.clearance,
                    "exempt_window_s": 0.0}
        D = self.distances(robot, t, q, problem)
        D = np.where(self.exempt_mask(robot, t, problem), np.inf, D)
        r, c = np.unravel_index(int(np.argmin(D)), D.shape)
        return {"min_clearance_m": float(D[r, c]), "pair": self.pair_names(robot)[r], "t_s": float(np.asarray(t)[c]),
                "required_m": float(self.clearance), "exempt_window_s": float(self.exempt_window(problem))}


def collision_pairs(robot, clearance: float, radii, *, base: bool, target: bool) -> tuple:
    """The pairs of the module docstring's rule, as (kind, i, j) with 1-based link indices."""
    n = robot.n
    lengths = [float(np.linalg.norm(l.next_xyz)) if hasattr(l, "next_xyz") else float(l.joint_distance)
               for l in robot.links]
    out = []
    for i in range(1, n + 1):
        for j in range(i + 2, n + 1):
            between = sum(lengths[i:j - 1])  # links i+1 .. j-1
            if between >= radii[i - 1] + radii[j - 1] + clearance:
                out.append(("link", i, j))
    if base:
        out += [("base", i, 0) for i in range(2, n + 1)]
    if target:
        out += [("target", i, 0) for i in range(1, n + 1)]
    return tuple(out)


def model_for(robot, clearance: float, *, radii=None, base_box=None, base_box_xyz=(0.0, 0.0, 0.0),
              target_shape: str = "none", target_size=(0.0, 0.0, 0.0), exempt_time=None) -> CollisionModel:
    """A :class:`CollisionModel` with the pairs of :func:`collision_pairs` (radii default to each
    link's ``collision_radius``)."""
    if target_shape not in TARGET_SHAPES:
        raise ValueError(f"collision target shape must be one of {', '.join(TARGET_SHAPES)}, got {target_shape!r}")
    if not (math.isfinite(clearance) and clearance >= 0):
        raise ValueError(f"collision clearance must be >= 0 m, got {clearance!r}")
    radii = tuple(float(getattr(l, "collision_radius", 0.0)) for l in robot.links) if radii is None else tuple(radii)
    if len(radii) != robot.n:
        raise ValueError(f"collision radii: one per link ({robot.n}), got {len(radii)}")
    pairs = collision_pairs(robot, clearance, radii, base=base_box is not None, target=target_shape != "none")
    return CollisionModel(clearance=float(clearance), link_radii=radii, base_box=None if base_box is None else tuple(base_box),
                          base_box_xyz=tuple(base_box_xyz), target_shape=target_shape, target_size=tuple(target_size),
                          exempt_time=exempt_time, pairs=pairs)
