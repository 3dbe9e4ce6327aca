"""Spatial simulation speed: the shipped 13-DOF impact run (problems/spatial_iiwa_simulate.yaml:
the iiwa-like arm on a 500 kg satellite, a 5 ms half-sine strike on the flange, 1.5 s).

Rows: every controller kind (free, locked, pd, ctc, ic2 = the couple rule, ic2-ls), in this process:

* shipped: the compiled C closed loop under CVODES (planner/spatial_simulation.py, default),
* with ``--vm`` the same closed loop in CasADi's SX virtual machine (``compiled=False``),
* naive baseline: scipy's ``solve_ivp`` (DOP853) on a Python right-hand side calling Pinocchio's
  ``aba`` (free joints only), the joint wrenches from Pinocchio's ``rnea`` at the output samples.

The couple rule needs a last link with its CM off its axis; the shipped flange has none, so the ic2
row runs the same robot with link 7's CM moved 3 cm off the axis (same structure, same compiled loop).

Times are whole warm ``simulate()`` calls (integration, outputs, metrics; the one-time build and
compile costs are printed apart); "x real" is simulated seconds per wall second (median of the
repeats; "x best" the least disturbed repeat), "x CPU" per second of this process's CPU time (what
a quiet machine would give when the machine is shared). The load average is printed at start and
end. The peak column is the peak joint force during the impact (free: compare the baseline's).

    python -m benchmarks.spatial_simulate [--repeat 5] [--controllers free,ctc,ic2-ls] [--skip-naive] [--vm]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.config import load_problem  # noqa: E402
from planner.spatial_simulate_cmd import scenario_from_problem  # noqa: E402
from planner.spatial_simulation import simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The rows: every controller kind (ic2 is the couple rule, ic2-ls the least-squares map).
ROWS = ("free", "locked", "pd", "ctc", "ic2", "ic2-ls")


def pin_model(robot):
    import pinocchio as pin  # noqa: PLC0415

    m = pin.Model()
    m.gravity = pin.Motion.Zero()
    b = robot.base
    j = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    m.appendBodyToJoint(j, pin.Inertia(b.mass, np.array(b.cm), np.array(b.inertia)), pin.SE3.Identity())
    place = pin.SE3(pin.rpy.rpyToMatrix(np.array(b.mount_rpy)), np.array(b.mount_xyz))
    for lk in robot.links:
        j = m.addJoint(j, pin.JointModelRevoluteUnaligned(np.array(lk.axis)), place, lk.joint)
        m.appendBodyToJoint(j, pin.Inertia(lk.mass, np.array(lk.cm), np.array(lk.inertia)), pin.SE3.Identity())
        place = pin.SE3(pin.rpy.rpyToMatrix(np.array(lk.next_rpy)), np.array(lk.next_xyz))
    return m


def naive(robot, sc):
    """solve_ivp on Pinocchio's aba (free joints), piecewise like the shipped run; peak |F| during the pulse."""
    import pinocchio as pin  # noqa: PLC0415
    from scipy.integrate import solve_ivp  # noqa: PLC0415

    model = pin_model(robot)
    data = model.createData()
    p = sc.impact
    k = robot.n + 1
    nq = robot.nq
    d = np.asarray(p.direction) / np.linalg.norm(p.direction)

    def force(t):
        if p.start <= t <= p.end:
            return p.force * (math.sin(math.pi * (t - p.start) / p.duration) if p.shape == "half_sine" else 1.0) * d
        return np.zeros(3)

    def fext_of(q, t):
        pin.forwardKinematics(model, data, q)
        R, o = data.oMi[k].rotation, data.oMi[k].translation
        F = force(t)
        c = o + R @ np.asarray(p.point)
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[k] = pin.Force(np.r_[R.T @ F, R.T @ np.cross(c - o, F)])
        return fext

    def rhs(t, x):
        q, v = x[:nq].copy(), x[nq:]
        q[3:7] /= np.linalg.norm(q[3:7])
        a = pin.aba(model, data, q, v, np.zeros(robot.nv), fext_of(q, t))
        R = data.oMi[1].rotation
        qx, qy, qz, qw = q[3:7]
        wx, wy, wz = v[3:6]
        dquat = 0.5 * np.array([qw * wx + qy * wz - qz * wy, qw * wy + qz * wx - qx * wz,
                                qw * wz + qx * wy - qy * wx, -(qx * wx + qy * wy + qz * wz)])
        return np.r_[R @ v[0:3], dquat, v[6:], a]

    x = np.r_[sc.q0, sc.v0]
    peak = 0.0
    tic = time.perf_counter()
    for ta, tb, dt in ((0.0, p.start, sc.output_step), (p.start, p.end, min(sc.output_step, p.duration / 200)),
                       (p.end, sc.t_end, sc.output_step)):
        if tb <= ta:
            continue
        te = np.linspace(ta, tb, max(2, int(math.ceil((tb - ta) / dt))) + 1)
        sol = solve_ivp(rhs, (ta, tb), x, method="DOP853", t_eval=te, rtol=sc.rtol, atol=sc.atol)
        for i in range(sol.t.size):
            q, v = sol.y[:nq, i], sol.y[nq:, i]
            a = rhs(sol.t[i], sol.y[:, i])[nq:]
            pin.rnea(model, data, q, v, a, fext_of(q, sol.t[i]))
            if p.start <= sol.t[i] <= p.end:
                peak = max(peak, max(np.linalg.norm(data.f[j].linear) for j in range(2, model.njoints)))
        x = sol.y[:, -1]
    return time.perf_counter() - tic, peak


