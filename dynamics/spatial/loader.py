"""``kind: spatial`` robot sections: a YAML chain, or a URDF arm imported through Pinocchio.

YAML form (README.md, "Spatial robots")::

    robot:
      kind: spatial
      base: {mass: 500, inertia: [[...], [...], [...]], mount: {xyz: [...], rpy_deg: [...]},
             actuation: reaction_wheels}
      links:
        - {name: link1, axis: [0, 0, 1], mass: 4, cm: [...], inertia: [[...]...],
           next: {xyz: [...], rpy_deg: [...]}, joint_limits_deg: [-170, 170]}
        - ...                                   # the last link has ``tool:`` instead of ``next:``
        # optional on any link: contact: {from: [m], to: [m], radius: m}, the struck segment;
        # collision_radius: m (planner.collision's capsule); on the base: collision_box: {size, xyz}

URDF form::

    robot: {urdf: arm.urdf, base_link: ..., tip_link: ..., locked_joints: [...],
            base: {mass: 500, inertia: [[...]...], mount: {xyz: [...], rpy_deg: [...]}}}
"""

from __future__ import annotations

import math

from ..errors import ConfigError
from ..robot import _name_from, inertia_tensor_problem, link_list, robot_name
from ..schema import RANGES, Node
from .model import SPATIAL_BASE_ACTUATION, SpatialBase, SpatialLink, SpatialRobot


def inertia_tensor(node: Node) -> tuple:
    """A physical 3x3 inertia tensor about a CM, kg m^2 (symmetric, positive definite, triangle inequality)."""
    v = node.value
    if not (isinstance(v, list) and len(v) == 3 and all(isinstance(r, list) for r in v)):
        raise node.error("a 3x3 inertia tensor about the CM in kg m^2 (a list of 3 rows of 3 numbers)")
    bound = RANGES["inertia"].hi  # products of inertia may be negative or zero; entries are bounded
    rows = tuple(Node(r, node.source, f"{node.key}[{i}]").vector(3, unit="kg m^2", lo=-bound, hi=bound)
                 for i, r in enumerate(v))
    why = inertia_tensor_problem(rows)
    if why is not None:
        raise node.error(f"a physical inertia tensor about the CM in kg m^2: {why}")
    # Symmetrise within the tolerance inertia_tensor_problem accepted.
    return tuple(tuple(0.5 * (rows[i][j] + rows[j][i]) for j in range(3)) for i in range(3))


def unit_axis(node: Node) -> tuple:
    """A joint axis: any non-zero 3-vector, normalised to unit length."""
    a = node.vector(3, unit="(a direction, normalised)", lo=-1e6, hi=1e6)
    norm = math.sqrt(sum(x * x for x in a))
    if not norm > 1e-12:
        raise node.error("a non-zero joint axis (3 numbers, normalised on loading)")
    return tuple(x / norm for x in a)


def pose(node: Node | None) -> tuple:
    """``{xyz: [m], rpy_deg: [deg]}`` (or ``rpy`` in rad); identity when absent."""
    if node is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    node.mapping()
    xyz_n = node.optional("xyz")
    xyz = xyz_n.vector(3, "body_offset") if xyz_n else (0.0, 0.0, 0.0)
    deg, rad = node.optional("rpy_deg"), node.optional("rpy")
    if deg is not None and rad is not None:
        raise rad.error("either rpy (rad) or rpy_deg (deg), not both")
    if deg is not None:
        rpy = tuple(math.radians(x) for x in deg.vector(3, "angle"))
    elif rad is not None:
        rpy = rad.vector(3, unit="rad", lo=-2 * math.pi, hi=2 * math.pi)
    else:
        rpy = (0.0, 0.0, 0.0)
    node.done()
    return xyz, rpy


def _limits(node: Node) -> dict:
    out = {}
    lim = node.optional("joint_limits_deg")
    if lim is not None:
        lo, hi = lim.vector(2, "angle")
        if not lo < hi:
            raise lim.error("[min, max] in deg with min < max")
        out.update(q_min=math.radians(lo), q_max=math.radians(hi))
    tl = node.optional("torque_limit")
    if tl is not None:
        out["torque_limit"] = tl.number("torque", positive=True)
    rl = node.optional("rate_limit_deg")
    if rl is not None:
        out["rate_limit"] = math.radians(rl.number("rate", positive=True))
    return out


def _base_options(node: Node) -> dict:
    act = node.child("actuation", "free").string(SPATIAL_BASE_ACTUATION)
    for key, option in (("wheel_torque_limit", "reaction_wheels"), ("thrust_limit", "thrusters")):
        if act != option:
            node.reject(key, f"unless actuation is {option} (this base's actuation is {act})")
    out = {"actuation": act}
    wl = node.optional("wheel_torque_limit")
    if wl is not None:
        out["wheel_torque_limit"] = wl.number("torque", positive=True)
    tl = node.optional("thrust_limit")
    if tl is not None:
        out["thrust_limit"] = tl.number("force", positive=True)
    return out


