"""User-facing errors, interrupts and warnings.

Every problem caused by the user's input (a malformed file, an unknown label,
a parameter out of range) is raised as :class:`MimicError`.  The CLI turns it
into one line on stderr and exit code 2; anything else is a bug.  A problem
the library recovers from is reported by :func:`warn`, one line on stderr —
the one printer of warnings (the CLI routes Python's ``warnings`` through it).

numpy floating-point problems while reading input (:func:`numeric_input`) are errors: they mean
values out of range.

Ctrl-C raises :class:`KeyboardInterrupt` as usual; :func:`terminate_raises`
makes SIGTERM raise :class:`Interrupted` (a KeyboardInterrupt) too, so the
same cleanup runs for both (temporary outputs removed, the viewer's folder
deleted) and the CLI exits 128 + the signal number.
"""
from __future__ import annotations

import contextlib
import signal
import sys
import threading


class MimicError(Exception):
    """Bad input or bad parameters: reported as one line, exit code 2."""


class Interrupted(KeyboardInterrupt):
    """A signal asked the program to stop; ``signum`` is the signal (exit status 128 + signum)."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def warn(msg: str) -> None:
    """Report a recoverable problem on stderr (one line)."""
    print(f"mimic: warning: {' '.join(str(msg).split())}", file=sys.stderr)


@contextlib.contextmanager
def numeric_input(what: str):
    """Reading bad input: a floating-point overflow, invalid operation or division by zero inside means
    the input holds values out of range, reported as a MimicError naming ``what`` (not a warning)."""
    import numpy as np

    try:
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            yield
    except FloatingPointError as exc:
        raise MimicError(f"{what}: values out of range ({exc})") from None


def _raise_interrupted(signum, frame):
    raise Interrupted(signum)


@contextlib.contextmanager
def terminate_raises():
    """While active, SIGTERM raises :class:`Interrupted` in the main thread (elsewhere: no effect).

    Servers that install their own handlers (uvicorn) restore this one when they stop and re-raise
    the signal, which then arrives here as an exception, so ``finally`` blocks run.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _raise_interrupted)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
