"""Fixtures shared by the test modules (tests/ mirrors src/mimic/)."""
import sys
from pathlib import Path

import pytest

# the shared helpers (oracles.py, fixture_models.py, runner.py) are importable from every test folder
sys.path.insert(0, str(Path(__file__).parent))

from runner import run_cli  # noqa: E402


@pytest.fixture
def cli():
    """:func:`run_cli` as a fixture."""
    return run_cli
