"""Audio input for the synthetic listener (paper §IX-C): MFCC features and audio classes.

The paper represents the speaker's audio by "12 MFCCs and a single energy
feature of the standard HTK setup" at 100 frames/s (20 ms window, 10 ms
step) and quantises the MFCC vectors into ``Ns = 25`` classes by k-means.
Those classes are the *input symbols* of the multimodal controller: at fit
time every landmark frame is labelled with the audio class heard during it
(label names ``a00`` .. ``a24``), so the core's eq. 9 learns
``P(cluster | audio class)`` unchanged; at synthesis time the test audio's
classes become a stream of ``(time_s, label)`` commands.

Pipeline
--------
WAV (any rate, any channel count)
    → mono float64 → resampled to 16 kHz (:func:`scipy.signal.resample_poly`)
    → scaled to the 16-bit integer range (HTK and Kaldi work on raw sample
      values, so the energy term is comparable to theirs)
    → ``kaldi_native_fbank.OnlineMfcc`` with the HTK-style options of
      :class:`MfccOptions` → frames of shape (n_frames, 13) =
      ``[c1 .. c12, log E]`` (HTK's ``MFCC_E`` order)
    → :class:`AudioCodebook` (per-dimension standardisation + seeded k-means)
    → class per 10 ms frame → :func:`align_to_video` → class per video frame.

:class:`StreamingMfcc` accepts chunks of any length (20–100 ms is typical for
live input), resamples them with :class:`StreamingResampler` (which
reproduces ``resample_poly`` sample for sample) and yields exactly the
frames of the batch path, as soon as each is complete.

Frame ``j`` covers samples ``[160 j, 160 j + 320)`` at 16 kHz, i.e. the time
span ``[0.01 j, 0.01 j + 0.02)`` s; a signal of ``N`` samples gives
``1 + (N - 320) // 160`` frames (HTK / Kaldi ``snip_edges``).
"""
from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .errors import MimicError

__all__ = [
    "MfccOptions", "TARGET_RATE", "read_wav", "resample", "mfcc", "mfcc_file", "StreamingResampler",
    "StreamingMfcc", "AudioCodebook", "align_to_video", "audio_label_names", "is_silent", "warn",
]

TARGET_RATE = 16000
INT16_SCALE = 32768.0
#: A frame whose raw log energy is below this counts as silent: the energy of
#: a 20 ms frame of a sine at -60 dBFS (int16 scale), log(320 · (32768·10⁻³)² / 2).
SILENCE_LOG_ENERGY = math.log(320 * (INT16_SCALE * 1e-3) ** 2 / 2)


def warn(msg: str) -> None:
    """Report a recoverable problem on stderr (one line)."""
    print(f"mimic: warning: {msg}", file=sys.stderr)


