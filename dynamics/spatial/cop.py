"""The 3-D Centre of Percussion of one link about its fixed revolute axis (README, "Spatial robots").

Frame {n, s, t}: t = the joint axis, n = the radial direction from the axis to
the CM, s = t x n (built by :func:`dynamics.percussion.nst_frame`); rho = the CM's
distance from the axis, r_t its station along it, I^c the inertia about the CM
in that frame. A zero-reaction impact (bearing force and moment both zero)
exists iff rho > 0 and I^c_st = 0: P along s on the line

    l_n = rho + I^c_tt / (m rho),   l_t = r_t - I^c_nt / (m rho),   any l_s,

and for rho > 0 a zero-FORCE impact always exists on the plane l_n above. The
paper's eq. (35) uses I^o_tt where I^c_tt is needed, rows 1-2 of eq. (31)
expand the wrong triple product, and its conditions (32)-(33) are not the
right ones (I^c_nt != 0 only shifts the line, r_t != 0 is allowed).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..percussion import nst_frame
from .model import SpatialLink


class LinkCop(NamedTuple):
    """CoP data of one link, in its own (joint) frame."""

    rho: float
    """Distance of the CM from the joint axis, m."""
    r_t: float
    """Station of the CM along the axis, m."""
    I_st: float
    """I^c_st, kg m^2 (zero for a zero-reaction CoP)."""
    exists: bool
    """A zero-reaction impact point exists (rho > 0 and I^c_st = 0)."""
    l_n: float
    """Distance of the zero-force plane (and the CoP line) from the axis, m (nan when rho = 0)."""
    l_t: float
    """Station of the CoP line along the axis, m (nan when rho = 0)."""
    point: tuple
    """Point of the CoP line at l_s = 0, link frame, m (nan when rho = 0)."""
    direction: tuple
    """Impulse direction s (unit, link frame)."""
    frame: tuple
    """Rows of R = [n s t] (columns n, s, t in link axes)."""


def link_cop(link: SpatialLink, *, rel_tol: float = 1e-9) -> LinkCop:
    """CoP of ``link`` about its own joint axis (see the module docstring)."""
    a = np.asarray(link.axis, float)
    a = a / np.linalg.norm(a)
    r = np.asarray(link.cm, float)
    r_t = float(r @ a)
    radial = r - r_t * a
    rho = float(np.linalg.norm(radial))
    Ic = np.asarray(link.inertia, float)
    scale = float(np.abs(Ic).max())
    nan3 = (math.nan,) * 3
    if rho <= 1e-12 * max(1.0, float(np.linalg.norm(r))):
        R = np.asarray(nst_frame(a))
        return LinkCop(0.0, r_t, math.nan, False, math.nan, math.nan, nan3, tuple(R[:, 1]), tuple(map(tuple, R)))
    R = np.asarray(nst_frame(a, radial))
    Ib = R.T @ Ic @ R
    m = link.mass
    l_n = rho + Ib[2, 2] / (m * rho)
    l_t = r_t - Ib[0, 2] / (m * rho)
    I_st = float(Ib[1, 2])
    point = l_n * R[:, 0] + l_t * R[:, 2]
    return LinkCop(rho, r_t, I_st, abs(I_st) <= rel_tol * scale, float(l_n), float(l_t),
                   tuple(float(x) for x in point), tuple(float(x) for x in R[:, 1]), tuple(map(tuple, R)))


def cop_summary(link: SpatialLink) -> str:
    """One line: where the link's CoP is, or why there is none."""
    c = link_cop(link)
    if c.rho == 0.0:
        return "no CoP: the CM lies on the joint axis (not even a zero-force plane)"
    pt = ", ".join(f"{x:.4g}" for x in c.point)
    s = ", ".join(f"{x:.3g}" for x in c.direction)
    if c.exists:
        return f"CoP line through ({pt}) m, impulse along s = ({s})"
    return (f"no zero-reaction CoP (I^c_st = {c.I_st:.3g} kg m^2); zero-force plane l_n = {c.l_n:.4g} m, "
            f"impulse along s = ({s})")


def eq35_printed_l_n(link: SpatialLink) -> float:
    """l_n as eq. (35) is printed, with I^o_tt in place of I^c_tt: rho + I^o_tt / (m rho)
    = l_n + rho (nan when rho = 0). Shown next to :func:`link_cop`'s corrected l_n."""
    c = link_cop(link)
    if c.rho == 0.0:
        return math.nan
    R = np.asarray(c.frame)
    I_tt = float(R[:, 2] @ np.asarray(link.inertia, float) @ R[:, 2])
    return c.rho + (I_tt + link.mass * c.rho ** 2) / (link.mass * c.rho)
