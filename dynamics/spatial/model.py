"""Spatial robot descriptions: a 6-DOF free-floating base carrying a chain of revolute joints.

Frames (README.md, "Spatial robots"): body 0 is the base, with its frame at the
reference point the base section describes (the base CM for a YAML robot, the
satellite's CM for a URDF arm mounted on a ``base:`` section); body i is link i,
with its frame at joint i: the joint's placement in the parent's frame, then the
rotation q_i about the unit ``axis`` (link-frame components). Every quantity of a
link (CM, inertia, axis, next placement) is in that frame. ``next`` places the
frame of joint i+1 in link i's frame; on the last link it is the tool frame.

The dataclasses are frozen; the numbers the dynamics use are the robot
parameter vector (:meth:`SpatialRobot.parameter_values`), which the parametric
Functions of :mod:`dynamics.spatial.multibody` take as their ``theta`` input,
the same vocabulary as the planar :class:`dynamics.robot.Robot`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass

from ..naming import Actuator, Named

SPATIAL_BASE_ACTUATION = ("free", "reaction_wheels", "thrusters")

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

#: Parameter vector layout (:meth:`SpatialRobot.parameter_values`): the base's fields, then each link's.
INERTIA_PARAMETERS = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
BASE_PARAMETERS = ("mass", "cm_x", "cm_y", "cm_z") + INERTIA_PARAMETERS + (
    "mount_x", "mount_y", "mount_z", "mount_roll", "mount_pitch", "mount_yaw")
LINK_PARAMETERS = ("mass", "cm_x", "cm_y", "cm_z") + INERTIA_PARAMETERS + (
    "axis_x", "axis_y", "axis_z", "next_x", "next_y", "next_z", "next_roll", "next_pitch", "next_yaw")


def _inertia_entries(I: Mat3) -> list:
    return [I[0][0], I[1][1], I[2][2], I[0][1], I[0][2], I[1][2]]


def _inertia_from(e) -> Mat3:
    xx, yy, zz, xy, xz, yz = e
    return ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))


@dataclass(frozen=True)
class SpatialBase:
    """The satellite base (body 0), 6-DOF free-floating."""

    mass: float
    """Mass, kg."""
    inertia: Mat3
    """Inertia tensor about the base CM, base axes, kg m^2."""
    mount_xyz: Vec3
    """Position of joint 1's frame in the base frame, m."""
    mount_rpy: Vec3 = (0.0, 0.0, 0.0)
    """Orientation of joint 1's frame in the base frame, roll-pitch-yaw (R = Rz Ry Rx), rad."""
    cm: Vec3 = (0.0, 0.0, 0.0)
    """Base CM in the base frame, m (zero for a YAML robot: the base frame sits at its CM; a
    URDF base link lumped onto a satellite moves it)."""
    actuation: str = "free"
    """``free``, ``reaction_wheels`` (3-axis torque, base axes) or ``thrusters`` (force and torque, base axes)."""
    wheel_torque_limit: float = math.inf
    """Reaction-wheel torque limit per axis, N m."""
    thrust_limit: float = math.inf
    """Thruster force limit per axis, N."""
    collision_box: tuple | None = None
    """Full side lengths of the base's collision box, base axes, m (None: no base collision shape)."""
    collision_box_xyz: Vec3 = (0.0, 0.0, 0.0)
    """Centre of the collision box in the base frame, m."""


@dataclass(frozen=True)
class SpatialLink:
    """One revolute link of a spatial chain, in its joint frame."""

    name: str
    """Label used in reports (the URDF link name for an imported arm)."""
    joint: str
    """Name of its (inboard) joint."""
    mass: float
    """Mass, kg."""
    cm: Vec3
    """CM position in the link frame, m."""
    inertia: Mat3
    """Inertia tensor about the CM, link axes, kg m^2."""
    axis: Vec3
    """Unit joint axis in the link (joint) frame."""
    next_xyz: Vec3
    """Position of the next joint's frame (the tool frame on the last link) in this link's frame, m."""
    next_rpy: Vec3 = (0.0, 0.0, 0.0)
    """Orientation of that frame, roll-pitch-yaw (R = Rz Ry Rx), rad."""
    q_min: float = -math.pi
    """Lower joint limit, rad (``-inf`` for a continuous joint)."""
    q_max: float = math.pi
    """Upper joint limit, rad."""
    torque_limit: float = math.inf
    """Joint motor torque limit, N m."""
    rate_limit: float = math.inf
    """Joint rate limit, rad/s."""
    contact: tuple | None = None
    """Contact segment (start, end) in the link frame, m: where the link may be struck. None: from
    the joint origin to the next joint's origin (the tool point on the last link)."""
    contact_radius: float = 0.0
    """Radius of the contact capsule around that segment, m (0: a line)."""
    collision_radius: float = 0.0
    """Radius of the link's collision capsule around the segment joint -> next joint (tool point on
    the last link), m (planner.collision; 0: a line)."""

    @property
    def contact_segment(self) -> tuple:
        """(start, end) of the contact segment, link frame, m (the default filled in)."""
        return self.contact if self.contact is not None else ((0.0, 0.0, 0.0), tuple(self.next_xyz))


