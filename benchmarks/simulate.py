"""Simulation speed: the Fig. 11 case (0.8 s, 100 N for 0.1 s at the tip of link 2) under IC2.

A second table runs the same pulse for 2 s with LuGre joint friction, whose bristle states make
the ODE stiff. Runs the same closed-loop equations with several integrators in this process and prints simulated
seconds per wall second, with the ratio to the baseline (interpreted CasADi Functions called from
scipy's RK45). The one-time costs (building the symbolic loop, compiling C, creating the cvodes
integrators) are reported apart and are not in the speed figures.

    python benchmarks/simulate.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from dataclasses import replace
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dynamics import load_robot  # noqa: E402
from planner.friction import Friction  # noqa: E402
from planner.simulation import ForcePulse, Scenario, run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

VARIANTS = [
    ("baseline: scipy RK45, interpreted casadi", dict(integrator="scipy", method="RK45", compiled=False)),
    ("scipy DOP853, interpreted casadi", dict(integrator="scipy", method="DOP853", compiled=False)),
    ("scipy DOP853, compiled C RHS", dict(integrator="scipy", method="DOP853", compiled=True)),
    ("scipy LSODA, compiled C RHS + Jacobian", dict(integrator="scipy", method="LSODA", compiled=True)),
    ("casadi cvodes (default)", dict(integrator="cvodes")),
]


def bench(robot, base, repeat, title):
    rows, ref = [], None
    for label, kw in VARIANTS:
        sc = replace(base, **kw)
        tic = time.perf_counter()
        run_scenario(robot, sc, "ic2")           # builds, compiles, creates integrators
        setup = time.perf_counter() - tic
        integ, total = [], []
        for _ in range(repeat):
            res = run_scenario(robot, sc, "ic2")
            integ.append(res.timings["integrate_s"])
            total.append(res.timings["integrate_s"] + res.timings["outputs_s"])
        ti, tt = statistics.median(integ), statistics.median(total)
        peaks = res.metrics.peak("impact")
        if ref is None:
            ref = (ti, tt, peaks)
        rows.append((label, setup, sc.t_end / ti, sc.t_end / tt, ref[0] / ti, ref[1] / tt, res.nfev,
                     max(abs(a - b) for a, b in zip(peaks, ref[2]))))
    print(f"{title}: {base.t_end} s simulated, {res.t.size} output samples, rtol {base.rtol:g}, "
          f"atol {base.atol:g}; median of {repeat} runs")
    print(f"{'variant':<42}{'setup s':>9}{'sim s/wall s':>14}{'incl. outputs':>15}{'vs baseline':>13}"
          f"{'(incl.)':>9}{'f evals':>9}{'|d peak| N':>12}")
    for label, setup, sp_i, sp_t, ratio, ratio_t, nfev, dpk in rows:
        print(f"{label:<42}{setup:>9.3f}{sp_i:>14.1f}{sp_t:>15.1f}{ratio:>12.1f}x{ratio_t:>8.1f}x"
              f"{nfev:>9d}{dpk:>12.2e}")
    print()
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per variant (median reported)")
    args = ap.parse_args(argv)
    robot = load_robot(ROOT / "problems" / "table1_planar.yaml")
    pulse = ForcePulse(link=2, s=1.0, magnitude=100.0, duration=0.1, t0=0.5)
    base = Scenario(q0=(0.0, 0.0, 0.0, -math.pi / 2, math.pi / 2), v0=(0.0,) * 5, t_end=0.8, impact=pulse)
    rows = bench(robot, base, args.repeat, "Fig. 11 case under IC2")
    stiff = replace(base, t_end=2.0, friction=Friction(model="lugre", coulomb=1.0, stiction=1.5, viscous=0.2))
    bench(robot, stiff, max(1, args.repeat // 2),
          "same pulse, 2 s, LuGre joint friction (sigma0 1e4 N m/rad bristles: a stiff ODE)")
    print("sim s/wall s: integration only; incl. outputs: plus the Newton-Euler reactions, momentum and energy "
          "at every output sample. |d peak|: peak joint reaction during the pulse against the baseline's.")
    fast = rows[-1][3]
    print(f"default path (cvodes), Fig. 11 case: {fast:.0f}x faster than real time including outputs "
          f"(floor 20x): {'ok' if fast >= 20 else 'BELOW FLOOR'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
