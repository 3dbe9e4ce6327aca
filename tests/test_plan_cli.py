"""``preimpact plan``: exit codes, text and JSON output, --out / --plot files, stage 2 missing."""

import csv
import json
import math
import sys

import numpy as np
import pytest

from planner.cli import main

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
    assert d["status"] == 0 and d["success"] and d["stage2"] is None
    assert any("stage 2 skipped" in n for n in d["notes"])
    s1 = d["stage1"]
    assert s1["ipopt_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and s1["iterations"] > 0
    assert set(s1["timings"]) >= {"build", "solve"}
    assert abs(s1["contact"]["s_m"] - 0.7167) < 1e-3
    assert s1["contact"]["cop_distance_m"] == pytest.approx(s1["contact"]["s_m"] - (0.3 + 2.5 / 6.0), abs=1e-12)
    assert abs(abs(s1["pose"]["q_deg"][1]) - 90.0) < 0.1
    assert s1["pose"]["q_rad"][4] == pytest.approx(math.radians(s1["pose"]["q_deg"][1]), abs=1e-12)
    assert max(s1["omega"]) <= 1e-6 and len(s1["omega_eq7"]) == 2
    g = s1["guidelines"]
    assert set(g) == {"normal_links", "normal_impact", "cop", "joint_at_cop", "omega_bound", "base_jump"}
    assert all(g[k]["met"] for k in ("normal_links", "normal_impact", "cop", "omega_bound", "base_jump"))
    assert g["joint_at_cop"]["met"] is False and g["joint_at_cop"]["kind"] == "design"
    assert len(s1["base_velocity_jump"]["linear_m_s"]) == 2 and len(s1["torque_impulses"]) == 3
    assert len(s1["starts"]) >= 1 and all(s["ipopt_status"] for s in s1["starts"])


def test_text_report(capsys):
    rc, out, err = run(capsys, PLAN, "--stage1-only")
    assert rc == 0 and err == ""
    assert "status: OK" in out and "Omega~ exact" in out and "eq. (7)" in out
    assert "joint_at_cop" in out and "design: the pose cannot change it" in out
    assert "q [20.000" in out or "q [19.999" in out          # the pose is reported in degrees


def test_full_plan_writes_files_and_plots(capsys, tmp_path):
    out_dir, plot_dir = tmp_path / "out", tmp_path / "plots"
    rc, out, err = run(capsys, PLAN, "--out", str(out_dir), "--plot", str(plot_dir))
    assert rc == 0, out + err
    d = json.loads((out_dir / "result.json").read_text())
    assert d["status"] == 0 and d["stage2"] is not None and d["stage2"]["status"] == 0
    s2 = d["stage2"]
    # At contact the robot's point moves at the approach speed along -normal, with no tangential part.
    nrm = np.array([-0.939693, -0.342020]) / np.hypot(-0.939693, -0.342020)
    assert np.allclose(s2["contact_velocity_rel"], -0.05 * nrm, atol=1e-6)
    assert np.allclose(s2["contact_point"], s2["target_point_T"], atol=1e-6)
    with open(out_dir / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][0] == "t_s" and len(rows) - 1 == len(s2["t"]) == 31     # 30 intervals
    assert float(rows[1][0]) == 0.0 and float(rows[-1][0]) == pytest.approx(s2["T"])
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
    assert v[0]["residual"] == pytest.approx(d["stage1"]["omega"], rel=1e-12)
    assert min(d["stage1"]["omega"]) > 0.3                # the least Omega~ a tip impact allows here
    assert d["stage2"] is None


def test_stage2_unavailable_is_a_note_not_a_crash(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "planner.approach", None)      # import raises ImportError
    rc, out, err = run(capsys, PLAN, "--no-verify", "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert any("stage 2 unavailable" in n for n in d["notes"]) and d["stage2"] is None
    assert d["verification"] is None                                 # --no-verify
    rc, out, err = run(capsys, PLAN)
    assert rc == 0, err
    assert "note: stage 2 unavailable" in out and "stage 2 (approach)" not in out


def test_missing_file_exits_2(capsys, tmp_path):
    rc, out, err = run(capsys, str(tmp_path / "nope.yaml"))
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "nope.yaml" in err


def test_stage2_infeasible_exits_3(capsys, monkeypatch):
    """A stage-2 infeasibility is reported with the approach's own explanation, exit 3."""
    import planner.approach as approach
    from scipy.optimize import OptimizeResult

    seen = []

    def fake(mb, problem, pose, **kw):
        seen.append(pose)
        return OptimizeResult(status=1, success=False, message="joint 2 rate limit: least violation 0.1 rad/s",
                              ipopt_status="Infeasible_Problem_Detected", iterations=7, timings={})

    monkeypatch.setattr(approach, "plan_approach", fake)
    rc, out, err = run(capsys, PLAN)
    assert rc == 3
    assert "stage 2 (approach): joint 2 rate limit: least violation 0.1 rad/s" in err
    # Stage 2 was handed the stage-1 pose: the CoP of link 2 (eq. 12) with the links normal.
    assert len(seen) == 1 and seen[0].success
    assert seen[0].s == pytest.approx(0.3 + 2.5 / (20 * 0.3), abs=1e-3)
    assert abs(abs(math.degrees(seen[0].q[4])) - 90.0) < 0.1
