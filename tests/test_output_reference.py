"""Every key a command emits is in README.md's output reference, with one name per quantity.

Each command runs on the shipped problems; its JSON is flattened into dotted key paths
(list items as ``[]``), its CSV headers into column names, and each must match a key of
the reference table of that command's README section (``## Outputs`` -> ``### `cmd```),
where robot-dependent parts are written ``<joint>``, ``<link>``, ``<actuator>``,
``<q_key>``, ``<v_key>``, ``<controller>``, ``<guideline>``, ``<axis>``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from planner.cli import main
from planner.controllers import CONTROLLERS as SIMULATE_CONTROLLERS
from planner.spatial_controllers import CONTROLLERS as SPATIAL_CONTROLLERS

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
README = (ROOT / "README.md").read_text()

GUIDELINES = ("normal_links", "normal_impact", "cop", "joint_at_cop", "omega_bound", "base_jump", "base_rate_jump")
#: Controller names: analyze's joint modes and every simulate controller (the ic2 variants too).
CONTROLLERS = ("free", "locked", "pd", "ctc", "ic2", "ls", *SIMULATE_CONTROLLERS, *SPATIAL_CONTROLLERS)
#: Names that must not appear as keys any more (one name per quantity: VOCAB).
BANNED = re.compile(r"(^|\.)(omega|T|s|base_dv|theta_b|x_b|y_b|q_\d+|q\d+|q_link\d+|dq_link\d+|"
                    r"peak_impact|actuator_impulses)$")


def section(title: str) -> str:
    """The README text of ``### `title``` under ``## Outputs`` (up to the next heading of level <= 3)."""
    out = README.split("\n## Outputs", 1)[1]
    m = re.search(rf"^### `{re.escape(title)}`.*?$(.*?)(?=^##? |^### |\Z)", out, re.MULTILINE | re.DOTALL)
    assert m, f"README.md has no '### `{title}`' section under '## Outputs'"
    return m.group(1)


def documented(title: str) -> list[str]:
    """The keys of the reference tables of a section: backticked names in each row's first cell."""
    keys = []
    for line in section(title).splitlines():
        if line.startswith("|") and not set(line) <= set("|- "):
            first = line.split("|")[1]
            keys += re.findall(r"`([^`]+)`", first)
    return keys


def _alternation(names) -> str:
    return "(?:" + "|".join(re.escape(n) for n in sorted(set(names), key=len, reverse=True)) + ")"


def patterns(keys: list[str], robot) -> list[re.Pattern]:
    subs = {"<joint>": robot.joint_names, "<link>": robot.link_names, "<actuator>": robot.actuator_names,
            "<q_key>": robot.q_keys, "<v_key>": robot.v_keys, "<controller>": CONTROLLERS,
            "<guideline>": GUIDELINES, "<axis>": ("x", "y", "z"),
            "<actuator_key>": tuple(a.key for a in robot.actuators)}
    out = []
    for k in keys:
        rx = re.escape(k)
        for ph, names in subs.items():
            rx = rx.replace(re.escape(ph), _alternation(names))
        out.append(re.compile(rx + r"\Z"))
    return out


def flatten(obj, prefix: str = "") -> list[str]:
    """Dotted key paths of a JSON document: every mapping key, ``[]`` for list items."""
    out = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            path = f"{prefix}.{k}" if prefix else str(k)
            out.append(path)
            out += flatten(v, path)
    elif isinstance(obj, list):
        for item in obj:
            if isinstance(item, (dict, list)):
                out += flatten(item, f"{prefix}[]")
    return list(dict.fromkeys(out))


def run_json(argv: list[str], capsys) -> dict:
    rc = main(argv)
    captured = capsys.readouterr()
    assert rc in (0, 3), f"{argv} exited {rc}: {captured.err[:400]}"
    return json.loads(captured.out)


def check_keys(title: str, emitted: list[str], robot) -> None:
    pats = patterns(documented(title), robot)
    missing = [k for k in emitted if not any(p.match(k) for p in pats)]
    assert not missing, f"README '### `{title}`' does not list {len(missing)} emitted keys: {missing[:15]}"
    banned = [k for k in emitted if BANNED.search(k)]
    assert not banned, f"{title}: keys with an old or ambiguous name: {banned[:10]}"


def _robot(problem: Path):
    from planner.config import load_problem  # noqa: PLC0415

    return load_problem(problem).robot


def _header(doc: dict, kind: str) -> None:
    assert doc["schema_version"] == 1 and doc["kind"] == kind and doc["preimpact_version"]


@pytest.mark.parametrize("name", ["table1_analyze.yaml", "spatial_iiwa_analyze.yaml", "spatial_puma_analyze.yaml"])
def test_analyze_keys_are_documented(name, capsys):
    """Planar and spatial analyze emit only keys of README "Outputs / analyze"."""
    doc = run_json(["analyze", str(PROBLEMS / name), "--json"], capsys)
    _header(doc, "analysis")
    check_keys("analyze", flatten(doc), _robot(PROBLEMS / name))


@pytest.mark.parametrize("name", ["table1_plan.yaml", "table1_simulate.yaml", "spatial_iiwa_analyze.yaml"])
def test_check_keys_are_documented(name, capsys):
    doc = run_json(["check", str(PROBLEMS / name), "--json"], capsys)
    _header(doc, "check")
    check_keys("check", flatten(doc), _robot(PROBLEMS / name))


def test_reproduce_keys_and_columns_are_documented(tmp_path, capsys):
    doc = run_json(["reproduce", "--out", str(tmp_path), "--only", "table1,fig11", "--json"], capsys)
    _header(doc, "reproduce")
    robot = _robot(PROBLEMS / "table1_planar.yaml")
    check_keys("reproduce", flatten(doc), robot)
    for csv in sorted(tmp_path.glob("*.csv")):
        check_keys("reproduce", csv.read_text().splitlines()[0].split(","), robot)


@pytest.mark.parametrize("name", ["table1_plan.yaml", "table1_tip.yaml", "infeasible_bound.yaml"])
def test_plan_keys_and_trajectory_columns_are_documented(name, tmp_path, capsys):
    """Every key of plan's JSON (a verified plan, a tip plan, an infeasible stage 1) and every
    trajectory.csv column is in README "Outputs / plan"; result.json is the --json document."""
    problem = PROBLEMS / name
    doc = run_json(["plan", str(problem), "--json", "--out", str(tmp_path)], capsys)
    _header(doc, "plan")
    robot = _robot(problem)
    check_keys("plan", flatten(doc), robot)
    assert json.loads((tmp_path / "result.json").read_text()).keys() == doc.keys()
    csv = tmp_path / "trajectory.csv"
    if doc["stage2"] is not None:
        check_keys("plan", csv.read_text().splitlines()[0].split(","), robot)
    else:
        assert not csv.exists()


@pytest.mark.parametrize("name, extra", [("table1_simulate.yaml", ["--controller", "all"]),
                                         ("spatial_iiwa_simulate.yaml", [])])
@pytest.mark.slow
def test_simulate_keys_are_documented(name, extra, capsys):
    problem = PROBLEMS / name
    doc = run_json(["simulate", str(problem), "--json", *extra], capsys)
    _header(doc, "simulation")
    check_keys("simulate", flatten(doc), _robot(problem))


# The spatial plan's keys are checked in tests/test_spatial_plan.py on its one shared plan of the
# example (test_plan_keys_and_trajectory_columns_are_documented), with check_keys below.
