"""The spatial simulation a problem file describes: its ``state:``, ``impact:`` and
``simulation:`` blocks read into a :class:`planner.spatial_simulation.SpatialScenario`
(README "Spatial simulation"; the 3-D twin of :mod:`planner.scenario`)."""

from __future__ import annotations

import math

import numpy as np

from dynamics.errors import ConfigError
from dynamics.spatial.cop import link_cop

from .blocks import RENAMED_STEP, read_impact, read_state, renamed
from .spatial_simulation import (
    CONTACT_LAWS,
    METHODS,
    TARGET_SHAPES,
    SpatialPulse,
    SpatialScenario,
    SpatialTarget,
    validate,
)

PULSE_KEYS = ("link", "point", "direction", "direction_axes", "impulse_Ns", "force_N", "duration_s", "shape",
              "start_s", "frame")
CONTACT_KEYS = ("link", "point")


def _point(spec, robot, k: int, node):
    """The struck point in link k's frame from the impact block's ``point``."""
    link = robot.links[k - 1]
    a, b = (np.asarray(x, float) for x in link.contact_segment)
    if spec is None or spec.kind == "tip":
        return tuple(map(float, b))
    if spec.kind == "cop":
        cop = link_cop(link)
        if cop.rho == 0.0:
            raise node.error(f"tip, a distance or [x, y, z]: link {k} ({link.name}) has no CoP (its CM lies on its "
                             "joint axis)", "cop", key=f"{node.key}.point")
        return tuple(map(float, cop.point))
    if spec.kind == "best":
        raise node.error("tip, cop, a distance along the contact segment (m) or [x, y, z] in the link frame (best "
                         "is for preimpact analyze)", "best", key=f"{node.key}.point")
    if spec.kind == "along":
        L = float(np.linalg.norm(b - a))
        s = spec.value[0]
        if not 0.0 <= s <= L:
            raise node.error(f"a distance along link {k}'s contact segment in [0, {L:g}] m", s, key=f"{node.key}.point")
        return tuple(map(float, a + (b - a) * (s / L if L > 0 else 0.0)))
    return tuple(map(float, spec.value))


def _rpy_quaternion(rpy) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def _target(node, src):
    """The ``simulation.target`` section as a :class:`SpatialTarget`."""
    node.mapping()
    mass = node.child("mass_kg").number("mass")
    In = node.child("inertia_kgm2")
    if isinstance(In.value, list) and In.value and all(isinstance(r, list) for r in In.value):
        rows = [r.vector(3, "inertia", lo=-1e10) for r in In.items()]
        if len(rows) != 3:
            raise In.error("[Ixx, Iyy, Izz] or a 3 x 3 tensor in kg m^2")
        inertia = tuple(tuple(r) for r in rows)
    else:
        d = In.vector(3, "inertia")
        inertia = ((d[0], 0.0, 0.0), (0.0, d[1], 0.0), (0.0, 0.0, d[2]))
    I = np.asarray(inertia)
    if not np.allclose(I, I.T) or np.linalg.eigvalsh(0.5 * (I + I.T)).min() <= 0:
        raise In.error("a symmetric positive definite inertia tensor (kg m^2)")
    pos = node.child("position_m").vector(3, "position")
    rpy, quat = node.optional("rpy_deg"), node.optional("quaternion_xyzw")
    if rpy is not None and quat is not None:
        raise quat.error("either rpy_deg or quaternion_xyzw, not both")
    if quat is not None:
        qv = np.asarray(quat.vector(4, unit="(unitless)", lo=-1.0, hi=1.0))
        if abs(np.linalg.norm(qv) - 1) > 1e-6:
            raise quat.error("a unit quaternion [x, y, z, w]")
        qv = qv / np.linalg.norm(qv)
    else:
        qv = _rpy_quaternion([math.radians(x) for x in (rpy.vector(3, "angle") if rpy else (0, 0, 0))])
    vel = node.child("velocity_m_s", [0.0, 0.0, 0.0]).vector(3, "velocity")
    w = [math.radians(x) for x in node.child("angular_velocity_deg_s", [0.0, 0.0, 0.0]).vector(3, "rate")]
    shape = node.child("shape", "sphere").string(TARGET_SHAPES)
    if shape == "sphere":
        node.reject("size_m", "for a sphere target (radius_m)")
        radius, half = node.child("radius_m").number("length"), (0.1, 0.1, 0.1)
    else:
        node.reject("radius_m", "for a box target (size_m)")
        size = node.child("size_m").vector(3, "length")
        radius, half = 0.1, tuple(0.5 * x for x in size)
    law = node.child("law", "hunt_crossley").string(CONTACT_LAWS)
    tg = SpatialTarget(
        mass=mass, inertia=inertia, position=pos, quaternion=tuple(map(float, qv)), velocity=vel,
        angular_velocity=tuple(w), shape=shape, radius=radius, half_extents=half, law=law,
        stiffness=node.child("stiffness", 1e6).number("gain", unit="N/m^e or N/m", positive=True),
        damping=node.child("damping", 0.2).number("gain", unit="s/m or N s/m"),
        exponent=node.child("exponent", 1.5).number("ratio", positive=True, hi=10.0),
        friction=node.child("friction", 0.0).number("ratio", lo=0.0, hi=10.0),
        slip_velocity=node.child("slip_velocity_m_s", 1e-3).number("velocity", positive=True))
    node.done()
    return tg


