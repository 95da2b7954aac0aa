"""The built-in aligner: recording + transcript → timed units (DESIGN.md §1, §3, §8).

For English, the first pass is PocketSphinx's forced alignment with CMU's speaker-independent
en-us model, shipped in the ``pocketsphinx`` wheel (:func:`sphinx_align`; our units are CMU's
phones, each word given with our front end's pronunciation). It inserts an optional silence
between every two words, and on held-out GRID clips it beats the two stages below (85 % of
the word boundaries within 40 ms against 65 % on one clip, 80 % on 29 clips together), so its
alignment is kept as it is, but for the boundaries between pauses and words, moved onto the
edge of the speech in the audio (:func:`refine_pause_edges`, :func:`speech_onset`), and every
word boundary then moved by a shift fitted per class of phone pair on GRID's tuning clips
(:func:`shift_word_boundaries`); where it finds none, and for Mandarin, the two stages run.
Every recording is first checked to fit its transcript (:func:`check_fits`).

Two stages. First the transcript is spoken by espeak-ng (:func:`unitsel.speech.espeak.speak`),
whose units' times are known, and the synthetic and the real speech are matched frame by frame
with dynamic time warping: every unit boundary is carried from the synthetic clock to the real
one (the classic synthesis-based aligner, as in aeneas, in our unit inventory). Then the
boundaries are refined by a small HMM trained on the recordings being aligned (Viterbi
training, as a forced aligner trained on its data does): the synthetic voice gets the order and
rough place of the units right, the speaker's own unit models put the boundaries where this
speaker's sounds change.

Stage 1: DTW against synthetic speech (:func:`dtw_align`)
    1. **Audio**: the first audio stream of any file FFmpeg reads (wav, mp3, mp4, mpg, ...),
       decoded with PyAV (:class:`unitsel.media.audio.AudioFile`) and resampled to 16 kHz
       mono. Times are on the recording's clock: for a video, 0 is the first video frame (the
       audio stream's start offset is applied), so the alignment fits the frames the corpus
       builder reads.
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
    7. **Pauses** the transcript does not mark: quiet runs of the recording of at least
       :data:`PAUSE_RUN` frames (:func:`pause_frames`, through clicks) are held through by a
       synthetic frame at :data:`PAUSE_WEIGHT` of the cost, then each becomes a ``sil`` unit at
       the word boundary nearest to it (:func:`place_pauses`).

Stage 2: speaker adaptation (:func:`adapt_alignments`)
    A left-to-right HMM with :data:`STATES_PER_UNIT` diagonal-Gaussian states per unit over
    MFCCs c0–c12 with deltas and delta-deltas: models per label and state estimated from the
    current alignments of all the recordings given together (smoothed toward their unit kind's,
    so rare labels borrow strength), every recording re-aligned by Viterbi inside a window
    around its previous alignment, repeated until the alignments settle. One recording adapts
    to itself; several recordings of one speaker (:func:`align_many`, ``corpus-tools align`` with
    several pairs) adapt far better, as they share the models. Between every two words the
    chain has an optional pause (:func:`with_optional_pauses`, as MFA's and HTK's optional
    silence): entered at :data:`OPTIONAL_PAUSE`, kept when it lasts
    :data:`MIN_PAUSE_SECONDS`; the transcript's own pauses are preferred, skipped at
    :data:`SKIP_MARKED_PAUSE`.

Every unit lasts at least :data:`MIN_UNIT_SECONDS`; the units tile the audio from 0 to its end.

The transcript argument of :func:`align` and of ``corpus-tools align`` is a text file when a
file of that name exists, else the text itself; a string that looks like a file name (no spaces,
a path separator or a ``.txt``-like suffix) but names no file is an error rather than words.

Evaluation: ``benchmarks/bench_align.py`` (GRID word boundaries, charsiu initial/final
boundaries, a naive baseline and the speed).

Modules (every public name is also importable from :mod:`corpus_tools.aligner`):

:mod:`~corpus_tools.aligner.transcript`
    The transcript (:func:`read_transcript`) and units retimed into an alignment.
:mod:`~corpus_tools.aligner.features`
    Decoded audio (:func:`load_audio`), MFCCs, the speech span and the speaker's pitch.
:mod:`~corpus_tools.aligner.dtw`
    Stage 1: the banded DTW (:func:`dtw_path`) and :func:`dtw_align`.
:mod:`~corpus_tools.aligner.hmm`
    Stage 2: :func:`adapt_alignments`.
:mod:`~corpus_tools.aligner.sphinx`
    English first pass: :func:`sphinx_align`.
:mod:`~corpus_tools.aligner.calibration`
    Its word boundaries' shifts per class: :func:`shift_word_boundaries`.
:mod:`~corpus_tools.aligner.api`
    :func:`align`, :func:`align_many`, :func:`align_audio`, :func:`even_alignment`.
:mod:`~corpus_tools.cli.align`
    ``corpus-tools align``.
"""

from __future__ import annotations

