"""The viewer's wire protocol: one frozen dataclass per message type.

This module is the single source of truth.  :func:`schema` turns it into
the JSON document the page loads from ``/protocol.json``; the browser
client builds and checks every message it sends against that document, and
``tests/viewer/test_protocol.py`` checks that the names and fields used in
the JavaScript files agree with the classes here.  ``docs/protocol.md``
describes the same messages for people.

Encoding
--------
Text messages
    A JSON object ``{"type": NAME, ...fields}``; at most
    :data:`MAX_TEXT_BYTES` bytes of UTF-8.
Binary messages
    ``u32 little-endian n`` + ``n`` bytes of UTF-8 JSON header (same shape
    as a text message, at most :data:`MAX_HEADER_BYTES`) + payload bytes;
    at most :data:`MAX_BINARY_BYTES` in all.  The message classes with a
    ``payload`` field are binary; the others are text.

Fields are validated strictly: unknown or missing fields, wrong JSON
types, non-finite numbers, over-long strings and values outside an
``enum`` are :class:`ProtocolError` s, which the server answers with an
``error`` message to the sending client only.
"""
from __future__ import annotations

import json
import math
import struct
import typing
from collections import deque
from dataclasses import dataclass, field, fields
from typing import ClassVar, Optional

PROTOCOL_VERSION = 1
MAX_TEXT_BYTES = 4096
MAX_HEADER_BYTES = 1024
MAX_BINARY_BYTES = 65536
MAX_STRING = 256          # default limit of a string field

__all__ = ["PROTOCOL_VERSION", "MAX_TEXT_BYTES", "MAX_HEADER_BYTES", "MAX_BINARY_BYTES", "ProtocolError",
           "Message", "CLIENT_MESSAGES", "SERVER_MESSAGES", "parse_client", "parse_server", "schema",
           "encode", "limits", "Outbox"]


class ProtocolError(Exception):
    """A message that breaks the protocol; ``code`` is a short machine-readable reason."""

    def __init__(self, code: str, message: str, ref: str | None = None):
        super().__init__(message)
        self.code, self.message, self.ref = code, message, ref


@dataclass(frozen=True)
class Message:
    """Base of all messages.

    Class attributes: ``type`` (wire name), ``direction`` (``"c2s"`` client
    to server or ``"s2c"``), ``collapse`` (redundancy key: an unsent message
    with the same key is replaced by a newer one; None = never collapsed),
    ``field_limits`` (per-field ``max_length`` / ``enum`` / ``min`` / ``max``).
    """

    type: ClassVar[str] = ""
    direction: ClassVar[str] = ""
    collapse: ClassVar[Optional[str]] = None
    field_limits: ClassVar[dict] = {}

    # -- encoding
    @classmethod
    def is_binary(cls) -> bool:
        """Whether the message travels as a binary frame (it has a ``payload`` field)."""
        return "payload" in {f.name for f in fields(cls)}

    def header(self) -> dict:
        """The JSON fields of the message, ``type`` first (without the payload)."""
        d = {"type": self.type}
        for f in fields(self):
            if f.name != "payload":
                d[f.name] = getattr(self, f.name)
        return d

    def to_json(self) -> str:
        """The JSON text of a text message (binary messages: their header)."""
        return json.dumps(self.header(), separators=(",", ":"), allow_nan=False)

    def to_bytes(self) -> bytes:
        """The wire bytes of a binary message."""
        h = self.to_json().encode("utf-8")
        return struct.pack("<I", len(h)) + h + bytes(self.payload)  # type: ignore[attr-defined]

    def encoded(self) -> str | bytes:
        """The message as sent: JSON text, or the binary frame of header and payload."""
        return self.to_bytes() if self.is_binary() else self.to_json()

    @classmethod
    def from_json(cls, data: str | dict, payload: bytes | None = None) -> "Message":
        """Build and validate one message of this class from its JSON (text or decoded)."""
        if isinstance(data, str):
            if len(data.encode("utf-8")) > MAX_TEXT_BYTES:
                raise ProtocolError("too_large", f"text message over {MAX_TEXT_BYTES} bytes")
            data = _loads(data)
        if not isinstance(data, dict):
            raise ProtocolError("bad_message", "a message must be a JSON object")
        if data.get("type") != cls.type:
            raise ProtocolError("bad_type", f"expected a {cls.type!r} message, got {data.get('type')!r}")
        return _build(cls, data, payload)


