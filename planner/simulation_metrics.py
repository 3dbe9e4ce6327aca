"""What a simulation run reports about its impact: peak reactions by phase, reaction impulses and
Omega~ (eq. 9), base velocity jumps, actuator peaks, energy, saturation and contact figures.

"During the impact" is the first run of :attr:`~planner.vocabulary.Phase.IMPACT` samples (the
pulse window, or the first closed-contact interval); impulses over it come from the
integrator's own quadratures of the joint reactions and of the contact force, so they carry
the integrator's accuracy, not the output grid's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The phases a peak reaction is reported for, as key infixes (``peak_reaction_<phase>_N``).
PEAK_PHASES = ("pre_impact", "impact", "post_impact", "total")


@dataclass(frozen=True)
class SimulationMetrics:
    """Impact metrics of one run; every array in SI units, joints and actuators in robot order.

    ``to_dict()`` keys each per-joint quantity by the robot's joint names and each per-actuator
    one by ``<actuator>_<unit>`` (a thruster base mixes N and N m). Quantities of a run that
    never reached the impact are NaN.
    """

    joint_names: tuple[str, ...]
    actuator_keys: tuple[str, ...]
    peak_reaction_N: dict
    """Phase (:data:`PEAK_PHASES`) -> (n,) largest |N_i| in that phase, N."""
    peak_reaction_local_impact_N: np.ndarray
    """(n, 2) largest |local x| and |local y| of N_i during the impact, N (link i's frame)."""
    reaction_impulse_Ns: np.ndarray
    """(n, 2) integral of N_i over the impact, inertial, N s."""
    applied_impulse_Ns: np.ndarray
    """(2,) integral of the contact force over the impact, inertial, N s."""
    momentum_jump_Ns: np.ndarray
    """(2,) change of the robot's linear momentum over the impact, N s."""
    base_velocity_jump_m_s: np.ndarray
    """(2,) change of the base CM velocity over the impact, inertial, m/s."""
    base_rate_jump_rad_s: float
    """Change of the base rate over the impact, rad/s."""
    joint_rate_jump_rad_s: np.ndarray
    """(n,) change of the joint rates over the impact, rad/s."""
    peak_torque: np.ndarray
    """(na,) largest |tau| over the run (N m, N for a thruster force)."""
    peak_torque_impact: np.ndarray
    """(na,) largest |tau| during the impact."""
    kinetic_energy_change_J: float
    """Kinetic energy change over the impact, J."""
    saturated_fraction: float
    """Share of impact samples where some commanded effort exceeds its limit."""
    separation_velocity_m_s: float | None = None
    """Compliant contact only: rate of the gap at separation (> 0 separating), m/s (NaN: none)."""
    contact_duration_s: float | None = None
    """Compliant contact only: length of the first closed-contact interval, s."""

    @property
    def reaction_impulse_magnitude_Ns(self) -> np.ndarray:
        """(n,) |integral of N_i over the impact|, N s."""
        return np.linalg.norm(self.reaction_impulse_Ns, axis=1)

    @property
    def omega_tilde(self) -> np.ndarray:
        """(n,) Omega~_i = |reaction impulse_i| / |applied impulse| (eq. 9); NaN without an impulse."""
        P = float(np.linalg.norm(self.applied_impulse_Ns))
        return self.reaction_impulse_magnitude_Ns / P if P > 0 else np.full(len(self.joint_names), math.nan)

    def peak(self, phase: str) -> np.ndarray:
        """(n,) ``peak_reaction_<phase>_N``."""
        return self.peak_reaction_N[phase]

    def to_dict(self) -> dict:
        """JSON form (README "Outputs / simulate")."""
        def joints(a):
            return {j: _num(x) for j, x in zip(self.joint_names, np.asarray(a).tolist())}

        def acts(a):
            return {k: _num(x) for k, x in zip(self.actuator_keys, np.asarray(a).tolist())}

        out = {f"peak_reaction_{ph}_N": joints(self.peak_reaction_N[ph]) for ph in PEAK_PHASES}
        out.update({
            "peak_reaction_local_impact_N": joints(self.peak_reaction_local_impact_N),
            "reaction_impulse_Ns": joints(self.reaction_impulse_Ns),
            "reaction_impulse_magnitude_Ns": joints(self.reaction_impulse_magnitude_Ns),
            "omega_tilde": joints(self.omega_tilde),
            "applied_impulse_Ns": _num(self.applied_impulse_Ns.tolist()),
            "momentum_jump_Ns": _num(self.momentum_jump_Ns.tolist()),
            "base_velocity_jump_m_s": _num(self.base_velocity_jump_m_s.tolist()),
            "base_rate_jump_rad_s": _num(self.base_rate_jump_rad_s),
            "joint_rate_jump_rad_s": joints(self.joint_rate_jump_rad_s),
            "peak_torque": acts(self.peak_torque),
            "peak_torque_impact": acts(self.peak_torque_impact),
            "kinetic_energy_change_J": _num(self.kinetic_energy_change_J),
            "saturated_fraction": _num(self.saturated_fraction),
        })
        if self.separation_velocity_m_s is not None:
            out["separation_velocity_m_s"] = _num(self.separation_velocity_m_s)
            out["contact_duration_s"] = _num(self.contact_duration_s)
        return out


def _num(x):
    """JSON-safe number (or nested lists of them): NaN and inf become None."""
    if isinstance(x, list):
        return [_num(y) for y in x]
    x = float(x)
    return x if math.isfinite(x) else None


def impact_window(phase_is_impact: np.ndarray) -> tuple[int, int] | None:
    """First and last sample index of the first run of impact samples (None: no impact)."""
    idx = np.flatnonzero(phase_is_impact)
    if idx.size == 0:
        return None
    a = b = int(idx[0])
    while b + 1 < phase_is_impact.size and phase_is_impact[b + 1]:
        b += 1
    return a, b


def _peak(mag: np.ndarray, mask: np.ndarray) -> np.ndarray:
    if not mask.any():
        return np.full(mag.shape[0], math.nan)
    return mag[:, mask].max(axis=1)


def compute(robot, *, t, phase, N, N_local, IN, IF, p_lin, v, tau, tau_cmd, energy, limited: bool,
            separation=None) -> SimulationMetrics:
    """The metrics of one run.

    ``phase`` holds 0 / 1 / 2 (before, during, after the impact) per sample; ``N`` and ``N_local``
    are (2, n, samples); ``IN`` (2 n, samples) and ``IF`` (2, samples) the quadratures of the
    joint reactions and of the contact force; ``separation`` the gap rate per sample for a
    compliant contact (None for a pulse).
    """
    n, na = robot.n, len(robot.actuators)
    names, keys = robot.joint_names, tuple(a.key for a in robot.actuators)
    win = impact_window(phase == 1)
    mag = np.linalg.norm(N, axis=0)                     # n x samples
    peaks = {"pre_impact": _peak(mag, phase == 0), "impact": _peak(mag, phase == 1),
             "post_impact": _peak(mag, phase == 2), "total": mag.max(axis=1)}
    nan2, nann = np.full(2, math.nan), np.full(n, math.nan)
    peak_tau = np.abs(tau).max(axis=1) if tau.size else np.zeros(na)
    if win is None:
        return SimulationMetrics(names, keys, peaks, np.full((n, 2), math.nan), np.full((n, 2), math.nan),
                                 np.zeros(2), np.zeros(2), nan2, math.nan, nann, peak_tau, np.full(na, math.nan),
                                 math.nan, 0.0, None if separation is None else math.nan,
                                 None if separation is None else 0.0)
    a, b = win
    during = phase == 1
    dIN = (IN[:, b] - IN[:, a]).reshape(2, n, order="F").T
    sep = dur = None
    if separation is not None:
        after = np.flatnonzero((phase == 2) & (np.arange(phase.size) > b))
        sep = float(separation[after[0]]) if after.size else math.nan
        dur = float(t[b] - t[a])
    lim = np.array(robot.torque_limits).reshape(-1, 1)
    cmd = tau_cmd[:, during]
    sat = float(np.mean(np.any(np.abs(cmd) > lim * (1 + 1e-12), axis=0))) if limited and cmd.size else 0.0
    return SimulationMetrics(
        names, keys, peaks,
        peak_reaction_local_impact_N=np.abs(N_local[:, :, during]).max(axis=2).T,
        reaction_impulse_Ns=dIN,
        applied_impulse_Ns=IF[:, b] - IF[:, a],
        momentum_jump_Ns=p_lin[:, b] - p_lin[:, a],
        base_velocity_jump_m_s=v[0:2, b] - v[0:2, a],
        base_rate_jump_rad_s=float(v[2, b] - v[2, a]),
        joint_rate_jump_rad_s=v[3:, b] - v[3:, a],
        peak_torque=peak_tau,
        peak_torque_impact=np.abs(tau[:, during]).max(axis=1) if tau.size else np.zeros(na),
        kinetic_energy_change_J=float(energy[b] - energy[a]),
        saturated_fraction=sat,
        separation_velocity_m_s=sep, contact_duration_s=dur)
