"""Every example in README.md runs: each ``preimpact`` command of a ``sh`` block or of an
inline code span that names a shipped problem file exits 0, and each ``python`` block
executes without error.

They run in a scratch directory where ``problems/`` points at the repository's problem
files, so what an example writes (``out/``) lands in the scratch directory.
"""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()

_FENCE = re.compile(r"^```(\w+)\n(.*?)^```", re.MULTILINE | re.DOTALL)
_INLINE = re.compile(r"`(preimpact [a-z]+ problems/[^`]+)`")


def _commands() -> list[str]:
    """The preimpact command lines of the README (pip and pytest steps dropped)."""
    out: list[str] = []
    for lang, body in _FENCE.findall(README):
        if lang != "sh":
            continue
        for line in body.splitlines():
            line = line.split("#", 1)[0].strip()
            for part in (p.strip() for p in line.split("&&")):
                if part.startswith("preimpact "):
                    out.append(part)
    for span in _INLINE.findall(README):
        # placeholders and pipes are prose, not runnable examples
        if not re.search(r"\.\.\.|\||<|FILE|DIR", span):
            out.append(span.strip())
    return list(dict.fromkeys(out))


def _python_blocks() -> list[str]:
    return [body for lang, body in _FENCE.findall(README) if lang == "python"]


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    (tmp_path / "problems").symlink_to(ROOT / "problems")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    return tmp_path


def test_the_readme_has_examples():
    assert len(_commands()) >= 5 and _python_blocks()


@pytest.mark.slow
@pytest.mark.parametrize("command", _commands())
def test_readme_command_runs(command, scratch, capsys):
    from planner.cli import main  # noqa: PLC0415

    argv = shlex.split(command)[1:]
    rc = main(argv)
    captured = capsys.readouterr()
    assert rc == 0, f"{command!r} exited {rc}: {captured.err.strip()[:500]}"


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(_python_blocks())))
def test_readme_python_example_runs(index, scratch, capsys):
    code = _python_blocks()[index]
    namespace: dict = {"__name__": "__readme__"}
    exec(compile(code, f"README.md python block {index + 1}", "exec"), namespace)  # noqa: S102
    assert os.getcwd() == str(scratch)
