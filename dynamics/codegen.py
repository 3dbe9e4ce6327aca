"""Compile CasADi Functions to C shared libraries, cached on disk.

The C source CasADi generates is hashed; the library is built once per hash
into the cache directory (``$PREIMPACT_CACHE``, default ``~/.cache/preimpact``)
and loaded with ``casadi.external``. A second run with the same model skips
the compiler.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from .errors import SolverError


class CompileError(SolverError):
    """The C compiler is missing or failed."""


def cache_dir() -> Path:
    d = Path(os.environ.get("PREIMPACT_CACHE", Path.home() / ".cache" / "preimpact"))
    d.mkdir(parents=True, exist_ok=True)
    return d


@contextlib.contextmanager
def empty_cache_dir():
    """Point the cache at a fresh temporary directory for the duration (cold-build timings)."""
    old = os.environ.get("PREIMPACT_CACHE")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["PREIMPACT_CACHE"] = tmp
        try:
            yield Path(tmp)
        finally:
            if old is None:
                os.environ.pop("PREIMPACT_CACHE", None)
            else:
                os.environ["PREIMPACT_CACHE"] = old


def compiler() -> str | None:
    """The C compiler to use ($CC, else cc/gcc/clang on PATH), or None."""
    for c in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if c and shutil.which(c):
            return c
    return None


def compile_functions(functions: list[ca.Function], tag: str, *, flags: str = "-O2") -> dict[str, ca.Function]:
    """Compile several Functions into one library; returns them loaded, by name.

    Parameters
    ----------
    functions : list of casadi.Function
    tag : str
        Readable prefix of the library name.
    flags : str
        Optimisation flags for the C compiler.
    """
    cc = compiler()
    if cc is None:
        raise CompileError("no C compiler found (set CC, or install gcc) to compile CasADi functions")
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{tag}.c", {"with_header": False})
        for f in functions:
            cg.add(f)
        src = Path(tmp) / f"{tag}.c"
        cg.generate(str(Path(tmp)) + os.sep)
        digest = hashlib.sha256(src.read_bytes() + flags.encode()).hexdigest()[:16]
        lib = cache_dir() / f"{tag}_{digest}.so"
        if not lib.exists():
            build_library(src, lib, flags=flags)
    return {f.name(): ca.external(f.name(), str(lib)) for f in functions}


def build_library(src: Path, lib: Path, *, flags: str = "-O2") -> None:
    """Compile the C file ``src`` into the shared library ``lib``.

    The library is written under a temporary name and moved into place, so a
    concurrent run never loads a half-written file.
    """
    cc = compiler()
    if cc is None:
        raise CompileError("no C compiler found (set CC, or install gcc) to compile CasADi functions")
    part = lib.with_suffix(f".{os.getpid()}.part")
    cmd = [cc, "-shared", "-fPIC", *flags.split(), str(src), "-o", str(part), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise CompileError(f"C compiler failed on {src.name}: {res.stderr.strip().splitlines()[-1:]}")
    os.replace(part, lib)


def generate_nlp_source(solver: ca.Function, directory: Path, name: str) -> Path:
    """Write the C code of an nlpsol's NLP functions into ``directory``; returns the file."""
    cwd = os.getcwd()
    try:
        os.chdir(directory)  # generate_dependencies writes into the working directory
        solver.generate_dependencies(f"{name}.c")
    finally:
        os.chdir(cwd)
    return Path(directory) / f"{name}.c"


def compile_function(f: ca.Function, tag: str | None = None, *, flags: str = "-O2") -> ca.Function:
    """Compile one Function (see :func:`compile_functions`)."""
    return compile_functions([f], tag or f.name(), flags=flags)[f.name()]
