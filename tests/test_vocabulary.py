"""The shared vocabulary: names on the model, the time-series type, the model store, the
shared state/impact YAML blocks and the JSON header.

The oracles are independent: the actuator indices are checked against the input matrix
of the dynamics (which coordinates a unit torque moves), the base attitude of a
``state:`` block against Pinocchio's rpy and quaternion conversions, and the CSV round
trip against the arrays written.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from dynamics import Multibody, planar_chain
from dynamics.errors import ConfigError
from dynamics.schema import Node
from dynamics.store import ModelStore
from planner.blocks import read_impact, read_state
from planner.series import TimeSeries
from planner.vocabulary import SCHEMA_VERSION, Kind, Phase, Status, header

from spatial_cases import random_robot


def _thruster_robot():
    r = planar_chain([2.0, 1.5], [0.1, 0.08], [0.5, 0.4], [1.0, 0.9])
    return dataclasses.replace(r, base=dataclasses.replace(r.base, actuation="thrusters", thrust_limit=7.0))


# ---------------------------------------------------------------- names on the model
def test_planar_names_keys_and_actuators(table1):
    r = table1
    assert r.q_names == ("base_x", "base_y", "base_theta", "joint1", "joint2")
    assert r.q_keys == ("base_x_m", "base_y_m", "base_theta_rad", "joint1_rad", "joint2_rad")
    assert r.v_keys == ("base_x_m_s", "base_y_m_s", "base_theta_rad_s", "joint1_rad_s", "joint2_rad_s")
    assert r.actuator_names == ("wheel", "joint1", "joint2")
    assert r.torque_limits == (r.base.wheel_torque_limit, r.links[0].torque_limit, r.links[1].torque_limit)
    assert [a.key for a in r.actuators] == ["wheel_Nm", "joint1_Nm", "joint2_Nm"]


@pytest.mark.parametrize("make", [lambda t: t, lambda t: _thruster_robot(),
                                  lambda t: dataclasses.replace(t, base=dataclasses.replace(t.base, actuation="free"))])
def test_actuator_index_is_the_coordinate_a_unit_effort_drives(table1, make):
    """tau enters the dynamics as B tau with B selecting the actuated coordinates: a unit effort
    on actuator a changes M dv only in row a.index (independent of the naming code)."""
    robot = make(table1)
    mb = Multibody(robot)
    q = np.array([0.1, -0.2, 0.3, 0.4, -0.5])
    v = np.zeros(robot.nv)
    M = np.array(mb.M(q))
    w0 = np.zeros((3, robot.n + 1))
    base = np.array(mb.fd(q, v, np.zeros(len(robot.actuators)), w0)).ravel()
    for k, act in enumerate(robot.actuators):
        tau = np.zeros(len(robot.actuators))
        tau[k] = 1.0
        generalized = M @ (np.array(mb.fd(q, v, tau, w0)).ravel() - base)
        expected = np.zeros(robot.nv)
        expected[act.index] = 1.0
        np.testing.assert_allclose(generalized, expected, atol=1e-10)
    assert len(set(robot.actuator_names)) == len(robot.actuators)


def test_thruster_base_actuators_carry_force_units_and_the_thrust_limit():
    r = _thruster_robot()
    assert r.actuator_names == ("thrust_x", "thrust_y", "thrust_torque", "joint1", "joint2")
    assert [a.unit for a in r.actuators] == ["N", "N", "Nm", "Nm", "Nm"]
    assert r.torque_limits[:2] == (7.0, 7.0)


def test_spatial_names_keys_and_actuators():
    rng = np.random.default_rng(4)
    r = random_robot(rng, n=3, actuation="reaction_wheels")
    assert r.q_names[:7] == ("base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw")
    assert r.q_keys[3:7] == ("base_qx", "base_qy", "base_qz", "base_qw")    # a quaternion has no unit
    assert r.v_keys[:6] == ("base_vx_m_s", "base_vy_m_s", "base_vz_m_s", "base_wx_rad_s", "base_wy_rad_s",
                            "base_wz_rad_s")
    assert r.q_names[7:] == r.v_names[6:] == r.joint_names == tuple(link.joint for link in r.links)
    assert r.actuator_names[:3] == ("wheel_x", "wheel_y", "wheel_z")
    assert r.actuated == (3, 4, 5, 6, 7, 8)
    assert r.joint_index(r.joint_names[2]) == 2
    with pytest.raises(ValueError, match="has no joint 'nope'"):
        r.joint_index("nope")


# ---------------------------------------------------------------- time series
def test_time_series_csv_round_trip_planar_and_spatial(tmp_path, table1):
    rng = np.random.default_rng(1)
    for robot in (table1, random_robot(rng, n=2, actuation="thrusters")):
        N = 7
        ts = TimeSeries.of(robot, np.linspace(0, 1, N), rng.normal(size=(N, robot.nq)), rng.normal(size=(N, robot.nv)),
                           tau=rng.normal(size=(N, len(robot.actuators))),
                           reactions=rng.normal(size=(N, robot.n, 3 if robot.kind == "spatial" else 2)),
                           phase=[Phase.APPROACH] * 3 + [Phase.IMPACT] * 2 + [Phase.POST_IMPACT] * 2)
        path = ts.to_csv(tmp_path / f"{robot.kind}.csv", fmt="%.17g")
        back = TimeSeries.from_csv(path, robot)
        for name in ("t", "q", "v", "tau", "reactions"):
            np.testing.assert_array_equal(getattr(back, name), getattr(ts, name))
        assert back.phase == ts.phase
        header_row = path.read_text().splitlines()[0].split(",")
        assert header_row[0] == "t_s" and f"q_{robot.q_keys[-1]}" in header_row
        assert f"tau_{robot.actuators[0].key}" in header_row and f"reaction_{robot.joint_names[0]}_x_N" in header_row


def test_time_series_refuses_arrays_that_do_not_match_the_labels(table1, tmp_path):
    with pytest.raises(ValueError, match=r"TimeSeries.q: expected shape \(3, 5\)"):
        TimeSeries.of(table1, np.zeros(3), np.zeros((3, 4)), np.zeros((3, 5)))
    path = TimeSeries.of(table1, np.zeros(2), np.zeros((2, 5)), np.zeros((2, 5))).to_csv(tmp_path / "two.csv")
    three = planar_chain([1, 1, 1], [0.1] * 3, [0.5] * 3, [1.0] * 3)
    with pytest.raises(ValueError, match="expected column 'q_joint3_rad'"):
        TimeSeries.from_csv(path, three)


# ---------------------------------------------------------------- model store
def test_model_store_builds_once_per_key_and_clears_by_kind():
    store = ModelStore()
    calls = []

    def build(x):
        calls.append(x)
        return object()

    a = store.get("fn", ("k", 1), lambda: build(1))
    assert store.get("fn", ("k", 1), lambda: build(2)) is a and calls == [1]
    b = store.get("other", ("k", 1), lambda: build(3))
    assert b is not a and store.has("other", ("k", 1))
    info = store.info()
    assert info["fn"]["entries"] == 1 and info["fn"]["hits"] == 1 and info["other"]["entries"] == 1
    assert store.clear("fn") == 1 and not store.has("fn", ("k", 1)) and store.has("other", ("k", 1))
    assert store.clear() == 1 and len(store) == 0


# ---------------------------------------------------------------- state block
def test_planar_state_block_in_si_and_model_order(table1):
    node = Node({"base_position_m": [0.5, -0.25], "base_angle_deg": 30, "q_deg": [10, -20],
                 "base_velocity_m_s": [0.1, 0.2], "base_rate_deg_s": 90, "dq_deg_s": [1, 2]}, "f.yaml", "state")
    st = read_state(node, table1)
    node.done()
    np.testing.assert_allclose(st.q, [0.5, -0.25, math.pi / 6, math.radians(10), math.radians(-20)])
    np.testing.assert_allclose(st.v, [0.1, 0.2, math.pi / 2, math.radians(1), math.radians(2)])


def test_spatial_state_block_attitude_and_world_velocities_against_pinocchio():
    robot = random_robot(np.random.default_rng(2), n=2, actuation="free")
    rpy = [20.0, -35.0, 110.0]
    node = Node({"base_position_m": [1, 2, 3], "base_rpy_deg": rpy, "q_deg": [5, 6],
                 "base_velocity_m_s": [0.1, -0.2, 0.3], "base_angular_velocity_deg_s": [10, 20, -30]}, "f.yaml", "state")
    st = read_state(node, robot)
    R = pin.rpy.rpyToMatrix(*np.radians(rpy))
    quat = pin.Quaternion(np.array(st.q[3:7]).reshape(4, 1))     # Pinocchio's (x, y, z, w) order
    np.testing.assert_allclose(quat.toRotationMatrix(), R, atol=1e-12)
    np.testing.assert_allclose(R @ np.array(st.v[:3]), [0.1, -0.2, 0.3], atol=1e-12)
    np.testing.assert_allclose(R @ np.array(st.v[3:6]), np.radians([10, 20, -30]), atol=1e-12)


STATE_ERRORS = [
    ({"q_deg": [0, 0], "base_position": [0, 0]}, r"state\.base_position: this key was renamed: use state\.base_position_m"),
    ({"q_deg": [0, 0], "rates_deg": [0, 0]}, r"state\.rates_deg: this key was renamed: use state\.dq_deg_s"),
    ({"q_deg": [0, 0], "x_b": 0}, r"state\.x_b: this key was renamed: use state\.base_position_m"),
    ({"q_deg": [0, 0], "base_rpy_deg": [0, 0, 0]}, r"state\.base_rpy_deg: expected no base_rpy_deg key for a planar"),
    ({"q_deg": [0]}, r"state\.q_deg"),
    ({"q_deg": [0, 500]}, r"state\.q_deg"),
    ({}, r"state\.q_deg: expected this required key"),
]


@pytest.mark.parametrize("data, match", STATE_ERRORS)
def test_state_block_errors_name_the_key(table1, data, match):
    with pytest.raises(ConfigError, match=match):
        read_state(Node(data, "f.yaml", "state"), table1)


def test_spatial_state_quaternion_must_be_unit():
    robot = random_robot(np.random.default_rng(3), n=1, actuation="free")
    with pytest.raises(ConfigError, match=r"state\.base_quaternion_xyzw: expected a unit quaternion"):
        read_state(Node({"q_deg": [0], "base_quaternion_xyzw": [0, 0, 0, 0.5]}, "f.yaml", "state"), robot)


# ---------------------------------------------------------------- impact block
def test_impact_block_force_times_duration_and_named_link(table1):
    node = Node({"link": "link2", "point": 0.7, "angle_deg": 90, "force_N": 100, "duration_s": 0.1}, "f.yaml", "impact")
    imp = read_impact(node, table1, require=("impulse_Ns",))
    node.done()
    assert imp.link == 1 and imp.point.kind == "along" and imp.point.value == (0.7,)
    assert imp.impulse == pytest.approx(10.0) and imp.angle == pytest.approx(math.pi / 2)


IMPACT_ERRORS = [
    ({"at": "tip"}, (), r"impact\.at: this key was renamed: use impact\.point"),
    ({"impulse": 1.0}, (), r"impact\.impulse: this key was renamed: use impact\.impulse_Ns"),
    ({"q_deg": [0, 0]}, (), r"impact\.q_deg: this key was renamed: use state\.q_deg"),
    ({"point": "middle"}, (), r"impact\.point: expected tip, cop, best"),
    ({"impulse_Ns": 1.0, "force_N": 2.0, "duration_s": 1}, (), r"impact\.force_N: expected either impulse_Ns or force_N"),
    ({"force_N": 2.0}, (), r"impact\.duration_s: expected duration_s \(s\) together with force_N"),
    ({"angle_deg": 90, "direction": [1, 0]}, (), r"impact\.direction: expected either angle_deg or direction"),
    ({"link": 3}, (), r"impact\.link"),
    ({}, ("impulse_Ns",), r"impact\.impulse_Ns: expected impulse_Ns \(N s\), or force_N"),
]


@pytest.mark.parametrize("data, require, match", IMPACT_ERRORS)
def test_impact_block_errors_name_the_key(table1, data, require, match):
    with pytest.raises(ConfigError, match=match):
        read_impact(Node(data, "f.yaml", "impact"), table1, require=require)


def test_impact_block_refuses_keys_the_command_does_not_take(table1):
    with pytest.raises(ConfigError, match=r"impact\.start_s: expected no start_s key in this command"):
        read_impact(Node({"start_s": 0.5}, "f.yaml", "impact"), table1, allow=("impulse_Ns",))


# ---------------------------------------------------------------- header and statuses
def test_json_header_and_status_exit_codes():
    h = header("plan")
    assert list(h) == ["schema_version", "kind", "preimpact_version"]
    assert h["schema_version"] == SCHEMA_VERSION and h["kind"] == Kind.PLAN.value
    assert Status.SUCCESS.exit_code == 0 and Status.FAILED.exit_code == 1
    assert Status.INFEASIBLE.exit_code == Status.NOT_VERIFIED.exit_code == 3
    assert str(Status.SUCCESS) == "success" and Status("infeasible") is Status.INFEASIBLE
    with pytest.raises(ValueError):
        header("nonsense")
