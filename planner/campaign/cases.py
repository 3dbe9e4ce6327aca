"""The fast path of a campaign: the exact impulse model evaluated on a batch of perturbed cases.

One case is the base problem's nominal impact (:class:`NominalImpact`) moved by one row of
:class:`planner.uncertainty.Samples`. The perturbation and the impact model are one CasADi
graph, the *case kernel*::

    case(z, theta, c) -> omega, N, dv, dv_base, dtau, dT, impulse, s, m_eff

``z`` holds the row's deviations in the fixed order :func:`z_names` (zero for an input that is
not uncertain), ``theta`` the case's robot parameter vector, ``c`` the nominal impact
(:func:`nominal_vector`). Inside, the existing parametric Functions of the robot's structure
(:func:`dynamics.multibody.parametric`, :func:`dynamics.spatial.parametric`) do the physics:
``impact_analysis(k, joints)`` (planar) or ``impact(k, modes)`` with the spatial ``ic2`` rule.
The kernel is mapped over a batch (``Function.map(batch, "serial")``), generated as C and
compiled once per robot structure, impacted link, joint modes, scaling and batch size through
:func:`planner.kernels.load_kernels` (``$PREIMPACT_CACHE``): a robot with other masses, another
plan or other spreads never recompiles, and every Dask worker loads the same library.

How each input moves the case (README, "Campaigns"):

* ``contact_along_m``, ``contact_across_m``: the contact point in the link frame moves along
  the link axis (planar local x; spatial the contact segment's direction) and across it (planar
  local y; spatial at the azimuth ``contact_across_azimuth_rad`` around that direction).
* ``direction_error_rad``: planar, the impulse direction turns by it (counter-clockwise);
  spatial, it tilts by that cone angle towards the azimuth ``direction_azimuth_rad``.
* ``start_s``: the impact comes that much later, at q + q'(q, v) dt (first order; quaternion
  renormalised); ``q_<joint>_rad``: joint angle deviations at the impact.
* ``impulse_rel``: |P| (1 + x). ``approach_velocity_rel`` and ``target_velocity_m_s``: |P| scales
  with the closing speed (v (1 + x) + dv) / v. With a :class:`Target`, |P| also scales with the
  effective mass of the pair, m_eff = 1 / (1 / m_robot + 1 / m_target + lever^2 / I_target), the
  robot's side computed exactly (the contact point's velocity jump per unit impulse along P
  under the joint modes): a plastic exchange of momentum P = m_eff v_rel, scaled to the nominal
  impulse (``target_mass_rel``, ``target_inertia_rel`` move the target's side).
* robot parameters: the case's ``theta``.
* ``duration_rel`` only acts in the time-domain cases.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from dynamics.errors import ConfigError
from planner.uncertainty import Samples, joint_names

#: The scalar deviations every case kernel takes, in this order, then ``q_<joint>_rad`` per joint.
Z_SCALARS = ("contact_along_m", "contact_across_m", "contact_across_azimuth_rad", "direction_error_rad",
             "direction_azimuth_rad", "impulse_rel", "start_s", "approach_velocity_rel", "target_mass_rel",
             "target_inertia_rel", "target_velocity_m_s")
#: Most cases in one batch (one mapped call; memory of the batch's inputs and outputs).
MAX_BATCH = 100_000
#: C compiler flags of the case kernels (the mapped loop runs the kernel many times: -O1 pays).
FLAGS = "-O1"


@dataclass(frozen=True)
class Target:
    """The struck body, for the momentum-exchange scaling of the impulse (module docstring)."""

    mass_kg: float
    """Target mass, kg."""
    inertia_kgm2: float = math.inf
    """Target inertia about its CM for the rotation the impulse causes, kg m^2 (inf: none)."""
    lever_m: float = 0.0
    """Distance from the target CM to the impulse line, m."""


@dataclass(frozen=True)
class NominalImpact:
    """The base problem's impact, around which a campaign draws its cases.

    ``robot`` is a planar :class:`dynamics.robot.Robot` or a
    :class:`dynamics.spatial.SpatialRobot`; ``q``, ``v`` its pre-impact state in model order.
    """

    robot: object
    q: tuple[float, ...]
    """Pre-impact coordinates (nq; m, rad; spatial: base position, quaternion xyzw, joints)."""
    v: tuple[float, ...]
    """Pre-impact velocities (nv; m/s, rad/s)."""
    link: int
    """Impacted link, 1-based."""
    point_m: tuple[float, ...]
    """Contact point in the impacted link's frame, m (2 planar, 3 spatial)."""
    direction: tuple[float, ...]
    """Impulse direction on the robot, inertial axes (normalised here)."""
    impulse_Ns: float
    """Impulse magnitude, N s."""
    joints: str | tuple[str, ...] = "free"
    """``free``, ``locked``, ``actuated``, ``ic2``, or one of free/locked/actuated per joint."""
    dtau_Nms: tuple[float, ...] | None = None
    """Applied actuator torque impulses (``robot.actuated`` order), N m s; None: zeros."""
    duration_s: float | None = None
    """Impact (pulse) duration, s: the time-domain cases' pulse; None: no time domain."""
    start_s: float = 0.0
    """Pulse start of the time-domain cases, s."""
    approach_speed_m_s: float | None = None
    """Closing speed at contact, m/s (needed by ``approach_velocity_rel`` and ``target_velocity_m_s``)."""
    target: Target | None = None
    """The struck body (momentum-exchange scaling), or None: the impulse is prescribed."""
    bounds: dict = field(default_factory=dict, compare=False, hash=False)
    """Guideline bounds of the base problem, e.g. ``{"omega_bound": (0.05, 0.05), "base_jump": 0.01}``."""
    source: str = "<NominalImpact>"

    @property
    def spatial(self) -> bool:
        return getattr(self.robot, "kind", "planar") == "spatial"

    @property
    def dim(self) -> int:
        return 3 if self.spatial else 2

    @property
    def scaled(self) -> bool:
        """The impulse follows the momentum exchange with a :class:`Target`."""
        return self.target is not None


