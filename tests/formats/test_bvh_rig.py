"""Rig reading (travel joint, position channels, up and forward axes, feet) and the synthetic rig variants."""
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.formats.base import Source
from mimic.formats.bvh import BVHAdapter, Rig, read_bvh, render_channels, write_bvh
from mimic.formats.bvh import variants as V
from mimic.frames import FrameSet
from mimic.ops import rotations as rot
from fixture_models import frameset_timeline

ROOT = Path(__file__).resolve().parents[2]
WALK = ROOT / "src" / "mimic" / "data" / "cmu" / "142_02.bvh"
from reactidle import reactidle_paths  # noqa: E402

GENUINE, ACTED = reactidle_paths()


@pytest.fixture(scope="module")
def walk():
    skel, ch, ft = read_bvh(WALK)
    return skel, ch[:150], ft


def _variant(walk, name):
    skel, ch, ft = walk
    return V.VARIANTS[name](skel, ch)


def _scale(name):
    return 0.01 if name == "metres" else 1.0


# ----------------------------------------------------------------- the variants themselves

@pytest.mark.parametrize("name", sorted(V.VARIANTS))
def test_variant_keeps_the_motion(walk, name):
    """The rig's reading of a variant gives the plain rig's analysis-frame joint positions (scaled)."""
    skel, ch, _ = walk
    ref = Rig.detect(skel, ch).positions(ch)
    sk, c = _variant(walk, name)
    P = Rig.detect(sk, c).positions(c)
    if name == "static-wrapper":
        P = P[:, 1:]
    np.testing.assert_allclose(P, ref * _scale(name), atol=1e-6 * np.abs(ref).max())


def test_variants_really_differ(walk):
    skel, ch, _ = walk
    sk, c = V.z_up(skel, ch)
    assert np.abs(c[:, :3] - ch[:, :3]).max() > 10            # the root path is turned
    sk, c = V.reordered(skel, ch, "XYZ")
    assert sk.rotation_order(1) == "XYZ" and skel.rotation_order(1) == "ZYX"
    assert np.abs(c[:, 6:] - ch[:, 6:]).max() > 1.0            # other angles for the same rotations
    sk, c = V.six_channels(skel, ch)
    assert all(len(x) == 6 for x in sk.channels)
    sk, c = V.static_wrapper(skel, ch, rotation_only=True)
    assert sk.names[0] == "Reference" and sk.channels[0] == ["Xrotation", "Yrotation", "Zrotation"]


# ----------------------------------------------------------------- the rig reading, by hand

TRAVEL_CASES = {
    # variant: (travel joint, joints above it, up, local up, local forward)
    "plain": ("Hips", [], "y", [0, 1, 0], [0, 0, 1]),
    "static-wrapper": ("Hips", ["Reference"], "y", [0, 1, 0], [0, 0, 1]),
    "z-up": ("Hips", [], "z", [0, 0, 1], [0, -1, 0]),
    "metres": ("Hips", [], "y", [0, 1, 0], [0, 0, 1]),
    "6-channel": ("Hips", [], "y", [0, 1, 0], [0, 0, 1]),
    **{f"order-{o}": ("Hips", [], "y", [0, 1, 0], [0, 0, 1]) for o in V.ORDERS},
}


@pytest.mark.parametrize("name", sorted(TRAVEL_CASES))
def test_travel_joint_finder_known_answers(walk, name):
    sk, c = _variant(walk, name)
    rig = Rig.detect(sk, c)
    travel, above, up, lu, fw = TRAVEL_CASES[name]
    assert sk.names[rig.travel] == travel
    assert [sk.names[j] for j in rig.ancestors] == above
    assert rig.up == up and rig.local_up == lu and rig.forward == fw
    assert [sk.names[j] for j in rig.contact_joints] == ["LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"]
    if name == "6-channel":   # constant position channels below the travel joint are ignored
        assert sorted(rig.ignored) == list(range(1, sk.n_joints)) and rig.absolute == []
    else:
        assert rig.ignored == [] and rig.absolute == []


def test_travel_joint_below_a_rotation_only_wrapper_and_without_travel(walk):
    skel, ch, _ = walk
    sk, c = V.static_wrapper(skel, ch, rotation_only=True)
    assert Rig.detect(sk, c).travel == 1
    still = ch.copy()
    still[:, :3] = still[0, :3]                       # walking on the spot: no position channel moves
    assert Rig.detect(skel, still).travel == 0        # the topmost joint whose rotations move
    sk, c = V.static_wrapper(skel, still)
    assert Rig.detect(sk, c).travel == 1


