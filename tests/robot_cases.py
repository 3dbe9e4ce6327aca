"""Bad robot files, made by editing the shipped Table 1 file, shared by the validation and CLI tests.

Each case is (id, edit, key, expected, got): ``edit`` mutates the loaded YAML
mapping (or returns replacement text), ``key`` is the dotted key path the
error must name, ``expected`` and ``got`` are regular expressions for the two
halves of the "expected X, got Y" message.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
TABLE1 = ROOT / "problems" / "table1_planar.yaml"
TABLE1_DATA = yaml.safe_load(TABLE1.read_text())


def _set(path: str, value):
    """Edit that sets robot.<path> (dots and [i]) to ``value``."""
    def edit(data):
        node, parts = data["robot"], re.findall(r"[^.\[\]]+", path)
        for p in parts[:-1]:
            node = node[int(p)] if p.isdigit() else node[p]
        last = parts[-1]
        node[int(last) if last.isdigit() else last] = value
    return edit


def _drop(path: str):
    def edit(data):
        node, parts = data["robot"], re.findall(r"[^.\[\]]+", path)
        for p in parts[:-1]:
            node = node[int(p)] if p.isdigit() else node[p]
        del node[parts[-1]]
    return edit


def _base(**keys):
    """Edit that replaces the base's actuation keys (the wheel limit only applies to a reaction wheel)."""
    def edit(data):
        base = data["robot"]["base"]
        base.pop("wheel_torque_limit", None)
        base.update(keys)
    return edit


def _text(text: str):
    return lambda data: text


NOT_SYMMETRIC = [[2.0, 0.1, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.5]]
NOT_POS_DEF = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -2.5]]
TRIANGLE = [[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 2.5]]  # I_z > I_x + I_y: no real body
TILTED = [[2.0, 0.0, 0.3], [0.0, 2.0, 0.0], [0.3, 0.0, 2.5]]   # z not principal
KNOWN = r"one of the known keys here \(.*\)"

