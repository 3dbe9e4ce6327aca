"""Bad spatial robot files (YAML and URDF): one-line ConfigError naming file and key, exit 2 from the CLI.

YAML cases edit the shipped problems/spatial_iiwa_satellite.yaml; URDF cases
write a small three-joint arm with one defect each.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import pytest
import yaml

from dynamics import ConfigError, load_robot
from dynamics.spatial import SpatialRobot
from planner.cli import main
from robot_cases import message_pattern

ROOT = Path(__file__).resolve().parents[1]
IIWA = ROOT / "problems" / "spatial_iiwa_satellite.yaml"
IIWA_DATA = yaml.safe_load(IIWA.read_text())


def _set(path, value):
    def edit(data):
        node, parts = data["robot"], re.findall(r"[^.\[\]]+", path)
        for p in parts[:-1]:
            node = node[int(p)] if p.isdigit() else node[p]
        last = parts[-1]
        if value is DROP:
            del node[int(last) if last.isdigit() else last]
        else:
            node[int(last) if last.isdigit() else last] = value
    return edit


DROP = object()
ASYM = [[0.1, 0.01, 0], [0, 0.09, 0], [0, 0, 0.02]]
NOT_PD = [[0.1, 0, 0], [0, 0.09, 0], [0, 0, -0.02]]
TRIANGLE = [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.05]]

#: id, edit, key, expected (regex), got (regex)
YAML_CASES = [
    ("zero-axis", _set("links[0].axis", [0, 0, 0]), "robot.links[0].axis", "a non-zero joint axis", r"\[0, 0, 0\]"),
    ("short-axis", _set("links[1].axis", [0, 1]), "robot.links[1].axis", "a list of 3 finite numbers", r"\[0, 1\]"),
    ("asymmetric", _set("links[0].inertia", ASYM), "robot.links[0].inertia",
     r"a physical inertia tensor about the CM in kg m\^2: a symmetric tensor", ""),
    ("not-pd", _set("links[2].inertia", NOT_PD), "robot.links[2].inertia", r"a physical .*positive definite", ""),
    ("triangle", _set("base.inertia", [[1, 0, 0], [0, 1, 0], [0, 0, 5]]), "robot.base.inertia",
     r"a physical .*triangle inequality", ""),
    ("scalar-inertia", _set("links[3].inertia", 0.2), "robot.links[3].inertia", r"a 3x3 inertia tensor", "0.2"),
    ("cm-without-inertia", _set("links[4].inertia", DROP), "robot.links[4].inertia", r"a 3x3 inertia tensor",
     "a CM without inertia"),
    ("zero-mass", _set("links[1].mass", 0), "robot.links[1].mass", r"a number in \[0\.001, 1e\+07\] kg", "0"),
    ("base-mass", _set("base.mass", -5), "robot.base.mass", r"a number in \[0\.001, 1e\+07\] kg", "-5"),
    ("cm-far-away", _set("links[2].cm", [0, 0, 1e5]), "robot.links[2].cm[2]", r"a number in \[-100, 100\] m", ""),
    ("inertia-huge", _set("links[0].inertia", [[1e300, 0, 0], [0, 1e300, 0], [0, 0, 1]]), "robot.links[0].inertia[0][0]",
     r"a number in \[-1e\+10, 1e\+10\] kg m\^2", ""),
    ("rpy-deg-huge", _set("links[1].next.rpy_deg", [0, 0, 4000]), "robot.links[1].next.rpy_deg[2]",
     r"a number in \[-360, 360\] deg", ""),
    ("thrust-on-wheels", _set("base.thrust_limit", 20), "robot.base.thrust_limit",
     r"no thrust_limit key unless actuation is thrusters \(this base's actuation is reaction_wheels\)", "20"),
    ("duplicate-link-name", _set("links[3].name", "link1"), "robot.links[3].name",
     r"a name no other link has \(links\[0\] has 'link1' too\)", "'link1'"),
    ("duplicate-joint-name", _set("links[3].joint", "joint1"), "robot.links[3].joint", "a joint no other link has",
     "'joint1'"),
    ("long-name", _set("links[2].name", "x" * 41), "robot.links[2].name", "a non-empty one-line name of at most 40", ""),
    ("too-many-links", lambda d: d["robot"].__setitem__("links", [d["robot"]["links"][0]] * 65), "robot.links",
     "a list of at most 64 links", "65 links"),
    ("actuation", _set("base.actuation", "reaction_wheel"), "robot.base.actuation",
     "one of free, reaction_wheels, thrusters", "'reaction_wheel'"),
    ("next-on-last", _set("links[6].next", {"xyz": [0, 0, 1]}), "robot.links[6].next", "no next joint on the last link", ""),
    ("tool-mid", _set("links[2].tool", {"xyz": [0, 0, 1]}), "robot.links[2].tool", "a tool frame on the last link only", ""),
    ("missing-next", _set("links[2].next", DROP), "robot.links[2].next", "this required key", "nothing"),
    ("two-rpy", _set("links[0].next.rpy", [0, 0, 1]), "robot.links[0].next.rpy", r"either rpy \(rad\) or rpy_deg", ""),
    ("unknown-key", _set("links[0].colour", "red"), "robot.links[0].colour", r"one of the known keys", "unknown key 'colour'"),
    ("mount-xyz", _set("base.mount.xyz", [1, 2]), "robot.base.mount.xyz", "a list of 3 finite numbers in m", ""),
    ("limits", _set("links[0].joint_limits_deg", [10, -10]), "robot.links[0].joint_limits_deg", r"\[min, max\]", ""),
    ("contact-point", _set("links[6].contact", {"from": [0, 0, 0.1], "to": [0, 0, 0.1]}), "robot.links[6].contact.to",
     "a segment end different from its start", ""),
    ("contact-radius", _set("links[6].contact", {"from": [0, 0, 0], "to": [0, 0, 0.1], "radius": -1}),
     "robot.links[6].contact.radius", r"a number in \[0, 100\] m", "-1"),
    ("no-links", _set("links", []), "robot.links", "a list of at least one link", r"\[\]"),
]


def write_yaml(tmp_path, edit):
    data = copy.deepcopy(IIWA_DATA)
    edit(data)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("case_id, edit, key, expected, got", YAML_CASES, ids=[c[0] for c in YAML_CASES])
def test_bad_spatial_yaml(tmp_path, case_id, edit, key, expected, got):
    path = write_yaml(tmp_path, edit)
    with pytest.raises(ConfigError, match=message_pattern(path, key, expected, got)) as info:
        load_robot(path)
    assert "\n" not in str(info.value)


def test_axis_is_normalised(tmp_path):
    robot = load_robot(write_yaml(tmp_path, _set("links[0].axis", [0, 0, 2.5])))
    assert robot.links[0].axis == (0.0, 0.0, 1.0)


def test_contact_segment(tmp_path):
    robot = load_robot(write_yaml(tmp_path, _set("links[6].contact", {"from": [0, 0, 0], "to": [0, 0, 0.12],
                                                                     "radius": 0.04})))
    assert robot.links[6].contact_segment == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.12)) and robot.links[6].contact_radius == 0.04
    assert load_robot(IIWA).links[1].contact_segment == ((0.0, 0.0, 0.0), (0.0, 0.2045, 0.0))  # default: to next joint


def test_shipped_example_loads():
    robot = load_robot(IIWA)
    assert isinstance(robot, SpatialRobot) and robot.n == 7 and robot.nq == 14 and robot.nv == 13
    assert robot.base.mount_rpy == pytest.approx((0.0, math.pi / 2, 0.0), abs=1e-15)


# ------------------------------------------------------------------------------------ URDF
def _link(name, mass=2.0, inertia=(0.02, 0.03, 0.04), xyz="0.05 0.02 0.1"):
    if mass is None:
        return f'<link name="{name}"/>'
    ixx, iyy, izz = inertia
    return (f'<link name="{name}"><inertial><origin xyz="{xyz}" rpy="0 0 0"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>')


def _joint(name, parent, child, kind="revolute", axis="0 0 1", extra=""):
    lim = '<limit lower="-2" upper="2" effort="50" velocity="2"/>' if kind in ("revolute", "prismatic") else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.3" rpy="0.1 0 0"/><axis xyz="{axis}"/>{lim}{extra}</joint>')


def urdf(links=None, joints=None):
    links = links if links is not None else [_link("base", 5.0), _link("l1"), _link("l2"), _link("l3")]
    joints = joints if joints is not None else [_joint("j1", "base", "l1"), _joint("j2", "l1", "l2", axis="0 1 0"),
                                                _joint("j3", "l2", "l3", "continuous", axis="1 0 0")]
    return '<?xml version="1.0"?><robot name="arm">' + "".join(links) + "".join(joints) + "</robot>"


BASE = {"mass": 300.0, "inertia": [[50, 0, 0], [0, 40, 0], [0, 0, 30]]}


def write_urdf_robot(tmp_path, text, base_link="base", tip_link="l3", base=BASE, **extra):
    (tmp_path / "arm.urdf").write_text(text)
    section = {"urdf": "arm.urdf", "base_link": base_link, "tip_link": tip_link, **extra}
    if base is not None:
        section["base"] = base
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump({"robot": section}))
    return path


def test_small_urdf_loads(tmp_path):
    robot = load_robot(write_urdf_robot(tmp_path, urdf()))
    assert robot.n == 3 and [l.axis for l in robot.links] == [(0, 0, 1), (0, 1, 0), (1, 0, 0)]
    tilted = load_robot(write_urdf_robot(tmp_path, urdf(joints=[_joint("j1", "base", "l1", axis="0 3 4"),
                                                                _joint("j2", "l1", "l2"), _joint("j3", "l2", "l3")])))
    assert tilted.links[0].axis == pytest.approx((0.0, 0.6, 0.8), abs=1e-15)  # normalised
    assert robot.base.mass == pytest.approx(305.0) and robot.links[2].q_max == math.inf
    # a fixed joint: its child lumped into the parent link
    fixed = urdf(links=[_link("base", 5.0), _link("l1"), _link("l2"), _link("l3"), _link("tool", 1.0)],
                 joints=[_joint("j1", "base", "l1"), _joint("j2", "l1", "l2", axis="0 1 0"),
                         _joint("j3", "l2", "l3", "continuous", axis="1 0 0"), _joint("t", "l3", "tool", "fixed")])
    r2 = load_robot(write_urdf_robot(tmp_path, fixed, tip_link="tool"))
    assert r2.links[2].mass == pytest.approx(3.0) and r2.links[2].next_xyz == pytest.approx((0, 0, 0.3))


URDF_CASES = [
    # id, urdf text, yaml extras, file ("urdf" or "yaml"), key, expected, got
    ("malformed", "<robot name='x'><link name='a'>", {}, "urdf", "<file>", "a well-formed URDF file", "a parse error"),
    ("closed-loop", urdf(joints=[_joint("j1", "base", "l1"), _joint("j2", "l1", "l2"), _joint("j3", "l2", "l3"),
                                 _joint("j4", "l3", "l1")]), {}, "urdf", "<file>", "a well-formed URDF file", "a parse error"),
    ("no-base", urdf(), {"base_link": "satellite"}, "yaml", "robot.base_link", r"a link of arm.urdf \(base, l1", "'satellite'"),
    ("no-tip", urdf(), {"tip_link": "hand"}, "yaml", "robot.tip_link", "a link of arm.urdf", "'hand'"),
    ("tip-is-base", urdf(), {"tip_link": "base"}, "yaml", "robot.tip_link", "a link beyond at least one joint", "'base'"),
    ("prismatic", urdf(joints=[_joint("j1", "base", "l1"), _joint("slide", "l1", "l2", "prismatic"),
                               _joint("j3", "l2", "l3")]), {}, "urdf", "joint 'slide'",
     r"a revolute or continuous joint in the chain base -> l3", "a prismatic joint"),
    ("mimic", urdf(joints=[_joint("j1", "base", "l1"), _joint("j2", "l1", "l2", "continuous", extra='<mimic joint="j1"/>'),
                           _joint("j3", "l2", "l3")]), {}, "urdf", "joint 'j2'", "joints without mimic tags",
     r"a continuous joint with a mimic tag \(one of j2; wrong argument size"),
    ("revolute-mimic", urdf(joints=[_joint("j1", "base", "l1"), _joint("j2", "l1", "l2", extra='<mimic joint="j1"/>'),
                                    _joint("j3", "l2", "l3")]), {}, "urdf", "joint 'j2'",
     "a revolute or continuous joint", "a mimic joint"),
    ("off-chain", urdf(links=[_link("base", 5.0), _link("l1"), _link("l2"), _link("l3"), _link("finger", 0.1)],
                       joints=[_joint("j1", "base", "l1"), _joint("j2", "l1", "l2"), _joint("j3", "l2", "l3"),
                               _joint("f", "l3", "finger", "prismatic")]), {"tip_link": "l3"}, "urdf", "joint 'f'",
     r"only joints of the chain base -> l3", r"a prismatic joint off it \(list it under locked_joints"),
    ("zero-axis", urdf(joints=[_joint("j1", "base", "l1"), _joint("j2", "l1", "l2", axis="0 0 0"), _joint("j3", "l2", "l3")]),
     {}, "urdf", "joint 'j2'", "a non-zero joint axis", r"\[0.0, 0.0, 0.0\]"),
    ("zero-mass-link", urdf(links=[_link("base", 5.0), _link("l1"), _link("l2", mass=None), _link("l3")]), {}, "urdf",
     "link 'l2'", "a positive mass in kg for the link moved by joint 'j2'", "0.0"),
    ("cm-without-inertia", urdf(links=[_link("base", 5.0), _link("l1", inertia=(0, 0, 0)), _link("l2"), _link("l3")]), {},
     "urdf", "link 'l1'", r"a physical inertia tensor .*positive definite", r"\[\[0.0, 0.0, 0.0\]"),
    ("triangle", urdf(links=[_link("base", 5.0), _link("l1"), _link("l2", inertia=(0.01, 0.01, 0.05)), _link("l3")]), {},
     "urdf", "link 'l2'", "a physical inertia tensor.*triangle inequality", r"\[\[0.01"),
    ("massless-base", urdf(links=[_link("base", None), _link("l1"), _link("l2"), _link("l3")]), {"base": None}, "yaml",
     "robot.base", r"a base section \(mass, inertia, mount\) for the satellite",
     "no base section and a massless URDF base link 'base'"),
    ("bad-locked", urdf(), {"locked_joints": ["gripper"]}, "yaml", "robot.locked_joints[0]", "names of movable joints",
     "'gripper'"),
    ("no-file", None, {}, "yaml", "robot.urdf", "a readable URDF file", r"'arm.urdf \(no such file\)'"),
]


@pytest.mark.parametrize("case_id, text, extra, which, key, expected, got", URDF_CASES, ids=[c[0] for c in URDF_CASES])
def test_bad_urdf(tmp_path, case_id, text, extra, which, key, expected, got):
    extra = dict(extra)
    base = extra.pop("base", BASE)
    path = write_urdf_robot(tmp_path, text or "", base=base, **extra)
    if text is None:
        (tmp_path / "arm.urdf").unlink()
    source = tmp_path / "arm.urdf" if which == "urdf" else path
    with pytest.raises(ConfigError, match=message_pattern(source, key, expected, got)) as info:
        load_robot(path)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("case", [YAML_CASES[0], YAML_CASES[6]], ids=["zero-axis", "cm-without-inertia"])
def test_cli_check_exits_2(tmp_path, capsys, case):
    path = write_yaml(tmp_path, case[1])
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("preimpact: error: ") and err.count("\n") == 1 and case[2] in err


def test_cli_check_urdf_exits_2(tmp_path, capsys):
    path = write_urdf_robot(tmp_path, urdf(joints=[_joint("j1", "base", "l1"), _joint("slide", "l1", "l2", "prismatic"),
                                                   _joint("j3", "l2", "l3")]))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "joint 'slide'" in err and err.count("\n") == 1


def test_cli_check_prints_spatial_summary(capsys):
    assert main(["check", str(IIWA)]) == 0
    out = capsys.readouterr().out
    assert "spatial, 7 revolute joints" in out and "total mass 517.5 kg" in out
    assert "link7           no CoP: the CM lies on the joint axis" in out


def test_simulate_takes_spatial_robots_and_asks_for_the_run(capsys):
    assert main(["simulate", str(IIWA)]) == 2
    err = capsys.readouterr().err
    assert "simulation: expected a simulation section" in err and err.count("\n") == 1


def test_plan_of_a_spatial_robot_file_asks_for_the_state(capsys):
    # a robot file is no plan problem: no state: section (tests/test_spatial_plan.py plans one)
    assert main(["plan", str(IIWA)]) == 2
    err = capsys.readouterr().err
    assert "state" in err and err.count("\n") == 1
    assert main(["plan", str(IIWA), "--stage1-only"]) == 2
    err = capsys.readouterr().err
    assert "state" in err and err.count("\n") == 1


def test_analyze_takes_spatial_robots_and_asks_for_the_impact(capsys):
    assert main(["analyze", str(IIWA)]) == 2
    err = capsys.readouterr().err
    assert "impact: expected an impact section" in err and err.count("\n") == 1
