"""The spatial impact-pose NLP (planner/spatial_pose.py) against independent references.

- A spatial robot with every axis along z is the planar robot: the spatial planner's pose,
  contact station and reactions must match the planar planner's to 1e-6.
- The 7-DOF iiwa example's optimal pose and reactions (slow: a 13-DOF compile and 24 starts;
  ``python3 -m pytest tests/test_spatial_pose.py -m slow``) are pinned in
  tests/reference/spatial_iiwa_pose.json (regenerate: ``python3 tests/test_spatial_pose.py --regenerate``).
- Every guideline residual at a returned pose is recomputed from Pinocchio (KKT impulse solve,
  ``rnea`` reaction wrenches) and from the CoP formulas, not from the planner's own functions.
- A generated answer: a random feasible pose is built first (random joints, a contact point on
  the last link, the target there with the link's surface normal); the search must find a pose
  meeting the hard guidelines with an objective no worse.
- Bad input: a table of problem files, each refused with a one-line ConfigError naming the key.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from spatial_cases import pin_model, random_robot  # noqa: E402

from dynamics.errors import ConfigError  # noqa: E402
from dynamics.spatial import SpatialMultibody  # noqa: E402
from dynamics.spatial.cop import link_cop  # noqa: E402
from planner.problem import problem_from_file  # noqa: E402
from planner.spatial_pose import solve_spatial_pose  # noqa: E402
from planner.spatial_problem import (  # noqa: E402
    SpatialBasePlacement,
    SpatialContact,
    SpatialGuideline,
    SpatialPlanProblem,
    SpatialTarget,
    from_planar_problem,
    spatial_problem_from_file,
)
from planner.vocabulary import Status  # noqa: E402

PROBLEMS = ROOT / "problems"
REFERENCE = ROOT / "tests" / "reference" / "spatial_iiwa_pose.json"
TOL = 1e-6


# ---------------------------------------------------------------------- Pinocchio oracle
def pin_impact(robot, q, C_local, P, modes):
    """dv, world reaction forces F (3 x n) and moments N (3 x n, about each joint), world joint
    axes, from Pinocchio: KKT solve on crba + the contact frame's Jacobian, then rnea's data.f."""
    model = pin_model(robot)
    n = robot.n
    fid = model.addFrame(pin.Frame("C", n + 1, 0, pin.SE3(np.eye(3), np.asarray(C_local)), pin.FrameType.OP_FRAME))
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    C = data.oMf[fid].translation.copy()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    locked = [6 + i for i, m in enumerate(modes) if m == "locked"]
    E = np.zeros((len(locked), robot.nv))
    for r, d in enumerate(locked):
        E[r, d] = 1.0
    K = np.block([[M, -E.T], [E, np.zeros((len(locked), len(locked)))]])
    dv = np.linalg.solve(K, np.r_[J.T @ P, np.zeros(len(locked))])[:robot.nv]
    oMi = data.oMi[n + 1]
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    fext[n + 1] = pin.Force(oMi.rotation.T @ P, oMi.rotation.T @ np.cross(C - oMi.translation, P))
    pin.rnea(model, data, q, np.zeros(robot.nv), dv, fext)
    pin.forwardKinematics(model, data, q)  # rnea does not refresh oMi
    F, N, axes = [], [], []
    for j in range(2, model.njoints):
        R = data.oMi[j].rotation
        F.append(R @ data.f[j].linear)
        N.append(R @ data.f[j].angular)
        axes.append(R @ (np.asarray(robot.links[j - 2].axis) / np.linalg.norm(robot.links[j - 2].axis)))
    return dv, np.array(F).T, np.array(N).T, np.array(axes).T, C, [data.oMi[j] for j in range(model.njoints)]


def check_with_pinocchio(problem: SpatialPlanProblem, res, tol=1e-8):
    """Recompute every residual of ``res`` from Pinocchio and the CoP formulas; return them."""
    robot = problem.robot
    q = np.asarray(res.q)
    last = robot.links[-1]
    a, b = (np.asarray(x, float) for x in last.contact_segment)
    L = np.linalg.norm(b - a)
    e = (b - a) / L if L > 0 else np.zeros(3)
    nu = np.asarray(problem.target.normal)
    model = pin_model(robot)
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    Rn = data.oMi[robot.n + 1].rotation
    C_local = a + res.s * e - last.contact_radius * Rn.T @ nu
    P = problem.impulse * np.asarray(res.direction)
    dv, F, N, axes, C, oMi = pin_impact(robot, q, C_local, P, problem.joint_modes)
    omega = np.linalg.norm(F, axis=0) / problem.impulse
    moment = np.array([np.linalg.norm(N[:, i] - (N[:, i] @ axes[:, i]) * axes[:, i]) for i in range(robot.n)]) \
        / problem.impulse
    dv_cm = dv[0:3] + np.cross(dv[3:6], np.asarray(robot.base.cm))
    out = {"omega_bound": omega, "moment_bound": moment, "base_jump": [np.linalg.norm(dv_cm)],
           "base_rate_jump": [np.linalg.norm(dv[3:6])], "reach": np.linalg.norm(C - problem.target.point),
           "F": F, "dv": dv}
    c = link_cop(last)
    if c.rho > 0:
        Fr = np.asarray(c.frame)
        out["cop"] = [C_local @ Fr[:, 0] - c.l_n] + ([C_local @ Fr[:, 2] - c.l_t] if c.exists else [])
        out["normal_impact"] = [res.direction @ (Rn @ Fr[:, 0]), res.direction @ (Rn @ Fr[:, 2])]
    cops = [link_cop(l) for l in robot.links]
    radial = [oMi[i + 2].rotation @ np.asarray(cops[i].frame)[:, 0] for i in range(robot.n)]
    out["normal_links"] = [radial[i - 1] @ radial[i] for i in range(1, robot.n) if cops[i].rho > 0 and cops[i - 1].rho > 0]
    ev = res.check["guidelines"]
    for name, g in problem.guidelines.items():
        if not ev[name]["applicable"]:
            continue
        np.testing.assert_allclose(ev[name]["residual"], np.ravel(out[name]), atol=tol, rtol=0,
                                   err_msg=f"{name}: the planner's residual differs from Pinocchio's")
        if g.hard:
            if name in ("omega_bound", "moment_bound", "base_jump", "base_rate_jump"):
                assert np.all(np.ravel(out[name]) <= np.asarray(g.bound) + g.tolerance + 1e-8), name
            else:
                assert np.all(np.abs(out[name]) <= g.tolerance + 1e-8), name
    assert out["reach"] < 1e-7
    # the target half-space: the contact segment's ends at least the radius out, base CM and joints outside
    ends = [oMi[robot.n + 1].act(x) for x in (a, b)]
    assert min((x - problem.target.point) @ nu for x in ends) >= last.contact_radius - 1e-7
    return out


# ---------------------------------------------------------------------- (a) planar equivalence
# zigzag3's CoP impact zeroes every reaction whatever the inner joints do (physics notes, "free
# joints"), so only the 1e-4 centring term pins its inner joints inside the 0.01 deg normal_links
# band; the planar solver stops about 1e-6 rad from that band's centre (its normal_links residual
# is 1.6e-6 against the spatial planner's 1e-10, at solver.tol 1e-10 to 1e-13 alike), so its pose
# is compared at 3e-6 rad. Table 1's pose is fixed by the guidelines and compared at 1e-6.
@pytest.mark.slow
@pytest.mark.parametrize("name, pose_tol", [("table1_plan.yaml", TOL), ("zigzag3_plan.yaml", 3e-6)])
def test_parallel_axes_match_the_planar_planner(name, pose_tol):
    from planner.pose import solve_pose

    pp = problem_from_file(PROBLEMS / name)
    planar = solve_pose(pp)
    assert planar.success, planar.message
    sp = from_planar_problem(pp)
    res = solve_spatial_pose(sp)
    assert res.status is Status.SUCCESS, res.message
    q = np.asarray(res.q)
    theta = 2 * math.atan2(q[5], q[6])
    # the pose stays in the plane
    assert abs(q[2]) < TOL and np.linalg.norm(q[3:5]) < TOL
    qp = np.asarray(planar.q)
    wrap = (theta - qp[2] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(q[0:2], qp[0:2], atol=pose_tol)
    assert abs(wrap) < pose_tol
    np.testing.assert_allclose(q[7:], qp[3:], atol=pose_tol)
    assert abs(res.s - planar.s) < TOL
    # reactions: planar N (2 x n) against the spatial world forces; no out-of-plane component
    N = res.check["N"]
    np.testing.assert_allclose(N[0:2], np.asarray(planar.N), atol=TOL * sp.impulse)
    np.testing.assert_allclose(N[2], 0.0, atol=TOL * sp.impulse)
    np.testing.assert_allclose(res.check["omega"], np.ravel(planar.omega), atol=TOL)
    # and both against Pinocchio
    out = check_with_pinocchio(sp, res)
    np.testing.assert_allclose(out["F"][0:2], np.asarray(planar.N), atol=TOL * sp.impulse)


# ---------------------------------------------------------------------- (b, c) iiwa regression
@pytest.fixture(scope="module")
def iiwa():
    problem = spatial_problem_from_file(PROBLEMS / "spatial_iiwa_plan.yaml")
    return problem, solve_spatial_pose(problem)


def _reference_doc(problem, res) -> dict:
    return {"command": "python3 tests/test_spatial_pose.py --regenerate",
            "problem": "problems/spatial_iiwa_plan.yaml",
            "q": dict(zip(problem.robot.q_keys, map(float, res.q))), "contact_s_m": float(res.s),
            "impulse_direction": [float(x) for x in res.direction], "objective": float(res.objective),
            "omega_tilde": dict(zip(problem.robot.joint_names, map(float, res.check["omega"]))),
            "reaction_impulse_Ns": {j: [float(x) for x in res.check["N"][:, i]]
                                    for i, j in enumerate(problem.robot.joint_names)},
            "base_velocity_jump_m_s": [float(x) for x in res.check["dv_base_world"][0:3]]}


@pytest.mark.slow
def test_iiwa_optimal_pose_is_pinned(iiwa):
    problem, res = iiwa
    assert res.status is Status.SUCCESS, res.message
    ref = json.loads(REFERENCE.read_text())
    got = _reference_doc(problem, res)
    assert ref["command"] == got["command"]
    assert abs(got["objective"] - ref["objective"]) <= 1e-6 * max(1.0, abs(ref["objective"]))
    # the quaternions q and -q are one attitude
    qr, qg = np.array(list(ref["q"].values())), np.array(list(got["q"].values()))
    sign = 1.0 if qr[3:7] @ qg[3:7] >= 0 else -1.0
    qg[3:7] *= sign
    np.testing.assert_allclose(qg, qr, atol=1e-5)
    assert abs(got["contact_s_m"] - ref["contact_s_m"]) < 1e-6
    np.testing.assert_allclose(list(got["omega_tilde"].values()), list(ref["omega_tilde"].values()), atol=1e-6)
    for j in ref["reaction_impulse_Ns"]:
        np.testing.assert_allclose(got["reaction_impulse_Ns"][j], ref["reaction_impulse_Ns"][j], atol=1e-5)


@pytest.mark.slow
def test_iiwa_residuals_match_pinocchio(iiwa):
    problem, res = iiwa
    out = check_with_pinocchio(problem, res)
    # cop and normal_impact have no meaning on link 7 (CM on its axis): reported, never faked
    for name in ("cop", "normal_impact"):
        assert res.check["guidelines"][name]["applicable"] is False
        assert "no CoP" in res.check["guidelines"][name]["reason"]
    # momentum: the jump of the total linear momentum is P (Pinocchio's dv, the planner's model)
    mb = SpatialMultibody(problem.robot)
    p0 = np.array(mb.momentum(res.q, np.zeros(problem.robot.nv))[0]).ravel()
    p1 = np.array(mb.momentum(res.q, out["dv"])[0]).ravel()
    np.testing.assert_allclose(p1 - p0, problem.impulse * np.asarray(res.direction), atol=1e-9)
    # the impulse lies in the admissible cone, the runner-up is a distinct verified pose
    assert math.degrees(math.acos(min(1.0, float(res.direction @ np.asarray(problem.target.normal))))) <= 10 + 1e-6
    ru = res.get("runner_up")
    assert ru is not None and ru.success and ru.objective >= res.objective - 1e-9


@pytest.mark.slow
def test_iiwa_cli_json(tmp_path):
    cp = subprocess.run([sys.executable, "-m", "planner", "plan", str(PROBLEMS / "spatial_iiwa_plan.yaml"),
                         "--stage1-only", "--json"], capture_output=True, text=True, cwd=ROOT)
    assert cp.returncode == 0, cp.stderr
    doc = json.loads(cp.stdout)
    assert (doc["schema_version"], doc["kind"]) == (1, "plan")
    st = doc["stage1"]
    assert list(st["q"])[:7] == ["base_x_m", "base_y_m", "base_z_m", "base_qx", "base_qy", "base_qz", "base_qw"]
    assert set(st["omega_tilde"]) == {f"joint{i}" for i in range(1, 8)}
    assert st["guidelines"]["cop"]["applicable"] is False
    # a stage-1-only file (no horizon section) is refused in one line without --stage1-only
    cp = subprocess.run([sys.executable, "-m", "planner", "plan", str(PROBLEMS / "spatial_puma_plan.yaml")],
                        capture_output=True, text=True, cwd=ROOT)
    assert cp.returncode == 2 and "horizon" in cp.stderr and "stage 2" in cp.stderr
    assert len(cp.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_puma_striker_is_planned_onto_its_cop():
    """The PUMA-like arm's striker bar has a zero-reaction CoP line: the plan puts the impact on it
    with the impulse along s, and Pinocchio confirms every joint force vanishes."""
    problem = spatial_problem_from_file(PROBLEMS / "spatial_puma_plan.yaml")
    res = solve_spatial_pose(problem)
    assert res.status is Status.SUCCESS, res.message
    out = check_with_pinocchio(problem, res)
    assert np.max(out["omega_bound"]) < 1e-8
    assert out["base_jump"][0] < 1e-10


# ---------------------------------------------------------------------- (d) generated answers
def _generated(seed: int, base_position: str = "fixed"):
    """A random 3-joint chain, a random pose, the target at a point of its last link's segment
    with a normal of the link's surface there; returns (problem, generating pose, its objective)."""
    rng = np.random.default_rng(seed)
    robot = random_robot(rng, n=3, actuation="reaction_wheels")
    last = robot.links[-1]
    robot = dataclasses.replace(robot, links=robot.links[:-1] + (dataclasses.replace(
        last, contact=((0.0, 0.0, 0.0), tuple(last.next_xyz)), contact_radius=0.02),))
    mb = SpatialMultibody(robot)
    for _ in range(200):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        q = np.r_[0.0, 0.0, 0.0, quat, rng.uniform(-2.5, 2.5, robot.n)]
        fk = mb.fk(q)
        Rs, o = np.array(fk[0]), np.array(fk[1])
        Rn, on = Rs[:, 3 * robot.n:3 * robot.n + 3], o[:, robot.n]
        a, b = (np.asarray(x) for x in robot.links[-1].contact_segment)
        L = np.linalg.norm(b - a)
        e = (b - a) / L
        s0 = rng.uniform(0.2, 0.8) * L
        m = np.cross(e, rng.normal(size=3))
        m /= np.linalg.norm(m)  # the link's outward surface direction at the contact (link frame)
        nu = -(Rn @ m)  # the target's outward normal faces the robot
        C = on + Rn @ (a + s0 * e) + 0.02 * (Rn @ m)
        pts = [q[0:3]] + [o[:, i] for i in range(1, robot.n)]
        ends = [on + Rn @ a, on + Rn @ b]
        if min((p - C) @ nu for p in pts) > 0.05 and min((x - C) @ nu for x in ends) >= 0.02 - 1e-12:
            break
    else:  # pragma: no cover - the seeds below all find one
        raise AssertionError("no feasible generated pose")
    base = SpatialProblemBase(robot, q, C, nu, base_position)
    gen = dataclasses.replace(base, guidelines={})
    from planner.spatial_pose import evaluate

    ev = evaluate(gen, q, s0, nu)
    assert ev["reach_error"] < 1e-12 and ev["outside_margin"] > -1e-12
    f0 = float(np.sum(ev["omega"] ** 2)) + (robot.base.mass * np.linalg.norm(ev["dv_base_world"][0:3])
                                            / gen.impulse) ** 2
    # hard guidelines the generating pose meets (its own values as bounds)
    gl = {"omega_bound": SpatialGuideline("omega_bound", 0.0, True, bound=tuple(ev["omega"] + 1e-6)),
          "base_jump": SpatialGuideline("base_jump", 0.0, True,
                                        bound=(float(np.linalg.norm(ev["dv_base_world"][0:3])) + 1e-9,))}
    return dataclasses.replace(base, guidelines=gl), (q, s0), f0


