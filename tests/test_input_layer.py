"""The input layer through the CLI: every hostile file of issue 9 is one line on stderr and exit 2.

Each bad-input row writes the shipped files into a temporary directory, damages one of them and
runs a command in-process; it must exit 2 with exactly one line on stderr (``preimpact: error:
FILE: KEY: expected X, got Y``), nothing on stdout and no traceback. The rows at the end are valid
inputs that older loaders misread: they must work.
"""

from __future__ import annotations

import json
import re
import contextlib
import shutil
import signal
from pathlib import Path

import pytest

from dynamics import ConfigError, load_robot
from dynamics.errors import excerpt
from dynamics.schema import MAX_DEPTH, MAX_YAML_BYTES, RANGES, Node, parse_yaml
from planner.cli import main

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
SHIPPED = ("table1_planar.yaml", "table1_plan.yaml", "table1_analyze.yaml", "table1_simulate.yaml")


@pytest.fixture
def files(tmp_path):
    """The shipped robot and problem files, copied into ``tmp_path``."""
    for name in SHIPPED:
        shutil.copy(PROBLEMS / name, tmp_path / name)
    return tmp_path


@contextlib.contextmanager
def no_hang(seconds: int = 60):
    """Fail, rather than hang the suite, if the work inside does not end within ``seconds``.

    A guard against work that grows with what the input would expand to (an alias bomb, 2^10000
    leaves, 100 000 brackets), not a speed claim: the bounded code answers in milliseconds."""
    def _expired(signum, frame):
        raise AssertionError(f"still running after {seconds} s: the work is not bounded")

    old = signal.signal(signal.SIGALRM, _expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def edit(path: Path, old: str, new: str, count: int = 1) -> Path:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, count))
    return path


def run(argv, capsys):
    code = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def assert_one_line_error(code, out, err, pattern):
    assert code == 2, err
    assert out == ""
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err
    assert err.startswith("preimpact: error: "), err
    assert re.search(pattern, err), err
    assert len(err) < 600, err  # a short excerpt, never a whole file or a huge repr


# --------------------------------------------------------------------- damaged files
def _binary(d):
    (d / "bin.yaml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe")
    return d / "bin.yaml"


def _utf16_bom(d):
    (d / "u16.yaml").write_bytes((PROBLEMS / "table1_planar.yaml").read_text().encode("utf-16"))
    return d / "u16.yaml"


def _utf16_no_bom(d):
    (d / "u16le.yaml").write_bytes((PROBLEMS / "table1_planar.yaml").read_text().encode("utf-16-le"))
    return d / "u16le.yaml"


def _latin1(d):
    (d / "latin1.yaml").write_bytes("robot:\n  name: caf\xe9\n".encode("latin-1"))
    return d / "latin1.yaml"


def _nested_lists(d):
    (d / "deep.yaml").write_text("robot: " + "[" * 20000 + "]" * 20000 + "\n")
    return d / "deep.yaml"


def _nested_maps(d):
    (d / "deep.yaml").write_text("robot: " + "{a: " * 20000 + "1" + "}" * 20000 + "\n")
    return d / "deep.yaml"


def _nested_block(d):
    (d / "deep.yaml").write_text("robot:\n" + "".join(" " * i + "- \n" for i in range(1, 200)))
    return d / "deep.yaml"


def _huge(d):
    (d / "huge.yaml").write_text("# " + "x" * MAX_YAML_BYTES + "\nrobot: {}\n")
    return d / "huge.yaml"


def _empty(d):
    (d / "empty.yaml").write_text("")
    return d / "empty.yaml"


def _directory(d):
    (d / "dir.yaml").mkdir()
    return d / "dir.yaml"


def _yaml11(d):
    (d / "y11.yaml").write_text("%YAML 1.1\n---\n" + (PROBLEMS / "table1_planar.yaml").read_text())
    return d / "y11.yaml"


def _two_documents(d):
    (d / "two.yaml").write_text((PROBLEMS / "table1_planar.yaml").read_text() + "---\nrobot: {}\n")
    return d / "two.yaml"


