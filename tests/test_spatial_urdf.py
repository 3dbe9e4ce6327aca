"""URDF arms from example-robot-data (Panda, UR5, Kinova Jaco) mounted on a satellite, against Pinocchio.

The reference is Pinocchio's own model of the same URDF with a free-flyer root
(``buildModelFromUrdf(urdf, JointModelFreeFlyer())``), the gripper joints
locked with ``buildReducedModel`` and the satellite appended to the root body.
Its floating frame is the URDF root link's, ours the satellite's: the two base
velocities differ by the constant adjoint of X_FS (pose of the satellite frame
S in the root frame F), so v_pin = T v with T = blkdiag(Ad(X_FS), I) and

    M = T^T M_pin T,  h = T^T h_pin,  Q_pin = T^-T Q,  vdot = T^-1 vdot_pin,

while reactions in joint frames, momentum and energy are frame-free.
"""

from __future__ import annotations

import importlib.metadata
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from dynamics import load_robot
from dynamics.spatial import SpatialMultibody

TOL = 1e-9
ROBOTS = Path(importlib.metadata.distribution("example-robot-data").locate_file(
    "cmeel.prefix/share/example-robot-data/robots"))
SATELLITE = {"mass": 500.0, "inertia": [[320.0, 6.0, -4.0], [6.0, 280.0, 3.0], [-4.0, 3.0, 240.0]],
             "mount": {"xyz": [0.9, -0.2, 0.6], "rpy_deg": [15.0, -20.0, 40.0]}, "actuation": "reaction_wheels"}
ARMS = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand",
              ["panda_finger_joint1", "panda_finger_joint2"], 7),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0", [], 6),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_link_base", "j2s6s200_end_effector", [], 6),
}


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def write_robot(tmp_path, arm, base=SATELLITE):
    urdf, base_link, tip, locked, _ = ARMS[arm]
    section = {"urdf": str(ROBOTS / urdf), "base_link": base_link, "tip_link": tip}
    if locked:
        section["locked_joints"] = locked
    if base is not None:
        section["base"] = base
    path = tmp_path / f"{arm}.yaml"
    path.write_text(yaml.safe_dump({"robot": section}))
    return path


def reference(arm):
    """Pinocchio's free-flyer model of the URDF with the satellite on its root body, and X_FS."""
    urdf, base_link, _, locked, _ = ARMS[arm]
    model = pin.buildModelFromUrdf(str(ROBOTS / urdf), pin.JointModelFreeFlyer())
    if locked:
        model = pin.buildReducedModel(model, [model.getJointId(j) for j in locked], pin.neutral(model))
    model.gravity = pin.Motion.Zero()
    Mb = model.frames[model.getFrameId(base_link, pin.FrameType.BODY)].placement  # base_link in the root frame
    mount = pin.SE3(pin.rpy.rpyToMatrix(*np.radians(SATELLITE["mount"]["rpy_deg"])), np.array(SATELLITE["mount"]["xyz"]))
    X_FS = Mb * mount.inverse()
    model.appendBodyToJoint(1, pin.Inertia(SATELLITE["mass"], np.zeros(3), np.array(SATELLITE["inertia"])), X_FS)
    return model, X_FS


def pin_state(model, X_FS, q, v):
    oMS = pin.XYZQUATToSE3(q[:7])
    oMF = oMS * X_FS.inverse()
    joints = []
    for j in range(2, model.njoints):
        qi = q[7 + j - 2]
        joints += [math.cos(qi), math.sin(qi)] if model.joints[j].nq == 2 else [qi]
    T = np.eye(len(v))
    T[:6, :6] = X_FS.action
    return np.r_[pin.SE3ToXYZQUAT(oMF), joints], T @ v, T, oMF