def scenario_from_problem(pf) -> SpatialScenario:
    """The spatial run a problem file describes (``state:``, ``impact:``, ``simulation:``)."""
    robot, src = pf.robot, str(pf.path)
    sim = pf.section("simulation")
    if sim is None:
        raise ConfigError(src, "simulation", "a simulation section (t_end_s, ...)",
                          raw="expected a simulation section (t_end_s, ...), got nothing (missing required section)")
    sim.mapping()
    renamed(sim, RENAMED_STEP)
    renamed(sim, {"t_end": "t_end_s", "q_deg": "state.q_deg"})
    kind = sim.child("type", "pulse").string(("pulse", "contact"))
    state_node = pf.section("state")
    state = read_state(state_node, robot)
    imp = pf.section("impact")
    if kind == "pulse":
        sim.reject("target", "for simulation type pulse (a prescribed force; the target is for type contact)")
        blk = read_impact(imp, robot, require=("impulse_Ns", "duration_s"), allow=PULSE_KEYS)
        imp.reject("contact_radius_m", "for a pulse (the contact sphere is for type contact)")
    else:
        blk = read_impact(imp, robot, allow=CONTACT_KEYS)
    k = (blk.link if blk.link is not None else robot.n - 1) + 1
    point = _point(blk.point, robot, k, imp)
    t_end = sim.child("t_end_s").number("time", positive=True)
    step_node = sim.optional("output_step_s")
    step = step_node.number("time", positive=True) if step_node else 1e-3
    common = dict(q0=state.q, v0=state.v, t_end=t_end, output_step=step,
                  saturate=sim.child("saturate", True).boolean(),
                  rtol=sim.child("rtol", 1e-9).number("tolerance", positive=True),
                  atol=sim.child("atol", 1e-10).number("tolerance", positive=True),
                  method=sim.child("method", "auto").string(METHODS), source=src)
    if kind == "pulse":
        d = blk.duration
        shape = blk.shape or "rect"
        force = blk.force if blk.force is not None else blk.impulse / (d * (2 / math.pi if shape == "half_sine" else 1))
        if blk.direction is None:
            raise imp.error("direction: [dx, dy, dz] (the force on the robot)", key=f"{imp.key}.direction")
        pulse = SpatialPulse(link=k, point=point, force=float(force), duration=d, direction=blk.direction,
                             direction_axes=blk.direction_axes, start=blk.start or 0.0, shape=shape,
                             frame=blk.frame or "space")
        if pulse.end > t_end + 1e-12:
            raise imp.error(f"a pulse that ends by simulation.t_end_s = {t_end:g} s (start_s + duration_s)",
                            pulse.end, key=f"{imp.key}.duration_s")
        sc = SpatialScenario(impact=pulse, **common)
    else:
        rc = imp.optional("contact_radius_m")
        radius = rc.number("body_offset", nonneg=True) if rc is not None else float(robot.links[k - 1].contact_radius)
        tg = _target(sim.child("target"), src)
        sc = SpatialScenario(impact=tg, contact_link=k, contact_point=point, contact_radius=radius, **common)
    imp.done()
    if state_node is not None:
        state_node.done()
    sim.done()
    validate(robot, sc)
    return sc


def describe(robot, sc: SpatialScenario) -> str:
    imp = sc.impact
    pt = "(" + ", ".join(f"{x:.4g}" for x in sc.point_local) + ") m"
    name = robot.links[sc.link - 1].name
    if sc.is_pulse:
        d = "(" + ", ".join(f"{x:.3g}" for x in imp.direction) + ")"
        return (f"{imp.shape} pulse {imp.force:g} N for {imp.duration:g} s at t = {imp.start:g} s on {name} at {pt} "
                f"(link frame), direction {d} ({imp.direction_axes} axes, {imp.frame}-fixed)")
    return (f"compliant contact ({imp.law}{', friction %g' % imp.friction if imp.friction else ''}) of {name} at "
            f"{pt} (radius {sc.contact_radius:g} m) with a {imp.mass:g} kg {imp.shape} target")