def SpatialProblemBase(robot, q, C, nu, base_position):
    return SpatialPlanProblem(robot=robot, source="<generated>", q0=tuple(q), v0=(0.0,) * robot.nv,
                              target=SpatialTarget(tuple(C), tuple(nu), 0.0),
                              contact=SpatialContact(0.0, float(np.linalg.norm(robot.links[-1].next_xyz))),
                              impulse=1.0, duration=0.01, joint_modes=("free",) * robot.n, guidelines={},
                              base=SpatialBasePlacement(base_position), omega_weights=(1.0,) * robot.n, max_iter=500)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 11])
def test_search_finds_a_pose_at_least_as_good_as_a_generated_one(seed):
    problem, _, f_gen = _generated(seed)
    res = solve_spatial_pose(problem)
    assert res.status is Status.SUCCESS, res.message
    f = float(np.sum(res.check["omega"] ** 2)) + (problem.robot.base.mass * np.linalg.norm(
        res.check["dv_base_world"][0:3]) / problem.impulse) ** 2
    assert f <= f_gen + 1e-7, (f, f_gen)
    check_with_pinocchio(problem, res)


@pytest.mark.slow
def test_a_changed_mass_reuses_the_compiled_nlp():
    problem, _, _ = _generated(3)
    first = solve_spatial_pose(problem)
    heavier = dataclasses.replace(problem.robot, links=tuple(dataclasses.replace(l, mass=l.mass * 1.7)
                                                              for l in problem.robot.links))
    p2 = dataclasses.replace(problem, robot=heavier, guidelines={})
    res = solve_spatial_pose(p2)
    assert res.timings["cache_hit"] and res.timings["build"] == 0.0
    assert first.success and res.success
    check_with_pinocchio(p2, res)