def _python_tag(d):
    (d / "tag.yaml").write_text("robot: !!python/object/apply:os.system ['true']\n")
    return d / "tag.yaml"


#: (id, make(dir) -> file, regex of the message after "preimpact: error: ")
FILE_CASES = [
    ("binary", _binary, r"bin.yaml: <file>: expected UTF-8 text, got byte 0x89 at line 1 that is not UTF-8"),
    ("utf16-bom", _utf16_bom, r"u16.yaml: <file>: expected UTF-8 text, got a UTF-16 file \(byte-order mark\)"),
    ("utf16-no-bom", _utf16_no_bom, r"u16le.yaml: <file>: expected UTF-8 text, got a NUL byte at line 1"),
    ("latin1", _latin1, r"latin1.yaml: <file>: expected UTF-8 text, got byte 0xe9 at line 2"),
    ("20000-nested-lists", _nested_lists,
     rf"deep.yaml: <file>: expected mappings and lists nested at most {MAX_DEPTH} deep, got deeper nesting"),
    ("20000-nested-maps", _nested_maps,
     rf"deep.yaml: <file>: expected mappings and lists nested at most {MAX_DEPTH} deep, got deeper nesting"),
    ("deep-block-lists", _nested_block,
     rf"deep.yaml: <file>: expected mappings and lists nested at most {MAX_DEPTH} deep, got deeper nesting at line"),
    ("too-large", _huge, rf"huge.yaml: <file>: expected a file of at most {MAX_YAML_BYTES // 1024} KiB, got a larger file"),
    ("empty", _empty, r"empty.yaml: <root>: expected a mapping, got None"),
    ("directory", _directory, r"dir.yaml: <file>: expected a readable YAML file, got a directory"),
    ("missing", lambda d: d / "absent.yaml", r"absent.yaml: <file>: expected a readable YAML file, got no such file"),
    ("device", lambda d: Path("/dev/zero"),
     r"/dev/zero: <file>: expected a readable YAML file, got a special file \(device, pipe or socket\)"),
    ("yaml-1.1-directive", _yaml11,
     r"y11.yaml: <file>: expected YAML 1.2 \(no %YAML directive needed\), got a %YAML 1.1 directive at line 1"),
    ("two-documents", _two_documents, r"two.yaml: <file>: expected valid YAML, got a YAML syntax error at line"),
    ("python-tag", _python_tag, r"tag.yaml: <file>: expected valid YAML, got a YAML syntax error at line 1"),
]

