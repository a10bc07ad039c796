"""Inertialized transitions of the BVH renderer (against the crossfade)."""
from pathlib import Path

import numpy as np
import pytest

from mimic.formats.base import Source
from mimic.formats.bvh import BVHAdapter, BVHRenderer, Rig, Skeleton, render_channels
from mimic.ops import rotations as rot
from fixture_models import frameset_timeline

WALK = Path(__file__).resolve().parents[2] / "src" / "mimic" / "data" / "cmu" / "142_02.bvh"
L = 6                   # blended frames
A0, CUT, Y0 = 40, 30, 300


@pytest.fixture(scope="module")
def walk():
    return BVHAdapter().read(WALK)


def _timeline(fs, pos, prev, blend):
    return frameset_timeline(fs, pos, prev, blend)


def jump(fs):
    """A0 .. A0+CUT-1, then a jump into Y0+1 .. with the planner's blend (L frames, weights L/(L+1) …)."""
    pos = np.concatenate([A0 + np.arange(CUT), Y0 + 1 + np.arange(L + 30)]).astype(float)
    prev = np.full(pos.size, np.nan)
    blend = np.zeros(pos.size)
    prev[CUT:CUT + L] = A0 + CUT + np.arange(L)
    blend[CUT:CUT + L] = 1 - (np.arange(L) + 1) / (L + 1)
    return _timeline(fs, pos, prev, blend)


def _R(skel, ch):
    E, _ = skel.padded(ch)
    return np.stack([rot.E2R(E[:, j], skel.full_orders[j]) for j in range(skel.n_joints)], 1)


def _angle(Ra, Rb):
    c = (np.einsum("...ii->...", np.swapaxes(Ra, -1, -2) @ Rb) - 1) / 2
    return np.arccos(np.clip(c, -1, 1))


def test_first_blended_frame_is_the_old_stream_and_the_offset_is_gone_after_the_blend(walk):
    fs = walk
    skel = Skeleton.from_meta(fs.source_meta["skeleton"])
    rig = Rig.from_meta(skel, fs.source_meta["rig"])
    tl = jump(fs)
    ch = render_channels(Source.of(fs), tl, transition="inertialize", feet=False)
    R = _R(skel, ch)[:, 1:]
    S = _R(skel, fs.source["channels"])[:, 1:]
    old, new = A0 + CUT, Y0 + 1 + L
    # the jump's first frame: every joint below the root as in the old stream's next frame
    assert _angle(R[CUT], S[old]).max() < 1e-7
    assert _angle(S[old], S[Y0 + 1]).max() > 0.2          # ... which the new stream is far from
    # from the end of the blend on: the new stream exactly
    assert _angle(R[CUT + L:], S[new:new + 30]).max() < 1e-7
    # in between: the offset decays (the angle to the new stream at the last blended frame is small)
    off = _angle(R[CUT:CUT + L], S[Y0 + 1:Y0 + 1 + L]).max(axis=1)
    assert off[0] > 5 * off[-1] and off[-1] > 0
    # the travel joint: its height is the old stream's at the jump and the new stream's after it
    P = rig.positions(ch)
    src = fs.source["root_pos"]
    assert abs(P[CUT, 0, 1] - src[old, 1]) < 1e-7 and np.allclose(P[CUT + L:, 0, 1], src[new:new + 30, 1], atol=1e-9)
    # ... and its step into the jump is the old stream's own step (velocity carried on)
    step_out = np.linalg.norm(P[CUT, 0, [0, 2]] - P[CUT - 1, 0, [0, 2]])
    step_src = np.linalg.norm(src[old, [0, 2]] - src[old - 1, [0, 2]])
    assert abs(step_out - step_src) < 1e-7


def test_inertialization_keeps_the_old_velocity_where_the_crossfade_jumps(walk):
    """Per-frame rotation change of every joint at the jump: inertialized, the old stream's own; crossfaded,
    a share of the gap between the two streams on top."""
    fs = walk
    skel = Skeleton.from_meta(fs.source_meta["skeleton"])
    S = _R(skel, fs.source["channels"])[:, 1:]
    old = A0 + CUT
    src_step = _angle(S[old - 1], S[old])
    out = {}
    for mode in ("inertialize", "crossfade"):
        R = _R(skel, render_channels(Source.of(fs), jump(fs), transition=mode, feet=False))[:, 1:]
        out[mode] = _angle(R[CUT - 1], R[CUT])
    np.testing.assert_allclose(out["inertialize"], src_step, atol=1e-9)
    gap = _angle(S[old], S[Y0 + 1])
    assert np.max(out["crossfade"] - src_step) > 0.05 * gap.max()


def test_a_blend_cut_by_the_end_of_a_chunk_decays_at_its_own_pace(walk):
    """Rendered in two calls with the state between them (as the viewer does), the jump is the same."""
    fs = walk
    tl = jump(fs)
    r = BVHRenderer(Source.of(fs))          # with foot locks: their state crosses the cut too
    whole = r.render(tl)
    for cut in (CUT + 1, CUT + 3, CUT + L - 1):
        a, states = r.render(tl.slice(0, cut), with_states=True)
        b = r.render(tl.slice(cut, len(tl)), states[-1])
        np.testing.assert_allclose(np.concatenate([a, b]), whole, atol=1e-9)
    # without the state a timeline starting inside a blend still ends on the new stream
    part = BVHRenderer(Source.of(fs), feet=False).render(tl.slice(CUT + 2, len(tl)))
    shown = np.rint(tl.pos[CUT + L:]).astype(int)
    np.testing.assert_allclose(part[L - 2:, 6:], fs.source["channels"][shown, 6:], atol=1e-6)
