"""Pose-space PDF: the exact and the pruned paths against a plain-sum KDE oracle."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mimic.density import PoseDensity
from mimic.errors import MimicError


def oracle_log_pdf(Y, Q, alpha, exclude=None):
    """Plain sum of diagonal Gaussians, one per data point (eq. 2–3), in log space, no tricks.

    ``exclude(i_query) -> boolean mask of kernels to leave out``.
    """
    sd = alpha * Y.std(axis=0)
    out = []
    for k, q in enumerate(Q):
        z = (Y - q) / sd
        e = -0.5 * np.einsum("ij,ij->i", z, z)
        if exclude is not None:
            e = e[~exclude(k)]
        m = e.max()
        out.append(m + np.log(np.exp(e - m).sum()) - np.log(np.prod(np.sqrt(2 * np.pi) * sd)) - np.log(len(Y)))
    return np.array(out)


@pytest.fixture(autouse=True)
def always_prune(monkeypatch):
    """These tests are about the pruned path: small problems would otherwise take the exact sum."""
    import mimic.density

    monkeypatch.setattr(mimic.density, "EXACT_BELOW", 0)


def test_small_problems_take_the_exact_sum(monkeypatch):
    import mimic.density

    monkeypatch.setattr(mimic.density, "EXACT_BELOW", 1 << 24)
    rng = np.random.default_rng(5)
    Y = rng.normal(size=(400, 3))
    Q = rng.normal(size=(30, 3))
    d = PoseDensity(alpha=0.3, tolerance=0.05).fit(Y)
    calls = []
    monkeypatch.setattr(mimic.density, "_batch_task", lambda *a, **k: calls.append(1))   # the pruned path's task
    np.testing.assert_allclose(d.log_pdf(Q), oracle_log_pdf(Y, Q, 0.3), rtol=0, atol=1e-12)
    assert calls == [] and d.last_bound_ == 0.0          # exact, whatever tolerance was allowed


def loops(n=4000, seed=1):
    """A trajectory-like data set: noisy loops, the kind of data the model sees."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 40 * np.pi, n)
    return np.stack([np.cos(t), np.sin(t), np.sin(0.5 * t), 0.3 * np.cos(3 * t)], 1) + rng.normal(scale=0.05, size=(n, 4))


def test_exact_and_pruned_equal_the_plain_sum():
    rng = np.random.default_rng(0)
    Y = rng.normal(size=(120, 3)) * [3.0, 1.0, 0.5]
    Q = rng.normal(size=(15, 3))
    d = PoseDensity(alpha=0.25).fit(Y)
    ref = oracle_log_pdf(Y, Q, 0.25)
    np.testing.assert_allclose(d.log_pdf_exact(Q), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.log_pdf(Q), ref, rtol=0, atol=1e-12)
    assert d.last_bound_ == 0.0


def test_pruned_path_skips_far_kernels_and_stays_exact_on_trajectories():
    Y = loops()
    rng = np.random.default_rng(2)
    Q = Y[rng.choice(len(Y), 300, replace=False)] + rng.normal(scale=0.05, size=(300, 4))
    d = PoseDensity(alpha=0.25).fit(Y)
    groups = np.floor(np.arctan2(Q[:, 1], Q[:, 0]) * 4).astype(int)       # nearby queries together
    np.testing.assert_allclose(d.log_pdf(Q, groups), oracle_log_pdf(Y, Q, 0.25), rtol=0, atol=1e-12)


@pytest.mark.parametrize("tol", [0.1, 0.01, 1e-4])
def test_certified_tolerance_holds_and_is_reported(tol):
    Y = loops()
    rng = np.random.default_rng(3)
    Q = Y[rng.choice(len(Y), 200, replace=False)] + rng.normal(scale=0.1, size=(200, 4))
    d = PoseDensity(alpha=0.25, tolerance=tol).fit(Y)
    got = d.log_pdf(Q, np.floor(np.arctan2(Q[:, 1], Q[:, 0]) * 3).astype(int))
    ref = oracle_log_pdf(Y, Q, 0.25)
    assert d.last_bound_ == tol
    assert np.all(got <= ref + 1e-12)                       # leaving kernels out only lowers the sum
    assert np.max(ref - got) <= tol


