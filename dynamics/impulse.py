"""The exact impulsive impact model of a free-floating chain.

During an impulsive impact the configuration q is frozen and the velocities
jump (physics notes, "use the exact multibody impulse model"):

    M(q) dv = J_c(q)^T P + S^T dtau + E^T lam,    E dv = 0

P is the impact impulse at the contact point (inertial, N s), dtau the
actuator torque impulses, and E selects the locked joints whose brake
supplies the unknown impulse lam. The joint reaction impulses then follow
from :func:`dynamics.reactions.backward_pass` over the momentum jumps.

Joint modes: ``free`` (no torque impulse), ``locked`` (no relative motion),
``actuated`` (the given torque impulse). Base DOFs that are actuated (a
reaction wheel's theta_b, or thrusters) always take their entry of dtau.
"""

from __future__ import annotations

import math

import casadi as ca

from .kinematics import angular_jacobian, body_angles, body_origins, body_point, cm_local, cm_positions, cross2, rot
from .errors import ModelError
from .inertia import kinetic_energy, mass_matrix
from .motion import ldl_solve, selection_matrix
from .reactions import backward_pass
from .robot import Robot

JOINT_MODES = ("free", "locked", "actuated")


def applied_mask(robot: Robot, modes: tuple[str, ...]) -> ca.DM:
    """1 for the entries of dtau that act (base actuators, actuated joints), 0 for free and locked joints."""
    return ca.DM([1.0 if dof < 3 or modes[dof - 3] == "actuated" else 0.0 for dof in robot.actuated])


def effective_torque_impulse(robot: Robot, modes: tuple[str, ...], dtau):
    """Generalized impulse S^T dtau with the entries of free and locked joints removed."""
    return selection_matrix(robot).T @ (applied_mask(robot, modes) * dtau)


def velocity_jump(robot: Robot, q, G, modes: tuple[str, ...]):
    """Solve the impact equations for dv given the generalized impulse G.

    Returns dv (nv) and the locked joints' impulses lam (one per joint, zero where not locked).
    """
    M = mass_matrix(robot, q)
    locked = [3 + i for i, m in enumerate(modes) if m == "locked"]
    free = [j for j in range(robot.nv) if j not in locked]
    dv_free = ldl_solve(M[free, free], G[free])
    dv = ca.SX.zeros(robot.nv) if isinstance(q, ca.SX) else ca.MX.zeros(robot.nv)
    for r, j in enumerate(free):
        dv[j] = dv_free[r]
    resid = M @ dv - G
    lam = ca.vertcat(*[resid[3 + i] if modes[i] == "locked" else 0 for i in range(robot.n)])
    return dv, lam


def contact_wrench(robot: Robot, q, k: int, p_local, P):
    """Body-wrench matrix (3 x (n+1)) of an impulse P at p_local on body k."""
    w = ca.SX.zeros(3, robot.n + 1) if isinstance(q, ca.SX) else ca.MX.zeros(3, robot.n + 1)
    arm = rot(body_angles(robot, q)[k]) @ p_local
    w[0:2, k] = P
    w[2, k] = cross2(arm, P)
    return w


def cop_point(robot: Robot, k: int):
    """CoP of link k in its own frame: on the joint-to-CM line at l_cop (eq. 12)."""
    link = robot.links[k - 1]
    c = cm_local(robot, k)
    return c * (link.l_cop / link.rho)


def ic2_torque_impulse(robot: Robot, q, p_local, P):
    """IC2 torque impulses (n_act) for an impact on the last link.

    z-component of (r_CoP - r_IP) x P at every joint and at the reaction
    wheel (eq. 53 and the remark after it; physics notes, "IC2 in impulse
    form"). Thruster translation DOFs get zero.
    """
    n = robot.n
    angles = body_angles(robot, q)
    d = rot(angles[n]) @ (cop_point(robot, n) - p_local)
    tau = cross2(d, P)
    return ca.vertcat(*[0 if dof < 2 else tau for dof in robot.actuated])


def fixed_pivot_chain(robot: Robot, q, k: int, p_local, P, joint_torques):
    """Reaction impulses predicted by eq. (7) applied link by link.

    Each link is taken to turn about its own joint held fixed (the paper's
    quasi-static assumption); the impacted link k takes P, and each inboard
    link takes, at its outer joint, the reaction it sends outwards. Torque
    impulses joint_torques (one per joint) act as in the multibody model.
    Returns the reaction impulse on link i through joint i (2 x n), zero for
    joints outboard of k.
    """
    origins = body_origins(robot, q)
    cms = cm_positions(robot, q)
    point = body_point(robot, q, k, p_local)
    out = [ca.DM.zeros(2)] * robot.n
    load, at = P, point
    for i in range(k, 0, -1):
        link = robot.links[i - 1]
        J = origins[i]
        rho = cms[i] - J
        I_o = link.inertia + link.mass * ca.dot(rho, rho)
        tau_net = joint_torques[i - 1] - (joint_torques[i] if i < k else 0)
        w = (cross2(at - J, load) + tau_net) / I_o
        N = link.mass * w * ca.vertcat(-rho[1], rho[0]) - load
        out[i - 1] = N
        load, at = -N, J
    return ca.horzcat(*out)


