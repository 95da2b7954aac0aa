"""The built-in aligner: recording + transcript → timed units (DESIGN.md §1, §3, §8).

Two stages. First the transcript is spoken by espeak-ng (:func:`unitsel.speech.espeak.speak`), whose
units' times are known, and the synthetic and the real speech are matched frame by frame with
dynamic time warping: every unit boundary is carried from the synthetic clock to the real one
(the classic synthesis-based aligner, as in aeneas, in our unit inventory). Then the boundaries
are refined by a small HMM trained on the recordings being aligned (Viterbi training, as a
forced aligner trained on its data does): the synthetic voice gets the order and rough place of
the units right, the speaker's own unit models put the boundaries where this speaker's sounds
change.

Stage 1: DTW against synthetic speech (:func:`dtw_align`)
    1. **Audio**: the first audio stream of any file FFmpeg reads (wav, mp3, mp4, mpg, ...),
       decoded with PyAV and resampled to 16 kHz mono. Times are on the recording's clock: for a
       video, 0 is the first video frame (the audio stream's start offset is applied), so the
       alignment fits the frames the corpus builder reads.
    2. **Speech span** by frame energy (:func:`voiced_span`): the ``sil`` units at the edges
       cover the audio before and after it.
    3. **Synthesis** at the speaking rate that makes espeak-ng's speech as long as the
       recording's (measured by speaking it once at rate 1); a transcript whose speech is more
       than :data:`MAX_LENGTH_RATIO` times longer or shorter than the recording's cannot be its
       transcript (:class:`~unitsel.errors.AlignmentError` with both durations). A speaker
       whose median pitch is above :data:`FEMALE_PITCH_HZ` is matched with a female espeak-ng
       voice (:data:`FEMALE_VARIANT`): formants of the other sex match badly.
    4. **Features**: MFCCs (25 ms Hamming windows every 10 ms, 40 mel bands, c1–c12; c0, the
       loudness, left out) normalised to zero mean and unit variance over the compared stretch,
       with their deltas. The synthetic mel energies are first given the recording's level and
       noise floor (:func:`match_noise`), so that pauses look alike. All written here in
       numpy/scipy rather than taken from librosa, which is not a dependency: an STFT, a mel
       filterbank and a DCT are a few lines.
    5. **DTW** (numba) of the speech with :data:`EDGE_MARGIN` of its surroundings, cosine
       distance, steps (1, 1), (1, 0), (0, 1) of equal weight, inside a Sakoe–Chiba band around
       the diagonal scaled by the length ratio; long inputs go coarse to fine (a pass over
       frames averaged in fours inside the band, then a full-resolution pass in a window of
       :data:`FINE_RADIUS` frames around it), so time and memory grow linearly with the length.
    6. **Boundaries**: each synthetic boundary is mapped through the path (the mean real frame
       matched to each synthetic frame, interpolated between frames).

Stage 2: speaker adaptation (:func:`adapt_alignments`)
    A left-to-right HMM with :data:`STATES_PER_UNIT` diagonal-Gaussian states per unit over
    MFCCs c0–c12 with deltas and delta-deltas: models per label and state estimated from the
    current alignments of all the recordings given together (smoothed toward their unit kind's,
    so rare labels borrow strength), every recording re-aligned by Viterbi inside a window
    around its previous alignment, repeated until the alignments settle. One recording adapts
    to itself; several recordings of one speaker (:func:`align_many`, ``corpus-tools align`` with
    several pairs) adapt far better, as they share the models.

Every unit lasts at least :data:`MIN_UNIT_SECONDS`; the units tile the audio from 0 to its end.

The transcript argument of :func:`align` and of ``corpus-tools align`` is a text file when a
file of that name exists, else the text itself; a string that looks like a file name (no spaces,
a path separator or a ``.txt``-like suffix) but names no file is an error rather than words.

Evaluation: ``benchmarks/bench_align.py`` (GRID word boundaries, charsiu initial/final
boundaries, a naive baseline and the speed).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
from scipy.fft import dct, rfft
from scipy.signal import resample_poly

from unitsel.errors import AlignmentError, PronunciationError, TextError
from unitsel.speech.espeak import (
    DEFAULT_WPM,
    MAX_WPM,
    MIN_WPM,
    Speech,
    enforce_min_durations,
    speak,
    target_units,
)
from unitsel.text.inventory import SIL, get_language
from unitsel.text.utterance import TimedUnit, Utterance, Word

LetterNames = Mapping[str, Sequence[str]]

# --- analysis ---------------------------------------------------------------------------------
#: Analysis sample rate (Hz) and frame layout (s).
SAMPLE_RATE = 16000
HOP_SECONDS = 0.010
WINDOW_SECONDS = 0.025
N_FFT = 512
N_MELS = 40
N_CEPSTRA = 13  # c0..c12
MEL_LOW_HZ, MEL_HIGH_HZ = 60.0, 7600.0
#: Mel energies are floored this far below the loudest band of the signal (dB).
MEL_FLOOR_DB = 60.0

# --- speech span ------------------------------------------------------------------------------
#: Frames this far above the noise floor (dB), next to the speech, still belong to it.
WEAK_SPEECH_DB = 8.0
#: Lower edge of the band whose level finds fricatives (Hz).
HIGH_BAND_HZ = 3000.0
#: Loud frames must come in runs at least this long (frames) to count as speech.
VOICED_RUN = 3

# --- stage 1: DTW against synthetic speech ----------------------------------------------------
#: A transcript whose synthetic speech is this many times longer or shorter than the speech in
#: the recording is rejected.
MAX_LENGTH_RATIO = 3.0
#: The synthetic speech is re-spoken at a matching rate when its length is off by more than this.
RATE_TOLERANCE = 0.08
#: The espeak-ng variant spoken for a speaker whose median pitch is above FEMALE_PITCH_HZ.
FEMALE_VARIANT = "f3"
FEMALE_PITCH_HZ = 165.0
#: Silence around the speech included in the DTW (s).
EDGE_MARGIN = 0.25
#: Sakoe–Chiba band half-width: this fraction of the longer sequence, at least BAND_MIN_FRAMES.
BAND_FRACTION = 0.15
BAND_MIN_FRAMES = 150
#: Weight of a diagonal step's cost: 1 makes a diagonal move cheaper than a horizontal plus a
#: vertical one, which keeps the path near the diagonal where the features are ambiguous.
DIAGONAL_WEIGHT = 1.0
#: Above this many cells the banded DTW goes coarse to fine.
MAX_DIRECT_CELLS = 4_000_000
COARSE_FACTOR = 4
FINE_RADIUS = 12

# --- stage 2: speaker adaptation --------------------------------------------------------------
#: Left-to-right states per unit (a unit lasts at least this many frames).
STATES_PER_UNIT = 3
#: Frame step of the HMM (s).
HMM_HOP_SECONDS = 0.010
#: Re-estimation rounds (fewer when the alignments stop changing).
ADAPT_ITERATIONS = 8
#: Stop when fewer than this share of the frames change state in a round.
ADAPT_CONVERGED = 0.002
#: Pseudo-frames of the unit kind's model mixed into each label's estimate (MAP smoothing).
PRIOR_FRAMES = 8.0
#: Floor of a state's variance (the features have unit variance per recording).
VARIANCE_FLOOR = 0.02
#: A unit may move this far (s) from where the previous round put it.
ADAPT_RADIUS = 0.30

#: Shortest unit of an alignment (s).
MIN_UNIT_SECONDS = 0.010

_PATHLIKE_SUFFIXES = frozenset({".txt", ".text", ".lab", ".trn", ".transcript", ".md"})


# --- inputs -----------------------------------------------------------------------------------


def read_transcript(transcript: str | Path) -> tuple[str, str | None]:
    """The transcript's text and the file it came from (None when ``transcript`` is the text).

    A :class:`~pathlib.Path`, or a string naming an existing file, is read (UTF-8, or UTF-16
    with a byte-order mark); a string without spaces that has a path separator or a
    ``.txt``-like suffix must name a file; any other string is the text itself.

    Raises
    ------
    TextError
        For a missing, unreadable or empty transcript file.
    """
    if isinstance(transcript, Path):
        path = transcript
    else:
        text = str(transcript)
        short = len(text) < 4096 and "\n" not in text
        looks_like_path = short and not any(c.isspace() for c in text) and (
            "/" in text or "\\" in text or Path(text).suffix.lower() in _PATHLIKE_SUFFIXES)
        try:
            exists = short and bool(text.strip()) and Path(text).is_file()
        except (OSError, ValueError):
            exists = False
        if not (exists or looks_like_path):
            return text, None
        path = Path(text)
    if not path.is_file():
        raise TextError(f"{path}: no such transcript file; give the file's path, or the "
                        "transcript's text itself")
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise TextError(f"{path}: cannot read the transcript ({error.strerror or error})"
                        ) from None
    try:
        utf16 = raw.startswith((b"\xff\xfe", b"\xfe\xff"))
        text = raw.decode("utf-16") if utf16 else raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise TextError(f"{path}: the transcript is not UTF-8 (or UTF-16) text; save it as "
                        "UTF-8") from None
    if not text.strip():
        raise TextError(f"{path}: the transcript file is empty")
    return text, str(path)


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


def _resampled(audio: Audio) -> np.ndarray:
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
    frames = _frames(emphasised, sample_rate, hop_seconds) * np.hamming(
        round(WINDOW_SECONDS * sample_rate))
    power = np.abs(rfft(frames, n=N_FFT, axis=1)) ** 2
    return power @ mel_filterbank(sample_rate).T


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


def speaker_pitch(samples: np.ndarray, sample_rate: int = SAMPLE_RATE) -> float | None:
    """Median fundamental frequency (Hz) of the loudest 30 % of 40 ms frames, by normalised
    autocorrelation (a peak above 0.5 between 60 and 400 Hz); None when no frame is voiced."""
    x = np.asarray(samples, np.float64)
    win, hop = round(0.040 * sample_rate), round(HOP_SECONDS * sample_rate)
    if len(x) < win:
        return None
    frames = np.lib.stride_tricks.sliding_window_view(x, win)[::hop]
    frames = frames - frames.mean(axis=1, keepdims=True)
    energy = np.einsum("ij,ij->i", frames, frames)
    loud = frames[energy >= np.percentile(energy, 70)]
    if not len(loud) or not energy.max() > 0:
        return None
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


# --- dynamic time warping ---------------------------------------------------------------------


@numba.njit(cache=True)
def _windowed_dtw(x, y, lo, hi, diagonal_weight):  # pragma: no cover - compiled
    """DTW of x (n, d) against y (m, d), rows of unit length, cosine distance, with row i
    restricted to columns lo[i] <= j < hi[i]; steps (1, 1) (cost times ``diagonal_weight``),
    (1, 0) and (0, 1). Returns the path as (i, j) arrays."""
    n, m, d = x.shape[0], y.shape[0], x.shape[1]
    width = 0
    for i in range(n):
        width = max(width, hi[i] - lo[i])
    steps = np.full((n, width), -1, np.int8)  # 0 diagonal, 1 from (i-1, j), 2 from (i, j-1)
    previous = np.full(width, np.inf)
    current = np.full(width, np.inf)
    for i in range(n):
        current[:] = np.inf
        for j in range(lo[i], hi[i]):
            cost = 1.0  # cosine distance of unit-length rows
            for k in range(d):
                cost -= x[i, k] * y[j, k]
            if i == 0 and j == 0:
                current[0] = cost
                steps[0, 0] = 0
                continue
            best = np.inf
            step = -1
            if i > 0 and lo[i - 1] <= j - 1 < hi[i - 1]:
                value = previous[j - 1 - lo[i - 1]] + diagonal_weight * cost
                if value < best:
                    best, step = value, 0
            if i > 0 and lo[i - 1] <= j < hi[i - 1]:
                value = previous[j - lo[i - 1]] + cost
                if value < best:
                    best, step = value, 1
            if j > lo[i]:
                value = current[j - 1 - lo[i]] + cost
                if value < best:
                    best, step = value, 2
            current[j - lo[i]] = best
            steps[i, j - lo[i]] = step
        previous, current = current, previous
    path_i = np.empty(n + m, np.int64)
    path_j = np.empty(n + m, np.int64)
    i, j, count = n - 1, m - 1, 0
    while True:
        path_i[count], path_j[count] = i, j
        count += 1
        if i == 0 and j == 0:
            break
        step = steps[i, j - lo[i]]
        if step == 0:
            i, j = i - 1, j - 1
        elif step == 1:
            i -= 1
        elif step == 2:
            j -= 1
        else:
            break  # unreachable cell: cannot happen with a connected window
    return path_i[:count][::-1].copy(), path_j[:count][::-1].copy()


def _band(n: int, m: int, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Sakoe–Chiba window: ±radius columns around the diagonal scaled by m / n."""
    centre = np.arange(n) * ((m - 1) / max(n - 1, 1))
    lo = np.clip(np.floor(centre - radius), 0, m - 1).astype(np.int64)
    hi = np.clip(np.ceil(centre + radius) + 1, 1, m).astype(np.int64)
    lo[0], hi[-1] = 0, m
    return lo, hi


