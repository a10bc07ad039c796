"""Quantisers (mimic.inputs.quantise): cases whose answer is known, on synthetic and real frames."""
import math
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.inputs.quantise import (LEAN_NAMES, WaveGestureDetector, auto_labels, brightest_point, brightness_levels,
                            brightness_sector, flame_lean, luminance, parse_auto_labels, pointer_sector)

DATA = Path(__file__).parents[1] / "data"


@pytest.fixture(scope="module")
def fire():
    """Real frames: the first 240 frames of fire_front.mp4 at 64x60, uint8 (n, 60, 64, 3)."""
    from mimic.formats.video import read_video_frames
    frames, fps, _ = read_video_frames(DATA / "fire_short.mp4")
    return frames


def spot(H, W, x, y, sigma=2.0, peak=1.0):
    yy, xx = np.mgrid[0:H, 0:W]
    return peak * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * sigma ** 2))


def polar(W, H, angle, r):
    """Pixel (x, y) at ``angle`` (counter-clockwise on screen from 3 o'clock) and radius ``r`` from the centre."""
    return (W - 1) / 2 + r * math.cos(angle), (H - 1) / 2 - r * math.sin(angle)


# --------------------------------------------------------------------------- luminance

def test_luminance_uint8_and_float_agree():
    rng = np.random.default_rng(0)
    a = rng.integers(0, 256, size=(3, 5, 7, 3), dtype=np.uint8)
    g8 = luminance(a)
    gf = luminance(a.astype(np.float32) / 255)
    assert g8.shape == (3, 5, 7) and g8.dtype == np.float32
    np.testing.assert_allclose(g8, gf, atol=1e-6)
    np.testing.assert_allclose(luminance(np.full((1, 2, 2, 3), 255, np.uint8)), 1.0, atol=1e-6)
    # green weighs most (BT.601)
    px = np.zeros((1, 1, 1, 3), np.uint8)
    px[..., 1] = 255
    assert abs(float(luminance(px).item()) - 0.587) < 1e-6


# --------------------------------------------------------------------------- sectors

@pytest.mark.parametrize("n_sectors", [4, 11])
def test_bright_spot_in_sector_k_gives_k_synthetic(n_sectors):
    H, W = 60, 80
    rng = np.random.default_rng(1)
    frames = []
    for k in range(n_sectors):
        x, y = polar(W, H, (k + 0.5) * 2 * math.pi / n_sectors, 0.35 * min(H, W))
        frames.append(0.15 * rng.random((H, W)) + 0.8 * spot(H, W, x, y, sigma=2.5))
    got = brightness_sector(np.stack(frames), n_sectors)
    assert got.tolist() == list(range(n_sectors))


def test_bright_spot_in_sector_k_gives_k_on_real_background(fire):
    """A bright spot added to real (dimmed) fire frames: the spot's sector wins over the fire."""
    n_sectors = 11
    base = fire[:n_sectors].astype(np.float32) / 255 * 0.35
    H, W = base.shape[1:3]
    frames = []
    for k in range(n_sectors):
        x, y = polar(W, H, (k + 0.5) * 2 * math.pi / n_sectors, 0.38 * min(H, W))
        frames.append(np.clip(base[k] + 0.9 * spot(H, W, x, y, sigma=2.5)[..., None], 0, 1))
    assert brightness_sector(np.stack(frames), n_sectors).tolist() == list(range(n_sectors))


def test_brightest_point_and_min_radius():
    H, W = 40, 40
    f = spot(H, W, 19.5, 19.5, sigma=3, peak=1.0) + spot(H, W, 34, 19.5, sigma=2, peak=0.6)
    x, y = brightest_point(f[None])
    assert abs(x[0] - 19.5) <= 1 and abs(y[0] - 19.5) <= 1      # the central electrode wins...
    x, y = brightest_point(f[None], min_radius=0.4)              # ...unless the centre is excluded
    assert abs(x[0] - 34) <= 1 and abs(y[0] - 19.5) <= 1
    assert brightness_sector(f[None], 4, min_radius=0.4)[0] in (0, 3)   # on the +x axis: 0 or 3