def z_names(robot) -> tuple[str, ...]:
    """The deviations a case kernel of ``robot`` takes, in order (SI columns of :class:`Samples`)."""
    return Z_SCALARS + tuple(f"q_{j}_rad" for j in joint_names(robot))


def _modes(nom: NominalImpact):
    if nom.joints == "ic2":
        return "ic2"
    modes = (nom.joints,) * nom.robot.n if isinstance(nom.joints, str) else tuple(nom.joints)
    return modes


# ---------------------------------------------------------------------- nominal vector
def _frame_axes(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit vector ``a`` to a right-handed frame."""
    h = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, h)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def _along_axis(nom: NominalImpact) -> np.ndarray:
    """Unit vector 'along the link' in the link frame: planar local x; spatial the contact segment."""
    if not nom.spatial:
        return np.array([1.0, 0.0])
    link = nom.robot.links[nom.link - 1]
    a0, a1 = (np.asarray(x, float) for x in link.contact_segment)
    d = a1 - a0
    if np.linalg.norm(d) < 1e-12:
        d = np.asarray(link.next_xyz, float)
    if np.linalg.norm(d) < 1e-12:
        d = np.asarray(link.axis, float)
    return d / np.linalg.norm(d)


def nominal_layout(nom: NominalImpact) -> tuple[tuple[str, int], ...]:
    """The blocks of the kernel input ``c`` (name, size), in order: build ``c`` symbolically with
    ``ca.vertcat`` of these blocks to put the kernel inside an NLP (a robust plan's pose as q)."""
    r, d = nom.robot, nom.dim
    out = [("q", r.nq), ("v", r.nv), ("point_m", d), ("direction", d), ("impulse_Ns", 1), ("approach_speed_m_s", 1),
           ("target_mass_kg", 1), ("target_inertia_kgm2", 1), ("target_lever_m", 1), ("m_eff_nominal_kg", 1),
           ("dtau_Nms", len(r.actuated))]
    if nom.spatial:
        out += [("along_axis", 3), ("across_e1", 3), ("across_e2", 3), ("direction_w1", 3), ("direction_w2", 3)]
    return tuple(out)


def nominal_vector(nom: NominalImpact, m_eff_nominal: float = 1.0) -> np.ndarray:
    """The kernel input ``c``: q, v, p, u, |P|, v_app, m_t, I_t, lever, m_eff nominal, dtau, and
    (spatial) the along axis, its two normals and the direction's two normals."""
    r = nom.robot
    u = np.asarray(nom.direction, float)
    if u.size != nom.dim or not np.all(np.isfinite(u)) or np.linalg.norm(u) == 0:
        raise ConfigError(nom.source, "impact.direction", f"a non-zero {nom.dim}-vector", tuple(u))
    u = u / np.linalg.norm(u)
    dtau = np.zeros(len(r.actuated)) if nom.dtau_Nms is None else np.asarray(nom.dtau_Nms, float)
    t = nom.target
    parts = [np.asarray(nom.q, float), np.asarray(nom.v, float), np.asarray(nom.point_m, float), u,
             [nom.impulse_Ns, nom.approach_speed_m_s or 0.0,
              t.mass_kg if t else 1.0, (t.inertia_kgm2 if t and math.isfinite(t.inertia_kgm2) else 1.0),
              (t.lever_m if t and math.isfinite(t.inertia_kgm2) else 0.0), m_eff_nominal], dtau]
    if nom.spatial:
        a = _along_axis(nom)
        parts += [a, *_frame_axes(a), *_frame_axes(u)]
    return np.concatenate([np.ravel(np.asarray(p, float)) for p in parts])


# ---------------------------------------------------------------------- the kernel graph
def _multibody(robot):
    if getattr(robot, "kind", "planar") == "spatial":
        from dynamics.spatial import parametric  # noqa: PLC0415
    else:
        from dynamics.multibody import parametric  # noqa: PLC0415
    return parametric(robot)


def _response(mb, nom: NominalImpact, q, v, p, P, dtau, theta) -> dict:
    """The exact impulse model's answer to P at p (symbols), from the parametric Functions."""
    k, modes = nom.link, _modes(nom)
    if not nom.spatial:
        out = mb.impact_analysis(k, modes)(q=q, v=v, p=p, P=P, dtau=dtau, theta=theta)
        return {"omega": out["omega"], "N": out["N"], "dv": out["dv"],
                "dv_base": out["dv"][0:3], "dtau": out["dtau_applied"], "dT": out["T_after"] - out["T_before"]}
    n = nom.robot.n
    if modes == "ic2":
        dt = mb.ic2(q=q, p=p, P=P, theta=theta)["dtau"] + dtau
        out = mb.impact(k, ("actuated",) * n)(q=q, v=v, p=p, P=P, dtau=dt, theta=theta)
        applied = dt
    else:
        out = mb.impact(k, modes)(q=q, v=v, p=p, P=P, dtau=dtau, theta=theta)
        mask = [1.0 if d < 6 or modes[d - 6] == "actuated" else 0.0 for d in nom.robot.actuated]
        applied = ca.DM(mask) * dtau
    N = out["N"]
    Pn = ca.norm_2(P)
    omega = ca.vertcat(*[ca.norm_2(N[:, i]) for i in range(n)]) / Pn
    return {"omega": omega, "N": N, "dv": out["dv"], "dv_base": out["dv_base_world"], "dtau": applied,
            "dT": out["T_after"] - out["T_before"]}


OUTPUTS = ("omega", "N", "dv", "dv_base", "dtau", "dT", "impulse", "s", "m_eff")


def _perturbed(nom: NominalImpact, mb, z, theta, c) -> dict:
    """The case's impact inputs as expressions of z, theta and c (the module docstring's rules):
    q, v, p, u (unit direction), mag (|P| before the momentum-exchange scaling), s, the target's
    mt, It, lever, the nominal m_eff and dtau."""
    r = nom.robot
    Z = {name: z[i] for i, name in enumerate(z_names(r))}
    nq, nv, d, na = r.nq, r.nv, nom.dim, len(r.actuated)
    pos = [0]

    def take(m):
        a = pos[0]
        pos[0] += m
        return c[a:a + m]

    q0, v0, p0, u0 = take(nq), take(nv), take(d), take(d)
    P0, vapp, mt, It, lever, meff0 = (take(1) for _ in range(6))
    dtau = take(na)
    dq = ca.vertcat(*[Z[f"q_{j}_rad"] for j in joint_names(r)])
    along, across = Z["contact_along_m"], Z["contact_across_m"]
    if not nom.spatial:
        q = q0 + v0 * Z["start_s"]
        q = ca.vertcat(q[0:3], q[3:] + dq)
        p = p0 + ca.vertcat(along, across)
        e = Z["direction_error_rad"]
        u = ca.vertcat(ca.cos(e) * u0[0] - ca.sin(e) * u0[1], ca.sin(e) * u0[0] + ca.cos(e) * u0[1])
        s = p[0]
    else:
        ax, e1, e2, w1, w2 = take(3), take(3), take(3), take(3), take(3)
        q = q0 + mb.qdot(q=q0, v=v0, theta=theta)["dq"] * Z["start_s"]
        q = ca.vertcat(q[0:3], q[3:7] / ca.norm_2(q[3:7]), q[7:] + dq)
        az = Z["contact_across_azimuth_rad"]
        p = p0 + along * ax + across * (ca.cos(az) * e1 + ca.sin(az) * e2)
        dl, ps = Z["direction_error_rad"], Z["direction_azimuth_rad"]
        u = ca.cos(dl) * u0 + ca.sin(dl) * (ca.cos(ps) * w1 + ca.sin(ps) * w2)
        s = ca.dot(p, ax)
    speed = ca.if_else(vapp > 0, (vapp * (1 + Z["approach_velocity_rel"]) + Z["target_velocity_m_s"])
                       / ca.if_else(vapp > 0, vapp, 1), 1)
    return {"q": q, "v": v0, "p": p, "u": u, "mag": P0 * (1 + Z["impulse_rel"]) * speed, "s": s, "mt": mt,
            "It": It, "lever": lever, "meff0": meff0, "dtau": dtau, "Z": Z}


def _symbols(nom: NominalImpact):
    r = nom.robot
    return (ca.SX.sym("z", len(z_names(r))), ca.SX.sym("theta", r.parameter_count),
            ca.SX.sym("c", nominal_vector(nom).size))


def case_function(nom: NominalImpact) -> ca.Function:
    """The SX case kernel ``case(z, theta, c)`` of ``nom``'s structure, link, joint modes and scaling."""
    r = nom.robot
    mb = _multibody(r)
    z, theta, c = _symbols(nom)
    x = _perturbed(nom, mb, z, theta, c)
    q, p, u, mag, Z = x["q"], x["p"], x["u"], x["mag"], x["Z"]
    if nom.scaled:
        # the robot's inverse effective mass along u under the joint modes: velocity jump of the contact
        # point per unit impulse (the response is linear in P; dtau = 0 isolates it)
        unit = _response(mb, nom, q, x["v"], p, u, ca.DM.zeros(len(r.actuated)), theta)
        J = mb.point(nom.link)(q=q, p=p, theta=theta)["J"]
        inv_mr = ca.dot(u, J @ unit["dv"])
        inv_mt = 1 / (x["mt"] * (1 + Z["target_mass_rel"])) + x["lever"] ** 2 / (x["It"] * (1 + Z["target_inertia_rel"]))
        m_eff = 1 / (inv_mr + inv_mt)
        mag = mag * m_eff / x["meff0"]
    else:
        m_eff = ca.SX(0)
    out = _response(mb, nom, q, x["v"], p, mag * u, x["dtau"], theta)
    vals = [out["omega"], ca.reshape(out["N"], nom.dim * r.n, 1), out["dv"], out["dv_base"], out["dtau"], out["dT"],
            mag, x["s"], m_eff]
    return ca.Function("campaign_case", [z, theta, c], vals, ["z", "theta", "c"], list(OUTPUTS))


def _kernel_key(nom: NominalImpact, batch: int) -> tuple[str, str]:
    """Library tag and key: the structure, link, modes, scaling, batch and the graph's source code."""
    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256(repr((nom.robot.structure_key(), nom.link, _modes(nom), nom.scaled, batch, FLAGS,
                             ca.__version__)).encode())
    for path in [Path(__file__), *sorted((root / "dynamics").rglob("*.py"))]:
        h.update(path.read_bytes())
    return f"campaign_{'s' if nom.spatial else 'p'}{nom.robot.n}", h.hexdigest()[:16]


def batch_function(nom: NominalImpact, batch: int, *, compile: bool = True) -> ca.Function:
    """The case kernel mapped over ``batch`` cases (inputs z: nz x batch, theta: np x batch, c):
    compiled C from the cache (``compile=True``), or CasADi's virtual machine."""
    if not (isinstance(batch, int) and 1 <= batch <= MAX_BATCH):
        raise ConfigError(nom.source, "campaign.batch", f"an integer in [1, {MAX_BATCH}]", batch)
    from dynamics.store import STORE  # noqa: PLC0415

    tag, key = _kernel_key(nom, batch)

    def build(name: str) -> ca.Function:
        return case_function(nom).map(name, "serial", batch, [2], [])

    def load() -> ca.Function:
        if not compile:
            return build("campaign_batch")
        from planner.kernels import load_kernels  # noqa: PLC0415

        return load_kernels([(("campaign_batch",), FLAGS)], build, tag, key)[0]["campaign_batch"]

    return STORE.get("campaign_batch", (tag, key, compile), load)


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class CaseResults:
    """Per-case outputs of the impulse model (arrays, SI), rows in the order of the samples."""

    index: np.ndarray
    """Global case indices."""
    omega_tilde: np.ndarray
    """(N, n) Omega~ per joint."""
    reaction_impulse_Ns: np.ndarray
    """(N, n, dim) reaction impulses through the joints, inertial axes, N s."""
    dv: np.ndarray
    """(N, nv) velocity jumps in model order."""
    base_velocity_jump_m_s: np.ndarray
    """(N, dim) base velocity jump, inertial axes (planar: of the base CM; spatial: of the base frame origin)."""
    base_rate_jump_rad_s: np.ndarray
    """(N,) planar base rate jump, or (N, 3) spatial base angular velocity jump, inertial axes."""
    torque_impulse_Nms: np.ndarray
    """(N, n_act) applied actuator torque impulses."""
    kinetic_energy_change_J: np.ndarray
    impulse_Ns: np.ndarray
    """(N,) impulse magnitude of each case."""
    contact_s_m: np.ndarray
    """(N,) the contact point's coordinate along the link (planar local x; spatial along the segment)."""
    effective_mass_kg: np.ndarray
    """(N,) m_eff of the momentum exchange (0 when the impulse is prescribed)."""
    robot: object = field(repr=False, default=None)

    def __len__(self) -> int:
        return int(self.index.size)

    def columns(self) -> dict[str, np.ndarray]:
        """Named output columns (VOCAB key style)."""
        r = self.robot
        joints = joint_names(r)
        spatial = getattr(r, "kind", "planar") == "spatial"
        axes = "xyz" if spatial else "xy"
        out: dict[str, np.ndarray] = {}
        for i, j in enumerate(joints):
            out[f"omega_tilde_{j}"] = self.omega_tilde[:, i]
        out["omega_tilde_max"] = self.omega_tilde.max(axis=1)
        for i, j in enumerate(joints):
            for a, ax in enumerate(axes):
                out[f"reaction_impulse_{j}_{ax}_Ns"] = self.reaction_impulse_Ns[:, i, a]
        for a, ax in enumerate(axes):
            out[f"base_velocity_jump_{ax}_m_s"] = self.base_velocity_jump_m_s[:, a]
        out["base_velocity_jump_norm_m_s"] = np.linalg.norm(self.base_velocity_jump_m_s, axis=1)
        if spatial:
            for a, ax in enumerate(axes):
                out[f"base_angular_velocity_jump_{ax}_rad_s"] = self.base_rate_jump_rad_s[:, a]
            out["base_angular_velocity_jump_norm_rad_s"] = np.linalg.norm(self.base_rate_jump_rad_s, axis=1)
        else:
            out["base_rate_jump_rad_s"] = self.base_rate_jump_rad_s
        off = r.nv - r.n
        for i, j in enumerate(joints):
            out[f"joint_rate_jump_{j}_rad_s"] = self.dv[:, off + i]
        for a, name in enumerate(r.actuator_names):
            unit = "Ns" if (spatial and r.actuated[a] < 3) or (not spatial and r.actuated[a] < 2) else "Nms"
            out[f"torque_impulse_{_key(name)}_{unit}"] = self.torque_impulse_Nms[:, a]
        out["kinetic_energy_change_J"] = self.kinetic_energy_change_J
        out["impulse_Ns"] = self.impulse_Ns
        out["contact_s_m"] = self.contact_s_m
        if np.any(self.effective_mass_kg):
            out["effective_mass_kg"] = self.effective_mass_kg
        return out


def _key(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in str(name)).strip("_").lower() or "x"


def contact_range(nom: NominalImpact) -> tuple[float, float]:
    """Where a contact can lie along the impacted link, m: planar [0, length] from the joint;
    spatial the contact segment's extent along its direction."""
    if not nom.spatial:
        return 0.0, float(nom.robot.links[nom.link - 1].length)
    a = _along_axis(nom)
    a0, a1 = (np.asarray(x, float) @ a for x in nom.robot.links[nom.link - 1].contact_segment)
    return float(min(a0, a1)), float(max(a0, a1))


def check_contact(nom: NominalImpact, samples: Samples) -> None:
    """A contact moved off the link (beyond its tip, behind its joint) is no contact: ConfigError."""
    if "contact_along_m" not in samples.columns or samples.n == 0:
        return
    lo, hi = contact_range(nom)
    p = np.asarray(nom.point_m, float)
    s0 = float(p[0]) if not nom.spatial else float(p @ _along_axis(nom))
    along = np.asarray(samples["contact_along_m"])
    a, b = float(along.min()), float(along.max())
    if s0 + a < lo - 1e-12 or s0 + b > hi + 1e-12:
        raise ConfigError(nom.source, "uncertain.contact_along_m", f"deviations that keep the contact on link "
                          f"{nom.link} ([{lo:g}, {hi:g}] m along it; nominal {s0:.6g} m)",
                          f"a case at {s0 + (a if s0 + a < lo else b):.6g} m")


class CaseEvaluator:
    """Evaluates the cases of one nominal impact in batches of compiled, mapped kernel calls.

    Parameters
    ----------
    nominal : NominalImpact
    batch : int
        Cases per mapped call (the last call of :meth:`evaluate` is padded).
    compile : bool
        Compile the mapped kernel to C (cached by structure); False runs CasADi's VM (no compiler).

    >>> ev = CaseEvaluator(nominal, batch=256)
    >>> res = ev.evaluate(uncertainty.sample(1000, seed=1))
    >>> res.omega_tilde.shape
    (1000, 2)
    """

    def __init__(self, nominal: NominalImpact, *, batch: int = 1024, compile: bool = True):
        self.nominal = nominal
        self.robot = nominal.robot
        self.batch = batch
        self.f = batch_function(nominal, batch, compile=compile)
        self.z_names = z_names(self.robot)
        self.m_eff_nominal = 1.0
        if nominal.scaled:
            # the nominal effective mass (the impulse is scaled to the nominal case's)
            self.c = nominal_vector(nominal, 1.0)
            self.m_eff_nominal = float(self._call(np.zeros((1, len(self.z_names))),
                                                  np.asarray([self.robot.parameter_values()], float))["m_eff"][0])
        self.c = nominal_vector(nominal, self.m_eff_nominal)

    def z_matrix(self, samples: Samples) -> np.ndarray:
        """(N, nz) deviations in kernel order (zeros for the inputs that are not uncertain)."""
        nom, spatial = self.nominal, self.nominal.spatial
        needs_speed = [c for c in ("approach_velocity_rel", "target_velocity_m_s") if c in samples.columns]
        if needs_speed and not (nom.approach_speed_m_s and nom.approach_speed_m_s > 0):
            raise ConfigError(nom.source, f"uncertain.{needs_speed[0]}", "a base problem with an approach speed "
                              "(target.approach_speed_m_s of a plan problem, or campaign.approach_speed_m_s)",
                              nom.approach_speed_m_s)
        needs_target = [c for c in ("target_mass_rel", "target_inertia_rel") if c in samples.columns]
        if needs_target and nom.target is None:
            raise ConfigError(nom.source, f"uncertain.{needs_target[0]}", "a campaign.target (mass_kg, "
                              "inertia_kgm2, lever_m) to perturb", None)
        check_contact(nom, samples)
        z = np.zeros((samples.n, len(self.z_names)))
        for i, name in enumerate(self.z_names):
            if name in samples.columns:
                z[:, i] = samples[name]
        if not spatial:
            for name in ("contact_across_azimuth_rad", "direction_azimuth_rad"):
                z[:, self.z_names.index(name)] = 0.0
        return z

    def _call(self, z: np.ndarray, theta: np.ndarray) -> dict[str, np.ndarray]:
        """Kernel outputs for the rows of z and theta (any count: batched, the last call padded)."""
        n = z.shape[0]
        B = self.batch
        chunks: dict[str, list] = {k: [] for k in OUTPUTS}
        for a in range(0, n, B):
            b = min(n, a + B)
            zb, tb = z[a:b], theta[a:b]
            if b - a < B:  # pad with the last row: the mapped call has a fixed width
                pad = B - (b - a)
                zb = np.vstack([zb, np.repeat(zb[-1:], pad, 0)])
                tb = np.vstack([tb, np.repeat(tb[-1:], pad, 0)])
            out = self.f(zb.T, tb.T, self.c)
            for k, val in zip(OUTPUTS, out):
                chunks[k].append(np.asarray(val)[:, : b - a].T)
        return {k: (np.vstack(v) if v else np.zeros((0, 1)))[:, 0] if k in ("dT", "impulse", "s", "m_eff")
                else (np.vstack(v) if v else np.zeros((0, 0))) for k, v in chunks.items()}

    def evaluate(self, samples: Samples) -> CaseResults:
        """The impulse model on every case of ``samples``."""
        z = self.z_matrix(samples)
        theta = samples.theta()
        out = self._call(z, theta)
        r, d = self.robot, self.nominal.dim
        n = r.n
        N = out["N"].reshape(-1, n, d)
        if self.nominal.spatial:
            vb, wb = out["dv_base"][:, 0:3], out["dv_base"][:, 3:6]
        else:
            vb, wb = out["dv_base"][:, 0:2], out["dv_base"][:, 2]
        return CaseResults(np.asarray(samples.index), out["omega"], N, out["dv"], vb, wb, out["dtau"], out["dT"],
                           out["impulse"], out["s"], out["m_eff"], r)

    def nominal_case(self) -> dict[str, np.ndarray]:
        """The kernel's outputs at the nominal case (z = 0, the nominal robot)."""
        return self._call(np.zeros((1, len(self.z_names))), np.asarray([self.robot.parameter_values()], float))


def case_inputs(nom: NominalImpact, z_row, theta_row) -> dict:
    """One case's impact inputs by the kernel's own perturbation graph, for checks and for the
    time-domain cases: ``{"q", "p", "u", "impulse"}`` as arrays (``impulse`` before the
    momentum-exchange scaling: with a Target, take the kernel's ``impulse_Ns``)."""
    from dynamics.store import STORE  # noqa: PLC0415

    def build() -> ca.Function:
        z, theta, c = _symbols(nom)
        x = _perturbed(nom, _multibody(nom.robot), z, theta, c)
        return ca.Function("campaign_case_inputs", [z, theta, c], [x["q"], x["p"], x["u"], x["mag"]],
                           ["z", "theta", "c"], ["q", "p", "u", "impulse"])

    f = STORE.get("campaign_case_inputs", (nom.robot.structure_key(), nom.link, nom.spatial), build)
    out = f(z=np.asarray(z_row, float), theta=np.asarray(theta_row, float), c=nominal_vector(nom))
    return {k: np.asarray(v).ravel() for k, v in out.items()}


def evaluate(nominal: NominalImpact, samples: Samples, *, batch: int = 1024, compile: bool = True) -> CaseResults:
    """:meth:`CaseEvaluator.evaluate` in one call."""
    return CaseEvaluator(nominal, batch=batch, compile=compile).evaluate(samples)
