"""Features of the aligner: decoded audio, MFCCs, the speech span and the pitch (DESIGN.md §8).

Audio
    :func:`load_audio` decodes the first audio stream of any file FFmpeg reads through
    :class:`unitsel.media.audio.AudioFile` (resampled to 16 kHz mono) on the recording's clock:
    for a video, 0 is the first video frame.
MFCCs
    25 ms Hamming windows every 10 ms, 40 mel bands, an orthonormal DCT (:func:`mfcc`); the
    DTW's features are c1–c12 normalised over the compared stretch with their deltas
    (:func:`alignment_features`), the HMM's c0–c12 with deltas and delta-deltas
    (:func:`hmm_features`). All in numpy/scipy: an STFT, a mel filterbank and a DCT are a few
    lines (librosa is not a dependency).
Speech span and pitch
    :func:`voiced_span` finds the speech by frame energy; :func:`speaker_pitch` the speaker's
    median pitch by autocorrelation, which picks the espeak-ng voice (:func:`voice_variant`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.fft import dct, rfft
from scipy.signal import resample_poly

from unitsel.errors import AlignmentError

# --- analysis ---------------------------------------------------------------------------------
#: Analysis sample rate (Hz) and frame layout (s).
SAMPLE_RATE = 16000
HOP_SECONDS = 0.010
WINDOW_SECONDS = 0.025
N_FFT = 512
N_MELS = 40
N_CEPSTRA = 13  # c0..c12
#: Frames whose spectra are computed at a time (a long recording's are not all held at once).
MEL_BLOCK_FRAMES = 4096
MEL_LOW_HZ, MEL_HIGH_HZ = 60.0, 7600.0
#: Mel energies are floored this far below the loudest band of the signal (dB).
MEL_FLOOR_DB = 60.0

# --- speech span and pitch --------------------------------------------------------------------
#: Frames this far above the noise floor (dB), next to the speech, still belong to it.
WEAK_SPEECH_DB = 8.0
#: Lower edge of the band whose level finds fricatives (Hz).
HIGH_BAND_HZ = 3000.0
#: Loud frames must come in runs at least this long (frames) to count as speech.
VOICED_RUN = 3
#: A pause: a run of at least this many frames no more than WEAK_SPEECH_DB above the noise
#: floor in either band (150 ms: shorter quiet runs are stop closures).
PAUSE_RUN = 15
#: A louder stretch this short (frames) inside a pause is a click, not speech.
PAUSE_CLICK = 5
#: The espeak-ng variant spoken for a speaker whose median pitch is above FEMALE_PITCH_HZ.
FEMALE_VARIANT = "f3"
FEMALE_PITCH_HZ = 165.0
#: At most this many of the loudest frames measure the speaker's pitch (memory stays small).
PITCH_FRAMES = 3000

# --- speaker adaptation -----------------------------------------------------------------------
#: Frame step of the speaker-adaptation HMM's features (s).
HMM_HOP_SECONDS = 0.010


# --- audio ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Audio:
    """Mono audio on the recording's clock.

    Attributes
    ----------
    samples : ndarray, shape (N,), float32
    sample_rate : int
    path : str or None
        The file it came from (named in error messages).
    """

    samples: np.ndarray
    sample_rate: int
    path: str | None = None

    @property
    def duration(self) -> float:
        return len(self.samples) / self.sample_rate


def load_audio(path: str | Path, sample_rate: int = SAMPLE_RATE) -> Audio:
    """Decode the first audio stream of ``path`` to mono float32 at ``sample_rate``.

    In a file with video, time 0 is the first video frame (an audio stream that starts later
    is preceded by silence, one that starts earlier is cut).

    Raises
    ------
    AlignmentError
        Naming the file: missing, not audio or video, without an audio track, or undecodable.
    """
    from unitsel.media.audio import AudioFile, AudioReadError

    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise AlignmentError("no such audio or video file" if not path.exists()
                             else "not a file; give an audio or video file", source)
    chunks: list[np.ndarray] = []
    try:
        media = AudioFile(path)  # keeps FFmpeg's own log off the terminal
    except (AudioReadError, OSError) as error:
        reason = getattr(error, "strerror", None) or str(error)
        raise AlignmentError(f"not a readable audio or video file ({reason}); give a wav, "
                             "or a video with an audio track", source) from None
    with media:
        if media.channels is None:
            raise AlignmentError(f"the file has no audio track ({media.stream_kinds}); the "
                                 "aligner needs the speech", source)
        offset = media.video_offset
        try:
            for chunk in media.chunks(sample_rate, 1):
                chunks.append(chunk.reshape(-1))
        except AudioReadError as error:
            if not chunks:
                raise AlignmentError(f"the audio track cannot be decoded ({error})",
                                     source) from None
    samples = np.concatenate(chunks).astype(np.float32) if chunks else np.zeros(0, np.float32)
    if not len(samples):
        raise AlignmentError("the audio track is empty", source)
    shift = round(offset * sample_rate)
    if shift > 0:
        samples = np.concatenate([np.zeros(shift, np.float32), samples])
    elif shift < 0:
        samples = samples[-shift:]
    return Audio(samples, sample_rate, source)


def analysis_samples(audio: Audio) -> np.ndarray:
    """The audio's samples at :data:`SAMPLE_RATE`, float32 (resampled when needed)."""
    if audio.sample_rate == SAMPLE_RATE:
        return np.asarray(audio.samples, np.float32)
    return resample_poly(audio.samples, SAMPLE_RATE, audio.sample_rate).astype(np.float32)


