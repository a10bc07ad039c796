"""Ctrl-C and SIGTERM on real processes: exit 130 / 143, one line, no partial output, no temporary folder."""
import os
import select
import signal
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(str(resources.files("mimic") / "data" / "cmu"))
WALKS = [DATA / f for f in ("142_02.bvh", "142_03.bvh", "142_08.bvh", "142_09.bvh", "142_11.bvh")]


def start(*args, tmp: Path, progress: str | None = None) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), TMPDIR=str(tmp), MIMIC_CACHE=str(tmp / "cache"))
    if progress is not None:
        env["MIMIC_PROGRESS"] = progress
    return subprocess.Popen([sys.executable, "-m", "mimic", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=tmp)


def wait_for_line(proc: subprocess.Popen, needle: str, timeout: float = 60.0, stream: str = "stdout") -> str:
    """Read ``stream`` (stdout or stderr) until a line containing ``needle`` (bounded in time); the line."""
    pipe = getattr(proc, stream)
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        ready, _, _ = select.select([pipe], [], [], 0.5)
        if ready:
            line = pipe.readline()
            if needle in line:
                return line
            if not line and proc.poll() is not None:
                break
    proc.kill()
    rest = proc.stderr.read() if stream == "stdout" else ""
    raise AssertionError(f"the process never printed {needle!r} on {stream}: {rest}")


def record(url: str) -> None:
    """Record half a second in one viewer session and wait for the rendered file."""
    from websockets.sync.client import connect

    from mimic.viewer import messages as M

    with connect(url.replace("http://", "ws://") + "ws", open_timeout=30) as ws:
        assert M.parse_server(ws.recv(timeout=30)).type == "hello"
        ws.send(M.Record(action="start").to_json())
        frames = 0
        while frames < 15:
            frames += isinstance(ws.recv(timeout=30), bytes)
        ws.send(M.Record(action="stop").to_json())
        for _ in range(2000):
            msg = ws.recv(timeout=30)
            if isinstance(msg, str):
                m = M.parse_server(msg)
                if m.type == "recording" and m.state in ("stopped", "failed", "empty"):
                    assert m.state == "stopped", m
                    return
        raise AssertionError("the recording never finished")


def _long_walks(tmp: Path, copies: int = 40) -> list[Path]:
    """Two walks played ``copies`` times over (about 38k frames): a fit that lasts several seconds."""
    import numpy as np

    from mimic.formats.bvh import read_bvh, write_bvh

    out = []
    for p in WALKS[:2]:
        skel, ch, ft = read_bvh(p)
        q = tmp / f"long_{p.name}"
        write_bvh(q, skel, np.tile(ch, (copies, 1)), ft)
        out.append(q)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_fit_leaves_no_model(tmp_path, sig, code):
    """The signal arrives inside the fit: after its first progress line (the command is running), on a fit
    that lasts longer than that (not after a fixed sleep, which a fast machine outruns)."""
    out = tmp_path / "out"
    out.mkdir()
    inputs = _long_walks(tmp_path)
    proc = start("fit", *inputs, "-o", out / "m.npz", tmp=tmp_path, progress="lines")
    wait_for_line(proc, " s, ", stream="stderr")       # a heartbeat: "mimic: 2.0 s, <stage> …"
    assert proc.poll() is None, "the fit ended before it could be interrupted"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    lines = err.splitlines()
    assert lines[-1] == "mimic: interrupted" and all(" s, " in ln for ln in lines[:-1]), err
    assert list(out.iterdir()) == []      # no model, no temporary


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_a_stopped_server_removes_its_folder(tmp_path, sig, code):
    from fixture_models import bvh_walk_model

    model = tmp_path / "walk.npz"
    bvh_walk_model(tmp_path).save(model)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = start("serve", model, "--port", 0, "--no-browser", tmp=tmp)
    url = wait_for_line(proc, "mimic viewer on").split()[3]
    record(url)                           # a recording makes the server's folder
    made = [p for p in tmp.iterdir() if p.name.startswith("mimic-viewer-")]
    assert len(made) == 1 and list(made[0].rglob("*.bvh"))
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert err == "mimic: interrupted\n"
    assert [p for p in tmp.iterdir() if p.name != "cache"] == []
