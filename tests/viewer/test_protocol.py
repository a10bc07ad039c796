"""Viewer wire protocol and server, in process (starlette TestClient): no port, no browser."""
import json
import re
import struct
import subprocess
import sys
from dataclasses import FrozenInstanceError, fields
from pathlib import Path

import numpy as np
import pytest

from mimic import MimicError
from mimic.viewer import messages as M

pytest.importorskip("httpx")
from starlette.testclient import TestClient  # noqa: E402

from fixture_models import bvh_walk_model  # noqa: E402

STATIC = Path(M.__file__).parent / "static"
DOCS = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return bvh_walk_model(tmp_path_factory.mktemp("bvh"))


@pytest.fixture()
def server(model):
    from mimic.viewer.server import ServerOptions, ViewerServer

    srv = ViewerServer(model, ServerOptions(seed=1))
    yield srv
    srv.close()


@pytest.fixture()
def client(server):
    with TestClient(server.app) as c:
        yield c


def recv(ws):
    m = ws.receive()
    if m.get("type") == "websocket.close":
        raise AssertionError(f"socket closed: {m}")
    data = m.get("text") if m.get("text") is not None else m.get("bytes")
    return M.parse_server(data)


def recv_until(ws, pred, limit=2000):
    """Messages up to and including the first one for which ``pred`` is true."""
    seen = []
    for _ in range(limit):
        msg = recv(ws)
        seen.append(msg)
        if pred(msg):
            return msg, seen
    raise AssertionError(f"no matching message among {len(seen)}: {sorted({m.type for m in seen})}")


def hello(ws):
    msg = recv(ws)
    assert msg.type == "hello"
    return msg


# --------------------------------------------------------------------------- messages

def test_every_message_round_trips():
    samples = {
        "command": M.Command(label="fast", source="key"),
        "pointer": M.Pointer(x=1.5, y=2.0, width=10.0, height=10.0),
        "camera": M.Camera(width=8, height=8, t=1.0, payload=bytes(64)),
        "audio": M.Audio(rate=16000, source="file", payload=b"\x00\x01" * 10),
        "audio_reset": M.AudioReset(),
        "record": M.Record(action="start"),
        "ping": M.Ping(t=3.25),
    }
    assert set(samples) == set(M.CLIENT_MESSAGES)
    for name, msg in samples.items():
        again = M.parse_client(msg.encoded())
        assert again == msg and again.type == name
    frame = M.Frame(index=3, time=0.1, label=1, cluster=2, command=-1, blend=0.0, skipped=0, payload=b"abc")
    assert M.parse_server(frame.to_bytes()) == frame
    with pytest.raises(FrozenInstanceError):
        samples["ping"].t = 1.0


@pytest.mark.parametrize("data, code", [
    ('{"type": "command", "label": "x"}', "bad_field"),                     # missing field
    ('{"type": "command", "label": "x", "source": "key", "extra": 1}', "bad_field"),
    ('{"type": "command", "label": 3, "source": "key"}', "bad_field"),      # wrong JSON type
    ('{"type": "command", "label": "x", "source": "telepathy"}', "bad_field"),
    ('{"type": "ping", "t": NaN}', "bad_value"),
    ('{"type": "ping", "t": true}', "bad_field"),
    ('{"type": "frame", "index": 1}', "unknown_type"),                      # a server message from a client
    ('{"type": "nope"}', "unknown_type"),
    ('{"label": "x"}', "unknown_type"),
    ('[1, 2]', "bad_message"),
    ('{"type": "ping", ', "bad_json"),
    ('{"type": "command", "label": "' + "x" * 200 + '", "source": "key"}', "bad_field"),
    ('{"type": "ping", "t": 1, "pad": "' + "x" * 5000 + '"}', "too_large"),
    (b"\x01\x00", "bad_message"),
    (struct.pack("<I", 5000) + b"{}", "bad_message"),
    (struct.pack("<I", 2) + b"[]", "bad_message"),
    (struct.pack("<I", 15) + b'{"type":"ping"}' + b"x", "bad_field"),        # binary form of a text message
    (b"\x00" * 70000, "too_large"),
], ids=lambda v: v if isinstance(v, str) and len(v) < 3 else None)
def test_bad_messages_are_protocol_errors(data, code):
    with pytest.raises(M.ProtocolError) as e:
        M.parse_client(data)
    assert e.value.code == code or (code == "bad_field" and e.value.code == "bad_message")


