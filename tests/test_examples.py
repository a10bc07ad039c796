"""Every script in examples/ runs on the bundled data only, in its fast mode (must-show: CI runs them all)."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


def test_there_are_examples():
    assert {p.name for p in EXAMPLES} >= {"walk_steering.py", "video_loop.py", "face_listener.py"}


@pytest.mark.slow
@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs_fast_on_bundled_data(script, tmp_path):
    """Run as a user would (a real process, another working directory), with no path to the dev data."""
    env = {k: v for k, v in os.environ.items() if k != "MIMIC_SHARED_DATA"}
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    env["MIMIC_CACHE"] = str(tmp_path / "cache")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, str(script), "--fast", "--out", str(out)], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    written = [p for p in out.iterdir() if p.stat().st_size > 0]
    assert written, "the example wrote nothing"
    assert "Traceback" not in r.stderr
