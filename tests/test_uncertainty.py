"""The ``uncertain:`` mapping: distributions, determinism, columns, and the bad-input table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dynamics import load_robot
from dynamics.errors import ConfigError
from planner.uncertainty import BLOCK, parse

from conftest import PROBLEMS


@pytest.fixture(scope="module")
def robot():
    return load_robot(PROBLEMS / "table1_planar.yaml")


@pytest.fixture(scope="module")
def iiwa():
    return load_robot(PROBLEMS / "spatial_iiwa_satellite.yaml")


FULL = {
    "contact_along_m": {"dist": "uniform", "low": -0.02, "high": 0.03},
    "contact_across_m": {"dist": "normal", "mean": 0.001, "sd": 0.005},
    "direction_deg": {"dist": "truncnormal", "mean": 0, "sd": 2, "low": -3, "high": 4},
    "impulse_rel": {"dist": "uniform", "rel": 0.1},
    "start_s": {"dist": "normal", "sd": 0.002},
    "duration_rel": {"dist": "grid", "values": [-0.2, 0.0, 0.2]},
    "approach_velocity_rel": {"dist": "grid", "low": -0.1, "high": 0.1, "n": 5},
    "q_deg": {"dist": "normal", "sd": 0.5},
    "robot": {"links[1].mass": {"dist": "uniform", "rel": 0.1},
              "links[0].inertia": {"dist": "truncnormal", "sd": 0.1, "low": -0.3, "high": 0.3},
              "base.mass": {"dist": "truncnormal", "rel": 0.05}},
}


def test_columns_units_and_ranges(robot):
    s = parse(FULL, robot).sample(4000, seed=3)
    assert s.names == ("contact_along_m", "contact_across_m", "direction_error_rad", "impulse_rel", "start_s",
                       "duration_rel", "approach_velocity_rel", "q_joint1_rad", "q_joint2_rad",
                       "robot_link2_mass_kg", "robot_link1_inertia_kgm2", "robot_base_mass_kg")
    assert s["contact_along_m"].min() >= -0.02 and s["contact_along_m"].max() <= 0.03
    assert abs(s["contact_across_m"].mean() - 0.001) < 4 * 0.005 / math.sqrt(4000)
    d = s["direction_error_rad"]
    assert d.min() >= math.radians(-3) - 1e-15 and d.max() <= math.radians(4) + 1e-15  # degrees -> rad
    assert 0.5 * math.radians(2) < d.std() < math.radians(2)  # truncation narrows the spread
    assert abs(s["q_joint1_rad"].std() - math.radians(0.5)) < 0.1 * math.radians(0.5)
    m = s["robot_link2_mass_kg"]  # values, not deviations: nominal 20 kg +- 10 %
    assert 18.0 <= m.min() and m.max() <= 22.0 and abs(m.mean() - 20.0) < 0.05
    b = s["robot_base_mass_kg"]  # truncnormal rel: sd 5 %, cut at 2 sd
    assert 300 * 0.9 - 1e-9 <= b.min() and b.max() <= 300 * 1.1 + 1e-9
    theta = s.theta()
    names = robot.parameter_names()
    assert np.array_equal(theta[:, names.index("links[1].mass")], m)
    assert np.all(theta[:, names.index("links[0].cm")] == robot.links[0].cm)
    assert s["robot_link1_inertia_kgm2"].mean() == pytest.approx(robot.links[0].inertia, abs=0.02)


def test_grids_are_crossed(robot):
    s = parse(FULL, robot).sample(45, seed=0)
    pairs = set(zip(s["duration_rel"].round(12), s["approach_velocity_rel"].round(12)))
    assert len(pairs) == 15  # 3 x 5 combinations, each three times in 45 cases
    assert sorted(set(s["approach_velocity_rel"].round(12))) == [-0.1, -0.05, 0.0, 0.05, 0.1]


def test_deterministic_and_independent_of_the_batching(robot):
    u = parse(FULL, robot)
    whole = u.sample(3 * BLOCK + 17, seed=11)
    again = u.sample(3 * BLOCK + 17, seed=11)
    for c in whole.names:
        assert np.array_equal(whole[c], again[c])
    # the rows 1000..2999 drawn in pieces of odd sizes equal the same rows of one draw
    a, b = 1000, 3000
    pieces = [u.sample(n, seed=11, start=st) for st, n in ((a, 37), (a + 37, 1500), (a + 1537, b - a - 1537))]
    for c in whole.names:
        assert np.array_equal(np.concatenate([p[c] for p in pieces]), whole[c][a:b])
    other = u.sample(100, seed=12)
    assert not np.array_equal(other["contact_along_m"], whole["contact_along_m"][:100])
    # one more input leaves the other columns unchanged
    more = dict(FULL, target_velocity_m_s={"dist": "normal", "sd": 0.01})
    s2 = parse(more, robot).sample(200, seed=11)
    assert np.array_equal(s2["contact_along_m"], whole["contact_along_m"][:200])


def test_spatial_columns(iiwa):
    u = parse({"direction_deg": {"dist": "uniform", "low": 0, "high": 5},
               "contact_across_m": {"dist": "uniform", "low": 0, "high": 0.01},
               "q_deg": [{"dist": "normal", "sd": 1}] + [None] * 6,
               "robot": {"links[6].Izz": {"dist": "uniform", "rel": 0.1}}}, iiwa)
    s = u.sample(500, seed=1)
    assert "direction_azimuth_rad" in s.names and "contact_across_azimuth_rad" in s.names
    az = s["direction_azimuth_rad"]
    assert az.min() >= 0 and az.max() < 2 * math.pi
    assert "q_joint1_rad" in s.names and "q_joint2_rad" not in s.names
    assert np.all(s.q_deviation(7)[:, 1:] == 0)
    assert "robot_link7_izz_kgm2" in s.names


@pytest.mark.parametrize("data, key, match", [
    ({"contact_along_m": {"dist": "gauss", "sd": 1}}, "uncertain.contact_along_m.dist",
     r"expected one of uniform, normal, truncnormal, grid, got 'gauss'"),
    ({"contact_along_m": {"dist": "normal", "sd": -0.01}}, "uncertain.contact_along_m.sd",
     r"expected a non-negative spread, got -0.01"),
    ({"contact_along_m": {"dist": "uniform", "low": 0.02, "high": -0.02}}, "uncertain.contact_along_m",
     r"expected low <= high, got 'low 0.02 > high -0.02'"),
    ({"direction_deg": {"dist": "truncnormal", "mean": 0, "sd": 1, "low": 3, "high": 2}}, "uncertain.direction_deg",
     r"expected low <= high"),
    ({"robot": {"links[5].mass": {"dist": "uniform", "rel": 0.1}}}, r"uncertain.robot.'links\[5\].mass'",
     r"expected a robot parameter name \(base.mass, links\[0\].mass, links\[1\].mass, \.\.\.; 16 in all"),
    ({"robot": {"links[1].mass": {"dist": "uniform", "rel": -0.1}}}, r"uncertain.robot.'links\[1\].mass'.rel",
     r"expected a number in \[0, 10\]"),
    ({"robot": {"links[1].mass": {"dist": "normal", "rel": 0.1}}}, r"uncertain.robot.'links\[1\].mass'",
     r"expected deviations that keep the value positive"),
    ({"robot": {"links[1].mass": {"dist": "uniform", "low": -25, "high": 1}}}, r"uncertain.robot.'links\[1\].mass'",
     r"keep the value positive .*got 'uniform reaching -5'"),
    ({"impulse_rel": {"dist": "uniform", "low": -1.5, "high": 0}}, "uncertain.impulse_rel",
     r"relative deviations above -1"),
    ({"contact_along_m": {"dist": "uniform", "rel": 0.1}}, "uncertain.contact_along_m.rel", r"expected no rel here"),
    ({"contact_along_m": {"dist": "uniform", "low": 0}}, "uncertain.contact_along_m.high", r"required key"),
    ({"contact_along_m": {"dist": "uniform", "low": 0, "high": 1, "sd": 2}}, "uncertain.contact_along_m.sd",
     r"unknown key 'sd'"),
    ({"contact_along": {"dist": "uniform", "low": 0, "high": 1}}, "uncertain.contact_along", r"unknown key"),
    ({"q_deg": [{"dist": "normal", "sd": 1}]}, "uncertain.q_deg", r"one distribution per joint \(2\)"),
    ({"duration_rel": {"dist": "grid", "values": []}}, "uncertain.duration_rel.values", r"a list of 1 to 1000"),
    ({"duration_rel": {"dist": "grid", "low": 0, "high": 0.1, "n": 0}}, "uncertain.duration_rel.n",
     r"an integer >= 1"),
    ({"duration_rel": {"dist": "grid", "values": [0.1], "n": 3}}, "uncertain.duration_rel.n", r"beside values"),
    ({"direction_deg": {"dist": "normal", "sd": "2 deg"}}, "uncertain.direction_deg.sd", r"bare number"),
    ({"contact_along_m": [1, 2]}, "uncertain.contact_along_m", r"expected a mapping"),
    ({"approach_velocity_rel": {"dist": "grid", "low": 0, "high": 1, "n": 1000},
      "duration_rel": {"dist": "grid", "low": -0.5, "high": 0.5, "n": 1000},
      "impulse_rel": {"dist": "grid", "low": -0.5, "high": 0.5, "n": 2}}, "uncertain",
     r"product has at most 1000000 points, got 2000000"),
])
def test_bad_input(robot, data, key, match):
    with pytest.raises(ConfigError, match=f"^camp.yaml: {key}: .*{match}" if not match.startswith("expected")
                       else f"^camp.yaml: {key}: {match}"):
        parse(data, robot, source="camp.yaml")


def test_sample_count_is_bounded(robot):
    with pytest.raises(ConfigError, match=r"campaign.cases: expected a number of cases in \[0, 5000000\]"):
        parse(FULL, robot).sample(10**8, seed=0)