def _window_around(path_i: np.ndarray, path_j: np.ndarray, n: int, m: int, factor: int,
                   radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Full-resolution window: the coarse path's cells scaled by ``factor``, widened by
    ``radius`` frames."""
    lo = np.full(n, m, np.int64)
    hi = np.zeros(n, np.int64)
    for ci, cj in zip(path_i, path_j, strict=True):
        r0, r1 = ci * factor, min(n, (ci + 1) * factor)
        c0, c1 = cj * factor, min(m, (cj + 1) * factor)
        lo[r0:r1] = np.minimum(lo[r0:r1], c0)
        hi[r0:r1] = np.maximum(hi[r0:r1], c1)
    lo = np.maximum(0, lo - radius)
    hi = np.minimum(m, hi + radius)
    lo = np.minimum.accumulate(lo[::-1])[::-1]  # non-decreasing from the right
    hi = np.maximum.accumulate(hi)
    lo[0], hi[-1] = 0, m
    return lo, hi


def _average_frames(features: np.ndarray, factor: int) -> np.ndarray:
    n = math.ceil(len(features) / factor)
    padded = np.pad(features, ((0, n * factor - len(features)), (0, 0)), mode="edge")
    return np.ascontiguousarray(padded.reshape(n, factor, -1).mean(axis=1))


def _unit_rows(features: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(features, axis=1, keepdims=True)
    return np.ascontiguousarray(features / np.maximum(norms, 1e-12), dtype=np.float64)


def dtw_path(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Warping path between feature sequences ``x`` (n, d) and ``y`` (m, d).

    A Sakoe–Chiba band of ±max(:data:`BAND_MIN_FRAMES`, :data:`BAND_FRACTION` · max(n, m))
    frames around the diagonal scaled by m / n; above :data:`MAX_DIRECT_CELLS` cells, coarse to
    fine (see the module docstring).

    Returns
    -------
    path_i, path_j : ndarray of int
        Matched frame indices, both non-decreasing, from (0, 0) to (n - 1, m - 1).
    """
    x, y = _unit_rows(x), _unit_rows(y)
    n, m = len(x), len(y)
    radius = max(BAND_MIN_FRAMES, round(BAND_FRACTION * max(n, m)))
    if n * min(m, 2 * radius + 1) <= MAX_DIRECT_CELLS:
        lo, hi = _band(n, m, radius)
        return _windowed_dtw(x, y, lo, hi, DIAGONAL_WEIGHT)
    xc, yc = _average_frames(x, COARSE_FACTOR), _average_frames(y, COARSE_FACTOR)
    lo, hi = _band(len(xc), len(yc), max(BAND_MIN_FRAMES, math.ceil(radius / COARSE_FACTOR)))
    coarse_i, coarse_j = _windowed_dtw(_unit_rows(xc), _unit_rows(yc), lo, hi,
                                      DIAGONAL_WEIGHT)
    lo, hi = _window_around(coarse_i, coarse_j, n, m, COARSE_FACTOR, FINE_RADIUS)
    return _windowed_dtw(x, y, lo, hi, DIAGONAL_WEIGHT)


def _frame_map(path_i: np.ndarray, path_j: np.ndarray, n: int) -> np.ndarray:
    """For each x frame, the mean y frame matched to it."""
    sums = np.bincount(path_i, weights=path_j, minlength=n)
    counts = np.bincount(path_i, minlength=n)
    return sums / np.maximum(counts, 1)



# --- stage 1: DTW against synthetic speech ----------------------------------------------------


def _speech_span(utterance: Utterance) -> tuple[float, float]:
    """Start of the first and end of the last unit that is not ``sil``."""
    spoken = [u for u in utterance.units if u.label != SIL]
    return spoken[0].start, spoken[-1].end


def _clip_rate(rate: float) -> float:
    return min(max(rate, MIN_WPM / DEFAULT_WPM), MAX_WPM / DEFAULT_WPM)


def _matching_rate(text: str, lang: str, real_seconds: float, source: str | None,
                   letter_names: LetterNames | None) -> float:
    """The speaking rate at which espeak-ng's speech of ``text`` lasts ``real_seconds``.

    Raises
    ------
    AlignmentError
        When the two lengths differ by more than :data:`MAX_LENGTH_RATIO` times.
    """
    speech = speak(text, lang, letter_names=letter_names)
    start, end = _speech_span(speech.utterance)
    ratio = (end - start) / real_seconds
    if not 1 / MAX_LENGTH_RATIO <= ratio <= MAX_LENGTH_RATIO:
        relation = (f"{ratio:.1f} times as long" if ratio > 1
                    else f"{1 / ratio:.1f} times shorter")
        raise AlignmentError(
            f"the transcript cannot be this recording's: spoken, it lasts about "
            f"{end - start:.2f} s, but the speech in the audio lasts {real_seconds:.2f} s "
            f"({relation}); check that the transcript and the recording belong together",
            source)
    return 1.0 if abs(ratio - 1.0) <= RATE_TOLERANCE else _clip_rate(ratio)


def _warp_bounds(speech: Speech, real_cepstra: np.ndarray, real_mel: np.ndarray,
                 real_speech: np.ndarray, real_span: tuple[float, float],
                 total: float) -> np.ndarray:
    """The synthetic units' boundaries carried onto the recording by DTW (s; first 0, last
    ``total``)."""
    synthetic = resample_poly(speech.samples, SAMPLE_RATE, speech.sample_rate).astype(np.float32)
    syn_start, syn_end = _speech_span(speech.utterance)
    real_start, real_end = real_span
    r0 = round((real_start - min(EDGE_MARGIN, real_start)) / HOP_SECONDS)
    r1 = round((real_end + min(EDGE_MARGIN, total - real_end)) / HOP_SECONDS)
    s0 = round((syn_start - min(EDGE_MARGIN, syn_start)) / HOP_SECONDS)
    s1 = round((syn_end + min(EDGE_MARGIN, speech.duration - syn_end)) / HOP_SECONDS)
    syn_cepstra = cepstra(match_noise(mel_energies(synthetic, SAMPLE_RATE), real_mel,
                                      real_speech))
    r1, s1 = min(r1, len(real_cepstra)), min(s1, len(syn_cepstra))
    x = alignment_features(syn_cepstra[s0:s1])
    y = alignment_features(real_cepstra[r0:r1])
    path_i, path_j = dtw_path(x, y)
    frame_map = _frame_map(path_i, path_j, len(x))
    syn_frames = np.array([u.start / HOP_SECONDS - s0 for u in speech.utterance.units[1:]])
    real_frames = np.interp(syn_frames, np.arange(len(x)), frame_map)
    return np.concatenate([[0.0], (r0 + real_frames) * HOP_SECONDS, [total]])


def _retimed(template: Utterance, bounds: np.ndarray, source: str | None) -> Utterance:
    """``template``'s units and words with unit k spanning bounds[k]..bounds[k + 1]."""
    units = tuple(TimedUnit(u.label, u.kind, u.viseme, float(a), float(b), u.tone, u.word)
                  for u, a, b in zip(template.units, bounds[:-1], bounds[1:], strict=True))
    words = []
    for w, word in enumerate(template.words):
        mine = [u for u in units if u.word == w]
        start, end = (mine[0].start, mine[-1].end) if mine else (0.0, 0.0)
        words.append(Word(word.text, start, end, word.pronunciation))
    return Utterance(template.language, units, tuple(words), source)


def _tidy(bounds: np.ndarray, total: float) -> np.ndarray:
    """Boundaries (rounded to the microsecond) sorted into [0, total], first 0 and last
    ``total``, every unit at least :data:`MIN_UNIT_SECONDS`."""
    bounds = np.clip(np.maximum.accumulate(np.round(np.asarray(bounds, float), 6)), 0.0, total)
    bounds[0], bounds[-1] = 0.0, total
    return enforce_min_durations(bounds, MIN_UNIT_SECONDS)


def dtw_align(
    audio: Audio,
    text: str,
    lang: str,
    *,
    letter_names: LetterNames | None = None,
) -> Utterance:
    """Stage 1 alone: align ``text`` to ``audio`` by DTW against espeak-ng's speech.

    Parameters
    ----------
    audio : Audio
    text : str
    lang : {"zh", "en"}
    letter_names : mapping, optional
        English pronunciations of one-letter words
        (:data:`~unitsel.text.english.GRID_LETTER_NAMES` for GRID's "zed").

    Raises
    ------
    TextError, PronunciationError
        From the front end (text it cannot read, words it cannot pronounce).
    AlignmentError
        Silent audio, or a transcript that cannot fit it (both durations in the message).
    """
    inventory = get_language(lang)
    samples = _resampled(audio)
    if len(samples) < VOICED_RUN * HOP_SECONDS * SAMPLE_RATE:
        raise AlignmentError("the audio is too short to hold speech", audio.path)
    real_span = voiced_span(samples, SAMPLE_RATE, audio.path)
    total = len(samples) / SAMPLE_RATE
    rate = _matching_rate(text, inventory.code, real_span[1] - real_span[0], audio.path,
                          letter_names)
    real_mel = mel_energies(samples, SAMPLE_RATE)
    real_speech = np.zeros(len(real_mel), bool)
    real_speech[round(real_span[0] / HOP_SECONDS):round(real_span[1] / HOP_SECONDS)] = True
    variant = voice_variant(speaker_pitch(samples, SAMPLE_RATE))
    real_cepstra = cepstra(real_mel)
    speech = speak(text, inventory.code, rate=rate, letter_names=letter_names,
                   variant=variant or None)
    bounds = _warp_bounds(speech, real_cepstra, real_mel, real_speech, real_span, total)
    return _retimed(speech.utterance, _tidy(bounds, total), audio.path)


# --- stage 2: speaker adaptation --------------------------------------------------------------


@numba.njit(cache=True)
def _banded_viterbi(features, means, inv_vars, log_norms, lo, hi):  # pragma: no cover
    """Most likely state per frame of a left-to-right chain (stay or advance one state; start
    in state 0, end in the last), frame t restricted to states lo[t] <= s < hi[t]; Gaussian
    log-likelihoods with diagonal covariance. Returns -1s when no path fits the window."""
    n_frames, dim = features.shape
    n_states = means.shape[0]
    width = 0
    for t in range(n_frames):
        width = max(width, hi[t] - lo[t])
    advanced = np.zeros((n_frames, width), np.bool_)
    previous = np.full(width, -np.inf)
    current = np.full(width, -np.inf)
    for t in range(n_frames):
        current[:] = -np.inf
        for s in range(lo[t], hi[t]):
            if t == 0:
                if s != 0:
                    continue
                best = 0.0
            else:
                stay = -np.inf
                if lo[t - 1] <= s < hi[t - 1]:
                    stay = previous[s - lo[t - 1]]
                advance = -np.inf
                if s > 0 and lo[t - 1] <= s - 1 < hi[t - 1]:
                    advance = previous[s - 1 - lo[t - 1]]
                if advance > stay:
                    best = advance
                    advanced[t, s - lo[t]] = True
                else:
                    best = stay
                if best == -np.inf:
                    continue
            ll = log_norms[s]
            for k in range(dim):
                diff = features[t, k] - means[s, k]
                ll -= 0.5 * diff * diff * inv_vars[s, k]
            current[s - lo[t]] = best + ll
        previous, current = current, previous
    states = np.full(n_frames, -1, np.int64)
    last = n_states - 1
    if not (lo[n_frames - 1] <= last < hi[n_frames - 1]) or \
            previous[last - lo[n_frames - 1]] == -np.inf:
        return states
    s = last
    for t in range(n_frames - 1, -1, -1):
        states[t] = s
        if t > 0 and advanced[t, s - lo[t]]:
            s -= 1
    return states




def _frame_bounds(utterance: Utterance, n_frames: int) -> np.ndarray:
    """Unit boundaries as frame indices (unit k: frames b[k] <= t < b[k + 1]), every unit at
    least STATES_PER_UNIT frames when the frames allow."""
    bounds = np.array([0] + [round(u.start / HMM_HOP_SECONDS) for u in utterance.units[1:]]
                      + [n_frames], dtype=float)
    bounds = np.clip(bounds, 0, n_frames)
    if n_frames >= len(utterance.units) * STATES_PER_UNIT:
        bounds = enforce_min_durations(bounds, STATES_PER_UNIT)
    return np.round(bounds).astype(np.int64)


def _state_window(bounds: np.ndarray, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the chain states allowed: those of the units within ``radius`` frames."""
    n_units = len(bounds) - 1
    frames = np.arange(bounds[-1])
    first = np.searchsorted(bounds[1:] + radius, frames, side="right")  # ends after t - radius
    last = np.searchsorted(bounds[:-1] - radius, frames, side="right") - 1  # start <= t + r
    lo = np.clip(first, 0, n_units - 1) * STATES_PER_UNIT
    hi = (np.clip(last, 0, n_units - 1) + 1) * STATES_PER_UNIT
    lo[0], hi[-1] = 0, n_units * STATES_PER_UNIT
    return lo.astype(np.int64), np.maximum(hi, lo + 1).astype(np.int64)


def _initial_states(bounds: np.ndarray) -> np.ndarray:
    """Chain state per frame: each unit's frames split evenly among its states."""
    chain = np.empty(bounds[-1], np.int64)
    for k, (a, b) in enumerate(itertools.pairwise(bounds)):
        chain[a:b] = k * STATES_PER_UNIT + np.minimum(
            (np.arange(b - a) * STATES_PER_UNIT) // max(b - a, 1), STATES_PER_UNIT - 1)
    return chain


class _UnitModels:
    """Gaussian state models of the units, estimated from state alignments.

    Per (label, state) the mean and variance of its frames, smoothed toward the (unit kind,
    state) pool with :data:`PRIOR_FRAMES` pseudo-frames (the kind's pool toward all units'),
    variances floored at :data:`VARIANCE_FLOOR`.
    """

    def __init__(self, utterances: Sequence[Utterance], features: Sequence[np.ndarray],
                 states: Sequence[np.ndarray]):
        dim = features[0].shape[1]
        self._stats: dict[tuple[str, int], list] = {}
        for utterance, x, chain in zip(utterances, features, states, strict=True):
            keys = [(label, s) for unit in utterance.units
                    for label in (unit.label,) for s in range(STATES_PER_UNIT)]
            kinds = [(f"<{unit.kind.value}>", s) for unit in utterance.units
                     for s in range(STATES_PER_UNIT)]
            for state in np.unique(chain):
                rows = x[chain == state]
                for key in (keys[state], kinds[state], ("<all>", keys[state][1])):
                    acc = self._stats.setdefault(key, [0.0, np.zeros(dim), np.zeros(dim)])
                    acc[0] += len(rows)
                    acc[1] += rows.sum(axis=0)
                    acc[2] += np.einsum("ij,ij->j", rows, rows)
        self._dim = dim
        self._cache: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}

    def _moments(self, key: tuple[str, int], prior: tuple[np.ndarray, np.ndarray] | None):
        n, s1, s2 = self._stats.get(key, (0.0, np.zeros(self._dim), np.zeros(self._dim)))
        if prior is not None:
            mean_p, var_p = prior
            n = n + PRIOR_FRAMES
            s1 = s1 + PRIOR_FRAMES * mean_p
            s2 = s2 + PRIOR_FRAMES * (var_p + mean_p * mean_p)
        mean = s1 / max(n, 1e-9)
        return mean, np.maximum(s2 / max(n, 1e-9) - mean * mean, VARIANCE_FLOOR)

    def state(self, unit: TimedUnit, state: int) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance of one state of ``unit``."""
        key = (unit.label, state)
        if key not in self._cache:
            overall = self._moments(("<all>", state), None)
            kind = self._moments((f"<{unit.kind.value}>", state), overall)
            self._cache[key] = self._moments(key, kind)
        return self._cache[key]

    def chain(self, utterance: Utterance) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Means, inverse variances and log normalisers of an utterance's state chain."""
        pairs = [self.state(unit, s) for unit in utterance.units for s in range(STATES_PER_UNIT)]
        means = np.array([m for m, _ in pairs])
        variances = np.array([v for _, v in pairs])
        log_norms = -0.5 * np.sum(np.log(2.0 * np.pi * variances), axis=1)
        return np.ascontiguousarray(means), np.ascontiguousarray(1.0 / variances), log_norms


def adapt_alignments(
    utterances: Sequence[Utterance],
    features: Sequence[np.ndarray],
    iterations: int = ADAPT_ITERATIONS,
) -> list[Utterance]:
    """Stage 2: re-align recordings of one speaker with unit models trained on them.

    Viterbi training of the HMM described in the module docstring: estimate the models from
    the current alignments of all recordings, re-align each inside a window of
    :data:`ADAPT_RADIUS` around its previous alignment, repeat (at most ``iterations`` times).

    Parameters
    ----------
    utterances : sequence of Utterance
        Initial alignments (stage 1's), each tiling its recording.
    features : sequence of ndarray
        :func:`hmm_features` of each recording.
    iterations : int

    Returns
    -------
    list of Utterance
        The same units with new times; a recording too short to give each unit
        :data:`STATES_PER_UNIT` frames keeps its initial alignment.
    """
    if len(utterances) != len(features):
        raise ValueError(f"{len(utterances)} alignments but {len(features)} feature arrays")
    bounds = [_frame_bounds(u, len(x)) for u, x in zip(utterances, features, strict=True)]
    usable = [len(x) >= len(u.units) * STATES_PER_UNIT
              for u, x in zip(utterances, features, strict=True)]
    states = [_initial_states(b) for b in bounds]
    radius = round(ADAPT_RADIUS / HMM_HOP_SECONDS)
    for _ in range(iterations):
        trained = [k for k, ok in enumerate(usable) if ok]
        if not trained:
            break
        models = _UnitModels([utterances[k] for k in trained], [features[k] for k in trained],
                             [states[k] for k in trained])
        changed = frames = 0
        for k in trained:
            lo, hi = _state_window(bounds[k], radius)
            chain = _banded_viterbi(features[k], *models.chain(utterances[k]), lo, hi)
            if chain[0] < 0:  # no path inside the window: keep the previous alignment
                continue
            changed += int(np.count_nonzero(chain != states[k]))
            frames += len(chain)
            states[k] = chain
            starts = np.searchsorted(chain // STATES_PER_UNIT,
                                     np.arange(len(utterances[k].units)), side="left")
            bounds[k] = np.append(starts, len(chain)).astype(np.int64)
        if not frames or changed / frames < ADAPT_CONVERGED:
            break
    out = []
    for utterance, b, ok in zip(utterances, bounds, usable, strict=True):
        if not ok:
            out.append(utterance)
            continue
        # a boundary lies between the last frame of one unit and the first of the next, half a
        # hop before that frame's centre
        times = (b.astype(float) - 0.5) * HMM_HOP_SECONDS
        out.append(_retimed(utterance, _tidy(times, utterance.end), utterance.source))
    return out


# --- the aligner ------------------------------------------------------------------------------


def _with_source(error: TextError, source: str | None) -> TextError:
    """The front end's error with the transcript file named first."""
    if source is None:
        return error
    if isinstance(error, PronunciationError):
        return PronunciationError(f"{source}: {error}", error.words)
    return TextError(f"{source}: {error}")


def align_audio(
    audios: Sequence[Audio],
    texts: Sequence[str],
    lang: str,
    *,
    letter_names: LetterNames | None = None,
    adapt: bool = True,
    transcript_sources: Sequence[str | None] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[Utterance]:
    """Align decoded recordings of one speaker to their texts (both stages).

    Parameters
    ----------
    audios : sequence of Audio
    texts : sequence of str
        One transcript per recording.
    lang : {"zh", "en"}
    letter_names : mapping, optional
        See :func:`dtw_align`.
    adapt : bool
        Run stage 2 (speaker adaptation over all the recordings).
    transcript_sources : sequence of str or None, optional
        Where each text came from, for error messages.
    progress : callable, optional
        Called as ``progress(done, total)`` after each recording's stage 1.

    Raises
    ------
    TextError, PronunciationError, AlignmentError
        As :func:`align`; the message names the file at fault.
    """
    if len(audios) != len(texts):
        raise ValueError(f"{len(audios)} recordings but {len(texts)} transcripts")
    sources = list(transcript_sources or [None] * len(texts))
    first = []
    for n, (audio, text, source) in enumerate(zip(audios, texts, sources, strict=True)):
        try:
            first.append(dtw_align(audio, text, lang, letter_names=letter_names))
        except TextError as error:
            raise _with_source(error, source) from None
        if progress is not None:
            progress(n + 1, len(audios))
    if not adapt:
        return first
    features = [hmm_features(_resampled(audio), SAMPLE_RATE) for audio in audios]
    return adapt_alignments(first, features)


def align_many(
    pairs: Sequence[tuple[str | Path, str | Path]],
    lang: str,
    *,
    letter_names: LetterNames | None = None,
    adapt: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> list[Utterance]:
    """Align several recordings of one speaker, each to its transcript; the speaker adaptation
    (stage 2) shares its unit models across all of them, which is worth more the more speech
    they hold (a corpus's recordings together, rather than one by one).

    Parameters
    ----------
    pairs : sequence of (media, transcript)
        As the arguments of :func:`align`.
    lang, letter_names, adapt, progress
        See :func:`align_audio`.

    Returns
    -------
    list of Utterance
        One per pair, in order.
    """
    texts, sources, audios = [], [], []
    for _, transcript in pairs:
        text, source = read_transcript(transcript)
        texts.append(text)
        sources.append(source)
    for media, _ in pairs:
        audios.append(load_audio(media))
    return align_audio(audios, texts, lang, letter_names=letter_names, adapt=adapt,
                       transcript_sources=sources, progress=progress)


def align(
    media_path: str | Path,
    transcript: str | Path,
    lang: str,
    *,
    letter_names: LetterNames | None = None,
    adapt: bool = True,
) -> Utterance:
    """Time-align a transcript to the speech of a recording.

    Parameters
    ----------
    media_path : str or Path
        A wav (or any audio file FFmpeg reads) or a video with an audio track.
    transcript : str or Path
        A text file, or the text itself (see the module docstring).
    lang : {"zh", "en"}
    letter_names : mapping, optional
        English pronunciations of one-letter words
        (:data:`~unitsel.text.english.GRID_LETTER_NAMES` for GRID's "zed").
    adapt : bool
        Refine with unit models trained on this recording (stage 2).

    Returns
    -------
    Utterance
        One unit per target unit of the front end (the labels of
        :func:`~unitsel.text.text_to_utterance`), ``sil`` at both ends covering the
        silence before and after the speech, the units tiling the audio from 0 to its end, and
        the words with their times. ``source`` is the media file.

    Raises
    ------
    TextError, PronunciationError
        A missing or unreadable transcript file, text the front end cannot read, or words it
        cannot pronounce (all named).
    AlignmentError
        Unreadable or silent audio (naming the file), or a transcript that cannot fit it (with
        both durations).
    """
    return align_many([(media_path, transcript)], lang, letter_names=letter_names,
                      adapt=adapt)[0]


def even_alignment(
    audio: Audio,
    text: str,
    lang: str,
    *,
    letter_names: LetterNames | None = None,
) -> Utterance:
    """The naive baseline of the evaluation (DESIGN.md §8): the target units spread evenly
    between the start and end of the speech (:func:`voiced_span`), ``sil`` before and
    after."""
    samples = _resampled(audio)
    start, end = voiced_span(samples, SAMPLE_RATE, audio.path)
    template = target_units(text, lang, letter_names=letter_names)
    total = len(samples) / SAMPLE_RATE
    inner = len(template.units) - 2  # time_plan puts sil at both edges
    bounds = np.concatenate([[0.0], np.linspace(start, end, inner + 1), [total]])
    return _retimed(template, _tidy(bounds, total), audio.path)


__all__ = [
    "Audio",
    "adapt_alignments",
    "align",
    "align_audio",
    "align_many",
    "alignment_features",
    "dtw_align",
    "dtw_path",
    "even_alignment",
    "hmm_features",
    "load_audio",
    "match_noise",
    "mel_energies",
    "mel_filterbank",
    "mfcc",
    "read_transcript",
    "speaker_pitch",
    "voice_variant",
    "voiced_span",
]
