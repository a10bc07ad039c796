"""mimic.evaluation.metrics on hand-made cases with known answers."""
import numpy as np
import pytest

from fixture_models import make_timeline
from mimic.evaluation.metrics import (accel_magnitudes, clipwise, command_compliance, command_latencies, copied_runs,
                            evaluate_mocap, floor_range, frame_change, jerk_magnitudes, latency_summary,
                            lowest_per_second, novelty,
                            repetition, root_jumps, root_steps, skating, stalls, transition_mask,
                            transition_spans)

FPS = 30.0


# --------------------------------------------------------------------------- kinematics

def test_constant_velocity_joint_has_zero_acceleration_and_jerk():
    t = np.arange(50) / FPS
    P = np.stack([np.stack([1.3 * t, -0.4 * t + 2, 0.7 * t], 1), np.zeros((50, 3))], 1)   # (50, 2, 3)
    a = accel_magnitudes(P, FPS)
    j = jerk_magnitudes(P, FPS)
    assert a.shape == (48, 2) and j.shape == (47, 2)
    np.testing.assert_allclose(a, 0.0, atol=1e-9)
    np.testing.assert_allclose(j, 0.0, atol=1e-6)


def test_known_polynomial_gives_known_acceleration_and_jerk():
    # x(t) = c t^3: acceleration 6 c t, jerk 6 c (both exact for these stencils)
    c = 2.5
    t = np.arange(40) / FPS
    P = np.zeros((40, 1, 3))
    P[:, 0, 0] = c * t ** 3
    np.testing.assert_allclose(jerk_magnitudes(P, FPS)[:, 0], 6 * c, rtol=1e-6)
    np.testing.assert_allclose(accel_magnitudes(P, FPS)[:, 0], 6 * c * t[1:-1], rtol=1e-9, atol=1e-9)


def test_clipwise_never_differences_across_a_clip_boundary():
    # two clips each at constant velocity, but with a huge offset between them
    P = np.zeros((20, 1, 3))
    P[:10, 0, 0] = np.arange(10)
    P[10:, 0, 0] = 1000 + np.arange(10)
    assert accel_magnitudes(P, FPS).max() > 1e5                   # naive: a spike at the boundary
    acc = clipwise(accel_magnitudes, P, [0, 10], [10, 20], FPS)
    assert acc.shape == (16, 1) and np.allclose(acc, 0.0)


def test_transition_spans_and_mask():
    blend = np.zeros(20)
    blend[5:8] = [0.75, 0.5, 0.25]
    pos = np.arange(20.0)
    pos[5:] += 100                                          # the jump happens inside the blend: no extra cut
    assert transition_spans(blend, pos) == [(5, 8)]
    pos2 = pos.copy()
    pos2[15:] -= 50                                         # an unblended jump backwards: a hard cut
    assert transition_spans(blend, pos2) == [(5, 8), (15, 16)]
    m = transition_mask([(5, 8)], 20, 3)                    # widened to frames 4..8; stencils k..k+2
    assert m.shape == (18,)
    assert list(np.flatnonzero(m)) == [2, 3, 4, 5, 6, 7, 8]


def test_transition_frames_show_a_blend_spike_that_all_frames_dilute():
    # joint moving at constant velocity, with a positional step at frame 30 (as a bad transition would)
    n = 200
    P = np.zeros((n, 1, 3))
    P[:, 0, 0] = np.arange(n) * 0.1
    P[30:, 0, 0] += 1.0
    blend = np.zeros(n)
    blend[30:33] = [0.75, 0.5, 0.25]
    tl = make_timeline(np.arange(n, dtype=float), blend=blend)
    src = np.zeros((300, 1, 3))
    src[:, 0, 0] = np.arange(300) * 0.1 + 0.01 * np.sin(np.arange(300))
    rep = evaluate_mocap(P, FPS, ["Hips"], src, [0], [300], tl)
    tr, al = rep["acceleration"]["transition"], rep["acceleration"]["all"]
    spike = 1.0 * FPS ** 2                                  # |Δ²x| = 1 unit at the step
    assert tr["n"] == 7 and tr["output"]["p99"] == pytest.approx(spike, rel=1e-6)
    assert al["output"]["p50"] < 1e-6 < spike               # 2 spike values in 198 frames: diluted
    assert tr["ratio"]["p99"] > 10
    # every spike value lies inside the transition mask
    acc = accel_magnitudes(P, FPS)[:, 0]
    assert np.all(acc[~transition_mask(transition_spans(blend), n, 3)] < 1e-6)


# --------------------------------------------------------------------------- feet

