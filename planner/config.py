"""Problem files: one YAML file with a robot and one section per command.

A problem file holds ``robot:`` (inline, or a path to a robot file relative
to the problem file) and any of the sections below. Each command validates
the sections it reads; the top-level check here rejects sections nobody reads.
"""

from __future__ import annotations

from pathlib import Path

from dynamics.errors import ConfigError, excerpt
from dynamics.robot import Robot, robot_from_root
from dynamics.schema import Node, load_yaml

from .blocks import RENAMED_TOP, renamed

#: Top-level sections of a problem file, and the command that reads each.
SECTIONS = {
    "robot": "every command",
    "state": "preimpact analyze, preimpact plan, preimpact simulate, preimpact reproduce",
    "impact": "preimpact analyze, preimpact plan, preimpact simulate",
    "analysis": "preimpact analyze",
    "target": "preimpact plan",
    "contact": "preimpact plan",
    "guidelines": "preimpact plan",
    "impact_mode": "preimpact plan",
    "limits": "preimpact plan",
    "horizon": "preimpact plan",
    "approach": "preimpact plan (spatial)",
    "collision": "preimpact plan",
    "objective": "preimpact plan",
    "solver": "preimpact plan",
    "base": "preimpact plan",
    "robust": "preimpact plan",
    "simulation": "preimpact simulate",
    "controllers": "preimpact simulate",
    "figure": "preimpact reproduce",
}


class ProblemFile:
    """A loaded problem file: the validated robot and the raw sections as :class:`Node` objects."""

    def __init__(self, path: str | Path, *, spatial_ok: bool = False):
        self.path = Path(path)
        self.root = load_yaml(path).mapping()
        renamed(self.root, RENAMED_TOP)
        for key in self.root.value:
            if key not in SECTIONS:
                known = ", ".join(SECTIONS)
                raise ConfigError(str(self.path), self.root._child_key(key), f"a known section ({known})",  # noqa: SLF001
                                  raw=f"expected a known section ({known}), got {excerpt(key, 40)}")
        self.robot: Robot = robot_from_root(self.root)
        if getattr(self.robot, "kind", "planar") == "spatial" and not spatial_ok:
            # Spatial robots have their dynamics (dynamics.spatial) but no planner/analysis yet.
            raise ConfigError(self.robot.source, "robot.kind", "a planar robot for this command",
                              raw="expected a planar robot for this command (spatial robots: `preimpact check` "
                                  "and `preimpact analyze` only so far), got kind spatial")

    def section(self, name: str) -> Node | None:
        """The section ``name`` as a Node, or None when the file has none."""
        return self.root.optional(name)

    def sections(self) -> list[str]:
        """The sections this file holds (besides ``robot``), in file order."""
        return [k for k in self.root.value if k != "robot"]


def load_problem(path: str | Path) -> ProblemFile:
    """Read and validate the problem file at ``path`` (planar or spatial robot): the library's
    entry point, e.g. ``planner.analyze(planner.load_problem(path))``."""
    return ProblemFile(path, spatial_ok=True)
