"""The exact multibody impulse model (Multibody.impact / impact_analysis) against physics.

Each test checks a law that does not come from the code under test: the CoP
property, momentum balance, the energy identity of an impulse, the rigid-body
limit of locked joints, the fixed-pivot closed form of eq. (7) and the IC2
filtering derived in the physics notes. The Pinocchio cross-check is in
test_impulse_pinocchio.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dynamics import Multibody, planar_chain
from dynamics.robot import Base, Link, Robot
from impact_strategies import cm_line, cross2, finite, robots, rot, states

HYP = settings(max_examples=20, deadline=None)


def eq7(c_id, phi):
    """Eq. (7) written out here (not dynamics.percussion): Omega~^2 = 1 + (C_ID^2 - 2 C_ID) sin^2 phi,
    evaluated as the equal sum cos^2 phi + (1 - C_ID)^2 sin^2 phi, which keeps full precision near zero."""
    return math.hypot(math.cos(phi), (1.0 - c_id) * math.sin(phi))


def run(mb: Multibody, q, v, k, p, P, joints="free", dtau=None):
    """Numeric outputs of Multibody.impact_analysis as numpy arrays."""
    dtau = np.zeros(len(mb.robot.actuated)) if dtau is None else dtau
    out = mb.impact_analysis(k, joints)(q=q, v=v, p=p, P=P, dtau=dtau)
    scalars = ("T_before", "T_after", "dL", "c_id", "phi", "r_tilde", "omega_single")
    return {key: float(val) if key in scalars else np.array(val, dtype=float) if key in ("N", "N_local")
            else np.array(val, dtype=float).ravel() for key, val in out.items()}


def abs_angle(q, k):
    return float(q[2] + sum(q[3:3 + k]))


def cop_local(link: Link) -> np.ndarray:
    return cm_line(link) * link.l_cop


def normal_inertial(q, k, link: Link, sign=1.0) -> np.ndarray:
    """Unit vector normal to link k's joint-to-CM line, inertial frame."""
    e = rot(abs_angle(q, k)) @ cm_line(link)
    return sign * np.array([-e[1], e[0]])


# --------------------------------------------------------------------------- CoP: zero reactions
@pytest.mark.parametrize("q_deg", [(0, 0, 0, -90, 90), (0.3, -1.2, 25, 40, -70), (2, 1, -130, 170, 15)])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_table1_normal_impact_at_cop_sends_nothing_inboard(table1, table1_mb, q_deg, sign):
    q = np.array([q_deg[0], q_deg[1]] + [math.radians(a) for a in q_deg[2:]])
    link = table1.links[-1]
    P = 7.5 * normal_inertial(q, 2, link, sign)
    out = run(table1_mb, q, np.zeros(5), 2, cop_local(link), P)
    assert np.abs(out["N"]).max() <= 1e-9 * 7.5
    assert np.abs(out["dv"][:4]).max() <= 1e-12          # base and joint 1 do not move
    # The last link turns about its joint: the joint point's velocity jump is zero.
    _, J, _ = table1_mb.point(2)(q, [0.0, 0.0])
    assert np.abs(np.array(J) @ out["dv"]).max() <= 1e-12


@HYP
@given(data=st.data())
def test_random_chain_normal_impact_at_cop_sends_nothing_inboard(data):
    """Any free-floating chain, any pose, CM offsets anywhere (last link included): CoP on the joint-CM line."""
    robot = data.draw(robots())
    q, v = data.draw(states(robot))
    mb = Multibody(robot)
    link = robot.links[-1]
    mag = data.draw(st.floats(0.1, 50.0, **finite))
    P = mag * normal_inertial(q, robot.n, link, data.draw(st.sampled_from([1.0, -1.0])))
    out = run(mb, q, v, robot.n, cop_local(link), P)
    assert np.abs(out["N"]).max() <= 1e-9 * mag
    assert np.abs(out["dv"][:3 + robot.n - 1]).max() <= 1e-9 * mag
    assert out["c_id"] == pytest.approx(1.0, abs=1e-12)
    assert out["r_tilde"] == pytest.approx(0.0, abs=1e-11)