def test_schema_describes_every_dataclass():
    s = M.schema()
    json.dumps(s)
    assert s["protocol"] == M.PROTOCOL_VERSION
    for table, direction in ((M.CLIENT_MESSAGES, "c2s"), (M.SERVER_MESSAGES, "s2c")):
        for name, cls in table.items():
            spec = s["messages"][name]
            assert spec["direction"] == direction == cls.direction
            assert list(spec["fields"]) == [f.name for f in fields(cls)]
            assert spec["binary"] == ("payload" in spec["fields"])
    assert s["messages"]["frame"]["collapse"] == "frame"


# --------------------------------------------------------------------------- JS and docs agree

def _js_object_keys(src: str, start: int) -> list[str]:
    """Top-level keys of the object literal starting at ``src[start] == '{'``."""
    depth, i, keys, tok = 0, start, [], ""
    while i < len(src):
        c = src[i]
        if c in "{[(":
            depth += 1
            if depth == 1:
                tok = ""
        elif c in "}])":
            depth -= 1
            if depth == 0:
                if tok.strip():
                    keys.append(tok.strip().split(":")[0].strip())
                return [k for k in keys if k]
        elif c == "," and depth == 1:
            keys.append(tok.strip().split(":")[0].strip())
            tok = ""
        elif depth == 1:
            tok += c
        i += 1
    raise AssertionError("unterminated object literal")


def js_sources():
    return {p.relative_to(STATIC).as_posix(): p.read_text() for p in STATIC.rglob("*.js")
            if "vendor" not in p.relative_to(STATIC).parts}


def test_js_client_uses_the_protocol_of_messages_py():
    schema = M.schema()["messages"]
    sent: dict[str, list[str]] = {}
    for name, src in js_sources().items():
        for m in re.finditer(r"\b(send|sendBinary)\(\s*\"([a-z_]+)\"\s*,\s*\{", src):
            kind, typ = m.group(1), m.group(2)
            keys = _js_object_keys(src, m.end() - 1)
            assert typ in M.CLIENT_MESSAGES, f"{name}: sends unknown message type {typ!r}"
            want = [f for f in schema[typ]["fields"] if f != "payload"]
            assert sorted(keys) == sorted(want), f"{name}: {typ} sent with fields {keys}, protocol has {want}"
            assert (kind == "sendBinary") == schema[typ]["binary"], f"{name}: {typ} sent the wrong way"
            sent.setdefault(typ, []).append(name)
    assert set(sent) == set(M.CLIENT_MESSAGES), f"never sent by the page: {set(M.CLIENT_MESSAGES) - set(sent)}"
    app = js_sources()["app.js"]
    handled = set(re.findall(r"\bon\(\"([a-z_]+)\"", app))
    assert handled == set(M.SERVER_MESSAGES), f"handlers {handled} vs server messages {set(M.SERVER_MESSAGES)}"
    assert "/protocol.json" in js_sources()["protocol.js"]     # the page validates against the generated schema


def test_protocol_doc_lists_every_message_and_field():
    text = DOCS.read_text()
    for name, cls in {**M.CLIENT_MESSAGES, **M.SERVER_MESSAGES}.items():
        m = re.search(rf"^### `{name}`.*?(?=^### |\Z)", text, flags=re.M | re.S)
        assert m, f"docs/protocol.md has no section for {name}"
        for f in fields(cls):
            assert f"`{f.name}`" in m.group(0), f"docs/protocol.md: {name} lacks field {f.name}"


# --------------------------------------------------------------------------- server

def test_page_static_files_and_schema_are_served(client):
    r = client.get("/")
    assert r.status_code == 200 and "app.js" in r.text and "importmap" in r.text
    for f in ("app.js", "protocol.js", "hud.js", "style.css", "views/mocap.js", "views/video.js", "views/face.js",
              "inputs/pointer.js", "inputs/camera.js", "inputs/microphone.js", "inputs/audio-capture.js",
              "vendor/three.module.js", "vendor/OrbitControls.js"):
        assert client.get(f"/static/{f}").status_code == 200, f
    assert client.get("/protocol.json").json() == json.loads(json.dumps(M.schema()))
    assert client.get("/static/../server.py").status_code == 404


@pytest.mark.slow
def test_session_hello_frames_and_a_command(client, model):
    with client.websocket_connect("/ws?seed=5") as ws:
        h = hello(ws)
        assert h.view == "mocap" and h.labels == model.label_names_ and h.fps == model.fps_
        P = len(h.setup["parents"])
        f, _ = recv_until(ws, lambda m: m.type == "frame")
        pts = np.frombuffer(f.payload, dtype="<f4").reshape(P, 3)
        assert np.all(np.isfinite(pts))
        target = next(n for n in h.requestable)
        ws.send_text(M.Command(label=target, source="key").to_json())
        ack, _ = recv_until(ws, lambda m: m.type == "ack")
        assert ack.label == target and ack.response_frame >= ack.frame
        reached, seen = recv_until(ws, lambda m: m.type == "reached")
        assert reached.label == target and reached.frames >= 0
        # the server's clock is real time: the frames it advanced cannot outrun the wall-clock latency
        assert reached.latency_s >= (reached.frames - 2) / model.fps_
        frames = [m for m in seen if m.type == "frame"]
        assert all(b.index > a.index for a, b in zip(frames, frames[1:]))


