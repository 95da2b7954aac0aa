"""The demo corpus: recordings of the demo speaker, indexed like any recording (DESIGN.md §7).

``build_demo_corpus`` designs a script (:mod:`corpus_tools.design`, built-in pool), and for each
sentence

1. times its units: espeak-ng's speech when :mod:`unitsel.speech.espeak` is available (the audio and
   its timed units), else the duration model (:func:`unitsel.text.text_to_utterance`, no
   audio);
2. computes the DVM track of those units (:class:`unitsel.parametric.dvm.DynamicVisemeModel`, 25
   fps) and
   renders it with :class:`unitsel.parametric.demo_speaker.DemoSpeaker` (head motion and blinks
   seeded per
   recording);
3. writes ``demo_NNN.mp4`` (H.264 by :func:`unitsel.media.encode.encode_recording`, with AAC
   audio when there is speech), its ``demo_NNN.TextGrid``
   (:func:`unitsel.alignment.textgrid.write_textgrid`) and ``demo_NNN.lips.csv``: per frame
   the exact lip measurements of the landmarks the renderer moved
   (:func:`unitsel.parametric.mouth_geometry.ground_truth_lips`, canonical units) and the DVM
   parameters.

Then the recordings go through the normal indexer (:func:`corpus_tools.build.build_corpus`):
decoded, tracked by dlib, measured — so the corpus is a real one, and the ground-truth CSVs
check the indexer's measurements. (The renderer knows the landmarks it moved, so detection and
the predictor could be skipped; they are not: the corpus stays what the builder makes of any
video, and the predictor is a tenth of the indexing time at 512×512 — the Lanczos patch cut
and the decode are most of it.)

Speed
    The default script (:data:`DEFAULT_SENTENCES` sentences, seed 0) ships designed
    (``corpus_tools/data/demo_script_LANG.txt``, what :func:`corpus_tools.design.design_script`
    chooses from the built-in pool; a test checks it), which saves the ~20 s of running the
    front end over the 3000 sentences of the pool. With ``workers > 1`` one pool
    (:class:`corpus_tools.pool.MeasurePool`, its fork server preloaded with the demo speaker)
    renders the sentences and then measures the recordings; progress bars say which step runs,
    how far it is and the time left.

The recordings are kept in ``CORPUS.recordings/`` next to the corpus directory (a corpus refers
to its recordings by absolute path, and builds replace the corpus directory whole); rebuilding
the demo corpus replaces them.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import re
import shutil
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from unitsel.errors import UnitselError
from unitsel.text.utterance import Utterance

if TYPE_CHECKING:
    from corpus_tools.build import BuildResult

#: Sentences in a demo corpus by default, per language: ~3000–3600 frames (2–2.5 minutes of
#: speech; Mandarin's designed sentences are longer), built in under a minute on a 2-core
#: machine (README, the first run). 45 Mandarin sentences instead of 60 cover 806 instead of
#: 1011 (unit, context-class) combinations and articulate the same on the independent meter
#: (README).
DEFAULT_SENTENCES = {"zh": 45, "en": 60}
FPS = 25
#: x264 constant rate factor of the recordings (visually lossless for this content).
CRF = 18
#: x264 preset of the recordings: ``ultrafast`` encodes a 512×512 frame in 4.3 ms of CPU
#: against ``veryfast``'s 7.1 ms and decodes in 1.0 against 1.2 ms, at a higher PSNR at the same
#: CRF (43.0 against 41.0 dB re-encoding a demo recording) for files 4 times the size (31 MB
#: for the default Mandarin corpus): the encode was a third of rendering the demo corpus.
PRESET = "ultrafast"
#: Version of the demo speaker's look and motion (photo preparation, mesh, mouth, targets);
#: raised whenever its recordings change, so that cached demo corpora are rebuilt.
#: 2: native 512×512 frames, smoothed smile creases, perioral mesh, narrower rounding.
#: 3: the mouth corners' shadow is a crease along the lip line, not a round spot.
#: 4: no specks on nearly closed lips (mesh slivers take a map that does not magnify).
#: 5: each sentence's speech as espeak-ng speaks it from its initial state
#:    (:mod:`unitsel.speech.binding` loads the library afresh for every synthesis).
SPEAKER_VERSION = 5
#: The designed scripts' version (the built-in pools and the shipped scripts); a cached demo
#: corpus of another is rebuilt. 2: the English pool adds an everyday grammar
#: (:data:`corpus_tools.design.EVERYDAY_GRAMMAR`), so the English script holds every phone,
#: and "a" is the article in its sentences (:data:`unitsel.text.english.ARTICLE_A`).
SCRIPT_VERSION = 2

#: Where the designed default scripts are shipped (module docstring, Speed).
SHIPPED_SCRIPTS = Path(__file__).resolve().parent / "data"
#: The demo speaker's pool preloads this as well (:mod:`corpus_tools.demo_preload`).
DEMO_PRELOAD = "corpus_tools.demo_preload"

CSV_COLUMNS = ("frame", "time", "outer_height", "inner_height", "width", "jaw", "protrusion",
               "blink")


def recordings_folder(output: Path) -> Path:
    """Where the recordings of the demo corpus ``output`` are kept."""
    output = Path(output)
    return output.parent / f"{output.name}.recordings"


# --- one recording --------------------------------------------------------------------------


@dataclass(frozen=True)
class DemoRecording:
    """The files of one demo recording."""

    text: str
    video: Path
    alignment: Path
    ground_truth: Path
    n_frames: int
    has_audio: bool


def speech_available() -> bool:
    """Whether espeak-ng speech (``unitsel.speech.espeak.speak``) can be used."""
    try:
        from unitsel.speech import speak  # noqa: F401
    except ImportError:
        return False
    return True


TimedUnits = tuple[Utterance, np.ndarray | None, int | None]
"""A sentence's timed units and, with speech, its samples and their sample rate."""


