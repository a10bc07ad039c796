"""The bundled demo data set: five CMU walks in four styles (clumsy ×2, happy, joy, marching)."""
from __future__ import annotations

from importlib import resources
from pathlib import Path

DEMO_FILES = ("142_02.bvh", "142_03.bvh", "142_08.bvh", "142_09.bvh", "142_11.bvh")


def demo_paths() -> tuple[list[Path], Path]:
    """The bundled walk files and their labels CSV."""
    root = Path(str(resources.files("mimic") / "data" / "cmu"))
    return [root / n for n in DEMO_FILES], root / "labels.csv"


def demo_frames(progress=None):
    """The demo walks as one FrameSet, labelled by style."""
    from .formats import read_inputs

    paths, labels = demo_paths()
    return read_inputs(paths, labels_csv=labels)


def fit_demo(params=None, progress=None):
    """The model of ``mimic demo`` fitted afresh (default FitParams unless given)."""
    from .model import FitParams, MotionModel

    return MotionModel(params or FitParams()).fit(demo_frames(), progress=progress)