def test_pointer_sector_known_angles():
    W, H = 200, 100
    cx, cy = (W - 1) / 2, (H - 1) / 2
    # quadrants, counter-clockwise on screen from 3 o'clock (y grows downwards)
    assert pointer_sector(cx + 10, cy - 10, W, H, 4) == 0
    assert pointer_sector(cx - 10, cy - 10, W, H, 4) == 1
    assert pointer_sector(cx - 10, cy + 10, W, H, 4) == 2
    assert pointer_sector(cx + 10, cy + 10, W, H, 4) == 3
    assert pointer_sector(cx, cy, W, H, 4) == 0                 # exactly on the centre
    # eleven sectors, pointer in the middle of each; arrays broadcast
    ang = (np.arange(11) + 0.5) * 2 * np.pi / 11
    xs, ys = cx + 30 * np.cos(ang), cy - 30 * np.sin(ang)
    got = pointer_sector(xs, ys, W, H, 11)
    assert isinstance(got, np.ndarray) and got.tolist() == list(range(11))
    # just either side of a sector boundary
    b = 3 * 2 * np.pi / 8
    assert pointer_sector(cx + 40 * np.cos(b - 1e-3), cy - 40 * np.sin(b - 1e-3), W, H, 8) == 2
    assert pointer_sector(cx + 40 * np.cos(b + 1e-3), cy - 40 * np.sin(b + 1e-3), W, H, 8) == 3
    assert pointer_sector(50, 50, 100, 100, 4, centre=(60, 60)) == 1


def test_pointer_on_the_spot_gives_the_spots_sector():
    """The training quantiser and the live one share one convention."""
    H, W = 90, 120
    rng = np.random.default_rng(2)
    pts = rng.uniform([5, 5], [W - 5, H - 5], size=(25, 2))
    frames = np.stack([spot(H, W, x, y, sigma=1.5) for x, y in pts])
    bx, by = brightest_point(frames, blur=0.02)
    assert np.all(np.abs(bx - pts[:, 0]) <= 1) and np.all(np.abs(by - pts[:, 1]) <= 1)
    np.testing.assert_array_equal(brightness_sector(frames, 7, blur=0.02),
                                  pointer_sector(bx, by, W, H, 7))


def test_sector_rejects_bad_input():
    with pytest.raises(MimicError):
        brightness_sector(np.zeros((2, 4, 4, 3)), 0)
    with pytest.raises(MimicError):
        brightness_sector(np.zeros((4, 4)), 3)                   # one frame, not a stack
    with pytest.raises(MimicError):
        pointer_sector(1, 1, 0, 10, 4)


# --------------------------------------------------------------------------- brightness levels

def test_brightness_levels_known_means(fire):
    base = fire[0].astype(np.float32) / 255
    scales = np.array([0.1, 0.25, 0.45, 0.62, 0.85, 1.0])     # away from the level boundaries
    frames = np.stack([base * s for s in scales])
    m = luminance(frames).mean(axis=(1, 2))
    lv = brightness_levels(frames, 3)
    expect = np.clip(np.floor((m - m.min()) / (m.max() - m.min()) * 3), 0, 2).astype(int)
    np.testing.assert_array_equal(lv, expect)
    assert lv[0] == 0 and lv[-1] == 2 and np.all(np.diff(lv) >= 0)


def test_brightness_levels_lamp_on_off(fire):
    dark = (fire[:10].astype(np.float32) * 0.2).astype(np.uint8)
    lit = fire[10:20]
    order = np.array([0, 0, 1, 1, 0, 1, 0, 0, 1, 1] * 2)
    frames = np.where(order[:, None, None, None] == 1, np.concatenate([lit, lit]), np.concatenate([dark, dark]))
    np.testing.assert_array_equal(brightness_levels(frames, 2), order)
    assert np.all(brightness_levels(np.zeros((4, 3, 3)), 5) == 0)      # constant: all level 0
    assert brightness_levels(frames, 2, lo=0.0, hi=1.0).max() == 0      # fixed range: all dim


# --------------------------------------------------------------------------- flame lean

