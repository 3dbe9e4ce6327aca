"""``preimpact simulate``: the side-by-side report, JSON, plots, --plan, and one-line errors (exit 2)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from planner.cli import main

ROOT = Path(__file__).resolve().parents[1]
FILE = ROOT / "problems" / "table1_simulate.yaml"


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def write_problem(tmp_path, change=None, drop=None, name="p.yaml"):
    data = yaml.safe_load(FILE.read_text())
    data["robot"] = str(ROOT / "problems" / "table1_planar.yaml")
    for path, value in (change or {}).items():
        d = data
        keys = path.split(".")
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    for path in drop or []:
        d = data
        keys = path.split(".")
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def test_report_side_by_side(capsys):
    code, out, err = run(["simulate", FILE], capsys)
    assert code == 0 and err == ""
    header = next(line for line in out.splitlines() if line.startswith("metric"))
    assert header.split()[1:] == ["free", "ic2"]
    assert "peak |N| joint1 during impact (N)" in out and "peak |N| joint2 after impact (N)" in out
    assert "peak |wheel| (N m)" in out and "omega_tilde joint2 (eq. 9)" in out
    line = next(line for line in out.splitlines() if line.startswith("ic2 vs free"))
    pcts = [float(x) for x in line.split("during impact [")[1].split("]")[0].replace("%", "").split(",")]
    assert min(pcts) >= 80.0


def test_json_all_controllers(capsys):
    code, out, _ = run(["simulate", FILE, "--controller", "all", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert list(data)[:3] == ["schema_version", "kind", "preimpact_version"] and data["kind"] == "simulation"
    assert data["status"] == "success"
    assert list(data["controllers"]) == ["free", "locked", "ctc", "ic2", "ic2-hold"]
    m = {k: v["metrics"] for k, v in data["controllers"].items()}
    for k in ("peak_reaction_impact_N", "peak_reaction_post_impact_N", "peak_reaction_total_N",
              "reaction_impulse_magnitude_Ns", "omega_tilde", "joint_rate_jump_rad_s"):
        assert list(m["ic2"][k]) == ["joint1", "joint2"], k
    assert list(m["ic2"]["peak_torque"]) == ["wheel_Nm", "joint1_Nm", "joint2_Nm"]
    assert len(m["ic2"]["base_velocity_jump_m_s"]) == 2 and isinstance(m["ic2"]["base_rate_jump_rad_s"], float)
    post = {k: np.array(list(v["peak_reaction_post_impact_N"].values())) for k, v in m.items()}
    # the stiff hold after the impact sends more through the joints than free joints
    assert np.all(post["ic2-hold"] > post["free"]) and np.all(post["ic2"] < post["free"])
    # Omega~ is the reaction impulse over the applied one (eq. 9), per joint
    P = np.linalg.norm(m["free"]["applied_impulse_Ns"])
    for j in ("joint1", "joint2"):
        assert m["free"]["omega_tilde"][j] == pytest.approx(m["free"]["reaction_impulse_magnitude_Ns"][j] / P,
                                                            rel=1e-12)
        assert m["free"]["reaction_impulse_magnitude_Ns"][j] == pytest.approx(
            np.linalg.norm(m["free"]["reaction_impulse_Ns"][j]), rel=1e-12)
    assert set(data["controllers"]["free"]["timings"]) == {"build_s", "integrator_setup_s", "integrate_s", "outputs_s"}


def test_plots(tmp_path, capsys):
    code, out, _ = run(["simulate", FILE, "--controller", "free,ic2", "--plot", tmp_path / "plots"], capsys)
    assert code == 0
    for name in ("reactions.png", "torques.png", "base.png"):
        f = tmp_path / "plots" / name
        assert f.stat().st_size > 10_000 and f.read_bytes()[:4] == b"\x89PNG"


CONTACT = {"type": "contact", "link": 2, "point": 1.0,
           "target": {"mass_kg": 50, "inertia_kgm2": 5, "position_m": [1.5, -0.28], "angle_deg": 90,
                      "velocity_m_s": [0, -0.2], "depth_m": 0.2, "law": "hunt_crossley", "stiffness": 1.0e6,
                      "damping": 0.3}}


@pytest.mark.slow
def test_compliant_contact_from_the_file(tmp_path, capsys):
    p = write_problem(tmp_path, change={"impact": CONTACT, "simulation.t_end": 0.4})
    code, out, err = run(["simulate", p, "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    for name in ("free", "ic2"):
        m = data["controllers"][name]["metrics"]
        assert abs(m["separation_velocity_m_s"] / 0.2 - (1 - 2 * 0.3 * 0.2 / 3)) < 0.01
        assert 0 < m["contact_duration_s"] < 0.2
    omega = {k: list(data["controllers"][k]["metrics"]["omega_tilde"].values()) for k in ("free", "ic2")}
    assert max(omega["ic2"]) < 0.2 * min(omega["free"])
    w = data["controllers"]["free"]["impact_window_s"]
    assert abs(w[0] - 0.1) < 1e-6


_STAGE1_PLAN: dict = {}


def _stage1_plan() -> dict:
    """A real ``plan --stage1-only`` result of the Table 1 plan problem (computed once)."""
    if not _STAGE1_PLAN:
        from planner.planning import plan  # noqa: PLC0415

        _STAGE1_PLAN.update(plan(ROOT / "problems" / "table1_plan.yaml", stage1_only=True).to_dict())
    return json.loads(json.dumps(_STAGE1_PLAN))


def plan_json(tmp_path, q_rad, s=0.7167, problem=None, stage2=None, name="result.json", robot=None, v=None):
    """A plan result (README "Outputs", plan) with the pose ``q_rad`` and contact ``s``; ``stage2``
    True adds a two-node approach ending at (q_rad, v); ``problem`` another problem file: the plan
    records that problem's robot."""
    from dynamics import load_robot  # noqa: PLC0415
    from planner.result import robot_fingerprint  # noqa: PLC0415

    d = _stage1_plan()
    rb = load_robot(ROOT / "problems" / "table1_planar.yaml")
    keys = rb.q_keys
    d["stage1"]["q"] = dict(zip(keys, q_rad))
    d["stage1"]["contact_s_m"] = s
    if problem is not None:
        from planner.config import ProblemFile  # noqa: PLC0415

        other = ProblemFile(problem).robot if Path(problem).is_file() else rb
        d["problem"] = str(problem)
        d["robot"] = {"name": other.name, "fingerprint": robot_fingerprint(other)}
    if robot is not None:
        d["robot"] = robot
    if stage2 is True:
        v = v or [0.0] * len(q_rad)
        traj = {"t_s": [0.0, 5.0]}
        traj.update({f"q_{k}": [x, x] for k, x in zip(keys, q_rad)})
        traj.update({f"v_{k}": [0.0, x] for k, x in zip(rb.v_keys, v)})
        traj.update({f"tau_{a.key}": [0.0, None] for a in rb.actuators})
        d["stage2"] = {"status": "success", "success": True, "message": "", "final_time_s": 5.0, "contact_s_m": s,
                       "contact_point_m": [0.0, 0.0], "target_point_m": [0.0, 0.0],
                       "contact_velocity_rel_m_s": [0.0, 0.0], "trajectory": traj}
    elif stage2 is not None:
        d["stage2"] = stage2
    p = tmp_path / name
    p.write_text(json.dumps(d))
    return p


