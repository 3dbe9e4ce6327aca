"""Validating a whole problem file without doing its commands' work (``preimpact check``).

Every section the file holds is validated by the reader of the command that uses it: the
plan sections (``initial``, ``target``, ``contact``, ``guidelines``, ``impact_mode``,
``limits``, ``base``, ``horizon``, ``objective``, ``solver``, ``robust`` and the plan's ``impact``), an
analysis (``state`` and ``impact`` with ``analysis``, or ``impact`` in a file without plan
or simulation sections), a simulation (``state``, ``impact``, ``simulation``), ``controllers``
and ``figure``. The first bad value raises
the usual ConfigError (one line, exit 2 from the CLI).
"""

from __future__ import annotations

import time
from pathlib import Path

from dynamics.errors import ConfigError

from .config import ProblemFile
from .vocabulary import Status, header

#: Sections read only by ``preimpact plan``.
PLAN_SECTIONS = ("initial", "target", "contact", "guidelines", "impact_mode", "limits", "horizon", "objective",
                 "solver", "base", "robust")


class CheckResult(dict):
    """What ``preimpact check`` validated: a dict with attribute access, as scipy's OptimizeResult
    (not a subclass of it: ``check`` imports no SciPy, to start fast).

    Attributes
    ----------
    status : Status
        ``success`` (a bad file raises instead).
    message : str
    timings : dict
        ``check_s``, s.
    problem : ProblemFile
    checked : dict
        Check name (``robot``, ``plan``, ``analysis``, ``simulation``, ``controllers``, ``figure``)
        -> the sections it read.
    figure_id : str or None
        The ``figure.id`` of a figure file.
    """

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    def to_dict(self) -> dict:
        """The JSON of ``preimpact check --json`` (README "Outputs / check")."""
        robot = self.problem.robot
        return {**header("check"), "status": Status(self.status).value, "message": self.message,
                "timings": dict(self.timings), "file": str(self.problem.path), "robot": robot.name,
                "robot_kind": robot.kind, "checked": {k: list(v) for k, v in self.checked.items()},
                "figure_id": self.figure_id}


def check(problem: ProblemFile | str | Path) -> CheckResult:
    """Validate every section of a problem (or robot) file; raises ConfigError on the first bad value."""
    t0 = time.perf_counter()
    pf = problem if isinstance(problem, ProblemFile) else ProblemFile(problem, spatial_ok=True)
    held = list(pf.sections())
    figure = None
    checked: dict[str, tuple[str, ...]] = {"robot": ("robot",)}
    plan = any(s in PLAN_SECTIONS for s in held)
    simulation = "simulation" in held
    # state: and impact: belong to the analysis unless a plan or a simulation reads them
    analysis = "analysis" in held or ("impact" in held and not plan and not simulation)
    if pf.robot.kind == "spatial":
        # The plan, simulation and figure readers are planar; refuse them rather than leave them unchecked.
        other = [s for s in held if s not in ("state", "impact", "analysis") or not analysis]
        if other:
            raise ConfigError(str(pf.path), other[0], "only robot, state, impact and analysis sections for a "
                              "spatial robot", raw=f"expected only robot, state, impact and analysis sections for a "
                                                  f"spatial robot (the commands reading {other[0]} are planar so "
                                                  f"far), got section {other[0]}")
    if plan:
        from .problem import problem_from_file  # noqa: PLC0415

        problem_from_file(pf.path)
        checked["plan"] = tuple(s for s in held if s in PLAN_SECTIONS or s in ("impact", "state"))
    if analysis:
        if pf.robot.kind == "spatial":
            from .spatial_analysis import spatial_impact_input as read  # noqa: PLC0415
        else:
            from .analysis import impact_input as read  # noqa: PLC0415
        read(pf)
        checked["analysis"] = tuple(s for s in ("state", "impact", "analysis") if s in held)
    if simulation:
        from .scenario import scenario_from_problem  # noqa: PLC0415

        scenario_from_problem(pf)  # state:, impact: and simulation:
        checked["simulation"] = tuple(k for k in ("state", "impact", "simulation") if k in held)
    if "controllers" in held:
        from .controllers import controllers_from_node  # noqa: PLC0415

        controllers_from_node(pf.section("controllers"))
        checked["controllers"] = ("controllers",)
    if "figure" in held:
        from .paper import validate_figure  # noqa: PLC0415

        figure = validate_figure(pf)
        checked["figure"] = tuple(s for s in ("state", "figure") if s in held)
    return CheckResult(status=Status.SUCCESS, message="every section is valid",
                       timings={"check_s": time.perf_counter() - t0}, problem=pf, checked=checked,
                       figure_id=figure)
