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

pytestmark = pytest.mark.browser

CHROMIUM = "/usr/bin/chromium"
if not Path(CHROMIUM).exists():
    pytest.skip(f"{CHROMIUM} is not installed (apt-get install chromium)", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="the playwright package is not installed")

from mimic import MotionModel  # noqa: E402
from mimic.stream import SynthesisStream  # noqa: E402
from mimic.viewer.testing import BackgroundServer  # noqa: E402
from fixture_models import facing  # noqa: E402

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


def expected_response_s(model, label: int, trials: int = 32) -> float:
    """Longest command-to-label time over seeded trials of the model's own stream, each asking at another
    point of the stream (the browser's request arrives whenever it arrives)."""
    worst = 0.0
    for seed in range(trials):
        st = SynthesisStream(model, seed=100 + seed)
        st.take(45 + 7 * seed, now=0.0)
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
        # no left / right labels: the webcam could never steer this model, so it is not offered
        assert page.locator("#camera").count() == 0
        s = state(page)
        assert s["protocolErrors"] == [] and [e for e in s["errors"] if e["code"] != "not_requestable"] == []
        ctx.close()
    assert page_errors == []


@pytest.fixture(scope="module")
def lean_model():
    from mimic.formats import read_inputs

    fs = read_inputs([DATA / "video" / "fire_front.mp4"], size=(46, 44), fps=10, auto_labels="lean")
    assert {"left", "right"} <= set(fs.label_names)
    return MotionModel(energy=0.9, seed=0).fit(fs)


def test_video_webcam_gestures_where_left_and_right_exist(browser, lean_model, page_errors):
    """A lean model (left / centre / right): the webcam is offered and its frames reach the detector; the
    pointer, which has no sectors to map to here, is not attached (no pointer errors)."""
    with BackgroundServer(lean_model) as srv:
        ctx, page = open_page(browser, srv.url, page_errors)
        hello = state(page, "window.mimic.state.hello")
        assert hello["inputs"]["gesture"] is True and hello["inputs"]["pointer"] in (None, "scrub")
        page.click("#camera")                      # the fake webcam feeds the wave-gesture detector
        page.wait_for_function("window.mimic.state.status && window.mimic.state.status.camera_frames >= 10",
                               timeout=8000)
        assert "webcam" in page.locator("#hud-help").inner_text()
        s = state(page)
        assert s["protocolErrors"] == [] and [e for e in s["errors"] if e["code"] != "not_requestable"] == []
        ctx.close()
    assert page_errors == []


@pytest.fixture(scope="module")
def spot_model(tmp_path_factory):
    """A video model for pixel checks: grey frames (R = G = B) with a white spot circling the centre,
    fitted with sector:4 labels.  Neither the frames nor the sector lines have any colour, so the
    blue overlay wedge is the only thing on the canvas with blue above red."""
    from PIL import Image

    from mimic.formats import read_inputs

    W = H = 48
    folder = tmp_path_factory.mktemp("spot") / "spot"
    folder.mkdir()
    yy, xx = np.mgrid[0:H, 0:W]
    for i in range(160):
        a = 2 * np.pi * i / 40                                   # four turns, counter-clockwise on screen
        x, y = (W - 1) / 2 + 14 * np.cos(a), (H - 1) / 2 - 14 * np.sin(a)
        img = 96 + 159 * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 3.0 ** 2))
        Image.fromarray(np.repeat(img[..., None], 3, axis=2).round().astype(np.uint8)).save(folder / f"{i:04d}.png")
    fs = read_inputs([folder], fps=10, auto_labels="sector:4")
    assert fs.label_names == [f"sector{k}" for k in range(4)]
    return MotionModel(energy=0.9, seed=0).fit(fs)


