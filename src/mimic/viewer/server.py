"""The viewer's web app: starlette + uvicorn, one WebSocket per viewer session.

Routes
------
``GET /``                     the page (``static/index.html``)
``GET /static/...``           the page's JavaScript, CSS and vendored three.js
``GET /protocol.json``        :func:`mimic.viewer.messages.schema`
``WS  /ws[?seed=N]``          one viewer session (protocol: docs/protocol.md)
``GET /download/{token}/{name}``  a recording rendered at the end of ``record``

Per session three coroutines share one :class:`~mimic.stream.ViewStream`:
the *clock* (ticks at the stream's rate, puts the newest frame into the
session's :class:`~mimic.viewer.messages.Outbox`, where an unsent older
frame is replaced), the *sender* (drains the outbox onto the socket; a slow
client only delays its own sender) and the *receiver* (parses, rate-limits
and applies client messages; a bad message gets an ``error`` message back
and nothing else happens).  What pointer, webcam and microphone input mean
is decided by the symbolisers of :mod:`mimic.inputs.live`; this module only
moves messages.

The server binds loopback addresses only, unless ``allow_remote`` is given.
"""
from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import logging
import re
import secrets
import shutil
import socket
import tempfile
import threading
import time
import webbrowser
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import MimicError, terminate_raises
from ..inputs.live import AudioSymboliser, GestureSymboliser, ModelInputs, PointerSymboliser, ScrubSymboliser
from ..stream import ViewStream
from . import messages as M
from .views import view_for

log = logging.getLogger("mimic.viewer")

