"""Every validation rule of the robot file, as a table of bad files.

The bad files are the shipped ``problems/table1_planar.yaml`` with one edit
each (tests/robot_cases.py). Each must raise ConfigError whose one-line
message names the file, the key path and the expected/got text, through both
entry points: ``load_robot`` and the problem-file reader.
"""

from __future__ import annotations

import copy
import math

import pytest
import yaml

from dynamics import ConfigError, load_robot
from dynamics.robot import inertia_tensor_problem
from planner.config import ProblemFile
from robot_cases import PROBLEM_CASES, ROBOT_CASES, TABLE1, TABLE1_DATA, message_pattern, write_case

LOADERS = {"load_robot": load_robot, "ProblemFile": ProblemFile}


@pytest.mark.slow
@pytest.mark.parametrize("loader", LOADERS)
@pytest.mark.parametrize("case_id, edit, key, expected, got", ROBOT_CASES, ids=[c[0] for c in ROBOT_CASES])
def test_bad_robot_file(tmp_path, loader, case_id, edit, key, expected, got):
    path = write_case(tmp_path, case_id, edit)
    with pytest.raises(ConfigError, match=message_pattern(path, key, expected, got)) as info:
        LOADERS[loader](path)
    err = info.value
    assert err.source == str(path) and err.key == key
    assert "\n" not in str(err)


@pytest.mark.parametrize("case_id, edit, key, expected, got", PROBLEM_CASES, ids=[c[0] for c in PROBLEM_CASES])
def test_bad_problem_file(tmp_path, case_id, edit, key, expected, got):
    path = write_case(tmp_path, case_id, edit)
    with pytest.raises(ConfigError, match=message_pattern(path, key, expected, got)):
        ProblemFile(path)


@pytest.mark.parametrize("loader", LOADERS)
def test_missing_file(tmp_path, loader):
    path = tmp_path / "nowhere.yaml"
    with pytest.raises(ConfigError, match=message_pattern(path, "<file>", "a readable YAML file",
                                                          "no such file")):
        LOADERS[loader](path)


#: A problem file whose ``robot:`` names another file: (id, robot value, files to write, expected, got).
#: Every error names the problem file and its robot: key (the file that names the wrong path).
CHAIN_CASES = [
    ("missing-file", "robots/absent.yaml", {}, "the path of a robot file relative to this file",
     r"'robots/absent.yaml' \(no such file: .*absent.yaml\)"),
    ("dot", ".", {}, "the path of a robot file relative to this file", r"'\.' \(a directory\)"),
    ("empty", "", {}, r"the path of a robot file relative to this file \(or an inline robot mapping\)", "''"),
    ("blank", "   ", {}, r"the path of a robot file relative to this file \(or an inline robot mapping\)",
     "'   '"),
    ("itself", "problem.yaml", {}, "the path of a robot file relative to this file",
     r"'problem.yaml' \(a cycle: it leads back to this file itself\)"),
    ("not-a-robot-file", "notes.yaml", {"notes.yaml": "- just\n- a list\n"},
     r"the path of a robot file \(a YAML mapping with a robot: key\)",
     r"'notes.yaml' \(content of type list, not a mapping\)"),
    ("plain-text", "passwd", {"passwd": "".join(f"user{i}:x:{i}:{i}:User {i}:/home/u{i}:/bin/sh\n"
                                                 for i in range(500))},
     r"the path of a robot file \(a YAML mapping with a robot: key\)", r"'passwd' \(content of type str"),
    ("no-robot-key", "other.yaml", {"other.yaml": "impact: {q_deg: [0, 0]}\n"},
     r"the path of a robot file \(a YAML mapping with a robot: key\)", r"'other.yaml' \(a mapping without"),
    ("binary", "robot.bin", {"robot.bin": b"\x89PNG\r\n\x1a\n\x00\xff\xfe"}, "a readable robot file",
     r"'robot.bin' \(.*robot.bin: <file>: expected UTF-8 text, got byte 0x89"),
    ("number", 3, {}, r"a robot mapping, or the path of a robot file relative to this file", "3"),
]