def _documented_keys(robot) -> list:
    """The key patterns of README.md's spatial plan JSON table (placeholders expanded)."""
    import re

    # the spatial rows of README "Outputs / plan" (planner/spatial_plan.py writes them)
    text = (ROOT / "README.md").read_text().split("\n## Outputs", 1)[1].split("### `plan`", 1)[1]
    text = text.split("\n### ", 1)[0].split("Spatial robots", 1)[1]
    subs = {"<joint>": robot.joint_names, "<q_key>": robot.q_keys,
            "<guideline>": ("normal_links", "normal_impact", "cop", "joint_at_cop", "omega_bound", "moment_bound",
                            "base_jump", "base_rate_jump"), "<unit>": ("", "_m", "_m_s", "_rad_s")}
    pats = []
    for line in text.splitlines():
        if not line.startswith("|") or set(line) <= set("|- "):
            continue
        for key in re.findall(r"`([^`]+)`", line.split("|")[1]):
            rx = re.escape(key)
            for ph, names in subs.items():
                rx = rx.replace(re.escape(ph), "(?:" + "|".join(re.escape(x) for x in names) + ")")
            pats.append(re.compile(rx + r"\Z"))
    return pats


def _flatten(obj, prefix=""):
    out = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            path = f"{prefix}.{k}" if prefix else str(k)
            out.append(path)
            out += _flatten(v, path)
    elif isinstance(obj, list):
        for item in obj:
            if isinstance(item, (dict, list)):
                out += _flatten(item, f"{prefix}[]")
    return list(dict.fromkeys(out))


