"""The ``campaign:`` section of a campaign file (README, "Campaigns").

::

    campaign:
      base: table1_plan.yaml          # plan, analysis or simulation problem (relative to this file)
      seed: 2026
      cases: 10000                    # impulse-model cases
      batch: 1000                     # cases per batch (one task, one Parquet file)
      target: {mass_kg: 200, inertia_kgm2: 20, lever_m: 0.1}   # optional: momentum-exchange scaling
      approach_speed_m_s: 0.05        # optional: the closing speed (a plan base gives its own)
      uncertain: {...}                # planner.uncertainty
      time_domain:                    # optional: simulate the first `cases` cases
        cases: 200
        controllers: [free, ic2]
        batch: 10                     # time-domain cases per task
        post_s: 0.05                  # simulated time after the pulse, s

Every input that scales the work is bounded here, before any work starts.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from dynamics.errors import ConfigError
from dynamics.schema import Node, load_yaml

from .cases import MAX_BATCH, Target

#: Most impulse-model cases of one campaign.
MAX_CASES = 5_000_000
#: Most time-domain cases of one campaign (each a simulation per controller).
MAX_TIME_DOMAIN = 20_000
#: Most time-domain cases with ``robot: case`` (each case's robot builds and keeps its closed loops).
MAX_TIME_DOMAIN_CASE_ROBOT = 500
#: Most batches (tasks and Parquet files) of one campaign.
MAX_BATCHES = 100_000
#: Most Dask workers of the embedded cluster.
MAX_WORKERS = 256
#: Estimated time-domain work (simulations x simulated seconds) above which a campaign is refused.
MAX_SIMULATED_S = 2000.0
CONTROLLER_CHOICES = ("free", "locked", "pd", "ctc", "ic2")


@dataclass(frozen=True)
class TimeDomain:
    """The time-domain cases: the first ``cases`` cases simulated under each controller."""

    cases: int
    controllers: tuple[str, ...] = ("free", "ic2")
    batch: int = 10
    """Time-domain cases per task."""
    post_s: float = 0.05
    """Simulated time after the pulse ends, s."""
    robot: str = "case"
    """``case``: each time-domain case simulates its own perturbed robot (the simulator's closed
    loops fold the numbers in, so each case rebuilds them: about 0.3 s per case and controller on
    a quiet core); ``nominal``: they keep the nominal robot's numbers (fast, but the robot-number
    perturbations then act on the impulse cases only)."""


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign file."""

    path: Path
    base_path: Path
    seed: int
    cases: int
    batch: int
    uncertain: Node = field(compare=False, hash=False, repr=False)
    """The raw ``uncertain:`` node (parsed against the base's robot by :func:`planner.uncertainty.parse`)."""
    uncertain_data: str = ""
    """Canonical JSON of the ``uncertain:`` mapping (part of the problem hash)."""
    target: Target | None = None
    approach_speed_m_s: float | None = None
    time_domain: TimeDomain | None = None

    @property
    def source(self) -> str:
        return str(self.path)

    @property
    def batches(self) -> int:
        return -(-self.cases // self.batch)

    @property
    def td_batches(self) -> int:
        td = self.time_domain
        return 0 if td is None or td.cases == 0 else -(-td.cases // td.batch)


def _controllers(node: Node) -> tuple[str, ...]:
    if isinstance(node.value, str):
        names = [node.string(CONTROLLER_CHOICES)]
    else:
        names = [c.string(CONTROLLER_CHOICES) for c in node.items()]
    if not names or len(set(names)) != len(names):
        raise node.error("a non-empty list of distinct controller names (" + ", ".join(CONTROLLER_CHOICES) + ")")
    return tuple(names)


def parse_file(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign file (its base problem is read later, by :func:`base.load_base`)."""
    path = Path(path)
    root = load_yaml(path).mapping()
    c = root.child("campaign").mapping()
    src = str(path)
    bn = c.child("base")
    base_rel = bn.string()
    if not base_rel.strip():
        raise bn.error("the path of a problem file relative to the campaign file")
    base_path = (path.parent / base_rel)
    if not base_path.is_file():
        raise ConfigError(src, bn.key, "the path of a plan, analysis or simulation problem file relative to the "
                          "campaign file", base_rel)
    if base_path.resolve() == path.resolve():
        raise bn.error("another file than the campaign file itself")
    seed = c.child("seed").integer(lo=0, hi=2**63 - 1)
    cases = c.child("cases").integer(lo=1, hi=MAX_CASES)
    batch = c.child("batch", 1000).integer(lo=1, hi=MAX_BATCH)
    if -(-cases // batch) > MAX_BATCHES:
        raise ConfigError(src, c._child_key("batch"), f"a batch size giving at most {MAX_BATCHES} batches "  # noqa: SLF001
                          f"({cases} cases)", batch)
    un = c.optional("uncertain")
    if un is None:
        raise ConfigError(src, c._child_key("uncertain"), "a mapping of uncertain inputs",  # noqa: SLF001
                          raw="expected a mapping of uncertain inputs, got nothing (missing required key)")
    un.mapping()
    target = None
    tn = c.optional("target")
    if tn is not None:
        tn.mapping()
        inertia = tn.optional("inertia_kgm2")
        target = Target(mass_kg=tn.child("mass_kg").number("mass", positive=True),
                        inertia_kgm2=inertia.number("inertia", positive=True) if inertia else math.inf,
                        lever_m=tn.child("lever_m", 0.0).number("body_offset", nonneg=True))
        if inertia is None:
            tn.reject("lever_m", "without inertia_kgm2 (the lever turns the target about its CM)")
        tn.done()
    an = c.optional("approach_speed_m_s")
    approach = an.number("velocity", positive=True) if an else None
    td = None
    tdn = c.optional("time_domain")
    if tdn is not None:
        tdn.mapping()
        td_cases = tdn.child("cases").integer(lo=0, hi=MAX_TIME_DOMAIN)
        if td_cases > cases:
            raise ConfigError(src, tdn._child_key("cases"), f"at most campaign.cases ({cases}) time-domain cases "  # noqa: SLF001
                              "(they are the first cases of the campaign)", td_cases)
        td = TimeDomain(cases=td_cases,
                        controllers=_controllers(tdn.child("controllers", ["free", "ic2"])),
                        batch=tdn.child("batch", 10).integer(lo=1, hi=1000),
                        post_s=tdn.child("post_s", 0.05).number("time", positive=True, hi=10.0),
                        robot=tdn.child("robot", "case").string(("case", "nominal")))
        if td.robot == "case" and td.cases > MAX_TIME_DOMAIN_CASE_ROBOT:
            raise ConfigError(src, tdn._child_key("cases"), f"at most {MAX_TIME_DOMAIN_CASE_ROBOT} time-domain cases "  # noqa: SLF001
                              "with robot: case (each builds its own closed loops)", td_cases)
        tdn.done()
    c.done()
    root.done()
    data = json.dumps(_plain(un.value), sort_keys=True)
    return CampaignSpec(path, base_path, seed, cases, batch, un, data, target, approach, td)


def _plain(x):
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_plain(v) for v in x]
    return x


def problem_hash(spec: CampaignSpec, nominal_vector, theta, structure, extra: tuple = ()) -> str:
    """Hash of everything a batch file's content depends on (not the case count nor the workers):
    the nominal impact, the robot's numbers and structure, the uncertainty, seed, batch size and
    the time-domain settings. Numbers are rounded to 12 significant digits (a re-planned base
    reproduces its pose to far better than that, but not always to the last bit)."""
    def r(xs):
        return [float(f"{float(x):.12g}") for x in xs]

    td = spec.time_domain
    payload = {"nominal": r(nominal_vector), "theta": r(theta), "structure": repr(structure),
               "uncertain": spec.uncertain_data, "seed": spec.seed, "batch": spec.batch,
               "target": repr(spec.target), "approach": spec.approach_speed_m_s,
               "time_domain": None if td is None else [list(td.controllers), td.batch, td.post_s, td.robot], "extra": repr(extra)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]
