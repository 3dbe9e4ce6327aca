"""Uncertainty campaigns: many perturbed cases of one impact (issue 13; README, "Campaigns").

:mod:`planner.campaign.cases` evaluates the exact impulse model on a batch of cases (the fast
path); the rest of the package reads the ``campaign:`` section, runs the batches on Dask,
writes Parquet and summarises.
"""

from __future__ import annotations

from importlib import import_module

_LAZY = {"NominalImpact": "cases", "Target": "cases", "CaseEvaluator": "cases", "CaseResults": "cases",
         "campaign": "run", "CampaignResult": "run"}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
