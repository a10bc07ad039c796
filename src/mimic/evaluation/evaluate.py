"""``mimic evaluate``: read a model's synthesized output (and its timeline) and measure it.

Dispatches on the model's format: BVH output is compared with the source
by its joint positions, video by its frame-to-frame change; every format
gets the timeline's novelty and responsiveness figures
(:mod:`mimic.evaluation.metrics`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import MimicError
from ..timeline import Timeline
from .metrics import clipwise, distribution, evaluate_mocap, evaluate_timeline, frame_change, transition_mask, transition_spans

__all__ = ["evaluate", "evaluate_bvh_channels", "mocap_rig"]


def mocap_rig(model):
    """The BVH rig of a model: which joint travels, what its channels mean, its feet (:mod:`mimic.formats.bvh`)."""
    from ..formats.bvh.rig import Rig

    rig = Rig.of_source(model.source_meta_)
    return rig.skeleton, rig


def evaluate_bvh_channels(model, channels: np.ndarray, tl: Timeline | None, jump_factor: float = 2.0) -> dict:
    """:func:`~mimic.evaluation.metrics.evaluate_mocap` of rendered channel values of a BVH model, with the
    rig's reading of the channels (the analysis frame, Y up), travel joint and contacts."""
    skel, rig = mocap_rig(model)
    P = rig.positions(channels)
    S = rig.positions(model.source_["channels"])
    if tl is not None and tl.contacts is None and model.contact_table() is not None:
        tl = tl.with_contacts(model.contact_table(), model.contact_names_)
    return evaluate_mocap(P, model.fps_, skel.names, S, model.clip_starts_, model.clip_stops_, tl,
                          travel=rig.travel, contact_joints=rig.contact_joints, source_contacts=model.contact_table(),
                          body_height=rig.body_height, jump_factor=jump_factor)


def evaluate(model, output_path: str | Path, timeline: Timeline | str | Path | None = None,
             jump_factor: float = 2.0) -> dict:
    """Evaluate a synthesized output of ``model``.

    Parameters
    ----------
    model : MotionModel
    output_path : str or Path
        The file written by ``mimic synth`` (its format must be the model's).
    timeline : Timeline, path of a timeline CSV, or None
        Needed for transition, novelty and responsiveness figures.

    Returns
    -------
    dict (JSON-able): ``format``, ``output``, ``frames``, ``seconds``, ``fps``,
    ``units``, ``quality`` (format-specific or None), and with a timeline
    ``novelty``, ``responsiveness`` and ``stalls``, and for a mocap model with turn-class labels
    (``--auto-labels heading:N``) ``steering`` (:mod:`mimic.evaluation.heading`).
    """
    output_path = Path(output_path)
    if not output_path.is_file():
        raise MimicError(f"{output_path}: no such output file")
    tl = timeline
    if tl is not None and not isinstance(tl, Timeline):
        tl = model.read_timeline(tl)
    rep: dict = {"format": model.format_, "output": str(output_path), "fps": model.fps_}
    if model.format_ == "bvh":
        from ..formats.bvh import read_bvh

        if output_path.suffix.lower() != ".bvh":
            raise MimicError(f"{output_path}: a motion-capture output is measured from its BVH; write the same "
                             f"motion as .bvh (mimic synth with the same seed and commands) and evaluate that")
        skel, rig = mocap_rig(model)
        oskel, ch, ft = read_bvh(output_path)
        if oskel.layout_key() != skel.layout_key():
            raise MimicError(f"{output_path}: its skeleton is not the model's")
        if abs(1.0 / ft - model.fps_) > 1e-3 * model.fps_:
            raise MimicError(f"{output_path}: frame rate {1 / ft:g} differs from the model's {model.fps_:g}")
        if tl is not None and len(tl) != ch.shape[0]:
            raise MimicError(f"the timeline has {len(tl)} frames but {output_path} has {ch.shape[0]}")
        if tl is not None and not _shows_its_source_frames(model, rig, ch, tl):
            raise MimicError(f"the timeline does not match {output_path}: outside its transitions the file does "
                             "not show the source frames the timeline names (a timeline of another run?)")
        rep["frames"] = int(ch.shape[0])
        rep["units"] = "file units (as in the BVH; no unit is declared, none assumed)"
        rep["quality"] = evaluate_bvh_channels(model, ch, tl, jump_factor)
        if tl is not None:
            from ..formats.bvh.features import heading_of
            from .heading import heading_response

            _, G = rig.positions(ch, return_rotations=True)
            steer = heading_response(heading_of(rig, G[:, rig.travel])[0], tl.command, tl.label,
                                     model.label_names_, model.fps_)
            if steer is not None:
                rep["steering"] = steer
    elif model.format_ == "video":
        rep.update(_evaluate_video(model, output_path, tl))
    else:
        rep["frames"] = len(tl) if tl is not None else None
        rep["units"] = None
        rep["quality"] = None
        rep["note"] = f"no motion-quality metrics for the {model.format_} format yet"
    if rep.get("frames") is not None:
        rep["seconds"] = rep["frames"] / model.fps_
    if tl is not None:
        rep.update(evaluate_timeline(tl, len(model.labels_)))
    else:
        rep["note_timeline"] = "pass the timeline CSV (--timeline) for transition, novelty and responsiveness figures"
    return _jsonable(rep)


