"""Running a campaign's batches on Dask and keeping them as Parquet files.

Each batch is one Dask task: it draws its cases (``Uncertainty.sample(count, seed, start=...)``:
the same rows whatever worker draws them), evaluates them (the fast path, or the time-domain
simulator) and writes ``batch-NNNNN.parquet`` (impulse cases) or ``td-NNNNN.parquet``
(time-domain cases) into the output directory under a temporary name moved into place, so a
killed campaign never leaves a half-written batch. Every file carries the problem hash, the
preimpact version, the seed and its batch in its columns and in its schema metadata;
``--resume`` skips the batches whose file is there and matches, and refuses a file that does
not (a different problem, seed or version is an error, never a silent mix).

A worker that dies mid-task loses only that task: the scheduler hands it to another worker
(``retries``), and the finished batches are already on disk. Workers load the case kernel from
``$PREIMPACT_CACHE`` (the driver compiles it before submitting anything).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dynamics.errors import ConfigError, SolverError
from planner.uncertainty import Samples, Uncertainty, joint_names
from planner.vocabulary import version

from .cases import CaseEvaluator, NominalImpact, case_inputs

#: Retries of a task whose worker died or that raised (besides the scheduler's own reassignment).
RETRIES = 3
#: Longest wait for a ``--scheduler`` address to answer, s.
CONNECT_TIMEOUT_S = 5.0
META_KEY = b"preimpact.campaign"




@dataclass(frozen=True)
class Task:
    """One batch: ``kind`` ``impulse`` or ``time_domain``, cases ``start .. start + count - 1``."""

    kind: str
    index: int
    start: int
    count: int
    nominal: NominalImpact
    uncertainty: Uncertainty
    out_dir: str
    problem_hash: str
    seed: int
    version: str
    batch: int
    """Width of the mapped kernel call (the campaign's batch size)."""
    shape: str = "half_sine"
    controllers: tuple[str, ...] = ()
    post_s: float = 0.05
    td_robot: str = "case"
    compile: bool = True
    fault: dict | None = field(default=None, compare=False, hash=False)
    """Tests only: ``{"kill_batch": k, "marker": path}`` kills the worker running batch k once."""

    @property
    def path(self) -> Path:
        prefix = "batch" if self.kind == "impulse" else "td"
        return Path(self.out_dir) / f"{prefix}-{self.index:05d}.parquet"

    def metadata(self) -> dict:
        return {"problem_hash": self.problem_hash, "preimpact_version": self.version, "seed": self.seed,
                "kind": self.kind, "batch": self.index, "start": self.start, "count": self.count}


def evaluator(nominal: NominalImpact, batch: int, compile: bool = True) -> CaseEvaluator:
    """The process's evaluator of ``nominal`` (built once per process, the kernel loaded from the cache)."""
    from dynamics.store import STORE  # noqa: PLC0415

    return STORE.get("campaign_evaluator", (nominal, batch, compile),
                     lambda: CaseEvaluator(nominal, batch=batch, compile=compile))


def _header_columns(task: Task, samples: Samples) -> dict:
    n = samples.n
    return {"problem_hash": np.full(n, task.problem_hash, dtype=object),
            "preimpact_version": np.full(n, task.version, dtype=object),
            "seed": np.full(n, task.seed, dtype=np.int64), "batch": np.full(n, task.index, dtype=np.int64),
            "case": np.asarray(samples.index, dtype=np.int64)}


def _write(task: Task, columns: dict) -> None:
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    table = pa.table({k: (pa.array(list(v), pa.string()) if np.asarray(v).dtype == object else pa.array(v))
                      for k, v in columns.items()})
    table = table.replace_schema_metadata({META_KEY: json.dumps(task.metadata()).encode()})
    path = task.path
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def _fault(task: Task) -> None:
    f = task.fault
    if f and f.get("kill_batch") == task.index and task.kind == "impulse":
        marker = Path(f["marker"])
        if not marker.exists():
            marker.write_text(str(os.getpid()))
            os._exit(17)  # the worker process dies mid-task (its nanny starts a new one)


def run_task(task: Task) -> dict:
    """Evaluate and write one batch; returns ``{kind, index, count, seconds, path}``."""
    from dynamics.store import STORE  # noqa: PLC0415

    t0 = time.perf_counter()
    # a worker's first task of a campaign imports, loads the kernel (and builds closed loops): "cold"
    warm = STORE.has("campaign_evaluator", (task.nominal, task.batch, task.compile)) and (
        task.kind == "impulse" or STORE.has("campaign_td_warm", (task.nominal, task.controllers)))
    samples = task.uncertainty.sample(task.count, task.seed, start=task.start)
    _fault(task)
    if task.kind == "impulse":
        res = evaluator(task.nominal, task.batch, task.compile).evaluate(samples)
        cols = _header_columns(task, samples)
        cols.update(samples.as_dict())
        cols.update(res.columns())
    else:
        cols = _header_columns(task, samples)
        cols.update(samples.as_dict())
        cols.update(time_domain_columns(task, samples))
    _write(task, cols)
    if task.kind == "time_domain":
        STORE.get("campaign_td_warm", (task.nominal, task.controllers), lambda: True)
    return {"kind": task.kind, "index": task.index, "count": task.count, "seconds": time.perf_counter() - t0,
            "path": str(task.path), "pid": os.getpid(), "warm": bool(warm)}


# ---------------------------------------------------------------------- time domain
def _safe(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in str(name)).strip("_").lower()


def time_domain_scenario(nominal: NominalImpact, samples: Samples, i: int, impulse_Ns: float, *, shape: str,
                         post_s: float):
    """The :class:`planner.simulation.Scenario` of case i: the pulse of the case's impulse, point,
    direction and duration, starting at the nominal start plus the case's timing error, from the
    nominal pre-impact state with the case's joint-angle deviations."""
    from planner.scenario import ForcePulse, Scenario  # noqa: PLC0415

    from .cases import z_names  # noqa: PLC0415

    zn = z_names(nominal.robot)
    z = np.array([samples.get(c)[i] for c in zn])
    z[zn.index("start_s")] = 0.0  # the time domain shifts the pulse instead of the configuration
    inp = case_inputs(nominal, z, samples.theta()[i])
    d = float(nominal.duration_s) * (1.0 + float(samples.get("duration_rel")[i]))
    mag = impulse_Ns / d if shape == "rect" else impulse_Ns * math.pi / (2 * d)
    t0 = max(0.0, float(nominal.start_s) + float(samples.get("start_s")[i]))
    pulse = ForcePulse(link=nominal.link, s=float(inp["p"][0]), offset=float(inp["p"][1]), magnitude=mag, duration=d,
                       t0=t0, direction=tuple(float(x) for x in inp["u"]), shape=shape, frame="space")
    return Scenario(q0=tuple(float(x) for x in inp["q"]), v0=tuple(float(x) for x in nominal.v),
                    t_end=t0 + d + post_s, impact=pulse, dt_out=min(1e-3, d / 20), saturate=True,
                    source=nominal.source)


def time_domain_columns(task: Task, samples: Samples) -> dict:
    """Peak reaction per joint during the impact (N) and Omega~ of the simulated pulse, per controller."""
    from planner.simulation import run_scenario  # noqa: PLC0415

    nom = task.nominal
    robot = nom.robot
    joints = joint_names(robot)
    # the impulse of each case as the fast path gives it (momentum-exchange scaling included)
    fast = evaluator(nom, task.batch, task.compile).evaluate(samples)
    robot_uncertain = task.td_robot == "case" and any(i.parameter is not None for i in task.uncertainty.inputs)
    thetas = samples.theta()
    out: dict[str, np.ndarray] = {}
    for c in task.controllers:
        for j in joints:
            out[f"peak_reaction_{_safe(c)}_{j}_N"] = np.full(samples.n, math.nan)
            out[f"omega_tilde_{_safe(c)}_{j}"] = np.full(samples.n, math.nan)
        out[f"success_{_safe(c)}"] = np.zeros(samples.n, dtype=bool)
    for i in range(samples.n):
        rc = robot.with_parameters(tuple(float(x) for x in thetas[i])) if robot_uncertain else robot
        sc = time_domain_scenario(nom, samples, i, float(fast.impulse_Ns[i]), shape=task.shape, post_s=task.post_s)
        for c in task.controllers:
            try:
                r = run_scenario(rc, sc, c)
            except SolverError:  # an integrator failure costs this case its row values, not the campaign
                continue
            m = r.metrics
            peak, om = m.peak("impact"), m.omega_tilde
            for k, j in enumerate(joints):
                out[f"peak_reaction_{_safe(c)}_{j}_N"][i] = float(peak[k])
                out[f"omega_tilde_{_safe(c)}_{j}"][i] = float(om[k])
            out[f"success_{_safe(c)}"][i] = bool(r.success)
    return out


# ---------------------------------------------------------------------- files
def read_metadata(path: Path) -> dict | None:
    """The campaign metadata of a batch file (None when it is not one)."""
    import pyarrow.parquet as pq  # noqa: PLC0415

    try:
        meta = pq.read_schema(path).metadata or {}
        return json.loads(meta[META_KEY])
    except Exception:  # noqa: BLE001 - unreadable, truncated or foreign file
        return None


def check_existing(tasks: list[Task], out_dir: Path, resume: bool) -> list[Task]:
    """The tasks still to run; raises on files of another campaign or when not resuming."""
    existing = sorted(out_dir.glob("batch-*.parquet")) + sorted(out_dir.glob("td-*.parquet"))
    if existing and not resume:
        raise ConfigError("<command line>", "--out", "an output directory without batch files (or --resume)",
                          raw=f"expected an output directory without batch files, or --resume to continue the "
                              f"campaign there, got {str(out_dir)!r} holding {len(existing)} batch files")
    todo = []
    want = {t.path.name: t for t in tasks}
    for p in existing:
        if p.name not in want:
            meta = read_metadata(p)
            if meta is None or meta.get("problem_hash") != tasks[0].problem_hash:
                raise _mismatch(p, meta, tasks[0])
    for t in tasks:
        if t.path.exists():
            meta = read_metadata(t.path)
            expect = t.metadata()
            if meta != expect:
                raise _mismatch(t.path, meta, t)
            continue
        todo.append(t)
    return todo


def _mismatch(path: Path, meta: dict | None, t: Task) -> ConfigError:
    got = ("not a campaign batch file" if meta is None else
           f"hash {meta.get('problem_hash')}, seed {meta.get('seed')}, version {meta.get('preimpact_version')}, "
           f"cases {meta.get('start')}+{meta.get('count')}")
    return ConfigError(str(path), "--resume", "a batch file of this campaign",
                       raw=f"expected a batch file of this campaign (hash {t.problem_hash}, seed {t.seed}, version "
                           f"{t.version}, cases {t.start}+{t.count}), got {got}; use another --out or remove it")


def read_results(tasks: list[Task], kind: str = "impulse") -> dict[str, np.ndarray]:
    """Every row of the ``kind`` files of ``tasks`` (not of other files in the directory: a campaign
    resumed with fewer cases ignores the batches beyond them), as columns sorted by case index."""
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    files = [t.path for t in tasks if t.kind == kind]
    if not files:
        return {}
    table = pa.concat_tables([pq.read_table(f) for f in files])
    order = np.argsort(np.asarray(table.column("case")), kind="stable")
    return {name: np.asarray(table.column(name).to_numpy(zero_copy_only=False))[order] for name in table.column_names}


# ---------------------------------------------------------------------- cluster
class Cluster:
    """A Dask client: the embedded ``LocalCluster`` (``workers`` processes, one thread each) or an
    existing scheduler at ``address``; a context manager that closes what it opened."""

    def __init__(self, workers: int = 1, address: str | None = None, client=None):
        self.workers, self.address, self.client, self._own = workers, address, client, client is None
        self._cluster = None

    def __enter__(self):
        if self.client is not None:
            return self.client
        import logging  # noqa: PLC0415
        import warnings  # noqa: PLC0415

        from distributed import Client, LocalCluster  # noqa: PLC0415

        if self.address:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self.client = Client(self.address, timeout=f"{CONNECT_TIMEOUT_S}s")
            except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError (a bad address)
                why = " ".join(str(exc).split())[:120] or type(exc).__name__
                raise ConfigError("<command line>", "--scheduler", "the address of a running Dask scheduler",
                                  raw=f"expected the address of a running Dask scheduler, got {self.address!r} "
                                      f"(no answer within {CONNECT_TIMEOUT_S:g} s: {why})") from None
            return self.client
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                         dashboard_address=None, silence_logs=logging.CRITICAL)
            self.client = Client(self._cluster)
        return self.client

    def __exit__(self, *exc):
        if self._own and self.client is not None:
            try:
                self.client.close()
            finally:
                if self._cluster is not None:
                    self._cluster.close()
        return False


