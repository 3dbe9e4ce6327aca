"""The words every output shares: schema version, document kinds, statuses and phases.

Every JSON document the tool writes starts with :func:`header` (``schema_version``,
``kind``, ``preimpact_version``); a reader checks ``schema_version`` before trusting a key.
Statuses and phases are string enums: JSON writes their value, code compares members.
"""

from __future__ import annotations

import enum

#: Version of the output key layout documented in README "Outputs" (bumped when a key changes).
SCHEMA_VERSION = 1


class Kind(str, enum.Enum):
    """What a JSON document holds."""

    PLAN = "plan"
    ANALYSIS = "analysis"
    SIMULATION = "simulation"
    REPRODUCE = "reproduce"
    CHECK = "check"
    CAMPAIGN = "campaign"


class Status(str, enum.Enum):
    """Outcome of a solve, a plan, a check or a run.

    ``exit_code`` is the CLI's exit status for it (README "Commands overview"): 0 success,
    3 infeasible or not verified (the report names what was missed and by how much), 1 a
    computation that failed (solver, integrator, compiler).
    """

    SUCCESS = "success"
    INFEASIBLE = "infeasible"
    NOT_VERIFIED = "not_verified"
    FAILED = "failed"
    SKIPPED = "skipped"

    @property
    def ok(self) -> bool:
        return self is Status.SUCCESS

    @property
    def exit_code(self) -> int:
        return {Status.SUCCESS: 0, Status.SKIPPED: 0, Status.FAILED: 1, Status.NOT_VERIFIED: 3,
                Status.INFEASIBLE: 3}[self]

    def __str__(self) -> str:
        return self.value


class Phase(str, enum.Enum):
    """Part of a time series relative to the impact."""

    APPROACH = "approach"
    IMPACT = "impact"
    POST_IMPACT = "post_impact"

    def __str__(self) -> str:
        return self.value


def version() -> str:
    """The installed preimpact version (``0+unknown`` when run from a bare source tree)."""
    from importlib.metadata import PackageNotFoundError, version as _version  # noqa: PLC0415

    try:
        return _version("preimpact")
    except PackageNotFoundError:
        return "0+unknown"


def header(kind: Kind | str) -> dict:
    """The first keys of every JSON document: ``schema_version``, ``kind``, ``preimpact_version``."""
    return {"schema_version": SCHEMA_VERSION, "kind": Kind(kind).value, "preimpact_version": version()}
