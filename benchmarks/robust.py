"""Speed of the robust pose NLP (planner.robust) against the number of links n and scenarios K.

Run from the repository root::

    python -m benchmarks.robust                 # n = 2, 4, 6; K = 16, 64, 256; CVaR_0.9
    python -m benchmarks.robust --n 2 3 --k 32 --objective worst_case

Each row: a problem built from a random feasible CoP pose (tests/pose_generators.py, free base,
free joints), its nominal stage-1 pose (``solve_pose``, not timed here), then the robust NLP
over K scenarios (+/-2 cm along and +/-1 cm across the last link, +/-5 deg, +/-10 % on every
mass and inertia, +/-0.6 deg on every coordinate): the build (first use of that K and
structure; a second seed reuses it: 0 s) and the solves from the nominal pose and its
runner-up, with their Ipopt iterations. The baseline in the same process is one
stage-1 solve of the same pose NLP (``solve_pose`` warm): the ratio says what the K scenarios
cost on top of the nominal problem. Wall clock, perf_counter, median of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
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
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402

from planner import robust as R  # noqa: E402
from planner.pose import solve_pose  # noqa: E402
from pose_generators import generated_case  # noqa: E402


def scenarios(problem, k: int, seed: int) -> R.Scenarios:
    """K uniform scenarios with every kind of offset (the module docstring's spreads)."""
    rng = np.random.default_rng(seed)
    r = problem.robot
    th = np.tile(np.asarray(r.parameter_values(), dtype=float), (k, 1))
    for j, name in enumerate(r.parameter_names()):
        if name.endswith((".mass", ".inertia")):
            th[:, j] *= 1.0 + rng.uniform(-0.1, 0.1, k)
    return R.Scenarios(rng.uniform(-0.02, 0.02, k), rng.uniform(-0.01, 0.01, k),
                       np.radians(rng.uniform(-5.0, 5.0, k)), np.full(k, problem.impact.impulse), th,
                       rng.uniform(-0.01, 0.01, (k, r.nv)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[2, 4, 6], help="numbers of links")
    ap.add_argument("--k", type=int, nargs="+", default=[16, 64, 256], help="numbers of scenarios")
    ap.add_argument("--objective", default="cvar", choices=R.OBJECTIVES)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"robust pose NLP, {args.objective}, {platform.python_implementation()} {platform.python_version()}, "
          f"median of {args.repeat}")
    print(f"{'n':>3} {'K':>5} {'build s':>9} {'solve s':>9} {'iters':>7} {'stage1 s':>9} {'ratio':>7} {'verified':>9}")
    for n in args.n:
        problem = generated_case(args.seed, n, base="free").problem
        nominal = solve_pose(problem)
        base = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            solve_pose(problem)
            base.append(time.perf_counter() - t0)
        t_base = statistics.median(base)
        for k in args.k:
            t0 = time.perf_counter()
            R.build_robust_nlp(problem, k, args.objective)
            t_build = time.perf_counter() - t0
            times, iters, ok = [], [], True
            for rep in range(args.repeat):
                sc = scenarios(problem, k, args.seed + rep)
                t0 = time.perf_counter()
                best, log = R.solve_robust_pose(problem, nominal, sc, args.objective)
                times.append(time.perf_counter() - t0)
                iters.append(sum(e["iterations"] for e in log))
                ok &= best is not None
            t = statistics.median(times)
            print(f"{n:>3} {k:>5} {t_build:>9.2f} {t:>9.2f} {int(statistics.median(iters)):>7} {t_base:>9.2f} "
                  f"{t / t_base:>7.1f} {'yes' if ok else 'NO':>9}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