@dataclass(frozen=True)
class SpatialRobot(Named):
    """A free-floating spatial robot: a 6-DOF base and a serial chain of revolute links.

    q = [r_b (3), quaternion x, y, z, w (4), q_1..q_n] and v = [v_b (3), omega_b (3), dq_1..dq_n]
    (nq = 7 + n, nv = 6 + n): r_b is the base frame origin in the inertial frame, v_b its velocity
    and omega_b the base angular velocity, both in BASE axes (Pinocchio's free-flyer convention).
    """

    name: str
    """Label used in reports."""
    base: SpatialBase
    """The base (body 0)."""
    links: tuple[SpatialLink, ...]
    """Links 1..n, from the base outwards."""
    source: str = "<dict>"
    """File the description was read from."""
    kind: str = "spatial"
    """Always ``spatial`` (a planar robot is a :class:`dynamics.robot.Robot`)."""

    _PARAMETERS_BASE = BASE_PARAMETERS
    _PARAMETERS_LINK = LINK_PARAMETERS

    @property
    def nq(self) -> int:
        """Configuration size: 7 + n (position, unit quaternion, joint angles)."""
        return 7 + self.n

    @property
    def nv(self) -> int:
        """Velocity size: 6 + n."""
        return 6 + self.n

    # ------------------------------------------------------------ names (dynamics.naming)
    def _joint_name(self, i: int) -> str:
        return self.links[i].joint

    def _base_q(self) -> tuple[tuple[str, str], ...]:
        return (("base_x", "m"), ("base_y", "m"), ("base_z", "m"),
                ("base_qx", ""), ("base_qy", ""), ("base_qz", ""), ("base_qw", ""))

    def _base_v(self) -> tuple[tuple[str, str], ...]:
        return (("base_vx", "m_s"), ("base_vy", "m_s"), ("base_vz", "m_s"),
                ("base_wx", "rad_s"), ("base_wy", "rad_s"), ("base_wz", "rad_s"))

    def _base_actuators(self) -> tuple[Actuator, ...]:
        b = self.base
        wheels = tuple(Actuator(f"wheel_{c}", 3 + k, "Nm", float(b.wheel_torque_limit)) for k, c in enumerate("xyz"))
        if b.actuation == "reaction_wheels":
            return wheels
        if b.actuation == "thrusters":
            return (tuple(Actuator(f"thrust_{c}", k, "N", float(b.thrust_limit)) for k, c in enumerate("xyz"))
                    + tuple(Actuator(f"thrust_torque_{c}", 3 + k, "Nm", float(b.wheel_torque_limit))
                            for k, c in enumerate("xyz")))
        return ()

    # ------------------------------------------------------------ parameter vector
    def parameter_values(self) -> tuple[float, ...]:
        """Every number the dynamics use, in :meth:`parameter_names` order."""
        b = self.base
        out = [b.mass, *b.cm, *_inertia_entries(b.inertia), *b.mount_xyz, *b.mount_rpy]
        for l in self.links:
            out += [l.mass, *l.cm, *_inertia_entries(l.inertia), *l.axis, *l.next_xyz, *l.next_rpy]
        return tuple(float(x) for x in out)

    def with_parameters(self, theta) -> "SpatialRobot":
        """The same structure with its numbers taken from ``theta`` (numbers, or a CasADi symbol
        vector: expressions built on the result are then functions of those symbols)."""
        size = theta.numel() if hasattr(theta, "numel") else len(theta)
        if size != self.parameter_count:
            raise ValueError(f"robot parameter vector must have {self.parameter_count} entries, got {size}")
        t = [theta[i] for i in range(self.parameter_count)]
        base = dataclasses.replace(self.base, mass=t[0], cm=tuple(t[1:4]), inertia=_inertia_from(t[4:10]),
                                   mount_xyz=tuple(t[10:13]), mount_rpy=tuple(t[13:16]))
        links, k = [], len(BASE_PARAMETERS)
        for l in self.links:
            s = t[k:k + len(LINK_PARAMETERS)]
            links.append(dataclasses.replace(l, mass=s[0], cm=tuple(s[1:4]), inertia=_inertia_from(s[4:10]),
                                             axis=tuple(s[10:13]), next_xyz=tuple(s[13:16]), next_rpy=tuple(s[16:19])))
            k += len(LINK_PARAMETERS)
        return dataclasses.replace(self, base=base, links=tuple(links))

    def fingerprint(self) -> str:
        """Short hash of every physical parameter (not the names or the file)."""
        return hashlib.sha256(repr((self.structure_key(), self.parameter_values(),
                                    [(l.q_min, l.q_max, l.torque_limit, l.rate_limit, l.contact, l.contact_radius)
                                     for l in self.links],
                                    (self.base.wheel_torque_limit, self.base.thrust_limit))).encode()).hexdigest()[:16]

    def summary(self) -> str:
        """Human-readable table: masses, CMs, principal inertias and axes of the base and every link."""
        import numpy as np  # noqa: PLC0415

        def principal(I):
            return ", ".join(f"{m:.4g}" for m in np.linalg.eigvalsh(np.asarray(I, float)))

        def vec(v, fmt=".4g"):
            return "(" + ", ".join(f"{x:{fmt}}" for x in v) + ")"

        b = self.base
        lines = [f"robot {self.name!r} (spatial, {self.n} revolute joints on a free-floating base, "
                 f"base actuation: {b.actuation})",
                 f"  base: mass {b.mass:g} kg, CM {vec(b.cm)} m, principal inertias ({principal(b.inertia)}) kg m^2, "
                 f"joint 1 at {vec(b.mount_xyz)} m, rpy {vec(np.degrees(b.mount_rpy), '.4g')} deg",
                 f"  {'link':<16}{'joint':<16}{'mass kg':>9}  {'CM (link frame) m':<30}{'principal I kg m2':<30}axis"]
        for l in self.links:
            lines.append(f"  {l.name:<16}{l.joint:<16}{l.mass:>9.4g}  {vec(l.cm):<30}{'(' + principal(l.inertia) + ')':<30}"
                         f"{vec(l.axis, '.3g')}")
        from .cop import cop_summary  # noqa: PLC0415

        lines.append("  CoP of each link about its own joint axis (link frame):")
        lines += [f"  {l.name:<16}{cop_summary(l)}" for l in self.links]
        lines.append(f"  total mass {self.total_mass:g} kg")
        return "\n".join(lines)