# --------------------------------------------------------------------------- client → server

@dataclass(frozen=True)
class Command(Message):
    """Request a style/state label by name (``null`` clears the request)."""

    type: ClassVar[str] = "command"
    direction: ClassVar[str] = "c2s"
    field_limits: ClassVar[dict] = {"label": {"max_length": 128},
                              "source": {"enum": ["key", "button", "pointer", "gesture", "audio", "gamepad", "api"]}}
    label: Optional[str]
    source: str


@dataclass(frozen=True)
class Pointer(Message):
    """Mouse or touch position on the video canvas, in canvas pixels; mapped to a sector or scrub symbol."""

    type: ClassVar[str] = "pointer"
    direction: ClassVar[str] = "c2s"
    field_limits: ClassVar[dict] = {"width": {"min": 1, "max": 10000}, "height": {"min": 1, "max": 10000},
                              "x": {"min": -10000, "max": 20000}, "y": {"min": -10000, "max": 20000}}
    x: float
    y: float
    width: float
    height: float


@dataclass(frozen=True)
class Camera(Message):
    """One downsampled webcam frame: 8-bit grey, row-major ``width × height`` bytes."""

    type: ClassVar[str] = "camera"
    direction: ClassVar[str] = "c2s"
    field_limits: ClassVar[dict] = {"width": {"min": 8, "max": 160}, "height": {"min": 8, "max": 120},
                              "t": {"min": 0}}
    width: int
    height: int
    t: float
    payload: bytes


@dataclass(frozen=True)
class Audio(Message):
    """Microphone or file audio: mono 16-bit little-endian PCM at ``rate`` Hz (16000)."""

    type: ClassVar[str] = "audio"
    direction: ClassVar[str] = "c2s"
    field_limits: ClassVar[dict] = {"rate": {"enum": [16000]}, "source": {"enum": ["microphone", "file"]}}
    rate: int
    source: str
    payload: bytes


@dataclass(frozen=True)
class AudioReset(Message):
    """Forget the streaming audio state (a new source starts)."""

    type: ClassVar[str] = "audio_reset"
    direction: ClassVar[str] = "c2s"


@dataclass(frozen=True)
class Record(Message):
    """Start or stop recording what is shown; ``stop`` answers with a download link."""

    type: ClassVar[str] = "record"
    direction: ClassVar[str] = "c2s"
    field_limits: ClassVar[dict] = {"action": {"enum": ["start", "stop"]}}
    action: str


@dataclass(frozen=True)
class Ping(Message):
    """Round-trip probe; ``t`` is the client's clock in ms, echoed in ``pong``."""

    type: ClassVar[str] = "ping"
    direction: ClassVar[str] = "c2s"
    t: float


# --------------------------------------------------------------------------- server → client

@dataclass(frozen=True)
class Hello(Message):
    """First message of a session: what the model is and how to draw it."""

    type: ClassVar[str] = "hello"
    direction: ClassVar[str] = "s2c"
    protocol: int
    session: str
    view: str                 # "mocap" | "video" | "face"
    fps: float                # the model's frame rate
    rate: float               # frames per second the server's clock sends
    labels: list              # label names, index = label id
    requestable: list         # label names that can be requested
    sectors: int              # pointer sectors (0: pointer control not available)
    audio: bool               # whether audio input drives this model
    setup: dict               # view-specific: see docs/protocol.md
    limits: dict
    inputs: dict              # label titles, unavailable labels and why, usable inputs (docs/protocol.md)