def test_off_axis_cm_moves_the_cop_and_the_normal():
    """With the last CM off the axis the zero-reaction impact is on the joint-CM line, normal to it; the
    same distance along the axis, normal to the axis, is not reaction-free."""
    robot = planar_chain([30, 20], [3.33, 2.5], [0.3, 0.3], [1.0, 1.0], cm_offsets=[0.05, 0.12])
    mb = Multibody(robot)
    q = np.array([0.1, -0.2, 0.3, -1.2, 1.4])
    link = robot.links[-1]
    on_line = run(mb, q, np.zeros(5), 2, cop_local(link), normal_inertial(q, 2, link))
    assert np.abs(on_line["N"]).max() <= 1e-10
    axis_normal = rot(abs_angle(q, 2)) @ np.array([0.0, 1.0])
    on_axis = run(mb, q, np.zeros(5), 2, np.array([link.l_cop, 0.0]), axis_normal)
    assert on_axis["omega"][1] > 0.05


# --------------------------------------------------------------------------- conservation laws
@HYP
@given(data=st.data())
def test_momentum_jumps_by_the_external_impulses(data):
    """dp = P (+ thruster force impulses); dL about the origin = r_IP x P (+ base actuator moments):
    joint torques and brake impulses are internal."""
    robot = data.draw(robots())
    q, v = data.draw(states(robot))
    mb = Multibody(robot)
    k = data.draw(st.integers(1, robot.n))
    modes = tuple(data.draw(st.sampled_from(("free", "locked", "actuated"))) for _ in range(robot.n))
    dtau = np.array([data.draw(st.floats(-5, 5, **finite)) for _ in robot.actuated])
    p = np.array([data.draw(st.floats(0, 1, **finite)) * robot.links[k - 1].length, data.draw(st.floats(-0.1, 0.1))])
    P = np.array([data.draw(st.floats(-20, 20, **finite)) for _ in range(2)])
    out = run(mb, q, v, k, p, P, modes, dtau)
    p0, L0 = (np.array(x, dtype=float).ravel() for x in mb.momentum(q, v))
    p1, L1 = (np.array(x, dtype=float).ravel() for x in mb.momentum(q, v + out["dv"]))
    r_ip = np.array(mb.point(k)(q, p)[0]).ravel()
    F_base, M_base = np.zeros(2), 0.0
    if robot.base.actuation == "thrusters":
        F_base, M_base = dtau[0:2], dtau[2]
    elif robot.base.actuation == "reaction_wheel":
        M_base = dtau[0]
    scale = 1.0 + np.abs(P).max() + np.abs(dtau).max()
    assert np.allclose(p1 - p0, P + F_base, atol=1e-9 * scale, rtol=0)
    assert np.allclose(out["dp"], P + F_base, atol=1e-9 * scale, rtol=0)
    dL = cross2(r_ip, P) + cross2(q[0:2], F_base) + M_base
    assert float((L1 - L0)[0]) == pytest.approx(dL, abs=1e-9 * scale * (1 + np.abs(q[:2]).max() + 5))
    assert out["dL"] == pytest.approx(dL, abs=1e-9 * scale * (1 + np.abs(q[:2]).max() + 5))


