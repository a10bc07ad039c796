"""Fixtures shared by the test modules (tests/ mirrors src/mimic/)."""
import os
import sys
from pathlib import Path

import pytest

# the shared helpers (oracles.py, fixture_models.py, runner.py) are importable from every test folder
sys.path.insert(0, str(Path(__file__).parent))

# Progress lines depend on how long a run takes (one every mimic.cli.LINE_PERIOD_S seconds when stderr
# is not a terminal), so tests that count stderr lines would depend on the machine's load.  They run
# without progress, in this process and in the subprocesses it starts; the progress tests in
# tests/test_cli.py turn it on themselves.
os.environ["MIMIC_PROGRESS"] = "off"

from runner import run_cli  # noqa: E402


@pytest.fixture
def cli():
    """:func:`run_cli` as a fixture."""
    return run_cli