@dataclass(frozen=True)
class Frame(Message):
    """One shown frame; the payload format depends on ``hello.view``."""

    type: ClassVar[str] = "frame"
    direction: ClassVar[str] = "s2c"
    collapse: ClassVar[Optional[str]] = "frame"
    index: int                # output frame number
    time: float               # index / model fps, seconds
    label: int                # label id of the shown source frame (-1 none)
    cluster: int
    command: int              # requested label id (-1 none)
    blend: float              # weight of the blended-out stream (0 outside transitions)
    skipped: int              # frames advanced without being sent, since the previous frame
    payload: bytes


@dataclass(frozen=True)
class Status(Message):
    """Periodic session figures for the HUD."""

    type: ClassVar[str] = "status"
    direction: ClassVar[str] = "s2c"
    collapse: ClassVar[Optional[str]] = "status"
    fps: float                # frames sent per second (measured)
    buffer_frames: int        # frames planned ahead of playback
    buffer_s: float
    requested: Optional[str]  # active command
    reached: Optional[str]    # label of the last request once reached
    latency_s: Optional[float]    # last request: command → first frame with the label
    response_s: Optional[float]   # last request: command → first frame planned under it
    replan_ms: Optional[float]
    skipped: int              # frames skipped so far (late clock or slow client)
    collapsed: int            # messages replaced by newer ones before sending
    recording: bool
    camera_frames: int
    audio_frames: int


@dataclass(frozen=True)
class Ack(Message):
    """A command was accepted (``label`` null: the request was cleared)."""

    type: ClassVar[str] = "ack"
    direction: ClassVar[str] = "s2c"
    label: Optional[str]
    source: str
    frame: int                # head frame when the command arrived
    response_frame: int       # first frame planned under it


@dataclass(frozen=True)
class Reached(Message):
    """The requested label is being shown."""

    type: ClassVar[str] = "reached"
    direction: ClassVar[str] = "s2c"
    label: str
    frames: int               # output frames from command to first frame with the label
    latency_s: float
    response_s: Optional[float]


@dataclass(frozen=True)
class Symbol(Message):
    """An input symbol derived on the server (pointer sector, gesture, audio class)."""

    type: ClassVar[str] = "symbol"
    direction: ClassVar[str] = "s2c"
    field_limits: ClassVar[dict] = {"kind": {"enum": ["sector", "scrub", "gesture", "audio"]}}
    kind: str
    value: int                # sector index, scrub state index, gesture direction (-1 left, +1 right), audio class
    label: Optional[str]      # the label requested as a result (null: none)


@dataclass(frozen=True)
class Recording(Message):
    """Recording state; on ``stopped`` a link to the rendered file."""

    type: ClassVar[str] = "recording"
    direction: ClassVar[str] = "s2c"
    field_limits: ClassVar[dict] = {"state": {"enum": ["started", "stopped", "empty", "failed"]}}
    state: str
    frames: int
    url: Optional[str]
    filename: Optional[str]


@dataclass(frozen=True)
class Error(Message):
    """A message from this client was refused (only this client gets it)."""

    type: ClassVar[str] = "error"
    direction: ClassVar[str] = "s2c"
    code: str
    message: str
    ref: Optional[str]        # type of the offending message, when known


@dataclass(frozen=True)
class Pong(Message):
    """Answer to ``ping``."""

    type: ClassVar[str] = "pong"
    direction: ClassVar[str] = "s2c"
    t: float
    server_time: float


CLIENT_MESSAGES: dict[str, type[Message]] = {c.type: c for c in (Command, Pointer, Camera, Audio, AudioReset,
                                                                  Record, Ping)}
SERVER_MESSAGES: dict[str, type[Message]] = {c.type: c for c in (Hello, Frame, Status, Ack, Reached, Symbol,
                                                                  Recording, Error, Pong)}


# --------------------------------------------------------------------------- validation

_JSON_TYPES = {str: "string", int: "integer", float: "number", bool: "boolean", list: "array", dict: "object",
               bytes: "bytes"}