@HYP
@given(data=st.data())
def test_energy_change_is_the_work_of_the_impulses(data):
    """T_after - T_before = G . (v + dv/2), G = J_c^T P + S^T dtau + E^T lam: impulses work on the mean velocity.

    A brake impulse lam works only on a locked joint's pre-impact rate (its rate does not jump). The energy
    may rise: an impulse can add energy.
    """
    robot = data.draw(robots(n_max=3))
    q, v = data.draw(states(robot))
    mb = Multibody(robot)
    k = data.draw(st.integers(1, robot.n))
    modes = tuple(data.draw(st.sampled_from(("free", "locked", "actuated"))) for _ in range(robot.n))
    dtau = np.array([data.draw(st.floats(-5, 5, **finite)) for _ in robot.actuated])
    p = np.array([data.draw(st.floats(0, 1, **finite)) * robot.links[k - 1].length, 0.0])
    P = np.array([data.draw(st.floats(-20, 20, **finite)) for _ in range(2)])
    out = run(mb, q, v, k, p, P, modes, dtau)
    J = np.array(mb.point(k)(q, p)[1])
    S = np.zeros((len(robot.actuated), robot.nv))
    for r, c in enumerate(robot.actuated):
        S[r, c] = 1.0
    G = J.T @ P + S.T @ out["dtau_applied"]
    G[3:] += out["lam"]
    work = G @ (v + 0.5 * out["dv"])
    T0 = float(mb.energy(q, v))
    T1 = float(mb.energy(q, v + out["dv"]))
    assert T1 - T0 == pytest.approx(work, abs=1e-9 * (1 + abs(T0) + abs(T1)))
    assert out["T_after"] - out["T_before"] == pytest.approx(work, abs=1e-9 * (1 + abs(T0) + abs(T1)))
    locked = [3 + i for i, m in enumerate(modes) if m == "locked"]
    assert np.abs(out["dv"][locked]).max(initial=0.0) <= 1e-12 * (1 + np.abs(out["dv"]).max())


# --------------------------------------------------------------------------- locked joints: one rigid body
@HYP
@given(data=st.data())
def test_locked_joints_make_one_rigid_body(data):
    """Velocity jumps, reaction impulses and brake moments from an independent composite-body computation."""
    robot = data.draw(robots())
    q, v = data.draw(states(robot))
    mb = Multibody(robot)
    k = data.draw(st.integers(1, robot.n))
    p = np.array([data.draw(st.floats(0, 1, **finite)) * robot.links[k - 1].length, data.draw(st.floats(-.2, .2))])
    P = np.array([data.draw(st.floats(-20, 20, **finite)) for _ in range(2)])
    out = run(mb, q, v, k, p, P, "locked")
    joints, cms, _, _ = (np.array(x, dtype=float) for x in mb.fk(q))
    cms = cms.T
    masses = np.array([robot.base.mass] + [l.mass for l in robot.links])
    inertias = np.array([robot.base.inertia] + [l.inertia for l in robot.links])
    c = masses @ cms / masses.sum()
    I = inertias.sum() + sum(m * np.sum((ck - c) ** 2) for m, ck in zip(masses, cms))
    r_ip = np.array(mb.point(k)(q, p)[0]).ravel()
    dvc = P / masses.sum()
    dw = cross2(r_ip - c, P) / I
    # Independent kinematics of the composite body: every CM moves with the body's velocity field.
    dv_cm = [dvc + dw * np.array([-(ck - c)[1], (ck - c)[0]]) for ck in cms]
    scale = 1.0 + np.abs(P).max()
    assert np.allclose(out["dv"][3:], 0.0, atol=1e-11 * scale)
    assert out["dv"][2] == pytest.approx(dw, abs=1e-11 * scale)
    assert np.allclose(out["dv"][0:2], dv_cm[0], atol=1e-11 * scale)
    for i in range(1, robot.n + 1):
        Ji = joints[:, i - 1]
        outboard = range(i, robot.n + 1)
        ext = P if k >= i else np.zeros(2)
        N = sum(masses[b] * dv_cm[b] for b in outboard) - ext
        T = sum(inertias[b] * dw + cross2(cms[b] - Ji, masses[b] * dv_cm[b]) for b in outboard)
        T -= cross2(r_ip - Ji, P) if k >= i else 0.0
        assert np.allclose(out["N"][:, i - 1], N, atol=1e-9 * scale)
        assert out["T"][i - 1] == pytest.approx(T, abs=1e-9 * scale * 5)
        # The brake supplies exactly the moment the locked joint carries.
        assert out["lam"][i - 1] == pytest.approx(T, abs=1e-9 * scale * 5)


