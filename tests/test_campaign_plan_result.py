"""A campaign over a saved plan (result.json) perturbs the same nominal impact as one over
the plan problem itself: the struck state, contact point and impulse are those the plan
recorded, read back instead of re-planned."""

from __future__ import annotations

import numpy as np
import pytest

from dynamics.errors import ConfigError
from planner.campaign.base import load_base
from planner.planning import plan

from conftest import PROBLEMS


@pytest.mark.slow
def test_saved_plan_gives_the_nominal_impact_of_its_problem(tmp_path):
    problem = PROBLEMS / "table1_plan.yaml"
    result = plan(problem)
    assert result.success, result.message
    result.save(tmp_path)
    from_problem = load_base(problem, "campaign.yaml")
    from_result = load_base(tmp_path / "result.json", "campaign.yaml")
    a, b = from_problem.nominal, from_result.nominal
    assert from_result.kind == from_problem.kind == "plan"
    # the problem is planned again by load_base: the same deterministic plan, to solver precision
    np.testing.assert_allclose(b.q, a.q, atol=1e-9)
    np.testing.assert_allclose(b.point_m, a.point_m, atol=1e-9)
    np.testing.assert_allclose(b.direction, a.direction, atol=1e-12)
    assert b.impulse_Ns == pytest.approx(a.impulse_Ns) and b.bounds == a.bounds


def test_saved_plan_whose_problem_is_gone_is_one_line(tmp_path):
    bad = tmp_path / "result.json"
    bad.write_text('{"schema_version": 1, "kind": "analysis"}')
    with pytest.raises(ConfigError, match="result.json"):
        load_base(bad, "campaign.yaml")
