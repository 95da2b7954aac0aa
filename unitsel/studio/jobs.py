"""The work behind the studio's API: one synthesis request read and checked, rendered one at a
time, and answered as JSON with the files it wrote (the server is :mod:`unitsel.studio.server`).

A request (:func:`read_request`) is a text (with ``lang``, ``rate``, ``speech``) or an uploaded
alignment with its audio, plus the search's ``alpha`` and ``beta``. :class:`Studio` owns the
corpus, one :class:`~unitsel.synthesizer.Synthesizer` (its background is chosen once) and the
temporary folder every answer's files live in; :meth:`Studio.synthesize` renders the mp4 and
writes every cue format of :mod:`unitsel.export`, and :meth:`Studio.answer` describes the
result: the target units, the selection (VD, TG, SD, joins, backoffs, each clip's recording and
frames) and the lip tracks the page plots.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from unitsel.errors import UnitselError, quote
from unitsel.export import EXPORTERS, CueOptions
from unitsel.files import write_atomically

#: Longest text one request may ask for (characters); longer ones are refused with a message.
MAX_TEXT_CHARS = 500
#: Largest uploaded file (an alignment or its audio), bytes.
MAX_UPLOAD_BYTES = 64 * 1024 * 1024
#: Most frames shown in a clip's PNG strip (a longer clip is sampled evenly).
MAX_STRIP_FRAMES = 12
#: The media suffixes an uploaded audio file may have.
AUDIO_SUFFIXES = (".wav", ".mp3", ".flac", ".ogg", ".m4a", ".aac", ".mp4", ".mkv", ".mov",
                  ".webm", ".mpg", ".mpeg", ".avi")
#: The suffixes an uploaded recording (video) may have.
VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".webm", ".mpg", ".mpeg", ".avi")

#: The subfolder of an answer's folder that holds its uploads.
UPLOADS = "uploads"
#: Answers whose files the studio keeps: starting a new one removes the folders of older ones
#: beyond this many (their video and cue links stop working), so a long session does not fill
#: the disk.
KEEP_ANSWERS = 20

_SAFE_NAME = re.compile(r"[^A-Za-z0-9._-]+")


@dataclass(frozen=True)
class Upload:
    """An uploaded file: the name the browser gave and its bytes."""

    name: str
    data: bytes


@dataclass(frozen=True)
class StudioRequest:
    """One checked synthesis request (:func:`read_request`)."""

    text: str | None
    lang: str
    alpha: float
    beta: float
    rate: float
    speech: bool
    alignment: Upload | None = None
    audio: Upload | None = None
    video: Upload | None = None


def _number(fields: dict, name: str, default: float) -> float:
    value = fields.get(name)
    if value is None or value == "":
        return default
    if isinstance(value, bool):
        raise UnitselError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise UnitselError(f"{name} must be a number, got {quote(value)}") from None
    if not math.isfinite(number):
        raise UnitselError(f"{name} must be a finite number, got {value!r}")
    return number


def _flag(fields: dict, name: str, default: bool) -> bool:
    value = fields.get(name, default)
    if isinstance(value, bool):
        return value
    if str(value).lower() in ("1", "true", "yes", "on"):
        return True
    if str(value).lower() in ("0", "false", "no", "off", ""):
        return False
    raise UnitselError(f"{name} must be true or false, got {quote(value)}")


def read_request(fields: dict[str, Any], corpus_language: str, *,
                 alignment: Upload | None = None, audio: Upload | None = None,
                 video: Upload | None = None) -> StudioRequest:
    """The checked request of the JSON (or form) ``fields`` and the uploaded files: an
    ``alignment``, its ``audio``, and the ``video`` recording it belongs to (whose lip track is
    measured and plotted beside the synthesis; its sound is used when no audio is given).

    Raises
    ------
    UnitselError
        With the message the command line gives for the same mistake: no text and no
        alignment, both, a text over :data:`MAX_TEXT_CHARS`, weights or rate out of range, an
        unknown language, an upload over :data:`MAX_UPLOAD_BYTES`.
    """
    from unitsel.select.costs import DEFAULT_ALPHA, DEFAULT_BETA

    if not isinstance(fields, dict):
        raise UnitselError("the request must be a JSON object such as "
                           '{"text": "...", "lang": "zh"}')
    text = fields.get("text")
    if text is not None and not isinstance(text, str):
        raise UnitselError(f"text must be a string, got {quote(text)}")
    if text is not None and not text.strip() and alignment is not None:
        text = None
    if alignment is not None and text is not None:
        raise UnitselError("give either a text or an alignment file, not both")
    if alignment is None and (audio is not None or video is not None):
        raise UnitselError(f"{'an audio file' if audio is not None else 'a recording'} needs "
                           "its alignment (a TextGrid, .lab, .json or GRID .align); make one "
                           "with corpus-tools align")
    if alignment is None and text is None:
        raise UnitselError("give a text to say (or an alignment file with its audio)")
    if text is not None and len(text) > MAX_TEXT_CHARS:
        raise UnitselError(f"the text has {len(text)} characters; the studio takes at most "
                           f"{MAX_TEXT_CHARS} (use unitsel synth for longer texts)")
    from unitsel.alignment import alignment_language  # GRID's .align files are English

    lang = (fields.get("lang") or alignment_language(alignment.name if alignment else None)
            or corpus_language)
    if lang not in ("zh", "en"):
        raise UnitselError(f"lang must be zh or en, got {quote(lang)}")
    alpha = _number(fields, "alpha", DEFAULT_ALPHA)
    beta = _number(fields, "beta", DEFAULT_BETA)
    rate = _number(fields, "rate", 1.0)
    if not 0.0 <= alpha <= 1.0:
        raise UnitselError(f"alpha must be in [0, 1], got {alpha:g}")
    if not beta >= 0.0:
        raise UnitselError(f"beta must be 0 or more, got {beta:g}")
    if not rate > 0:
        raise UnitselError(f"rate must be a positive number, got {rate:g}")
    for upload in (alignment, audio, video):
        if upload is not None and len(upload.data) > MAX_UPLOAD_BYTES:
            raise UnitselError(f"{upload.name}: {len(upload.data)} bytes; the studio takes "
                               f"files of at most {MAX_UPLOAD_BYTES // 2**20} MB")
    if audio is not None and Path(audio.name).suffix.lower() not in AUDIO_SUFFIXES:
        raise UnitselError(f"{audio.name}: not an audio file the studio knows "
                           f"({', '.join(AUDIO_SUFFIXES)})")
    if video is not None and Path(video.name).suffix.lower() not in VIDEO_SUFFIXES:
        raise UnitselError(f"{video.name}: not a video file the studio knows "
                           f"({', '.join(VIDEO_SUFFIXES)})")
    return StudioRequest(text=text, lang=lang, alpha=alpha, beta=beta, rate=rate,
                         speech=_flag(fields, "speech", True), alignment=alignment,
                         audio=audio, video=video)


@dataclass
class RenderState:
    """What the one render in progress is doing, and how many requests wait behind it."""

    rendering: bool = False
    frames: int = 0
    total: int = 0
    stage: str = "idle"
    waiting: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {"rendering": self.rendering, "stage": self.stage, "frames": self.frames,
                "total": self.total, "waiting": self.waiting}


class Studio:
    """The corpus, its synthesiser and the studio's temporary folder (module docstring).

    Parameters
    ----------
    corpus_path : path
        The corpus to draw from.
    workdir : path, optional
        Where the answers' files go (default: a new temporary folder, removed by
        :meth:`close`).
    """

    def __init__(self, corpus_path: str | Path, workdir: str | Path | None = None):
        from unitsel.corpus import Corpus
        from unitsel.synthesizer import Synthesizer

        self.corpus = Corpus.open(corpus_path)
        self.synthesizer = Synthesizer(self.corpus)
        self._own_workdir = workdir is None
        self.workdir = Path(tempfile.mkdtemp(prefix="unitsel-studio-") if workdir is None
                            else workdir)
        self.state = RenderState()
        self._render_lock = threading.Lock()
        self._count_lock = threading.Lock()
        self._jobs = 0
        self._closed = False
        self._answers: list[Path] = []  # the answer folders made here, oldest first
        # read once here, so the requests touch no SQL (clip strips, summaries, real tracks)
        _ = self.corpus.frame_table, self.corpus.raw_lips

    # --- the corpus ---

    def corpus_summary(self) -> dict[str, Any]:
        """``GET /api/corpus``: language, recordings, units, frames, coverage."""
        c = self.corpus
        coverage = c.coverage
        return {
            "path": str(c.path), "language": c.language, "fps": self.synthesizer.fps,
            "n_recordings": len(c.recordings), "n_units": c.n_units,
            "n_usable_units": int(c.units["usable"].sum()), "n_frames": c.n_frames,
            "patch_shape": list(c.patch_shape),
            "recordings": [{"id": r.id, "name": Path(r.path).stem, "frames": r.n_frames,
                            "units": r.n_units, "fps": r.fps} for r in c.recordings],
            "coverage": coverage,
            "missing": [label for label, n in coverage.items() if n == 0],
            "few": c.few_clips,
        }

    def clip_strip(self, unit_id: int) -> bytes:
        """A PNG of the frames of corpus clip ``unit_id`` side by side (its lower-face patches,
        at most :data:`MAX_STRIP_FRAMES`, sampled evenly)."""
        import cv2

        if not 0 <= unit_id < self.corpus.n_units:
            raise UnitselError(f"no clip {unit_id} in this corpus (it has "
                               f"{self.corpus.n_units})")
        rows = self.corpus.frame_rows(unit_id)
        picked = np.unique(np.linspace(rows.start, rows.stop - 1,
                                       min(len(rows), MAX_STRIP_FRAMES)).round().astype(int))
        patches = np.asarray(self.corpus.patches[picked])
        gap = np.full((patches.shape[1], 2, 3), 255, np.uint8)
        strip = np.concatenate([x for p in patches for x in (p, gap)][:-1], axis=1)
        ok, png = cv2.imencode(".png", cv2.cvtColor(strip, cv2.COLOR_RGB2BGR))
        if not ok:
            raise RuntimeError("PNG encoding of a clip strip failed")
        return png.tobytes()

    # --- synthesis ---

    def queue_position(self) -> int:
        """Requests ahead of a new one (the render in progress and those waiting)."""
        return self._jobs

    def synthesize(self, request: StudioRequest, url_of: Callable[[Path], str]) -> dict:
        """Render ``request`` (waiting for the render before it: one at a time per process)
        and answer with :meth:`answer`'s JSON; ``url_of`` maps a written file to its URL."""
        with self._count_lock:
            ahead = self._jobs
            self._jobs += 1
            self.state.waiting = max(0, self._jobs - 1)
        try:
            with self._render_lock:
                self.state.rendering, self.state.stage = True, "selecting"
                self.state.frames = self.state.total = 0
                try:
                    answer = self._render(request, url_of)
                finally:
                    self.state.rendering, self.state.stage = False, "idle"
        finally:
            with self._count_lock:
                self._jobs -= 1
                self.state.waiting = max(0, self._jobs - 1)
        answer["queued_behind"] = ahead
        return answer

    def _render(self, request: StudioRequest, url_of: Callable[[Path], str]) -> dict:
        self._remove_old_answers(KEEP_ANSWERS - 1)
        folder = Path(tempfile.mkdtemp(prefix="job-", dir=self.workdir))
        self._answers.append(folder)
        try:
            return self._render_into(folder, request, url_of)
        except UnitselError as error:  # name an upload as the user knows it, not our copy
            shutil.rmtree(folder, ignore_errors=True)
            message = str(error).replace(f"{folder / UPLOADS}{os.sep}", "")
            raise UnitselError(message.replace(f"{folder}{os.sep}", "")) from None
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise

    def _remove_old_answers(self, keep: int) -> None:
        """Remove the answer folders this studio made but the ``keep`` newest
        (:data:`KEEP_ANSWERS`); nothing else in a caller's ``workdir`` is touched."""
        self._answers = [folder for folder in self._answers if folder.is_dir()]
        while len(self._answers) > max(0, keep):
            shutil.rmtree(self._answers.pop(0), ignore_errors=True)

    def _render_into(self, folder: Path, request: StudioRequest,
                     url_of: Callable[[Path], str]) -> dict:
        inputs: dict[str, Any] = {"text": request.text}
        recording = None
        uploads = folder / UPLOADS  # apart from the outputs, whatever the uploads are called
        if request.alignment is not None:
            uploads.mkdir()
            inputs = {"alignment": _save_upload(uploads, request.alignment)}
            if request.video is not None:
                recording = _save_upload(uploads, request.video)
            if request.audio is not None:
                inputs["audio"] = _save_upload(uploads, request.audio)
            elif recording is not None:
                inputs["audio"] = recording
        synthesizer = self.synthesizer
        synthesizer.alpha, synthesizer.beta = request.alpha, request.beta
        result = synthesizer.synthesize(**inputs, lang=request.lang, rate=request.rate,
                                        no_audio=request.text is not None and not request.speech)
        self.state.stage, self.state.total = "rendering", result.n_frames

        def progress(n: int) -> None:
            self.state.frames = n

        video = folder / "speech.mp4"
        result.save(video, progress=progress)
        self.state.stage = "writing cues"
        cues = {}
        sound = inputs.get("audio") or (video if result.audio is not None else None)
        for name, exporter in EXPORTERS.items():
            path = folder / f"speech.{name}{exporter.suffix}"
            exporter.export(result.cues, path, sound_file=None if sound is None else
                            Path(sound).name, options=CueOptions())
            cues[name] = url_of(path)
        answer = self.answer(result, request)
        if recording is not None:
            self.state.stage = "measuring the recording"
            answer["lips"]["recording"] = measured_track(recording, result.n_frames, result.fps)
        answer.update(video=url_of(video), cues=cues)
        _add_correlation(answer["lips"])
        return answer

    def answer(self, result, request: StudioRequest) -> dict[str, Any]:
        """The JSON of a synthesis (README: unitsel studio): target units, the selection with
        each clip's recording and frame range, and the lip tracks."""
        corpus, selection = self.corpus, result.selection
        units = [{"index": k, "label": u.label, "kind": str(u.kind), "viseme": u.viseme,
                  "start": u.start, "end": u.end} for k, u in enumerate(result.utterance.units)]
        chosen = []
        for row in selection.to_dict()["units"]:
            clip = corpus.units[row["clip"]]
            first = int(clip["first_frame"])
            row.update(source_frames=[first, first + int(clip["n_frames"]) - 1],
                       join=row["index"] > 0 and not row["natural_join"],
                       strip=f"/api/clips/{row['clip']}.png")
            chosen.append(row)
        return {
            "summary": result.summary(),
            "selection_summary": selection.summary(),
            "fps": result.fps, "n_frames": result.n_frames, "duration": result.duration,
            "has_audio": result.audio is not None, "notes": list(result.notes),
            "n_joins": selection.n_joins, "n_backoffs": len(selection.backoffs),
            "weights": {"alpha": request.alpha, "beta": request.beta},
            "units": units, "selection": chosen,
            "lips": {"synthesis": _rounded(result.cues.lips[:, 1]),
                     "recording": self._recording_track(request, result)},
        }

    def _recording_track(self, request: StudioRequest, result) -> dict | None:
        """The inner lip height of the corpus recording an uploaded alignment is named after
        (``NAME.TextGrid`` for the recording ``NAME``), at the output frames; else None."""
        if request.alignment is None:
            return None
        stem = Path(request.alignment.name).stem
        for recording in self.corpus.recordings:
            if Path(recording.path).stem == stem:
                times = (np.arange(result.n_frames) + 0.5) / result.fps
                frames = np.clip(np.floor(times * recording.fps).astype(int), 0,
                                 recording.n_frames - 1)
                track = self.corpus.raw_lips[recording.first_row + frames, 1]
                return {"name": stem, "source": "the corpus's measured track",
                        "inner_height": _rounded(track)}
        return None

    def close(self) -> None:
        """Close the synthesiser and the corpus; remove the temporary folder if it is ours."""
        if self._closed:
            return
        self._closed = True
        self.synthesizer.close()
        self.corpus.close()
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)