def _field_types(cls) -> dict[str, tuple[type, bool]]:
    hints = typing.get_type_hints(cls)
    out = {}
    for f in fields(cls):
        t = hints[f.name]
        nullable = False
        args = typing.get_args(t)
        if typing.get_origin(t) is typing.Union and type(None) in args:
            nullable = True
            t = next(a for a in args if a is not type(None))
        out[f.name] = (t, nullable)
    return out


def _loads(text: str):
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except ProtocolError:
        raise
    except (ValueError, RecursionError):
        raise ProtocolError("bad_json", "the message is not valid JSON") from None


def _reject_constant(name):
    raise ProtocolError("bad_value", f"{name} is not allowed")


def _check_value(cls, name: str, t: type, nullable: bool, v):
    lim = cls.field_limits.get(name, {})
    if v is None:
        if nullable:
            return None
        raise ProtocolError("bad_field", f"{cls.type}.{name} must not be null", cls.type)
    ok = {
        str: isinstance(v, str),
        bool: isinstance(v, bool),
        int: isinstance(v, int) and not isinstance(v, bool),
        float: isinstance(v, (int, float)) and not isinstance(v, bool),
        list: isinstance(v, list),
        dict: isinstance(v, dict),
    }.get(t, False)
    if not ok:
        raise ProtocolError("bad_field", f"{cls.type}.{name} must be {_JSON_TYPES[t]}", cls.type)
    if t is float:
        try:
            v = float(v)
        except OverflowError:            # an integer too big for a double (JSON allows any number of digits)
            raise ProtocolError("bad_value", f"{cls.type}.{name} is too large", cls.type) from None
        if not math.isfinite(v):
            raise ProtocolError("bad_field", f"{cls.type}.{name} must be finite", cls.type)
    if t is str and len(v) > lim.get("max_length", MAX_STRING):
        raise ProtocolError("bad_field", f"{cls.type}.{name} is longer than {lim.get('max_length', MAX_STRING)}",
                            cls.type)
    if "enum" in lim and v not in lim["enum"]:
        raise ProtocolError("bad_field", f"{cls.type}.{name} must be one of {lim['enum']}", cls.type)
    if "min" in lim and v < lim["min"]:
        raise ProtocolError("bad_field", f"{cls.type}.{name} must be >= {lim['min']}", cls.type)
    if "max" in lim and v > lim["max"]:
        raise ProtocolError("bad_field", f"{cls.type}.{name} must be <= {lim['max']}", cls.type)
    return v


def _build(cls, data: dict, payload: bytes | None) -> Message:
    types = _field_types(cls)
    binary = "payload" in types
    given = set(data) - {"type"}
    want = set(types) - {"payload"}
    if given - want:
        raise ProtocolError("bad_field", f"unknown field(s) in {cls.type}: {', '.join(sorted(given - want))}",
                            cls.type)
    if want - given:
        raise ProtocolError("bad_field", f"missing field(s) in {cls.type}: {', '.join(sorted(want - given))}",
                            cls.type)
    if binary and payload is None:
        raise ProtocolError("bad_message", f"{cls.type} is a binary message", cls.type)
    if not binary and payload is not None:
        raise ProtocolError("bad_message", f"{cls.type} is a text message", cls.type)
    kw = {n: _check_value(cls, n, t, nl, data[n]) for n, (t, nl) in types.items() if n != "payload"}
    if binary:
        kw["payload"] = bytes(payload)
    return cls(**kw)


def _split_binary(data: bytes) -> tuple[dict, bytes]:
    if len(data) > MAX_BINARY_BYTES:
        raise ProtocolError("too_large", f"binary message over {MAX_BINARY_BYTES} bytes")
    if len(data) < 4:
        raise ProtocolError("bad_message", "binary message shorter than its length prefix")
    (n,) = struct.unpack("<I", data[:4])
    if n > MAX_HEADER_BYTES or 4 + n > len(data):
        raise ProtocolError("bad_message", "binary message header length is out of range")
    try:
        head = _loads(data[4:4 + n].decode("utf-8"))
    except UnicodeDecodeError:
        raise ProtocolError("bad_json", "binary message header is not UTF-8") from None
    if not isinstance(head, dict):
        raise ProtocolError("bad_message", "a message header must be a JSON object")
    return head, data[4 + n:]


