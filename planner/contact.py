"""Compliant contact with a free-floating target body (``impact: {type: contact, target: ...}``).

The target is a rigid planar body with a flat face whose outward normal is the -x axis of the
target frame, at ``depth`` from its CM. The robot's contact point meets the face; the normal
force follows the penetration delta (m) and its rate:

* ``spring_damper``: F_n = max(0, k delta + c delta_dot),
* ``hunt_crossley``: F_n = max(0, k delta^e (1 + c delta_dot))  (c in s/m),

frictionless, so it acts along the face normal: +F_n n on the robot point, -F_n n on the
target. :func:`contact_law` builds these expressions (CasADi SX) for the closed loop of
:mod:`planner.simulation`; the target's state (CM position, attitude and their rates) is
integrated with the robot's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from dynamics.kinematics import rot

from .blocks import renamed

CONTACT_LAWS = ("hunt_crossley", "spring_damper")
#: Size of the target's state in the closed loop: CM x, y (m), attitude (rad), their rates.
TARGET_STATES = 6
#: Names of the contact-law parameters of the closed loop (the ``p`` vector's parts).
PARAMETERS = ("t_mass", "t_inertia", "t_depth", "k", "c", "e", "hunt_crossley")


@dataclass(frozen=True)
class ContactTarget:
    """A free-floating target body met through a compliant contact (module docstring).

    Attributes
    ----------
    mass : float
        Target mass, kg.
    inertia : float
        Target inertia about its CM, kg m^2.
    position : tuple
        Target CM at t = 0 (inertial, m).
    angle : float
        Target attitude at t = 0, rad.
    velocity : tuple
        Target CM velocity at t = 0, m/s.
    rate : float
        Target angular rate at t = 0, rad/s.
    depth : float
        Distance from the target CM to its face, m.
    law : str
        ``hunt_crossley`` or ``spring_damper``.
    stiffness : float
        k, N/m (spring-damper) or N/m^e (Hunt-Crossley).
    damping : float
        c, N s/m (spring-damper) or s/m (Hunt-Crossley).
    exponent : float
        e of the Hunt-Crossley law (1.5 for Hertzian contact), dimensionless.
    """

    mass: float
    inertia: float
    position: tuple
    angle: float = 0.0
    velocity: tuple = (0.0, 0.0)
    rate: float = 0.0
    depth: float = 0.0
    law: str = "hunt_crossley"
    stiffness: float = 1e6
    damping: float = 0.2
    exponent: float = 1.5

    def initial_state(self) -> list[float]:
        """The target's part of the closed-loop state at t = 0 (:data:`TARGET_STATES` entries)."""
        return [self.position[0], self.position[1], self.angle, self.velocity[0], self.velocity[1], self.rate]

    def parameters(self) -> dict[str, float]:
        """Values of the closed loop's contact parameters (:data:`PARAMETERS`)."""
        return {"t_mass": self.mass, "t_inertia": self.inertia, "t_depth": self.depth, "k": self.stiffness,
                "c": self.damping, "e": self.exponent, "hunt_crossley": 1.0 if self.law == "hunt_crossley" else 0.0}

    def problems(self) -> list[tuple[str, str, object]]:
        """(key, expected, got) for each bad value (keys as in the problem file's ``impact.target``)."""
        out = []
        for attr, key in (("mass", "mass_kg"), ("inertia", "inertia_kgm2"), ("stiffness", "stiffness"),
                          ("exponent", "exponent")):
            if not getattr(self, attr) > 0:
                out.append((key, "a positive number", getattr(self, attr)))
        if not self.damping >= 0:
            out.append(("damping", "a non-negative number", self.damping))
        if self.law not in CONTACT_LAWS:
            out.append(("law", "one of " + ", ".join(CONTACT_LAWS), self.law))
        return out


@dataclass(frozen=True)
class ContactLaw:
    """The contact expressions of one closed loop (SX)."""

    force: object
    """Force on the robot's contact point, inertial [F_x, F_y], N."""
    target_dot: object
    """Time derivative of the target's state."""
    gap: object
    """Signed distance of the robot point from the face along its outward normal, m (< 0: penetrating)."""
    force_raw: object
    """The law's normal force before the max(0, .) clamp, N (turns negative where it would pull)."""
    separation_velocity: object
    """Rate of the gap, m/s (> 0: separating)."""


def contact_law(p: dict, q, v, target, r_p) -> ContactLaw:
    """The compliant contact of the module docstring between the robot point ``r_p`` (a function of
    q) and the target with state ``target`` (:data:`TARGET_STATES`); ``p`` maps each name of
    :data:`PARAMETERS` to its symbol."""
    c_t, th_t, vc_t, w_t = target[0:2], target[2], target[3:5], target[5]
    nrm = rot(th_t) @ ca.DM([-1.0, 0.0])
    face = c_t + rot(th_t) @ ca.vertcat(-p["t_depth"], 0)
    gap = ca.dot(nrm, r_p - face)
    gap_dot = ca.jtimes(gap, ca.vertcat(q, target[0:3]), ca.vertcat(v, target[3:6]))
    delta, delta_dot = -gap, -gap_dot
    raw_sd = p["k"] * delta + p["c"] * delta_dot
    raw_hc = p["k"] * ca.fmax(delta, 0) ** p["e"] * (1 + p["c"] * delta_dot)
    fn_raw = ca.if_else(p["hunt_crossley"] > 0.5, raw_hc, raw_sd)
    fn = ca.if_else(delta > 0, ca.fmax(fn_raw, 0), 0)
    F = fn * nrm
    F_t = -F
    alpha_t = ca.cross(ca.vertcat(r_p - c_t, 0), ca.vertcat(F_t, 0))[2] / p["t_inertia"]
    target_dot = ca.vertcat(vc_t, w_t, F_t / p["t_mass"], alpha_t)
    return ContactLaw(F, target_dot, gap, fn_raw, gap_dot)


#: Keys of ``impact.target`` in earlier versions.
RENAMED_TARGET = {"mass": "mass_kg", "inertia": "inertia_kgm2", "position": "position_m", "velocity": "velocity_m_s",
                  "rate_deg": "rate_deg_s", "depth": "depth_m"}


def target_from_node(node) -> ContactTarget:
    """The ``impact.target`` block: ``mass_kg``, ``inertia_kgm2``, ``position_m`` [x, y],
    ``angle_deg``, ``velocity_m_s`` [vx, vy], ``rate_deg_s``, ``depth_m``, ``law``, ``stiffness``,
    ``damping``, ``exponent`` (README "simulation:")."""
    node.mapping()
    renamed(node, RENAMED_TARGET)
    tgt = ContactTarget(
        mass=node.child("mass_kg").number("mass"),
        inertia=node.child("inertia_kgm2").number("inertia"),
        position=node.child("position_m").vector(2, "position"),
        angle=math.radians(node.child("angle_deg", 0.0).number("angle")),
        velocity=node.child("velocity_m_s", [0.0, 0.0]).vector(2, "velocity"),
        rate=math.radians(node.child("rate_deg_s", 0.0).number("rate")),
        depth=node.child("depth_m", 0.0).number("body_offset", nonneg=True),
        law=node.child("law", "hunt_crossley").string(CONTACT_LAWS),
        stiffness=node.child("stiffness", 1e6).number("gain", unit="N/m or N/m^e", positive=True),
        damping=node.child("damping", 0.2).number("gain", unit="N s/m or s/m"),
        exponent=node.child("exponent", 1.5).number("ratio", positive=True, hi=10.0))
    node.done()
    return tgt
