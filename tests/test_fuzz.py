"""Fixed-seed fuzzing of every shipped problem file through every command.

Each shipped YAML file (robot, problems, figures) is mutated: a value replaced by an odd
type or an extreme number (huge, tiny, negative, NaN, inf, a 400-digit integer, YAML 1.1
traps such as ``1:30`` and ``0x1e``), a key deleted, renamed or duplicated, the text
truncated, or the bytes re-encoded (UTF-16, binary). Every mutant goes through every
command in-process (``planner.cli.main``): check, analyze, plan --stage1-only (solver
compile off), simulate, reproduce --only (its figure id). The oracle is the contract of
the command line: exit code 0, 2 or 3, no traceback, no Python warning, and exactly one
stderr line for exit 2.

The quick variant (in the suite) draws :data:`QUICK` mutants per file; the ``slow``
variant (``pytest -m thorough``) draws :data:`THOROUGH`. Mutant ids describe the mutation
(file, operation, key path, value) so a failure can be replayed from its id alone.
"""

from __future__ import annotations

import contextlib
import io
import math
import random
import signal
import warnings
from pathlib import Path

import pytest
import yaml

from planner.cli import main

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
SEED = 20260915
QUICK = 20
THOROUGH = 80
#: Wall-clock limit of one command on one mutant, s (a hang is a failure, not a stuck suite).
PER_RUN_LIMIT = 60

#: Failures tolerated while a fix is pending, matched on the mutant id, on the error class in the
#: failure line, or on the mutated value. Empty: with the input layer of issue 9 item 3 (UTF-8
#: decoding, YAML 1.2, number ranges) every mutant keeps the contract (6800 runs at 80 per file).
KNOWN_INPUT_LAYER: set[str] = set()
KNOWN_INPUT_LAYER_ERRORS: tuple[str, ...] = ()
KNOWN_INPUT_LAYER_VALUES: tuple[str, ...] = ()

ODD_VALUES = [None, True, "abc", "", [], {}, [1, 2, 3], {"a": 1}, "1:30", "0x1e", "1e308", "~", "nan",
              1e308, -1e308, 1e-300, -1e-300, 0, -1, -5, 3.5, 10 ** 400, math.nan, math.inf, -math.inf,
              "x" * 5000, [[[[[[1]]]]]]]

RAW_SCALARS = ["1:30", "0x1e", "1e308", "1e-10", "-1e400", ".nan", ".inf", "0o17", "yes", "012", "*undefined",
               "&a [1, *a]", "!!python/object:os.system", "{", "[1, 2"]

FILES = sorted([*PROBLEMS.glob("*.yaml"), *(PROBLEMS / "paper").glob("*.yaml")])


def _paths(node, prefix=()):
    """Every (path, value) of a nested YAML structure; paths are tuples of keys/indices."""
    out = [(prefix, node)] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


def _set(tree, path, value):
    d = tree
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _delete(tree, path):
    d = tree
    for k in path[:-1]:
        d = d[k]
    del d[path[-1]]


def _rename(tree, path):
    d = tree
    for k in path[:-1]:
        d = d[k]
    d[f"{path[-1]}_typo"] = d.pop(path[-1])


def _key(path) -> str:
    return ".".join(str(p) for p in path)


def _dump(tree) -> str:
    return yaml.safe_dump(tree, sort_keys=False, allow_unicode=True)


def mutants(path: Path, count: int, seed: int = SEED):
    """``count`` (id, bytes) mutants of the YAML file ``path``, reproducible from ``seed``."""
    text = path.read_text()
    base = yaml.safe_load(text)
    rnd = random.Random(f"{seed}:{path.name}")
    rel = path.relative_to(PROBLEMS)
    out = []
    for _ in range(count):
        tree = yaml.safe_load(text)
        paths = _paths(tree)
        op = rnd.choice(["value", "value", "value", "raw", "delete", "rename", "duplicate", "truncate", "encoding"])
        p, _v = rnd.choice(paths)
        dict_keyed = isinstance(p[-1], str)
        if op == "value":
            v = rnd.choice(ODD_VALUES)
            _set(tree, p, v)
            mid = f"{rel}:value:{_key(p)}={str(v)[:20]!r}"
            data = _dump(tree).encode()
        elif op == "raw":
            # an unquoted scalar as a user types it: YAML 1.1 reads 1:30 as 90, 0x1e as 30, 1e308 as a string
            v = rnd.choice(RAW_SCALARS)
            _set(tree, p, "@@RAW@@")
            data = _dump(tree).replace("'@@RAW@@'", v).replace("@@RAW@@", v).encode()
            mid = f"{rel}:raw:{_key(p)}={v}"
        elif op == "delete" or (op == "rename" and not dict_keyed):
            _delete(tree, p)
            mid = f"{rel}:delete:{_key(p)}"
            data = _dump(tree).encode()
        elif op == "rename":
            _rename(tree, p)
            mid = f"{rel}:rename:{_key(p)}"
            data = _dump(tree).encode()
        elif op == "duplicate":
            # a second copy of a top-level key with another value, as a user's copy-paste leaves it
            k = rnd.choice(list(base))
            data = (text + f"\n{k}: {rnd.choice(['1', 'null', '[1, 2]', '{a: 1}'])}\n").encode()
            mid = f"{rel}:duplicate:{k}"
        elif op == "truncate":
            cut = rnd.randrange(1, len(text))
            data = text[:cut].encode()
            mid = f"{rel}:truncate:{cut}"
        else:
            enc = rnd.choice(["utf-16", "binary", "latin-1-accent"])
            if enc == "utf-16":
                data = text.encode("utf-16")
            elif enc == "binary":
                data = bytes(rnd.randrange(256) for _ in range(512))
            else:
                data = (text + "\n# caf\xe9\n").encode("latin-1")
            mid = f"{rel}:encoding:{enc}"
        out.append((mid, data))
    return out