@dataclass(frozen=True)
class MfccOptions:
    """The HTK-style MFCC configuration (see docs/face.md for the reasons).

    Attributes
    ----------
    sample_rate : int
        Rate the features are computed at (input is resampled to it).
    frame_length_ms, frame_shift_ms : float
        20 ms window, 10 ms step: 100 frames/s with 50 % overlap (paper §IX-C).
    num_bins : int
        Mel filters (HTK ``NUMCHANS = 26``), spanning 0 Hz to Nyquist.
    num_ceps : int
        13 = energy + c1..c12 (HTK ``NUMCEPS = 12`` with ``_E``).
    preemph : float
        Pre-emphasis coefficient (HTK ``PREEMCOEF = 0.97``).
    window : str
        ``"hamming"`` (HTK ``USEHAMMING = T``); ``"povey"`` is Kaldi's default.
    lifter : float
        Cepstral liftering ``1 + L/2 sin(π n / L)`` (HTK ``CEPLIFTER = 22``).
    """

    sample_rate: int = TARGET_RATE
    frame_length_ms: float = 20.0
    frame_shift_ms: float = 10.0
    num_bins: int = 26
    num_ceps: int = 13
    preemph: float = 0.97
    window: str = "hamming"
    lifter: float = 22.0

    @property
    def frame_length(self) -> int:
        """Window length in samples (320 at 16 kHz)."""
        return int(round(self.sample_rate * self.frame_length_ms / 1000))

    @property
    def frame_shift(self) -> int:
        """Step in samples (160 at 16 kHz)."""
        return int(round(self.sample_rate * self.frame_shift_ms / 1000))

    @property
    def frame_rate(self) -> float:
        """Feature frames per second (100)."""
        return self.sample_rate / self.frame_shift

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "MfccOptions":
        known = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        return cls(**known)

    def knf(self):
        """The equivalent ``kaldi_native_fbank.MfccOptions``."""
        import kaldi_native_fbank as knf

        o = knf.MfccOptions()
        fo = o.frame_opts
        fo.samp_freq = float(self.sample_rate)
        fo.frame_length_ms = float(self.frame_length_ms)
        fo.frame_shift_ms = float(self.frame_shift_ms)
        fo.dither = 0.0                 # determinism: identical input, identical features
        fo.preemph_coeff = float(self.preemph)
        fo.remove_dc_offset = False     # HTK ZMEANSOURCE = F
        fo.window_type = self.window
        fo.round_to_power_of_two = True  # 320-sample window → 512-point FFT, as HTK
        fo.snip_edges = True            # only whole windows, as HTK; makes streaming exact
        o.mel_opts.num_bins = int(self.num_bins)
        o.mel_opts.low_freq = 0.0       # HTK LOFREQ default: 0 Hz
        o.mel_opts.high_freq = 0.0      # 0 = Nyquist (HTK HIFREQ default)
        o.num_ceps = int(self.num_ceps)
        o.use_energy = True             # log energy instead of c0 (HTK _E)
        o.raw_energy = True             # energy before pre-emphasis and windowing (HTK)
        o.energy_floor = 0.0            # floor at float epsilon only
        o.htk_compat = True             # HTK order: c1..c12 then E
        o.cepstral_lifter = float(self.lifter)
        return o


# --------------------------------------------------------------------------- reading

def read_wav(path: str | Path) -> tuple[np.ndarray, int]:
    """Read an audio file with soundfile.

    Returns
    -------
    samples : ndarray of shape (n_samples,), float64 in [-1, 1]
        Mono (channels are averaged).
    sample_rate : int
    """
    import soundfile as sf

    path = Path(path)
    if not path.is_file():
        raise MimicError(f"{path}: no such audio file")
    try:
        x, sr = sf.read(str(path), dtype="float64", always_2d=True)
    except Exception as exc:  # soundfile raises LibsndfileError / RuntimeError / TypeError
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MimicError(f"{path}: cannot read audio ({msg})") from None
    if x.shape[0] == 0:
        raise MimicError(f"{path}: the audio file has no samples")
    x = x.mean(axis=1)
    if not np.all(np.isfinite(x)):
        raise MimicError(f"{path}: the audio contains NaN or infinite samples")
    return x, int(sr)


def _ratio(rate_in: int, rate_out: int) -> tuple[int, int]:
    if int(rate_in) != rate_in or rate_in <= 0:
        raise MimicError(f"sample rate must be a positive whole number, got {rate_in}")
    g = math.gcd(int(rate_in), int(rate_out))
    return int(rate_out) // g, int(rate_in) // g


def resample(x: np.ndarray, rate_in: int, rate_out: int = TARGET_RATE) -> np.ndarray:
    """Resample with :func:`scipy.signal.resample_poly` (Kaiser-windowed polyphase FIR).

    Parameters
    ----------
    x : ndarray of shape (n,)
    rate_in, rate_out : int

    Returns
    -------
    ndarray of shape (ceil(n * rate_out / rate_in),), float64
    """
    from scipy.signal import resample_poly

    x = np.asarray(x, dtype=np.float64)
    up, down = _ratio(rate_in, rate_out)
    if up == down == 1:
        return x.copy()
    return resample_poly(x, up, down)


