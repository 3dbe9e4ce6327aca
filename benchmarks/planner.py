"""Time the planner: stage 1 (impact pose) and stage 2 (approach OCP) against a naive baseline.

Run from the repository root::

    python -m benchmarks.planner              # 10 repeats, N = 50 intervals
    python -m benchmarks.planner --repeat 20

The problem is problems/table1_plan.yaml (Table 1 robot) with its horizon's
intervals set to ``--intervals``. Stage 1 is planner.pose.solve_pose (every
starting point it tries). Stage 2 variants, all on the same problem and warm
start (the stage-1 pose), in this process:

* ``compiled exact``   the shipped formulation: implicit dynamics (id_residual,
  stage accelerations as variables), Radau IIA d = 3, MX graph over a mapped SX
  stage Function, NLP C code compiled once and loaded from the disk cache,
  exact Hessian, Ipopt's monotone barrier from mu = 1e-6 without gradient
  scaling, the warm start kept (variables pushed 1e-8 into their bounds, mu-based bound multipliers;
  planner.approach.FAST_OPTIONS; the adaptive barrier is the fallback);
* ``adaptive mu``      the same with Ipopt's adaptive barrier and gradient scaling;
* ``compiled L-BFGS``  the same with Ipopt's limited-memory Hessian;
* ``compiled d=2``     Radau IIA with 2 stages (order 3: ~1e-5 m instead of ~1e-8 m
  against solve_ivp, tests/test_approach.py);
* ``interpreted``      the shipped formulation without code generation;
* ``naive``            the baseline: explicit forward dynamics vdot = inv(M) (S^T tau - h)
  with M inverted symbolically (ca.inv on SX), one flat SX graph, interpreted (no
  code generation), exact Hessian.

Solve times are medians over the repeats, wall clock (perf_counter) and CPU
(process_time: less sensitive to other jobs on a shared machine); "x naive" is
the naive median divided by the variant's. Build times: "cold" compiles into an
empty cache directory, "cached" loads the library a second build finds there.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if not __package__:  # run as a file: benchmarks/ on sys.path would shadow the packages
    here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != here]
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from dynamics import Multibody  # noqa: E402
from dynamics.codegen import empty_cache_dir  # noqa: E402
from dynamics.store import STORE  # noqa: E402
from planner.approach import ApproachSolver  # noqa: E402
from planner.problem import Horizon, problem_from_file, replace  # noqa: E402

try:  # stage 1 belongs to the other half of the planner
    from planner import pose as pose_mod  # noqa: E402
    from planner.pose import build_nlp, solve_pose  # noqa: E402
except ImportError as exc:  # pragma: no cover - reported in the table
    solve_pose, build_nlp, STAGE1_MISSING = None, None, str(exc)
else:
    STAGE1_MISSING = ""


def _timed(fn, repeat):
    wall, cpu, out = [], [], None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return statistics.median(wall), statistics.median(cpu), out


def _stage2(mb, problem, pose, repeat, **kw):
    t0 = time.perf_counter()
    solver = ApproachSolver(mb, problem, **kw)
    build = time.perf_counter() - t0
    solver.solve(problem, pose)  # first call pays for loading and warming up
    wall, cpu, res = _timed(lambda: solver.solve(problem, pose), repeat)
    # the Ipopt call alone (the rest is the warm-start guess and unpacking the result)
    ipopt = statistics.median([solver.solve(problem, pose).timings["solve_s"] for _ in range(repeat)])
    return dict(wall=wall, cpu=cpu, ipopt=ipopt, iterations=res.iterations, status=res.ipopt_status,
                build=build, cached=solver.build_info["cached"], objective=res.objective)


def _cold_and_cached(fn):
    """Build time into an empty cache directory, then again (the library is found on disk)."""
    with empty_cache_dir():
        t0 = time.perf_counter()
        fn()
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        fn()
        cached = time.perf_counter() - t0
    return cold, cached


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--intervals", type=int, default=50)
    ap.add_argument("--problem", default=str(ROOT / "problems" / "table1_plan.yaml"))
    ap.add_argument("--skip-naive", action="store_true")
    args = ap.parse_args(argv)

    problem = problem_from_file(args.problem)
    hz = problem.horizon
    problem = replace(problem, horizon=Horizon(hz.t_min, hz.t_max, args.intervals))
    mb = Multibody(problem.robot)
    print(f"preimpact planner benchmark: {Path(args.problem).name}, N = {args.intervals} intervals, "
          f"horizon {'fixed' if problem.horizon.fixed else 'free'} [{hz.t_min:g}, {hz.t_max:g}] s, "
          f"{args.repeat} repeats")
    print(f"  {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}, python {platform.python_version()}")

    rows = []
    stage1_naive = None
    if solve_pose is not None:
        def stage1_build(**kw):  # planner.pose also keeps built NLPs in memory: time the disk path
            STORE.clear("pose_nlp")
            return build_nlp(problem, mb, **kw)

        cold1, cached1 = _cold_and_cached(lambda: stage1_build(compile=True))
        solve_pose(problem, mb)
        w, c, pose = _timed(lambda: solve_pose(problem, mb), args.repeat)
        rows.append(("stage 1 pose (all starts)", w, c, pose.timings.get("solve_s", float("nan")),
                     pose.get("iterations_total", pose.iterations), pose.ipopt_status, cold1, cached1))
        try:  # stage 1's own naive baseline (planner.pose's formulation="naive"), when it has one
            solve_pose(problem, mb, compile=False, formulation="naive")
            wn, cn, pn = _timed(lambda: solve_pose(problem, mb, compile=False, formulation="naive"), args.repeat)
            t0 = time.perf_counter()
            stage1_build(compile=False, formulation="naive")
            bn = time.perf_counter() - t0
            rows.append(("stage 1 naive (inv(M), interpreted)", wn, cn, pn.timings.get("solve_s", float("nan")),
                         pn.get("iterations_total", pn.iterations), pn.ipopt_status, bn, float("nan")))
            stage1_naive = wn
        except (TypeError, ValueError) as exc:  # reported; the stage-2 rows still run
            print(f"  stage 1 naive baseline unavailable: {exc}")
        print(f"  stage 1: {pose.message}")
    else:
        pose = None
        print(f"  stage 1 not available ({STAGE1_MISSING}): stage 2 is warm-started from the initial pose")
    if pose is None or not np.all(np.isfinite(pose.q)):
        from planner.pose import starting_points  # noqa: PLC0415
        start = starting_points(problem, mb)[0][1]
        pose = (np.concatenate([start["base_xy"], [start["theta_b"]], start["qj"]]), start["s"])

    variants = [("stage 2 compiled exact", {}), ("stage 2 compiled exact, adaptive mu", {"fast": False}),
                ("stage 2 compiled L-BFGS", {"hessian": "limited-memory"}), ("stage 2 compiled d=2", {"d": 2}),
                ("stage 2 interpreted exact (no codegen)", {"compile": False})]
    if not args.skip_naive:
        variants.append(("stage 2 naive (inv(M), SX, interpreted)",
                         {"compile": False, "dynamics": "explicit_inv", "graph": "sx"}))
    results = {}
    for label, kw in variants:
        r = _stage2(mb, problem, pose, args.repeat, **kw)
        if kw.get("compile", True):
            cold, cached = _cold_and_cached(lambda kw=kw: ApproachSolver(mb, problem, **kw))
        else:
            cold, cached = r["build"], float("nan")
        results[label] = r
        rows.append((label, r["wall"], r["cpu"], r["ipopt"], r["iterations"], r["status"], cold, cached))

    naive = results.get("stage 2 naive (inv(M), SX, interpreted)")
    print()
    head = (f"  {'variant':<42}{'median wall ms':>15}{'median CPU ms':>14}{'Ipopt ms':>10}{'iter':>6}"
            f"{'x naive':>9}{'cold build s':>13}{'cached s':>10}  status")
    print(head)
    print("  " + "-" * (len(head) - 2))
    for label, w, c, ip, it, stt, cold, cached in rows:
        if label.startswith("stage 2") and naive:
            ratio = f"{naive['wall'] / w:9.1f}"
        elif label.startswith("stage 1") and stage1_naive:
            ratio = f"{stage1_naive / w:9.1f}"
        else:
            ratio = f"{'':>9}"
        print(f"  {label:<42}{1e3 * w:>15.1f}{1e3 * c:>14.1f}{1e3 * ip:>10.1f}{it:>6d}{ratio}"
              f"{cold:>13.2f}{cached:>10.3f}  {stt}")
    print()
    ex = results["stage 2 compiled exact"]
    print(f"  floors: stage 2 median < 100 ms: {'met' if ex['wall'] < 0.1 else 'NOT met'} "
          f"({1e3 * ex['wall']:.1f} ms wall, {1e3 * ex['cpu']:.1f} ms CPU)", end="")
    if naive:
        print(f"; >= 5x faster than naive: {'met' if naive['wall'] / ex['wall'] >= 5 else 'NOT met'} "
              f"({naive['wall'] / ex['wall']:.1f}x)", end="")
    cold_ex = [r for r in rows if r[0] == "stage 2 compiled exact"][0][6]
    print(f"; cold build < 10 s: {'met' if cold_ex < 10 else 'NOT met'} ({cold_ex:.1f} s)")
    if solve_pose is not None:
        s1 = rows[0]
        print(f"  stage 1 median < 20 ms: {'met' if s1[1] < 0.02 else 'NOT met'} ({1e3 * s1[1]:.1f} ms wall)"
              + (f", {stage1_naive / s1[1]:.1f}x its naive baseline" if stage1_naive else ""))
    print("  (x naive: the naive row of the same stage divided by the row; cold build: empty cache directory;\n"
          "   the naive rows build an interpreted graph, their build time is in the cold column)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