@settings(max_examples=30, deadline=None)
@given(n=st.integers(5, 60), d=st.integers(1, 4), alpha=st.floats(0.05, 1.0), seed=st.integers(0, 10_000),
       n_groups=st.integers(1, 4))
def test_property_any_grouping_gives_the_exact_sum(n, d, alpha, seed, n_groups):
    rng = np.random.default_rng(seed)
    Y = rng.normal(size=(n, d)) * rng.uniform(0.1, 3.0, size=d)
    Q = rng.normal(size=(7, d))
    dens = PoseDensity(alpha=alpha).fit(Y)
    np.testing.assert_allclose(dens.log_pdf(Q, rng.integers(n_groups, size=7)), oracle_log_pdf(Y, Q, alpha),
                               rtol=0, atol=1e-10)


def test_leave_own_pass_out_matches_oracle():
    rng = np.random.default_rng(2)
    Y = np.cumsum(rng.normal(size=(300, 2)), axis=0) * 0.1
    group = np.repeat([0, 1, 2], 100)
    idx = np.array([5, 50, 99, 100, 150, 299])
    j = np.arange(300)

    def own_pass(k):
        i = idx[k]
        return (group == group[i]) & (np.abs(j - i) <= 4)

    ref = oracle_log_pdf(Y, Y[idx], 0.3, own_pass)
    for tol, qg in ((0.0, None), (0.0, np.array([0, 0, 1, 1, 2, 2])), (0.0, np.zeros(6, int))):
        d = PoseDensity(alpha=0.3, tolerance=tol).fit(Y)
        np.testing.assert_allclose(d.log_pdf_excluding(idx, group, window=4, query_groups=qg), ref,
                                   rtol=0, atol=1e-10)
    d = PoseDensity(alpha=0.3).fit(Y)
    np.testing.assert_allclose(d.log_pdf_excluding(idx, group, window=-1), oracle_log_pdf(Y, Y[idx], 0.3),
                               rtol=0, atol=1e-10)


def test_isolated_query_is_redone_until_certified():
    # one query far from every kernel: its nearest candidate lies outside the first reach
    Y = np.concatenate([np.random.default_rng(4).normal(size=(500, 2)), [[40.0, 40.0]]])
    Q = np.array([[0.0, 0.0], [0.1, 0.2], [20.0, 20.0]])
    d = PoseDensity(alpha=0.05).fit(Y)
    np.testing.assert_allclose(d.log_pdf(Q, np.zeros(3, int)), oracle_log_pdf(Y, Q, 0.05), rtol=0, atol=1e-10)


def test_denser_region_has_higher_density():
    rng = np.random.default_rng(3)
    Y = np.concatenate([rng.normal(0, 0.2, size=(500, 2)), rng.normal(5, 1.0, size=(50, 2))])
    d = PoseDensity().fit(Y)
    lp = d.log_pdf(np.array([[0.0, 0.0], [5.0, 5.0]]))
    assert lp[0] > lp[1]


@pytest.mark.parametrize("kw", [dict(alpha=0), dict(alpha=-1), dict(alpha=math.inf), dict(tolerance=-0.1),
                                dict(tolerance=math.nan)], ids=["alpha0", "alpha-neg", "alpha-inf", "tol-neg", "tol-nan"])
def test_bad_parameters(kw):
    with pytest.raises(MimicError):
        PoseDensity(**kw).fit(np.zeros((5, 2)) + np.arange(5)[:, None])


