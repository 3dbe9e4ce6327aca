"""Time-domain simulation of spatial robots (planner/spatial_simulation.py) against independent oracles:
conservation of the robot + target momentum through a compliant contact, the exact impulse
model (dynamics/spatial/impulse.py) as a pulse shortens, Pinocchio's RNEA joint wrenches on
the simulated motion, the planar simulator on a spatial twin with parallel axes, and the unit
norm of the integrated quaternions."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dynamics.errors import ConfigError
from dynamics.spatial.model import from_planar
from dynamics.spatial.multibody import parametric
from planner.config import load_problem
from planner.spatial_simulation import (SpatialPulse, SpatialScenario, SpatialTarget, check_work, simulate,
                                        validate)
from spatial_cases import pin_model

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
Q_IIWA = np.r_[0, 0, 0, 0, 0, 0, 1, np.radians([20, 40, -30, -70, 25, 50, 0])]


@pytest.fixture(scope="module")
def iiwa():
    return load_problem(PROBLEMS / "spatial_iiwa_satellite.yaml").robot


@pytest.fixture(scope="module")
def puma():
    return load_problem(PROBLEMS / "spatial_puma_satellite.yaml").robot


def world_point(robot, q, k, p):
    out = parametric(robot).fk(q=q, theta=robot.parameter_values())
    R = np.asarray(out["R"])[:, 3 * k:3 * k + 3]
    return np.asarray(out["origins"])[:, k] + R @ np.asarray(p, float)


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(1e-300, np.abs(b).max()))


def pulse_scenario(robot, q, *, duration=0.02, impulse=2.0, link=None, point=None, direction=(0, 0, -1), **kw):
    link = link or robot.n
    point = point if point is not None else robot.links[link - 1].contact_segment[1]
    p = SpatialPulse(link=link, point=tuple(point), force=impulse / duration, duration=duration,
                     direction=direction, start=kw.pop("start", 0.0), shape=kw.pop("shape", "rect"))
    return SpatialScenario(q0=tuple(q), v0=tuple(kw.pop("v0", np.zeros(robot.nv))), t_end=kw.pop("t_end", duration),
                           impact=p, **kw)


@pytest.fixture(scope="module")
def contact_run(iiwa):
    """The flange of the iiwa met by a 5 kg sphere moving at 0.2 m/s (free joints)."""
    tip = world_point(iiwa, Q_IIWA, 7, (0, 0, 0.045))
    tgt = SpatialTarget(mass=5.0, inertia=((0.05, 0.01, 0), (0.01, 0.04, 0), (0, 0, 0.03)),
                        position=tuple(tip + np.array([0.01, 0.0, -0.1])), velocity=(0, 0, 0.2),
                        angular_velocity=(0.5, -1.0, 2.0), radius=0.05, friction=0.3)
    sc = SpatialScenario(q0=tuple(Q_IIWA), v0=tuple(np.zeros(iiwa.nv)), t_end=0.3, impact=tgt, contact_link=7,
                         contact_point=(0, 0, 0.045), contact_radius=0.02, rtol=1e-11, atol=1e-12)
    return sc, simulate(iiwa, sc, "free")


@pytest.mark.slow
def test_contact_conserves_robot_and_target_momentum(contact_run):
    sc, res = contact_run
    assert res.impact_window is not None and res.metrics["contact_duration_s"] > 0
    p = res.p + res.p_target
    L = res.L + res.L_target
    assert rel(p, np.tile(p[:, :1], p.shape[1])) < 1e-8
    assert rel(L, np.tile(L[:, :1], L.shape[1])) < 1e-8
    # the robot's momentum jump is the applied impulse (force integral) and it is not zero
    m = res.metrics
    assert np.linalg.norm(m["applied_impulse_Ns"]) > 0.1
    assert rel(m["momentum_jump_Ns"], m["applied_impulse_Ns"]) < 1e-7
    # friction acted: a tangential impulse component, inside the cone
    P = m["applied_impulse_Ns"]
    assert abs(P[0]) + abs(P[1]) > 1e-5
    assert m["separation_velocity_m_s"] > 0


@pytest.mark.slow
def test_contact_quaternions_stay_unit(contact_run):
    _, res = contact_run
    assert np.abs(np.linalg.norm(res.q[3:7], axis=0) - 1).max() < 1e-9
    assert np.abs(np.linalg.norm(res.target[3:7], axis=0) - 1).max() < 1e-9


@pytest.mark.slow
def test_tumbling_base_quaternion_norm_and_attitude(iiwa):
    """A fast tumble for 1.5 s with the arm locked: the quaternion norm stays within 1e-9 of 1, the
    joints do not move, and momentum and energy are conserved."""
    v0 = np.zeros(iiwa.nv)
    v0[3:6] = [1.5, -2.0, 3.0]
    sc = pulse_scenario(iiwa, Q_IIWA, duration=0.001, impulse=1e-9, t_end=1.5, v0=v0, rtol=1e-10, atol=1e-12)
    res = simulate(iiwa, sc, "locked")
    norm = np.linalg.norm(res.q[3:7], axis=0)
    assert np.abs(norm - 1).max() < 1e-9
    assert np.abs(res.v[6:]).max() < 1e-9          # locked joints stay locked
    L = res.L
    assert rel(L, np.tile(L[:, :1], L.shape[1])) < 1e-8
    assert rel(res.energy, np.full(res.energy.size, res.energy[0])) < 1e-8


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["rect", "half_sine"])
def test_pulse_reaction_impulse_converges_to_the_impulse_model(iiwa, shape):
    """The integral of the reactions over a pulse of impulse P tends to the exact impulsive reaction
    (dynamics/spatial/impulse.py) as the pulse shortens, at first order in the duration."""
    q, P = Q_IIWA, np.array([0.3, -0.4, -2.0])
    v0 = np.zeros(iiwa.nv)
    v0[6:] = [0.1, -0.2, 0.1, 0.2, -0.1, 0.3, 0.2]
    point = (0.03, -0.01, 0.045)
    mb = parametric(iiwa)
    exact = mb.impact(7, "free")(q=q, v=v0, p=point, P=P, dtau=np.zeros(len(iiwa.actuators)),
                                 theta=iiwa.parameter_values())
    N_exact = np.asarray(exact["N"]).T
    errs = []
    for d in (4e-3, 1e-3, 2.5e-4):
        p = SpatialPulse(link=7, point=point, force=float(np.linalg.norm(P)) / (d * (2 / math.pi if shape == "half_sine" else 1)),
                         duration=d, direction=tuple(P / np.linalg.norm(P)), shape=shape)
        sc = SpatialScenario(q0=tuple(q), v0=tuple(v0), t_end=d, impact=p, rtol=1e-11, atol=1e-12)
        m = simulate(iiwa, sc, "free").metrics
        assert rel(m["applied_impulse_Ns"], P) < 1e-8
        errs.append(rel(m["reaction_impulse_Ns"], N_exact))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.25 * errs[0] and errs[2] < 5e-3


@pytest.mark.slow
def test_reactions_match_pinocchio_rnea(iiwa):
    """The joint wrenches of the simulated motion are Pinocchio's RNEA data.f (joint axes) for the
    simulated q, v, vdot and the pulse force as an external force."""
    sc = pulse_scenario(iiwa, Q_IIWA, duration=0.02, impulse=2.0, direction=(0.3, 0.2, -1.0), t_end=0.05,
                        shape="half_sine", point=(0.02, 0.01, 0.045))
    res = simulate(iiwa, sc, "ctc")
    model = pin_model(iiwa)
    data = model.createData()
    k = iiwa.n
    for i in np.linspace(0, res.t.size - 1, 7).astype(int):
        q, v, a = res.q[:, i], res.v[:, i], res.vdot[:, i]
        pin.forwardKinematics(model, data, q)
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        R, o = data.oMi[k + 1].rotation, data.oMi[k + 1].translation
        F = res.F[:, i]
        fext[k + 1] = pin.Force(np.r_[R.T @ F, R.T @ np.cross(res.point[:, i] - o, F)])
        tau = pin.rnea(model, data, q, v, a, fext)
        f = np.array([data.f[j].vector for j in range(2, model.njoints)]).T
        mine = np.vstack([res.N_local[:, :, i], res.T_local[:, :, i]])
        assert rel(mine, f) < 1e-9
        # and the generalized forces are the actuator efforts
        Q = np.zeros(iiwa.nv)
        Q[list(iiwa.actuated)] = res.tau[:, i]
        assert rel(tau, Q) < 1e-8 * max(1.0, np.abs(tau).max()) / max(1e-12, np.abs(Q).max()) + 1e-8


@pytest.mark.slow
def test_ic2_couple_lowers_the_peak_joint_force(puma):
    """The PUMA-like striker has a CoP: the couple rule takes most of the joint forces away."""
    q = np.r_[0, 0, 0, 0, 0, 0, 1, np.radians([10, -40, 60, 20, 30, -15])]
    cop_dir = np.asarray(parametric(puma).fk(q=q, theta=puma.parameter_values())["R"])[:, 18:21] @ [0, 1, 0]
    sc = pulse_scenario(puma, q, duration=0.02, impulse=2.0, direction=tuple(cop_dir + [0.1, 0.0, 0.2]),
                        shape="half_sine", start=0.01, t_end=0.2)
    free = simulate(puma, sc, "free").metrics
    ic2 = simulate(puma, sc, "ic2").metrics
    assert ic2["peak_reaction_impact_N"].max() < 0.5 * free["peak_reaction_impact_N"].max()
    assert np.all(ic2["omega_tilde"] < free["omega_tilde"])


@pytest.mark.slow
def test_ic2_ls_lowers_the_reaction_impulses_of_a_short_pulse(iiwa):
    """The least-squares map (optimal in impulse form) lowers every joint's Omega~ for a short
    pulse; over a 20 ms pulse the wrist rates it builds up load the joints more than free joints
    would (README "Spatial simulation")."""
    sc = pulse_scenario(iiwa, Q_IIWA, duration=0.002, impulse=2.0, start=0.001, t_end=0.01,
                        point=(0.05, 0.0, 0.045), saturate=False)
    free = simulate(iiwa, sc, "free").metrics
    ls = simulate(iiwa, sc, "ic2-ls").metrics
    assert np.all(ls["omega_tilde"] < free["omega_tilde"])
    mb = parametric(iiwa)
    o = mb.ic2_ls(7)(q=Q_IIWA, v=np.zeros(iiwa.nv), p=[0.05, 0, 0.045], P=[0, 0, -2.0], mu=0.01,
                     theta=iiwa.parameter_values())
    exact = np.linalg.norm(np.asarray(o["N"]), axis=0) / 2.0
    assert rel(ls["omega_tilde"], exact) < 0.2         # 13 % at 2 ms: the wrist spins up during the pulse


def test_couple_rule_refused_without_a_cop(iiwa):
    sc = pulse_scenario(iiwa, Q_IIWA)
    with pytest.raises(ConfigError, match="CM on its joint axis"):
        simulate(iiwa, sc, "ic2")


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["free", "ic2"])
def test_planar_twin_reproduces_the_planar_simulator(controller):
    """Table 1 written as a spatial robot (all axes along z) gives the planar simulator's reactions."""
    from planner.scenario import ForcePulse, Scenario
    from planner.simulation import run_scenario as planar_simulate

    planar = load_problem(PROBLEMS / "table1_planar.yaml").robot
    twin = from_planar(planar)
    qp = np.array([0.1, -0.2, 0.3, math.radians(-80), math.radians(70)])
    vp = np.array([0.01, 0.02, 0.03, 0.05, -0.04])
    d, F, s = 0.05, 40.0, 0.9
    direction = (math.cos(1.3), math.sin(1.3))
    psc = Scenario(q0=tuple(qp), v0=tuple(vp), t_end=0.3, dt_out=1e-3, rtol=1e-11, atol=1e-12,
                   impact=ForcePulse(link=2, s=s, magnitude=F, duration=d, t0=0.02, direction=direction))
    pr = planar_simulate(planar, psc, controller)
    th = qp[2]
    c, sn = math.cos(th), math.sin(th)
    qs = np.r_[qp[0], qp[1], 0, 0, 0, math.sin(th / 2), math.cos(th / 2), qp[3:]]
    vs = np.r_[c * vp[0] + sn * vp[1], -sn * vp[0] + c * vp[1], 0, 0, 0, vp[2], vp[3:]]
    ssc = SpatialScenario(q0=tuple(qs), v0=tuple(vs), t_end=0.3, rtol=1e-11, atol=1e-12,
                          impact=SpatialPulse(link=2, point=(s, 0, 0), force=F, duration=d, start=0.02,
                                              direction=(*direction, 0.0)))
    sr = simulate(twin, ssc, controller)
    # compare the reaction histories at the planar samples (interpolated: the grids differ)
    for j in range(2):
        for ax in range(2):
            sp = np.interp(pr.t, sr.t, sr.N[ax, j])
            mask = np.abs(pr.t - 0.02) > 2e-3
            mask &= np.abs(pr.t - 0.07) > 2e-3       # the pulse edges: interpolation across the jump
            assert np.abs(sp[mask] - pr.N[ax, j][mask]).max() < 1e-6 * max(1.0, np.abs(pr.N[ax, j]).max())
    assert np.abs(sr.N[2]).max() < 1e-9                # nothing out of the plane
    pm, sm = pr.metrics, sr.metrics
    assert rel(sm["reaction_impulse_Ns"][:, :2], pm.reaction_impulse_Ns) < 1e-6
    assert rel(sm["peak_reaction_impact_N"], pm.peak("impact")) < 1e-6