# --------------------------------------------------------------------------- eq. (7): the fixed-pivot limit
def one_link(mass, inertia, r_cm, base_scale):
    return planar_chain([mass], [inertia], [r_cm], [1.0], base_mass=base_scale, base_inertia=base_scale,
                        mount=(0.2, -0.1))


@settings(max_examples=25, deadline=None)
@given(mass=st.floats(1, 50, **finite), gyr=st.floats(0.1, 0.6, **finite), r_cm=st.floats(0.1, 0.9, **finite),
       c_id=st.floats(-0.5, 2.5, **finite), phi=st.floats(-3.1, 3.1, **finite), theta=st.floats(-3, 3, **finite))
def test_single_link_on_a_massive_base_reproduces_eq7(mass, gyr, r_cm, c_id, phi, theta):
    """Base of 1e9 kg and 1e9 kg m^2: the joint cannot move, so eq. (7) holds component by component."""
    inertia = mass * gyr**2
    robot = one_link(mass, inertia, r_cm, 1e9)
    mb = Multibody(robot)
    l = c_id * (inertia + mass * r_cm**2) / (mass * r_cm)       # eq. (8) solved for l, I_o by eq. (4)
    q = np.array([0.3, -0.4, theta, 0.7])
    u = rot(theta + 0.7 + phi) @ np.array([1.0, 0.0])
    out = run(mb, q, np.zeros(4), 1, np.array([l, 0.0]), 3.0 * u)
    expected = eq7(c_id, phi)
    assert out["omega"][0] == pytest.approx(expected, abs=1e-6)
    # The paper's decomposition: -cos(phi) along the link, (C_ID - 1) sin(phi) across it.
    assert np.allclose(out["N_local"][:, 0] / 3.0, [-math.cos(phi), (c_id - 1) * math.sin(phi)], atol=1e-6)
    # The fixed-pivot chain and the single-body closed form are eq. (7) exactly.
    assert out["omega_eq7"][0] == pytest.approx(expected, abs=1e-12)
    assert out["omega_single"] == pytest.approx(expected, abs=1e-12)
    if abs(math.sin(phi)) > 1e-6:
        assert out["c_id"] == pytest.approx(c_id, abs=1e-9)


def test_impulse_along_the_line_has_no_c_id_and_omega_one():
    """sin(phi) = 0: the impact line passes through the joint; C_ID is undefined, eq. (7) gives 1."""
    mb = Multibody(one_link(30.0, 3.33, 0.3, 1e9))
    q = np.array([0.0, 0.0, 0.2, 0.5])
    out = run(mb, q, np.zeros(4), 1, np.array([0.8, 0.0]), 2.0 * (rot(0.7) @ [1.0, 0.0]))
    assert math.isnan(out["c_id"]) and out["omega_single"] == 1.0
    assert out["omega"][0] == pytest.approx(1.0, abs=1e-6)


def test_eq7_error_shrinks_like_one_over_the_base_mass():
    errors = []
    for scale in (1e2, 1e4, 1e6, 1e8):
        mb = Multibody(one_link(30.0, 3.33, 0.3, scale))
        q = np.array([0.0, 0.0, 0.2, 0.5])
        out = run(mb, q, np.zeros(4), 1, np.array([0.9, 0.0]), rot(0.7 + 1.1) @ np.array([1.0, 0.0]))
        errors.append(abs(out["omega"][0] - out["omega_eq7"][0]))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 50) & (ratios < 200)), (errors, ratios)
    assert errors[-1] < 1e-6


