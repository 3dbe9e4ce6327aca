"""Tests of the closed-form CoP theory in dynamics/percussion.py.

Reference values: Table 1 of the paper and the hand checks listed in
README.md ("How the physics is checked"). Physics references: impulse-momentum balances of a rigid body
on a fixed pivot, written here from first principles (about the CM, so they do
not reuse eq. 4 or eq. 17) and solved as linear systems with NumPy.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dynamics import percussion as pc

FAST = settings(max_examples=150, deadline=None)

masses = st.floats(0.1, 100.0)
inertias = st.floats(1e-3, 10.0)
cm_distances = st.floats(0.01, 2.0)
impact_distances = st.floats(-3.0, 3.0)
angles = st.floats(-math.pi, math.pi)
bounds = st.floats(0.01, 0.99)


def close(a, b, tol=1e-12):
    """|a - b| <= tol, relative once |b| exceeds 1."""
    return abs(a - b) <= tol * max(1.0, abs(b))


# ---------------------------------------------------------------------------
# independent first-principles impulse solutions
# ---------------------------------------------------------------------------


def planar_pivot_reaction(m, inertia_cm, r_cm, l, phi, theta=0.0, p=1.0):
    """Reaction impulse N of a link on a fixed revolute pivot at the origin.

    Link axis at angle theta; CM at r_cm and impact point at l on the axis;
    impulse of size p at angle phi to the axis. Unknowns dv (2), dw, N (2):
    m dv = P + N; I_c dw = z.((l - r_cm) e x P) + z.((-r_cm e) x N);
    dv = dw z x (r_cm e) (the pivot does not move).
    """
    e = np.array([math.cos(theta), math.sin(theta)])
    e_perp = np.array([-e[1], e[0]])
    P = p * (math.cos(phi) * e + math.sin(phi) * e_perp)

    def cross2(a, b):
        return a[0] * b[1] - a[1] * b[0]

    # x = [dvx, dvy, dw, Nx, Ny]
    A = np.zeros((5, 5))
    b = np.zeros(5)
    A[0, [0, 3]] = [m, -1.0]
    b[0] = P[0]
    A[1, [1, 4]] = [m, -1.0]
    b[1] = P[1]
    rc = r_cm * e
    # I_c dw - (-rc) x N = (l e - rc) x P ; (-rc) x N = -(rc_x N_y - rc_y N_x)
    A[2, 2] = inertia_cm
    A[2, 3] = -rc[1]
    A[2, 4] = rc[0]
    b[2] = cross2(l * e - rc, P)
    # dv - dw z x rc = 0, z x rc = (-rc_y, rc_x)
    A[3, 0], A[3, 2] = 1.0, rc[1]
    A[4, 1], A[4, 2] = 1.0, -rc[0]
    x = np.linalg.solve(A, b)
    return x[3:5], P


def spatial_pivot_reaction(inertia_cm, m, r_cm, l_imp, P):
    """Reaction impulse N of a rigid body on a fixed spherical pivot at the origin.

    Unknowns dv (3), dw (3), N (3): m dv = P + N;
    I_c dw = (l - r_cm) x P + (-r_cm) x N; dv = dw x r_cm.
    """
    def skew(v):
        return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])

    A = np.zeros((9, 9))
    b = np.zeros(9)
    A[0:3, 0:3] = m * np.eye(3)
    A[0:3, 6:9] = -np.eye(3)
    b[0:3] = P
    A[3:6, 3:6] = inertia_cm
    A[3:6, 6:9] = skew(r_cm)  # -(-r_cm x N) = r_cm x N
    b[3:6] = np.cross(l_imp - r_cm, P)
    A[6:9, 0:3] = np.eye(3)
    A[6:9, 3:6] = skew(r_cm)  # dv - dw x r = dv + r x dw
    x = np.linalg.solve(A, b)
    return x[6:9]


def rotation(q):
    """Rotation matrix of a (not necessarily unit) quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


quaternions = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1)


# ---------------------------------------------------------------------------
# Table 1 and the worked figures of Section 3
# ---------------------------------------------------------------------------


def test_table1_link1():
    assert abs(pc.l_cop(30.0, 3.33, 0.3) - 0.67) <= 1e-12
    assert round(pc.c_md(30.0, 3.33, 0.3), 4) == 0.5522
    assert abs(pc.c_md(30.0, 3.33, 0.3) - 3.33 / (3.33 + 30.0 * 0.09)) <= 1e-15   # eq. (41) by hand
    assert abs(pc.r_cop(30.0, 3.33, 0.3) - 0.37) <= 1e-12
    assert abs(pc.polar_inertia(30.0, 3.33, 0.3) - 6.03) <= 1e-12


