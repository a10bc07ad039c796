"""Tests of the BVH parser/writer, forward kinematics and the bvh adapter's read/render."""
import math
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.formats import adapter_for_name, adapter_for_path
from mimic.formats.base import Source
from mimic.formats.bvh import (BVHAdapter, Skeleton, forward_kinematics, format_fixed6, frame_time_for, parse_bvh,
                               read_bvh, render_channels, resample_indices, write_bvh)
from mimic.ops import rotations as rot
from mimic.timeline import Timeline

FIX = Path(__file__).parents[1] / "fixtures"
DATA = Path(__file__).resolve().parents[2] / "src" / "mimic" / "data" / "cmu"
TINY = FIX / "tiny.bvh"
ODD = FIX / "odd.bvh"
WALK = DATA / "142_02.bvh"


from oracles import Rx, Ry, Rz  # noqa: E402


def timeline(fs, pos, prev=None, blend=None, fps=None):
    pos = np.asarray(pos, dtype=np.float64)
    T = len(pos)
    return Timeline(fps=fs.fps if fps is None else fps, pos=pos,
                    prev_pos=np.full(T, np.nan) if prev is None else np.asarray(prev, dtype=np.float64),
                    blend=np.zeros(T, np.float32) if blend is None else np.asarray(blend, dtype=np.float32),
                    cluster=np.zeros(T, np.int32), label=np.zeros(T, np.int32), command=-np.ones(T, np.int32),
                    label_names=list(fs.label_names), clip_names=list(fs.clip_names),
                    clip_starts=fs.clip_starts, clip_stops=fs.clip_stops)


@pytest.fixture(scope="module")
def walk():
    return BVHAdapter().read(WALK)


# ----------------------------------------------------------------- parsing and FK

def test_tiny_parse_hierarchy():
    skel, ch, ft = read_bvh(TINY)
    assert skel.names == ["Hips", "Spine", "Head", "Leg"]
    assert skel.parents == [-1, 0, 1, 0]
    assert np.array_equal(skel.offsets, [[1, 2, 3], [0, 5, 0], [0, 3, 0], [2, 0, 0]])
    assert skel.channels[1] == ["Xrotation", "Yrotation", "Zrotation"]
    assert [skel.rotation_order(j) for j in range(4)] == ["ZYX", "XYZ", "ZXY", "ZYX"]
    assert skel.end_parents == [2, 3]
    assert np.array_equal(skel.end_offsets, [[0, 1, 0], [0, -4, 0]])
    assert ch.shape == (5, 15) and ft == 0.1
    assert ch[3, 6] == 3.0 and ch[4, 4] == 90.0


def test_tiny_forward_kinematics_by_hand():
    skel, ch, _ = read_bvh(TINY)
    P = forward_kinematics(skel, ch, include_end_sites=True)  # Hips Spine Head Leg HeadEnd LegEnd
    assert P.shape == (5, 6, 3)
    # frame 0 written out: root at its OFFSET, Head's ZXY rotation (Z90 then X90) turns its
    # end site (0,1,0) into +Z; Leg's X90 turns (0,-4,0) into (0,0,-4).
    assert np.allclose(P[0], [[1, 2, 3], [1, 7, 3], [1, 10, 3], [3, 2, 3], [1, 10, 4], [3, 2, -1]], atol=1e-12)
    for t in range(4):  # Spine turns 1 degree per frame about X; the root moves +1 in Z per frame
        r, s = math.cos(math.radians(t)), math.sin(math.radians(t))
        head = np.array([1, 7 + 3 * r, 3 + t + 3 * s])
        assert np.allclose(P[t, 0], [1, 2, 3 + t], atol=1e-12)  # ROOT OFFSET + position channels
        assert np.allclose(P[t, 2], head, atol=1e-12)
        assert np.allclose(P[t, 4], head + [0, -s, r], atol=1e-12)
        assert np.allclose(P[t, 5], [3, 2, -1 + t], atol=1e-12)
    # frame 4: root yawed 90 (Y), Spine X90 then Y90 (XYZ order: R = Rx Ry)
    assert np.allclose(P[4], [[1, 2, 7], [1, 7, 7], [4, 7, 7], [1, 2, 5], [4, 7, 6], [-3, 2, 5]], atol=1e-12)
    # the same with matrices built by hand
    Rr = Rz(0) @ Ry(90) @ Rx(0)
    Rs = Rr @ Rx(90) @ Ry(90) @ Rz(0)
    Rh = Rs @ Rz(90) @ Rx(90) @ Ry(0)
    assert np.allclose(P[4, 4], P[4, 2] + Rh @ [0, 1, 0], atol=1e-12)
    _, G = forward_kinematics(skel, ch, return_rotations=True)
    assert np.allclose(G[4, 2], Rh, atol=1e-12)


