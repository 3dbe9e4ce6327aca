"""Shared fixtures and the suite's fixed settings.

- Plots are headless (``MPLBACKEND=Agg``).
- Hypothesis runs under the ``ci`` profile unless ``HYPOTHESIS_PROFILE`` names another:
  derandomized (the examples are a function of the test alone, so every run and every
  clone sees the same ones) and with no example database (a failure found once on one
  machine cannot be replayed into a clone that has never seen it). ``explore`` draws
  fresh random examples, for hunting new failures by hand.
- The compile cache (``PREIMPACT_CACHE``) is a temporary directory for the whole run,
  removed at the end, so the suite never reads or writes the user's cache; set
  ``PREIMPACT_TEST_CACHE`` to a directory to keep compiled libraries between runs.
"""

import atexit
import os
import shutil
import tempfile
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

if os.environ.get("PREIMPACT_TEST_CACHE"):
    os.environ["PREIMPACT_CACHE"] = os.environ["PREIMPACT_TEST_CACHE"]
else:
    _cache = tempfile.mkdtemp(prefix="preimpact-test-cache-")
    os.environ["PREIMPACT_CACHE"] = _cache
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, database=None, deadline=None, print_blob=True)
settings.register_profile("explore", derandomize=False, database=None, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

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


@pytest.fixture
def fresh_store():
    """An empty in-memory model store for one test (and emptied again after it, so nothing built
    against that test's temporary cache directory is reused by another test)."""
    from dynamics.store import STORE  # noqa: PLC0415

    STORE.clear()
    yield STORE
    STORE.clear()
