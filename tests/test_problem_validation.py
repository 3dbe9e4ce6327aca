"""Problem-file validation: every section's rules, as an error table, in the API and through the CLI."""

import copy
import math

import pytest
import yaml

from dynamics.errors import ConfigError
from planner.cli import main
from planner.problem import problem_from_file

from conftest import PROBLEMS

ROBOT = str(PROBLEMS / "table1_planar.yaml")


def base_problem() -> dict:
    return {
        "robot": ROBOT,
        "state": {"base_position_m": [0.0, 0.0], "base_angle_deg": 10.0, "q_deg": [30.0, 60.0],
                  "base_velocity_m_s": [0.01, 0.0], "base_rate_deg_s": 1.0, "dq_deg_s": [2.0, -3.0]},
        "target": {"point_m": [1.2, 1.5], "normal": [-3.0, -4.0], "approach_speed_m_s": 0.05},
        "contact": {"segment_m": [0.1, 1.0]},
        "impact": {"force_N": 100.0, "duration_s": 0.01},
        "guidelines": {"normal_links": {"tolerance_deg": 0.5, "hard": True},
                       "normal_impact": {"tolerance_deg": 1.0, "hard": False, "weight": 10.0},
                       "cop": {"tolerance_m": 1e-3},
                       "omega_bound": {"bound": [0.1, 0.2]},
                       "base_jump": {"bound_m_s": 0.01}},
        "impact_mode": {"mode": "ic2", "torque_limit_Nm": 40.0},
        "limits": {"joint_limits_deg": [[-170, 170], [-150, 150]], "rate_limits_deg": [20, 25],
                   "torque_limits_Nm": [30, 35], "wheel_torque_limit_Nm": 45},
        "base": {"actuation": "reaction_wheel", "position": {"box": [[-0.1, 0.1], [-0.2, 0.2]]}},
        "horizon": {"t_min_s": 4.0, "t_max_s": 12.0, "intervals": 25},
        "objective": {"omega_weights": [1.0, 2.0], "base_jump_weight": 0.5, "effort_weight": 1e-2},
        "solver": {"max_iter": 100, "base_starts_deg": [0, 30]},
    }


