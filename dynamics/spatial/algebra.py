"""Spatial vector algebra on CasADi expressions, [linear; angular] ordering (as Pinocchio).

A pose ``(R, p)`` places a child frame in a parent frame: x_parent = R x_child + p.
Motions (twists) and forces (wrenches) are 6-vectors; a motion's linear part is
the velocity of the point at the frame origin, a force's angular part the moment
about the frame origin. Everything here is written out component by component
so that the SX graphs stay short (no 6x6 matrices in the recursions).
"""

from __future__ import annotations

import casadi as ca


def skew(a):
    """3x3 matrix [a]x with [a]x b = a x b."""
    return ca.vertcat(ca.horzcat(0, -a[2], a[1]), ca.horzcat(a[2], 0, -a[0]), ca.horzcat(-a[1], a[0], 0))


def vec3(xs):
    """A 3-vector from numbers or symbols (vertcat, never DM, so parameters stay symbolic)."""
    return ca.vertcat(*xs)


def mat3(rows):
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


def rpy_matrix(rpy):
    """R = Rz(yaw) Ry(pitch) Rx(roll), the URDF convention."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = ca.cos(r), ca.sin(r), ca.cos(p), ca.sin(p), ca.cos(y), ca.sin(y)
    return mat3([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                 [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                 [-sp, cp * sr, cp * cr]])


def axis_angle(a, c, s):
    """Rotation by the angle with cosine c and sine s about the unit axis a (Rodrigues)."""
    K = skew(a)
    return ca.SX.eye(3) + s * K + (1 - c) * (K @ K)


def quat_matrix(quat):
    """Rotation of the quaternion [x, y, z, w]; homogeneous form, exact for a unit quaternion
    and still a rotation (of the normalised quaternion) for any non-zero one."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    n = 2 / (x * x + y * y + z * z + w * w)
    return mat3([[1 - n * (y * y + z * z), n * (x * y - z * w), n * (x * z + y * w)],
                 [n * (x * y + z * w), 1 - n * (x * x + z * z), n * (y * z - x * w)],
                 [n * (x * z - y * w), n * (y * z + x * w), 1 - n * (x * x + y * y)]])


def compose(a, b):
    """Pose a * b."""
    Ra, pa = a
    Rb, pb = b
    return Ra @ Rb, pa + Ra @ pb


# ----------------------------------------------------------------- motions and forces
def motion_inv(pose, m):
    """Child coordinates of the parent-frame motion m (child frame at ``pose`` in the parent)."""
    R, p = pose
    lin, ang = m[0:3], m[3:6]
    return ca.vertcat(R.T @ (lin + ca.cross(ang, p)), R.T @ ang)


def force_act(pose, f):
    """Parent coordinates of the child-frame force f (moment moved to the parent origin)."""
    R, p = pose
    fl = R @ f[0:3]
    return ca.vertcat(fl, R @ f[3:6] + ca.cross(p, fl))


def motion_cross(v, m):
    """v x m for motions."""
    vl, w = v[0:3], v[3:6]
    return ca.vertcat(ca.cross(w, m[0:3]) + ca.cross(vl, m[3:6]), ca.cross(w, m[3:6]))


def force_cross(v, f):
    """v x* f for a motion v and a force f."""
    vl, w = v[0:3], v[3:6]
    return ca.vertcat(ca.cross(w, f[0:3]), ca.cross(w, f[3:6]) + ca.cross(vl, f[0:3]))


class Inertia:
    """Spatial inertia of a body: mass m, CM c and inertia Ic about the CM, all in the body frame."""

    def __init__(self, mass, cm, inertia_cm):
        self.m = mass
        self.c = cm
        self.Ic = inertia_cm

    def apply(self, v):
        """The momentum I v of the motion v (body frame)."""
        lin = self.m * (v[0:3] - ca.cross(self.c, v[3:6]))
        return ca.vertcat(lin, self.Ic @ v[3:6] + ca.cross(self.c, lin))

    def matrix(self):
        """The 6x6 matrix of :meth:`apply`."""
        C = skew(self.c)
        m = self.m
        return ca.vertcat(ca.horzcat(m * ca.SX.eye(3), -m * C), ca.horzcat(m * C, self.Ic - m * (C @ C)))