def timed_units(text: str, language: str, use_speech: bool) -> TimedUnits:
    """The sentence's timed units and, with speech, its samples and sample rate."""
    if use_speech:
        from unitsel.speech import speak

        speech = speak(text, language)
        return speech.utterance, np.asarray(speech.samples, dtype=np.float32), speech.sample_rate
    from unitsel.text import text_to_utterance

    return text_to_utterance(text, language), None, None


def write_video(path: Path, frames: Iterable[np.ndarray], size: tuple[int, int], fps: int = FPS,
                samples: np.ndarray | None = None, sample_rate: int | None = None) -> int:
    """Encode RGB frames (streamed) as H.264 mp4 (x264 at :data:`CRF` and :data:`PRESET`),
    with AAC audio if given (:func:`unitsel.media.encode.encode_recording`).

    Returns the number of frames written.
    """
    from unitsel.media.encode import encode_recording

    return encode_recording(frames, path, size, fps, {"crf": str(CRF), "preset": PRESET},
                            samples, sample_rate)


def render_recording(text: str, stem: Path, language: str, seed: int, use_speech: bool,
                     speaker=None, model=None) -> DemoRecording:
    """Render one sentence of the demo speaker to ``STEM.mp4``, ``.TextGrid``, ``.lips.csv``."""
    from unitsel.alignment.textgrid import write_textgrid
    from unitsel.parametric.demo_speaker import DemoSpeaker
    from unitsel.parametric.dvm import DynamicVisemeModel
    from unitsel.parametric.mouth_geometry import ground_truth_lips

    speaker = speaker or DemoSpeaker()
    model = model or DynamicVisemeModel(language)
    utterance, samples, rate = timed_units(text, language, use_speech)
    track = model.track(utterance, fps=FPS)
    motion = speaker.motion(track.n_frames, track.fps, seed=seed)
    landmarks: list[np.ndarray] = []

    def frames() -> Iterable[np.ndarray]:
        for params, pose, blink in zip(track.values, motion.poses, motion.blinks, strict=True):
            image, points = speaker.frame(params, pose, blink)
            landmarks.append(points)
            yield image

    video = stem.with_suffix(".mp4")
    n = write_video(video, frames(), speaker.frame_size, FPS, samples, rate)
    alignment = stem.with_suffix(".TextGrid")
    write_textgrid(utterance, alignment)
    truth = stem.with_suffix(".lips.csv")
    lips = ground_truth_lips(np.array(landmarks)) if landmarks else np.zeros((0, 3))
    with truth.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(CSV_COLUMNS)
        for k in range(n):
            writer.writerow([k, f"{track.times[k]:.4f}", *(f"{v:.5f}" for v in lips[k]),
                             f"{track['jaw'][k]:.5f}", f"{track['protrusion'][k]:.5f}",
                             f"{motion.blinks[k]:.3f}"])
    return DemoRecording(text, video, alignment, truth, n, samples is not None)


