"""Direction and speed symbols for mocap (mimic.inputs.steering), the BVH adapter's --auto-labels
heading:N / speed:N, and their generality on rig variants."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fixture_models import HIERARCHY
from mimic.errors import MimicError
from mimic.formats import read_inputs
from mimic.formats.bvh import parse_bvh, write_bvh
from mimic.inputs.steering import (parse_steering_spec, speed_classes, speed_names, speed_rank, steering_labels,
                                   turn_classes, turn_names, turn_rate, turn_sign, window_mean, window_mode)
from mimic.ops import rotations as rot

FPS = 30.0


# --------------------------------------------------------------------------- the pure functions

def test_parse_spec():
    assert parse_steering_spec("heading:3") == [("heading", 3)]
    assert parse_steering_spec("speed:2, heading:5") == [("heading", 5), ("speed", 2)]
    for bad in ("heading", "heading:1", "heading:x", "speed:10", "lean", "heading:3,heading:2", "sector:4"):
        with pytest.raises(MimicError):
            parse_steering_spec(bad)


def test_turn_rate_textbook_and_clip_boundaries():
    # two clips: +30 deg/s then -60 deg/s; the window never crosses the boundary
    psi = np.concatenate([np.radians(30) * np.arange(90) / FPS, 5.0 + np.radians(-60) * np.arange(60) / FPS])
    w = np.degrees(turn_rate(psi, FPS, [0, 90], [90, 150]))
    assert np.allclose(w[:90], 30) and np.allclose(w[90:], -60)
    m = window_mean(np.r_[np.ones(90), 3 * np.ones(60)], FPS, [0, 90], [90, 150])
    assert np.allclose(m[:90], 1) and np.allclose(m[90:], 3)


def test_turn_names_and_signs():
    assert turn_names(2) == ["left", "right"]
    assert turn_names(3) == ["left", "straight", "right"]
    assert turn_names(5) == ["hard-left", "left", "straight", "right", "hard-right"]
    assert speed_names(2) == ["slow", "fast"] and speed_names(3) == ["slow", "medium", "fast"]
    for n in range(2, 10):
        names = turn_names(n)
        assert len(set(names)) == n
        signs = [turn_sign(x) for x in names]
        assert signs == sorted(signs, reverse=True)                 # leftmost first
        assert signs.count(0) == n % 2 and signs.count(1) == n // 2
        for sp in speed_names(3):
            assert turn_sign(f"{names[0]}+{sp}") == 1 and speed_rank(f"{names[0]}+{sp}") == speed_names(3).index(sp)
    assert turn_sign("clumsy") is None and speed_rank("left") is None


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 9), st.integers(0, 10_000))
def test_turn_classes_fill_magnitude_bands_equally_and_follow_the_sign(n, seed):
    rng = np.random.default_rng(seed)
    w = rng.normal(size=3000) * rng.uniform(0.1, 3)
    codes, thr = turn_classes(w, n)
    names = turn_names(n)
    signs = np.array([turn_sign(x) for x in names])[codes]
    turning = signs != 0
    assert np.all(np.sign(w[turning]) == signs[turning])            # left classes for positive rates
    bands = n // 2 + n % 2
    assert len(thr) == bands - 1 and thr == sorted(thr)
    # every magnitude band holds about 1/bands of the frames
    mag_band = np.abs(codes - (n // 2 if n % 2 else (n - 1) / 2))
    counts = np.unique(np.round(mag_band * 2), return_counts=True)[1]
    assert counts.min() >= 3000 / bands - 5 and counts.max() <= 3000 / bands + 5
    # a larger magnitude never gets a milder class
    order = np.argsort(np.abs(w))
    assert np.all(np.diff(mag_band[order]) >= 0)


def test_speed_classes_equal_counts():
    v = np.random.default_rng(0).gamma(2.0, size=999)
    codes, thr = speed_classes(v, 3)
    assert np.bincount(codes).tolist() == [333, 333, 333]
    assert np.all(v[codes == 0].max() <= v[codes == 1].min())


def test_window_mode_removes_flicker_but_keeps_long_runs():
    c = np.zeros(300, dtype=int)
    c[100:200] = 2
    c[50] = 1                      # one-frame flicker
    c[150:152] = 0
    out = window_mode(c, 3, FPS, [0], [300])
    assert out[50] == 0 and np.all(out[150:152] == 2)
    assert np.all(out[:90] == 0) and np.all(out[110:190] == 2) and np.all(out[210:] == 0)


def test_combined_labels_are_the_product():
    psi = np.radians(np.cumsum(np.r_[np.full(120, 40.0), np.zeros(120), np.full(120, -40.0)]) / FPS)
    speed = np.r_[np.full(60, 1.0), np.full(60, 5.0)] .repeat(1)
    speed = np.tile(speed, 3)
    labels, names, info = steering_labels(psi, speed, FPS, [0], [360], "heading:3,speed:2")
    shown = [names[i] for i in labels]
    assert set(names) <= {f"{h}+{s}" for h in turn_names(3) for s in speed_names(2)}
    assert shown[30] == "left+slow" and shown[90] == "left+fast" and shown[330] == "right+fast"
    assert shown[150] == "straight+slow"
    assert info["heading"]["names"] == turn_names(3) and len(info["speed"]["thresholds"]) == 1


# --------------------------------------------------------------------------- the BVH adapter on rig variants

def phased_walk(rates_deg_s, seconds_each=4.0, speed=25.0, seed=0):
    """Channels of the fixture skeleton walking with piecewise constant yaw rates, legs swinging."""
    skel = parse_bvh(HIERARCHY + "MOTION\nFrames: 1\nFrame Time: 0.0333333\n" + " ".join(["0"] * 18) + "\n")[0]
    rng = np.random.default_rng(seed)
    per = int(seconds_each * FPS)
    rate = np.repeat(np.asarray(rates_deg_s, dtype=float), per)
    n = len(rate)
    t = np.arange(n) / FPS
    ph = 2 * np.pi * 1.1 * t
    yaw = np.cumsum(rate) / FPS + 5 * np.sin(0.5 * ph)                   # the hips sway with each step
    x = np.cumsum(np.sin(np.radians(yaw)) * speed / FPS)
    z = np.cumsum(np.cos(np.radians(yaw)) * speed / FPS)
    s = np.sin(ph)
    ch = np.zeros((n, 18))
    ch[:, 0], ch[:, 1], ch[:, 2] = x, 9 + 0.3 * np.abs(s), z
    ch[:, 3], ch[:, 4], ch[:, 5] = 2 * s, 3 * np.cos(ph), yaw
    ch[:, 7], ch[:, 10], ch[:, 13], ch[:, 16] = 5 * s, -3 * s, 30 * s, -30 * s
    ch[:, 6:] += rng.normal(scale=0.3, size=(n, 12))
    return skel, ch


def z_up_copy(skel, ch):
    """The same motion authored Z-up: offsets and root positions mapped, root rotation conjugated."""
    from mimic.ops.skeleton import Skeleton

    M = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    meta = skel.to_meta()
    meta["offsets"] = (np.array(meta["offsets"]) @ M.T).tolist()
    for e in meta["end_sites"]:
        e["offset"] = (M @ np.array(e["offset"])).tolist()
    z = ch.copy()
    z[:, 0:3] = ch[:, 0:3] @ M.T
    for j in range(skel.n_joints):
        c0 = skel.channel_starts[j] + (3 if j == 0 else 0)
        o = skel.rotation_order(j)
        z[:, c0:c0 + 3] = rot.R2E(M @ rot.E2R(ch[:, c0:c0 + 3], o) @ M.T, o)
    return Skeleton.from_meta(meta), z


def test_bvh_auto_labels_follow_the_turns(tmp_path):
    skel, ch = phased_walk([40, 0, -40, 0, 40])
    write_bvh(tmp_path / "w.bvh", skel, ch, 1 / FPS)
    fs = read_inputs([tmp_path / "w.bvh"], auto_labels="heading:3")
    shown = np.array([fs.label_names[i] for i in fs.labels])
    per = int(4 * FPS)
    mid = lambda k: shown[k * per + 30:(k + 1) * per - 30]  # noqa: E731
    assert np.all(mid(0) == "left") and np.all(mid(2) == "right") and np.all(mid(4) == "left")
    assert np.all(mid(1) == "straight") and np.all(mid(3) == "straight")
    assert fs.source_meta["steering"]["heading"]["names"] == ["left", "straight", "right"]


@pytest.mark.parametrize("variant", ["z_up", "turned", "mirrored"])
def test_bvh_auto_labels_on_rig_variants(variant, tmp_path):
    """Z-up authoring and a turned start give the same labels; the mirror image swaps left and right."""
    skel, ch = phased_walk([35, -10, -45, 5, 25], seed=2)
    write_bvh(tmp_path / "a.bvh", skel, ch, 1 / FPS)
    a = read_inputs([tmp_path / "a.bvh"], auto_labels="heading:3", mirror=False)
    la = [a.label_names[i] for i in a.labels]
    up = "y"
    if variant == "z_up":
        skel2, ch2 = z_up_copy(skel, ch)
        up = "z"
    elif variant == "turned":
        skel2, ch2 = skel, ch.copy()
        ch2[:, 5] += 137.0
        R = rot.yaw_R(math.radians(137.0))
        ch2[:, 0:3] = ch[:, 0:3] @ R.T
    else:
        from mimic.ops.mirror import mirror_channels
        skel2, ch2 = skel, mirror_channels(skel, ch)
    write_bvh(tmp_path / "b.bvh", skel2, ch2, 1 / FPS)
    from mimic.formats.bvh import BVHAdapter
    b = BVHAdapter().label_frames(BVHAdapter().read(tmp_path / "b.bvh", up=up), "heading:3")
    lb = [b.label_names[i] for i in b.labels]
    if variant == "mirrored":
        lb = [{"left": "right", "right": "left"}.get(x, x) for x in lb]
    agree = np.mean(np.array(la) == np.array(lb))
    assert agree > 0.97, agree


def test_mirror_option_doubles_the_clips_with_the_same_labels(tmp_path):
    skel, ch = phased_walk([40, -20])
    write_bvh(tmp_path / "w.bvh", skel, ch, 1 / FPS)
    fs = read_inputs([tmp_path / "w.bvh"], mirror=True)
    assert fs.clip_names == ["w", "w~mirrored"] and fs.label_names == ["w"] and np.all(fs.labels == 0)
    h = fs.source["heading"]
    n = len(ch)
    w = np.degrees(turn_rate(h, FPS, fs.clip_starts, fs.clip_stops))
    assert np.allclose(w[n:], -w[:n], atol=1.0)             # the mirror turns the other way
    both = read_inputs([tmp_path / "w.bvh"], mirror=True, auto_labels="heading:3")
    names = [both.label_names[i] for i in both.labels]
    assert names[60] == "left" and names[n + 60] == "right"


def test_cli_fit_auto_labels_for_bvh_and_bad_combinations(tmp_path, cli):
    skel, ch = phased_walk([40, 0, -40, 0, 40, -40], seed=1)
    write_bvh(tmp_path / "w.bvh", skel, ch, 1 / FPS)
    r = cli("fit", tmp_path / "w.bvh", "--auto-labels", "heading:3", "--mirror", "-o", tmp_path / "m.npz")
    assert r.returncode == 0, r.stderr
    assert "labels: left" in r.stdout and "straight" in r.stdout and "right" in r.stdout
    for args, msg in [(["--auto-labels", "lean"], "heading:N"), (["--size", "10x10"], "video inputs only"),
                      (["--auto-labels", "heading:3", "--labels", tmp_path / "w.bvh"], "give one of them")]:
        r = cli("fit", tmp_path / "w.bvh", *args, "-o", tmp_path / "x.npz")
        assert r.returncode == 2 and msg in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert not (tmp_path / "x.npz").exists()


@pytest.mark.parametrize("spec, mirror, clips", [("heading:3", None, 2), ("heading:3,speed:2", None, 2),
                                                 ("speed:2", None, 1), ("heading:3", False, 1), (None, None, 1),
                                                 (None, True, 2)])
def test_turn_classes_mirror_by_default(tmp_path, spec, mirror, clips):
    """heading:N reads every clip mirrored too unless mirror=False (--no-mirror); nothing else mirrors unasked."""
    skel, ch = phased_walk([40, -20])
    write_bvh(tmp_path / "w.bvh", skel, ch, 1 / FPS)
    opts = {k: v for k, v in (("auto_labels", spec), ("mirror", mirror)) if v is not None}
    fs = read_inputs([tmp_path / "w.bvh"], **opts)
    assert fs.n_clips == clips, fs.clip_names


def test_turn_classes_on_a_rig_without_left_right_names_read_it_unmirrored(tmp_path, capsys):
    """The default mirroring of heading:N needs left/right joint pairs: without them the file is read as it
    is, with one warning naming --no-mirror; an explicit mirror=True is still an error."""
    skel, ch = phased_walk([40, -20])
    text = (tmp_path / "x.bvh")
    write_bvh(text, skel, ch, 1 / FPS)
    src = text.read_text()
    for side in ("Left", "Right"):             # joint names without a side: nothing pairs up
        src = src.replace(f"JOINT {side}", f"JOINT {side[0]}x")
    assert "Left" not in src and "Right" not in src
    text.write_text(src)
    fs = read_inputs([text], auto_labels="heading:3")
    err = capsys.readouterr().err
    assert fs.n_clips == 1 and err.count("\n") == 1 and "--no-mirror" in err, err
    with pytest.raises(MimicError, match="cannot mirror"):
        read_inputs([text], auto_labels="heading:3", mirror=True)