def test_series_labels_from_the_robot(tmp_path, iiwa):
    res = simulate(iiwa, pulse_scenario(iiwa, Q_IIWA, start=0.005, t_end=0.04), "free")
    s = res.series
    assert s.q_keys == iiwa.q_keys and s.v_keys == iiwa.v_keys and s.joint_names == iiwa.joint_names
    assert s.reactions.shape == (res.t.size, iiwa.n, 3)
    assert {p.value for p in s.phase} == {"approach", "impact", "post_impact"}
    path = s.to_csv(tmp_path / "run.csv")
    back = type(s).from_csv(path, iiwa)
    assert np.allclose(back.reactions, s.reactions, rtol=1e-10, atol=1e-9)
    d = res.to_dict(iiwa)
    assert set(d["metrics"]["peak_reaction_impact_N"]) == set(iiwa.joint_names)
    assert set(d["metrics"]["peak_torque"]) == {a.key for a in iiwa.actuators}
    assert d["status"] == "success"


def test_bad_scenarios_are_refused(iiwa):
    good = pulse_scenario(iiwa, Q_IIWA, t_end=0.1)
    cases = [
        (dict(t_end=-1.0), "t_end_s"),
        (dict(output_step=0.0), "output_step_s"),
        (dict(q0=tuple(np.r_[Q_IIWA[:3], 0, 0, 0, 2, Q_IIWA[7:]])), "quaternion"),
        (dict(impact=dataclasses.replace(good.impact, link=9)), "impact.link"),
        (dict(impact=dataclasses.replace(good.impact, duration=0.5)), "impact.duration_s"),
        (dict(impact=dataclasses.replace(good.impact, direction=(0, 0, 0))), "impact.direction"),
        (dict(impact=dataclasses.replace(good.impact, shape="square")), "impact.shape"),
        (dict(method="euler"), "simulation.method"),
    ]
    for change, match in cases:
        with pytest.raises(ConfigError, match=match):
            validate(iiwa, dataclasses.replace(good, **change))
    tgt = SpatialTarget(mass=1.0, inertia=((1, 0, 0), (0, 1, 0), (0, 0, -1)), position=(1, 0, 0))
    with pytest.raises(ConfigError, match="target.inertia_kgm2"):
        validate(iiwa, dataclasses.replace(good, impact=tgt, contact_link=7, contact_point=(0, 0, 0)))
    with pytest.raises(ConfigError, match="output_step_s"):
        check_work(iiwa, dataclasses.replace(good, t_end=1e4, output_step=1e-6))