def test_odd_whitespace_and_channel_layout():
    skel, ch, ft = read_bvh(ODD)  # CRLF, braces on name lines, tabs, lower-case keyword, 'Frames:3'
    assert skel.names == ["root", "arm"] and ft == 0.04 and ch.shape == (3, 10)
    assert skel.rotation_order(0) == "YXZ" and skel.rotation_order(1) == "Z"
    P = forward_kinematics(skel, ch, include_end_sites=True)
    assert np.allclose(P[0], [[1, 2, 3], [2, 2, 3], [3, 2, 3]], atol=1e-12)
    # frame 1: root yaw 90; arm position channels (0,1,0) add to its OFFSET (1,0,0); arm Z90
    assert np.allclose(P[1], [[0, 0, 0], [0, 1, -1], [0, 2, -1]], atol=1e-12)


@pytest.mark.slow
def test_fk_matches_bvhio_on_cmu_file():
    bvhio = pytest.importorskip("bvhio")
    skel, ch, _ = read_bvh(WALK)
    P = forward_kinematics(skel, ch[:60:20])
    h = bvhio.readAsHierarchy(str(WALK))
    for k, f in enumerate(range(0, 60, 20)):
        h.loadPose(f)
        ref = np.array([[*j.PositionWorld] for j, _, _ in h.layout()])
        assert np.allclose(P[k], ref, atol=1e-3)  # bvhio computes in float32


# ----------------------------------------------------------------- writing

@pytest.mark.parametrize("path", [TINY, ODD, WALK], ids=["tiny", "odd", "cmu"])
def test_read_write_read_round_trip(path, tmp_path):
    skel, ch, ft = read_bvh(path)
    out = tmp_path / "rt.bvh"
    write_bvh(out, skel, ch, ft)
    skel2, ch2, ft2 = read_bvh(out)
    assert skel2.to_meta() == skel.to_meta()
    assert ft2 == ft
    assert np.abs(ch2 - ch).max() <= 1e-6


@pytest.mark.parametrize("path", [TINY, WALK], ids=["tiny", "cmu"])
def test_written_file_loads_in_independent_parsers(path, tmp_path):
    skel, ch, ft = read_bvh(path)
    out = tmp_path / "w.bvh"
    write_bvh(out, skel, ch, ft)
    bvh = pytest.importorskip("bvh")
    b = bvh.Bvh(out.read_text())
    assert b.nframes == ch.shape[0]
    assert b.get_joints_names() == skel.names
    assert np.isclose(b.frame_time, ft)
    assert np.allclose(np.array(b.frames, dtype=float), ch, atol=1e-6)
    bvhio = pytest.importorskip("bvhio")
    c = bvhio.readAsBvh(str(out))
    assert c.FrameCount == ch.shape[0]
    assert [j.Name for j, _, _ in c.Root.layout()] == skel.names


def test_format_fixed6_equals_printf():
    rng = np.random.default_rng(3)
    a = np.concatenate([rng.normal(0, 100, (50, 7)), rng.normal(0, 1e-5, (50, 7)),
                        np.array([[0.0, -0.0, 1e-7, -4e-7, 999999.9999996, -123456.5, 0.5e-6]])])
    text = format_fixed6(a)
    rows = text.splitlines()
    assert len(rows) == a.shape[0]
    vals = np.array([[float(v) for v in r.split(" ")] for r in rows])
    assert np.abs(vals - a).max() <= 5.0000001e-7
    ref = np.array([[float("%.6f" % v) for v in r] for r in a])
    assert np.abs(vals - ref).max() <= 1.0000001e-6
    assert "1.000000" in format_fixed6(np.array([[1.0]]))
    assert format_fixed6(np.array([[-2.5, 3.0]])) == "-2.500000 3.000000\n"
    assert format_fixed6(np.array([[1e13]])).startswith("10000000000000.000000")


