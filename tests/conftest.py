"""Fixtures shared by the test modules (tests/ mirrors src/mimic/)."""
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

# the shared helpers (oracles.py, fixture_models.py) are importable from every test folder
sys.path.insert(0, str(Path(__file__).parent))


@dataclass
class CliResult:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def cli(monkeypatch, capsys):
    """The mimic CLI run in this process (fast): ``cli(*args) -> CliResult``.

    It goes through ``mimic.cli.main``, so exit codes and the one-line error
    handling are the real ones.
    """
    from mimic.cli import main

    def call(*args):
        capsys.readouterr()
        monkeypatch.setattr(sys, "argv", ["mimic", *map(str, args)])
        code = 0
        try:
            main()
        except SystemExit as exc:
            code = exc.code
        out = capsys.readouterr()
        return CliResult(code, out.out, out.err)

    return call
