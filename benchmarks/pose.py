"""Time stage 1 (the impact-pose NLP, planner.pose.solve_pose) against its naive baseline.

Run from the repository root::

    python -m benchmarks.pose                 # 25 repeats, problems/table1_plan.yaml
    python -m benchmarks.pose --repeat 50 --problem problems/table1_tip.yaml

Every variant runs the whole of stage 1 (all starting points, the verification of the
chosen poses, the runner-up) on the same problem in this process, one after the other
in each repeat so that a change of machine load hits them alike:

* ``stacked, compiled``     the shipped path: the starts of the sign-pattern search in
  chunks of a stacked elastic NLP (the single-start NLP mapped over the copies; a chunk of
  one or two starts solved alone), C code compiled and disk-cached;
* ``stacked, interpreted``  the same NLP, SX/MX interpreted (no code generation);
* ``per start, compiled``   exact formulation, one Ipopt solve per start (stage 1
  before the stacked pass);
* ``naive``                 the baseline: impulse model dv = inv(M) G with M inverted
  symbolically (ca.inv on SX), interpreted SX, one Ipopt solve per start.

Wall clock (perf_counter) and CPU (process_time) medians; "x naive" is the naive median
divided by the variant's. Build: "cold" into an empty cache directory (the compiled
variants generate and compile C), "disk" a fresh process-level build that finds the
libraries on disk.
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

from dynamics import Multibody  # noqa: E402
from dynamics.codegen import empty_cache_dir  # noqa: E402
from dynamics.store import STORE  # noqa: E402
from planner import pose as P  # noqa: E402
from planner.problem import problem_from_file  # noqa: E402

VARIANTS = {
    "stacked, compiled": dict(compile=True),
    "stacked, interpreted": dict(compile=False),
    "per start, compiled": dict(compile=True, stacked=False),
    "naive (inv(M), SX, per start)": dict(compile=False, formulation="naive"),
}


def _builds(problem, mb, kw):
    """Cold build into an empty cache directory, then a rebuild that loads from disk (s)."""
    with empty_cache_dir():
        try:
            STORE.clear("pose_nlp")
            t0 = time.perf_counter()
            P.build_nlp(problem, mb, **kw)
            cold = time.perf_counter() - t0
            STORE.clear("pose_nlp")
            t0 = time.perf_counter()
            P.build_nlp(problem, mb, **kw)
            disk = time.perf_counter() - t0
        finally:
            STORE.clear("pose_nlp")  # nothing built against the temporary cache is reused
    return cold, disk


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=25)
    ap.add_argument("--problem", default=str(ROOT / "problems" / "table1_plan.yaml"))
    args = ap.parse_args(argv)

    problem = problem_from_file(args.problem)
    mb = Multibody(problem.robot)
    print(f"preimpact stage-1 benchmark: {Path(args.problem).name}, {P.search(problem, mb).summary()}, "
          f"{args.repeat} repeats")
    print(f"  {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}, python {platform.python_version()}")

    builds = {label: _builds(problem, mb, kw) for label, kw in VARIANTS.items()}
    for kw in VARIANTS.values():  # first call: loads the libraries, warms the caches
        P.solve_pose(problem, mb, **kw)
    wall = {label: [] for label in VARIANTS}
    cpu = {label: [] for label in VARIANTS}
    last = {}
    for _ in range(args.repeat):
        for label, kw in VARIANTS.items():
            w0, c0 = time.perf_counter(), time.process_time()
            last[label] = P.solve_pose(problem, mb, **kw)
            cpu[label].append(time.process_time() - c0)
            wall[label].append(time.perf_counter() - w0)
    med_w = {k: statistics.median(v) for k, v in wall.items()}
    med_c = {k: statistics.median(v) for k, v in cpu.items()}
    naive = "naive (inv(M), SX, per start)"

    print()
    head = (f"  {'variant':<32}{'wall ms':>9}{'CPU ms':>9}{'x naive':>9}{'x naive CPU':>12}{'Ipopt solves':>13}"
            f"{'iter':>6}{'cold s':>8}{'disk s':>8}  status")
    print(head)
    print("  " + "-" * (len(head) - 2))
    for label in VARIANTS:
        r = last[label]
        solves = r.get("search", {}).get("solves", len(r.starts))
        cold, disk = builds[label]
        print(f"  {label:<32}{1e3 * med_w[label]:>9.1f}{1e3 * med_c[label]:>9.1f}{med_w[naive] / med_w[label]:>9.2f}"
              f"{med_c[naive] / med_c[label]:>12.2f}{solves:>13d}{r.iterations_total:>6d}{cold:>8.2f}{disk:>8.3f}"
              f"  {'ok' if r.success else 'FAILED'} ({r.ipopt_status})")
    print()
    shipped = "stacked, compiled"
    ratio = med_w[naive] / med_w[shipped]
    print(f"  floors: stage 1 median < 20 ms: {'met' if med_w[shipped] < 0.02 else 'NOT met'} "
          f"({1e3 * med_w[shipped]:.1f} ms wall); >= 5x faster than naive: {'met' if ratio >= 5 else 'NOT met'} "
          f"({ratio:.2f}x wall, {med_c[naive] / med_c[shipped]:.2f}x CPU)")
    print(f"  chosen pose: {last[shipped].start}; {last[shipped].message}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
