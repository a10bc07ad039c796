"""Pose-space PDF: the kd-tree fast path against a brute-force KDE oracle."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mimic.density import PoseDensity
from mimic.errors import MimicError


def oracle_log_pdf(Y, Q, alpha):
    """Plain sum of diagonal Gaussians, one per data point (eq. 2–3), no tricks."""
    sd = alpha * Y.std(axis=0)
    out = []
    for q in Q:
        dens = 0.0
        for y in Y:
            z = (q - y) / sd
            dens += np.exp(-0.5 * z @ z) / np.prod(np.sqrt(2 * np.pi) * sd)
        out.append(np.log(dens / len(Y)))
    return np.array(out)


def test_all_neighbours_equals_exact_kde():
    rng = np.random.default_rng(0)
    Y = rng.normal(size=(120, 3)) * [3.0, 1.0, 0.5]
    Q = rng.normal(size=(15, 3))
    d = PoseDensity(alpha=0.25, n_neighbours=120).fit(Y)
    np.testing.assert_allclose(d.log_pdf(Q), oracle_log_pdf(Y, Q, 0.25), rtol=0, atol=1e-9)
    np.testing.assert_allclose(d.log_pdf_exact(Q), oracle_log_pdf(Y, Q, 0.25), rtol=0, atol=1e-9)


def test_kdtree_neighbours_approximate_exact_from_below():
    rng = np.random.default_rng(1)
    # a trajectory-like data set: noisy loops, the kind of data the model sees
    t = np.linspace(0, 40 * np.pi, 4000)
    Y = np.stack([np.cos(t), np.sin(t), np.sin(0.5 * t)], 1) + rng.normal(scale=0.05, size=(4000, 3))
    Q = Y[rng.choice(4000, 200, replace=False)] + rng.normal(scale=0.05, size=(200, 3))
    d = PoseDensity(alpha=0.25, n_neighbours=1000).fit(Y)
    fast, exact = d.log_pdf(Q), d.log_pdf_exact(Q)
    assert np.all(fast <= exact + 1e-12)          # a truncated sum of positive terms
    assert np.max(exact - fast) < 0.1             # ...that misses little


@settings(max_examples=25, deadline=None)
@given(n=st.integers(5, 40), d=st.integers(1, 4), alpha=st.floats(0.1, 1.0), seed=st.integers(0, 10_000))
def test_property_full_neighbourhood_is_exact(n, d, alpha, seed):
    rng = np.random.default_rng(seed)
    Y = rng.normal(size=(n, d))
    Q = rng.normal(size=(3, d))
    dens = PoseDensity(alpha=alpha, n_neighbours=n).fit(Y)
    np.testing.assert_allclose(dens.log_pdf(Q), oracle_log_pdf(Y, Q, alpha), atol=1e-8)


def test_leave_own_pass_out_matches_oracle():
    rng = np.random.default_rng(2)
    Y = np.cumsum(rng.normal(size=(300, 2)), axis=0) * 0.1
    group = np.repeat([0, 1, 2], 100)
    d = PoseDensity(alpha=0.3, n_neighbours=300).fit(Y)
    idx = np.array([5, 50, 150, 299])
    got = d.log_pdf_excluding(idx, group, window=4)
    sd = 0.3 * Y.std(axis=0)
    for i, g in zip(idx, got):
        j = np.arange(300)
        keep = ~((group == group[i]) & (np.abs(j - i) <= 4))
        z = (Y[keep] - Y[i]) / sd
        dens = np.exp(-0.5 * np.einsum("ij,ij->i", z, z)).sum() / np.prod(np.sqrt(2 * np.pi) * sd) / 300
        assert g == pytest.approx(np.log(dens), abs=1e-9)


def test_denser_region_has_higher_density():
    rng = np.random.default_rng(3)
    Y = np.concatenate([rng.normal(0, 0.2, size=(500, 2)), rng.normal(5, 1.0, size=(50, 2))])
    d = PoseDensity().fit(Y)
    lp = d.log_pdf(np.array([[0.0, 0.0], [5.0, 5.0]]))
    assert lp[0] > lp[1]


@pytest.mark.parametrize("kw", [dict(alpha=0), dict(alpha=-1), dict(n_neighbours=0)], ids=["alpha0", "alpha-neg", "nn0"])
def test_bad_parameters(kw):
    with pytest.raises(MimicError):
        PoseDensity(**kw).fit(np.zeros((5, 2)) + np.arange(5)[:, None])
