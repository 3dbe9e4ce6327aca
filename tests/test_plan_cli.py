"""``preimpact plan``: exit codes, text and JSON output, --out / --plot files, stage 2 missing."""

import csv
import json
import math

import numpy as np
import pytest

from planner.cli import main
from planner.vocabulary import SCHEMA_VERSION, Status

from conftest import PROBLEMS

PLAN = str(PROBLEMS / "table1_plan.yaml")


def run(capsys, *argv):
    rc = main(["plan", *argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_stage1_json(capsys):
    rc, out, err = run(capsys, PLAN, "--stage1-only", "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert list(d)[:3] == ["schema_version", "kind", "preimpact_version"]
    assert d["schema_version"] == SCHEMA_VERSION and d["kind"] == "plan"
    assert d["status"] == "success" and d["success"] and d["stage2"] is None
    assert any("stage 2 skipped" in n for n in d["notes"])
    assert set(d["timings"]) == {"stage1_s", "total_s"}
    s1 = d["stage1"]
    assert s1["ipopt_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and s1["iterations"] > 0
    assert set(s1["timings"]) >= {"build_s", "solve_s"}
    assert abs(s1["contact_s_m"] - 0.7167) < 1e-3
    assert s1["cop_distance_m"] == pytest.approx(s1["contact_s_m"] - (0.3 + 2.5 / 6.0), abs=1e-12)
    # coordinates keyed by the robot's q keys, SI units
    assert list(s1["q"]) == ["base_x_m", "base_y_m", "base_theta_rad", "joint1_rad", "joint2_rad"]
    assert abs(abs(math.degrees(s1["q"]["joint2_rad"])) - 90.0) < 0.1
    assert max(s1["omega_tilde"].values()) <= 1e-6 and list(s1["omega_tilde_eq7"]) == ["joint1", "joint2"]
    g = s1["guidelines"]
    assert set(g) == {"normal_links", "normal_impact", "cop", "joint_at_cop", "omega_bound", "base_jump"}
    assert all(g[k]["met"] for k in ("normal_links", "normal_impact", "cop", "omega_bound", "base_jump"))
    assert g["joint_at_cop"]["met"] is False and g["joint_at_cop"]["kind"] == "design"
    assert len(s1["base_velocity_jump_m_s"]) == 2 and isinstance(s1["base_rate_jump_rad_s"], float)
    assert list(s1["torque_impulse_Nms"]) == ["wheel", "joint1", "joint2"]
    assert list(s1["reaction_impulse_Ns"]) == ["joint1", "joint2"]
    assert len(s1["starts"]) >= 1 and all(s["ipopt_status"] for s in s1["starts"])


def test_text_report(capsys):
    rc, out, err = run(capsys, PLAN, "--stage1-only")
    assert rc == 0 and err == ""
    assert "status: OK" in out and "Omega~ exact" in out and "eq. (7)" in out
    assert "joint_at_cop" in out and "design: the pose cannot change it" in out
    assert "joint1 20.000" in out or "joint1 19.999" in out  # the pose is reported in degrees, by joint name


def test_full_plan_writes_files_and_plots(capsys, tmp_path, monkeypatch):
    import planner.plan_plots as plan_plots  # noqa: PLC0415
    monkeypatch.setattr(plan_plots, "ANIMATION_FRAMES", 8)     # 200 frames take ~10 s to draw
    out_dir, plot_dir, anim_dir = tmp_path / "out", tmp_path / "plots", tmp_path / "anim"
    rc, out, err = run(capsys, PLAN, "--out", str(out_dir), "--plot", str(plot_dir), "--animate", str(anim_dir))
    assert rc == 0, out + err
    # --animate: the approach (re-simulated, 30 x 20 + 1 samples, subsampled to 8 frames), the impact line
    from PIL import Image  # noqa: PLC0415
    with Image.open(anim_dir / "approach.gif") as im:
        assert im.n_frames == 8
    assert f"wrote {anim_dir / 'approach.gif'}" in out
    d = json.loads((out_dir / "result.json").read_text())
    assert d["status"] == "success" and d["stage2"] is not None and d["stage2"]["status"] == "success"
    s2 = d["stage2"]
    # At contact the robot's point moves at the approach speed along -normal, with no tangential part.
    nrm = np.array([-0.939693, -0.342020]) / np.hypot(-0.939693, -0.342020)
    assert np.allclose(s2["contact_velocity_rel_m_s"], -0.05 * nrm, atol=1e-6)
    assert np.allclose(s2["contact_point_m"], s2["target_point_m"], atol=1e-6)
    with open(out_dir / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t_s", "q_base_x_m", "q_base_y_m", "q_base_theta_rad", "q_joint1_rad", "q_joint2_rad",
                       "v_base_x_m_s", "v_base_y_m_s", "v_base_theta_rad_s", "v_joint1_rad_s", "v_joint2_rad_s",
                       "tau_wheel_Nm", "tau_joint1_Nm", "tau_joint2_Nm"]
    assert len(rows) - 1 == len(s2["trajectory"]["t_s"]) == 31     # 30 intervals
    assert float(rows[1][0]) == 0.0 and float(rows[-1][0]) == pytest.approx(s2["final_time_s"])
    # the torque of interval k is on row k: none on the last row (NaN in the CSV, null in JSON)
    assert all(math.isnan(float(x)) for x in rows[-1][-3:]) and s2["trajectory"]["tau_wheel_Nm"][-1] is None
    assert set(d["resimulation"]["limit_excess"]) == {"joint_angle_rad", "joint_rate_rad_s", "torque"}
    assert list(d["resimulation"]["limit_excess"]["torque"]) == ["wheel_Nm", "joint1_Nm", "joint2_Nm"]
    # The simulation check (planner.simulation.verify_plan) ran on the plan: at the CoP, tiny reactions.
    ver = d["verification"]
    assert set(ver["controllers"]) == {"ic2", "free"}
    assert max(ver["controllers"]["free"]["metrics"]["omega_tilde"].values()) < 1e-3
    for name in ("impact_pose.png", "trajectory.png", "torques.png"):
        assert (plot_dir / name).stat().st_size > 10_000


def test_infeasible_bound_exits_3_naming_the_guideline(capsys):
    rc, out, err = run(capsys, str(PROBLEMS / "infeasible_bound.yaml"))
    assert rc == 3
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("preimpact: infeasible:")
    assert "omega_bound (least violation" in lines[0] and "Traceback" not in err
    assert "could not be met" in out and "status: INFEASIBLE" in out


def test_infeasible_json_reports_least_omega(capsys):
    rc, out, _ = run(capsys, str(PROBLEMS / "infeasible_bound.yaml"), "--json")
    assert rc == 3
    d = json.loads(out)
    v = d["stage1"]["violations"]
    assert [x["name"] for x in v] == ["omega_bound"]
    om = list(d["stage1"]["omega_tilde"].values())
    assert v[0]["residual"] == pytest.approx(om, rel=1e-12)
    assert min(om) > 0.3                                  # the least Omega~ a tip impact allows here
    assert d["status"] == "infeasible"
    assert d["stage2"] is None


def test_no_verify_skips_the_check_with_a_note(capsys):
    rc, out, err = run(capsys, PLAN, "--no-verify", "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert d["verification"] is None and any("simulation check skipped" in n for n in d["notes"])
    assert d["resimulation"]["verified"]                 # the re-simulation still decides success


def test_save_and_load_round_trip(tmp_path):
    """PlanResult.save writes result.json and trajectory.csv; PlanResult.load reads back the same
    pose and approach arrays (exactly: JSON floats round-trip), from the file or its directory."""
    from planner.planning import plan  # noqa: PLC0415
    from planner.result import PlanResult  # noqa: PLC0415

    res = plan(PLAN, verify=False)
    assert res.status is Status.SUCCESS, res.message
    paths = res.save(tmp_path)
    assert [p.name for p in paths] == ["result.json", "trajectory.csv"]
    for where in (tmp_path, tmp_path / "result.json"):
        back = PlanResult.load(where)
        assert back.status is Status.SUCCESS and back.message == res.message
        np.testing.assert_array_equal(back.pose.q, res.pose.q)
        assert back.pose.s == res.pose.s
        np.testing.assert_array_equal(back.pose.omega, res.pose.omega)
        np.testing.assert_array_equal(back.pose.dv, res.pose.dv)
        np.testing.assert_array_equal(back.pose.dtau, res.pose.dtau)
        ap, bp = res.approach, back.approach
        for k in ("t", "q", "v", "tau"):
            np.testing.assert_array_equal(bp[k], ap[k])
        assert bp.s == ap.s and bp.T == ap.T
        np.testing.assert_array_equal(bp.resim.qT, ap.resim.qT)
        np.testing.assert_array_equal(bp.resim.vT, ap.resim.vT)
        assert back.to_dict() == res.to_dict()                     # the whole document round-trips
        assert back.pose.guidelines == res.pose.guidelines
    # the CSV holds the same trajectory (12 significant digits)
    from planner.series import TimeSeries  # noqa: PLC0415

    ts = TimeSeries.from_csv(tmp_path / "trajectory.csv", res.robot)
    np.testing.assert_allclose(ts.q.T, res.approach.q, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(ts.tau[:-1].T, res.approach.tau, rtol=1e-11, atol=1e-12)


def test_missing_file_exits_2(capsys, tmp_path):
    rc, out, err = run(capsys, str(tmp_path / "nope.yaml"))
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "nope.yaml" in err


def test_stage2_infeasible_exits_3(capsys, monkeypatch):
    """A stage-2 infeasibility is reported with the approach's own explanation, exit 3."""
    import planner.approach as approach
    from planner.approach import ApproachResult

    seen = []

    def fake(mb, problem, pose, **kw):
        seen.append(pose)
        return ApproachResult(status=Status.INFEASIBLE, success=False, robot=problem.robot,
                              message="joint 2 rate limit: least violation 0.1 rad/s",
                              ipopt_status="Infeasible_Problem_Detected", iterations=7, timings={})

    monkeypatch.setattr(approach, "plan_approach", fake)
    rc, out, err = run(capsys, PLAN)
    assert rc == 3
    assert "stage 2 (approach): joint 2 rate limit: least violation 0.1 rad/s" in err
    # Stage 2 was handed the stage-1 pose: the CoP of link 2 (eq. 12) with the links normal.
    assert len(seen) == 1 and seen[0].success
    assert seen[0].s == pytest.approx(0.3 + 2.5 / (20 * 0.3), abs=1e-3)
    assert abs(abs(math.degrees(seen[0].q[4])) - 90.0) < 0.1
