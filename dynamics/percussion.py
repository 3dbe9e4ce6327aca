"""Closed-form Centre of Percussion (CoP) theory of a single rigid body.

A body turns about a fixed joint (a revolute joint in the plane, a spherical
joint in space) and is struck by an impulse. This module gives the quantities
of Sections 2-3 of the source paper (Paraskevas & Papadopoulos, *Parametric
sensitivity and control of on-orbit manipulators during impacts using the
Centre of Percussion concept*), cited below as "eq. (n)". Where the paper's
printed text is wrong, the corrected form is used and the correction is noted
in the docstring (the physics notes shipped with the paper are summarised in README.md, "How the physics is checked").

Symbolic and numeric use
------------------------
Every public function accepts either numbers or CasADi symbols:

* numbers in, numbers out: Python/NumPy scalars (or 1x1 ``casadi.DM``) give a
  ``float``; NumPy arrays are broadcast element-wise by the planar functions
  and give ``numpy.ndarray``; the 3D functions give ``float`` for scalars and
  ``ndarray`` for vectors and matrices;
* a ``casadi.SX`` or ``casadi.MX`` anywhere in the arguments gives an
  expression of that type, ready for an optimisation problem. Input checks
  that need a value (and raise :class:`PercussionError`) are then skipped.

Vectors are 3-vectors (a NumPy array of shape ``(3,)`` or a 3x1 CasADi
column); matrices are 3x3.

Conventions
-----------
Planar: ``r_cm`` is the joint-to-CM distance along the link axis, ``l`` the
joint-to-impact-point distance along the same axis, ``phi`` the angle between
the impact line and the axis (``pi/2`` is a normal impact). Distances in m,
masses in kg, inertias in kg m^2, angles in rad. ``Omega~`` is the reaction
impulse at the joint divided by the impact impulse (eq. 9), dimensionless.
"""

from __future__ import annotations

import functools
import inspect
import math
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from .errors import PreimpactError

__all__ = [
    "PercussionError",
    "polar_inertia",
    "r_cop",
    "l_cop",
    "c_id",
    "c_md",
    "r_tilde",
    "omega_tilde",
    "phi_min",
    "c_id_max",
    "c_id_range",
    "d_omega_d_phi",
    "d_omega_d_cid",
    "OMEGA_TILDE_FN",
    "OMEGA_TILDE_SENSITIVITY_FN",
    "parallel_axis_3d",
    "instantaneous_axis",
    "nst_frame",
    "l_cop_3d",
    "CopResiduals",
    "cop_residuals_3d",
    "c_id_t",
    "c_md_t",
    "r_tilde_t",
]


class PercussionError(PreimpactError):
    """A numeric input for which the requested CoP quantity does not exist.

    Raised only when the inputs are numbers; symbolic (CasADi SX/MX) inputs are
    never checked, since their values are unknown when the expression is built.
    """


# ---------------------------------------------------------------------------
# numeric / symbolic plumbing
# ---------------------------------------------------------------------------

_SYMBOLIC = (ca.SX, ca.MX)

# Slack on the radicand W^2 - cos^2(phi) of eq. (39) (both terms are <= 1 when
# an answer exists), so that phi = phi_min(W) computed in floating point is
# still accepted; a few ulps of 1.
_RADICAND_SLACK = 16.0 * np.finfo(float).eps


def _is_symbolic(values) -> bool:
    return any(isinstance(v, _SYMBOLIC) for v in values)


def _to_casadi(value):
    """Arrays and lists become DM, so they never meet SX/MX through NumPy operators; scalars stay float."""
    if value is None or isinstance(value, (ca.SX, ca.MX, ca.DM)):
        return value
    array = np.asarray(value, dtype=float)
    return float(array) if array.ndim == 0 else ca.DM(array)


def _numeric_array(value) -> np.ndarray:
    """A numeric argument as an ndarray; a 1x1 DM counts as a scalar."""
    if isinstance(value, ca.DM):
        return np.asarray(float(value)) if value.is_scalar() else np.array(value, dtype=float)
    return np.asarray(value, dtype=float)


def _as_float(value):
    """A numeric scalar result (float or 1x1 DM), or a tuple of them, as float."""
    if isinstance(value, tuple):
        return tuple(_as_float(v) for v in value)
    return float(value)


def _as_numpy(value):
    """A numeric result of the 3D functions: 1x1 -> float, column -> (n,), matrix -> (n, m)."""
    if isinstance(value, tuple):
        converted = [_as_numpy(v) for v in value]
        return type(value)(*converted) if hasattr(value, "_fields") else tuple(converted)
    if isinstance(value, ca.DM):
        if value.is_scalar():
            return float(value)
        array = np.array(value, dtype=float)
        return array.ravel() if value.is_column() else array
    return float(value)


