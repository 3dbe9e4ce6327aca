"""The command line under hostile use: bad output paths, closed stdout, work bounds, NaN in JSON, start-up.

Each bad output option exits 2 with one stderr line and prints nothing on stdout (it is
checked before the problem file is even read); a work estimate over its limit exits 2
naming the key, the estimate and the limit before any run; a reader that closes stdout
ends the run with exit 141 and nothing on stderr.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from planner import outputs
from planner.cli import EXIT_PIPE, main
from planner.result import dumps, jsonable

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
PLAN = PROBLEMS / "table1_plan.yaml"
SIM = PROBLEMS / "table1_simulate.yaml"
ANALYZE = PROBLEMS / "table1_analyze.yaml"


def _run(argv, capsys):
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def a_file(tmp_path):
    p = tmp_path / "a_file"
    p.write_text("x")
    return p


# (argv builder, key expected in the message)
BAD_OUTPUTS = [
    ("plan-out-file", lambda f, d: ["plan", PLAN, "--out", f], "--out"),
    ("plan-out-under-file", lambda f, d: ["plan", PLAN, "--out", "/proc/version/x"], "--out"),
    ("plan-plot-file", lambda f, d: ["plan", PLAN, "--plot", f], "--plot"),
    ("simulate-plot-file", lambda f, d: ["simulate", SIM, "--plot", f], "--plot"),
    ("analyze-plot-file", lambda f, d: ["analyze", ANALYZE, "--plot", f], "--plot"),
    ("reproduce-out-file", lambda f, d: ["reproduce", "--out", f, "--only", "table1"], "--out"),
    ("reproduce-values-under-proc", lambda f, d: ["reproduce", "--out", d, "--values", "/proc/version/v.csv"],
     "--values"),
    ("reproduce-values-dir", lambda f, d: ["reproduce", "--out", d, "--values", d], "--values"),
    ("reproduce-values-under-file", lambda f, d: ["reproduce", "--out", d, "--values", f"{f}/v.csv"], "--values"),
    ("plan-out-empty", lambda f, d: ["plan", PLAN, "--out", ""], "--out"),
]


@pytest.mark.parametrize("name,argv,key", BAD_OUTPUTS, ids=[b[0] for b in BAD_OUTPUTS])
def test_bad_output_is_one_line_before_any_work(name, argv, key, a_file, tmp_path, capsys):
    code, out, err = _run(argv(a_file, tmp_path / "out"), capsys)
    assert code == 2, (out, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"{key}: expected" in lines[0], lines


def test_output_dir_is_created_and_probed(tmp_path):
    d = outputs.output_dir(tmp_path / "a" / "b", "--out")
    assert d.is_dir() and list(d.iterdir()) == []
    f = outputs.output_file(tmp_path / "c" / "v.csv", "--values")
    assert f.parent.is_dir() and not f.exists()


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    p = tmp_path / "result.json"
    outputs.atomic_write_text(p, "old\n")
    with pytest.raises(RuntimeError):
        with outputs.atomic_open(p) as fh:
            fh.write("half")
            raise RuntimeError("killed mid-write")
    assert p.read_text() == "old\n"
    assert [q.name for q in tmp_path.iterdir()] == ["result.json"]


def test_saved_figure_is_a_png_and_leaves_no_temporary(tmp_path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    p = outputs.save_figure(fig, tmp_path / "f.png", dpi=50)
    plt.close(fig)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [q.name for q in tmp_path.iterdir()] == ["f.png"]


# ---------------------------------------------------------------------- JSON
def test_json_has_null_for_nan_and_inf():
    data = {"a": math.nan, "b": [np.inf, -np.inf, 1.5], "c": np.array([np.nan, 2.0]), "d": np.float64("nan")}
    assert jsonable(data) == {"a": None, "b": [None, None, 1.5], "c": [None, 2.0], "d": None}
    text = dumps(data)
    assert "NaN" not in text and "Infinity" not in text and '"nan"' not in text
    assert json.loads(text)["c"] == [None, 2.0]


# ---------------------------------------------------------------------- closed stdout
def _env():
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    return env


@pytest.mark.parametrize("argv", [["analyze", str(ANALYZE), "--json"], ["check", str(PLAN)], ["--help"]],
                         ids=["analyze-json", "check", "help"])
def test_closed_stdout_ends_quietly(argv):
    """``preimpact ... | head -c 10``: the reader leaves early; no traceback, exit 141."""
    proc = subprocess.Popen([sys.executable, "-m", "planner", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=_env(), cwd=ROOT)
    proc.stdout.read(10)
    proc.stdout.close()  # the reader goes away before the command has written everything
    err = proc.stderr.read().decode()
    code = proc.wait(timeout=120)
    assert err == "" and code in (0, EXIT_PIPE), (code, err)


def test_closed_stdout_on_a_long_output_is_exit_141(tmp_path):
    """A report far longer than the pipe buffer: the write itself fails, exit 141, nothing on stderr."""
    script = ("import sys\nfrom planner.cli import main\n"
              "import planner.check_cmd as c\n"
              "c.run = lambda args: [print('x' * 1000) for _ in range(10000)] and 0\n"
              "sys.exit(main(['check', sys.argv[1]]))\n")
    proc = subprocess.Popen([sys.executable, "-c", script, str(PLAN)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=_env(), cwd=ROOT)
    proc.stdout.read(100)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == EXIT_PIPE and err == "", err


# ---------------------------------------------------------------------- start-up
def test_help_and_check_import_no_heavy_module():
    """``--help`` imports no command module; ``check`` neither CasADi, SciPy nor matplotlib."""
    script = ("import sys, contextlib, io\nfrom planner.cli import main\n"
              "with contextlib.redirect_stdout(io.StringIO()):\n"
              "    try:\n        main(sys.argv[1:])\n    except SystemExit:\n        pass\n"
              "print(sorted(m for m in ('casadi', 'scipy', 'matplotlib', 'planner.plan_cmd', 'planner.simulation')"
              " if m in sys.modules))\n")
    for argv, allowed in ((["--help"], []), (["check", str(PLAN)], [])):
        out = subprocess.run([sys.executable, "-c", script, *argv], capture_output=True, text=True, env=_env(),
                             cwd=ROOT, check=True).stdout
        assert out.strip() == str(allowed), (argv, out)


def test_help_lists_every_command(capsys):
    code, out, _ = _run(["--help"], capsys)
    assert code == 0
    for name in ("check", "analyze", "plan", "simulate", "reproduce", "cache"):
        assert name in out


def test_command_help_still_has_its_options(capsys):
    code, out, _ = _run(["plan", "--help"], capsys)
    assert code == 0 and "--stage1-only" in out and "--out" in out


# ---------------------------------------------------------------------- work bounds
def _sim_problem(tmp_path, **sim):
    data = yaml.safe_load(SIM.read_text())
    data["robot"] = str(PROBLEMS / "table1_planar.yaml")
    data["simulation"].update(sim)
    p = tmp_path / "sim.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("sim,what", [({"t_end": 1.0e6}, "GiB"), ({"output_step_s": 1.0e-9}, "GiB"),
                                      ({"t_end": 3.0e5, "output_step_s": 100.0}, " s;")],
                         ids=["t_end-1e6", "output_step-1e-9", "long-coarse"])
def test_simulation_over_the_work_limit_is_refused_before_running(sim, what, tmp_path, capsys):
    p = _sim_problem(tmp_path, **sim)
    code, out, err = _run(["simulate", p], capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "simulation.t_end" in lines[0] and "estimated" in lines[0] and what in lines[0]
    assert "2 GiB and 600 s" in lines[0]


def test_work_estimate_is_above_what_a_run_uses():
    """The memory model is conservative: a measured run holds fewer bytes than estimated."""
    from planner.config import ProblemFile
    from planner.scenario import scenario_from_problem
    from planner.simulation import run_scenario, work_estimate

    pf = ProblemFile(SIM)
    sc = scenario_from_problem(pf)
    res = run_scenario(pf.robot, sc, "free")
    est = work_estimate(pf.robot, sc)
    held = sum(v.nbytes for v in res.values() if isinstance(v, np.ndarray))
    assert abs(est["samples"] - res.t.size) <= 0.02 * res.t.size + 5
    assert held < est["memory"]


def test_figure_sweep_over_the_work_limit_is_refused(tmp_path, capsys):
    data = yaml.safe_load((PROBLEMS / "paper" / "fig10a.yaml").read_text())
    data["robot"] = str(PROBLEMS / "table1_planar.yaml")
    data["figure"]["t_end_s"] = 1.0e5
    d = tmp_path / "figs"
    d.mkdir()
    (d / "fig10a.yaml").write_text(yaml.safe_dump(data))
    code, out, err = _run(["reproduce", "--out", tmp_path / "o", "--problems", d, "--only", "fig10a"], capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "figure.t_end_s" in lines[0] and "x 11 runs" in lines[0]


@pytest.mark.parametrize("n,ok", [(200, True), (201, False), (1000, False)])
def test_horizon_intervals_bound(n, ok, tmp_path, capsys):
    from planner.problem import MAX_INTERVALS

    assert MAX_INTERVALS == 200
    data = yaml.safe_load(PLAN.read_text())
    data["robot"] = str(PROBLEMS / "table1_planar.yaml")
    data["horizon"]["intervals"] = n
    p = tmp_path / "p.yaml"
    p.write_text(yaml.safe_dump(data))
    from planner.problem import problem_from_file

    if ok:
        assert problem_from_file(p).horizon.intervals == n
    else:
        with pytest.raises(ValueError, match=r"horizon\.intervals.*200"):
            problem_from_file(p)


@pytest.mark.parametrize("data", [b"\xff\xfe{\x00}\x00", bytes(range(256)), b"[1, 2]", b'{"stage1": NaN'],
                         ids=["utf16", "binary", "list", "truncated"])
def test_simulate_plan_that_is_not_a_plan_is_one_line(data, tmp_path, capsys):
    plan = tmp_path / "plan.json"
    plan.write_bytes(data)
    code, out, err = _run(["simulate", SIM, "--plan", plan], capsys)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "plan.json: " in err, err


def test_integrator_failure_is_one_line(tmp_path, capsys):
    """A force the integrator cannot take (1e308 N) fails in one line: no SUNDIALS or CasADi prints.
    (Exit 1 today; 2 once forces have a physically sane range.)"""
    data = yaml.safe_load((PROBLEMS / "paper" / "fig12.yaml").read_text())
    data["robot"] = str(PROBLEMS / "table1_planar.yaml")
    data["figure"]["impact"]["force_N"] = 1.0e308
    d = tmp_path / "figs"
    d.mkdir()
    (d / "fig12.yaml").write_text(yaml.safe_dump(data))
    code, out, err = _run(["reproduce", "--out", tmp_path / "o", "--problems", d, "--only", "fig12"], capsys)
    assert code in (1, 2) and out == "" and len(err.strip().splitlines()) == 1, err


def test_fig4_over_the_work_limit_is_refused(tmp_path, capsys):
    data = yaml.safe_load((PROBLEMS / "paper" / "fig4.yaml").read_text())
    data["robot"] = str(PROBLEMS / "table1_planar.yaml")
    data["figure"]["samples"] = 100001
    data["figure"]["c_id"] = [0.01 * i for i in range(200)]
    d = tmp_path / "figs"
    d.mkdir()
    (d / "fig4.yaml").write_text(yaml.safe_dump(data))
    code, out, err = _run(["reproduce", "--out", tmp_path / "o", "--problems", d, "--only", "fig4"], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1, err
    assert "figure.samples" in lines[0] and "200 + 5 curves x 100001 samples" in lines[0] and "600 s" in lines[0]