# ---------------------------------------------------------------------- CLI
def _cli(argv, capsys):
    from planner.cli import main

    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _spatial_file(tmp_path, edit=None):
    import yaml

    data = yaml.safe_load((PROBLEMS / "spatial_iiwa_simulate.yaml").read_text())
    data["robot"] = str(PROBLEMS / "spatial_iiwa_satellite.yaml")
    data["simulation"]["t_end_s"] = 0.05
    if edit:
        edit(data)
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_cli_simulate_spatial_json(tmp_path, capsys):
    code, out, _ = _cli(["simulate", _spatial_file(tmp_path), "--controller", "free", "--json"], capsys)
    assert code == 0
    doc = json.loads(out)
    assert list(doc)[:3] == ["schema_version", "kind", "preimpact_version"] and doc["kind"] == "simulation"
    m = doc["controllers"]["free"]["metrics"]
    assert set(m["omega_tilde"]) == {f"joint{i}" for i in range(1, 8)} or len(m["omega_tilde"]) == 7
    assert abs(sum(m["applied_impulse_Ns"]) + 2.0) < 1e-6      # 2 N s straight down


@pytest.mark.slow
def test_cli_simulate_spatial_animate(tmp_path, capsys):
    code, out, _ = _cli(["simulate", _spatial_file(tmp_path), "--controller", "free", "--animate", tmp_path / "a"],
                        capsys)
    assert code == 0 and (tmp_path / "a" / "free.gif").is_file() and "wrote" in out


