"""Fixtures shared by the test modules."""
import sys
from dataclasses import dataclass

import pytest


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
