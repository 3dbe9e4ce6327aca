"""``preimpact check FILE``: validate a robot or problem file and print the robot's summary.

Every section the file holds is validated by the reader of the command that uses it, without
doing that command's work: the plan sections (``initial``, ``target``, ``contact``, ``guidelines``,
``impact_mode``, ``limits``, ``base``, ``horizon``, ``objective``, ``solver``, ``robust`` and the plan's
``impact``), an analysis (``impact`` with ``analysis``, or ``impact`` alone in a file without plan
sections), ``simulation``, ``controllers`` and ``figure``. The first bad value stops the check
with the usual one-line error (exit 2).
"""

from __future__ import annotations

from dynamics.errors import ConfigError

from .config import ProblemFile

#: Sections read only by ``preimpact plan``.
PLAN_SECTIONS = ("initial", "target", "contact", "guidelines", "impact_mode", "limits", "horizon", "objective",
                 "solver", "base", "robust")


def add_arguments(p) -> None:
    p.add_argument("file", help="robot or problem YAML file")


def check(pf: ProblemFile) -> list[str]:
    """Validate every section of ``pf``; the names of the checks that ran (in this order)."""
    held = set(pf.sections())
    done = ["robot"]
    plan = bool(held & set(PLAN_SECTIONS))
    if plan:
        from .problem import problem_from_file  # noqa: PLC0415

        problem_from_file(pf.path)
        done.append("plan (" + ", ".join(s for s in pf.sections() if s in PLAN_SECTIONS or s == "impact") + ")")
    simulation = "simulation" in held
    if "analysis" in held or ("impact" in held and not plan and not simulation):
        from .analysis import impact_input  # noqa: PLC0415

        impact_input(pf)
        done.append("analysis (" + ", ".join(s for s in ("impact", "analysis") if s in held) + ")")
    if simulation:
        from .scenario import scenario_from_problem  # noqa: PLC0415

        scenario_from_problem(pf)  # state:, impact: and simulation:
        done.append("simulation")
    if "controllers" in held:
        from .controllers import controllers_from_node  # noqa: PLC0415

        controllers_from_node(pf.section("controllers"))
        done.append("controllers")
    if "figure" in held:
        from .paper import validate_figure  # noqa: PLC0415

        done.append(f"figure ({validate_figure(pf)})")
    return done


def run(args) -> int:
    pf = ProblemFile(args.file, spatial_ok=True)  # a spatial robot prints its own summary
    if pf.robot.kind == "spatial":
        # The other sections' readers are planar; refuse them rather than leave them unchecked.
        other = [s for s in pf.sections() if s != "robot"]
        if other:
            raise ConfigError(str(pf.path), other[0], "only a robot section for a spatial robot",
                              raw=f"expected only a robot section for a spatial robot (the commands reading "
                                  f"{other[0]} are planar so far), got section {other[0]}")
        checked = ["robot"]
    else:
        checked = check(pf)
    print(pf.robot.summary())
    print("checked: " + "; ".join(checked))
    return 0