def test_video_sector_overlay_covers_the_pointer_sector(browser, spot_model, page_errors):
    """The highlighted wedge is drawn where the pointer is, i.e. in the screen region of the sector the
    server computed (mimic.inputs.quantise: counter-clockwise on screen from 3 o'clock), not mirrored
    top to bottom or rotated."""
    from mimic.inputs.quantise import pointer_sector

    with BackgroundServer(spot_model) as srv:
        ctx, page = open_page(browser, srv.url, page_errors)
        hello = state(page, "window.mimic.state.hello")
        assert hello["view"] == "video" and hello["sectors"] == 4
        W, H = hello["setup"]["width"], hello["setup"]["height"]
        page.wait_for_function("window.mimic.view.drawn > 3", timeout=10000)
        box = page.locator("#video-canvas").bounding_box()
        sx, sy = box["width"] / W, box["height"] / H                # screen pixels per frame pixel
        cx, cy = (W - 1) / 2, (H - 1) / 2
        d = 0.3 * min(W, H)                                          # quadrant centres, well inside their sectors
        quadrants = {"upper-right": (cx + d, cy - d), "upper-left": (cx - d, cy - d),
                     "lower-left": (cx - d, cy + d), "lower-right": (cx + d, cy + d)}
        mirror = {"upper-right": "lower-right", "lower-right": "upper-right",
                  "upper-left": "lower-left", "lower-left": "upper-left"}

        def blue_excess(px, x, y, half=0.12 * min(W, H)):
            """Median of B - R over a square patch around frame point (x, y) of the canvas screenshot."""
            patch = px[int((y - half) * sy):int((y + half) * sy), int((x - half) * sx):int((x + half) * sx)]
            return float(np.median(patch[..., 2] - patch[..., 0]))

        px = canvas_pixels(page, "#video-canvas")                    # no sector chosen yet: no wedge anywhere
        before = {q: blue_excess(px, *p) for q, p in quadrants.items()}
        assert max(abs(v) for v in before.values()) < 6, f"colour on the canvas before any pointer: {before}"

        for where in ("upper-right", "lower-left"):
            x, y = quadrants[where]
            want = pointer_sector(x, y, W, H, 4)
            assert want == {"upper-right": 0, "lower-left": 2}[where]
            page.mouse.move(box["x"] + x * sx, box["y"] + y * sy)
            page.mouse.down()
            page.mouse.up()
            page.wait_for_function(
                "(() => { const s = window.mimic.state.symbols.filter(m => m.kind === 'sector');"
                f" return s.length > 0 && s[s.length - 1].value === {want}; }})()", timeout=3000)
            n = page.evaluate("window.mimic.view.drawn")
            page.wait_for_function(f"window.mimic.view.drawn > {n + 2}", timeout=5000)   # redrawn with the wedge
            px = canvas_pixels(page, "#video-canvas")
            excess = {q: blue_excess(px, *p) for q, p in quadrants.items()}
            # the tint rgba(80,150,255,0.18) raises B - R by 0.18 * (255 - 80) = 31.5 over any grey
            assert excess[where] > 20, \
                f"sector {want} ({where}): no overlay at the pointer; B-R by quadrant {excess}"
            assert excess[mirror[where]] < 6, \
                f"sector {want} ({where}): overlay drawn mirrored at {mirror[where]}; B-R by quadrant {excess}"
            assert all(v < 6 for q, v in excess.items() if q != where), \
                f"sector {want} ({where}): overlay outside the pointer's sector; B-R by quadrant {excess}"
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


# --------------------------------------------------------------------------- glTF export in three.js

