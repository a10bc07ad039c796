"""Large-N paths changed for bench_scale: the automatic Nc grid and the exact waypoint search."""
import numpy as np
import pytest

from mimic.segmentation import WAYPOINT_RADIUS, _medoid_grid, _waypoints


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


def test_waypoints_match_a_brute_force_oracle():
    rng = np.random.default_rng(0)
    # clustered points in 20-D, as pose space is: loops around a few centres plus noise
    centres = rng.normal(scale=5.0, size=(6, 20))
    Z = (centres[rng.integers(6, size=4000)] + rng.normal(size=(4000, 20))).astype(np.float32)
    cut = np.sort(rng.choice(4000, 300, replace=False))
    for theta_abs in (0.5, 3.0, 6.0, 50.0):                # from almost no waypoint to every frame one
        got = _waypoints(Z, cut, theta_abs)
        D = np.linalg.norm(Z[:, None, :].astype(np.float64) - Z[cut][None].astype(np.float64), axis=2)
        near = D.argmin(axis=1)
        want = np.where(D[np.arange(4000), near] < WAYPOINT_RADIUS * theta_abs, near, -1)
        want[cut] = np.arange(len(cut))
        np.testing.assert_array_equal(got, want)
    assert (_waypoints(Z, cut, 0.5) >= 0).sum() == len(cut)      # only the cut points themselves
    assert (_waypoints(Z, cut, 50.0) >= 0).all()
