"""mimic.timeline: interpolation, transitions, slicing and the CSV round trip."""
import numpy as np
import pytest

from mimic import MimicError, Timeline
from mimic.timeline import COLUMNS

from fixture_models import make_timeline

FPS = 30.0


def test_timeline_csv_round_trip(tmp_path):
    pos = np.array([5, 6, 7, 40.5, 41.25, 42, 43, 150, 151], float)
    blend = np.array([0, 0, 0, 0.75, 0.5, 0.25, 0, 0, 0], np.float32)
    prev = np.array([np.nan, np.nan, np.nan, 8, 9, 10, np.nan, np.nan, np.nan])
    tl = make_timeline(pos, blend=blend, prev=prev, label=[0, 0, 0, 1, 1, 1, 1, 0, 0],
                       command=[-1, -1, 1, 1, 1, 1, 1, 0, 0], clips=((0, 100), (100, 200)))
    p = tmp_path / "t.csv"
    p.write_text(tl.to_csv())
    back = Timeline.from_csv(p, fps=FPS, label_names=["a", "b"], clip_names=["c0", "c1"], clip_starts=[0, 100],
                             clip_stops=[100, 200])
    np.testing.assert_allclose(back.pos, pos)
    np.testing.assert_allclose(back.prev_pos, prev)
    np.testing.assert_allclose(back.blend, blend, atol=1e-4)
    np.testing.assert_array_equal(back.label, tl.label)
    np.testing.assert_array_equal(back.command, tl.command)
    with pytest.raises(MimicError, match="not in the model"):
        Timeline.from_csv(p, fps=FPS, label_names=["a"], clip_names=["c0", "c1"], clip_starts=[0, 100],
                          clip_stops=[100, 200])
    p.write_text("frame,time\n0,0\n")
    with pytest.raises(MimicError, match="header"):
        Timeline.from_csv(p, fps=FPS, label_names=["a"], clip_names=["c0"], clip_starts=[0], clip_stops=[100])




def test_csv_header_is_the_column_list_and_slices_keep_every_field():
    tl = make_timeline(np.arange(10.0), label=[0] * 5 + [1] * 5, command=[1] * 10)
    assert tl.to_csv().splitlines()[0] == ",".join(COLUMNS)
    part = tl.slice(3, 7)
    assert len(part) == 4 and part.pos.tolist() == [3, 4, 5, 6] and part.label.tolist() == [0, 0, 1, 1]
    back = Timeline.concat([tl.slice(0, 3), part, tl.slice(7, 10)])
    np.testing.assert_array_equal(back.pos, tl.pos)
    np.testing.assert_array_equal(back.command, tl.command)


def test_csv_round_trip_of_a_half_frame_position(tmp_path):
    """A time-warped position just under x.5 is written as x.500; reading it back is not an error."""
    from fixture_models import make_timeline

    tl = make_timeline([10.0, 11.4999996, 12.0, 13.4999999])
    p = tmp_path / "t.csv"
    p.write_text(tl.to_csv())
    back = Timeline.from_csv(p, fps=30.0, label_names=["a", "b"], clip_names=["c0"], clip_starts=[0], clip_stops=[1000])
    assert np.allclose(back.pos, tl.pos, atol=1e-3)
