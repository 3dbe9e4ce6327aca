"""One impulsive impact, analysed with the exact multibody model (``preimpact analyze``).

The problem file's ``impact:`` section (or command-line overrides) gives the
configuration, the impact point and direction, the impulse and the joint
modes. :func:`impact_input` validates them into an :class:`ImpactInput`;
:func:`analyze` evaluates :meth:`dynamics.Multibody.impact_analysis` (the
exact model: velocity jumps, joint reaction impulses, Omega~, eq. 7 beside it)
and returns an :class:`AnalysisResult` with a readable :meth:`~AnalysisResult.table`
and a JSON-ready :meth:`~AnalysisResult.to_dict`.

``impact:`` keys (SI unless the key says ``_deg``; README.md conventions)::

    x_b, y_b           base CM position, m (default 0)
    theta_b_deg        base attitude, deg (default 0)
    q_deg              joint angles, deg, n values (required)
    base_velocity      [vx, vy] of the base CM, m/s (default at rest)
    base_rate_deg      base rate, deg/s (default 0)
    rates_deg          joint rates, deg/s, n values (default 0)
    link               impacted link, 1..n (default n, the last)
    at                 m along the link axis from its joint, "cop", "tip",
                       or [x, y] in the link frame, m (required)
    angle_deg          phi, counter-clockwise from the joint-to-CM line, deg
    direction          or an inertial direction [dx, dy] (one of the two)
    impulse            N s  (or force, N, with duration, s; duration alone
    force, duration    beside impulse only sets the mean force reported)
    joints             free | locked | ic2, or a list per joint of free,
                       locked or a number (actuated: torque impulse, N m s)
    base_impulse       base actuator impulses: reaction wheel [M_z] (N m s),
                       thrusters [P_x, P_y, M_z] (N s, N s, N m s); default 0

``analysis:`` keys (plots only): ``omega_bound`` (Omega~ bound of the
Fig. 5/6 plot, default 0.4), ``grid`` ([n_s, n_phi] of the heat map,
default [81, 73]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dynamics.errors import ConfigError
from dynamics.impulse import cop_point
from dynamics.multibody import Multibody
from dynamics.robot import Robot
from dynamics.schema import RANGES, Node

from .config import ProblemFile

JOINT_CHOICES = ("free", "locked", "ic2")
CLI = "<command line>"
"""Source named in errors about command-line options."""

DEFAULT_OMEGA_BOUND = 0.4
DEFAULT_GRID = (81, 73)


@dataclass(frozen=True)
class ImpactInput:
    """A validated impact: everything :func:`analyze` needs, in SI units."""

    q: tuple[float, ...]
    """Generalized coordinates [x_b, y_b, theta_b, q_1..q_n] (m, rad)."""
    v: tuple[float, ...]
    """Pre-impact velocities dq/dt (m/s, rad/s)."""
    link: int
    """Impacted link, 1..n."""
    point: tuple[float, float]
    """Impact point in the link's frame (x along the axis from the joint, y normal), m."""
    at: str
    """How the point was given (``cop``, ``tip``, a distance, or a point)."""
    impulse: tuple[float, float]
    """Impact impulse on the robot, inertial frame, N s."""
    joints: str | tuple[str, ...]
    """``ic2`` or one mode per joint (``free``, ``locked``, ``actuated``)."""
    dtau: tuple[float, ...]
    """Actuator impulses in the order of ``robot.actuated`` (N m s, N s for thruster forces)."""
    duration: float = math.nan
    """Impact duration, s (NaN when not given): reports the mean force."""
    omega_bound: float = DEFAULT_OMEGA_BOUND
    """Omega~ bound of the feasible-impact plot."""
    grid: tuple[int, int] = DEFAULT_GRID
    """Heat-map grid: points along the last link x impact angles."""
    source: str = "<input>"


# --------------------------------------------------------------------------- parsing
def _cli_floats(text: str, option: str, what: str) -> list[float]:
    try:
        values = [float(x) for x in text.replace(" ", "").split(",") if x != ""]
    except ValueError:
        raise ConfigError(CLI, option, what, text) from None
    if not values or not all(math.isfinite(x) for x in values):
        raise ConfigError(CLI, option, what, text)
    return values