class StreamingResampler:
    """Chunk-by-chunk resampler that reproduces :func:`scipy.signal.resample_poly`.

    ``resample_poly(x, up, down)`` computes, with the zero-phase Kaiser FIR
    ``h`` of length ``2 H + 1`` (``H = 10 max(up, down)``, scaled by ``up``),
    ``y[i] = Σ_n x[n] h[i down + H - n up]`` for ``i < ceil(len(x) up / down)``.
    Output ``i`` therefore needs input up to sample ``(i down + H) // up``;
    this class emits every output as soon as that sample has arrived and
    the rest (input past the end taken as zero) on :meth:`finish`.

    Parameters
    ----------
    rate_in, rate_out : int
    """

    def __init__(self, rate_in: int, rate_out: int = TARGET_RATE):
        from scipy.signal import firwin

        self.up, self.down = _ratio(rate_in, rate_out)
        self.identity = self.up == self.down == 1
        m = max(self.up, self.down)
        self.H = 10 * m
        if not self.identity:
            self.h = firwin(2 * self.H + 1, 1.0 / m, window=("kaiser", 5.0)) * self.up
        self._buf = np.zeros(0)     # input samples from global index self._x0 on
        self._x0 = 0
        self._n_in = 0
        self._next = 0              # next output index
        self._done = False

    def _emit(self, i_end: int, n_valid: int) -> np.ndarray:
        i = np.arange(self._next, i_end, dtype=np.int64)
        if len(i) == 0:
            return np.zeros(0)
        up, down, H = self.up, self.down, self.H
        n_lo = -((H - i * down) // up)          # ceil((i down - H) / up)
        taps = 2 * H // up + 2
        n = n_lo[:, None] + np.arange(taps)[None, :]
        k = i[:, None] * down + H - n * up
        ok = (k >= 0) & (k <= 2 * H) & (n >= 0) & (n < n_valid)
        j = np.clip(n - self._x0, 0, max(len(self._buf) - 1, 0))
        buf = self._buf if len(self._buf) else np.zeros(1)
        y = np.where(ok, buf[j] * self.h[np.clip(k, 0, 2 * H)], 0.0).sum(axis=1)
        self._next = i_end
        # drop input no later output needs
        keep_from = max(0, -((H - i_end * down) // up))
        if keep_from > self._x0:
            self._buf = self._buf[keep_from - self._x0:]
            self._x0 = keep_from
        return y

    def accept(self, chunk: np.ndarray) -> np.ndarray:
        """Add input samples; return the output samples now complete (float64)."""
        if self._done:
            raise MimicError("the resampler has already been finished")
        chunk = np.asarray(chunk, dtype=np.float64).ravel()
        if self.identity:
            self._n_in += len(chunk)
            return chunk.copy()
        self._buf = np.concatenate([self._buf, chunk])
        self._n_in += len(chunk)
        # output i is complete when its last input (i down + H) // up has arrived
        i_end = max(self._next, (self._n_in * self.up - 1 - self.H) // self.down + 1)
        return self._emit(i_end, self._n_in)

    def finish(self) -> np.ndarray:
        """Flush: the remaining outputs up to ``ceil(n_in up / down)``."""
        if self._done:
            return np.zeros(0)
        self._done = True
        if self.identity:
            return np.zeros(0)
        n_out = -((-self._n_in * self.up) // self.down)
        return self._emit(n_out, self._n_in)


# --------------------------------------------------------------------------- MFCC

def _check_length(n_samples: int, opts: MfccOptions, what: str) -> None:
    if n_samples < opts.frame_length:
        raise MimicError(f"{what} is shorter than one {opts.frame_length_ms:g} ms analysis window "
                         f"({n_samples} samples at {opts.sample_rate} Hz)")


def mfcc(samples: np.ndarray, sample_rate: int, options: MfccOptions | None = None,
         what: str = "the audio") -> np.ndarray:
    """HTK-style 12 MFCC + log energy at 100 frames/s (batch).

    Parameters
    ----------
    samples : ndarray of shape (n_samples,)
        Mono samples in [-1, 1] at ``sample_rate``.
    sample_rate : int
    options : MfccOptions, optional

    Returns
    -------
    ndarray of shape (n_frames, 13), float32
        ``[c1 .. c12, log E]``; ``n_frames = 1 + (N - 320) // 160`` for ``N``
        samples after resampling to 16 kHz.
    """
    import kaldi_native_fbank as knf

    opts = options or MfccOptions()
    x = resample(samples, sample_rate, opts.sample_rate)
    _check_length(len(x), opts, what)
    comp = knf.OnlineMfcc(opts.knf())
    comp.accept_waveform(float(opts.sample_rate), (x * INT16_SCALE).astype(np.float32))
    comp.input_finished()
    n = comp.num_frames_ready
    out = np.empty((n, opts.num_ceps), dtype=np.float32)
    for i in range(n):
        out[i] = comp.get_frame(i)
    return out


def mfcc_file(path: str | Path, options: MfccOptions | None = None) -> tuple[np.ndarray, float]:
    """MFCC frames of an audio file and its duration in seconds.

    Returns
    -------
    features : ndarray of shape (n_frames, 13), float32
    duration_s : float
    """
    x, sr = read_wav(path)
    return mfcc(x, sr, options, what=str(path)), len(x) / sr


class StreamingMfcc:
    """MFCC frames from audio arriving in chunks (e.g. 20–100 ms from a microphone).

    Produces exactly the frames of :func:`mfcc` on the concatenated signal:
    the resampler reproduces ``resample_poly`` and ``snip_edges`` framing
    needs no look-ahead beyond the window.  With resampling, a frame is
    delayed by the resampling filter's half length (10 ms at 44.1 kHz).

    Parameters
    ----------
    sample_rate : int
        Rate of the incoming chunks.
    options : MfccOptions, optional
    """

    def __init__(self, sample_rate: int, options: MfccOptions | None = None):
        import kaldi_native_fbank as knf

        self.options = options or MfccOptions()
        self.resampler = StreamingResampler(sample_rate, self.options.sample_rate)
        self._comp = knf.OnlineMfcc(self.options.knf())
        self._taken = 0
        self._n16 = 0

    def _feed(self, y: np.ndarray) -> np.ndarray:
        if len(y):
            self._n16 += len(y)
            self._comp.accept_waveform(float(self.options.sample_rate), (y * INT16_SCALE).astype(np.float32))
        n = self._comp.num_frames_ready
        out = np.empty((n - self._taken, self.options.num_ceps), dtype=np.float32)
        for r, i in enumerate(range(self._taken, n)):
            out[r] = self._comp.get_frame(i)
        if n > self._taken:
            self._comp.pop(n - self._taken)   # free the frames just handed out (pop counts frames)
        self._taken = n
        return out

    def accept(self, chunk: np.ndarray) -> np.ndarray:
        """Add samples (shape (n,), in [-1, 1]); return new frames, shape (k, 13)."""
        return self._feed(self.resampler.accept(chunk))

    def finish(self) -> np.ndarray:
        """End of input: return the last frames, shape (k, 13)."""
        out = self._feed(self.resampler.finish())
        self._comp.input_finished()
        rest = self._feed(np.zeros(0))
        return np.concatenate([out, rest]) if len(rest) else out

    @property
    def n_frames(self) -> int:
        """Frames produced so far."""
        return self._taken


def is_silent(features: np.ndarray) -> bool:
    """True if no frame's log energy (last column) reaches :data:`SILENCE_LOG_ENERGY` (-60 dBFS)."""
    return bool(features.shape[0] == 0 or np.max(features[:, -1]) < SILENCE_LOG_ENERGY)


# --------------------------------------------------------------------------- classes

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
            raise MimicError(f"--audio-classes must be at least 2, got {n_classes}")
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
                             f"--audio-classes {self.n_classes} (is it silent or very short?)")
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
        return {"audio_centres": self.centres.astype(np.float64), "audio_mean": self.mean.astype(np.float64),
                "audio_scale": self.scale.astype(np.float64)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> "AudioCodebook":
        try:
            c, m, s = (np.asarray(arrays[k], dtype=np.float64) for k in ("audio_centres", "audio_mean", "audio_scale"))
        except KeyError:
            raise MimicError("the model has no audio codebook: it was not fitted with --audio") from None
        if c.ndim != 2 or m.shape != (c.shape[1],) or s.shape != (c.shape[1],):
            raise MimicError("the model's audio codebook is corrupt")
        cb = cls(n_classes=c.shape[0])
        cb.centres, cb.mean, cb.scale = c, m, s
        return cb


def align_to_video(classes: np.ndarray, n_video: int, fps: float, frame_times: np.ndarray | None = None,
                   options: MfccOptions | None = None) -> np.ndarray:
    """Audio class of each video frame: the majority over the frame's span.

    Video frame ``i`` (at time ``t_i``, default ``i / fps``) spans
    ``[t_i, t_i + 1/fps)``; the audio frames whose window *centre*
    (``0.01 j + 0.01`` s) falls in it vote, ties going to the lower class
    id.  A span with no audio frame centre in it (past the end of the audio)
    takes the nearest audio frame.

    Parameters
    ----------
    classes : ndarray of shape (n_audio,)
    n_video : int
    fps : float
    frame_times : ndarray of shape (n_video,), optional
        Start time of each video frame in seconds.

    Returns
    -------
    ndarray of shape (n_video,), int32
    """
    opts = options or MfccOptions()
    classes = np.asarray(classes, dtype=np.int64)
    if len(classes) == 0:
        raise MimicError("no audio frames to align")
    hop = opts.frame_shift / opts.sample_rate
    half = opts.frame_length / opts.sample_rate / 2
    centres = np.arange(len(classes)) * hop + half
    t0 = np.arange(n_video) / fps if frame_times is None else np.asarray(frame_times, dtype=np.float64)
    lo = np.searchsorted(centres, t0 - 1e-9, side="left")
    hi = np.searchsorted(centres, t0 + 1.0 / fps - 1e-9, side="left")
    n_cls = int(classes.max()) + 1
    out = np.empty(n_video, dtype=np.int32)
    for i in range(n_video):
        if hi[i] > lo[i]:
            out[i] = int(np.argmax(np.bincount(classes[lo[i]:hi[i]], minlength=n_cls)))
        else:
            j = int(np.clip(np.rint((t0[i] + 0.5 / fps - half) / hop), 0, len(classes) - 1))
            out[i] = int(classes[j])
    return out


# --------------------------------------------------------------------------- face model glue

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
    from .formats import adapter_for_path
    from .frames import concat_clips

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
    parts = [ad.read(p, fps=fps, points=points) for p in lm]
    ad.check_compatible(parts)
    feats = []
    for p, w, fs in zip(lm, wv, parts):
        F, dur = mfcc_file(w, opts)
        clip = fs.source_meta["clips"][0]
        lm_dur = clip["file_frames"] / fs.fps
        if abs(lm_dur - dur) > duration_tolerance(fs.fps):
            raise MimicError(f"{p.name} lasts {lm_dur:.3f} s but {w.name} lasts {dur:.3f} s: paired landmark "
                             f"and audio files must match within {duration_tolerance(fs.fps):.2f} s")
        if is_silent(F):
            warn(f"{w.name} is silent (below -60 dBFS throughout)")
        feats.append(F)
    if all(is_silent(F) for F in feats):
        raise MimicError("the training audio is silent: no audio classes can be learnt from it")
    cb = AudioCodebook(n_classes, seed).fit(np.concatenate(feats))
    names = audio_label_names(cb.n_classes)
    for F, fs in zip(feats, parts):
        fs.labels = align_to_video(cb.predict(F), fs.n_frames, fs.fps, fs.source["frame_time"], opts)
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
    F, dur = mfcc_file(wav_path, opts)
    if is_silent(F):
        warn(f"{Path(wav_path).name} is silent (below -60 dBFS throughout): the listener hears only silence")
    n_video = max(1, int(round(dur * model.fps_)))
    per_frame = align_to_video(cb.predict(F), n_video, model.fps_, options=opts)
    names = meta.get("label_names") or audio_label_names(cb.n_classes)
    change = np.flatnonzero(np.concatenate([[True], per_frame[1:] != per_frame[:-1]]))
    return dur, [(float(i / model.fps_), names[int(per_frame[i])]) for i in change]