@pytest.mark.parametrize("fps", [24, 25, 30, 60, 120])
def test_frame_time_round_trip(fps, tmp_path):
    """1 / (the Frame Time written) is the rate to 1e-6 relative, for the writer, our reader and `bvh`."""
    skel, ch, _ = read_bvh(TINY)
    out = tmp_path / "ft.bvh"
    write_bvh(out, skel, ch, frame_time_for(fps))
    _, _, ft = read_bvh(out)
    assert abs(1.0 / ft - fps) <= 1e-6 * fps
    line = next(x for x in out.read_text().splitlines() if x.startswith("Frame Time:"))
    assert abs(1.0 / float(line.split(":")[1]) - fps) <= 1e-6 * fps
    assert BVHAdapter().read(out).fps == fps
    bvh = pytest.importorskip("bvh")
    assert abs(1.0 / bvh.Bvh(out.read_text()).frame_time - fps) <= 1e-6 * fps
    assert frame_time_for(25) == 0.04 and "Frame Time: 0.04" in bvh_text_of(skel, ch, 25)


def bvh_text_of(skel, ch, fps):
    from mimic.formats.bvh import bvh_text
    return bvh_text(skel, ch, frame_time_for(fps))


# ----------------------------------------------------------------- malformed input

def _tiny_text():
    return TINY.read_text()


def _replace_line(text, lineno, new):
    lines = text.split("\n")
    lines[lineno - 1] = new
    return "\n".join(lines)


MALFORMED = {
    "truncated_motion": (lambda t: t[: t.rindex("90.0 90.0 0.0 0.0")], r"bad\.bvh:37: expected 15 values per frame, found"),
    "missing_frame_line": (lambda t: t[: t.rstrip("\n").rindex("\n") + 1], r"'Frames: 5' but the motion data has 4 frames"),
    "bad_number": (lambda t: t.replace("0.0 0.0 2.0", "0.0 abc 2.0"), r"bad\.bvh:35: bad number 'abc'"),
    "nan_value": (lambda t: t.replace("0.0 0.0 2.0", "0.0 nan 2.0"), r"bad\.bvh:35: non-finite value"),
    "missing_motion": (lambda t: t[: t.index("MOTION")], r"no MOTION section"),
    "unclosed_brace": (lambda t: _replace_line(t, 19, ""), r"bad\.bvh:3: unbalanced braces"),
    "extra_brace": (lambda t: t.replace("MOTION", "}\nMOTION"), r"bad\.bvh:30: unbalanced braces"),
    "zero_frames": (lambda t: t.replace("Frames: 5", "Frames: 0"), r"bad\.bvh:31: the file has no frames"),
    "no_frames_line": (lambda t: t.replace("Frames: 5\n", ""), r"bad\.bvh:31: expected 'Frames: <count>'"),
    "bad_frame_time": (lambda t: t.replace("Frame Time: 0.1", "Frame Time: -1"), r"Frame Time must be between"),
    "unknown_channel": (lambda t: t.replace("Xrotation Yrotation Zrotation", "Xrotation Wrotation Zrotation"),
                        r"bad\.bvh:9: unknown channel 'Wrotation'"),
    "short_offset": (lambda t: t.replace("OFFSET 0.0 5.0 0.0", "OFFSET 0.0 5.0"), r"bad\.bvh:8: OFFSET needs 3 numbers"),
    "bad_offset": (lambda t: t.replace("OFFSET 0.0 5.0 0.0", "OFFSET 0.0 x 0.0"), r"bad\.bvh:8: bad number 'x'"),
    "not_bvh": (lambda t: "hello world\n", r"bad\.bvh:1: not a BVH file"),
    "empty": (lambda t: "", r"bad\.bvh: not a BVH file"),
    "two_roots": (lambda t: t.replace("MOTION", "ROOT B\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION"), r"more than one ROOT"),
    "repeated_channel": (lambda t: t.replace("Zrotation Xrotation Yrotation", "Zrotation Xrotation Zrotation"),
                         r"bad\.bvh:13: repeated channel"),
    "channels_in_end_site": (lambda t: t.replace("OFFSET 0.0 1.0 0.0", "OFFSET 0.0 1.0 0.0\nCHANNELS 1 Xrotation"),
                             r"End Site cannot have CHANNELS"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED), ids=sorted(MALFORMED))
