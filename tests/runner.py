"""The mimic CLI run in this process, for tests and fixtures of any scope."""
import io
import sys
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass


@dataclass
class CliResult:
    returncode: int
    stdout: str
    stderr: str


def run_cli(*args) -> CliResult:
    """The mimic CLI run in this process: ``run_cli(*args) -> CliResult``.

    It goes through ``mimic.cli.main``, so exit codes and the one-line error
    handling are the real ones; stdout and stderr are captured.  Usable from
    fixtures of any scope (the ``cli`` fixture is this function).
    """
    from mimic.cli import main

    out, err = io.StringIO(), io.StringIO()
    argv = sys.argv
    sys.argv = ["mimic", *map(str, args)]
    code = 0
    try:
        with redirect_stdout(out), redirect_stderr(err):
            main()
    except SystemExit as exc:
        code = exc.code
    finally:
        sys.argv = argv
    return CliResult(0 if code is None else code, out.getvalue(), err.getvalue())
