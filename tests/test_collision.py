"""Smooth signed distances of planner.collision against brute-force minimisation over the two shapes.

The oracle samples both shapes on a grid and polishes the best sample with a bounded local
minimisation (scipy), independently of the closed forms under test; 1e-6 m where the closed forms
are smooth (outside the clamp blend bands), a bounded, documented error inside them.
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import minimize, minimize_scalar

from planner import collision as col

RNG = np.random.RandomState(20261215)


def _num(f, *args):
    syms = [ca.SX.sym(f"a{i}", np.size(a)) for i, a in enumerate(args)]
    return float(ca.Function("f", syms, [f(*syms)])(*[np.atleast_1d(np.asarray(a, float)) for a in args]))


def brute_segment_segment(p1, q1, p2, q2):
    g = np.linspace(0, 1, 201)
    P = p1[None] + g[:, None] * (q1 - p1)[None]
    Q = p2[None] + g[:, None] * (q2 - p2)[None]
    D = np.linalg.norm(P[:, None, :] - Q[None, :, :], axis=2)
    i, j = np.unravel_index(np.argmin(D), D.shape)
    fun = lambda st: float(np.sum((p1 + st[0] * (q1 - p1) - p2 - st[1] * (q2 - p2)) ** 2))  # noqa: E731
    r = minimize(fun, [g[i], g[j]], bounds=[(0, 1), (0, 1)], method="L-BFGS-B", options={"ftol": 1e-20, "gtol": 1e-14})
    return min(float(np.sqrt(r.fun)), float(D[i, j])), r.x


def _box_point_distance(x, half):
    e = np.maximum(np.abs(x) - half, 0.0)
    out = np.linalg.norm(e)
    inside = min(float(np.max(np.abs(x) - half)), 0.0)
    return out + inside


def brute_segment_box(a, b, half):
    g = np.linspace(0, 1, 4001)
    X = a[None] + g[:, None] * (b - a)[None]
    ex = np.maximum(np.abs(X) - half[None], 0.0)
    vals = np.linalg.norm(ex, axis=1) + np.minimum(np.max(np.abs(X) - half[None], axis=1), 0.0)
    i = int(np.argmin(vals))
    lo, hi = g[max(i - 1, 0)], g[min(i + 1, g.size - 1)]
    r = minimize_scalar(lambda t: _box_point_distance(a + t * (b - a), half), bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-13})
    return min(float(r.fun), float(vals[i]))


def _clamp_inputs(p1, q1, p2, q2):
    """The arguments of the three clamps of the alternation (where the smooth clamp may differ)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f, c, b = d1 @ d1, d2 @ d2, d2 @ r, d1 @ r, d1 @ d2
    u1 = (b * f - c * e) / max(a * e - b * b, 1e-12 * a * e)
    u2 = (b * np.clip(u1, 0, 1) + f) / e
    u3 = (b * np.clip(u2, 0, 1) - c) / a
    return u1, u2, u3


def _in_band(u, w=col.SMOOTH_WIDTH):
    return abs(u) < 2 * w or abs(u - 1) < 2 * w


@pytest.mark.slow
def test_segment_segment_matches_brute_force():
    checked = 0
    for _ in range(120):
        p1, q1, p2, q2 = (RNG.uniform(-1, 1, 3) for _ in range(4))
        ref, _ = brute_segment_segment(p1, q1, p2, q2)
        if any(_in_band(u) for u in _clamp_inputs(p1, q1, p2, q2)):  # on a clamp band: see the next test
            continue
        d = _num(col.segment_segment, p1, q1, p2, q2)
        assert d == pytest.approx(ref, abs=1e-6)
        checked += 1
    assert checked > 100


