"""Time M, h and forward dynamics: CasADi (interpreted, compiled, compiled + map) against Pinocchio.

Run from the repository root::

    python -m benchmarks.dynamics            # N = 10000 states
    python -m benchmarks.dynamics --n 2000   # quicker

For the Table 1 robot and a 6-link planar chain, the same N random states
(q, v, tau, w_ext) are evaluated by

* ``casadi SX``      the SX Function of :class:`dynamics.Multibody`, called from Python per state;
* ``casadi C``       the same Function compiled by :mod:`dynamics.codegen`, called from Python per state;
* ``casadi C map``   the compiled Function's ``map(N)`` (serial, and "thread" with 2 threads),
  called once from Python on all N states stacked as columns, given as casadi.DM
  converted once before timing ("DM in"), and given as numpy arrays so that the
  call includes CasADi's numpy -> DM conversion ("numpy in");
* ``pinocchio``      ``pin.crba`` / ``pin.nonLinearEffects`` / ``pin.aba`` (with fext) on the
  same model (tests/test_dynamics_pinocchio.py builds it), called from Python in a loop.

Pinocchio's inputs are converted to its planar-joint velocity and local-frame
forces before timing, so neither side pays for conversions. Times are the
best of ``--repeat`` runs; "x pin" is Pinocchio's time divided by ours
(above 1: faster than Pinocchio from Python). A correctness line compares
the mapped CasADi forward dynamics with Pinocchio's aba on every state.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]
if not __package__:  # run as a file: benchmarks/ on sys.path would shadow the dynamics package
    here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != here]
    sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from dynamics import Multibody, load_robot, planar_chain  # noqa: E402
from dynamics.codegen import compile_functions  # noqa: E402
from test_dynamics_pinocchio import pin_configuration, pin_forces, pin_model, pin_velocity_map  # noqa: E402


def six_link():
    """A 6-link chain with lateral CM offsets (same kind of robot as the random tests)."""
    return planar_chain([30.0, 20.0, 15.0, 10.0, 6.0, 3.0], [3.33, 2.5, 1.2, 0.8, 0.3, 0.1],
                        [0.3, 0.3, 0.35, 0.3, 0.25, 0.2], [1.0, 1.0, 0.8, 0.7, 0.5, 0.4],
                        cm_offsets=[0.0, 0.02, -0.03, 0.01, 0.0, 0.02], actuation="reaction_wheel", name="six_link")


def random_states(robot, n, rng):
    nv = robot.nv
    q = np.vstack([rng.uniform(-3, 3, (2, n)), rng.uniform(-np.pi, np.pi, (nv - 2, n))])
    v = np.vstack([rng.uniform(-1, 1, (2, n)), rng.uniform(-2, 2, (nv - 2, n))])
    tau = rng.uniform(-50, 50, (len(robot.actuated), n))
    w = rng.uniform(-20, 20, (3, (robot.n + 1) * n))  # state k's wrenches are columns k*(n+1) ...
    return q, v, tau, w


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bench_robot(robot, n, repeat, flags):
    rng = np.random.default_rng(0)
    mb = Multibody(robot)
    q, v, tau, w = random_states(robot, n, rng)
    nb = robot.n + 1
    qs = [q[:, k] for k in range(n)]
    vs = [v[:, k] for k in range(n)]
    ts = [tau[:, k] for k in range(n)]
    ws = [w[:, k * nb:(k + 1) * nb] for k in range(n)]

    sx = {"M": mb.M, "h": mb.h, "fd": mb.fd}
    t0 = time.perf_counter()
    cc = compile_functions([mb.M, mb.h, mb.fd], f"bench_{robot.name}", flags=flags)
    t_compile = time.perf_counter() - t0
    mapped = {nm: f.map(n) for nm, f in cc.items()}
    threaded = {nm: f.map(n, "thread", 2) for nm, f in cc.items()}
    args_one = {"M": lambda k: (qs[k],), "h": lambda k: (qs[k], vs[k]), "fd": lambda k: (qs[k], vs[k], ts[k], ws[k])}
    args_np = {"M": (q,), "h": (q, v), "fd": (q, v, tau, w)}
    # The batch as casadi.DM, converted once (as Pinocchio's inputs are): SWIG's numpy -> DM
    # conversion costs about as much as the compiled evaluation itself, so it is timed apart.
    args_all = {nm: tuple(ca.DM(a) for a in a_np) for nm, a_np in args_np.items()}
    # SX-interpreted calls are slow: time them on a subset and scale per evaluation.
    n_sx = min(n, 2000)

    model = pin_model(robot)
    data = model.createData()
    S = np.array(mb.S)
    qp, vp, taup, fext = [], [], [], []
    for k in range(n):
        T, _ = pin_velocity_map(qs[k], vs[k])
        qp.append(pin_configuration(qs[k]))
        vp.append(T @ vs[k])
        taup.append(T @ (S.T @ ts[k]))
        fext.append(pin_forces(robot, qs[k], ws[k]))
    pin_calls = {
        "M": lambda: [pin.crba(model, data, qp[k]) for k in range(n)],
        "h": lambda: [pin.nonLinearEffects(model, data, qp[k], vp[k]) for k in range(n)],
        "fd": lambda: [pin.aba(model, data, qp[k], vp[k], taup[k], fext[k]) for k in range(n)],
    }

    rows = []
    for nm in ("M", "h", "fd"):
        t_pin = best_of(pin_calls[nm], repeat) / n
        t_sx = best_of(lambda: [sx[nm](*args_one[nm](k)) for k in range(n_sx)], repeat) / n_sx
        t_c1 = best_of(lambda: [cc[nm](*args_one[nm](k)) for k in range(n)], repeat) / n
        t_map = best_of(lambda: mapped[nm](*args_all[nm]), repeat) / n
        t_thr = best_of(lambda: threaded[nm](*args_all[nm]), repeat) / n
        t_np = best_of(lambda: mapped[nm](*args_np[nm]), repeat) / n
        pin_name = {"M": "crba", "h": "nonLinearEffects", "fd": "aba"}[nm]
        rows += [(nm, f"pinocchio {pin_name}, Python loop", t_pin, t_pin),
                 (nm, f"casadi SX, Python loop ({n_sx} states)", t_sx, t_pin),
                 (nm, "casadi C, Python loop", t_c1, t_pin),
                 (nm, "casadi C map(N) serial, 1 call, DM in", t_map, t_pin),
                 (nm, "casadi C map(N) thread x2, 1 call, DM in", t_thr, t_pin),
                 (nm, "casadi C map(N) serial, numpy in", t_np, t_pin)]

    # Correctness of what was timed: mapped fd against aba on all states.
    vdot = np.array(mapped["fd"](*args_all["fd"]))
    assert np.array_equal(vdot, np.array(mapped["fd"](*args_np["fd"])))
    worst = 0.0
    for k in range(n):
        T, Td = pin_velocity_map(qs[k], vs[k])
        ap = pin.aba(model, data, qp[k], vp[k], taup[k], fext[k])
        ref = np.linalg.solve(T, ap - Td @ vs[k])
        worst = max(worst, np.abs(vdot[:, k] - ref).max() / max(np.abs(ref).max(), 1e-3))
    return rows, t_compile, worst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000, help="number of random states (default 10000)")
    ap.add_argument("--repeat", type=int, default=3, help="timing repeats, best kept (default 3)")
    ap.add_argument("--flags", default="-O3", help="C compiler flags for dynamics.codegen (default -O3)")
    args = ap.parse_args(argv)
    print(f"# dynamics benchmark: N = {args.n} random states, best of {args.repeat}; casadi {ca.__version__}, "
          f"pinocchio {pin.__version__}, python {platform.python_version()}, {os.cpu_count()} CPUs, "
          f"C flags {args.flags}")
    print("# every side is called from Python; 'x pin' = Pinocchio time / this time (> 1: faster than Pinocchio)")
    header = f"{'robot':<14}{'nv':>3}  {'fn':<3} {'how it is called':<44}{'us/eval':>10}{'Meval/s':>9}{'x pin':>8}"
    print(header)
    print("-" * len(header))
    floor_ok = True
    for robot in (load_robot(ROOT / "problems" / "table1_planar.yaml"), six_link()):
        rows, t_compile, worst = bench_robot(robot, args.n, args.repeat, args.flags)
        for nm, how, t, t_pin in rows:
            print(f"{robot.name:<14}{robot.nv:>3}  {nm:<3} {how:<44}{t * 1e6:>10.3f}{1e-6 / t:>9.3f}{t_pin / t:>8.2f}")
        fd_map = min(t for nm, how, t, _ in rows if nm == "fd" and "DM in" in how)
        fd_pin = next(t for nm, how, t, _ in rows if nm == "fd" and how.startswith("pinocchio"))
        ok = fd_map <= fd_pin
        floor_ok &= ok
        print(f"{robot.name:<14}     compile {t_compile:.1f} s (0 when cached); mapped fd vs aba max rel diff "
              f"{worst:.1e}; floor (C map fd, DM in, >= aba throughput): {'met' if ok else 'NOT met'} "
              f"({fd_pin / fd_map:.1f}x)")
        print("-" * len(header))
    return 0 if floor_ok else 1


if __name__ == "__main__":
    sys.exit(main())