def _number_or_text(text: str):
    """A per-joint entry of --joints: a torque impulse (number) or a mode name."""
    try:
        x = float(text)
    except ValueError:
        return text
    return x if math.isfinite(x) else text


def _cli_node(overrides: dict, name: str, option: str) -> Node | None:
    """An override as a Node named after its option, or None when not given."""
    raw = overrides.get(name)
    if raw is None:
        return None
    if name == "q_deg":
        value: Any = _cli_floats(raw, option, "comma-separated joint angles in deg")
    elif name == "link":
        try:
            value = int(raw)
        except ValueError:
            raise ConfigError(CLI, option, "an integer link number", raw) from None
    elif name == "at":
        if raw in ("cop", "tip"):
            value = raw
        else:
            xs = _cli_floats(raw, option, "a distance in m, cop, tip, or a point X,Y in m")
            value = xs[0] if len(xs) == 1 else xs
    elif name in ("angle_deg", "impulse"):
        xs = _cli_floats(raw, option, "a number")
        if len(xs) != 1:
            raise ConfigError(CLI, option, "a single number", raw)
        value = xs[0]
    elif name == "direction":
        value = _cli_floats(raw, option, "an inertial direction DX,DY")
    elif name == "joints":
        value = raw if raw in JOINT_CHOICES else [_number_or_text(x.strip()) for x in raw.split(",")]
        if isinstance(value, list) and len(value) == 1:
            value = value[0]
    elif name == "omega_bound":
        value = _cli_floats(raw, option, "a number")[0]
    else:
        raise KeyError(name)
    return Node(value, CLI, option)


OPTIONS = {"q_deg": "--q-deg", "link": "--link", "at": "--at", "angle_deg": "--angle-deg",
           "direction": "--direction", "impulse": "--impulse", "joints": "--joints", "omega_bound": "--omega-bound"}


def impulse_magnitude(sec: Node, imp_cli: Node | None) -> tuple[float, float]:
    """(impulse magnitude N s, duration s or NaN) of an ``impact:`` section: ``impulse``, or ``force``
    with ``duration``; ``imp_cli`` (a command-line ``--impulse``) overrides both file keys, which are
    consumed even then."""
    imp_file, force_file = sec.optional("impulse"), sec.optional("force")     # consumed even when overridden
    imp_node = imp_cli if imp_cli is not None else imp_file
    force_node = None if imp_cli is not None else force_file
    dur_node = sec.optional("duration")
    duration = dur_node.number("duration") if dur_node is not None else math.nan
    if imp_node is not None and force_node is not None:
        raise force_node.error("either impulse or force (with duration), not both")
    if imp_node is not None:
        magnitude = imp_node.number("impulse", positive=True)
    elif force_node is not None:
        f = force_node.number("force", positive=True)
        if dur_node is None:
            raise ConfigError(sec.source, sec._child_key("duration"), "duration (s) together with force",  # noqa: SLF001
                              raw="expected duration (s) together with force, got nothing (missing required key: "
                                  "the impulse is force x duration)")
        magnitude = f * duration
    else:
        raise ConfigError(sec.source, sec._child_key("impulse"),  # noqa: SLF001
                          "impulse (N s) or force (N) with duration (s)",
                          raw="expected impulse (N s) or force (N) with duration (s), got nothing (missing required key)")
    return magnitude, duration


