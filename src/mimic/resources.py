"""Resource guards: refuse work whose declared size will not fit, before allocating it.

Readers and the synthesizer estimate the memory a request needs from the
sizes they know before decoding (frames × frame size, output frames ×
bytes per frame) and call :func:`require_memory`, which compares the
estimate with the memory available now (``MemAvailable`` of
``/proc/meminfo``, or the ``MIMIC_MAX_MEMORY`` environment variable, in
bytes or with a K/M/G suffix, when set) and raises a
:class:`~mimic.errors.MimicError` naming the figure and what reduces it.
"""
from __future__ import annotations

import os
import re

from .errors import MimicError

__all__ = ["available_memory", "require_memory", "format_bytes"]

#: Share of the available memory one request may claim (the rest is headroom for the process itself).
SHARE = 0.8


def _parse_bytes(text: str) -> int | None:
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([kKmMgGtT]?)[bB]?\s*", text)
    if not m:
        return None
    return int(float(m.group(1)) * 1024 ** " KMGT".index(m.group(2).upper() or " "))


def available_memory() -> int | None:
    """Bytes of memory available to this process now (None if unknown)."""
    env = os.environ.get("MIMIC_MAX_MEMORY")
    if env:
        v = _parse_bytes(env)
        if v is None:
            raise MimicError(f"MIMIC_MAX_MEMORY must be a number of bytes (e.g. 4G), got {env!r}")
        return v
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def format_bytes(n: float) -> str:
    """``1536`` → ``'1.5 KiB'``."""
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


def require_memory(nbytes: float, what: str, remedy: str = "") -> None:
    """Raise MimicError if ``what`` (needing about ``nbytes``) would not fit in the available memory.

    ``remedy`` says what reduces the need (e.g. ``"a smaller --size or a lower --fps"``).
    """
    avail = available_memory()
    if avail is None:
        return
    if nbytes > SHARE * avail:
        raise MimicError(f"{what} needs about {format_bytes(nbytes)} of memory, more than the "
                         f"{format_bytes(SHARE * avail)} this machine can spare"
                         + (f"; {remedy}" if remedy else ""))