def test_malformed_inputs_raise_mimic_error(case, tmp_path):
    make, pattern = MALFORMED[case]
    p = tmp_path / "bad.bvh"
    p.write_text(make(_tiny_text()))
    with pytest.raises(MimicError, match=pattern) as info:
        read_bvh(p)
    assert "\n" not in str(info.value)
    with pytest.raises(MimicError):
        BVHAdapter().read(p)


def test_missing_file_and_binary_garbage(tmp_path):
    with pytest.raises(MimicError, match="cannot read"):
        read_bvh(tmp_path / "nope.bvh")
    p = tmp_path / "garbage.bvh"
    p.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(MimicError, match="not a BVH file"):
        read_bvh(p)


def test_parse_bvh_text_directly():
    skel, ch, ft = parse_bvh(_tiny_text(), "x.bvh")
    assert ch.shape == (5, 15)
    with pytest.raises(MimicError, match=r"^x\.bvh"):
        parse_bvh(_tiny_text().replace("Frames: 5", "Frames: five"), "x.bvh")


# ----------------------------------------------------------------- adapter read

def test_registry_and_read_frameset(walk):
    assert isinstance(adapter_for_path("a.BVH"), BVHAdapter)
    assert isinstance(adapter_for_path("a.bvh", output=True), BVHAdapter)
    assert adapter_for_name("bvh").suffixes == (".bvh",)
    fs = walk
    J = 31
    skel, ch, ft = read_bvh(WALK)
    assert fs.format == "bvh" and fs.clip_names == ["142_02"] and fs.label_names == ["142_02"]
    assert np.all(fs.labels == 0) and fs.n_clips == 1
    assert fs.features.dtype == np.float32 and fs.features.shape == (ch.shape[0], 3 * J + 4)
    assert np.isclose(fs.fps, 1 / ft)
    assert np.array_equal(fs.source["channels"], ch)  # the raw channel values, as read
    assert fs.source["quats"].shape == (ch.shape[0], J, 4)
    meta = fs.source_meta
    assert Skeleton.from_meta(meta["skeleton"]).to_meta() == skel.to_meta()
    assert meta["up"] == "y" and np.isclose(meta["frame_time"], ft)
    import json
    json.dumps(meta)  # JSON-able
    # speed: root horizontal speed in units/s
    P = forward_kinematics(skel, ch)[:, 0]
    v = np.hypot(*np.gradient(P[:, [0, 2]], axis=0).T) / ft
    assert np.allclose(fs.speed, v, rtol=1e-4, atol=1e-3)


def test_tiny_features_by_hand():
    fs = BVHAdapter().read(TINY)
    F = fs.features
    # frame 0: heading 0, root at (1,2,3): positions relative to the root's ground point
    assert np.allclose(F[0, :12].reshape(4, 3), [[0, 2, 0], [0, 7, 0], [0, 10, 0], [2, 2, 0]], atol=1e-6)
    # root moves +1 Z per 0.1 s = 10 units/s forward, scaled by TAU = 0.1 s
    assert np.allclose(F[:3, 12:15], [[1.0, 0, 0]] * 3, atol=1e-6)
    assert np.allclose(F[:3, 15], 0, atol=1e-6)
    assert np.allclose(fs.speed, 10.0)
    # frame 4 yaws 90 degrees: in its heading frame the Leg is still at +X (lateral)
    assert np.allclose(F[4, 9:12], [2, 2, 0], atol=1e-6)


