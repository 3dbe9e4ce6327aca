"""Planar collision constraints of stage 2 (planner.collision in the plane, planner.approach,
planner.resim): the planar distances against an independent brute-force oracle, the shipped
problems/zigzag3_collision.yaml (its unconstrained approach swings link 3 through the target; with
the collision: section the re-simulation keeps the clearance), a re-simulation that dips below the
clearance (NOT_VERIFIED), an impossible clearance (the least violation names the pair) and the
error table of the section's keys."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import yaml
from scipy.optimize import minimize_scalar

from dynamics.errors import ConfigError
from planner import collision as col
from planner import resim as resim_module
from planner.cli import main
from planner.planning import plan
from planner.problem import problem_from_file, replace
from planner.vocabulary import Status

from conftest import PROBLEMS
from test_collision import brute_segment_box, brute_segment_segment

FILE = PROBLEMS / "zigzag3_collision.yaml"
RNG = np.random.RandomState(20261216)


# ---------------------------------------------------------------------- the oracle
def _rot(a):
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def _segments(robot, q):
    """Every link's capsule axis (joint, joint + max(length, joint_distance) along the link), numpy."""
    ang = q[2]
    joint = q[0:2] + _rot(ang) @ np.asarray(robot.base.mount, float)
    out = []
    for k, link in enumerate(robot.links):
        ang += q[3 + k]
        u = _rot(ang) @ np.array([1.0, 0.0])
        out.append((joint, joint + max(link.length, link.joint_distance) * u))
        joint = joint + link.joint_distance * u
    return out


def _convex_min(f):
    """Least value of a convex function of t on [0, 1]: dense samples, then a bounded polish."""
    g = np.linspace(0.0, 1.0, 2001)
    v = np.array([f(t) for t in g])
    i = int(np.argmin(v))
    r = minimize_scalar(f, bounds=(g[max(i - 1, 0)], g[min(i + 1, g.size - 1)]), method="bounded",
                        options={"xatol": 1e-13})
    return min(float(r.fun), float(v[i]))


def oracle(robot, model, q, t, target):
    """Signed distance of every pair of ``model`` at (q, t), each from the shapes alone."""
    segs = _segments(robot, q)
    r = model.link_radii
    p_t = np.asarray(target.point, float) + t * np.asarray(target.velocity, float)
    n = np.asarray(target.normal, float)
    out = []
    for kind, i, j in model.pairs:
        a, b = segs[i - 1]
        if kind == "link":
            c, d = segs[j - 1]
            out.append(brute_segment_segment(a, b, c, d)[0] - r[i - 1] - r[j - 1])
        elif kind == "base":   # the rectangle in the base frame
            R = _rot(q[2])
            centre = q[0:2] + R @ np.asarray(model.base_box_xyz, float)
            half = np.asarray(model.base_box, float) / 2
            out.append(brute_segment_box(R.T @ (a - centre), R.T @ (b - centre), half) - r[i - 1])
        elif model.target_shape == "halfspace":
            out.append(_convex_min(lambda s: (a + s * (b - a) - p_t) @ n) - r[i - 1])
        elif model.target_shape == "sphere":
            R_ = model.target_size[0]
            c = p_t - R_ * n
            out.append(_convex_min(lambda s: np.linalg.norm(a + s * (b - a) - c)) - R_ - r[i - 1])
        else:   # a rectangle, one side on the target point, axes (tangent, normal)
            tang, depth = model.target_size[0], model.target_size[2]
            R = np.column_stack([[-n[1], n[0]], n])
            centre = p_t - 0.5 * depth * n
            out.append(brute_segment_box(R.T @ (a - centre), R.T @ (b - centre), np.array([tang, depth]) / 2)
                       - r[i - 1])
    return np.array(out)


@pytest.mark.parametrize("shape, size", [("halfspace", (0.0, 0.0, 0.0)), ("sphere", (0.4, 0.0, 0.0)),
                                         ("box", (0.9, 0.0, 0.5))])