def test_table1_link2():
    assert abs(pc.l_cop(20.0, 2.5, 0.3) - (0.3 + 2.5 / 6.0)) <= 1e-12
    assert abs(pc.l_cop(20.0, 2.5, 0.3) - 0.7166666666666667) <= 1e-12
    assert round(pc.c_md(20.0, 2.5, 0.3), 4) == 0.5814
    assert abs(pc.c_md(20.0, 2.5, 0.3) - 2.5 / (2.5 + 20.0 * 0.09)) <= 1e-15


def test_phi_min_and_c_id_max_at_bound_0_4():
    assert round(math.degrees(pc.phi_min(0.4)), 2) == 66.42
    low, high = pc.c_id_max(0.4)
    assert abs(low - 0.6) <= 1e-15 and abs(high - 1.4) <= 1e-15
    # both extremes reach the bound exactly for a normal impact (eq. 38 from eq. 7)
    for c in (low, high):
        assert abs(pc.omega_tilde(c, math.pi / 2) - 0.4) <= 1e-12
    # and phi_min reaches it at the CoP (eq. 37 from eq. 7)
    assert abs(pc.omega_tilde(1.0, pc.phi_min(0.4)) - 0.4) <= 1e-12


def test_c_id_range_at_70_deg():
    phi = math.radians(70.0)
    low, high = pc.c_id_range(phi, 0.4)
    assert (round(low, 4), round(high, 4)) == (0.7793, 1.2207)
    assert abs(pc.omega_tilde(low, phi) - 0.4) <= 1e-12
    assert abs(pc.omega_tilde(high, phi) - 0.4) <= 1e-12
    # inside the interval the bound is met, just outside it is not
    assert pc.omega_tilde(1.0, phi) < 0.4
    assert pc.omega_tilde(low - 1e-6, phi) > 0.4 and pc.omega_tilde(high + 1e-6, phi) > 0.4


def test_misprinted_eq39_would_miss_the_bound():
    """The sign printed in eq. (39) gives C_ID values that do not meet Omega~ = 0.4."""
    phi, bound = math.radians(70.0), 0.4
    printed = 1 + math.sqrt(1 - (bound**2 - 1) / math.sin(phi) ** 2)
    assert abs(pc.omega_tilde(printed, phi) - bound) > 0.5
    assert pc.c_id_range(phi, bound)[1] != pytest.approx(printed)


@FAST
@given(bounds, st.floats(0.01, 1.0))
def test_c_id_range_bounds_meet_eq7(bound, fraction):
    pmin = pc.phi_min(bound)
    phi = pmin + fraction * (math.pi / 2 - pmin)
    low, high = pc.c_id_range(phi, bound)
    assert low <= 1.0 <= high
    for c in (low, high):
        assert abs(pc.omega_tilde(c, phi) - bound) <= 1e-12
    # the interval is symmetric in phi -> pi - phi and phi -> -phi
    assert pc.c_id_range(math.pi - phi, bound) == pytest.approx((low, high), abs=1e-9)
    assert pc.c_id_range(-phi, bound) == pytest.approx((low, high), abs=1e-12)


@FAST
@given(bounds)
def test_c_id_range_closes_at_phi_min(bound):
    low, high = pc.c_id_range(pc.phi_min(bound), bound)
    # floating-point phi_min leaves a radicand of a few ulps, and sqrt makes it ~1e-8
    assert abs(low - 1.0) <= 1e-7 and abs(high - 1.0) <= 1e-7


@FAST
@given(bounds, st.floats(1e-6, 0.5))
def test_c_id_range_raises_below_phi_min(bound, gap):
    pmin = pc.phi_min(bound)
    assume(gap <= pmin)  # so that 0 <= phi < phi_min
    with pytest.raises(pc.PercussionError, match=r"no C_ID gives Omega~ <= .* closer to the link axis than phi_min"):
        pc.c_id_range(pmin - gap, bound)
    with pytest.raises(pc.PercussionError, match="phi_min"):
        pc.c_id_range(math.pi - pmin + gap, bound)


def test_c_id_range_error_is_a_value_error_with_the_numbers():
    with pytest.raises(ValueError, match=r"phi = 60 deg.*phi_min = 66\.42"):
        pc.c_id_range(math.radians(60.0), 0.4)


def test_c_id_range_along_the_axis():
    with pytest.raises(pc.PercussionError, match="phi_min"):
        pc.c_id_range(0.0, 0.4)
    assert pc.c_id_range(0.0, 1.0) == (-math.inf, math.inf)