@pytest.mark.slow
def test_bad_messages_get_an_error_and_nothing_else_breaks(client):
    with client.websocket_connect("/ws") as bad, client.websocket_connect("/ws") as good:
        hello(bad)
        hello(good)
        cases = [
            ("text", "{not json", "bad_json"),
            ("text", json.dumps({"type": "frame", "index": 1}), "unknown_type"),
            ("text", json.dumps({"type": "command", "label": "moonwalk", "source": "key"}), "unknown_label"),
            ("text", json.dumps({"type": "command", "label": 7, "source": "key"}), "bad_field"),
            ("text", json.dumps({"type": "ping", "t": 1, "pad": "x" * 6000}), "too_large"),
            ("bytes", b"\x00" * 70000, "too_large"),
            ("bytes", b"\xff\xff\xff\xff", "bad_message"),
            ("text", json.dumps({"type": "pointer", "x": 1, "y": 1, "width": 5, "height": 5}), "no_sectors"),
            ("text", json.dumps({"type": "audio_reset"}), None),
            ("bytes", M.Camera(width=8, height=8, t=0.0, payload=bytes(10)).to_bytes(), "bad_payload"),
            ("bytes", M.Audio(rate=16000, source="file", payload=bytes(640)).to_bytes(), "no_audio"),
        ]
        for kind, data, code in cases:
            (bad.send_text if kind == "text" else bad.send_bytes)(data)
            if code is None:
                continue
            err, _ = recv_until(bad, lambda m: m.type == "error")
            assert err.code == code, (data[:60], err)
        # the offending session still works
        bad.send_text(M.Ping(t=42.0).to_json())
        pong, _ = recv_until(bad, lambda m: m.type == "pong")
        assert pong.t == 42.0
        # the other session saw no error and kept getting frames
        _, seen = recv_until(good, lambda m: m.type == "frame" and m.index > 30)
        assert not [m for m in seen if m.type == "error"]


@pytest.mark.slow
def test_rate_limit_refuses_a_flood(server):
    server.options.control_rate = (5.0, 10.0)
    with TestClient(server.app) as c, c.websocket_connect("/ws") as ws:
        hello(ws)
        for i in range(40):
            ws.send_text(M.Ping(t=float(i)).to_json())
        msgs = []
        err, msgs = recv_until(ws, lambda m: m.type == "error")
        assert err.code == "rate_limited"
        _, more = recv_until(ws, lambda m: m.type == "frame" and m.index > 20)
        pongs = [m for m in msgs + more if m.type == "pong"]
        assert 5 <= len(pongs) <= 15


def test_server_full_and_bad_seed(model):
    from mimic.viewer.server import ServerOptions, ViewerServer

    srv = ViewerServer(model, ServerOptions(max_sessions=1))
    with TestClient(srv.app) as c:
        with c.websocket_connect("/ws") as first:
            hello(first)
            with c.websocket_connect("/ws") as second:
                msg = M.parse_server(second.receive_text())
                assert msg.type == "error" and msg.code == "server_full"
        with c.websocket_connect("/ws?seed=abc") as ws:
            assert M.parse_server(ws.receive_text()).code == "bad_seed"
    srv.close()


def test_foreign_origin_and_host_are_refused(client):
    from starlette.websockets import WebSocketDisconnect

    with pytest.raises(WebSocketDisconnect):
        with client.websocket_connect("/ws", headers={"origin": "http://evil.example"}) as ws:
            ws.receive_text()
    assert client.get("/", headers={"host": "evil.example"}).status_code == 400


