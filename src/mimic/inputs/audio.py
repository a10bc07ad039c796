"""Audio-driven face models (paper §IX-C): landmark tracks paired with their speech, and new
speech turned into commands.

:func:`read_with_audio` reads landmark files with one sound file each and
labels every landmark frame with the audio class heard during it;
:func:`audio_commands` turns a driving sound file into the command stream
that steers a fitted face model.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MimicError, numeric_input, warn
from .codebook import AudioCodebook, align_to_video, audio_label_names
from .mfcc import MfccOptions, is_silent, mfcc_file

__all__ = ["read_with_audio", "audio_commands", "duration_tolerance"]


def duration_tolerance(fps: float) -> float:
    """Allowed difference between a landmark clip's and its audio's length: max(0.1 s, 2 frames)."""
    return max(0.1, 2.0 / fps)


def read_with_audio(landmark_paths, wav_paths, fps: float | None = None, points: str | None = None,
                    n_classes: int = 25, seed: int = 0, options: MfccOptions | None = None):
    """Read landmark files paired with their audio and label every frame with its audio class.

    The i-th landmark file is paired with the i-th sound file; each pair must
    have the same duration within :func:`duration_tolerance`.  A codebook of
    ``n_classes`` audio classes is fitted over the MFCC frames of all the
    sound files, and every landmark frame gets the majority class of its
    span (label names from :func:`audio_label_names`), so the core's eq. 9
    learns ``P(cluster | audio class)``.  The codebook (centres, scaler) is
    stored in the frame set's ``source`` arrays and the MFCC options in
    ``source_meta["audio"]``, so it travels in the model file.

    Returns
    -------
    FrameSet
        All clips, labels = audio classes.
    """
    from ..formats.registry import adapter_for_path
    from ..frames import concat_clips

    lm = [Path(p) for p in landmark_paths]
    wv = [Path(p) for p in wav_paths]
    if not lm:
        raise MimicError("no input files given")
    if len(lm) != len(wv):
        raise MimicError(f"--audio must be given once per landmark file: {len(lm)} landmark file(s), "
                         f"{len(wv)} audio file(s)")
    for p in lm + wv:
        if not p.is_file():
            raise MimicError(f"{p}: no such file")
    if len({p.name for p in lm}) != len(lm):
        raise MimicError("two inputs share a file name; rename one so clips stay unambiguous")
    ads = [adapter_for_path(p) for p in lm]
    if any(a.name != "landmarks" for a in ads):
        bad = next(p for p, a in zip(lm, ads) if a.name != "landmarks")
        raise MimicError(f"{bad}: --audio drives face models; the inputs must be landmark tracks (.npz/.npy/.csv)")
    ad = ads[0]
    opts = options or MfccOptions()
    parts = []
    for p in lm:
        with numeric_input(p.name):
            parts.append(ad.read(p, fps=fps, points=points))
    ad.check_compatible(parts)
    feats = []
    for p, w, fs in zip(lm, wv, parts):
        with numeric_input(w.name):
            F, dur = mfcc_file(w, opts)
        clip = fs.source_meta["clips"][0]
        lm_dur = clip["file_frames"] / fs.fps
        if abs(lm_dur - dur) > duration_tolerance(fs.fps):
            raise MimicError(f"{p.name} lasts {lm_dur:.3f} s but {w.name} lasts {dur:.3f} s: paired landmark "
                             f"and audio files must match within {duration_tolerance(fs.fps):.2f} s")
        feats.append(F)
    if all(is_silent(F) for F in feats):
        raise MimicError("the training audio is silent: no audio classes can be learnt from it")
    for w, F in zip(wv, feats):
        if is_silent(F):
            warn(f"{w.name} is silent (below -60 dBFS throughout)")
    cb = AudioCodebook(n_classes, seed).fit(np.concatenate(feats))
    names = audio_label_names(cb.n_classes)
    for F, fs in zip(feats, parts):
        fs.labels = align_to_video(cb.predict(F), fs.n_frames, fs.fps, fs.source_meta["clips"][0]["first_frame"], opts)
        fs.label_names = list(names)
    out = concat_clips(parts)
    out.source = dict(out.source)
    out.source.update(cb.to_arrays())
    out.source_meta = dict(out.source_meta)
    out.source_meta["audio"] = {"mfcc": opts.to_dict(), "n_classes": cb.n_classes, "seed": cb.seed,
                                "label_names": names, "training_files": [w.name for w in wv],
                                "training_frames": int(sum(len(F) for F in feats)),
                                "features": "c1..c12, log E (HTK MFCC_E order)"}
    return out


def audio_commands(model, wav_path) -> tuple[float, list[tuple[float, str]]]:
    """Commands that let a driving sound file steer a face model.

    Parameters
    ----------
    model : MotionModel
        Fitted by :func:`read_with_audio` (it carries an audio codebook).
    wav_path : path

    Returns
    -------
    seconds : float
        Duration of the audio.
    commands : list of (time_s, label)
        The audio class of each video frame, listed only where it changes.
    """
    meta = (model.source_meta_ or {}).get("audio")
    if meta is None:
        raise MimicError("this model was not fitted with --audio, so audio cannot drive it")
    cb = AudioCodebook.from_arrays(model.source_)
    opts = MfccOptions.from_dict(meta.get("mfcc", {}))
    with numeric_input(Path(wav_path).name):
        F, dur = mfcc_file(wav_path, opts)
    if is_silent(F):
        warn(f"{Path(wav_path).name} is silent (below -60 dBFS throughout): the listener hears only silence")
    n_video = max(1, int(round(dur * model.fps_)))
    per_frame = align_to_video(cb.predict(F), n_video, model.fps_, options=opts)
    names = meta.get("label_names") or audio_label_names(cb.n_classes)
    change = np.flatnonzero(np.concatenate([[True], per_frame[1:] != per_frame[:-1]]))
    return dur, [(float(i / model.fps_), names[int(per_frame[i])]) for i in change]
