"""The ``preimpact`` command line.

Exit codes: 0 success, 2 bad input (one line on stderr naming file, key,
expected and got), 3 a plan that cannot meet its guidelines, 1 a computation
that failed (integrator, compiler) or an internal error (one line, never a
traceback), 130 interrupted (Ctrl-C), 141 stdout closed by the reader
(``preimpact plan ... --json | head``: 128 + SIGPIPE, as a C tool killed by
SIGPIPE reports; nothing is printed).

Start-up is kept short: only the module of the command that runs is imported
(``preimpact --help`` imports none, ``check`` no CasADi, SciPy or matplotlib).
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys

from dynamics.errors import PreimpactError, SolverError

#: sub-command -> (module, help). Modules define add_arguments(parser) and run(args) -> int.
COMMANDS = {
    "check": ("planner.check_cmd", "validate a robot/problem file and print the robot summary"),
    "analyze": ("planner.analyze_cmd", "exact multibody impact analysis of one impact"),
    "plan": ("planner.plan_cmd", "plan the impact pose and the approach trajectory"),
    "simulate": ("planner.simulate_cmd", "simulate the impact under free joints, CTC, IC2..."),
    "reproduce": ("planner.reproduce_cmd", "regenerate the paper's tables and figures"),
    "campaign": ("planner.campaign_cmd", "uncertainty campaign: percentiles, exceedance and sensitivities on Dask"),
    "cache": ("planner.cache_cmd", "show (info) or remove (clear) the compiled-code cache"),
}

#: Output options checked before a command runs (planner.outputs): directories, then files.
OUTPUT_DIRS = ("out", "plot", "animate")
OUTPUT_FILES = ("values",)

EXIT_INTERRUPTED, EXIT_PIPE = 130, 141


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every bad input
        self.exit(2, f"preimpact: error: {message}\n")


def _selected(argv: list[str]) -> str | None:
    """The command named on the command line (the first word that is not an option)."""
    for a in argv:
        if not a.startswith("-"):
            return a if a in COMMANDS else None
    return None


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser; with ``argv``, only the module of the command in ``argv`` is imported
    (the others get a placeholder sub-parser that carries their help line)."""
    parser = _Parser(prog="preimpact", description="Centre-of-Percussion impact planning for space robots")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    wanted = _selected(argv) if argv is not None else None
    for name, (mod, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        if argv is None or name == wanted:
            importlib.import_module(mod).add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def check_outputs(args) -> None:
    """Check every output option of ``args`` (see :data:`OUTPUT_DIRS`) before any work starts."""
    from .outputs import output_dir, output_file  # noqa: PLC0415

    for dest in OUTPUT_DIRS:
        if getattr(args, dest, None) is not None:
            output_dir(getattr(args, dest), "--" + dest)
    for dest in OUTPUT_FILES:
        if getattr(args, dest, None) is not None:
            output_file(getattr(args, dest), "--" + dest)


def _stdout_closed() -> int:
    """The reader of stdout went away: stop quietly (no flush error at exit)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass
    return EXIT_PIPE


def _attach_negative_values(argv: list[str]) -> list[str]:
    """``--q-deg -90,90`` -> ``--q-deg=-90,90``.

    argparse takes a value that starts with '-' for an option unless it is a single negative
    number, so a negative list (``-90,90``, ``-1,0.5``) after a long option was rejected as a
    missing argument. No option name starts with '-' and a digit, so such a token is a value.
    """
    out: list[str] = []
    for a in argv:
        if out and _NEGATIVE_VALUE.match(a) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={a}"
        else:
            out.append(a)
    return out


_NEGATIVE_VALUE = re.compile(r"^-\.?\d")


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MPLBACKEND", "Agg")
    argv = _attach_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        args = build_parser(argv).parse_args(argv)
        check_outputs(args)
        rc = int(importlib.import_module(args._module).run(args))
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return rc
    except SolverError as exc:
        print(f"preimpact: failed: {exc}", file=sys.stderr)
        return 1
    except PreimpactError as exc:
        print(f"preimpact: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("preimpact: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return _stdout_closed()
    except Exception as exc:  # noqa: BLE001 - the CLI never shows a traceback
        msg = " ".join(str(exc).split())
        print(f"preimpact: internal error: {type(exc).__name__}: {msg[:300]}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
