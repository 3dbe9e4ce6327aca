"""Shared fixtures. Plots are headless in tests."""

import os
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402

from dynamics import Multibody, load_robot  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


@pytest.fixture(scope="session")
def table1():
    """The paper's Table 1 robot."""
    return load_robot(PROBLEMS / "table1_planar.yaml")


@pytest.fixture(scope="session")
def table1_mb(table1):
    """Multibody Functions of the Table 1 robot, built once per session."""
    return Multibody(table1)