def test_threejs_loads_the_synthesized_glb(browser, demo, page_errors, tmp_path):
    """three.js's GLTFLoader (vendored, r160) parses `mimic synth -o walk.glb` of the bundled walks: one
    bone per joint, one animation of the synthesized length, and the root where the BVH puts it."""
    import base64

    from mimic.formats.bvh import forward_kinematics, read_bvh

    tl = demo.synthesize(6.0, [(2.0, "joy")], seed=4)
    demo.render(tl, tmp_path / "walk.glb")
    demo.render(tl, tmp_path / "walk.bvh")
    skel, ch, _ = read_bvh(tmp_path / "walk.bvh")
    root = forward_kinematics(skel, ch)[:, 0]
    b64 = base64.b64encode((tmp_path / "walk.glb").read_bytes()).decode()
    frames = [0, 37, 101, len(tl) - 1]
    with BackgroundServer(demo, seed=0) as srv:
        ctx, page = open_page(browser, srv.url, page_errors)
        got = page.evaluate("""async ([b64, frames, fps]) => {
            const THREE = await import("three");
            const { GLTFLoader } = await import("/static/vendor/loaders/GLTFLoader.js");
            const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
            const gltf = await new GLTFLoader().parseAsync(bytes.buffer, "");
            const bones = [];
            gltf.scene.traverse((o) => { if (o.isBone) bones.push(o.name); });
            const clip = gltf.animations[0];
            const mixer = new THREE.AnimationMixer(gltf.scene);
            mixer.clipAction(clip).play();
            const hips = gltf.scene.getObjectByName("Hips");
            const v = new THREE.Vector3();
            const roots = frames.map((f) => {
                mixer.setTime(f / fps);
                gltf.scene.updateMatrixWorld(true);
                return hips.getWorldPosition(v).toArray();
            });
            return { bones, duration: clip.duration, tracks: clip.tracks.length, roots,
                     extras: gltf.animations.length };
        }""", [b64, frames, demo.fps_])
        ctx.close()
    assert got["bones"] == skel.names
    assert abs(got["duration"] - (len(tl) - 1) / demo.fps_) < 1e-4
    assert got["tracks"] == skel.n_joints + 1                        # a rotation per joint + root translation
    assert np.abs(np.array(got["roots"]) - root[frames]).max() < 1e-3   # BVH text has 6 decimals
    assert page_errors == []


# --------------------------------------------------------------------------- GIF and WebM outputs play

def test_gif_and_webm_loops_play_in_chromium(browser, tmp_path):
    """`mimic synth --loop -o loop.webm / loop.gif` of the bundled fire: Chromium decodes every GIF frame
    (WebCodecs ImageDecoder) and plays the VP9 WebM (its clock advances, frames are drawn)."""
    from runner import run_cli

    r = run_cli("fit", DATA / "video" / "fire_front.mp4", "-o", tmp_path / "m.npz", "--size", "64x62",
                "--energy", "0.8", "--theta", "0.7", "-q")
    assert r.returncode == 0, r.stderr
    for suffix in (".gif", ".webm"):
        r = run_cli("synth", tmp_path / "m.npz", "--loop", "--seconds", "3", "-o", tmp_path / f"loop{suffix}", "-q")
        assert r.returncode == 0, r.stderr
    files = {"/loop.gif": ("image/gif", (tmp_path / "loop.gif").read_bytes()),
             "/loop.webm": ("video/webm", (tmp_path / "loop.webm").read_bytes()),
             "/": ("text/html", b"<!doctype html><img id=g src=/loop.gif>"
                                b"<video id=v src=/loop.webm muted loop autoplay playsinline></video>")}
    context = browser.new_context()
    page = context.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))

    def serve(route):
        from urllib.parse import urlparse

        ctype, body = files[urlparse(route.request.url).path]
        route.fulfill(status=200, content_type=ctype, body=body)

    page.route("http://localhost/**", serve)
    page.goto("http://localhost/")
    page.wait_for_function("document.getElementById('g').complete && document.getElementById('g').naturalWidth > 0",
                           timeout=10000)
    gif = page.evaluate("""async () => {
        const data = await (await fetch('/loop.gif')).arrayBuffer();
        const dec = new ImageDecoder({ data, type: 'image/gif' });
        await dec.tracks.ready;
        const t = dec.tracks.selectedTrack;
        const last = await dec.decode({ frameIndex: t.frameCount - 1 });
        return { frames: t.frameCount, animated: t.animated, w: last.image.displayWidth, h: last.image.displayHeight,
                 repetitions: t.repetitionCount };
    }""")
    assert gif["frames"] == 90 and gif["animated"] and (gif["w"], gif["h"]) == (64, 62)
    assert gif["repetitions"] == float("inf")                                  # loops forever
    page.wait_for_function("document.getElementById('v').readyState >= 2", timeout=10000)
    page.wait_for_function("document.getElementById('v').currentTime > 1.0", timeout=10000)
    vid = page.evaluate("""() => {
        const v = document.getElementById('v');
        const c = document.createElement('canvas');
        c.width = v.videoWidth; c.height = v.videoHeight;
        const g = c.getContext('2d');
        g.drawImage(v, 0, 0);
        const px = g.getImageData(0, 0, c.width, c.height).data;
        let s = 0, s2 = 0;
        for (let i = 0; i < px.length; i += 4) { s += px[i]; s2 += px[i] * px[i]; }
        const n = px.length / 4;
        return { w: v.videoWidth, h: v.videoHeight, duration: v.duration, variance: s2 / n - (s / n) ** 2,
                 error: v.error && v.error.code };
    }""")
    context.close()
    assert (vid["w"], vid["h"]) == (64, 62) and vid["error"] is None
    assert abs(vid["duration"] - 3.0) < 0.1 and vid["variance"] > 20
    assert errors == []


