"""Throughput of uncertainty campaigns: impulse-model cases and time-domain cases per second.

Run from the repository root::

    python -m benchmarks.campaign                 # 2-link and 13-DOF fast path, time domain, 1 and 2 workers
    python -m benchmarks.campaign --cases 20000 --td 40 --repeat 3

Rows (each the best of ``--repeat`` runs):

* ``fast path``      :class:`planner.campaign.cases.CaseEvaluator` in this process: the mapped,
                     compiled case kernel on ``--cases`` drawn cases (sampling included), one core;
* ``batch task``     one campaign task in this process: draw, evaluate, write the Parquet file;
* ``naive loop``     the baseline: a Python loop over single-case calls of the same parametric
                     ``impact_analysis`` / ``impact`` Function (CasADi's VM), inputs built in numpy;
* ``rebuild``        what a campaign would cost if the numbers were folded into the code: a
                     ``Multibody(robot_case)`` and its Function built per case (a few cases);
* ``time domain``    ``planner.simulation.run_scenario`` per case (the Table 1 plan's pulse) under
                     free joints and IC2, nominal robot numbers (``time_domain.robot: nominal``)
                     and per-case robots (``robot: case``: the simulator rebuilds its closed loops);
* ``dask N``         the whole engine on an embedded LocalCluster of N workers, warmed up by a
                     first small campaign (imports, kernel and closed-loop loads): wall-clock
                     cases/s of the run phase (``--cases`` cases in batches of ``--batch``; time
                     domain in batches of 5), and the 2-worker over 1-worker ratio.

The machine is shared: the figures move with its load (printed).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dynamics import Multibody, load_robot  # noqa: E402
from planner.campaign.cases import CaseEvaluator, NominalImpact, case_inputs, z_names  # noqa: E402
from planner.uncertainty import parse  # noqa: E402

PLANAR = {"contact_along_m": {"dist": "uniform", "low": -0.02, "high": 0.02},
          "contact_across_m": {"dist": "uniform", "low": -0.005, "high": 0.005},
          "direction_deg": {"dist": "uniform", "low": -5, "high": 5},
          "impulse_rel": {"dist": "uniform", "rel": 0.1},
          "q_deg": {"dist": "normal", "sd": 0.2},
          "robot": {"links[0].mass": {"dist": "uniform", "rel": 0.1}, "links[1].mass": {"dist": "uniform", "rel": 0.1},
                    "links[1].inertia": {"dist": "uniform", "rel": 0.1}}}
SPATIAL = {"contact_along_m": {"dist": "uniform", "low": -0.01, "high": 0.01},
           "contact_across_m": {"dist": "uniform", "low": 0.0, "high": 0.01},
           "direction_deg": {"dist": "uniform", "low": 0, "high": 5},
           "impulse_rel": {"dist": "uniform", "rel": 0.1},
           "q_deg": {"dist": "normal", "sd": 0.2},
           "robot": {"links[6].mass": {"dist": "uniform", "rel": 0.1}, "links[5].mass": {"dist": "uniform", "rel": 0.1}}}


def best(fn, repeat: int):
    t_best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        t_best = min(t_best, time.perf_counter() - t0)
    return t_best, out


def planar_nominal():
    robot = load_robot(ROOT / "problems" / "table1_planar.yaml")
    return NominalImpact(robot, (0.0, 0.0, 0.0, math.radians(20), math.radians(90)), (0.0,) * 5, 2, (0.7167, 0.0),
                         (-0.939693, -0.342020), 1.0, duration_s=0.01, start_s=0.02)


def spatial_nominal():
    robot = load_robot(ROOT / "problems" / "spatial_iiwa_satellite.yaml")
    q = np.zeros(robot.nq)
    q[6] = 1.0
    q[7:] = np.radians([20, 40, -30, -70, 25, 50, 0])
    return NominalImpact(robot, tuple(q), (0.0,) * robot.nv, 7, (0.0, 0.0, 0.03), (0.0, 0.0, -1.0), 2.0)


def naive(nom, unc, n):
    """A Python loop of single-case calls of the same parametric Function (CasADi's VM)."""
    from planner.campaign.cases import _modes, _multibody  # noqa: PLC0415

    mb = _multibody(nom.robot)
    f = mb.impact_analysis(nom.link, _modes(nom)) if not nom.spatial else mb.impact(nom.link, "free")
    s = unc.sample(n, 1)
    zn = z_names(nom.robot)
    th = s.theta()
    dt = np.zeros(len(nom.robot.actuated))

    def run():
        out = []
        for i in range(n):
            z = [s.get(c)[i] for c in zn]
            inp = case_inputs(nom, z, th[i])
            out.append(f(q=inp["q"], v=nom.v, p=inp["p"], P=inp["impulse"] * inp["u"], dtau=dt, theta=th[i]))
        return out

    return run


def rebuild(nom, unc, n):
    """Numbers folded into the code: a Multibody and its impact Function built per case."""
    s = unc.sample(n, 1)
    th = s.theta()
    zn = z_names(nom.robot)

    def run():
        for i in range(n):
            r = nom.robot.with_parameters(tuple(th[i]))
            inp = case_inputs(nom, [s.get(c)[i] for c in zn], th[i])
            Multibody(r).impact_analysis(nom.link, "free")(q=inp["q"], v=nom.v, p=inp["p"], P=inp["impulse"] * inp["u"],
                                                          dtau=np.zeros(len(r.actuated)))
    return run


def time_domain(nom, unc, n, robot_case: bool):
    from planner.campaign.engine import time_domain_scenario  # noqa: PLC0415
    from planner.simulation import run_scenario  # noqa: PLC0415

    s = unc.sample(n, 3)
    th = s.theta()

    def run():
        for i in range(n):
            rc = nom.robot.with_parameters(tuple(th[i])) if robot_case else nom.robot
            sc = time_domain_scenario(nom, s, i, nom.impulse_Ns, shape="half_sine", post_s=0.05)
            for c in ("free", "ic2"):
                run_scenario(rc, sc, c)
    return run


def dask_run(client, cases: int, batch: int, td: int, base: Path) -> dict:
    """One campaign on ``client``'s cluster: run-phase rate (cases/s) and wall time (s)."""
    from planner.campaign import campaign  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "camp.yaml"
        td_text = f"  time_domain: {{cases: {td}, controllers: [free, ic2], batch: 5, robot: nominal}}\n" if td else ""
        path.write_text(f"campaign:\n  base: {base}\n  seed: 1\n  cases: {cases}\n  batch: {batch}\n"
                        "  uncertain:\n    contact_along_m: {dist: uniform, low: -0.04, high: 0.0}\n"
                        "    direction_deg: {dist: uniform, low: -5, high: 5}\n"
                        "    robot: {'links[1].mass': {dist: uniform, rel: 0.1}}\n" + td_text)
        t0 = time.perf_counter()
        res = campaign(path, out=Path(tmp) / "out", progress=False, client=client)
        wall = time.perf_counter() - t0
        return {"rate": (td or cases) / res.timings["run_s"], "wall": wall, "run": res.timings["run_s"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=20000, help="impulse cases per fast-path row")
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--naive", type=int, default=500, help="cases of the naive loop")
    ap.add_argument("--td", type=int, default=20, help="time-domain cases per row")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--dask-only", action="store_true")
    args = ap.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} on {os.cpu_count()} cores")
    rows = []
    for label, nom, unc_d in () if args.dask_only else (("2-link (Table 1)", planar_nominal(), PLANAR),
                              ("13-DOF (iiwa on satellite)", spatial_nominal(), SPATIAL)):
        unc = parse(unc_d, nom.robot)
        t0 = time.perf_counter()
        ev = CaseEvaluator(nom, batch=args.batch)
        build = time.perf_counter() - t0
        t, _ = best(lambda: ev.evaluate(unc.sample(args.cases, 1)), args.repeat)
        fast = args.cases / t
        rows.append((label, "fast path (sample + mapped compiled kernel)", fast, f"kernel load/build {build:.2f} s"))
        with tempfile.TemporaryDirectory() as tmp:
            from planner.campaign.engine import Task, run_task, version  # noqa: PLC0415

            task = Task("impulse", 0, 0, args.batch, nom, unc, tmp, "bench", 1, version(), args.batch)
            tt, _ = best(lambda: run_task(task), args.repeat)
        rows.append((label, "batch task (sample + kernel + Parquet)", args.batch / tt, ""))
        nv = min(args.naive, args.cases)
        tn, _ = best(naive(nom, unc, nv), 1)
        rows.append((label, "naive loop of single-case calls (baseline)", nv / tn, f"fast path {fast / (nv / tn):.0f}x"))
        if not nom.spatial:
            nr = 5
            tr, _ = best(rebuild(nom, unc, nr), 1)
            rows.append((label, "numbers folded in: Multibody built per case", nr / tr, f"fast path {fast * tr / nr:.0f}x"))
            for rc in (False, True):
                k = args.td if not rc else max(2, args.td // 5)
                ttd, _ = best(time_domain(nom, unc, k, rc), 1 if rc else args.repeat)
                rows.append((label, f"time domain, free + ic2, robot {'case' if rc else 'nominal'}", k / ttd, ""))
    print(f"\n{'robot':<28} {'row':<48} {'cases/s/core':>13}  note")
    for r in rows:
        print(f"{r[0]:<28} {r[1]:<48} {r[2]:>13.4g}  {r[3]}")
    if not args.no_dask:
        print(f"\nembedded LocalCluster, Table 1 analysis base, {args.cases} impulse cases in batches of {args.batch}; "
              f"{args.td} time-domain cases (free + ic2, batches of 5, robot: nominal)")
        base = ROOT / "problems" / "table1_analyze.yaml"
        res = {}
        from planner.campaign.engine import Cluster  # noqa: PLC0415

        for w in (1, 2):
            with Cluster(w) as cl:
                dask_run(cl, 4 * w * args.batch, args.batch, 10 * w, base)  # warm-up: imports, kernel and loop loads
                imp = dask_run(cl, args.cases, args.batch, 0, base)
                td = dask_run(cl, args.td, args.td, args.td, base)
            res[w] = (imp["rate"], td["rate"])
            print(f"  {w} worker(s): impulse {imp['rate']:.4g} cases/s (run phase {imp['run']:.2f} s, whole command "
                  f"{imp['wall']:.2f} s); time domain {td['rate']:.3g} cases/s (run phase {td['run']:.2f} s)")
        print(f"  scaling 1 -> 2 workers: impulse x{res[2][0] / res[1][0]:.2f}, time domain x{res[2][1] / res[1][1]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
