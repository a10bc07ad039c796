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


@pytest.mark.parametrize("p", [732.5, 732.5004, 732.4996, 733.5, 0.0004, 999.0])
def test_csv_source_frame_follows_the_written_source_pos(tmp_path, p):
    """Writer and reader round ``source_pos`` the same way (halves up, on the 3-decimal text)."""
    tl = make_timeline(np.array([p, min(p + 1, 999.0)]), clips=((0, 1000),))
    f = tmp_path / "t.csv"
    f.write_text(tl.to_csv())
    row = dict(zip(COLUMNS, f.read_text().splitlines()[1].split(",")))
    assert int(row["source_frame"]) == int(np.floor(float(row["source_pos"]) + 0.5))
    back = Timeline.from_csv(f, fps=FPS, label_names=["a", "b"], clip_names=["c0"], clip_starts=[0], clip_stops=[1000])
    assert abs(back.pos[0] - p) <= 5e-4


def test_contacts_follow_the_dominant_stream_and_round_trip(tmp_path):
    table = np.zeros((200, 2), bool)
    table[:50, 0] = True            # frames 0..49: left planted; 100..199: right planted
    table[100:, 1] = True
    pos = np.array([10, 11, 120, 121, 122, 123], float)
    prev = np.array([np.nan, np.nan, 12, 13, 14, np.nan])
    blend = np.array([0, 0, 0.75, 0.5, 0.25, 0], np.float32)
    tl = make_timeline(pos, blend=blend, prev=prev, clips=((0, 200),)).with_contacts(table, ["L", "R"])
    # while the old stream weighs at least 0.5 its contacts count
    assert tl.contacts.tolist() == [[True, False]] * 4 + [[False, True]] * 2
    assert tl.slice(2, 5).contacts.tolist() == tl.contacts[2:5].tolist()
    assert Timeline.concat([tl.slice(0, 3), tl.slice(3, 6)]).contacts.tolist() == tl.contacts.tolist()
    f = tmp_path / "c.csv"
    f.write_text(tl.to_csv())
    assert [r.split(",")[-1] for r in f.read_text().splitlines()[1:3]] == ["10", "10"]
    back = Timeline.from_csv(f, fps=FPS, label_names=["a", "b"], clip_names=["c0"], clip_starts=[0], clip_stops=[200],
                             contact_names=["L", "R"])
    assert back.contacts.tolist() == tl.contacts.tolist() and back.contact_names == ["L", "R"]
    with pytest.raises(MimicError, match="contacts must be 3 characters"):
        Timeline.from_csv(f, fps=FPS, label_names=["a", "b"], clip_names=["c0"], clip_starts=[0], clip_stops=[200],
                          contact_names=["L", "R", "X"])
def test_csv_round_trip_of_a_half_frame_position(tmp_path):
    """A time-warped position just under x.5 is written as x.500; reading it back is not an error."""
    tl = make_timeline([10.0, 11.4999996, 12.0, 13.4999999])
    p = tmp_path / "t.csv"
    p.write_text(tl.to_csv())
    back = Timeline.from_csv(p, fps=30.0, label_names=["a", "b"], clip_names=["c0"], clip_starts=[0], clip_stops=[1000])
    assert np.allclose(back.pos, tl.pos, atol=1e-3)