STATIC_DIR = Path(str(resources.files("mimic.viewer") / "static"))
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1", "[::1]")


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and addresses in 127.0.0.0/8 or ::1."""
    h = host.strip("[]")
    if h == "localhost":
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


@dataclass
class RateLimit:
    """Token bucket: ``rate`` messages per second, bursts of ``burst``."""

    rate: float
    burst: float
    tokens: float = -1.0
    last: float = 0.0

    def allow(self, now: float) -> bool:
        if self.tokens < 0:
            self.tokens, self.last = self.burst, now
        self.tokens = min(self.burst, self.tokens + (now - self.last) * self.rate)
        self.last = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


@dataclass
class ServerOptions:
    """Settings of a viewer server (defaults are what ``mimic serve`` uses)."""

    seed: int = 0
    rate: float | None = None           # clock rate, frames/s (default: the model's fps)
    horizon_s: float = 0.5
    max_sessions: int = 16
    status_hz: float = 4.0
    control_rate: tuple[float, float] = (60.0, 120.0)     # text messages / s, burst
    camera_rate: tuple[float, float] = (40.0, 60.0)
    audio_rate: tuple[float, float] = (60.0, 120.0)
    max_downloads: int = 32
    allow_remote: bool = False
    record_limit_s: float = 600.0


class Session:
    """One WebSocket viewer session."""

    def __init__(self, server: "ViewerServer", ws, sid: str, seed: int):
        self.server, self.ws, self.sid = server, ws, sid
        o = server.options
        self.model = server.model
        self.inputs = server.inputs
        self.vs = ViewStream(self.model, view_for(self.model), seed=seed, horizon_s=o.horizon_s,
                             rate=o.rate, record_limit_s=o.record_limit_s)
        self.outbox = M.Outbox()
        self.wake = asyncio.Event()
        self.limits = {"control": RateLimit(*o.control_rate), "camera": RateLimit(*o.camera_rate),
                       "audio": RateLimit(*o.audio_rate)}
        self._last_limited: dict[str, float] = {}
        self._reported_request = None
        self.pointer: PointerSymboliser | None = None
        self.gesture: GestureSymboliser | None = None
        self.audio: AudioSymboliser | None = None
        self.camera_frames = 0
        self.audio_frames = 0
        self.n_errors = 0
        self.closed = False

    # -- outgoing
    def send(self, msg: M.Message) -> None:
        self.outbox.put(msg, key=msg.collapse)
        self.wake.set()

    def error(self, code: str, message: str, ref: str | None = None) -> None:
        self.n_errors += 1
        self.send(M.Error(code=code, message=message[:200], ref=ref))

    def hello(self) -> M.Hello:
        vs, inp = self.vs, self.inputs
        return M.Hello(protocol=M.PROTOCOL_VERSION, session=self.sid, view=vs.view.kind, fps=float(self.model.fps_),
                       rate=float(vs.rate), labels=inp.names, requestable=inp.requestable, sectors=inp.sectors,
                       audio=inp.codebook is not None, setup=vs.view.setup(), limits=M.limits(),
                       inputs=inp.describe())

    def status(self) -> M.Status:
        st = self.vs.stream
        req = st.requests[-1] if st.requests else None
        name = lambda i: None if i is None or i < 0 else self.inputs.names[i]  # noqa: E731
        return M.Status(fps=round(self.vs.measured_fps(), 2), buffer_frames=int(st.buffered),
                        buffer_s=round(st.buffered / self.model.fps_, 3), requested=name(st.command),
                        reached=name(req.label) if req is not None and req.t_reached is not None else None,
                        latency_s=None if req is None or req.latency_s is None else round(req.latency_s, 4),
                        response_s=None if req is None or req.response_s is None else round(req.response_s, 4),
                        replan_ms=None if req is None else round(req.replan_s * 1000, 3),
                        skipped=int(self.vs.skipped), collapsed=int(self.outbox.collapsed),
                        recording=self.vs.recording, camera_frames=self.camera_frames,
                        audio_frames=self.audio_frames)

    # -- the three coroutines
    async def clock(self) -> None:
        loop = asyncio.get_running_loop()
        status_every = 1.0 / self.server.options.status_hz
        next_status = 0.0
        self.vs.start(loop.time())
        while True:
            now = loop.time()
            res = self.vs.tick(now)
            if res is not None:
                view = self.vs.view
                self.send(_FrameThunk(res, view))
                self._report_reached()
            if now >= next_status:
                self.send(self.status())
                next_status = now + status_every
            await asyncio.sleep(max(0.0, self.vs.next_due_time() - loop.time()))

    async def sender(self) -> None:
        while True:
            await self.wake.wait()
            self.wake.clear()
            for item in self.outbox.pop_all():
                msg = item() if callable(item) else item
                data = msg.encoded()
                if isinstance(data, bytes):
                    await self.ws.send_bytes(data)
                else:
                    await self.ws.send_text(data)

    async def receiver(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            m = await self.ws.receive()
            if m["type"] == "websocket.disconnect":
                return
            data = m.get("text")
            if data is None:
                data = m.get("bytes")
            if data is None:
                continue
            try:
                self.handle(data, loop.time())
            except M.ProtocolError as exc:
                self.error(exc.code, exc.message, exc.ref)
            except MimicError as exc:
                self.error("refused", str(exc))
            except Exception:            # a bug must not take the server down
                log.exception("session %s: message handler failed", self.sid)
                self.error("internal", "the server could not handle that message")

    # -- incoming
    def _limited(self, kind: str, now: float) -> bool:
        if self.limits[kind].allow(now):
            return False
        if now - self._last_limited.get(kind, -1e9) >= 1.0:     # report at most once a second
            self._last_limited[kind] = now
            self.error("rate_limited", f"too many {kind} messages; some were dropped")
        return True

    def handle(self, data, now: float) -> None:
        kind = "control"
        if isinstance(data, (bytes, bytearray)) and len(data) >= 4:
            # cheap peek at the type for rate limiting, before full parsing
            head = bytes(data[4:4 + 40])
            kind = "audio" if b'"audio"' in head else "camera" if b'"camera"' in head else "control"
        if self._limited(kind, now):
            return
        msg = M.parse_client(data)
        getattr(self, f"on_{msg.type}")(msg, now)

    def _request(self, label: str | None, source: str, now: float) -> None:
        if label is None:
            lid = -1
        else:
            if label not in self.inputs.names:
                raise M.ProtocolError("unknown_label", f"unknown label {label!r}; the model knows: "
                                      + ", ".join(self.inputs.names)[:150], "command")
            if label not in self.inputs.requestable:
                raise M.ProtocolError("not_requestable", f"label {label!r} has no cut point in the model",
                                      "command")
            lid = self.inputs.label_id(label)
        req = self.vs.request(lid, now)
        self.send(M.Ack(label=label, source=source, frame=req.frame_requested, response_frame=req.frame_response))

    def on_command(self, msg: M.Command, now: float) -> None:
        self._request(msg.label, msg.source, now)

    def on_pointer(self, msg: M.Pointer, now: float) -> None:
        if self.inputs.pointer is None:
            raise M.ProtocolError("no_sectors", "this model has no sector labels (fit it with --auto-labels sector:N)",
                                  "pointer")
        if self.pointer is None:
            self.pointer = (PointerSymboliser if self.inputs.pointer == "sectors" else ScrubSymboliser)(self.inputs)
        kind = "sector" if self.inputs.pointer == "sectors" else "scrub"
        self._symbol(kind, self.pointer.update(msg.x, msg.y, msg.width, msg.height), "pointer", now)

    def on_camera(self, msg: M.Camera, now: float) -> None:
        if len(msg.payload) != msg.width * msg.height:
            raise M.ProtocolError("bad_payload", f"camera payload has {len(msg.payload)} bytes, expected "
                                  f"{msg.width}x{msg.height}", "camera")
        if self.gesture is None:
            self.gesture = GestureSymboliser(self.inputs)
        img = np.frombuffer(msg.payload, dtype=np.uint8).reshape(msg.height, msg.width)
        change = self.gesture.update(img)
        self.camera_frames += 1
        self._symbol("gesture", change, "gesture", now)

    def on_audio(self, msg: M.Audio, now: float) -> None:
        if self.inputs.codebook is None:
            raise M.ProtocolError("no_audio", "this model is not driven by audio (fit a landmark model with --audio)",
                                  "audio")
        if len(msg.payload) % 2:
            raise M.ProtocolError("bad_payload", "audio payload must be whole 16-bit samples", "audio")
        if self.audio is None:
            self.audio = AudioSymboliser(self.inputs, msg.rate)
        x = np.frombuffer(msg.payload, dtype="<i2").astype(np.float64) / 32768.0
        before = self.audio.frames
        changes = self.audio.update(x)
        self.audio_frames += self.audio.frames - before
        for change in changes:
            self._symbol("audio", change, "audio", now)

    def on_audio_reset(self, msg: M.AudioReset, now: float) -> None:
        self.audio = None

    def _symbol(self, kind: str, change, source: str, now: float) -> None:
        """Tell the client about a changed input symbol and request its label, if it has one."""
        if change is None:
            return
        self.send(M.Symbol(kind=kind, value=change.value, label=change.label))
        if change.label is not None:
            self._request(change.label, source, now)

    def on_record(self, msg: M.Record, now: float) -> None:
        if msg.action == "start":
            self.vs.start_recording()
            self.send(M.Recording(state="started", frames=0, url=None, filename=None))
            return
        tl = self.vs.stop_recording()
        if tl is None:
            self.send(M.Recording(state="empty", frames=0, url=None, filename=None))
            return
        asyncio.get_running_loop().create_task(self._render_recording(tl))

    async def _render_recording(self, tl) -> None:
        try:
            url, name = await asyncio.to_thread(self.server.render_download, tl)
            self.send(M.Recording(state="stopped", frames=len(tl), url=url, filename=name))
        except MimicError as exc:
            self.send(M.Recording(state="failed", frames=len(tl), url=None, filename=None))
            self.error("record_failed", str(exc), "record")
        except Exception:
            log.exception("session %s: rendering the recording failed", self.sid)
            self.send(M.Recording(state="failed", frames=len(tl), url=None, filename=None))

    def on_ping(self, msg: M.Ping, now: float) -> None:
        self.send(M.Pong(t=msg.t, server_time=time.time() * 1000.0))

    def _report_reached(self) -> None:
        st = self.vs.stream
        if not st.requests:
            return
        req = st.requests[-1]
        if req is self._reported_request or req.t_reached is None:
            return
        self._reported_request = req
        self.send(M.Reached(label=self.inputs.names[req.label], frames=int(req.frame_reached - req.frame_requested),
                            latency_s=round(req.latency_s, 4),
                            response_s=None if req.response_s is None else round(req.response_s, 4)))


class _FrameThunk:
    """A frame waiting in the outbox; encoded only if it is still the newest when sent."""

    __slots__ = ("res", "view")
    collapse = "frame"

    def __init__(self, res, view):
        self.res, self.view = res, view

    def __call__(self) -> M.Frame:
        r = self.res
        return M.Frame(index=r.index, time=round(r.time_s, 4), label=r.label, cluster=r.cluster, command=r.command,
                       blend=round(r.blend, 4), skipped=r.skipped, payload=self.view.encode(r.raw))


class ViewerServer:
    """The app state: the model, the sessions, rendered recordings.

    Parameters
    ----------
    model : MotionModel
    options : ServerOptions, optional
    """

    def __init__(self, model, options: ServerOptions | None = None):
        self.model = model
        self.options = options or ServerOptions()
        view_for(model)                      # fail early for a format the viewer cannot show
        self.inputs = ModelInputs(model)
        pl = model.planner()                 # shared by all sessions: warm its per-command tables now
        for name in [None] + self.inputs.requestable:
            pl.tables(-1 if name is None else self.inputs.label_id(name))
        self.sessions: dict[str, Session] = {}
        self._n_sessions = 0
        self._tmp: Path | None = None          # made by the first recording, removed by close()
        self._tmp_lock = threading.Lock()
        self._downloads: dict[str, Path] = {}
        self.app = self._build_app()

    def close(self) -> None:
        """Remove the folder of rendered recordings (if any was made)."""
        with self._tmp_lock:
            if self._tmp is not None:
                shutil.rmtree(self._tmp, ignore_errors=True)
                self._tmp = None

    # -- recordings
    def render_download(self, tl) -> tuple[str, str]:
        """Render a recorded timeline in the model's format; returns its download URL and file name."""
        from ..formats import adapter_for_name

        ad = adapter_for_name(self.model.format_)
        suffix = ad.output_suffixes[0]
        token = secrets.token_urlsafe(12)
        name = f"mimic-recording-{time.strftime('%Y%m%d-%H%M%S')}{suffix}"
        with self._tmp_lock:                   # recordings render in worker threads
            if self._tmp is None:
                self._tmp = Path(tempfile.mkdtemp(prefix="mimic-viewer-"))
        path = self._tmp / token / name
        path.parent.mkdir(parents=True)
        self.model.render(tl, path)
        self._downloads[token] = path
        while len(self._downloads) > self.options.max_downloads:
            old = next(iter(self._downloads))
            shutil.rmtree(self._downloads.pop(old).parent, ignore_errors=True)
        return f"/download/{token}/{name}", name

    # -- app
    def _build_app(self):
        from starlette.applications import Starlette
        from starlette.middleware import Middleware
        from starlette.middleware.trustedhost import TrustedHostMiddleware
        from starlette.responses import FileResponse, JSONResponse, PlainTextResponse
        from starlette.routing import Mount, Route, WebSocketRoute
        from starlette.staticfiles import StaticFiles

        async def index(request):
            return FileResponse(STATIC_DIR / "index.html", headers={"Cache-Control": "no-store"})

        async def protocol(request):
            return JSONResponse(M.schema())

        async def download(request):
            p = self._downloads.get(request.path_params["token"])
            if p is None or p.name != request.path_params["name"] or not p.is_file():
                return PlainTextResponse("no such recording", status_code=404)
            return FileResponse(p, filename=p.name)

        middleware = []
        if not self.options.allow_remote:
            middleware.append(Middleware(TrustedHostMiddleware,
                                         allowed_hosts=["localhost", "127.0.0.1", "::1", "[::1]", "testserver"]))
        return Starlette(routes=[Route("/", index), Route("/protocol.json", protocol),
                                 Route("/download/{token}/{name}", download),
                                 WebSocketRoute("/ws", self._websocket),
                                 Mount("/static", StaticFiles(directory=STATIC_DIR), name="static")],
                         middleware=middleware)

    def _origin_ok(self, ws) -> bool:
        origin = ws.headers.get("origin")
        if origin is None or self.options.allow_remote:
            return True
        m = re.match(r"^https?://([^/]+)$", origin)
        return bool(m) and m.group(1) == ws.headers.get("host")

    async def _websocket(self, ws) -> None:
        if not self._origin_ok(ws):           # another site's page must not drive this server
            await ws.close(code=1008)
            return
        await ws.accept()
        if len(self.sessions) >= self.options.max_sessions:
            await ws.send_text(M.Error(code="server_full", message="too many viewer sessions", ref=None).to_json())
            await ws.close(code=1013)
            return
        seed = self.options.seed + self._n_sessions
        q = ws.query_params.get("seed")
        if q is not None:
            if not re.fullmatch(r"\d{1,9}", q):
                await ws.send_text(M.Error(code="bad_seed", message="seed must be a whole number", ref=None).to_json())
                await ws.close(code=1008)
                return
            seed = int(q)
        self._n_sessions += 1
        sid = f"s{self._n_sessions}-{secrets.token_hex(3)}"
        sess = Session(self, ws, sid, seed)
        self.sessions[sid] = sess
        try:
            await ws.send_text(sess.hello().to_json())
            tasks = [asyncio.create_task(sess.clock()), asyncio.create_task(sess.sender())]
            recv = asyncio.create_task(sess.receiver())
            done, _ = await asyncio.wait(tasks + [recv], return_when=asyncio.FIRST_COMPLETED)
            for t in tasks + [recv]:
                t.cancel()
            for t in tasks + [recv]:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await t
            for t in done:
                if not t.cancelled() and t.exception() is not None and not _is_disconnect(t.exception()):
                    log.error("session %s ended: %r", sid, t.exception())
        finally:
            sess.closed = True
            self.sessions.pop(sid, None)
            with contextlib.suppress(Exception):
                await ws.close()


