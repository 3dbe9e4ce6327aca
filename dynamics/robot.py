"""Robot descriptions: frozen dataclasses, validated once when loaded.

A robot is a base (body 0) carrying a serial chain of revolute links
(bodies 1..n). Only planar robots are built today; the ``kind`` field and the
per-link ``axis`` slot are where spatial robots (6-DOF base, arbitrary joint
axes, 3x3 inertias) will come in.

Conventions (also in README.md): every link's axis is its local x; the link's
own (inboard) joint is its frame origin; ``cm`` and ``cm_offset`` place the CM
along and across that axis; ``joint_distance`` places the next joint on the
axis; ``length`` is the physical extent used for contact, measured from the
joint along the axis.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from .errors import ConfigError, excerpt
from .naming import Actuator, Named
from .schema import RANGES, Node, load_yaml

BASE_ACTUATION = ("free", "reaction_wheel", "thrusters")

#: The numeric fields of the base and of every link that the dynamics use: the robot parameter
#: vector (:meth:`Robot.parameter_values`) lists them in this order, base first, then link by link.
BASE_PARAMETERS = ("mass", "inertia", "mount_x", "mount_y")
LINK_PARAMETERS = ("mass", "inertia", "cm", "cm_offset", "joint_distance", "length")


def _numbers(*xs) -> bool:
    return all(isinstance(x, (int, float)) for x in xs)


def _hypot(a, b):
    """hypot for numbers (math) and CasADi symbols alike (a robot built on parameter symbols)."""
    if _numbers(a, b):
        return math.hypot(a, b)
    import casadi as ca  # noqa: PLC0415 - only symbolic robots need it

    return ca.sqrt(a * a + b * b)


def _atan2(y, x):
    if _numbers(y, x):
        return math.atan2(y, x)
    import casadi as ca  # noqa: PLC0415

    return ca.atan2(y, x)


@dataclass(frozen=True)
class Base:
    """The satellite base (body 0)."""

    mass: float
    """Mass, kg."""
    inertia: float
    """Inertia about the base CM (about z for a planar robot), kg m^2."""
    mount: tuple[float, float]
    """Joint-1 position in the base frame, measured from the base CM, m."""
    actuation: str = "free"
    """``free`` (no base actuation), ``reaction_wheel`` (attitude torque only) or
    ``thrusters`` (force and torque on every base DOF)."""
    wheel_torque_limit: float = math.inf
    """Reaction-wheel torque limit, N m (``inf`` when not limited)."""
    thrust_limit: float = math.inf
    """Thruster force limit per axis, N."""


@dataclass(frozen=True)
class Link:
    """One revolute link of the serial chain."""

    name: str
    """Label used in reports."""
    mass: float
    """Mass, kg."""
    inertia: float
    """Inertia about the link CM (about z for a planar robot), kg m^2."""
    cm: float
    """Distance of the CM from the link's own joint along the link axis, m."""
    joint_distance: float
    """Distance from the link's joint to the next joint (or to the tool point of the last link) along the axis, m."""
    length: float
    """Physical length of the link from its joint along the axis, used for contact, m."""
    cm_offset: float = 0.0
    """Lateral offset of the CM from the link axis (along local y), m."""
    q_min: float = -math.pi
    """Lower joint limit, rad."""
    q_max: float = math.pi
    """Upper joint limit, rad."""
    torque_limit: float = math.inf
    """Joint motor torque limit, N m."""
    rate_limit: float = math.inf
    """Joint rate limit, rad/s."""

    # The derived quantities below work on numbers and on CasADi symbols (Robot.with_parameters).
    @property
    def rho(self) -> float:
        """Distance from the joint to the CM, m (the CoP lies on this line)."""
        return _hypot(self.cm, self.cm_offset)

    @property
    def cm_angle(self) -> float:
        """Angle of the joint-to-CM line from the link axis, rad."""
        return _atan2(self.cm_offset, self.cm)

    @property
    def l_cop(self) -> float:
        """Distance of the CoP from the joint along the joint-to-CM line, m (eq. 12)."""
        return self.rho + self.inertia / (self.mass * self.rho)

    @property
    def c_md(self) -> float:
        """Coefficient of Mass Distribution I_c / I_o (eq. 41)."""
        return self.inertia / (self.inertia + self.mass * self.rho**2)


