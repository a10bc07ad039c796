"""Tests of the c3d adapter: virtual markers made from the bundled BVH, written with ezc3d."""
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.formats import adapter_for_path
from mimic.formats.base import Source
from mimic.formats.bvh import forward_kinematics, read_bvh
from mimic.formats.c3d import C3DAdapter, read_c3d_points
from mimic.timeline import Timeline

ezc3d = pytest.importorskip("ezc3d")

DATA = Path(__file__).resolve().parents[2] / "src" / "mimic" / "data" / "cmu"
# Y-up BVH world -> Z-up marker file: (x, y, z) -> (x, -z, y)
M = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


def write_c3d(path, X, labels, rate, units="mm", residuals=None):
    """X: (N, M, 3) marker positions (NaN = missing); residuals (N, M), negative = missing."""
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [float(rate)]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c["parameters"]["POINT"]["UNITS"]["value"] = [units]
    d = np.ones((4, X.shape[1], X.shape[0]))
    d[:3] = X.transpose(2, 1, 0)
    c["data"]["points"] = d
    if residuals is not None:
        c["data"]["meta_points"] = {"residuals": residuals.T[None].astype(float),
                                    "camera_masks": np.zeros((7,) + residuals.T.shape, dtype=bool)}
    c.write(str(path))


@pytest.fixture(scope="module")
def markers():
    skel, ch, ft = read_bvh(DATA / "02_01.bvh")
    P = forward_kinematics(skel, ch)  # (86, 31, 3) Y-up
    return P @ M.T, [f"m_{n}" for n in skel.names], 1.0 / ft, P


def timeline(fs, pos, prev=None, blend=None):
    pos = np.asarray(pos, dtype=np.float64)
    T = len(pos)
    return Timeline(fps=fs.fps, pos=pos, prev_pos=np.full(T, np.nan) if prev is None else np.asarray(prev, float),
                    blend=np.zeros(T, np.float32) if blend is None else np.asarray(blend, np.float32),
                    cluster=np.zeros(T, np.int32), label=np.zeros(T, np.int32), command=-np.ones(T, np.int32),
                    label_names=list(fs.label_names), clip_names=list(fs.clip_names),
                    clip_starts=fs.clip_starts, clip_stops=fs.clip_stops)


def test_read_features_and_rate(markers, tmp_path):
    X, labels, rate, P = markers
    p = tmp_path / "walk.c3d"
    write_c3d(p, X, labels, rate)
    assert isinstance(adapter_for_path(p), C3DAdapter)
    fs = C3DAdapter().read(p)
    n, m = X.shape[:2]
    assert fs.format == "c3d" and np.isclose(fs.fps, rate) and fs.n_frames == n
    assert fs.clip_names == ["walk"] and fs.label_names == ["walk"] and np.all(fs.labels == 0)
    assert fs.features.shape == (n, 3 * m + 2) and fs.features.dtype == np.float32
    # positions relative to the centroid, in the Y-up analysis frame = the BVH's own frame
    rel = P - P.mean(axis=1, keepdims=True)
    assert np.allclose(fs.features[:, :3 * m].reshape(n, m, 3), rel, atol=1e-3)
    cen = P.mean(axis=1)
    v = np.gradient(cen[:, [0, 2]], axis=0) * rate
    assert np.allclose(fs.features[:, 3 * m:], v * 0.1, atol=1e-3)
    assert np.allclose(fs.speed, np.hypot(v[:, 0], v[:, 1]), rtol=1e-3, atol=1e-2)
    assert fs.source_meta["labels"] == labels and fs.source_meta["units"] == "mm"
    # up="y": the file is taken as it is
    fy = C3DAdapter().read(p, up="y")
    assert np.allclose(fy.features[:, :3 * m].reshape(n, m, 3), (X - X.mean(1, keepdims=True)), atol=1e-3)
    # resampling picks frames
    f15 = C3DAdapter().read(p, fps=rate / 2)
    assert f15.n_frames == (n + 1) // 2 and np.isclose(f15.fps, rate / 2)


def test_missing_markers_are_interpolated_or_dropped(markers, tmp_path):
    X, labels, rate, P = markers
    Xm = X.copy()
    Xm[10:14, 3] = np.nan  # a gap: filled linearly
    Xm[:, 5] = np.nan  # never seen: dropped
    res = np.zeros(X.shape[:2])
    res[20:22, 7] = -1  # flagged missing by a negative residual
    p = tmp_path / "gaps.c3d"
    write_c3d(p, Xm, labels, rate, residuals=res)
    pts, missing, r, lab, units = read_c3d_points(p)
    assert missing[10:14, 3].all() and missing[:, 5].all() and missing[20:22, 7].all()
    assert missing.sum() == 4 + X.shape[0] + 2
    fs = C3DAdapter().read(p)
    kept = fs.source_meta["kept"]
    assert 5 not in kept and len(kept) == X.shape[1] - 1
    assert fs.features.shape[1] == 3 * len(kept) + 2 and np.all(np.isfinite(fs.features))
    Y = X[:, kept] @ M  # back in the analysis frame
    filled = fs.source["rel"] + fs.source["centroid"][:, None, :]
    lin = Y[9, 3] + (Y[14, 3] - Y[9, 3]) * (np.arange(1, 5) / 5)[:, None]
    assert np.allclose(filled[10:14, 3], lin, atol=1e-3)
    assert np.allclose(filled[:10], Y[:10], atol=1e-3)
    # nothing left at all
    q = tmp_path / "empty.c3d"
    write_c3d(q, np.full_like(X[:5], np.nan), labels, rate)
    with pytest.raises(MimicError, match="every marker is missing"):
        C3DAdapter().read(q)


