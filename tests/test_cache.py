"""The compiled-code cache heals: damaged entries are rebuilt, unusable locations fall back.

Every fault of issue 9 item 5 is a row here: a library truncated to 0 bytes or 4 KiB,
overwritten with garbage of the same or another size, its manifest missing, garbled or
from another CasADi; a cache directory that is a file, under a file, HOME empty or a
file; a cache that fills up while installing; an interrupted build. The oracle is the
compiled Function's value against the SX Function it was generated from, and the
files left in the cache directory.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from dynamics import codegen
from planner.cli import main

pytestmark = pytest.mark.skipif(codegen.compiler() is None, reason="needs a C compiler")


def _function(tag: str = "t") -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(f"cache_test_{tag}", [x], [ca.sin(x) * ca.dot(x, x)], ["x"], ["y"])


X = np.array([0.3, -1.2, 2.0])


def _check(lib_fns, f) -> None:
    g = lib_fns[f.name()]
    np.testing.assert_allclose(np.asarray(g(X)).ravel(), np.asarray(f(X)).ravel(), rtol=0, atol=1e-14)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("PREIMPACT_CACHE", str(d))
    monkeypatch.setattr(codegen, "_RESOLVED", {})
    monkeypatch.setattr(codegen, "_VERIFIED", {})
    return d


def _only_lib(d):
    libs = list(d.glob("*.so"))
    assert len(libs) == 1, libs
    return libs[0]


def test_entry_has_a_manifest_with_checksum_and_versions(cache, capsys):
    f = _function()
    _check(codegen.compile_functions([f], "ct"), f)
    lib = _only_lib(cache)
    m = json.loads(codegen.manifest_path(lib).read_text())
    assert m["size"] == lib.stat().st_size and len(m["sha256"]) == 64
    assert m["casadi"] == ca.__version__ and m["compiler"] and m["compiler_version"] != "unknown"
    assert m["flags"] == "-O2" and m["format"] == codegen.MANIFEST_FORMAT
    assert codegen.verify(lib) is None
    assert capsys.readouterr().err == ""
    assert not list(cache.glob("*.part"))


def _replace_bytes(lib, data: bytes) -> None:
    """Put ``data`` at ``lib`` as another process would (a new file): this process may still have
    the old library mapped, and changing a mapped file in place kills it with SIGBUS."""
    tmp = lib.with_name(lib.name + ".damage")
    tmp.write_bytes(data)
    os.replace(tmp, lib)


def _truncate(n):
    def damage(lib):
        _replace_bytes(lib, lib.read_bytes()[:n])
    return damage


def _garbage_same_size(lib):
    _replace_bytes(lib, os.urandom(lib.stat().st_size))


DAMAGE = [
    ("empty", _truncate(0), "0 bytes"),
    ("4KiB", _truncate(4096), "4096 bytes"),
    ("garbage-same-size", _garbage_same_size, "checksum"),
    ("garbage-short", lambda lib: _replace_bytes(lib, b"\x7fELF garbage"), "bytes, the manifest says"),
    ("no-manifest", lambda lib: codegen.manifest_path(lib).unlink(), "no manifest"),
    ("manifest-garbled", lambda lib: codegen.manifest_path(lib).write_text("{not json"), "no manifest"),
    ("other-casadi", lambda lib: codegen.manifest_path(lib).write_text(
        json.dumps({**json.loads(codegen.manifest_path(lib).read_text()), "casadi": "0.0.1"})), "CasADi 0.0.1"),
]


@pytest.mark.parametrize("name,damage,why", DAMAGE, ids=[d[0] for d in DAMAGE])
def test_damaged_entry_is_rebuilt_with_one_line(cache, capsys, name, damage, why):
    f = _function(name.replace("-", "_"))
    codegen.compile_functions([f], "ct")
    lib = _only_lib(cache)
    damage(lib)
    codegen._VERIFIED.clear()  # a new process
    capsys.readouterr()
    _check(codegen.compile_functions([f], "ct"), f)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "damaged" in err[0] and why in err[0] and "rebuilding" in err[0], err
    assert codegen.verify(lib) is None
    assert not list(cache.glob("*.part"))


def test_damaged_entry_is_never_loaded(cache, monkeypatch):
    """With no compiler, a damaged entry is a CompileError (exit 1), not a crash in dlopen."""
    f = _function("nl")
    codegen.compile_functions([f], "ct")
    _truncate(4096)(_only_lib(cache))
    codegen._VERIFIED.clear()
    monkeypatch.setattr(codegen, "compiler", lambda: None)
    with pytest.raises(codegen.CompileError, match="no C compiler"):
        codegen.compile_functions([f], "ct")


def test_warm_cache_needs_no_compiler(cache, monkeypatch, capsys):
    f = _function("warm")
    codegen.compile_functions([f], "ct")
    codegen._VERIFIED.clear()
    monkeypatch.setattr(codegen, "compiler", lambda: None)
    monkeypatch.setenv("PATH", "/nonexistent")
    _check(codegen.compile_functions([f], "ct"), f)
    assert capsys.readouterr().err == ""


def _unset_locations(monkeypatch):
    for k in ("PREIMPACT_CACHE", "XDG_CACHE_HOME"):
        monkeypatch.delenv(k, raising=False)


LOCATIONS = [
    ("cache-is-a-file", lambda tmp, mp: mp.setenv("PREIMPACT_CACHE", str(_file(tmp))), "is a file"),
    ("cache-under-a-file", lambda tmp, mp: mp.setenv("PREIMPACT_CACHE", "/proc/version/cache"), "cannot create"),
    ("home-empty", lambda tmp, mp: (_unset_locations(mp), mp.setenv("HOME", "")), "HOME is empty"),
    ("home-a-file", lambda tmp, mp: (_unset_locations(mp), mp.setenv("HOME", str(_file(tmp)))),
     "HOME is not a directory"),
    ("home-relative", lambda tmp, mp: (_unset_locations(mp), mp.setenv("HOME", "relative/home")),
     "not an absolute path"),
]


def _file(tmp):
    p = tmp / "a_file"
    p.write_text("x")
    return p


@pytest.mark.parametrize("name,setup,why", LOCATIONS, ids=[c[0] for c in LOCATIONS])
def test_unusable_location_falls_back_to_a_temporary_cache(tmp_path, monkeypatch, capsys, name, setup, why):
    monkeypatch.setattr(codegen, "_RESOLVED", {})
    setup(tmp_path, monkeypatch)
    d = codegen.cache_dir()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0] and "temporary cache" in err[0], err
    assert d.is_dir() and d.name.startswith("preimpact-cache-") and str(d) != "/.cache/preimpact"
    assert codegen.cache_dir() == d and capsys.readouterr().err == ""  # one warning per process
    f = _function(name.replace("-", "_"))
    _check(codegen.compile_functions([f], "ct"), f)


def test_full_cache_loads_from_a_temporary_copy(cache, monkeypatch, capsys):
    real = shutil.copyfile

    def full(src, dst, *a, **k):
        if str(dst).startswith(str(cache)):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(src, dst, *a, **k)

    monkeypatch.setattr(codegen.shutil, "copyfile", full)
    f = _function("full")
    _check(codegen.compile_functions([f], "ct"), f)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left" in err[0] and "temporary" in err[0], err
    assert not list(cache.glob("*.so")) and not list(cache.glob("*.part"))


@pytest.mark.parametrize("where", ["compile", "install"])
def test_interrupted_build_leaves_no_part_file(cache, monkeypatch, where):
    if where == "compile":
        def interrupt(*a, **k):
            raise KeyboardInterrupt
        monkeypatch.setattr(codegen, "_run_compiler", interrupt)
        monkeypatch.setattr(codegen, "compiler_version", lambda cc: "test")
    else:
        real = os.replace

        def interrupt(a, b):
            if str(b).endswith(".so"):
                raise KeyboardInterrupt
            return real(a, b)
        monkeypatch.setattr(codegen.os, "replace", interrupt)
    with pytest.raises(KeyboardInterrupt):
        codegen.compile_functions([_function("int")], "ct")
    assert not list(cache.glob("*.part")) and not list(cache.glob("*.so"))


def test_stale_part_files_are_swept(cache):
    cache.mkdir(parents=True)
    stale = cache / "x.so.123.part"
    stale.write_bytes(b"half")
    old = os.path.getmtime(stale) - 2 * codegen.STALE_PART_AGE
    os.utime(stale, (old, old))
    codegen.compile_functions([_function("sweep")], "ct")
    assert not stale.exists()


def test_cache_info_and_clear(cache, capsys):
    codegen.compile_functions([_function("info")], "ct")
    lib = _only_lib(cache)
    capsys.readouterr()
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert str(cache) in out and "1 entries" in out and lib.name in out and ca.__version__ in out and " ok" in out
    _truncate(0)(lib)
    assert main(["cache", "info"]) == 0
    assert "DAMAGED" in capsys.readouterr().out
    (cache / "user_notes.txt").write_text("not ours")
    assert main(["cache", "clear"]) == 0
    assert "removed 2 files" in capsys.readouterr().out
    assert [p.name for p in cache.iterdir()] == ["user_notes.txt"]
    assert main(["cache", "info"]) == 0
    assert "0 entries" in capsys.readouterr().out


def test_cache_command_rejects_an_unknown_action(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["cache", "purge"])
    assert exc.value.code == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1


def test_pose_kernel_damaged_library_is_rebuilt_and_warm_load_needs_no_compiler(cache, fresh_store, monkeypatch,
                                                                                 capsys):
    """The stage-1 kernel libraries (planner.kernels.load_kernels) go through the same verification."""
    from planner import pose as P
    from planner.problem import problem_from_file

    problem = problem_from_file(Path(__file__).resolve().parents[1] / "problems" / "table1_plan.yaml")
    fresh_store.clear()
    first = P.build_nlp(problem)
    assert first.compiled and not first.cache_hit
    lib = sorted(cache.glob("pose_*.so"))[0]
    _truncate(4096)(lib)
    codegen._VERIFIED.clear()
    fresh_store.clear()
    capsys.readouterr()
    again = P.build_nlp(problem)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and lib.name in err[0] and "rebuilding" in err[0], err
    assert again.compiled and codegen.verify(lib) is None
    codegen._VERIFIED.clear()
    fresh_store.clear()
    monkeypatch.setattr(codegen, "compiler", lambda: None)
    warm = P.build_nlp(problem)
    assert warm.cache_hit and capsys.readouterr().err == ""


@pytest.mark.slow
def test_sigint_during_a_real_compile_leaves_nothing_behind(tmp_path):
    """Ctrl-C while the C compiler runs: exit 130, one line, no ``*.part`` in the cache and no
    build directory left in TMPDIR. The compiler is a wrapper that signals when it has started
    and then waits, so the interrupt lands inside the compile, not before or after it."""
    import signal
    import subprocess
    import sys
    import time

    real_cc = shutil.which(codegen.compiler())
    started = tmp_path / "started"
    cc = tmp_path / "slowcc"
    # one process (no shell with a sleeping child that would outlive the kill)
    cc.write_text(f"#!{sys.executable}\nimport os, sys, time\n"
                  f"if sys.argv[1:] != ['--version']:\n    open({str(started)!r}, 'w').close()\n    time.sleep(60)\n"
                  f"os.execv({real_cc!r}, [{real_cc!r}] + sys.argv[1:])\n")
    cc.chmod(0o755)
    cache, tmpdir = tmp_path / "cache", tmp_path / "tmp"
    tmpdir.mkdir()
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, CC=str(cc), PREIMPACT_CACHE=str(cache), TMPDIR=str(tmpdir), PYTHONPATH=str(root),
               MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-m", "planner", "plan", str(root / "problems" / "table1_plan.yaml"),
                             "--stage1-only"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=root,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while not started.exists():
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        t_int = time.monotonic()
        err = proc.stderr.read().decode()
        code = proc.wait(timeout=60)
        waited = time.monotonic() - t_int
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 130 and err.strip().splitlines() == ["preimpact: interrupted"], (code, err)
    assert waited < 30, waited  # the compilers were stopped, not waited for (they sleep 60 s)
    assert not list(cache.glob("*.part")) and not list(cache.glob("*.so"))
    assert not [p for p in tmpdir.iterdir() if p.name.startswith("preimpact-build-")]