def impact_input(pf: ProblemFile, overrides: dict | None = None) -> ImpactInput:
    """Validate the problem file's ``impact:`` section with command-line overrides applied.

    Parameters
    ----------
    pf : ProblemFile
    overrides : dict, optional
        Option values as strings, keyed as :data:`OPTIONS` (``q_deg``, ``link``, ``at``,
        ``angle_deg``, ``direction``, ``impulse``, ``joints``, ``omega_bound``); None entries
        are ignored. An override replaces the file's key (``angle_deg``/``direction`` and
        ``impulse``/``force`` replace each other).

    Raises
    ------
    ConfigError
        Naming the file (or the command line), the key (or option), what was expected and what arrived.
    """
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    unknown = set(overrides) - set(OPTIONS)
    if unknown:
        raise KeyError(f"unknown override {sorted(unknown)[0]!r}")
    robot = pf.robot
    n = robot.n
    sec = pf.section("impact")
    if sec is None:
        sec = Node({}, str(pf.path), "impact", pf.root.base_dir)
        if "q_deg" not in overrides or "at" not in overrides:
            raise ConfigError(str(pf.path), "impact", "an impact section (or --q-deg, --at, --angle-deg and "
                              "--impulse on the command line)",
                              raw="expected an impact section (or --q-deg, --at, --angle-deg and --impulse on the "
                                  "command line), got nothing (missing required section)")
    sec.mapping()

    def pick(name: str, default: Any = None, *, required: bool = False) -> Node | None:
        """The override, else the file's key, else the default (a Node named after the file's key)."""
        cli = _cli_node(overrides, name, OPTIONS[name]) if name in OPTIONS else None
        node = sec.optional(name)            # consumed either way, so done() accepts it
        if cli is not None:
            return cli
        if node is not None:
            return node
        if required:
            raise ConfigError(sec.source, sec._child_key(name), "this key",  # noqa: SLF001
                              raw="expected this required key, got nothing (missing required key)")
        return None if default is None else Node(default, sec.source, sec._child_key(name))  # noqa: SLF001

    # configuration
    x_b = pick("x_b", 0.0).number("position")
    y_b = pick("y_b", 0.0).number("position")
    theta_b = math.radians(pick("theta_b_deg", 0.0).number("angle"))
    qn = pick("q_deg", required=True)
    q_joints = qn.number_list("angle", length=n) if isinstance(qn.value, list) else None
    if q_joints is None:
        raise qn.error(f"a list of {n} joint angles in deg")
    for i, (a, link) in enumerate(zip(q_joints, robot.links)):
        if not math.radians(a) >= link.q_min - 1e-12 or not math.radians(a) <= link.q_max + 1e-12:
            raise qn.error(f"joint {i + 1} within its limits [{math.degrees(link.q_min):g}, "
                           f"{math.degrees(link.q_max):g}] deg", a)
    vb = pick("base_velocity", [0.0, 0.0]).vector(2, "velocity")
    wb = math.radians(pick("base_rate_deg", 0.0).number("rate"))
    rates = pick("rates_deg", [0.0] * n).number_list("rate", length=n)
    q = (x_b, y_b, theta_b) + tuple(math.radians(a) for a in q_joints)
    v = (vb[0], vb[1], wb) + tuple(math.radians(r) for r in rates)

    # impacted link and point
    ln = pick("link", n)
    if isinstance(ln.value, bool) or not isinstance(ln.value, int) or not 1 <= ln.value <= n:
        raise ln.error(f"a link number in 1..{n}")
    k = ln.value
    link = robot.links[k - 1]
    an = pick("at", required=True)
    point, at_label = _point(an, robot, k)

    # direction
    ang_cli = _cli_node(overrides, "angle_deg", OPTIONS["angle_deg"])
    dir_cli = _cli_node(overrides, "direction", OPTIONS["direction"])
    ang_file, dir_file = sec.optional("angle_deg"), sec.optional("direction")
    if ang_cli is not None and dir_cli is not None:
        raise ConfigError(CLI, "--direction", "either --angle-deg or --direction, not both", dir_cli.value)
    if ang_cli is not None or dir_cli is not None:
        ang_node, dir_node = ang_cli, dir_cli
    else:
        if ang_file is not None and dir_file is not None:
            raise dir_file.error("either angle_deg or direction, not both")
        ang_node, dir_node = ang_file, dir_file
    if ang_node is None and dir_node is None:
        raise ConfigError(sec.source, sec._child_key("angle_deg"),  # noqa: SLF001
                          "angle_deg (deg from the joint-to-CM line) or direction ([dx, dy])",
                          raw="expected angle_deg (deg from the joint-to-CM line) or direction ([dx, dy]), "
                              "got nothing (missing required key)")
    theta_k = theta_b + math.radians(sum(q_joints[:k]))
    if ang_node is not None:
        phi = math.radians(ang_node.number("angle"))
        a = theta_k + link.cm_angle + phi
        u = (math.cos(a), math.sin(a))
    else:
        d = dir_node.vector(2, unit="(an inertial direction)", lo=-1e6, hi=1e6)
        size = math.hypot(*d)
        if not size > 0.0:
            raise dir_node.error("a non-zero direction [dx, dy]")
        u = (d[0] / size, d[1] / size)

    # impulse
    imp_cli = _cli_node(overrides, "impulse", OPTIONS["impulse"])
    magnitude, duration = impulse_magnitude(sec, imp_cli)
    P = (magnitude * u[0], magnitude * u[1])

    # joint modes and actuator impulses
    jn = pick("joints", "free")
    joints, joint_dtau = _joints(jn, robot, k)
    bn = sec.optional("base_impulse")
    base_dtau = _base_impulse(bn, robot, joints)
    dtau = base_dtau + joint_dtau

    # plot settings
    ana = pf.section("analysis")
    bound_node = _cli_node(overrides, "omega_bound", OPTIONS["omega_bound"])
    grid = DEFAULT_GRID
    if ana is not None:
        ana.mapping()
        b = ana.optional("omega_bound")
        g = ana.optional("grid")
        ana.done()
        bound_node = bound_node or b
        if g is not None:
            if not (isinstance(g.value, list) and len(g.value) == 2
                    and all(isinstance(x, int) and not isinstance(x, bool) and 5 <= x <= 1001 for x in g.value)):
                raise g.error("[n_s, n_phi]: two integers in 5..1001")
            grid = tuple(g.value)
    bound = DEFAULT_OMEGA_BOUND
    if bound_node is not None:
        bound = bound_node.number("ratio", unit="(Omega~ bound)", positive=True, hi=1.0)
    sec.done()
    return ImpactInput(q=q, v=v, link=k, point=point, at=at_label, impulse=P, joints=joints, dtau=dtau,
                       duration=duration, omega_bound=bound, grid=grid, source=str(pf.path))


