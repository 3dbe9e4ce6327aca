"""``preimpact analyze FILE``: the exact multibody response to one impulsive impact.

Prints a table (per joint: reaction impulse, Omega~ exact and, planar, by eq. (7), torque
impulse; the base's velocity jump), or with ``--json`` the result's :meth:`to_dict` (keys in
README "Outputs / analyze"). ``--plot DIR`` writes the planar Fig. 4-6 and heat-map plots or
the spatial pose and ratio-map plots. The work is :func:`planner.analysis.analyze`.
"""

from __future__ import annotations

from pathlib import Path

from dynamics.errors import ConfigError

from .analysis import CLI, OPTIONS, analyze


def add_arguments(p) -> None:
    p.add_argument("file", help="problem YAML file with robot:, state: and impact: sections")
    p.add_argument("--q-deg", metavar="Q1,Q2,..", help="joint angles, deg (overrides state.q_deg)")
    p.add_argument("--link", metavar="K", help="impacted link, 1..n or its name (overrides impact.link)")
    p.add_argument("--point", metavar="L|cop|tip|best|X,Y[,Z]",
                   help="impact point (overrides impact.point): m along the link axis from its joint, cop, tip, "
                        "best (spatial), or X,Y[,Z] in the link frame (m)")
    p.add_argument("--at", metavar="POINT", help="renamed: use --point")
    p.add_argument("--angle-deg", metavar="PHI",
                   help="planar impact angle from the link's joint-to-CM line, deg, counter-clockwise (90: normal)")
    p.add_argument("--direction", metavar="DX,DY[,DZ]|s",
                   help="impulse direction (instead of --angle-deg; spatial: s = the link's CoP direction)")
    p.add_argument("--impulse", metavar="P", dest="impulse_Ns",
                   help="impulse magnitude, N s (overrides impact.impulse_Ns or force_N)")
    p.add_argument("--joints", metavar="free|locked|ic2|ls|M1,M2,..",
                   help="joint modes: free, locked, ic2, ls (spatial), or one of free/locked/a torque impulse "
                        "(N m s) per joint")
    p.add_argument("--omega-bound", metavar="W", help="Omega~ bound of the planar plots (default 0.4)")
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of the table")
    p.add_argument("--plot", metavar="DIR", help="write the analysis plots (PNG) into DIR")


def run(args) -> int:
    if args.at is not None:
        raise ConfigError(CLI, "--at", "--point (the option was renamed with the impact.point key)", args.at)
    # each option's dest is the YAML key it overrides
    result = analyze(args.file, {name: getattr(args, name) for name in OPTIONS})
    if args.plot:
        if result.robot.kind == "spatial":
            from .spatial_plots import write_spatial_plots as write  # noqa: PLC0415  (matplotlib only when asked)
        else:
            from .analysis_plots import write_plots as write  # noqa: PLC0415
        result.files = tuple(str(f) for f in write(result, Path(args.plot)))
    if args.json:
        from .result import dumps  # noqa: PLC0415

        print(dumps(result.to_dict()))
    else:
        print(result.table())
        for f in result.files:
            print(f"  wrote {f}")
    return result.status.exit_code
