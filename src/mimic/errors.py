"""User-facing errors.

Every problem caused by the user's input (a malformed file, an unknown label,
a parameter out of range) is raised as :class:`MimicError`.  The CLI turns it
into one line on stderr and exit code 2; anything else is a bug.
"""


class MimicError(Exception):
    """Bad input or bad parameters: reported as one line, exit code 2."""
