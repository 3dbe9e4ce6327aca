"""Time the 13-DOF spatial model (7-joint arm on a 6-DOF base): compiled CasADi against Pinocchio.

Run from the repository root::

    python -m benchmarks.spatial             # N = 2000 states
    python -m benchmarks.spatial --n 500     # quicker

The robot is problems/spatial_iiwa_satellite.yaml (nq = 14, nv = 13). Its
parametric Functions (the robot's numbers are the ``theta`` input) M, h, fd,
reactions and fd_derivatives are compiled by :mod:`dynamics.codegen`, cold
(empty cache: code generation + C compiler) and cached (code generation, hash,
load), and evaluated on the same N random states

* per call from Python (``casadi C, Python loop``),
* in one call of ``map(N)`` (serial, and ``thread`` x 2) on all states stacked as columns (DM in);

against Pinocchio's ``crba``, ``nonLinearEffects``, ``aba`` (with fext), ``rnea``
(whose ``data.f`` are the reactions) and ``computeABADerivatives``, called from
Python in a loop on the twin model of tests/spatial_cases.py (same q and v
conventions; forces converted to joint frames before timing). "x pin" is
Pinocchio's time divided by ours. The load average is printed before and after:
timings on a shared machine are noisy, compare ratios from the same run.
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
if not __package__:
    here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != here]
    sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from dynamics import load_robot  # noqa: E402
from dynamics.codegen import compile_functions, empty_cache_dir  # noqa: E402
from dynamics.spatial import SpatialMultibody  # noqa: E402
from spatial_cases import pin_model  # noqa: E402


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def build(functions, tag, flags):
    t0 = time.perf_counter()
    out = compile_functions(functions, tag, flags=flags)
    return out, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="number of random states (default 2000)")
    ap.add_argument("--repeat", type=int, default=3, help="timing repeats, best kept (default 3)")
    ap.add_argument("--flags", default="-O1", help="C compiler flags (default -O1)")
    ap.add_argument("--cold", type=int, default=3, help="cold builds, median reported (default 3)")
    args = ap.parse_args(argv)
    n = args.n
    load0 = os.getloadavg()
    robot = load_robot(ROOT / "problems" / "spatial_iiwa_satellite.yaml")
    print(f"# spatial benchmark: {robot.name}, nq = {robot.nq}, nv = {robot.nv}; N = {n} states, best of "
          f"{args.repeat}; casadi {ca.__version__}, pinocchio {pin.__version__}, python {platform.python_version()}, "
          f"{os.cpu_count()} CPUs, C flags {args.flags}; load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")

    t0 = time.perf_counter()
    mb = SpatialMultibody(robot, parametric=True)
    core = [mb.M, mb.h, mb.fd, mb.reactions]
    deriv = [mb.fd_derivatives()]
    t_graph = time.perf_counter() - t0
    sizes = {f.name(): f.n_instructions() for f in core + deriv}
    print(f"# graphs built in {t_graph:.2f} s; instructions: "
          + ", ".join(f"{k} {v}" for k, v in sizes.items()))
    cold_core, cold_der = [], []
    for _ in range(args.cold):
        with empty_cache_dir():
            cc, t = build(core, "spatial_core", args.flags)
            cold_core.append(t)
            dd, t = build(deriv, "spatial_fd_derivatives", args.flags)
            cold_der.append(t)
            _, t_warm_core = build(core, "spatial_core", args.flags)
            _, t_warm_der = build(deriv, "spatial_fd_derivatives", args.flags)
    cc.update(dd)
    print(f"# cold builds (generate + compile, median of {args.cold}: "
          f"{', '.join(f'{t:.1f}' for t in cold_der)} s): the fd_derivatives library (fd, M, the RNEA tangent and the "
          f"LDL solve: fd and its derivatives) {np.median(cold_der):.1f} s; M/h/fd/reactions {np.median(cold_core):.1f} s; "
          f"cached (generate + hash + load): {t_warm_der:.2f} s and {t_warm_core:.2f} s; "
          f"load average now {os.getloadavg()[0]:.2f}")

    rng = np.random.default_rng(0)
    quat = rng.normal(size=(4, n))
    quat /= np.linalg.norm(quat, axis=0)
    q = np.vstack([rng.uniform(-2, 2, (3, n)), quat, rng.uniform(-np.pi, np.pi, (robot.n, n))])
    v = rng.uniform(-1, 1, (robot.nv, n))
    a = rng.uniform(-2, 2, (robot.nv, n))
    tau = rng.uniform(-20, 20, (len(robot.actuated), n))
    nb = robot.n + 1
    w = rng.uniform(-10, 10, (6, nb * n))
    th = ca.DM(robot.parameter_values())
    qs, vs, as_, ts = ([x[:, k] for k in range(n)] for x in (q, v, a, tau))
    ws = [w[:, k * nb:(k + 1) * nb] for k in range(n)]

    model = pin_model(robot)
    data = model.createData()
    Q = np.zeros((robot.nv, n))
    Q[list(robot.actuated)] = tau
    Qs = [Q[:, k] for k in range(n)]
    fext = []
    for k in range(n):
        pin.forwardKinematics(model, data, qs[k])
        fext.append([pin.Force.Zero()] + [pin.Force(np.r_[data.oMi[j].rotation.T @ ws[k][:3, j - 1],
                                                          data.oMi[j].rotation.T @ ws[k][3:, j - 1]])
                                          for j in range(1, model.njoints)])
    calls = {
        "M": ((q,), lambda k: (qs[k],), lambda k: pin.crba(model, data, qs[k]), "crba"),
        "h": ((q, v), lambda k: (qs[k], vs[k]), lambda k: pin.nonLinearEffects(model, data, qs[k], vs[k]),
              "nonLinearEffects"),
        "fd": ((q, v, tau, w), lambda k: (qs[k], vs[k], ts[k], ws[k]),
               lambda k: pin.aba(model, data, qs[k], vs[k], Qs[k], fext[k]), "aba"),
        "reactions": ((q, v, a, w), lambda k: (qs[k], vs[k], as_[k], ws[k]),
                      lambda k: pin.rnea(model, data, qs[k], vs[k], as_[k], fext[k]), "rnea (data.f)"),
        "fd_derivatives": ((q, v, tau, w), lambda k: (qs[k], vs[k], ts[k], ws[k]),
                           lambda k: pin.computeABADerivatives(model, data, qs[k], vs[k], Qs[k], fext[k]),
                           "computeABADerivatives"),
    }
    header = f"{'fn':<15}{'how it is called':<46}{'us/eval':>10}{'x pin':>8}"
    print(header)
    print("-" * len(header))
    for nm, (batch, one, pin_one, pin_name) in calls.items():
        f = cc[nm]
        mapped, threaded = f.map(n), f.map(n, "thread", 2)
        batch_dm = tuple(ca.DM(x) for x in batch) + (th,)
        t_pin = best_of(lambda: [pin_one(k) for k in range(n)], args.repeat) / n
        t_one = best_of(lambda: [f(*one(k), th) for k in range(n)], args.repeat) / n
        t_map = best_of(lambda: mapped(*batch_dm), args.repeat) / n
        t_thr = best_of(lambda: threaded(*batch_dm), args.repeat) / n
        for how, t in ((f"pinocchio {pin_name}, Python loop", t_pin), ("casadi C, Python loop", t_one),
                       ("casadi C map(N) serial, 1 call, DM in", t_map), ("casadi C map(N) thread x2, 1 call, DM in", t_thr)):
            print(f"{nm:<15}{how:<46}{t * 1e6:>10.2f}{t_pin / t:>8.2f}")
        print("-" * len(header))
    # What was timed is right: mapped fd against aba on every state.
    vdot = np.array(cc["fd"].map(n)(ca.DM(q), ca.DM(v), ca.DM(tau), ca.DM(w), th))
    worst = max(np.abs(vdot[:, k] - pin.aba(model, data, qs[k], vs[k], Qs[k], fext[k])).max()
                / max(1.0, np.abs(vdot[:, k]).max()) for k in range(n))
    load1 = os.getloadavg()
    print(f"# mapped fd vs aba, max rel diff {worst:.1e}; load average after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    return 0 if worst < 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main())
