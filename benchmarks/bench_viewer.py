"""Viewer benchmarks: delivered frame rate, command latency, concurrent sessions (loopback only).

The server runs in its own process (``mimic.viewer.server.serve`` on 127.0.0.1, a free port), the
clients in this one (``websockets``), so the two do not share one interpreter lock. Every loop is
bounded in count and time.

    python benchmarks/bench_viewer.py                 # all three, about 2 minutes
    python benchmarks/bench_viewer.py --quick         # shorter runs
    python benchmarks/bench_viewer.py --skip-video    # no 185x140 video model fit
    python benchmarks/bench_viewer.py --clients 100 --seconds 60     # load: 100 concurrent clients
    python benchmarks/bench_viewer.py --soak 3600 --clients 8        # soak: server RSS over an hour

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

    def __init__(self, model_path: Path, rate: float | None, max_sessions: int = 64):
        self.port = free_port()
        code = ("import sys; from mimic.model import MotionModel; from mimic.viewer.server import serve\n"
                "try:\n"
                f"    serve(MotionModel.load({str(model_path)!r}), host='127.0.0.1', port={self.port}, "
                f"open_browser=False, rate={rate!r}, max_sessions={max_sessions}, "
                "ready=lambda u: print('READY', flush=True))\n"
                "except KeyboardInterrupt:\n    pass\n")
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        self.proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=env, text=True)
        t0 = time.monotonic()
        line = self.proc.stdout.readline()
        if "READY" not in line or time.monotonic() - t0 > 60:
            self.proc.kill()
            raise RuntimeError("viewer server did not start")
        self.url = f"ws://127.0.0.1:{self.port}/ws"

    def rss_mb(self) -> float:
        """Resident set size of the server process (MB), from /proc."""
        return proc_rss_mb(self.proc.pid)

    def cpu_s(self) -> float:
        """User + system CPU seconds the server process has used."""
        with open(f"/proc/{self.proc.pid}/stat") as fh:
            f = fh.read().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")

    def close(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def proc_rss_mb(pid: int | str = "self") -> float:
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def loadavg() -> str:
    with open("/proc/loadavg") as fh:
        return " ".join(fh.read().split()[:3])


async def light_session(url: str, seconds: float, seed: int, start_by: float = 0.0,
                        command_every: float | None = None) -> dict:
    """One load-test client: counts frames (binary messages) for ``seconds``, parses only text messages.

    Returns frames, fps (frames over the measured span), errors (error messages and failures) and
    whether it connected.  ``start_by``: the client connects at a random moment within that many seconds.
    ``command_every``: request the model's labels in turn, one every that many seconds.
    """
    import websockets

    rng = np.random.default_rng(seed)
    await asyncio.sleep(float(rng.uniform(0, start_by)))
    out = {"frames": 0, "fps": 0.0, "errors": 0, "connected": False, "error_codes": []}
    t_first = t_last = None
    try:
        async with websockets.connect(f"{url}?seed={seed}", max_size=1 << 20, open_timeout=30,
                                      compression=None) as ws:
            hello = M.parse_server(await asyncio.wait_for(ws.recv(), 30))
            if hello.type != "hello":
                out["errors"] += 1
                out["error_codes"].append(getattr(hello, "code", hello.type))
                return out
            out["connected"] = True

            async def commands():
                k = seed
                while hello.requestable:
                    await asyncio.sleep(command_every)
                    await ws.send(M.Command(label=hello.requestable[k % len(hello.requestable)], source="api").to_json())
                    k += 1

            sender = asyncio.create_task(commands()) if command_every else None
            try:
                # one deadline for the whole session (no timer per message: the client stays light)
                async with asyncio.timeout(seconds):
                    async for data in ws:
                        if isinstance(data, bytes):
                            now = time.monotonic()
                            out["frames"] += 1
                            t_first = t_first or now
                            t_last = now
                        else:
                            msg = M.parse_server(data)
                            if msg.type == "error":
                                out["errors"] += 1
                                out["error_codes"].append(msg.code)
                    out["errors"] += 1                # the server closed the session before the end
                    out["error_codes"].append("closed_early")
            except TimeoutError:
                pass
            finally:
                if sender is not None:
                    sender.cancel()
    except Exception as exc:          # a refused or dropped connection is an error of the run, counted
        out["errors"] += 1
        out["error_codes"].append(type(exc).__name__)
    if out["frames"] > 1:
        out["fps"] = (out["frames"] - 1) / (t_last - t_first)
    return out


def load_test(model_path: Path, clients: int, seconds: float) -> dict:
    """``clients`` concurrent sessions for ``seconds`` at the model's rate: fps per client, errors, server RSS."""
    srv = ServerProcess(model_path, rate=None, max_sessions=max(16, clients))
    try:
        rss0 = srv.rss_mb()
        cpu0 = srv.cpu_s()
        load0 = loadavg()
        t0, c0 = time.monotonic(), time.process_time()
        rs = asyncio.run(_gather(srv.url, clients, seconds, start_by=min(5.0, seconds / 4)))
        wall = time.monotonic() - t0
        client_cpu = time.process_time() - c0
        cpu = srv.cpu_s() - cpu0
        rss1 = srv.rss_mb()
    finally:
        srv.close()
    fps = np.array([r["fps"] for r in rs])
    return {"clients": clients, "seconds": seconds, "fps_min": float(fps.min()), "fps_median": float(np.median(fps)),
            "fps_p10": float(np.percentile(fps, 10)), "connected": sum(r["connected"] for r in rs),
            "errors": sum(r["errors"] for r in rs),
            "error_codes": sorted({c for r in rs for c in r["error_codes"]}),
            "rss_before_mb": round(rss0, 1), "rss_after_mb": round(rss1, 1),
            "server_cpu_share": round(cpu / wall, 2), "client_cpu_share": round(client_cpu / wall, 2),
            "load_before": load0, "load_after": loadavg()}


