"""The exact 3-D impulse model against Pinocchio, conservation laws and the 3-D CoP (physics notes).

Reference: a KKT solve built from Pinocchio's CRBA and the point Jacobian of a
frame placed at the impact point, then ``rnea(q, 0, dv, fext)``, whose ``data.f``
are the joint reaction impulses (joint axes) and whose ``tau`` are the joint
impulses (zero at free joints, the applied dtau at actuated ones, the brake
impulse at locked ones).
"""

from __future__ import annotations

import numpy as np
import pytest

from dynamics.spatial import SpatialLink, parametric
from spatial_cases import PinContact, random_robot, random_state

TOL = 1e-9
MODES = ("free", "locked", "actuated")


def rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size == b.size:
        a = a.reshape(b.shape)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def reference(robot, q, v, k, p, P, dtau, modes):
    pc = PinContact(robot, q, k, p)
    J, C, M = pc.J, pc.C, pc.M
    applied = np.zeros(robot.nv)
    for r, d in enumerate(robot.actuated):
        if d < 6 or modes[d - 6] == "actuated":
            applied[d] = dtau[r]
    rhs = J.T @ P + applied
    locked = [6 + i for i, m in enumerate(modes) if m == "locked"]
    E = np.zeros((len(locked), robot.nv))
    for r, d in enumerate(locked):
        E[r, d] = 1.0
    K = np.block([[M, -E.T], [E, np.zeros((len(locked), len(locked)))]])
    sol = np.linalg.solve(K, np.r_[rhs, np.zeros(len(locked))])
    dv = sol[:robot.nv]
    tau = pc.reactions(dv, P)
    f = np.array([pc.data.f[j].vector for j in range(2, pc.model.njoints)]).T
    return dv, f, tau, C, J, applied, sol[robot.nv:]


@pytest.mark.parametrize("seed", range(20))
def test_impact_matches_pinocchio(seed):
    rng = np.random.default_rng(500 + seed)
    robot = random_robot(rng)
    q, v, _ = random_state(rng, robot)
    k = int(rng.integers(1, robot.n + 1))
    modes = tuple(str(m) for m in rng.choice(MODES, robot.n))
    p = rng.uniform(-0.5, 0.5, 3)
    P = rng.normal(size=3) * 10
    dtau = rng.normal(size=len(robot.actuated))
    th = robot.parameter_values()
    out = parametric(robot).impact(k, modes)(q=q, v=v, p=p, P=P, dtau=dtau, theta=th)
    dv, f, tau, C, J, applied, lam = reference(robot, q, v, k, p, P, dtau, modes)
    assert rel(out["dv"], dv) < TOL
    assert rel(np.vstack([np.array(out["N_local"]), np.array(out["T_local"])]), f) < TOL
    assert rel(out["point"], C) < TOL
    # joint impulses: free 0, actuated the applied dtau, locked the brake impulse
    lam_out = np.array(out["lam"]).ravel()
    for i, m in enumerate(modes):
        expect = {"free": 0.0, "actuated": applied[6 + i], "locked": lam_out[i]}[m]
        assert abs(tau[6 + i] - expect) < TOL * max(1.0, np.abs(P).max())
    locked = [i for i, m in enumerate(modes) if m == "locked"]
    if locked:
        assert rel(lam_out[locked], lam) < TOL
    # momentum: joint motors and brakes are internal; wheels add a pure torque, thrusters a force
    if robot.base.actuation != "thrusters":
        assert rel(out["dp"], P) < TOL
    if robot.base.actuation == "free":
        assert rel(out["dL"], np.cross(C, P)) < TOL


@pytest.mark.parametrize("seed", range(5))
def test_energy_change_is_the_work_of_the_impulse(seed):
    """Free joints, unactuated base: T+ - T- = P . (v_C- + v_C+) / 2."""
    rng = np.random.default_rng(900 + seed)
    robot = random_robot(rng, actuation="free")
    q, v, _ = random_state(rng, robot)
    k = robot.n
    p, P = rng.uniform(-0.5, 0.5, 3), rng.normal(size=3) * 10
    mb = parametric(robot)
    th = robot.parameter_values()
    out = mb.impact(k, "free")(q=q, v=v, p=p, P=P, dtau=np.zeros(0), theta=th)
    J = np.array(mb.point(k)(q=q, p=p, theta=th)["J"])
    vc0, vc1 = J @ v, J @ (v + np.array(out["dv"]).ravel())
    dT = float(out["T_after"]) - float(out["T_before"])
    assert abs(dT - P @ (vc0 + vc1) / 2) < TOL * max(1.0, abs(dT))


def cop_last_link(rng, n):
    """A random chain whose last link has I^c_st = 0 about its axis, and that link's CoP data."""
    from dynamics.spatial.cop import link_cop  # noqa: PLC0415
    from test_spatial_cop import make_link  # noqa: PLC0415

    base = random_robot(rng, n=n, actuation="free")
    last, _ = make_link(rng, 0.0)
    last = SpatialLink(name="tip", joint=f"joint{n}", mass=last.mass, cm=last.cm, inertia=last.inertia,
                       axis=last.axis, next_xyz=(0.0, 0.0, 0.1))
    from dataclasses import replace  # noqa: PLC0415

    robot = replace(base, links=base.links[:-1] + (last,))
    return robot, link_cop(last)


@pytest.mark.parametrize("seed", range(10))
def test_cop_line_gives_zero_reactions_on_a_free_chain(seed):
    """physics-3d: with free joints every reaction is zero iff the impact is on the last link's CoP line
    with P along s; the inboard bodies do not move."""
    rng = np.random.default_rng(1300 + seed)
    robot, cop = cop_last_link(rng, int(rng.integers(2, 8)))
    assert cop.exists
    q, v, _ = random_state(rng, robot)
    p = np.array(cop.point) + rng.uniform(-0.5, 0.5) * np.array(cop.direction)
    mb = parametric(robot)
    th = robot.parameter_values()
    fk = mb.fk(q=q, theta=th)
    R = np.array(fk["R"])[:, 3 * robot.n:3 * robot.n + 3]
    P = 4.0 * (R @ np.array(cop.direction))
    out = mb.impact(robot.n, "free")(q=q, v=v, p=p, P=P, dtau=np.zeros(0), theta=th)
    assert np.abs(np.array(out["N"])).max() < 1e-9 * 4 and np.abs(np.array(out["T"])).max() < 1e-9 * 4
    assert np.abs(np.array(out["dv"]).ravel()[:robot.nv - 1]).max() < 1e-9
    # off the line (shifted along n), the last joint reacts
    R_nst = np.array(cop.frame)
    off = mb.impact(robot.n, "free")(q=q, v=v, p=p + 0.1 * R_nst[:, 0], P=P, dtau=np.zeros(0), theta=th)
    assert np.abs(np.array(off["N"])[:, -1]).max() > 1e-3