def write(tmp_path, data, name="p.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_valid_file_reads_with_units_converted(tmp_path):
    pb = problem_from_file(write(tmp_path, base_problem()))
    assert pb.state.q == pytest.approx((0.0, 0.0, math.radians(10), math.radians(30), math.radians(60)), rel=1e-14, abs=1e-15)
    assert pb.state.v == pytest.approx((0.01, 0.0, math.radians(1), math.radians(2), math.radians(-3)), rel=1e-14, abs=1e-15)
    assert pb.target.normal == pytest.approx((-0.6, -0.8), rel=1e-14, abs=1e-15)           # normalised
    assert pb.impact.impulse == pytest.approx(1.0, rel=1e-14, abs=1e-15)                   # force x duration
    assert pb.impulse_vector == pytest.approx((-0.6, -0.8), rel=1e-14, abs=1e-15)
    g = pb.guidelines
    assert g["normal_links"].tolerance == pytest.approx(math.sin(math.radians(0.5)), rel=1e-14, abs=1e-15)  # cosine residual
    assert g["normal_links"].hard and not g["normal_impact"].hard and g["normal_impact"].weight == 10.0
    assert g["omega_bound"].bound == (0.1, 0.2) and g["base_jump"].bound == (0.01,)
    assert pb.impact_mode.is_ic2 and pb.impact_mode.joint_modes(2) == ("actuated", "actuated")
    assert pb.impact.shape == "half_sine"                                                  # the default pulse
    assert pb.ic2_impulse_limit == pytest.approx(0.4 / (math.pi / 2), rel=1e-14, abs=1e-15)  # peak 40 N m, 0.01 s
    # limits: is applied to the problem's robot, the one source every stage reads
    assert tuple(l.q_max for l in pb.robot.links) == pytest.approx((math.radians(170), math.radians(150)), rel=1e-14, abs=1e-15)
    assert tuple(l.rate_limit for l in pb.robot.links) == pytest.approx((math.radians(20), math.radians(25)), rel=1e-14, abs=1e-15)
    assert pb.robot.torque_limits == (45, 30, 35)                                          # wheel, joint1, joint2
    assert {a.name: a.limit for a in pb.robot.actuators} == {"wheel": 45, "joint1": 30, "joint2": 35}
    assert pb.base.position == "box" and pb.base.box == ((-0.1, 0.1), (-0.2, 0.2))
    assert (pb.horizon.t_min, pb.horizon.t_max, pb.horizon.intervals, pb.horizon.fixed) == (4.0, 12.0, 25, False)
    assert pb.objective.omega_weights == (1.0, 2.0) and pb.objective.effort == 1e-2
    assert pb.solver.max_iter == 100 and pb.solver.base_starts_deg == (0.0, 30.0)


def test_defaults_and_overrides(tmp_path):
    d = base_problem()
    for k in ("limits", "base", "objective", "solver", "impact_mode"):
        del d[k]
    d["contact"] = {"segment_m": "tip"}
    d["impact"] = {"impulse_Ns": 2.0}
    d["horizon"] = {"final_time_s": 8.0}
    pb = problem_from_file(write(tmp_path, d))
    assert (pb.contact.s_min, pb.contact.s_max, pb.contact.tip_only) == (1.0, 1.0, True)
    assert math.isnan(pb.impact.duration) and pb.impact.impulse == 2.0
    assert pb.horizon.fixed and pb.horizon.t_max == 8.0
    assert pb.robot.torque_limits[1:] == (50.0, 50.0)     # from the robot file
    assert pb.impact_mode.joint_modes(2) == ("free", "free")
    assert pb.base.position == "fixed"
    d["base"] = {"actuation": "free"}
    assert problem_from_file(write(tmp_path, d)).robot.actuated == (3, 4)


def _set(d, path, value):
    keys = path.split(".")
    for k in keys[:-1]:
        d = d[k]
    if value is DELETE:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value


DELETE = object()

ERRORS = [
    ("target", DELETE, r"target: expected a target section .*got nothing"),
    ("impact", DELETE, r"impact: expected an impact section .*got nothing"),
    ("state", DELETE, r"p.yaml: state: expected a state section \(at least q_deg\), got nothing"),
    ("bogus", {"a": 1}, r"bogus: expected a known section"),
    ("state.q_deg", [30.0], r"state.q_deg: expected a list of 2 finite numbers in deg"),
    ("state.q_deg", [30.0, 175.0], r"state.q_deg\[1\]: expected an angle within joint joint2's limits"),
    ("state.spin", 1.0, r"state.spin: expected one of the known keys"),
    ("target.normal", [0.0, 0.0], r"target.normal: expected a non-zero direction vector"),
    ("target.point_m", [1.0], r"target.point_m: expected a list of 2 finite numbers in m"),
    ("target.approach_speed_m_s", -0.1, r"target.approach_speed_m_s: expected a number in \[1e-09, 100\] m/s, got -0.1"),
    ("target.approach_speed_m_s", DELETE, r"target.approach_speed_m_s: expected this required key"),
    ("contact.segment_m", [0.5, 2.0], r"contact.segment_m: expected \[s_min, s_max\] in m with 0 <= s_min <= s_max"),
    ("contact.segment_m", [0.8, 0.2], r"contact.segment_m: expected \[s_min, s_max\]"),
    ("contact.segment_m", "middle", r'contact.segment_m: expected "tip" or \[s_min, s_max\] in m'),
    ("impact.impulse_Ns", 1.0, r"impact.force_N: expected either impulse_Ns or force_N"),
    ("impact.duration_s", DELETE, r"impact.duration_s: expected duration_s \(s\) together with force_N"),
    ("impact.force_N", "lots", r"impact.force_N: expected a number in \[1e-09, 1e\+07\] N, got 'lots'"),
    ("impact.force_N", 0.0, r"impact.force_N: expected a number in \[1e-09, 1e\+07\] N, got 0.0"),
    ("guidelines.normal_links.tolerance_deg", 95.0, r"normal_links.tolerance_deg: expected a tolerance below 90"),
    ("guidelines.normal_links.hard", "yes", r"normal_links.hard: expected true or false"),
    ("guidelines.cop.tolerance_m", -1.0, r"guidelines.cop.tolerance_m: expected a number in \[0, 100\] m, got -1.0"),
    ("guidelines.omega_bound.bound", DELETE, r"omega_bound.bound: expected this required key"),
    ("guidelines.omega_bound.bound", [0.1, -0.1], r"guidelines.omega_bound.bound\[1\]: expected a number in \[0, 1e\+06\], got -0.1"),
    ("guidelines.omega_bound.bound", [0.1], r"omega_bound.bound: expected a list of 2 finite numbers"),
    ("guidelines.base_jump.bound_m_s", -1.0, r"guidelines.base_jump.bound_m_s: expected a number in \[0, 100\] m/s"),
    ("guidelines.straight_links", {"hard": True}, r"guidelines.straight_links: expected one of the known keys"),
    ("guidelines.cop.weight", 0.0, r"guidelines.cop.weight: expected a number in \[1e-09, 1e\+12\], got 0.0"),
    ("impact_mode.mode", "brake", r"impact_mode.mode: expected one of free, locked, ic2"),
    ("impact_mode.mode", ["free"], r"impact_mode.mode: expected a list of 2 joint modes"),
    ("impact_mode.mode", "free", r"impact_mode.torque_limit_Nm: expected no torque_limit_Nm unless mode is ic2"),
    ("impact_mode.torque_limit_Nm", -5.0, r"impact_mode.torque_limit_Nm: expected a number in \[1e-09, 1e\+06\] N m"),
    ("limits.joint_limits_deg", [[-10, 10]], r"limits.joint_limits_deg: expected a list of 2 \[min, max\] pairs"),
    ("limits.joint_limits_deg", [[-10, 10], [20, 10]],
     r"joint_limits_deg\[1\]: expected \[min, max\] in deg with min < max"),
    ("limits.rate_limits_deg", [10, 0], r"limits.rate_limits_deg\[1\]: expected a number in \[1e-09, 3600\] deg/s, got 0"),
    ("limits.torque_limits_Nm", [10], r"limits.torque_limits_Nm: expected a list of 2 finite numbers in N m"),
    ("base.actuation", "jets", r"base.actuation: expected one of free, reaction_wheel, thrusters"),
    ("base.position", "anywhere", r"base.position: expected one of fixed, cm, free"),
    ("base.position", {"box": [[0, 1]]}, r"base.position.box: expected \[\[x_lo, x_hi\], \[y_lo, y_hi\]\] in m"),
    ("base.position", {"box": [[0, 1], [1, 0]]}, r"box\[1\]: expected \[lo, hi\] in m with lo <= hi"),
    ("horizon.final_time_s", 5.0, r"horizon.final_time_s: expected either final_time_s \(fixed\) or t_min_s and t_max_s"),
    ("horizon.t_max_s", 2.0, r"horizon.t_max_s: expected t_max_s >= t_min_s = 4 s"),
    ("horizon.t_min_s", DELETE, r"horizon.final_time_s: expected final_time_s, or both t_min_s and t_max_s"),
    ("horizon.intervals", 1, r"horizon.intervals: expected an integer >= 2"),
    ("objective.omega_weights", [1.0], r"objective.omega_weights: expected a list of 2 finite numbers"),
    ("objective.omega_weights", [1.0, -1.0], r"objective.omega_weights\[1\]: expected a number in \[0, 1e\+12\], got -1.0"),
    ("objective.effort_weight", -1.0, r"objective.effort_weight: expected a number in \[0, 1e\+12\], got -1.0"),
    ("solver.max_iter", 0, r"solver.max_iter: expected an integer >= 1"),
    ("solver.base_starts_deg", [], r"solver.base_starts_deg: expected a non-empty list"),
    ("solver.linear_solver", "ma57", r"solver.linear_solver: expected one of the known keys"),
    ("solver.tol", 0.0, r"solver.tol: expected a number in \[1e-16, 1\], got 0.0"),
    ("solver.stage2_max_iter", 0, r"solver.stage2_max_iter: expected an integer >= 1"),
    ("solver.compile", "yes", r"solver.compile: expected true or false, got 'yes'"),
    ("state", [1, 2], r"state: expected a mapping"),
    ("state.dq_deg_s", [1.0], r"state.dq_deg_s: expected a list of 2 finite numbers in deg/s"),
    ("target.velocity_m_s", [0.1], r"target.velocity_m_s: expected a list of 2 finite numbers in m/s"),
    ("target.normal", [1.0, 0.0, 0.0], r"target.normal: expected a list of 2 finite numbers"),
    ("contact.segment_m", [-0.1, 0.5], r"contact.segment_m: expected \[s_min, s_max\] in m with 0 <= s_min"),
    ("impact.duration_s", -0.01, r"impact.duration_s: expected a number in \[1e-06, 10000\] s, got -0.01"),
    ("impact.force_N", DELETE, r"impact.impulse_Ns: expected impulse_Ns \(N s\), or force_N \(N\) with duration_s"),
    ("impact.shape", "square", r"impact.shape: expected one of rect, half_sine, got 'square'"),
    ("impact.point", "cop", r"impact.point: expected no point key in this command's impact section"),
    ("guidelines.normal_impact.tolerance_deg", -1.0, r"guidelines.normal_impact.tolerance_deg: expected a number in \[0, 360\] deg"),
    ("guidelines.joint_at_cop", {"tolerance_m": -1e-3}, r"guidelines.joint_at_cop.tolerance_m: expected a number in \[0, 100\] m"),
    ("guidelines.omega_bound.bound", -0.1, r"guidelines.omega_bound.bound: expected a number in \[0, 1e\+06\], got -0.1"),
    ("guidelines.base_jump.bound_m_s", DELETE, r"base_jump.bound_m_s: expected this required key"),
    ("guidelines.base_rate_jump", {"bound_deg_s": -1.0}, r"guidelines.base_rate_jump.bound_deg_s: expected a number in \[0, 3600\] deg/s"),
    ("impact_mode.mode", ["free", "brake"], r"impact_mode.mode\[1\]: expected one of free, locked, got 'brake'"),
    ("limits.torque_limits_Nm", [10, 0], r"limits.torque_limits_Nm\[1\]: expected a number in \[1e-09, 1e\+06\] N m, got 0"),
    ("limits.wheel_torque_limit_Nm", 0, r"limits.wheel_torque_limit_Nm: expected a number in \[1e-09, 1e\+06\] N m, got 0"),
    ("base.position", {"box": [[0, 1], [0, 1]], "grid": 1}, r"base.position.grid: expected one of the known keys"),
    ("horizon.intervals", 201, r"horizon.intervals: expected an integer <= 200"),
    ("solver.max_iter", 5001, r"solver.max_iter: expected an integer <= 5000, got 5001"),
    ("solver.stage2_max_iter", 10**6, r"solver.stage2_max_iter: expected an integer <= 5000, got 1000000"),
    ("solver.base_starts_deg", list(range(25)), r"solver.base_starts_deg: expected at most 24 base attitude "
                                                r"offsets in deg .*, got '25 offsets'"),
    ("solver.base_starts_deg", [0, 400], r"solver.base_starts_deg\[1\]: expected .*-360, 360.*, got 400"),
    ("horizon.t_min_s", -1.0, r"horizon.t_min_s: expected a number in \[1e-09, 1e\+06\] s, got -1.0"),
    ("objective.time_weight", -1.0, r"objective.time_weight: expected a number in \[0, 1e\+12\], got -1.0"),
    # physically sane ranges (dynamics.schema.RANGES), with the full key path and the range in the message
    ("target.point_m", [1.0e308, 0.0], r"target.point_m\[0\]: expected a number in \[-10000, 10000\] m, got 1e\+308"),
    ("target.approach_speed_m_s", 1e300, r"target.approach_speed_m_s: expected a number in \[1e-09, 100\] m/s, got 1e\+300"),
    ("state.base_angle_deg", 1e308, r"state.base_angle_deg: expected a number in \[-360, 360\] deg"),
    ("state.dq_deg_s", [1.0, 1e9], r"state.dq_deg_s\[1\]: expected a number in \[-3600, 3600\] deg/s"),
    ("state.base_velocity_m_s", [0.0, 1e5], r"state.base_velocity_m_s\[1\]: expected a number in \[-100, 100\] m/s"),
    ("impact", {"impulse_Ns": 1e300}, r"impact.impulse_Ns: expected a number in \[1e-09, 1e\+06\] N s, got 1e\+300"),
    ("impact.duration_s", 1e-300, r"impact.duration_s: expected a number in \[1e-06, 10000\] s, got 1e-300"),
    ("limits.joint_limits_deg", [[-1000, 1000], [-150, 150]],
     r"limits.joint_limits_deg\[0\]\[0\]: expected a number in \[-360, 360\] deg, got -1000"),
    ("limits.torque_limits_Nm", [10, 1e300], r"limits.torque_limits_Nm\[1\]: expected a number in \[1e-09, 1e\+06\] N m"),
    ("horizon.t_max_s", 1e300, r"horizon.t_max_s: expected a number in \[1e-09, 1e\+06\] s, got 1e\+300"),
    ("horizon.intervals", -5, r"horizon.intervals: expected an integer >= 2, got -5"),
    ("horizon.intervals", 25.0, r"horizon.intervals: expected an integer .*\(written without a decimal point\)"),
    ("solver.tol", 5.0, r"solver.tol: expected a number in \[1e-16, 1\], got 5.0"),
    ("objective.effort_weight", 1e300, r"objective.effort_weight: expected a number in \[0, 1e\+12\], got 1e\+300"),
    ("base.position", {"box": [[-1e300, 0.1], [-0.2, 0.2]]}, r"base.position.box\[0\]\[0\]: expected a number in "
                                                           r"\[-10000, 10000\] m"),
    ("guidelines.cop.tolerance_m", "1:30", r"guidelines.cop.tolerance_m: expected a number in \[0, 100\] m, got '1:30' "
                                         r"\(a string: YAML 1.2 has no base-60 numbers\)"),
    # keys that do not apply to the chosen option
    ("base.actuation", "free", r"limits.wheel_torque_limit_Nm: expected no wheel_torque_limit_Nm key unless the base has a "
                               r"reaction wheel \(its actuation is free\), got 45"),
]


@pytest.mark.parametrize("path,value,match", ERRORS, ids=[f"{p}={v!r}"[:60] for p, v, _ in ERRORS])
def test_bad_problem_is_rejected(tmp_path, path, value, match):
    d = copy.deepcopy(base_problem())
    _set(d, path, value)
    f = write(tmp_path, d)
    with pytest.raises(ConfigError, match=match) as exc:
        problem_from_file(f)
    assert str(f) in str(exc.value)                # the message names the file


#: Keys of earlier versions: refused with a message naming the key that replaced them.
RENAMED = [
    ("initial", "state", r"p.yaml: initial: this key was renamed: use state"),
    ("state.base_position", "base_position_m", r"state.base_position: this key was renamed: use state.base_position_m"),
    ("state.base_velocity", "base_velocity_m_s", r"state.base_velocity: this key was renamed: use state.base_velocity_m_s"),
    ("state.base_rate_deg", "base_rate_deg_s", r"state.base_rate_deg: this key was renamed: use state.base_rate_deg_s"),
    ("state.rates_deg", "dq_deg_s", r"state.rates_deg: this key was renamed: use state.dq_deg_s"),
    ("impact.force", "force_N", r"impact.force: this key was renamed: use impact.force_N"),
    ("impact.duration", "duration_s", r"impact.duration: this key was renamed: use impact.duration_s"),
    ("impact.impulse", None, r"impact.impulse: this key was renamed: use impact.impulse_Ns"),
    # the plan sections took the spatial plan's keys (units in the key)
    ("target.point", "point_m", r"target.point: this key was renamed: use target.point_m"),
    ("target.velocity", "velocity_m_s", r"target.velocity: this key was renamed: use target.velocity_m_s"),
    ("target.approach_speed", "approach_speed_m_s",
     r"target.approach_speed: this key was renamed: use target.approach_speed_m_s"),
    ("contact.segment", "segment_m", r"contact.segment: this key was renamed: use contact.segment_m"),
    ("horizon.t_min", "t_min_s", r"horizon.t_min: this key was renamed: use horizon.t_min_s"),
    ("horizon.time", "final_time_s", r"horizon.time: this key was renamed: use horizon.final_time_s"),
    ("objective.effort", "effort_weight", r"objective.effort: this key was renamed: use objective.effort_weight"),
    ("impact_mode.torque_limit", "torque_limit_Nm",
     r"impact_mode.torque_limit: this key was renamed: use impact_mode.torque_limit_Nm"),
    ("limits.torque_limits", "torque_limits_Nm", r"limits.torque_limits: this key was renamed: use limits.torque_limits_Nm"),
    ("limits.wheel_torque_limit", "wheel_torque_limit_Nm",
     r"limits.wheel_torque_limit: this key was renamed: use limits.wheel_torque_limit_Nm"),
    ("guidelines.cop.tolerance", "tolerance_m",
     r"guidelines.cop.tolerance: this key was renamed: use guidelines.cop.tolerance_m"),
    ("guidelines.base_jump.bound", "bound_m_s",
     r"guidelines.base_jump.bound: this key was renamed: use guidelines.base_jump.bound_m_s"),
    ("guidelines.base_rate_jump.bound", "bound_deg_s",
     r"guidelines.base_rate_jump.bound: this key was renamed: use guidelines.base_rate_jump.bound_deg_s"),
]


@pytest.mark.parametrize("old,new,match", RENAMED, ids=[r[0] for r in RENAMED])
def test_old_keys_name_their_replacement(tmp_path, old, new, match):
    d = copy.deepcopy(base_problem())
    if old == "initial":
        d["initial"] = d.pop("state")
    elif new is None:
        d["impact"] = {"impulse": 1.0, "duration_s": 0.01}
    else:
        *path, key = old.split(".")
        sec = d
        for k in path:
            sec = sec.setdefault(k, {})
        sec[key] = sec.pop(new) if new in sec else 1.0
    with pytest.raises(ConfigError, match=match):
        problem_from_file(write(tmp_path, d))


def test_guideline_switches(tmp_path):
    d = base_problem()
    d["guidelines"] = {"normal_links": True, "cop": False, "normal_impact": {"hard": False}}
    g = problem_from_file(write(tmp_path, d)).guidelines
    assert set(g) == {"normal_links", "normal_impact"}
    assert g["normal_links"].hard and g["normal_links"].tolerance == pytest.approx(math.sin(math.radians(0.01)))
    assert not g["normal_impact"].hard


def test_ic2_torque_limit_needs_duration(tmp_path):
    d = base_problem()
    d["impact"] = {"impulse_Ns": 1.0}
    with pytest.raises(ConfigError, match=r"impact.duration_s: expected the impact duration_s in s"):
        problem_from_file(write(tmp_path, d))


@pytest.mark.parametrize("path,value,match", [ERRORS[i] for i in (0, 6, 10, 26, 36)])
def test_bad_problem_exits_2_with_one_line(tmp_path, capsys, path, value, match):
    d = copy.deepcopy(base_problem())
    _set(d, path, value)
    f = write(tmp_path, d)
    rc = main(["plan", str(f), "--stage1-only"])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert str(f) in err
    import re
    assert re.search(match, err)


def test_inline_robot_section(tmp_path):
    """The robot may be given inline instead of as a path."""
    d = base_problem()
    d["robot"] = yaml.safe_load((PROBLEMS / "table1_planar.yaml").read_text())["robot"]
    pb = problem_from_file(write(tmp_path, d))
    assert pb.robot.n == 2 and pb.robot.links[1].l_cop == pytest.approx(0.3 + 2.5 / 6.0)
    d["robot"]["links"][0]["mass"] = -1
    with pytest.raises(ConfigError, match=r"robot.links\[0\].mass: expected a number in \[0.001, 1e\+07\] kg, got -1"):
        problem_from_file(write(tmp_path, d))