def impact_response(robot: Robot, q, v, k: int, p_local, P, dtau, modes: tuple[str, ...]) -> dict:
    """All quantities of an impulsive impact on body k (symbolic).

    Returns a dict of expressions: dv, N, N_local, T, omega, omega_eq7,
    lam, T_before, T_after, dp (linear momentum jump).
    """
    w = contact_wrench(robot, q, k, p_local, P)
    point = body_point(robot, q, k, p_local)
    Jc = ca.jacobian(point, q)
    G = Jc.T @ P + effective_torque_impulse(robot, modes, dtau)
    dv, lam = velocity_jump(robot, q, G, modes)
    cms = cm_positions(robot, q)
    dvc = [ca.jacobian(c, q) @ dv for c in cms]
    dw = [angular_jacobian(robot, b) @ dv for b in range(robot.n + 1)]
    N, N_local, T = backward_pass(robot, q, dvc, dw, w)
    Pn = ca.sqrt(ca.dot(P, P))
    omega = ca.vertcat(*[ca.sqrt(ca.dot(N[:, i], N[:, i])) for i in range(robot.n)]) / Pn
    # The fixed-pivot comparison uses the torque impulses the joints apply in the exact model.
    Teff = [T[i] for i in range(robot.n)]
    Neq7 = fixed_pivot_chain(robot, q, k, p_local, P, Teff + [0])
    omega7 = ca.vertcat(*[ca.sqrt(ca.dot(Neq7[:, i], Neq7[:, i])) for i in range(robot.n)]) / Pn
    masses = [robot.base.mass] + [l.mass for l in robot.links]
    dp = sum(m * d for m, d in zip(masses, dvc))
    return dict(dv=dv, N=N, N_local=N_local, T=T, omega=omega, omega_eq7=omega7, lam=lam,
                T_before=kinetic_energy(robot, q, v), T_after=kinetic_energy(robot, q, v + dv), dp=dp,
                point=point)


# ---------------------------------------------------------------------- analysis helpers
def cm_line(robot: Robot, k: int):
    """Unit vector along link k's joint-to-CM line, in link k's frame.

    The CoP and the meaning of "normal impact" follow this line, not the link
    axis, when the CM is off the axis (physics notes, "A CM off the link axis").
    """
    link = robot.links[k - 1]
    return ca.vertcat(link.cm, link.cm_offset) / link.rho


def impact_direction(robot: Robot, q, k: int, phi):
    """Inertial unit vector at angle ``phi`` (rad, counter-clockwise) from link k's joint-to-CM line.

    ``phi = pi/2`` is a normal impact pushing towards the link's local +y side.
    """
    e = rot(body_angles(robot, q)[k]) @ cm_line(robot, k)
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(c * e[0] - s * e[1], s * e[0] + c * e[1])


def single_body_prediction(robot: Robot, q, k: int, p_local, P) -> dict:
    """The paper's single-body, fixed-pivot view of an impact on link k (eqs. 7-9, 36, 40).

    The impact line crosses the joint-to-CM line at ``l_eff`` from the joint
    (``l_eff = l`` for an impact point on that line); C_ID = m rho l_eff / I_o
    (eq. 8), phi is the angle from the line to P (rad, in (-pi, pi]) and
    Omega~ follows eq. (7) through :func:`dynamics.percussion.omega_tilde`.
    For an impulse along the line (sin phi = 0) C_ID is undefined (reported
    as NaN) and eq. (7) gives Omega~ = 1 whatever the point.

    Returns a dict of expressions ``c_id``, ``phi``, ``r_tilde`` (eq. 40) and ``omega``.
    """
    from . import percussion  # noqa: PLC0415 - closed-form CoP theory, imported where it is used

    link = robot.links[k - 1]
    e_local = cm_line(robot, k)
    R = rot(body_angles(robot, q)[k])
    P_local = R.T @ P
    along = ca.dot(e_local, P_local)
    across = cross2(e_local, P_local)
    phi = ca.atan2(across, along)
    I_o = link.inertia + link.mass * link.rho**2
    # C_ID sin(phi) |P| = m rho (p x P) / I_o: the moment of P about the joint, scaled.
    moment = cross2(p_local, P_local)
    degenerate = ca.fabs(across) <= 1e-14 * ca.sqrt(ca.dot(P, P))
    c_id = ca.if_else(degenerate, math.nan, link.mass * link.rho * moment / (I_o * ca.if_else(degenerate, 1, across)))
    omega = ca.if_else(degenerate, 1.0, percussion.omega_tilde(ca.if_else(degenerate, 1, c_id), phi))
    return dict(c_id=c_id, phi=phi, r_tilde=(c_id - 1) / link.c_md, omega=omega)


def analysis_response(robot: Robot, q, v, k: int, p_local, P, dtau, joints) -> dict:
    """:func:`impact_response` plus what an analysis reports (symbolic).

    ``joints`` is a tuple of joint modes, or ``"ic2"``: every joint actuated
    with the IC2 torque impulses of :func:`ic2_torque_impulse` (impact on the
    last link only) added to ``dtau``. Extra outputs: ``dtau_applied`` (the actuator
    torque impulses applied, n_act), ``dL`` (angular momentum jump about the
    inertial origin), ``c_id``, ``phi``, ``r_tilde``, ``omega_single`` (eq. 7 for
    link k alone on a fixed joint).
    """
    from .inertia import momentum  # noqa: PLC0415

    if joints == "ic2":
        if k != robot.n:
            raise ModelError(f"IC2 needs the impact on the last link ({robot.n}), got link {k}")
        applied = dtau + ic2_torque_impulse(robot, q, p_local, P)
        modes = ("actuated",) * robot.n
    else:
        applied = dtau
        modes = tuple(joints)
    out = impact_response(robot, q, v, k, p_local, P, applied, modes)
    # Report only the torque impulses that act: a free or locked joint ignores its dtau entry.
    out["dtau_applied"] = applied_mask(robot, modes) * applied
    _, L0 = momentum(robot, q, v)
    _, L1 = momentum(robot, q, v + out["dv"])
    out["dL"] = L1 - L0
    single = single_body_prediction(robot, q, k, p_local, P)
    out.update(c_id=single["c_id"], phi=single["phi"], r_tilde=single["r_tilde"], omega_single=single["omega"])
    return out
