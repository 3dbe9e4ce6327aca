"""The spatial approach OCP (planner/spatial_approach.py) against its independent re-simulation.

Every feasible problem here is built from its answer first: the joints follow a rest-to-rest cubic
from the initial angles to the pose's while the base floats (its attitude at T integrated from the
momentum balance with idle wheels), so a trajectory reaching the pose exists; the target point is
placed where the pose puts the contact point, its normal along the flange. The re-simulation
(scipy solve_ivp on the articulated-body forward dynamics, never the RNEA the OCP uses) is the oracle.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dynamics import load_robot
from dynamics.errors import ConfigError
from dynamics.store import STORE
from planner import collision as col
from planner import spatial_approach as sa
from planner import spatial_resim as sr
from planner.vocabulary import Status

ROOT = Path(__file__).resolve().parents[1]
IIWA = ROOT / "problems" / "spatial_iiwa_satellite.yaml"


def pose_by_prescribed_joints(robot, q0, qf, T):
    """Base pose at T when the joints follow a rest-to-rest cubic q0 -> qf and the base floats
    (base accelerations from the first six rows of M a + h = 0, wheels idle)."""
    pmb = sa.numeric_multibody(robot)
    th = robot.parameter_values()
    q0 = np.asarray(q0, float)

    def joints(t):
        u = t / T
        return (q0[7:] + (3 * u**2 - 2 * u**3) * (qf - q0[7:]), (6 * u - 6 * u**2) / T * (qf - q0[7:]),
                (6 - 12 * u) / T**2 * (qf - q0[7:]))

    def rhs(t, y):
        qj, vj, aj = joints(t)
        q, v = np.concatenate([y[:7], qj]), np.concatenate([y[7:13], vj])
        M, h = np.array(pmb.M(q, th)), np.array(pmb.h(q, v, th)).ravel()
        ab = -np.linalg.solve(M[:6, :6], M[:6, 6:] @ aj + h[:6])
        return np.concatenate([np.array(pmb.qdot(q, v, th)).ravel()[:7], ab])

    sol = solve_ivp(rhs, (0, T), np.concatenate([q0[:7], np.zeros(6)]), rtol=1e-11, atol=1e-12, method="DOP853")
    return np.concatenate([sol.y[:7, -1], qf])


def make_problem(robot=None, *, N=8, T=2.0, qf_deg=(20, 45, 10, 40, 10, 45, 5), **kw):
    robot = robot or load_robot(IIWA)
    q0 = np.concatenate([[0, 0, 0], [0, 0, 0, 1], np.radians([0, 30, 0, 60, 0, 30, 0][:robot.n])])
    qf = np.radians(np.asarray(qf_deg[:robot.n], float))
    pose = pose_by_prescribed_joints(robot, q0, qf, T)
    pmb = sa.numeric_multibody(robot)
    z_tool = np.array(pmb.fk(pose, robot.parameter_values())[0])[:, 3 * robot.n:3 * robot.n + 3][:, 2]
    tg = sa.SpatialTarget(point=(0.0, 0.0, 0.0), velocity=(0.01, 0.0, 0.0), normal=tuple(-z_tool), approach_speed=0.05)
    pb = sa.SpatialApproachProblem(robot=robot, q0=tuple(q0), v0=(0.0,) * robot.nv, target=tg, pose=tuple(pose),
                                   final_time=T, intervals=N, **kw)
    seg_end = float(np.linalg.norm(robot.links[-1].contact_segment[1]))
    pt = sa.contact_point_at(pb, pose, seg_end) - np.asarray(tg.velocity) * T
    return dataclasses.replace(pb, target=dataclasses.replace(tg, point=tuple(pt)))


@pytest.fixture(scope="module")
def iiwa_plan():
    pb = make_problem()
    return pb, sa.plan_spatial_approach(pb, compile=False)


@pytest.mark.slow
def test_resimulation_verifies_the_plan(iiwa_plan):
    pb, res = iiwa_plan
    assert res.status == Status.SUCCESS, res.message
    assert res.misses == [] and "verified" in res.message
    sim = res.verification
    assert sim.contact_error_m < sr.CONTACT_TOLERANCE
    assert sim.contact_velocity_error_m_s < 1e-2 * pb.target.approach_speed
    assert sim.pose_error_rad < pb.pose_tolerance + math.radians(sr.POSE_TOLERANCE_DEG)
    # the node quaternions stay unit (renormalised), and so does the re-simulated one
    assert res.quaternion_norm_error < 1e-12 and sim.quaternion_norm_error < 1e-9
    # the planned terminal pose is within its band of the given pose
    assert np.max(np.abs(res.q[7:, -1] - np.asarray(pb.pose[7:]))) <= pb.pose_tolerance * (1 + 1e-6)
    # names from the robot
    assert res.trajectory.q_keys == pb.robot.q_keys and res.trajectory.actuator_keys[0] == "wheel_x_Nm"


@pytest.mark.slow
def test_torque_limits_respected(iiwa_plan):
    pb, res = iiwa_plan
    peak = np.max(np.abs(res.tau), axis=1)
    j = int(np.argmax(peak[3:])) + 3            # the joint working hardest
    limit = 0.7 * peak[j]
    links = list(pb.robot.links)
    links[j - 3] = dataclasses.replace(links[j - 3], torque_limit=limit)
    robot = dataclasses.replace(pb.robot, links=tuple(links))
    pb2 = dataclasses.replace(pb, robot=robot)
    res2 = sa.plan_spatial_approach(pb2, compile=False)
    assert res2.status == Status.SUCCESS, res2.message
    assert np.max(np.abs(res2.tau[j])) <= limit * (1 + 1e-9)
    assert np.max(np.abs(res2.tau[j])) > 0.99 * limit     # the limit is active
    assert res2.verification.limit_excess[f"torque:{robot.actuators[j].name}"] <= 1e-9


@pytest.mark.slow
def test_momentum_conserved_on_a_free_base():
    robot = load_robot(IIWA)
    robot = dataclasses.replace(robot, base=dataclasses.replace(robot.base, actuation="free",
                                                                wheel_torque_limit=math.inf))
    pb = make_problem(robot)
    res = sa.plan_spatial_approach(pb, compile=False)
    assert res.status == Status.SUCCESS, res.message
    sim = res.verification
    assert sim.momentum_error < 1e-9 and sim.angular_momentum_error < 1e-9
    assert [a.name for a in robot.actuators] == list(robot.joint_names)


@pytest.mark.slow
def test_fatrop_and_ipopt_agree():
    pb = make_problem(N=4, tol=1e-8)
    S = sa.SpatialApproachSolver(pb, compile=False)
    a = S.solve(pb, solver="ipopt", least_violation=False)
    b = S.solve(pb, solver="fatrop", least_violation=False)
    assert a.status == Status.SUCCESS, a.message
    # Fatrop stops with its own status 1 on this small case (README "Spatial approach"); its answer
    # is feasible and has the same optimal value; the optimum is flat (the joint paths differ ~1e-3 rad)
    assert b.constraint_violation < 1e-7
    assert b.objective == pytest.approx(a.objective, rel=1e-6)


@pytest.mark.slow
def test_infeasible_names_the_limit():
    pb = make_problem(N=4)
    robot = pb.robot
    links = list(robot.links)
    # joint 1 must turn 20 deg in 2 s: at 1 deg/s it cannot (a torque limit would not do: the
    # free-floating arm steers a weak joint through the others' reactions)
    links[0] = dataclasses.replace(links[0], rate_limit=math.radians(1.0))
    pb = dataclasses.replace(pb, robot=dataclasses.replace(robot, links=tuple(links)))
    res = sa.plan_spatial_approach(pb, compile=False)
    assert res.status == Status.INFEASIBLE, res.message
    names = [v["constraint"] for v in res.violations]
    assert names and names[0] in ("joint_rate:joint1", "pose:joint1"), res.violations
    assert res.violations[0]["amount"] > 0 and res.violations[0]["unit"] == "rad/s" if names[0].startswith("joint_rate") \
        else res.violations[0]["unit"] == "rad"
    assert ("rate limit of joint joint1 exceeded by" in res.message or "joint joint1 misses the pose" in res.message)


@pytest.mark.slow
def test_collision_constraint_removes_a_collision(iiwa_plan):
    pb, free = iiwa_plan
    robot = pb.robot
    # the link pair that comes closest in the middle of the unconstrained approach (radius 0)
    probe = col.model_for(robot, 0.0, radii=(0.0,) * robot.n)
    D = probe.distances(robot, free.t, free.q, pb)
    mid, ends = D[:, 1:-1].min(axis=1), np.minimum(D[:, 0], D[:, -1])
    r = int(np.argmax(ends - mid))
    assert ends[r] - mid[r] > 0.02, "no pair dips in the middle of this approach"
    clearance = 0.5 * (mid[r] + ends[r])                          # violated by the free plan
    model = dataclasses.replace(probe, clearance=clearance, pairs=(probe.pairs[r],))
    assert model.report(robot, free.t, free.q, pb)["min_clearance_m"] < clearance - 0.005
    res = sa.plan_spatial_approach(dataclasses.replace(pb, collision=model), compile=False)
    assert res.status == Status.SUCCESS, res.message
    assert res.clearance["min_clearance_m"] >= clearance - 1e-6
    assert res.verification.clearance["min_clearance_m"] >= sr.CLEARANCE_FRACTION * clearance


@pytest.mark.slow
def test_collision_curvature_leaves_the_optimum(iiwa_plan, monkeypatch):
    """The clearance rows' curvature is left out of Ipopt's Hessian (COLLISION_CURVATURE): the
    Newton matrix changes, the KKT points do not. With an active clearance (the pair that dips in
    the middle of the free approach, held at its midway distance) both Hessians reach the same
    optimum."""
    pb, free = iiwa_plan
    robot = pb.robot
    probe = col.model_for(robot, 0.0, radii=(0.0,) * robot.n)
    D = probe.distances(robot, free.t, free.q, pb)
    mid, ends = D[:, 1:-1].min(axis=1), np.minimum(D[:, 0], D[:, -1])
    r = int(np.argmax(ends - mid))
    model = dataclasses.replace(probe, clearance=0.5 * (mid[r] + ends[r]), pairs=(probe.pairs[r],))
    pc = dataclasses.replace(pb, collision=model)
    out = {}
    for curvature in (True, False):
        monkeypatch.setattr(sa, "COLLISION_CURVATURE", curvature)
        S = sa.SpatialApproachSolver(pc, compile=False)
        assert S.form.collision_curvature is curvature
        out[curvature] = S.solve(pc, least_violation=False)
        assert out[curvature].status == Status.SUCCESS, out[curvature].message
    exact, gn = out[True], out[False]
    # the clearance is active at the optimum (else the test would not exercise the curvature)
    assert exact.clearance["min_clearance_m"] == pytest.approx(model.clearance, abs=1e-7)
    assert gn.objective == pytest.approx(exact.objective, rel=1e-9)
    assert np.max(np.abs(gn.q - exact.q)) < 1e-6


@pytest.mark.slow
def test_changed_mass_reuses_compiled_libraries(monkeypatch, fresh_store):
    from dynamics import codegen

    robot = load_robot(IIWA)
    small = dataclasses.replace(robot, links=robot.links[:2])   # a 2-joint arm compiles in seconds
    pb = make_problem(small, N=3, qf_deg=(20, 45))
    S = sa.SpatialApproachSolver(pb, compile=True)
    assert S.build_info["kernels"]["compiled"] >= 1
    STORE.clear()

    def refuse(*a, **k):
        raise AssertionError("the compiler ran for a robot whose structure is cached")

    monkeypatch.setattr(codegen, "build_library", refuse)
    heavier = dataclasses.replace(small, base=dataclasses.replace(small.base, mass=2 * small.base.mass))
    S2 = sa.SpatialApproachSolver(dataclasses.replace(pb, robot=heavier), compile=True)
    assert S2.build_info["kernels"]["cached"]


@pytest.mark.parametrize("edit, match", [
    ({"horizon": {"intervals": 0}}, "horizon.intervals"),
    ({"solver": {"ocp": "snopt"}}, "solver.ocp"),
    ({"target": {"normal": [0, 0, 0], "approach_speed_m_s": 0.05}}, "target.normal"),
    ({"pose": {"q_deg": [0, 0, 0]}}, "pose.q_deg"),
    ({"bogus": 1}, "bogus"),
    ({"collision": {"clearance_m": 0.02, "base_box": {"size": [1, -1, 1]}}}, "size"),
])
def test_problem_file_errors(tmp_path, edit, match):
    import yaml

    src = yaml.safe_load((ROOT / "problems" / "spatial_iiwa_approach.yaml").read_text())
    src["robot"] = str(IIWA)
    for k, v in edit.items():
        src[k] = v
    p = tmp_path / "p.yaml"
    p.write_text(yaml.safe_dump(src))
    with pytest.raises(ConfigError, match=match):
        sa.load_spatial_approach(p)


def test_shipped_problem_loads():
    pb = sa.load_spatial_approach(ROOT / "problems" / "spatial_iiwa_approach.yaml")
    assert pb.intervals == 50 and pb.collision is not None and pb.collision.target_shape == "halfspace"
    # the target point is where the pose puts the contact point at T
    assert np.allclose(sa.contact_point_at(pb, pb.pose, 0.045), pb.target.point_at(pb.final_time), atol=1e-12)
    # the base position of the pose keeps the system CM where the (zero) momentum leaves it
    pmb = sa.numeric_multibody(pb.robot)
    th = pb.robot.parameter_values()
    assert np.allclose(np.array(pmb.system_cm(pb.pose, th)).ravel(), np.array(pmb.system_cm(pb.q0, th)).ravel(),
                       atol=1e-12)
