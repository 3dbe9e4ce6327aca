"""Compile CasADi Functions to C shared libraries, cached on disk.

The C source CasADi generates is hashed; the library is built once per hash
into the cache directory and loaded with ``casadi.external`` (or by
``casadi.nlpsol`` for a compiled NLP). A second run with the same model skips
the compiler, and needs none.

The cache heals itself:

* Location: ``$PREIMPACT_CACHE``, else ``$XDG_CACHE_HOME/preimpact``, else
  ``$HOME/.cache/preimpact``. When that directory cannot be created or written
  (read-only, a file in its place, ``HOME`` empty or not a directory), a private
  temporary directory is used for the run, with one warning line on stderr.
* Entries: ``NAME.so`` beside a manifest ``NAME.so.json`` holding the library's
  size and SHA-256, the CasADi version that generated it, the compiler (and its
  ``--version`` line) and the flags. An entry is loaded only after its size,
  checksum and CasADi version match (:func:`lookup`); a damaged entry (truncated,
  overwritten, no manifest) is rebuilt, with one line on stderr saying so.
* Writes: the compiler writes into a private temporary directory; the library
  is copied into the cache under ``*.part`` and moved into place with
  :func:`os.replace` (manifest first, library last), so a concurrent or
  interrupted run never sees, nor leaves, a half-written library, and a library
  another process has mapped is never overwritten in place (which would kill
  it with SIGBUS). When the cache fills up while installing, the library is
  loaded from the temporary build directory instead (warning on stderr).

``preimpact cache info`` lists the entries, ``preimpact cache clear`` removes them.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import casadi as ca

from .errors import SolverError

#: Suffix of an entry's manifest (``NAME.so`` -> ``NAME.so.json``).
MANIFEST = ".json"
#: Manifest format version (a manifest of another format is not trusted).
MANIFEST_FORMAT = 1
#: ``*.part`` files older than this (s) are left-overs of a killed run and are removed on the next build.
STALE_PART_AGE = 600.0


class CompileError(SolverError):
    """The C compiler is missing or failed."""


def warn(message: str) -> None:
    """One line on stderr, prefixed like every message of the command line."""
    print(f"preimpact: warning: {message}", file=sys.stderr)


def progress(message: str) -> None:
    """A progress line on stderr when someone watches it (a terminal, or PREIMPACT_PROGRESS=1).

    Compiling takes seconds to a minute on a first run; scripts that parse stderr keep
    it clean unless they ask.
    """
    forced = os.environ.get("PREIMPACT_PROGRESS", "") not in ("", "0")
    try:
        tty = sys.stderr.isatty()
    except (AttributeError, ValueError):
        tty = False
    if forced or tty:
        print(f"preimpact: {message}", file=sys.stderr, flush=True)


# ---------------------------------------------------------------------- location
_RESOLVED: dict[tuple, Path] = {}
_TEMP_DIRS: list[Path] = []


def configured_cache_dir() -> tuple[Path | None, str]:
    """Where the cache should be, from the environment, and where that came from.

    Returns
    -------
    path : Path or None
        None when no usable location is configured (``HOME`` empty, relative or not a directory).
    origin : str
        ``PREIMPACT_CACHE``, ``XDG_CACHE_HOME`` or ``HOME``, or why none applies.
    """
    env = os.environ.get("PREIMPACT_CACHE")
    if env:
        return Path(env), "PREIMPACT_CACHE"
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "preimpact", "XDG_CACHE_HOME"
    home = os.environ.get("HOME")
    if home is None:
        with contextlib.suppress(KeyError, ImportError):
            import pwd  # noqa: PLC0415

            home = pwd.getpwuid(os.getuid()).pw_dir
    if not home:
        return None, "HOME is empty"
    if not os.path.isabs(home):
        return None, f"HOME is not an absolute path ({home!r})"
    if not os.path.isdir(home):
        return None, f"HOME is not a directory ({home!r})"
    return Path(home) / ".cache" / "preimpact", "HOME"


def _usable(d: Path) -> str | None:
    """None when ``d`` exists (created if needed) and takes a new file; else the reason why not."""
    if d.exists() and not d.is_dir():
        return "it is a file, not a directory"
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"cannot create it ({exc.strerror or type(exc).__name__})"
    try:
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=d)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        return f"cannot write to it ({exc.strerror or type(exc).__name__})"
    return None


def _temporary_cache() -> Path:
    d = Path(tempfile.mkdtemp(prefix="preimpact-cache-"))
    _TEMP_DIRS.append(d)
    return d


@atexit.register
def _remove_temporary_caches() -> None:
    for d in _TEMP_DIRS:
        shutil.rmtree(d, ignore_errors=True)


def _fall_back(reason: str) -> Path:
    d = _temporary_cache()
    warn(f"{reason}; using a temporary cache {d} for this run (compiled code will not be kept; "
         "set PREIMPACT_CACHE to a writable directory)")
    return d


def cache_dir() -> Path:
    """The cache directory (created); a temporary one, with a warning, when the configured one is unusable."""
    where, origin = configured_cache_dir()
    key = (where, origin)
    if key in _RESOLVED and _RESOLVED[key].is_dir():
        return _RESOLVED[key]
    if where is None:
        d = _fall_back(f"no cache directory ({origin})")
    else:
        why = _usable(where)
        d = where if why is None else _fall_back(f"cache {where} (from {origin}) is not usable: {why}")
    _RESOLVED[key] = d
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
            _RESOLVED.pop((Path(tmp), "PREIMPACT_CACHE"), None)


# ---------------------------------------------------------------------- compiler
def compiler() -> str | None:
    """The C compiler to use ($CC, else cc/gcc/clang on PATH), or None."""
    for c in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if c and shutil.which(c):
            return c
    return None


_CC_VERSIONS: dict[str, str] = {}


def compiler_version(cc: str) -> str:
    """First line of ``cc --version`` (cached per process), or "unknown"."""
    if cc not in _CC_VERSIONS:
        try:
            out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout
            _CC_VERSIONS[cc] = (out.strip().splitlines() or ["unknown"])[0]
        except (OSError, subprocess.SubprocessError):
            _CC_VERSIONS[cc] = "unknown"
    return _CC_VERSIONS[cc]


def versions() -> dict:
    """CasADi version and compiler (path, version line) of this process; the keys of a manifest."""
    cc = compiler()
    return {"casadi": ca.__version__, "compiler": cc, "compiler_version": compiler_version(cc) if cc else None}


# ---------------------------------------------------------------------- entries
def manifest_path(lib: Path) -> Path:
    return Path(str(lib) + MANIFEST)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_manifest(lib: Path) -> dict | None:
    """The manifest of entry ``lib``, or None when it is missing or unreadable."""
    try:
        data = json.loads(manifest_path(lib).read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    return data if isinstance(data, dict) else None


def verify(lib: Path) -> str | None:
    """None when entry ``lib`` may be loaded; else what is wrong with it (one phrase)."""
    lib = Path(lib)
    try:
        size = lib.stat().st_size
    except OSError:
        return "missing"
    m = read_manifest(lib)
    if m is None:
        return "no manifest (checksum) beside it"
    if m.get("format") != MANIFEST_FORMAT:
        return f"a manifest of another format ({m.get('format')!r})"
    if m.get("casadi") != ca.__version__:
        return f"built for CasADi {m.get('casadi')}, this is CasADi {ca.__version__}"
    if m.get("size") != size:
        return f"{size} bytes, the manifest says {m.get('size')}"
    try:
        digest = _sha256(lib)
    except OSError as exc:
        return f"unreadable ({exc.strerror})"
    if digest != m.get("sha256"):
        return "its checksum does not match the manifest (overwritten or corrupted)"
    return None


#: Entries verified in this process: path -> (size, mtime_ns) when checked.
_VERIFIED: dict[str, tuple[int, int]] = {}


def lookup(lib: Path) -> bool:
    """True when the cache entry ``lib`` exists and verifies (load it); False when it must be built.

    A damaged entry is reported with one line on stderr and left for :func:`build_library`
    to replace (it is never deleted here, so a concurrent run that just installed a good
    copy is not undone).
    """
    lib = Path(lib)
    try:
        st = lib.stat()
    except OSError:
        return False
    if _VERIFIED.get(str(lib)) == (st.st_size, st.st_mtime_ns):
        return True
    why = verify(lib)
    if why is None:
        _VERIFIED[str(lib)] = (st.st_size, st.st_mtime_ns)
        return True
    warn(f"cache entry {lib} is damaged ({why}); rebuilding it")
    return False


def _remove_stale_parts(directory: Path) -> None:
    now = time.time()
    for p in directory.glob("*.part"):
        with contextlib.suppress(OSError):
            if now - p.stat().st_mtime > STALE_PART_AGE:
                p.unlink()


def _install(built: Path, lib: Path, manifest: dict) -> None:
    """Copy ``built`` to ``lib`` (and its manifest) atomically: ``*.part`` then os.replace."""
    tag = f".{os.getpid()}.part"
    part_lib = lib.with_name(lib.name + tag)
    part_man = lib.with_name(manifest_path(lib).name + tag)
    try:
        shutil.copyfile(built, part_lib)
        part_man.write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        os.replace(part_man, manifest_path(lib))   # manifest first: a library is never without one
        os.replace(part_lib, lib)
    finally:
        for p in (part_lib, part_man):
            with contextlib.suppress(OSError):
                p.unlink()


_ACTIVE: set = set()
_ACTIVE_LOCK = threading.Lock()


def _run_compiler(cmd: list[str]) -> tuple[int, str]:
    """Run one compiler process (registered so :func:`abort_builds` can stop it); (return code, stderr)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    with _ACTIVE_LOCK:
        _ACTIVE.add(proc)
    try:
        _, err = proc.communicate()
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    finally:
        with _ACTIVE_LOCK:
            _ACTIVE.discard(proc)
    return proc.returncode, err or ""