@pytest.mark.slow
def test_every_json_key_is_documented():
    from planner.spatial_plan import to_dict

    problem, _, _ = _generated(3)
    res = solve_spatial_pose(problem)
    doc = json.loads(json.dumps(to_dict(problem, res), default=float))
    assert (doc["schema_version"], doc["kind"]) == (1, "plan")
    pats = _documented_keys(problem.robot)
    keys = _flatten(doc)
    missing = [k for k in keys if not any(p.match(k) for p in pats)]
    assert not missing, f"README's spatial plan table does not list {missing}"
    # an infeasible result documents its violations too
    tight = dataclasses.replace(problem, guidelines={"omega_bound": SpatialGuideline(
        "omega_bound", 0.0, True, bound=(1e-6,) * problem.robot.n)})
    bad = solve_spatial_pose(tight)
    assert bad.status is Status.INFEASIBLE and "omega_bound" in bad.message and "least violation" in bad.message
    keys = _flatten(json.loads(json.dumps(to_dict(tight, bad), default=float)))
    missing = [k for k in keys if not any(p.match(k) for p in pats)]
    assert not missing, f"README's spatial plan table does not list {missing}"


# ---------------------------------------------------------------------- (e) bad input
GOOD = """\
robot: {robot}
state:
  q_deg: [20, 40, -30, -70, 25, 50, 0]
target:
  point_m: [1.6, 0.0, 0.5]
  normal: [-1.0, 0.0, 0.0]
impact:
  impulse_Ns: 2.0
guidelines:
  omega_bound: {{bound: 0.99}}
base:
  position: cm
"""