@pytest.mark.parametrize("arm", ARMS)
def test_urdf_arm_on_satellite_matches_pinocchio(tmp_path, arm):
    robot = load_robot(write_robot(tmp_path, arm))
    assert robot.n == ARMS[arm][4]
    model, X_FS = reference(arm)
    data = model.createData()
    mb = SpatialMultibody(robot, parametric=True)
    th = robot.parameter_values()
    rng = np.random.default_rng(7)
    assert abs(robot.total_mass - sum(i.mass for i in model.inertias)) < 1e-9 * robot.total_mass
    for _ in range(5):
        quat = rng.normal(size=4)
        q = np.r_[rng.normal(size=3), quat / np.linalg.norm(quat), rng.uniform(-math.pi, math.pi, robot.n)]
        v, a = rng.normal(size=robot.nv), rng.normal(size=robot.nv)
        qp, vp, T, oMF = pin_state(model, X_FS, q, v)
        Ti = np.linalg.inv(T)
        Mp = pin.crba(model, data, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert rel(mb.M(q, th), T.T @ Mp @ T) < TOL
        assert rel(np.array(mb.h(q, v, th)).ravel(), T.T @ pin.nonLinearEffects(model, data, qp, vp)) < TOL
        # external wrenches: ours inertial at the body frame origin; Pinocchio's local about the joint
        w = rng.normal(size=(6, robot.n + 1)) * 3
        pin.forwardKinematics(model, data, qp)
        pS = q[:3]
        fext = [pin.Force.Zero(), oMF.actInv(pin.Force(w[:3, 0], w[3:, 0] + np.cross(pS, w[:3, 0])))]
        for j in range(2, model.njoints):
            R = data.oMi[j].rotation
            fext.append(pin.Force(R.T @ w[:3, j - 1], R.T @ w[3:, j - 1]))
        tau = rng.normal(size=len(robot.actuated)) * 5
        Q = np.zeros(robot.nv)
        Q[list(robot.actuated)] = tau
        vdot = np.array(mb.fd(q, v, tau, w, th)).ravel()
        assert rel(vdot, Ti @ pin.aba(model, data, qp, vp, Ti.T @ Q, fext)) < TOL
        pin.rnea(model, data, qp, vp, T @ a, fext)
        out = mb.reactions(q=q, v=v, vdot=a, w_ext=w, theta=th)
        f_pin = np.array([data.f[j].vector for j in range(2, model.njoints)]).T
        assert rel(np.vstack([np.array(out["N_local"]), np.array(out["T_local"])]), f_pin) < TOL
        pin.computeCentroidalMomentum(model, data, qp, vp)
        c = pin.centerOfMass(model, data, qp)
        mom = mb.momentum(q=q, v=v, theta=th)
        assert rel(np.array(mom["p"]).ravel(), data.hg.linear) < TOL
        assert rel(np.array(mom["L"]).ravel(), data.hg.angular + np.cross(c, data.hg.linear)) < TOL
        assert abs(float(mb.energy(q, v, th)) - pin.computeKineticEnergy(model, data, qp, vp)) < TOL * 100


def test_urdf_limits_and_names(tmp_path):
    robot = load_robot(write_robot(tmp_path, "panda"))
    assert [l.joint for l in robot.links] == [f"panda_joint{i}" for i in range(1, 8)]
    assert robot.links[3].q_max == pytest.approx(-0.0698, abs=1e-4) and robot.links[0].torque_limit == 87.0
    jaco = load_robot(write_robot(tmp_path, "kinova"))
    assert jaco.links[0].q_min == -math.inf and jaco.links[0].q_max == math.inf  # continuous joint


def test_cli_check_prints_a_urdf_arm(tmp_path, capsys):
    from planner.cli import main  # noqa: PLC0415

    assert main(["check", str(write_robot(tmp_path, "panda"))]) == 0
    out = capsys.readouterr().out
    assert "spatial, 7 revolute joints" in out and "panda_link7     panda_joint7" in out
    assert out.count("CoP line through") + out.count("no zero-reaction CoP") + out.count("no CoP:") == 7
