"""Segmentation: cut points, thinning, pruning, mirrored poses, CLARA path, θ scale."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mimic.dynamics import augment_with_velocity
from mimic.errors import MimicError
from mimic.segmentation import WAYPOINT_RADIUS, _cut_points, _medoid_grid, _waypoints, segment


def loops(n_loops=6, per=60, noise=0.01, seed=0, phase=0.0):
    rng = np.random.default_rng(seed)
    t = np.arange(n_loops * per) * 2 * np.pi / per + phase
    Y = np.stack([np.cos(t), np.sin(t)], 1) + rng.normal(scale=noise, size=(len(t), 2))
    return Y


def test_one_cut_point_per_pass_through_a_medoid_ball():
    # a circle walked 6 times from angle pi; one "medoid" at angle 0 -> exactly one cut point per lap
    Y = loops(phase=np.pi)
    n = len(Y)
    near_idx = np.zeros(n, int)
    near_dist = np.linalg.norm(Y - [1.0, 0.0], axis=1)
    cf, cc, cd = _cut_points(near_idx, near_dist, np.array([0]), np.zeros(n, int),
                             theta_abs=0.3, min_gap=1, min_cluster_size=1)
    assert len(cf) == 6
    assert np.all(np.abs((cf % 60) - 30) <= 1)   # at the lap's closest frame (angle 0)


def test_min_gap_thins_close_cut_points_keeping_the_closer():
    n = 40
    near_dist = np.full(n, 1.0)
    near_dist[[10, 13, 30]] = [0.05, 0.01, 0.02]
    cf, cc, cd = _cut_points(np.zeros(n, int), near_dist, np.array([0]), np.zeros(n, int),
                             theta_abs=0.1, min_gap=5, min_cluster_size=1)
    assert list(cf) == [13, 30]


def test_sparse_clusters_are_pruned():
    n = 60
    near_idx = np.zeros(n, int)
    near_idx[40:] = 1
    near_dist = np.full(n, 1.0)
    near_dist[[5, 25, 45]] = 0.0          # medoid 0 gets two cut points, medoid 1 only one
    cf, cc, _ = _cut_points(near_idx, near_dist, np.array([0, 1]), np.zeros(n, int),
                            theta_abs=0.1, min_gap=1, min_cluster_size=2)
    assert list(cf) == [5, 25] and list(cc) == [0, 0]


def test_cut_points_never_span_clips():
    n = 20
    near_dist = np.zeros(n)               # every frame inside: runs must still break at the clip boundary
    clip = np.repeat([0, 1], 10)
    cf, _, _ = _cut_points(np.zeros(n, int), near_dist, np.array([0]), clip,
                           theta_abs=0.1, min_gap=1, min_cluster_size=1)
    assert len(cf) == 2 and cf[0] < 10 <= cf[1]


def test_velocity_separates_mirrored_passes():
    # a figure-eight-like path crossing the same pose in opposite directions:
    # x = sin(t), y = sin(2t): at t=0 and t=pi the pose is (0,0) but the motion is mirrored
    t = np.arange(0, 8 * np.pi, 2 * np.pi / 80)
    Y = np.stack([np.sin(t), np.sin(2 * t)], 1)
    Z, _ = augment_with_velocity(Y, np.array([0]), np.array([len(Y)]), weight=1.0)
    forward = np.argmin(np.linalg.norm(Y[:80] - 0, axis=1) + (np.cos(t[:80]) < 0))    # t≈0, moving +x
    backward = forward + 40                                                         # t≈pi, moving −x
    assert np.linalg.norm(Y[forward] - Y[backward]) < 1e-6
    assert np.linalg.norm(Z[forward] - Z[backward]) > 0.5


def test_segment_end_to_end_is_scale_invariant_and_seeded():
    Y = loops(n_loops=10, per=50)
    cs, ce = np.array([0]), np.array([len(Y)])
    a = segment(Y, cs, ce, n_medoids=12, theta=0.1, seed=3, min_gap=3)
    b = segment(Y * 100.0, cs, ce, n_medoids=12, theta=0.1, seed=3, min_gap=3)
    c = segment(Y, cs, ce, n_medoids=12, theta=0.1, seed=3, min_gap=3)
    np.testing.assert_array_equal(a.cut_frames, b.cut_frames)
    np.testing.assert_array_equal(a.cut_frames, c.cut_frames)
    assert b.theta_abs == pytest.approx(100 * a.theta_abs)
    # every cut point lies within theta of its cluster's medoid ball
    assert np.all(a.cut_dist < a.theta_abs)


@pytest.mark.slow
def test_sampled_fasterpam_costs_within_a_few_per_cent_of_fasterpam_on_every_frame():
    import kmedoids

    from mimic.ops.parallel import LocalMapper
    from mimic.segmentation import _Medoids, _pairwise

    rng = np.random.default_rng(0)
    Y = np.concatenate([rng.normal(c, 0.3, size=(1200, 3)) for c in np.eye(3) * 5]).astype(np.float32)
    Y = Y[rng.permutation(len(Y))]
    km = _Medoids(Y, 0, [12])
    assert km.method == "fasterpam(stratified sample of 1000 of 3600 frames)"
    med = km.find_all([12], LocalMapper())[0]
    full = np.asarray(kmedoids.fasterpam(_pairwise(Y), 12, max_iter=100, init="random", random_state=0,
                                         n_cpu=1).medoids, dtype=np.int64)
    cost = lambda m: np.linalg.norm(Y[:, None] - Y[m][None], axis=2).min(1).sum()  # noqa: E731
    assert len(np.unique(med)) == 12 and cost(med) <= 1.05 * cost(full)
    assert "sample of 1000 of 3600" in segment(Y, np.array([0]), np.array([len(Y)]), n_medoids=12, theta=0.2,
                                               seed=0).report["k_medoids"]


def test_strata_draw_one_frame_from_each_stretch():
    from mimic.segmentation import _strata

    rng = np.random.default_rng(1)
    for n, s in ((10, 3), (1000, 7), (3324, 1000), (5, 9)):
        idx = _strata(n, s, rng)
        assert len(idx) == min(n, s) and np.all(np.diff(idx) > 0) and idx[0] >= 0 and idx[-1] < n
        if s < n:
            edges = np.linspace(0, n, s + 1)
            assert np.all((idx >= np.floor(edges[:-1])) & (idx < np.ceil(edges[1:])))


def test_auto_reports_its_choice_and_connects_all_labels():
    Y = np.concatenate([loops(8, 40, seed=1), loops(8, 40, seed=2) * 1.2])
    labels = np.repeat([0, 1], 320)
    seg = segment(Y, np.array([0, 320]), np.array([320, 640]), labels, fps=30, seed=0, min_gap=4)
    assert seg.report["auto_theta"] and seg.report["auto_medoids"]
    assert seg.report["labels_covered"] == 2
    assert seg.report["coverage"] >= 0.9
    assert len(seg.report["tries"]) >= 2


@pytest.mark.parametrize("kw", [dict(n_medoids=1), dict(n_medoids=10_000), dict(theta=-0.1), dict(theta="big"),
                                dict(n_medoids="many")], ids=["k1", "k-too-many", "theta-neg", "theta-word", "k-word"])
def test_bad_parameters(kw):
    Y = loops()
    with pytest.raises(MimicError):
        segment(Y, np.array([0]), np.array([len(Y)]), **kw)


# --------------------------------------------------------------------------- large-N paths (bench_scale)

@pytest.mark.parametrize("n", [100, 3324, 10_000, 100_000, 1_000_000, 10_000_000])
def test_medoid_grid_stays_a_real_grid_below_the_clara_sample(n):
    ks = _medoid_grid(n)
    assert 2 <= len(ks) <= 5 and np.all(np.diff(ks) > 0)
    assert ks[0] >= 8 and ks[-1] <= 300           # never near the 5000-frame CLARA sample
    if n >= 10_000:
        assert list(ks) == [50, 78, 122, 192, 300]


def test_medoid_grid_is_unchanged_for_small_sets():
    # the original rule n/200 .. n/8 (at most 300) below 10k frames
    for n in (500, 3324, 9_999):
        lo, hi = max(8, round(n / 200)), max(max(8, round(n / 200)) + 1, min(n // 8, 300))
        np.testing.assert_array_equal(_medoid_grid(n), np.unique(np.round(np.geomspace(lo, hi, 5)).astype(int)))


@pytest.mark.slow
def test_waypoints_match_a_brute_force_oracle():
    rng = np.random.default_rng(0)
    # clustered points in 20-D, as pose space is: loops around a few centres plus noise
    centres = rng.normal(scale=5.0, size=(6, 20))
    Z = (centres[rng.integers(6, size=4000)] + rng.normal(size=(4000, 20))).astype(np.float32)
    cut = np.sort(rng.choice(4000, 300, replace=False))
    # each frame's cluster: its nearest centre, one cluster pruned (-1: no waypoint there)
    cluster = np.linalg.norm(Z[:, None, :] - centres[None].astype(np.float32), axis=2).argmin(axis=1)
    cluster[cluster == 5] = -1
    cut = cut[cluster[cut] >= 0]
    for theta_abs in (0.5, 3.0, 6.0, 50.0):                # from almost no waypoint to every frame one
        got = _waypoints(Z, cut, theta_abs, cluster, cluster[cut])
        D = np.linalg.norm(Z[:, None, :].astype(np.float64) - Z[cut][None].astype(np.float64), axis=2)
        D[cluster[:, None] != cluster[cut][None, :]] = np.inf        # only cut points of the frame's own cluster
        near = D.argmin(axis=1)
        want = np.where(D[np.arange(4000), near] < WAYPOINT_RADIUS * theta_abs, near, -1)
        want[cut] = np.arange(len(cut))
        # the same waypoint, or (a float32 near-tie) another cut point at the same distance
        assert np.array_equal(got >= 0, want >= 0)
        diff = np.flatnonzero(got != want)
        assert len(diff) <= 2
        np.testing.assert_allclose(D[diff, got[diff]], D[diff, want[diff]], rtol=1e-5)
        # the skip of frames far from their medoid is exact: medoids = the centres, cut points within θ of them
        near = np.linalg.norm(Z[:, None, :].astype(np.float64) - centres[None], axis=2).min(axis=1)
        inside = near[cut] < theta_abs
        got2 = _waypoints(Z, cut[inside], theta_abs, cluster, cluster[cut[inside]], near_dist=near)
        np.testing.assert_array_equal(got2, _waypoints(Z, cut[inside], theta_abs, cluster, cluster[cut[inside]]))
    assert (_waypoints(Z, cut, 0.5, cluster, cluster[cut]) >= 0).sum() == len(cut)   # only the cut points
    assert (_waypoints(Z, cut, 50.0, cluster, cluster[cut]) >= 0).sum() == (cluster >= 0).sum()


# --------------------------------------------------------------------------- the smoothness budget of θ

def test_smoothness_budget_and_largest_jump_by_hand():
    from mimic.segmentation import DECAY_SLOPE, largest_jump, smoothness_budget

    Z = np.zeros((21, 2))
    Z[:, 0] = np.arange(21) * 0.5                     # every step 0.5 (p99 step 0.5)
    assert smoothness_budget(Z, [0], [21], blend_frames=6) == pytest.approx(0.5 * 6 / DECAY_SLOPE)
    # two clips: the step across the clip boundary does not count
    Z2 = np.concatenate([Z, Z + 100.0])
    assert smoothness_budget(Z2, [0, 21], [21, 42], blend_frames=6) == pytest.approx(0.5 * 6 / DECAY_SLOPE)
    cut = np.array([0, 4, 10, 20])
    cl = np.array([0, 0, 1, 1])                        # cluster 0: 0 and 2 apart; cluster 1: 5 apart
    assert largest_jump(Z, cut, cl) == pytest.approx(5.0)
    assert largest_jump(Z, cut[:1], cl[:1]) == 0.0


def test_automatic_theta_keeps_to_the_budget_and_reports_it():
    Y = np.concatenate([loops(8, 40, seed=1), loops(8, 40, seed=2) * 1.2])
    labels = np.repeat([0, 1], 320)
    cs, ce = np.array([0, 320]), np.array([320, 640])
    free = segment(Y, cs, ce, labels, fps=30, seed=0, min_gap=4, n_medoids=12)
    assert free.report["max_jump"] is None and free.report["jump"] > 0
    budget = 0.5 * free.report["jump"]
    tight = segment(Y, cs, ce, labels, fps=30, seed=0, min_gap=4, n_medoids=12, max_jump=budget)
    assert tight.report["max_jump"] == pytest.approx(budget)
    assert tight.report["jump"] <= budget and tight.theta < free.theta
    assert all(t["within_budget"] == (t["jump"] <= budget) for t in tight.report["tries"])


def test_largest_jump_in_blocks_and_with_a_limit_agrees_with_the_brute_force():
    from mimic.segmentation import largest_jump

    rng = np.random.default_rng(3)
    Z = rng.normal(size=(300, 5))
    cut = np.sort(rng.choice(300, 120, replace=False))
    cl = rng.integers(0, 4, size=120)
    brute = max(np.linalg.norm(Z[cut[cl == k]][:, None] - Z[cut[cl == k]][None], axis=2).max() for k in range(4))
    assert largest_jump(Z, cut, cl, block=7) == pytest.approx(brute, rel=1e-9)
    assert largest_jump(Z, cut, cl, limit=10 * brute) == pytest.approx(brute, rel=1e-9)
    low = largest_jump(Z, cut, cl, limit=0.5 * brute, block=3)        # stops at the first pair over the limit
    assert 0.5 * brute < low <= brute * (1 + 1e-9)


def _thin_oracle(cand, near_dist, clip_of, clip_starts, clip_stops, min_gap):
    """The min-gap thinning written plainly: every candidate in order of distance, kept if no kept one is near."""
    taken = np.zeros(len(clip_of), dtype=bool)
    keep = []
    for i in cand[np.argsort(near_dist[cand], kind="stable")]:
        c = clip_of[i]
        a, b = max(int(clip_starts[c]), i - min_gap + 1), min(int(clip_stops[c]), i + min_gap)
        if not taken[a:b].any():
            taken[i] = True
            keep.append(i)
    return np.sort(np.asarray(keep, dtype=np.int64))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 9))
def test_cut_point_thinning_matches_the_plain_greedy(seed, min_gap):
    from mimic.segmentation import _cut_points

    rng = np.random.default_rng(seed)
    n = 400
    clip_starts, clip_stops = np.array([0, 150, 260]), np.array([150, 260, 400])
    clip_of = np.repeat(np.arange(3), clip_stops - clip_starts)
    near_idx = rng.integers(0, 4, n)
    near_dist = rng.random(n)
    theta = 0.6
    cf, cc, cd = _cut_points(near_idx, near_dist, np.arange(4), clip_of, theta, min_gap, min_cluster_size=1)
    # the runs' closest frames, then the oracle's thinning
    inside = near_dist < theta
    brk = np.ones(n, dtype=bool)
    brk[1:] = ~inside[1:] | ~inside[:-1] | (near_idx[1:] != near_idx[:-1]) | (clip_of[1:] != clip_of[:-1])
    run = np.cumsum(brk) - 1
    best = {}
    for i in np.flatnonzero(inside):
        if run[i] not in best or near_dist[i] < near_dist[best[run[i]]]:
            best[run[i]] = i
    want = _thin_oracle(np.array(sorted(best.values())), near_dist, clip_of, clip_starts, clip_stops, min_gap)
    np.testing.assert_array_equal(cf, want)
    np.testing.assert_array_equal(cc, near_idx[want])