from corpus_tools.aligner.api import align, align_audio, align_many, even_alignment
from corpus_tools.aligner.calibration import (
    BOUNDARY_SHIFTS,
    MAX_SHIFT,
    MIN_GAIN,
    PHONE_CLASSES,
    SHIFT_STEP,
    boundary_class,
    shift_word_boundaries,
    word_boundaries,
)
from corpus_tools.aligner.dtw import (
    BAND_FRACTION,
    BAND_MIN_FRAMES,
    COARSE_FACTOR,
    DIAGONAL_WEIGHT,
    EDGE_MARGIN,
    FINE_RADIUS,
    MAX_DIRECT_CELLS,
    MAX_LENGTH_RATIO,
    PAUSE_REACH,
    PAUSE_WEIGHT,
    RATE_TOLERANCE,
    check_fits,
    dtw_align,
    dtw_path,
    frame_map,
    pause_runs,
    place_pauses,
)
from corpus_tools.aligner.features import (
    FEMALE_PITCH_HZ,
    FEMALE_VARIANT,
    HIGH_BAND_HZ,
    HMM_HOP_SECONDS,
    HOP_SECONDS,
    MEL_FLOOR_DB,
    MEL_HIGH_HZ,
    MEL_LOW_HZ,
    N_CEPSTRA,
    N_FFT,
    N_MELS,
    SAMPLE_RATE,
    VOICED_RUN,
    WEAK_SPEECH_DB,
    WINDOW_SECONDS,
    Audio,
    alignment_features,
    analysis_samples,
    band_levels,
    cepstra,
    hmm_features,
    load_audio,
    match_noise,
    mel_energies,
    mel_filterbank,
    mfcc,
    speaker_pitch,
    voice_variant,
    voiced_span,
)
from corpus_tools.aligner.hmm import (
    ADAPT_CONVERGED,
    ADAPT_ITERATIONS,
    ADAPT_RADIUS,
    MIN_PAUSE_SECONDS,
    OPTIONAL_PAUSE,
    PRIOR_FRAMES,
    SKIP_MARKED_PAUSE,
    STATES_PER_UNIT,
    VARIANCE_FLOOR,
    adapt_alignments,
    with_optional_pauses,
)
from corpus_tools.aligner.sphinx import (
    CODA_DB,
    CODA_REACH,
    EDGE_FLOOR_SECONDS,
    EDGE_GAP_FRAMES,
    EDGE_HOP_SECONDS,
    ONSET_DB,
    ONSET_GAP,
    ONSET_LEAD,
    ONSET_REACH,
    ONSET_RUN,
    ONSET_SEARCH,
    ONSET_SOUND_DB,
    ONSET_SOUND_REACH,
    ONSET_SPEECH_DB,
    SPHINX_HOP_SECONDS,
    SPHINX_MIN_PAUSE,
    SPHINX_TOPN,
    STOP_ONSETS,
    refine_pause_edges,
    speech_onset,
    sphinx_align,
    sphinx_available,
)
from corpus_tools.aligner.transcript import (
    MIN_UNIT_SECONDS,
    LetterNames,
    read_transcript,
    retime,
    tidy_bounds,
)

__all__ = [
    "ADAPT_CONVERGED",
    "ADAPT_ITERATIONS",
    "ADAPT_RADIUS",
    "BAND_FRACTION",
    "BAND_MIN_FRAMES",
    "BOUNDARY_SHIFTS",
    "COARSE_FACTOR",
    "CODA_DB",
    "CODA_REACH",
    "DIAGONAL_WEIGHT",
    "EDGE_FLOOR_SECONDS",
    "EDGE_GAP_FRAMES",
    "EDGE_HOP_SECONDS",
    "EDGE_MARGIN",
    "FEMALE_PITCH_HZ",
    "FEMALE_VARIANT",
    "FINE_RADIUS",
    "HIGH_BAND_HZ",
    "HMM_HOP_SECONDS",
    "HOP_SECONDS",
    "MAX_DIRECT_CELLS",
    "MAX_LENGTH_RATIO",
    "MAX_SHIFT",
    "MEL_FLOOR_DB",
    "MEL_HIGH_HZ",
    "MEL_LOW_HZ",
    "MIN_GAIN",
    "MIN_PAUSE_SECONDS",
    "MIN_UNIT_SECONDS",
    "N_CEPSTRA",
    "N_FFT",
    "N_MELS",
    "ONSET_DB",
    "ONSET_GAP",
    "ONSET_LEAD",
    "ONSET_REACH",
    "ONSET_RUN",
    "ONSET_SEARCH",
    "ONSET_SOUND_DB",
    "ONSET_SOUND_REACH",
    "ONSET_SPEECH_DB",
    "OPTIONAL_PAUSE",
    "PAUSE_REACH",
    "PAUSE_WEIGHT",
    "PHONE_CLASSES",
    "PRIOR_FRAMES",
    "RATE_TOLERANCE",
    "SAMPLE_RATE",
    "SHIFT_STEP",
    "SKIP_MARKED_PAUSE",
    "SPHINX_HOP_SECONDS",
    "SPHINX_MIN_PAUSE",
    "SPHINX_TOPN",
    "STATES_PER_UNIT",
    "STOP_ONSETS",
    "VARIANCE_FLOOR",
    "VOICED_RUN",
    "WEAK_SPEECH_DB",
    "WINDOW_SECONDS",
    "Audio",
    "LetterNames",
    "adapt_alignments",
    "align",
    "align_audio",
    "align_many",
    "alignment_features",
    "analysis_samples",
    "band_levels",
    "boundary_class",
    "cepstra",
    "check_fits",
    "dtw_align",
    "dtw_path",
    "even_alignment",
    "frame_map",
    "hmm_features",
    "load_audio",
    "match_noise",
    "mel_energies",
    "mel_filterbank",
    "mfcc",
    "pause_runs",
    "place_pauses",
    "read_transcript",
    "refine_pause_edges",
    "retime",
    "shift_word_boundaries",
    "speaker_pitch",
    "speech_onset",
    "sphinx_align",
    "sphinx_available",
    "tidy_bounds",
    "voice_variant",
    "voiced_span",
    "with_optional_pauses",
    "word_boundaries",
]