def _turned(skel, ch, yaw_deg, shift):
    """The same motion turned about +Y and moved: root channels rewritten."""
    ch = ch.copy()
    Ry_ = Ry(yaw_deg)
    R = rot.E2R(ch[:, 3:6], "ZYX")
    ch[:, 3:6] = rot.R2E(Ry_ @ R, "ZYX")
    p = ch[:, 0:3] + skel.offsets[0]
    ch[:, 0:3] = p @ Ry_.T + shift - skel.offsets[0]
    return ch


def test_features_do_not_depend_on_place_or_facing(tmp_path):
    skel, ch, ft = read_bvh(WALK)
    ch = ch[:120]
    write_bvh(tmp_path / "a.bvh", skel, ch, ft)
    write_bvh(tmp_path / "b.bvh", skel, _turned(skel, ch, 137.0, np.array([55.0, 0.0, -20.0])), ft)
    fa = BVHAdapter().read(tmp_path / "a.bvh")
    fb = BVHAdapter().read(tmp_path / "b.bvh")
    scale = np.abs(fa.features).max()
    assert np.abs(fa.features - fb.features).max() < 1e-4 * scale
    assert np.allclose(fa.speed, fb.speed, rtol=1e-4, atol=1e-3)


def test_read_resamples_by_picking_frames(tmp_path):
    fs = BVHAdapter().read(TINY, fps=5)  # 10 -> 5 fps: every 2nd frame
    assert fs.fps == 5 and np.array_equal(fs.source["channels"], read_bvh(TINY)[1][::2])
    same = BVHAdapter().read(TINY, fps=10.005)  # within tolerance: no resampling, rate as asked
    assert same.n_frames == 5 and same.fps == 10.005
    idx, r = resample_indices(10, 10.0, 4.0)  # non-integer ratio: nearest frames of the new timeline
    assert r == 4.0 and list(idx) == [0, 2, 5, 8]
    idx, _ = resample_indices(3, 10.0, 20.0)  # upsampling repeats frames (ties round to even)
    assert list(idx) == [0, 0, 1, 2, 2]
    with pytest.raises(MimicError):
        BVHAdapter().read(TINY, fps=0)
    with pytest.raises(MimicError, match="up axis"):
        BVHAdapter().read(TINY, up="w")   # x, y, z and their negatives are up axes


def test_up_z_matches_y_up_data(tmp_path):
    """A Z-up copy of a Y-up file gives the same features when read with up='z'."""
    skel, ch, ft = read_bvh(WALK)
    ch = ch[:40]
    # Y-up -> Z-up: p_z = M p with M: (x, y, z) -> (x, -z, y); every offset is mapped and
    # every local rotation conjugated, as in a file authored Z-up
    M = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    meta = skel.to_meta()
    meta["offsets"] = (np.array(meta["offsets"]) @ M.T).tolist()
    for e in meta["end_sites"]:
        e["offset"] = (M @ np.array(e["offset"])).tolist()
    zskel = Skeleton.from_meta(meta)
    z = ch.copy()
    z[:, 0:3] = ch[:, 0:3] @ M.T
    for j in range(skel.n_joints):
        c0 = skel.channel_starts[j] + (3 if j == 0 else 0)
        assert skel.rotation_order(j) == "ZYX"
        z[:, c0:c0 + 3] = rot.R2E(M @ rot.E2R(ch[:, c0:c0 + 3], "ZYX") @ M.T, "ZYX")
    write_bvh(tmp_path / "z.bvh", zskel, z, ft)
    assert np.allclose(forward_kinematics(zskel, z), forward_kinematics(skel, ch) @ M.T, atol=1e-9)
    fa = BVHAdapter().read(WALK)
    fz = BVHAdapter().read(tmp_path / "z.bvh", up="z")
    assert np.abs(fa.features[:39] - fz.features[:39]).max() < 1e-3  # frame 39: one-sided velocity in fz
    # and it renders back in its own axes
    tl = timeline(fz, np.arange(40))
    assert np.abs(render_channels(Source.of(fz), tl) - fz.source["channels"]).max() <= 1e-6