def test_reactidle_rig():
    skel, ch, _ = read_bvh(GENUINE)
    rig = Rig.detect(skel, ch)
    assert skel.names[rig.travel] == "pelvis" and rig.up == "y"
    assert [skel.names[j] for j in rig.contact_joints] == ["foot.L", "foot.R"]
    # thigh channels hold the whole translation (the OFFSET repeated, plus ~1 cm of motion)
    assert [skel.names[j] for j in rig.absolute] == ["thigh.L", "thigh.R"]
    assert len(rig.ignored) == 15 and "spine.001" not in [skel.names[j] for j in rig.ignored]
    P = rig.positions(ch, include_end_sites=True)
    toe = P[:, skel.n_joints + skel.end_parents.index(skel.names.index("foot.L"))]
    assert abs(np.median(toe[:, 1])) < 0.02                   # the feet stand on y = 0
    assert 1.1 < rig.body_height < 1.5                         # metres: pelvis ~0.73, face end ~1.3


def test_feet_override_and_errors(walk):
    skel, ch, _ = walk
    rig = Rig.detect(skel, ch, feet=["LeftToeBase", "RightToeBase"])
    assert [skel.names[lg.ankle] for lg in rig.legs] == ["LeftToeBase", "RightToeBase"]
    assert [skel.names[lg.hip] for lg in rig.legs] == ["LeftLeg", "RightLeg"]
    with pytest.raises(MimicError, match="no joint named 'Paw'"):
        Rig.detect(skel, ch, feet=["Paw"])
    with pytest.raises(MimicError, match="needs a knee and a hip"):
        Rig.detect(skel, ch, feet=["LHipJoint"])


def test_feet_by_leaves_when_names_say_nothing(walk):
    skel, ch, _ = walk
    m = skel.to_meta()
    m["names"] = [f"j{k}" for k in range(skel.n_joints)]
    sk = type(skel).from_meta(m)
    rig = Rig.detect(sk, ch)
    names = [skel.names[j] for j in rig.contact_joints]
    assert sorted(names) == ["LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"]


# ----------------------------------------------------------------- features and rendering on every variant

def _frameset(tmp_path, walk, name):
    sk, c = _variant(walk, name)
    p = tmp_path / f"{name}.bvh"
    write_bvh(p, sk, c, walk[2])
    return BVHAdapter().read(p)


@pytest.fixture(scope="module")
def plain_fs(walk, tmp_path_factory):
    return _frameset(tmp_path_factory.mktemp("plain"), walk, "plain")


@pytest.mark.parametrize("name", sorted(V.VARIANTS))
def test_features_are_the_same_on_every_variant(walk, tmp_path, plain_fs, name):
    fs = _frameset(tmp_path, walk, name)
    scale = np.abs(plain_fs.features).max()
    np.testing.assert_allclose(fs.features, plain_fs.features * _scale(name), atol=2e-4 * scale * _scale(name))


def _timeline(fs, pos, prev, blend):
    return frameset_timeline(fs, pos, prev, blend)


def _jumpy_timeline(fs):
    """Play 10..50, jump back to 20 with a 6-frame blend, play on to 70, jump to 5, play to 40."""
    pos, prev, blend = [], [], []
    for a, b, c in ((10, 50, None), (20, 70, 50), (5, 40, 70)):
        seg = np.arange(a, b, dtype=float)
        pr = np.full(len(seg), np.nan)
        bl = np.zeros(len(seg))
        if c is not None:
            pr[:6] = c + np.arange(6)
            bl[:6] = 1 - (np.arange(6) + 1) / 7
        pos.append(seg), prev.append(pr), blend.append(bl)
    return _timeline(fs, np.concatenate(pos), np.concatenate(prev), np.concatenate(blend))


@pytest.mark.parametrize("mode", ["inertialize", "crossfade"])
@pytest.mark.parametrize("name", sorted(V.VARIANTS))
def test_rendering_is_the_same_motion_on_every_variant(walk, tmp_path, plain_fs, name, mode):
    """Straight playback reproduces the variant's channels; a timeline with jumps renders to the plain rig's
    analysis-frame motion on every variant (travel re-integrated for any up and forward axis)."""
    fs = _frameset(tmp_path, walk, name)
    src = Source.of(fs)
    n = fs.n_frames
    ch = render_channels(src, _timeline(fs, np.arange(n), np.full(n, np.nan), np.zeros(n)), transition=mode)
    assert np.abs(ch - fs.source["channels"]).max() <= 1e-6 * max(1.0, np.abs(fs.source["channels"]).max())
    tl = _jumpy_timeline(fs)
    rig = Rig.from_meta(BVHAdapter_skeleton(fs), fs.source_meta["rig"])
    P = rig.positions(render_channels(src, tl, transition=mode))
    ptl = _jumpy_timeline(plain_fs)
    prig = Rig.from_meta(BVHAdapter_skeleton(plain_fs), plain_fs.source_meta["rig"])
    ref = prig.positions(render_channels(Source.of(plain_fs), ptl, transition=mode))
    if name == "static-wrapper":
        P = P[:, 1:]
    np.testing.assert_allclose(P, ref * _scale(name), atol=1e-4 * np.abs(ref).max() * _scale(name))


def BVHAdapter_skeleton(fs: FrameSet):
    from mimic.formats.bvh import Skeleton
    return Skeleton.from_meta(fs.source_meta["skeleton"])