def test_phi_min_edges():
    assert pc.phi_min(1.0) == 0.0
    assert pc.phi_min(2.0) == 0.0
    assert abs(pc.phi_min(0.0) - math.pi / 2) <= 1e-15
    with pytest.raises(pc.PercussionError, match=">= 0"):
        pc.phi_min(-0.1)
    with pytest.raises(pc.PercussionError, match=">= 0"):
        pc.c_id_max(-0.1)


# ---------------------------------------------------------------------------
# identities of Sections 2.3 and 3.2
# ---------------------------------------------------------------------------


@FAST
@given(masses, inertias, cm_distances, impact_distances)
def test_eq40_c_id_is_one_plus_c_md_r_tilde(m, ic, r, l):
    assert close(pc.c_id(m, ic, r, l), 1.0 + pc.c_md(m, ic, r) * pc.r_tilde(m, ic, r, l), 1e-10)


@FAST
@given(masses, inertias, cm_distances)
def test_c_id_is_one_at_the_cop(m, ic, r):
    assert abs(pc.c_id(m, ic, r, pc.l_cop(m, ic, r)) - 1.0) <= 4 * np.finfo(float).eps
    assert abs(pc.r_tilde(m, ic, r, pc.l_cop(m, ic, r))) <= 1e-12
    assert 0.0 <= pc.c_md(m, ic, r) <= 1.0


def test_omega_tilde_vanishes_only_at_the_cop_normal_impact():
    assert abs(pc.omega_tilde(1.0, math.pi / 2)) <= 1e-15
    assert abs(pc.omega_tilde(1.0, -math.pi / 2)) <= 1e-15
    assert pc.omega_tilde(1.0 + 1e-3, math.pi / 2) == pytest.approx(1e-3, rel=1e-12)
    assert pc.omega_tilde(1.0, math.pi / 2 - 1e-3) == pytest.approx(math.sin(1e-3), rel=1e-9)
    # an impact along the axis passes straight into the joint
    assert pc.omega_tilde(0.37, 0.0) == 1.0


@FAST
@given(st.floats(-5.0, 5.0), angles)
def test_omega_tilde_matches_printed_eq7(c, phi):
    printed = 1 + (c**2 - 2 * c) * math.sin(phi) ** 2
    assert abs(pc.omega_tilde(c, phi) ** 2 - printed) <= 1e-12 * max(1.0, abs(printed))


@FAST
@given(masses, inertias, cm_distances, impact_distances, angles, angles, st.floats(0.1, 10.0))
def test_eq7_against_first_principles(m, ic, r, l, phi, theta, p):
    N, P = planar_pivot_reaction(m, ic, r, l, phi, theta, p)
    expected = pc.omega_tilde(pc.c_id(m, ic, r, l), phi)
    assert close(np.linalg.norm(N) / np.linalg.norm(P), expected, 1e-12)


def test_first_principles_zero_reaction_at_table1_cop():
    N, _ = planar_pivot_reaction(30.0, 3.33, 0.3, 0.67, math.pi / 2, theta=0.4)
    assert np.linalg.norm(N) <= 1e-14
    N, _ = planar_pivot_reaction(30.0, 3.33, 0.3, 0.60, math.pi / 2, theta=0.4)
    assert np.linalg.norm(N) > 0.05


def test_input_checks():
    with pytest.raises(pc.PercussionError, match="no centre of percussion"):
        pc.l_cop(30.0, 3.33, 0.0)
    with pytest.raises(pc.PercussionError, match="mass"):
        pc.c_id(0.0, 3.33, 0.3, 0.5)
    with pytest.raises(pc.PercussionError, match="inertia"):
        pc.c_md(30.0, -1.0, 0.3)
    with pytest.raises(pc.PercussionError, match="r_cop = 0"):
        pc.r_tilde(30.0, 0.0, 0.3, 0.5)


# ---------------------------------------------------------------------------
# Fig. 4 sensitivities (CasADi AD)
# ---------------------------------------------------------------------------


@FAST
@given(st.floats(-1.0, 3.0), st.floats(-3.0, 3.0))
def test_sensitivities_against_finite_differences(c, phi):
    assume(pc.omega_tilde(c, phi) > 0.05)
    h = 1e-6
    fd_phi = (pc.omega_tilde(c, phi + h) - pc.omega_tilde(c, phi - h)) / (2 * h)
    fd_c = (pc.omega_tilde(c + h, phi) - pc.omega_tilde(c - h, phi)) / (2 * h)
    assert pc.d_omega_d_phi(c, phi) == pytest.approx(fd_phi, rel=1e-6, abs=1e-8)
    assert pc.d_omega_d_cid(c, phi) == pytest.approx(fd_c, rel=1e-6, abs=1e-8)