def test_check_compatible(tmp_path):
    ad = BVHAdapter()
    a = ad.read(DATA / "142_02.bvh")
    b = ad.read(DATA / "142_08.bvh")
    ad.check_compatible([a, b])  # same skeleton layout
    c = ad.read(TINY)
    with pytest.raises(MimicError, match=r"142_02\.bvh and tiny\.bvh have different skeletons"):
        ad.check_compatible([a, c])
    skel, ch, ft = read_bvh(TINY)
    skel.channels[3] = ["Xrotation", "Yrotation", "Zrotation"]
    write_bvh(tmp_path / "other.bvh", Skeleton.from_meta(skel.to_meta()), ch, ft)
    with pytest.raises(MimicError, match="'Leg' has channels"):
        ad.check_compatible([c, ad.read(tmp_path / "other.bvh")])


# ----------------------------------------------------------------- render

@pytest.mark.parametrize("path", [TINY, ODD, WALK], ids=["tiny", "odd", "cmu"])
def test_straight_render_reproduces_source(path, tmp_path):
    fs = BVHAdapter().read(path)
    src = Source.of(fs)
    n = fs.n_frames
    tl = timeline(fs, np.arange(n))
    ch = render_channels(src, tl)
    assert ch.shape == fs.source["channels"].shape
    assert np.abs(ch - fs.source["channels"]).max() <= 1e-6
    out = tmp_path / "out.bvh"
    BVHAdapter().render(src, tl, out)
    skel2, ch2, ft2 = read_bvh(out)
    assert skel2.to_meta() == Skeleton.from_meta(fs.source_meta["skeleton"]).to_meta()
    assert ft2 == frame_time_for(fs.fps)
    assert np.abs(ch2 - fs.source["channels"]).max() <= 1e-6
    # a later start also starts at that frame's own place and heading
    ch3 = render_channels(src, timeline(fs, np.arange(1, n)))
    assert np.abs(ch3 - fs.source["channels"][1:]).max() <= 1e-6


def _local_rotations(skel, ch):
    return np.stack([rot.E2R(skel.padded(ch)[0][:, j], skel.full_orders[j]) for j in range(skel.n_joints)], 1)


def _angles(Ra, Rb):
    c = (np.einsum("...ii->...", np.swapaxes(Ra, -1, -2) @ Rb) - 1) / 2
    return np.arccos(np.clip(c, -1, 1))


@pytest.mark.parametrize("w", [0.5, 0.25])
def test_blend_is_quaternion_slerp(walk, w):
    fs = walk
    src = Source.of(fs)
    skel = Skeleton.from_meta(fs.source_meta["skeleton"])
    a, b = 30, 300
    ch = render_channels(src, timeline(fs, [a, a], prev=[np.nan, b], blend=[0.0, w]), transition="crossfade",
                         feet=False)
    R = _local_rotations(skel, ch)[1, 1:]
    S = _local_rotations(skel, fs.source["channels"][[a, b]])[:, 1:]
    d_ab = _angles(S[0], S[1])
    assert d_ab.max() > 0.5
    # on the geodesic, a share `w` (the weight of the prev stream) of the way towards it;
    # neither Euler lerp nor normalised quaternion lerp is (except nlerp at 0.5)
    assert np.allclose(_angles(S[0], R), w * d_ab, atol=1e-6)
    assert np.allclose(_angles(R, S[1]), (1 - w) * d_ab, atol=1e-6)


def test_blend_rotations_are_continuous(walk):
    fs = walk
    src = Source.of(fs)
    skel = Skeleton.from_meta(fs.source_meta["skeleton"])
    L, a0, b0, cut = 12, 50, 250, 40
    assert fs.n_frames > b0 + L + 30
    # play a0.. for `cut` frames, then a transition into b0.. over L frames, then b0.. on
    pos = np.concatenate([a0 + np.arange(cut), b0 + np.arange(L + 30)]).astype(float)
    prev = np.full(pos.size, np.nan)
    blend = np.zeros(pos.size)
    prev[cut:cut + L] = a0 + cut + np.arange(L)
    blend[cut:cut + L] = 1 - (np.arange(L) + 1) / (L + 1)
    ch = render_channels(src, timeline(fs, pos, prev, blend), transition="crossfade", feet=False)
    R = _local_rotations(skel, ch)[:, 1:]
    step = _angles(R[:-1], R[1:])  # (T-1, J-1): per-frame rotation change of every joint
    S = _local_rotations(skel, fs.source["channels"])[:, 1:]
    k = np.arange(cut - 1, cut + L)  # the steps into, across and out of the transition
    A, B = S[a0 + k + 1], S[b0 + k + 1 - cut]  # the two sources at the frame stepped into
    dA = _angles(S[a0 + k], A)
    dB = _angles(S[b0 + k - cut], B)
    dB[0] = 0.0  # the frame before the transition shows stream A only
    gap = _angles(A, B)
    dw = np.abs(np.diff(np.concatenate([[1.0], blend[cut:cut + L], [0.0]])))[:, None]
    # moving both ends of a geodesic moves its points by at most the sum; changing the
    # weight moves them by that share of the gap
    assert np.all(step[k] <= dA + dB + dw * gap + 1e-6)
    assert gap.max() > 5 * dw.max() * gap.max() > 0  # the sources really differ