def _edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new)


BAD = [
    ("missing state", ("state:\n  q_deg: [20, 40, -30, -70, 25, 50, 0]\n", ""), r"state.*missing required section"),
    ("old section", ("state:", "initial:"), r"initial.*renamed"),
    ("joint outside its limits", ("q_deg: [20, 40", "q_deg: [20, 140"), r"state\.q_deg\[1\].*limits"),
    ("renamed impulse key", ("impulse_Ns: 2.0", "impulse: 2.0"), r"impact\.impulse.*impulse_Ns"),
    ("no impulse", ("impulse_Ns: 2.0", "duration_s: 0.01"), r"impact\.impulse_Ns"),
    ("zero normal", ("normal: [-1.0, 0.0, 0.0]", "normal: [0.0, 0.0, 0.0]"), r"target\.normal.*non-zero"),
    ("cone too wide", ("normal: [-1.0, 0.0, 0.0]", "normal: [-1.0, 0.0, 0.0]\n  cone_half_angle_deg: 95"),
     r"target\.cone_half_angle_deg"),
    ("planar point", ("point_m: [1.6, 0.0, 0.5]", "point_m: [1.6, 0.0]"), r"target\.point_m.*3"),
    ("ic2 joints", ("impulse_Ns: 2.0", "impulse_Ns: 2.0\n  joints: ic2"), r"impact\.joints.*free or locked"),
    ("joint mode list", ("impulse_Ns: 2.0", "impulse_Ns: 2.0\n  joints: [free, locked]"), r"impact\.joints.*7"),
    ("segment too long", ("base:", "contact:\n  segment_m: [0.0, 0.5]\nbase:"), r"contact\.segment_m.*0\.045"),
    ("not the last link", ("base:", "contact:\n  link: 3\nbase:"), r"contact\.link.*last link"),
    ("bound list length", ("omega_bound: {bound: 0.99}", "omega_bound: {bound: [0.9, 0.9]}"),
     r"guidelines\.omega_bound\.bound"),
    ("planar tolerance key", ("omega_bound: {bound: 0.99}", "base_jump: {bound: 0.01}"),
     r"guidelines\.base_jump\.bound.*bound_m_s"),
    ("box shape", ("position: cm", "position: {box_m: [[0, 1], [0, 1]]}"), r"base\.position\.box_m"),
    ("unknown placement", ("position: cm", "position: anywhere"), r"base\.position.*fixed, cm, free"),
    ("unknown guideline key", ("omega_bound: {bound: 0.99}", "omega_bound: {bound: 0.99, weigth: 3}"),
     r"guidelines\.omega_bound\.weigth"),
    ("approach speed", ("normal: [-1.0, 0.0, 0.0]", "normal: [-1.0, 0.0, 0.0]\n  approach_speed: 0.05"),
     r"target\.approach_speed: .*renamed approach_speed_m_s"),
]


