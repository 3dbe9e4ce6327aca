"""``preimpact analyze FILE``: the exact multibody response to one impulsive impact.

Prints a table (per joint: reaction impulse in the child link's frame, Omega~
exact and by eq. (7), torque impulse; the base's velocity jump), or with
``--json`` the same data as JSON (keys in readme-analysis.md). ``--plot DIR``
writes the Fig. 4 sensitivity curves, the Fig. 5/6 feasible-impact region and
a heat map of the exact Omega~ at each joint over impact location x angle.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from .analysis import OPTIONS, analyze, impact_input
from .config import ProblemFile


def add_arguments(p) -> None:
    p.add_argument("file", help="problem YAML file with robot: and impact: sections")
    p.add_argument("--q-deg", metavar="Q1,Q2,..", help="joint angles, deg (overrides impact.q_deg)")
    p.add_argument("--link", metavar="K", help="impacted link, 1..n (overrides impact.link)")
    p.add_argument("--at", metavar="L|cop|tip|X,Y",
                   help="impact point: m along the link axis from its joint, cop, tip, or X,Y in the link frame (m)")
    p.add_argument("--angle-deg", metavar="PHI",
                   help="impact angle from the link's joint-to-CM line, deg, counter-clockwise (90: normal)")
    p.add_argument("--direction", metavar="DX,DY", help="impulse direction, inertial (instead of --angle-deg)")
    p.add_argument("--impulse", metavar="P", help="impulse magnitude, N s")
    p.add_argument("--joints", metavar="free|locked|ic2|M1,M2,..",
                   help="joint modes: free, locked, ic2, or one of free/locked/a torque impulse (N m s) per joint")
    p.add_argument("--omega-bound", metavar="W", help="Omega~ bound of the feasible-impact plot (default 0.4)")
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of the table")
    p.add_argument("--plot", metavar="DIR", help="write the analysis plots (PNG) into DIR")


def run(args) -> int:
    pf = ProblemFile(args.file, spatial_ok=True)
    overrides = {name: getattr(args, name) for name in OPTIONS}
    if getattr(pf.robot, "kind", "planar") == "spatial":
        from .spatial_analysis import run_spatial  # noqa: PLC0415

        return run_spatial(pf, overrides, args)
    inp = impact_input(pf, overrides)
    result = analyze(pf.robot, inp)
    if args.plot:
        from .analysis_plots import write_plots  # matplotlib only when plots are asked for

        files = write_plots(result, Path(args.plot))
        result = dataclasses.replace(result, files=tuple(str(f) for f in files))
    if args.json:
        from .result import dumps  # noqa: PLC0415

        print(dumps(result.to_dict()))
    else:
        print(result.table())
        for f in result.files:
            print(f"  wrote {f}")
    return 0