def measured_track(path: Path, n_frames: int, fps: float) -> dict[str, Any]:
    """The inner lip height of the recording at ``path``, measured as the corpus builder
    measures (dlib's 68 landmarks, smoothed, in the canonical frame) and sampled at the
    ``n_frames`` output frame centres (the recording's frame on screen then); None where the
    face is lost or the recording has ended.

    Raises
    ------
    UnitselError
        When the file is not a video or no face is found in it.
    """
    from unitsel.face.canonical import apply_transform, lip_measurements, to_canonical_transform
    from unitsel.face.tracker import iter_gray, track_face
    from unitsel.media.video import iter_frames, probe

    info = probe(path)
    times: list[float] = []

    def rgb_frames():
        for t, frame in iter_frames(path):
            times.append(t)
            yield frame

    track = track_face(iter_gray(rgb_frames()), info.fps)
    if track.lost.all():
        raise UnitselError(f"{path.name}: no face found in the recording")
    landmarks = track.landmarks.astype(np.float64)
    inner = lip_measurements(apply_transform(to_canonical_transform(landmarks), landmarks))[:, 1]
    inner[track.lost] = np.nan
    centres = (np.arange(n_frames) + 0.5) / fps
    # the recording's frame on screen at each output frame's centre
    shown = np.clip(np.searchsorted(np.asarray(times), centres, side="right") - 1, 0,
                    len(times) - 1)
    sampled = inner[shown]
    sampled[centres > times[-1] + 1.0 / info.fps] = np.nan
    return {"name": path.stem, "source": "measured on the uploaded recording",
            "inner_height": _rounded(sampled)}


