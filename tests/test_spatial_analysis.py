"""``preimpact analyze`` on spatial robots (planner.spatial_analysis): the report against Pinocchio's
impulse response, the 3-D CoP and IC2 proven on the PUMA-like example, conservation, the mapped
ratio scan against single calls, the iiwa's missing CoP, JSON/plots, the README commands and the
bad-input table (one line, exit 2)."""

from __future__ import annotations

import json
import re
import shlex

import numpy as np
import pytest
import yaml

from dynamics.errors import ConfigError
from planner.cli import main
from planner.config import ProblemFile
from planner.analysis import analyze
from conftest import PROBLEMS
from test_spatial_impulse import reference

IIWA = PROBLEMS / "spatial_iiwa_analyze.yaml"
PUMA = PROBLEMS / "spatial_puma_analyze.yaml"
TOL = 1e-9


def run_cli(capsys, *argv):
    rc = main(["analyze", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


def result(path, **overrides):
    return analyze(path, overrides)


def check_against_pinocchio(res):
    inp = res.input
    modes = tuple(res.modes)
    dv, f, tau, C, *_ = reference(res.robot, np.array(inp.q), np.array(inp.v), inp.link, res.point_local,
                                  res.impulse, res.dtau, modes)
    scale = max(1.0, res.impulse_norm)
    assert np.abs(res.dv - dv).max() <= TOL * scale
    assert np.abs(res.N_local - f[0:3]).max() <= TOL * scale and np.abs(res.T_local - f[3:6]).max() <= TOL * scale
    assert np.abs(res.point - C).max() <= TOL
    # world axes are the joint axes rotated; the axial moment is the joint impulse Pinocchio returns
    assert np.allclose(np.linalg.norm(res.N, axis=0), np.linalg.norm(f[0:3], axis=0), atol=TOL * scale)
    for i, m in enumerate(modes):
        if m != "locked":
            assert abs(res.axial[i] - tau[6 + i]) <= TOL * scale
    # conservation: dp = P, dL = r_C x P + base torques (wheels, base axes -> inertial)
    R0 = np.asarray(res.pose["R"])[:, 0:3]
    base_torque = np.zeros(3)
    for d, x in zip(res.robot.actuated, res.dtau):
        if 3 <= d < 6:
            base_torque += R0[:, d - 3] * x
    assert np.allclose(res.dp, res.impulse, atol=TOL * scale)
    assert np.allclose(res.dL, np.cross(res.point, res.impulse) + base_torque, atol=TOL * scale)


@pytest.mark.parametrize("overrides", [{}, {"point": "tip", "joints": "locked"},
                                       {"joints": "free,locked,1.5,free,locked,free"},
                                       {"point": "tip", "joints": "ic2"}, {"point": "tip", "joints": "ls"},
                                       {"link": "3", "point": "cop", "direction": "s"}])
def test_puma_report_matches_pinocchio(overrides):
    check_against_pinocchio(result(PUMA, **overrides))


def test_iiwa_report_matches_pinocchio():
    check_against_pinocchio(result(IIWA))
    check_against_pinocchio(result(IIWA, point="0.01,0.02,0.03", joints="ls"))


def test_puma_cop_impact_sends_nothing_through_any_joint():
    res = result(PUMA)
    assert res.input.point_kind == "cop"
    assert np.abs(res.N).max() <= 1e-12 * res.impulse_norm and np.abs(res.T).max() <= 1e-12
    assert np.abs(res.dv[:6 + res.robot.n - 1]).max() <= 1e-12   # inboard bodies do not move
    # anywhere else on the bar: a reaction (free joints), taken out again by IC2
    tip = result(PUMA, point="tip")
    assert tip.ratio > 0.05
    ic2 = result(PUMA, point="tip", joints="ic2")
    assert np.abs(ic2.N).max() <= 1e-12 and ic2.best_ratio <= 1e-9
    ls = result(PUMA, point="tip", joints="ls")
    assert ls.ratio < tip.ratio


def test_ratio_map_is_one_call_of_the_single_impact_and_the_best_point_is_no_worse():
    res = result(IIWA)
    pts, r = res.grid_points, res.grid_ratio
    assert pts.shape[1] == np.prod(res.input.grid) and r.shape == (pts.shape[1],)
    for j in (0, 17, pts.shape[1] - 1):
        single = result(IIWA, point=[float(x) for x in pts[:, j]])
        assert abs(single.ratio - r[j]) <= 1e-12
    assert res.best_ratio <= r.min() + 1e-15
    # at: best is that point, and it lies on the flange capsule
    assert np.allclose(res.point_local, res.best_point) and abs(res.ratio - res.best_ratio) <= 1e-12
    link = res.robot.links[-1]
    a, b = (np.asarray(x) for x in link.contact_segment)
    t = np.clip((res.best_point - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    assert abs(np.linalg.norm(res.best_point - (a + t * (b - a))) - link.contact_radius) <= 1e-9


def test_iiwa_table_says_there_is_no_cop_and_shows_the_best_point(capsys):
    rc, out, err = run_cli(capsys, IIWA)
    assert rc == 0 and err == ""
    assert "link 7 has NO CoP: its CM lies on its joint axis" in out
    assert "at best" in out and "least over link 7's contact capsule" in out
    rows = [l for l in out.splitlines() if re.match(r"\s+joint\d\s+free\s", l)]
    assert len(rows) == 7


def test_puma_table_prints_eq35_printed_and_corrected(capsys):
    rc, out, _ = run_cli(capsys, PUMA)
    assert rc == 0
    m = re.search(r"l_n = ([\d.]+) m \(eq\. 35 as printed, with I\^o_tt: ([\d.]+) m\)", out)
    assert m and float(m.group(2)) == pytest.approx(float(m.group(1)) + 0.06, abs=1e-4)


def test_json_and_plots(capsys, tmp_path):
    rc, out, _ = run_cli(capsys, PUMA, "--point", "tip", "--joints", "ic2", "--json", "--plot", tmp_path / "plots")
    assert rc == 0
    d = json.loads(out)
    res = result(PUMA, point="tip", joints="ic2")
    robot = res.robot
    assert d["kind"] == "analysis" and d["robot_kind"] == "spatial" and d["status"] == "success"
    assert list(d["q"]) == list(robot.q_keys) and list(d["v"]) == list(robot.v_keys)
    assert d["joint_modes"] == {j: "ic2" for j in robot.joint_names}
    for key in ("omega_tilde", "reaction_impulse_Ns", "reaction_impulse_local_Ns", "moment_impulse_Nms",
                "moment_impulse_local_Nms", "axial_moment_impulse_Nms", "bearing_moment_impulse_Nms",
                "brake_impulse_Nms", "joint_rate_jump_rad_s"):
        assert list(d[key]) == list(robot.joint_names), key
    assert d["reaction_impulse_Ns"]["joint1"] == pytest.approx(res.N[:, 0].tolist(), abs=1e-15)
    assert d["base_angular_velocity_jump_rad_s"] == pytest.approx(res.dv_base_world[3:6].tolist(), abs=1e-15)
    assert d["v_jump"]["base_wx_rad_s"] == pytest.approx(res.dv[3], abs=1e-15)
    assert d["cop"]["striker"]["exists"] and d["cop"][robot.link_names[0]]["l_n_m"] is None
    assert set(d["torque_impulse_Nms"]) == set(robot.actuator_names)          # wheels and motors: all N m s
    assert d["mean_torque_Nm"]["joint6"] == pytest.approx(d["torque_impulse_Nms"]["joint6"] / 0.02)
    assert d["best_point"]["link"] == "striker" and d["best_point"]["omega_tilde_max"] <= d["omega_tilde_max"]
    assert [p.rsplit("/", 1)[1] for p in d["files"]] == ["pose_3d.png", "ratio_map.png"]
    assert all((tmp_path / "plots" / f).stat().st_size > 10_000 for f in ("pose_3d.png", "ratio_map.png"))


def test_planar_and_spatial_emit_the_same_keys_for_the_same_quantities(capsys):
    """Every key the planar analysis shares with the spatial one has the same shape of value: the
    spatial analysis adds keys (moments, CoP, best point) and removes only planar closed forms."""
    planar = analyze(PROBLEMS / "table1_analyze.yaml").to_dict()
    spatial = result(PUMA).to_dict()
    planar_only = {"omega_tilde_eq7", "base_rate_jump_rad_s"}
    spatial_only = {"moment_impulse_Nms", "moment_impulse_local_Nms", "bearing_moment_impulse_Nms", "cop",
                    "best_point", "base_angular_velocity_jump_rad_s"}
    assert set(planar) - planar_only == set(spatial) - spatial_only
    assert set(planar["impact"]) - {"angle_deg", "c_id", "r_tilde", "omega_tilde_eq7_single", "l_cop_m",
                                    "c_md"} == set(spatial["impact"])


def readme_commands():
    text = (PROBLEMS.parent / "README.md").read_text()
    sec = text[text.index("### Spatial analysis walk-through"):]
    sec = sec[:sec.index("\n## ")]
    return [line[2:].strip() for line in sec.splitlines() if line.startswith("$ preimpact ")]


@pytest.mark.slow
def test_readme_spatial_walkthrough_commands_run(capsys, monkeypatch, tmp_path):
    cmds = readme_commands()
    assert len(cmds) >= 3
    monkeypatch.chdir(PROBLEMS.parent)
    for cmd in cmds:
        argv = shlex.split(cmd)[1:]
        argv = [str(tmp_path / a) if a.startswith("/tmp/") else a for a in argv]
        rc = main(argv)
        out, err = capsys.readouterr()
        assert rc == 0 and err == "", (cmd, err)


# --------------------------------------------------------------------------- bad input
def base_doc() -> dict:
    doc = yaml.safe_load(PUMA.read_text())
    doc["robot"] = str(PROBLEMS / "spatial_puma_satellite.yaml")
    return doc


YAML_CASES = [
    ({"state.q_deg": [1, 2]}, r"state\.q_deg: expected a list of 6 finite numbers in deg"),
    ({"state.q_deg": [0, 0, 0, 0, 0, 400]}, r"state\.q_deg\[5\]: expected a number in \[-360, 360\] deg, got 400"),
    ({"state.q_deg": [0, 0, 0, 0, 150, 0]}, r"state\.q_deg\[4\]: expected an angle within joint joint5's limits "
                                            r"\[-100, 100\] deg, got 150"),
    ({"state.q_deg": None}, r"state\.q_deg: expected this required key, got nothing"),
    ({"impact.link": 7}, r"impact\.link: expected an integer <= 6, got 7"),
    ({"impact.point": "middle"}, r"impact\.point: expected tip, cop, best, a distance in m along the link, or "
                                 r"\[x, y, z\]"),
    ({"impact.point": 0.1}, r"impact\.point: expected tip, cop, best, or \[x, y, z\] in the link frame"),
    ({"impact.point": [0.1, 0.0]}, r"impact\.point: expected a list of 3 finite numbers in m"),
    ({"impact.point": [500, 0, 0]}, r"impact\.point\[0\]: expected a number in \[-100, 100\] m"),
    ({"impact.link": 1, "impact.direction": [1, 0, 0]},
     r"impact\.point: expected tip, best or a point: link 1 \(waist\) has no CoP"),
    ({"impact.link": 5, "impact.point": "tip"},
     r"impact\.direction: expected a direction \[dx, dy, dz\]: link 5 \(wrist_pitch\) has no CoP"),
    ({"impact.link": 3, "impact.point": "best"},
     r"impact\.point: expected tip, cop or a point for link 3 \(best searches the last link, 6\)"),
    ({"impact.direction": [0, 0, 0]}, r"impact\.direction: expected a non-zero direction"),
    ({"impact.direction": "up"}, r"impact\.direction: expected a list of 3 finite numbers"),
    ({"impact.direction": None}, r"impact\.direction: expected a direction \[dx, dy, dz\] or s, got nothing"),
    ({"impact.direction": [1, 0]}, r"impact\.direction: expected a list of 3 finite numbers"),
    ({"impact.direction_axes": "link"}, r"impact\.direction_axes: expected no direction_axes with direction: s"),
    ({"impact.direction": [1, 0, 0], "impact.direction_axes": "body"},
     r"impact\.direction_axes: expected one of world, link"),
    ({"impact.angle_deg": 90}, r"impact\.angle_deg: expected no angle_deg key for a spatial robot"),
    ({"impact.impulse_Ns": 0}, r"impact\.impulse_Ns: expected a number in \[1e-09, 1e\+06\] N s, got 0"),
    ({"impact.impulse_Ns": None},
     r"impact\.impulse_Ns: expected impulse_Ns \(N s\) or force_N \(N\) with duration_s \(s\)"),
    ({"impact.force_N": 10}, r"impact\.force_N: expected either impulse_Ns or force_N"),
    ({"impact.joints": "stiff"}, r"impact\.joints: expected one of free, locked, ic2, ls, got 'stiff'"),
    ({"impact.joints": ["free"]}, r"impact\.joints: expected a list of 6 joint modes"),
    ({"impact.joints": ["free"] * 5 + ["braked"]}, r"impact\.joints\[5\]: expected one of free, locked, got 'braked'"),
    ({"impact.joints": "ic2", "impact.link": 3}, r"impact\.joints: expected free, locked or ls for an impact on link 3"),
    ({"impact.regularization": 0.1}, r"impact\.regularization: expected no regularization unless joints: ls"),
    ({"impact.joints": "ls", "impact.regularization": 0},
     r"impact\.regularization: expected a number in \[1e-09, 1e\+12\] 1/m\^2"),
    ({"impact.torque_impulse_Nms": {"wheel_w": 1.0}},
     r"impact\.torque_impulse_Nms\.wheel_w: expected a base actuator of this robot with a Nm unit \(wheel_x, wheel_y, "
     r"wheel_z; a joint's"),
    ({"impact.joints": "ic2", "impact.torque_impulse_Nms": {"wheel_z": 1.0}},
     r"impact\.torque_impulse_Nms: expected no torque_impulse_Nms with joints: ic2"),
    ({"state.base_rpy_deg": [0, 0]}, r"state\.base_rpy_deg: expected a list of 3 finite numbers in deg"),
    ({"state.base_angle_deg": 10}, r"state\.base_angle_deg: expected no base_angle_deg key for a spatial robot"),
    ({"state.base_velocity_m_s": [0, 0, 1000]}, r"state\.base_velocity_m_s\[2\]: expected a number in \[-100, 100\] m/s"),
    ({"impact.spin": 3}, r"impact\.spin: .*unknown key"),
    # keys of earlier versions name their replacement
    ({"impact.at": "tip"}, r"impact\.at: .*use impact\.point"),
    ({"impact.base_rpy_deg": [0, 0, 0]}, r"impact\.base_rpy_deg: .*use state\.base_rpy_deg"),
    ({"impact.base_position": [0, 0, 0]}, r"impact\.base_position: .*use state\.base_position_m"),
    ({"state.base_angular_velocity": [0, 0, 0]}, r"state\.base_angular_velocity: .*use state\.base_angular_velocity_deg_s"),
]


def mutated(tmp_path, changes, analysis=None):
    doc = base_doc()
    for where, value in changes.items():
        section, key = where.split(".")
        doc.setdefault(section, {})
        if value is None:
            doc[section].pop(key, None)
        else:
            doc[section][key] = value
    if analysis is not None:
        doc["analysis"] = analysis
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.mark.parametrize("changes,match", YAML_CASES)
def test_bad_spatial_impact_cli(tmp_path, capsys, changes, match):
    path = mutated(tmp_path, changes)
    rc, out, err = run_cli(capsys, path)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("preimpact: error: ") and str(path) in err
    assert re.search(match, err), err


@pytest.mark.parametrize("analysis,match", [
    ({"grid": [2, 5]}, r"analysis\.grid: expected \[n_along, n_around\]"),
    ({"grid": [10, 1000]}, r"analysis\.grid: expected \[n_along, n_around\]"),
    ({"grid": "fine"}, r"analysis\.grid: expected \[n_along, n_around\]"),
    ({"omega_bound": 0.4}, r"analysis\.omega_bound: .*unknown key"),
])
def test_bad_spatial_analysis_section(tmp_path, capsys, analysis, match):
    rc, out, err = run_cli(capsys, mutated(tmp_path, {}, analysis))
    assert rc == 2 and out == "" and err.count("\n") == 1 and re.search(match, err), err


@pytest.mark.parametrize("argv,match", [
    (["--angle-deg", "90"], r"--angle-deg: expected no --angle-deg for a spatial robot"),
    (["--omega-bound", "0.3"], r"--omega-bound: expected no --omega-bound for a spatial robot"),
    (["--point", "1,2"], r"--point: expected a list of 3 finite numbers"),
    (["--point", "x,y,z"], r"--point: expected tip, cop, best, a distance in m along the link, or a point X,Y,Z"),
    (["--at", "tip"], r"--at: expected --point"),
    (["--direction", "1,0"], r"--direction: expected a list of 3 finite numbers"),
    (["--joints", "ic3"], r"--joints: expected one of free, locked, ic2, ls"),
    (["--link", "two"], r"--link: expected a link number 1\.\.6 or a link name"),
])
def test_bad_spatial_options(capsys, argv, match):
    rc, out, err = run_cli(capsys, PUMA, *argv)
    assert rc == 2 and out == "" and err.count("\n") == 1 and re.search(match, err), err


def test_iiwa_refuses_ic2_and_cop(capsys):
    for argv, match in ((["--joints", "ic2"], r"impact\.joints|--joints: expected free, locked or ls: the IC2 rule needs a "
                                               r"CoP on the last link and link7 has its CM on its joint axis"),
                        (["--point", "cop"], r"--point: expected tip, best or a point: link 7 \(link7\) has no CoP")):
        rc, out, err = run_cli(capsys, IIWA, *argv)
        assert rc == 2 and err.count("\n") == 1 and re.search(match, err), err


def test_api_raises_config_errors(tmp_path):
    pf = ProblemFile(mutated(tmp_path, {"impact.link": 9}), spatial_ok=True)
    with pytest.raises(ConfigError, match=r"impact\.link: expected an integer <= 6"):
        analyze(pf)


def test_wheel_impulses_enter_the_angular_momentum(tmp_path):
    """Base at the origin with the world's axes: wheel torque impulses [Mx, 0, Mz] (base axes) add exactly
    that to the angular momentum about the origin; the linear momentum stays the impulse."""
    ref = result(PUMA)
    res = analyze(mutated(tmp_path, {"impact.torque_impulse_Nms": {"wheel_x": 0.1, "wheel_z": 0.2}}))
    assert np.allclose(res.dL - ref.dL, [0.1, 0.0, 0.2], atol=1e-13)
    assert np.allclose(res.dp, res.impulse, atol=1e-14)
    check_against_pinocchio(res)


def test_direction_in_link_axes_is_rotated_to_the_world(tmp_path):
    """PUMA link 6's s is (0, 1, 0) in its axes: [0, 1, 0] with direction_axes: link is direction: s."""
    s_res = result(PUMA)
    link_res = analyze(mutated(tmp_path, {"impact.direction": [0, 2.0, 0], "impact.direction_axes": "link"}))
    assert np.allclose(link_res.impulse, s_res.impulse, atol=1e-15)
    world = result(PUMA, direction=[float(x) for x in s_res.impulse])
    assert np.allclose(world.impulse, s_res.impulse, atol=1e-15)