def test_fixed_pivot_chain_tends_to_exact_as_the_inboard_inertia_grows():
    """Last joint of a 3-link chain: scaling the base and links 1-2 by s makes eq. (7) exact like 1/s."""
    errors = []
    for s in (1.0, 1e2, 1e4, 1e6):
        links = (Link("a", 20 * s, 2.0 * s, 0.4, 1.0, 1.0), Link("b", 15 * s, 1.2 * s, 0.35, 0.9, 0.9),
                 Link("c", 10.0, 0.8, 0.3, 0.8, 0.8))
        robot = Robot("scaled", Base(200 * s, 40 * s, (0.4, 0.3)), links)
        mb = Multibody(robot)
        q = np.array([0.0, 0.0, 0.4, -1.0, 0.8, 1.2])
        out = run(mb, q, np.zeros(6), 3, np.array([0.65, 0.0]), 4.0 * (rot(0.4 + 1.2 + 1.3) @ [1.0, 0.0]))
        errors.append(abs(out["omega"][2] - out["omega_eq7"][2]))
        assert out["omega_eq7"][2] == pytest.approx(out["omega_single"], abs=1e-12)
    assert errors[0] > 1e-2                       # on the real robot the paper's assumption is visibly off
    ratios = np.array(errors[1:-1]) / np.array(errors[2:])
    assert np.all((ratios > 50) & (ratios < 200)), (errors, ratios)
    assert errors[-1] < 1e-6


# --------------------------------------------------------------------------- IC2 in impulse form
def along_line(q, k, link, P):
    e = rot(abs_angle(q, k)) @ cm_line(link)
    return (e @ P) * e


@pytest.mark.slow
@HYP
@given(data=st.data())
def test_ic2_leaves_the_free_response_to_the_along_axis_component(data):
    """Physics notes: with IC2 what remains equals the free-joint response to the along-line component alone,
    whatever the impact point (the torque impulses move P to the CoP; there only its along-line part loads)."""
    robot = data.draw(robots(actuation=data.draw(st.sampled_from(("reaction_wheel", "thrusters")))))
    q, v = data.draw(states(robot))
    mb = Multibody(robot)
    n, link = robot.n, robot.links[-1]
    p = np.array([data.draw(st.floats(0, 1, **finite)) * link.length, data.draw(st.floats(-0.2, 0.2, **finite))])
    P = np.array([data.draw(st.floats(-20, 20, **finite)) for _ in range(2)])
    ic2 = run(mb, q, v, n, p, P, "ic2")
    ref = run(mb, q, v, n, cop_local(link), along_line(q, n, link, P), "free")
    scale = 1.0 + np.abs(P).max()
    assert np.allclose(ic2["N"], ref["N"], atol=1e-9 * scale)
    assert np.allclose(ic2["dv"][:3 + n - 1], ref["dv"][:3 + n - 1], atol=1e-9 * scale)
    tau = cross2(rot(abs_angle(q, n)) @ (cop_local(link) - p), P)
    for r, dof in enumerate(robot.actuated):
        assert ic2["dtau_applied"][r] == pytest.approx(0.0 if dof < 2 else tau, abs=1e-12 * scale)
    # A normal impact anywhere on the last link: nothing at any joint.
    Pn = P - along_line(q, n, link, P)
    normal = run(mb, q, v, n, p, Pn, "ic2")
    assert np.abs(normal["N"]).max() <= 1e-9 * scale


def filtering_robot(joint2_at_cop: bool) -> Robot:
    t1 = planar_chain([30, 20], [3.33, 2.5], [0.3, 0.3], [1.0, 1.0], actuation="reaction_wheel")
    if not joint2_at_cop:
        return t1
    l1 = t1.links[0]
    return Robot("table1_joint2_at_cop", t1.base, (Link(l1.name, l1.mass, l1.inertia, l1.cm, l1.l_cop, 1.0),
                                                   t1.links[1]))


