"""The bundled demo: five CMU walks in four styles (clumsy ×2, happy, joy, marching), fitted once and cached."""
from __future__ import annotations

import hashlib
import os
from importlib import resources
from pathlib import Path

from .errors import MimicError

DEMO_FILES = ("142_02.bvh", "142_03.bvh", "142_08.bvh", "142_09.bvh", "142_11.bvh")


def demo_paths() -> tuple[list[Path], Path]:
    """The bundled walk files and their labels CSV."""
    root = Path(str(resources.files("mimic") / "data" / "cmu"))
    return [root / n for n in DEMO_FILES], root / "labels.csv"


def demo_frames(progress=None):
    """The demo walks as one FrameSet, labelled by style (``progress`` as :func:`mimic.formats.read_inputs`')."""
    from .formats.registry import read_inputs

    paths, labels = demo_paths()
    return read_inputs(paths, labels_csv=labels, progress=progress)


def fit_demo(progress=None, **params):
    """The model of ``mimic demo`` fitted afresh (default parameters unless given; ``progress`` as
    :meth:`mimic.MotionModel.fit`'s)."""
    from .model import MotionModel

    return MotionModel(**params).fit(demo_frames(progress), progress=progress)


def demo_model(progress=None):
    """Fit (or load from the cache) the model of the bundled CMU walks: ``(model, cache path, was cached)``;
    when the cache cannot be written, ``(model, None, why)``."""
    from . import __version__
    from .model import MotionModel
    from .modelfile import FORMAT_VERSION
    from .params import defaults

    paths, labels = demo_paths()
    # the cache key covers the data, the parameters and the library's own code, so a changed
    # mimic never serves a model fitted by an older one
    h = hashlib.sha256(f"{__version__}/{FORMAT_VERSION}/{defaults()}".encode())
    for p in paths + [labels] + sorted(Path(__file__).parent.rglob("*.py")):
        h.update(p.read_bytes())
    given = os.environ.get("MIMIC_CACHE")
    cache = Path(given) if given else Path.home() / ".cache" / "mimic"
    cached = cache / f"demo-{h.hexdigest()[:16]}.npz"
    if cached.is_file():
        try:
            return MotionModel.load(cached), cached, True
        except MimicError:
            pass
    model = fit_demo(progress=progress)
    try:
        # the default folder is made with its parents (~/.cache may not exist yet); a MIMIC_CACHE given is
        # made only inside a folder that exists, so a mistyped path does not grow a new tree
        cache.mkdir(parents=not given, exist_ok=True)
        model.save(cached)
    except (OSError, MimicError) as exc:      # no writable cache: fit again next time
        return model, None, f"{cache}: {getattr(exc, 'strerror', None) or exc}"
    return model, cached, False
