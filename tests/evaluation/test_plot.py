"""Figures of mimic.evaluation.plot: legends outside the data, whole-number ticks on counts, formats and dpi."""
import pytest

pytest.importorskip("matplotlib")

from fixture_models import styles_model  # noqa: E402
from mimic.errors import MimicError  # noqa: E402
from mimic.evaluation import plot as mp  # noqa: E402


@pytest.fixture(scope="module")
def model():
    return styles_model()


@pytest.fixture(scope="module")
def timeline(model):
    return model.synthesize(30.0, [(2.0, "b"), (9.0, "c"), (17.0, "a"), (24.0, "b")], seed=2)


@pytest.fixture(scope="module")
def figs(model, timeline):
    out = {"pose": mp.pose_space_figure(model), "distance": mp.medoid_distance_figure(model),
           "transition": mp.transition_figure(model), "responsiveness": mp.responsiveness_figure(model, timeline)}
    for fig in out.values():
        fig.canvas.draw()
    return out


def test_legends_sit_outside_every_axes(figs):
    for name, fig in figs.items():
        r = fig.canvas.get_renderer()
        for ax in fig.axes:
            assert ax.get_legend() is None, name                       # no legend inside an axes
        for leg in fig.legends:
            lb = leg.get_window_extent(r)
            for ax in fig.axes:
                if ax.get_label() == "<colorbar>":
                    continue
                ab = ax.get_window_extent(r)
                assert not lb.overlaps(ab), (name, lb, ab)
        if name != "transition":
            assert fig.legends, name


def test_count_axes_have_whole_number_ticks(figs):
    for name, axis in (("responsiveness", "y"), ("transition", "x"), ("transition", "y")):
        ax = figs[name].axes[0]
        ticks = (ax.get_yticks() if axis == "y" else ax.get_xticks())
        lo, hi = (ax.get_ylim() if axis == "y" else ax.get_xlim())
        shown = [t for t in ticks if min(lo, hi) - 1e-9 <= t <= max(lo, hi) + 1e-9]
        assert shown and all(float(t).is_integer() for t in shown), (name, axis, shown)


@pytest.mark.slow
@pytest.mark.parametrize("fmt,magic", [("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_formats_dpi_and_repeatable_bytes(model, timeline, tmp_path, fmt, magic):
    a = mp.plot_model(model, tmp_path / "a", timeline, fmt=fmt)
    b = mp.plot_model(model, tmp_path / "b", timeline, fmt=fmt)
    assert [p.name for p in a] == [f"{n}.{fmt}" for n in ("pose_space", "distance_to_medoid", "transition_matrix",
                                                            "responsiveness")]
    for p, q in zip(a, b):
        assert p.read_bytes()[:len(magic)] == magic
        assert p.read_bytes() == q.read_bytes()
    if fmt == "png":
        from PIL import Image

        hi = mp.plot_model(model, tmp_path / "hi", None, fmt="png", dpi=220)
        w1 = Image.open(a[2]).size[0]
        w2 = Image.open(hi[2]).size[0]
        assert abs(w2 / w1 - 2.0) < 0.02


@pytest.mark.slow
def test_bad_format_and_dpi(model, tmp_path, cli):
    with pytest.raises(MimicError, match="--format"):
        mp.plot_model(model, tmp_path, fmt="jpeg")
    for bad in (0, 5000, 1.5):
        with pytest.raises(MimicError, match="--dpi"):
            mp.plot_model(model, tmp_path, dpi=bad)
    model.save(tmp_path / "m.npz")
    r = cli("plot", tmp_path / "m.npz", "--out", tmp_path / "p", "--format", "gif")
    assert r.returncode == 2 and "--format" in r.stderr and not (tmp_path / "p").exists()
    r = cli("plot", tmp_path / "m.npz", "--out", tmp_path / "p", "--format", "svg", "--dpi", "90")
    assert r.returncode == 0, r.stderr
    assert sorted(p.suffix for p in (tmp_path / "p").iterdir()) == [".svg"] * 3
