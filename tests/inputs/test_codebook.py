"""mimic.inputs.codebook: the audio codebook and the one voting rule, batch and live."""
from importlib import resources
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as hst

from mimic import MimicError
from mimic.inputs.codebook import AudioCodebook, AudioVoter, align_to_video, audio_label_names
from mimic.inputs.mfcc import mfcc, read_wav

from fixture_models import in_chunks

GRID = Path(str(resources.files("mimic") / "data" / "face" / "grid"))


def grid_wav(name="bbaf2n"):
    return read_wav(GRID / f"{name}.wav")


def test_codebook_is_seeded_ordered_by_energy_and_round_trips_as_arrays():
    F = np.concatenate([mfcc(*grid_wav(n)) for n in ("bbaf2n", "brbk7n", "lbax4n")])
    a = AudioCodebook(25, seed=4).fit(F)
    b = AudioCodebook(25, seed=4).fit(F)
    np.testing.assert_array_equal(a.centres, b.centres)
    assert a.centres.shape == (25, 13)
    assert np.all(np.diff(a.centres[:, -1]) >= 0)           # class 0 = quietest
    cls = a.predict(F)
    assert cls.min() == 0 and cls.max() == 24 and len(np.unique(cls)) == 25
    c = AudioCodebook.from_arrays(a.to_arrays())
    np.testing.assert_array_equal(c.predict(F), cls)
    # prediction is the nearest centre in standardised space
    Z = (F - a.mean) / a.scale
    np.testing.assert_array_equal(cls, np.argmin(((Z[:, None, :] - a.centres[None]) ** 2).sum(-1), axis=1))


def test_codebook_refuses_silent_training_audio():
    with pytest.raises(MimicError, match="distinct MFCC frames"):
        AudioCodebook(25).fit(mfcc(np.zeros(16000), 16000))
    with pytest.raises(MimicError, match="at least 2"):
        AudioCodebook(1)
    with pytest.raises(MimicError, match="no audio codebook"):
        AudioCodebook.from_arrays({})


def test_align_to_video_takes_the_majority_of_each_frame_span():
    # 25 fps: each video frame spans 4 audio frames (centres at 0.01 j + 0.01 s)
    classes = np.array([3, 3, 1, 1,   # frame 0: centres .01 .02 .03 -> [3,3,1]; .04 belongs to frame 1
                        2, 2, 2, 0,
                        5, 5, 4, 4])
    got = align_to_video(classes, 4, 25.0)
    # frame 0 [0, .04): j=0,1,2 -> 3,3,1 -> 3; frame 1 [.04,.08): j=3..6 -> 1,2,2,2 -> 2;
    # frame 2 [.08,.12): j=7..10 -> 0,5,5,4 -> 5; frame 3 [.12,.16): j=11 -> 4
    np.testing.assert_array_equal(got, [3, 2, 5, 4])
    # ties go to the lower class; frames past the audio take the nearest audio frame
    np.testing.assert_array_equal(align_to_video(np.array([7, 2, 2, 7, 9]), 3, 25.0), [2, 7, 9])
    # a clip whose first two frames were dropped: its frame 0 starts at 2 / 25 s
    np.testing.assert_array_equal(align_to_video(classes, 2, 25.0, first=2), [5, 4])


def test_label_names():
    assert audio_label_names(25)[:3] == ["a00", "a01", "a02"] and audio_label_names(25)[-1] == "a24"
    assert audio_label_names(150)[-1] == "a149" and audio_label_names(150)[0] == "a000"


def align_by_searchsorted(classes, n_video, fps, first=0):
    """Oracle: the voting rule written directly, every span at once with searchsorted."""
    centres = np.arange(len(classes)) * 0.01 + 0.01
    t0 = (first + np.arange(n_video)) / fps
    lo = np.searchsorted(centres, t0 - 1e-9)
    hi = np.searchsorted(centres, t0 + 1.0 / fps - 1e-9)
    out = []
    for i in range(n_video):
        if hi[i] > lo[i]:
            out.append(int(np.argmax(np.bincount(classes[lo[i]:hi[i]]))))
        else:
            out.append(int(classes[int(np.clip(np.rint((t0[i] + 0.5 / fps - 0.01) / 0.01), 0, len(classes) - 1))]))
    return np.array(out)


@settings(max_examples=60, deadline=None)
@given(classes=hst.lists(hst.integers(0, 5), min_size=1, max_size=300), fps=hst.sampled_from([24.0, 25.0, 29.97, 30.0, 60.0, 120.0, 144.0]),
       first=hst.integers(0, 5), extra=hst.integers(0, 20), chunks=hst.lists(hst.integers(1, 17), min_size=1, max_size=40))
def test_streaming_voter_in_any_chunks_equals_the_rule_at_once(classes, fps, first, extra, chunks):
    classes = np.array(classes)
    n_video = int(len(classes) * 0.01 * fps) + extra
    ref = align_by_searchsorted(classes, n_video, fps, first)
    v = AudioVoter(fps, first)
    got, i, k = [], 0, 0
    while i < len(classes):                       # chunk lengths drawn by hypothesis, cycled
        n = chunks[k % len(chunks)]
        got.append(v.accept(classes[i:i + n]))
        i, k = i + n, k + 1
    got.append(v.finish(n_video))
    np.testing.assert_array_equal(np.concatenate(got)[:n_video], ref)
    np.testing.assert_array_equal(align_to_video(classes, n_video, fps, first), ref)


@pytest.mark.parametrize("name", ["bbaf2n", "sbia1a"])
def test_live_microphone_path_and_batch_alignment_give_the_same_classes(name):
    """The viewer's live symboliser (random 20-100 ms chunks) against fit/synth's batch alignment, on a real WAV."""
    from mimic.inputs.live import AudioSymboliser

    x, sr = grid_wav(name)
    cb = AudioCodebook(8, seed=0).fit(mfcc(*grid_wav("lbax4n")))
    fps = 25.0
    batch = align_to_video(cb.predict(mfcc(x, sr)), int(len(x) / sr * fps), fps)

    # what AudioSymboliser reads of a model's inputs (mimic.inputs.live.ModelInputs)
    inputs = SimpleNamespace(codebook=cb, fps=fps, mfcc_options=None, audio_names=[f"a{i}" for i in range(8)],
                             requestable_or_none=lambda name: name)
    live = AudioSymboliser(inputs, sr)
    rng = np.random.default_rng(3)
    changes = [ch for c in in_chunks(x, rng, int(0.02 * sr), int(0.1 * sr)) for ch in live.update(c)]
    n_live = live.voter.n_video
    assert n_live >= len(batch) - 2               # every frame but the last, whose span the audio may not close
    # the class changes the live path reported are exactly the changes of the batch classes
    b = batch[:n_live]
    batch_changes = b[np.concatenate([[True], b[1:] != b[:-1]])]
    assert [c.value for c in changes] == batch_changes.tolist()
    assert len(changes) > 3                       # speech really moves between classes