#: A BVH output matches its timeline when at least this share of the frames checked shows the source frame
#: the timeline names (a timeline of another run of the same model matches almost none).
TIMELINE_MATCH = 0.5


def _shows_its_source_frames(model, rig, channels: np.ndarray, tl: Timeline) -> bool:
    """Whether a BVH output's frames away from transitions show the source frames its timeline names.

    There the renderer copies the source's rotations, except on the travel joint and its ancestors
    (the path is re-integrated) and on the legs (feet held by IK).  A frame is checked when it lies more
    than a blend from any blended frame (inertialization's offset has then decayed); it shows its source
    frame when the median, over the other joints' rotation channels, of the angle difference is under
    1e-3 degrees (the file's 6 decimals).  Too few frames to check (under 5): True.
    """
    skel = rig.skeleton
    C = channels.shape[1]
    skip = {rig.travel, *rig.ancestors, *(j for lg in rig.legs for j in (lg.hip, lg.knee, lg.ankle, lg.toe))}
    cols = np.array([c for j in range(skel.n_joints) if j not in skip for c in skel.rot_columns[j] if c < C],
                    dtype=np.int64)
    w = model.blend_frames_ + 1
    blended = (np.asarray(tl.blend) > 0).astype(np.float64)
    # frames with no blended frame within w on either side ("full" then the centred slice: one value per
    # frame whatever the output's length; "same" returns the longer of the two)
    check = np.convolve(blended, np.ones(2 * w + 1), "full")[w:w + len(blended)] == 0
    if cols.size == 0 or check.sum() < 5:
        return True
    src = np.asarray(model.source_["channels"])
    d = np.abs(channels[check][:, cols] - src[tl.frame_index()[check]][:, cols]) % 360.0
    d = np.minimum(d, 360.0 - d)
    return bool(np.mean(np.median(d, axis=1) < 1e-3) >= TIMELINE_MATCH)


def _evaluate_video(model, output_path: Path, tl: Timeline | None) -> dict:
    """Video: mean absolute frame-to-frame change at transitions vs the source's distribution.

    The output is decoded from the file (H.264 is lossy: its coding noise
    adds a little to every frame change); the source change is measured on
    the model's raw frames, cropped to the output's size (the encoder crops
    odd sizes by one pixel), within clips.
    """
    from ..formats.video import read_video_frames

    src = model.source_.get("frames")
    if src is None:
        raise MimicError("the model has no video frames to compare with")
    out, fps, _ = read_video_frames(output_path)
    if abs(fps - model.fps_) > 1e-3 * model.fps_:
        raise MimicError(f"{output_path}: frame rate {fps:g} differs from the model's {model.fps_:g}")
    H, W = out.shape[1:3]
    if H > src.shape[1] or W > src.shape[2]:
        raise MimicError(f"{output_path}: {W}x{H} frames are larger than the model's {src.shape[2]}x{src.shape[1]}")
    if tl is not None and len(tl) != len(out):
        raise MimicError(f"the timeline has {len(tl)} frames but {output_path} has {len(out)}")
    diff = frame_change(out)
    sdiff = clipwise(frame_change, src[:, :H, :W], model.clip_starts_, model.clip_stops_)
    q = {"frame_change": {"all": distribution(diff, sdiff)}}
    if tl is not None:
        m = transition_mask(transition_spans(tl.blend, tl.pos), len(out), 2)
        q["frame_change"]["transition"] = distribution(diff[m], sdiff)
    return {"frames": int(len(out)), "units": "8-bit pixel values (0-255), mean over pixels and channels",
            "quality": q}


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    return x
