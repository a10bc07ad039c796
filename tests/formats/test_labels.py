"""Label ranges from a labels CSV: which inputs they name, and what they label."""
import numpy as np
import pytest

from mimic import FrameSet
from mimic.errors import MimicError
from mimic.formats.labels import apply_label_ranges


def frames():
    # two clips of 10 frames at 10 fps, labelled by file stem
    return FrameSet(features=np.zeros((20, 2), np.float32), fps=10.0, clip_starts=[0, 10], clip_stops=[10, 20],
                    clip_names=["a", "b"], labels=np.repeat([0, 1], 10).astype(np.int32), label_names=["a", "b"],
                    format="none")


@pytest.mark.parametrize("name", ["b.bvh", "b"])
def test_a_range_names_its_file_with_or_without_the_suffix(name):
    fs = apply_label_ranges(frames(), [(name, 0.5, 1.0, "run")], ["a.bvh", "b.bvh"])
    names = [fs.label_names[k] for k in fs.labels]
    assert names == ["a"] * 10 + ["b"] * 5 + ["run"] * 5


def test_a_labels_file_naming_no_input_is_refused():
    with pytest.raises(MimicError, match=r"names none of the inputs \(a\.bvh, b\.bvh\)"):
        apply_label_ranges(frames(), [("c", 0.0, 1.0, "run"), ("a.bv", 0.0, 1.0, "x")], ["a.bvh", "b.bvh"])