def test_plan_replaces_state_and_point(tmp_path, capsys):
    q = [0.1, -0.2, 0.3, -1.2, 1.5]
    plan = plan_json(tmp_path, q, s=0.7167, stage2=True, v=[0.0, 0.0, 0.01, -0.02, 0.03])
    code, out, _ = run(["simulate", FILE, "--plan", plan, "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert "s = 0.7167 m" in data["scenario"]
    # at the CoP, free joints already see small reactions at joint 2 compared to the tip impact
    tip = json.loads(run(["simulate", FILE, "--json"], capsys)[1])
    omega = data["controllers"]["free"]["metrics"]["omega_tilde"]["joint2"]
    assert omega < 0.5 * tip["controllers"]["free"]["metrics"]["omega_tilde"]["joint2"]


def other_robot_problem(tmp_path):
    data = yaml.safe_load((ROOT / "problems" / "table1_planar.yaml").read_text())
    data["robot"]["name"] = "other"
    data["robot"]["links"][1]["mass"] = 25
    p = tmp_path / "other.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


BAD = [
    (dict(change={"impact.duration_s": -0.1}), r"impact.duration_s: expected a number in \[1e-06, 10000\] s, got -0.1"),
    (dict(change={"impact.point": 1.5}), r"impact.point: expected a distance along link 2 in \[0, 1\] m"),
    (dict(change={"impact.point": "best"}), r"impact.point: expected tip, cop, a distance .*\(best is for plan"),
    (dict(change={"impact.point": [0.5, 0.1, 0.0]}), r"impact.point: expected a list of 2 finite numbers"),
    (dict(change={"impact.link": 3}), r"impact.link: expected an integer <= 2"),
    (dict(change={"impact.link": "arm"}), r"impact.link: expected a link number 1..2 or a link name"),
    (dict(change={"impact.shape": "square"}), r"impact.shape: expected one of rect, half_sine"),
    (dict(change={"impact.start_s": 0.75}), r"impact.duration_s: expected a pulse that ends by t_end"),
    (dict(change={"state.q_deg": [10]}), r"state.q_deg: expected a list of 2 finite numbers in deg"),
    (dict(change={"state.q_deg": [-90, 175]}), r"state.q_deg\[1\]: expected an angle within joint joint2's limits"),
    (dict(drop=["state"]), r"state: expected a state section"),
    (dict(drop=["impact"]), r"impact: expected an impact section"),
    (dict(change={"simulation.t_end": "long"}), r"simulation.t_end: expected a number in .* s, got 'long'"),
    (dict(change={"simulation.speed": 3}), r"simulation.speed: .*unknown key 'speed'"),
    (dict(drop=["simulation.t_end"]), r"simulation.t_end: .*missing required key"),
    (dict(change={"controllers.run": ["free", "ic3"]}), r"controllers.run\[1\]: expected one of free, locked"),
    (dict(change={"controllers.ic2.law": "magic"}), r"controllers.ic2.law: expected one of cop, eq51, reference"),
    (dict(change={"controllers.ctc.wn": -2}), r"controllers.ctc.wn: expected a number in \[1e-09, 1e\+12\] rad/s, got -2"),
    (dict(change={"simulation.friction": {"model": "smooth", "coulomb": -1}}), r"simulation.friction.coulomb"),
    (dict(change={"impact.type": "contact"}), r"impact.angle_deg: expected no angle_deg key for impact type contact"),
    (dict(change={"impact": {"type": "contact", "point": 1.0}}), r"impact.target: .*missing required key"),
    (dict(change={"impact.target": CONTACT["target"]}), r"impact.target: expected no target key for impact type pulse"),
    (dict(change={"impact.direction": [0, 0]}, drop=["impact.angle_deg"]),
     r"impact.direction: expected a non-zero direction vector"),
    (dict(change={"impact.direction": [0, 1], "impact.direction_axes": "body"}, drop=["impact.angle_deg"]),
     r"impact.direction_axes: expected one of world, link"),
    (dict(change={"impact.direction": [0, 1]}), r"impact.direction: expected either angle_deg or direction, not both"),
    (dict(change={"impact.type": "wave"}), r"impact.type: expected one of pulse, contact"),
    (dict(change={"impact.force_N": -1}), r"impact.force_N: expected a number in \[1e-09, 1e\+07\] N, got -1"),
    (dict(change={"impact.impulse_Ns": 10}), r"impact.force_N: expected either impulse_Ns or force_N"),
    (dict(drop=["impact.force_N"]), r"impact.impulse_Ns: expected impulse_Ns \(N s\), or force_N"),
    (dict(drop=["impact.duration_s"]), r"impact.duration_s: expected (duration_s|this required key)"),
    (dict(change={"impact.frame": "body"}), r"impact.frame: expected one of space, link"),
    (dict(change={"impact.start_s": -0.1}), r"impact.start_s: expected a number in \[0, 1e\+06\] s, got -0.1"),
    (dict(change={"impact.link": 0}), r"impact.link: expected an integer >= 1"),
    (dict(change={"state.dq_deg_s": [0.0] * 3}), r"state.dq_deg_s: expected a list of 2 finite numbers"),
    (dict(change={"state.base_position_m": [0.0]}), r"state.base_position_m: expected a list of 2 finite numbers"),
    (dict(change={"simulation.output_step_s": 0}), r"simulation.output_step_s: expected a number in \[1e-09, .*\] s, got 0"),
    (dict(change={"simulation.integrator": "euler"}), r"simulation.integrator: expected one of auto, cvodes, scipy"),
    (dict(change={"simulation.method": "RK4"}), r"simulation.method: expected one of RK45, DOP853"),
    (dict(change={"simulation.rtol": 0}), r"simulation.rtol: expected a number in \[1e-16, 1\], got 0"),
    (dict(change={"simulation.saturate": "yes"}), r"simulation.saturate: expected true or false"),
    (dict(change={"simulation.friction": {"model": "smooth", "eps": 0}}),
     r"simulation.friction.eps: expected a number in \[1e-09, 100\] rad/s, got 0"),
    (dict(change={"impact": dict(CONTACT, target=dict(CONTACT["target"], mass_kg=0))}),
     r"impact.target.mass_kg: expected a number in \[0.001, 1e\+07\] kg, got 0"),
    (dict(change={"impact": dict(CONTACT, target=dict(CONTACT["target"], law="elastic"))}),
     r"impact.target.law: expected one of hunt_crossley, spring_damper"),
    (dict(change={"impact": dict(CONTACT, target=dict(CONTACT["target"], depth_m=-0.1))}),
     r"impact.target.depth_m: expected a number in \[0, 100\] m, got -0.1"),
]

#: Keys of earlier versions: each is refused with a message naming its replacement.
RENAMED = [
    ({"simulation.q_deg": [-90, 90]}, r"simulation.q_deg: .*renamed: use state.q_deg"),
    ({"simulation.base_position": [0, 0]}, r"simulation.base_position: .*renamed: use state.base_position_m"),
    ({"simulation.base_angle_deg": 0}, r"simulation.base_angle_deg: .*renamed: use state.base_angle_deg"),
    ({"simulation.v0": [0] * 5}, r"simulation.v0: .*renamed: use state.base_velocity_m_s, state.base_rate_deg_s"),
    ({"simulation.dt_out": 1e-3}, r"simulation.dt_out: .*renamed: use simulation.output_step_s"),
    ({"simulation.impact": {"link": 2}}, r"simulation.impact: .*moved: use the top-level impact section"),
    ({"simulation.target": {"mass": 50}}, r"simulation.target: .*renamed: use impact.target"),
    ({"impact.force": 100}, r"impact.force: .*renamed: use impact.force_N"),
    ({"impact.duration": 0.1}, r"impact.duration: .*renamed: use impact.duration_s"),
    ({"impact.start": 0.5}, r"impact.start: .*renamed: use impact.start_s"),
    ({"impact.offset": 0.01}, r"impact.offset: .*renamed: use impact.point"),
    ({"impact": dict(CONTACT, target=dict(CONTACT["target"], mass=50))},
     r"impact.target.mass: .*renamed: use impact.target.mass_kg"),
    ({"impact": dict(CONTACT, target=dict(CONTACT["target"], rate_deg=1))},
     r"impact.target.rate_deg: .*renamed: use impact.target.rate_deg_s"),
    ({"state.base_position": [0, 0]}, r"state.base_position: .*renamed: use state.base_position_m"),
]


@pytest.mark.parametrize("change,match", RENAMED)
def test_old_keys_name_the_new_key(tmp_path, change, match):
    from dynamics import ConfigError
    from planner.config import ProblemFile
    from planner.scenario import scenario_from_problem

    p = write_problem(tmp_path, change=change)
    with pytest.raises(ConfigError, match=match):
        scenario_from_problem(ProblemFile(p))


@pytest.mark.parametrize("case,match", BAD)
def test_bad_problem_file_one_line_exit_2(tmp_path, capsys, case, match):
    p = write_problem(tmp_path, **case)
    code, out, err = run(["simulate", p], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("preimpact: error: ")
    assert str(p) in err or "controllers." in err
    import re
    assert re.search(match, err), err


def test_missing_simulation_section(tmp_path, capsys):
    p = write_problem(tmp_path, drop=["simulation"])
    code, out, err = run(["simulate", p], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert f"{p}: simulation: expected a simulation section (t_end, output_step_s, ...), got nothing" in err


@pytest.mark.parametrize("make,match", [
    (lambda d: d / "missing.json", "missing.json: <file>: expected a readable plan result .*, got no such file"),
    (lambda d: (d / "bad.json").write_text("{not json") and d / "bad.json", "bad.json: <file>: expected valid JSON, got a JSON syntax error at line 1"),
    (lambda d: plan_json(d, [0.0, 0.0, 0.0, 1.0]), r"stage1: expected a complete plan result .*without a valid q.joint2_rad"),
    (lambda d: plan_json(d, [0.0, 0.0, 0.0, -1.0, 1.0], problem=other_robot_problem(d)),
     "robot: expected a plan for robot 'table1_planar'.*got a plan for robot 'other'"),
    # A bad value in the plan result is blamed on the result file, not on the simulation file.
    (lambda d: plan_json(d, [0.0, 0.0, 0.0, -1.0, 1.0], s=1.4),
     r"result.json: stage1.contact_s_m: expected a number in \[0, 1\] m, got 1.4"),
    (lambda d: plan_json(d, [0.0, 0.0, 0.0, -1.0, None]), r"result.json: stage1.q: expected 5 finite numbers"),
    # The plan records its robot's fingerprint: caught even when its problem file is gone.
    (lambda d: plan_json(d, [0.0, 0.0, 0.0, -1.0, 1.0], problem=d / "gone.yaml",
                         robot={"name": "table1_planar", "fingerprint": "0123456789abcdef"}),
     "robot: expected a plan for robot 'table1_planar'.*with other parameters"),
])
def test_bad_plan_file(tmp_path, capsys, make, match):
    plan = make(tmp_path)
    code, out, err = run(["simulate", FILE, "--plan", plan], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    import re
    assert re.search(match, err), err


@pytest.mark.parametrize("arg", ["ic3", "free,nope", "ALL"])
def test_unknown_controller_option(capsys, arg):
    code, out, err = run(["simulate", FILE, "--controller", arg], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "controller: expected one of free, locked" in err


def test_console_script_exit_code():
    exe = Path(sys.executable).with_name("preimpact")
    r = subprocess.run([str(exe), "simulate", str(FILE), "--controller", "bogus"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


@pytest.mark.parametrize("kind,match", [
    ("other_robot", "robot: expected a plan for robot 'table1_planar'"),
    ("short_q", "stage1: expected a complete plan result .*without a valid q.joint2_rad"),
    ("bad_stage2", "stage2.trajectory: expected a complete plan result .*without a valid q_base_x_m"),
    ("no_stage1", "kind: expected a preimpact plan result \\(kind plan\\)"),
    ("s_string", "result.json: stage1: expected a complete plan result .*without a valid contact_s_m"),
])
def test_apply_plan_api_errors(tmp_path, kind, match):
    from dynamics import ConfigError
    from planner.config import ProblemFile
    from planner.scenario import scenario_from_problem
    from planner.simulate_cmd import apply_plan

    pf = ProblemFile(FILE)
    sc = scenario_from_problem(pf)
    q = [0.0, 0.0, 0.0, -1.0, 1.0]
    if kind == "other_robot":
        plan = plan_json(tmp_path, q, problem=other_robot_problem(tmp_path))
    elif kind == "short_q":
        plan = plan_json(tmp_path, q[:4])
    elif kind == "bad_stage2":
        plan = plan_json(tmp_path, q, stage2={"status": "success", "success": True, "message": "",
                                              "trajectory": {"t_s": [0.0]}})
    elif kind == "no_stage1":
        plan = tmp_path / "r.json"
        plan.write_text(json.dumps({"status": 0}))
    else:
        plan = plan_json(tmp_path, q, s="tip")
    with pytest.raises(ConfigError, match=match):
        apply_plan(plan, pf.robot, sc)


def test_failed_integration_is_exit_1_not_bad_input(capsys, monkeypatch):
    """A computation that fails (here the integrator) is exit 1 with one line, not the bad-input code 2."""
    import planner.simulate_cmd as cmd
    from planner.simulation import SimulationError

    def failing(*args, **kwargs):
        raise SimulationError("integrator failed at t = 0.5 s: step size too small")

    monkeypatch.setattr(cmd, "simulate", failing)
    code, out, err = run(["simulate", FILE, "--controller", "free"], capsys)
    assert code == 1 and out == ""
    assert err.strip().splitlines() == ["preimpact: failed: integrator failed at t = 0.5 s: step size too small"]


def test_a_real_plan_result_is_accepted(tmp_path, capsys):
    """`plan --out` writes the robot's fingerprint; simulate --plan accepts it for the same robot."""
    out = tmp_path / "plan"
    assert main(["plan", str(ROOT / "problems" / "table1_plan.yaml"), "--stage1-only", "--out", str(out)]) == 0
    capsys.readouterr()
    data = json.loads((out / "result.json").read_text())
    from dynamics import load_robot
    from planner.result import robot_fingerprint
    assert data["robot"]["fingerprint"] == robot_fingerprint(load_robot(ROOT / "problems" / "table1_planar.yaml"))
    code, _, err = run(["simulate", FILE, "--plan", out / "result.json", "--controller", "free"], capsys)
    assert code == 0, err


# ---------------------------------------------------------------------- the library under the command
def test_library_simulate_is_what_the_command_prints(capsys):
    """planner.simulate returns typed runs; the command prints their to_dict()."""
    import planner
    from planner.controllers import Controller
    from planner.series import TimeSeries
    from planner.simulation import SimulationRuns
    from planner.vocabulary import Phase, Status

    res = planner.simulate(FILE, ["free", "ic2"])
    assert isinstance(res, SimulationRuns) and res.status is Status.SUCCESS and list(res.runs) == ["free", "ic2"]
    robot = res.robot
    ic2 = res.runs["ic2"]
    assert ic2.status is Status.SUCCESS and set(ic2.timings) == {"build_s", "integrator_setup_s", "integrate_s",
                                                                 "outputs_s"}
    s = ic2.series
    assert s.q_keys == robot.q_keys and s.v_keys == robot.v_keys and s.joint_names == robot.joint_names
    assert s.actuator_keys == tuple(a.key for a in robot.actuators)
    assert set(s.phase) == {Phase.APPROACH, Phase.IMPACT, Phase.POST_IMPACT}
    # the series is the raw channels, labelled: q rows, reactions (samples, joints, xy)
    np.testing.assert_array_equal(s.q, ic2.q.T)
    np.testing.assert_array_equal(s.reactions[:, 1, :], ic2.N[:, 1, :].T)
    impact = np.array([p is Phase.IMPACT for p in s.phase])
    peak = np.linalg.norm(s.reactions[impact], axis=2).max(axis=0)
    np.testing.assert_allclose(peak, ic2.metrics.peak("impact"), rtol=1e-15)
    code, out, _ = run(["simulate", FILE, "--controller", "free,ic2", "--json"], capsys)
    printed = json.loads(out)
    d = res.to_dict()
    assert code == 0 and list(d)[:3] == ["schema_version", "kind", "preimpact_version"]
    assert printed["controllers"]["ic2"]["metrics"] == json.loads(json.dumps(d["controllers"]["ic2"]["metrics"]))
    # Controller objects instead of names
    again = planner.simulate(FILE, [Controller("ic2", name="mine")])
    assert list(again.runs) == ["mine"]
    np.testing.assert_allclose(again.runs["mine"].metrics.omega_tilde, ic2.metrics.omega_tilde, rtol=1e-12)


def test_series_round_trips_through_csv(tmp_path):
    import planner
    from planner.series import TimeSeries

    res = planner.simulate(FILE, ["free"])
    s = res.runs["free"].series
    back = TimeSeries.from_csv(s.to_csv(tmp_path / "free.csv"), res.robot)
    np.testing.assert_allclose(back.q, s.q, rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(back.reactions, s.reactions, rtol=1e-11, atol=1e-12)
    assert back.phase == s.phase


def test_library_simulate_reads_a_spatial_file_as_spatial():
    """A spatial file goes to the spatial simulator (tests/test_spatial_simulation.py runs one);
    this analysis file has no simulation section, which that reader names."""
    import planner
    from dynamics import ConfigError

    with pytest.raises(ConfigError, match=r"simulation: expected a simulation section"):
        planner.simulate(planner.load_problem(ROOT / "problems" / "spatial_puma_analyze.yaml"))
