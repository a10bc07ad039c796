"""PCA pose space: energy criterion, invertibility, solvers agree."""
import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.posespace import PoseSpace


def test_energy_criterion_picks_the_smallest_d():
    rng = np.random.default_rng(0)
    sd = np.array([10.0, 5.0, 2.0, 1.0, 0.5])
    X = rng.normal(size=(5000, 5)) * sd
    ps = PoseSpace(energy=0.95).fit(X)
    lam = np.sort(X.var(axis=0, ddof=1))[::-1]
    cum = np.cumsum(lam) / lam.sum()
    assert ps.n_components_ == int(np.argmax(cum >= 0.95) + 1)
    np.testing.assert_allclose(ps.explained_variance_, lam[: ps.n_components_], rtol=0.05)


def test_full_energy_reconstructs_frames():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(200, 12)).astype(np.float32)
    ps = PoseSpace(energy=1.0).fit(X)
    np.testing.assert_allclose(ps.inverse_transform(ps.transform(X)), X, atol=1e-4)


@pytest.mark.slow
def test_randomized_solver_agrees_with_covariance_solver():
    rng = np.random.default_rng(2)
    B = rng.normal(size=(6, 300))
    X = rng.normal(size=(400, 6)) * [8, 6, 4, 3, 2, 1] @ B + rng.normal(scale=0.01, size=(400, 300))
    a = PoseSpace(energy=0.9, solver="covariance").fit(X)
    b = PoseSpace(energy=0.9, solver="randomized").fit(X)
    assert a.n_components_ == b.n_components_
    np.testing.assert_allclose(a.explained_variance_, b.explained_variance_, rtol=1e-3)
    # same subspace (signs may differ per axis)
    np.testing.assert_allclose(np.abs(a.components_ @ b.components_.T), np.eye(a.n_components_), atol=1e-3)


@pytest.mark.parametrize("energy", [0, 1.5, -0.2], ids=["zero", "above-one", "negative"])
def test_bad_energy(energy):
    with pytest.raises(MimicError):
        PoseSpace(energy=energy).fit(np.random.default_rng(0).normal(size=(10, 3)))


def test_identical_frames_are_an_error():
    with pytest.raises(MimicError):
        PoseSpace().fit(np.ones((10, 3)))


def test_gram_solver_agrees_with_covariance_solver_on_wide_data():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(80, 5)) * [9, 5, 3, 2, 1] @ rng.normal(size=(5, 600)) + rng.normal(scale=0.05, size=(80, 600))
    a = PoseSpace(energy=0.97, solver="covariance").fit(X)
    g = PoseSpace(energy=0.97, solver="gram").fit(X)
    assert a.n_components_ == g.n_components_
    assert g.total_variance_ == pytest.approx(a.total_variance_, rel=1e-6)   # float32 products
    np.testing.assert_allclose(g.explained_variance_, a.explained_variance_, rtol=1e-5)
    np.testing.assert_allclose(np.abs(a.components_ @ g.components_.T), np.eye(a.n_components_), atol=1e-6)
    np.testing.assert_allclose(np.abs(g.transform(X)), np.abs(a.transform(X)), atol=1e-3)


class CountingBlock:
    """A block that makes its rows only when asked (as a video range decodes), counting the passes."""

    def __init__(self, X, a, b, log):
        self.X, self.a, self.b, self.log = X, a, b, log

    def __array__(self, dtype=None, copy=None):
        self.log.append(self.a)
        out = self.X[self.a:self.b]
        return out if dtype is None else out.astype(dtype)


@pytest.mark.slow
def test_out_of_core_randomized_solver_matches_the_in_memory_fit():
    from mimic.ops.parallel import RowBlocks

    rng = np.random.default_rng(0)
    U = rng.normal(size=(3000, 30))
    W = rng.normal(size=(30, 6000)) * np.geomspace(10, 0.5, 30)[:, None]
    X = (U @ W + 0.1 * rng.normal(size=(3000, 6000)) + 5).astype(np.float32)
    ref = PoseSpace(energy=0.9).fit(X)                       # wide, few rows: the exact Gram solver
    log = []
    cuts = list(range(0, 3000, 700)) + [3000]
    blocks = RowBlocks([CountingBlock(X, a, b, log) for a, b in zip(cuts[:-1], cuts[1:])],
                       [b - a for a, b in zip(cuts[:-1], cuts[1:])], X.shape[1])
    ooc = PoseSpace(energy=0.9).fit(blocks)
    assert ooc.solver_ == "randomized" and ooc.n_components_ == ref.n_components_
    assert ooc.total_variance_ == pytest.approx(ref.total_variance_, rel=1e-6)   # the Gram solver sums float32 products
    np.testing.assert_allclose(ooc.explained_variance_, ref.explained_variance_, rtol=1e-4)
    cos = np.linalg.svd(ref.components_ @ ooc.components_.T, compute_uv=False)
    assert cos.min() > 0.9999
    # every block was made once per pass (mean; sums of squares; range + 2 power iterations + back
    # projection: 1 + 1 + 1 + 2·2 + 1 passes), never all at once
    assert len(log) == 8 * len(cuts[:-1]) and sorted(set(log)) == cuts[:-1]
    np.testing.assert_allclose(np.abs(ooc.transform(blocks)), np.abs(ref.transform(X)), rtol=1e-3, atol=1e-2)
