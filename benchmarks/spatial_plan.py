"""Time the spatial stage 1 (planner.spatial_pose) on the 7-DOF arm on a satellite (13 DOF).

Run from the repository root::

    python -m benchmarks.spatial_plan                # 7 repeats of the single-start solve
    python -m benchmarks.spatial_plan --repeat 15 --search-repeat 3

Variants, each on problems/spatial_iiwa_plan.yaml in this process:

* ``explicit, compiled``   the shipped path: the exact impulse model of dynamics/spatial/impulse.py
  (LDL^T solve in the graph) on the parametric robot, SX kernels compiled to C (planner.kernels);
* ``implicit, compiled``   the velocity jumps as variables and M dv = J^T P as constraints;
* ``naive``                the baseline: one big SX graph with M inverted symbolically (ca.inv),
  handed to nlpsol as it is (no kernels, no code generation, no stacking).

Columns: "cold build" (s, into an empty cache directory: graph, code generation, compile),
"disk build" (s, a fresh in-process build that finds the libraries on disk), the single-start
"warm solve" (ms, median over --repeat solves of the same start, the best start of the search:
the pose NLP solve itself) with its Ipopt iterations, and the whole search (s, every start,
verification, continuation, runner-up; median of --search-repeat). "x naive" divides the naive
median by the variant's. Wall clock (perf_counter); the machine's load average is printed, since
the two cores are shared.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if not __package__:  # run as a file: benchmarks/ on sys.path would shadow the packages
    here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != here]
    sys.path.insert(0, str(ROOT))

from dynamics.codegen import empty_cache_dir  # noqa: E402
from dynamics.store import STORE  # noqa: E402
from planner import spatial_pose as S  # noqa: E402
from planner.spatial_pose_starts import search_starts  # noqa: E402
from planner.spatial_problem import spatial_problem_from_file  # noqa: E402

VARIANTS = {
    "explicit, compiled": dict(formulation="explicit", compile=True),
    "implicit, compiled": dict(formulation="implicit", compile=True),
    "naive (inv(M), one SX graph)": dict(formulation="naive", compile=False),
}


def _builds(problem, kw):
    with empty_cache_dir():
        try:
            STORE.clear("spatial_pose_nlp")
            t0 = time.perf_counter()
            S.build_nlp(problem, stacked=False, **kw)
            cold = time.perf_counter() - t0
            STORE.clear("spatial_pose_nlp")
            t0 = time.perf_counter()
            S.build_nlp(problem, stacked=False, **kw)
            disk = time.perf_counter() - t0
        finally:
            STORE.clear("spatial_pose_nlp")
    return cold, disk


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--search-repeat", type=int, default=1)
    ap.add_argument("--problem", default=str(ROOT / "problems" / "spatial_iiwa_plan.yaml"))
    ap.add_argument("--skip-cold", action="store_true", help="skip the cold builds (minutes on a loaded machine)")
    args = ap.parse_args(argv)
    problem = spatial_problem_from_file(args.problem)
    r = problem.robot
    print(f"spatial stage 1: {problem.source} ({r.name}, {r.n} joints, nv = {r.nv}); load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    found = search_starts(problem, S.geometry(problem))
    rows = {}
    best_start = None
    for name, kw in VARIANTS.items():
        cold, disk = (float("nan"), float("nan")) if args.skip_cold else _builds(problem, kw)
        nlp = S.build_nlp(problem, stacked=False, **kw)
        if best_start is None:
            res = S.solve_spatial_pose(problem, **kw)
            best_start = next(st for st in found.starts if st.label == res.start.split(", continued")[0])
        b = S.bounds(problem, nlp, best_start)
        x0 = S._guess(problem, nlp, best_start)  # noqa: SLF001 - the benchmark times one start's solve
        times, iters, f = [], 0, float("nan")
        for _ in range(args.repeat):
            run = S._solve_once(nlp, x0, b)  # noqa: SLF001
            times.append(run["time"])
            iters, f, status = run["iterations"], run["f"], run["status"]
        search = []
        if kw["formulation"] != "naive":
            for _ in range(args.search_repeat):
                t0 = time.perf_counter()
                S.solve_spatial_pose(problem, **kw)
                search.append(time.perf_counter() - t0)
        rows[name] = dict(cold=cold, disk=disk, warm=statistics.median(times), iters=iters, f=f, status=status,
                          search=statistics.median(search) if search else float("nan"))
    naive = rows["naive (inv(M), one SX graph)"]["warm"]
    print(f"single start: {best_start.label} (the search's best)")
    print(f"{'variant':<30}{'cold build s':>13}{'disk build s':>13}{'warm solve ms':>15}{'iters':>7}"
          f"{'x naive':>9}{'objective':>12}{'search s':>10}")
    for name, v in rows.items():
        print(f"{name:<30}{v['cold']:>13.2f}{v['disk']:>13.2f}{v['warm'] * 1e3:>15.1f}{v['iters']:>7d}"
              f"{naive / v['warm']:>9.2f}{v['f']:>12.6g}{v['search']:>10.2f}  {v['status']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