@FAST
@given(st.floats(-1.0, 3.0), st.floats(-3.0, 3.0))
def test_sensitivities_against_hand_derivatives(c, phi):
    w = pc.omega_tilde(c, phi)
    assume(w > 1e-3)
    s, co = math.sin(phi), math.cos(phi)
    assert close(pc.d_omega_d_phi(c, phi), s * co * ((1 - c) ** 2 - 1) / w, 1e-12)
    assert close(pc.d_omega_d_cid(c, phi), -(1 - c) * s**2 / w, 1e-12)


@FAST
@given(st.floats(0.0, 2.0), st.floats(0.05, math.pi - 0.05))
def test_fig4_claims(c, phi):
    assume(abs(c - 1.0) > 1e-6)
    # (a) within 0 <= C_ID <= 2 the angle sensitivity is largest at the CoP
    assert abs(pc.d_omega_d_phi(c, phi)) <= abs(pc.d_omega_d_phi(1.0, phi)) + 1e-12
    # (b) for a normal impact the C_ID sensitivity has magnitude 1 everywhere
    assert abs(abs(pc.d_omega_d_cid(c, math.pi / 2)) - 1.0) <= 1e-12


def test_sensitivity_functions_are_named_casadi_functions():
    fn = pc.OMEGA_TILDE_SENSITIVITY_FN
    assert fn.name_in() == ["c_id", "phi"]
    assert fn.name_out() == ["d_omega_d_phi", "d_omega_d_cid"]
    out = fn(c_id=0.5, phi=0.3)
    assert float(out["d_omega_d_phi"]) == pc.d_omega_d_phi(0.5, 0.3)
    assert pc.OMEGA_TILDE_FN.name_out() == ["omega_tilde"]
    assert float(pc.OMEGA_TILDE_FN(0.5, 0.3)) == pytest.approx(pc.omega_tilde(0.5, 0.3), abs=1e-15)


# ---------------------------------------------------------------------------
# numeric types and symbolic inputs
# ---------------------------------------------------------------------------


def test_numeric_return_types():
    assert type(pc.omega_tilde(0.5, 0.3)) is float
    assert type(pc.c_id(ca.DM(30.0), 3.33, 0.3, 0.67)) is float
    assert type(pc.d_omega_d_phi(np.float64(0.5), 0.3)) is float
    assert all(type(v) is float for v in pc.c_id_range(1.3, 0.4))


def test_arrays_broadcast_like_scalars():
    c = np.array([0.5, 1.0, 1.5])
    phi = np.array([[0.3], [1.2]])
    w = pc.omega_tilde(c, phi)
    assert w.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            assert w[i, j] == pc.omega_tilde(float(c[j]), float(phi[i, 0]))
    low, high = pc.c_id_range(np.array([1.3, 1.4]), 0.4)
    assert low.shape == (2,) and low[1] == pc.c_id_range(1.4, 0.4)[0] and high[0] == pc.c_id_range(1.3, 0.4)[1]


PLANAR_CASES = [
    (pc.polar_inertia, (30.0, 3.33, 0.3)),
    (pc.r_cop, (30.0, 3.33, 0.3)),
    (pc.l_cop, (20.0, 2.5, 0.3)),
    (pc.c_id, (30.0, 3.33, 0.3, 0.61)),
    (pc.c_md, (20.0, 2.5, 0.3)),
    (pc.r_tilde, (30.0, 3.33, 0.3, 0.8)),
    (pc.omega_tilde, (0.8, 1.1)),
    (pc.phi_min, (0.4,)),
    (pc.d_omega_d_phi, (0.8, 1.1)),
    (pc.d_omega_d_cid, (0.8, 1.1)),
]


@pytest.mark.parametrize("kind", [ca.SX, ca.MX])
@pytest.mark.parametrize("fn, args", PLANAR_CASES, ids=lambda v: getattr(v, "__name__", ""))
def test_planar_functions_accept_casadi_symbols(kind, fn, args):
    symbols = [kind.sym(f"x{i}") for i in range(len(args))]
    expr = fn(*symbols)
    assert isinstance(expr, kind)
    value = float(ca.Function("f", symbols, [expr])(*args))
    assert value == pytest.approx(fn(*args), rel=1e-14, abs=1e-15)


