"""Planner: trellis DP against exhaustive path enumeration, dead ends, control, determinism."""
import itertools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mimic.planner import Planner
from mimic.transitions import transition_matrix
from mimic.control import symbol_cluster_probs


def make_planner(clips, n_labels=1, frame_labels=None, **kw):
    """clips: list of (n_frames, [(frame_in_clip, cluster), ...])."""
    starts, stops, cf, cc = [], [], [], []
    off = 0
    for n, cuts in clips:
        starts.append(off)
        stops.append(off + n)
        for f, c in cuts:
            cf.append(off + f)
            cc.append(c)
        off += n
    cf, cc = np.array(cf), np.array(cc)
    nc = cc.max() + 1
    P = transition_matrix(cc, cf, np.array(starts), nc, nominal=0.01)
    labels = np.zeros(off, np.int32) if frame_labels is None else np.asarray(frame_labels, np.int32)
    W = symbol_cluster_probs(labels[cf], cc, n_labels, nc)
    logp = np.zeros(len(cf)) if "cut_logp" not in kw else kw.pop("cut_logp")
    return Planner(cf, cc, logp, P, W, labels, np.array(starts), np.array(stops), **kw)


def brute_force_values(pl, q, levels):
    """max over every cluster path of `levels` steps of the product of cluster step probabilities."""
    n = pl.n_clusters
    Q = np.zeros((n, n))
    np.add.at(Q, (pl.t_from, pl.t_to), q)
    V = np.zeros(n)
    for k in range(n):
        if levels == 0:
            V[k] = float(pl.live[k])
            continue
        best = 0.0
        for path in itertools.product(range(n), repeat=levels):
            prob, cur = 1.0, k
            for nxt in path:
                prob *= Q[cur, nxt]
                cur = nxt
            best = max(best, prob * pl.live[cur])
        V[k] = best
    return V / V.max() if V.max() > 0 else V


def random_graph_planner(seed, n_clusters=5):
    """Three random clips plus one that passes 0 → 1 → 0, so the cluster graph always has a cycle."""
    rng = np.random.default_rng(seed)
    clips = [(210, [(20, 0), (80, 1), (140, 0)])]
    for _ in range(3):
        k = rng.integers(4, 9)
        frames = np.sort(rng.choice(np.arange(2, 200), size=k, replace=False))
        clips.append((210, [(int(f), int(rng.integers(n_clusters))) for f in frames]))
    logp = rng.normal(size=sum(len(c[1]) for c in clips))
    return make_planner(clips, cut_logp=logp)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 100_000), levels=st.integers(0, 3))
def test_trellis_matches_exhaustive_enumeration(seed, levels):
    pl = random_graph_planner(seed)
    q = pl._normalised(pl.log_phi(-1))
    np.testing.assert_allclose(pl.trellis_values(q, levels), brute_force_values(pl, q, levels), atol=1e-12)


def test_first_step_of_best_path_gets_the_largest_weight():
    pl = random_graph_planner(7)
    q = pl._normalised(pl.log_phi(-1))
    _, w = pl.tables(-1, lookahead=3)
    n = pl.n_clusters
    Q = np.zeros((n, n))
    np.add.at(Q, (pl.t_from, pl.t_to), q)
    for k in range(n):
        a, b = pl.offsets[k], pl.offsets[k + 1]
        if b == a:
            continue
        # exhaustive: triplet t followed by the best 2-step cluster path
        best_t, best_p = None, -1
        for t in range(a, b):
            for path in itertools.product(range(n), repeat=2):
                prob, cur = q[t], pl.t_to[t]
                for nxt in path:
                    prob *= Q[cur, nxt]
                    cur = nxt
                prob *= pl.live[cur]
                if prob > best_p + 1e-15:
                    best_t, best_p = t, prob
        assert w[a:b].argmax() + a == best_t or np.isclose(w[best_t], w[a:b].max())


def test_dead_ends_are_never_entered():
    # clusters 0,1 cycle in clip 0; clip 1 enters cluster 2 then 3, which only occurs at the clip end
    clips = [(100, [(10, 0), (30, 1), (50, 0), (70, 1), (90, 0)]),
             (100, [(10, 0), (30, 2), (60, 3)])]
    pl = make_planner(clips)
    assert list(pl.live) == [True, True, False, False]
    st_ = pl.stream(seed=3)
    seen = set()
    for _ in range(500):
        pos, *_ = st_.next_segment()
        assert len(pos) > 0
        seen.add(int(pl.cut_cluster[st_.cut]))
    assert seen <= {0, 1}


