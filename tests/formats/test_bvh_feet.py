"""Foot locks: planted feet held through transitions by two-bone IK, released smoothly, above the floor."""
from pathlib import Path

import numpy as np
import pytest

from mimic.formats.base import Source
from mimic.formats.bvh import BVHAdapter, BVHRenderer, Rig, Skeleton, render_channels
from mimic.timeline import Timeline

WALK = Path(__file__).resolve().parents[2] / "src" / "mimic" / "data" / "cmu" / "142_08.bvh"
L = 6


@pytest.fixture(scope="module")
def walk():
    return BVHAdapter().read(WALK)


def similar_jumps(fs, n_jumps, length=40, seed=4):
    """Starts of ``n_jumps`` segments: each jumps from the end of the previous one to the frame most like it
    (features: pose and velocity) at least 2 s away in the clip, as the planner's cut points do."""
    rng = np.random.default_rng(seed)
    F = fs.features
    y = int(rng.integers(10, fs.n_frames // 2))
    starts = [y]
    for _ in range(n_jumps):
        a = y + length                        # the old stream's last frame
        d = np.linalg.norm(F - F[a], axis=1)
        d[max(0, a - int(2 * fs.fps)):a + int(2 * fs.fps)] = np.inf
        d[fs.n_frames - length - L - 2:] = np.inf
        d[:5] = np.inf
        y = int(np.argmin(d))
        starts.append(y)
    return starts


def jumps(fs, starts, length=40):
    """Play ``length`` frames from each start in turn, each entered by a blend of L frames."""
    pos, prev, blend = [], [], []
    last = None
    for y in starts:
        seg = y + 1 + np.arange(length, dtype=float)
        pr = np.full(length, np.nan)
        bl = np.zeros(length)
        if last is not None:
            pr[:L] = last + 1 + np.arange(L)
            bl[:L] = 1 - (np.arange(L) + 1) / (L + 1)
        pos.append(seg), prev.append(pr), blend.append(bl)
        last = seg[-1]
    pos, prev, blend = np.concatenate(pos), np.concatenate(prev), np.concatenate(blend)
    T = len(pos)
    tl = Timeline(fps=fs.fps, pos=pos, prev_pos=prev, blend=blend.astype(np.float32),
                  cluster=np.zeros(T, np.int32), label=np.zeros(T, np.int32), command=np.full(T, -1, np.int32),
                  label_names=fs.label_names, clip_names=fs.clip_names, clip_starts=fs.clip_starts,
                  clip_stops=fs.clip_stops)
    return tl.with_contacts(fs.contacts, fs.contact_names)


def _runs(mask):
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


@pytest.fixture(scope="module")
def rendered(walk):
    fs = walk
    tl = jumps(fs, similar_jumps(fs, 40))
    sk = Skeleton.from_meta(fs.source_meta["skeleton"])
    rig = Rig.from_meta(sk, fs.source_meta["rig"])
    out, states = {}, {}
    for feet in (True, False):
        ch, states[feet] = BVHRenderer(Source.of(fs), feet=feet).render(tl, with_states=True)
        out[feet] = rig.positions(ch)
    return fs, tl, rig, out, states[True]


def test_a_planted_foot_stays_put_while_its_contact_is_on(rendered):
    """While a lock holds (the contact is on and the leg reaches), the planted joint does not move."""
    fs, tl, rig, P, states = rendered
    sk = rig.skeleton
    blended = np.asarray(tl.blend) > 0
    col = {n: k for k, n in enumerate(tl.contact_names)}
    held = total = slid = 0
    for i, lg in enumerate(rig.legs):
        pivot = np.array([st.feet[i].pivot if st.feet else 0 for st in states])
        lock = np.array([st.feet[i].lock_ankle if st.feet and st.feet[i].lock_ankle is not None else [np.nan] * 3
                         for st in states])
        on = (pivot == 1) | (pivot == 3)                                  # heel or flat foot: the ankle holds
        assert np.all(tl.contacts[on, col[sk.names[lg.ankle]]])        # locks only while the contact is on
        np.testing.assert_allclose(P[True][on, lg.ankle], lock[on], atol=1e-6)
        for s, e in _runs(on):
            seg = P[True][s:e, lg.ankle]
            assert np.abs(seg - seg[0]).max() <= 1e-6
            free = P[False][s:e, lg.ankle]
            slid += int(np.abs(free - free[0]).max() > 1e-2)           # ... where the unlocked foot slides
        toe_on = (pivot == 2) | (pivot == 3)      # heel off (or rolled onto the toe), flat foot: the toe holds
        for s, e in _runs(toe_on):
            seg = P[True][s:e, lg.toe]
            assert np.abs(seg - seg[0]).max() <= 1e-6
        ca = tl.contacts[:, col[sk.names[lg.ankle]]]
        for s, e in _runs(ca):
            if blended[s:e].any():
                a = s + int(np.flatnonzero(blended[s:e])[0])
                total += e - a
                held += int(on[a:e].sum())
    assert slid >= 5
    assert held >= 0.8 * total, (held, total)      # the rest: locks released where the leg could not reach


def test_the_lock_is_released_smoothly_and_plain_frames_are_untouched(rendered):
    fs, tl, rig, P, _ = rendered
    d = np.linalg.norm(P[True] - P[False], axis=-1)          # how far each joint is from its unlocked place
    step = np.abs(np.diff(d, axis=0)).max()
    src = rig.positions(fs.source["channels"])
    src_step = np.linalg.norm(np.diff(src[:, [lg.ankle for lg in rig.legs]], axis=0), axis=-1)
    assert step <= np.percentile(src_step, 99)               # the offset never jumps: it is eased in and out
    # frames far from any blend and any lock are exactly the unlocked rendering
    moved = d.max(axis=1) > 1e-9
    assert moved.mean() < 0.9 and (~moved).sum() > 100


def test_no_contact_joint_goes_below_the_floor(rendered):
    fs, tl, rig, P, _ = rendered
    floor = fs.source_meta["contacts"]["floor"]
    for j, f in zip(rig.contact_joints, floor):
        assert P[True][:, j, 1].min() >= f - 1e-9


def test_locks_carry_across_render_calls(walk):
    fs = walk
    tl = jumps(fs, similar_jumps(fs, 4, length=50), length=50)
    r = BVHRenderer(Source.of(fs))
    whole = r.render(tl)
    for cut in (45, 60, 95, 130):
        a, states = r.render(tl.slice(0, cut), with_states=True)
        b = r.render(tl.slice(cut, len(tl)), states[-1])
        np.testing.assert_allclose(np.concatenate([a, b]), whole, atol=1e-9)


def test_a_held_knee_keeps_the_side_its_hold_began_on():
    """Per run of consecutive IK frames, the side of the input's flexion where the run begins; a run at frame 0
    that goes on from a previous render call keeps that call's side."""
    from mimic.formats.bvh.feet import _knee_sides

    rows = np.array([0, 1, 2, 5, 6, 9])
    flex = np.array([0.1, -0.2, -0.1, -0.05, 0.3, -0.4])
    np.testing.assert_array_equal(_knee_sides(rows, flex, 0), [1, 1, 1, -1, -1, -1])
    np.testing.assert_array_equal(_knee_sides(rows, flex, -1), [-1, -1, -1, -1, -1, -1])
    np.testing.assert_array_equal(_knee_sides(rows[1:], flex[1:], 1), [-1, -1, -1, -1, -1])   # not at frame 0
    assert _knee_sides(rows[:0], flex[:0], 1).size == 0


@pytest.mark.slow
def test_rendered_in_many_small_calls_it_equals_one_render(walk):
    """Every lock, sinking and knee side goes on from the state the previous call ended in, whatever the
    chunk sizes (the viewer renders a few frames at a time)."""
    fs = walk
    tl = jumps(fs, similar_jumps(fs, 12, length=50), length=50)
    r = BVHRenderer(Source.of(fs))
    whole = r.render(tl)
    rng = np.random.default_rng(7)
    parts, state, at = [], None, 0
    while at < len(tl):
        n = int(rng.integers(1, 40))
        ch, states = r.render(tl.slice(at, min(at + n, len(tl))), state, with_states=True)
        parts.append(ch)
        state = states[-1]
        at += n
    np.testing.assert_allclose(np.concatenate(parts), whole, atol=1e-9)