@pytest.mark.parametrize("edit, match", [
    (lambda d: d["impact"].update(point="best"), "best is for preimpact analyze"),
    (lambda d: (d["simulation"].update(type="contact"),
                [d["impact"].pop(k) for k in ("direction", "direction_axes", "impulse_Ns", "duration_s", "shape",
                                              "start_s", "frame")]), "simulation.target"),
    (lambda d: d["simulation"].update(type="contact"), "impact.direction"),
    (lambda d: d["controllers"].update(run=["ic2"]), "CM on its joint axis"),
    (lambda d: d["simulation"].update(dt_out=0.01), "output_step_s"),
    (lambda d: d["impact"].pop("direction"), "direction"),
    (lambda d: d["simulation"].update(t_end_s=0.001), "ends by simulation.t_end_s"),
])
def test_cli_simulate_spatial_errors(tmp_path, capsys, edit, match):
    code, out, err = _cli(["simulate", _spatial_file(tmp_path, edit)], capsys)
    assert code == 2
    assert match in err and len(err.strip().splitlines()) == 1


# ---------------------------------------------------------------------- integration scheme and outputs
@pytest.mark.slow
def test_ic2_damp_after_the_impact_integrates_stiffly_with_the_same_answer(iiwa):
    """IC2's post-impact damping (-c qd_i) is stiff on the iiwa's light wrist: ``auto`` integrates
    that segment with BDF. The answer is Adams' (functional iteration) to the integrator tolerance
    (1e-6 relative on the peaks, the reaction impulses and the momentum history) at a fraction of
    its right-hand sides, and each phase's graph holds only that phase's law."""
    from planner.spatial_controllers import as_controller
    from planner.spatial_simulation import closed_loop

    sc = pulse_scenario(iiwa, Q_IIWA, duration=0.005, impulse=2.0, start=0.01, t_end=0.6,
                        point=(0.05, 0.0, 0.045), shape="half_sine", saturate=False)
    auto = simulate(iiwa, sc, "ic2-ls")
    adams = simulate(iiwa, dataclasses.replace(sc, method="adams"), "ic2-ls")
    assert np.array_equal(auto.t, adams.t)
    for key in ("peak_reaction_impact_N", "peak_reaction_post_impact_N", "reaction_impulse_Ns", "omega_tilde"):
        assert rel(auto.metrics[key], adams.metrics[key]) < 1e-6, key
    assert rel(auto.p, adams.p) < 1e-6 and rel(auto.L, adams.L) < 1e-6 and rel(auto.N, adams.N) < 1e-6
    # every right-hand side counted: a forward-difference Jacobian costs nx of them
    assert auto.nfev + auto.njev * auto.x.shape[0] < 0.7 * adams.nfev and adams.njev == 0
    loop = closed_loop(iiwa, as_controller("ic2-ls"), sc)
    ops = {k: loop.rhs[k].n_instructions() for k in (0, 1, 2)}
    assert ops[2] < 0.5 * ops[1] and ops[0] < 0.75 * ops[1]     # the ls map only inside the impact