def _add_correlation(lips: dict[str, Any]) -> None:
    """Pearson r of the synthesis and the real track, where both have values."""
    real = lips.get("recording")
    if real is None:
        return
    a = np.array([np.nan if v is None else v for v in lips["synthesis"]], dtype=float)
    b = np.array([np.nan if v is None else v for v in real["inner_height"]], dtype=float)
    both = np.isfinite(a) & np.isfinite(b)
    r = (float(np.corrcoef(a[both], b[both])[0, 1])
         if both.sum() > 2 and a[both].std() > 0 and b[both].std() > 0 else None)
    real["correlation"] = None if r is None else round(r, 4)


def _rounded(values: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(v) else round(float(v), 4) for v in values]


def _save_upload(folder: Path, upload: Upload) -> Path:
    """Write an upload under a safe version of its name (the suffix tells the reader the
    format); returns its path."""
    name = _SAFE_NAME.sub("_", Path(upload.name.replace("\\", "/")).name).lstrip(".") or "upload"
    path = folder / name
    write_atomically(path, lambda tmp: tmp.write_bytes(upload.data))
    return path


__all__ = ["AUDIO_SUFFIXES", "MAX_STRIP_FRAMES", "MAX_TEXT_CHARS", "MAX_UPLOAD_BYTES",
           "VIDEO_SUFFIXES", "RenderState", "Studio", "StudioRequest", "Upload",
           "measured_track", "read_request"]