@pytest.mark.parametrize("tile_bytes", [1 << 12, 1 << 15])
@pytest.mark.parametrize("one_subgroup", [True, False])
def test_tiny_tiles_and_row_blocks_give_the_plain_sum(monkeypatch, tile_bytes, one_subgroup):
    """Tiles of a few kernels (gathered into a reused buffer), kernels of the query's own pass left
    out, and either one subgroup of every query (several blocks of rows, the last short) or the
    default subgroups, each with its own proper subset of candidates: every query gets the plain sum."""
    import mimic.density

    monkeypatch.setattr(mimic.density, "_TILE_BYTES", tile_bytes)
    monkeypatch.setattr(mimic.density, "EXACT_ROWS", 37)
    if one_subgroup:
        monkeypatch.setattr(mimic.density, "SUBGROUP", 50.0)
        monkeypatch.setattr(mimic.density, "LEVEL1", 50.0)
    seen = []
    real = mimic.density._subgroup_values
    monkeypatch.setattr(mimic.density, "_subgroup_values",
                        lambda Qw, index, rows, cols, *a, **k: (seen.append((len(rows), len(cols))),
                                                                real(Qw, index, rows, cols, *a, **k)))
    Y = loops(1500, seed=4)
    d = PoseDensity(alpha=0.25 if one_subgroup else 0.05).fit(Y)
    index = np.arange(0, 1500, 7)
    clip = np.arange(1500) // 500
    window = 5

    def own(k):
        i = index[k]
        return (clip == clip[i]) & (np.abs(np.arange(1500) - i) <= window)

    ref = oracle_log_pdf(Y, Y[index], d.alpha, exclude=own)
    np.testing.assert_allclose(d.log_pdf_excluding(index, clip, window, np.zeros(len(index), int)), ref,
                               rtol=0, atol=1e-10)
    if one_subgroup:
        assert max(r for r, _ in seen) > 37                       # several blocks of rows
    else:
        assert any(c < 1500 for _, c in seen)                     # candidates a proper subset of the kernels
    np.testing.assert_allclose(d._finish(d._exact(d.white_[index], None, index, clip, window)), ref,
                               rtol=0, atol=1e-10)


def test_exponents_far_below_the_largest_are_raised_to_the_floor_not_lost():
    """Queries at two far clusters: the far cluster's terms sit thousands of nats below the near one's
    (the floor of -500 acts on them), and the sum is still the plain one (what they add is under
    rounding); a query between the clusters gets both halves."""
    import mimic.density

    rng = np.random.default_rng(3)
    Y = np.concatenate([rng.normal(size=(200, 2)) * 0.1, rng.normal(size=(200, 2)) * 0.1 + [30.0, 0.0]])
    Q = np.array([[0.0, 0.0], [30.0, 0.0], [15.0, 0.0]])
    d = PoseDensity(alpha=0.05).fit(Y)
    w, q = d.white_, Q / d.bandwidth_
    e = -0.5 * ((q[:, None, :] - w[None]) ** 2).sum(-1)
    assert (e.max(1, keepdims=True) - e).max() > -2 * mimic.density.EXP_FLOOR    # the floor acts
    ref = oracle_log_pdf(Y, Q, 0.05)
    np.testing.assert_allclose(d.log_pdf_exact(Q), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.log_pdf(Q, np.array([0, 1, 2])), ref, rtol=0, atol=1e-12)


def test_the_kernels_shared_for_a_stage_are_released_when_a_task_fails():
    """A cluster's workers hold the kernels they built until the stage releases them: also when it fails."""
    from mimic.ops.parallel import LocalMapper

    class Failing(LocalMapper):
        def __init__(self):
            super().__init__(n_jobs=1)
            self.released = []

        def share_built(self, build, source, *args, local=None):
            return ("built", id(source))

        def release(self, value):
            self.released.append(value)

        def map(self, fn, items, **shared):
            raise RuntimeError("a worker died")

    rng = np.random.default_rng(0)
    Y = rng.normal(size=(3000, 4))
    d = PoseDensity().fit(Y)
    for call in (lambda m: d.log_pdf(Y[:50], mapper=m), lambda m: d.log_pdf_exact(Y[:50], mapper=m),
                 lambda m: d.log_pdf(np.repeat(Y, 3, axis=0)[:6000], mapper=m)):
        m = Failing()
        with pytest.raises(RuntimeError, match="a worker died"):
            call(m)
        assert m.released == [("built", id(d._source))]
