"""mimic — MIMiC, the Multimodal Interactive Motion Controller.

Example-based motion synthesis after Okwechime, Ong & Bowden (IEEE
Transactions on Multimedia, 2011): a PCA pose space, a kernel density over
it, k-medoids cut points, a Markov transition matrix and a trellis planner,
steered live by user symbols.  Output is rebuilt from the original frames.
"""
from .errors import MimicError
from .frames import FrameSet
from .model import MotionModel
from .timeline import Timeline

__version__ = "0.1.0"
__all__ = ["FrameSet", "MimicError", "MotionModel", "Timeline", "__version__"]
