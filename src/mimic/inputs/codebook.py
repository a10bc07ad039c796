"""Audio classes: the k-means codebook over MFCC frames and the one rule that turns them into
a class per video frame, batch (fit, ``synth --audio``) and live (the viewer's microphone).

The paper quantises the MFCC vectors into ``Ns = 25`` classes by k-means.
Those classes are the *input symbols* of the multimodal controller: at fit
time every landmark frame is labelled with the audio class heard during it
(label names ``a00`` .. ``a24``), so the core's eq. 9 learns
``P(cluster | audio class)`` unchanged; at synthesis time the test audio's
classes become a stream of ``(time_s, label)`` commands.

The voting rule (:class:`AudioVoter`): video frame ``i`` (starting at
``t_i = (first + i) / fps``) spans ``[t_i, t_{i+1})``; the audio frames
whose window *centre* (``0.01 j + 0.01`` s) falls in it vote, the majority
wins and ties go to the lower class id.  A span with no centre in it takes
the nearest audio frame's class.
"""
from __future__ import annotations

import numpy as np

from ..errors import MimicError
from .mfcc import MfccOptions

__all__ = ["AudioCodebook", "AudioVoter", "align_to_video", "audio_label_names"]


def audio_label_names(n_classes: int) -> list[str]:
    """Label names of the audio classes: ``a00``, ``a01`` ... (three digits past 100)."""
    width = max(2, len(str(n_classes - 1)))
    return [f"a{i:0{width}d}" for i in range(n_classes)]


