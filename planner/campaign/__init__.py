"""Uncertainty campaigns: many perturbed cases of one impact (issue 13; README, "Campaigns").

:mod:`planner.campaign.cases` evaluates the exact impulse model on a batch of cases (the fast
path); the rest of the package reads the ``campaign:`` section, runs the batches on Dask,
writes Parquet and summarises.
"""

from __future__ import annotations

import sys
import types
from importlib import import_module

_LAZY = {"NominalImpact": "cases", "Target": "cases", "CaseEvaluator": "cases", "CaseResults": "cases",
         "campaign": "run", "CampaignResult": "run"}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _CallableModule(types.ModuleType):
    """``planner.campaign`` is this package and the function at once: ``planner.campaign(path, ...)``
    runs :func:`planner.campaign.run.campaign` whichever of the two the attribute resolves to (the
    import system sets the package over the lazily exported function once a submodule is imported)."""

    def __call__(self, *args, **kwargs):
        from .run import campaign  # noqa: PLC0415

        return campaign(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
