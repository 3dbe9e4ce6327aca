"""``preimpact reproduce --out DIR [--only fig10a,fig11]``: regenerate the paper's Table 1 and figures.

Every ``*.yaml`` file in the problems directory (``problems/paper/`` of the
source tree unless ``--problems`` says otherwise) names one figure in its
``figure.id``; its generator in :mod:`planner.paper` writes a PNG and the CSV
files behind it into ``--out``. A summary table of the files and the key
numbers of each figure is printed at the end.
"""

from __future__ import annotations

import time
from pathlib import Path

from dynamics.errors import ConfigError, excerpt

from .config import ProblemFile

#: Where the figure files live: ./problems/paper when run from a checkout (the
#: usual case, and the only one after a non-editable install), else beside the source.
_SOURCE_PROBLEMS = Path(__file__).resolve().parents[1] / "problems" / "paper"


def default_problems() -> Path:
    here = Path("problems") / "paper"
    return here if here.is_dir() else _SOURCE_PROBLEMS


DEFAULT_PROBLEMS = _SOURCE_PROBLEMS


def add_arguments(p) -> None:
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument("--only", default=None,
                   help="comma-separated figure ids to make (table1, fig4, fig5, fig6, fig10a, fig10b, fig10c, "
                        "fig11, fig12); default all")
    p.add_argument("--problems", default=None, help="directory of figure problem files (default problems/paper/ of the current directory, else of the source tree)")
    p.add_argument("--values", default=None, metavar="FILE",
                   help="also write every key number (SI) to FILE as CSV: figure, key, value")


def _problem_files(directory: Path) -> dict[str, ProblemFile]:
    from .paper import figure_id

    if not directory.is_dir():
        raise ConfigError("<command line>", "--problems", "a directory of figure problem files",
                          raw=f"expected a directory of figure problem files, got {excerpt(str(directory))} "
                              "(no such directory)")
    found: dict[str, ProblemFile] = {}
    for path in sorted(directory.glob("*.yaml")):
        pf = ProblemFile(path)
        fid = figure_id(pf)
        if fid in found:
            raise ConfigError(str(path), "figure.id", f"an id not used by another file ({found[fid].path.name})", fid)
        found[fid] = pf
    return found


def run(args) -> int:
    from dynamics.codegen import progress

    from .paper import FIGURE_IDS, generate

    directory = Path(args.problems) if args.problems else default_problems()
    wanted = list(FIGURE_IDS)
    if args.only is not None:
        wanted = [w.strip() for w in args.only.split(",") if w.strip()]
        bad = [w for w in wanted if w not in FIGURE_IDS]
        if bad or not wanted:
            raise ConfigError("<command line>", "--only", "comma-separated ids from " + ", ".join(FIGURE_IDS),
                              args.only)
    files = _problem_files(directory)
    missing = [w for w in wanted if w not in files]
    if missing:
        raise ConfigError(str(directory), "--only", "figures that have a problem file here", ", ".join(missing))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError("<command line>", "--out", "a writable directory",
                          raw=f"cannot create {out} ({exc.strerror})") from None
    rows = []
    for i, fid in enumerate(wanted):
        if len(wanted) > 1:
            progress(f"reproduce: {fid} ({i + 1} of {len(wanted)})")
        t0 = time.perf_counter()
        art = generate(files[fid], out)
        rows.append((art, time.perf_counter() - t0))
    if args.values:
        from .paper import write_values

        write_values(Path(args.values), [a for a, _ in rows])
    print(f"preimpact reproduce: wrote {sum(len(a.files) for a, _ in rows)} files to {out}")
    print(f"{'figure':<8} {'time s':>7}  key figures")
    for art, dt in rows:
        keys = list(art.key.items()) or [("(none)", "")]
        for i, (k, v) in enumerate(keys):
            lead = f"{art.name:<8} {dt:>7.2f}" if i == 0 else " " * 16
            print(f"{lead}  {k}: {v}")
        print(" " * 18 + "files: " + ", ".join(p.name for p in art.files))
    return 0
