"""mimic.inputs.mfcc: HTK MFCC against an independent numpy implementation, energy, streaming."""
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from scipy.signal import resample_poly

from mimic import MimicError
from mimic.inputs.codebook import AudioCodebook

from fixture_models import in_chunks
from mimic.inputs.mfcc import (SILENCE_LOG_ENERGY, MfccOptions, StreamingMfcc, StreamingResampler, is_silent, mfcc,
                               mfcc_file, read_wav, resample)

GRID = Path(str(resources.files("mimic") / "data" / "face" / "grid"))
EPS32 = float(np.finfo(np.float32).eps)


def grid_wav(name="bbaf2n"):
    return read_wav(GRID / f"{name}.wav")


# --------------------------------------------------------------------------- independent reference

def htk_mfcc_reference(x16k, sr=16000, win_ms=20.0, hop_ms=10.0, n_fft=512, n_filters=26, n_ceps=12,
                       lifter=22.0, preemph=0.97, window="hamming"):
    """A straightforward numpy HTK-style MFCC_E, written from the HTK Book's definitions.

    x16k is in 16-bit integer units.  Steps per frame: raw log energy (before
    pre-emphasis and windowing) → pre-emphasis s[n] - k s[n-1] (first sample
    s[0] (1 - k)) → Hamming window → zero-padded FFT → power spectrum →
    triangular filters equally spaced on the mel scale 1127 ln(1 + f/700)
    from 0 Hz to Nyquist → log → DCT-II with sqrt(2/M) scaling → lifter
    1 + L/2 sin(pi n / L).  Returns [c1..c12, E] per frame.
    """
    L, S = int(sr * win_ms / 1000), int(sr * hop_ms / 1000)
    n = 1 + (len(x16k) - L) // S
    frames = np.stack([x16k[i * S:i * S + L] for i in range(n)]).astype(np.float64)
    energy = np.log(np.maximum((frames ** 2).sum(axis=1), EPS32))
    pe = np.empty_like(frames)
    pe[:, 1:] = frames[:, 1:] - preemph * frames[:, :-1]
    pe[:, 0] = frames[:, 0] * (1 - preemph)
    a = 2 * np.pi * np.arange(L) / (L - 1)
    w = 0.54 - 0.46 * np.cos(a) if window == "hamming" else (0.5 - 0.5 * np.cos(a)) ** 0.85   # povey
    power = np.abs(np.fft.rfft(pe * w, n_fft)) ** 2
    mel = lambda f: 1127.0 * np.log1p(np.asarray(f) / 700.0)  # noqa: E731
    edges = np.linspace(mel(0.0), mel(sr / 2), n_filters + 2)
    bin_mel = mel(np.arange(n_fft // 2 + 1) * sr / n_fft)
    fb = np.zeros((n_filters, n_fft // 2 + 1))
    for m in range(n_filters):
        lo, c, hi = edges[m:m + 3]
        fb[m] = np.clip(np.minimum((bin_mel - lo) / (c - lo), (hi - bin_mel) / (hi - c)), 0, None)
    logfb = np.log(np.maximum(power @ fb.T, EPS32))
    k = np.arange(1, n_ceps + 1)[:, None]
    dct = np.sqrt(2.0 / n_filters) * np.cos(np.pi * k * (np.arange(n_filters)[None, :] + 0.5) / n_filters)
    ceps = (logfb @ dct.T) * (1 + lifter / 2 * np.sin(np.pi * np.arange(1, n_ceps + 1) / lifter))
    return np.column_stack([ceps, energy])


# Tolerance: knf computes in float32 and the features are O(10-50); the two
# implementations agree to ~1e-4 absolute on GRID speech.  We allow 2e-3.
MFCC_ATOL = 2e-3


def test_mfcc_shape_and_rate_100_frames_per_second():
    x, sr = grid_wav()
    F = mfcc(x, sr)
    n16 = len(resample(x, sr))
    assert sr == 44100 and n16 == int(np.ceil(len(x) * 16000 / 44100))
    assert F.shape == (1 + (n16 - 320) // 160, 13) and F.dtype == np.float32
    dur = len(x) / sr
    assert abs(F.shape[0] - (dur - 0.01) * 100) <= 1.0          # 10 ms hop, 20 ms window
    assert MfccOptions().frame_rate == 100.0


def test_mfcc_agrees_with_independent_numpy_htk_mfcc_on_speech():
    x, sr = grid_wav("lbax4n")
    x16 = resample_poly(x, 160, 441) * 32768.0
    ref = htk_mfcc_reference(x16)
    got = mfcc(x, sr)
    assert got.shape == ref.shape
    np.testing.assert_allclose(got, ref, atol=MFCC_ATOL, rtol=0)
    # the comparison is sharp: the same reference with Kaldi's povey window is far outside the tolerance
    povey = htk_mfcc_reference(x16, window="povey")
    assert np.abs(got - povey).max() > 50 * MFCC_ATOL


def test_mfcc_agrees_with_reference_on_a_synthetic_16k_signal():
    rng = np.random.default_rng(3)
    t = np.arange(16000) / 16000
    x = 0.3 * np.sin(2 * np.pi * (200 + 1500 * t) * t) + 0.01 * rng.standard_normal(len(t))
    np.testing.assert_allclose(mfcc(x, 16000), htk_mfcc_reference(x * 32768.0), atol=MFCC_ATOL, rtol=0)


def test_energy_term_is_floored_on_silence_and_high_on_speech():
    sil = mfcc(np.zeros(8000), 16000)
    np.testing.assert_allclose(sil[:, -1], np.log(EPS32), rtol=1e-5)
    assert is_silent(sil)
    x, sr = grid_wav()
    F = mfcc(x, sr)
    assert not is_silent(F)
    assert F[:, -1].max() > SILENCE_LOG_ENERGY + 5
    # GRID clips start and end in silence: the energy of the loudest tenth beats the quietest tenth by far
    e = np.sort(F[:, -1])
    assert e[-len(e) // 10:].mean() - e[:len(e) // 10].mean() > 5
    # a sine of amplitude A has raw frame energy 320 (32768 A)^2 / 2
    tone = 0.25 * np.sin(2 * np.pi * 440 * np.arange(16000) / 16000)
    np.testing.assert_allclose(mfcc(tone, 16000)[:, -1], np.log(320 * (32768 * 0.25) ** 2 / 2), atol=0.05)


def test_audio_shorter_than_one_window_is_an_error():
    with pytest.raises(MimicError, match="shorter than one 20 ms"):
        mfcc(np.zeros(319), 16000)
    assert mfcc(np.zeros(320), 16000).shape == (1, 13)


def test_read_wav_averages_channels_and_rejects_garbage(tmp_path):
    st = np.stack([np.full(1000, 0.5), np.full(1000, -0.1)], axis=1)
    sf.write(tmp_path / "st.wav", st, 8000)
    x, sr = read_wav(tmp_path / "st.wav")
    assert sr == 8000 and x.shape == (1000,)
    np.testing.assert_allclose(x, 0.2, atol=1e-4)
    (tmp_path / "bad.wav").write_bytes(b"RIFF nonsense" * 20)
    with pytest.raises(MimicError, match="cannot read audio"):
        read_wav(tmp_path / "bad.wav")
    with pytest.raises(MimicError, match="no such audio file"):
        read_wav(tmp_path / "missing.wav")
    sf.write(tmp_path / "empty.wav", np.zeros(0), 16000)
    with pytest.raises(MimicError, match="no samples"):
        read_wav(tmp_path / "empty.wav")


# --------------------------------------------------------------------------- streaming

@pytest.mark.parametrize("rate", [44100, 48000, 22050, 8000])
def test_streaming_resampler_reproduces_resample_poly(rate):
    rng = np.random.default_rng(rate)
    x = rng.standard_normal(rate + 123)
    ref = resample(x, rate)
    r = StreamingResampler(rate)
    out = [r.accept(c) for c in in_chunks(x, rng, 1, rate // 8 - 1)]
    out.append(r.finish())
    y = np.concatenate(out)
    assert y.shape == ref.shape
    np.testing.assert_allclose(y, ref, atol=1e-12)


@pytest.mark.parametrize("name", ["bbaf2n", "sbia1a"])
def test_streaming_mfcc_in_20_to_100_ms_chunks_matches_batch_frames_and_classes(name):
    x, sr = grid_wav(name)
    batch = mfcc(x, sr)
    rng = np.random.default_rng(7)
    st = StreamingMfcc(sr)
    out = [st.accept(c) for c in in_chunks(x, rng, int(0.02 * sr), int(0.1 * sr))]
    out.append(st.finish())
    stream = np.concatenate(out)
    assert stream.shape == batch.shape and st.n_frames == len(batch)
    np.testing.assert_allclose(stream, batch, atol=1e-4)
    cb = AudioCodebook(25, seed=0).fit(mfcc(*grid_wav("lbax4n")))
    np.testing.assert_array_equal(cb.predict(stream), cb.predict(batch))


def test_streaming_frames_arrive_as_soon_as_their_window_is_complete():
    st = StreamingMfcc(16000)
    assert st.accept(np.zeros(319)).shape == (0, 13)
    assert st.accept(np.zeros(1)).shape == (1, 13)          # 320 samples: frame 0
    assert st.accept(np.zeros(159)).shape == (0, 13)
    assert st.accept(np.zeros(1)).shape == (1, 13)          # 480 samples: frame 1
    assert st.finish().shape == (0, 13)


def test_mfcc_file_returns_duration():
    F, dur = mfcc_file(GRID / "sbia1a.wav")
    assert abs(dur - 2.97796) < 1e-4 and F.shape[1] == 13