# --------------------------------------------------------------------------- the viewer on a phone, and explaining itself

def test_phone_viewport_hud_collapses_and_the_character_is_not_covered(browser, demo, page_errors):
    """390 x 780 (a phone): the HUD is a collapsed bar across the top, the canvas starts below it and every
    joint of the character is drawn inside the canvas, outside the HUD; the panel opens and closes."""
    with BackgroundServer(demo, seed=0) as srv:
        context = browser.new_context(viewport={"width": 390, "height": 780}, has_touch=True, is_mobile=True)
        page = context.new_page()
        page.on("pageerror", lambda e: page_errors.append(str(e)))
        page.goto(srv.url)
        page.wait_for_function("window.mimic && window.mimic.state.frames > 5 && window.mimic.view", timeout=20000)
        page.wait_for_function("window.mimic.view.rendered > 10", timeout=15000)
        hud = page.locator("#hud")
        assert "collapsed" in hud.get_attribute("class")
        assert page.locator("#hud-toggle").get_attribute("aria-expanded") == "false"
        hb = hud.bounding_box()
        cb = page.locator("#mocap-canvas").bounding_box()
        assert hb["height"] <= 48 and hb["width"] == 390
        assert cb["y"] >= hb["y"] + hb["height"] - 0.5, (hb, cb)           # the picture starts below the bar
        for _ in range(3):                                                  # a few moments of walking
            pts = page.evaluate("window.mimic.view.screenPoints()")
            assert len(pts) == len(demo.source_meta_["skeleton"]["names"]) + len(demo.source_meta_["skeleton"]["end_sites"])
            for x, y, z in pts:
                assert cb["x"] <= x <= cb["x"] + cb["width"] and cb["y"] <= y <= cb["y"] + cb["height"], (x, y, cb)
                assert not (hb["x"] <= x <= hb["x"] + hb["width"] and hb["y"] <= y <= hb["y"] + hb["height"])
                assert -1 < z < 1                                           # in front of the camera
            page.wait_for_timeout(700)
        page.click("#hud-toggle")                                           # open the panel ...
        assert page.locator("#hud-toggle").get_attribute("aria-expanded") == "true"
        assert page.locator("#hud-controls button").first.is_visible()
        page.click("#hud-toggle")                                           # ... and close it again
        assert not page.locator("#hud-controls button").first.is_visible()
        context.close()
    assert page_errors == []


