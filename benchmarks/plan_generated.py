"""Full plans (stage 1, stage 2 and its verification) on problems built from a feasible pose.

Run from the repository root::

    python -m benchmarks.plan_generated                 # 100 problems (20 per n = 2..6)
    python -m benchmarks.plan_generated --count 200 --limits random --check

Every problem comes from tests/pose_generators.py (``generated_case``: a random robot of n links,
a random impact pose meeting the hard guidelines, the target on it, the base placed by momentum,
``cm``; full-circle joint limits by default, 0.01 deg bands on normal_links / normal_impact). The
generating pose is feasible, so anything but exit status 0 is a planner failure: the table gives,
per n, the plans that succeeded (status 0: the independent re-simulation of the approach meets
every hard guideline, planner/resim.py), how they got there (first solve verified, re-solved with
tightened margins on the same mesh, planned against the re-simulation drift, mesh refined), and
the stage-2 times: the solves (all rounds) and the verification (re-simulations and the refined
warm starts), medians and maxima. Every failure is printed with its message.

The NLPs are interpreted (each random robot of one n shares a structure, but the hard/soft
guideline sets vary; ``--compiled`` compiles one library per structure, cached). Wall clock,
perf_counter, on whatever else runs on the machine: the load average is printed.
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
sys.path.insert(0, str(ROOT / "tests"))

from planner.planning import plan  # noqa: E402
from planner.vocabulary import Status  # noqa: E402
from planner.problem import replace  # noqa: E402
from pose_generators import generated_case  # noqa: E402


def _how(ver: dict) -> str:
    if not ver or not ver["resolves"]:
        return "first"
    if ver.get("intervals", 0) > ver["rounds"][0].get("intervals", 0):
        return "refined"
    return "offset" if ver.get("offsets") else "margins"


def run(count: int, limits: str, compiled: bool, check: bool, seed0: int) -> list[dict]:
    rows = []
    per_n = max(1, count // 5)
    for n in range(2, 7):
        row = dict(n=n, total=per_n, ok=0, how={"first": 0, "margins": 0, "offset": 0, "refined": 0},
                   solve=[], verify=[], total_s=[], intervals=[], fails=[])
        for i in range(per_n):
            seed = seed0 + 1000 * n + i
            case = generated_case(seed, n, base="cm", limits=limits)
            pb = replace(case.problem, solver=replace(case.problem.solver, compile=compiled))
            t0 = time.perf_counter()
            res = plan(pb, verify=check)
            row["total_s"].append(time.perf_counter() - t0)
            ap = res.approach
            if ap is not None and ap.get("verification"):
                t = ap.timings
                row["solve"].append(t.get("solve_s", float("nan")))
                row["verify"].append(t.get("resimulate_s", float("nan")))
                row["intervals"].append(ap.verification.get("intervals", 0))
            if res.status is Status.SUCCESS:
                row["ok"] += 1
                row["how"][_how(ap.verification)] += 1
            else:
                row["fails"].append(f"seed {seed}: {res.message[:400]}")
            print(f"    n={n} seed={seed} status={res.status} {row['total_s'][-1]:.1f} s", file=sys.stderr, flush=True)
        rows.append(row)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=100, help="generated problems (split over n = 2..6)")
    ap.add_argument("--limits", choices=("full", "random"), default="full", help="joint limits of the generator")
    ap.add_argument("--compiled", action="store_true", help="compile the NLPs (one library per structure)")
    ap.add_argument("--check", action="store_true", help="also run the simulation check of the impact")
    ap.add_argument("--seed", type=int, default=0, help="offset of the generator seeds")
    args = ap.parse_args(argv)
    print("preimpact full-plan benchmark (problems built from a feasible pose, base placed by momentum)")
    print(f"  {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}, python {platform.python_version()}, "
          f"{'compiled' if args.compiled else 'interpreted'}, joint limits {args.limits}")
    t0 = time.perf_counter()
    rows = run(args.count, args.limits, args.compiled, args.check, args.seed)
    total = sum(r["total"] for r in rows)
    ok = sum(r["ok"] for r in rows)
    print(f"\n  {total} generated problems ({time.perf_counter() - t0:.0f} s; load average now "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    head = (f"  {'n':>3}{'problems':>10}{'exit 0':>8}{'first':>7}{'margins':>9}{'offset':>8}{'refined':>9}"
            f"{'max N':>7}{'stage-2 solve s':>22}{'verify s':>18}{'plan s':>18}")
    print(head)
    print("  " + "-" * (len(head) - 2))

    def med(xs):
        return f"{statistics.median(xs):.2f} (max {max(xs):.1f})" if xs else "-"

    for r in rows:
        h = r["how"]
        print(f"  {r['n']:>3}{r['total']:>10}{r['ok']:>8}{h['first']:>7}{h['margins']:>9}{h['offset']:>8}"
              f"{h['refined']:>9}{max(r['intervals'], default=0):>7}{med(r['solve']):>22}{med(r['verify']):>18}"
              f"{med(r['total_s']):>18}")
    print(f"  success rate: {ok}/{total} = {100.0 * ok / total:.1f} %")
    for r in rows:
        for f in r["fails"]:
            print(f"    FAILED n={r['n']} {f}")
    return 0 if ok == total else 1


if __name__ == "__main__":
    sys.exit(main())