def _parse(data: str | bytes, table: dict[str, type[Message]]) -> Message:
    if isinstance(data, (bytes, bytearray, memoryview)):
        head, payload = _split_binary(bytes(data))
    elif isinstance(data, str):
        if len(data.encode("utf-8")) > MAX_TEXT_BYTES:
            raise ProtocolError("too_large", f"text message over {MAX_TEXT_BYTES} bytes")
        head, payload = _loads(data), None
        if not isinstance(head, dict):
            raise ProtocolError("bad_message", "a message must be a JSON object")
    else:
        raise ProtocolError("bad_message", "a message must be text or bytes")
    name = head.get("type")
    if not isinstance(name, str) or name not in table:
        raise ProtocolError("unknown_type", f"unknown message type {name!r}" if isinstance(name, str)
                            else "the message has no type")
    return _build(table[name], head, payload)


def parse_client(data: str | bytes) -> Message:
    """Decode and validate a message sent by a browser client."""
    return _parse(data, CLIENT_MESSAGES)


def parse_server(data: str | bytes) -> Message:
    """Decode and validate a message sent by the server (used by tests and benchmarks)."""
    return _parse(data, SERVER_MESSAGES)


def encode(msg: Message) -> str | bytes:
    """Wire form of a message (text or bytes)."""
    return msg.encoded()


def limits() -> dict:
    """The size limits the page is told about (``hello.limits``)."""
    return {"max_text_bytes": MAX_TEXT_BYTES, "max_header_bytes": MAX_HEADER_BYTES,
            "max_binary_bytes": MAX_BINARY_BYTES, "max_string": MAX_STRING}


def schema() -> dict:
    """JSON description of every message (served as ``/protocol.json``; the page validates against it)."""
    msgs = {}
    for table in (CLIENT_MESSAGES, SERVER_MESSAGES):
        for name, cls in table.items():
            fs = {}
            for n, (t, nullable) in _field_types(cls).items():
                d = {"type": _JSON_TYPES[t], "nullable": nullable}
                d.update(cls.field_limits.get(n, {}))
                fs[n] = d
            msgs[name] = {"direction": cls.direction, "binary": cls.is_binary(), "collapse": cls.collapse,
                          "doc": (cls.__doc__ or "").strip().splitlines()[0], "fields": fs}
    return {"protocol": PROTOCOL_VERSION, "limits": limits(), "messages": msgs}


# --------------------------------------------------------------------------- outbox

@dataclass
class Outbox:
    """Messages waiting to be sent to one client, stale ones collapsed.

    A message with a collapse key replaces any unsent message with the same
    key (a slow client gets the newest frame, not a growing queue); other
    messages queue in order, at most ``max_events`` of them (older ones
    beyond that are dropped and counted).
    """

    max_events: int = 64
    _keyed: dict = field(default_factory=dict)
    _events: deque = field(default_factory=deque)
    collapsed: int = 0
    dropped_events: int = 0

    def put(self, item, key: str | None = None) -> None:
        """Queue ``item``; an unsent one with the same collapse ``key`` is replaced by it."""
        if key is not None:
            if key in self._keyed:
                self.collapsed += 1
                del self._keyed[key]         # re-insert: keeps order of arrival among keys
            self._keyed[key] = item
        else:
            self._events.append(item)
            while len(self._events) > self.max_events:
                self._events.popleft()
                self.dropped_events += 1

    def __len__(self) -> int:
        return len(self._keyed) + len(self._events)

    def pop_all(self) -> list:
        """Everything pending: events first (in order), then the newest of each key."""
        out = list(self._events) + list(self._keyed.values())
        self._events.clear()
        self._keyed.clear()
        return out