def flame(H, W, x, tip_dx=0.0):
    """An elongated bright blob (a flame) whose base is at column x, tip displaced by tip_dx."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    t = np.clip((H * 0.8 - yy) / (H * 0.6), 0, 1)                      # 0 at the base, 1 at the tip
    cx = x + tip_dx * t
    return np.exp(-((xx - cx) ** 2) / (2 * 2.0 ** 2) - ((yy - H * 0.5) ** 2) / (2 * (H * 0.2) ** 2))


def test_flame_mass_shifted_left_is_left():
    H, W = 60, 40
    rng = np.random.default_rng(3)
    tips = [0, 0, -8, 0, 8, 0, -8, 8, 0, 0]
    frames = np.stack([0.05 * rng.random((H, W)) + 0.95 * flame(H, W, 19.5, d) for d in tips])
    codes, off = flame_lean(frames, return_offsets=True)
    names = [LEAN_NAMES[c] for c in codes]
    assert names == ["centre" if d == 0 else ("left" if d < 0 else "right") for d in tips]
    assert np.all(off[np.array(tips) < 0] < 0) and np.all(off[np.array(tips) > 0] > 0)
    # neutral = the frame centre: the same here, the flame stands in the middle
    np.testing.assert_array_equal(flame_lean(frames, neutral="frame"), codes)


def test_flame_lean_neutral_clip_vs_frame():
    """A candle standing left of the picture centre: 'clip' judges lean from its own resting place."""
    H, W = 60, 60
    tips = [0, 0, 0, -6, 6, 0, 0]
    frames = np.stack([flame(H, W, 15, d) for d in tips])
    clip = [LEAN_NAMES[c] for c in flame_lean(frames, neutral="clip")]
    assert clip == ["centre", "centre", "centre", "left", "right", "centre", "centre"]
    assert all(LEAN_NAMES[c] == "left" for c in flame_lean(frames, neutral="frame")[[0, 1, 2, 3, 5, 6]])
    # an explicit neutral column
    assert LEAN_NAMES[flame_lean(frames, neutral=15.0)[0]] == "centre"


def test_flame_lean_real_frames_moved_on_a_canvas(fire):
    """Real fire frames placed on a wider dark canvas: moving them moves the mass by exactly that much."""
    H, W = fire.shape[1:3]
    pos = [16, 16, 16, 4, 16, 28, 16, 16, 16]           # column of the frame's left edge on a 96-wide canvas
    frames = np.zeros((len(pos), H, 96, 3), np.uint8)
    for i, x in enumerate(pos):
        frames[i, :, x:x + W] = fire[60]
    codes, off = flame_lean(frames, dead_zone=0.05, return_offsets=True)
    assert [LEAN_NAMES[c] for c in codes] == ["centre"] * 3 + ["left", "centre", "right"] + ["centre"] * 3
    np.testing.assert_allclose(off[[3, 5]], [-12 / 96, 12 / 96], atol=1e-9)


def test_flame_lean_real_frames_mirrored(fire):
    """Mirroring real frames mirrors the lean about the frame centre: left and right swap."""
    frames = fire[::4]
    codes, off = flame_lean(frames, neutral="frame", return_offsets=True)
    mcodes, moff = flame_lean(frames[:, :, ::-1], neutral="frame", return_offsets=True)
    np.testing.assert_allclose(moff, -off, atol=1e-9)
    np.testing.assert_array_equal(mcodes, 2 - codes)
    assert len(set(codes.tolist())) > 1                  # the real clip does lean both ways


def test_flame_lean_dead_zone_auto_and_errors(fire):
    codes, off = flame_lean(fire, dead_zone="auto", return_offsets=True)
    frac_centre = np.mean(codes == 1)
    assert 0.4 <= frac_centre <= 0.6                     # median |offset|: about half are centre
    assert np.all(off[codes == 0] < 0) and np.all(off[codes == 2] > 0)
    wide = flame_lean(fire, dead_zone=1.0)
    assert np.all(wide == 1)                             # a dead zone as wide as the frame: all centre
    for bad in [dict(level=1.5), dict(dead_zone=-1), dict(dead_zone="wide"), dict(neutral="middle")]:
        with pytest.raises(MimicError):
            flame_lean(fire[:3], **bad)


# --------------------------------------------------------------------------- wave gestures

def moving_bar(frames, x0, x1, width=6, value=0.0):
    """Paint a vertical bar moving linearly from column x0 to x1 over the frames."""
    out = frames.astype(np.float32) / (255 if frames.dtype == np.uint8 else 1)
    out = out.copy()
    n, H, W = out.shape[:3]
    for i, x in enumerate(np.linspace(x0, x1, n)):
        a = int(round(x)) - width // 2
        out[i, :, max(a, 0):max(a + width, 0)] = value
    return out


def run_detector(det, frames):
    return [det.update(f) for f in frames]


def test_wave_synthetic_bar_directions():
    H, W = 48, 64
    still = np.full((16, H, W), 0.2, np.float32)
    right = run_detector(WaveGestureDetector(), moving_bar(still, 5, 58, value=1.0))
    left = run_detector(WaveGestureDetector(), moving_bar(still, 58, 5, value=1.0))
    assert "right" in right and "left" not in right
    assert "left" in left and "right" not in left
    # mirror swaps the answer
    mirrored = run_detector(WaveGestureDetector(mirror=True), moving_bar(still, 5, 58, value=1.0))
    assert "left" in mirrored and "right" not in mirrored
    # no motion at all: nothing
    assert set(run_detector(WaveGestureDetector(), still)) == {None}


@pytest.mark.parametrize("start", [0, 100, 200])
def test_wave_real_frames_with_moving_hand(fire, start):
    """A dark 'hand' sweeping across real, flickering fire frames (about half a second)."""
    frames = fire[start:start + 16]
    right = run_detector(WaveGestureDetector(), moving_bar(frames, 4, 60, width=10, value=0.0))
    left = run_detector(WaveGestureDetector(), moving_bar(frames, 60, 4, width=10, value=0.0))
    assert right.count("right") >= 5 and "left" not in right
    assert left.count("left") >= 5 and "right" not in left


def test_wave_real_flicker_alone_is_no_gesture(fire):
    """Eight seconds of real fire with nobody waving: the flicker never reads as a wave."""
    assert set(run_detector(WaveGestureDetector(), fire)) == {None}


def test_wave_real_patch_moving_over_a_real_frame(fire):
    """A real image patch (a piece of flame) carried across a still real frame."""
    bg = fire[5]
    patch = fire[120, 30:60, 20:32]
    H, W = bg.shape[:2]
    xs = np.linspace(0, W - 12, 14).round().astype(int)
    frames = np.repeat(bg[None], len(xs), axis=0)
    for i, x in enumerate(xs):
        frames[i, 15:45, x:x + 12] = patch
    assert "right" in run_detector(WaveGestureDetector(), frames)
    got = run_detector(WaveGestureDetector(), frames[::-1])
    assert "left" in got and "right" not in got


def test_wave_hysteresis_ends_and_flips():
    H, W = 40, 80
    still = np.full((10, H, W), 0.1, np.float32)
    sweep_r = moving_bar(np.full((16, H, W), 0.1, np.float32), 5, 75, value=1.0)
    sweep_l = moving_bar(np.full((16, H, W), 0.1, np.float32), 75, 5, value=1.0)
    det = WaveGestureDetector()
    s1 = run_detector(det, sweep_r)
    assert s1[-1] == "right"
    s2 = run_detector(det, still)                        # motion stops: the gesture ends
    assert s2[-1] is None
    run_detector(det, sweep_r)
    s3 = run_detector(det, sweep_l)                      # reversal flips without stopping first
    assert "left" in s3 and s3[-1] == "left"
    det.reset()
    assert det.state is None and det.travel == 0.0


def test_wave_detector_validation():
    for bad in [dict(window=2), dict(on=0.1, off=0.2), dict(diff_threshold=0), dict(min_motion=1.0)]:
        with pytest.raises(MimicError):
            WaveGestureDetector(**bad)
    with pytest.raises(MimicError):
        WaveGestureDetector().update(np.zeros((2, 3, 4, 3)))


def test_wave_large_frames_are_downsampled():
    H, W = 120, 640                                      # wider than max_width: block-averaged
    still = np.full((20, H, W), 0.2, np.float32)
    got = run_detector(WaveGestureDetector(), moving_bar(still, 20, 620, width=40, value=1.0))
    assert "right" in got and "left" not in got


# --------------------------------------------------------------------------- auto labels

def test_parse_auto_labels():
    assert parse_auto_labels("lean") == ("lean", 3)
    assert parse_auto_labels(" Sector:11 ") == ("sector", 11)
    assert parse_auto_labels("brightness:2") == ("brightness", 2)
    for bad in ["tilt", "sector", "sector:1", "sector:x", "brightness:", "lean:3"]:
        with pytest.raises(MimicError):
            parse_auto_labels(bad)


def test_auto_labels_names_and_ids(fire):
    lab, names = auto_labels(fire, "brightness:3")
    assert set(names) <= {"level0", "level1", "level2"} and "level0" in names
    lv = brightness_levels(fire, 3)
    assert [names[i] for i in lab] == [f"level{k}" for k in lv]
    lab, names = auto_labels(fire, "lean")
    assert names == [n for n in LEAN_NAMES if n in names]
    assert [names[i] for i in lab] == [LEAN_NAMES[c] for c in flame_lean(fire)]
    # symbols no frame has are left out
    H, W = 30, 30
    x, y = polar(W, H, 0.3, 10)
    lab, names = auto_labels(np.stack([spot(H, W, x, y)] * 3), "sector:6")
    assert names == ["sector0"] and lab.tolist() == [0, 0, 0] and lab.dtype == np.int32
