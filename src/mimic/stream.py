"""Real-time synthesis for one viewer session: the planning buffer and the clock that drains it.

Data flow (one session)::

    command ──► SynthesisStream ──(planned subsequences, ≤ horizon ahead)──►
        take(n) ──► Timeline chunk ──► view.render ──► raw frame ──► view.encode ──► bytes
                                                                        ▲
    ViewStream.tick(now): how many frames the real-time clock says are due;
    all of them advance the stream, only the newest one is encoded.

The views (:mod:`mimic.viewer.views`) and the network outbox
(:mod:`mimic.viewer.messages`) are the viewer's; this module only needs a
view object with ``render_with_states`` and ``restore``.

Vocabulary
----------
head
    Output index of the next frame to be shown.  Frames ``< head`` have been
    handed to the client (or skipped because the client or the server was
    late).
segment
    One planned subsequence (the output of
    :meth:`~mimic.planner.PlannerStream.next_segment`): it starts at a cut
    point, carries its own blended entry and ends at a cut point.
committed
    A segment of which at least one frame has been shown.  It is never
    changed again. Planned segments after it change only when a command
    drops them, so a view may render them ahead and roll back on a re-plan.
buffer
    Planned frames ``>= head``.  At least ``horizon`` frames are kept
    planned; at most ``horizon`` (or what :meth:`SynthesisStream.plan_ahead`
    asked for) plus one subsequence.

Re-planning
-----------
A command (:meth:`SynthesisStream.request`) drops every segment that has
not started to show, points the planner stream back at the cut point where
the last committed segment ends, and plans on under the new command.  The
response therefore starts at the next possible transition — the end of the
subsequence being shown — and the stream stays continuous: every segment
still starts from the cut point its predecessor ended at, exactly as in
:meth:`~mimic.planner.Planner.synthesize`.

Latency records
---------------
Each request keeps ``requested`` (wall time and head frame), ``responded``
(the first shown frame planned under the request) and ``reached`` (the first
shown frame whose source label is the requested one).  Times come from the
``now`` the caller passes, so tests can drive a virtual clock.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from .errors import MimicError
from .timeline import Timeline

__all__ = ["SynthesisStream", "Request", "ViewStream", "TickResult"]


# --------------------------------------------------------------------------- planning

@dataclass
class _Segment:
    start: int              # output index of the first frame
    pos: np.ndarray
    prev: np.ndarray
    blend: np.ndarray
    cluster: np.ndarray
    end_cut: int            # planner cut index of the stream's state at the end
    command: int            # command it was planned under
    end_frame: int = -1     # source frame where it ends (the cut point or one of its waypoints)
    last: tuple | None = None   # the planner stream's record of it (PlannerStream.last, for interrupt)

    @property
    def stop(self) -> int:
        return self.start + len(self.pos)


@dataclass
class Request:
    """One command and what became of it (times in seconds of the caller's clock)."""

    label: int
    t_requested: float
    frame_requested: int
    frame_response: int                  # first frame planned under this request
    t_response: float | None = None      # when that frame was shown
    t_reached: float | None = None
    frame_reached: int | None = None
    replan_s: float = 0.0                # compute time of the re-plan itself

    @property
    def latency_s(self) -> float | None:
        """Command to the first shown frame carrying the label (wall clock)."""
        return None if self.t_reached is None else self.t_reached - self.t_requested

    @property
    def response_s(self) -> float | None:
        """Command to the first shown frame planned under it (wall clock)."""
        return None if self.t_response is None else self.t_response - self.t_requested


class SynthesisStream:
    """A :class:`~mimic.planner.PlannerStream` with a bounded plan-ahead buffer.

    Parameters
    ----------
    model : MotionModel
        A fitted model.
    seed : int
        Seed of this stream's planner (its own RNG).
    horizon_s : float
        Keep at least this much motion planned ahead of the head (seconds).
    command : int
        Initial command (label id, -1 none).
    lookahead : int or None
        Trellis lookahead (default: the model's).
    """

    def __init__(self, model, seed: int = 0, horizon_s: float = 0.5, command: int = -1,
                 lookahead: int | None = None):
        if not (horizon_s > 0 and math.isfinite(horizon_s)):
            raise MimicError(f"horizon must be positive, got {horizon_s}")
        self.model = model
        self.fps = float(model.fps_)
        self.planner = model.planner(lookahead=lookahead)
        self.labels = self.planner.frame_labels
        self._contacts = model.contact_table() if hasattr(model, "contact_table") else None
        self.horizon = max(1, int(round(horizon_s * self.fps)))
        self._ps = self.planner.stream(seed=seed, command=int(command))
        pos, prev, blend, cl = self._ps.first()
        self._segments: deque[_Segment] = deque([_Segment(0, pos, prev, blend, cl, self._ps.cut, int(command),
                                                          int(self._ps.frame), None)])
        self.head = 0
        self.requests: list[Request] = []
        self._pending: list[Request] = []
        self.n_replans = 0
        self.n_dropped_frames = 0            # planned frames thrown away by re-planning
        self.n_interrupts = 0                # shown subsequences left early at a waypoint
        self.trace: list | None = None       # set to a list to log every segment as it starts to show
        self._fill()

    # -- state
    @property
    def command(self) -> int:
        """The label id requested now (-1: none)."""
        return self._ps.command

    @property
    def planned_until(self) -> int:
        """Output index one past the last planned frame."""
        return self._segments[-1].stop

    @property
    def buffered(self) -> int:
        """Planned frames not shown yet."""
        return self.planned_until - self.head

    def committed_until(self) -> int:
        """One past the last frame that can no longer change (end of the segment being shown)."""
        stop = self.head
        for s in self._segments:
            if s.start < self.head:
                stop = s.stop
            else:
                break
        return stop

    def _plan_one(self) -> None:
        pos, prev, blend, cl = self._ps.next_segment()
        ps = self._ps
        self._segments.append(_Segment(self.planned_until, pos, prev, blend, cl, ps.cut, ps.command, int(ps.frame),
                                       ps.last))

    def _fill(self) -> None:
        while self.buffered < self.horizon:
            self._plan_one()

    def plan_ahead(self, n: int) -> None:
        """Keep at least ``n`` frames planned (more than the horizon: a view rendering far ahead)."""
        while self.buffered < n:
            self._plan_one()

    # -- control
    def request(self, label: int, now: float | None = None) -> Request:
        """Request ``label`` (-1 clears the request) and re-plan from the next transition.

        Returns the :class:`Request` record (also appended to ``requests``).
        """
        label = int(label)
        if not (-1 <= label < self.planner.n_symbols):
            raise MimicError(f"label id {label} is out of range")
        now = time.monotonic() if now is None else float(now)
        t0 = time.perf_counter()
        first_new = self.head            # unchanged command: everything from here on is planned under it
        if label != self._ps.command:
            keep = [s for s in self._segments if s.start < self.head]
            dropped = sum(len(s.pos) for s in self._segments if s.start >= self.head)
            if not keep:               # nothing shown yet: keep the start frame
                keep = [self._segments[0]]
                dropped -= len(keep[0].pos)
            self._segments = deque(keep)
            self.n_dropped_frames += dropped
            last = keep[-1]
            ps = self._ps
            ps.resume(int(last.end_cut), int(last.end_frame), last.last)
            ps.command = label
            shown = self.head - last.start
            if last.last is not None and 0 < shown < len(last.pos):
                # the subsequence on screen may be left early at a waypoint that reaches the label sooner
                seg = (last.pos, last.prev, last.blend, last.cluster)
                cut = ps.interrupt(shown, seg)
                if len(cut[0]) < len(last.pos):
                    self.n_dropped_frames += len(last.pos) - len(cut[0])
                    last.pos, last.prev, last.blend, last.cluster = cut
                    last.end_cut, last.end_frame = int(ps.cut), int(ps.frame)
                    self.n_interrupts += 1
            self.n_replans += 1
            first_new = max(self.head, last.stop)      # the next transition: where the shown subsequence ends
            self._fill()
        req = Request(label, now, self.head, first_new, replan_s=time.perf_counter() - t0)
        # a newer request supersedes older pending ones
        self._pending = [req]
        self.requests.append(req)
        if len(self.requests) > 256:
            del self.requests[:-256]
        return req

    # -- playback
    def take(self, n: int = 1, now: float | None = None) -> Timeline:
        """Show the next ``n`` frames: returns them as a timeline chunk and advances the head."""
        n = int(n)
        if n < 1:
            raise ValueError("take() needs n >= 1")
        now = time.monotonic() if now is None else float(now)
        while self.buffered < n:
            self._plan_one()
        a, b = self.head, self.head + n
        tl = self._chunk(a, b)
        if self.trace is not None:
            self.trace.extend(s for s in self._segments if a <= s.start < b)
        label = tl.label
        self.head = b
        for req in self._pending:
            idx = np.arange(a, b)
            if req.t_response is None and req.frame_response < b:
                req.t_response = now
            if req.t_reached is None and req.label >= 0:
                hit = np.flatnonzero(label == req.label)
                if hit.size:
                    req.frame_reached = int(idx[hit[0]])
                    req.t_reached = now
        self._pending = [r for r in self._pending if r.t_response is None or (r.t_reached is None and r.label >= 0)]
        # drop shown segments, but keep the last one that started: a re-plan continues from its end
        while len(self._segments) > 1 and self._segments[1].start < self.head:
            self._segments.popleft()
        self._fill()
        return tl

    def peek(self, n: int) -> Timeline:
        """The next ``n`` planned frames (``n <= buffered``) without advancing; no side effects."""
        if not (1 <= n <= self.buffered):
            raise ValueError(f"can peek 1..{self.buffered} frames, not {n}")
        return self._chunk(self.head, self.head + n)

    def _chunk(self, a: int, b: int) -> Timeline:
        parts = {k: [] for k in ("pos", "prev", "blend", "cluster")}
        for s in self._segments:
            lo, hi = max(a, s.start), min(b, s.stop)
            if lo < hi:
                for k in parts:
                    parts[k].append(getattr(s, k)[lo - s.start:hi - s.start])
        # one segment (the usual clock tick): its slices as they are, no copies
        join = (lambda v: v[0]) if len(parts["pos"]) == 1 else np.concatenate   # noqa: E731
        pos = join(parts["pos"])
        m = self.model
        return Timeline(fps=self.fps, pos=pos, prev_pos=join(parts["prev"]),
                        blend=join(parts["blend"]).astype(np.float32, copy=False),
                        cluster=join(parts["cluster"]).astype(np.int32, copy=False),
                        label=self.labels[np.rint(pos).astype(np.int64)].astype(np.int32),
                        command=np.full(b - a, self._ps.command, dtype=np.int32), label_names=m.label_names_,
                        clip_names=m.clip_names_, clip_starts=m.clip_starts_,
                        clip_stops=m.clip_stops_).with_contacts(self._contacts, m.contact_names_)

    def peek_segments(self) -> list[tuple[int, int, int]]:
        """``(start, stop, command)`` of every planned segment still held (for tests and the HUD)."""
        return [(s.start, s.stop, s.command) for s in self._segments]


# --------------------------------------------------------------------------- session

@dataclass
class TickResult:
    """What one clock tick produced: the newest due frame and how many were skipped."""

    index: int
    time_s: float
    label: int
    cluster: int
    command: int
    blend: float
    skipped: int
    raw: object


class ViewStream:
    """One viewer session's stream: a real-time clock driving a :class:`SynthesisStream` and a view.

    Parameters
    ----------
    model : MotionModel
    view : view or None
        Renders the frames (a :mod:`mimic.viewer.views` view); None renders
        nothing (``raw`` is None; for tests and benchmarks of the planner alone).
    seed, horizon_s, lookahead
        See :class:`SynthesisStream`.
    rate : float or None
        Frames per second of the clock (default: the model's fps).
    max_catchup_s : float
        When the clock is this far ahead of the stream (a stalled loop), the
        clock is moved instead of synthesizing the backlog.
    render_batch : int or None
        Frames rendered in one call: the due ones plus planned frames ahead
        (default: the view's ``render_batch``).
    record_limit_s : float
        Longest recording kept (older frames are dropped).
    """

    def __init__(self, model, view, seed: int = 0, horizon_s: float = 0.5, lookahead: int | None = None,
                 rate: float | None = None, max_catchup_s: float = 1.0, render_batch: int | None = None,
                 record_limit_s: float = 600.0):
        self.model = model
        self.stream = SynthesisStream(model, seed=seed, horizon_s=horizon_s, lookahead=lookahead)
        self.view = view or None
        self.rate = float(rate or model.fps_)
        if not (self.rate > 0 and math.isfinite(self.rate)):
            raise MimicError(f"frame rate must be positive, got {rate}")
        self.max_catchup = max(1, int(round(max_catchup_s * self.rate)))
        if render_batch is None:              # the view's own batch (nothing is rendered without a view)
            render_batch = self.view.render_batch if self.view is not None else 1
        self.render_batch = max(1, int(render_batch))
        self._raw: deque = deque()            # (frame, view state) rendered ahead: [head, head + len)
        self._state = None                      # view state after the last frame handed out
        self._t0: float | None = None
        self.shown = 0                          # frames handed out (not skipped)
        self.skipped = 0
        self.rebased = 0
        self._recording: list[Timeline] | None = None
        self._record_frames = 0
        self.record_limit = int(record_limit_s * model.fps_)
        self._fps_times: deque = deque(maxlen=64)

    # -- clock
    def start(self, now: float) -> None:
        """Start the stream's clock at ``now`` (seconds)."""
        self._t0 = float(now)

    def due(self, now: float) -> int:
        """Frames the clock says should have been shown by ``now`` (≥ 1 once started)."""
        if self._t0 is None:
            self.start(now)
        return int(math.floor((now - self._t0) * self.rate + 1e-9)) + 1

    def next_due_time(self) -> float:
        """Clock time at which the next frame is due."""
        return (self._t0 or 0.0) + self.stream.head / self.rate

    def tick(self, now: float) -> TickResult | None:
        """Advance to every frame due at ``now``; return the newest one (None if none is due)."""
        n = self.due(now) - self.stream.head
        if n <= 0:
            return None
        if n > self.max_catchup:            # far behind: move the clock rather than render the backlog
            self._t0 += (n - 1) / self.rate
            self.rebased += 1
            n = 1
        chunk = self._advance(n, now)
        self.skipped += n - 1
        self.shown += 1
        self._fps_times.append(now)
        i = len(chunk) - 1
        raw = self._raw_for(chunk) if self.view is not None else None
        idx = self.stream.head - 1
        return TickResult(idx, idx / self.model.fps_, int(chunk.label[i]), int(chunk.cluster[i]),
                          int(chunk.command[i]), float(chunk.blend[i]), n - 1, raw)

    def _advance(self, n: int, now: float) -> Timeline:
        chunk = self.stream.take(n, now=now)
        if self._recording is not None:
            self._recording.append(chunk)
            self._record_frames += len(chunk)
            while self._record_frames > self.record_limit and len(self._recording) > 1:
                self._record_frames -= len(self._recording.pop(0))
        return chunk

    def _raw_for(self, chunk: Timeline):
        """Rendered payload of the chunk's last frame; every frame of it passes through the view."""
        n = len(chunk)
        have = min(len(self._raw), n)
        for _ in range(have):                 # rendered ahead earlier
            last, self._state = self._raw.popleft()
        rest = n - have
        if rest:
            # render the rest of the chunk plus planned frames ahead (a re-plan rolls those back)
            start = self.stream.head - rest
            self.stream.plan_ahead(self.render_batch)
            ahead = max(0, min(self.stream.planned_until, start + max(self.render_batch, rest)) - self.stream.head)
            tl = chunk if have == 0 else chunk.slice(have, n)
            if ahead:
                tl = Timeline.concat([tl, self.stream.peek(ahead)])
            frames, states = self.view.render_with_states(tl)
            last, self._state = frames[rest - 1], states[rest - 1]
            self._raw.extend(zip(frames[rest:], states[rest:]))
        return last

    def request(self, label: int, now: float) -> Request:
        """Re-plan for ``label``.

        Frames rendered ahead may reach past the subsequence on screen, into
        planned segments the re-plan drops (or past a waypoint exit that leaves
        the shown one early): those are dropped and the view is rolled back to
        the last frame kept.
        """
        replans = self.stream.n_replans
        req = self.stream.request(label, now=now)
        keep = max(0, self.stream.committed_until() - self.stream.head)
        # only a re-plan changes planned segments (repeating the current command does not)
        if self.stream.n_replans != replans and len(self._raw) > keep and self.view is not None:
            while len(self._raw) > keep:
                self._raw.pop()
            self.view.restore(self._raw[-1][1] if self._raw else self._state)
        return req

    # -- measurements
    def measured_fps(self) -> float:
        """Frames handed out per second over the last ticks."""
        t = self._fps_times
        if len(t) < 2 or t[-1] <= t[0]:
            return 0.0
        return (len(t) - 1) / (t[-1] - t[0])

    # -- recording
    @property
    def recording(self) -> bool:
        """Whether frames are being recorded."""
        return self._recording is not None

    def start_recording(self) -> None:
        """Start recording the frames shown from now on (:meth:`stop_recording` returns them)."""
        self._recording = []
        self._record_frames = 0

    def stop_recording(self) -> Timeline | None:
        """Stop and return the recorded frames (None if nothing was recorded)."""
        parts, self._recording = self._recording, None
        if not parts:
            return None
        return Timeline.concat(parts)