@pytest.mark.parametrize("fn", [pc.c_id_range, pc.c_id_max])
def test_interval_functions_accept_casadi_symbols(fn):
    phi, bound = ca.SX.sym("phi"), ca.SX.sym("bound")
    args = (phi, bound) if fn is pc.c_id_range else (bound,)
    values = (math.radians(70.0), 0.4) if fn is pc.c_id_range else (0.4,)
    low, high = fn(*args)
    out = ca.Function("f", list(args), [low, high])(*values)
    assert (float(out[0]), float(out[1])) == pytest.approx(fn(*values), abs=1e-14)


def test_symbolic_mixed_with_numbers_and_differentiable():
    c = ca.SX.sym("c")
    w = pc.omega_tilde(pc.c_id(30.0, 3.33, 0.3, c), 1.2)
    dw = ca.Function("dw", [c], [ca.jacobian(w, c)])
    chain = pc.d_omega_d_cid(pc.c_id(30.0, 3.33, 0.3, 0.5), 1.2) * 0.3 * 30.0 / 6.03
    assert float(dw(0.5)) == pytest.approx(chain, rel=1e-12)


def test_symbolic_inputs_are_not_value_checked():
    r = ca.SX.sym("r")
    expr = pc.l_cop(30.0, 3.33, r)  # r could be 0, but only a number can be checked
    assert isinstance(expr, ca.SX)


# ---------------------------------------------------------------------------
# 3D: spherical pivot (Sections 2.4 and 3.4)
# ---------------------------------------------------------------------------


def body_in_frame_b(principal, psi, rho, alpha, m):
    """Body whose t axis (frame b z) is principal and whose CM is in the {ns} plane."""
    c, s = math.cos(psi), math.sin(psi)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    inertia_cm = rz @ np.diag(principal) @ rz.T
    r_cm = np.array([rho * math.cos(alpha), rho * math.sin(alpha), 0.0])
    return inertia_cm, r_cm


principal_moments = st.lists(st.floats(0.05, 5.0), min_size=3, max_size=3)


@FAST
@given(principal_moments, angles, st.floats(0.05, 1.5), angles, st.floats(1.0, 50.0), quaternions, st.floats(0.1, 10.0))
def test_3d_cop_impact_has_zero_reaction(principal, psi, rho, alpha, m, q, p):
    inertia_cm_b, r_cm_b = body_in_frame_b(principal, psi, rho, alpha, m)
    inertia_o_b = pc.parallel_axis_3d(inertia_cm_b, m, r_cm_b)
    l_b = pc.l_cop_3d(inertia_o_b, m, r_cm_b)
    f_b = p * np.cross([0.0, 0.0, 1.0], l_b / np.linalg.norm(l_b))

    # the same body and impact seen in an arbitrary frame a
    R = rotation(q)
    inertia_cm_a, r_a, l_a, f_a = R @ inertia_cm_b @ R.T, R @ r_cm_b, R @ l_b, R @ f_b
    inertia_o_a = pc.parallel_axis_3d(inertia_cm_a, m, r_a)

    # exact impulse response: no reaction at all
    N = spatial_pivot_reaction(inertia_cm_a, m, r_a, l_a, f_a)
    assert np.linalg.norm(N) <= 1e-12 * p

    # the user's path: axis from the impact, frame b from the axis, residuals in b
    t = pc.instantaneous_axis(l_a, f_a)
    assert np.allclose(t, R[:, 2], atol=1e-12)
    to_b = pc.nst_frame(t).T
    inertia_o_b2, r_b2, l_b2, f_b2 = to_b @ inertia_o_a @ to_b.T, to_b @ r_a, to_b @ l_a, to_b @ f_a
    res = pc.cop_residuals_3d(inertia_o_b2, m, r_b2, pc.l_cop_3d(inertia_o_b2, m, r_b2), l_b2, f_b2)
    scale = {"eq21": p, "eq32_nt": 10.0, "eq32_st": 10.0, "eq33": 1.0, "eq35": 1.0,
             "collinear": 1.0, "offset": 1.0, "axis": p}
    for name, value in res._asdict().items():
        assert np.max(np.abs(value)) <= 1e-9 * scale[name] * max(1.0, np.linalg.norm(l_a)), name
    assert pc.c_id_t(inertia_o_b2, m, r_b2, l_b2) == pytest.approx(1.0, abs=1e-12)


@FAST
@given(principal_moments, angles, st.floats(0.05, 1.5), angles, st.floats(1.0, 50.0), quaternions,
       st.floats(-0.5, 0.5), st.floats(0.2, math.pi - 0.2))