def _is_disconnect(exc: BaseException) -> bool:
    from starlette.websockets import WebSocketDisconnect

    return isinstance(exc, (WebSocketDisconnect, ConnectionError, RuntimeError))


def create_app(model, **options):
    """A starlette app serving ``model`` (keyword arguments: :class:`ServerOptions` fields)."""
    return ViewerServer(model, ServerOptions(**options)).app


def bind_socket(host: str, port: int, allow_remote: bool = False) -> socket.socket:
    """Bind the listening socket (MimicError if the host is not loopback and remote use was not allowed)."""
    if not allow_remote and not is_loopback(host):
        raise MimicError(f"--host {host} is not a loopback address; the viewer serves 127.0.0.1 only "
                         "unless --allow-remote is given")
    if not (0 <= int(port) <= 65535):
        raise MimicError(f"--port must be 0..65535, got {port}")
    h = host.strip("[]")
    family = socket.AF_INET6 if ":" in h else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((h if h != "localhost" else "127.0.0.1", int(port)))
    except OSError as exc:
        sock.close()
        raise MimicError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def serve(model, host: str = "127.0.0.1", port: int = 8765, open_browser: bool = True, allow_remote: bool = False,
          ready=None, verbose: bool = False, sock: socket.socket | None = None, **options) -> None:
    """Run the viewer until interrupted.

    Parameters
    ----------
    model : MotionModel
    host, port : where to listen (port 0: any free port)
    open_browser : open the default browser on the page once listening
    allow_remote : permit a non-loopback ``host``
    ready : callable(url) or None
        Called once the server listens (default: print the URL).
    verbose : log every request (uvicorn's ``info`` log on stderr) instead of warnings only
    sock : a socket from :func:`bind_socket` (``host`` and ``port`` then only name it), so that a caller
        can claim the port before slow work; served and closed here
    **options : :class:`ServerOptions` fields
    """
    import uvicorn

    if sock is None:
        sock = bind_socket(host, port, allow_remote)
    real_port = sock.getsockname()[1]
    shown = host if ":" not in host.strip("[]") else f"[{host.strip('[]')}]"
    url = f"http://{shown}:{real_port}/"
    try:
        vs = ViewerServer(model, ServerOptions(allow_remote=allow_remote, **options))
    except BaseException:
        sock.close()
        raise
    config = uvicorn.Config(vs.app, log_level="info" if verbose else "warning", ws_max_size=1 << 20,
                            ws_ping_interval=20.0,
                            lifespan="off")
    server = uvicorn.Server(config)

    def announce():
        while not server.started and not server.should_exit:
            time.sleep(0.05)
        if server.started:
            (ready or (lambda u: print(f"mimic viewer on {u}  (Ctrl-C stops)", flush=True)))(url)
            if open_browser:
                with contextlib.suppress(Exception):
                    webbrowser.open(url)

    threading.Thread(target=announce, daemon=True).start()
    # uvicorn stops on SIGINT and SIGTERM, then re-raises the signal: with terminate_raises() both
    # arrive here as exceptions, so the session folder (recordings) is removed either way
    try:
        with terminate_raises():
            server.run(sockets=[sock])
    finally:
        sock.close()
        vs.close()
