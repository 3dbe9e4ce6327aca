"""Compiled kernels: the few SX Functions an NLP is made of, compiled once per robot structure.

Both planner NLPs are MX graphs over a handful of SX *kernels*: stage 1 over one
pose copy (f, g and their derivatives), stage 2 over one collocation stage and the
terminal conditions (with their derivatives). Only the kernels are generated as C;
the MX glue around them (maps over the copies or stages, block-diagonal assembly,
sparse products with constant matrices) runs in CasADi's MX virtual machine, which
costs little next to the kernels and needs no compiler. The robot's numbers are a
kernel input, so the libraries depend on the structure only: a robot that differs
from a cached one in its masses, inertias or lengths loads them without compiling.

The kernels are split into several translation units (one C file each, a few kernels
per file) that the C compiler builds in parallel, one process per core, each into its
own shared library in :func:`dynamics.codegen.cache_dir`, at :data:`FLAGS`.
``benchmarks/builds.py`` measures the sizes, flags and times.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable

import casadi as ca

from dynamics import codegen
from dynamics.codegen import CompileError

#: Optimisation flags of the kernels' C files. gcc's register allocation makes -O1 superlinear in
#: the size of one straight-line function (8-11x the -O0 time on the 4-link Hessian kernels),
#: while the kernels compiled at -O0 run within about 15 % of -O1 and the solves within the noise
#: (Ipopt's own work dominates): benchmarks/builds.py prints both.
FLAGS = "-O0"

_ROOT = Path(__file__).resolve().parents[1]


def source_digest(*parts) -> str:
    """Hash of ``parts`` (reprs), of the modules that build the planner graphs, of CasADi's version.

    The kernels' key: equal for every robot of one structure (callers pass the structure, never
    the numbers), different as soon as the code that writes the graphs changes.
    """
    h = hashlib.sha256(repr(parts).encode() + ca.__version__.encode())
    graph = [_ROOT / "planner" / f for f in ("pose.py", "approach.py", "guidelines.py", "kernels.py")]
    for path in [*graph, *sorted((_ROOT / "dynamics").glob("*.py"))]:
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def jobs() -> int:
    """Compiler processes run at once: one per core (``PREIMPACT_JOBS`` overrides)."""
    env = os.environ.get("PREIMPACT_JOBS")
    if env and env.isdigit() and int(env) > 0:
        return int(env)
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def load_kernels(units: list[tuple[tuple[str, ...], str]], build: Callable[[str], ca.Function], tag: str,
                 key: str) -> tuple[dict[str, ca.Function], dict]:
    """The kernels named in ``units`` as compiled ``casadi.external`` Functions (cached on disk).

    Parameters
    ----------
    units : list of (names, flags)
        Kernel names grouped by translation unit (one C file and one library per group), each
        with the C compiler's optimisation flags for that file (e.g. :data:`FLAGS`).
    build : callable
        ``build(name)`` returns the SX Function of that name; called only for the units that
        are not in the cache, so a cache hit builds no graph at all.
    tag, key : str
        Library names are ``<tag>_<key>_<unit>.so``; ``key`` must identify the structure
        (e.g. :func:`source_digest` of it; the flags are added to it here).

    Returns
    -------
    kernels, info
        ``info``: ``compiled`` (units compiled now), ``cached`` (all units were on disk),
        ``generate`` (s, code generation, overlapping the first compiles) and ``compile`` (s, the
        wait for the compiler after the last file was written), ``bytes`` (C source size per compiled unit), ``units``
        (the split: names and flags per unit), ``libraries``.
    """
    key = hashlib.sha256((key + repr([f for _, f in units])).encode()).hexdigest()[:16]
    libs = [codegen.cache_dir() / f"{tag}_{key}_{i}.so" for i in range(len(units))]
    # a verified entry loads without a compiler; a damaged one is rebuilt (codegen.lookup says so)
    missing = [i for i, lib in enumerate(libs) if not codegen.lookup(lib)]
    info = {"compiled": len(missing), "cached": not missing, "generate": 0.0, "compile": 0.0, "bytes": {},
            "units": [(list(names), flags) for names, flags in units], "libraries": [str(p) for p in libs]}
    if missing:
        if codegen.compiler() is None:
            raise CompileError("no C compiler found (set CC, or install gcc); or set solver.compile: false")
        with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(max_workers=jobs()) as pool:
            # Each unit goes to the compiler as soon as its C file is written, so the Python-side code
            # generation of the next unit overlaps the compilation of the previous ones.
            t0 = time.perf_counter()
            running = []
            for i in missing:
                name = f"{tag}_{key}_{i}"
                cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
                for k in units[i][0]:
                    cg.add(build(k))
                cg.generate(tmp + os.sep)
                src = Path(tmp) / f"{name}.c"
                info["bytes"][i] = src.stat().st_size
                running.append((i, pool.submit(codegen.build_library, src, libs[i], flags=units[i][1])))
            info["generate"] = time.perf_counter() - t0
            try:
                for i, fut in running:
                    libs[i] = fut.result()  # the cache entry, or a temporary copy when the cache is full
            except BaseException:
                codegen.abort_builds()  # Ctrl-C: stop the compilers now, not when they finish
                raise
            info["compile"] = time.perf_counter() - t0 - info["generate"]
    info["libraries"] = [str(p) for p in libs]
    kernels = {k: ca.external(k, str(lib)) for (names, _), lib in zip(units, libs) for k in names}
    return kernels, info


def nlp_kernel_units(prefix: str) -> tuple:
    """Translation units of the kernels of a single-copy SX NLP (:func:`nlp_kernel_builder`): the
    Hessian of the Lagrangian (two thirds of the code) alone, the rest together, so the two compile
    in parallel (benchmarks/builds.py)."""
    return (((f"{prefix}_hess",), FLAGS), ((f"{prefix}_fg", f"{prefix}_grad_f", f"{prefix}_jac_g"), FLAGS))


def nlp_kernel_builder(nlp: dict, prefix: str) -> Callable[[str], ca.Function]:
    """``build(name)`` of the kernels ``<prefix>_fg``, ``_grad_f``, ``_jac_g`` and ``_hess`` of the
    single-copy SX NLP ``nlp`` (keys x, p, f, g), the four :func:`stacked_kernel_nlp` calls."""
    x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]

    def build(name: str) -> ca.Function:
        opts = {"cse": True}
        if name == f"{prefix}_fg":
            return ca.Function(name, [x, p], [f, g], ["x", "p"], ["f", "g"], opts)
        if name == f"{prefix}_grad_f":
            return ca.Function(name, [x, p], [f, ca.gradient(f, x)], ["x", "p"], ["f", "grad_f_x"], opts)
        if name == f"{prefix}_jac_g":
            return ca.Function(name, [x, p], [g, ca.jacobian(g, x)], ["x", "p"], ["g", "jac_g_x"], opts)
        if name == f"{prefix}_hess":
            lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
            H = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])
            return ca.Function(name, [x, p, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"],
                               ["triu_hess_gamma_x_x"], opts)
        raise KeyError(name)

    return build


def stacked_kernel_nlp(kern: dict, nlp: dict, k: int, opts: dict, name: str, prefix: str) -> ca.Function:
    """Ipopt on k independent copies of an NLP (objectives summed), as an MX graph over its
    compiled kernels ``<prefix>_fg``, ``_grad_f``, ``_jac_g``, ``_hess``: the copies are the
    columns of one variable matrix (parameters shared), the Jacobian and the Hessian
    block-diagonal. k = 1 is the single-start NLP."""
    nx, npar, ng = nlp["x"].numel(), nlp["p"].numel(), nlp["g"].numel()
    X, P = ca.MX.sym("x", nx, k), ca.MX.sym("p", npar)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng * k)
    shared = [False, True]
    f, g = kern[f"{prefix}_fg"].map(k, shared, [True, False], {})(X, P)
    _, grad = kern[f"{prefix}_grad_f"].map(k, shared, [True, False], {})(X, P)
    _, J = kern[f"{prefix}_jac_g"].map(k, shared, [True, False], {})(X, P)
    H = kern[f"{prefix}_hess"].map(k, shared + [True, False], [False], {})(X, P, lam_f, ca.reshape(lam_g, ng, k))
    x, gv = ca.vec(X), ca.vec(g)
    blocks = (lambda M: ca.diagcat(*ca.horzsplit(M, nx))) if k > 1 else (lambda M: M)
    o = dict(opts)
    o["grad_f"] = ca.Function("nlp_grad_f", [x, P], [f, ca.vec(grad)], ["x", "p"], ["f", "grad_f_x"])
    o["jac_g"] = ca.Function("nlp_jac_g", [x, P], [gv, blocks(J)], ["x", "p"], ["g", "jac_g_x"])
    o["hess_lag"] = ca.Function("nlp_hess_l", [x, P, lam_f, lam_g], [blocks(H)], ["x", "p", "lam_f", "lam_g"],
                                ["triu_hess_gamma_x_x"])
    # The kernels have no derivatives of their own: no parameter multipliers (nothing reads them).
    o["calc_lam_p"] = False
    o["no_nlp_grad"] = True
    return ca.nlpsol(name, "ipopt", {"x": x, "p": P, "f": f, "g": gv}, o)


def stacked_nlp(nlp: dict, k: int, opts: dict, prefix: str) -> ca.Function:
    """K independent copies of an uncompiled single-start NLP stacked into one (objectives summed):
    the SX block is mapped over the K columns of an MX matrix of variables (parameters shared)."""
    block = ca.Function(f"{prefix}_block", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])
    X, P = ca.MX.sym("x", nlp["x"].numel(), k), ca.MX.sym("p", nlp["p"].numel())
    f, g = block.map(k, [False, True], [True, False], {})(X, P)
    return ca.nlpsol(f"{prefix}_batch", "ipopt", {"x": ca.vec(X), "p": P, "f": f, "g": ca.vec(g)}, opts)
