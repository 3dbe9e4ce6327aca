"""Completeness and speed of the stage-1 pose search on problems built from their answer.

Run from the repository root::

    python -m benchmarks.pose_search                  # 200 problems (40 per n = 2..6), timings
    python -m benchmarks.pose_search --count 500 --no-compiled

Every problem comes from tests/pose_generators.py: a random robot of n links (masses,
inertias, CM along and across the axis, joint distances, joint limits), a random impact pose
meeting the hard guidelines (links normal in a random sign pattern, impact normal to the last
link at its CoP; a third of the poses sit inside the tolerance bands rather than at their
centre), the target placed on it, the base fixed at the pose's base position, placed by
momentum (``cm``), or free; free, IC2 or partly locked joints. The generating pose is feasible,
so anything but success is a search failure.

Part 1, completeness: every problem solved by ``planner.pose.solve_pose`` (interpreted NLP:
each random robot would otherwise compile its own). Reported per n: found (success, verified
independently), no worse (objective <= the generating pose's + 1e-6), the largest exact
Omega~ of the found poses on the problems whose generating pose has Omega~ = 0, and the
baseline in the same process: the search before issue 8 (q_2..q_n all +90 or all -90 deg x
the base attitude offsets, each start solved alone on the hard problem).

Part 2, speed: per n one robot (full-circle joint limits) and 10 generated targets on it; the
stage-1 solve (``solve_pose`` on a built NLP: starts, stacked solves, polish, verification)
timed warm, compiled and interpreted, median of 3 per target, against the two-pattern
baseline through the same stacked solver (``legacy``: its starts, same NLP, same
verification; its main search only, up to where it finds a pose or finds none). Wall
clock, perf_counter.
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

import numpy as np  # noqa: E402

from planner import pose as P  # noqa: E402
from planner.problem import replace  # noqa: E402
from pose_generators import generated_case, legacy_finds, legacy_search, random_robot  # noqa: E402

BASES = ("cm", "fixed", "free")
MODES = ("free", "free", "ic2", "mixed")


def _with_compile(problem, compile_):
    return replace(problem, solver=replace(problem.solver, compile=compile_))


def _case(i: int, n: int, robot=None):
    """The i-th generated problem for n links (placement, joint modes and perturbation cycle)."""
    base = BASES[i % 3]
    mode = MODES[(i // 3) % 4]
    if mode == "mixed" and base == "free":
        mode = "free"  # a free base makes each family a continuum: "no worse" would be a local claim
    perturb = 0.9 if i % 3 == 2 and robot is None else 0.0
    return generated_case(1000 * n + i, n, base=base, mode=mode, perturb=perturb, robot=robot), mode, perturb


def completeness(count: int) -> list[dict]:
    rows = []
    per_n = max(1, count // 5)
    for n in range(2, 7):
        found = worse = old = 0
        om_max, times, fails = 0.0, [], []
        for i in range(per_n):
            case, mode, perturb = _case(i, n)
            pb = _with_compile(case.problem, False)
            t0 = time.perf_counter()
            res = P.solve_pose(pb, case.mb)
            times.append(time.perf_counter() - t0)
            ok = bool(res.success)
            found += ok
            if ok and res.objective > case.objective + 1e-6 * abs(case.objective) + 1e-6:
                worse += 1
            if ok and mode in ("free", "ic2") and perturb == 0.0:
                om_max = max(om_max, float(np.max(res.omega)))
            if not ok:
                fails.append(f"seed {1000 * n + i}: {res.message[:120]}")
            old += legacy_finds(pb, case.mb)
        rows.append(dict(n=n, total=per_n, found=found, no_worse=found - worse, old=old, omega=om_max,
                         median=statistics.median(times), worst=max(times), fails=fails))
    return rows


def _legacy(problem, mb=None):
    return legacy_search(problem, mb if mb is not None else P.numeric_multibody(problem))


def _no_least_violation(problem, mb, nlp, found, timings, total_iter, design, start_log, runs, cm):
    from planner.result import PoseResult

    return PoseResult(success=False, starts=start_log)


def speed(compiled: bool, targets: int = 10, repeat: int = 3) -> list[dict]:
    rows = []
    for n in range(2, 7):
        robot = random_robot(np.random.default_rng(77 + n), n)
        cases = [_case(i, n, robot=robot)[0] for i in range(targets)]
        row = dict(n=n)
        for label, comp in (("compiled", True), ("interpreted", False))[0 if compiled else 1:]:
            t0 = time.perf_counter()
            P.build_nlp(_with_compile(cases[0].problem, comp), cases[0].mb)
            row[f"build_{label}"] = time.perf_counter() - t0
            for variant in ("complete", "legacy"):
                med, ok, starts = [], 0, []
                saved, saved_lv = P.search, P._least_violation
                try:
                    if variant == "legacy":
                        # Its main search only: where it finds nothing, the time to say so (the
                        # least-violation re-solves that would follow are not the baseline's).
                        P.search, P._least_violation = _legacy, _no_least_violation
                    for case in cases:
                        pb = _with_compile(case.problem, comp)
                        P.solve_pose(pb, case.mb)   # warm: libraries loaded, caches filled
                        ts = []
                        for _ in range(repeat):
                            t0 = time.perf_counter()
                            res = P.solve_pose(pb, case.mb)
                            ts.append(time.perf_counter() - t0)
                        med.append(statistics.median(ts))
                        ok += bool(res.success)
                        starts.append(len(res.starts))
                finally:
                    P.search, P._least_violation = saved, saved_lv
                row[f"{variant}_{label}"] = statistics.median(med)
                row[f"{variant}_{label}_max"] = max(med)
                row[f"{variant}_ok"] = ok
                row[f"{variant}_starts"] = statistics.median(starts)
        rows.append(row)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=200, help="generated problems in part 1 (split over n = 2..6)")
    ap.add_argument("--no-compiled", action="store_true", help="part 2 interpreted only (no C compile per n)")
    ap.add_argument("--skip-completeness", action="store_true")
    args = ap.parse_args(argv)
    print("preimpact stage-1 search benchmark (problems built from a feasible pose)")
    print(f"  {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}, python {platform.python_version()}, "
          f"stack of {P.STACK_SIZE} copies")
    if not args.skip_completeness:
        t0 = time.perf_counter()
        rows = completeness(args.count)
        total = sum(r["total"] for r in rows)
        found = sum(r["found"] for r in rows)
        print(f"\n  part 1: completeness, {total} generated problems ({time.perf_counter() - t0:.0f} s)")
        head = (f"  {'n':>3}{'problems':>10}{'found':>8}{'no worse':>10}{'max Omega~':>12}{'median s':>10}"
                f"{'worst s':>9}{'old search found':>18}")
        print(head)
        print("  " + "-" * (len(head) - 2))
        for r in rows:
            print(f"  {r['n']:>3}{r['total']:>10}{r['found']:>8}{r['no_worse']:>10}{r['omega']:>12.2e}"
                  f"{r['median']:>10.3f}{r['worst']:>9.3f}{r['old']:>18}")
        old = sum(r["old"] for r in rows)
        print(f"  success rate: {found}/{total} = {100.0 * found / total:.1f} % (old two-pattern search: "
              f"{old}/{total} = {100.0 * old / total:.1f} %)")
        for r in rows:
            for f in r["fails"]:
                print(f"    FAILED n={r['n']} {f}")
    t0 = time.perf_counter()
    rows = speed(compiled=not args.no_compiled)
    print(f"\n  part 2: stage-1 warm solve, median over 10 targets per robot (x3 each), ms "
          f"({time.perf_counter() - t0:.0f} s with builds)")
    labels = ["compiled", "interpreted"] if not args.no_compiled else ["interpreted"]
    head = f"  {'n':>3}" + "".join(f"{f'{v} {l}':>24}" for l in labels for v in ("complete", "legacy")) + \
        f"{'starts':>8}{'legacy starts':>15}{'found':>7}{'legacy found':>14}" + \
        "".join(f"{f'build {l} s':>20}" for l in labels)
    print(head)
    print("  " + "-" * (len(head) - 2))
    for r in rows:
        line = f"  {r['n']:>3}"
        for l in labels:
            for v in ("complete", "legacy"):
                line += f"{1e3 * r[f'{v}_{l}']:>16.1f} (max {1e3 * r[f'{v}_{l}_max']:>.0f})".rjust(24)
        line += f"{r['complete_starts']:>8.0f}{r['legacy_starts']:>15.0f}{r['complete_ok']:>7}{r['legacy_ok']:>14}"
        line += "".join(f"{r[f'build_{l}']:>20.1f}" for l in labels)
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