def candle_planner(**kw):
    # one long clip: still(0) left(1) still right(2) still left still right ... cut points every 10 frames
    pattern = [0, 1, 0, 2] * 6
    labels = np.repeat(pattern, 60)
    cuts = []
    for f in range(5, len(labels) - 5, 10):
        lab = labels[f]
        cuts.append((f, int(lab * 2 + (f // 10) % 2)))
    return make_planner([(len(labels), cuts)], n_labels=3, frame_labels=labels, **kw), labels


@pytest.mark.parametrize("m", [1, 3])
def test_command_reaches_goal_through_the_neutral_state(m):
    pl, labels = candle_planner(lookahead=m)
    # start deep inside a 'right' stretch, request 'left': no direct right->left link exists
    start = int(np.flatnonzero((pl.frame_labels[pl.cut_frames] == 2))[2])
    st_ = pl.stream(seed=1, start_cut=start, command=1, lookahead=m)
    shown = []
    for _ in range(60):
        pos, *_ = st_.next_segment()
        shown.extend(labels[np.rint(pos).astype(int)].tolist())
        if shown[-1] == 1:
            break
    assert 1 in shown, "requested label never reached"
    first_left = shown.index(1)
    assert 0 in shown[:first_left], "went right -> left without the neutral state"


def test_lookahead_three_responds_no_slower_than_greedy_on_average():
    pl, labels = candle_planner()
    def mean_time(m):
        ts = []
        for seed in range(40):
            start = int(np.flatnonzero(pl.frame_labels[pl.cut_frames] == 2)[seed % 5])
            st_ = pl.stream(seed=seed, start_cut=start, command=1, lookahead=m)
            n = 0
            for _ in range(200):
                pos, *_ = st_.next_segment()
                lab = labels[np.rint(pos).astype(int)]
                if np.any(lab == 1):
                    n += int(np.argmax(lab == 1))
                    break
                n += len(pos)
            ts.append(n)
        return np.mean(ts)
    assert mean_time(3) <= mean_time(1) * 1.1


def test_same_seed_same_output_and_seeds_differ():
    pl, _ = candle_planner()
    a = pl.synthesize(2000, [(0, 1), (500, 2)], seed=5)
    b = pl.synthesize(2000, [(0, 1), (500, 2)], seed=5)
    c = pl.synthesize(2000, [(0, 1), (500, 2)], seed=6)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(a["pos"], c["pos"])


def test_synthesize_shapes_blends_and_clip_bounds():
    pl, _ = candle_planner(blend_frames=4)
    out = pl.synthesize(3000, seed=2)
    assert all(len(v) == 3000 for v in out.values())
    inb = ~np.isnan(out["prev_pos"])
    assert np.all((out["blend"] > 0) == inb)
    assert np.all((out["blend"] >= 0) & (out["blend"] < 1))
    # outside transitions playback is at the source rate: consecutive integer frames or a jump
    assert np.all(out["pos"] >= 0) and np.all(out["pos"] < len(pl.frame_labels))


def test_velocity_interpolation_warps_time_inside_the_blend_only():
    pl, labels = candle_planner(blend_frames=6)
    speed = np.random.default_rng(0).uniform(0.6, 1.8, len(labels))   # cut points move at different speeds
    pl2 = make_planner([(len(labels), [(int(f), int(c)) for f, c in zip(pl.cut_frames, pl.cut_cluster)])],
                       n_labels=3, frame_labels=labels, blend_frames=6, speed=speed)
    out = pl2.synthesize(4000, [(0, 1), (800, 2), (1600, 1)], seed=0)
    pos = out["pos"]
    frac = np.abs(pos - np.rint(pos)) > 1e-9
    assert frac.any(), "no time-warped frame although speeds differ"
    inb = ~np.isnan(out["prev_pos"])
    assert np.all(inb[frac]), "fractional source positions outside a transition"


# Cluster 0's only subsequence is the long 10 -> 300 of clip 0 (label 0); label 1 (clip 1) starts from
# cluster 2 at the earliest, i.e. after those 290 frames.  Cut point 3 is clip 1's first cut (cluster 2),
# from which a label-1 subsequence starts at once.
WP_LABELS = np.r_[np.zeros(400), np.ones(200)].astype(np.int32)
WP_CLIPS = [(400, [(10, 0), (300, 2), (350, 2)]), (200, [(10, 2), (40, 1), (70, 1), (100, 1), (130, 0)])]


def waypoint_planners(frame):
    """The planner over WP_CLIPS without waypoints, and with ``frame`` a waypoint of cut point 3."""
    without = make_planner(WP_CLIPS, n_labels=2, frame_labels=WP_LABELS)
    waypoint = np.full(600, -1)
    waypoint[without.cut_frames] = np.arange(len(without.cut_frames))
    waypoint[frame] = 3
    return without, make_planner(WP_CLIPS, n_labels=2, frame_labels=WP_LABELS, waypoint_cut=waypoint, exit_margin=5)


def test_waypoints_cut_a_long_subsequence_short_under_a_command():
    labels = WP_LABELS
    without, with_wp = waypoint_planners(150)

    def frames_to_label1(pl, seed):
        st_ = pl.stream(seed=seed, start_cut=0, command=1)
        n = 0
        for _ in range(50):
            pos, *_ = st_.next_segment()
            hit = np.flatnonzero(labels[np.rint(pos).astype(int)] == 1)
            if hit.size:
                return n + hit[0]
            n += len(pos)
        return n

    slow = [frames_to_label1(without, s) for s in range(20)]
    fast = [frames_to_label1(with_wp, s) for s in range(20)]
    assert max(fast) <= 150 and min(slow) >= 290
    # leaving early keeps the stream continuous: the exit frame is the last frame shown from clip 0
    st_ = with_wp.stream(seed=0, start_cut=0, command=1)
    pos, *_ = st_.next_segment()
    assert pos[-1] == 150 and st_.frame == 150 and st_.cut == 3


def test_interrupt_leaves_early_when_a_command_arrives_mid_segment():
    _, pl = waypoint_planners(200)
    st_ = pl.stream(seed=0, start_cut=0, command=-1)
    seg = st_.next_segment()                      # cluster 0 offers only the long 10 -> 300
    assert st_._last[:2] == (10, 300)
    st_.command = 1
    cut = st_.interrupt(50, seg)
    assert len(cut[0]) < len(seg[0]) and cut[0][-1] == 200
    assert st_.frame == 200 and st_.cut == 3
    np.testing.assert_array_equal(cut[0], seg[0][: len(cut[0])])   # what was planned before stays


@pytest.mark.parametrize("rest_shows_it", [False, True])
def test_interrupt_leaves_a_subsequence_whose_rest_does_not_show_the_label(rest_shows_it):
    """The long 10 -> 300 shows label 1 at its middle frame (155) only: a command for 1 after 50 frames
    leaves it at the waypoint (frame 200), since what is left of it mostly shows 0.  When the rest does
    show 1, it is kept."""
    labels = WP_LABELS.copy()
    labels[140:171] = 1
    if rest_shows_it:
        labels[60:300] = 1
    without = make_planner(WP_CLIPS, n_labels=2, frame_labels=labels)
    waypoint = np.full(600, -1)
    waypoint[without.cut_frames] = np.arange(len(without.cut_frames))
    waypoint[200] = 3
    pl = make_planner(WP_CLIPS, n_labels=2, frame_labels=labels, waypoint_cut=waypoint, exit_margin=5)
    st_ = pl.stream(seed=0, start_cut=0, command=-1)
    seg = st_.next_segment()
    assert st_._last[:2] == (10, 300) and pl.goal_time(1)[st_._last[2]] == 0     # it "shows" label 1
    st_.command = 1
    cut = st_.interrupt(50, seg)
    if rest_shows_it:
        assert len(cut[0]) == len(seg[0])
    else:
        assert cut[0][-1] == 200 and st_.cut == 3


def test_a_closed_set_of_clusters_cannot_trap_the_stream():
    # clusters 0 and 1 alternate in clip 0; clip 1 goes 0 -> 2 and then loops on 2 for ever (a trap:
    # endless, but 0 and 1 are never reachable again)
    clips = [(200, [(10, 0), (40, 1), (70, 0), (100, 1), (130, 0), (160, 1)]),
             (200, [(10, 0), (40, 2), (70, 2), (100, 2), (130, 2), (160, 2)])]
    pl = make_planner(clips)
    assert list(pl.live) == [True, True, False]
    st_ = pl.stream(seed=1)
    for _ in range(300):
        st_.next_segment()
        assert pl.cut_cluster[st_.cut] != 2


def test_label_share_by_hand_and_the_purer_subsequence_is_preferred_under_a_command():
    """Two clips, each cut at frames 0, 10, 20 into two subsequences from cluster 0 back to cluster 0.
    Label 1 covers clip a's first subsequence from frame 4 on (6 of 10 frames: its middle frame shows it)
    and clip b's first subsequence wholly.  Both 'show' label 1; with the share term the pure one is
    preferred by (1 / 0.6)^w, and without it (w = 0) the two weigh the same."""
    labels = np.zeros(60, np.int32)
    labels[4:10] = 1
    labels[30:40] = 1
    clips = [(30, [(0, 0), (10, 0), (20, 0)]), (30, [(0, 0), (10, 0), (20, 0)])]
    for w in (0.0, 3.0):
        pl = make_planner(clips, n_labels=2, frame_labels=labels, share_weight=w)
        share = pl.label_share(1)
        by_start = dict(zip(pl.cut_frames[pl.t_start].tolist(), share.tolist()))
        assert by_start == {0: 0.6, 10: 0.0, 30: 1.0, 40: 0.0}
        lp = dict(zip(pl.cut_frames[pl.t_start].tolist(), pl.log_phi(1).tolist()))
        assert lp[30] - lp[0] == pytest.approx(w * np.log(1 / 0.6))
        assert lp[10] == lp[40]                     # label 1 not shown: no share term, the goal time counts