class AudioCodebook:
    """k-means quantiser of MFCC frames into ``Ns`` audio classes (paper §IX-C).

    Frames are standardised per dimension (mean 0, standard deviation 1 over
    the training speaker's frames) so the energy term and the cepstra weigh
    alike; k-means (scikit-learn, seeded, ``n_init=10``) then partitions them.
    Prediction is the nearest centre in standardised space (plain numpy), so
    a loaded codebook needs no scikit-learn object and no pickle.

    Attributes
    ----------
    centres : ndarray of shape (Ns, 13), float64 (standardised space)
    mean, scale : ndarray of shape (13,), float64
    """

    def __init__(self, n_classes: int = 25, seed: int = 0):
        if int(n_classes) < 2:
            raise MimicError(f"audio classes must be at least 2, got {n_classes}")
        self.n_classes = int(n_classes)
        self.seed = int(seed)

    def fit(self, features: np.ndarray) -> "AudioCodebook":
        """Fit on MFCC frames of shape (n_frames, 13)."""
        from sklearn.cluster import KMeans

        X = np.asarray(features, dtype=np.float64)
        if X.ndim != 2 or X.shape[0] == 0:
            raise MimicError("no audio frames to learn the audio classes from")
        n_distinct = len(np.unique(np.round(X, 4), axis=0))
        if n_distinct < self.n_classes:
            raise MimicError(f"the training audio has only {n_distinct} distinct MFCC frames, fewer than "
                             f"the {self.n_classes} audio classes asked for (is it silent or very short?)")
        self.mean = X.mean(axis=0)
        sd = X.std(axis=0)
        self.scale = np.where(sd > 1e-6 * max(float(sd.max()), 1e-12), sd, 1.0)
        Z = (X - self.mean) / self.scale
        km = KMeans(n_clusters=self.n_classes, n_init=10, random_state=self.seed).fit(Z)
        # order classes by mean log energy (class 0 = quietest) for readable labels
        energy = km.cluster_centers_[:, -1]
        order = np.argsort(energy, kind="stable")
        self.centres = km.cluster_centers_[order]
        return self

    def predict(self, features: np.ndarray) -> np.ndarray:
        """Audio class of each frame.

        Parameters
        ----------
        features : ndarray of shape (n_frames, 13)

        Returns
        -------
        ndarray of shape (n_frames,), int32 in [0, Ns)
        """
        X = np.asarray(features, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.centres.shape[1]:
            raise MimicError(f"audio features must have {self.centres.shape[1]} columns, got shape {X.shape}")
        Z = (X - self.mean) / self.scale
        d = (Z * Z).sum(1)[:, None] - 2 * Z @ self.centres.T + (self.centres ** 2).sum(1)[None, :]
        return np.argmin(d, axis=1).astype(np.int32)

    # persistence as plain arrays (stored in the model's source payload)
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The codebook as the model file's source arrays (``audio_*`` keys)."""
        return {"audio_centres": self.centres.astype(np.float64), "audio_mean": self.mean.astype(np.float64),
                "audio_scale": self.scale.astype(np.float64)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> "AudioCodebook":
        """The codebook stored by :meth:`to_arrays` in a model's source arrays."""
        try:
            c, m, s = (np.asarray(arrays[k], dtype=np.float64) for k in ("audio_centres", "audio_mean", "audio_scale"))
        except KeyError:
            raise MimicError("the model has no audio codebook: it was not fitted with --audio") from None
        if c.ndim != 2 or m.shape != (c.shape[1],) or s.shape != (c.shape[1],):
            raise MimicError("the model's audio codebook is corrupt")
        cb = cls(n_classes=c.shape[0])
        cb.centres, cb.mean, cb.scale = c, m, s
        return cb


class AudioVoter:
    """The audio class of every video frame, from audio classes as they arrive (the voting rule).

    Video frame ``i`` starts at ``t_i = (first + i) / fps`` and spans
    ``[t_i, t_i + 1/fps)``; audio frame ``j``'s window centre is
    ``j · hop + half`` (0.01 j + 0.01 s with the default options).  The
    centres in a span vote; the majority class wins, ties going to the lower
    class id.  A span that holds no centre (past the end of the audio, or
    video faster than 100 frames/s) takes the class of the audio frame
    nearest to the span's middle.  Batch alignment (:func:`align_to_video`)
    and the viewer's live microphone path both run this class, so the two
    give the same classes for the same audio.

    Parameters
    ----------
    fps : float
        Video frame rate.
    first : int
        Index of the first video frame on the audio's clock (a landmark clip
        whose leading frames were dropped starts later than its audio).
    options : MfccOptions, optional
        Gives the audio frame step and window.
    """

    def __init__(self, fps: float, first: int = 0, options: MfccOptions | None = None):
        if not (fps > 0 and np.isfinite(fps)):
            raise MimicError(f"fps must be positive, got {fps}")
        opts = options or MfccOptions()
        self.fps = float(fps)
        self.first = int(first)
        self.hop = opts.frame_shift / opts.sample_rate
        self.half = opts.frame_length / opts.sample_rate / 2
        self._cls = np.zeros(0, dtype=np.int64)   # classes of audio frames j0, j0 + 1, ...
        self._j0 = 0
        self.n_audio = 0                          # audio frames received
        self.n_video = 0                          # video frames decided

    def _decide(self, stop: int | None) -> np.ndarray:
        """Classes of the next video frames: those whose span is closed (``stop`` None) or up to ``stop``."""
        n, j0, cls = self.n_audio, self._j0, self._cls
        c = np.arange(j0, n) * self.hop + self.half
        out = []
        lo_last = None
        while stop is None or self.n_video < stop:
            t = (self.first + self.n_video) / self.fps
            lo = j0 + int(np.searchsorted(c, t - 1e-9, side="left"))
            hi = j0 + int(np.searchsorted(c, t + 1.0 / self.fps - 1e-9, side="left"))
            if stop is None and hi >= n:          # a later audio frame may still fall in this span
                break
            if hi > lo:
                out.append(int(np.argmax(np.bincount(cls[lo - j0:hi - j0]))))
            else:
                j = int(np.clip(np.rint((t + 0.5 / self.fps - self.half) / self.hop), 0, n - 1))
                out.append(int(cls[j - j0]))
            lo_last = lo
            self.n_video += 1
        if lo_last is not None:                   # keep what later spans (and their nearest frame) can need
            keep = max(j0, lo_last - 1)
            self._cls, self._j0 = cls[keep - j0:], keep
        return np.asarray(out, dtype=np.int32)

    def accept(self, classes) -> np.ndarray:
        """Add audio classes (in order); return the classes of the video frames now decided."""
        classes = np.asarray(classes, dtype=np.int64).ravel()
        self._cls = np.concatenate([self._cls, classes])
        self.n_audio += len(classes)
        return self._decide(None) if self.n_audio else np.zeros(0, dtype=np.int32)

    def finish(self, n_video: int) -> np.ndarray:
        """End of the audio: the classes of the remaining video frames up to ``n_video``."""
        if self.n_audio == 0:
            raise MimicError("no audio frames to align")
        return self._decide(int(n_video))


def align_to_video(classes: np.ndarray, n_video: int, fps: float, first: int = 0,
                   options: MfccOptions | None = None) -> np.ndarray:
    """Audio class of each of ``n_video`` video frames (:class:`AudioVoter` over all the classes).

    Parameters
    ----------
    classes : ndarray of shape (n_audio,)
    n_video : int
    fps : float
    first : int
        Index of the first video frame on the audio's clock.

    Returns
    -------
    ndarray of shape (n_video,), int32
    """
    if len(classes) == 0:
        raise MimicError("no audio frames to align")
    v = AudioVoter(fps, first, options)
    done = v.accept(classes)
    return np.concatenate([done, v.finish(n_video)])[:n_video]