def test_3d_off_cop_reaction_matches_planar_theory(principal, psi, rho, alpha, m, q, eps, phi):
    """Collinear in-plane geometry about a principal t: the planar eq. (7) holds exactly."""
    assume(abs(eps) > 1e-4)
    inertia_cm_b, r_cm_b = body_in_frame_b(principal, psi, rho, alpha, m)
    inertia_o_b = pc.parallel_axis_3d(inertia_cm_b, m, r_cm_b)
    cop_b = pc.l_cop_3d(inertia_o_b, m, r_cm_b)
    e = cop_b / np.linalg.norm(cop_b)
    e_perp = np.cross([0.0, 0.0, 1.0], e)
    R = rotation(q)
    inertia_cm_a, r_a = R @ inertia_cm_b @ R.T, R @ r_cm_b

    # radial shift of the impact point: C_ID,t = 1 + eps, reaction |eps|
    l_b = (1.0 + eps) * cop_b
    N = spatial_pivot_reaction(inertia_cm_a, m, r_a, R @ l_b, R @ e_perp)
    c_t = pc.c_id_t(inertia_o_b, m, r_cm_b, l_b)
    assert c_t == pytest.approx(1.0 + eps, abs=1e-12)
    assert np.linalg.norm(N) == pytest.approx(abs(eps), rel=1e-9)
    res = pc.cop_residuals_3d(inertia_o_b, m, r_cm_b, cop_b, l_b, e_perp)
    assert np.linalg.norm(res.offset) == pytest.approx(abs(eps) * np.linalg.norm(cop_b), rel=1e-12)

    # oblique impact at angle phi to the link line, anywhere on it
    f_b = math.cos(phi) * e + math.sin(phi) * e_perp
    N = spatial_pivot_reaction(inertia_cm_a, m, r_a, R @ l_b, R @ f_b)
    assert np.linalg.norm(N) == pytest.approx(pc.omega_tilde(c_t, phi), rel=1e-9, abs=1e-12)
    res = pc.cop_residuals_3d(inertia_o_b, m, r_cm_b, cop_b, l_b, f_b)
    assert res.eq21 == pytest.approx(math.cos(phi) * np.linalg.norm(l_b), rel=1e-12, abs=1e-14)


def test_3d_residuals_flag_a_non_principal_axis():
    m = 10.0
    inertia_cm_b = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.4], [0.0, 0.4, 2.5]])  # I_st != 0
    r_cm_b = np.array([0.5, 0.0, 0.0])
    inertia_o_b = pc.parallel_axis_3d(inertia_cm_b, m, r_cm_b)
    l_b = pc.l_cop_3d(inertia_o_b, m, r_cm_b)
    f_b = np.array([0.0, 1.0, 0.0])
    res = pc.cop_residuals_3d(inertia_o_b, m, r_cm_b, l_b, l_b, f_b)
    assert res.eq32_st == pytest.approx(0.4) and res.eq32_nt == 0.0
    assert abs(res.eq35) <= 1e-12 and abs(res.eq21) <= 1e-15
    N = spatial_pivot_reaction(inertia_cm_b, m, r_cm_b, l_b, f_b)
    assert np.linalg.norm(N) > 0.05


@pytest.mark.parametrize("alpha", [0.3, -0.7, 1.2])
def test_3d_residuals_flag_a_point_off_the_cm_line(alpha):
    """Eq. (35) alone is not enough: joint, CM and impact point must be collinear."""
    m, rho = 8.0, 0.4
    inertia_cm_b = np.diag([0.5, 0.7, 0.9])
    r_cm_b = np.array([rho * math.cos(alpha), rho * math.sin(alpha), 0.0])
    inertia_o_b = pc.parallel_axis_3d(inertia_cm_b, m, r_cm_b)
    # on the n axis, where r_cm . l = I^o_tt / m, eq. (34)
    l_b = np.array([inertia_o_b[2, 2] / (m * r_cm_b[0]), 0.0, 0.0])
    f_b = np.array([0.0, 1.0, 0.0])
    res = pc.cop_residuals_3d(inertia_o_b, m, r_cm_b, l_b, l_b, f_b)
    assert abs(res.eq35) <= 1e-12 and res.eq32_nt == 0.0 and res.eq32_st == 0.0 and res.eq33 == 0.0
    assert abs(res.collinear) > 1e-3
    N = spatial_pivot_reaction(inertia_cm_b, m, r_cm_b, l_b, f_b)
    # hand solution: the reaction runs along l with size tan(alpha)
    assert np.linalg.norm(N) == pytest.approx(abs(math.tan(alpha)), rel=1e-12)
    assert abs(N[0]) == pytest.approx(abs(math.tan(alpha)), rel=1e-12)