@pytest.mark.slow
def test_sessions_are_seeded(client, model):
    """A session's frames are those of a SynthesisStream with the session's seed."""
    from mimic.stream import SynthesisStream
    from mimic.viewer.views import MocapView

    def reference(seed, n=60):
        st = SynthesisStream(model, seed=seed, horizon_s=0.5)
        return np.stack(MocapView(model.source()).render(st.take(n, now=0.0)))

    def received(seed, n=10):
        with client.websocket_connect(f"/ws?seed={seed}") as ws:
            hello(ws)
            out = {}
            while len(out) < n:
                m = recv(ws)
                if m.type == "frame" and m.index < 60:
                    out[m.index] = np.frombuffer(m.payload, dtype="<f4").reshape(-1, 3)
            return out

    other = next(s for s in range(4, 40) if reference(s).shape != reference(3).shape
                 or not np.allclose(reference(s), reference(3)))
    for seed in (3, other):
        ref = reference(seed)
        got = received(seed)
        for i, pts in got.items():
            np.testing.assert_allclose(pts, ref[i], atol=1e-4)


@pytest.mark.slow
def test_record_and_download(client, model):
    with client.websocket_connect("/ws") as ws:
        hello(ws)
        ws.send_text(M.Record(action="start").to_json())
        recv_until(ws, lambda m: m.type == "recording" and m.state == "started")
        recv_until(ws, lambda m: m.type == "frame" and m.index > 20)
        ws.send_text(M.Record(action="stop").to_json())
        rec, _ = recv_until(ws, lambda m: m.type == "recording" and m.state != "started")
        assert rec.state == "stopped" and rec.frames >= 15 and rec.filename.endswith(".bvh")
    r = client.get(rec.url)
    assert r.status_code == 200
    text = r.text
    assert text.startswith("HIERARCHY") and f"Frames: {rec.frames}" in text
    assert client.get(rec.url.rsplit("/", 1)[0] + "/other.bvh").status_code == 404
    assert client.get("/download/nope/x.bvh").status_code == 404


def test_non_loopback_host_needs_allow_remote():
    from mimic.viewer.server import bind_socket, is_loopback

    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1") and is_loopback("127.3.2.1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4") and not is_loopback("example.org")
    with pytest.raises(MimicError, match="allow-remote"):
        bind_socket("0.0.0.0", 0)
    s = bind_socket("127.0.0.1", 0)
    port = s.getsockname()[1]
    with pytest.raises(MimicError, match="cannot listen"):
        bind_socket("127.0.0.1", port)
    s.close()


@pytest.mark.slow
def test_cli_serve_refuses_a_remote_host(tmp_path):
    r = subprocess.run([sys.executable, "-m", "mimic.cli", "serve", str(tmp_path / "m.npz"), "--host", "0.0.0.0"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "allow-remote" in lines[0]


def test_unsupported_model_format_is_a_mimic_error():
    from mimic.viewer.server import ViewerServer
    from fixture_models import styles_model

    with pytest.raises(MimicError, match="cannot show"):
        ViewerServer(styles_model())


@pytest.mark.slow
def test_slow_client_gets_the_newest_frame(model):
    """A client whose socket drains slowly gets the newest frame each time, not a growing queue."""
    import asyncio

    from mimic.viewer.server import ServerOptions, Session, ViewerServer

    class SlowSocket:
        def __init__(self):
            self.frames = []

        async def send_bytes(self, data):
            self.frames.append(M.parse_server(data))
            await asyncio.sleep(0.05)          # 20 messages/s at most

        async def send_text(self, data):
            await asyncio.sleep(0.05)

    srv = ViewerServer(model, ServerOptions(rate=120.0, status_hz=1.0))
    ws = SlowSocket()
    sess = Session(srv, ws, "slow", 0)

    async def run():
        tasks = [asyncio.create_task(sess.clock()), asyncio.create_task(sess.sender())]
        await asyncio.sleep(1.0)
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)

    asyncio.run(run())
    srv.close()
    idx = [f.index for f in ws.frames]
    assert 10 <= len(idx) <= 25                          # paced by the socket, not by the 120 fps clock
    assert idx[-1] >= 100                                # ... while the stream kept real time
    assert sess.outbox.collapsed >= 60 and len(sess.outbox) <= 3
    assert all(b - a >= 3 for a, b in zip(idx[1:], idx[2:]))   # stale frames were skipped


def test_outbox_keeps_the_newest_frame_and_every_event():
    ob = M.Outbox(max_events=5)
    for i in range(100):
        ob.put(("frame", i), key="frame")
        if i % 40 == 0:
            ob.put(("ack", i))
    ob.put(("status", 1), key="status")
    ob.put(("status", 2), key="status")
    out = ob.pop_all()
    assert out == [("ack", 0), ("ack", 40), ("ack", 80), ("frame", 99), ("status", 2)]
    assert ob.collapsed == 100 and len(ob) == 0
    for i in range(8):
        ob.put(("ev", i))
    assert [e[1] for e in ob.pop_all()] == [3, 4, 5, 6, 7] and ob.dropped_events == 3