def test_camera_stays_above_the_floor(browser, demo, page_errors):
    """Dragging the orbit camera downwards as far as it goes leaves it above the floor, looking down."""
    import math

    with BackgroundServer(demo, seed=0) as srv:
        ctx, page = open_page(browser, srv.url, page_errors)
        page.wait_for_function("window.mimic.view.rendered > 5", timeout=15000)
        box = page.locator("#mocap-canvas").bounding_box()
        x, y = box["x"] + box["width"] * 0.7, box["y"] + box["height"] * 0.3
        for _ in range(4):                                # drag up: the camera orbits down under the target
            page.mouse.move(x, y)
            page.mouse.down()
            page.mouse.move(x, y - 400, steps=12)
            page.mouse.up()
        page.wait_for_timeout(400)
        d = page.evaluate("window.mimic.view.debug()")
        cam, tgt = d["cam"], d["target"]
        assert cam[1] > 0.05, d
        dx, dy, dz = cam[0] - tgt[0], cam[1] - tgt[1], cam[2] - tgt[2]
        polar = math.acos(dy / math.sqrt(dx * dx + dy * dy + dz * dz))
        assert polar <= math.pi / 2 - 0.07, polar                           # at or above ~5 degrees up
        assert polar > math.pi / 2 - 0.3                                    # and the drag did move it down
        ctx.close()
    assert page_errors == []


def test_hud_names_sectors_greys_out_what_cannot_be_asked_for_and_is_no_live_region(browser, spot_model,
                                                                                    page_errors):
    """Sector labels get screen-direction names; a sector without cut points is a disabled button whose
    tooltip says why; the fast figures are not announced, a request is."""
    import copy

    m = copy.copy(spot_model)
    m.symbol_probs_ = spot_model.symbol_probs_.copy()
    m.symbol_probs_[1] = 0.0                          # sector1 (upper left): no cut point carries it any more
    m._planner = None
    with BackgroundServer(m) as srv:
        ctx, page = open_page(browser, srv.url, page_errors)
        hello = state(page, "window.mimic.state.hello")
        assert hello["inputs"]["titles"] == {"sector0": "up-right", "sector1": "up-left", "sector2": "down-left",
                                             "sector3": "down-right"}
        assert "sector1" not in hello["requestable"] and "sector1" in hello["inputs"]["unavailable"]
        b1 = page.locator('#hud-controls button[data-label="sector1"]')
        assert b1.is_disabled() and "up-left" in b1.inner_text() and "no cut point" in b1.get_attribute("title")
        b0 = page.locator('#hud-controls button[data-label="sector0"]')
        assert not b0.is_disabled() and b0.inner_text() == "1 up-right"
        assert page.locator("#hud").get_attribute("aria-live") is None
        assert page.locator("#hud-figures").get_attribute("aria-live") is None
        assert page.locator("#hud-announce").get_attribute("aria-live") == "polite"
        b0.click()
        page.wait_for_function("document.getElementById('hud-announce').textContent.includes('up-right')",
                               timeout=3000)
        assert "direction from its centre" in page.locator("#hud-help").inner_text()
        ctx.close()
    assert page_errors == []


def test_wav_file_end_returns_to_free(browser, face_model, page_errors, tmp_path):
    """A WAV file drives the listener while it plays; when it ends the request goes back to free."""
    import soundfile as sf

    x, rate = sf.read(SPEECH[0], dtype="float32")
    short = tmp_path / "short.wav"
    sf.write(short, x[: int(1.5 * rate)], rate)                      # 1.5 s of the bundled speech
    with BackgroundServer(face_model) as srv:
        ctx, page = open_page(browser, srv.url, page_errors)
        assert page.locator("label.file-button #wav-file").count() == 1   # the styled picker wraps the input
        page.set_input_files("#wav-file", str(short))
        page.wait_for_function("window.mimic.state.symbols.some(s => s.kind === 'audio' && s.label !== null)",
                               timeout=10000)
        page.wait_for_function("window.mimic.state.status.requested !== null", timeout=5000)
        page.wait_for_function("window.mimic.view.audioEndings >= 1", timeout=10000)
        page.wait_for_function("window.mimic.state.status.requested === null", timeout=5000)
        s = state(page)
        assert s["requested"] is None and s["protocolErrors"] == []
        ctx.close()
    assert page_errors == []