def test_stationary_foot_has_zero_skating():
    n = 60
    F = np.zeros((n, 1, 3))
    F[:, 0] = [3.0, 0.5, -2.0]              # y-up: height 0.5, not moving
    sk = skating(F, FPS, np.ones((n, 1), bool))
    assert sk["contact_share"] == 1.0
    assert sk["mean_speed"] == 0.0 and sk["slide_per_s"] == 0.0


def test_skating_is_the_speed_while_the_contact_label_is_on():
    """One definition: whatever the height or speed, a frame counts if its contact is on, and only then."""
    n = 60
    t = np.arange(n) / FPS
    F = np.zeros((n, 2, 3))
    F[:, 0, 0] = 2.0 * t                     # joint 0: sliding at 2 units/s along x, labelled in contact
    F[:, 1, 1] = 10.0 + t                    # joint 1: rising and moving at 15 units/s, not in contact
    F[:, 1, 2] = 15.0 * t
    c = np.zeros((n, 2), bool)
    c[:, 0] = True
    sk = skating(F, FPS, c)
    assert sk["contact_share"] == pytest.approx(0.5)
    assert sk["mean_speed"] == pytest.approx(2.0) and sk["p95_speed"] == pytest.approx(2.0)
    assert sk["slide_per_s"] == pytest.approx(2.0)
    c[:, 1] = True                          # labelled in contact: a fast slide cannot escape the figure
    assert skating(F, FPS, c)["mean_speed"] == pytest.approx(8.5)


def test_skating_inside_and_outside_transitions():
    n = 90
    F = np.zeros((n, 1, 3))
    F[:, 0, 0] = np.cumsum(np.where(np.arange(n) < 30, 3.0, 1.0)) / FPS     # 3 units/s, then 1 unit/s
    blend = np.zeros(n)
    blend[5:25] = 0.5
    sk = skating(F, FPS, np.ones((n, 1), bool), blend)
    assert sk["blend_mean_speed"] == pytest.approx(3.0) and sk["plain_mean_speed"] < 1.6
    assert sk["blend_ratio"] == pytest.approx(sk["blend_mean_speed"] / sk["plain_mean_speed"])


def test_lowest_foot_per_second_and_the_floor_range():
    fps = 10
    h = np.concatenate([np.full(10, 1.0), np.full(10, 0.2), np.full(5, -5.0)])   # the half second is left out
    F = np.zeros((25, 2, 3))
    F[:, 0, 1] = h
    F[:, 1, 1] = 3.0
    assert lowest_per_second(F, fps).tolist() == [1.0, 0.2]
    assert lowest_per_second(F, fps, [0, 10], [10, 25]).tolist() == [1.0, 0.2]
    # every one-second window, the ends of clips included: here the last window reaches the -5
    sl = lowest_per_second(F, fps, [0], [25], sliding=True)
    assert len(sl) == 16 and sl[0] == 1.0 and sl[1] == 0.2 and sl[-1] == -5.0
    r = floor_range(np.array([0.1, 0.5, 1.25]), np.array([0.2, 1.0]), body_height=10.0)
    assert r["allowed"] == [pytest.approx(0.1), pytest.approx(1.1)]
    assert r["within"] == pytest.approx(2 / 3) and r["source_min"] == 0.2 and r["output_max"] == 1.25


# --------------------------------------------------------------------------- root

def test_inserted_root_jump_is_detected_and_clean_copy_is_not():
    rng = np.random.default_rng(1)
    n = 600
    src = np.cumsum(np.c_[np.full(n, 0.5), np.zeros(n), 0.05 * rng.normal(size=n)], axis=0)
    out = src[100:400].copy()
    rep_clean = root_jumps(root_steps(out), root_steps(src))
    assert rep_clean["jumps"] == 0
    out[150:] += [0.0, 0.0, 8.0]                         # teleport: step 150 goes 149 -> 150
    rep = root_jumps(root_steps(out), root_steps(src))
    assert rep["jumps"] == 1 and rep["jump_frames"] == [150]
    assert rep["max_ratio"] > 10


# --------------------------------------------------------------------------- novelty, latency, stalls

def test_longest_copied_run_on_a_hand_made_timeline():
    # clip 0 is frames 0..99, clip 1 frames 100..199
    pos = [10, 11, 12, 13,            # run of 4 in clip 0
           50, 51, 52, 53, 54, 55, 56,  # jump -> run of 7 ... but 55, 56 are blended
           99, 100, 101]             # 99 -> 100 crosses into clip 1: breaks the run
    blend = np.zeros(len(pos))
    blend[9:11] = [0.6, 0.3]
    runs = copied_runs(np.array(pos, float), blend, np.array([0, 100]))
    assert list(runs) == [4, 5, 1, 2]
    tl = make_timeline(pos, blend=blend, clips=((0, 100), (100, 200)))
    nv = novelty(tl, 200)
    assert nv["longest_copy_frames"] == 5 and nv["longest_copy_s"] == pytest.approx(5 / FPS)
    assert nv["distinct_source_frames"] == len(pos) and nv["source_share"] == pytest.approx(len(pos) / 200)
    assert nv["transition_share"] == pytest.approx(2 / len(pos))
    # spans: the blend (9, 11), and the hard cuts at 4 (13 -> 50) and 11 (56 -> 99)
    assert nv["transitions"] == 3


