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


