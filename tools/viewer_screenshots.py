"""Take docs/screenshot-{mocap,video,face}.png with headless Chromium (Playwright), loopback only.

    python tools/viewer_screenshots.py [--out docs]
"""
from __future__ import annotations

import argparse
import glob
import os
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream"]


def models():
    from mimic import MotionModel
    from mimic.inputs.audio import read_with_audio
    from mimic.demo import demo_model
    from mimic.formats import read_inputs

    data = Path(str(resources.files("mimic") / "data"))
    demo, _, _ = demo_model()
    fire = MotionModel(energy=0.9).fit(read_inputs([data / "video" / "fire_front.mp4"], size=(185, 140),
                                                              fps=10, auto_labels="sector:4"))
    tracks = sorted(glob.glob(str(data / "face" / "grid" / "*_mediapipe468.npz")))
    face = MotionModel().fit(read_with_audio(tracks, [t.replace("_mediapipe468.npz", ".wav") for t in tracks],
                                                        n_classes=8))
    wav = tracks[0].replace("_mediapipe468.npz", ".wav")
    return demo, fire, face, wav


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=ROOT / "docs")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    from mimic.viewer.testing import BackgroundServer

    os.environ.setdefault("MIMIC_CACHE", tempfile.mkdtemp())
    demo, fire, face, wav = models()
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS + [f"--use-file-for-fake-audio-capture={wav}"])
        for name, model, act in [("mocap", demo, "key"), ("video", fire, "pointer"), ("face", face, "mic")]:
            with BackgroundServer(model, seed=3) as srv:
                page = b.new_context(viewport={"width": 1000, "height": 600}).new_page()
                page.goto(srv.url)
                page.wait_for_function("window.mimic && window.mimic.view && window.mimic.state.frames > 10",
                                       timeout=20000)
                if act == "key":
                    time.sleep(2.0)
                    page.keyboard.press("2")
                    page.wait_for_function("window.mimic.state.reached === window.mimic.state.requested", timeout=15000)
                    time.sleep(1.5)
                elif act == "pointer":
                    box = page.locator("#video-canvas").bounding_box()
                    page.mouse.move(box["x"] + box["width"] * 0.8, box["y"] + box["height"] * 0.5)
                    page.mouse.down()
                    page.mouse.up()
                    time.sleep(2.0)
                else:
                    page.click("#microphone")
                    time.sleep(3.0)
                out = args.out / f"screenshot-{name}.png"
                page.screenshot(path=str(out))
                print(f"wrote {out}")
                page.context.close()
        b.close()


if __name__ == "__main__":
    main()