def test_segment_segment_edge_cases():
    # parallel, collinear overlapping, crossing, end-to-end
    cases = [((0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), 1.0),
             ((0, 0, 0), (1, 0, 0), (0.5, 0, 0.3), (2, 0, 0.3), 0.3),
             ((0, 0, 0), (1, 0, 0), (0.5, -1, 0.2), (0.5, 1, 0.2), 0.2),
             ((0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), 1.0)]
    for p1, q1, p2, q2, want in cases:
        assert _num(col.segment_segment, *(np.array(x, float) for x in (p1, q1, p2, q2))) == pytest.approx(want, abs=1e-6)
    # on a clamp band the smooth clamp moves the foot point by at most the band: error <= w x length
    p1, q1 = np.zeros(3), np.array([1.0, 0, 0])
    p2, q2 = np.array([1.0 + 0.5e-4 * 1, 0.2, 0.0]), np.array([1.0 + 0.5e-4, 1.0, 0.0])
    ref, _ = brute_segment_segment(p1, q1, p2, q2)
    assert abs(_num(col.segment_segment, p1, q1, p2, q2) - ref) < 2 * col.SMOOTH_WIDTH


def test_point_segment_and_capsule_sphere():
    for _ in range(60):
        a, b, p = (RNG.uniform(-1, 1, 3) for _ in range(3))
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
        ref = np.linalg.norm(a + t * (b - a) - p)
        u = np.dot(p - a, b - a) / np.dot(b - a, b - a)
        if _in_band(u):
            continue
        assert _num(col.point_segment, p, a, b) == pytest.approx(ref, abs=1e-6)
        assert _num(lambda a_, b_, c_: col.capsule_sphere(a_, b_, 0.05, c_, 0.1), a, b, p) == pytest.approx(
            ref - 0.15, abs=1e-6)


def test_capsule_halfspace_exact():
    for _ in range(40):
        a, b, pt = (RNG.uniform(-1, 1, 3) for _ in range(3))
        n = RNG.normal(size=3)
        n /= np.linalg.norm(n)
        g = np.linspace(0, 1, 1001)
        ref = float(np.min([(a + t * (b - a) - pt) @ n for t in g])) - 0.07
        d = _num(lambda a_, b_, p_, n_: col.capsule_halfspace(a_, b_, 0.07, p_, n_), a, b, pt, n)
        assert d == pytest.approx(ref, abs=1e-12)


def test_capsule_box_matches_brute_force_outside():
    half = np.array([0.4, 0.25, 0.6])
    checked = 0
    sa_, sb_ = ca.SX.sym("a", 3), ca.SX.sym("b", 3)
    f = ca.Function("f", [sa_, sb_], [col.capsule_box(sa_, sb_, 0.0, ca.DM.zeros(3), ca.DM.eye(3), ca.DM(half))])
    for _ in range(150):
        a, b = RNG.uniform(-1.5, 1.5, 3), RNG.uniform(-1.5, 1.5, 3)
        ref = brute_segment_box(a, b, half)
        if abs(ref) < 1e-3:  # touching: inside the blend of the smooth max
            continue
        assert float(f(a, b)) == pytest.approx(ref, abs=1e-6)
        checked += 1
    assert checked > 60


def test_capsule_box_rotated_and_overlapping():
    R = np.array(ca.DM(col.frame_from_normal(ca.DM([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81]))))
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
    half = np.array([0.2, 0.3, 0.1])
    c = np.array([0.5, -0.2, 0.1])
    sa_, sb_ = ca.SX.sym("a", 3), ca.SX.sym("b", 3)
    fr = ca.Function("f", [sa_, sb_], [col.capsule_box(sa_, sb_, 0.03, ca.DM(c), ca.DM(R), ca.DM(half))])
    for _ in range(40):
        a, b = RNG.uniform(-1, 1.5, 3), RNG.uniform(-1, 1.5, 3)
        ref = brute_segment_box(R.T @ (a - c), R.T @ (b - c), half)
        d = float(fr(a, b))
        if abs(ref) > 1e-3:  # outside, or overlapping (the depth), away from the blend of the surface
            assert d == pytest.approx(ref - 0.03, abs=1e-6)
    # a segment through the box centre is inside: negative distance
    f = lambda a_, b_: col.capsule_box(a_, b_, 0.0, ca.DM(c), ca.DM(R), ca.DM(half))  # noqa: E731
    assert _num(f, c - R[:, 0], c + R[:, 0]) == pytest.approx(-0.1, abs=1e-6)   # the depth at the centre


