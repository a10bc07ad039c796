"""The viewer in a real browser: Playwright driving Debian's Chromium (headless, SwiftShader WebGL).

Skipped only when /usr/bin/chromium (or the playwright package) is absent; CI installs both.
Every test serves on 127.0.0.1 only.
"""
import glob
import io
import os
import time
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
if not Path(CHROMIUM).exists():
    pytest.skip(f"{CHROMIUM} is not installed (apt-get install chromium)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="the playwright package is not installed")

from mimic import MotionModel  # noqa: E402
from mimic.stream import SynthesisStream  # noqa: E402
from mimic.viewer.testing import BackgroundServer  # noqa: E402

DATA = Path(str(resources.files("mimic") / "data"))
SPEECH = sorted(glob.glob(str(DATA / "face" / "grid" / "*.wav")))
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run", "--use-gl=angle", "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader", "--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream",
        "--autoplay-policy=no-user-gesture-required"]
if SPEECH:
    ARGS.append(f"--use-file-for-fake-audio-capture={SPEECH[0]}")


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture()
def page_errors():
    return []


def open_page(browser, url, errors, **ctx):
    context = browser.new_context(viewport={"width": 800, "height": 520}, **ctx)
    page = context.new_page()
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_function("window.mimic && window.mimic.state.frames > 5 && window.mimic.view", timeout=20000)
    return context, page


def state(page, expr="window.mimic.state"):
    return page.evaluate(f"JSON.parse(JSON.stringify({expr}))")


def canvas_pixels(page, selector) -> np.ndarray:
    from PIL import Image

    png = page.locator(selector).screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.float64)


def expected_response_s(model, label: int, trials: int = 8) -> float:
    """Longest command-to-label time over seeded trials of the model's own stream."""
    worst = 0.0
    for seed in range(trials):
        st = SynthesisStream(model, seed=100 + seed)
        st.take(45, now=0.0)
        req = st.request(label, now=0.0)
        while req.frame_reached is None and st.head < req.frame_requested + 30 * model.fps_:
            st.take(1, now=0.0)
        assert req.frame_reached is not None, "the model cannot reach the label at all"
        worst = max(worst, (req.frame_reached - req.frame_requested) / model.fps_)
    return worst


# --------------------------------------------------------------------------- mocap