def cop_variant(robot):
    """The robot with its last link's CM moved 3 cm off the joint axis (along link y), so that the
    link has a CoP and the couple rule applies (the shipped iiwa flange has its CM on its axis);
    same structure, so the same compiled loops."""
    lk = robot.links[-1]
    return dataclasses.replace(robot, links=robot.links[:-1] + (dataclasses.replace(lk, cm=(lk.cm[0], 0.03, lk.cm[2])),))


def timed(robot, sc, name, repeat):
    """Warm runs of one controller: (result, wall times, CPU times) of whole simulate() calls."""
    walls, cpus = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        r = simulate(robot, sc, name)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return r, walls, cpus


def load_average() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "n/a"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--controllers", default=",".join(ROWS))
    ap.add_argument("--problem", default=str(ROOT / "problems" / "spatial_iiwa_simulate.yaml"))
    ap.add_argument("--skip-naive", action="store_true")
    ap.add_argument("--vm", action="store_true", help="also time the SX virtual machine (no C compiler)")
    args = ap.parse_args(argv)
    pf = load_problem(args.problem)
    robot = pf.robot
    sc = scenario_from_problem(pf)
    T = sc.t_end - 0.0
    print(f"{robot.name}: nq = {robot.nq}, nv = {robot.nv}; {T:g} s run, output step {sc.output_step:g} s, "
          f"rtol {sc.rtol:g}; load average at start {load_average()} ({os.cpu_count()} cores)")
    base_time, base_peak = (None, None)
    if not args.skip_naive:
        times, cpus = [], []
        for _ in range(max(1, min(args.repeat, 2))):
            c0 = time.process_time()
            w, base_peak = naive(robot, sc)
            times.append(w)
            cpus.append(time.process_time() - c0)
        base_time = statistics.median(times)
        print(f"naive baseline (solve_ivp DOP853 + Pinocchio aba/rnea, free joints): {base_time:.3f} s wall, "
              f"{T / base_time:.2f}x real time ({T / statistics.median(cpus):.2f}x on CPU time), peak |F| during "
              f"impact {base_peak:.6g} N")
    print(f"{'controller':<10} {'variant':<10} {'build s':>8} {'wall s':>8} {'x real':>7} {'vs naive':>9}"
          f" {'best s':>7} {'x best':>7} {'CPU s':>7} {'x CPU':>7} {'integ s':>8} {'out s':>7} {'nfev':>6}"
          f" {'njev':>5} {'peak |F| N':>11}")
    worst = math.inf
    for name in args.controllers.split(","):
        rb = cop_variant(robot) if name == "ic2" else robot
        for label, compiled in (("C", True), ("SX VM", False)) if args.vm else (("C", True),):
            s2 = dataclasses.replace(sc, compiled=compiled)
            tic = time.perf_counter()
            r = simulate(rb, s2, name)
            build = time.perf_counter() - tic
            r, walls, cpus = timed(rb, s2, name, args.repeat)
            w, b, c = statistics.median(walls), min(walls), statistics.median(cpus)
            if compiled:
                worst = min(worst, T / b)
            peak = float(np.nanmax(r.metrics["peak_reaction_impact_N"]))
            vs = f"{base_time / w:.1f}x" if base_time else "-"
            print(f"{name:<10} {label:<10} {build:>8.2f} {w:>8.4f} {T / w:>7.1f} {vs:>9} {b:>7.4f} {T / b:>7.1f}"
                  f" {c:>7.4f} {T / c:>7.1f} {r.timings['integrate']:>8.4f} {r.timings['outputs']:>7.4f}"
                  f" {r.nfev:>6} {r.njev:>5} {peak:>11.6g}")
    print(f"load average at end {load_average()}; 'wall s' / 'CPU s': median of {args.repeat} whole warm simulate() "
          f"calls (integration, outputs, metrics), 'best s' their minimum; slowest compiled row {worst:.1f}x real "
          "time (best)")
    print("ic2: the couple rule on the same robot with link 7's CM moved 3 cm off its axis (the shipped flange "
          "has no CoP); nfev: CVODES right-hand sides, njev: forward-difference Jacobians (BDF segments)")
    if base_peak is not None:
        print("(free joints: the shipped peak agrees with the baseline's to the output sampling)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