def _point(node: Node, robot: Robot, k: int) -> tuple[tuple[float, float], str]:
    link = robot.links[k - 1]
    where = f"link {k} (0..{link.length:g} m from its joint along the axis)"
    if node.value == "cop":
        c = np.array(cop_point(robot, k)).ravel()
        if c[0] > link.length + 1e-12:
            raise node.error(f"a point on {where}; its CoP is beyond the link, at {c[0]:.4g} m")
        return (float(c[0]), float(c[1])), "cop"
    if node.value == "tip":
        return (link.length, 0.0), "tip"
    if isinstance(node.value, list):
        x, y = node.vector(2, "body_offset")
    elif isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        x, y = node.number("body_offset"), 0.0
    else:
        raise node.error("a distance in m along the link axis, cop, tip, or [x, y] in the link frame (m)")
    if not 0.0 <= x <= link.length:
        raise node.error(f"a point on {where}", node.value)
    label = f"{x:g} m" if y == 0.0 else f"({x:g}, {y:g}) m"
    return (x, y), label


def joint_mode_list(node: Node, n: int, choices: tuple[str, ...]) -> tuple[tuple[str, ...], tuple[float, ...]]:
    """Modes and torque impulses (N m s) of a per-joint ``joints:`` list: ``free``, ``locked``, or a
    number (that joint ``actuated`` with that torque impulse); ``choices`` are the whole-robot words
    the message offers instead of a list."""
    if not isinstance(node.value, list):
        raise node.error(f"one of {', '.join(choices)}, or a list of {n} entries (free, locked, or a "
                         "torque impulse in N m s)")
    entries = list(node.items())
    if len(entries) != n:
        raise node.error(f"a list of {n} joint modes (free, locked, or a torque impulse in N m s)")
    modes, dtau = [], []
    for e in entries:
        if isinstance(e.value, str):
            modes.append(e.string(("free", "locked")))
            dtau.append(0.0)
        else:
            dtau.append(e.number("torque_impulse", unit="N m s (or free, locked)"))
            modes.append("actuated")
    return tuple(modes), tuple(dtau)


