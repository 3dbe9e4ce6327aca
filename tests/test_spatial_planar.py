"""A planar robot written as a spatial one (all axes along z) reproduces the planar model.

The planar model has v_p = dq/dt with the base velocity inertial; the spatial one
has body-axes base velocities. On the plane v_s = T(theta) v_p with
T = [R^T 0; 0 0; e_z; I] (orthonormal columns), so

    M_p = T^T M_s T,  h_p = T^T (M_s Tdot v_p + h_s),  vdot_p = T^T (a_s - Tdot v_p),

generalized forces Q_s = T Q_p, and reactions, momentum and energy compare directly
(force x, y; moment z). Checked to 1e-12 on Table 1 and on random planar chains.
"""

from __future__ import annotations

import pytest
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dynamics import Multibody
from dynamics.spatial import SpatialMultibody
from dynamics.spatial.model import from_planar
from dynamics_strategies import robots

TOL = 1e-12


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def T_of(n, th):
    c, s = np.cos(th), np.sin(th)
    T = np.zeros((6 + n, 3 + n))
    T[0:2, 0:2] = [[c, s], [-s, c]]  # R^T
    T[5, 2] = 1.0
    T[6:, 3:] = np.eye(n)
    dT = np.zeros_like(T)
    dT[0:2, 0:2] = [[-s, c], [-c, -s]]
    return T, dT


def compare(robot, seed):
    rng = np.random.default_rng(seed)
    n = robot.n
    sp = from_planar(robot)
    mp, ms = Multibody(robot), SpatialMultibody(sp)
    q = np.r_[rng.normal(size=2), rng.uniform(-3, 3), rng.uniform(-3, 3, n)]
    vp, ap = rng.normal(size=3 + n), rng.normal(size=3 + n)
    th = q[2]
    qs = np.r_[q[0], q[1], 0.0, 0.0, 0.0, np.sin(th / 2), np.cos(th / 2), q[3:]]
    T, dT = T_of(n, th)
    Td = dT * vp[2]
    vs = T @ vp
    Ms = np.array(ms.M(qs))
    assert rel(T.T @ Ms @ T, mp.M(q)) < TOL
    assert rel(T.T @ (Ms @ Td @ vp + np.array(ms.h(qs, vs)).ravel()), np.array(mp.h(q, vp)).ravel()) < TOL

    # forward dynamics with every DOF actuated and in-plane external wrenches
    wp = rng.normal(size=(3, n + 1)) * 4
    ws = np.zeros((6, n + 1))
    ws[0:2], ws[5] = wp[0:2], wp[2]
    Qp = np.zeros(3 + n)
    Qp[list(robot.actuated)] = rng.normal(size=len(robot.actuated)) * 6
    Qs = T @ Qp
    tau_s = Qs[list(sp.actuated)]
    assert np.allclose(Qs[[i for i in range(6 + n) if i not in sp.actuated]], 0.0)  # same actuated plane DOFs
    vdot_p = np.array(mp.fd(q, vp, Qp[list(robot.actuated)], wp)).ravel()
    a_s = np.array(ms.fd(qs, vs, tau_s, ws)).ravel()
    assert rel(T.T @ (a_s - Td @ vp), vdot_p) < TOL
    assert np.abs(a_s[[2, 3, 4]]).max() < 1e-12  # the motion stays in the plane

    # reactions at an arbitrary acceleration
    a_sp = T @ ap + Td @ vp
    Np, Nlp, Tp = (np.array(x) for x in mp.reactions(q, vp, ap, wp))
    out = ms.reactions(qs, vs, a_sp, ws)
    assert rel(np.array(out[0])[0:2], Np) < TOL
    assert rel(np.array(out[1])[0:2], Nlp) < TOL
    assert rel(np.array(out[2])[2:3], Tp) < TOL
    assert rel(np.array(out[3])[2:3], Tp) < TOL  # link z = world z

    pp, Lp = mp.momentum(q, vp)
    ps, Ls = ms.momentum(qs, vs)
    assert rel(np.array(ps)[0:2], pp) < TOL and rel(np.array(Ls)[2], Lp) < TOL
    assert rel(ms.energy(qs, vs), mp.energy(q, vp)) < TOL


def test_table1_as_spatial(table1):
    compare(table1, 0)


@pytest.mark.slow
@settings(max_examples=25)
@given(robots(n_min=1, n_max=6), st.integers(0, 2**31))
def test_random_planar_chains_as_spatial(robot, seed):
    compare(robot, seed)


def compare_impact(robot, seed):
    """The spatial impulse model reproduces the planar one (velocity jumps, reaction impulses, brake
    impulses) for every joint mode, and the 3-D CoP of each link is the planar one."""
    from dynamics.spatial.cop import link_cop  # noqa: PLC0415

    rng = np.random.default_rng(seed)
    n = robot.n
    sp = from_planar(robot)
    mp, ms = Multibody(robot), SpatialMultibody(sp)
    q = np.r_[rng.normal(size=2), rng.uniform(-3, 3), rng.uniform(-3, 3, n)]
    vp = rng.normal(size=3 + n)
    th = q[2]
    qs = np.r_[q[0], q[1], 0.0, 0.0, 0.0, np.sin(th / 2), np.cos(th / 2), q[3:]]
    T, _ = T_of(n, th)
    vs = T @ vp
    modes = tuple(str(m) for m in rng.choice(["free", "locked", "actuated"], n))
    k = int(rng.integers(1, n + 1))
    p2 = rng.uniform(-0.5, 1.0, 2)
    P2 = rng.normal(size=2) * 5
    Qp = np.zeros(3 + n)
    Qp[list(robot.actuated)] = rng.normal(size=len(robot.actuated))
    dtau_p = Qp[list(robot.actuated)]
    dtau_s = (T @ Qp)[list(sp.actuated)]
    out_p = mp.impact(k, modes)(q=q, v=vp, p=p2, P=P2, dtau=dtau_p)
    out_s = ms.impact(k, modes)(q=qs, v=vs, p=np.r_[p2, 0.0], P=np.r_[P2, 0.0], dtau=dtau_s)
    assert rel(T.T @ np.array(out_s["dv"]).ravel(), np.array(out_p["dv"]).ravel()) < TOL
    assert rel(np.array(out_s["N"])[0:2], out_p["N"]) < TOL
    assert rel(np.array(out_s["N_local"])[0:2], out_p["N_local"]) < TOL
    assert rel(np.array(out_s["T"])[2:3], out_p["T"]) < TOL
    assert rel(out_s["lam"], out_p["lam"]) < TOL
    assert rel(out_s["T_after"], out_p["T_after"]) < TOL
    for link, slink in zip(robot.links, sp.links):
        c = link_cop(slink)
        assert c.exists and abs(c.l_n - link.l_cop) <= TOL * link.l_cop and abs(c.l_t) < TOL


def test_table1_impact_as_spatial(table1):
    for seed in range(6):
        compare_impact(table1, seed)


@settings(max_examples=15)
@given(robots(n_min=1, n_max=6), st.integers(0, 2**31))
def test_random_planar_impacts_as_spatial(robot, seed):
    compare_impact(robot, seed)
