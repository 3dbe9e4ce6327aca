"""``preimpact campaign FILE``: many perturbed cases of one impact, on Dask (README, "Campaigns").

Parses the options, runs :func:`planner.campaign.campaign` and prints its table (or ``--json``).
"""

from __future__ import annotations


def add_arguments(p) -> None:
    p.add_argument("file", help="campaign YAML file with a campaign: section")
    p.add_argument("--workers", metavar="N", type=str, default="1",
                   help="processes of the embedded Dask cluster, one thread each (default 1)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="use the Dask scheduler at ADDRESS instead (tcp://host:port)")
    p.add_argument("--resume", action="store_true", help="skip the batches already written in --out")
    p.add_argument("--out", metavar="DIR", help="directory of the Parquet batches and the summary "
                                                "(default ./<file stem>-campaign)")
    p.add_argument("--plot", metavar="DIR", help="write the plots (PNG) into DIR")
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of the table")


def run(args) -> int:
    from dynamics.errors import ConfigError  # noqa: PLC0415

    from .campaign import campaign  # noqa: PLC0415

    text = args.workers.strip()
    if not text.isdigit():
        raise ConfigError("<command line>", "--workers", "a positive integer", args.workers)
    if args.scheduler is not None and text != "1":
        raise ConfigError("<command line>", "--workers", "no --workers with --scheduler (the cluster has its own)",
                          args.workers)
    res = campaign(args.file, workers=int(text), scheduler=args.scheduler, resume=args.resume, out=args.out,
                   plot=args.plot)
    if args.json:
        from .result import dumps  # noqa: PLC0415

        print(dumps(res.to_dict()))
    else:
        print(res.table())
        for f in res.files:
            print(f"  wrote {f}")
    return 0