@pytest.mark.parametrize("q2_deg", [90.0, -90.0])
@pytest.mark.parametrize("joints,at", [("ic2", 0.25), ("ic2", 1.0), ("free", "cop")])
def test_joint2_at_link1_cop_filters_the_along_axis_component(q2_deg, joints, at):
    """Links normal, joint 2 on link 1's CoP (the paper's Fig. 10c variant): joint 1 feels nothing.

    Derivation: link 2 translates along its axis without turning, link 1 turns about a still joint 1,
    struck normally at its CoP by F; v_J2 = l_cop1^2 F / I_o1 = (P_par - F) / m_2, so joint 2 carries
    N_2 = -P_par m_eff / (m_eff + m_2) with m_eff = I_o1 / l_cop1^2.
    """
    robot = filtering_robot(True)
    mb = Multibody(robot)
    l1, l2 = robot.links
    q = np.array([0.2, 0.1, 0.3, -math.pi / 2, math.radians(q2_deg)])
    p = cop_local(l2) if at == "cop" else np.array([at, 0.0])
    P = 5.0 * (rot(abs_angle(q, 2) + math.radians(55)) @ [1.0, 0.0])
    out = run(mb, q, np.zeros(5), 2, p, P, joints)
    assert np.abs(out["N"][:, 0]).max() <= 1e-9 * 5.0
    I_o1 = l1.inertia + l1.mass * l1.cm**2
    m_eff = I_o1 / l1.l_cop**2
    P_par = along_line(q, 2, l2, P)
    assert np.allclose(out["N"][:, 1], -P_par * m_eff / (m_eff + l2.mass), atol=1e-9 * 5.0)
    # On the original Table 1 robot (joint 2 at the tip of link 1) joint 1 does feel it.
    other = run(Multibody(filtering_robot(False)), q, np.zeros(5), 2, p, P, joints)
    assert np.linalg.norm(other["N"][:, 0]) > 0.05 * 5.0


def test_ic2_needs_the_same_torque_at_every_joint_and_the_wheel(table1, table1_mb):
    """Physics notes: the torque at the last joint alone leaves reactions of the free-joint order."""
    q = np.array([0.0, 0.0, 0.0, -math.pi / 2, math.pi / 2])
    p, P = np.array([1.0, 0.0]), np.array([0.0, 4.0])           # normal impact at the tip of link 2
    free = run(table1_mb, q, np.zeros(5), 2, p, P, "free")
    full = run(table1_mb, q, np.zeros(5), 2, p, P, "ic2")
    last_only = np.zeros(3)
    last_only[2] = full["dtau_applied"][2]
    partial = run(table1_mb, q, np.zeros(5), 2, p, P, ("free", "actuated"), last_only)
    assert np.abs(full["N"]).max() <= 1e-9 * 4.0
    assert np.linalg.norm(partial["N"][:, 0]) > 0.3 * np.linalg.norm(free["N"][:, 0])
    assert full["dtau_applied"][0] == full["dtau_applied"][1] == full["dtau_applied"][2]
    assert full["dtau_applied"][2] == pytest.approx((table1.links[1].l_cop - 1.0) * 4.0, abs=1e-12)


def test_ic2_on_a_massive_inboard_chain_leaves_minus_the_along_axis_part_at_the_last_joint():
    """Fixed-pivot limit of the IC2 result: the last joint carries -P_par (the part through the joint), and the
    free-floating value is smaller (the inboard chain yields along the link)."""
    P = 3.0 * (rot(0.3 + 1.0 + math.radians(65)) @ [1.0, 0.0])
    q = np.array([0.0, 0.0, 0.3, -0.7, 1.0])
    values = []
    for s in (1.0, 1e8):
        links = (Link("a", 30 * s, 3.33 * s, 0.3, 1.0, 1.0), Link("b", 20.0, 2.5, 0.3, 1.0, 1.0))
        robot = Robot("scaled", Base(300 * s, 50 * s, (0.5, 0.5), actuation="reaction_wheel"), links)
        out = run(Multibody(robot), q, np.zeros(5), 2, np.array([0.9, 0.0]), P, "ic2")
        P_par = along_line(q, 2, links[1], P)
        values.append(out["N"][:, 1])
    assert np.allclose(values[1], -P_par, atol=1e-6)
    assert np.linalg.norm(values[0]) < 0.9 * np.linalg.norm(P_par)