def test_planar_distances_match_brute_force(shape, size):
    """Every pair (links, base rectangle off the base CM, moving target) at random poses, to 1e-6 m
    away from the blend bands of the smooth clamps (touching shapes)."""
    pb = problem_from_file(FILE)
    robot = pb.robot
    target = dataclasses_replace(pb.target, velocity=(0.03, -0.02))
    model = col.model_for(robot, 0.02, radii=(0.03, 0.05, 0.02), base_box=(0.8, 0.6), base_box_xyz=(0.1, -0.05),
                          target_shape=shape, target_size=size)
    assert model.pair_names(robot) == ["link1-link3", "link2-base", "link3-base", "link1-target", "link2-target",
                                       "link3-target"]
    f = model.function(robot)
    par = np.concatenate([robot.parameter_values(), model.parameter_values(robot, type("P", (), {"target": target}))])
    checked = 0
    for _ in range(25):
        q = np.r_[RNG.uniform(-0.3, 0.3, 2), RNG.uniform(-math.pi, math.pi, 1 + robot.n)]
        t = RNG.uniform(0.0, 5.0)
        got = np.array(f(np.r_[q, t], par)).ravel()
        want = oracle(robot, model, q, t, target)
        ok = np.abs(want + np.array(model.link_radii)[[i - 1 for _, i, _ in model.pairs]]) > 1e-3  # not touching
        assert np.allclose(got[ok], want[ok], atol=1e-6, rtol=0), (q, t, got - want)
        checked += int(ok.sum())
    assert checked > 100


def dataclasses_replace(obj, **kw):
    import dataclasses  # noqa: PLC0415

    return dataclasses.replace(obj, **kw)


# ---------------------------------------------------------------------- the shipped problem
@pytest.fixture(scope="module")
def plans():
    """The shipped problem planned with and without its collision: section (no simulation check)."""
    pb = problem_from_file(FILE)
    return pb, plan(pb, verify=False), plan(replace(pb, collision=None), verify=False)


@pytest.mark.slow
def test_unconstrained_approach_collides_and_the_constrained_one_keeps_the_clearance(plans):
    pb, with_col, without = plans
    robot, model = pb.robot, pb.collision
    # without the section, stage 2 swings link 3 through the target half-plane (0.22 m deep)
    assert without.status is Status.SUCCESS, without.message
    sim = without.approach.resim
    free = model.report_after(robot, sim.t, sim.q, pb.target, (1 - pb.clearance_window()) * sim.T,
                              exempt_links=pb.clearance_links())
    assert free["pair"] == "link3-target" and free["min_clearance_m"] < -0.15
    # with it: verified, the re-simulated clearance kept on the dense grid outside the contact window
    assert with_col.status is Status.SUCCESS, with_col.message
    ap = with_col.approach
    c = ap.resim.clearance
    assert c["required_m"] == 0.02 and c["min_clearance_m"] >= 0.02 - resim_module.CLEARANCE_TOLERANCE
    assert c["exempt_window_s"] == pytest.approx(1.4 * ap.T / pb.horizon.t_min, rel=1e-9)   # (2 x 0.02 + 0.03) / 0.05
    # the constraint is active: the planned clearance touches its bound (+ the re-solve's margin)
    margin = ap.verification["margins"].get("clearance", 0.0)
    assert ap.clearance["min_clearance_m"] == pytest.approx(0.02 + margin, abs=5e-3)
    assert ap.clearance["min_clearance_m"] >= 0.02 + margin - 1e-6
    # the oracle on the re-simulated samples agrees with the report (every pair, outside the window)
    sim = ap.resim
    D = np.array([oracle(robot, model, sim.q[:, k], sim.t[k], pb.target) for k in range(0, sim.t.size, 25)])
    tk = sim.t[::25]
    late = tk > (1 - pb.clearance_window()) * sim.T - 1e-12
    names = model.pair_names(robot)
    for r, nm in enumerate(names):
        if nm in ("link2-target", "link3-target"):
            D[late, r] = np.inf
    assert D.min() >= 0.02 - 1e-6
    # the same plan's JSON and text carry the report (README "Outputs / plan")
    assert "least clearance" in with_col.message