@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    from mimic.demo import demo_model

    old = os.environ.get("MIMIC_CACHE")
    os.environ["MIMIC_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    try:
        model, _, _ = demo_model()
    finally:
        if old is None:
            os.environ.pop("MIMIC_CACHE", None)
        else:
            os.environ["MIMIC_CACHE"] = old
    return model


def test_mocap_skeleton_renders_and_keys_steer_it(browser, demo, page_errors):
    with BackgroundServer(demo, seed=0) as srv:
        ctx, page = open_page(browser, srv.url + "?seed=2", page_errors)
        hello = state(page, "window.mimic.state.hello")
        assert hello["view"] == "mocap" and hello["labels"] == demo.label_names_
        page.wait_for_function("window.mimic.view.rendered > 10", timeout=15000)
        px = canvas_pixels(page, "#mocap-canvas")
        assert px.var() > 30.0, "the WebGL canvas is blank"
        r, g, b = px[..., 0], px[..., 1], px[..., 2]
        bones = (r > 150) & (g > 100) & (g < 200) & (b < 120)           # the orange bone colour
        assert bones.sum() > 150, f"no skeleton drawn ({int(bones.sum())} bone pixels)"
        # choose a label the character is not showing now, press its number key
        cur = state(page)["lastFrame"]["label"]
        req = hello["requestable"]
        k = next(i for i, n in enumerate(req) if demo.label_names_.index(n) != cur)
        target = req[k]
        budget = expected_response_s(demo, demo.label_names_.index(target)) + 1.5
        t0 = time.monotonic()
        page.keyboard.press(str(k + 1))
        page.wait_for_function(f"window.mimic.state.requested === {target!r}", timeout=2000)
        page.wait_for_function(f"window.mimic.state.reached === {target!r}", timeout=budget * 1000)
        took = time.monotonic() - t0
        s = state(page)
        assert s["lastReached"]["label"] == target and s["lastReached"]["latency_s"] <= budget
        assert took <= budget
        assert page.locator(f'#hud-controls button[data-label="{target}"]').get_attribute("class").find("active") >= 0
        page.wait_for_function("window.mimic.state.status && window.mimic.state.status.requested !== null",
                               timeout=3000)
        assert s["protocolErrors"] == [] and s["errors"] == []
        ctx.close()
    assert page_errors == []


# --------------------------------------------------------------------------- video

@pytest.fixture(scope="module")
def fire_model():
    from mimic.formats import read_inputs

    video = DATA / "video" / "fire_front.mp4"
    if not video.exists():
        pytest.skip("the bundled fire video is missing")
    fs = read_inputs([video], size=(46, 44), fps=10, auto_labels="sector:4")
    return MotionModel(energy=0.9, seed=0).fit(fs)


def test_video_pointer_and_touch_change_the_sector(browser, fire_model, page_errors):
    with BackgroundServer(fire_model) as srv:
        ctx, page = open_page(browser, srv.url, page_errors, has_touch=True)
        hello = state(page, "window.mimic.state.hello")
        assert hello["view"] == "video" and hello["sectors"] == 4
        page.wait_for_function("window.mimic.view.drawn > 3", timeout=10000)
        assert canvas_pixels(page, "#video-canvas").var() > 10.0
        box = page.locator("#video-canvas").bounding_box()
        cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        dx, dy = box["width"] * 0.4, box["height"] * 0.4
        from mimic.inputs.quantise import pointer_sector

        def expect(x, y):      # what the server should compute for a point in the 46 x 44 frame
            return pointer_sector((x - box["x"]) * 46 / box["width"], (y - box["y"]) * 44 / box["height"], 46, 44, 4)

        seen = []
        for (x, y) in [(cx + dx, cy + dy * 0.2), (cx - dx * 0.2, cy + dy), (cx - dx, cy - dy * 0.2)]:
            page.mouse.move(x, y)
            page.mouse.down()
            page.mouse.move(x + 1, y + 1)
            page.mouse.up()
            want = expect(x, y)
            page.wait_for_function(
                f"window.mimic.state.symbols.some(s => s.kind === 'sector' && s.value === {want})", timeout=3000)
            seen.append(want)
        x, y = cx + dx * 0.2, cy - dy                                     # a touch tap
        page.touchscreen.tap(x, y)
        want = expect(x, y)
        page.wait_for_function(
            f"window.mimic.state.symbols.some(s => s.kind === 'sector' && s.value === {want})", timeout=3000)
        seen.append(want)
        assert len(set(seen)) >= 3
        # the fake webcam feeds the wave-gesture detector on the server
        page.click("#camera")
        page.wait_for_function("window.mimic.state.status && window.mimic.state.status.camera_frames >= 10",
                               timeout=8000)
        s = state(page)
        assert s["protocolErrors"] == [] and [e for e in s["errors"] if e["code"] != "not_requestable"] == []
        ctx.close()
    assert page_errors == []


# --------------------------------------------------------------------------- face + audio

@pytest.fixture(scope="module")
def face_model():
    from mimic.inputs.audio import read_with_audio

    tracks = sorted(glob.glob(str(DATA / "face" / "grid" / "*_mediapipe468.npz")))
    if not tracks or not SPEECH:
        pytest.skip("the bundled GRID landmark tracks and speech are missing")
    wavs = [t.replace("_mediapipe468.npz", ".wav") for t in tracks]
    return MotionModel(seed=0).fit(read_with_audio(tracks, wavs, n_classes=8, seed=0))


def test_face_microphone_and_wav_file_drive_the_listener(browser, face_model, page_errors):
    with BackgroundServer(face_model) as srv:
        ctx, page = open_page(browser, srv.url, page_errors)
        hello = state(page, "window.mimic.state.hello")
        assert hello["view"] == "face" and hello["audio"] is True
        page.wait_for_function("window.mimic.view.drawn > 3", timeout=10000)
        assert canvas_pixels(page, "#face-canvas").var() > 5.0
        assert state(page)["status"]["requested"] is None          # ω = 1 until audio arrives
        page.click("#microphone")                                  # fake capture: the bundled speech WAV
        page.wait_for_function("window.mimic.state.status && window.mimic.state.status.audio_frames > 50",
                               timeout=10000)
        page.wait_for_function("window.mimic.state.symbols.filter(s => s.kind === 'audio').length >= 2",
                               timeout=10000)
        page.wait_for_function("window.mimic.state.status.requested !== null", timeout=5000)
        s = state(page)
        audio = [m for m in s["symbols"] if m["kind"] == "audio"]
        assert len({m["value"] for m in audio}) >= 2                 # MFCC classes change with the speech
        assert s["status"]["requested"] in face_model.label_names_   # ... and set the listener's ω
        n_before = len(audio)
        page.click("#microphone")                                    # stop the microphone
        page.set_input_files("#wav-file", SPEECH[-1])                # drive it from a WAV file instead
        page.wait_for_function(
            f"window.mimic.state.symbols.filter(s => s.kind === 'audio').length > {n_before + 1}", timeout=10000)
        assert state(page)["protocolErrors"] == []
        ctx.close()
    assert page_errors == []
