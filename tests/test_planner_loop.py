"""Seamless loops (Planner.loop, MotionModel.synthesize(loop=True)): exact lengths by dynamic programming
against brute-force walk enumeration, and the wrap from the last frame to the first is a real transition."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fixture_models import styles_model
from mimic.errors import MimicError
from test_planner import make_planner, random_graph_planner


def brute_force_walks(pl, max_frames):
    """R[r, i, j] by a forward search over (cluster, frames played) states from every start: plain
    graph search, triplet by triplet, not the DP's backward recursion."""
    K = pl.n_clusters
    dur = pl.cut_frames[pl.t_end] - pl.cut_frames[pl.t_start]
    R = np.zeros((max_frames + 1, K, K), dtype=bool)
    for start in range(K):
        seen, todo = {(start, 0)}, [(start, 0)]
        while todo:
            k, r = todo.pop()
            R[r, start, k] = True
            for t in range(pl.offsets[k], pl.offsets[k + 1]):
                nxt = (int(pl.t_to[t]), r + int(dur[t]))
                if nxt[1] <= max_frames and nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
    return R


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 10_000))
def test_walk_table_matches_enumeration(seed):
    pl = random_graph_planner(seed)
    assert np.array_equal(pl.walk_table(160), brute_force_walks(pl, 160))


def loop_checks(pl, out, n_expected=None):
    pos, prev, blend = out["pos"], out["prev_pos"], out["blend"]
    if n_expected is not None:
        assert len(pos) == n_expected
    cf, cc = pl.cut_frames, pl.cut_cluster
    cut_of = {int(f): i for i, f in enumerate(cf)}
    last = int(pos[-1])
    assert last in cut_of, "the loop must end on a cut point"
    # the loop played twice: every segment boundary joins two cut points of one cluster
    seq = np.r_[pos, pos]
    for t in range(1, len(seq)):
        if seq[t] != seq[t - 1] + 1:                      # a jump: from cut point a to the start y of a triplet
            a = int(seq[t - 1])
            y = int(seq[t]) - 1
            assert a in cut_of and y in cut_of, (t, a, y)
            assert cc[cut_of[a]] == cc[cut_of[y]], "a jump between cut points of different clusters"
    # the first frame is entered from the last one, blended like any planner jump
    y0 = int(pos[0]) - 1
    if y0 != last and int(pos[0]) not in cut_of:          # (a one-frame subsequence has no room for a blend)
        assert not np.isnan(prev[0]) and prev[0] == last + 1 and 0 < blend[0] < 1
    assert np.all(out["command"] == -1)


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10_000), st.integers(60, 400), st.integers(0, 5))
def test_loops_have_the_length_and_a_real_wrap(gseed, n, seed):
    pl = random_graph_planner(gseed)
    F = pl.walk_table(n + max(30, n // 10))
    live = np.flatnonzero(pl.live)
    exact = F[n][live, live].any()
    try:
        out = pl.loop(n, seed=seed)
    except MimicError:
        assert not F[:, live, live].any(axis=1)[max(1, n - 30):].any()
        return
    if exact:
        assert len(out["pos"]) == n
    loop_checks(pl, out)
    again = pl.loop(n, seed=seed)
    assert all(np.array_equal(out[k], again[k], equal_nan=True) for k in out)     # seeded


def test_loop_length_falls_back_to_the_nearest_and_errors_without_any():
    # one clip with cut points 0 (a), 40 (b), 100 (a): closed walks from a are multiples of 100 frames
    pl = make_planner([(120, [(0, 0), (40, 1), (100, 0)])], blend_frames=4)
    assert len(pl.loop(100)["pos"]) == 100
    assert len(pl.loop(190)["pos"]) == 200          # nearest existing length
    assert len(pl.loop(130, max_shift=40)["pos"]) == 100
    with pytest.raises(MimicError, match="no loop of about 50 frames"):
        pl.loop(50, max_shift=10)


def test_model_loop_options():
    m = styles_model()
    tl = m.synthesize(6.0, seed=3, loop=True)
    assert len(tl) == 180
    loop_checks(m.planner(), {"pos": tl.pos, "prev_pos": tl.prev_pos, "blend": tl.blend, "command": tl.command})
    with pytest.raises(MimicError, match="no commands"):
        m.synthesize(6.0, [(1.0, "a")], loop=True)
    m.format_ = "bvh"
    with pytest.raises(MimicError, match="motion capture"):
        m.synthesize(6.0, loop=True)