COMMANDS = {
    "check": lambda f, d: ["check", f],
    "analyze": lambda f, d: ["analyze", f],
    "plan": lambda f, d: ["plan", f, "--stage1-only"],
    "simulate": lambda f, d: ["simulate", f],
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("case_id, make, pattern", FILE_CASES, ids=[c[0] for c in FILE_CASES])
def test_damaged_file_through_every_command(files, capsys, command, case_id, make, pattern):
    path = make(files)
    code, out, err = run(COMMANDS[command](path, files), capsys)
    assert_one_line_error(code, out, err, pattern)


@pytest.mark.parametrize("case_id, make, pattern", FILE_CASES[:8], ids=[c[0] for c in FILE_CASES[:8]])
def test_damaged_figure_file_in_reproduce(files, tmp_path_factory, capsys, case_id, make, pattern):
    problems = tmp_path_factory.mktemp("figures")
    path = make(files)
    shutil.copy(path, problems / "fig.yaml")
    code, out, err = run(["reproduce", "--problems", problems, "--out", tmp_path_factory.mktemp("out")], capsys)
    assert_one_line_error(code, out, err, pattern.replace(path.name, "fig.yaml"))


def _plan_binary(d):
    (d / "binary.json").write_bytes(b"\x00\x01\x02\xff\xfe\xfd" * 50)
    return d / "binary.json"


def _plan_utf16(d):
    (d / "u16.json").write_bytes(json.dumps({"stage1": {}}).encode("utf-16"))
    return d / "u16.json"


def _plan_deep(d):
    (d / "deep.json").write_text('{"stage1": ' + "[" * 20000 + "]" * 20000 + "}")
    return d / "deep.json"


def _plan_big_int(d):
    (d / "big.json").write_text('{"stage1": {"pose": {"q_rad": [0, 0, 0, 0, 0]}, "contact": {"s_m": '
                                + "9" * 5000 + "}}}")
    return d / "big.json"


_REAL_PLAN: dict = {}


def _real_plan() -> dict:
    """A ``plan --stage1-only`` result of the shipped Table 1 plan problem (computed once)."""
    if not _REAL_PLAN:
        from planner.planning import plan  # noqa: PLC0415

        _REAL_PLAN.update(plan(PROBLEMS / "table1_plan.yaml", stage1_only=True).to_dict())
    return json.loads(json.dumps(_REAL_PLAN))


def _plan_nan_q(d):
    doc = _real_plan()
    doc["stage1"]["q"]["base_theta_rad"] = float("nan")
    (d / "nan.json").write_text(json.dumps(doc))          # json writes NaN, which load_json reads
    return d / "nan.json"


def _plan_bad_s(d):
    doc = _real_plan()
    doc["stage1"]["contact_s_m"] = 1e308
    (d / "result.json").write_text(json.dumps(doc))
    return d / "result.json"


def _plan_list(d):
    (d / "list.json").write_text("[1, 2, 3]")
    return d / "list.json"


PLAN_CASES = [
    ("binary", _plan_binary, r"binary.json: <file>: expected UTF-8 text, got a NUL byte|binary.json: <file>: "
                             r"expected UTF-8 text, got byte"),
    ("utf16", _plan_utf16, r"u16.json: <file>: expected UTF-8 text, got a UTF-16 file"),
    ("20000-nested", _plan_deep, rf"deep.json: <file>: expected JSON nested at most {MAX_DEPTH} deep"),
    ("5000-digit-integer", _plan_big_int, r"big.json: <file>: expected valid JSON, got an unreadable value"),
    ("nan-coordinate", _plan_nan_q, r"nan.json: stage1.q: expected 5 finite numbers"),
    ("s_m-1e308", _plan_bad_s, r"result.json: stage1.contact_s_m: expected a number in \[0, 1\] m, got 1e\+308"),
    ("not-a-mapping", _plan_list, r"list.json: kind: expected a preimpact plan result \(kind plan\), got a JSON list"),
    ("directory", lambda d: d, r": <file>: expected a readable plan result .*, got a directory"),
]


@pytest.mark.parametrize("case_id, make, pattern", PLAN_CASES, ids=[c[0] for c in PLAN_CASES])
def test_bad_plan_result_for_simulate(files, capsys, case_id, make, pattern):
    plan = make(files)
    code, out, err = run(["simulate", files / "table1_simulate.yaml", "--plan", plan, "--controller", "free"],
                         capsys)
    assert_one_line_error(code, out, err, pattern)
    assert "table1_simulate.yaml" not in err  # the plan result is to blame, not the simulation file


# --------------------------------------------------------------------- damaged values
ROBOT = "table1_planar.yaml"
LINK1_MASS = "      mass: 30           # kg"
BASE_MASS = "    mass: 300            # kg"

#: (id, file, old text, new text, command, regex). ``command`` is check, plan, analyze or simulate.
VALUE_CASES = [
    ("duplicate-key", ROBOT, BASE_MASS, BASE_MASS + "\n    mass: 400", "check",
     r"robot.base.mass: expected each key once in a mapping, got 'mass' again at line 8 \(first at line 7\)"),
    ("duplicate-section", "table1_plan.yaml", "horizon:", "solver: {}\nhorizon:", "check",
     r"table1_plan.yaml: solver: expected each key once in a mapping, got 'solver' again at line \d+ \(first at line \d+\)"),
    ("mass-sexagesimal", ROBOT, BASE_MASS, "    mass: 1:30", "check",
     r"robot.base.mass: expected a number in \[0.001, 1e\+07\] kg, got '1:30' \(a string: YAML 1.2 has no "
     r"base-60 numbers\)"),
    ("mass-hex", ROBOT, BASE_MASS, "    mass: 0x1e", "check",
     r"robot.base.mass: expected a number in \[0.001, 1e\+07\] kg, got '0x1e' \(a hexadecimal integer; write "
     r"numbers in decimal\)"),
    ("mass-octal", ROBOT, BASE_MASS, "    mass: 0o17", "check", r"got '0o17' \(an octal integer"),
    ("mass-underscores", ROBOT, BASE_MASS, "    mass: 3_00", "check", r"got '3_00' \(an integer with digit separators"),
    ("mass-400-digits", ROBOT, BASE_MASS, "    mass: " + "7" * 400, "check",
     r"robot.base.mass: expected a number in \[0.001, 1e\+07\] kg, got '7{20,}\.\.\.7+' \(an integer of 400 digits\)"),
    ("base-mass-1e308", ROBOT, BASE_MASS, "    mass: 1e308", "check",
     r"robot.base.mass: expected a number in \[0.001, 1e\+07\] kg, got 1e\+308"),
    ("base-mass-inf", ROBOT, BASE_MASS, "    mass: .inf", "check",
     r"robot.base.mass: expected a finite number in \[0.001, 1e\+07\] kg, got inf"),
    ("link-mass-1e-300", ROBOT, LINK1_MASS, "      mass: 1e-300", "check",
     r"robot.links\[0\].mass: expected a number in \[0.001, 1e\+07\] kg, got 1e-300"),
    ("link-mass-1e-10", ROBOT, LINK1_MASS, "      mass: 1e-10", "check",
     r"robot.links\[0\].mass: expected a number in \[0.001, 1e\+07\] kg, got 1e-10"),
    ("mass-date", ROBOT, LINK1_MASS, "      mass: 2001-12-14", "check",
     r"robot.links\[0\].mass: expected a number in .* kg, got '2001-12-14'"),
    ("joint-limits-1000", ROBOT, "joint_limits_deg: [-180, 180]", "joint_limits_deg: [-1000, 1000]", "check",
     r"robot.links\[0\].joint_limits_deg\[0\]: expected a number in \[-360, 360\] deg, got -1000"),
    ("thrust-limit-on-wheel-base", ROBOT, "    wheel_torque_limit: 50   # N m",
     "    wheel_torque_limit: 50\n    thrust_limit: 20", "check",
     r"robot.base.thrust_limit: expected no thrust_limit key unless actuation is thrusters \(this base's "
     r"actuation is reaction_wheel\), got 20"),
    ("wheel-limit-on-free-base", ROBOT, "actuation: reaction_wheel", "actuation: free", "check",
     r"robot.base.wheel_torque_limit: expected no wheel_torque_limit key unless actuation is reaction_wheel"),
    ("wheel-limit-on-thrusters", ROBOT, "actuation: reaction_wheel", "actuation: thrusters", "check",
     r"robot.base.wheel_torque_limit: expected no wheel_torque_limit key unless actuation is reaction_wheel"),
    ("empty-link-name", ROBOT, "name: link1", "name: ''", "check",
     r"robot.links\[0\].name: expected a non-empty one-line name of at most 40 characters, got ''"),
    ("blank-link-name", ROBOT, "name: link1", "name: '   '", "check",
     r"robot.links\[0\].name: expected a non-empty one-line name"),
    ("multi-line-link-name", ROBOT, "name: link1", 'name: "link\\none"', "check",
     r"robot.links\[0\].name: expected a non-empty one-line name of at most 40 characters, got 'link\\none'"),
    ("long-link-name", ROBOT, "name: link1", "name: " + "x" * 300, "check",
     r"robot.links\[0\].name: expected a non-empty one-line name of at most 40 characters, got 'x+\.\.\.x+'"),
    ("duplicate-link-name", ROBOT, "name: link2", "name: link1", "check",
     r"robot.links\[1\].name: expected a name no other link has \(links\[0\] is 'link1' too\), got 'link1'"),
    ("robot-name-multiline", ROBOT, "name: table1_planar", 'name: "a\\tb"', "check",
     r"robot.name: expected a non-empty one-line name"),
    ("yes-is-a-string", "table1_simulate.yaml", "saturate: true", "saturate: yes", "check",
     r"simulation.saturate: expected true or false, got 'yes'"),
    ("target-point-1e308", "table1_plan.yaml", "point_m: [1.194338, 1.529590]", "point_m: [1.0e+308, 0]", "plan",
     r"table1_plan.yaml: target.point_m\[0\]: expected a number in \[-10000, 10000\] m, got 1e\+308"),
    ("target-point-1e308-check", "table1_plan.yaml", "point_m: [1.194338, 1.529590]", "point_m: [1.0e+308, 0]", "check",
     r"table1_plan.yaml: target.point_m\[0\]: expected a number in \[-10000, 10000\] m, got 1e\+308"),
    ("horizon-intervals-negative", "table1_plan.yaml", "intervals: 30", "intervals: -5", "check",
     r"table1_plan.yaml: horizon.intervals: expected an integer >= 2, got -5"),
    ("horizon-intervals-float", "table1_plan.yaml", "intervals: 30", "intervals: 30.0", "check",
     r"horizon.intervals: expected an integer .*\(written without a decimal point\), got 30.0"),
    ("impulse-1e300-in-file", "table1_plan.yaml", "impulse_Ns: 1.0 ", "impulse_Ns: 1e300 ", "check",
     r"table1_plan.yaml: impact.impulse_Ns: expected a number in \[1e-09, 1e\+06\] N s, got 1e\+300"),
    ("wheel-limit-with-free-problem-base", "table1_plan.yaml", "actuation: reaction_wheel",
     "actuation: free\nlimits:\n  wheel_torque_limit_Nm: 10", "check",
     r"limits.wheel_torque_limit_Nm: expected no wheel_torque_limit_Nm key unless the base has a reaction wheel"),
    ("analysis-section", "table1_analyze.yaml", "omega_bound: 0.4 ", "omega_bound: 7 ", "check",
     r"table1_analyze.yaml: analysis.omega_bound: expected a number in \[1e-09, 1\] \(Omega~ bound\), got 7"),
    ("analyze-impact-in-check", "table1_analyze.yaml", "angle_deg: 90.0", "angle_deg: 1e308", "check",
     r"table1_analyze.yaml: impact.angle_deg: expected a number in \[-360, 360\] deg, got 1e\+308"),
    ("simulation-in-check", "table1_simulate.yaml", "t_end: 0.8 ", "t_end: -1 ", "check",
     r"table1_simulate.yaml: simulation.t_end: expected a number in \[1e-09, .*\] s, got -1"),
    ("controllers-in-check", "table1_simulate.yaml", "wn: 5.0 ", "wn: -5.0 ", "check",
     r"table1_simulate.yaml: controllers.ctc.wn: expected a number in \[1e-09, 1e\+12\] rad/s, got -5.0"),
    ("controllers-duplicate-run", "table1_simulate.yaml", "run: [free, ic2]", "run: [free, free]", "check",
     r"controllers.run: expected a list of distinct controller names, got \['free', 'free'\]"),
    ("friction-stiction-full-key", "table1_simulate.yaml", "saturate: true",
     "saturate: true\n  friction: {model: lugre, coulomb: 2.0, stiction: 1.0}", "simulate",
     r"table1_simulate.yaml: simulation.friction.stiction: expected a static level >= coulomb \(2 N m\) in N m, "
     r"got 1.0"),
    ("friction-key-of-other-model", "table1_simulate.yaml", "saturate: true",
     "saturate: true\n  friction: {model: smooth, sigma0: 1.0}", "check",
     r"simulation.friction.sigma0: expected no sigma0 key for friction model smooth \(it uses coulomb, viscous, "
     r"eps, compensation\)"),
    ("direction-and-angle", "table1_simulate.yaml", "  angle_deg: 90 ", "  angle_deg: 90\n  direction: [0, 1] ",
     "check", r"impact.direction: expected either angle_deg or direction, not both"),
    ("contact-keys-on-pulse", "table1_simulate.yaml", "  frame: space",
     "  frame: space\n  target: {mass_kg: 10, inertia_kgm2: 1, position_m: [1, 1]}", "check",
     r"impact.target: expected no target key for impact type pulse"),
    ("simulation-q-outside-limits", "table1_simulate.yaml", "q_deg: [-90, 90] ", "q_deg: [-90, 175] ", "check",
     r"state.q_deg\[1\]: expected an angle within joint joint2's limits \[-170, 170\] deg, got 175"),
    ("robot-is-this-file", "table1_plan.yaml", "robot: table1_planar.yaml", "robot: table1_plan.yaml", "check",
     r"table1_plan.yaml: robot: expected the path of a robot file relative to this file, got 'table1_plan.yaml' "
     r"\(a cycle: it leads back to this file itself\)"),
    ("robot-missing", "table1_plan.yaml", "robot: table1_planar.yaml", "robot: robots/nowhere.yaml", "plan",
     r"table1_plan.yaml: robot: expected the path of a robot file relative to this file, got "
     r"'robots/nowhere.yaml' \(no such file"),
    ("robot-dot", "table1_plan.yaml", "robot: table1_planar.yaml", "robot: .", "check",
     r"table1_plan.yaml: robot: expected the path of a robot file relative to this file, got '.' \(a directory\)"),
    ("robot-empty-string", "table1_plan.yaml", "robot: table1_planar.yaml", 'robot: ""', "check",
     r"table1_plan.yaml: robot: expected the path of a robot file relative to this file \(or an inline robot "
     r"mapping\), got ''"),
    ("robot-etc-passwd", "table1_plan.yaml", "robot: table1_planar.yaml", "robot: /etc/passwd", "check",
     r"table1_plan.yaml: robot: expected the path of a robot file \(a YAML mapping with a robot: key\), got "
     r"'/etc/passwd' \("),
    ("unknown-key-long", ROBOT, BASE_MASS, BASE_MASS + "\n    " + "k" * 500 + ": 1", "check",
     r"robot.base.'k+\.\.\.k+': expected one of the known keys here \(.*\), got unknown key 'k+\.\.\.k+'"),
]


@pytest.mark.parametrize("case_id, name, old, new, command, pattern", VALUE_CASES, ids=[c[0] for c in VALUE_CASES])
def test_bad_value_is_one_line(files, capsys, case_id, name, old, new, command, pattern):
    path = edit(files / name, old, new)
    argv = {"check": ["check", path], "plan": ["plan", path, "--stage1-only"], "analyze": ["analyze", path],
            "simulate": ["simulate", path, "--controller", "free"]}[command]
    code, out, err = run(argv, capsys)
    assert_one_line_error(code, out, err, pattern)


@pytest.mark.parametrize("section, pattern", [
    ("simulation", r"s.yaml: simulation: expected a mapping, got None"),
    ("contact", r"s.yaml: target: expected a target section \(point_m, normal, approach_speed_m_s\), got nothing"),
    ("figure", r"s.yaml: figure: expected a figure section \(id and its keys\), got nothing"),
    ("impact", r"s.yaml: impact: expected an impact section .*, got nothing"),
])
def test_empty_section_in_check(files, capsys, section, pattern):
    path = files / "s.yaml"
    path.write_text(f"robot: table1_planar.yaml\n{section}:\n")
    code, out, err = run(["check", path], capsys)
    assert_one_line_error(code, out, err, pattern)


# --------------------------------------------------------------------- command-line values
OPTION_CASES = [
    (["--impulse", "1e300"], r"<command line>: --impulse: expected a number in \[1e-09, 1e\+06\] N s, got 1e\+300"),
    (["--angle-deg", "1e308"], r"<command line>: --angle-deg: expected a number in \[-360, 360\] deg, got 1e\+308"),
    (["--impulse", "1e-300"], r"<command line>: --impulse: expected a number in \[1e-09, 1e\+06\] N s, got 1e-300"),
    (["--impulse", "1e400"], r"<command line>: --impulse: expected a number, got '1e400'"),
    (["--q-deg", "0,1e308"], r"<command line>: --q-deg\[1\]: expected a number in \[-360, 360\] deg, got 1e\+308"),
    (["--point", "1e300"], r"<command line>: --point: expected a number in \[-100, 100\] m, got 1e\+300"),
]


@pytest.mark.parametrize("argv, pattern", OPTION_CASES, ids=[" ".join(a) for a, _ in OPTION_CASES])
def test_bad_option_value_is_one_line(files, capsys, argv, pattern):
    code, out, err = run(["analyze", files / "table1_analyze.yaml", *argv], capsys)
    assert_one_line_error(code, out, err, pattern)


# --------------------------------------------------------------------- alias bombs
def _bomb(levels: int = 9) -> str:
    lines = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    return "\n".join(lines) + "\n"


def test_alias_bomb_as_base_mass_is_short_and_fast(files, capsys):
    """10^9 values if expanded: rejected from the composed graph in well under a second, in one short line."""
    path = files / "table1_planar.yaml"
    text = path.read_text().replace(BASE_MASS, "    mass: *a8")
    path.write_text("bomb:\n" + "".join("  " + ln + "\n" for ln in _bomb().splitlines()) + text)
    with no_hang():  # the check is linear in the file, not in the expansion
        code, out, err = run(["check", path], capsys)
    assert_one_line_error(code, out, err, r"table1_planar.yaml: bomb.a\d: expected at most 200000 values after "
                                          r"expanding aliases, got more \(from line \d+; an alias bomb\?\)")


def test_small_alias_is_read_and_its_error_is_short(files, capsys):
    """An alias under the limit is expanded as YAML says; a mass that is a big list quotes an excerpt."""
    big = "[&x [" + ", ".join(str(i) for i in range(1000)) + "], " + ", ".join(["*x"] * 100) + "]"
    path = edit(files / "table1_planar.yaml", BASE_MASS, "    mass: " + big)
    code, out, err = run(["check", path], capsys)
    assert_one_line_error(code, out, err, r"robot.base.mass: expected a number in \[0.001, 1e\+07\] kg, got "
                                          r"\[\[0, 1, 2, 3, 4, 5, \.\.\.\], \[0, 1, ")


def test_recursive_alias(files, capsys):
    path = edit(files / "table1_planar.yaml", BASE_MASS, "    mass: &m [1, *m]")
    code, out, err = run(["check", path], capsys)
    assert_one_line_error(code, out, err, r"robot.base.mass\[1\]: expected a value, got a recursive alias at line 7")


# --------------------------------------------------------------------- valid inputs once misread
def test_exponent_without_a_dot_is_a_number(files, capsys):
    """YAML 1.1 read ``5e1`` as a string; YAML 1.2 reads it as 50."""
    path = edit(files / "table1_planar.yaml", "    inertia: 50  ", "    inertia: 5e1  ")
    assert load_robot(path).base.inertia == 50.0
    code, out, err = run(["check", path], capsys)
    assert code == 0 and err == "" and "inertia 50 kg m^2" in out


def test_redefined_anchor_is_valid_and_silent(files, capsys):
    """YAML 1.2 allows an anchor to be defined again (the latest wins); nothing is printed for it."""
    path = edit(files / "table1_planar.yaml", BASE_MASS, "    mass: &a 300")
    edit(path, LINK1_MASS, "      mass: &a 30")
    code, out, err = run(["check", path], capsys)
    assert code == 0 and err == "" and "mass 300 kg" in out


def test_merge_keys_and_small_aliases_work(files):
    """YAML merge keys and aliases are part of the input language: two links sharing their numbers."""
    path = files / "table1_planar.yaml"
    link2 = "    - <<: *link\n      name: link2\n      joint_limits_deg: [-170, 170]\n"
    text = path.read_text().replace("    - name: link1\n", "    - &link\n      name: link1\n")
    text = text[: text.index("    - name: link2")] + link2
    path.write_text(text)
    robot = load_robot(path)
    assert robot.links[1].mass == robot.links[0].mass == 30 and robot.links[1].name == "link2"


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_files_pass_check(capsys, name):
    code, out, err = run(["check", PROBLEMS / name], capsys)
    assert code == 0 and err == "", err
    assert out.splitlines()[-1].startswith("checked: robot")


def test_check_reports_each_section_it_validated(capsys):
    code, out, _ = run(["check", PROBLEMS / "table1_simulate.yaml"], capsys)
    assert code == 0 and out.splitlines()[-1] == "checked: robot; simulation; controllers"
    code, out, _ = run(["check", PROBLEMS / "paper" / "fig11.yaml"], capsys)
    assert code == 0 and out.splitlines()[-1] == "checked: robot; figure (fig11)"


# --------------------------------------------------------------------- the layer's own rules
def test_excerpt_is_bounded_without_building_the_whole_repr():
    nested = [1]
    for _ in range(10_000):
        nested = [nested] * 2           # 2^10000 leaves if expanded
    with no_hang():
        text = excerpt(nested)
    assert len(text) <= 120
    assert len(excerpt("x" * 10**6)) <= 60 and len(excerpt(10**400)) <= 60


def test_message_is_one_line_whatever_the_value():
    err = ConfigError("f.yaml", "k", "a number", "line one\nline two\r\x1b[31m")
    assert "\n" not in str(err) and "\x1b" not in str(err) and "\r" not in str(err)


def test_file_bounds_are_documented_in_the_readme():
    readme = (ROOT / "README.md").read_text()
    assert f"at most {MAX_YAML_BYTES // 1024} KiB (YAML)" in readme
    assert f"nest at most {MAX_DEPTH} deep" in readme


def test_flow_nesting_is_rejected_before_parsing():
    """The scanner's work grows with the square of the flow depth: 100 000 brackets are refused at once."""
    with no_hang(), pytest.raises(ConfigError, match=rf"expected mappings and lists nested at most {MAX_DEPTH} deep"):
        parse_yaml("a: " + "[" * 100_000 + "]" * 100_000, "f.yaml")
    # brackets inside quotes and comments are text
    assert parse_yaml("a: '" + "[" * 100 + "'\n# " + "{" * 100 + "\nb: [1, [2]]\n", "f.yaml")["b"] == [1, [2]]


def test_every_range_is_documented_once_in_the_readme():
    """One table in code (schema.RANGES), one in README.md: same kinds, units and bounds."""
    readme = (ROOT / "README.md").read_text()
    for kind, q in RANGES.items():
        row = f"| `{kind}` | {q.unit} | {q.lo:g} .. {q.hi:g} |"
        assert readme.count(row) == 1, row


@pytest.mark.parametrize("text, expected", [
    ("a: 1e308", 1e308), ("a: 1e-10", 1e-10), ("a: 1.5e3", 1500.0), ("a: -2", -2), ("a: .5", 0.5),
    ("a: 1:30", "1:30"), ("a: yes", "yes"), ("a: ~", None), ("a: 2001-12-14", "2001-12-14"),
])
def test_yaml_12_scalars(text, expected):
    assert parse_yaml(text, "f.yaml")["a"] == expected


def test_literal_numbers_name_their_notation():
    for text, why in (("0x1e", "hexadecimal"), ("0o17", "octal"), ("0b101", "binary"), ("1_000", "separators")):
        value = parse_yaml(f"a: {text}", "f.yaml")["a"]
        with pytest.raises(ConfigError, match=rf"f.yaml: a: expected a number in .* kg, got '{text}' \(.*{why}"):
            Node(value, "f.yaml", "a").number("mass")
