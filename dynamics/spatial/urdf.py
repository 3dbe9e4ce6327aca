"""URDF arms through Pinocchio's parser (``pip install 'preimpact[urdf]'``).

Pinocchio's ``buildModelFromUrdf`` reads the file (urdfdom underneath), turns
fixed joints into frames and lumps their links' inertias into the parent
body, which is exactly the "fixed joints lumped into their parents" rule; and
its ``buildReducedModel`` locks joints the user names (a gripper's fingers).
What remains must be one chain of revolute/continuous joints from
``base_link`` to ``tip_link``; anything else is refused with the joint named.
"""

from __future__ import annotations

import math

from ..errors import ConfigError
from ..robot import MAX_LINKS, MAX_NAME_CHARS, _name_from, inertia_tensor_problem
from ..schema import Node
from .loader import _base_options, _mass_inertia, pose
from .model import SpatialBase, SpatialLink, SpatialRobot

#: Largest URDF file read (meshes are not read; a URDF of an arm is tens of kB).
MAX_URDF_BYTES = 16 * 2**20

_REVOLUTE = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0),
             "JointModelRUBX": (1.0, 0.0, 0.0), "JointModelRUBY": (0.0, 1.0, 0.0), "JointModelRUBZ": (0.0, 0.0, 1.0),
             "JointModelRevoluteUnaligned": None, "JointModelRevoluteUnboundedUnaligned": None}
_KIND = {"JointModelMimic": "a mimic joint (its angle follows another joint's)",
         "JointModelPX": "a prismatic joint", "JointModelPY": "a prismatic joint", "JointModelPZ": "a prismatic joint",
         "JointModelPrismaticUnaligned": "a prismatic joint", "JointModelFreeFlyer": "a floating joint",
         "JointModelPlanar": "a planar joint", "JointModelSpherical": "a spherical joint",
         "JointModelSphericalZYX": "a spherical joint", "JointModelHelicalUnaligned": "a helical joint"}


def _pin():
    try:
        import pinocchio  # noqa: PLC0415
    except ImportError:
        return None
    return pinocchio