#: id, edit, key, expected (regex), got (regex)
ROBOT_CASES = [
    # unknown keys
    ("unknown-link-key", _set("links[0].colour", "red"), "robot.links[0].colour", KNOWN, r"unknown key 'colour'"),
    ("unknown-base-key", _set("base.mas", 3), "robot.base.mas", KNOWN, r"unknown key 'mas'"),
    ("unknown-robot-key", _set("gravity", 9.81), "robot.gravity", KNOWN, r"unknown key 'gravity'"),
    # missing keys
    ("missing-link-mass", _drop("links[1].mass"), "robot.links[1].mass", "this required key", "nothing"),
    ("missing-base-inertia", _drop("base.inertia"), "robot.base.inertia", "this required key", "nothing"),
    ("missing-mount", _drop("base.mount"), "robot.base.mount", "this required key", "nothing"),
    ("missing-links", _drop("links"), "robot.links", "this required key", "nothing"),
    ("missing-length", _drop("links[0].length"), "robot.links[0].length", "this required key", "nothing"),
    ("missing-cm", _drop("links[1].cm"), "robot.links[1].cm", "this required key", "nothing"),
    ("missing-joint-distance", _drop("links[0].joint_distance"), "robot.links[0].joint_distance",
     "this required key", "nothing"),
    # non-positive mass, length, inertia
    ("zero-link-mass", _set("links[0].mass", 0), "robot.links[0].mass", r"a number in \[0\.001, 1e\+07\] kg", "0"),
    ("negative-base-mass", _set("base.mass", -300), "robot.base.mass", r"a number in \[0\.001, 1e\+07\] kg", "-300"),
    ("zero-length", _set("links[1].length", 0.0), "robot.links[1].length", r"a number in \[0\.0001, 100\] m", r"0\.0"),
    ("negative-joint-distance", _set("links[0].joint_distance", -1.0), "robot.links[0].joint_distance",
     r"a number in \[0\.0001, 100\] m", r"-1\.0"),
    ("zero-link-inertia", _set("links[1].inertia", 0), "robot.links[1].inertia", r"a number in \[1e-09, 1e\+10\] kg m\^2", "0"),
    ("negative-base-inertia", _set("base.inertia", -50), "robot.base.inertia", r"a number in \[1e-09, 1e\+10\] kg m\^2", "-50"),
    ("zero-torque-limit", _set("links[0].torque_limit", 0), "robot.links[0].torque_limit",
     r"a number in \[1e-09, 1e\+06\] N m", "0"),
    ("zero-wheel-limit", _set("base.wheel_torque_limit", 0), "robot.base.wheel_torque_limit",
     r"a number in \[1e-09, 1e\+06\] N m", "0"),
    ("zero-thrust-limit", _base(actuation="thrusters", thrust_limit=0),
     "robot.base.thrust_limit", r"a number in \[1e-09, 1e\+07\] N", "0"),
    ("negative-rate-limit", _set("links[1].rate_limit_deg", -5), "robot.links[1].rate_limit_deg",
     r"a number in \[1e-09, 3600\] deg/s", "-5"),
    # inertia tensors that no body has
    ("inertia-not-symmetric", _set("links[0].inertia", NOT_SYMMETRIC), "robot.links[0].inertia",
     r"a physical inertia tensor about the CM in kg m\^2: a symmetric tensor", r"\[\[2\.0, 0\.1"),
    ("inertia-not-positive-definite", _set("links[0].inertia", NOT_POS_DEF), "robot.links[0].inertia",
     r"a physical inertia tensor about the CM in kg m\^2: a positive definite tensor \(principal moments -2\.5, 1, 1\)", r"\[\[1\.0"),
    ("inertia-triangle-inequality", _set("base.inertia", TRIANGLE), "robot.base.inertia",
     r"a physical inertia tensor about the CM in kg m\^2: principal moments obeying the triangle inequality I_3 <= I_1 \+ I_2 \(got 2\.5 > 0\.5 \+ 0\.5\)", r"\[\[0\.5"),
    ("inertia-z-not-principal", _set("links[1].inertia", TILTED), "robot.links[1].inertia",
     r"a tensor with z as a principal axis \(I_xz = I_yz = 0\) for a planar robot", r"\[\[2\.0"),
    ("inertia-vector", _set("links[1].inertia", [1.0, 2.0, 3.0]), "robot.links[1].inertia",
     r"a positive number in kg m\^2 \(the z inertia about the CM\) or a 3x3 tensor", r"\[1\.0, 2\.0, 3\.0\]"),
    ("inertia-tensor-2x2", _set("links[0].inertia", [[1, 0], [0, 1]]), "robot.links[0].inertia",
     r"a positive number in kg m\^2 \(the z inertia about the CM\) or a 3x3 tensor", r"\[\[1, 0\], \[0, 1\]\]"),
    ("inertia-tensor-entry", _set("links[1].inertia", [[1, 0, 0], [0, "x", 0], [0, 0, 1]]),
     r"robot.links[1].inertia[1]", r"a list of 3 finite numbers in kg m\^2", r"\[0, 'x', 0\]"),
    # CM placement
    ("cm-beyond-length", _set("links[1].cm", 1.2), "robot.links[1].cm",
     r"a CM distance in \(0, length=1\] m \(set cm_outside: true", r"1\.2"),
    ("cm-behind-joint", _set("links[0].cm", -0.1), "robot.links[0].cm", r"a CM distance in \(0, length=1\] m",
     r"-0\.1"),
    ("cm-at-joint", _set("links[0].cm", 0.0), "robot.links[0].cm", r"a CM distance in \(0, length=1\] m", r"0\.0"),
    ("cm-at-joint-flagged", lambda d: d["robot"]["links"][0].update(cm=0.0, cm_outside=True), "robot.links[0].cm",
     r"a CM away from the joint", r"0\.0"),
    # joint limits
    ("limits-reversed", _set("links[1].joint_limits_deg", [170, -170]), "robot.links[1].joint_limits_deg",
     r"\[min, max\] in deg with min < max", r"\[170, -170\]"),
    ("limits-equal", _set("links[0].joint_limits_deg", [10, 10]), "robot.links[0].joint_limits_deg",
     r"\[min, max\] in deg with min < max", r"\[10, 10\]"),
    # wrong types and units
    ("mass-with-unit", _set("links[0].mass", "30 kg"), "robot.links[0].mass",
     r"a number in \[0\.001, 1e\+07\] kg \(a bare number: the unit is implied by the key", r"'30 kg'"),
    ("length-with-unit", _set("links[0].length", "1.0 m"), "robot.links[0].length", r"a number in .* m \(a bare number",
     r"'1\.0 m'"),
    ("rate-deg-not-number", _set("links[0].rate_limit_deg", "fast"), "robot.links[0].rate_limit_deg",
     r"a number in \[1e-09, 3600\] deg/s", r"'fast'"),
    ("limits-deg-not-numbers", _set("links[0].joint_limits_deg", ["low", 180]), "robot.links[0].joint_limits_deg",
     r"a list of 2 finite numbers in deg", r"\['low', 180\]"),
    ("limits-deg-string", _set("links[1].joint_limits_deg", "[-170, 170]"), "robot.links[1].joint_limits_deg",
     r"a list of 2 finite numbers in deg", r"'\[-170, 170\]'"),
    ("mount-nan", _set("base.mount", [0.5, float("nan")]), "robot.base.mount", r"a list of 2 finite numbers in m",
     r"\[0\.5, nan\]"),
    ("cm-offset-with-unit", _set("links[1].cm_offset", "0.1 m"), "robot.links[1].cm_offset", r"a number in \[-100, 100\] m \(a bare number",
     r"'0\.1 m'"),
    ("mount-wrong-length", _set("base.mount", [0.5, 0.5, 0.0]), "robot.base.mount",
     r"a list of 2 finite numbers in m", r"\[0\.5, 0\.5, 0\.0\]"),
    ("mass-boolean", _set("links[0].mass", True), "robot.links[0].mass", r"a number in \[0\.001, 1e\+07\] kg", "True"),
    ("torque-limit-nan", _set("links[0].torque_limit", float("nan")), "robot.links[0].torque_limit",
     r"a finite number in \[1e-09, 1e\+06\] N m", "nan"),
    ("cm-outside-not-bool", _set("links[0].cm_outside", "yes"), "robot.links[0].cm_outside", "true or false",
     r"'yes'"),
    ("name-not-string", _set("links[0].name", 3), "robot.links[0].name", "a string", "3"),
    ("base-not-mapping", _set("base", [300, 50]), "robot.base", "a mapping", r"\[300, 50\]"),
    ("links-not-list", _set("links", {"link1": 1}), "robot.links", "a list", r"\{'link1': 1\}"),
    ("links-empty", _set("links", []), "robot.links", "a list of at least one link", r"\[\]"),
    ("links-65", lambda d: d["robot"].update(links=[dict(d["robot"]["links"][1], name=f"l{i}") for i in range(65)]),
     "robot.links", "a list of at most 64 links", "65 links"),
    ("link-not-mapping", _set("links[0]", 5), "robot.links[0]", "a mapping", "5"),
    # names that must be one of a set
    ("bad-actuation", _set("base.actuation", "jets"), "robot.base.actuation",
     "one of free, reaction_wheel, thrusters", r"'jets'"),
    ("bad-kind", _set("kind", "3d"), "robot.kind", "one of planar, spatial", r"'3d'"),
    # a planar file relabelled spatial is read by the spatial loader, which wants 3x3 tensors
    ("spatial-kind", _set("kind", "spatial"), "robot.base.inertia", r"a 3x3 inertia tensor about the CM in kg m\^2",
     r"50"),
    # physically insane numbers: every range is in dynamics.schema.RANGES
    ("link-mass-1e-300", _set("links[0].mass", 1e-300), "robot.links[0].mass", r"a number in \[0\.001, 1e\+07\] kg",
     r"1e-300"),
    ("base-mass-1e308", _set("base.mass", 1e308), "robot.base.mass", r"a number in \[0\.001, 1e\+07\] kg", r"1e\+308"),
    ("mass-400-digits", _set("links[1].mass", 10**400), "robot.links[1].mass", r"a number in \[0\.001, 1e\+07\] kg",
     r"'10+\.\.\.0+' \(an integer of 401 digits\)"),
    ("joint-limits-1000", _set("links[0].joint_limits_deg", [-1000, 1000]), "robot.links[0].joint_limits_deg[0]",
     r"a number in \[-360, 360\] deg", "-1000"),
    ("mount-far-away", _set("base.mount", [1e6, 0.0]), "robot.base.mount[0]", r"a number in \[-100, 100\] m",
     r"1000000\.0"),
    ("rate-limit-huge", _set("links[0].rate_limit_deg", 1e9), "robot.links[0].rate_limit_deg",
     r"a number in \[1e-09, 3600\] deg/s", r"1000000000\.0"),
    ("inertia-entry-huge", _set("links[0].inertia", [[1e300, 0, 0], [0, 1e300, 0], [0, 0, 1]]),
     "robot.links[0].inertia[0][0]", r"a number in \[-1e\+10, 1e\+10\] kg m\^2", r"1e\+300"),
    # keys that do not apply to the chosen option
    ("thrust-limit-on-wheel-base", _set("base.thrust_limit", 20), "robot.base.thrust_limit",
     r"no thrust_limit key unless actuation is thrusters \(this base's actuation is reaction_wheel\)", "20"),
    ("wheel-limit-on-free-base", _set("base.actuation", "free"), "robot.base.wheel_torque_limit",
     r"no wheel_torque_limit key unless actuation is reaction_wheel \(this base's actuation is free\)", "50"),
    ("wheel-limit-on-thrusters", _set("base.actuation", "thrusters"), "robot.base.wheel_torque_limit",
     r"no wheel_torque_limit key unless actuation is reaction_wheel", "50"),
    # link names: non-empty, one line, unique
    ("empty-link-name", _set("links[0].name", ""), "robot.links[0].name",
     "a non-empty one-line name of at most 40 characters", "''"),
    ("multi-line-link-name", _set("links[1].name", "link\ntwo"), "robot.links[1].name",
     "a non-empty one-line name of at most 40 characters", r"'link\\ntwo'"),
    ("long-link-name", _set("links[1].name", "l" * 41), "robot.links[1].name",
     "a non-empty one-line name of at most 40 characters", "'l+'"),
    ("duplicate-link-name", _set("links[1].name", "link1"), "robot.links[1].name",
     r"a name no other link has \(links\[0\] is 'link1' too\)", "'link1'"),
    ("empty-robot-name", _set("name", " "), "robot.name", "a non-empty one-line name", "' '"),
    # YAML 1.2 as a user means it
    ("duplicate-key", _text(TABLE1.read_text().replace("    mass: 300 ", "    mass: 300\n    mass: 30 ")),
     "robot.base.mass", "each key once in a mapping", r"'mass' again at line 8 \(first at line 7\)"),
    ("mass-sexagesimal", _text(TABLE1.read_text().replace("    mass: 300 ", "    mass: 1:30 ")), "robot.base.mass",
     r"a number in \[0\.001, 1e\+07\] kg", r"'1:30' \(a string: YAML 1.2 has no base-60 numbers\)"),
    ("mass-hex", _text(TABLE1.read_text().replace("    mass: 300 ", "    mass: 0x1e ")), "robot.base.mass",
     r"a number in \[0\.001, 1e\+07\] kg", r"'0x1e' \(a hexadecimal integer; write numbers in decimal\)"),
    ("deep-nesting", _text("robot: " + "[" * 100 + "]" * 100 + "\n"), "<file>",
     "mappings and lists nested at most 64 deep", "deeper nesting at line 1"),
    ("binary-file", _text("robot:\x00\n"), "<file>", "UTF-8 text", r"a NUL byte at line 1"),
    # the file itself
    ("root-not-mapping", _text("- 1\n- 2\n"), "<root>", "a mapping", r"\[1, 2\]"),
    ("yaml-syntax", _text("robot:\n  base: {mass: 300, inertia: [1, 2\n"), "<file>", "valid YAML",
     r"a YAML syntax error at line 3, column 1"),
    ("yaml-tab-indent", _text("robot:\n\tbase: 1\n"), "<file>", "valid YAML", r"a YAML syntax error at line 2"),
]

#: Rules that only a problem file has: (id, edit, key, expected, got).
PROBLEM_CASES = [
    ("unknown-section", lambda d: d.update(controler={"kp": 1}), "controler", r"a known section \(robot, .*\)",
     r"'controler'"),
    ("missing-robot", lambda d: d.pop("robot"), "robot", "this required key", "nothing"),
]


def write_case(tmp_path: Path, case_id: str, edit) -> Path:
    """Write the Table 1 file with ``edit`` applied to ``tmp_path/<case_id>.yaml``."""
    data = copy.deepcopy(TABLE1_DATA)
    out = edit(data)
    path = tmp_path / f"{case_id}.yaml"
    path.write_text(out if isinstance(out, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def message_pattern(path: Path | str, key: str, expected: str, got: str) -> str:
    """Regex of the whole one-line message "FILE: KEY: expected X, got Y"."""
    return rf"^{re.escape(str(path))}: {re.escape(key)}: expected {expected}.*, got {got}"
