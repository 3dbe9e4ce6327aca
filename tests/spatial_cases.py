"""Random spatial chains and their independent Pinocchio twins, for the spatial dynamics tests.

The Pinocchio model is built directly from the dataclass numbers with Pinocchio's own
types (free-flyer root at the base frame, ``JointModelRevoluteUnaligned`` joints placed by
``pin.rpy.rpyToMatrix``), so it shares no code with :mod:`dynamics.spatial`. Pinocchio's
free-flyer q = [r, quaternion x y z w, joints] and body-axes v are the project's convention
(README), so configurations and velocities pass through unchanged.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from dynamics.spatial import SpatialBase, SpatialLink, SpatialRobot


def random_inertia(rng, scale):
    """A physical inertia tensor (triangle inequality) in a random orientation, all products non-zero."""
    a, b = rng.uniform(0.3, 1.0, 2) * scale
    c = rng.uniform(abs(a - b) + 0.05 * scale, a + b - 0.05 * scale) if a + b - 0.05 * scale > abs(a - b) + 0.05 * scale else a
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I = Q @ np.diag([a, b, c]) @ Q.T
    return tuple(tuple(float(x) for x in row) for row in 0.5 * (I + I.T))


def unit(rng):
    a = rng.normal(size=3)
    return tuple(float(x) for x in a / np.linalg.norm(a))


def random_robot(rng, n=None, actuation=None) -> SpatialRobot:
    """A random chain of 3-7 joints: random axes and placements, full inertia tensors, CM off every axis."""
    n = int(rng.integers(3, 8)) if n is None else n
    act = actuation or str(rng.choice(["free", "reaction_wheels", "thrusters"]))
    base = SpatialBase(mass=float(rng.uniform(50, 800)), inertia=random_inertia(rng, rng.uniform(10, 200)),
                       mount_xyz=tuple(rng.uniform(-1, 1, 3)), mount_rpy=tuple(rng.uniform(-math.pi, math.pi, 3)),
                       cm=tuple(rng.uniform(-0.2, 0.2, 3)), actuation=act)
    links = []
    for i in range(n):
        cm = rng.uniform(0.05, 0.5, 3) * rng.choice([-1, 1], 3)
        links.append(SpatialLink(name=f"link{i + 1}", joint=f"joint{i + 1}", mass=float(rng.uniform(0.5, 30)),
                                 cm=tuple(float(x) for x in cm), inertia=random_inertia(rng, rng.uniform(0.01, 2)),
                                 axis=unit(rng), next_xyz=tuple(rng.uniform(-0.8, 0.8, 3)),
                                 next_rpy=tuple(rng.uniform(-math.pi, math.pi, 3))))
    return SpatialRobot(name="random", base=base, links=tuple(links))


def pin_model(robot: SpatialRobot) -> pin.Model:
    """Pinocchio twin of ``robot`` (zero gravity)."""
    m = pin.Model()
    m.gravity = pin.Motion.Zero()
    b = robot.base
    j = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    m.appendBodyToJoint(j, pin.Inertia(b.mass, np.array(b.cm), np.array(b.inertia)), pin.SE3.Identity())
    place = pin.SE3(pin.rpy.rpyToMatrix(np.array(b.mount_rpy)), np.array(b.mount_xyz))
    for l in robot.links:
        j = m.addJoint(j, pin.JointModelRevoluteUnaligned(np.array(l.axis)), place, l.joint)
        m.appendBodyToJoint(j, pin.Inertia(l.mass, np.array(l.cm), np.array(l.inertia)), pin.SE3.Identity())
        place = pin.SE3(pin.rpy.rpyToMatrix(np.array(l.next_rpy)), np.array(l.next_xyz))
    return m


class PinContact:
    """Pinocchio's view of a point contact on body k (link k, 1-based) at ``p`` (its frame), state q.

    Attributes: ``model``, ``data``, ``J`` (3 x nv world-aligned point Jacobian), ``C`` (the point,
    world), ``M`` (CRBA, symmetrised); :meth:`reactions` runs RNEA with the contact force ``P``.
    """

    def __init__(self, robot: SpatialRobot, q, k: int, p):
        self.model, self.k = pin_model(robot), k
        fid = self.model.addFrame(pin.Frame("C", k + 1, 0, pin.SE3(np.eye(3), np.asarray(p, float)),
                                            pin.FrameType.OP_FRAME))
        self.data = self.model.createData()
        self.q = np.asarray(q, float)
        pin.computeJointJacobians(self.model, self.data, self.q)
        pin.updateFramePlacements(self.model, self.data)
        self.J = pin.getFrameJacobian(self.model, self.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        self.C = self.data.oMf[fid].translation.copy()
        M = pin.crba(self.model, self.data, self.q)
        self.M = np.triu(M) + np.triu(M, 1).T

    def reactions(self, dv, P) -> np.ndarray:
        """Joint torques of RNEA(q, 0, dv) with the contact force P (world) applied at C; ``data.f``
        then holds every joint's wrench (local frames)."""
        model, data = self.model, self.data
        oMi = data.oMi[self.k + 1]
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[self.k + 1] = pin.Force(oMi.rotation.T @ P, oMi.rotation.T @ np.cross(self.C - oMi.translation, P))
        return pin.rnea(model, data, self.q, np.zeros(model.nv), np.asarray(dv, float), fext).copy()


def random_state(rng, robot: SpatialRobot):
    """q (unit quaternion), v, vdot of moderate size."""
    quat = rng.normal(size=4)
    q = np.r_[rng.uniform(-2, 2, 3), quat / np.linalg.norm(quat), rng.uniform(-math.pi, math.pi, robot.n)]
    return q, rng.normal(size=robot.nv), rng.normal(size=robot.nv)
