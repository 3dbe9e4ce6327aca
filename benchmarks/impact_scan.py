"""Time the heat map of ``preimpact analyze --plot``: exact Omega~ over a grid of impacts.

Run from the repository root::

    python -m benchmarks.impact_scan              # 81 x 73 grid (the default heat map)
    python -m benchmarks.impact_scan --grid 41 37

For the Table 1 robot (problems/table1_analyze.yaml) the same grid of impacts
(point along link 2 x angle) is evaluated by

* ``per point``    ``Multibody.impact_analysis`` called from Python once per grid node, with the
                   direction built in numpy (the baseline: what a plain loop would do);
* ``scan loop``    ``Multibody.impact_scan`` called once per node;
* ``scan map``     ``impact_scan(...).map(N)`` called once on the whole grid (what the plot uses),
                   serial and with 2 threads.

Times are the best of ``--repeat`` runs; "x baseline" is the per-point time divided by the row's.
A last line checks that every method gives the same Omega~ (max abs difference).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dynamics import Multibody  # noqa: E402
from planner.analysis import impact_input  # noqa: E402
from planner.config import ProblemFile  # noqa: E402


def best(fn, repeat: int) -> tuple[float, object]:
    out, t_best = None, math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        t_best = min(t_best, time.perf_counter() - t0)
    return t_best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, nargs=2, default=(81, 73), metavar=("N_S", "N_PHI"))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    pf = ProblemFile(ROOT / "problems" / "table1_analyze.yaml")
    robot = pf.robot
    inp = impact_input(pf)
    mb = Multibody(robot)
    n = robot.n
    s = np.linspace(0.02, 1.0, args.grid[0])
    phi = np.radians(np.linspace(2.0, 178.0, args.grid[1]))
    S, PHI = (a.ravel() for a in np.meshgrid(s, phi))
    N = S.size
    q, v, dtau = np.array(inp.q), np.array(inp.v), np.array(inp.dtau)
    theta = q[2] + q[3:].sum()
    f = mb.impact_analysis(n, "free")
    scan = mb.impact_scan(n, "free")
    serial = scan.map(N)
    threaded = scan.map(N, "thread", 2)

    def per_point():
        return np.array([np.array(f(q, v, [x, 0.0], [math.cos(theta + p), math.sin(theta + p)], dtau)[4]).ravel()
                         for x, p in zip(S, PHI)]).T

    def scan_loop():
        return np.array([np.array(scan(q, v, x, p, 1.0, dtau)[0]).ravel() for x, p in zip(S, PHI)]).T

    def mapped(fn):
        return lambda: np.array(fn(q, v, S[None, :], PHI[None, :], 1.0, dtau)[0])

    rows = [("per point (impact_analysis)", per_point), ("scan loop (impact_scan)", scan_loop),
            ("scan map serial", mapped(serial)), ("scan map thread x2", mapped(threaded))]
    results = []
    for name, fn in rows:
        t, out = best(fn, args.repeat)
        results.append((name, t, out))
    base = results[0][1]
    print(f"exact Omega~ heat map, Table 1 robot, {args.grid[0]} x {args.grid[1]} = {N} impacts, "
          f"best of {args.repeat}")
    print(f"{'method':<30}{'total ms':>10}{'us/impact':>11}{'x baseline':>12}")
    for name, t, _ in results:
        print(f"{name:<30}{1e3 * t:>10.2f}{1e6 * t / N:>11.2f}{base / t:>12.1f}")
    ref = results[0][2]
    diff = max(float(np.abs(out - ref).max()) for _, _, out in results[1:])
    print(f"max |Omega~ difference| between methods: {diff:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
