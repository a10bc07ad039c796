"""mimic.stream: plan-ahead buffer, re-planning on commands, continuity, collapse, determinism."""
import numpy as np
import pytest

from mimic import MimicError
from mimic.stream import MocapView, Outbox, SynthesisStream, ViewStream, slice_timeline
from mimic.timeline import Timeline


from viewer_fixtures import bvh_walk_model, styles_model


@pytest.fixture(scope="module")
def model():
    return styles_model()


@pytest.fixture(scope="module")
def bvh_model(tmp_path_factory):
    return bvh_walk_model(tmp_path_factory.mktemp("bvh"))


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
    longest = int(np.max(np.diff(model.cut_frames_)))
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
        else:
            assert seg.prev[0] == a + 1                        # blended jump: the old clip plays on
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
    vs = ViewStream(model, view=False, seed=2)
    assert vs.tick(10.0).index == 0
    assert vs.tick(10.0) is None                       # nothing new due yet
    r = vs.tick(10.0 + 10 / 30)                         # 10 frames became due at once
    assert r.index == 10 and r.skipped == 9
    assert vs.stream.head == 11 and vs.shown == 2 and vs.skipped == 9
    r = vs.tick(10.0 + 100.0)                           # a stall: the clock is moved, not 3000 frames rendered
    assert r.skipped == 0 and vs.rebased == 1 and vs.stream.head == 12
    assert vs.tick(10.0 + 100.0 + 1 / 30 + 1e-6).index == 12


def test_outbox_keeps_the_newest_frame_and_every_event():
    ob = Outbox(max_events=5)
    for i in range(100):
        ob.put(("frame", i), key="frame")
        if i % 40 == 0:
            ob.put(("ack", i))
    ob.put(("status", 1), key="status")
    ob.put(("status", 2), key="status")
    out = ob.pop_all()
    assert out == [("ack", 0), ("ack", 40), ("ack", 80), ("frame", 99), ("status", 2)]
    assert ob.collapsed == 100 and len(ob) == 0
    for i in range(8):
        ob.put(("ev", i))
    assert [e[1] for e in ob.pop_all()] == [3, 4, 5, 6, 7] and ob.dropped_events == 3


def test_recording_returns_what_was_shown(model):
    vs = ViewStream(model, view=False, seed=4)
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


# --------------------------------------------------------------------------- mocap payloads

def world_positions(model, tl):
    from mimic.formats.bvh import Skeleton, forward_kinematics, render_channels

    src = model.source()
    sk = Skeleton.from_meta(src.meta["skeleton"])
    return forward_kinematics(sk, render_channels(src, tl), include_end_sites=True)


def test_chunked_mocap_render_equals_one_render_of_the_whole_stream(bvh_model):
    st = SynthesisStream(bvh_model, seed=3, horizon_s=0.3)
    view = MocapView(bvh_model.source())
    rng = np.random.default_rng(1)
    parts, frames = [], []
    for i in range(60):
        if i % 9 == 4:
            st.request(int(rng.integers(0, 2)), now=0.0)
        chunk = st.take(int(rng.integers(1, 9)), now=0.0)
        parts.append(chunk)
        frames.extend(view.render(chunk))
    tl = Timeline.concat(parts)
    ref = world_positions(bvh_model, tl)
    got = np.stack(frames)
    assert got.shape == ref.shape and got.dtype == np.float32
    assert len(tl.transitions()) >= 3
    height = float(np.ptp(ref[0, :, 1]))
    np.testing.assert_allclose(got, ref, atol=1e-4 * height)
    travel = np.linalg.norm(ref[-1, 0, [0, 2]] - ref[0, 0, [0, 2]])
    assert travel > height                     # it really walked on across chunks


def test_naive_chunking_would_jump(bvh_model):
    """Guard of the test above: rendering chunks independently does not give continuous root motion."""
    st = SynthesisStream(bvh_model, seed=3, horizon_s=0.3)
    chunks = [st.take(10, now=0.0) for _ in range(12)]
    naive = np.concatenate([world_positions(bvh_model, c) for c in chunks])
    ref = world_positions(bvh_model, Timeline.concat(chunks))
    assert np.max(np.abs(naive - ref)) > 1.0


def _render_ahead_run(bvh_model, seed):
    vs = ViewStream(bvh_model, seed=seed, render_batch=64)   # renders the whole shown subsequence ahead
    rng = np.random.default_rng(2)
    t, got = 0.0, {}
    vs.start(t)
    vs.stream.trace = []
    for i in range(400):
        t += float(rng.choice([1, 1, 1, 2, 5])) / bvh_model.fps_
        if i % 7 == 3:
            vs.request(i % 2, t)
        r = vs.tick(t)
        if r is not None:
            got[r.index] = r.raw
    n = vs.stream.head
    tr = vs.stream.trace
    total = sum(len(s.pos) for s in tr)
    tl = slice_timeline(Timeline(fps=bvh_model.fps_, pos=np.concatenate([s.pos for s in tr]),
                                 prev_pos=np.concatenate([s.prev for s in tr]),
                                 blend=np.concatenate([s.blend for s in tr]).astype(np.float32),
                                 cluster=np.concatenate([s.cluster for s in tr]).astype(np.int32),
                                 label=np.zeros(total, np.int32), command=np.zeros(total, np.int32),
                                 label_names=bvh_model.label_names_, clip_names=bvh_model.clip_names_,
                                 clip_starts=bvh_model.clip_starts_, clip_stops=bvh_model.clip_stops_), 0, n)
    return vs, got, world_positions(bvh_model, tl)


def test_viewstream_render_ahead_gives_the_same_frames(bvh_model):
    interrupted = 0
    for seed in range(6, 16):
        vs, got, ref = _render_ahead_run(bvh_model, seed)
        assert len(got) > 200
        for i, raw in got.items():
            np.testing.assert_allclose(raw, ref[i], atol=1e-3)
        interrupted += vs.stream.n_interrupts
        if interrupted:
            break
    # at least one run had a waypoint exit cut frames already rendered ahead, which were rolled back
    assert interrupted >= 1
