"""``preimpact check FILE``: validate a robot or problem file and print the robot's summary."""

from __future__ import annotations

from .config import ProblemFile


def add_arguments(p) -> None:
    p.add_argument("file", help="robot or problem YAML file")


def run(args) -> int:
    pf = ProblemFile(args.file)
    print(pf.robot.summary())
    return 0