def abort_builds() -> None:
    """Kill every compiler process this process started (Ctrl-C while builds run in threads:
    the main thread's interrupt does not reach the compilers the worker threads wait for)."""
    with _ACTIVE_LOCK:
        procs = list(_ACTIVE)
    for proc in procs:
        with contextlib.suppress(OSError):
            proc.kill()


def build_library(src: Path, lib: Path, *, flags: str = "-O2") -> Path:
    """Compile the C file ``src`` into the cache entry ``lib``; returns the path to load.

    The compiler writes into a private temporary directory; the library is then
    installed atomically with its manifest (see the module docstring). The returned
    path is ``lib``, or a copy in a temporary cache when ``lib`` could not be written
    (disk full, read-only), with a warning on stderr.

    Raises
    ------
    CompileError
        No C compiler, or the compiler failed.
    """
    lib = Path(lib)
    cc = compiler()
    if cc is None:
        raise CompileError("no C compiler found to compile CasADi functions (set CC, install gcc, or set "
                           "solver.compile: false); "
                           "a warm cache needs none")
    progress(f"compiling {lib.name} ({flags}; once per model, then loaded from {lib.parent})")
    with tempfile.TemporaryDirectory(prefix="preimpact-build-") as tmp:
        out = Path(tmp) / lib.name
        cmd = [cc, "-shared", "-fPIC", *flags.split(), str(src), "-o", str(out), "-lm"]
        code, err = _run_compiler(cmd)
        if code != 0:
            last = (err.strip().splitlines() or ["no message"])[-1] if code > 0 else f"stopped by signal {-code}"
            raise CompileError(f"C compiler {cc} failed on {Path(src).name}: {last}")
        manifest = {"format": MANIFEST_FORMAT, "file": lib.name, "size": out.stat().st_size,
                    "sha256": _sha256(out), "flags": flags, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                    **versions()}
        with contextlib.suppress(OSError):
            lib.parent.mkdir(parents=True, exist_ok=True)
            _remove_stale_parts(lib.parent)
        try:
            _install(out, lib, manifest)
            return lib
        except OSError as exc:
            fallback = _temporary_cache() / lib.name
            warn(f"cannot write {lib} ({exc.strerror or type(exc).__name__}); loading it from the temporary "
                 f"{fallback.parent} for this run")
            _install(out, fallback, manifest)
            return fallback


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
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{tag}.c", {"with_header": False})
        for f in functions:
            cg.add(f)
        src = Path(tmp) / f"{tag}.c"
        cg.generate(str(Path(tmp)) + os.sep)
        digest = hashlib.sha256(src.read_bytes() + flags.encode() + ca.__version__.encode()).hexdigest()[:16]
        lib = cache_dir() / f"{tag}_{digest}.so"
        if not lookup(lib):
            lib = build_library(src, lib, flags=flags)
    return {f.name(): ca.external(f.name(), str(lib)) for f in functions}