def from_planar(robot) -> SpatialRobot:
    """The spatial twin of a planar :class:`dynamics.robot.Robot`: every axis along z, the chain in
    the z = 0 plane, link i's x axis along the link (the planar frames), inertias diag(I, I, I)
    (only I_zz enters planar motion; the others keep the tensor physical). Base actuation
    ``reaction_wheel`` becomes ``reaction_wheels`` and ``thrusters`` stays ``thrusters``."""
    b = robot.base
    act = {"free": "free", "reaction_wheel": "reaction_wheels", "thrusters": "thrusters"}[b.actuation]

    def diag(I):
        return ((I, 0.0, 0.0), (0.0, I, 0.0), (0.0, 0.0, I))

    base = SpatialBase(mass=b.mass, inertia=diag(b.inertia), mount_xyz=(b.mount[0], b.mount[1], 0.0), actuation=act)
    links = tuple(SpatialLink(name=l.name, joint=f"joint{i + 1}", mass=l.mass, cm=(l.cm, l.cm_offset, 0.0),
                              inertia=diag(l.inertia), axis=(0.0, 0.0, 1.0), next_xyz=(l.joint_distance, 0.0, 0.0),
                              q_min=l.q_min, q_max=l.q_max, torque_limit=l.torque_limit, rate_limit=l.rate_limit)
                  for i, l in enumerate(robot.links))
    return SpatialRobot(name=robot.name, base=base, links=links, source=robot.source)