def test_render_round_trip_with_ezc3d(markers, tmp_path):
    X, labels, rate, P = markers
    Xm = X.copy()
    Xm[:, 5] = np.nan
    p = tmp_path / "walk.c3d"
    write_c3d(p, Xm, labels, rate)
    fs = C3DAdapter().read(p)
    n = fs.n_frames
    out = tmp_path / "out.c3d"
    C3DAdapter().render(Source.of(fs), timeline(fs, np.arange(n)), out)
    c = ezc3d.c3d(str(out))
    assert list(c["parameters"]["POINT"]["LABELS"]["value"]) == labels
    assert np.isclose(c["parameters"]["POINT"]["RATE"]["value"][0], rate)
    back = c["data"]["points"][:3].transpose(2, 1, 0)
    assert back.shape == X.shape
    keep = [i for i in range(len(labels)) if i != 5]
    assert np.allclose(back[:, keep], X[:, keep], atol=1e-3)  # straight playback: the source markers
    assert np.all(np.isnan(back[:, 5]))  # the dropped marker is written as missing


def test_render_jump_keeps_centroid_moving(markers, tmp_path):
    X, labels, rate, P = markers
    p = tmp_path / "walk.c3d"
    write_c3d(p, X, labels, rate)
    fs = C3DAdapter().read(p)
    n = fs.n_frames
    # end of the walk, then back to the start with a short blended transition
    L = 5
    pos = np.concatenate([np.arange(n), np.arange(n)]).astype(float)
    prev = np.full(pos.size, np.nan)
    blend = np.zeros(pos.size)
    prev[n:n + L] = n - 1  # hold the last frame while blending out of it
    blend[n:n + L] = 1 - (np.arange(L) + 1) / (L + 1)
    out = tmp_path / "jump.c3d"
    C3DAdapter().render(Source.of(fs), timeline(fs, pos, prev, blend), out)
    back = ezc3d.c3d(str(out))["data"]["points"][:3].transpose(2, 1, 0) @ M  # Y-up
    cen = back.mean(axis=1)
    src = P.mean(axis=1)
    step = np.linalg.norm(np.diff(cen[:, [0, 2]], axis=0), axis=1)
    src_step = np.linalg.norm(np.diff(src[:, [0, 2]], axis=0), axis=1)
    assert step.max() <= 1.5 * src_step.max()
    assert np.linalg.norm(cen[n, [0, 2]] - src[0, [0, 2]]) > 10 * src_step.max()  # no teleport
    # the blended frame lies between the two source poses (relative to the centroid)
    rel = back - cen[:, None]
    rs = P - src[:, None]
    mid = rel[n + 2]
    w = blend[n + 2]
    assert np.allclose(mid, w * rs[n - 1] + (1 - w) * rs[2], atol=1e-3)


def test_check_compatible(markers, tmp_path):
    X, labels, rate, P = markers
    write_c3d(tmp_path / "a.c3d", X, labels, rate)
    write_c3d(tmp_path / "b.c3d", X[:40], labels, rate)
    write_c3d(tmp_path / "c.c3d", X[:, :-1], labels[:-1], rate)
    ad = C3DAdapter()
    a, b, c = (ad.read(tmp_path / f"{k}.c3d") for k in "abc")
    ad.check_compatible([a, b])
    with pytest.raises(MimicError, match=r"a\.c3d and c\.c3d have different marker sets \(markers differ: "):
        ad.check_compatible([a, c])
    dead = X.copy()
    dead[:, -1] = np.nan                                  # the last marker is named but never seen
    write_c3d(tmp_path / "d.c3d", dead, labels, rate)
    with pytest.raises(MimicError, match=rf"a\.c3d and d\.c3d have different marker sets \({labels[-1]} has no "
                                         r"data in d\.c3d\)"):
        ad.check_compatible([a, ad.read(tmp_path / "d.c3d")])
    write_c3d(tmp_path / "e.c3d", np.concatenate([dead[:, :-2], dead[:, -1:]], axis=1), list(labels[:-2]) + list(labels[-1:]),
              rate)                                       # and one not named at all
    with pytest.raises(MimicError, match=rf"\({labels[-1]} has no data in e\.c3d; markers differ: {labels[-2]}\)"):
        ad.check_compatible([a, ad.read(tmp_path / "e.c3d")])


def test_corrupt_files_raise_mimic_error(markers, tmp_path):
    X, labels, rate, P = markers
    good = tmp_path / "good.c3d"
    write_c3d(good, X, labels, rate)
    raw = good.read_bytes()
    cases = {
        "random.c3d": bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8)),
        "truncated.c3d": raw[: len(raw) // 2],
        "header_only.c3d": raw[:600],
        "tiny.c3d": b"\x02\x50",
        "text.c3d": b"HIERARCHY\n" * 100,
    }
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(MimicError, match=name.replace(".", r"\.")) as info:
            C3DAdapter().read(p)
        assert "\n" not in str(info.value)
    with pytest.raises(MimicError, match="cannot read"):
        C3DAdapter().read(tmp_path / "missing.c3d")
    with pytest.raises(MimicError, match="up axis"):
        C3DAdapter().read(good, up="w")
