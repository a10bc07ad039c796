"""Speech features for the synthetic listener (paper §IX-C): HTK-style MFCC, batch and streaming.

The paper represents the speaker's audio by "12 MFCCs and a single energy
feature of the standard HTK setup" at 100 frames/s (20 ms window, 10 ms
step).

Pipeline
--------
WAV (any rate, any channel count)
    → mono float64 → resampled to 16 kHz (:func:`scipy.signal.resample_poly`)
    → scaled to the 16-bit integer range (HTK and Kaldi work on raw sample
      values, so the energy term is comparable to theirs)
    → ``kaldi_native_fbank.OnlineMfcc`` with the HTK-style options of
      :class:`MfccOptions` → frames of shape (n_frames, 13) =
      ``[c1 .. c12, log E]`` (HTK's ``MFCC_E`` order).

:class:`StreamingMfcc` accepts chunks of any length (20–100 ms is typical for
live input), resamples them with :class:`StreamingResampler` (which
reproduces ``resample_poly`` sample for sample) and yields exactly the
frames of the batch path, as soon as each is complete.

Frame ``j`` covers samples ``[160 j, 160 j + 320)`` at 16 kHz, i.e. the time
span ``[0.01 j, 0.01 j + 0.02)`` s; a signal of ``N`` samples gives
``1 + (N - 320) // 160`` frames (HTK / Kaldi ``snip_edges``).  The audio
classes these frames are quantised into are :mod:`mimic.inputs.codebook`.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import MimicError

__all__ = [
    "MfccOptions", "TARGET_RATE", "INT16_SCALE", "SILENCE_LOG_ENERGY", "read_wav", "resample", "mfcc", "mfcc_file",
    "StreamingResampler", "StreamingMfcc", "is_silent",
]

TARGET_RATE = 16000
#: What read_wav accepts: channels, sample rate (Hz) and sample magnitude (float files may exceed full scale a little).
MAX_CHANNELS = 64
MAX_RATE = 384000
MAX_SAMPLE = 16.0
INT16_SCALE = 32768.0
#: A frame whose raw log energy is below this counts as silent: the energy of
#: a 20 ms frame of a sine at -60 dBFS (int16 scale), log(320 · (32768·10⁻³)² / 2).
SILENCE_LOG_ENERGY = math.log(320 * (INT16_SCALE * 1e-3) ** 2 / 2)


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
        """The options as a JSON-able dict (stored in the model file)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "MfccOptions":
        """Options from :meth:`to_dict` (missing keys keep their defaults)."""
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

    from ..resources import require_memory

    path = Path(path)
    if not path.is_file():
        raise MimicError(f"{path}: no such audio file")
    try:
        info = sf.info(str(path))
        if not (1 <= info.channels <= MAX_CHANNELS and 1000 <= info.samplerate <= MAX_RATE):
            raise MimicError(f"{path}: {info.channels} channel(s) at {info.samplerate} Hz is not audio mimic reads "
                             f"(1..{MAX_CHANNELS} channels, 1000..{MAX_RATE} Hz)")
        # the samples as float64, their mono mix and the 16 kHz copy
        require_memory(8.0 * info.frames * (info.channels + 2), f"reading {path.name} ({info.frames} samples)")
        x, sr = sf.read(str(path), dtype="float64", always_2d=True)
    except MimicError:
        raise
    except Exception as exc:  # soundfile raises LibsndfileError / RuntimeError / TypeError
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MimicError(f"{path}: cannot read audio ({msg[:120]})") from None
    if x.shape[0] == 0:
        raise MimicError(f"{path}: the audio file has no samples")
    if not np.all(np.isfinite(x)):
        raise MimicError(f"{path}: the audio contains NaN or infinite samples")
    if np.abs(x).max() > MAX_SAMPLE:
        raise MimicError(f"{path}: samples reach {np.abs(x).max():.3g}; audio must lie within +-{MAX_SAMPLE:g} "
                         "(full scale is +-1)")
    x = x.mean(axis=1)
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
