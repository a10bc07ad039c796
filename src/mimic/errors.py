"""User-facing errors and warnings.

Every problem caused by the user's input (a malformed file, an unknown label,
a parameter out of range) is raised as :class:`MimicError`.  The CLI turns it
into one line on stderr and exit code 2; anything else is a bug.  A problem
the library recovers from is reported by :func:`warn`, one line on stderr.
"""
import sys


class MimicError(Exception):
    """Bad input or bad parameters: reported as one line, exit code 2."""


def warn(msg: str) -> None:
    """Report a recoverable problem on stderr (one line)."""
    print(f"mimic: warning: {msg}", file=sys.stderr)