def _bound_args(signature: inspect.Signature, args, kwargs) -> list:
    bound = signature.bind(*args, **kwargs)
    bound.apply_defaults()
    return list(bound.args)


def _elementwise(fn):
    """Run a scalar law on floats, NumPy arrays (broadcast) or CasADi symbols.

    The wrapped body sees either Python floats or CasADi objects, never arrays,
    so it may check float inputs with plain comparisons.
    """
    signature = inspect.signature(fn)

    def scalar_call(*values):
        return _as_float(fn(*(float(v) for v in values)))

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        values = _bound_args(signature, args, kwargs)
        if _is_symbolic(values):
            return fn(*(_to_casadi(v) for v in values))
        arrays = [_numeric_array(v) for v in values]
        if all(a.ndim == 0 for a in arrays):
            return scalar_call(*arrays)
        return np.vectorize(scalar_call)(*arrays)

    return wrapper


def _spatial(fn):
    """Run a 3D law on NumPy arrays or CasADi symbols.

    The wrapped body sees CasADi objects (DM for numbers; plain floats may
    remain among symbols) and checks values only through helpers such as
    ``_is_zero`` that skip symbols.
    """
    signature = inspect.signature(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        values = _bound_args(signature, args, kwargs)
        symbolic = _is_symbolic(values)
        if symbolic:
            return fn(*(_to_casadi(v) for v in values))
        numeric = [v if v is None or isinstance(v, ca.DM) else ca.DM(np.asarray(v, dtype=float)) for v in values]
        return _as_numpy(fn(*numeric))

    return wrapper


def _column3(v):
    """A 3-vector as a 3x1 column (accepts 1x3 rows too)."""
    if v.numel() != 3:
        raise PercussionError(f"expected a 3-vector, got shape {v.shape}")
    return ca.reshape(v, 3, 1)


def _matrix3(a):
    if a.shape != (3, 3):
        raise PercussionError(f"expected a 3x3 matrix, got shape {a.shape}")
    return a


def _check_body(mass, inertia, *, where: str) -> None:
    """Value checks on a numeric body; no-op on symbols."""
    if not isinstance(mass, _SYMBOLIC) and not float(mass) > 0.0:
        raise PercussionError(f"{where}: mass must be > 0 kg, got {float(mass)!r}")
    if not isinstance(inertia, _SYMBOLIC) and not float(inertia) >= 0.0:
        raise PercussionError(f"{where}: inertia must be >= 0 kg m^2, got {float(inertia)!r}")


def _is_zero(value) -> bool:
    """True for a numeric value equal to 0; False for symbols."""
    return not isinstance(value, _SYMBOLIC) and float(value) == 0.0


# ---------------------------------------------------------------------------
# planar body on a fixed revolute joint (Section 2.3)
# ---------------------------------------------------------------------------


@_elementwise
def polar_inertia(mass, inertia_cm, r_cm):
    """Polar inertia about the joint axis, eq. (4): ``I_o = I_c + m r_cm^2``.

    Parameters
    ----------
    mass : float or casadi.SX/MX
        Body mass m, kg (> 0).
    inertia_cm : float or casadi.SX/MX
        Inertia about the CM, about the joint-axis direction, I_c, kg m^2 (>= 0).
    r_cm : float or casadi.SX/MX
        Joint-to-CM distance, m.

    Returns
    -------
    float or casadi.SX/MX
        I_o, kg m^2.
    """
    _check_body(mass, inertia_cm, where="polar_inertia")
    return inertia_cm + mass * r_cm**2


@_elementwise
def r_cop(mass, inertia_cm, r_cm):
    """CM-to-CoP distance, eq. (12): ``r_cop = I_c / (m r_cm)``.

    Parameters
    ----------
    mass : float or casadi.SX/MX
        Body mass m, kg.
    inertia_cm : float or casadi.SX/MX
        Inertia about the CM, I_c, kg m^2.
    r_cm : float or casadi.SX/MX
        Joint-to-CM distance, m (non-zero).

    Returns
    -------
    float or casadi.SX/MX
        r_cop, m, measured from the CM away from the joint.

    Raises
    ------
    PercussionError
        For numeric ``r_cm == 0``: a body balanced on its joint has no CoP
        (r_cop -> infinity, Section 2.3).
    """
    _check_body(mass, inertia_cm, where="r_cop")
    if _is_zero(r_cm):
        raise PercussionError("r_cop: r_cm = 0, a body balanced on its joint has no centre of percussion")
    return inertia_cm / (mass * r_cm)


@_elementwise
def l_cop(mass, inertia_cm, r_cm):
    """Joint-to-CoP distance, eqs. (5) and (12): ``l_cop = r_cm + I_c / (m r_cm)``.

    Parameters
    ----------
    mass : float or casadi.SX/MX
        Body mass m, kg.
    inertia_cm : float or casadi.SX/MX
        Inertia about the CM, I_c, kg m^2.
    r_cm : float or casadi.SX/MX
        Joint-to-CM distance, m (non-zero).

    Returns
    -------
    float or casadi.SX/MX
        l_cop, m.

    Raises
    ------
    PercussionError
        For numeric ``r_cm == 0`` (see :func:`r_cop`).
    """
    return r_cm + r_cop(mass, inertia_cm, r_cm)


@_elementwise
def c_id(mass, inertia_cm, r_cm, l):
    """Coefficient of Impact Design, eq. (8): ``C_ID = l r_cm m / I_o``.

    Equals 1 exactly when the impact point is the CoP (``l = l_cop``).

    Parameters
    ----------
    mass : float or casadi.SX/MX
        Body mass m, kg.
    inertia_cm : float or casadi.SX/MX
        Inertia about the CM, I_c, kg m^2.
    r_cm : float or casadi.SX/MX
        Joint-to-CM distance, m.
    l : float or casadi.SX/MX
        Joint-to-impact-point distance along the axis, m.

    Returns
    -------
    float or casadi.SX/MX
        C_ID, dimensionless.

    Raises
    ------
    PercussionError
        For a numeric body with ``I_o = 0`` (point mass on the joint).
    """
    inertia_o = polar_inertia(mass, inertia_cm, r_cm)
    if _is_zero(inertia_o):
        raise PercussionError("c_id: polar inertia I_o = 0 (a point mass sitting on the joint)")
    return l * r_cm * mass / inertia_o


@_elementwise
def c_md(mass, inertia_cm, r_cm):
    """Coefficient of Mass Distribution, eq. (41): ``C_MD = I_c / I_o``, in [0, 1].

    Parameters
    ----------
    mass : float or casadi.SX/MX
        Body mass m, kg.
    inertia_cm : float or casadi.SX/MX
        Inertia about the CM, I_c, kg m^2.
    r_cm : float or casadi.SX/MX
        Joint-to-CM distance, m.

    Returns
    -------
    float or casadi.SX/MX
        C_MD, dimensionless.

    Raises
    ------
    PercussionError
        For a numeric body with ``I_o = 0``.
    """
    inertia_o = polar_inertia(mass, inertia_cm, r_cm)
    if _is_zero(inertia_o):
        raise PercussionError("c_md: polar inertia I_o = 0 (a point mass sitting on the joint)")
    return inertia_cm / inertia_o


@_elementwise
def r_tilde(mass, inertia_cm, r_cm, l):
    """Non-dimensional offset of the impact point from the CoP, eq. (36).

    ``r~ = (l - l_cop) / r_cop``; negative towards the CM. With it
    ``C_ID = 1 + C_MD r~`` (eq. 40).

    Parameters
    ----------
    mass : float or casadi.SX/MX
        Body mass m, kg.
    inertia_cm : float or casadi.SX/MX
        Inertia about the CM, I_c, kg m^2 (> 0 for numbers).
    r_cm : float or casadi.SX/MX
        Joint-to-CM distance, m (non-zero).
    l : float or casadi.SX/MX
        Joint-to-impact-point distance, m.

    Returns
    -------
    float or casadi.SX/MX
        r~, dimensionless.

    Raises
    ------
    PercussionError
        For numeric ``r_cm == 0`` or ``I_c == 0`` (then r_cop is 0 or undefined).
    """
    distance = r_cop(mass, inertia_cm, r_cm)
    if _is_zero(distance):
        raise PercussionError("r_tilde: I_c = 0 makes r_cop = 0, so the offset cannot be scaled by it")
    return (l - (r_cm + distance)) / distance


@_elementwise
def omega_tilde(c_id, phi):
    """Non-dimensional joint reaction impulse on a fixed pivot, eqs. (7) and (9).

    Eq. (7) reads ``Omega~^2 = 1 + (C_ID^2 - 2 C_ID) sin^2 phi``. Expanding
    shows it equals ``cos^2 phi + (1 - C_ID)^2 sin^2 phi``: the reaction's
    components along and across the link. That sum of squares is what is
    evaluated, so the radicand is never negative by rounding and its
    derivatives are finite everywhere except at the single zero
    ``C_ID = 1, phi = pi/2 (mod pi)``, where ``Omega~`` has a cone-shaped
    minimum and automatic differentiation returns NaN.

    Parameters
    ----------
    c_id : float or casadi.SX/MX
        Coefficient of Impact Design (eq. 8), dimensionless.
    phi : float or casadi.SX/MX
        Impact angle between the impact line and the link axis, rad.

    Returns
    -------
    float or casadi.SX/MX
        Omega~ = |Omega_N| / |Omega_imp| >= 0, dimensionless.
    """
    return ca.sqrt(ca.cos(phi) ** 2 + ((1 - c_id) * ca.sin(phi)) ** 2)


@_elementwise
def phi_min(omega_bound):
    """Smallest impact angle meeting a reaction bound, for an impact at the CoP, eq. (37).

    With ``C_ID = 1`` eq. (7) gives ``Omega~ = |cos phi|``, so eq. (37)
    ``phi_min = asin(sqrt(1 - W^2))`` is ``acos(W)`` on [0, pi/2]; the ``acos``
    form is evaluated (better conditioned for small W). For ``W >= 1`` every
    angle meets the bound and 0 is returned.

    Parameters
    ----------
    omega_bound : float or casadi.SX/MX
        Bound W on Omega~, dimensionless (>= 0).

    Returns
    -------
    float or casadi.SX/MX
        phi_min in [0, pi/2], rad. The admissible angles are
        ``phi_min <= phi <= pi - phi_min``.

    Raises
    ------
    PercussionError
        For a numeric negative bound.
    """
    if not isinstance(omega_bound, _SYMBOLIC) and not omega_bound >= 0.0:
        raise PercussionError(f"phi_min: the reaction bound must be >= 0, got {omega_bound!r}")
    return ca.acos(ca.fmin(omega_bound, 1.0))


@_elementwise
def c_id_max(omega_bound):
    """Extreme admissible C_ID for a normal impact, eq. (38): ``1 -/+ W``.

    Parameters
    ----------
    omega_bound : float or casadi.SX/MX
        Bound W on Omega~, dimensionless (>= 0).

    Returns
    -------
    tuple
        ``(C_ID_max^-, C_ID_max^+) = (1 - W, 1 + W)``, dimensionless.

    Raises
    ------
    PercussionError
        For a numeric negative bound.
    """
    if not isinstance(omega_bound, _SYMBOLIC) and not omega_bound >= 0.0:
        raise PercussionError(f"c_id_max: the reaction bound must be >= 0, got {omega_bound!r}")
    return (1 - omega_bound, 1 + omega_bound)


@_elementwise
def c_id_range(phi, omega_bound):
    """Admissible C_ID interval at impact angle ``phi`` for ``Omega~ <= W``, eq. (39) corrected.

    The printed eq. (39) has the wrong sign under the root. Solving eq. (7)
    for C_ID gives ``C_ID = 1 +/- sqrt(1 + (W^2 - 1) / sin^2 phi)``, evaluated
    here as ``1 +/- sqrt(W^2 - cos^2 phi) / |sin phi|`` (same value, no
    cancellation). The interval is real iff ``|cos phi| <= W``, i.e.
    ``phi_min <= phi <= pi - phi_min`` (eq. 37).

    Parameters
    ----------
    phi : float or casadi.SX/MX
        Impact angle between the impact line and the link axis, rad.
    omega_bound : float or casadi.SX/MX
        Bound W on Omega~, dimensionless (>= 0).

    Returns
    -------
    tuple
        ``(low, high)``, dimensionless; ``Omega~ <= W`` exactly for C_ID in
        [low, high]. For numbers with ``sin phi == 0`` and ``W >= 1`` every
        C_ID qualifies and ``(-inf, inf)`` is returned. Symbolic inputs outside
        the domain give NaN.

    Raises
    ------
    PercussionError
        For numbers with no real solution (the angle is closer to the link
        axis than phi_min), or a negative bound.
    """
    if _is_symbolic((phi, omega_bound)):
        half_width = ca.sqrt(omega_bound**2 - ca.cos(phi) ** 2) / ca.fabs(ca.sin(phi))
        return (1 - half_width, 1 + half_width)
    if not omega_bound >= 0.0:
        raise PercussionError(f"c_id_range: the reaction bound must be >= 0, got {omega_bound!r}")
    radicand = omega_bound**2 - math.cos(phi) ** 2
    if radicand < 0.0:
        if radicand < -_RADICAND_SLACK:
            raise PercussionError(
                f"c_id_range: no C_ID gives Omega~ <= {omega_bound:g} at phi = {math.degrees(phi):.6g} deg; "
                f"|cos phi| = {abs(math.cos(phi)):.6g} exceeds the bound, i.e. the impact line is closer to the "
                f"link axis than phi_min = {math.degrees(math.acos(min(omega_bound, 1.0))):.6g} deg (eq. 37)"
            )
        radicand = 0.0
    sin_phi = abs(math.sin(phi))
    if sin_phi == 0.0:
        return (-math.inf, math.inf)
    half_width = math.sqrt(radicand) / sin_phi
    return (1.0 - half_width, 1.0 + half_width)


# Sensitivities of Fig. 4 by automatic differentiation of eq. (7), built once.
_C_SYM = ca.SX.sym("c_id")
_PHI_SYM = ca.SX.sym("phi")
_OMEGA_SYM = omega_tilde(_C_SYM, _PHI_SYM)

OMEGA_TILDE_FN = ca.Function("omega_tilde", [_C_SYM, _PHI_SYM], [_OMEGA_SYM], ["c_id", "phi"], ["omega_tilde"])
"""CasADi Function ``(c_id, phi) -> omega_tilde`` of eq. (7)."""

OMEGA_TILDE_SENSITIVITY_FN = ca.Function(
    "omega_tilde_sensitivity",
    [_C_SYM, _PHI_SYM],
    [ca.jacobian(_OMEGA_SYM, _PHI_SYM), ca.jacobian(_OMEGA_SYM, _C_SYM)],
    ["c_id", "phi"],
    ["d_omega_d_phi", "d_omega_d_cid"],
)
"""CasADi Function ``(c_id, phi) -> (d_omega_d_phi, d_omega_d_cid)``, AD of eq. (7)."""


@_elementwise
def d_omega_d_phi(c_id, phi):
    """Sensitivity of Omega~ to the impact angle, dOmega~/dphi (Fig. 4a).

    Computed by CasADi automatic differentiation of :func:`omega_tilde`;
    NaN at the cone point ``C_ID = 1, phi = pi/2`` where it is undefined.

    Parameters
    ----------
    c_id : float or casadi.SX/MX
        Coefficient of Impact Design, dimensionless.
    phi : float or casadi.SX/MX
        Impact angle, rad.

    Returns
    -------
    float or casadi.SX/MX
        dOmega~/dphi, 1/rad.
    """
    return OMEGA_TILDE_SENSITIVITY_FN(c_id, phi)[0]


@_elementwise
def d_omega_d_cid(c_id, phi):
    """Sensitivity of Omega~ to the Coefficient of Impact Design, dOmega~/dC_ID (Fig. 4b).

    Computed by CasADi automatic differentiation of :func:`omega_tilde`;
    NaN at the cone point ``C_ID = 1, phi = pi/2`` where it is undefined.

    Parameters
    ----------
    c_id : float or casadi.SX/MX
        Coefficient of Impact Design, dimensionless.
    phi : float or casadi.SX/MX
        Impact angle, rad.

    Returns
    -------
    float or casadi.SX/MX
        dOmega~/dC_ID, dimensionless.
    """
    return OMEGA_TILDE_SENSITIVITY_FN(c_id, phi)[1]


# ---------------------------------------------------------------------------
# body on a fixed spherical joint (Sections 2.4 and 3.4)
# ---------------------------------------------------------------------------


@_spatial
def parallel_axis_3d(I_c, m, r):
    """Inertia matrix about the joint from the one about the CM, eq. (17).

    ``I_o = I_c + m ((r . r) 1_3 - r r^T)``.

    Parameters
    ----------
    I_c : array_like (3, 3) or casadi.SX/MX
        Inertia matrix about the CM, kg m^2.
    m : float or casadi.SX/MX
        Mass, kg.
    r : array_like (3,) or casadi.SX/MX
        Joint-to-CM vector (r_cm), m, in the same frame as ``I_c``.

    Returns
    -------
    numpy.ndarray (3, 3) or casadi.SX/MX
        I_o, kg m^2.
    """
    I_c = _matrix3(I_c)
    r = _column3(r)
    return I_c + m * (ca.dot(r, r) * ca.DM.eye(3) - ca.mtimes(r, r.T))


@_spatial
def instantaneous_axis(l_imp, f_imp):
    """Unit instantaneous rotation axis of the impact, eqs. (24)-(25).

    ``t = (l_imp x F_imp) / |l_imp x F_imp|``.

    Parameters
    ----------
    l_imp : array_like (3,) or casadi.SX/MX
        Joint-to-impact-point vector, m.
    f_imp : array_like (3,) or casadi.SX/MX
        Impact force (or impulse), N (or N s), same frame.

    Returns
    -------
    numpy.ndarray (3,) or casadi.SX/MX
        t, unit vector.

    Raises
    ------
    PercussionError
        For numbers with ``l_imp x F_imp = 0`` (the impact line passes through
        the joint, so it makes no moment and defines no axis).
    """
    moment = ca.cross(_column3(l_imp), _column3(f_imp))
    size = ca.norm_2(moment)
    if _is_zero(size):
        raise PercussionError("instantaneous_axis: l_imp x F_imp = 0, the impact line passes through the joint")
    return moment / size


@_spatial
def nst_frame(t, hint=None):
    """Rotation whose columns are the unit vectors n, s, t of frame b (Section 2.4).

    ``t`` is normalised; ``n`` is the part of ``hint`` normal to ``t``,
    normalised; ``s = t x n``, so ``n x s = t`` (right-handed). The paper
    leaves n and s free in the {ns} plane; without a hint the coordinate axis
    least aligned with t is used (the first one on ties), which is
    deterministic. ``R @ v_b`` maps frame-b components to the frame of ``t``,
    and ``R.T @ v`` the other way.

    Parameters
    ----------
    t : array_like (3,) or casadi.SX/MX
        Axis direction (need not be unit).
    hint : array_like (3,) or casadi.SX/MX, optional
        Direction to which n is aligned; must not be parallel to t.

    Returns
    -------
    numpy.ndarray (3, 3) or casadi.SX/MX
        R = [n s t], a proper rotation (R^T R = 1, det R = +1).

    Raises
    ------
    PercussionError
        For numbers with ``t = 0`` or ``hint`` parallel to ``t``.
    """
    t = _column3(t)
    if not isinstance(t, _SYMBOLIC):
        # scaled by the largest entry first, as the hint below: |t|^2 must not underflow or overflow
        t_scale = float(ca.mmax(ca.fabs(t)))
        if not t_scale > 0.0:
            raise PercussionError("nst_frame: t = 0 defines no axis")
        t = t / t_scale
    t_size = ca.norm_2(t)
    if _is_zero(t_size):
        raise PercussionError("nst_frame: t = 0 defines no axis")
    t = t / t_size
    if hint is None:
        ax, ay, az = ca.fabs(t[0]), ca.fabs(t[1]), ca.fabs(t[2])
        ex, ey, ez = (ca.DM([1, 0, 0]), ca.DM([0, 1, 0]), ca.DM([0, 0, 1]))
        hint = ca.if_else(ca.logic_and(ax <= ay, ax <= az), ex, ca.if_else(ay <= az, ey, ez))
    else:
        hint = _column3(hint)
        # Only the hint's direction matters. Scaling by its largest entry first keeps a tiny hint
        # (1e-160: its squared norm underflows to a denormal, and the frame came out 1e-5 off
        # orthonormal) or a huge one as accurate as a unit one.
        hint_scale = ca.mmax(ca.fabs(hint))
        if not isinstance(hint_scale, _SYMBOLIC):
            if not float(hint_scale) > 0.0:
                raise PercussionError("nst_frame: hint = 0 fixes no direction in the {ns} plane")
        hint = hint / hint_scale
    n = hint - ca.dot(hint, t) * t
    # A second Gram-Schmidt pass: for a hint nearly parallel to t the first leaves n off normal
    # to t by round-off relative to |hint|, not to |n|.
    n = n - ca.dot(n, t) * t
    n_size = ca.norm_2(n)
    if not isinstance(n_size, _SYMBOLIC) and float(n_size) <= 1e-12 * float(ca.norm_2(hint)):
        raise PercussionError("nst_frame: hint is parallel to t, so it fixes no direction in the {ns} plane")
    n = n / n_size
    return ca.horzcat(n, ca.cross(t, n), t)


def _projected_ns(v):
    """The {ns}-plane part (t component zeroed) of a frame-b vector."""
    return ca.vertcat(v[0], v[1], 0)


def _inertia_cm_tt(inertia_o_b, mass, r_cm_b):
    """I^c_tt from I^o_tt via the tt entry of eq. (17)."""
    return inertia_o_b[2, 2] - mass * (r_cm_b[0] ** 2 + r_cm_b[1] ** 2)


def _l_cop_3d_expr(inertia_o_b, mass, r_cm_b):
    r_p = _projected_ns(r_cm_b)
    r_p2 = ca.dot(r_p, r_p)
    if _is_zero(r_p2):
        raise PercussionError("l_cop_3d: the CM lies on the t axis through the joint, so there is no CoP")
    return inertia_o_b[2, 2] / (mass * r_p2) * r_p


@_spatial
def l_cop_3d(inertia_o_b, mass, r_cm_b):
    """Joint-to-CoP vector in frame b (Section 2.4).

    The CoP lies in the {ns} plane, on the line from the joint through the
    {ns} projection r_p of the CM (collinearity, remark after eq. 35), where
    ``r_p . l_cop = I^o_tt / m`` (eq. 34):
    ``l_cop = I^o_tt / (m |r_p|^2) r_p``. It cancels the reaction only when
    the other conditions (32)-(33) also hold (see :func:`cop_residuals_3d`).

    Parameters
    ----------
    inertia_o_b : array_like (3, 3) or casadi.SX/MX
        Inertia about the joint in frame b {n s t}, kg m^2.
    mass : float or casadi.SX/MX
        Mass, kg.
    r_cm_b : array_like (3,) or casadi.SX/MX
        Joint-to-CM vector in frame b, m.

    Returns
    -------
    numpy.ndarray (3,) or casadi.SX/MX
        l_cop in frame b, m (t component 0).

    Raises
    ------
    PercussionError
        For numbers with the CM on the t axis through the joint (r_p = 0).
    """
    return _l_cop_3d_expr(_matrix3(inertia_o_b), mass, _column3(r_cm_b))


class CopResiduals(NamedTuple):
    """Residuals of the 3D CoP conditions, all in frame b {n s t}; all zero at a perfect CoP impact.

    Stack them with ``casadi.vertcat(*res)`` (symbolic) or
    ``numpy.hstack(res)`` (numbers).
    """

    eq21: Any
    """``l_imp . F``: zero for an impact normal to l_imp, eq. (21); N m (N m s for impulses)."""
    eq32_nt: Any
    """``I^o_nt``: t must be a principal axis, eq. (32); kg m^2."""
    eq32_st: Any
    """``I^o_st``, eq. (32); kg m^2."""
    eq33: Any
    """``r_cm,t``: CM in the {ns} plane, eq. (33); m."""
    eq35: Any
    """``r_cm . r_cop - I^c_tt / m`` with ``r_cop = l_cop - r_cm``, eq. (35); m^2."""
    collinear: Any
    """``(r_cm x l_cop)_t``: joint, CM and CoP collinear (remark after eq. 35); m^2."""
    offset: Any
    """``l_imp - l_cop``: the impact point is the CoP, eq. (16) with r = 0; 3-vector, m."""
    axis: Any
    """``(l_imp x F)_n, (l_imp x F)_s``: frame b's t is the impact's axis, eq. (25); 2-vector, N m."""


@_spatial
def cop_residuals_3d(inertia_o_b, mass, r_cm_b, l_cop_b, l_imp, f_imp_perp):
    """Residuals of the conditions for zero joint reaction in 3D, eqs. (21)-(35).

    Frame b {n s t} has t along the impact's rotation axis (eq. 25, see
    :func:`instantaneous_axis` and :func:`nst_frame`); every argument is
    expressed in it. Two corrections to the printed text:

    * eq. (35) is printed with I^o_tt; expanding eq. (34) with eqs. (16)-(17)
      and (33) gives ``r_cm . r_cop = I^c_tt / m`` (which is what reduces to
      eq. 12 in the plane), so I^c_tt is used, obtained from ``inertia_o_b``
      by eq. (17);
    * conditions (32)-(35) make ``Omega_N`` perpendicular to l vanish only;
      the remaining part along l vanishes when joint, CM and CoP are collinear,
      which the paper states in words after eq. (35). Its residual is returned
      as ``collinear``, together with ``offset`` (is the impact at l_cop?) and
      ``axis`` (is b really the impact's frame?). With all fields zero, the
      exact fixed-pivot impulse response has zero reaction.

    Parameters
    ----------
    inertia_o_b : array_like (3, 3) or casadi.SX/MX
        Inertia about the joint in frame b, kg m^2.
    mass : float or casadi.SX/MX
        Mass, kg.
    r_cm_b : array_like (3,) or casadi.SX/MX
        Joint-to-CM vector in frame b, m.
    l_cop_b : array_like (3,) or casadi.SX/MX
        Joint-to-CoP vector (candidate) in frame b, m, e.g. :func:`l_cop_3d`.
    l_imp : array_like (3,) or casadi.SX/MX
        Joint-to-impact-point vector in frame b, m.
    f_imp_perp : array_like (3,) or casadi.SX/MX
        Impact force (or impulse) in frame b, meant to be normal to l_imp,
        N (or N s).

    Returns
    -------
    CopResiduals
        Named residuals; see :class:`CopResiduals` for units.
    """
    inertia_o_b = _matrix3(inertia_o_b)
    r_cm = _column3(r_cm_b)
    l_cop_vec = _column3(l_cop_b)
    l_imp = _column3(l_imp)
    force = _column3(f_imp_perp)
    moment = ca.cross(l_imp, force)
    return CopResiduals(
        eq21=ca.dot(l_imp, force),
        eq32_nt=inertia_o_b[0, 2],
        eq32_st=inertia_o_b[1, 2],
        eq33=r_cm[2],
        eq35=ca.dot(r_cm, l_cop_vec - r_cm) - _inertia_cm_tt(inertia_o_b, mass, r_cm) / mass,
        collinear=r_cm[0] * l_cop_vec[1] - r_cm[1] * l_cop_vec[0],
        offset=l_imp - l_cop_vec,
        axis=moment[0:2],
    )


@_spatial
def c_id_t(inertia_o_b, mass, r_cm_b, l_imp_b):
    """Coefficient of Impact Design about t, eq. (42).

    The printed eq. (42) is garbled; the definition used is the planar eq. (8)
    in the {ns} plane: ``C_ID,t = m (l_p . r_p) / I^o_tt`` with l_p, r_p the
    {ns} projections of the impact-point and CM vectors. It is 1 at
    :func:`l_cop_3d` and ``C_ID,t = 1 + C_MD,t r~_t`` (eq. 40 about t).

    Parameters
    ----------
    inertia_o_b : array_like (3, 3) or casadi.SX/MX
        Inertia about the joint in frame b, kg m^2.
    mass : float or casadi.SX/MX
        Mass, kg.
    r_cm_b : array_like (3,) or casadi.SX/MX
        Joint-to-CM vector in frame b, m.
    l_imp_b : array_like (3,) or casadi.SX/MX
        Joint-to-impact-point vector in frame b, m.

    Returns
    -------
    float or casadi.SX/MX
        C_ID,t, dimensionless.
    """
    inertia_o_b = _matrix3(inertia_o_b)
    r_p = _projected_ns(_column3(r_cm_b))
    l_p = _projected_ns(_column3(l_imp_b))
    return mass * ca.dot(l_p, r_p) / inertia_o_b[2, 2]


@_spatial
def c_md_t(inertia_o_b, mass, r_cm_b):
    """Coefficient of Mass Distribution about t, eq. (43): ``I^c_tt / I^o_tt``.

    I^c_tt is recovered from ``inertia_o_b`` by the tt entry of eq. (17).

    Parameters
    ----------
    inertia_o_b : array_like (3, 3) or casadi.SX/MX
        Inertia about the joint in frame b, kg m^2.
    mass : float or casadi.SX/MX
        Mass, kg.
    r_cm_b : array_like (3,) or casadi.SX/MX
        Joint-to-CM vector in frame b, m.

    Returns
    -------
    float or casadi.SX/MX
        C_MD,t in [0, 1], dimensionless.
    """
    inertia_o_b = _matrix3(inertia_o_b)
    r_cm = _column3(r_cm_b)
    return _inertia_cm_tt(inertia_o_b, mass, r_cm) / inertia_o_b[2, 2]


@_spatial
def r_tilde_t(inertia_o_b, mass, r_cm_b, l_imp_b):
    """Non-dimensional offset of the impact point from the CoP about t, eq. (44).

    ``r~_t = sgn(r . r_cm) |r . r_cm| / |r_cop . r_cm|`` with ``r = l - l_cop``
    and ``r_cop = l_cop - r_cm``, all projected on the {ns} plane and with
    l_cop from :func:`l_cop_3d`. (The sign times the magnitude is simply
    ``r . r_cm``.) In the plane it reduces to eq. (36).

    Parameters
    ----------
    inertia_o_b : array_like (3, 3) or casadi.SX/MX
        Inertia about the joint in frame b, kg m^2.
    mass : float or casadi.SX/MX
        Mass, kg.
    r_cm_b : array_like (3,) or casadi.SX/MX
        Joint-to-CM vector in frame b, m.
    l_imp_b : array_like (3,) or casadi.SX/MX
        Joint-to-impact-point vector in frame b, m.

    Returns
    -------
    float or casadi.SX/MX
        r~_t, dimensionless.

    Raises
    ------
    PercussionError
        For numbers with the CM on the t axis, or ``I^c_tt = 0`` (r_cop = 0).
    """
    inertia_o_b = _matrix3(inertia_o_b)
    r_cm = _column3(r_cm_b)
    r_p = _projected_ns(r_cm)
    l_p = _projected_ns(_column3(l_imp_b))
    cop = _l_cop_3d_expr(inertia_o_b, mass, r_cm)
    scale = ca.fabs(ca.dot(cop - r_p, r_p))
    if _is_zero(scale):
        raise PercussionError("r_tilde_t: I^c_tt = 0 puts the CoP at the CM, so the offset cannot be scaled")
    return ca.dot(l_p - cop, r_p) / scale