@dataclass(frozen=True)
class Robot(Named):
    """A free-floating robot: a base and a serial chain of links."""

    name: str
    """Label used in reports."""
    base: Base
    """The base (body 0)."""
    links: tuple[Link, ...]
    """Links 1..n, from the base outwards."""
    kind: str = "planar"
    """``planar``; ``spatial`` is reserved."""
    source: str = "<dict>"
    """File the description was read from."""

    _PARAMETERS_BASE = BASE_PARAMETERS
    _PARAMETERS_LINK = LINK_PARAMETERS

    @property
    def nq(self) -> int:
        """Number of generalized coordinates (3 + n for a planar robot)."""
        return 3 + self.n

    @property
    def nv(self) -> int:
        return self.nq

    # ------------------------------------------------------------ names (dynamics.naming)
    def _joint_name(self, i: int) -> str:
        return f"joint{i + 1}"

    def _base_q(self) -> tuple[tuple[str, str], ...]:
        return (("base_x", "m"), ("base_y", "m"), ("base_theta", "rad"))

    def _base_v(self) -> tuple[tuple[str, str], ...]:
        return (("base_x", "m_s"), ("base_y", "m_s"), ("base_theta", "rad_s"))

    def _base_actuators(self) -> tuple[Actuator, ...]:
        b = self.base
        if b.actuation == "reaction_wheel":
            return (Actuator("wheel", 2, "Nm", float(b.wheel_torque_limit)),)
        if b.actuation == "thrusters":
            return (Actuator("thrust_x", 0, "N", float(b.thrust_limit)),
                    Actuator("thrust_y", 1, "N", float(b.thrust_limit)),
                    Actuator("thrust_torque", 2, "Nm", float(b.wheel_torque_limit)))
        return ()

    # ------------------------------------------------------------ parameter vector
    def parameter_values(self) -> tuple[float, ...]:
        """Every number of the robot that the dynamics and the guidelines use, in
        :meth:`parameter_names` order. The compiled NLPs take it as a parameter, so a robot
        that differs from another only in these numbers reuses the other's compiled code."""
        b = self.base
        out = [b.mass, b.inertia, b.mount[0], b.mount[1]]
        for l in self.links:
            out += [l.mass, l.inertia, l.cm, l.cm_offset, l.joint_distance, l.length]
        return tuple(float(x) for x in out)

    def with_parameters(self, theta) -> "Robot":
        """The same structure with its parameters taken from ``theta`` (a :meth:`parameter_values`-
        ordered sequence of numbers, or a CasADi symbol vector: then every expression built on the
        result is a function of those symbols). Limits, names and actuation are kept."""
        import dataclasses  # noqa: PLC0415

        size = theta.numel() if hasattr(theta, "numel") else len(theta)
        if size != self.parameter_count:
            from .errors import ModelError  # noqa: PLC0415

            raise ModelError(f"robot {self.name!r}: the parameter vector must have {self.parameter_count} entries "
                             f"({', '.join(self.parameter_names()[:3])}, ...), got {size}")
        t = [theta[i] for i in range(self.parameter_count)]
        base = dataclasses.replace(self.base, mass=t[0], inertia=t[1], mount=(t[2], t[3]))
        links, k = [], len(BASE_PARAMETERS)
        for l in self.links:
            links.append(dataclasses.replace(l, **dict(zip(LINK_PARAMETERS, t[k:k + len(LINK_PARAMETERS)]))))
            k += len(LINK_PARAMETERS)
        return dataclasses.replace(self, base=base, links=tuple(links))

    def fingerprint(self) -> str:
        """Short hash of every physical parameter (not the name or the file): equal for the same robot."""
        import dataclasses
        import hashlib

        return hashlib.sha256(repr(dataclasses.replace(self, name="", source="")).encode()).hexdigest()[:16]

    def summary(self) -> str:
        """Human-readable table: masses, CoP and C_MD of each link."""
        lines = [f"robot {self.name!r} ({self.kind}, {self.n} links, base actuation: {self.base.actuation})",
                 f"  base: mass {self.base.mass:g} kg, inertia {self.base.inertia:g} kg m^2, "
                 f"joint 1 at ({self.base.mount[0]:g}, {self.base.mount[1]:g}) m",
                 f"  {'link':<10}{'mass kg':>9}{'I_c kg m2':>11}{'CM m':>8}{'next joint m':>14}"
                 f"{'length m':>10}{'l_cop m':>10}{'C_MD':>8}"]
        for l in self.links:
            lines.append(f"  {l.name:<10}{l.mass:>9.4g}{l.inertia:>11.4g}{l.rho:>8.4g}{l.joint_distance:>14.4g}"
                         f"{l.length:>10.4g}{l.l_cop:>10.4f}{l.c_md:>8.4f}")
        lines.append(f"  total mass {self.total_mass:g} kg")
        return "\n".join(lines)