async def _gather(url, n, seconds, start_by):
    return await asyncio.gather(*[light_session(url, seconds, seed=i, start_by=start_by) for i in range(n)])


async def _soak(url: str, clients: int, seconds: float, session_s: float, srv, sample_s: float, log) -> dict:
    """``clients`` slots, each running back-to-back sessions of ``session_s`` until ``seconds`` have passed."""
    t_end = time.monotonic() + seconds
    stats = {"sessions": 0, "errors": 0, "error_codes": set(), "fps": []}

    async def slot(i):
        k = 0
        while time.monotonic() < t_end - 1:
            r = await light_session(url, min(session_s, t_end - time.monotonic()), seed=1000 * i + k,
                                    command_every=3.0)
            k += 1
            stats["sessions"] += 1
            stats["errors"] += r["errors"]
            stats["error_codes"].update(r["error_codes"])
            if r["frames"] > 30:
                stats["fps"].append(r["fps"])

    async def sampler():
        t0 = time.monotonic()
        while time.monotonic() < t_end:
            log({"t_s": round(time.monotonic() - t0, 1), "rss_mb": round(srv.rss_mb(), 1), "load": loadavg(),
                 "sessions": stats["sessions"], "errors": stats["errors"]})
            await asyncio.sleep(sample_s)

    await asyncio.gather(sampler(), *[slot(i) for i in range(clients)])
    return stats


def soak(model_path: Path, clients: int, seconds: float, session_s: float, sample_s: float, log_path: Path) -> dict:
    """A long run: server RSS sampled every ``sample_s``; growth measured from the first sample after warm-up."""
    srv = ServerProcess(model_path, rate=None, max_sessions=max(16, clients))
    samples = []

    def log(rec):
        samples.append(rec)
        with open(log_path, "a") as fh:
            fh.write(json.dumps(rec) + "\n")

    try:
        stats = asyncio.run(_soak(srv.url, clients, seconds, session_s, srv, sample_s, log))
        rss_end = srv.rss_mb()
    finally:
        srv.close()
    warm = [s for s in samples if s["t_s"] >= min(300.0, seconds / 10)] or samples
    base = warm[0]["rss_mb"]
    fps = np.array(stats["fps"]) if stats["fps"] else np.zeros(1)
    return {"seconds": seconds, "clients": clients, "session_s": session_s, "sessions": stats["sessions"],
            "errors": stats["errors"], "error_codes": sorted(stats["error_codes"]),
            "rss_first_mb": samples[0]["rss_mb"], "rss_after_warmup_mb": base, "rss_max_mb": max(s["rss_mb"] for s in samples),
            "rss_end_mb": round(rss_end, 1), "growth_after_warmup_pct": round(100 * (rss_end - base) / base, 2),
            "session_fps_min": float(fps.min()), "session_fps_median": float(np.median(fps)),
            "loads_seen": sorted({s["load"].split()[0] for s in samples}, key=float)[::max(1, len(samples) // 8)]}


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
        out["video"] = tmp / "fire185.npz"
        vm.save(out["video"])
        print(f"185x140 video model fitted in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--skip-video", action="store_true")
    ap.add_argument("--max-sessions", type=int, default=32)
    ap.add_argument("--clients", type=int, default=None, help="load test: this many concurrent clients")
    ap.add_argument("--seconds", type=float, default=60.0, help="load test: seconds per client")
    ap.add_argument("--soak", type=float, default=None, metavar="SECONDS", help="soak: run this long")
    ap.add_argument("--session-s", type=float, default=60.0, help="soak: length of each client session")
    ap.add_argument("--sample-s", type=float, default=30.0, help="soak: RSS sampling interval")
    ap.add_argument("--log", type=Path, default=Path("soak.jsonl"), help="soak: samples written here")
    args = ap.parse_args()
    if args.clients is not None or args.soak is not None:
        with tempfile.TemporaryDirectory() as d:
            os.environ.setdefault("MIMIC_CACHE", str(Path(d) / "cache"))
            models = fit_models(Path(d), skip_video=True)
            if args.soak is not None:
                r = soak(models["mocap"], args.clients or 8, args.soak, args.session_s, args.sample_s, args.log)
            else:
                r = load_test(models["mocap"], args.clients, args.seconds)
        print(f"{time.strftime('%Y-%m-%d %H:%M')}, {platform.machine()}, {os.cpu_count()} cores, Python "
              f"{platform.python_version()}")
        print(json.dumps(r, indent=1))
        return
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
            srv = ServerProcess(models["video"], rate=25.0)     # the 10 fps frames played at the paper's 25 fps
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