def test_eq35_uses_the_cm_inertia():
    """In the plane, eq. (35) must reduce to eq. (12): r_cm r_cop = I_c / m (the printed I^o_tt would not)."""
    m, ic, r = 30.0, 3.33, 0.3
    inertia_o_b = pc.parallel_axis_3d(np.diag([0.1, ic, ic]), m, [r, 0.0, 0.0])
    cop = np.array([pc.l_cop(m, ic, r), 0.0, 0.0])
    res = pc.cop_residuals_3d(inertia_o_b, m, [r, 0.0, 0.0], cop, cop, [0.0, 1.0, 0.0])
    assert abs(res.eq35) <= 1e-12
    assert np.allclose(pc.l_cop_3d(inertia_o_b, m, [r, 0.0, 0.0]), cop, atol=1e-12)


@FAST
@given(masses, inertias, cm_distances, impact_distances, st.floats(0.01, 5.0))
def test_3d_coefficients_reduce_to_planar(m, ic, r, l, ixx):
    inertia_cm_b = np.diag([ixx, ic, ic])  # a link along n, turning about t
    inertia_o_b = pc.parallel_axis_3d(inertia_cm_b, m, [r, 0.0, 0.0])
    r_b, l_b = np.array([r, 0.0, 0.0]), np.array([l, 0.0, 0.0])
    assert close(pc.c_id_t(inertia_o_b, m, r_b, l_b), pc.c_id(m, ic, r, l), 1e-12)
    assert close(pc.c_md_t(inertia_o_b, m, r_b), pc.c_md(m, ic, r), 1e-12)
    assert close(pc.r_tilde_t(inertia_o_b, m, r_b, l_b), pc.r_tilde(m, ic, r, l), 1e-9)


@FAST
@given(principal_moments, angles, st.floats(0.05, 1.5), angles, st.floats(1.0, 50.0),
       st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))
def test_3d_eq40_identity(principal, psi, rho, alpha, m, l):
    inertia_cm_b, r_cm_b = body_in_frame_b(principal, psi, rho, alpha, m)
    inertia_o_b = pc.parallel_axis_3d(inertia_cm_b, m, r_cm_b)
    c_t = pc.c_id_t(inertia_o_b, m, r_cm_b, l)
    assert close(c_t, 1.0 + pc.c_md_t(inertia_o_b, m, r_cm_b) * pc.r_tilde_t(inertia_o_b, m, r_cm_b, l), 1e-10)
    assert close(pc.c_md_t(inertia_o_b, m, r_cm_b), inertia_cm_b[2, 2] / inertia_o_b[2, 2], 1e-12)


def test_parallel_axis_against_pinocchio():
    import pinocchio as pin  # a hard dependency: a missing Pinocchio must fail here, not skip silently
    rng = np.random.default_rng(7)
    for _ in range(20):
        a = rng.normal(size=(3, 3))
        inertia_cm = a @ a.T + 0.1 * np.eye(3)
        m, r = float(rng.uniform(0.5, 20.0)), rng.normal(size=3)
        reference = pin.Inertia(m, r, inertia_cm).matrix()[3:, 3:]
        assert np.allclose(pc.parallel_axis_3d(inertia_cm, m, r), reference, atol=1e-12, rtol=1e-12)


@FAST
@given(st.lists(st.floats(-10.0, 10.0), min_size=3, max_size=3),
       st.one_of(st.none(), st.lists(st.floats(-10.0, 10.0), min_size=3, max_size=3)))
def test_nst_frame_is_a_right_handed_rotation(t, hint):
    t = np.array(t)
    assume(np.linalg.norm(t) > 1e-3)
    if hint is not None:
        hint = np.array(hint)
        assume(np.linalg.norm(np.cross(hint, t)) > 1e-3 * np.linalg.norm(hint) * np.linalg.norm(t))
    R = pc.nst_frame(t, hint)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(R) - 1.0) <= 1e-12
    assert np.allclose(np.cross(R[:, 0], R[:, 1]), R[:, 2], atol=1e-12)
    assert np.allclose(R[:, 2], t / np.linalg.norm(t), atol=1e-12)
    if hint is not None:
        assert np.dot(R[:, 0], hint) > 0.0 and abs(np.dot(R[:, 1], hint)) <= 1e-9 * np.linalg.norm(hint)
    # deterministic
    assert np.array_equal(R, pc.nst_frame(t, hint))


