"""BVH motion capture: the ``bvh`` adapter.

:mod:`.io` parses and writes the text, :mod:`.features` turns channels into
analysis features and the source payload, :mod:`.render` turns a timeline
back into channels.  The skeleton and its kinematics are
:mod:`mimic.ops.skeleton`.

``source_meta``: ``skeleton`` (:meth:`Skeleton.to_meta`), ``frame_time``
(1/fps), ``file_frame_time``, ``up`` (the file's up axis: ``"y"``, ``"z"``, ``"-x"`` …),
``rig`` (:meth:`Rig.to_meta`: travel joint, forward axis, position channels,
feet), ``file`` and ``features``.
"""
from __future__ import annotations

from pathlib import Path

from ...frames import FrameSet
from ...ops.skeleton import Skeleton, forward_kinematics, up_matrix
from ...timeline import Timeline
from ..base import FormatAdapter, Source, resample_indices
from .features import analyse, floor_of
from .io import bvh_text, format_fixed6, frame_time_for, hierarchy_text, parse_bvh, read_bvh, write_bvh
from .render import BVHRenderer, RenderState, render_channels
from .merge import combine, layout_difference
from .rig import Rig

__all__ = [
    "BVHAdapter", "Skeleton", "Rig", "BVHRenderer", "RenderState", "forward_kinematics", "read_bvh", "write_bvh",
    "parse_bvh", "render_channels",
    "frame_time_for", "format_fixed6", "hierarchy_text", "bvh_text",
]


class BVHAdapter(FormatAdapter):
    """Biovision hierarchy files (``.bvh``)."""

    name = "bvh"
    suffixes = (".bvh",)
    output_suffixes = (".bvh",)

    def read(self, path: Path, fps: float | None = None, up: str = "auto", feet=None, **options) -> FrameSet:
        """Read one BVH file into a single-clip FrameSet.

        ``up`` is the file's up axis (``"auto"``: found from the data, see
        :mod:`.rig`); ``feet`` names the ankle joints (default: found by name
        and shape).  With ``fps`` different from the file's rate
        (1/Frame Time, compared with a 1e-3 relative tolerance) the motion is
        resampled by picking frames: an integer ratio file_rate/fps >= 2
        takes every k-th frame; otherwise each frame of the new timeline
        ``k/fps`` (up to the file's duration) takes the nearest source frame.
        No interpolation.
        """
        path = Path(path)
        skel, ch, ft = read_bvh(path)
        if str(up).lower() != "auto":
            up_matrix(up)
        file_fps = 1.0 / ft
        if abs(file_fps - round(file_fps)) < 5e-4 * file_fps:
            file_fps = float(round(file_fps))   # Frame Time 0.033333 is 30 fps, written with 6 decimals
        idx, out_fps = resample_indices(ch.shape[0], file_fps, fps)
        if idx is not None:
            ch = ch[idx]
        rig = Rig.detect(skel, ch, up=up, feet=feet)
        feats, arrays, speed, layout, contacts, thresholds = analyse(skel, ch, out_fps, rig)
        meta = {"skeleton": skel.to_meta(), "frame_time": 1.0 / out_fps, "file_frame_time": ft,
                "up": rig.up, "rig": rig.to_meta(), "file": path.name, "features": layout,
                "contacts": {"per_file": [{"file": path.name, **thresholds}]}}
        floor_of(meta)
        return FrameSet.single_clip(feats, out_fps, path.stem, self.name, arrays, meta, speed=speed,
                                    contacts=contacts, contact_names=[skel.names[j] for j in rig.contact_joints])

    def combine(self, parts: list[FrameSet]) -> list[FrameSet]:
        """One skeleton layout (refused otherwise), one rest skeleton (converted, warned) and one rig reading
        for every file (:mod:`.merge`)."""
        return combine(parts)

    def describe(self, source_meta: dict) -> dict:
        rig = source_meta.get("rig")
        if not rig:
            return {}
        sk = Skeleton.from_meta(source_meta["skeleton"])
        return {"travel_joint": rig["travel_joint"],
                "static_joints_above": [sk.names[j] for j in Rig.from_meta(sk, rig).ancestors],
                "up_axis": rig["up"], "feet": list(rig["feet"]), "body_height": round(rig["body_height"], 6)}

    def incompatibility(self, first: dict, other: dict) -> str | None:
        why = layout_difference(Skeleton.from_meta(first["skeleton"]), Skeleton.from_meta(other["skeleton"]))
        if why:
            return f"{first['file']} and {other['file']} have different skeletons ({why}); all inputs must share one"
        return None

    def render(self, source: Source, timeline: Timeline, out: Path, **options) -> None:
        ch = render_channels(source, timeline, transition=options.get("transition"))
        skel = Skeleton.from_meta(source.meta["skeleton"])
        write_bvh(out, skel, ch, frame_time_for(timeline.fps))

