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
import tokenize
import zipfile
import zlib

from .errors import MimicError

__all__ = ["available_memory", "require_memory", "format_bytes", "load_npz", "load_npy"]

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


#: What numpy's .npy reader raises on a damaged file (its header is parsed as a Python literal).
_NPY_ERRORS = (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, TypeError, SyntaxError, tokenize.TokenError,
               RecursionError, NotImplementedError, OverflowError, MemoryError, UnicodeDecodeError, IndexError,
               zlib.error)


def load_npz(path, kind: str = "npz file", max_members: int = 4096) -> dict:
    """Every array of an ``.npz`` (never unpickling), each header checked against its member's size and
    the total against the available memory before anything is allocated.

    Errors are MimicErrors ``"{path}: not a readable {kind} (reason)"``.
    """
    import numpy as np
    from numpy.lib import format as npformat

    bad = f"{path}: not a readable {kind}"
    try:
        zf = zipfile.ZipFile(path)
    except FileNotFoundError:
        raise MimicError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise MimicError(f"{path}: is a folder, not a file") from None
    except (OSError, zipfile.BadZipFile, ValueError, EOFError) as exc:
        raise MimicError(f"{bad} ({type(exc).__name__})") from None
    data = {}
    with zf:
        try:
            infos = zf.infolist()
            if len(infos) > max_members:
                raise MimicError(f"{bad} ({len(infos)} members)")
            require_memory(sum(i.file_size for i in infos), f"reading {os.path.basename(str(path))}")
            for info in infos:
                if not info.filename.endswith(".npy"):
                    raise MimicError(f"{bad} (member {info.filename[:40]!r})")
                key = info.filename[:-4]
                with zf.open(info) as fh:
                    version = npformat.read_magic(fh)
                    if version not in ((1, 0), (2, 0)):
                        raise MimicError(f"{bad} (array format {version})")
                    read_header = npformat.read_array_header_1_0 if version == (1, 0) else \
                        npformat.read_array_header_2_0
                    shape, _, dtype = read_header(fh)
                    if dtype.hasobject:
                        raise MimicError(f"{path}: {key[:40]} holds Python objects; only numbers are read")
                    n = float(np.prod(shape, dtype=np.float64)) if shape else 1.0
                    if n * dtype.itemsize > info.file_size:
                        raise MimicError(f"{path}: {key[:40]} declares shape {shape} of {dtype}, more than its "
                                         f"{info.file_size} bytes")
                    fh.seek(0)
                    data[key] = npformat.read_array(fh, allow_pickle=False)
        except MimicError:
            raise
        except _NPY_ERRORS as exc:
            raise MimicError(f"{bad} ({type(exc).__name__})") from None
    return data


def load_npy(path, kind: str = "npy file"):
    """One ``.npy`` array, its declared shape checked against the file before anything is allocated."""
    import numpy as np

    try:
        a = np.load(path, mmap_mode="r", allow_pickle=False)
        require_memory(a.nbytes, f"reading {os.path.basename(str(path))}")
        return np.array(a)
    except MimicError:
        raise
    except FileNotFoundError:
        raise MimicError(f"{path}: no such file") from None
    except _NPY_ERRORS as exc:
        raise MimicError(f"{path}: not a readable {kind} ({type(exc).__name__})") from None