def test_compiled_outputs_match_the_symbolic_outputs(iiwa):
    """The compiled output map called on numpy's buffers (ctypes) gives the SX graph's values, also
    for a sample count that is not a multiple of the block."""
    from planner.spatial_controllers import as_controller
    from planner.spatial_simulation import OUT_BLOCK, _Run, closed_loop

    sc = pulse_scenario(iiwa, Q_IIWA, start=0.005, t_end=0.04)
    res = simulate(iiwa, sc, "free")
    ctrl = as_controller("free")
    loop = closed_loop(iiwa, ctrl, sc)
    pv = _Run(iiwa, sc, ctrl, loop).params(2)
    n = OUT_BLOCK + 5
    fast = loop.outputs(res.t[:n], res.x[:, :n], pv, True, 2)
    slow = loop.outputs(res.t[:n], res.x[:, :n], pv, False, 2)
    assert fast.shape == slow.shape == (loop.out_flat[loop.out_of[2]].size1_out(0), n)
    assert rel(fast, slow) < 1e-12


def test_library_simulate_dispatches_a_spatial_file(tmp_path, iiwa):
    """``planner.simulate`` on a spatial problem file returns the spatial runs, as simulate() gives them."""
    import planner
    from planner.spatial_scenario import scenario_from_problem
    from planner.spatial_simulation import SpatialSimulationRuns

    path = _spatial_file(tmp_path)
    out = planner.simulate(path, ["free"])
    assert isinstance(out, SpatialSimulationRuns) and out.status.value == "success" and list(out.runs) == ["free"]
    direct = simulate(out.robot, scenario_from_problem(load_problem(path)), "free")
    assert np.array_equal(out.runs["free"].N, direct.N)
    doc = out.to_dict()
    assert list(doc)[:3] == ["schema_version", "kind", "preimpact_version"] and doc["kind"] == "simulation"
    assert set(doc["controllers"]) == {"free"} and set(out.timings) == {"scenario_s", "runs_s"}
    with pytest.raises(ConfigError, match="--plan"):
        planner.simulate(path, ["free"], plan=tmp_path / "plan.json")