@pytest.mark.parametrize("case_id, ref, files, expected, got", CHAIN_CASES, ids=[c[0] for c in CHAIN_CASES])
def test_robot_reference_errors_name_the_problem_file(tmp_path, case_id, ref, files, expected, got):
    for name, content in files.items():
        (tmp_path / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    problem = tmp_path / "problem.yaml"
    problem.write_text(yaml.safe_dump({"robot": ref}))
    with pytest.raises(ConfigError, match=message_pattern(problem, "robot", expected, got)) as info:
        ProblemFile(problem)
    assert len(str(info.value)) < 400                   # a short excerpt, never the whole file
    with pytest.raises(ConfigError, match=message_pattern(problem, "robot", expected, got)):
        load_robot(problem)


def test_robot_reference_chain_is_followed(tmp_path):
    """problem -> middle -> Table 1: each path relative to the file that names it."""
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "middle.yaml").write_text(f"robot: {TABLE1}\n")
    problem = tmp_path / "problem.yaml"
    problem.write_text("robot: sub/middle.yaml\n")
    assert ProblemFile(problem).robot.links == load_robot(TABLE1).links


def test_robot_reference_cycle_names_the_file_that_closes_it(tmp_path):
    (tmp_path / "a.yaml").write_text("robot: b.yaml\n")
    (tmp_path / "b.yaml").write_text("robot: ./a.yaml\n")
    with pytest.raises(ConfigError, match=message_pattern(tmp_path / "b.yaml", "robot", "the path of a robot file",
                                                          r"'./a.yaml' \(a cycle: it leads back to .*a.yaml\)")):
        ProblemFile(tmp_path / "a.yaml")


def test_robot_reference_chain_is_bounded(tmp_path):
    for i in range(12):
        (tmp_path / f"r{i}.yaml").write_text(f"robot: r{i + 1}.yaml\n")
    with pytest.raises(ConfigError, match=r"robot: expected .*, got 'r8.yaml' \(more than 8 files"):
        load_robot(tmp_path / "r0.yaml")


# ---------------------------------------------------------------- good files
def test_shipped_file_loads_with_the_table1_values():
    r = load_robot(TABLE1)
    assert (r.base.mass, r.base.inertia, r.base.mount, r.base.actuation) == (300.0, 50.0, (0.5, 0.5), "reaction_wheel")
    assert [(l.mass, l.inertia, l.cm, l.joint_distance) for l in r.links] == [(30, 3.33, 0.3, 1.0), (20, 2.5, 0.3, 1.0)]
    assert math.isclose(r.links[1].q_max, math.radians(170))
    assert math.isclose(r.links[0].rate_limit, math.radians(30))
    assert r.actuated == (2, 3, 4)


def test_round_trip_of_the_edit_machinery_changes_nothing(tmp_path):
    """The case writer with an empty edit gives the same robot: failures above come from the edits."""
    path = write_case(tmp_path, "unchanged", lambda d: None)
    assert load_robot(path).links == load_robot(TABLE1).links
    assert load_robot(path).base == load_robot(TABLE1).base


def test_cm_outside_flag_allows_a_cm_beyond_the_link(tmp_path):
    path = write_case(tmp_path, "outside", lambda d: d["robot"]["links"][1].update(cm=1.2, cm_outside=True))
    assert load_robot(path).links[1].cm == 1.2


def test_physical_inertia_tensor_gives_its_zz_entry(tmp_path):
    tensor = [[2.0, 0.2, 0.0], [0.2, 1.5, 0.0], [0.0, 0.0, 3.33]]
    path = write_case(tmp_path, "tensor", lambda d: d["robot"]["links"][0].update(inertia=tensor))
    assert load_robot(path).links[0].inertia == 3.33


@pytest.mark.parametrize("tensor, problem", [
    ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], None),
    ([[1, 0, 0], [0, 1, 0], [0, 0, 2]], None),            # flat body: equality is physical
    ([[1, 0, 0], [0, 1, 0], [0, 0, 2.001]], "triangle inequality"),
    ([[1, 0.5, 0], [0.4, 1, 0], [0, 0, 1]], "symmetric"),
    ([[1, 2, 0], [2, 1, 0], [0, 0, 1]], "positive definite"),  # moments -1, 1, 3
    ([[0, 0, 0], [0, 1, 0], [0, 0, 1]], "positive definite"),
])
def test_inertia_tensor_rules(tensor, problem):
    got = inertia_tensor_problem(tensor)
    if problem is None:
        assert got is None
    else:
        assert problem in got


def test_every_rule_row_mutates_a_distinct_thing():
    """The table has no duplicated id (a duplicated row would hide a missing case)."""
    ids = [c[0] for c in ROBOT_CASES + PROBLEM_CASES]
    assert len(ids) == len(set(ids))
    assert yaml.safe_load(TABLE1.read_text()) == copy.deepcopy(TABLE1_DATA)  # no edit leaked into the shared data
