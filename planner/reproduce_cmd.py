"""``preimpact reproduce --out DIR [--only fig10a,fig11] [--json]``: regenerate the paper's Table 1 and figures.

The work is :func:`planner.paper.reproduce`: every ``*.yaml`` file in the problems directory
(``problems/paper/`` of the current directory, else of the source tree, unless ``--problems``
says otherwise) names one figure in its ``figure.id``; its generator writes a PNG and the CSV
files behind it into ``--out``. A summary table of the files and the key numbers of each
figure is printed at the end (``--json``: the result's JSON instead).
"""

from __future__ import annotations

from pathlib import Path


def add_arguments(p) -> None:
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument("--only", default=None,
                   help="comma-separated figure ids to make (table1, fig4, fig5, fig6, fig10a, fig10b, fig10c, "
                        "fig11, fig12); default all")
    p.add_argument("--problems", default=None, help="directory of figure problem files (default problems/paper/ "
                                                    "of the current directory, else of the source tree)")
    p.add_argument("--values", default=None, metavar="FILE",
                   help="also write every key number to FILE as CSV: figure, key (with its unit), value")
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of the summary table")


def run(args) -> int:
    from dynamics.codegen import progress  # noqa: PLC0415

    from .paper import reproduce, write_values  # noqa: PLC0415

    only = None if args.only is None else [w.strip() for w in args.only.split(",") if w.strip()]
    result = reproduce(args.out, only, args.problems, progress=progress)
    if args.values:
        write_values(Path(args.values), result.artifacts)
    if args.json:
        from .result import dumps  # noqa: PLC0415

        print(dumps(result.to_dict()))
        return result.status.exit_code
    print(f"preimpact reproduce: wrote {sum(len(a.files) for a in result.artifacts)} files to {result.out}")
    print(f"{'figure':<8} {'time s':>7}  key figures")
    for art in result.artifacts:
        dt = result.timings[f"{art.name}_s"]
        keys = list(art.key.items()) or [("(none)", "")]
        for i, (k, v) in enumerate(keys):
            lead = f"{art.name:<8} {dt:>7.2f}" if i == 0 else " " * 16
            print(f"{lead}  {k}: {v}")
        print(" " * 18 + "files: " + ", ".join(p.name for p in art.files))
    return result.status.exit_code
