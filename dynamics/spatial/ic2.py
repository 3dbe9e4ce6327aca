"""Spatial IC2: actuator impulses that keep an impact on the last link out of the joints.

Closed-form couple rule (physics notes, "Spatial IC2"). Let the last link n turn
about its own joint axis a as a free body with zero joint force. With rho the
radial CM offset from the axis and s = a x rho / |rho|, the impulse component
P_s = (P . s) s alone can do that: the link turns at omega = (P . s) / (m rho)
about a, and the couple it needs from its joint is

    N* = I^c (omega a) - (r_C - r_cm) x P_s + (r_X - r_C) x (P - P_s)   (inertial axes),

the last term moving the rest of P to the CoP point X of the link (l_s = 0 on its CoP
line, :mod:`dynamics.spatial.cop`), as the planar rule moves all of P to the CoP.

Passing N* through every joint, motor k supplies dtau_k = N* . a_k (its bearing the
rest) and a 3-axis reaction wheel (or the thrusters' torque part) absorbs it on the
base: dtau_base = R_0^T N*. Every joint force is then zero for P along s; for any P
what remains is the free-joint response to P - P_s applied at X. With parallel axes this is the
planar rule dtau = (l_cop - l) x P at every joint and the wheel (eq. 53).

Regularised least squares: the joint reaction forces are affine in the actuator
impulses, F = F_0 + G dtau (every joint actuated); the impulses minimising
sum_i |F_i|^2 + mu |dtau|^2 are dtau = -(G^T G + mu I)^{-1} G^T F_0. Without mu the
problem is ill-conditioned on real arms (physics notes), so mu > 0 (1/m^2: it
weighs N m s against N s).
"""

from __future__ import annotations

import math

import casadi as ca

from . import dynamics as _dy
from . import impulse as _imp


def ic2_couple(robot, kin, p, P) -> dict:
    """Expressions of the IC2 rule for the impulse P (inertial, N s) at p (last link's frame, m).

    Returns dict: dtau (n_act, ``robot.actuated`` order; N m s, thruster forces 0), couple (N*,
    inertial, N m s), P_s (the compensable part of P, inertial, N s), s (unit, inertial), omega
    (the last link's rate jump about its axis, rad/s), cop (X, the last link's frame, m). Needs rho > 0 (a CM off the last axis).
    """
    n = robot.n
    I_n = _dy.inertias(robot)[n]
    R, o = kin.world[n]
    a = kin.world_axis(n)
    a = a / ca.norm_2(a)
    r = R @ I_n.c
    radial = r - ca.dot(r, a) * a
    rho2 = ca.dot(radial, radial)
    s_unnorm = ca.cross(a, radial)                         # |s_unnorm| = rho
    Ps_scalar = ca.dot(P, s_unnorm)                        # = (P . s) rho
    P_s = Ps_scalar / rho2 * s_unnorm
    w = Ps_scalar / (I_n.m * rho2) * a                     # omega a, omega = (P . s) / (m rho)
    C = kin.point(n, p)
    Ic = R @ I_n.Ic @ R.T
    # The CoP point X at l_s = 0 (cop.py): l_n = rho + I^c_tt / (m rho), l_t = r_t - I^c_nt / (m rho).
    nrm = radial / ca.sqrt(rho2)
    l_n = ca.sqrt(rho2) + ca.dot(a, Ic @ a) / (I_n.m * ca.sqrt(rho2))
    l_t = ca.dot(r, a) - ca.dot(nrm, Ic @ a) / (I_n.m * ca.sqrt(rho2))
    X = o + l_n * nrm + l_t * a
    # P_s turns the link about its axis with no joint force; the rest of P is moved to X.
    couple = Ic @ w - ca.cross(C - (o + r), P_s) + ca.cross(X - C, P - P_s)
    R0 = kin.world[0][0]
    base = R0.T @ couple
    dtau = []
    for d in robot.actuated:
        if d < 3:
            dtau.append(0)
        elif d < 6:
            dtau.append(base[d - 3])
        else:
            dtau.append(ca.dot(couple, kin.world_axis(d - 5)))
    # A CM on the axis (within round-off) has no CoP: nan rather than 1e15 N m s of round-off.
    ok = rho2 > 1e-20 * (1.0 + ca.dot(r, r))
    out = {"dtau": ca.vertcat(*dtau), "couple": couple, "P_s": P_s, "s": s_unnorm / ca.sqrt(rho2),
           "omega": ca.dot(w, a), "cop": R.T @ (X - o)}
    return {key: ca.if_else(ok, val, math.nan) for key, val in out.items()}


IC2_OUTPUTS = ("dtau", "couple", "P_s", "s", "omega", "cop")


def least_squares(robot, kin, v, k: int, p, P, mu) -> dict:
    """Expressions of the regularised least-squares actuator impulse (module docstring).

    Every joint and base actuator takes part. Returns dict: dtau (n_act, N m s / N s), objective
    (sum_i |F_i|^2, N^2 s^2, at that dtau), objective_free (the same with no actuator impulse) and
    the impact outputs of :func:`dynamics.spatial.impulse.impact_response` at that dtau.
    """
    nact = len(robot.actuated)
    x = ca.SX.sym("x", nact)
    modes = ("actuated",) * robot.n
    out = _imp.impact_response(robot, kin, v, k, p, P, x, modes)
    F = ca.vec(out["N"])
    G = ca.jacobian(F, x)
    F0 = ca.substitute(F, x, ca.SX.zeros(nact))
    A = G.T @ G + mu * ca.SX.eye(nact)
    dtau = -ca.solve(A, G.T @ F0)
    res = {key: ca.substitute(val, x, dtau) for key, val in out.items()}
    Fd = F0 + G @ dtau
    res.update(dtau=dtau, objective=ca.dot(Fd, Fd), objective_free=ca.dot(F0, F0))
    return res


LS_OUTPUTS = ("dtau", "objective", "objective_free") + _imp.IMPACT_OUTPUTS
