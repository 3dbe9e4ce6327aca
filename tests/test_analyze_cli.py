"""``preimpact analyze``: the impact section, command-line overrides, table, JSON, plots, bad input."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from dynamics import Multibody
from dynamics.errors import ConfigError
from planner import analysis
from planner.analysis import analyze, evaluate, impact_input
from planner.analysis_plots import omega_grid
from planner.cli import main
from planner.config import ProblemFile
from planner.result import dumps

from conftest import PROBLEMS

FILE = PROBLEMS / "table1_analyze.yaml"
ROBOT = str(PROBLEMS / "table1_planar.yaml")


def eq7(c_id, phi):
    """Eq. (7) written out here (not dynamics.percussion): Omega~^2 = 1 + (C_ID^2 - 2 C_ID) sin^2 phi,
    evaluated as the equal sum cos^2 phi + (1 - C_ID)^2 sin^2 phi, which keeps full precision near zero."""
    return math.hypot(math.cos(phi), (1.0 - c_id) * math.sin(phi))


def base_doc() -> dict:
    doc = yaml.safe_load(FILE.read_text())
    doc["robot"] = ROBOT
    return doc


def write(tmp_path, doc, name="case.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _no_timings(doc: dict) -> dict:
    return {k: v for k, v in doc.items() if k != "timings"}


def run_cli(capsys, *argv):
    rc = main(["analyze", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


# --------------------------------------------------------------------------- the table and JSON
def test_table_reports_every_joint_and_the_base(capsys):
    rc, out, err = run_cli(capsys, FILE)
    assert rc == 0 and err == ""
    res = analyze(FILE)
    rows = [line.split() for line in out.splitlines() if line.strip().startswith("joint") and "free" in line.split()[:2]]
    assert [r[0] for r in rows] == list(res.robot.joint_names) == ["joint1", "joint2"]
    for i, r in enumerate(rows):
        assert r[1] == "free"
        assert float(r[2]) == pytest.approx(res.N_local[0, i], rel=1e-4)
        assert float(r[3]) == pytest.approx(res.N_local[1, i], rel=1e-4)
        assert float(r[4]) == pytest.approx(res.omega[i], abs=1e-4)
    assert "base velocity jump" in out and "kinetic energy" in out
    # Tip of link 2, normal: C_ID = l r m / I_o = 1 * 0.3 * 20 / (2.5 + 20 * 0.09) (eq. 8), eq. (7): |1 - C_ID|.
    c_id = 6.0 / 4.3
    assert res.c_id == pytest.approx(c_id, rel=1e-12)
    assert res.omega_single == pytest.approx(c_id - 1.0, rel=1e-12)
    assert f"C_ID = {c_id:.4f}" in out
    assert float(rows[1][5]) == pytest.approx(c_id - 1.0, abs=1e-4)       # eq. (7) column at joint 2


def test_json_holds_the_same_data(capsys):
    rc, out, _ = run_cli(capsys, FILE, "--json", "--angle-deg", "70", "--point", "0.5")
    assert rc == 0
    data = json.loads(out)
    res = analyze(FILE, {"angle_deg": "70", "point": "0.5"})
    assert list(data)[:3] == ["schema_version", "kind", "preimpact_version"] and data["kind"] == "analysis"
    assert data["status"] == "success" and set(data["timings"]) == {"read_s", "evaluate_s"}
    assert data["q"] == dict(zip(res.robot.q_keys, res.input.q))
    assert list(data["q"]) == ["base_x_m", "base_y_m", "base_theta_rad", "joint1_rad", "joint2_rad"]
    assert list(data["v"]) == ["base_x_m_s", "base_y_m_s", "base_theta_rad_s", "joint1_rad_s", "joint2_rad_s"]
    imp = data["impact"]
    assert imp["angle_deg"] == pytest.approx(70.0, abs=1e-12)
    assert imp["point_local_m"] == [0.5, 0.0] and imp["point"] == "along" and imp["link"] == "link2"
    c_id = 0.5 * 0.3 * 20 / 4.3
    assert imp["c_id"] == pytest.approx(c_id, rel=1e-12)
    assert imp["omega_tilde_eq7_single"] == pytest.approx(eq7(c_id, math.radians(70)), abs=1e-12)
    assert imp["impulse_Ns"] == pytest.approx(1.0) and imp["duration_s"] == 0.01
    for i, j in enumerate(("joint1", "joint2")):
        assert data["joint_modes"][j] == "free"
        assert data["reaction_impulse_local_Ns"][j] == pytest.approx(res.N_local[:, i].tolist(), abs=1e-15)
        assert data["reaction_impulse_Ns"][j] == pytest.approx(res.N[:, i].tolist(), abs=1e-15)
        # |P| = 1 N s: Omega~ is the reaction impulse's length
        assert data["omega_tilde"][j] == pytest.approx(float(np.linalg.norm(res.N[:, i])), rel=1e-12)
        assert data["axial_moment_impulse_Nms"][j] == pytest.approx(0.0, abs=1e-12)
        assert data["joint_rate_jump_rad_s"][j] == data["v_jump"][f"{j}_rad_s"]
    assert data["omega_tilde_max"] == max(data["omega_tilde"].values())
    assert data["momentum_jump_Ns"] == pytest.approx(imp["impulse_vector_Ns"], abs=1e-12)
    assert data["kinetic_energy_change_J"] == pytest.approx(data["kinetic_energy_after_J"]
                                                            - data["kinetic_energy_before_J"])
    # actuators by name (Table 1: a reaction wheel, two motors), their mean over the duration
    assert data["torque_impulse_Nms"] == {"wheel": 0.0, "joint1": 0.0, "joint2": 0.0}
    assert data["mean_torque_Nm"] == {"wheel": 0.0, "joint1": 0.0, "joint2": 0.0}
    assert "force_impulse_Ns" not in data                  # no thrusters


# --------------------------------------------------------------------------- overrides and equivalent inputs
def test_overrides_change_what_they_say(capsys):
    ref = analyze(FILE)
    double = analyze(FILE, {"impulse_Ns": "2"})
    assert np.allclose(double.N, 2 * ref.N, rtol=1e-14, atol=1e-15)              # the model is linear in P
    assert np.allclose(double.omega, ref.omega, rtol=1e-14, atol=1e-15)
    cop = analyze(FILE, {"point": "cop"})
    assert np.abs(cop.N).max() <= 1e-12 and cop.input.point[0] == pytest.approx(20 * 0.09 / 6 + 0.3 + 2.5 / 6 - 0.3)
    locked = analyze(FILE, {"joints": "locked"})
    assert np.abs(locked.dv[3:]).max() <= 1e-14 and np.abs(locked.lam).max() > 0.01
    ic2 = analyze(FILE, {"joints": "ic2"})
    assert np.abs(ic2.N).max() <= 1e-12                                    # normal impact: IC2 zeroes everything
    assert ic2.dtau == pytest.approx([(ic2.robot.links[1].l_cop - 1.0)] * 3, abs=1e-15)
    inboard = analyze(FILE, {"link": "1", "point": "0.5", "q_deg": "-60,45"})
    # Link 2 is driven only through joint 2, so joint 2 carries exactly link 2's momentum jump.
    _, J_cm2, _ = Multibody(inboard.robot).point(2)(inboard.input.q, [0.3, 0.0])
    assert inboard.input.link == 1
    assert np.allclose(inboard.N[:, 1], 20.0 * (np.array(J_cm2) @ inboard.dv), atol=1e-14)
    assert inboard.input.q[3:] == pytest.approx((math.radians(-60), math.radians(45)))
    mixed = analyze(FILE, {"joints": "free,0.3"})
    assert mixed.modes == ("free", "actuated") and mixed.T[1] == pytest.approx(0.3, abs=1e-13)
    rc, out, _ = run_cli(capsys, FILE, "--joints", "ic2", "--point", "0.3")
    assert rc == 0 and "IC2" in out


@pytest.mark.parametrize("argv", [
    ["--q-deg", "-60,45", "--direction", "-1,0.5"],
    ["--q-deg", "-60,45", "--direction", "-.5,.25"],
])
def test_negative_option_values_need_no_equals_sign(capsys, argv):
    """``--q-deg -60,45`` means what ``--q-deg=-60,45`` means (argparse alone took it for an option)."""
    rc, out, err = run_cli(capsys, FILE, "--json", *argv)
    assert rc == 0 and err == ""
    joined = [f"{argv[i]}={argv[i + 1]}" for i in range(0, len(argv), 2)]
    rc2, out2, _ = run_cli(capsys, FILE, "--json", *joined)
    assert rc2 == 0 and _no_timings(json.loads(out)) == _no_timings(json.loads(out2))
    res = json.loads(out)
    assert [res["q"]["joint1_rad"], res["q"]["joint2_rad"]] == pytest.approx([math.radians(-60), math.radians(45)],
                                                                             abs=1e-15)
    rc, out, _ = run_cli(capsys, FILE, "--json", "--angle-deg", "-80")
    assert rc == 0 and _no_timings(json.loads(out)) == _no_timings(json.loads(run_cli(capsys, FILE, "--json",
                                                                                       "--angle-deg=-80")[1]))


def test_direction_and_force_duration_are_equivalent_forms(tmp_path):
    ref = analyze(FILE, {"angle_deg": "60"})
    doc = base_doc()
    imp = doc["impact"]
    del imp["angle_deg"], imp["impulse_Ns"]
    # q = [-90, 90]: link 2 lies along +x, so 60 deg from it is (cos 60, sin 60).
    imp.update(direction=[0.5 * 3, math.sqrt(3) / 2 * 3], force_N=100.0, duration_s=0.01)
    other = analyze(write(tmp_path, doc))
    assert np.allclose(other.impulse, ref.impulse, atol=1e-12)
    assert np.allclose(other.N, ref.N, atol=1e-12)
    # the same direction in link 2's axes: link 2 is along +x here, so its axes are the world's
    imp["direction_axes"] = "link"
    assert np.allclose(analyze(write(tmp_path, doc)).impulse, ref.impulse, atol=1e-12)
    doc["state"]["q_deg"] = [0.0, 90.0]                     # link 2 along +y: the link-axes direction turns with it
    turned = analyze(write(tmp_path, doc))
    assert np.allclose(turned.impulse, [-ref.impulse[1], ref.impulse[0]], atol=1e-12)


def test_off_axis_cop_is_found_from_the_file(tmp_path):
    """A robot whose last CM is off the axis: at: cop and angle_deg: 90 give zero reactions (on the joint-CM line)."""
    doc = base_doc()
    robot = yaml.safe_load(Path(ROBOT).read_text())["robot"]
    robot["links"][1]["cm_offset"] = 0.1
    doc["robot"] = robot
    doc["impact"]["point"] = "cop"
    res = analyze(write(tmp_path, doc))
    assert res.input.point[1] > 0.0
    assert np.abs(res.N).max() <= 1e-12
    assert res.c_id == pytest.approx(1.0, abs=1e-12)


# --------------------------------------------------------------------------- plots
def test_plot_writes_three_pngs(tmp_path, capsys):
    doc = base_doc()
    doc["analysis"]["grid"] = [11, 9]
    rc, out, _ = run_cli(capsys, write(tmp_path, doc), "--plot", tmp_path / "plots", "--json")
    assert rc == 0
    files = json.loads(out)["files"]
    assert [p.rsplit("/", 1)[1] for p in files] == ["sensitivity.png", "feasible_region.png", "omega_heatmap.png"]
    for f in files:
        with open(f, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_heat_map_grid_is_the_exact_model_point_by_point(tmp_path):
    """The mapped Function gives, at every grid node, what a direct evaluation gives; the CoP cell is the minimum."""
    doc = base_doc()
    doc["analysis"]["grid"] = [8, 7]
    pf = ProblemFile(write(tmp_path, doc))
    res = evaluate(pf.robot, impact_input(pf))
    s, phi, exact, single = omega_grid(res)
    link = pf.robot.links[1]
    for i_phi in (0, 3, 6):
        for i_s in (0, 4, 7):
            direct = analyze(pf.path, {"point": float(s[i_s]), "angle_deg": math.degrees(phi[i_phi])})
            assert exact[:, i_phi, i_s] == pytest.approx(direct.omega, abs=1e-12)
            c = s[i_s] * link.mass * link.cm / (link.inertia + link.mass * link.cm**2)
            assert single[i_phi, i_s] == pytest.approx(eq7(c, phi[i_phi]), abs=1e-12)
    assert np.all(exact >= 0.0)


# --------------------------------------------------------------------------- bad input
FREE_BASE_ROBOT = {"name": "free_base", "base": {"mass": 300, "inertia": 50, "mount": [0.5, 0.5]},
                   "links": [{"mass": 30, "inertia": 3.33, "cm": 0.3, "joint_distance": 1.0, "length": 1.0},
                             {"mass": 20, "inertia": 2.5, "cm": 0.3, "joint_distance": 1.0, "length": 1.0}]}

# Keys are "section.key" (state or impact); None removes the key.
YAML_CASES = [
    ({"impact.point": 1.5}, r"impact\.point: expected a point on link 2 \(0\.\.1 m"),
    ({"impact.point": -0.1}, r"impact\.point: expected a point on link 2"),
    ({"impact.point": "middle"}, r"impact\.point: expected tip, cop, best, a distance in m along the link"),
    ({"impact.point": "best"}, r"impact\.point: expected tip, cop, a distance .*\(best: spatial robots only\)"),
    ({"impact.point": None}, r"impact\.point: expected the impact point .*, got nothing \(missing required key\)"),
    ({"impact.angle_deg": None, "impact.direction": [0, 0]}, r"impact\.direction: expected a non-zero direction"),
    ({"impact.angle_deg": 90, "impact.direction": [0, 1]},
     r"impact\.direction: expected either angle_deg or direction"),
    ({"impact.angle_deg": None},
     r"impact\.angle_deg: expected angle_deg .* or direction .*, got nothing \(missing required key\)"),
    ({"impact.direction_axes": "body"}, r"impact\.direction_axes: expected one of world, link"),
    ({"impact.impulse_Ns": 0}, r"impact\.impulse_Ns: expected a number in \[1e-09, 1e\+06\] N s, got 0"),
    ({"impact.impulse_Ns": -2.0}, r"impact\.impulse_Ns: expected a number in \[1e-09, 1e\+06\] N s, got -2\.0"),
    ({"impact.impulse_Ns": None, "impact.force_N": 100, "impact.duration_s": None},
     r"impact\.duration_s: expected duration_s \(s\) together with force_N"),
    ({"impact.force_N": 100}, r"impact\.force_N: expected either impulse_Ns or force_N"),
    ({"impact.joints": "stiff"}, r"impact\.joints: expected one of free, locked, ic2, got 'stiff'"),
    ({"impact.joints": ["free"]}, r"impact\.joints: expected a list of 2 joint modes"),
    ({"impact.joints": ["free", "braked"]}, r"impact\.joints\[1\]: expected one of free, locked"),
    ({"impact.joints": "ic2", "impact.link": 1, "impact.point": 0.5},
     r"impact\.joints: expected free or locked for an impact on link 1"),
    ({"impact.link": 3}, r"impact\.link: expected an integer <= 2, got 3"),
    ({"impact.link": 0}, r"impact\.link: expected an integer >= 1, got 0"),
    ({"impact.link": "elbow"}, r"impact\.link: expected a link number 1\.\.2 or a link name \(link1, link2\)"),
    ({"state.q_deg": [10.0]}, r"state\.q_deg: expected a list of 2 finite numbers in deg"),
    ({"state.q_deg": [10.0, 20.0, 30.0]}, r"state\.q_deg: expected a list of 2 finite numbers in deg"),
    ({"state.q_deg": [0.0, 175.0]}, r"state\.q_deg\[1\]: expected an angle within joint joint2's limits \[-170, 170\] "
                                    r"deg, got 175"),
    ({"state.q_deg": None}, r"state\.q_deg: expected this required key, got nothing \(missing required key\)"),
    ({"impact.spin": 3}, r"impact\.spin: .*unknown key"),
    ({"state.spin": 3}, r"state\.spin: .*unknown key"),
    ({"impact.torque_impulse_Nms": [1, 2]}, r"impact\.torque_impulse_Nms: expected a mapping from base actuator name "
                                            r"\(wheel\) to its impulse"),
    ({"impact.torque_impulse_Nms": {"joint1": 1.0}},
     r"impact\.torque_impulse_Nms\.joint1: expected a base actuator of this robot with a Nm unit \(wheel; a joint's"),
    ({"impact.force_impulse_Ns": {"thrust_x": 1.0}},
     r"impact\.force_impulse_Ns\.thrust_x: expected a base actuator of this robot with a N unit \(none"),
    ({"impact.torque_impulse_Nms": {"wheel": "x"}}, r"impact\.torque_impulse_Nms\.wheel: expected a number"),
    ({"impact.joints": "ic2", "impact.torque_impulse_Nms": {"wheel": 0.1}},
     r"impact\.torque_impulse_Nms: expected no torque_impulse_Nms with joints: ic2"),
    ({"impact.joints": 3}, r"impact\.joints: expected one of free, locked, ic2, or a list of 2 entries"),
    ({"impact.joints": ["free", "lots"]}, r"impact\.joints\[1\]: expected one of free, locked, got 'lots'"),
    ({"impact.link": True}, r"impact\.link: expected an integer in \[1, 2\], got True"),
    ({"impact.point": [1.2, 0.0]}, r"impact\.point: expected a point on link 2 \(0\.\.1 m"),
    ({"impact.point": [0.5]}, r"impact\.point: expected a list of 2 finite numbers in m"),
    ({"impact.impulse_Ns": None},
     r"impact\.impulse_Ns: expected impulse_Ns \(N s\) or force_N \(N\) with duration_s \(s\), got nothing"),
    ({"impact.duration_s": -0.01}, r"impact\.duration_s: expected a number in \[1e-06, 10000\] s, got -0\.01"),
    ({"impact.shape": "rect"}, r"impact\.shape: expected no shape key in this command's impact section"),
    ({"state.dq_deg_s": [1.0]}, r"state\.dq_deg_s: expected a list of 2 finite numbers in deg/s"),
    ({"state.base_angle_deg": "x"}, r"state\.base_angle_deg: expected a number in \[-360, 360\] deg, got 'x'"),
    ({"state.base_rpy_deg": [0, 0, 0]}, r"state\.base_rpy_deg: expected no base_rpy_deg key for a planar robot"),
]

#: Keys of earlier versions: each is refused naming the key that replaced it.
RENAMED_CASES = [
    ({"impact.at": "tip"}, r"impact\.at: .*use impact\.point"),
    ({"impact.impulse": 1.0}, r"impact\.impulse: .*use impact\.impulse_Ns"),
    ({"impact.force": 10.0}, r"impact\.force: .*use impact\.force_N"),
    ({"impact.duration": 0.1}, r"impact\.duration: .*use impact\.duration_s"),
    ({"impact.q_deg": [0, 0]}, r"impact\.q_deg: .*use state\.q_deg"),
    ({"impact.x_b": 0.0}, r"impact\.x_b: .*use state\.base_position_m"),
    ({"impact.theta_b_deg": 0.0}, r"impact\.theta_b_deg: .*use state\.base_angle_deg"),
    ({"impact.rates_deg": [0, 0]}, r"impact\.rates_deg: .*use state\.dq_deg_s"),
    ({"impact.base_velocity": [0, 0]}, r"impact\.base_velocity: .*use state\.base_velocity_m_s"),
    ({"impact.base_rate_deg": 0.0}, r"impact\.base_rate_deg: .*use state\.base_rate_deg_s"),
    ({"state.rates_deg": [0, 0]}, r"state\.rates_deg: .*use state\.dq_deg_s"),
    ({"state.base_position": [0, 0]}, r"state\.base_position: .*use state\.base_position_m"),
    ({"impact.base_impulse": 0.1}, r"impact\.base_impulse: .*use impact\.torque_impulse_Nms \(wheels, N m s\) and "
                                   r"force_impulse_Ns"),
]


def _mutated(tmp_path, changes, robot=None):
    doc = base_doc()
    if robot is not None:
        doc["robot"] = copy.deepcopy(robot)
    for where, value in changes.items():
        section, key = where.split(".")
        if value is None:
            doc[section].pop(key, None)
        else:
            doc[section][key] = value
    return write(tmp_path, doc)


@pytest.mark.parametrize("changes,match", YAML_CASES + RENAMED_CASES)
def test_bad_impact_section_cli(tmp_path, capsys, changes, match):
    path = _mutated(tmp_path, changes)
    rc, out, err = run_cli(capsys, path)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("preimpact: error: ")
    assert str(path) in err
    assert __import__("re").search(match, err), err


@pytest.mark.parametrize("changes,match", YAML_CASES + RENAMED_CASES)
def test_bad_impact_section_api(tmp_path, changes, match):
    with pytest.raises(ConfigError, match=match):
        analyze(_mutated(tmp_path, changes))


def test_ic2_needs_base_actuators(tmp_path, capsys):
    path = _mutated(tmp_path, {"impact.joints": "ic2"}, robot=FREE_BASE_ROBOT)
    with pytest.raises(ConfigError, match=r"impact\.joints: expected free or locked for this robot \(IC2 puts the "
                                          r"same torque impulse on the base"):
        impact_input(ProblemFile(path))
    rc, _, err = run_cli(capsys, path)
    assert rc == 2 and "reaction wheel or thrusters" in err
    path = _mutated(tmp_path, {"impact.torque_impulse_Nms": {"wheel": 1.0}}, robot=FREE_BASE_ROBOT)
    with pytest.raises(ConfigError, match=r"impact\.torque_impulse_Nms: expected no torque_impulse_Nms: the robot's "
                                          r"base has no"):
        impact_input(ProblemFile(path))


def test_base_actuator_impulses_enter_the_momentum(tmp_path):
    """A wheel's torque impulse M on the base adds exactly M to the robot's angular momentum (the wheel's
    own momentum is not modelled) and nothing to its linear momentum; a thruster's force impulse F at the
    base CM (at the origin, base axes = world here) adds F to the linear momentum and nothing about the
    origin; a thruster torque adds its M. Each is reported under its actuator's name."""
    ref = analyze(FILE)
    wheel = analyze(_mutated(tmp_path, {"impact.torque_impulse_Nms": {"wheel": 0.3}}))
    assert wheel.dL - ref.dL == pytest.approx(0.3, abs=1e-13)
    assert np.allclose(wheel.dp, ref.dp, atol=1e-14)
    assert wheel.to_dict()["torque_impulse_Nms"] == {"wheel": 0.3, "joint1": 0.0, "joint2": 0.0}
    robot = yaml.safe_load(Path(ROBOT).read_text())["robot"]
    robot["base"]["actuation"] = "thrusters"
    robot["base"].pop("wheel_torque_limit", None)
    free = analyze(_mutated(tmp_path, {}, robot=robot))
    thr = analyze(_mutated(tmp_path, {"impact.force_impulse_Ns": {"thrust_x": 0.5, "thrust_y": -0.2},
                                      "impact.torque_impulse_Nms": {"thrust_torque": 0.1}}, robot=robot))
    assert np.allclose(thr.dp - free.dp, [0.5, -0.2], atol=1e-13)
    assert thr.dL - free.dL == pytest.approx(0.1, abs=1e-13)
    d = thr.to_dict()
    assert d["force_impulse_Ns"] == {"thrust_x": 0.5, "thrust_y": -0.2}
    assert d["torque_impulse_Nms"] == {"thrust_torque": 0.1, "joint1": 0.0, "joint2": 0.0}
    assert d["mean_force_N"]["thrust_x"] == pytest.approx(0.5 / 0.01)