# ---------------------------------------------------------------------- loading
def inertia_tensor_problem(tensor) -> str | None:
    """Why a 3x3 inertia tensor about a CM is not physical, or None when it is.

    A rigid body's inertia tensor is symmetric and positive definite, and its
    principal moments obey the triangle inequality I_1 <= I_2 + I_3 (each moment
    is an integral of r^2 - r_k^2 over the mass; equality only for a flat body).

    Parameters
    ----------
    tensor : sequence of 3 sequences of 3 floats
        Inertia about the CM, kg m^2.
    """
    import numpy as np  # only this check needs it

    I = np.asarray(tensor, dtype=float)
    scale = float(np.abs(I).max())
    tol = 1e-9 * scale
    if not np.allclose(I, I.T, rtol=0.0, atol=tol):
        return "a symmetric tensor"
    moments = np.linalg.eigvalsh(0.5 * (I + I.T))
    if not moments.min() > tol:
        return f"a positive definite tensor (principal moments {', '.join(f'{m:.6g}' for m in moments)})"
    a, b, c = moments
    if c > a + b + tol:
        return (f"principal moments obeying the triangle inequality I_3 <= I_1 + I_2 "
                f"(got {c:.6g} > {a:.6g} + {b:.6g})")
    return None


def _inertia_z(node: Node) -> float:
    """Planar inertia about the CM's z axis, kg m^2: a positive number or a full 3x3 tensor.

    A 3x3 tensor (e.g. from CAD) must be physical (:func:`inertia_tensor_problem`) and
    have z as a principal axis, since a planar model keeps only I_zz.
    """
    v = node.value
    if isinstance(v, list) and len(v) == 3 and all(isinstance(r, list) for r in v):
        bound = RANGES["inertia"].hi
        rows = [Node(r, node.source, f"{node.key}[{i}]").vector(3, unit="kg m^2", lo=-bound, hi=bound)
                for i, r in enumerate(v)]
        why = inertia_tensor_problem(rows)
        if why is not None:
            raise node.error(f"a physical inertia tensor about the CM in kg m^2: {why}")
        scale = max(abs(x) for r in rows for x in r)
        if max(abs(rows[0][2]), abs(rows[1][2]), abs(rows[2][0]), abs(rows[2][1])) > 1e-9 * scale:
            raise node.error("a tensor with z as a principal axis (I_xz = I_yz = 0) for a planar robot")
        Node(rows[2][2], node.source, f"{node.key}[2][2]").number("inertia")
        return rows[2][2]
    if isinstance(v, list):
        raise node.error("a positive number in kg m^2 (the z inertia about the CM) or a 3x3 tensor")
    return node.number("inertia")


def _angle_pair_deg(node: Node) -> tuple[float, float]:
    lo, hi = node.vector(2, "angle")
    if not lo < hi:
        raise node.error("[min, max] in deg with min < max")
    return math.radians(lo), math.radians(hi)


#: Base keys that only one actuation option uses: key -> the option.
_BASE_OPTION_KEYS = {"wheel_torque_limit": "reaction_wheel", "thrust_limit": "thrusters"}
#: Longest link or robot name, characters (names are table labels).
MAX_NAME_CHARS = 40
#: Most links in a serial chain (every model built from a robot grows with its links).
MAX_LINKS = 64


