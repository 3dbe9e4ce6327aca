"""The robot's numbers are parameters of the compiled code, never folded into it.

* The parametric Multibody (numbers as the ``theta`` input) equals the numeric one (numbers
  folded in) on random chains, Function by Function.
* A robot that differs from a cached one only in its masses, inertias and lengths plans from
  the cached libraries (the C compiler is made unavailable), and its compiled pose and
  approach equal an interpreted build of that robot.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dynamics import ModelError, Multibody, codegen
from dynamics.multibody import parametric
from planner import approach as A
from planner import pose as P
from planner.problem import problem_from_file, replace

from conftest import PROBLEMS
from dynamics_strategies import robots


def _close(a, b, rtol=1e-12):
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    finite = np.isfinite(b)
    assert np.array_equal(finite, np.isfinite(a))
    scale = max(1.0, float(np.max(np.abs(b[finite]), initial=0.0)))
    assert np.max(np.abs(a[finite] - b[finite]), initial=0.0) <= rtol * scale


@pytest.mark.slow
@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(robot=robots(n_min=1, n_max=5), seed=st.integers(0, 2**31 - 1))
def test_parametric_functions_equal_the_numeric_ones(robot, seed):
    """Every Multibody Function of a random chain: numbers folded in vs numbers as the theta input.
    The parametric Multibody is the one shared by the structure (built for another robot first)."""
    rng = np.random.default_rng(seed)
    other = robot.with_parameters(np.array(robot.parameter_values()) * rng.uniform(0.5, 1.5, robot.parameter_count))
    pm = parametric(other)  # the structure's shared one: its own numbers are not in it
    assert pm.robot.structure_key() == robot.structure_key()
    mb, theta = Multibody(robot), robot.parameter_values()
    n, nv, na = robot.n, robot.nv, len(robot.actuated)
    q, v, a = rng.normal(size=nv), rng.normal(size=nv), rng.normal(size=nv)
    tau, w = rng.normal(size=na), rng.normal(size=(3, n + 1))
    p, P_, dtau = rng.normal(size=2), rng.normal(size=2), rng.normal(size=na)
    k = int(rng.integers(1, n + 1))
    cases = [("M", (q,)), ("h", (q, v)), ("momentum", (q, v)), ("energy", (q, v)), ("system_cm", (q,)),
             ("fk", (q,)), ("fd", (q, v, tau, w)), ("id_residual", (q, v, a, tau, w)),
             ("inverse_dynamics", (q, v, a, w)), ("reactions", (q, v, a, w)), ("ic2", (q, p, P_))]
    fns = [(getattr(mb, name), getattr(pm, name), args) for name, args in cases]
    fns += [(mb.point(k), pm.point(k), (q, p)), (mb.generalized_jacobian(k), pm.generalized_jacobian(k), (q, p)),
            (mb.impact_direction(k), pm.impact_direction(k), (q, 0.7))]
    modes = tuple(rng.choice(["free", "locked", "actuated"], size=n))
    fns += [(mb.impact(k, modes), pm.impact(k, modes), (q, v, p, P_, dtau)),
            (mb.impact_analysis(n, "ic2"), pm.impact_analysis(n, "ic2"), (q, v, p, P_, dtau)),
            (mb.impact_scan(k), pm.impact_scan(k), (q, v, 0.4, 1.1, 2.0, dtau))]
    for f_num, f_par, args in fns:
        assert f_par.name_in() == f_num.name_in() + ["theta"]
        out_num, out_par = f_num(*args), f_par(*args, theta)
        out_num = out_num if isinstance(out_num, tuple) else (out_num,)
        out_par = out_par if isinstance(out_par, tuple) else (out_par,)
        for x, y in zip(out_par, out_num):
            _close(x, y)


def test_parameter_vector_round_trip(table1):
    theta = table1.parameter_values()
    assert len(theta) == len(table1.parameter_names()) == table1.parameter_count == 4 + 6 * table1.n
    assert table1.with_parameters(theta) == table1
    assert table1.parameter_names()[:2] == ("base.mass", "base.inertia")
    assert table1.parameter_names()[4:6] == ("links[0].mass", "links[0].inertia")
    changed = table1.with_parameters([2.0 * t for t in theta])
    assert changed.links[1].inertia == 2.0 * table1.links[1].inertia and changed.structure_key() == table1.structure_key()


@pytest.mark.parametrize("theta, match", [
    ([1.0] * 3, r"must have 16 entries .* got 3"),
    ([1.0] * 17, r"must have 16 entries .* got 17"),
])
def test_parameter_vector_of_the_wrong_size_is_rejected(table1, theta, match):
    with pytest.raises(ModelError, match=match):
        table1.with_parameters(theta)


def _perturbed(problem):
    """The same structure with other numbers: every mass, inertia and length changed by a few %."""
    robot = problem.robot
    theta = np.array(robot.parameter_values())
    scale = 1.0 + 0.04 * np.sin(np.arange(theta.size) + 1.0)  # +-4 %, a different factor per number
    return replace(problem, robot=dataclasses.replace(robot.with_parameters(theta * scale), name="perturbed"))


@pytest.mark.slow
def test_perturbed_robot_reuses_the_compiled_libraries(fresh_store, tmp_path, monkeypatch):
    """Plan Table 1 compiled into an empty cache; then a robot with other masses, inertias and lengths
    plans with the C compiler unavailable (any call raises), the libraries on disk untouched, and its
    compiled pose and approach equal those of an interpreted (solver.compile: false) build."""
    monkeypatch.setenv("PREIMPACT_CACHE", str(tmp_path))
    base = problem_from_file(PROBLEMS / "table1_plan.yaml")
    first = P.solve_pose(base)
    assert first.success, first.message
    A.ApproachSolver(Multibody(base.robot), base, compile=True)
    libs = {f: f.stat().st_mtime_ns for f in tmp_path.glob("*.so")}
    assert libs

    def no_compiler(*args, **kwargs):
        raise AssertionError("the C compiler was called for a robot that differs only in its numbers")

    monkeypatch.setattr(codegen, "build_library", no_compiler)
    monkeypatch.setattr(codegen, "compiler", no_compiler)
    fresh_store.clear()  # the disk cache, not the in-memory one, must serve it
    problem = _perturbed(base)
    assert problem.robot.parameter_values() != base.robot.parameter_values()
    assert P.structure_key(problem) == P.structure_key(base)
    st = A.structure_of(problem)
    assert A.model_hash(problem, st) == A.model_hash(base, st)
    pose = P.solve_pose(problem)
    assert pose.success and pose.timings["compiled"] and pose.timings["cache_hit"], pose.message
    mb = Multibody(problem.robot)
    compiled = A.ApproachSolver(mb, problem, compile=True)
    assert compiled.build_info["cached"]
    appr = compiled.solve(problem, pose)
    assert appr.success, appr.message
    assert {f: f.stat().st_mtime_ns for f in tmp_path.glob("*.so")} == libs

    pose_i = P.solve_pose(problem, compile=False)
    assert pose_i.success and not pose_i.timings["compiled"]
    assert np.max(np.abs(pose.q - pose_i.q)) <= 1e-8 and abs(pose.s - pose_i.s) <= 1e-8
    appr_i = A.ApproachSolver(mb, problem, compile=False).solve(problem, pose_i)
    assert appr_i.success, appr_i.message
    assert np.max(np.abs(appr.q - appr_i.q)) <= 1e-8 and abs(appr.s - appr_i.s) <= 1e-8
    assert np.max(np.abs(appr.tau - appr_i.tau)) <= 1e-8 * max(1.0, float(np.max(np.abs(appr_i.tau))))
    # and the perturbation mattered: the perturbed robot's pose is not the original one
    assert np.max(np.abs(pose.q - first.q)) > 1e-4
