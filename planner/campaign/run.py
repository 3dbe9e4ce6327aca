"""``planner.campaign.campaign``: a whole campaign, from the file to the summary (README, "Campaigns")."""

from __future__ import annotations

import contextlib
import csv
import io
import time
from pathlib import Path

from scipy.optimize import OptimizeResult

from dynamics.errors import ConfigError
from planner.uncertainty import parse as parse_uncertainty

from . import engine
from .base import load_base
from .cases import nominal_vector
from .spec import MAX_SIMULATED_S, MAX_WORKERS, parse_file, problem_hash
from .summary import csv_rows, summarize, table

CLI = "<command line>"


class CampaignResult(OptimizeResult):
    """A finished campaign: ``summary`` (statistics, exceedance, sensitivity), ``out`` (directory),
    ``files``, ``timings`` (``<stage>_s``), ``throughput`` and the settings it ran with;
    :meth:`to_dict` is the JSON of ``summary.json``."""

    def to_dict(self) -> dict:
        from planner.result import jsonable  # noqa: PLC0415

        keys = ("file", "base", "problem_hash", "seed", "cases", "batch", "batches", "batches_resumed",
                "time_domain", "uncertain", "workers", "scheduler", "timings", "throughput", "summary", "files")
        from planner.vocabulary import header  # noqa: PLC0415

        d = header("campaign")
        d.update({k: self.get(k) for k in keys})
        return jsonable(d)

    def table(self) -> str:
        head = [f"preimpact campaign: {self.file} ({self.base['description']})",
                f"{self.cases} impulse cases in {self.batches} batches"
                + (f", {self.time_domain['cases']} time-domain cases under {', '.join(self.time_domain['controllers'])}"
                   if self.time_domain else "")
                + f"; seed {self.seed}, hash {self.problem_hash}"
                + (f"; {self.batches_resumed} batches resumed from {self.out}" if self.batches_resumed else ""),
                f"throughput: {self.throughput['impulse_cases_per_core_s']:.4g} impulse cases/s per core"
                + (f", {self.throughput['time_domain_cases_per_core_s']:.3g} time-domain cases/s per core"
                   if self.throughput.get("time_domain_cases_per_core_s") else "")
                + f"; wall {self.timings['total_s']:.2f} s on {self.workers} worker(s)"]
        return "\n".join(head + [table(self.summary)])


def _check_time_domain(spec, nominal) -> None:
    td = spec.time_domain
    if td is None or td.cases == 0:
        return
    key = f"{spec.source}"
    if nominal.spatial:
        raise ConfigError(key, "campaign.time_domain", "no time_domain for a spatial robot (the time-domain simulator "
                          "is planar)", td.cases)
    if nominal.duration_s is None:
        raise ConfigError(key, "campaign.time_domain", "a base problem with an impact duration (impact.duration) for "
                          "the time-domain pulse", None)
    per = nominal.start_s + 1.5 * nominal.duration_s + td.post_s
    total = td.cases * len(td.controllers) * per
    if total > MAX_SIMULATED_S:
        raise ConfigError(key, "campaign.time_domain.cases", "time-domain work within "
                          f"{MAX_SIMULATED_S:g} simulated seconds", raw=f"expected time-domain work within "
                          f"{MAX_SIMULATED_S:g} simulated seconds, got {td.cases} cases x {len(td.controllers)} "
                          f"controllers x {per:.3g} s = {total:.3g} s; fewer cases or a shorter post_s")


def _nominal_curve(nominal, cols: dict, compile: bool):
    """Omega~ (largest over the joints) along the contact range of the cases, every other input nominal."""
    import numpy as np  # noqa: PLC0415

    s = np.asarray(cols["contact_s_m"], float)
    s0 = float(nominal.point_m[0]) if not nominal.spatial else None
    if s0 is None or s.size == 0 or np.ptp(s) == 0:
        return None
    grid = np.linspace(s.min(), s.max(), 101)
    u = parse_uncertainty({"contact_along_m": {"dist": "grid", "values": [float(x) for x in grid - s0]}},
                          nominal.robot)
    res = engine.evaluator(nominal, 101, compile).evaluate(u.sample(101, 0))
    return grid, res.omega_tilde.max(axis=1)