def _mass_inertia(node: Node) -> tuple:
    mass = node.child("mass").number("mass")
    if not node.has("inertia"):
        raise _missing_inertia(node, "a CM without inertia (a point mass cannot carry the link's rotation)"
                               if node.has("cm") else "nothing (missing required key)")
    return mass, inertia_tensor(node.child("inertia"))


def _unique_names(items: list, links) -> None:
    """Link names and joint names label report rows: each must be unique."""
    for attr in ("name", "joint"):
        first: dict[str, int] = {}
        for i, link in enumerate(links):
            value = getattr(link, attr)
            if value in first:
                raise ConfigError(items[i].source, f"{items[i].key}.{attr}",
                                  f"a {attr} no other link has (links[{first[value]}] has {value!r} too)", value)
            first[value] = i


def _missing_inertia(node: Node, what: str):
    return ConfigError(node.source, f"{node.key}.inertia", "a 3x3 inertia tensor about the CM in kg m^2",
                       raw=f"expected a 3x3 inertia tensor about the CM in kg m^2, got {what}")


def _yaml_base(node: Node) -> SpatialBase:
    node.mapping()
    mass, inertia = _mass_inertia(node)
    xyz, rpy = pose(node.optional("mount"))
    opts = _base_options(node)
    opts.update(collision_box(node.optional("collision_box")))
    node.done()
    return SpatialBase(mass=mass, inertia=inertia, mount_xyz=xyz, mount_rpy=rpy, **opts)


def collision_box(node: Node | None) -> dict:
    """``collision_box: {size: [lx, ly, lz], xyz: [x, y, z]}``: the base's collision box (m)."""
    if node is None:
        return {}
    node.mapping()
    size_n = node.child("size")
    size = size_n.vector(3, "body_offset")
    if not all(x > 0 for x in size):
        raise size_n.error("three positive side lengths in m")
    xyz_n = node.optional("xyz")
    xyz = xyz_n.vector(3, "body_offset") if xyz_n else (0.0, 0.0, 0.0)
    node.done()
    return {"collision_box": tuple(size), "collision_box_xyz": tuple(xyz)}


def _yaml_link(node: Node, i: int, last: bool) -> SpatialLink:
    node.mapping()
    name = _name_from(node.child("name", f"link{i + 1}"))
    joint = _name_from(node.child("joint", f"joint{i + 1}"))
    axis = unit_axis(node.child("axis"))
    mass, inertia = _mass_inertia(node)
    cm = node.child("cm").vector(3, "body_offset")
    if last:
        if node.has("next"):
            raise node.child("next").error("no next joint on the last link (its tool frame is `tool`)")
        xyz, rpy = pose(node.child("tool"))
    else:
        if node.has("tool"):
            raise node.child("tool").error("a tool frame on the last link only (this link has `next`)")
        xyz, rpy = pose(node.child("next"))
    lim = _limits(node)
    lim.update(_contact(node.optional("contact")))
    cr = node.optional("collision_radius")
    if cr is not None:
        lim["collision_radius"] = cr.number("body_offset", nonneg=True)
    node.done()
    return SpatialLink(name=name, joint=joint, mass=mass, cm=cm, inertia=inertia, axis=axis,
                       next_xyz=xyz, next_rpy=rpy, **lim)


def _contact(node: Node | None) -> dict:
    """``contact: {from: [m], to: [m], radius: m}``: the struck part of the link, link frame."""
    if node is None:
        return {}
    node.mapping()
    a = node.child("from").vector(3, "body_offset")
    b_node = node.child("to")
    b = b_node.vector(3, "body_offset")
    if a == b:
        raise b_node.error("a segment end different from its start (from)")
    r_node = node.optional("radius")
    radius = r_node.number("body_offset", nonneg=True) if r_node else 0.0
    node.done()
    return {"contact": (a, b), "contact_radius": radius}


def spatial_robot_from_node(node: Node) -> SpatialRobot:
    """Build and validate a :class:`SpatialRobot` from a ``robot:`` mapping with ``kind: spatial``
    (or a ``urdf:`` key)."""
    node.mapping()
    kind = node.child("kind", "spatial")
    if kind.value != "spatial":
        raise kind.error("spatial (a robot with a urdf key is spatial)")
    if node.has("urdf"):
        from .urdf import robot_from_urdf_node  # noqa: PLC0415 - needs the optional Pinocchio

        return robot_from_urdf_node(node)
    name = robot_name(node)
    base = _yaml_base(node.child("base"))
    links_node, items = link_list(node)
    if not items:
        raise links_node.error("a list of at least one link")
    links = tuple(_yaml_link(ln, i, i == len(items) - 1) for i, ln in enumerate(items))
    _unique_names(items, links)
    node.done()
    return SpatialRobot(name=name, base=base, links=links, source=node.source)