def test_distances_have_finite_derivatives():
    x = ca.SX.sym("x", 12)
    exprs = [col.segment_segment(x[0:3], x[3:6], x[6:9], x[9:12]),
             col.capsule_box(x[0:3], x[3:6], 0.05, x[6:9], ca.DM.eye(3), ca.DM([0.2, 0.2, 0.2]))]
    for e in exprs:
        f = ca.Function("g", [x], [ca.gradient(e, x), ca.hessian(e, x)[0]])
        for _ in range(10):
            g, H = f(RNG.uniform(-1, 1, 12))
            assert np.all(np.isfinite(np.array(g))) and np.all(np.isfinite(np.array(H)))


@pytest.mark.parametrize("kw, match", [
    ({"target_shape": "cone"}, "target shape"),
    ({"clearance": -0.1}, "clearance"),
    ({"radii": (0.1,)}, "radii"),
])
def test_model_errors(kw, match):
    from dynamics import load_robot
    from pathlib import Path

    robot = load_robot(Path(__file__).resolve().parents[1] / "problems" / "spatial_iiwa_satellite.yaml")
    args = dict(clearance=0.02)
    args.update(kw)
    clearance = args.pop("clearance")
    with pytest.raises(ValueError, match=match):
        col.model_for(robot, clearance, **args)


def test_pair_rule_on_the_iiwa():
    from dynamics import load_robot
    from pathlib import Path

    robot = load_robot(Path(__file__).resolve().parents[1] / "problems" / "spatial_iiwa_satellite.yaml")
    m = col.model_for(robot, 0.02, radii=(0.07,) * 7, base_box=(1.8, 1.6, 1.6), target_shape="halfspace")
    links = [(i, j) for k, i, j in m.pairs if k == "link"]
    assert all(j - i >= 2 for i, j in links)
    assert (5, 7) not in links          # link 6 (0.081 m) cannot hold the wrist capsules 0.16 m apart
    assert (1, 3) in links              # link 2 (0.2045 m) can
    assert [i for k, i, _ in m.pairs if k == "base"] == [2, 3, 4, 5, 6, 7]
    assert [i for k, i, _ in m.pairs if k == "target"] == list(range(1, 8))
    assert list(itertools.chain(m.pair_names(robot)))[0] == "link1-link3"


def test_collision_geometry_from_yaml_and_urdf(tmp_path):
    import yaml
    from pathlib import Path

    from dynamics import load_robot
    from dynamics.errors import ConfigError
    from dynamics.spatial.urdf import collision_radii

    src = yaml.safe_load((Path(__file__).resolve().parents[1] / "problems" / "spatial_iiwa_satellite.yaml").read_text())
    src["robot"]["links"][2]["collision_radius"] = 0.065
    src["robot"]["base"]["collision_box"] = {"size": [1.8, 1.6, 1.6], "xyz": [0.0, 0.1, 0.0]}
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(src))
    robot = load_robot(p)
    assert robot.links[2].collision_radius == 0.065 and robot.links[0].collision_radius == 0.0
    assert robot.base.collision_box == (1.8, 1.6, 1.6) and robot.base.collision_box_xyz == (0.0, 0.1, 0.0)
    src["robot"]["base"]["collision_box"] = {"size": [1.8, 0.0, 1.6]}
    p.write_text(yaml.safe_dump(src))
    with pytest.raises(ConfigError, match="collision_box.size"):
        load_robot(p)
    urdf = tmp_path / "a.urdf"
    urdf.write_text("""<robot name="a">
      <link name="l1"><collision><geometry><cylinder radius="0.04" length="0.3"/></geometry></collision>
                      <collision><geometry><sphere radius="0.05"/></geometry></collision></link>
      <link name="l2"><collision><geometry><box size="0.06 0.4 0.08"/></geometry></collision></link>
      <link name="l3"><collision><geometry><mesh filename="x.stl"/></geometry></collision></link>
    </robot>""")
    r = collision_radii(urdf)
    assert r["l1"] == 0.05 and r["l2"] == pytest.approx(0.05, abs=1e-12) and "l3" not in r
