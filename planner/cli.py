"""The ``preimpact`` command line.

Exit codes: 0 success, 2 bad input (one line on stderr naming file, key,
expected and got), 3 a plan that cannot meet its guidelines, 1 a computation
that failed (integrator, compiler) or an internal error (one line, never a
traceback).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys

from dynamics.errors import PreimpactError, SolverError

#: sub-command -> (module, help). Modules define add_arguments(parser) and run(args) -> int.
COMMANDS = {
    "check": ("planner.check_cmd", "validate a robot/problem file and print the robot summary"),
    "analyze": ("planner.analyze_cmd", "exact multibody impact analysis of one impact"),
    "plan": ("planner.plan_cmd", "plan the impact pose and the approach trajectory"),
    "simulate": ("planner.simulate_cmd", "simulate the impact under free joints, CTC, IC2..."),
    "reproduce": ("planner.reproduce_cmd", "regenerate the paper's tables and figures"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every bad input
        self.exit(2, f"preimpact: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="preimpact", description="Centre-of-Percussion impact planning for space robots")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (mod, help_) in COMMANDS.items():
        if importlib.util.find_spec(mod) is None:
            continue
        p = sub.add_parser(name, help=help_)
        importlib.import_module(mod).add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MPLBACKEND", "Agg")
    args = build_parser().parse_args(argv)
    try:
        return int(importlib.import_module(args._module).run(args))
    except SolverError as exc:
        print(f"preimpact: failed: {exc}", file=sys.stderr)
        return 1
    except PreimpactError as exc:
        print(f"preimpact: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("preimpact: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI never shows a traceback
        print(f"preimpact: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
