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

import dataclasses
from pathlib import Path

import numpy as np

from ...errors import MimicError, warn
from ...frames import FrameSet
from ...ops.skeleton import Skeleton, forward_kinematics, up_matrix
from ...schema import UNIT_NORM, ArraySpec, MetaSpec, Rule, Schema, number, one_of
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


def _skeleton_problem(v, ctx) -> str | None:
    try:
        Skeleton.from_meta(v)
    except MimicError as exc:
        return f"is not a usable skeleton ({str(exc).split(': ', 1)[-1]})"
    return None


def _break_skeleton(v, ctx) -> dict:
    return {**v, "parents": [0] + list(v["parents"][1:])}


SKELETON = Rule("a usable hierarchy", _skeleton_problem, _break_skeleton)

#: The up axes a rig may have (``Rig.up``): the file axis that points up, with its sign.
UP_AXES = ("x", "y", "z", "-x", "-y", "-z")


def _rig_problem(v, ctx) -> str | None:
    """Why a stored rig reading cannot be used on the model's skeleton (None: it can)."""
    try:
        sk = Skeleton.from_meta(ctx.meta["skeleton"])
    except (KeyError, MimicError):
        return None                                   # the skeleton's own check reports it
    try:
        rig = Rig.from_meta(sk, v)
    except MimicError as exc:
        return f"is not a usable rig ({str(exc).split('(', 1)[-1].rstrip(')')})"
    J = sk.n_joints
    joints = [rig.travel, *rig.absolute, *rig.ignored] + [j for lg in rig.legs for j in (lg.hip, lg.knee, lg.ankle, lg.toe)]
    if any(not (0 <= j < J) and not (j == -1) for j in joints) or not (0 <= rig.travel < J):
        return f"names a joint outside the skeleton's {J}"
    if rig.up not in UP_AXES:
        return f"has up axis {rig.up[:8]!r}, not one of {', '.join(UP_AXES)}"
    if len(rig.forward) != 3 or len(rig.local_up) != 3:
        return "has a forward or local up axis that is not a unit 3-vector"
    vecs = np.array([rig.forward, rig.local_up], dtype=np.float64)
    if not np.all(np.isfinite(vecs)) or np.any(np.abs(np.linalg.norm(vecs, axis=1) - 1) > 1e-6):
        return "has a forward or local up axis that is not a unit 3-vector"
    if not (np.isfinite(rig.body_height) and rig.body_height > 0):
        return "has a body height that is not a positive number"
    return None


def _break_rig(v, ctx) -> dict:
    return {**v, "travel": 10 ** 6}


RIG = Rule("a rig reading of the skeleton", _rig_problem, _break_rig)


def _floor_problem(v, ctx) -> str | None:
    if not all(x is None or (isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)
                             and abs(x) < 1e9) for x in v):
        return "must hold finite heights (or null)"
    feet = (ctx.meta.get("rig") or {}).get("feet", [])
    if v and len(v) != len(feet):
        return f"must hold one height per contact joint ({len(feet)}), not {len(v)}"
    return None


_FLOOR = Rule("heights per contact joint", _floor_problem, lambda v, ctx: ["high"])
_length = number(float)

#: The BVH adapter's source payload (see :mod:`.features`) and ``source_meta``, checked when a model loads.
SOURCE_SCHEMA = Schema(
    arrays=(
        ArraySpec("channels", "", "f", ("n_frames", "n_channels")),
        ArraySpec("quats", "", "f", ("n_frames", "n_joints", 4), rule=UNIT_NORM),
        ArraySpec("heading", "", "f", ("n_frames",)),
        ArraySpec("root_pos", "", "f", ("n_frames", 3)),
        ArraySpec("root_step", "", "f", ("n_frames", 3)),
    ),
    meta=(
        MetaSpec("skeleton", type=dict, rule=SKELETON),
        MetaSpec("frame_time", number=number(float, 0.001, 1.0)),
        MetaSpec("file_frame_time", number=number(float, 0.001, 1.0)),
        MetaSpec("up", type=str, rule=one_of(*UP_AXES)),
        MetaSpec("file", type=str),
        MetaSpec("features", type=dict, fields=tuple(
            [MetaSpec(k, type=list) for k in ("positions", "root_velocity", "yaw_rate")]
            + [MetaSpec("joints", type=list, optional=True)]
            + [MetaSpec(k, number=number(float, 0)) for k in ("tau_s", "velocity_scale", "yaw_rate_scale",
                                                               "rest_radius")])),
        # a model fitted before rigs were read from the data has neither (the root travels, Y or Z up)
        MetaSpec("rig", type=dict, rule=RIG, optional=True),
        MetaSpec("contacts", type=dict, optional=True, fields=(
            MetaSpec("per_file", type=list),
            MetaSpec("floor", type=list, rule=_FLOOR, optional=True))),
    ),
    sizes={"n_channels": ("meta", "skeleton", lambda v: Skeleton.from_meta(v).n_channels),
           "n_joints": ("meta", "skeleton", lambda v: len(v["names"]))},
    prefix="source/", meta_name="source_meta",
)


