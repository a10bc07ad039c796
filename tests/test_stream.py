"""mimic.stream: plan-ahead buffer, re-planning on commands, continuity, collapse, determinism."""
import numpy as np
import pytest

from mimic import MimicError
from mimic.stream import SynthesisStream, ViewStream
from mimic.timeline import Timeline

from fixture_models import styles_model


@pytest.fixture(scope="module")
def model():
    return styles_model()


# --------------------------------------------------------------------------- planning

@pytest.mark.parametrize("horizon_s", [0.05, 0.5, 2.0])
def test_without_commands_the_stream_equals_planner_synthesize(model, horizon_s):
    n = 400
    st = SynthesisStream(model, seed=7, horizon_s=horizon_s)
    rng = np.random.default_rng(0)
    parts, got = [], 0
    while got < n:
        k = int(min(rng.integers(1, 12), n - got))
        parts.append(st.take(k, now=0.0))
        got += k
    tl = Timeline.concat(parts)
    ref = model.planner().synthesize(n, seed=7)
    np.testing.assert_array_equal(tl.pos, ref["pos"])
    np.testing.assert_array_equal(tl.prev_pos, ref["prev_pos"])
    np.testing.assert_array_equal(tl.cluster, ref["cluster"])


def test_buffer_stays_bounded_and_ahead(model):
    st = SynthesisStream(model, seed=1, horizon_s=0.5)
    longest = int(np.max(np.diff(model.segmentation_.cut_frames)))
    for i in range(300):
        st.take(1 + i % 3, now=0.0)
        assert st.horizon <= st.buffered <= st.horizon + longest + 1
        if i % 37 == 0:
            st.request(i % 3, now=0.0)
            assert st.buffered >= st.horizon


def run_with_requests(model, seed, schedule, n=600, chunk=(1, 6), trace=True):
    """Take ``n`` frames in random chunks; ``schedule`` maps frame -> label id (requests)."""
    st = SynthesisStream(model, seed=seed, horizon_s=0.5)
    st.trace = [] if trace else None
    rng = np.random.default_rng(seed)
    parts, events = [], []
    pending = sorted(schedule.items())
    while st.head < n:
        if pending and st.head >= pending[0][0]:
            _, lab = pending.pop(0)
            before = st.peek(st.committed_until() - st.head) if st.committed_until() > st.head else None
            cu = st.committed_until()
            req = st.request(lab, now=st.head / st.fps)
            events.append((req, cu, before))
        k = int(min(rng.integers(*chunk), n - st.head))
        parts.append(st.take(k, now=st.head / st.fps))
    return st, Timeline.concat(parts), events


def test_replanning_keeps_the_shown_subsequence_and_responds_at_its_end(model):
    schedule = {40: 2, 130: 0, 131: 1, 250: 2, 400: -1, 420: 0}
    st, tl, events = run_with_requests(model, 3, schedule)
    superseded = 0
    for i, (req, cu, before) in enumerate(events):
        # frames already committed when the command arrived are shown unchanged ...
        # (a waypoint exit may end the subsequence on screen early, never before the head)
        assert req.frame_requested < req.frame_response <= cu or req.frame_response == req.frame_requested == cu
        if before is not None:
            a = req.frame_requested
            np.testing.assert_array_equal(tl.pos[a:req.frame_response], before.pos[:req.frame_response - a])
        cu = req.frame_response
        # ... and the response starts right after them, at the next transition
        seg = next(s for s in st.trace if s.start == cu)
        if any(later[0].frame_response == cu for later in events[i + 1:]):
            superseded += 1                  # a newer command arrived before this one could start
            continue
        assert seg.command == req.label
    assert superseded == 1                   # the requests at frames 130 and 131


def test_replanned_stream_is_continuous(model):
    """Every shown segment starts from the cut point its predecessor ended at (as in Planner.synthesize)."""
    pl = model.planner()
    schedule = {f: f % 3 for f in range(25, 900, 23)}
    st, tl, _ = run_with_requests(model, 11, schedule, n=900)
    segs = st.trace
    assert sum(len(s.pos) for s in segs) >= len(tl)
    for prev, seg in zip(segs, segs[1:]):
        assert seg.start == prev.stop                          # no gap, no overlap in output frames
        a = prev.end_frame                                     # source frame where the predecessor ended
        assert seg.pos[-1] == seg.end_frame                    # its cut point (or a waypoint exit)
        if np.isnan(seg.prev[0]):
            assert seg.pos[0] == a + 1                         # natural continuation
        else:                                                  # blended jump: the old clip plays on,
            last = model.clip_stops_[np.searchsorted(model.clip_starts_, a, side="right") - 1] - 1
            assert seg.prev[0] == min(a + 1, last)             # held at its last frame
        assert seg.cluster[0] == pl.cut_cluster[prev.end_cut]  # the triplet starts in the current cluster
    # the shown timeline is exactly the traced segments, in order
    np.testing.assert_array_equal(tl.pos, np.concatenate([s.pos for s in segs])[:len(tl)])
    assert st.n_replans > 10 and st.n_dropped_frames > 0


def test_commands_are_reached_and_latency_is_recorded(model):
    st, tl, events = run_with_requests(model, 5, {30: 2, 300: 0, 600: 1}, n=900)
    for req, _, _ in events:
        assert req.frame_reached is not None, f"label {req.label} never reached"
        assert tl.label[req.frame_reached] == req.label
        assert not np.any(tl.label[req.frame_requested:req.frame_reached] == req.label)
        assert req.latency_s == pytest.approx((req.frame_reached - req.frame_requested) / st.fps, abs=0.2)
        assert req.latency_s < 3.0


def test_seeded_determinism(model):
    sched = {50: 1, 200: 2, 333: 0}
    _, a, _ = run_with_requests(model, 9, sched, trace=False)
    _, b, _ = run_with_requests(model, 9, sched, trace=False)
    _, c, _ = run_with_requests(model, 10, sched, trace=False)
    np.testing.assert_array_equal(a.pos, b.pos)
    np.testing.assert_array_equal(a.blend, b.blend)
    assert not np.array_equal(a.pos, c.pos)


def test_bad_request_and_horizon(model):
    st = SynthesisStream(model)
    with pytest.raises(MimicError):
        st.request(99)
    with pytest.raises(MimicError):
        SynthesisStream(model, horizon_s=0)


# --------------------------------------------------------------------------- clock and collapse

def test_a_late_tick_collapses_to_the_newest_frame(model):
    vs = ViewStream(model, None, seed=2)
    assert vs.tick(10.0).index == 0
    assert vs.tick(10.0) is None                       # nothing new due yet
    r = vs.tick(10.0 + 10 / 30)                         # 10 frames became due at once
    assert r.index == 10 and r.skipped == 9
    assert vs.stream.head == 11 and vs.shown == 2 and vs.skipped == 9
    r = vs.tick(10.0 + 100.0)                           # a stall: the clock is moved, not 3000 frames rendered
    assert r.skipped == 0 and vs.rebased == 1 and vs.stream.head == 12
    assert vs.tick(10.0 + 100.0 + 1 / 30 + 1e-6).index == 12


def test_recording_returns_what_was_shown(model):
    vs = ViewStream(model, None, seed=4)
    t = 0.0
    vs.tick(t)
    vs.start_recording()
    shown = []
    for _ in range(40):
        t += 2 / 30
        r = vs.tick(t)
        shown.append(r.index)
    rec = vs.stop_recording()
    assert len(rec) == shown[-1] - shown[0] + 2        # every frame advanced, skipped or not
    assert vs.stop_recording() is None