def _base_from(node: Node) -> Base:
    node.mapping()
    mass = node.child("mass").number("mass")
    inertia = _inertia_z(node.child("inertia"))
    mount = node.child("mount").vector(2, "body_offset")
    act = node.child("actuation", "free").string(BASE_ACTUATION)
    for key, option in _BASE_OPTION_KEYS.items():
        if act != option:
            node.reject(key, f"unless actuation is {option} (this base's actuation is {act})")
    wheel = node.optional("wheel_torque_limit")
    thrust = node.optional("thrust_limit")
    node.done()
    return Base(mass=mass, inertia=inertia, mount=mount, actuation=act,
                wheel_torque_limit=wheel.number("torque", positive=True) if wheel else math.inf,
                thrust_limit=thrust.number("force", positive=True) if thrust else math.inf)


def _name_from(node: Node) -> str:
    """A name used as a table label: a non-empty one-line string of at most MAX_NAME_CHARS characters."""
    name = node.string()
    if not name.strip() or not name.isprintable() or len(name) > MAX_NAME_CHARS:
        raise node.error(f"a non-empty one-line name of at most {MAX_NAME_CHARS} characters")
    return name


def robot_name(node: Node) -> str:
    """The robot's ``name`` (default: the file's stem), checked as a table label."""
    return _name_from(node.child("name", Path(node.source).stem[:MAX_NAME_CHARS] or "robot"))


def link_list(node: Node) -> tuple[Node, list[Node]]:
    """The ``links`` node and its items, at most :data:`MAX_LINKS` of them (checked before any is read)."""
    links_node = node.child("links")
    if isinstance(links_node.value, list) and len(links_node.value) > MAX_LINKS:
        raise ConfigError(node.source, links_node.key, f"a list of at most {MAX_LINKS} links",
                          raw=f"expected a list of at most {MAX_LINKS} links, got {len(links_node.value)} links")
    return links_node, list(links_node.items())


def _link_from(node: Node, index: int) -> Link:
    node.mapping()
    name = _name_from(node.child("name", f"link{index + 1}"))
    mass = node.child("mass").number("mass")
    inertia = _inertia_z(node.child("inertia"))
    cm_node = node.child("cm")
    cm = cm_node.number("body_offset")
    off_node = node.optional("cm_offset")
    offset = off_node.number("body_offset") if off_node else 0.0
    outside_node = node.optional("cm_outside")
    outside = outside_node.boolean() if outside_node else False
    jd = node.child("joint_distance").number("length")
    length = node.child("length").number("length")
    lim_node = node.optional("joint_limits_deg")
    q_min, q_max = _angle_pair_deg(lim_node) if lim_node else (-math.pi, math.pi)
    tl = node.optional("torque_limit")
    rl = node.optional("rate_limit_deg")
    node.done()
    if not (0.0 < cm <= length) and not outside:
        raise cm_node.error(f"a CM distance in (0, length={length:g}] m (set cm_outside: true for a CM beyond the link)")
    if math.hypot(cm, offset) == 0.0:
        raise cm_node.error("a CM away from the joint (a link balanced about its joint has no CoP)")
    return Link(name=name, mass=mass, inertia=inertia, cm=cm, cm_offset=offset, joint_distance=jd,
                length=length, q_min=q_min, q_max=q_max,
                torque_limit=tl.number("torque", positive=True) if tl else math.inf,
                rate_limit=math.radians(rl.number("rate", positive=True)) if rl else math.inf)


def robot_from_node(node: Node) -> Robot:
    """Build and validate a :class:`Robot` from the mapping under ``node``."""
    node.mapping()
    kind = node.child("kind", "planar").string(("planar", "spatial"))
    if kind == "spatial" or node.has("urdf"):
        from .spatial.loader import spatial_robot_from_node  # noqa: PLC0415 - spatial robots: dynamics/spatial

        return spatial_robot_from_node(node)
    name = robot_name(node)
    base = _base_from(node.child("base"))
    links_node, link_nodes = link_list(node)
    links = tuple(_link_from(ln, i) for i, ln in enumerate(link_nodes))
    if not links:
        raise links_node.error("a list of at least one link")
    first: dict[str, int] = {}
    for i, link in enumerate(links):
        if link.name in first:
            raise ConfigError(node.source, f"{link_nodes[i].key}.name",
                              f"a name no other link has (links[{first[link.name]}] is {link.name!r} too)",
                              link.name)
        first[link.name] = i
    node.done()
    return Robot(name=name, base=base, links=links, kind=kind, source=node.source)


