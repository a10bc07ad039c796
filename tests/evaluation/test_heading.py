"""Heading change after direction commands (mimic.evaluation.heading) and the must-show run on the
bundled walks: `mimic fit --auto-labels heading:3`, 60 s of left/straight/right commands every 5 s."""
import json
from pathlib import Path

import numpy as np
import pytest

from mimic.evaluation.heading import heading_response, root_heading
from mimic.ops import rotations as rot

CMU = Path(__file__).resolve().parents[2] / "src" / "mimic" / "data" / "cmu"
NAMES = ["left", "straight", "right", "clumsy"]


def test_heading_response_textbook():
    fps = 10.0
    # 3 windows of 5 s: left command turning +20 deg/s after 1 s, straight, right command that turns left
    rate = np.r_[np.zeros(10), np.full(40, 20.0), np.zeros(50), np.full(50, 5.0)]
    psi = np.radians(np.cumsum(rate) / fps)
    command = np.repeat([0, 1, 2], 50)
    label = np.r_[np.full(10, 1), np.full(40, 0), np.full(50, 1), np.full(20, 1), np.full(30, 2)]
    r = heading_response(psi, command, label, NAMES, fps)
    assert r["commands"] == 3 and r["turn_commands"] == 2
    left, straight, right = r["per_command"]
    assert left["heading_change_deg"] == pytest.approx(20.0 * 40 / 10, abs=1e-9)     # steps into frames 10..49
    assert left["right_sign"] is True and left["latency_s"] == pytest.approx(1.0)
    assert straight["right_sign"] is None and straight["turn_rate_deg_s"] == pytest.approx(0.0)
    assert right["right_sign"] is False and r["right_sign_share"] == 0.5
    assert right["heading_change_after_reached_deg"] == pytest.approx(5.0 * 29 / 10)
    assert heading_response(psi, command, label, ["a", "b", "c"], fps) is None        # no turn classes


def test_root_heading_unwraps_and_reads_z_up():
    a = np.radians(np.linspace(0, 720, 200))
    R = rot.yaw_R(a)
    assert np.allclose(root_heading(R, np.eye(3)), a)
    M = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])          # Y-up -> Z-up file axes
    assert np.allclose(root_heading(M.T @ R @ M, M), a)


@pytest.mark.slow
def test_walks_turn_the_way_they_are_told(tmp_path, cli):
    """Must-show: fit the bundled walks with --auto-labels heading:3 and nothing else (heading classes
    mirror by default, θ automatic), then 60 s with left/straight/right commands every 5 s, for 4 seeds: ≥ 95 % of commands reached within 3 s and
    ≥ 95 % of the turn commands turn the commanded way (mimic evaluate)."""
    files = [CMU / f for f in ("142_02.bvh", "142_03.bvh", "142_08.bvh", "142_09.bvh", "142_11.bvh")]
    model = tmp_path / "steer.npz"
    r = cli("fit", *files, "--auto-labels", "heading:3", "-o", model, "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert len(info["clips"]) == 10 and info["theta_auto"], info["clips"]     # the walks and their mirror images
    seq = ["left", "straight", "right"]
    lat, signs = [], []
    for seed in range(4):
        cmds = [f"{seq[(k + seed) % 3]}@{5 * k}" for k in range(12)]
        args = [a for c in cmds for a in ("--command", c)]
        out, tl = tmp_path / f"s{seed}.bvh", tmp_path / f"s{seed}.csv"
        r = cli("synth", model, "-o", out, "--seconds", "60", "--seed", seed, "--timeline", tl, *args, "-q")
        assert r.returncode == 0, r.stderr
        r = cli("evaluate", model, out, "--timeline", tl, "--json")
        assert r.returncode == 0, r.stderr
        rep = json.loads(r.stdout)
        lat += [d["latency_s"] for d in rep["responsiveness"]["per_command"]]
        signs += [d["right_sign"] for d in rep["steering"]["per_command"] if d["sign"] != 0]
        rates = rep["steering"]["mean_turn_rate_deg_s"]
        assert rates["left"] > 10 > abs(rates["straight"]) and rates["right"] < -10, rates
    reached = np.mean([x is not None and x <= 3.0 for x in lat])
    assert len(lat) == 48 and reached >= 0.95, lat
    assert len(signs) == 32 and np.mean(signs) >= 0.95, signs
