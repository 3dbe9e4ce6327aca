"""``preimpact analyze``: the impact section, command-line overrides, table, JSON, plots, bad input."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import yaml

from dynamics import Multibody
from dynamics.errors import ConfigError
from planner.analysis import analyze, analyze_file, impact_input
from planner.analysis_plots import omega_grid
from planner.cli import main
from planner.config import ProblemFile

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


def run_cli(capsys, *argv):
    rc = main(["analyze", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


# --------------------------------------------------------------------------- the table and JSON
def test_table_reports_every_joint_and_the_base(capsys):
    rc, out, err = run_cli(capsys, FILE)
    assert rc == 0 and err == ""
    res = analyze_file(FILE)
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert [r[0] for r in rows] == ["1", "2"]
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
    rc, out, _ = run_cli(capsys, FILE, "--json", "--angle-deg", "70", "--at", "0.5")
    assert rc == 0
    data = json.loads(out)
    res = analyze_file(FILE, {"angle_deg": "70", "at": "0.5"})
    assert set(data) == {"robot", "file", "q", "v", "impact", "joint_modes", "joints", "base", "actuator_impulses",
                         "momentum", "energy", "files"}
    assert data["impact"]["phi_deg"] == pytest.approx(70.0, abs=1e-12)
    assert data["impact"]["point_local_m"] == [0.5, 0.0]
    c_id = 0.5 * 0.3 * 20 / 4.3
    assert data["impact"]["c_id"] == pytest.approx(c_id, rel=1e-12)
    assert data["impact"]["omega_tilde_eq7_single"] == pytest.approx(eq7(c_id, math.radians(70)), abs=1e-12)
    for i, j in enumerate(data["joints"]):
        assert j["joint"] == i + 1 and j["mode"] == "free"
        assert j["reaction_local_Ns"] == pytest.approx(res.N_local[:, i].tolist(), abs=1e-15)
        assert j["reaction_Ns"] == pytest.approx(res.N[:, i].tolist(), abs=1e-15)
        assert j["omega_tilde"] == pytest.approx(float(np.linalg.norm(res.N[:, i])), rel=1e-12)   # |P| = 1 N s
        assert j["torque_impulse_Nms"] == pytest.approx(0.0, abs=1e-12)
    assert data["momentum"]["linear_jump_Ns"] == pytest.approx(data["impact"]["impulse_Ns"], abs=1e-12)
    assert data["energy"]["change_J"] == pytest.approx(data["energy"]["after_J"] - data["energy"]["before_J"])
    assert data["actuator_impulses"] == {"theta_b": 0.0, "q_1": 0.0, "q_2": 0.0}


# --------------------------------------------------------------------------- overrides and equivalent inputs
def test_overrides_change_what_they_say(capsys):
    ref = analyze_file(FILE)
    double = analyze_file(FILE, {"impulse": "2"})
    assert np.allclose(double.N, 2 * ref.N, rtol=1e-14, atol=1e-15)              # the model is linear in P
    assert np.allclose(double.omega, ref.omega, rtol=1e-14, atol=1e-15)
    cop = analyze_file(FILE, {"at": "cop"})
    assert np.abs(cop.N).max() <= 1e-12 and cop.input.point[0] == pytest.approx(20 * 0.09 / 6 + 0.3 + 2.5 / 6 - 0.3)
    locked = analyze_file(FILE, {"joints": "locked"})
    assert np.abs(locked.dv[3:]).max() <= 1e-14 and np.abs(locked.lam).max() > 0.01
    ic2 = analyze_file(FILE, {"joints": "ic2"})
    assert np.abs(ic2.N).max() <= 1e-12                                    # normal impact: IC2 zeroes everything
    assert ic2.dtau == pytest.approx([(ic2.robot.links[1].l_cop - 1.0)] * 3, abs=1e-15)
    inboard = analyze_file(FILE, {"link": "1", "at": "0.5", "q_deg": "-60,45"})
    # Link 2 is driven only through joint 2, so joint 2 carries exactly link 2's momentum jump.
    _, J_cm2, _ = Multibody(inboard.robot).point(2)(inboard.input.q, [0.3, 0.0])
    assert inboard.input.link == 1
    assert np.allclose(inboard.N[:, 1], 20.0 * (np.array(J_cm2) @ inboard.dv), atol=1e-14)
    assert inboard.input.q[3:] == pytest.approx((math.radians(-60), math.radians(45)))
    mixed = analyze_file(FILE, {"joints": "free,0.3"})
    assert mixed.modes == ("free", "actuated") and mixed.T[1] == pytest.approx(0.3, abs=1e-13)
    rc, out, _ = run_cli(capsys, FILE, "--joints", "ic2", "--at", "0.3")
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
    assert rc2 == 0 and json.loads(out) == json.loads(out2)
    res = json.loads(out)
    assert res["q"][3:] == pytest.approx([math.radians(-60), math.radians(45)], abs=1e-15)
    rc, out, _ = run_cli(capsys, FILE, "--json", "--angle-deg", "-80")
    assert rc == 0 and json.loads(out) == json.loads(run_cli(capsys, FILE, "--json", "--angle-deg=-80")[1])


def test_direction_and_force_duration_are_equivalent_forms(tmp_path):
    ref = analyze_file(FILE, {"angle_deg": "60"})
    doc = base_doc()
    imp = doc["impact"]
    del imp["angle_deg"], imp["impulse"]
    # q = [-90, 90]: link 2 lies along +x, so 60 deg from it is (cos 60, sin 60).
    imp.update(direction=[0.5 * 3, math.sqrt(3) / 2 * 3], force=100.0, duration=0.01)
    other = analyze(ProblemFile(write(tmp_path, doc)).robot, impact_input(ProblemFile(write(tmp_path, doc))))
    assert np.allclose(other.impulse, ref.impulse, atol=1e-12)
    assert np.allclose(other.N, ref.N, atol=1e-12)


def test_off_axis_cop_is_found_from_the_file(tmp_path):
    """A robot whose last CM is off the axis: at: cop and angle_deg: 90 give zero reactions (on the joint-CM line)."""
    doc = base_doc()
    robot = yaml.safe_load(open(ROBOT))["robot"]
    robot["links"][1]["cm_offset"] = 0.1
    doc["robot"] = robot
    doc["impact"]["at"] = "cop"
    res = analyze_file(write(tmp_path, doc))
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
    res = analyze(pf.robot, impact_input(pf))
    s, phi, exact, single = omega_grid(res)
    link = pf.robot.links[1]
    for i_phi in (0, 3, 6):
        for i_s in (0, 4, 7):
            direct = analyze_file(pf.path, {"at": repr(float(s[i_s])), "angle_deg": repr(math.degrees(phi[i_phi]))})
            assert exact[:, i_phi, i_s] == pytest.approx(direct.omega, abs=1e-12)
            c = s[i_s] * link.mass * link.cm / (link.inertia + link.mass * link.cm**2)
            assert single[i_phi, i_s] == pytest.approx(eq7(c, phi[i_phi]), abs=1e-12)
    assert np.all(exact >= 0.0)


# --------------------------------------------------------------------------- bad input
FREE_BASE_ROBOT = {"name": "free_base", "base": {"mass": 300, "inertia": 50, "mount": [0.5, 0.5]},
                   "links": [{"mass": 30, "inertia": 3.33, "cm": 0.3, "joint_distance": 1.0, "length": 1.0},
                             {"mass": 20, "inertia": 2.5, "cm": 0.3, "joint_distance": 1.0, "length": 1.0}]}

YAML_CASES = [
    ({"at": 1.5}, r"impact\.at: expected a point on link 2 \(0\.\.1 m"),
    ({"at": -0.1}, r"impact\.at: expected a point on link 2"),
    ({"at": "middle"}, r"impact\.at: expected a distance in m along the link axis, cop, tip"),
    ({"angle_deg": None, "direction": [0, 0]}, r"impact\.direction: expected a non-zero direction"),
    ({"angle_deg": 90, "direction": [0, 1]}, r"impact\.direction: expected either angle_deg or direction"),
    ({"angle_deg": None}, r"impact\.angle_deg: expected angle_deg .* or direction .*, got nothing \(missing required key\)"),
    ({"impulse": 0}, r"impact\.impulse: expected a number in \[1e-09, 1e\+06\] N s, got 0"),
    ({"impulse": -2.0}, r"impact\.impulse: expected a number in \[1e-09, 1e\+06\] N s, got -2\.0"),
    ({"impulse": None, "force": 100, "duration": None}, r"impact\.duration: expected duration \(s\) together with force, got nothing \(missing required key: "
     r"the impulse is force x duration\)"),
    ({"force": 100}, r"impact\.force: expected either impulse or force"),
    ({"joints": "stiff"}, r"impact\.joints: expected one of free, locked, ic2, got 'stiff'"),
    ({"joints": ["free"]}, r"impact\.joints: expected a list of 2 joint modes"),
    ({"joints": ["free", "braked"]}, r"impact\.joints\[1\]: expected one of free, locked"),
    ({"joints": "ic2", "link": 1, "at": 0.5}, r"impact\.joints: expected free or locked for an impact on link 1"),
    ({"link": 3}, r"impact\.link: expected a link number in 1\.\.2, got 3"),
    ({"link": 0}, r"impact\.link: expected a link number in 1\.\.2, got 0"),
    ({"q_deg": [10.0]}, r"impact\.q_deg: expected a list of 2 finite numbers in deg"),
    ({"q_deg": [10.0, 20.0, 30.0]}, r"impact\.q_deg: expected a list of 2 finite numbers in deg"),
    ({"q_deg": [0.0, 175.0]}, r"impact\.q_deg: expected joint 2 within its limits \[-170, 170\] deg, got 175"),
    ({"q_deg": None}, r"impact\.q_deg: expected this required key, got nothing \(missing required key\)"),
    ({"spin": 3}, r"impact\.spin: .*unknown key"),
    ({"base_impulse": [1, 2]}, r"impact\.base_impulse: expected a list of 1 finite numbers in N m s"),
    ({"joints": "ic2", "base_impulse": 0.1}, r"impact\.base_impulse: expected no base_impulse with joints: ic2"),
    ({"joints": 3}, r"impact\.joints: expected one of free, locked, ic2, or a list of 2 entries"),
    ({"joints": ["free", "lots"]}, r"impact\.joints\[1\]: expected one of free, locked, got 'lots'"),
    ({"link": True}, r"impact\.link: expected a link number in 1\.\.2, got True"),
    ({"at": [1.2, 0.0]}, r"impact\.at: expected a point on link 2 \(0\.\.1 m"),
    ({"at": [0.5]}, r"impact\.at: expected a list of 2 finite numbers in m"),
    ({"impulse": None}, r"impact\.impulse: expected impulse \(N s\) or force \(N\) with duration \(s\), got nothing"),
    ({"duration": -0.01}, r"impact\.duration: expected a number in \[1e-06, 10000\] s, got -0\.01"),
    ({"rates_deg": [1.0]}, r"impact\.rates_deg: expected a list of 2 finite numbers in deg/s"),
    ({"theta_b_deg": "x"}, r"impact\.theta_b_deg: expected a number in \[-360, 360\] deg, got 'x'"),
]


def _mutated(tmp_path, changes, robot=None):
    doc = base_doc()
    if robot is not None:
        doc["robot"] = copy.deepcopy(robot)
    for key, value in changes.items():
        if value is None:
            doc["impact"].pop(key, None)
        else:
            doc["impact"][key] = value
    return write(tmp_path, doc)


@pytest.mark.parametrize("changes,match", YAML_CASES)
def test_bad_impact_section_cli(tmp_path, capsys, changes, match):
    path = _mutated(tmp_path, changes)
    rc, out, err = run_cli(capsys, path)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("preimpact: error: ")
    assert str(path) in err
    assert __import__("re").search(match, err), err


@pytest.mark.parametrize("changes,match", YAML_CASES)
def test_bad_impact_section_api(tmp_path, changes, match):
    pf = ProblemFile(_mutated(tmp_path, changes))
    with pytest.raises(ConfigError, match=match):
        impact_input(pf)


def test_ic2_needs_base_actuators(tmp_path, capsys):
    path = _mutated(tmp_path, {"joints": "ic2"}, robot=FREE_BASE_ROBOT)
    with pytest.raises(ConfigError, match=r"impact\.joints: expected free or locked for this robot \(IC2 puts the "
                                          r"same torque impulse on the base"):
        impact_input(ProblemFile(path))
    rc, _, err = run_cli(capsys, path)
    assert rc == 2 and "reaction wheel or thrusters" in err
    path = _mutated(tmp_path, {"base_impulse": 1.0}, robot=FREE_BASE_ROBOT)
    with pytest.raises(ConfigError, match=r"impact\.base_impulse: expected no base_impulse: the robot's base has no"):
        impact_input(ProblemFile(path))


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
        impact_input(ProblemFile(write(tmp_path, doc)))


def test_cop_beyond_the_link_and_missing_impact_section(tmp_path, capsys):
    """at: cop on a link whose CoP lies past its end (eq. 12: 0.3 + 10 / 6 = 1.967 m > 1 m) is refused;
    a file without an impact section needs the impact on the command line."""
    doc = base_doc()
    robot = yaml.safe_load(open(ROBOT))["robot"]
    robot["links"][1]["inertia"] = 10.0
    doc["robot"], doc["impact"]["at"] = robot, "cop"
    with pytest.raises(ConfigError, match=r"impact\.at: expected a point on link 2 .*; its CoP is beyond the link, "
                                          r"at 1\.967 m, got 'cop'"):
        impact_input(ProblemFile(write(tmp_path, doc)))
    doc = base_doc()
    del doc["impact"]
    path = write(tmp_path, doc, "no_impact.yaml")
    with pytest.raises(ConfigError, match=r"no_impact\.yaml: impact: expected an impact section .*, got nothing"):
        impact_input(ProblemFile(path))
    rc, out, err = run_cli(capsys, path)
    assert rc == 2 and out == "" and err.count("\n") == 1 and "no_impact.yaml: impact: " in err


CLI_CASES = [
    (["--q-deg", "10"], {"q_deg": "10"}, r"<command line>: --q-deg: expected a list of 2 finite numbers in deg"),
    (["--q-deg", "ten,20"], {"q_deg": "ten,20"}, r"--q-deg: expected comma-separated joint angles in deg"),
    (["--link", "5"], {"link": "5"}, r"--link: expected a link number in 1\.\.2, got 5"),
    (["--link", "first"], {"link": "first"}, r"--link: expected an integer link number, got 'first'"),
    (["--at", "2.5"], {"at": "2.5"}, r"--at: expected a point on link 2"),
    (["--at", "edge"], {"at": "edge"}, r"--at: expected a distance in m, cop, tip"),
    (["--angle-deg", "x"], {"angle_deg": "x"}, r"--angle-deg: expected a number, got 'x'"),
    (["--direction", "0,0"], {"direction": "0,0"}, r"--direction: expected a non-zero direction"),
    (["--angle-deg", "80", "--direction", "0,1"], {"angle_deg": "80", "direction": "0,1"},
     r"--direction: expected either --angle-deg or --direction"),
    (["--impulse", "0"], {"impulse": "0"}, r"--impulse: expected a number in \[1e-09, 1e\+06\] N s, got 0\.0"),
    (["--impulse", "-1"], {"impulse": "-1"}, r"--impulse: expected a number in \[1e-09, 1e\+06\] N s, got -1\.0"),
    (["--joints", "stiff"], {"joints": "stiff"}, r"--joints: expected one of free, locked, ic2, got 'stiff'"),
    (["--joints", "free,free,free"], {"joints": "free,free,free"}, r"--joints: expected a list of 2 joint modes"),
    (["--omega-bound", "1.5"], {"omega_bound": "1.5"}, r"--omega-bound: expected a number in \[1e-09, 1\] \(Omega~ bound\), got 1\.5"),
]


@pytest.mark.parametrize("argv,overrides,match", CLI_CASES)
def test_bad_options(capsys, argv, overrides, match):
    rc, out, err = run_cli(capsys, FILE, *argv)
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert __import__("re").search(match, err), err
    with pytest.raises(ConfigError, match=match):
        impact_input(ProblemFile(FILE), overrides)
