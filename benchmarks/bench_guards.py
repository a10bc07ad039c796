"""Resource guards: requests that would exhaust the machine are refused quickly, before allocating.

Each case runs ``python -m mimic …`` in its own process; the figures are its wall time and its peak
resident set size (``wait4`` rusage of that process alone).  The issue's targets: each refusal in
under 2 s with under 300 MB peak RSS (the interpreter with numpy and the CLI imported is most of it).

    python benchmarks/bench_guards.py            # prints a Markdown table (docs/benchmarks.md, section 6)
"""
from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

VIDEO = ROOT / "src" / "mimic" / "data" / "video" / "fire_front.mp4"


def run(args: list, cwd: Path) -> tuple[int, str, float, float]:
    """``(exit code, last stderr line, wall seconds, peak RSS MB)`` of one mimic process."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "mimic", *map(str, args)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env=env, cwd=cwd)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode(errors="replace").strip().splitlines()
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, (err[-1] if err else ""), wall, usage.ru_maxrss / 1024


def main() -> None:
    import fixture_models
    from badinputs import models
    from badinputs.cases import _flip_params

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        model = d / "walk.npz"
        fixture_models.bvh_walk_model(d).save(model)
        walk = d / "slow.bvh"               # written by bvh_walk_model
        csv = d / "huge_index.csv"
        csv.write_text("frame,point,x,y\n0,0,10,20\n49999999,0,110,210\n")
        assert len(csv.read_bytes()) == 45
        c3d = d / "params.c3d"
        c3d.write_bytes(_flip_params(models.inputs()["c3d"][0].read_bytes(), 0))
        cases = [
            ("synth --seconds 1e12", ["synth", model, "-o", d / "o.bvh", "--seconds", "1e12"]),
            ("synth --seconds 1e6", ["synth", model, "-o", d / "o.bvh", "--seconds", "1e6"]),
            ("synth --seconds 1e9 --max-seconds 1e12 (memory estimate)",
             ["synth", model, "-o", d / "o.bvh", "--seconds", "1e9", "--max-seconds", "1e12"]),
            ("fit video --size 8192x8192", ["fit", VIDEO, "-o", d / "m.npz", "--size", "8192x8192"]),
            ("fit video --fps 1e6", ["fit", VIDEO, "-o", d / "m.npz", "--fps", "1e6"]),
            ("fit video --fps 1000 --size 4096x4096", ["fit", VIDEO, "-o", d / "m.npz", "--fps", "1000",
                                                       "--size", "4096x4096"]),
            ("fit BVH --fps 1e9", ["fit", walk, "-o", d / "m.npz", "--fps", "1e9"]),
            ("fit 45-byte landmark CSV, frame index 49,999,999", ["fit", csv, "-o", d / "m.npz", "--fps", "25"]),
            ("fit C3D with 64 random bytes in its parameter section", ["fit", c3d, "-o", d / "m.npz"]),
        ]
        base = run(["--help"], d)
        rows = []
        for name, args in cases:
            code, msg, wall, rss = run(args, d)
            rows.append((name, code, wall, rss, msg))
            print(f"{name}: exit {code}, {wall:.2f} s, {rss:.0f} MB: {msg}", file=sys.stderr)
        load = os.getloadavg()
    print(f"\n{time.strftime('%Y-%m-%d %H:%M')}, {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; "
          f"`mimic --help` alone: {base[2]:.2f} s, {base[3]:.0f} MB\n")
    print("| request | exit | wall | peak RSS | message |\n|---|---|---|---|---|")
    for name, code, wall, rss, msg in rows:
        print(f"| {name} | {code} | {wall:.2f} s | {rss:.0f} MB | {msg.replace('|', '/')} |")
    bad = [r for r in rows if r[1] != 2 or r[2] >= 2.0 or r[3] >= 300]
    print(f"\n{len(rows) - len(bad)} of {len(rows)} refused with exit 2 in < 2 s and < 300 MB")


if __name__ == "__main__":
    main()
