"""The 3-D CoP of a link about a fixed revolute axis, proven with Pinocchio's impulse response.

A fixed-base Pinocchio model holds the link on one ``RevoluteUnaligned`` joint. An
impulse P at a point C of the link gives the joint-rate jump M dv = J_C^T P, and
``rnea(q, 0, dv, fext)`` then returns in ``data.f[1]`` the impulsive wrench the
bearing transmits: zero (force and moment) on the CoP line with P along s, and
zero force (not moment) on the zero-force plane when I^c_st != 0.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from dynamics.spatial.cop import link_cop
from dynamics.spatial.model import SpatialLink


def bearing_impulse(link, point, P):
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    j = model.addJoint(0, pin.JointModelRevoluteUnaligned(np.array(link.axis)), pin.SE3.Identity(), "j")
    model.appendBodyToJoint(j, pin.Inertia(link.mass, np.array(link.cm), np.array(link.inertia)), pin.SE3.Identity())
    data = model.createData()
    q = np.zeros(1)
    M = pin.crba(model, data, q)
    f_local = pin.Force(P, np.cross(point, P))  # joint frame = world at q = 0
    dv = np.linalg.solve(M, [np.array(link.axis) @ np.cross(point, P)])
    pin.rnea(model, data, q, np.zeros(1), dv, [pin.Force.Zero(), f_local])
    return data.f[1].linear.copy(), data.f[1].angular.copy()


def make_link(rng, I_st):
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    n = np.cross(a, rng.normal(size=3))
    n /= np.linalg.norm(n)
    s = np.cross(a, n)
    R = np.c_[n, s, a]
    rho, r_t = rng.uniform(0.05, 0.6), rng.uniform(-0.3, 0.3)
    Inn, Iss = rng.uniform(0.05, 0.3, 2)
    Itt = rng.uniform(abs(Inn - Iss) + 0.01, Inn + Iss - 0.01)
    Ib = np.array([[Inn, rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02)],
                   [0.0, Iss, I_st], [0.0, 0.0, Itt]])
    Ib = np.triu(Ib) + np.triu(Ib, 1).T
    Ic = R @ Ib @ R.T
    assert np.linalg.eigvalsh(Ic).min() > 0
    return SpatialLink(name="l", joint="j", mass=float(rng.uniform(1, 20)), cm=tuple(rho * n + r_t * a),
                       inertia=tuple(map(tuple, Ic)), axis=tuple(a), next_xyz=(0.0, 0.0, 0.0)), s


@pytest.mark.parametrize("seed", range(20))
def test_cop_line_has_zero_reaction(seed):
    rng = np.random.default_rng(seed)
    link, s = make_link(rng, 0.0)
    c = link_cop(link)
    assert c.exists and abs(abs(np.dot(c.direction, s)) - 1) < 1e-12
    for l_s in (0.0, rng.uniform(-1, 1)):
        F, N = bearing_impulse(link, np.array(c.point) + l_s * np.array(c.direction), 7.0 * np.array(c.direction))
        assert np.abs(F).max() < 1e-12 * 7 and np.abs(N).max() < 1e-12 * 7


@pytest.mark.parametrize("seed", range(10))
def test_zero_force_plane_without_cop(seed):
    rng = np.random.default_rng(100 + seed)
    link, _ = make_link(rng, rng.choice([-1, 1]) * rng.uniform(0.005, 0.02))
    c = link_cop(link)
    assert not c.exists and c.rho > 0
    F, N = bearing_impulse(link, np.array(c.point), 5.0 * np.array(c.direction))
    assert np.abs(F).max() < 1e-12 * 5 and np.abs(N).max() > 1e-4


def test_cm_on_the_axis_has_no_cop():
    link = SpatialLink(name="l7", joint="j7", mass=0.3, cm=(0.0, 0.0, 0.02), inertia=((1e-3, 0, 0), (0, 1e-3, 0), (0, 0, 1e-3)),
                       axis=(0.0, 0.0, 1.0), next_xyz=(0.0, 0.0, 0.045))
    c = link_cop(link)
    assert c.rho == 0.0 and not c.exists and math.isnan(c.l_n)