ANALYSIS_CASES = [
    ({"grid": [4, 9]}, r"analysis\.grid: expected \[n_s, n_phi\]: two integers in 5\.\.1001, got \[4, 9\]"),
    ({"grid": [10]}, r"analysis\.grid: expected \[n_s, n_phi\]: two integers in 5\.\.1001"),
    ({"omega_bound": 1.5}, r"analysis\.omega_bound: expected a number in \[1e-09, 1\] \(Omega~ bound\), got 1\.5"),
    ({"omega_bound": 0}, r"analysis\.omega_bound: expected a number in \[1e-09, 1\]"),
    ({"colour": 1}, r"analysis\.colour: expected one of the known keys here \(grid, omega_bound\)"),
]


@pytest.mark.parametrize("changes,match", ANALYSIS_CASES)
def test_bad_analysis_section(tmp_path, changes, match):
    doc = base_doc()
    doc["analysis"].update(changes)
    with pytest.raises(ConfigError, match=match):
        analyze(write(tmp_path, doc))


def test_cop_beyond_the_link_and_missing_sections(tmp_path, capsys):
    """point: cop on a link whose CoP lies past its end (eq. 12: 0.3 + 10 / 6 = 1.967 m > 1 m) is refused;
    a file without an impact (or state) section needs it on the command line."""
    doc = base_doc()
    robot = yaml.safe_load(Path(ROBOT).read_text())["robot"]
    robot["links"][1]["inertia"] = 10.0
    doc["robot"], doc["impact"]["point"] = robot, "cop"
    with pytest.raises(ConfigError, match=r"impact\.point: expected a point on link 2 .*; its CoP is beyond the "
                                          r"link, at 1\.967 m, got 'cop'"):
        analyze(write(tmp_path, doc))
    doc = base_doc()
    del doc["impact"]
    path = write(tmp_path, doc, "no_impact.yaml")
    with pytest.raises(ConfigError, match=r"no_impact\.yaml: impact: expected an impact section .*, got nothing"):
        analyze(path)
    rc, out, err = run_cli(capsys, path)
    assert rc == 2 and out == "" and err.count("\n") == 1 and "no_impact.yaml: impact: " in err
    # the command line can supply it all
    full = analyze(path, {"point": "tip", "angle_deg": "90", "impulse_Ns": "1"})
    assert np.allclose(full.N, analyze(FILE).N, atol=1e-15)
    doc = base_doc()
    del doc["state"]
    path = write(tmp_path, doc, "no_state.yaml")
    with pytest.raises(ConfigError, match=r"no_state\.yaml: state: expected a state section"):
        analyze(path)
    assert np.allclose(analyze(path, {"q_deg": "-90,90"}).N, analyze(FILE).N, atol=1e-15)