def test_time_warp_interpolates(walk):
    fs = walk
    src = Source.of(fs)
    skel = Skeleton.from_meta(fs.source_meta["skeleton"])
    pos = 100 + np.arange(21) * 0.5
    ch = render_channels(src, timeline(fs, pos), feet=False)
    raw = fs.source["channels"]
    # integral positions are the source frames (joints), half positions the rotation midpoints
    assert np.abs(ch[::2, 6:] - raw[100:111, 6:]).max() <= 1e-6
    R = _local_rotations(skel, ch)[1::2, 1:]
    S = _local_rotations(skel, raw[100:111])[:, 1:]
    assert np.allclose(_angles(S[:-1], R), _angles(S[:-1], S[1:]) / 2, atol=1e-6)
    # rate 0.5: two output frames per source frame, so the root is where the source's was
    # (heights exactly; ground positions up to the midpoint rule's second-order error)
    Pout = forward_kinematics(skel, ch)[::2, 0]
    Psrc = forward_kinematics(skel, raw[100:111])[:, 0]
    assert np.allclose(Pout[:, 1], Psrc[:, 1], atol=1e-6)
    travel = np.linalg.norm(Psrc[-1, [0, 2]] - Psrc[0, [0, 2]])
    assert np.abs(Pout - Psrc).max() < 1e-3 * travel


def test_root_motion_continues_after_a_jump(walk):
    fs = walk
    src = Source.of(fs)
    skel = Skeleton.from_meta(fs.source_meta["skeleton"])
    n = fs.n_frames
    pos = np.concatenate([np.arange(n), np.arange(n)])  # end of the walk, then back to its start
    ch = render_channels(src, timeline(fs, pos))
    root = forward_kinematics(skel, ch)[:, 0]
    src_root = forward_kinematics(skel, fs.source["channels"])[:, 0]
    steps = np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1)
    src_steps = np.linalg.norm(np.diff(src_root[:, [0, 2]], axis=0), axis=1)
    assert steps.max() <= 1.5 * src_steps.max()
    # no teleport back to the start: the second pass begins where the first ended ...
    assert np.linalg.norm(root[n, [0, 2]] - root[n - 1, [0, 2]]) <= 1.5 * src_steps.max()
    assert np.linalg.norm(root[n, [0, 2]] - src_root[0, [0, 2]]) > 10 * src_steps.max()
    # ... and goes on walking: the second half covers the same ground distance as the first
    assert np.isclose(steps[n:].sum(), src_steps.sum(), rtol=1e-6)
    # heights come from the source frames
    assert np.allclose(root[n:, 1], src_root[:, 1], atol=1e-6)
    # joint channels are copied as they are
    assert np.abs(ch[n:, 6:] - fs.source["channels"][:, 6:]).max() <= 1e-6


def test_blend_of_position_channels_on_other_joints():
    fs = BVHAdapter().read(ODD)
    ch = render_channels(Source.of(fs), timeline(fs, [0, 0], prev=[np.nan, 1], blend=[0, 0.5]), transition="crossfade")
    raw = fs.source["channels"]
    assert np.allclose(ch[1, 6:9], (raw[0, 6:9] + raw[1, 6:9]) / 2)  # arm X/Y/Z position: linear
    assert np.isclose(ch[1, 9], 45.0)  # arm Zrotation 0 and 90 -> 45 (single-axis slerp)


