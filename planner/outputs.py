"""Output files: checked before the work starts, written atomically.

Every command option that names an output (``--out``, ``--plot``, ``--values``)
is checked by :func:`output_dir` or :func:`output_file` before any computation,
so a typo costs a second, not a finished run; :class:`ConfigError` (exit 2, one
line) names the option, the path and why it cannot be written.

Files are written to a temporary name in their target directory and moved into
place with :func:`os.replace`, so an interrupted run never leaves a truncated
``result.json`` or PNG behind (at most a hidden ``.*.tmp`` file that the next
write of the same name does not care about).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from dynamics.errors import ConfigError

_CMD = "<command line>"


def _why(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _probe(directory: Path, option: str, path: Path) -> None:
    """Create and delete a file in ``directory``; ConfigError if that fails."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".preimpact-probe-", dir=directory)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise ConfigError(_CMD, option, "a writable location",
                          raw=f"expected a writable location, got {str(path)!r} ({directory} is not writable: "
                              f"{_why(exc)})") from None


def output_dir(path, option: str) -> Path:
    """Check (and create) the output directory ``path`` of ``option``; returns it as a Path.

    Raises
    ------
    ConfigError
        When ``path`` is an existing file, lies under a file, or cannot be created or written.
    """
    p = Path(path)
    if str(path) == "":
        raise ConfigError(_CMD, option, "a directory", "")
    if p.exists() and not p.is_dir():
        raise ConfigError(_CMD, option, "a directory",
                          raw=f"expected a directory, got {str(path)!r} (an existing file)")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(_CMD, option, "a directory that can be created",
                          raw=f"expected a directory that can be created, got {str(path)!r} ({_why(exc)})") from None
    _probe(p, option, p)
    return p


def output_file(path, option: str) -> Path:
    """Check that the file ``path`` of ``option`` can be written (its directory is created); returns it.

    Raises
    ------
    ConfigError
        When ``path`` is a directory or its directory cannot be created or written.
    """
    p = Path(path)
    if str(path) == "" or p.is_dir():
        raise ConfigError(_CMD, option, "a file name",
                          raw=f"expected a file name, got {str(path)!r}" + (" (a directory)" if str(path) else ""))
    parent = p.parent
    if parent.exists() and not parent.is_dir():
        raise ConfigError(_CMD, option, "a file in a directory",
                          raw=f"expected a file in a directory, got {str(path)!r} ({parent} is a file)")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(_CMD, option, "a file whose directory can be created",
                          raw=f"expected a file whose directory can be created, got {str(path)!r} "
                              f"({_why(exc)})") from None
    _probe(parent, option, p)
    return p


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on success it replaces ``path`` (os.replace).

    The temporary name keeps the suffix (matplotlib picks the format from it). On an
    exception (KeyboardInterrupt included) the temporary file is removed and ``path`` is
    left as it was.
    """
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=f".tmp{p.suffix}", dir=p.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", **kw):
    """``open`` for writing through :func:`atomic_path` (text mode, ``newline`` etc. as for open)."""
    with atomic_path(path) as tmp, open(tmp, mode, **kw) as fh:
        yield fh


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return Path(path)


def save_figure(fig, path, **kw) -> Path:
    """``fig.savefig`` to ``path`` atomically (format from the suffix of ``path``)."""
    p = Path(path)
    kw.setdefault("format", p.suffix.lstrip(".") or "png")
    with atomic_path(p) as tmp:
        fig.savefig(tmp, **kw)
    return p
