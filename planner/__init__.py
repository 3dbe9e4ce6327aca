"""Pre-impact planning, impact analysis and impact simulation for free-floating space robots.

The library under the CLI (README "Python API")::

    import planner
    result = planner.plan("problems/table1_plan.yaml")      # -> planner.result.PlanResult
    result.save("out/")                                      # result.json + trajectory.csv
    again = planner.PlanResult.load("out/result.json")
    analysis = planner.analyze("problems/table1_analyze.yaml")
    runs = planner.simulate("problems/table1_simulate.yaml")

Names are resolved lazily, so ``import planner`` stays cheap (the CLI's start-up time).
"""

from __future__ import annotations

import importlib

#: Public name -> module that defines it.
_EXPORTS = {
    "plan": "planner.planning",
    "PlanResult": "planner.result",
    "analyze": "planner.analysis",
    "check": "planner.validation",
    "reproduce": "planner.paper",
    "simulate": "planner.simulation",
    "campaign": "planner.campaign",
    "CampaignResult": "planner.campaign.run",
    "load_problem": "planner.config",
    "Status": "planner.vocabulary",
    "Phase": "planner.vocabulary",
    "TimeSeries": "planner.series",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