@pytest.mark.slow
def test_cli_reports_the_clearance(capsys, tmp_path):
    rc = main(["plan", str(FILE), "--no-verify", "--json"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    d = json.loads(cap.out)
    for where in (d["stage2"]["clearance"], d["resimulation"]["clearance"]):
        assert set(where) == {"min_clearance_m", "pair", "t_s", "required_m", "exempt_window_s"}
        assert where["min_clearance_m"] >= 0.02 - 1e-6 and where["pair"].endswith(("-target", "-base", "-link3"))
    rc = main(["plan", str(FILE), "--no-verify"])
    out = capsys.readouterr().out
    assert rc == 0 and "re-simulated clearance (dense grid): least 0.02" in out
    assert "link2 and link3 may touch the target in the last 1.4 s" in out


@pytest.mark.slow
def test_resimulation_below_the_clearance_is_not_verified(monkeypatch):
    """A re-simulation whose clearance falls 5 cm short (a fault injected into the report): no margin
    can absorb it (at most half the clearance), so the plan is NOT_VERIFIED naming the pair and the
    amount, exit 3."""
    real = resim_module.resimulate

    def short(mb, problem, res, **kw):
        sim = real(mb, problem, res, **kw)
        sim.clearance = dict(sim.clearance, min_clearance_m=sim.clearance["min_clearance_m"] - 0.05)
        return sim

    monkeypatch.setattr(resim_module, "resimulate", short)
    res = plan(problem_from_file(FILE), verify=False)
    assert res.status is Status.NOT_VERIFIED and not res.success and res.status.exit_code == 3
    miss = [m for m in res.approach.verification["misses"] if m["kind"] == "clearance"]
    assert len(miss) == 1 and miss[0]["amount"] == pytest.approx(0.05 - (res.approach.resim.clearance["min_clearance_m"]
                                                                          + 0.05 - 0.02), abs=1e-12)
    assert miss[0]["amount"] > 0.02
    assert f"the clearance of {miss[0]['name']} is" in res.message and "below the required 0.02 m" in res.message
    assert "no re-solve" in res.message


@pytest.mark.slow
def test_impossible_clearance_names_the_pair():
    """A 10 cm base box whose centre (base frame) is where stage 1's pose puts the middle of link 2:
    no approach ends there with 2 cm of clearance (the terminal pose is fixed by the guidelines and
    the contact), so stage 2 is infeasible and its least-violation solve names a clearance pair with
    its amount in m (a coarse mesh and few exact iterations keep the test short)."""
    pb = problem_from_file(FILE)
    m = pb.collision
    pb = replace(pb, collision=col.model_for(pb.robot, 0.02, radii=m.link_radii, base_box=(0.1, 0.1),
                                             base_box_xyz=(1.179, 0.597), target_shape="halfspace"),
                 horizon=replace(pb.horizon, intervals=10), solver=replace(pb.solver, stage2_max_iter=60))
    assert pb.collision.distances(pb.robot, [0.0], np.asarray(pb.state.q)[:, None], pb).min() > 0.1  # a clear start
    res = plan(pb, verify=False)
    assert res.status is Status.INFEASIBLE, res.message
    viol = [v for v in res.approach.violations if v["constraint"].startswith("clearance:")]
    assert viol and all(v["unit"] == "m" and v["amount"] > 0.02 for v in viol), res.message
    assert viol[0]["constraint"].partition(":")[2] in pb.collision.pair_names(pb.robot)
    assert f"the clearance of {viol[0]['constraint'].partition(':')[2]} misses 0.02 m by" in res.message
    assert "(least violation)" in res.message


# ---------------------------------------------------------------------- bad input
def _doc():
    return yaml.safe_load(FILE.read_text())


def _write(tmp_path, doc):
    p = tmp_path / "p.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def _table1_no_pairs(doc):
    doc = copy.deepcopy(doc)
    doc["robot"] = {"name": "two", "kind": "planar", "base": {"mass": 100, "inertia": 10, "mount": [0.5, 0]},
                    "links": [{"mass": 10, "inertia": 1, "cm": 0.4, "joint_distance": 1, "length": 1},
                              {"mass": 5, "inertia": 0.5, "cm": 0.3, "joint_distance": 1, "length": 1}]}
    doc["state"]["q_deg"], doc["state"]["dq_deg_s"] = [10, 20], [0, 0]
    doc["objective"]["omega_weights"] = [1, 1]
    del doc["target"]["shape"]
    doc["collision"] = {"clearance_m": 0.02}
    return doc


def _set(path, value):
    def change(doc):
        node = doc
        for k in path[:-1]:
            node = node.setdefault(k, {})
        if value is KeyError:
            node.pop(path[-1])
        else:
            node[path[-1]] = value
        return doc
    return change


@pytest.mark.parametrize("change, match", [
    (_set(("collision", "clearance_m"), -0.1), r"collision\.clearance_m: expected a number in \[0, 100\] m"),
    (_set(("collision", "radius_m"), {"link9": 0.1}), r"collision\.radius_m.*link9"),
    (_set(("collision", "radius_m"), "thick"), r"collision\.radius_m: expected a number"),
    (_set(("collision", "base_box"), {"size": [0.8]}), r"collision\.base_box\.size: expected a list of 2"),
    (_set(("collision", "base_box"), {"size": [0.8, 0.8], "size_m": [1, 1]}),
     r"collision\.base_box\.size: expected size \(or size_m\).*once"),
    (_set(("collision", "base_box"), {"size": [0.8, 0.0]}), r"collision\.base_box\.size\[1\]"),
    (_set(("collision", "exempt_s"), 0), r"collision\.exempt_s: expected a number in \[1e-09, 1e\+06\] s, got 0"),
    (_set(("collision", "bogus"), 1), r"collision.*bogus"),
    (_set(("collision", "base"), "yes"), r"collision\.base: expected true or false"),
    (_set(("target", "shape"), "cylinder"), r"target\.shape: expected one of none, sphere, box, halfspace"),
    (_set(("target", "shape"), "sphere"), r"target\.radius_m"),
    (_set(("target", "radius_m"), 0.3), r"target\.radius_m: expected no radius_m unless target\.shape is sphere"),
    (lambda d: _set(("target", "size_m"), [1.0])(_set(("target", "shape"), "box")(d)), r"target\.size_m: expected a list of 2"),
    (_set(("collision",), KeyError), r"target\.shape: expected a collision: section"),
    (_table1_no_pairs, r"collision: expected at least one pair to keep apart"),
])
def test_bad_collision_keys(tmp_path, change, match):
    with pytest.raises(ConfigError, match=match):
        problem_from_file(_write(tmp_path, change(_doc())))


def test_clearance_rows_are_bounded(tmp_path, monkeypatch):
    import planner.problem as problem_module  # noqa: PLC0415

    monkeypatch.setattr(problem_module, "MAX_CLEARANCE_ROWS", 100)
    with pytest.raises(ConfigError, match=r"collision: expected at most 100 clearance constraints .* got '6 pairs x 3 x 30 = 540'"):
        problem_from_file(_write(tmp_path, _doc()))


def test_section_read_into_the_model():
    import planner.problem as problem_module  # noqa: PLC0415

    assert problem_module.TARGET_SHAPES == col.TARGET_SHAPES
    pb = problem_from_file(FILE)
    m = pb.collision
    assert m.clearance == 0.02 and m.link_radii == (0.03, 0.03, 0.03) and m.base_box == (0.8, 0.8)
    assert m.target_shape == "halfspace" and m.exempt_time is None
    assert pb.clearance_window() == pytest.approx(1.4 / 5.0) and pb.clearance_links() == (2, 3)
    # without the section the approach has no clearance rows (table1 and zigzag3 figures unchanged)
    assert problem_from_file(PROBLEMS / "zigzag3_plan.yaml").collision is None