@functools.cache
def _renderer(seed: int, language: str):
    """This process's demo speaker and DVM (made once per worker)."""
    from unitsel.parametric.demo_speaker import DemoSpeaker
    from unitsel.parametric.dvm import DynamicVisemeModel

    return DemoSpeaker(seed=seed), DynamicVisemeModel(language)


def render_job(text: str, stem: str, language: str, seed: int, use_speech: bool,
               speaker_seed: int) -> DemoRecording:
    """:func:`render_recording` with this process's speaker (a pool worker's job)."""
    speaker, model = _renderer(speaker_seed, language)
    return render_recording(text, Path(stem), language, seed, use_speech, speaker, model)


def render_recordings(texts: Sequence[str], folder: Path, language: str, seed: int,
                      use_speech: bool, pool=None, show_progress: bool = False,
                      log: Callable[[str], None] | None = None) -> list[DemoRecording]:
    """Render ``texts`` as ``folder/demo_NNN.*`` (on ``pool`` when given), in order, with a
    progress bar (sentences done, time left)."""
    log = log or (lambda message: None)
    jobs = [(text, str(folder / f"demo_{k:03d}"), language, seed * 100003 + k, use_speech,
             seed) for k, text in enumerate(texts)]
    from unitsel.progress import progress_bar

    bar = progress_bar("demo speaker: rendering", "sentence", len(jobs), enabled=show_progress)
    done = (pool.map(render_job, *zip(*jobs, strict=True)) if pool is not None
            else (render_job(*job) for job in jobs))
    recordings = []
    try:
        for recording in done:
            recordings.append(recording)
            log(f"rendered {recording.video.name}: {recording.text}")
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return recordings


def default_sentences(language: str) -> int:
    """How many sentences the demo corpus of ``language`` records by default."""
    return DEFAULT_SENTENCES[language]


def shipped_script(language: str, sentences: int, seed: int) -> list[str] | None:
    """The designed default script shipped with the package (module docstring, Speed), or
    None when the request is not the default one."""
    if sentences != DEFAULT_SENTENCES.get(language) or seed != 0:
        return None
    path = SHIPPED_SCRIPTS / f"demo_script_{language}.txt"
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError:
        return None
    lines = [line for line in lines if line.strip()]
    return lines if len(lines) == sentences else None


def read_ground_truth(path: str | Path) -> dict[str, np.ndarray]:
    """The columns of a ``.lips.csv`` file as arrays."""
    with Path(path).open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return {name: np.array([float(r[name]) for r in rows]) for name in CSV_COLUMNS}


# --- the corpus -----------------------------------------------------------------------------

_OURS = re.compile(r"^(script\.txt|demo_\d{3,}\.(mp4|TextGrid|lips\.csv))$")


def _clear_recordings(folder: Path) -> None:
    """Empty (or make) the recordings folder; refuse one holding files that are not ours."""
    if folder.exists():
        strangers = [p.name for p in folder.iterdir() if not _OURS.match(p.name)]
        if strangers or not folder.is_dir():
            raise UnitselError(
                f"{folder} exists and holds other files than demo recordings "
                f"({', '.join(sorted(strangers)[:3]) or 'it is a file'}); move it away or choose "
                "another corpus path")
        shutil.rmtree(folder)
    folder.mkdir()



@dataclass
class DemoCorpusResult:
    """What :func:`build_demo_corpus` made."""

    output: Path
    recordings_folder: Path
    recordings: list[DemoRecording]
    build: BuildResult
    coverage_summary: str
    speech: bool
    timings: dict[str, float] = field(default_factory=dict)