def _joints(node: Node, robot: Robot, k: int) -> tuple[str | tuple[str, ...], tuple[float, ...]]:
    n = robot.n
    if isinstance(node.value, str):
        mode = node.string(JOINT_CHOICES)
        if mode == "ic2":
            if k != n:
                raise node.error(f"free or locked for an impact on link {k} (IC2 compensates impacts on the "
                                 f"last link, {n})")
            if robot.base.actuation == "free":
                raise node.error("free or locked for this robot (IC2 puts the same torque impulse on the base "
                                 "through a reaction wheel or thrusters; the base's actuation is free)")
            return "ic2", (0.0,) * n
        return (mode,) * n, (0.0,) * n
    return joint_mode_list(node, n, JOINT_CHOICES)


def _base_impulse(node: Node | None, robot: Robot, joints) -> tuple[float, ...]:
    act = robot.base.actuation
    count = {"free": 0, "reaction_wheel": 1, "thrusters": 3}[act]
    if node is None:
        return (0.0,) * count
    if act == "free":
        raise node.error("no base_impulse: the robot's base has no actuators (actuation: free)")
    if joints == "ic2":
        raise node.error("no base_impulse with joints: ic2 (IC2 sets the base torque impulse)")
    if act == "reaction_wheel":
        if isinstance(node.value, list):
            return node.vector(1, "torque_impulse")
        return (node.number("torque_impulse"),)
    px, py, mz = node.vector(3, unit="N s, N s, N m s", lo=-RANGES["impulse"].hi, hi=RANGES["impulse"].hi)
    return (px, py, mz)


# --------------------------------------------------------------------------- result
def _dof_names(robot: Robot) -> list[str]:
    names = ["x_b", "y_b", "theta_b"] + [f"q_{i + 1}" for i in range(robot.n)]
    return [names[d] for d in robot.actuated]


