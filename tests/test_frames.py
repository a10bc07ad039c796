"""mimic.frames: the FrameSet's checks, the single-clip constructor and concatenation of clips."""
import numpy as np
import pytest

from mimic import FrameSet, MimicError
from mimic.frames import concat_clips


def clip(n, name, d=3, value=0.0, fmt="x", fps=30.0):
    return FrameSet.single_clip(np.full((n, d), value) + np.arange(n)[:, None], fps, name, fmt,
                                {"rows": np.arange(n) + value, "shared": np.array([7.0])}, {"file": name})


def test_single_clip_is_one_clip_labelled_by_its_name():
    fs = clip(5, "walk")
    assert fs.n_frames == 5 and fs.n_clips == 1 and fs.clip_names == ["walk"] and fs.label_names == ["walk"]
    np.testing.assert_array_equal(fs.labels, np.zeros(5))
    assert fs.features.dtype == np.float32 and fs.features.flags.c_contiguous
    lab = FrameSet.single_clip(np.zeros((4, 2)), 25, "c", "x", {}, {}, labels=np.array([1, 0, 1, -1]),
                               label_names=["a", "b"])
    assert lab.label_names == ["a", "b"] and lab.labels.tolist() == [1, 0, 1, -1]


@pytest.mark.parametrize("change, message", [
    (dict(features=np.zeros(5)), "2-D"),
    (dict(features=np.zeros((0, 3)), clip_stops=[0], labels=np.zeros(0)), "no frames"),
    (dict(features=np.full((5, 3), np.nan)), "NaN"),
    (dict(clip_stops=[4]), "tile"),
    (dict(clip_starts=[0, 2], clip_stops=[2, 5]), "one entry per clip"),
    (dict(labels=np.zeros(4)), "one entry per frame"),
    (dict(labels=np.full(5, 1)), "out of range"),
    (dict(labels=np.full(5, -2)), "out of range"),
    (dict(speed=np.zeros(3)), "speed"),
    (dict(fps=0.0), "fps"),
])
def test_bad_frame_sets_are_refused(change, message):
    kw = dict(features=np.zeros((5, 3)), fps=30.0, clip_starts=[0], clip_stops=[5], clip_names=["a"],
              labels=np.zeros(5), label_names=["a"], format="x")
    kw.update(change)
    with pytest.raises(MimicError, match=message):
        FrameSet(**kw)


def test_concat_merges_labels_by_name_and_offsets_clips():
    a, b, c = clip(4, "a"), clip(3, "b", value=10), clip(2, "a2", value=20)
    c.label_names = ["a"]                       # the third clip shares the first one's label
    fs = concat_clips([a, b, c])
    assert fs.clip_starts.tolist() == [0, 4, 7] and fs.clip_stops.tolist() == [4, 7, 9]
    assert fs.clip_names == ["a", "b", "a2"] and fs.label_names == ["a", "b"]
    assert fs.labels.tolist() == [0] * 4 + [1] * 3 + [0] * 2
    assert fs.clip_of().tolist() == [0] * 4 + [1] * 3 + [2] * 2
    # per-frame source arrays are concatenated, others are kept from the first clip
    np.testing.assert_array_equal(fs.source["rows"], [0, 1, 2, 3, 10, 11, 12, 20, 21])
    np.testing.assert_array_equal(fs.source["shared"], [7.0])
    assert concat_clips([a]) is a                # one clip: no copy


@pytest.mark.parametrize("other, message", [
    (clip(3, "b", fmt="y"), "mix formats"),
    (clip(3, "b", fps=25.0), "one frame rate"),
    (clip(3, "b", d=4), "feature sizes"),
])
def test_concat_refuses_clips_that_cannot_share_a_model(other, message):
    with pytest.raises(MimicError, match=message):
        concat_clips([clip(3, "a"), other])
    with pytest.raises(MimicError, match="no input"):
        concat_clips([])