def build_demo_corpus(
    output: str | Path,
    language: str = "zh",
    sentences: int | None = None,
    seed: int = 0,
    workers: int = 1,
    speech: bool | None = None,
    show_progress: bool = False,
    texts: Iterable[str] | None = None,
    log: Callable[[str], None] | None = None,
) -> DemoCorpusResult:
    """Render and index a demo corpus (module docstring).

    Parameters
    ----------
    output : path
        The corpus directory; recordings go to :func:`recordings_folder` of it.
    language : {"zh", "en"}
    sentences : int, optional
        How many sentences the designed script has; default :func:`default_sentences`.
    seed : int
        Seeds the built-in pool, head motion and blinks.
    workers : int
        Processes that render the sentences and then measure the recordings (one pool).
    speech : bool, optional
        Use espeak-ng (timings and audio); default: when ``unitsel.speech.espeak`` is available.
    texts : iterable of str, optional
        Record these sentences instead of a designed script.
    """
    from corpus_tools.build import RecordingJob, build_corpus
    from corpus_tools.design import design_script
    from unitsel.text import get_language

    log = log or (lambda message: None)
    try:
        language = get_language(language).code
    except ValueError as error:
        raise UnitselError(str(error)) from None
    if sentences is None:
        sentences = default_sentences(language)
    if sentences < 1:
        raise UnitselError(f"--sentences must be at least 1, got {sentences}")
    output = Path(output)
    if not output.parent.is_dir():
        raise UnitselError(f"{output}: the folder {output.parent} does not exist")
    from unitsel.corpus import is_corpus

    if output.exists() and not is_corpus(output) and any(output.iterdir()):
        raise UnitselError(f"{output} exists and is not a unitsel corpus; choose another output "
                           "path (it is not replaced)")
    use_speech = speech_available() if speech is None else bool(speech)
    if use_speech and not speech_available():
        raise UnitselError("espeak-ng speech (unitsel.speech) is not available; build the demo "
                           "corpus without speech")
    timings: dict[str, float] = {}
    clock = time.perf_counter()
    folder = recordings_folder(output)
    _clear_recordings(folder)

    if texts is None and shipped_script(language, sentences, seed) is None:
        script = design_script("builtin", sentences, language, seed)
        chosen, summary = script.sentences, script.coverage.summary(per_label=False)
    else:
        from corpus_tools.design import coverage, make_candidates

        given = list(texts) if texts is not None else shipped_script(language, sentences, seed)
        candidates, skipped = make_candidates(given, language, "the given sentences")
        if skipped:
            raise UnitselError(skipped[0])
        chosen = [c.text for c in candidates]
        summary = coverage(candidates, range(len(candidates)), language).summary(False)
    timings["design"] = time.perf_counter() - clock

    (folder / "script.txt").write_text("".join(f"{s}\n" for s in chosen), encoding="utf-8")
    with contextlib.ExitStack() as stack:
        pool = None
        if workers > 1:
            from corpus_tools.pool import PRELOAD, MeasurePool

            pool = stack.enter_context(MeasurePool(workers, show_progress,
                                                   preload=(PRELOAD, DEMO_PRELOAD)))
        tick = time.perf_counter()
        recordings = render_recordings(chosen, folder, language, seed, use_speech, pool,
                                       show_progress, log)
        timings["render"] = time.perf_counter() - tick

        tick = time.perf_counter()
        jobs = [RecordingJob(r.video, r.alignment) for r in recordings]
        result = build_corpus(jobs, language, output, workers=workers,
                              show_progress=show_progress, log=log, measurer=pool)
        timings["index"] = time.perf_counter() - tick
    timings["total"] = time.perf_counter() - clock
    return DemoCorpusResult(output, folder, recordings, result, summary, use_speech, timings)


__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_SENTENCES",
    "SCRIPT_VERSION",
    "SPEAKER_VERSION",
    "DemoCorpusResult",
    "DemoRecording",
    "build_demo_corpus",
    "default_sentences",
    "read_ground_truth",
    "recordings_folder",
    "render_job",
    "render_recording",
    "render_recordings",
    "shipped_script",
    "speech_available",
    "write_video",
]
