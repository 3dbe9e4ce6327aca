"""``preimpact check FILE [--json]``: validate a robot or problem file and print the robot's summary.

The work is :func:`planner.validation.check`: every section the file holds is validated by
the reader of the command that uses it, without doing that command's work. The first bad
value stops the check with the usual one-line error (exit 2).
"""

from __future__ import annotations

from .validation import check


def add_arguments(p) -> None:
    p.add_argument("file", help="robot or problem YAML file")
    p.add_argument("--json", action="store_true", help="print what was checked as JSON instead of the summary")


def run(args) -> int:
    result = check(args.file)
    if args.json:
        from .result import dumps  # noqa: PLC0415

        print(dumps(result.to_dict()))
    else:
        print(result.problem.robot.summary())
        print("checked: " + "; ".join(_checked(name, secs, result.figure_id) for name, secs in result.checked.items()))
    return result.status.exit_code


def _checked(name: str, sections: tuple[str, ...], figure_id: str | None) -> str:
    """One entry of the summary's last line: ``plan (initial, ...)``, ``figure (fig11)``, ``simulation``."""
    if name in ("plan", "analysis"):
        return f"{name} ({', '.join(sections)})"
    return f"figure ({figure_id})" if name == "figure" else name