# --- features ---------------------------------------------------------------------------------


def _frames(samples: np.ndarray, sample_rate: int,
            hop_seconds: float = HOP_SECONDS) -> np.ndarray:
    """Frames of WINDOW_SECONDS every ``hop_seconds``, frame k centred at k * hop_seconds."""
    hop = round(hop_seconds * sample_rate)
    win = round(WINDOW_SECONDS * sample_rate)
    n_frames = max(1, math.ceil(len(samples) / hop))
    padded = np.zeros((n_frames - 1) * hop + win, np.float32)
    half = win // 2
    body = samples[:max(0, len(padded) - half)]
    padded[half:half + len(body)] = body
    strides = (padded.strides[0] * hop, padded.strides[0])
    return np.lib.stride_tricks.as_strided(padded, (n_frames, win), strides, writeable=False)


def mel_filterbank(sample_rate: int = SAMPLE_RATE, n_fft: int = N_FFT, n_mels: int = N_MELS,
                   low_hz: float = MEL_LOW_HZ, high_hz: float = MEL_HIGH_HZ) -> np.ndarray:
    """Triangular filters on the HTK mel scale, shape (n_mels, n_fft // 2 + 1)."""
    def mel(f):
        return 2595.0 * np.log10(1.0 + np.asarray(f) / 700.0)

    def hz(m):
        return 700.0 * (10.0 ** (np.asarray(m) / 2595.0) - 1.0)

    edges = hz(np.linspace(mel(low_hz), mel(min(high_hz, sample_rate / 2)), n_mels + 2))
    bins = np.fft.rfftfreq(n_fft, 1.0 / sample_rate)
    lower, centre, upper = edges[:-2, None], edges[1:-1, None], edges[2:, None]
    rising = (bins - lower) / (centre - lower)
    falling = (upper - bins) / (upper - centre)
    return np.maximum(0.0, np.minimum(rising, falling))