def compile_function(f: ca.Function, tag: str | None = None, *, flags: str = "-O2") -> ca.Function:
    """Compile one Function (see :func:`compile_functions`)."""
    return compile_functions([f], tag or f.name(), flags=flags)[f.name()]


# ---------------------------------------------------------------------- inspection (preimpact cache)
def entries(directory: Path | None = None) -> list[dict]:
    """Every library in the cache: name, size (bytes), manifest fields and ``problem`` (None when it verifies)."""
    d = Path(directory) if directory is not None else cache_dir()
    out = []
    for lib in sorted(d.glob("*.so")):
        m = read_manifest(lib) or {}
        try:
            size = lib.stat().st_size
        except OSError:
            continue
        out.append({"name": lib.name, "path": str(lib), "size": size, "casadi": m.get("casadi"),
                    "compiler_version": m.get("compiler_version"), "flags": m.get("flags"),
                    "created": m.get("created"), "problem": verify(lib)})
    return out


def clear(directory: Path | None = None) -> tuple[int, int]:
    """Remove the cache's libraries, manifests and ``*.part`` files (and the directory when empty).

    Returns (files removed, bytes freed). Files the cache did not write are left alone.
    """
    d = Path(directory) if directory is not None else cache_dir()
    n = freed = 0
    for pattern in ("*.so", "*.so" + MANIFEST, "*.part"):
        for p in d.glob(pattern):
            with contextlib.suppress(OSError):
                size = p.stat().st_size
                p.unlink()
                n += 1
                freed += size
    with contextlib.suppress(OSError):
        d.rmdir()
    _VERIFIED.clear()
    _RESOLVED.clear()
    return n, freed