@dataclass(frozen=True, eq=False)
class AnalysisResult:
    """The exact impulsive response of one impact (SI units; README.md conventions).

    ``to_dict()`` gives the JSON written by ``preimpact analyze --json``; ``table()`` the text report.
    """

    robot: Robot
    input: ImpactInput
    point: np.ndarray
    """Impact point, inertial, m."""
    impulse: np.ndarray
    """Impulse P on the robot, inertial, N s."""
    modes: tuple[str, ...]
    """Mode of each joint (``actuated`` for IC2)."""
    dv: np.ndarray
    """Velocity jump of every DOF (nv): base CM velocity (m/s, inertial), base rate and joint rates (rad/s)."""
    N: np.ndarray
    """Reaction impulse on link i through joint i, inertial (2 x n), N s."""
    N_local: np.ndarray
    """The same in link i's frame: x along the link, y normal (2 x n), N s."""
    T: np.ndarray
    """Moment impulse carried by each joint (n), N m s: the motor's torque impulse, a brake's, or 0 if free."""
    omega: np.ndarray
    """Omega~ = |N_i| / |P| at every joint, exact (n)."""
    omega_eq7: np.ndarray
    """Omega~ of the fixed-pivot chain (eq. 7 applied link by link, each joint held still) (n)."""
    lam: np.ndarray
    """Brake impulses of locked joints (n), N m s."""
    dtau: np.ndarray
    """Actuator impulses applied, in ``robot.actuated`` order."""
    T_before: float
    T_after: float
    """Kinetic energy before and after, J."""
    dp: np.ndarray
    """Linear momentum jump, N s."""
    dL: float
    """Angular momentum jump about the inertial origin, N m s."""
    c_id: float
    """C_ID of the impact (eq. 8; NaN for an impulse along the joint-to-CM line)."""
    phi: float
    """Impact angle from the joint-to-CM line to P, rad."""
    r_tilde: float
    """Offset from the CoP, eq. (36)/(40)."""
    omega_single: float
    """Eq. (7) for the impacted link alone on a fixed joint."""
    files: tuple[str, ...] = field(default=())
    """Plot files written (set by the CLI)."""

    @property
    def impulse_norm(self) -> float:
        return float(np.linalg.norm(self.impulse))

    def to_dict(self) -> dict:
        """JSON-ready dictionary; keys documented in the analysis notes (readme-analysis.md)."""
        r, inp = self.robot, self.input
        k = inp.link
        link = r.links[k - 1]
        names = _dof_names(r)
        joints = []
        for i in range(r.n):
            joints.append({
                "joint": i + 1, "mode": self.modes[i],
                "reaction_Ns": self.N[:, i].tolist(), "reaction_local_Ns": self.N_local[:, i].tolist(),
                "omega_tilde": float(self.omega[i]), "omega_tilde_eq7": float(self.omega_eq7[i]),
                "torque_impulse_Nms": float(self.T[i]), "rate_jump_rad_s": float(self.dv[3 + i]),
            })
        nan_to_none = (lambda x: None if not math.isfinite(x) else float(x))
        return {
            "robot": r.name, "file": inp.source,
            "q": list(inp.q), "v": list(inp.v),
            "impact": {
                "link": k, "at": inp.at, "point_local_m": list(inp.point), "point_m": self.point.tolist(),
                "impulse_Ns": self.impulse.tolist(), "impulse_magnitude_Ns": self.impulse_norm,
                "duration_s": nan_to_none(inp.duration), "phi_deg": math.degrees(self.phi),
                "c_id": nan_to_none(self.c_id), "r_tilde": nan_to_none(self.r_tilde),
                "omega_tilde_eq7_single": float(self.omega_single),
                "l_cop_m": link.l_cop, "c_md": link.c_md,
            },
            "joint_modes": "ic2" if inp.joints == "ic2" else list(self.modes),
            "joints": joints,
            "base": {"velocity_jump_m_s": self.dv[0:2].tolist(), "rate_jump_rad_s": float(self.dv[2])},
            "actuator_impulses": {nm: float(x) for nm, x in zip(names, self.dtau)},
            "momentum": {"linear_jump_Ns": self.dp.tolist(), "angular_jump_Nms": float(self.dL)},
            "energy": {"before_J": self.T_before, "after_J": self.T_after, "change_J": self.T_after - self.T_before},
            "files": list(self.files),
        }

    def table(self) -> str:
        """The report printed by ``preimpact analyze``."""
        r, inp = self.robot, self.input
        k = inp.link
        link = r.links[k - 1]
        q = inp.q
        joints_deg = ", ".join(f"{math.degrees(a):g}" for a in q[3:])
        rest = "at rest" if not any(inp.v) else "v = [" + ", ".join(f"{x:.4g}" for x in inp.v) + "] (m/s, rad/s)"
        mode = "IC2 (every joint and the base: the same torque impulse)" if inp.joints == "ic2" else \
            ", ".join(f"{i + 1}: {m}" for i, m in enumerate(self.modes))
        c_id = f"{self.c_id:.4f}" if math.isfinite(self.c_id) else "undefined (impulse along the joint-CM line)"
        r_t = f"{self.r_tilde:.4f}" if math.isfinite(self.r_tilde) else "-"
        lines = [
            f"impact analysis: robot {r.name!r} ({inp.source})",
            f"  pose: base ({q[0]:g}, {q[1]:g}) m, {math.degrees(q[2]):g} deg; joints [{joints_deg}] deg; {rest}",
            f"  impact on link {k} at {inp.at} (link frame ({inp.point[0]:.4f}, {inp.point[1]:.4f}) m, "
            f"inertial ({self.point[0]:.4f}, {self.point[1]:.4f}) m)",
            f"  impulse {self.impulse_norm:.4g} N s along ({self.impulse[0] / self.impulse_norm:.4f}, "
            f"{self.impulse[1] / self.impulse_norm:.4f}), phi = {math.degrees(self.phi):.2f} deg from the "
            "joint-CM line" + (f"; mean force {self.impulse_norm / inp.duration:.4g} N over {inp.duration:g} s"
                               if math.isfinite(inp.duration) else ""),
            f"  link {k}: l_cop = {link.l_cop:.4f} m, C_MD = {link.c_md:.4f}; C_ID = {c_id}, r~ = {r_t}; "
            f"eq. (7) for link {k} alone: Omega~ = {self.omega_single:.4f}",
            f"  joints: {mode}",
            "",
            f"  {'joint':>5} {'mode':>9} {'N_x local':>11} {'N_y local':>11} {'Omega~':>9} {'Omega~':>9} "
            f"{'torque imp.':>12} {'rate jump':>11}",
            f"  {'':>5} {'':>9} {'N s':>11} {'N s':>11} {'exact':>9} {'eq. (7)':>9} {'N m s':>12} {'rad/s':>11}",
        ]
        shown = ("ic2",) * r.n if inp.joints == "ic2" else self.modes
        for i in range(r.n):
            lines.append(f"  {i + 1:>5} {shown[i]:>9} {self.N_local[0, i]:>11.4e} {self.N_local[1, i]:>11.4e} "
                         f"{self.omega[i]:>9.4f} {self.omega_eq7[i]:>9.4f} {self.T[i]:>12.4e} {self.dv[3 + i]:>11.4e}")
        lines += [
            "",
            f"  base velocity jump: ({self.dv[0]:.4e}, {self.dv[1]:.4e}) m/s, rate {self.dv[2]:.4e} rad/s",
        ]
        if len(self.dtau) > r.n:
            base = ", ".join(f"{nm} {x:.4e}" for nm, x in zip(_dof_names(r), self.dtau) if not nm.startswith("q"))
            lines.append(f"  base actuator impulses: {base} (N s / N m s)")
        lines += [
            f"  momentum jump: linear ({self.dp[0]:.4e}, {self.dp[1]:.4e}) N s, angular about the origin "
            f"{self.dL:.4e} N m s",
            f"  kinetic energy: {self.T_before:.6g} J before, {self.T_after:.6g} J after "
            f"(change {self.T_after - self.T_before:+.4e} J)",
            "  eq. (7) column: each link on a fixed joint (the paper's quasi-static assumption); "
            "exact: free-floating multibody impulse model",
        ]
        return "\n".join(lines)


