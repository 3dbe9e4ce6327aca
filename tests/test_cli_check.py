"""``preimpact check FILE``: exit codes and output, in-process and once through the console script."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from planner.cli import main
from robot_cases import PROBLEM_CASES, ROBOT_CASES, TABLE1, message_pattern, write_case

ALL_CASES = ROBOT_CASES + PROBLEM_CASES


def _check_summary(out: str) -> None:
    """The Table 1 summary: masses, each link's CoP (eq. 12) and C_MD (eq. 41)."""
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.strip().startswith("link")}
    # columns: name, mass, I_c, CM, next joint, length, l_cop, C_MD
    assert rows["link1"][1] == "30" and rows["link2"][1] == "20"
    assert rows["link1"][6] == "0.6700" and rows["link2"][6] == "0.7167"  # 0.3 + 3.33/9, 0.3 + 2.5/6
    assert rows["link1"][7] == "0.5522" and rows["link2"][7] == "0.5814"
    assert "mass 300 kg" in out and "total mass 350 kg" in out


@pytest.mark.parametrize("case_id, edit, key, expected, got", ALL_CASES, ids=[c[0] for c in ALL_CASES])
def test_check_rejects_bad_file_in_one_line(tmp_path, capsys, case_id, edit, key, expected, got):
    path = write_case(tmp_path, case_id, edit)
    code = main(["check", str(path)])
    cap = capsys.readouterr()
    assert code == 2
    assert cap.out == ""
    lines = cap.err.splitlines()
    assert len(lines) == 1, cap.err
    assert "Traceback" not in cap.err
    prefix = "preimpact: error: "
    assert lines[0].startswith(prefix)
    assert re.match(message_pattern(path, key, expected, got), lines[0][len(prefix):]), lines[0]


def test_check_missing_file(tmp_path, capsys):
    code = main(["check", str(tmp_path / "absent.yaml")])
    cap = capsys.readouterr()
    assert code == 2 and cap.out == ""
    assert cap.err.count("\n") == 1 and "absent.yaml: <file>: expected a readable YAML file" in cap.err


def test_check_without_file_argument_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["check"])
    assert info.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_check_prints_the_table1_summary(capsys):
    code = main(["check", str(TABLE1)])
    cap = capsys.readouterr()
    assert code == 0 and cap.err == ""
    _check_summary(cap.out)


def _console_script() -> str:
    """The installed ``preimpact`` entry point next to this interpreter (or on PATH)."""
    here = Path(sys.executable).parent / "preimpact"
    found = str(here) if here.exists() else shutil.which("preimpact")
    assert found, "the preimpact console script is not installed (pip install -e .)"
    return found


def test_console_script_entry_point():
    """One real process: the installed script runs check on the shipped file and exits 0."""
    env = dict(os.environ, MPLBACKEND="Agg")
    res = subprocess.run([_console_script(), "check", str(TABLE1)], capture_output=True, text=True, timeout=120,
                         env=env)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    _check_summary(res.stdout)


@pytest.mark.parametrize("name, checked", [
    ("table1_analyze.yaml", {"robot": ["robot"], "analysis": ["state", "impact", "analysis"]}),
    ("spatial_puma_analyze.yaml", {"robot": ["robot"], "analysis": ["state", "impact", "analysis"]}),
    ("table1_simulate.yaml", {"robot": ["robot"], "simulation": ["state", "impact", "simulation"],
                              "controllers": ["controllers"]}),
    ("paper/fig11.yaml", {"robot": ["robot"], "figure": ["state", "figure"]}),
])
def test_check_json_says_what_was_validated(capsys, name, checked):
    """``check --json``: the check header, the robot, and per check the sections it read (spatial analysis
    files are validated by the spatial analysis' reader)."""
    path = TABLE1.parent / name
    assert main(["check", str(path), "--json"]) == 0
    doc = __import__("json").loads(capsys.readouterr().out)
    assert (doc["schema_version"], doc["kind"], doc["status"]) == (1, "check", "success")
    assert doc["checked"] == checked and doc["file"] == str(path)
    assert doc["figure_id"] == ("fig11" if "fig11" in name else None)


def test_check_runs_the_spatial_analysis_reader(tmp_path, capsys):
    """A bad key in a spatial analysis file is found by check, as analyze would find it."""
    text = (TABLE1.parent / "spatial_puma_analyze.yaml").read_text().replace("point: cop", "point: middle")
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace("robot: spatial_puma_satellite.yaml",
                                 f"robot: {TABLE1.parent / 'spatial_puma_satellite.yaml'}"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.yaml: impact.point: expected tip, cop, best" in err