#: Longest chain of robot files, each ``robot:`` naming the next.
MAX_ROBOT_CHAIN = 8


def robot_from_root(root: Node, chain: tuple[str, ...] = ()) -> Robot:
    """The robot of a loaded file's ``robot:`` key: inline, or the path of another file, followed
    (relative to the file that names it) without cycles and at most :data:`MAX_ROBOT_CHAIN` deep."""
    root.mapping()
    rnode = root.child("robot")
    if isinstance(rnode.value, str):
        return _robot_from_reference(rnode, chain + (os.path.realpath(root.source),))
    if not isinstance(rnode.value, dict):
        raise rnode.error("a robot mapping, or the path of a robot file relative to this file")
    return robot_from_node(rnode)


def _robot_from_reference(rnode: Node, chain: tuple[str, ...]) -> Robot:
    ref = rnode.value
    expected = "the path of a robot file relative to this file"
    if not ref.strip() or "\x00" in ref:
        raise rnode.error(f"{expected} (or an inline robot mapping)")
    path = rnode.base_dir / ref
    real = os.path.realpath(path)
    if real in chain:
        back = "this file itself" if real == chain[-1] else real
        raise ConfigError(rnode.source, rnode.key, expected,
                          raw=f"expected {expected}, got {excerpt(ref)} (a cycle: it leads back to {back})")
    if len(chain) >= MAX_ROBOT_CHAIN:
        raise ConfigError(rnode.source, rnode.key, expected,
                          raw=f"expected {expected}, got {excerpt(ref)} (more than {MAX_ROBOT_CHAIN} files, "
                              "each robot: naming the next)")
    try:
        if path.is_dir():
            raise ConfigError(rnode.source, rnode.key, expected,
                              raw=f"expected {expected}, got {excerpt(ref)} (a directory)")
        if not path.exists():
            raise ConfigError(rnode.source, rnode.key, expected,
                              raw=f"expected {expected}, got {excerpt(ref)} (no such file: {path})")
    except OSError as exc:
        raise ConfigError(rnode.source, rnode.key, expected,
                          raw=f"expected {expected}, got {excerpt(ref)} ({exc.strerror})") from None
    try:
        root = load_yaml(path)
    except ConfigError as exc:
        if exc.key != "<file>":
            raise
        raise ConfigError(rnode.source, rnode.key, "a readable robot file",
                          raw=f"expected a readable robot file, got {excerpt(ref)} ({exc})") from None
    if not isinstance(root.value, dict) or "robot" not in root.value:
        what = "a mapping without a robot: key" if isinstance(root.value, dict) else \
            f"content of type {type(root.value).__name__}, not a mapping"
        raise ConfigError(rnode.source, rnode.key, "a robot file", raw=f"expected the path of a robot file "
                          f"(a YAML mapping with a robot: key), got {excerpt(ref)} ({what})")
    return robot_from_root(root, chain)


def load_robot(path: str | Path) -> Robot:
    """Load a robot from a YAML file holding a ``robot:`` section (inline, or the path of another file).

    Raises
    ------
    ConfigError
        On any invalid or unknown key, with the file and key named.
    """
    return robot_from_root(load_yaml(path))


def robot_from_dict(data: dict, source: str = "<dict>") -> Robot:
    """Build a robot from an in-memory mapping (same rules as the YAML file's ``robot`` section)."""
    return robot_from_node(Node(data, source, "robot"))


def planar_chain(masses, inertias, cms, joint_distances, *, base_mass=300.0, base_inertia=50.0,
                 mount=(0.5, 0.5), cm_offsets=None, actuation="free", name="chain") -> Robot:
    """Convenience constructor for tests and benchmarks (no YAML)."""
    offs = cm_offsets if cm_offsets is not None else [0.0] * len(masses)
    links = tuple(Link(name=f"link{i + 1}", mass=float(m), inertia=float(I), cm=float(c), cm_offset=float(o),
                       joint_distance=float(d), length=float(max(d, c)))
                  for i, (m, I, c, d, o) in enumerate(zip(masses, inertias, cms, joint_distances, offs)))
    return Robot(name=name, base=Base(mass=float(base_mass), inertia=float(base_inertia),
                                      mount=(float(mount[0]), float(mount[1])), actuation=actuation), links=links)