def analyze(robot: Robot, inp: ImpactInput, mb: Multibody | None = None) -> AnalysisResult:
    """Evaluate the exact impulse model for ``inp`` on ``robot``.

    Parameters
    ----------
    robot : Robot
    inp : ImpactInput
        From :func:`impact_input` (or built directly).
    mb : Multibody, optional
        Reuse the Functions of an existing model of ``robot``.
    """
    mb = mb or Multibody(robot)
    f = mb.impact_analysis(inp.link, inp.joints)
    out = f(q=inp.q, v=inp.v, p=inp.point, P=inp.impulse, dtau=inp.dtau)
    a = {key: np.array(val, dtype=float) for key, val in out.items()}
    modes = ("actuated",) * robot.n if inp.joints == "ic2" else tuple(inp.joints)
    return AnalysisResult(
        robot=robot, input=inp, point=a["point"].ravel(), impulse=np.array(inp.impulse, dtype=float), modes=modes,
        dv=a["dv"].ravel(), N=a["N"].reshape(2, robot.n), N_local=a["N_local"].reshape(2, robot.n),
        T=a["T"].ravel(), omega=a["omega"].ravel(), omega_eq7=a["omega_eq7"].ravel(), lam=a["lam"].ravel(),
        dtau=a["dtau_applied"].ravel(), T_before=a["T_before"].item(), T_after=a["T_after"].item(),
        dp=a["dp"].ravel(), dL=a["dL"].item(), c_id=a["c_id"].item(), phi=a["phi"].item(),
        r_tilde=a["r_tilde"].item(), omega_single=a["omega_single"].item())


def analyze_file(path: str | Path, overrides: dict | None = None) -> AnalysisResult:
    """Load a problem file, apply ``overrides`` and analyse its impact."""
    pf = ProblemFile(path)
    return analyze(pf.robot, impact_input(pf, overrides))

