"""Joint friction models of the simulated plant (symbolic, CasADi SX).

Two models, both per joint and acting on the relative joint rate qd_i:

``smooth``   Coulomb friction smoothed by tanh plus viscous friction,
             tau_f = F_c tanh(qd / eps) + b qd.
             The tanh keeps the right-hand side smooth, so an adaptive integrator needs no
             stick-slip events; eps (rad/s) sets how fast the sign flips.
``lugre``    The LuGre bristle model (Astrom & Canudas-de-Wit 2008): an internal state z per joint,
             dz/dt = qd - sigma0 |qd| z / g(qd),  g(qd) = F_c + (F_s - F_c) exp(-(qd/v_s)^2),
             tau_f = sigma0 z + sigma1 dz/dt + b qd.

The friction torque opposes the motion: it enters the joint's generalized force as -tau_f.
IC2's friction compensation (eq. 54) evaluates the same model on the measured rates
(scaled by ``Friction.compensation``; 1 = ideal, as in the paper's Fig. 11).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from dynamics.errors import ConfigError

FRICTION_MODELS = ("none", "smooth", "lugre")


@dataclass(frozen=True)
class Friction:
    """Joint friction parameters (the same for every joint).

    Attributes
    ----------
    model : str
        ``none``, ``smooth`` or ``lugre``.
    coulomb : float
        Coulomb level F_c, N m.
    viscous : float
        Viscous coefficient b, N m s/rad.
    eps : float
        tanh smoothing rate of the ``smooth`` model, rad/s.
    stiction : float
        Static level F_s >= F_c of the LuGre model, N m.
    stribeck : float
        Stribeck velocity v_s of the LuGre model, rad/s.
    sigma0, sigma1 : float
        LuGre bristle stiffness (N m/rad) and damping (N m s/rad).
    compensation : float
        Fraction of the model the IC2 / CTC friction compensation (eq. 54) cancels.
    """

    model: str = "none"
    coulomb: float = 0.0
    viscous: float = 0.0
    eps: float = 1e-3
    stiction: float = 0.0
    stribeck: float = 0.01
    sigma0: float = 1e4
    sigma1: float = 30.0
    compensation: float = 1.0
    source: str = "<Friction>"

    def __post_init__(self):
        if self.model not in FRICTION_MODELS:
            raise ConfigError(self.source, "friction.model", "one of " + ", ".join(FRICTION_MODELS), self.model)
        for name in ("coulomb", "viscous", "stiction", "compensation"):
            v = getattr(self, name)
            if not v >= 0:
                raise ConfigError(self.source, f"friction.{name}", "a non-negative number", v)
        for name in ("eps", "stribeck", "sigma0", "sigma1"):
            v = getattr(self, name)
            if not v > 0:
                raise ConfigError(self.source, f"friction.{name}", "a positive number", v)
        if self.model == "lugre" and self.stiction < self.coulomb:
            raise ConfigError(self.source, "friction.stiction", f"a static level >= coulomb ({self.coulomb:g} N m)",
                              self.stiction)

    @property
    def n_states(self) -> int:
        """Internal states per joint (1 for LuGre, else 0)."""
        return 1 if self.model == "lugre" else 0


def friction_torque(fr: Friction, qd, z=None):
    """Friction torque per joint (opposing qd) and the LuGre state rate.

    Parameters
    ----------
    fr : Friction
    qd : SX (n)
        Relative joint rates, rad/s.
    z : SX (n) or None
        LuGre bristle deflections, rad (only for ``lugre``).

    Returns
    -------
    tau_f : SX (n)
        Friction torque, N m; the joint's generalized force gets -tau_f.
    zdot : SX (n) or None
        dz/dt for ``lugre``, else None.
    """
    if fr.model == "none":
        return ca.SX.zeros(qd.shape[0]), None
    if fr.model == "smooth":
        return fr.coulomb * ca.tanh(qd / fr.eps) + fr.viscous * qd, None
    g = (fr.coulomb + (fr.stiction - fr.coulomb) * ca.exp(-(qd / fr.stribeck) ** 2)) / fr.sigma0
    # g -> 0 when F_c = F_s = 0: a frictionless LuGre joint keeps z at zero.
    zdot = qd - ca.fabs(qd) * z / ca.fmax(g, 1e-12)
    zdot = ca.if_else(g > 0, zdot, -z * 1e3)
    return fr.sigma0 * z + fr.sigma1 * zdot + fr.viscous * qd, zdot


def friction_estimate(fr: Friction, qd, z=None):
    """The compensation torque n_fr of eq. (54): the model on the measured rates, scaled.

    For LuGre the controller is given the plant's bristle state (an ideal observer).
    """
    tau_f, _ = friction_torque(fr, qd, z)
    return fr.compensation * tau_f


#: Parameters of ``simulation.friction`` per key: (kind of number, unit, must be positive).
FRICTION_KEYS = {
    "coulomb": ("torque", "N m", False), "viscous": ("gain", "N m s/rad", False),
    "eps": ("rate_rad", "rad/s", True), "stiction": ("torque", "N m", False),
    "stribeck": ("rate_rad", "rad/s", True), "sigma0": ("gain", "N m/rad", True),
    "sigma1": ("gain", "N m s/rad", True), "compensation": ("ratio", "-", False)}
#: The parameters each model uses (the others are refused for it).
MODEL_KEYS = {"none": (), "smooth": ("coulomb", "viscous", "eps", "compensation"),
              "lugre": ("coulomb", "viscous", "stiction", "stribeck", "sigma0", "sigma1", "compensation")}


def friction_from_node(node) -> Friction:
    """The ``simulation.friction`` block (README "simulation:"); ``Friction()`` (none) when absent.

    With the block, the model defaults to ``smooth``; a parameter of another model is refused."""
    if node is None:
        return Friction()
    node.mapping()
    src = node.source
    model = node.child("model", "smooth").string(FRICTION_MODELS)
    kw = {"model": model}
    for key, (kind, unit, pos) in FRICTION_KEYS.items():
        if key not in MODEL_KEYS[model]:
            node.reject(key, f"for friction model {model} (it uses {', '.join(MODEL_KEYS[model]) or 'no parameters'})")
            continue
        c = node.optional(key)
        if c is not None:
            kw[key] = c.number(kind, unit=unit, positive=pos, nonneg=True, hi=10.0 if key == "compensation" else None)
    node.done()
    if model == "lugre" and kw.get("stiction", 0.0) < kw.get("coulomb", 0.0):
        raise node.child("stiction", 0.0).error(f"a static level >= coulomb ({kw['coulomb']:g} N m) in N m")
    return Friction(source=src, **kw)