@pytest.mark.parametrize("k", [0, 1, 7, 45])
def test_latency_is_k_over_fps(k):
    T = 300
    command = np.full(T, -1)
    command[100:] = 1
    label = np.zeros(T, int)
    label[100 + k:] = 1
    lat = command_latencies(command, label, FPS)
    assert len(lat) == 1 and lat[0]["latency_frames"] == k
    assert lat[0]["latency_s"] == pytest.approx(k / FPS)
    s = latency_summary(lat)
    assert s["median_s"] == pytest.approx(k / FPS) and s["success"] == 1.0


def test_unreached_and_censored_commands():
    T = 600
    command = np.full(T, 0)
    command[100:] = 1                     # never shown; 500 frames = 16.7 s window: a failure
    command[590:] = 0                     # label 0 is shown: reached at once, window 10 frames
    label = np.zeros(T, int)
    lat = command_latencies(command, label, FPS)
    assert [d["latency_frames"] for d in lat] == [0, None, 0]
    s = latency_summary(lat)
    assert s["reached"] == 2 and s["censored"] == 0 and s["success"] == pytest.approx(2 / 3)
    # a command cut short by the next one before 5 s is censored, not failed
    command2 = command.copy()
    command2[130:] = 0
    s2 = latency_summary(command_latencies(command2, label, FPS))
    assert s2["censored"] == 1 and s2["success"] == 1.0


def test_command_compliance_is_the_share_of_commanded_frames_on_label():
    command = np.array([-1, -1, 0, 0, 0, 0, 1, 1, 1, 1])
    label = np.array([1, 1, 1, 0, 0, 0, 0, 0, 1, 1])
    assert command_compliance(command, label) == pytest.approx(5 / 8)
    assert command_compliance(np.full(4, -1), np.zeros(4)) is None


def test_repetition_flags_a_trapped_loop_but_not_a_forward_walk():
    fps = 10.0
    walk = np.arange(300.0)
    assert repetition(walk, fps)["longest_s"] == 0.0
    loop = np.concatenate([np.arange(100.0), np.tile(np.arange(200.0, 220.0), 10)])  # a 2 s lap, 10 times
    rp = repetition(loop, fps, window_s=5.0)
    assert rp["longest_s"] == pytest.approx(18.0)        # every frame after the first lap
    assert rp["longest_start_s"] == pytest.approx(12.0)
    assert repetition(loop, fps, window_s=1.0)["longest_s"] == 0.0   # lap longer than the window


def test_stalls_are_runs_of_a_repeated_source_frame():
    pos = np.array([1, 2, 3, 3, 3, 3, 4, 5, 5, 6], float)
    s = stalls(pos, FPS)
    assert s["runs"] == 2 and s["frames"] == 4 and s["longest_s"] == pytest.approx(4 / FPS)
    assert stalls(np.arange(10.0), FPS)["runs"] == 0


def test_frame_change():
    f = np.zeros((3, 2, 2))
    f[1] = 1.0
    f[2] = 3.0
    np.testing.assert_allclose(frame_change(f), [1.0, 2.0])


def test_transition_frames_against_the_source_frames_they_show():
    """A clean copy of the fastest source frames at transitions: against the whole source its transition
    p99 is high (those frames are rare and fast), against the same frames in the source it is 1."""
    n = 4000
    src = np.zeros((n, 1, 3))
    t = np.arange(n) / FPS
    fast = (np.arange(n) >= 2000) & (np.arange(n) < 2030)             # 0.75 % of the source
    src[:, 0, 0] = np.sin(t) + 0.5 * np.sin(20 * t) * fast
    pos = np.arange(1900, 2100, dtype=float)               # a stretch of the source played as it is ...
    blend = np.zeros(len(pos))
    blend[105:120] = 0.5        # ... with a "transition" marked over fast frames
    tl = make_timeline(pos, blend=blend, prev=np.where(blend > 0, 0.0, np.nan), clips=((0, n),))
    rep = evaluate_mocap(src[pos.astype(int)], FPS, ["j"], src, [0], [n], tl)
    acc = rep["acceleration"]
    assert acc["transition"]["ratio"]["p99"] > 2
    assert acc["transition_vs_shown"]["ratio"]["p99"] == pytest.approx(1.0, rel=0.05)