def test_multi_clip_source_and_bad_timelines(tmp_path):
    from mimic.frames import concat_clips
    ad = BVHAdapter()
    a, b = ad.read(DATA / "142_02.bvh"), ad.read(DATA / "142_08.bvh")
    fs = concat_clips([a, b])
    src = Source.of(fs)
    na = a.n_frames
    ch = render_channels(src, timeline(fs, na + np.arange(20)))  # second clip, straight
    assert np.abs(ch - b.source["channels"][:20]).max() <= 1e-6
    with pytest.raises(MimicError, match="refers to source frame"):
        render_channels(src, timeline(fs, [fs.n_frames + 5.0]))
    with pytest.raises(MimicError, match="no frames"):
        render_channels(src, timeline(fs, []))
    with pytest.raises(MimicError):
        ad.render(Source("c3d", 30.0, {}, {}, fs.clip_starts, fs.clip_stops, fs.clip_names),
                  timeline(fs, [0.0]), tmp_path / "x.bvh")
    assert not (tmp_path / "x.bvh").exists()


@pytest.mark.slow
def test_render_at_scale_reproduces_unblended_source_frames(walk):
    """100k output frames (the chunked renderer's many chunks): every unblended frame is its source frame."""
    fs = walk
    n = fs.n_frames
    T = 100_000
    pos = np.arange(T) % n
    k = np.arange(T) % 40
    blend = np.where(k < 10, 1 - (k + 1) / 11, 0.0)
    prev = np.where(k < 10, (pos + 100) % n, np.nan)
    tl = timeline(fs, pos, prev, blend)
    ch = render_channels(Source.of(fs), tl, feet=False)   # locked feet change frames after blends, by design
    assert ch.shape == (T, 96) and np.all(np.isfinite(ch))
    plain = blend == 0
    src = fs.source["channels"][pos[plain]]
    np.testing.assert_allclose(ch[plain][:, 6:], src[:, 6:], atol=1e-9)     # joints below the root, exactly
    assert np.any(np.abs(ch[~plain][:, 6:] - fs.source["channels"][pos[~plain]][:, 6:]) > 1e-3)   # blends differ


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".bvh", ".glb"])
def test_render_progress_reaches_every_frame_and_changes_no_byte(walk, suffix, tmp_path):
    """Rendering tells progress its stages and how far each is; the file is the one written without it."""
    fs = walk
    n = fs.n_frames
    T = 3000                                              # several render chunks of 512 rows and text chunks
    pos = (np.arange(T) * 0.75) % (n - 1)                 # time-warped: every row is interpolated
    k = np.arange(T) % 60
    blend = np.where(k < 8, 1 - (k + 1) / 9, 0.0)
    tl = timeline(fs, pos, np.where(k < 8, (pos + 50) % (n - 1), np.nan), blend)
    calls = []
    ad = BVHAdapter()
    ad.render(Source.of(fs), tl, tmp_path / f"a{suffix}")
    ad.render(Source.of(fs), tl, tmp_path / f"b{suffix}", progress=lambda s, d=None, t=None: calls.append((s, d, t)))
    assert (tmp_path / f"a{suffix}").read_bytes() == (tmp_path / f"b{suffix}").read_bytes()
    stages = list(dict.fromkeys(s for s, _, _ in calls))
    assert stages == (["rendering frames", "locking feet", "writing BVH"] if suffix == ".bvh"
                      else ["rendering frames", "locking feet", "writing glTF", "writing glTF file"])
    for stage in (stages[0], stages[2]):
        ticks = [(d, t) for s, d, t in calls if s == stage and d is not None]
        assert len(ticks) >= 3 and ticks[-1][0] == ticks[-1][1]          # counts up to its total
        assert [d for d, _ in ticks] == sorted(d for d, _ in ticks)
    frames = [d for s, d, t in calls if s == "rendering frames" and d is not None]
    assert frames[-1] == T and [t for s, d, t in calls if s == "rendering frames" and t is not None] == \
        [T] * len(frames)                                 # counted in output frames, up to every one
    assert [t for s, d, t in calls if s == "writing BVH" and d is not None][-1:] in ([T], [])