CLI_CASES = [
    (["--q-deg", "10"], {"q_deg": "10"}, r"<command line>: --q-deg: expected a list of 2 finite numbers in deg"),
    (["--q-deg", "ten,20"], {"q_deg": "ten,20"}, r"--q-deg: expected comma-separated joint angles in deg"),
    (["--q-deg", "0,175"], {"q_deg": "0,175"}, r"--q-deg\[1\]: expected an angle within joint joint2's limits"),
    (["--link", "5"], {"link": "5"}, r"--link: expected an integer <= 2, got 5"),
    (["--link", "first"], {"link": "first"}, r"--link: expected a link number 1\.\.2 or a link name"),
    (["--point", "2.5"], {"point": "2.5"}, r"--point: expected a point on link 2"),
    (["--point", "edge"], {"point": "edge"}, r"--point: expected tip, cop, a distance in m along the link"),
    (["--at", "0.5"], {"at": "0.5"}, r"--at: expected --point \(the .* renamed"),
    (["--angle-deg", "x"], {"angle_deg": "x"}, r"--angle-deg: expected a number, got 'x'"),
    (["--direction", "0,0"], {"direction": "0,0"}, r"--direction: expected a non-zero direction"),
    (["--direction", "0,1,0"], {"direction": "0,1,0"}, r"--direction: expected a list of 2 finite numbers"),
    (["--angle-deg", "80", "--direction", "0,1"], {"angle_deg": "80", "direction": "0,1"},
     r"--direction: expected either --angle-deg or --direction"),
    (["--impulse", "0"], {"impulse_Ns": "0"}, r"--impulse: expected a number in \[1e-09, 1e\+06\] N s, got 0\.0"),
    (["--impulse", "-1"], {"impulse_Ns": "-1"}, r"--impulse: expected a number in \[1e-09, 1e\+06\] N s, got -1\.0"),
    (["--joints", "stiff"], {"joints": "stiff"}, r"--joints: expected one of free, locked, ic2, got 'stiff'"),
    (["--joints", "free,free,free"], {"joints": "free,free,free"}, r"--joints: expected a list of 2 joint modes"),
    (["--omega-bound", "1.5"], {"omega_bound": "1.5"},
     r"--omega-bound: expected a number in \[1e-09, 1\] \(Omega~ bound\), got 1\.5"),
]


@pytest.mark.parametrize("argv,overrides,match", CLI_CASES)
def test_bad_options(capsys, argv, overrides, match):
    rc, out, err = run_cli(capsys, FILE, *argv)
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert __import__("re").search(match, err), err
    with pytest.raises(ConfigError, match=match):
        analyze(FILE, overrides)


def test_unknown_override_is_refused():
    with pytest.raises(ValueError, match=r"unknown override 'impulse' \(known: q_deg, link, point"):
        analyze(FILE, {"impulse": "1"})


def test_the_library_call_is_the_command(capsys):
    """``planner.analysis.analyze`` is what ``preimpact analyze --json`` prints (timings aside)."""
    rc, out, _ = run_cli(capsys, FILE, "--json", "--joints", "ic2")
    assert rc == 0
    assert _no_timings(json.loads(out)) == _no_timings(json.loads(dumps(analyze(FILE, {"joints": "ic2"}).to_dict())))
    assert analysis.analyze(ProblemFile(FILE)).status.exit_code == 0