def campaign(path: str | Path, *, workers: int = 1, scheduler: str | None = None, resume: bool = False,
             out: str | Path | None = None, plot: str | Path | None = None, progress: bool = True, client=None,
             compile: bool = True, fault: dict | None = None) -> CampaignResult:
    """Run the campaign file ``path``; returns a :class:`CampaignResult`.

    Parameters
    ----------
    workers : int
        Processes of the embedded Dask ``LocalCluster`` (one thread each).
    scheduler : str, optional
        Address of an existing Dask scheduler (instead of the embedded cluster).
    resume : bool
        Skip the batches already in ``out`` (their hash, seed and version must match).
    out : path, optional
        Directory of the Parquet batches and the summary (default ``./<file stem>-campaign``).
    plot : path, optional
        Directory of the plots (none without it).
    client : distributed.Client, optional
        Use this client (tests share one cluster).
    """
    t_all = time.perf_counter()
    timings = {}
    if not (isinstance(workers, int) and not isinstance(workers, bool) and 1 <= workers <= MAX_WORKERS):
        raise ConfigError(CLI, "--workers", f"an integer in [1, {MAX_WORKERS}]", workers)
    spec = parse_file(path)
    out_dir = Path(out) if out is not None else Path.cwd() / f"{Path(path).stem}-campaign"
    out_dir.mkdir(parents=True, exist_ok=True)
    with contextlib.ExitStack() as stack:
        # a --scheduler that does not answer fails before any work; the embedded cluster starts once
        # the base problem and the uncertainty have passed their checks
        cl = stack.enter_context(engine.Cluster(workers, scheduler, client)) if scheduler or client else None
        t = time.perf_counter()
        base = load_base(spec.base_path, spec.source)
        timings["base_s"] = time.perf_counter() - t
        nominal = engine.with_overrides(base.nominal, spec)
        unc = parse_uncertainty(spec.uncertain, nominal.robot, source=spec.source, key="campaign.uncertain")
        _check_time_domain(spec, nominal)
        t = time.perf_counter()
        ev = engine.evaluator(nominal, spec.batch, compile)  # compiles (or loads) the kernel once, here
        ev.z_matrix(unc.sample(1, spec.seed))  # inputs that the base problem cannot take raise now
        timings["build_s"] = time.perf_counter() - t
        h = problem_hash(spec, nominal_vector(nominal, ev.m_eff_nominal), nominal.robot.parameter_values(),
                         (nominal.robot.structure_key(), nominal.link, nominal.joints, base.shape))
        tasks = engine.make_tasks(spec, nominal, unc, out_dir, h, base.shape, compile=compile, fault=fault)
        todo = engine.check_existing(tasks, out_dir, resume)
        t = time.perf_counter()
        nworkers = workers
        reports = []
        if todo:
            if cl is None:
                cl = stack.enter_context(engine.Cluster(workers))
            reports = engine.run_tasks(cl, todo, engine.Progress(len(todo), progress))
        if cl is not None:
            nworkers = len(cl.scheduler_info().get("workers", {})) or workers
        timings["run_s"] = time.perf_counter() - t
    t = time.perf_counter()
    cols = engine.read_results(tasks, "impulse")
    td_cols = engine.read_results(tasks, "time_domain") if spec.td_batches else {}
    if len(cols.get("case", [])) != spec.cases:
        raise ConfigError(str(out_dir), "--out", f"{spec.cases} cases in the batch files",
                          len(cols.get("case", [])))
    summary = summarize(nominal, unc, cols, td_cols or None)
    timings["summary_s"] = time.perf_counter() - t

    def rate(kind):
        # per core: cases over the tasks' own seconds, leaving out each worker's first (cold) task
        # when warm ones exist (imports, kernel load, closed-loop builds)
        rs = [r for r in reports if r["kind"] == kind]
        rs = [r for r in rs if r.get("warm")] or rs
        n, s = sum(r["count"] for r in rs), sum(r["seconds"] for r in rs)
        return n / s if s > 0 else None

    files = []
    timings["total_s"] = time.perf_counter() - t_all
    td = spec.time_domain
    res = CampaignResult(
        file=str(path), base={"kind": base.kind, "file": str(spec.base_path), "description": base.description},
        problem_hash=h, seed=spec.seed, cases=spec.cases, batch=spec.batch, batches=spec.batches,
        batches_resumed=len(tasks) - len(todo),
        time_domain=None if td is None else {"cases": td.cases, "controllers": list(td.controllers),
                                             "batch": td.batch, "post_s": td.post_s, "robot": td.robot},
        uncertain=list(unc.columns), workers=nworkers, scheduler=scheduler, timings=timings,
        throughput={"impulse_cases_per_core_s": rate("impulse"), "time_domain_cases_per_core_s": rate("time_domain"),
                    "cold_tasks": sum(1 for r in reports if not r.get("warm")),
                    "impulse_cases_per_s_wall": (sum(r["count"] for r in reports if r["kind"] == "impulse")
                                                 / timings["run_s"]) if reports and timings["run_s"] > 0 else None},
        summary=summary, files=files, out=str(out_dir), success=True, status=0,
        message=f"{spec.cases} cases", nominal=nominal, uncertainty=unc)
    if plot is not None:
        from .plots import write_plots  # noqa: PLC0415 - matplotlib only for plots

        files += [str(f) for f in write_plots(nominal.robot, cols, summary, nominal.bounds, Path(plot),
                                              curve=_nominal_curve(nominal, cols, compile))]
    from planner.outputs import atomic_write_text  # noqa: PLC0415
    from planner.result import dumps  # noqa: PLC0415

    files += [str(out_dir / "summary.json"), str(out_dir / "summary.csv")]
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(
        [[("" if v is None else repr(v) if isinstance(v, float) else v) for v in row] for row in csv_rows(summary)])
    atomic_write_text(out_dir / "summary.csv", buf.getvalue())
    atomic_write_text(out_dir / "summary.json", dumps(res.to_dict()) + "\n")
    return res
