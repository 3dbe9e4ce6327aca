"""Time the command line's start: ``preimpact --help`` and ``preimpact check FILE``.

Run from the repository root::

    python -m benchmarks.startup               # 15 runs of each, problems/table1_plan.yaml
    python -m benchmarks.startup --repeat 30

Each row is a fresh interpreter (``python -m planner ...``), timed from spawn to exit, so
it includes Python's own start. The baseline is a fresh interpreter importing every
command module, which is what the command line did before it imported only the module
of the command that runs (casadi, scipy.optimize and matplotlib came in for ``--help``).
Rows run interleaved in each repeat, so a change of machine load hits them alike;
the medians and the ratio against the baseline are printed, and whether the floor
(``--help`` and ``check`` median <= 0.5 s) is met.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EAGER = ("import planner.check_cmd, planner.analyze_cmd, planner.plan_cmd, planner.simulate_cmd, "
         "planner.reproduce_cmd, planner.cache_cmd, planner.result, planner.simulation")
FLOOR = 0.5


def _time(argv: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=ROOT, check=True)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--problem", default=str(ROOT / "problems" / "table1_plan.yaml"))
    args = ap.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    py = sys.executable
    rows = {
        "python -c pass (interpreter only)": [py, "-c", "pass"],
        "baseline: import every command module": [py, "-c", EAGER],
        "preimpact --help": [py, "-m", "planner", "--help"],
        "preimpact check FILE": [py, "-m", "planner", "check", args.problem],
    }
    for cmd in rows.values():  # warm the file-system cache and .pyc files
        _time(cmd, env)
    times = {k: [] for k in rows}
    for _ in range(args.repeat):
        for k, cmd in rows.items():
            times[k].append(_time(cmd, env))
    base = statistics.median(times["baseline: import every command module"])
    print(f"start-up, {args.repeat} runs each, median wall (min .. max); load average {os.getloadavg()[0]:.2f}")
    print(f"{'':<40}{'median s':>10}{'min':>8}{'max':>8}{'x baseline':>12}")
    for k, ts in times.items():
        m = statistics.median(ts)
        print(f"{k:<40}{m:>10.3f}{min(ts):>8.3f}{max(ts):>8.3f}{base / m:>12.1f}")
    ok = all(statistics.median(times[k]) <= FLOOR for k in ("preimpact --help", "preimpact check FILE"))
    print(f"floor (--help and check median <= {FLOOR} s): {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