@pytest.mark.parametrize("what, edit, match", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_refused_naming_the_key(tmp_path, what, edit, match):
    robot = (PROBLEMS / "spatial_iiwa_satellite.yaml").resolve()
    text = _edit(GOOD.format(robot=robot), *edit)
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        spatial_problem_from_file(path)


def test_good_input_reads(tmp_path):
    robot = (PROBLEMS / "spatial_iiwa_satellite.yaml").resolve()
    path = tmp_path / "p.yaml"
    path.write_text(GOOD.format(robot=robot))
    p = spatial_problem_from_file(path)
    assert p.base.position == "cm" and p.cm_target is not None and p.joint_modes == ("free",) * 7


def test_cli_bad_input_is_one_line(tmp_path):
    robot = (PROBLEMS / "spatial_iiwa_satellite.yaml").resolve()
    path = tmp_path / "p.yaml"
    path.write_text(_edit(GOOD.format(robot=robot), "impulse_Ns: 2.0", "impulse_Ns: -2.0"))
    cp = subprocess.run([sys.executable, "-m", "planner", "plan", str(path), "--stage1-only"],
                        capture_output=True, text=True, cwd=ROOT)
    assert cp.returncode == 2
    assert len(cp.stderr.strip().splitlines()) == 1 and "impact.impulse_Ns" in cp.stderr and "Traceback" not in cp.stderr


if __name__ == "__main__":  # python3 tests/test_spatial_pose.py --regenerate
    if sys.argv[1:] != ["--regenerate"]:
        raise SystemExit("usage: python3 tests/test_spatial_pose.py --regenerate")
    prob = spatial_problem_from_file(PROBLEMS / "spatial_iiwa_plan.yaml")
    r = solve_spatial_pose(prob)
    if r.status is not Status.SUCCESS:
        raise SystemExit(r.message)
    REFERENCE.write_text(json.dumps(_reference_doc(prob, r), indent=2) + "\n")
    print(f"wrote {REFERENCE}")