class Progress:
    """A bar on stderr when it is a terminal, else one line per finished batch."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.done, self.t0 = total, 0, time.perf_counter()
        self.stream = stream or sys.stderr
        self.enabled = enabled
        try:
            self.tty = self.stream.isatty()
        except (AttributeError, ValueError):
            self.tty = False

    def update(self, info: dict) -> None:
        self.done += 1
        if not self.enabled:
            return
        dt = time.perf_counter() - self.t0
        if self.tty:
            w = 30
            k = int(w * self.done / max(1, self.total))
            self.stream.write(f"\rpreimpact: campaign [{'#' * k}{'.' * (w - k)}] {self.done}/{self.total} batches "
                              f"{dt:.1f} s")
            if self.done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(f"preimpact: campaign: {info['kind']} batch {info['index']} done ({info['count']} "
                              f"cases, {info['seconds']:.2f} s), {self.done}/{self.total}\n")
        self.stream.flush()


def run_tasks(client, tasks: list[Task], progress: Progress) -> list[dict]:
    """Submit ``tasks`` (retried when a worker dies) and wait; the workers' reports."""
    from distributed import as_completed  # noqa: PLC0415

    futures = [client.submit(run_task, t, retries=RETRIES, pure=False,
                             key=f"preimpact-{t.problem_hash}-{t.kind}-{t.index}-{time.monotonic_ns()}") for t in tasks]
    reports = []
    try:
        for fut in as_completed(futures):
            if fut.status == "error":
                exc = fut.exception()
                if isinstance(exc, (ConfigError, SolverError)):
                    raise exc
                raise SolverError(f"a campaign batch failed: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}")
            info = fut.result()
            reports.append(info)
            progress.update(info)
    finally:
        for f in futures:
            if not f.done():
                f.cancel()
    return reports


