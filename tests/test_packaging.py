"""Packaging (must-show): `pip wheel .` holds the LICENSE and the bundled data, and the wheel installed into
a fresh virtual environment runs `mimic demo --out` from another directory."""
import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def clean_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV"))}
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-w", str(out), "-q"],
                       capture_output=True, text=True, timeout=600, env=clean_env())
    assert r.returncode == 0, r.stderr[-3000:]
    assert "SetuptoolsDeprecationWarning" not in r.stderr
    (whl,) = out.glob("mimic_motion-*.whl")
    return whl


@pytest.mark.slow
def test_wheel_holds_the_licence_metadata_and_data(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        meta_name = next(n for n in names if n.endswith(".dist-info/METADATA"))
        meta = z.read(meta_name).decode()
        lic = next(n for n in names if n.endswith(".dist-info/licenses/LICENSE"))
        assert z.read(lic).decode().startswith("MIT License")
    assert "License-Expression: MIT" in meta and "Project-URL:" in meta and "Classifier:" in meta
    assert "Requires-Dist: typer<1,>=0.12" in meta
    for f in ("mimic/data/cmu/142_02.bvh", "mimic/data/cmu/labels.csv", "mimic/data/video/fire_front.mp4",
              "mimic/data/video/water_stream_mdn_cc0.webm", "mimic/data/video/flower_bloom_mdn_cc0.webm",
              "mimic/data/video/mdn_interactive-examples.LICENSE.txt", "mimic/data/video/flower_bloom.labels.csv",
              "mimic/viewer/static/index.html", "mimic/viewer/static/vendor/loaders/GLTFLoader.js",
              "mimic/viewer/static/vendor/utils/BufferGeometryUtils.js", "mimic/viewer/static/inputs/steering.js"):
        assert f in names, f


@pytest.mark.slow
def test_wheel_in_a_fresh_venv_runs_the_demo_from_elsewhere(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    py = env_dir / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", str(wheel)], capture_output=True, text=True,
                       timeout=1200, env=clean_env())
    assert r.returncode == 0, r.stderr[-3000:]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = clean_env(MIMIC_CACHE=str(tmp_path / "cache"))
    r = subprocess.run([str(py), "-c", "import mimic; print(mimic.__file__)"], capture_output=True, text=True,
                       cwd=elsewhere, env=env, timeout=120)
    assert r.returncode == 0 and str(env_dir) in r.stdout, r.stdout + r.stderr    # the installed copy, not the tree
    r = subprocess.run([str(env_dir / "bin" / "mimic"), "demo", "--out", "out"], capture_output=True, text=True,
                       cwd=elsewhere, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (elsewhere / "out" / "demo.bvh").stat().st_size > 100_000
    assert (elsewhere / "out" / "demo_timeline.csv").read_text().startswith("frame,time_s")
    assert "reached after" in r.stdout