class BVHAdapter(FormatAdapter):
    """Biovision hierarchy files (``.bvh``)."""

    name = "bvh"
    suffixes = (".bvh",)
    output_suffixes = (".bvh", ".glb", ".gltf")      # glTF 2.0: mimic.formats.gltf
    source_schema = SOURCE_SCHEMA

    def read_defaults(self, auto_labels: str) -> dict:
        """Reading options implied by an ``--auto-labels`` spec: turn classes (``heading:N``) learn every clip
        mirrored too, so that every turn exists both ways (a capture that circles one way has few turns the
        other way, and "left" could be reached but not held).  That is ``mirror="auto"``: a rig that cannot
        be mirrored (no left/right joint pairs) is read as it is, with a warning; ``mirror=False`` turns it
        off."""
        from ...inputs.steering import parse_steering_spec

        turns = any(kind == "heading" for kind, _ in parse_steering_spec(auto_labels))
        return {"mirror": "auto" if turns else False}

    def read(self, path: Path, fps: float | None = None, up: str = "auto", feet=None, mirror: bool | str | None = False,
             **options) -> FrameSet:
        """Read one BVH file into a single-clip FrameSet.

        ``up`` is the file's up axis (``"auto"``: found from the data, see
        :mod:`.rig`); ``feet`` names the ankle joints (default: found by name
        and shape).  With ``fps`` different from the file's rate
        (1/Frame Time, compared with a 1e-3 relative tolerance) the motion is
        resampled by picking frames: an integer ratio file_rate/fps >= 2
        takes every k-th frame; otherwise each frame of the new timeline
        ``k/fps`` (up to the file's duration) takes the nearest source frame.
        No interpolation.

        With ``mirror`` the frame set has a second clip, ``<stem>~mirrored``: the
        left-right mirror image of the motion on the same skeleton
        (:func:`mimic.ops.mirror.mirror_channels`), labelled like the first.
        ``mirror="auto"`` does the same where the skeleton can be mirrored and
        warns and reads the file as it is where it cannot.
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
        cnames = [skel.names[j] for j in rig.contact_joints]
        fs = FrameSet.single_clip(feats, out_fps, path.stem, self.name, arrays, meta, speed=speed,
                                  contacts=contacts, contact_names=cnames)
        if not mirror:
            return fs
        from ...frames import concat_clips
        from ...ops.mirror import mirror_channels

        try:
            mch = mirror_channels(skel, ch, rig.up)
        except MimicError as exc:
            if mirror != "auto":
                raise
            warn(f"{path.name}: read without its mirror image ({exc}); --no-mirror silences this")
            return fs
        mf, ma, ms, _, mcontacts, _ = analyse(skel, mch, out_fps, rig)
        mirrored = FrameSet.single_clip(mf, out_fps, f"{path.stem}~mirrored", self.name, ma, meta, speed=ms,
                                        labels=np.zeros(len(mf), dtype=np.int32), label_names=[path.stem],
                                        contacts=mcontacts, contact_names=cnames)
        return concat_clips([fs, mirrored])

    def combine(self, parts: list[FrameSet]) -> list[FrameSet]:
        """One skeleton layout (refused otherwise), one rest skeleton (converted, warned) and one rig reading
        for every file (:mod:`.merge`)."""
        return combine(parts)

    def describe(self, source_meta: dict) -> dict:
        """The rig as ``mimic info`` shows it: travel joint, static joints above it, up axis, feet, body height."""
        rig = source_meta.get("rig")
        if not rig:
            return {}
        sk = Skeleton.from_meta(source_meta["skeleton"])
        return {"travel_joint": rig["travel_joint"],
                "static_joints_above": [sk.names[j] for j in Rig.from_meta(sk, rig).ancestors],
                "up_axis": rig["up"], "feet": list(rig["feet"]), "body_height": round(rig["body_height"], 6)}

    def label_frames(self, fs: FrameSet, spec: str) -> FrameSet:
        """Label every frame by turn rate and/or root speed (``heading:N``, ``speed:N``; :mod:`mimic.inputs.steering`).

        The thresholds come from all clips together; they and the class names are kept in
        ``source_meta["steering"]``.
        """
        from ...inputs.steering import steering_labels

        labels, names, info = steering_labels(fs.source["heading"], fs.speed, fs.fps, fs.clip_starts,
                                              fs.clip_stops, spec)
        return dataclasses.replace(fs, labels=labels, label_names=names,
                                   source_meta={**fs.source_meta, "steering": info})

    def incompatibility(self, first: dict, other: dict) -> str | None:
        why = layout_difference(Skeleton.from_meta(first["skeleton"]), Skeleton.from_meta(other["skeleton"]))
        if why:
            return f"{first['file']} and {other['file']} have different skeletons ({why}); all inputs must share one"
        return None

    def render(self, source: Source, timeline: Timeline, out: Path, progress=None, **options) -> None:
        ch = render_channels(source, timeline, transition=options.get("transition"), progress=progress)
        skel = Skeleton.from_meta(source.meta["skeleton"])
        if Path(out).suffix.lower() in (".glb", ".gltf"):
            from ..gltf import write_gltf

            names = timeline.label_names
            track = lambda ids: [names[i] if 0 <= i < len(names) else None for i in ids.tolist()]  # noqa: E731
            write_gltf(out, skel, ch, timeline.fps, source.meta.get("up", "y"),
                       extras={"labels": track(timeline.label), "commands": track(timeline.command)},
                       progress=progress)
            return
        write_bvh(out, skel, ch, frame_time_for(timeline.fps), progress=progress)

