"""``preimpact plan`` on a spatial robot, end to end (planner/spatial_plan.py).

One module-scoped plan of the shipped 7-DOF example (problems/spatial_iiwa_plan.yaml: stage 1,
the approach OCP, its re-simulation, the IC2 simulation check) serves every slow test; each
quantity is checked against something computed independently of the step that produced it:
the approach's terminal joints against stage 1's pose, the target point against stage 1's
contact point, the simulated applied impulse against the force pulse's integral, the
re-simulated final state's guidelines by the exact impulse model, and the JSON / CSV against
the arrays they were written from. The pinned pose and reactions are in
tests/reference/spatial_iiwa_pose.json (tests/test_spatial_pose.py); the plan's own
numbers (approach terminal state, IC2 Omega~, base jumps) in tests/reference/spatial_iiwa_plan.json
(regenerate: ``python3 tests/test_spatial_plan.py --regenerate``).

Bad input is a table of one-line errors (no solve).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from dynamics.errors import ConfigError
from planner.cli import main
from planner.vocabulary import Status

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "problems" / "spatial_iiwa_plan.yaml"
REFERENCE = ROOT / "tests" / "reference" / "spatial_iiwa_plan.json"
ROBOT = ROOT / "problems" / "spatial_iiwa_satellite.yaml"


def _base_text() -> str:
    """The example without its comments (the edits below match whole lines)."""
    lines = [line.split("#", 1)[0].rstrip() for line in EXAMPLE.read_text().splitlines()]
    return "\n".join(line for line in lines if line) + "\n"


def _write(tmp_path, text: str) -> Path:
    p = tmp_path / "p.yaml"
    p.write_text(text.replace("robot: spatial_iiwa_satellite.yaml", f"robot: {ROBOT}"))
    return p


def _edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# ---------------------------------------------------------------------- bad input (no solve)
ERRORS = [
    ("missing approach speed", lambda t: _edit(t, "  approach_speed_m_s: 0.05\n", ""),
     r"target\.approach_speed_m_s: expected the approach speed in m/s .* got nothing"),
    ("zero intervals", lambda t: _edit(t, "intervals: 50", "intervals: 0"), r"horizon\.intervals"),
    ("too many intervals", lambda t: _edit(t, "intervals: 50", "intervals: 401"), r"horizon\.intervals"),
    ("fractional intervals", lambda t: _edit(t, "intervals: 50", "intervals: 2.5"), r"horizon\.intervals"),
    ("too many stages", lambda t: _edit(t, "stages: 2\n", "stages: 9\n"), r"horizon\.stages"),
    ("negative final time", lambda t: _edit(t, "final_time_s: 4.0", "final_time_s: -1"), r"horizon\.final_time_s"),
    ("missing final time", lambda t: _edit(t, "  final_time_s: 4.0\n", ""), r"horizon\.final_time_s"),
    ("unknown ocp solver", lambda t: _edit(t, "ocp: ipopt", "ocp: snopt"), r"solver\.ocp.*ipopt.*fatrop"),
    ("old approach speed key", lambda t: _edit(t, "approach_speed_m_s: 0.05", "approach_speed: 0.05"),
     r"target\.approach_speed: .*renamed approach_speed_m_s"),
    ("base.time_s beside the horizon", lambda t: _edit(t, "  position: cm\n", "  position: cm\n  time_s: 1.0\n"),
     r"base\.time_s: .*horizon\.final_time_s"),
    ("approach section without a horizon", lambda t: _edit(t, "horizon:\n  final_time_s: 4.0\n  intervals: 50\n  stages: 2\n", ""),
     r"approach: expected a horizon section"),
    ("sphere target without a radius", lambda t: _edit(t, "shape: halfspace", "shape: sphere"), r"target\.radius_m"),
    ("unknown target shape", lambda t: _edit(t, "shape: halfspace", "shape: cone"), r"target\.shape"),
    ("negative clearance", lambda t: _edit(t, "clearance_m: 0.01", "clearance_m: -0.01"), r"collision\.clearance_m"),
    ("unknown collision key", lambda t: _edit(t, "clearance_m: 0.01", "clearance_m: 0.01\n  margin_m: 0.1"),
     r"collision\.margin_m"),
    ("bad pulse shape", lambda t: _edit(t, "duration_s: 0.005", "duration_s: 0.005\n  shape: triangle"),
     r"impact\.shape"),
    ("unknown approach key", lambda t: _edit(t, "pose_tolerance_deg: 0.01", "pose_tolerance_deg: 0.01\n  speed: 1"),
     r"approach\.speed"),
]


@pytest.mark.parametrize("label, edit, match", ERRORS, ids=[e[0] for e in ERRORS])
def test_bad_stage2_keys_are_one_line_errors(label, edit, match, tmp_path, capsys):
    from planner.spatial_problem import spatial_problem_from_file

    path = _write(tmp_path, edit(_base_text()))
    with pytest.raises(ConfigError, match=match):
        spatial_problem_from_file(path)
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and "Traceback" not in err


def test_stage2_needs_a_horizon(tmp_path, capsys):
    """Without a horizon section stage 1 alone is allowed; the full plan is refused in one line."""
    from planner.spatial_plan import require_stage2
    from planner.spatial_problem import spatial_problem_from_file

    text = _base_text()
    for sec in ("approach", "collision", "horizon"):
        start = text.index(f"\n{sec}:")
        end = text.index("\n", text.index("\n", start + 1) + 1)
        while text[end + 1:end + 3] == "  ":
            end = text.index("\n", end + 1)
        text = text[:start] + text[end:]
    text = text.replace("  ocp: ipopt\n", "")
    path = _write(tmp_path, text)
    problem = spatial_problem_from_file(path)
    assert problem.stage2 is None
    with pytest.raises(ConfigError, match=r"horizon: expected a horizon section with final_time_s"):
        require_stage2(problem)
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "horizon" in err


def test_example_reads_the_approach_keys():
    from planner.spatial_problem import spatial_problem_from_file

    p = spatial_problem_from_file(EXAMPLE)
    st = p.stage2
    assert st is not None and st.final_time == p.base.time and st.intervals == 50 and st.solver == "ipopt"
    assert st.approach_speed > 0 and st.collision is not None and st.collision.clearance > 0
    assert st.target_shape == "halfspace" and p.impact_shape in ("rect", "half_sine")


# ---------------------------------------------------------------------- one plan of the example
@pytest.fixture(scope="module")
def planned():
    import planner

    return planner.plan(str(EXAMPLE))


@pytest.mark.slow
def test_plan_keys_and_trajectory_columns_are_documented(planned, tmp_path):
    """The spatial plan (stage 1, approach, re-simulation, IC2 check) emits only keys of README
    "Outputs / plan" (what `preimpact plan --json` prints: the result's to_json); result.json is that
    document; trajectory.csv's columns are listed too."""
    from test_output_reference import _header, _robot, check_keys, flatten

    doc = json.loads(planned.to_json())
    _header(doc, "plan")
    assert doc["spatial"] is True and doc["stage2"] is not None and doc["verification"] is not None
    robot = _robot(EXAMPLE)
    check_keys("plan", flatten(doc), robot)
    planned.save(tmp_path)
    assert json.loads((tmp_path / "result.json").read_text()).keys() == doc.keys()
    check_keys("plan", (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(","), robot)


@pytest.mark.slow
def test_example_plans_and_is_verified(planned):
    from planner.spatial_plan import SpatialPlanResult

    res = planned
    assert isinstance(res, SpatialPlanResult)
    assert res.status is Status.SUCCESS and res.success, res.message
    assert Status(res.status).exit_code == 0
    assert set(res.timings) >= {"stage1_s", "stage2_s", "verification_s", "total_s"}
    ap = res.approach
    assert ap.status is Status.SUCCESS and not ap.misses
    # every hard guideline met at the re-simulated final state and in the simulated impact
    for name, g in res.final_check["guidelines"].items():
        assert g["met"] or not g["hard"], name
    chk = res.verification
    assert chk.status is Status.SUCCESS and chk.controller in ("ic2", "ic2-ls")
    assert set(chk.guidelines) == {"omega_bound", "base_jump", "base_rate_jump"}
    assert all(g["met"] for g in chk.guidelines.values()) and chk.torque["met"]


@pytest.mark.slow
def test_approach_meets_stage1(planned):
    """The approach ends at stage 1's joints and attitude, on stage 1's contact point, and the base
    position momentum puts there is stage 1's cm placement."""
    from planner.spatial_problem import spatial_problem_from_file

    res = planned
    problem = spatial_problem_from_file(EXAMPLE)
    ap, pose = res.approach, res.pose
    tol = problem.stage2.pose_tolerance
    qT = np.asarray(ap.q)[:, -1]
    assert np.max(np.abs(qT[7:] - np.asarray(pose.q)[7:])) <= tol + 1e-9
    att = 2 * math.acos(min(1.0, abs(float(np.dot(qT[3:7], np.asarray(pose.q)[3:7])))))
    assert att <= 2 * tol + 1e-9
    np.testing.assert_allclose(ap.target_point_m, pose.check["contact_point"], atol=1e-12)
    np.testing.assert_allclose(ap.contact_point_m, pose.check["contact_point"], atol=1e-6)
    assert np.linalg.norm(res.base_position_difference_m) < 1e-9   # both from the same momentum
    # the re-simulation (solve_ivp on the explicit dynamics) arrives within 1 mm
    assert ap.verification.contact_error_m <= 1e-3
    # the contact velocity is the approach speed along -normal
    rel = np.asarray(ap.contact_velocity_m_s)
    np.testing.assert_allclose(rel, -problem.stage2.approach_speed * np.asarray(problem.target.normal), atol=1e-6)


@pytest.mark.slow
def test_impact_check_is_the_planned_impulse(planned):
    """The simulated pulse applies stage 1's impulse along stage 1's direction, and its Omega~
    are the reaction impulses over the impact divided by that impulse."""
    chk = planned.verification
    m = chk.run.metrics
    P = np.asarray(m["applied_impulse_Ns"])
    np.testing.assert_allclose(P, chk.impulse_Ns * np.asarray(chk.direction), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(m["omega_tilde"], np.linalg.norm(m["reaction_impulse_Ns"], axis=1) / np.linalg.norm(P),
                               rtol=1e-12)
    # the struck state is the re-simulated final state
    np.testing.assert_allclose(chk.q, planned.approach.verification.qT, atol=0)


@pytest.mark.slow
def test_cli_exit_0_json_out_and_round_trip(planned, tmp_path, capsys):
    """The CLI on the example exits 0; result.json is the --json document; load() gives the arrays back."""
    from planner.spatial_plan import SpatialPlanResult

    out = tmp_path / "out"
    paths = planned.save(out)
    assert {p.name for p in paths} == {"result.json", "trajectory.csv"}
    back = SpatialPlanResult.load(out)
    doc = planned.to_dict()
    assert back.to_dict() == json.loads(json.dumps(doc))
    np.testing.assert_allclose(back.q, planned.pose.q, rtol=0, atol=0)
    np.testing.assert_allclose(back.q_final, planned.approach.verification.qT, rtol=0, atol=0)
    tr = back.trajectory
    np.testing.assert_allclose(tr.t, planned.approach.trajectory.t, rtol=1e-11)
    np.testing.assert_allclose(tr.q, planned.approach.trajectory.q, rtol=1e-11, atol=1e-13)
    assert (back.status, back.success) == (Status.SUCCESS, True)
    with pytest.raises(ConfigError, match="spatial preimpact plan result"):
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps({"kind": "analysis"}))
        SpatialPlanResult.load(bad)


@pytest.mark.slow
def test_plot_and_animation_files(planned, tmp_path):
    from PIL import Image

    from planner.spatial_plan_plots import animate_spatial_plan, plot_spatial_plan

    pngs = plot_spatial_plan(planned, tmp_path / "plots")
    assert {p.name for p in pngs} >= {"impact_pose.png", "trajectory.png", "torques.png", "attitude.png",
                                      "clearance.png"}
    assert all(p.stat().st_size > 5000 for p in pngs)
    gifs = animate_spatial_plan(planned, tmp_path / "anim", max_frames=12)
    names = {p.name for p in gifs}
    assert "approach.gif" in names and any(n.startswith("impact_ic2") for n in names)
    for p in gifs:
        if p.suffix == ".gif":
            assert p.stat().st_size > 5000
            assert Image.open(p).n_frames > 1


def _reference_doc(res) -> dict:
    ap, chk = res.approach, res.verification
    m = chk.run.metrics
    jn = res.robot.joint_names
    return {"command": "python3 tests/test_spatial_plan.py --regenerate", "problem": "problems/spatial_iiwa_plan.yaml",
            "stage1_q": dict(zip(res.robot.q_keys, map(float, res.pose.q))), "stage1_contact_s_m": float(res.pose.s),
            "stage1_impulse_direction": [float(x) for x in res.pose.direction],
            "stage1_omega_tilde": dict(zip(jn, map(float, res.pose.check["omega"]))),
            "stage1_base_velocity_jump_m_s": [float(x) for x in res.pose.check["dv_base_world"][0:3]],
            "stage1_base_angular_velocity_jump_rad_s": [float(x) for x in res.pose.check["dv_base_world"][3:6]],
            "approach_q_final": dict(zip(res.robot.q_keys, map(float, np.asarray(ap.q)[:, -1]))),
            "ic2_omega_tilde": dict(zip(jn, map(float, m["omega_tilde"]))),
            "ic2_base_velocity_jump_m_s": [float(x) for x in m["base_velocity_jump_m_s"]],
            "ic2_base_angular_velocity_jump_rad_s": [float(x) for x in m["base_angular_velocity_jump_rad_s"]]}


@pytest.mark.slow
def test_plan_matches_the_reference(planned):
    """The 7-DOF plan's pose, reactions, approach end and IC2 check equal the pinned values (1e-6)."""
    ref = json.loads(REFERENCE.read_text())
    got = _reference_doc(planned)
    for key in ("stage1_q", "stage1_omega_tilde", "approach_q_final", "ic2_omega_tilde"):
        np.testing.assert_allclose(list(got[key].values()), list(ref[key].values()), atol=1e-6, err_msg=key)
    for key in ("stage1_impulse_direction", "stage1_base_velocity_jump_m_s", "stage1_base_angular_velocity_jump_rad_s",
                "ic2_base_velocity_jump_m_s", "ic2_base_angular_velocity_jump_rad_s"):
        np.testing.assert_allclose(got[key], ref[key], atol=1e-6, err_msg=key)
    assert abs(got["stage1_contact_s_m"] - ref["stage1_contact_s_m"]) <= 1e-6


if __name__ == "__main__":  # python3 tests/test_spatial_plan.py --regenerate
    if sys.argv[1:] != ["--regenerate"]:
        raise SystemExit("usage: python3 tests/test_spatial_plan.py --regenerate")
    import planner

    r = planner.plan(str(EXAMPLE))
    if r.status is not Status.SUCCESS:
        raise SystemExit(f"the example did not plan: {r.message}")
    REFERENCE.write_text(json.dumps(_reference_doc(r), indent=2) + "\n")
    print(f"wrote {REFERENCE}")