def mel_energies(samples: np.ndarray, sample_rate: int = SAMPLE_RATE,
                 hop_seconds: float = HOP_SECONDS) -> np.ndarray:
    """Mel-band power per frame (frame k centred at k * hop), shape (frames, N_MELS).

    Pre-emphasis 0.97, 25 ms Hamming windows, 512-point power spectrum, 40 triangular bands.
    """
    x = np.asarray(samples, np.float32)
    emphasised = np.append(x[:1], x[1:] - 0.97 * x[:-1]).astype(np.float32)
    frames = _frames(emphasised, sample_rate, hop_seconds)
    window = np.hamming(round(WINDOW_SECONDS * sample_rate))
    bank = mel_filterbank(sample_rate).T
    out = np.empty((len(frames), bank.shape[1]))
    for a in range(0, len(frames), MEL_BLOCK_FRAMES):  # in blocks: memory stays small
        power = np.abs(rfft(frames[a:a + MEL_BLOCK_FRAMES] * window, n=N_FFT, axis=1)) ** 2
        out[a:a + MEL_BLOCK_FRAMES] = power @ bank
    return out


def cepstra(energies: np.ndarray) -> np.ndarray:
    """MFCCs c0..c12 from mel energies: log (floored :data:`MEL_FLOOR_DB` below the loudest
    frame's band maximum) and an orthonormal DCT-II, shape (frames, N_CEPSTRA)."""
    floor = max(float(energies.max()), 1e-20) * 10.0 ** (-MEL_FLOOR_DB / 10.0)
    log_mel = np.log(np.maximum(energies, floor))
    return dct(log_mel, type=2, norm="ortho", axis=1)[:, :N_CEPSTRA].astype(np.float32)


def mfcc(samples: np.ndarray, sample_rate: int = SAMPLE_RATE,
         hop_seconds: float = HOP_SECONDS) -> np.ndarray:
    """MFCCs c0..c12 per frame (frame k centred at k * hop), shape (frames, 13)."""
    return cepstra(mel_energies(samples, sample_rate, hop_seconds))


def match_noise(synthetic: np.ndarray, real: np.ndarray, real_speech: np.ndarray) -> np.ndarray:
    """Synthetic mel energies as if recorded like the real ones: scaled to the real speech
    level (median power of the louder half of the speech frames) plus the real noise (mean mel
    energies of the quietest tenth of the real frames; uncorrelated powers add).

    Without it, the digital silence of synthetic speech matches a recording's quiet speech
    better than its noisy pauses, and boundaries next to silence drift.
    """
    total_real = real.sum(axis=1)
    noise = real[total_real <= np.percentile(total_real, 10)].mean(axis=0)
    speech = total_real[real_speech] if real_speech.any() else total_real
    level_real = np.median(speech[speech >= np.median(speech)])
    total_syn = synthetic.sum(axis=1)
    level_syn = np.median(total_syn[total_syn >= np.median(total_syn)])
    return synthetic * (level_real / max(float(level_syn), 1e-20)) + noise


def _deltas(features: np.ndarray, width: int = 2) -> np.ndarray:
    """Regression deltas over ±``width`` frames (edges repeated)."""
    padded = np.pad(features, ((width, width), (0, 0)), mode="edge")
    n = len(features)
    num = sum(k * (padded[width + k:width + k + n] - padded[width - k:width - k + n])
              for k in range(1, width + 1))
    return num / (2 * sum(k * k for k in range(1, width + 1)))


def alignment_features(cepstra: np.ndarray) -> np.ndarray:
    """DTW features of a stretch of MFCC frames: c1..c12 normalised to zero mean and unit
    variance over the stretch, and their deltas (24 per frame)."""
    c = cepstra[:, 1:].astype(np.float64)
    c = (c - c.mean(axis=0)) / (c.std(axis=0) + 1e-8)
    return np.ascontiguousarray(np.hstack([c, _deltas(c)]))