@pytest.mark.parametrize("t, hint", [
    ([0.0, 1.0, 0.0], [0.0, 0.0, 2.47e-158]),  # found by hypothesis: det(R) - 1 was 3.4e-9
    ([0.0, 1.0, 0.0], [0.0, 0.0, 1e-160]),     # was 1.1e-5 off orthonormal
    ([0.0, 1.0, 0.0], [0.0, 0.0, 5e-324]),     # smallest denormal: its square underflows to 0
    ([0.0, 1.0, 0.0], [0.0, 0.0, 1e300]),      # its square overflows
    ([0.0, 1.0, 0.0], [1e-9, 1.0, 1e-9]),      # nearly parallel to t
    ([1.0, 2.0, 3.0], [1.0, 2.0, 3.0 + 1e-8]),
    ([1e-200, 0.0, 1e-200], [0.0, 1.0, 0.0]),
])
def test_nst_frame_is_orthonormal_for_extreme_hints(t, hint):
    R = pc.nst_frame(t, hint)
    t_unit = np.array(t) / np.max(np.abs(t))
    t_unit /= np.linalg.norm(t_unit)
    h = np.array(hint) / np.max(np.abs(hint))
    assert np.max(np.abs(R.T @ R - np.eye(3))) <= 1e-15
    assert abs(np.linalg.det(R) - 1.0) <= 1e-15
    assert np.allclose(R[:, 2], t_unit, atol=1e-15)
    assert np.dot(R[:, 0], h) > 0.0 and abs(np.dot(R[:, 1], h)) <= 1e-15 * np.linalg.norm(h)


def test_nst_frame_and_axis_errors():
    with pytest.raises(pc.PercussionError, match="parallel"):
        pc.nst_frame([0.0, 0.0, 2.0], [0.0, 0.0, -1.0])
    with pytest.raises(pc.PercussionError, match="hint = 0"):
        pc.nst_frame([0.0, 0.0, 2.0], [0.0, 0.0, 0.0])
    with pytest.raises(pc.PercussionError, match="through the joint"):
        pc.instantaneous_axis([1.0, 0.0, 0.0], [-3.0, 0.0, 0.0])
    with pytest.raises(pc.PercussionError, match="t axis"):
        pc.l_cop_3d(np.eye(3), 1.0, [0.0, 0.0, 0.4])


def test_3d_functions_accept_casadi_symbols():
    inertia = ca.SX.sym("I", 3, 3)
    m = ca.SX.sym("m")
    r = ca.SX.sym("r", 3)
    l = ca.SX.sym("l", 3)
    f = ca.SX.sym("f", 3)
    inertia_o = pc.parallel_axis_3d(inertia, m, r)
    t = pc.instantaneous_axis(l, f)
    frame = pc.nst_frame(t)
    cop = pc.l_cop_3d(inertia_o, m, r)
    res = pc.cop_residuals_3d(inertia_o, m, r, cop, l, f)
    outs = [inertia_o, t, frame, cop, ca.vertcat(*res), pc.c_id_t(inertia_o, m, r, l),
            pc.c_md_t(inertia_o, m, r), pc.r_tilde_t(inertia_o, m, r, l)]
    assert all(isinstance(o, ca.SX) for o in outs)
    fn = ca.Function("spatial", [inertia, m, r, l, f], outs)

    inertia_n = np.array([[1.0, 0.1, 0.05], [0.1, 2.0, 0.2], [0.05, 0.2, 2.5]])
    args = (inertia_n, 6.0, np.array([0.3, 0.1, 0.05]), np.array([0.7, -0.2, 0.1]), np.array([0.1, 1.0, -0.3]))
    got = [np.array(o, dtype=float) for o in fn(*args)]
    inertia_o_n = pc.parallel_axis_3d(*args[:3])
    cop_n = pc.l_cop_3d(inertia_o_n, 6.0, args[2])
    want = [inertia_o_n, pc.instantaneous_axis(args[3], args[4]), pc.nst_frame(pc.instantaneous_axis(args[3], args[4])),
            cop_n, np.hstack(pc.cop_residuals_3d(inertia_o_n, 6.0, args[2], cop_n, args[3], args[4])),
            pc.c_id_t(inertia_o_n, 6.0, args[2], args[3]), pc.c_md_t(inertia_o_n, 6.0, args[2]),
            pc.r_tilde_t(inertia_o_n, 6.0, args[2], args[3])]
    for g, w in zip(got, want):
        assert np.allclose(g.reshape(np.shape(w)), w, atol=1e-12, rtol=1e-12)