def make_tasks(spec, nominal: NominalImpact, uncertainty: Uncertainty, out_dir: Path, problem_hash: str,
               shape: str, *, compile: bool = True, fault: dict | None = None) -> list[Task]:
    common = dict(nominal=nominal, uncertainty=uncertainty, out_dir=str(out_dir), problem_hash=problem_hash,
                  seed=spec.seed, version=version(), batch=spec.batch, shape=shape, compile=compile, fault=fault)
    tasks = [Task("impulse", b, b * spec.batch, min(spec.batch, spec.cases - b * spec.batch), **common)
             for b in range(spec.batches)]
    td = spec.time_domain
    if td is not None and td.cases:
        tdc = dict(common, controllers=td.controllers, post_s=td.post_s, td_robot=td.robot)
        tasks += [Task("time_domain", b, b * td.batch, min(td.batch, td.cases - b * td.batch), **tdc)
                  for b in range(spec.td_batches)]
    return tasks


def with_overrides(nominal: NominalImpact, spec) -> NominalImpact:
    """The campaign's target and approach speed applied to the base's nominal impact."""
    ch = {}
    if spec.target is not None:
        ch["target"] = spec.target
    if spec.approach_speed_m_s is not None:
        ch["approach_speed_m_s"] = spec.approach_speed_m_s
    return replace(nominal, **ch) if ch else nominal
