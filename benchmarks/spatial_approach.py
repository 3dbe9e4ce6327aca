"""Time the spatial approach OCP: the 7-DOF iiwa on its satellite (13 DOF, nq = 14, nv = 13).

Run from the repository root::

    python -m benchmarks.spatial_approach              # N = 50
    python -m benchmarks.spatial_approach --n 20 --repeat 2

The problem is problems/spatial_iiwa_approach.yaml (its collision section off unless --collision).
Rows, all in one process:

* ``cold build``: code generation and C compilation of the kernels into an empty cache, then the
  NLP and the solver (``sa.SpatialApproachSolver(compile=True)``);
* ``cached build``: the same with the libraries on disk (a new process would see this);
* ``ipopt`` / ``fatrop`` warm solves: the built solver called again on the same numbers (median of
  ``--repeat``), iterations, and the share of the time spent in the NLP callbacks;
* ``naive`` (at ``--naive-n``, default 10, with ours timed at the same N): the same NLP written the obvious way -- the explicit forward dynamics a = M^-1 (S^T tau - h)
  with CasADi's symbolic inverse of M, everything expanded into one SX graph, CasADi's own
  derivatives, no kernels, interpreted -- as the baseline ("x naive" = its time / ours).

The load average is printed before and after: timings on a shared machine are noisy, compare the
ratios of one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if not __package__:
    sys.path.insert(0, str(ROOT))

from dynamics.store import STORE  # noqa: E402
from planner import spatial_approach as sa  # noqa: E402


def _callbacks(stats) -> float:
    return sum(v for k, v in stats.items() if k.startswith("t_wall_nlp"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50, help="collocation intervals N (default 50)")
    ap.add_argument("--repeat", type=int, default=3, help="warm solves per solver, median kept (default 3)")
    ap.add_argument("--collision", action="store_true", help="keep the problem's collision constraints")
    ap.add_argument("--stages", type=int, default=None, help="Radau stages d per interval (default: the problem's)")
    ap.add_argument("--no-naive", action="store_true", help="skip the naive baseline")
    ap.add_argument("--naive-n", type=int, default=10,
                    help="N of the naive baseline (default 10: at N = 50 its expanded SX graph takes longer than "
                         "20 min to build and solve on 2 loaded cores); ours is also timed at that N for the ratio")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    pb = sa.load_spatial_approach(ROOT / "problems" / "spatial_iiwa_approach.yaml")
    pb = dataclasses.replace(pb, intervals=args.n, collision=pb.collision if args.collision else None,
                             stages=args.stages or pb.stages)
    print(f"# spatial approach benchmark: {pb.robot.name}, nq = {pb.robot.nq}, nv = {pb.robot.nv}, N = {pb.intervals}, "
          f"d = {pb.stages}, collision {'on' if pb.collision else 'off'}; casadi {ca.__version__}, {os.cpu_count()} CPUs; "
          f"load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        os.environ["PREIMPACT_CACHE"] = cache
        STORE.clear()
        t0 = time.perf_counter()
        S = sa.SpatialApproachSolver(pb, compile=True)
        lbx, ubx, lbg, ubg = S.form.bounds(pb)
        S.solver("ipopt", lbg, ubg)
        cold = time.perf_counter() - t0
        k = S.build_info["kernels"]
        print("cold build", cold, flush=True)
        rows.append(("cold build", cold, f"generate {k['generate']:.1f} s, compile {k['compile']:.1f} s, "
                                         f"C {sum(k['bytes'].values()) / 1e6:.1f} MB"))
        STORE.clear()
        t0 = time.perf_counter()
        S = sa.SpatialApproachSolver(pb, compile=True)
        S.solver("ipopt", lbg, ubg)
        rows.append(("cached build", time.perf_counter() - t0, "libraries from disk, NLP and Ipopt built"))
        results = {}
        for name in ("ipopt", "fatrop"):
            t0 = time.perf_counter()
            S.solver(name, lbg, ubg)
            tb = time.perf_counter() - t0
            times, res = [], None
            for _ in range(args.repeat):
                res = S.solve(pb, solver=name, least_violation=False)
                times.append(res.timings["solve_s"])
            st = S.solver(name, lbg, ubg).stats()
            med = statistics.median(times)
            results[name] = (med, res)
            print(name, med, res.iterations, flush=True)
            rows.append((f"{name} warm solve", med, f"{res.iterations} iterations, {res.status.value}, objective "
                                                    f"{res.objective:.10g}, callbacks {_callbacks(st):.2f} s, "
                                                    f"solver build {tb:.1f} s"))
        if not args.no_naive:
            nn = args.naive_n or args.n
            pn = dataclasses.replace(pb, intervals=nn)
            if nn != args.n:  # ours at the naive's N, for the ratio
                Sn = sa.SpatialApproachSolver(pn, compile=True)
                times = [Sn.solve(pn, solver="ipopt", least_violation=False).timings["solve_s"]
                         for _ in range(args.repeat)]
                rows.append((f"ipopt warm solve N={nn}", statistics.median(times), "ours at the naive's N"))
                print(rows[-1], flush=True)
            t0 = time.perf_counter()
            form = sa.Formulation(pn, dynamics="explicit_inv")
            nlp = form.nlp()
            solver = ca.nlpsol("naive", "ipopt", nlp, dict(sa.IPOPT_OPTIONS, expand=True,
                                                           **{"ipopt.tol": pn.tol, "ipopt.max_iter": pn.max_iter}))
            tb = time.perf_counter() - t0
            lbx, ubx, lbg, ubg = form.bounds(pn)
            x0 = np.clip(sa.initial_guess(pn, form), lbx, ubx)
            times = []
            for _ in range(max(1, min(args.repeat, 2))):
                t0 = time.perf_counter()
                sol = solver(x0=x0, p=form.parameters(pn), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
                times.append(time.perf_counter() - t0)
            st = solver.stats()
            rows.append(("naive build", tb, f"one SX graph (expand), N = {nn}"))
            rows.append(("naive warm solve", statistics.median(times),
                         f"{st['iter_count']} iterations, {st['return_status']}, objective {float(sol['f']):.10g}"))
    best = min(results, key=lambda k: results[k][0])
    print(f"\n| {'row':<20} | {'time s':>9} | {'x naive':>8} | notes |")
    print(f"|{'-' * 22}|{'-' * 11}|{'-' * 10}|-------|")
    naive = next((t for r, t, _ in rows if r == "naive warm solve"), None)
    nn = args.naive_n or args.n
    for r, t, note in rows:
        same_n = (r == f"ipopt warm solve N={nn}") if nn != args.n else (r.endswith("warm solve") and "naive" not in r)
        ratio = f"{naive / t:8.1f}" if naive and same_n else " " * 8
        print(f"| {r:<20} | {t:9.3f} | {ratio} | {note} |")
    load1 = os.getloadavg()
    print(f"\nfaster OCP solver here: {best} (problem key solver.ocp); load average {load1[0]:.2f} {load1[1]:.2f} "
          f"{load1[2]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
