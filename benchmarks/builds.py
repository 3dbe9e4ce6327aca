"""Build times of the planner: cold ``preimpact plan``, a robot that differs only in its numbers, warm solves.

Run from the repository root::

    python -m benchmarks.builds                     # n = 2 (Table 1), 3, 4, 6 links
    python -m benchmarks.builds --links 2,4 --flags  # also compile every kernel file at -O0/-O1/-O2
    python -m benchmarks.builds --baseline d9ff1ff   # also the cold plan of an older commit

For each chain length n the problem is ``problems/table1_plan.yaml`` (n = 2) or a
generated chain (:func:`chain_problem`: links of decreasing size on a reaction-wheel
base, the target placed where a zig-zag pose puts the last link's CoP, so the
problem is feasible by construction). Columns:

* ``cold plan``: wall time of ``preimpact plan FILE --no-verify`` in a fresh process
  with an empty cache directory (imports, both stages' builds and solves), and the
  stage-1 / stage-2 build times it reports;
* ``numbers changed``: the same command for a robot whose every mass, inertia, CM
  distance, offset and length differs by a few per cent, from the cache the cold run
  left; ``new libs`` counts the libraries it added (0: no compiler call);
* ``C kB``: the generated kernel code of each stage (:mod:`planner.kernels`), with the
  split into translation units and the flags;
* ``warm``: median in-process solve times, stage 1 (all starts, ``solve_pose``) and
  stage 2 (``ApproachSolver.solve`` warm-started from the generating pose).

``--flags`` compiles each generated kernel file alone at -O0, -O1 and -O2 (CPU time of
the compiler) and times stage-2 solves with every unit at -O1 against the shipped
flags. ``--baseline REV`` runs the cold plan of commit REV (``git archive``) in the
same way, e.g. the last commit that folded the robot's numbers into the C code.
The machine's load is printed: on a shared machine the wall times scale with it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if not __package__:  # run as a file: benchmarks/ on sys.path would shadow the packages
    here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != here]
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

#: Link sizes of the generated chains (mass kg, length m), from the base outwards.
_MASSES = (30.0, 20.0, 12.0, 8.0, 5.0, 3.0, 2.0, 1.5)


def chain_doc(n: int) -> dict:
    """Robot section of an n-link chain on a 300 kg reaction-wheel base (rods: I = m L^2 / 9 about the CM)."""
    links = []
    for i in range(n):
        m, L = _MASSES[i], round(1.0 - 0.08 * i, 4)
        links.append(dict(name=f"link{i + 1}", mass=m, inertia=round(m * L * L / 9.0, 5), cm=round(0.35 * L, 5),
                          joint_distance=L, length=L, torque_limit=50.0, rate_limit_deg=30.0))
    return {"name": f"chain{n}", "base": {"mass": 300.0, "inertia": 50.0, "mount": [0.5, 0.5],
                                          "actuation": "reaction_wheel", "wheel_torque_limit": 50.0},
            "links": links}


#: Signs of q_2..q_n (x 90 deg) of the generating pose per chain length (q_1 = 20 deg): zig-zags
#: that keep the chain clear of the target.
PATTERNS = {1: (), 2: (1,), 3: (1, 1), 4: (1, -1, 1), 5: (1, -1, 1, -1), 6: (1, -1, 1, -1, 1)}


def place_target(doc: dict, signs) -> tuple[dict, np.ndarray, float]:
    """``doc`` with its target where the pose q_1 = 20 deg, q_i = sign_i 90 deg puts the last link's
    CoP (normal impact), the system CM where momentum conservation keeps it; returns (doc, q, s)."""
    from dynamics import Multibody  # noqa: PLC0415
    from dynamics.robot import robot_from_dict  # noqa: PLC0415

    robot = robot_from_dict(doc["robot"])
    n = robot.n
    mb = Multibody(robot)
    q0 = np.array([0.0, 0.0, 0.0] + [math.radians(x) for x in doc["state"]["q_deg"]])
    q = np.array([0.0, 0.0, 0.0, math.radians(20.0)] + [sg * math.pi / 2 for sg in signs])
    q[:2] += np.array(mb.system_cm(q0)).ravel() - np.array(mb.system_cm(q)).ravel()
    s = robot.links[-1].l_cop / math.cos(robot.links[-1].cm_angle)  # the impact line through the CoP
    r = np.array(mb.point(n)(q, [s, 0.0])[0]).ravel()
    th = float(np.sum(q[2:])) + robot.links[-1].cm_angle
    nrm = np.array([-math.sin(th), math.cos(th)])
    j1 = np.array(mb.fk(q)[0]).reshape(2, n, order="F")[:, 0]
    if np.dot(j1 - r, nrm) < 0:  # the outward normal points towards the robot
        nrm = -nrm
    out = json.loads(json.dumps(doc))
    out["target"] = dict(out.get("target", {}), point_m=[float(x) for x in r], normal=[float(x) for x in nrm])
    return out, q, s


def chain_problem(n: int, robot_doc: dict | None = None) -> tuple[dict, np.ndarray, float]:
    """Problem document of the generated n-link chain (or of ``robot_doc``), feasible by construction
    (:func:`place_target` with :data:`PATTERNS`); returns (doc, q, s) with the generating pose."""
    rd = robot_doc or chain_doc(n)
    length = rd["links"][-1]["length"]
    doc = {"robot": rd, "state": {"q_deg": [20.0] * n}, "target": {"approach_speed_m_s": 0.05},
           "contact": {"segment_m": [0.1, length]}, "impact": {"impulse_Ns": 1.0},
           "guidelines": {"normal_impact": {"tolerance_deg": 0.01, "hard": True},
                          "cop": {"tolerance_m": 1e-3, "hard": False}, "omega_bound": {"bound": 0.05, "hard": True}},
           "base": {"position": "cm"}, "horizon": {"t_min_s": 5.0, "t_max_s": 20.0, "intervals": 30},
           "solver": {"base_starts_deg": [0.0, -45.0, 45.0]}}
    if n > 1:
        doc["guidelines"]["normal_links"] = {"tolerance_deg": 0.01, "hard": True}
    return place_target(doc, PATTERNS[n])


def perturbed_doc(robot_doc: dict) -> dict:
    """The same robot with every mass, inertia, CM distance, joint distance, length and the mount
    changed by a few per cent (a different factor each), and the CMs moved slightly off the axis."""
    out = json.loads(json.dumps(robot_doc))
    k = 0

    def f():
        nonlocal k
        k += 1
        return 1.0 + 0.04 * math.sin(k)

    out["base"]["mass"] *= f()
    out["base"]["inertia"] *= f()
    out["base"]["mount"] = [x * f() for x in out["base"]["mount"]]
    for link in out["links"]:
        for key in ("mass", "inertia", "cm", "joint_distance"):
            link[key] = link[key] * f()
        link["length"] = max(link["length"] * f(), link["cm"], link["joint_distance"])
        link["cm_offset"] = 0.01 * (f() - 1.0)
    return out


def write_problems(n: int, directory: Path) -> tuple[Path, Path]:
    """The problem file of n links and its numbers-changed twin (same structure, its target placed the
    same way for its own numbers, so both are feasible)."""
    import yaml  # noqa: PLC0415

    if n == 2:  # Table 1: the quick-start problem (its target is already where this pose puts it)
        doc = yaml.safe_load((ROOT / "problems" / "table1_plan.yaml").read_text())
        doc["robot"] = yaml.safe_load((ROOT / "problems" / "table1_planar.yaml").read_text())["robot"]
        doc["contact"] = {"segment_m": [0.1, 1.0]}
    else:
        doc = chain_problem(n)[0]
    twin, _, _ = place_target(dict(doc, robot=perturbed_doc(doc["robot"])), PATTERNS[n])
    twin["contact"] = {"segment_m": [0.1, twin["robot"]["links"][-1]["length"]]}
    path, twin_path = directory / f"links{n}.yaml", directory / f"links{n}_numbers.yaml"
    path.write_text(yaml.safe_dump(doc))
    twin_path.write_text(yaml.safe_dump(twin))
    return path, twin_path


def _table1_robot() -> dict:
    import yaml  # noqa: PLC0415

    return yaml.safe_load((ROOT / "problems" / "table1_planar.yaml").read_text())["robot"]


def _cli(path: Path, cache: Path, pythonpath: Path = ROOT) -> dict:
    """``preimpact plan PATH --no-verify --json`` in a fresh process: wall time, exit code, reported timings."""
    env = dict(os.environ, PREIMPACT_CACHE=str(cache), PYTHONPATH=str(pythonpath), MPLBACKEND="Agg")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "planner.cli", "plan", str(path), "--no-verify", "--json"],
                       capture_output=True, text=True, env=env, cwd=str(pythonpath))
    wall = time.perf_counter() - t0
    out = {"wall": wall, "exit": r.returncode, "stage1": math.nan, "stage2": math.nan}
    try:
        d = json.loads(r.stdout)
        out["stage1"] = (d.get("stage1") or {}).get("timings", {}).get("build_s", math.nan)
        out["stage2"] = (d.get("stage2") or {}).get("timings", {}).get("build_s", math.nan)
    except (json.JSONDecodeError, AttributeError):
        out["error"] = (r.stderr.strip().splitlines() or [""])[-1][:120]
    return out


def _child(n: int, path: Path, repeat: int, flags_study: bool) -> dict:
    """In-process details of one chain (run in a fresh process with an empty cache)."""
    from dynamics import Multibody, codegen  # noqa: PLC0415
    from planner import approach as A  # noqa: PLC0415
    from planner import pose as P  # noqa: PLC0415
    from planner.problem import problem_from_file  # noqa: PLC0415

    sources = Path(tempfile.mkdtemp(prefix="kernels_"))
    original = codegen.build_library

    def keep(src, lib, *args, **kw):  # keep the generated files for the flags study
        shutil.copy(src, sources / src.name)
        return original(src, lib, *args, **kw)  # the path to load (the cache may have moved it)

    codegen.build_library = keep
    problem = problem_from_file(path)
    mb = Multibody(problem.robot)
    _, q_gen, s_gen = chain_problem(n) if n != 2 else place_target(
        {"robot": json.loads(json.dumps(_table1_robot())), "state": {"q_deg": [30.0, 60.0]}}, PATTERNS[2])
    t0 = time.perf_counter()
    nlp = P.build_nlp(problem, mb)
    b1 = time.perf_counter() - t0
    pose = P.solve_pose(problem, mb)
    warm1 = statistics.median([P.solve_pose(problem, mb).timings["solve_s"] for _ in range(repeat)])
    start = (pose.q, pose.s) if pose.success else (q_gen, s_gen)
    t0 = time.perf_counter()
    solver = A.ApproachSolver(mb, problem)
    b2 = time.perf_counter() - t0
    res = solver.solve(problem, start)
    warm2 = statistics.median([solver.solve(problem, start).timings["solve_s"] for _ in range(repeat)])
    k1, k2 = nlp.build_info, solver.build_info["kernels"]
    out = {"n": n, "stage1_build": b1, "stage2_build": b2, "pose": pose.message[:60], "pose_ok": bool(pose.success),
           "approach": res.message[:60], "iter1": int(pose.get("iterations_total", pose.iterations)),
           "iter2": int(res.iterations), "warm1": warm1, "warm2": warm2,
           "kB1": sum(k1["bytes"].values()) / 1e3, "kB2": sum(k2["bytes"].values()) / 1e3,
           "units1": [[len(u), f] for u, f in k1["units"]], "units2": [[len(u), f] for u, f in k2["units"]],
           "gen1": k1["generate"], "cc1": k1["compile"], "gen2": k2["generate"], "cc2": k2["compile"]}
    if flags_study:
        study = {}
        for src in sorted(sources.glob("*.c")):
            row = {}
            for fl in ("-O0", "-O1", "-O2"):
                c0 = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
                subprocess.run([codegen.compiler(), "-shared", "-fPIC", fl, str(src), "-o", str(src) + ".so", "-lm"],
                               check=True, capture_output=True)
                row[fl] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - c0
            tag, unit = src.name.split("_")[0], int(src.stem.rsplit("_", 1)[1])
            names = (P.POSE_UNITS if tag == "pose" else A.APPROACH_UNITS)[unit][0]
            label = f"{tag}: " + "+".join(k.split("_", 1)[1] for k in names)
            study[label] = dict(row, kB=src.stat().st_size / 1e3)
        out["study"] = study
        o1 = A.ApproachSolver(mb, problem, flags="-O1")
        o1.solve(problem, start)
        out["warm2_O1"] = statistics.median([o1.solve(problem, start).timings["solve_s"] for _ in range(repeat)])
    shutil.rmtree(sources, ignore_errors=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--links", default="2,3,4,6", help="chain lengths, comma-separated")
    ap.add_argument("--repeat", type=int, default=5, help="warm solves per stage (median)")
    ap.add_argument("--flags", action="store_true", help="also compile each kernel file at -O0/-O1/-O2")
    ap.add_argument("--baseline", metavar="REV", help="also the cold plan of git commit REV")
    ap.add_argument("--child", nargs=2, metavar=("N", "FILE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(_child(int(args.child[0]), Path(args.child[1]), args.repeat, args.flags)))
        return 0

    print("preimpact build benchmark: cold `preimpact plan --no-verify`, numbers-changed robot, warm solves")
    print(f"  {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average at start "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}, python {platform.python_version()}")
    from planner.approach import APPROACH_UNITS  # noqa: PLC0415
    from planner.pose import POSE_UNITS  # noqa: PLC0415

    def split(units):
        return " | ".join("+".join(k.split("_", 1)[1] for k in names) + f" {fl}" for names, fl in units)

    print(f"  stage-1 kernels: {split(POSE_UNITS)}")
    print(f"  stage-2 kernels: {split(APPROACH_UNITS)}")
    base_dir = None
    if args.baseline:
        base_dir = Path(tempfile.mkdtemp(prefix="baseline_"))
        arch = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", str(base_dir)], input=arch.stdout, check=True)
    rows = []
    print()
    print(f"  {'n':>2} {'cold plan s':>14}{'stage1 s':>9}{'stage2 s':>9} {'numbers changed s':>18}{'new libs':>9}"
          f"{'C kB 1/2':>13}{'builds s 1+2':>14} {'warm 1 ms':>12} {'warm 2 ms':>12}"
          + (f"{'baseline cold s':>17}" if base_dir else ""))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for n in [int(x) for x in args.links.split(",")]:
            path, twin = write_problems(n, tmp)
            cache = tmp / f"cache{n}"
            cold = _cli(path, cache)
            libs = set(cache.glob("*.so"))
            numbers = _cli(twin, cache)
            new = len(set(cache.glob("*.so")) - libs)
            env = dict(os.environ, PREIMPACT_CACHE=str(tmp / f"child{n}"), PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
            cmd = [sys.executable, "-m", "benchmarks.builds", "--child", str(n), str(path), "--repeat", str(args.repeat)]
            r = subprocess.run(cmd + (["--flags"] if args.flags else []), capture_output=True, text=True, env=env,
                               cwd=str(ROOT))
            detail = json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else {"error": r.stderr[-300:]}
            base = _cli(path, tmp / f"base{n}", base_dir) if base_dir else None
            rows.append((n, cold, numbers, new, detail, base))
            _print_row(rows[-1])
    print()
    print("  cold plan: wall s of the whole command (exit code), stage builds as it reports them; numbers changed:")
    print("  the twin robot from the cold run's cache (new libs: libraries it had to compile); C kB: generated kernel")
    print("  code of stage 1 / stage 2; builds: both stages' cold builds in a fresh process (stage 2 from the generating")
    print("  pose, whatever stage 1 found); warm: median Ipopt time of a solve (iterations), in that process.")
    for n, cold, numbers, new, d, base in rows:
        if "error" in d:
            print(f"  n = {n}: in-process detail failed: {d['error']}")
            continue
        print(f"  n = {n}: stage 1 {d['pose']} | stage 2 {d['approach']}")
        print(f"         stage 1 generate {d['gen1']:.2f} s + compile wait {d['cc1']:.2f} s; stage 2 generate "
              f"{d['gen2']:.2f} s + compile wait {d['cc2']:.2f} s")
        for name, row in d.get("study", {}).items():
            print(f"         {name:<34}{row['kB']:>7.0f} kB  compiler CPU s: -O0 {row['-O0']:.2f}  -O1 {row['-O1']:.2f}"
                  f"  -O2 {row['-O2']:.2f}")
        if "warm2_O1" in d:
            print(f"         stage 2 warm with every kernel at -O1: {1e3 * d['warm2_O1']:.1f} ms "
                  f"(shipped flags {1e3 * d['warm2']:.1f} ms)")
    print(f"  load average at the end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if base_dir:
        shutil.rmtree(base_dir, ignore_errors=True)
    return 0


def _print_row(row) -> None:
    n, cold, numbers, new, d, base = row
    ok = "" if cold["exit"] == 0 else f" ({cold['exit']})"
    kb = f"{d['kB1']:.0f}/{d['kB2']:.0f}" if "kB1" in d else "-"
    builds = f"{d['stage1_build']:.1f}+{d['stage2_build']:.1f}" if "kB1" in d else "-"
    w1 = f"{1e3 * d['warm1']:.1f} ({d['iter1']})" if "warm1" in d else "-"
    w2 = f"{1e3 * d['warm2']:.1f} ({d['iter2']})" if "warm2" in d else "-"
    line = (f"  {n:>2} {cold['wall']:>10.2f}{ok:<4}{cold['stage1']:>9.2f}{cold['stage2']:>9.2f} {numbers['wall']:>14.2f}"
            f"{'' if numbers['exit'] == 0 else '(' + str(numbers['exit']) + ')':<4}{new:>9d}{kb:>13}{builds:>14} {w1:>12}"
            f" {w2:>12}")
    if base:
        line += f"{base['wall']:>13.2f}{'' if base['exit'] == 0 else ' (' + str(base['exit']) + ')'}"
    print(line, flush=True)


if __name__ == "__main__":
    sys.exit(main())
