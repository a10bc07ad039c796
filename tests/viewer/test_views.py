"""mimic.viewer.views: frame payloads per format; mocap chunks join into one continuous motion."""
import numpy as np
import pytest

from mimic.stream import SynthesisStream, ViewStream
from mimic.timeline import Timeline
from mimic.viewer.views import MocapView

from fixture_models import bvh_walk_model, facing


@pytest.fixture(scope="module")
def bvh_model(tmp_path_factory):
    return bvh_walk_model(tmp_path_factory.mktemp("bvh"))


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
    vs = ViewStream(bvh_model, MocapView(bvh_model.source()), seed=seed, render_batch=64)   # renders past the shown subsequence, into planned segments a command drops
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
    tl = Timeline(fps=bvh_model.fps_, pos=np.concatenate([s.pos for s in tr]),
                                 prev_pos=np.concatenate([s.prev for s in tr]),
                                 blend=np.concatenate([s.blend for s in tr]).astype(np.float32),
                                 cluster=np.concatenate([s.cluster for s in tr]).astype(np.int32),
                                 label=np.zeros(total, np.int32), command=np.zeros(total, np.int32),
                                 label_names=bvh_model.label_names_, clip_names=bvh_model.clip_names_,
                                 clip_starts=bvh_model.clip_starts_, clip_stops=bvh_model.clip_stops_).slice(0, n)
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


def test_a_repeated_command_keeps_the_frames_rendered_ahead(bvh_model):
    """Only a command that changes the plan rolls back what was rendered past the subsequence on screen."""
    view = MocapView(bvh_model.source())
    calls = []
    orig = view.render_with_states
    view.render_with_states = lambda tl: calls.append(len(tl)) or orig(tl)
    vs = ViewStream(bvh_model, view, seed=4)
    assert vs.render_batch == MocapView.render_batch == 128
    vs.start(0.0)
    vs.request(0, 0.0)
    t = 0.0
    for _ in range(3):
        t += 1 / bvh_model.fps_
        vs.tick(t)
    ahead, n_calls = len(vs._raw), len(calls)
    assert ahead > vs.stream.committed_until() - vs.stream.head        # rendered past the shown subsequence
    vs.request(0, t)                                                   # the same command again
    assert len(vs._raw) == ahead
    vs.request(1, t)                                                   # a new command: the plan changes
    assert len(vs._raw) == max(0, vs.stream.committed_until() - vs.stream.head) < ahead
    assert len(calls) == n_calls                                       # re-rendered only when next due


@pytest.mark.slow
def test_held_turn_keys_turn_a_live_stream_the_commanded_way():
    """The viewer's ArrowLeft-then-D sequence on the walks fitted with the defaults, on a virtual clock
    with jittery ticks: 4 s after each label is reached the character has turned > 30 degrees the
    commanded way, for every one of 8 timings (a command arriving inside a long subsequence that only
    touches its label must leave it)."""
    from mimic import MotionModel
    from mimic.demo import demo_paths
    from mimic.formats import read_inputs
    from mimic.viewer.views import view_for

    paths, _ = demo_paths()
    m = MotionModel(seed=0).fit(read_inputs(paths, auto_labels="heading:3"))
    names = view_for(m).setup()["names"]
    ids = {n: m.label_names_.index(n) for n in ("left", "straight", "right")}
    for trial in range(8):
        rng = np.random.default_rng(trial)
        vs = ViewStream(m, view_for(m), seed=1)
        clock = [0.0]
        vs.start(0.0)

        def run(seconds, keep=None):
            end = clock[0] + seconds
            while clock[0] < end:
                clock[0] += float(rng.choice([1, 1, 1, 2, 4])) / m.fps_
                r = vs.tick(clock[0])
                if r is not None and keep is not None:
                    keep.append(r.raw)

        run(rng.uniform(1.0, 3.0))
        for label, sign in (("left", 1), ("right", -1)):
            vs.request(ids[label], clock[0])
            for _ in range(300):
                run(1 / m.fps_)
                if vs.stream.requests[-1].t_reached is not None:
                    break
            shown = []
            run(4.0, shown)
            h = facing(shown, names)
            assert sign * np.degrees(h[-1] - h[0]) > 30, (trial, label, np.degrees(h[-1] - h[0]))
            vs.request(ids["straight"], clock[0])
            run(rng.uniform(0.2, 1.0))
