"""Views: how the viewer turns timeline chunks of each format into frame payloads.

A view renders the frames of one session's stream in order (keeping any
rolling state, such as where the character stands) and encodes one frame
into the bytes of a ``frame`` message.  Formats the viewer shows: BVH
(joint positions), video (JPEG) and face landmarks (2-D points).
"""
from __future__ import annotations

import io

import numpy as np

from ..errors import MimicError
from ..formats.bvh import BVHRenderer, RenderState
from ..timeline import Timeline

__all__ = ["View", "MocapView", "VideoView", "FaceView", "view_for"]


class View:
    """Turns consecutive timeline chunks into per-frame view payloads.

    Subclasses set ``kind`` and implement :meth:`render` (every frame of a
    chunk, keeping any rolling state) and :meth:`encode` (one raw frame to
    the bytes of a ``frame`` message).  ``render`` is called with the
    chunks of one stream in order; ``setup`` is the static description sent
    in the ``hello`` message.
    """

    kind = ""
    #: Frames rendered in one call (the due ones plus planned frames ahead): a view whose render has a
    #: high cost per call renders far ahead (rolled back when a command changes the plan); a view of
    #: large frames keeps few of them
    render_batch = 16

    def setup(self) -> dict:
        """The static description of the view sent in ``hello.setup``."""
        return {}

    def render(self, chunk: Timeline) -> list:
        """The raw frames of a timeline chunk, in order (keeping any rolling state)."""
        raise NotImplementedError

    def render_with_states(self, chunk: Timeline) -> tuple[list, list]:
        """``render`` plus the rolling state after each frame (for :meth:`restore`)."""
        return self.render(chunk), [None] * len(chunk)

    def restore(self, state) -> None:
        """Go back to a state from :meth:`render_with_states` (None: the state before any frame)."""

    def encode(self, raw) -> bytes:
        """One raw frame as the payload bytes of a ``frame`` message."""
        raise NotImplementedError


class MocapView(View):
    """BVH models: world positions of joints and end sites, float32 ``(P, 3)``, Y up.

    Its render has a fixed cost of a few milliseconds per call (inertialization, foot locks), so it
    renders 128 frames at a time (``render_batch``): what lets one server process feed 100 sessions.

    Each chunk is rendered by the BVH adapter's :class:`~mimic.formats.bvh.BVHRenderer`, continuing
    from the :class:`~mimic.formats.bvh.RenderState` the previous chunk ended in (where the character
    stands, an inertialized transition still decaying), so the chunks join into exactly the motion one
    render of the whole stream would give (tested).  Positions are the rig's reading of the channels
    (:meth:`~mimic.formats.bvh.Rig.positions`), turned so that its up axis is +Y.
    """

    kind = "mocap"
    render_batch = 128

    def __init__(self, source):
        self.source = source
        self.renderer = BVHRenderer(source)
        self.rig = self.renderer.rig
        self.skeleton = self.rig.skeleton
        self.parents = list(self.skeleton.parents) + list(self.skeleton.end_parents)
        self.names = list(self.skeleton.names) + [f"{self.skeleton.names[p]}_end" for p in self.skeleton.end_parents]
        P0 = self.rig.positions(np.asarray(source.arrays["channels"][:1], dtype=np.float64), include_end_sites=True)[0]
        self.height = float(P0[:, 1].max() - P0[:, 1].min()) or 1.0
        self._state: RenderState | None = None

    def setup(self) -> dict:
        return {"parents": self.parents, "names": self.names, "height": self.height, "up": "y",
                "dtype": "float32", "shape": [len(self.parents), 3]}

    def render(self, chunk: Timeline) -> list[np.ndarray]:
        return self.render_with_states(chunk)[0]

    def render_with_states(self, chunk: Timeline) -> tuple[list, list]:
        ch, states = self.renderer.render(chunk, self._state, with_states=True)
        P = self.rig.positions(ch, include_end_sites=True)
        self.restore(states[-1])
        return list(P.astype(np.float32)), states

    def restore(self, state) -> None:
        self._state = state

    def encode(self, raw: np.ndarray) -> bytes:
        return np.ascontiguousarray(raw, dtype="<f4").tobytes()


class VideoView(View):
    """Video models: RGB frames, sent as JPEG (Pillow)."""

    kind = "video"

    def __init__(self, source, render_frames, quality: int = 80):
        self.source = source
        self._render = render_frames
        self.quality = int(quality)
        h, w = self._probe()
        self.height, self.width = h, w

    def _probe(self) -> tuple[int, int]:
        fr = self._render(self.source, _one_frame_timeline(self.source))
        return int(fr.shape[1]), int(fr.shape[2])

    def setup(self) -> dict:
        return {"width": self.width, "height": self.height, "encoding": "jpeg"}

    def render(self, chunk: Timeline) -> list[np.ndarray]:
        return list(np.asarray(self._render(self.source, chunk)))

    def encode(self, raw: np.ndarray) -> bytes:
        from PIL import Image

        img = np.asarray(raw)
        if img.dtype != np.uint8:
            img = np.clip(img, 0, 255).astype(np.uint8)
        if img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        buf = io.BytesIO()
        Image.fromarray(img[..., :3]).save(buf, format="JPEG", quality=self.quality)
        return buf.getvalue()


class FaceView(View):
    """Landmark models: 2D points, float32 ``(P, 2)`` in image pixels."""

    kind = "face"

    def __init__(self, source, render_points, edges=None, size=None):
        self.source = source
        self._render = render_points
        self.edges = [] if edges is None else [[int(a), int(b)] for a, b in edges]
        pts = np.asarray(self._render(self.source, _one_frame_timeline(self.source)))[0]
        self.n_points = int(pts.shape[0])
        self.size = size

    def setup(self) -> dict:
        return {"n_points": self.n_points, "edges": self.edges, "size": self.size, "dtype": "float32",
                "shape": [self.n_points, 2]}

    def render(self, chunk: Timeline) -> list[np.ndarray]:
        pts = np.asarray(self._render(self.source, chunk), dtype=np.float32)
        return list(pts[..., :2])

    def encode(self, raw: np.ndarray) -> bytes:
        return np.ascontiguousarray(raw, dtype="<f4").tobytes()


def _one_frame_timeline(source) -> Timeline:
    st = np.asarray(source.clip_starts, dtype=np.int64)
    return Timeline(fps=float(source.fps), pos=np.array([float(st[0])]), prev_pos=np.array([np.nan]),
                    blend=np.zeros(1, np.float32), cluster=np.zeros(1, np.int32), label=np.zeros(1, np.int32),
                    command=np.full(1, -1, np.int32), label_names=[], clip_names=list(source.clip_names),
                    clip_starts=st, clip_stops=np.asarray(source.clip_stops, dtype=np.int64))


def view_for(model) -> View:
    """The view of a model's format (raises MimicError for a format the viewer cannot show)."""
    src = model.source()
    fmt = model.format_
    if fmt == "bvh":
        return MocapView(src)
    if fmt == "video":
        from ..formats import video

        def render_frames(source, tl):
            return np.stack(list(video.compose_frames(source.arrays["frames"], tl)))

        return VideoView(src, render_frames)
    if fmt == "landmarks":
        from ..formats import landmarks

        size = np.asarray(src.arrays["frame_size"]).reshape(-1, 2).max(axis=0)
        return FaceView(src, landmarks.landmarks_from_timeline, edges=src.meta.get("edges", []),
                        size=[int(size[0]), int(size[1])])
    raise MimicError(f"the viewer cannot show {fmt!r} models (it shows bvh, video and landmarks models)")
