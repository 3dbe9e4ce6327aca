"""The campaign's fast path against single-case answers computed independently.

Each case's inputs are rebuilt here in numpy from the sample row (the perturbation rules of
:mod:`planner.campaign.cases`), the robot rebuilt with the case's numbers (``with_parameters``)
and its impact solved by the non-parametric :class:`dynamics.Multibody` (planar) or by a
Pinocchio KKT solve and RNEA (spatial): the batched, mapped, compiled kernel must agree to 1e-9.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dynamics import Multibody, load_robot
from planner.campaign.cases import CaseEvaluator, NominalImpact, Target
from planner.uncertainty import parse

from conftest import PROBLEMS
from spatial_cases import PinContact

TOL = 1e-9

PLANAR_UNCERTAIN = {
    "contact_along_m": {"dist": "uniform", "low": -0.1, "high": 0.1},
    "contact_across_m": {"dist": "uniform", "low": -0.05, "high": 0.05},
    "direction_deg": {"dist": "normal", "sd": 10},
    "impulse_rel": {"dist": "uniform", "rel": 0.2},
    "start_s": {"dist": "uniform", "low": -0.5, "high": 0.5},
    "approach_velocity_rel": {"dist": "uniform", "rel": 0.3},
    "target_velocity_m_s": {"dist": "uniform", "low": -0.01, "high": 0.01},
    "q_deg": {"dist": "normal", "sd": 5},
    "robot": {"links[1].mass": {"dist": "uniform", "rel": 0.3}, "links[0].inertia": {"dist": "uniform", "rel": 0.3},
              "links[1].cm": {"dist": "uniform", "low": -0.05, "high": 0.05},
              "base.mount_x": {"dist": "uniform", "low": -0.1, "high": 0.1}},
}


@pytest.fixture(scope="module")
def table1():
    return load_robot(PROBLEMS / "table1_planar.yaml")


def _nominal(robot, joints="free", target=None):
    return NominalImpact(robot, (0.1, -0.2, 0.3, -1.2, 1.4), (0.01, -0.02, 0.03, 0.05, -0.04), 2,
                         (0.6, 0.0), (0.3, 1.0), 1.5, joints=joints, approach_speed_m_s=0.05, target=target)


def _planar_reference(nom, s, i):
    """Case i of samples s by hand: the perturbed inputs and the folded-number Multibody."""
    robot = nom.robot.with_parameters(tuple(s.theta()[i]))
    q = np.array(nom.q) + np.array(nom.v) * s.get("start_s")[i]
    q[3:] += s.q_deviation(robot.n)[i]
    p = np.array(nom.point_m) + [s.get("contact_along_m")[i], s.get("contact_across_m")[i]]
    a = s.get("direction_error_rad")[i]
    u0 = np.array(nom.direction) / np.linalg.norm(nom.direction)
    u = np.array([math.cos(a) * u0[0] - math.sin(a) * u0[1], math.sin(a) * u0[0] + math.cos(a) * u0[1]])
    v_app = nom.approach_speed_m_s
    mag = nom.impulse_Ns * (1 + s.get("impulse_rel")[i]) * (
        v_app * (1 + s.get("approach_velocity_rel")[i]) + s.get("target_velocity_m_s")[i]) / v_app
    return robot, q, p, u, mag


@pytest.mark.parametrize("joints", ["free", "ic2", ("locked", "free")])
def test_planar_cases_equal_single_case_answers(table1, joints):
    nom = _nominal(table1, joints)
    s = parse(PLANAR_UNCERTAIN, table1).sample(37, seed=5)
    res = CaseEvaluator(nom, batch=16).evaluate(s)  # 37 cases: two full batches and a padded one
    assert res.omega_tilde.shape == (37, 2)
    for i in range(0, 37, 4):
        robot, q, p, u, mag = _planar_reference(nom, s, i)
        f = Multibody(robot).impact_analysis(2, joints if joints == "ic2" else tuple(joints) if not isinstance(joints, str) else joints)
        out = f(q=q, v=nom.v, p=p, P=mag * u, dtau=np.zeros(3))
        assert np.abs(res.omega_tilde[i] - np.array(out["omega"]).ravel()).max() < TOL
        assert np.abs(res.reaction_impulse_Ns[i] - np.array(out["N"]).T).max() < TOL
        assert np.abs(res.dv[i] - np.array(out["dv"]).ravel()).max() < TOL
        assert np.abs(res.base_velocity_jump_m_s[i] - np.array(out["dv"]).ravel()[:2]).max() < TOL
        assert abs(res.base_rate_jump_rad_s[i] - float(out["dv"][2])) < TOL
        assert abs(res.impulse_Ns[i] - mag) < TOL
        assert abs(res.contact_s_m[i] - p[0]) < TOL
    cols = res.columns()
    assert {"omega_tilde_joint1", "omega_tilde_joint2", "reaction_impulse_joint2_y_Ns", "base_velocity_jump_x_m_s",
            "base_rate_jump_rad_s", "joint_rate_jump_joint1_rad_s", "impulse_Ns"} <= set(cols)


def test_virtual_machine_and_compiled_code_agree(table1):
    nom = _nominal(table1)
    s = parse(PLANAR_UNCERTAIN, table1).sample(50, seed=2)
    a = CaseEvaluator(nom, batch=32).evaluate(s)
    b = CaseEvaluator(nom, batch=50, compile=False).evaluate(s)
    assert np.abs(a.omega_tilde - b.omega_tilde).max() < 1e-12
    assert np.abs(a.dv - b.dv).max() < 1e-12


def test_target_scaling_is_the_momentum_exchange(table1):
    """|P| scales with m_eff = 1 / (1/m_robot + 1/m_t + lever^2/I_t), m_robot = 1/(u J M^-1 J^T u) (free joints)."""
    tgt = Target(mass_kg=40.0, inertia_kgm2=3.0, lever_m=0.2)
    nom = _nominal(table1, target=tgt)
    unc = dict(PLANAR_UNCERTAIN, target_mass_rel={"dist": "uniform", "rel": 0.3},
               target_inertia_rel={"dist": "uniform", "rel": 0.3})
    s = parse(unc, table1).sample(20, seed=9)
    ev = CaseEvaluator(nom, batch=8)
    res = ev.evaluate(s)

    def m_eff(robot, q, p, u, tm, ti):
        mb = Multibody(robot)
        M = np.array(mb.M(q))
        J = np.array(mb.point(2)(q, p)[1])
        inv_r = u @ J @ np.linalg.solve(M, J.T @ u)
        return 1 / (inv_r + 1 / (tgt.mass_kg * (1 + tm)) + tgt.lever_m**2 / (tgt.inertia_kgm2 * (1 + ti)))

    u0 = np.array(nom.direction) / np.linalg.norm(nom.direction)
    m0 = m_eff(table1, np.array(nom.q), np.array(nom.point_m), u0, 0.0, 0.0)
    assert abs(ev.m_eff_nominal - m0) < 1e-9 * m0
    for i in range(0, 20, 3):
        robot, q, p, u, mag = _planar_reference(nom, s, i)
        m = m_eff(robot, q, p, u, s["target_mass_rel"][i], s["target_inertia_rel"][i])
        assert abs(res.effective_mass_kg[i] - m) < 1e-9 * m
        assert abs(res.impulse_Ns[i] - mag * m / m0) < 1e-9 * mag
        out = Multibody(robot).impact_analysis(2, "free")(q=q, v=nom.v, p=p, P=res.impulse_Ns[i] * u, dtau=np.zeros(3))
        assert np.abs(res.reaction_impulse_Ns[i] - np.array(out["N"]).T).max() < TOL


def test_nominal_case_at_the_cop_has_no_reaction(table1):
    nom = NominalImpact(table1, (0, 0, 0, -math.pi / 2, math.pi / 2), (0.0,) * 5, 2, (table1.links[1].l_cop, 0.0),
                        (0.0, 1.0), 1.0)
    out = CaseEvaluator(nom, batch=4).nominal_case()
    assert np.abs(out["omega"]).max() < 1e-12  # eq. (12): a normal impact at the CoP of normal links


def _pin_reference(robot, q, k, p, P):
    """Free joints: dv = M^-1 J^T P (Pinocchio CRBA, frame Jacobian), reactions from RNEA, world axes."""
    pc = PinContact(robot, q, k, p)
    dv = np.linalg.solve(pc.M, pc.J.T @ P)
    pc.reactions(dv, P)
    N = np.array([pc.data.oMi[j].rotation @ pc.data.f[j].linear for j in range(2, pc.model.njoints)])
    return dv, N


@pytest.mark.slow
def test_spatial_cases_equal_pinocchio():
    robot = load_robot(PROBLEMS / "spatial_iiwa_satellite.yaml")
    q = np.zeros(robot.nq)
    q[6] = 1.0
    q[7:] = np.radians([20, 40, -30, -70, 25, 50, 0])
    nom = NominalImpact(robot, tuple(q), (0.0,) * robot.nv, 7, (0.0, 0.0, 0.03), (0.2, 0.1, -1.0), 2.0)
    unc = {"contact_along_m": {"dist": "uniform", "low": -0.01, "high": 0.01},
           "contact_across_m": {"dist": "uniform", "low": 0, "high": 0.02},
           "direction_deg": {"dist": "uniform", "low": 0, "high": 10},
           "impulse_rel": {"dist": "uniform", "rel": 0.1},
           "q_deg": {"dist": "normal", "sd": 2},
           "robot": {"links[6].mass": {"dist": "uniform", "rel": 0.2}, "links[5].Izz": {"dist": "uniform", "rel": 0.2},
                     "links[3].next_y": {"dist": "uniform", "low": -0.01, "high": 0.01}}}
    s = parse(unc, robot).sample(12, seed=4)
    res = CaseEvaluator(nom, batch=8).evaluate(s)
    seg = np.subtract(*robot.links[6].contact_segment[::-1])
    ax = seg / np.linalg.norm(seg)
    u0 = np.array(nom.direction) / np.linalg.norm(nom.direction)

    def normals(a):
        h = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
        e1 = np.cross(a, h) / np.linalg.norm(np.cross(a, h))
        return e1, np.cross(a, e1)

    for i in range(12):
        case_robot = robot.with_parameters(tuple(s.theta()[i]))
        qi = q.copy()
        qi[7:] += s.q_deviation(7)[i]
        e1, e2 = normals(ax)
        az = s["contact_across_azimuth_rad"][i]
        p = np.array(nom.point_m) + s["contact_along_m"][i] * ax + s["contact_across_m"][i] * (
            math.cos(az) * e1 + math.sin(az) * e2)
        w1, w2 = normals(u0)
        d, ps = s["direction_error_rad"][i], s["direction_azimuth_rad"][i]
        u = math.cos(d) * u0 + math.sin(d) * (math.cos(ps) * w1 + math.sin(ps) * w2)
        assert abs(math.degrees(math.acos(np.clip(u @ u0, -1, 1))) - math.degrees(d)) < 1e-9  # the cone angle
        P = nom.impulse_Ns * (1 + s["impulse_rel"][i]) * u
        dv, N = _pin_reference(case_robot, qi, 7, p, P)
        assert np.abs(res.dv[i] - dv).max() < TOL * max(1, np.abs(dv).max())
        assert np.abs(res.reaction_impulse_Ns[i] - N).max() < TOL * np.linalg.norm(P)
        assert np.abs(res.omega_tilde[i] - np.linalg.norm(N, axis=1) / np.linalg.norm(P)).max() < TOL
    cols = res.columns()
    assert "base_angular_velocity_jump_z_rad_s" in cols and "reaction_impulse_joint7_z_Ns" in cols


def test_kernel_inside_a_symbolic_graph(table1):
    """The kernel called on a symbolic nominal (as a robust plan's NLP would) equals the numeric call."""
    import casadi as ca

    from planner.campaign.cases import case_function, nominal_layout, nominal_vector, z_names

    nom = _nominal(table1)
    f = case_function(nom)
    blocks = {name: ca.SX.sym(name, size) for name, size in nominal_layout(nom)}
    c = ca.vertcat(*blocks.values())
    assert c.numel() == nominal_vector(nom).size
    z = np.linspace(-0.01, 0.01, len(z_names(table1)))
    g = ca.Function("g", [c], [f(z=z, theta=table1.parameter_values(), c=c)["omega"]])
    num = np.array(g(nominal_vector(nom))).ravel()
    direct = np.array(f(z, table1.parameter_values(), nominal_vector(nom))[0]).ravel()
    assert np.abs(num - direct).max() < 1e-14
    assert np.isfinite(direct).all() and direct.max() > 1e-6  # off the CoP: a real reaction