def _pin_message(exc) -> str:
    """The informative lines of a Pinocchio exception (its text starts with the C++ source location)."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    if "message:" in lines:
        lines = lines[lines.index("message:") + 1:]
    return "; ".join(lines[:2]) or "unreadable"


def _describe(shortname: str) -> str:
    return _KIND.get(shortname, f"an unsupported joint ({shortname})")


def robot_from_urdf_node(node: Node) -> SpatialRobot:
    """The chain ``base_link`` -> ``tip_link`` of a URDF file, mounted on the ``base:`` satellite."""
    urdf_node = node.child("urdf")
    rel = urdf_node.string()
    path = node.base_dir / rel
    pin = _pin()
    if pin is None:
        raise urdf_node.error("Pinocchio to read URDF files (pip install 'preimpact[urdf]')",
                              "a system without the pinocchio module")
    if not path.is_file():
        raise urdf_node.error("a readable URDF file (relative to the robot file)", f"{rel} (no such file)")
    if path.stat().st_size > MAX_URDF_BYTES:
        raise urdf_node.error(f"a URDF file of at most {MAX_URDF_BYTES // 2**20} MiB",
                              f"{rel} ({path.stat().st_size} bytes)")
    base_n = node.child("base_link")
    tip_n = node.child("tip_link")
    base_link, tip_link = base_n.string(), tip_n.string()
    locked_n = node.optional("locked_joints")
    locked = [ln.string() for ln in locked_n.items()] if locked_n else []
    name = _name_from(node.child("name", path.stem[:MAX_NAME_CHARS] or "robot"))
    bnode = node.optional("base")
    src = str(path)
    try:
        model = pin.buildModelFromUrdf(src, True)  # mimic=True: mimic joints become JointModelMimic
    except (RuntimeError, ValueError, OSError) as exc:
        try:
            plain = pin.buildModelFromUrdf(src, False)
        except (RuntimeError, ValueError, OSError):
            raise ConfigError(src, "<file>", "a well-formed URDF file",
                              raw=f"expected a well-formed URDF file, got a parse error ({_pin_message(exc)})") from None
        # Only the mimic tags fail: Pinocchio cannot make a continuous joint mimic a revolute one.
        cont = [plain.names[j] for j in range(1, plain.njoints) if plain.joints[j].shortname().startswith("JointModelRUB")]
        raise ConfigError(src, f"joint {cont[0]!r}" if len(cont) == 1 else "<file>", "joints without mimic tags",
                          raw=f"expected joints without mimic tags, got a continuous joint with a mimic tag "
                              f"(one of {', '.join(cont) or 'the joints'}; {_pin_message(exc)})") from None

    # Lock what the user names (Pinocchio lumps the locked subtrees like fixed joints).
    ids = []
    for i, jn in enumerate(locked):
        if not model.existJointName(jn):
            raise locked_n.error(f"names of movable joints of {path.name}", jn, key=f"{locked_n.key}[{i}]")
        ids.append(model.getJointId(jn))
    if ids:
        model = pin.buildReducedModel(model, ids, pin.neutral(model))

    def body_frame(link: str, key_node: Node):
        if not model.existFrame(link, pin.FrameType.BODY):
            links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            more = ", ..." if len(links) > 8 else ""
            raise key_node.error(f"a link of {path.name} ({', '.join(links[:8])}{more})")
        return model.frames[model.getFrameId(link, pin.FrameType.BODY)]

    fb, ft = body_frame(base_link, base_n), body_frame(tip_link, tip_n)
    chain = []
    j = ft.parentJoint
    while j != fb.parentJoint and j != 0:
        chain.append(j)
        j = model.parents[j]
    if j != fb.parentJoint or not chain:
        raise tip_n.error(f"a link beyond at least one joint outboard of base_link {base_link!r}")
    chain.reverse()
    if len(chain) > MAX_LINKS:
        raise tip_n.error(f"a tip_link at most {MAX_LINKS} joints from base_link", f"{tip_link} ({len(chain)} joints)")
    for j in chain:
        short = model.joints[j].shortname()
        if short not in _REVOLUTE:
            raise ConfigError(src, f"joint {model.names[j]!r}", "a revolute or continuous joint",
                              raw=f"expected a revolute or continuous joint in the chain {base_link} -> {tip_link}, "
                                  f"got {_describe(short)}")
    for j in range(1, model.njoints):
        if j not in chain:
            raise ConfigError(src, f"joint {model.names[j]!r}", f"only joints of the chain {base_link} -> {tip_link}",
                              raw=f"expected only joints of the chain {base_link} -> {tip_link}, got "
                                  f"{_describe(model.joints[j].shortname()) if model.joints[j].shortname() in _KIND else 'a movable joint'} "
                                  f"off it (list it under locked_joints to lock it, or choose other links)")

    # The base group: every link rigidly attached to the URDF root (Pinocchio's body 0), in base_link's frame.
    root_to_base = fb.placement
    group = root_to_base.actInv(model.inertias[0])
    opts = {"actuation": "free"}
    if bnode is not None:
        bnode.mapping()
        opts = _base_options(bnode)
        if bnode.has("mass"):
            mass, inertia = _mass_inertia(bnode)
            xyz, rpy = pose(bnode.optional("mount"))
            mount = pin.SE3(pin.rpy.rpyToMatrix(*rpy), _np().array(xyz))
            body = pin.Inertia(mass, _np().zeros(3), _np().array(inertia)) + mount.act(group)
            frame_in_base = mount
        else:
            if bnode.has("mount") or bnode.has("inertia"):
                raise bnode.child("mass").error("the satellite's mass in kg alongside its inertia and mount")
            body, frame_in_base = None, pin.SE3.Identity()
        bnode.done()
    else:
        body, frame_in_base = None, pin.SE3.Identity()
    if body is None:
        body = group
        if not body.mass > 0:
            raise ConfigError(str(node.source), f"{node.key}.base", "a base section for the satellite",
                              raw=f"expected a base section (mass, inertia, mount) for the satellite, got no base "
                                  f"section and a massless URDF base link {base_link!r}")
        _check_inertia(src, base_link, body.inertia)
    root_in_base = frame_in_base * root_to_base.inverse()
    node.done()

    np = _np()
    radii = collision_radii(path)
    links = []
    placements = [root_in_base * model.jointPlacements[chain[0]]] + [model.jointPlacements[j] for j in chain[1:]]
    placements.append(ft.placement)
    for k, j in enumerate(chain):
        jname = model.names[j]
        lname = next((f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j), jname)
        Ij = model.inertias[j]
        if not Ij.mass > 0:
            raise ConfigError(src, f"link {lname!r}", "a positive mass in kg",
                              raw=f"expected a positive mass in kg for the link moved by joint {jname!r} "
                                  f"(with every fixed child lumped in), got {Ij.mass!r}")
        _check_inertia(src, lname, Ij.inertia)
        short = model.joints[j].shortname()
        axis = _REVOLUTE[short] or tuple(float(x) for x in model.joints[j].extract().axis)
        norm = math.sqrt(sum(x * x for x in axis))
        if not (math.isfinite(norm) and norm > 1e-12):
            raise ConfigError(src, f"joint {jname!r}", "a non-zero joint axis",
                              raw=f"expected a non-zero joint axis (normalised on loading), got {list(axis)}")
        axis = tuple(x / norm for x in axis)
        nxt = placements[k + 1]
        iq, iv, nq = model.joints[j].idx_q, model.joints[j].idx_v, model.joints[j].nq
        lo, hi = (float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])) if nq == 1 else (-math.inf, math.inf)
        eff, vel = float(model.effortLimit[iv]), float(model.velocityLimit[iv])
        place0 = placements[0] if k == 0 else None
        if place0 is not None:
            b_xyz = tuple(float(x) for x in place0.translation)
            b_rpy = tuple(float(x) for x in pin.rpy.matrixToRpy(place0.rotation))
        links.append(SpatialLink(
            name=lname, joint=jname, mass=float(Ij.mass), cm=tuple(float(x) for x in Ij.lever),
            inertia=tuple(tuple(float(x) for x in row) for row in 0.5 * (Ij.inertia + Ij.inertia.T)), axis=axis,
            next_xyz=tuple(float(x) for x in nxt.translation),
            next_rpy=tuple(float(x) for x in pin.rpy.matrixToRpy(nxt.rotation)),
            q_min=lo if np.isfinite(lo) and abs(lo) < 1e6 else -math.inf,
            q_max=hi if np.isfinite(hi) and abs(hi) < 1e6 else math.inf,
            torque_limit=eff if np.isfinite(eff) and 0 < eff < 1e9 else math.inf,
            rate_limit=vel if np.isfinite(vel) and 0 < vel < 1e9 else math.inf,
            collision_radius=max([radii.get(f.name, 0.0) for f in model.frames
                                  if f.type == pin.FrameType.BODY and f.parentJoint == j] + [0.0])))
    I0 = body.inertia
    base = SpatialBase(mass=float(body.mass), inertia=tuple(tuple(float(x) for x in r) for r in 0.5 * (I0 + I0.T)),
                       mount_xyz=b_xyz, mount_rpy=b_rpy, cm=tuple(float(x) for x in body.lever), **opts)
    return SpatialRobot(name=name, base=base, links=tuple(links), source=node.source)


def _check_inertia(src: str, link: str, inertia) -> None:
    why = inertia_tensor_problem(inertia)
    if why is not None:
        values = [[float(f"{x:.6g}") for x in row] for row in inertia]
        raise ConfigError(src, f"link {link!r}", "a physical inertia tensor",
                          raw=f"expected a physical inertia tensor about the CM in kg m^2 ({why}), got {values} "
                              f"(every fixed child lumped in)")


def _np():
    import numpy  # noqa: PLC0415

    return numpy


def collision_radii(path) -> dict:
    """{URDF link name: capsule radius, m} from the primitives of its ``<collision>`` elements: a
    cylinder's or capsule's radius, a sphere's, the half cross-diagonal of a box's two smaller sides
    (the capsule along its long side that encloses it); the largest over a link's elements. Meshes
    are not read (no entry). Fixed children lumped into a body add theirs to it (the caller takes
    the largest over the body's frames)."""
    import xml.etree.ElementTree as ET  # noqa: PLC0415

    out: dict = {}
    try:
        root = ET.parse(str(path)).getroot()
    except (ET.ParseError, OSError):
        return out
    for link in root.iter("link"):
        best = None
        for colg in link.findall("collision"):
            geo = colg.find("geometry")
            if geo is None:
                continue
            for shape in geo:
                r = None
                try:
                    if shape.tag in ("cylinder", "capsule", "sphere"):
                        r = float(shape.get("radius"))
                    elif shape.tag == "box":
                        a, b, _c = sorted(float(x) for x in shape.get("size").split())
                        r = 0.5 * math.hypot(a, b)
                except (TypeError, ValueError):
                    r = None
                if r is not None and math.isfinite(r) and r >= 0:
                    best = r if best is None else max(best, r)
        if best is not None:
            out[link.get("name")] = best
    return out
