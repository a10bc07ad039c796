"""Viewer benchmarks: delivered frame rate, command latency, concurrent sessions (loopback only).

The server runs in its own process (``mimic.viewer.server.serve`` on 127.0.0.1, a free port), the
clients in this one (``websockets``), so the two do not share one interpreter lock. Every loop is
bounded in count and time.

    python benchmarks/bench_viewer.py                 # all three, about 2 minutes
    python benchmarks/bench_viewer.py --quick         # shorter runs
    python benchmarks/bench_viewer.py --skip-video    # no 185x140 video model fit

Figures are printed as one Markdown table; docs/benchmarks.md (section 5) records a run.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from mimic.viewer import messages as M  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerProcess:
    """``serve(model)`` in a child process on 127.0.0.1."""

    def __init__(self, model_path: Path, rate: float | None):
        self.port = free_port()
        code = ("import sys; from mimic.model import MotionModel; from mimic.viewer.server import serve; "
                f"serve(MotionModel.load({str(model_path)!r}), host='127.0.0.1', port={self.port}, "
                f"open_browser=False, rate={rate!r}, max_sessions=64, ready=lambda u: print('READY', flush=True))")
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        self.proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=env, text=True)
        t0 = time.monotonic()
        line = self.proc.stdout.readline()
        if "READY" not in line or time.monotonic() - t0 > 60:
            self.proc.kill()
            raise RuntimeError("viewer server did not start")
        self.url = f"ws://127.0.0.1:{self.port}/ws"

    def close(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


async def session(url: str, seconds: float, seed: int, commands: list[str] | None = None) -> dict:
    """One client: count frames for ``seconds``; optionally send commands and time the responses."""
    import websockets

    frames, t_first, t_last = 0, None, None
    lat = []
    async with websockets.connect(f"{url}?seed={seed}", max_size=1 << 20, open_timeout=20) as ws:
        hello = M.parse_server(await ws.recv())
        pending = None
        cmd_i = 0
        next_cmd = time.monotonic() + 1.0
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            try:
                data = await asyncio.wait_for(ws.recv(), timeout=max(0.01, t_end - time.monotonic()))
            except asyncio.TimeoutError:
                break
            now = time.monotonic()
            msg = M.parse_server(data)
            if msg.type == "frame":
                frames += 1
                t_first = t_first or now
                t_last = now
                if pending and pending.get("ack") and msg.index >= pending["ack"].response_frame \
                        and "t_resp" not in pending:
                    pending["t_resp"] = now
                    pending["index"] = msg.index
                if pending and "t_resp" in pending and msg.label == hello.labels.index(pending["label"]):
                    a = pending["ack"]
                    lat.append({"response_s": pending["t_resp"] - pending["t0"],
                                "travel_s": (a.response_frame - a.frame) / hello.fps,
                                "reached_s": now - pending["t0"]})
                    pending = None
            elif msg.type == "ack" and pending is not None:
                pending["ack"] = msg
            if commands and pending is None and now >= next_cmd:
                label = commands[cmd_i % len(commands)]
                cmd_i += 1
                pending = {"label": label, "t0": time.monotonic()}
                await ws.send(M.Command(label=label, source="api").to_json())
                next_cmd = now + 1.5
    fps = (frames - 1) / (t_last - t_first) if frames > 1 else 0.0
    return {"frames": frames, "fps": fps, "latency": lat, "rate": hello.rate}


async def many(url, n, seconds):
    return await asyncio.gather(*[session(url, seconds, seed=i) for i in range(n)])


def fit_models(tmp: Path, skip_video: bool) -> dict[str, Path]:
    from mimic import MotionModel
    from mimic.demo import demo_model

    out = {}
    t = time.perf_counter()
    m, _, _ = demo_model()
    out["mocap"] = tmp / "demo.npz"
    m.save(out["mocap"])
    print(f"demo model ready in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    if not skip_video:
        from mimic.formats import read_inputs

        t = time.perf_counter()
        video = ROOT / "src" / "mimic" / "data" / "video" / "fire_front.mp4"
        fs = read_inputs([video], size=(185, 140), fps=10, auto_labels="sector:4")
        vm = MotionModel(energy=0.8, seed=0).fit(fs)
        vm.fps_ = 25.0            # play the frames at the paper's 25 fps (the clock follows the model's fps)
        out["video"] = tmp / "fire185.npz"
        vm.save(out["video"])
        print(f"185x140 video model fitted in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--skip-video", action="store_true")
    ap.add_argument("--max-sessions", type=int, default=32)
    args = ap.parse_args()
    dur = 3.0 if args.quick else 6.0
    rows = []
    with tempfile.TemporaryDirectory() as d:
        os.environ.setdefault("MIMIC_CACHE", str(Path(d) / "cache"))
        models = fit_models(Path(d), args.skip_video)

        # 1. sustained rate, one client: skeleton at a 60 fps clock
        srv = ServerProcess(models["mocap"], rate=60.0)
        try:
            r = asyncio.run(session(srv.url, dur, seed=0))
            rows.append(("skeleton frames delivered, 1 client, 60 fps clock", f"{r['fps']:.1f} fps",
                         "60 fps", f"{r['frames']} frames in {dur:g} s"))
            # 2. command latency at the model's own 30 fps is measured below; here: concurrency at 60 fps
            results = []
            n = 1
            while n <= args.max_sessions:
                rs = asyncio.run(many(srv.url, n, dur))
                worst = min(x["fps"] for x in rs)
                results.append((n, worst, float(np.mean([x["fps"] for x in rs]))))
                print(f"  {n:3d} sessions: slowest {worst:.1f} fps, mean {results[-1][2]:.1f}", file=sys.stderr)
                if worst < 0.95 * 60:
                    break
                n *= 2
            full = max([k for k, w, _ in results if w >= 0.95 * 60], default=0)
            rows.append(("concurrent skeleton sessions at full 60 fps (slowest ≥ 57 fps)", str(full), "—",
                         "; ".join(f"{k}: {w:.1f}" for k, w, _ in results)))
        finally:
            srv.close()

        srv = ServerProcess(models["mocap"], rate=None)
        try:
            from mimic import MotionModel

            labels = MotionModel.load(models["mocap"]).label_names_
            r = asyncio.run(session(srv.url, 6 * dur, seed=1, commands=labels[1:] + labels[:1]))
            lat = r["latency"]
            if lat:
                over = [x["response_s"] - x["travel_s"] for x in lat]
                rows.append(("command → first responsive frame, minus travel to the next transition",
                             f"median {1000 * np.median(over):.0f} ms, max {1000 * max(over):.0f} ms", "≤ 100 ms",
                             f"{len(lat)} commands; travel median {1000 * np.median([x['travel_s'] for x in lat]):.0f} ms"))
                rows.append(("command → first frame with the label (wall clock)",
                             f"median {np.median([x['reached_s'] for x in lat]):.2f} s", "—",
                             "includes the motion's own travel to the style"))
        finally:
            srv.close()

        if "video" in models:
            srv = ServerProcess(models["video"], rate=None)
            try:
                r = asyncio.run(session(srv.url, dur, seed=0))
                rows.append(("video frames delivered, 185×140 JPEG, 1 client", f"{r['fps']:.1f} fps", "25 fps",
                             f"{r['frames']} frames in {dur:g} s"))
                rs = asyncio.run(many(srv.url, 4, dur))
                rows.append(("video, 4 concurrent clients", f"slowest {min(x['fps'] for x in rs):.1f} fps",
                             "25 fps", ""))
            finally:
                srv.close()

    print(f"\n{time.strftime('%Y-%m-%d')}, {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}\n")
    print("| measure | result | target | notes |\n|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print(json.dumps({"rows": rows}), file=sys.stderr)


if __name__ == "__main__":
    main()