def hmm_features(samples: np.ndarray, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """Frames of the speaker-adaptation HMM, every :data:`HMM_HOP_SECONDS`: MFCCs c0..c12
    normalised per recording, with deltas and delta-deltas (39 per frame)."""
    c = mfcc(samples, sample_rate, HMM_HOP_SECONDS).astype(np.float64)
    c = (c - c.mean(axis=0)) / (c.std(axis=0) + 1e-8)
    d = _deltas(c)
    return np.ascontiguousarray(np.hstack([c, d, _deltas(d)]))


# --- speech span and pitch --------------------------------------------------------------------


def _band_levels_db(energies: np.ndarray, sample_rate: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame levels (dB) over all mel bands and over the bands centred above HIGH_BAND_HZ."""
    mel_low = 2595.0 * np.log10(1.0 + MEL_LOW_HZ / 700.0)
    mel_high = 2595.0 * np.log10(1.0 + min(MEL_HIGH_HZ, sample_rate / 2) / 700.0)
    centres = np.linspace(mel_low, mel_high, N_MELS + 2)[1:-1]
    high = 700.0 * (10.0 ** (centres / 2595.0) - 1.0) >= HIGH_BAND_HZ

    def db(power: np.ndarray) -> np.ndarray:
        return 10.0 * np.log10(np.maximum(power, 1e-20))

    return db(energies.sum(axis=1)), db(energies[:, high].sum(axis=1))


def voiced_span(samples: np.ndarray, sample_rate: int = SAMPLE_RATE,
                source: str | None = None) -> tuple[float, float]:
    """Start and end (s) of the speech in ``samples``, by frame energy.

    Levels in dB above the noise floor (the 10th percentile of the frames), over all bands
    and over the bands above :data:`HIGH_BAND_HZ` (fricatives). The speech core runs from the
    first to the last run of :data:`VOICED_RUN` frames more than half-way from the floor to the
    speech level (99th percentile); it extends outward over the adjacent frames more than
    :data:`WEAK_SPEECH_DB` above the floor in either band (weak onsets and codas: f, s, h, a
    nasal's decay) as long as they follow without a gap.

    Raises
    ------
    AlignmentError
        When the audio is silent or has no speech above its noise (naming ``source``).
    """
    x = np.asarray(samples, np.float32)
    peak_amplitude = float(np.max(np.abs(x))) if len(x) else 0.0
    full, high = _band_levels_db(mel_energies(x, sample_rate), sample_rate)
    floor, peak = np.percentile(full, 10), np.percentile(full, 99)
    if peak_amplitude < 1e-4 or peak - floor < 10.0:
        what = "silent" if peak_amplitude < 1e-4 else (
            f"without speech: its loudest frames are only {peak - floor:.0f} dB above its "
            "noise floor")
        raise AlignmentError(f"the audio is {what}; check the file and that its audio track "
                             "holds the speech", source)
    strong = full > floor + (peak - floor) / 2.0
    runs = np.convolve(strong.astype(int), np.ones(VOICED_RUN, int), mode="valid") == VOICED_RUN
    starts = np.flatnonzero(runs)
    first, last = int(starts[0]), int(starts[-1]) + VOICED_RUN - 1
    weak = (full > floor + WEAK_SPEECH_DB) | (high > np.percentile(high, 10) + WEAK_SPEECH_DB)
    while first > 0 and weak[first - 1]:
        first -= 1
    while last < len(weak) - 1 and weak[last + 1]:
        last += 1
    half = HOP_SECONDS / 2  # frame k is centred at k * hop: its edges are half a hop away
    return max(0.0, first * HOP_SECONDS - half), min(len(x) / sample_rate,
                                                      last * HOP_SECONDS + half)


def pause_frames(energies: np.ndarray, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """Frames (of :func:`mel_energies`) inside a pause of the speech: runs of at least
    :data:`PAUSE_RUN` frames within :data:`WEAK_SPEECH_DB` of the noise floor (the 10th
    percentile) in both the full and the high band (:func:`voiced_span`'s levels), through
    louder stretches of at most :data:`PAUSE_CLICK` frames (clicks).

    Returns
    -------
    ndarray of bool, shape (n_frames,)
    """
    full, high = _band_levels_db(energies, sample_rate)
    quiet = (full <= np.percentile(full, 10) + WEAK_SPEECH_DB) & (
        high <= np.percentile(high, 10) + WEAK_SPEECH_DB)
    loud = _runs(~quiet)
    for a, b in loud:
        if b - a <= PAUSE_CLICK and a > 0 and b < len(quiet):
            quiet[a:b] = True
    out = np.zeros(len(quiet), bool)
    for a, b in _runs(quiet):
        if b - a >= PAUSE_RUN:
            out[a:b] = True
    return out


def band_levels(energies: np.ndarray, sample_rate: int = SAMPLE_RATE
                ) -> tuple[np.ndarray, np.ndarray]:
    """Frame levels (dB) of :func:`mel_energies` over all mel bands and over those above
    :data:`HIGH_BAND_HZ` (fricatives): :func:`voiced_span`'s and :func:`pause_frames`'
    levels."""
    return _band_levels_db(energies, sample_rate)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def speaker_pitch(samples: np.ndarray, sample_rate: int = SAMPLE_RATE) -> float | None:
    """Median fundamental frequency (Hz) of the loudest 30 % of 40 ms frames, by normalised
    autocorrelation (a peak above 0.5 between 60 and 400 Hz); None when no frame is voiced."""
    x = np.asarray(samples, np.float64)
    win, hop = round(0.040 * sample_rate), round(HOP_SECONDS * sample_rate)
    if len(x) < win:
        return None
    frames = np.lib.stride_tricks.sliding_window_view(x, win)[::hop]  # a view: no copy
    means = frames.mean(axis=1)
    energy = np.einsum("ij,ij->i", frames, frames) - win * means * means  # of frame - mean
    loud = np.flatnonzero(energy >= np.percentile(energy, 70))
    if not len(loud) or not energy.max() > 0:
        return None
    if len(loud) > PITCH_FRAMES:  # a long recording: evenly spread frames are enough
        loud = loud[np.linspace(0, len(loud) - 1, PITCH_FRAMES).astype(np.int64)]
    loud = frames[loud] - means[loud, None]
    autocorrelation = np.fft.irfft(np.abs(np.fft.rfft(loud, n=2 * win, axis=1)) ** 2,
                                   axis=1)[:, :win]
    autocorrelation /= np.maximum(autocorrelation[:, :1], 1e-20)
    shortest, longest = int(sample_rate / 400), int(sample_rate / 60)
    lags = shortest + np.argmax(autocorrelation[:, shortest:longest], axis=1)
    voiced = autocorrelation[np.arange(len(lags)), lags] > 0.5
    return float(np.median(sample_rate / lags[voiced])) if voiced.any() else None


def voice_variant(pitch_hz: float | None) -> str:
    """The espeak-ng variant for a speaker of median pitch ``pitch_hz`` ("": the plain voice)."""
    return FEMALE_VARIANT if pitch_hz is not None and pitch_hz > FEMALE_PITCH_HZ else ""


__all__ = [
    "FEMALE_PITCH_HZ",
    "FEMALE_VARIANT",
    "HIGH_BAND_HZ",
    "HMM_HOP_SECONDS",
    "HOP_SECONDS",
    "MEL_FLOOR_DB",
    "MEL_HIGH_HZ",
    "MEL_LOW_HZ",
    "N_CEPSTRA",
    "N_FFT",
    "N_MELS",
    "SAMPLE_RATE",
    "VOICED_RUN",
    "WEAK_SPEECH_DB",
    "WINDOW_SECONDS",
    "Audio",
    "alignment_features",
    "analysis_samples",
    "band_levels",
    "cepstra",
    "hmm_features",
    "load_audio",
    "match_noise",
    "mel_energies",
    "mel_filterbank",
    "mfcc",
    "speaker_pitch",
    "voice_variant",
    "voiced_span",
]