# --------------------------------------------------------------------------- steering by direction

@pytest.fixture(scope="module")
def steer_model():
    from mimic.demo import demo_paths
    from mimic.formats import read_inputs

    paths, _ = demo_paths()
    fs = read_inputs(paths, auto_labels="heading:3")          # the defaults: mirrored, θ automatic
    return MotionModel(seed=0).fit(fs)


def test_holding_arrow_keys_turns_the_walker(browser, steer_model, page_errors):
    """Hold ArrowLeft: the character's path turns left (counter-clockwise seen from above) by more than
    30 degrees within 8 s of reaching "left"; then hold D (right): it turns right; the requests are the
    model's turn labels."""
    with BackgroundServer(steer_model, seed=0) as srv:
        ctx, page = open_page(browser, srv.url + "?seed=1", page_errors)
        hello = state(page, "window.mimic.state.hello")
        assert hello["inputs"]["steering"] is not None
        assert {e["label"]: e["turn"] for e in hello["inputs"]["steering"]["labels"]} == \
            {"left": 1, "straight": 0, "right": -1}
        page.locator("#mocap-canvas").click()
        turns = {}
        for key, label in (("ArrowLeft", "left"), ("KeyD", "right")):
            page.keyboard.down(key)
            page.wait_for_function(f"window.mimic.state.requested === {label!r}", timeout=2000)
            page.wait_for_function(f"window.mimic.state.reached === {label!r}", timeout=6000)
            n0 = page.evaluate("window.mimic.view.poses.length")
            # the key stays held until the character has turned 30 degrees, for at most 8 s (a live
            # plan depends on when the key lands; a 4 s window alone was short once under load)
            sign = 1 if label == "left" else -1
            for _ in range(16):
                page.wait_for_timeout(500)
                poses = page.evaluate(f"window.mimic.view.poses.slice({n0})")
                if len(poses) < 2:
                    continue
                h = facing(poses, hello["setup"]["names"])
                turns[label] = float(np.degrees(h[-1] - h[0]))
                if sign * turns[label] > 30:
                    break
            page.keyboard.up(key)
            page.wait_for_function("window.mimic.state.requested === 'straight'", timeout=2000)
        assert turns["left"] > 30 and turns["right"] < -30, turns
        s = state(page)
        assert s["protocolErrors"] == [] and s["errors"] == []
        ctx.close()
    assert page_errors == []


def test_gamepad_stick_requests_turn_labels(browser, steer_model, page_errors):
    """A gamepad (the Gamepad API, faked in the page): stick right asks for "right", centred for "straight",
    left for "left"."""
    with BackgroundServer(steer_model, seed=0) as srv:
        ctx, page = open_page(browser, srv.url, page_errors)
        page.evaluate("""() => { window.__pad = { connected: true, id: 'test pad', axes: [0, 0], buttons: [] };
                                 navigator.getGamepads = () => [window.__pad]; }""")
        for x, label in ((0.9, "right"), (0.0, "straight"), (-0.8, "left"), (0.2, "straight")):
            page.evaluate(f"window.__pad.axes = [{x}, 0]")
            page.wait_for_function(f"window.mimic.state.requested === {label!r}", timeout=3000)
        s = state(page)
        assert s["errors"] == [] and s["protocolErrors"] == []
        assert state(page, "window.mimic.view.steering.pad")["id"] == "test pad"
        ctx.close()
    assert page_errors == []