def _commands(problem: Path, figure_dir: Path, fid: str | None, out: Path):
    plan_file = out.parent / "plan" / problem.name
    return {
        "check": ["check", problem],
        "analyze": ["analyze", problem],
        "plan": ["plan", plan_file, "--stage1-only"],
        "simulate": ["simulate", problem],
        "reproduce": ["reproduce", "--problems", figure_dir, "--only", fid or "table1", "--out", out],
    }


def _no_compile(data: bytes) -> bytes:
    """The plan variant of a mutant: ``solver.compile: false`` (no C compile per mutant), when it parses."""
    try:
        tree = yaml.safe_load(data.decode())
    except (yaml.YAMLError, UnicodeDecodeError, ValueError, RecursionError):
        return data  # an unparsable mutant is run as it is
    if isinstance(tree, dict) and isinstance(tree.get("solver", {}), dict):
        tree.setdefault("solver", {})
        if isinstance(tree["solver"], dict):
            tree["solver"]["compile"] = False
        try:
            return _dump(tree).encode()
        except (yaml.YAMLError, ValueError, TypeError, RecursionError):
            return data
    return data


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout


def run_one(argv) -> tuple[int, str, str, list]:
    """main(argv) in-process: (exit code, stdout, stderr, warnings raised)."""
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(PER_RUN_LIMIT)
    try:
        with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(out), \
                contextlib.redirect_stderr(err):
            warnings.simplefilter("always")
            try:
                code = main([str(a) for a in argv])
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 2
            except _Timeout:
                code = "timeout"
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return code, out.getvalue(), err.getvalue(), [str(w.message)[:120] for w in caught]


def problems_with_contract_broken(count: int, tmp_path: Path) -> tuple[list[str], int]:
    """Run every mutant of every file through every command; the failures, and the runs made."""
    failures, runs = [], 0
    for src in FILES:
        fid = None
        if src.parent.name == "paper":
            fid = src.stem
        for i, (mid, data) in enumerate(mutants(src, count)):
            d = tmp_path / f"{src.stem}_{i}"
            figs = d / "paper"
            figs.mkdir(parents=True)
            # the shipped files name robot: table1_planar.yaml (problems) or ../table1_planar.yaml (figures)
            (d / "table1_planar.yaml").write_bytes((PROBLEMS / "table1_planar.yaml").read_bytes())
            problem = figs / src.name if fid else d / src.name
            problem.write_bytes(data)
            if fid is None:  # reproduce reads the mutant as a figure file (it has no figure: section)
                (figs / src.name).write_bytes(data)
            # the plan variant sits in a directory of its own (not among the figure files reproduce reads)
            (d / "plan").mkdir()
            (d / "plan" / "table1_planar.yaml").write_bytes((PROBLEMS / "table1_planar.yaml").read_bytes())
            (d / "plan" / src.name).write_bytes(_no_compile(data))
            for name, argv in _commands(problem, figs, fid, d / "out").items():
                code, out, err, warned = run_one(argv)
                runs += 1
                lines = err.strip().splitlines()
                bad = []
                if code not in (0, 2, 3):
                    bad.append(f"exit {code}")
                if "Traceback" in err:
                    bad.append("traceback")
                if code == 2 and len(lines) != 1:
                    bad.append(f"{len(lines)} stderr lines")
                if warned:
                    bad.append(f"warnings {warned[:2]}")
                if bad:
                    failures.append(f"{mid} | {name}: {', '.join(bad)}: {' / '.join(lines)[:300]}")
    return failures, runs


def _check(failures):
    new = [f for f in failures if f.split(" | ")[0] not in KNOWN_INPUT_LAYER
           and not any(f"internal error: {e}" in f for e in KNOWN_INPUT_LAYER_ERRORS)
           and not f.split(" | ")[0].endswith(KNOWN_INPUT_LAYER_VALUES)]
    assert not new, f"{len(new)} mutants broke the CLI contract:\n" + "\n".join(new)


def test_mutants_are_reproducible():
    a = mutants(FILES[0], 5)
    b = mutants(FILES[0], 5)
    assert a == b and len({m for m, _ in a}) >= 3


@pytest.mark.slow
def test_fuzz_every_file_every_command(tmp_path):
    failures, runs = problems_with_contract_broken(QUICK, tmp_path)
    assert runs == QUICK * len(FILES) * 5
    _check(failures)


@pytest.mark.slow
@pytest.mark.thorough
def test_fuzz_thorough(tmp_path):
    failures, runs = problems_with_contract_broken(THOROUGH, tmp_path)
    _check(failures)
