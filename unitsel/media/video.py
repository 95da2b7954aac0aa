"""Decoding recordings with PyAV: stream facts and RGB frames (DESIGN.md §6).

Any container and codec FFmpeg reads (mp4, mov, avi, mkv, webm, MPEG-1/2 program streams, ...).
Frame times come from the presentation timestamps, shifted so that the first frame is at 0;
a display-matrix rotation (phone videos) is applied, so frames come out upright.

FFmpeg's own log (for example MPEG-1's "ac-tex damaged" concealment warnings) never reaches the
terminal: while a file is decoded it is captured through ``av.logging``, and only the demuxer's
reports of a cut-off or corrupt stream are used, to raise :class:`UnitselError`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

from unitsel.errors import UnitselError

THREADED_DECODE_PIXELS = 640 * 360
"""Frame area from which threaded decoding and RGB conversion pay (below it, thread hand-over
costs more than it saves: GRID's 360x288 MPEG-1 decodes ~20 % faster on one thread)."""

_TRUNCATION_SIGNS = ("packet corrupt", "file ended prematurely", "truncat", "end of file",
                     "invalid data", "incomplete")


@dataclass(frozen=True)
class AudioRef:
    """Where a recording's audio is: a media file, its audio stream and the stream's offset."""

    path: str
    stream_index: int
    offset: float  # seconds of the audio stream's start relative to the first video frame
    sample_rate: int
    channels: int


@dataclass(frozen=True)
class VideoInfo:
    """What :func:`probe` learns about a recording without decoding it all.

    Attributes
    ----------
    path : str
    fps : float
        Nominal frame rate (the stream's average rate).
    width, height : int
        Frame size in pixels, after rotation.
    n_frames : int
        Frame count: the container's count when it has one, else ``round(duration * fps)``.
    duration : float
        Seconds (the stream's, else the container's).
    codec : str
        Video codec name.
    rotation : int
        Counter-clockwise degrees applied to decoded frames (0, 90, 180 or 270).
    audio : AudioRef or None
        The first audio stream, with its start relative to the first video frame.
    """

    path: str
    fps: float
    width: int
    height: int
    n_frames: int
    duration: float
    codec: str
    rotation: int
    audio: AudioRef | None


# --- FFmpeg's log -----------------------------------------------------------------------------


class _LogSink:
    """One process-wide capture of FFmpeg's log while any of our decoders is open.

    ``av.logging.Capture`` is a stack and the log level is global, so overlapping decoders
    (nested generators) share a single capture; each reads the messages logged since it opened.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users = 0
        self._capture: av.logging.Capture | None = None
        self._previous_level: int | None = None
        self.messages: list[tuple[int, str, str]] = []

    def open(self) -> int:
        with self._lock:
            if self._users == 0:
                self._previous_level = av.logging.get_level()
                av.logging.set_level(av.logging.WARNING)
                self._capture = av.logging.Capture(local=False)
                self.messages = self._capture.__enter__()
            self._users += 1
            return len(self.messages)

    def close(self) -> None:
        with self._lock:
            self._users -= 1
            if self._users == 0 and self._capture is not None:
                self._capture.__exit__(None, None, None)
                self._capture = None
                av.logging.set_level(self._previous_level)

    def since(self, start: int) -> list[tuple[int, str, str]]:
        return list(self.messages[start:])


_LOG = _LogSink()


@contextmanager
def _ffmpeg_log() -> Iterator[Callable[[], list[tuple[int, str, str]]]]:
    """Capture FFmpeg's log; yields a function returning the messages logged so far."""
    start = _LOG.open()
    try:
        yield lambda: _LOG.since(start)
    finally:
        _LOG.close()


def _truncation_reason(messages: list[tuple[int, str, str]], container_name: str) -> str | None:
    """The demuxer's report of a cut-off or corrupt stream, if it made one."""
    demuxer_names = {container_name, *container_name.split(",")}
    for _level, name, message in messages:
        text = message.strip().splitlines()[0] if message.strip() else ""
        if name in demuxer_names and any(sign in text.lower() for sign in _TRUNCATION_SIGNS):
            return f"FFmpeg's {name} demuxer: {text!r}"
    return None


# --- opening and probing --------------------------------------------------------------------


def _open(path: Path) -> av.container.InputContainer:
    if not path.exists():
        raise UnitselError(f"{path}: no such video file")
    if not path.is_file():
        raise UnitselError(f"{path}: not a file")
    try:
        return av.open(str(path), mode="r")
    except av.FFmpegError as error:
        raise UnitselError(
            f"{path}: not a readable video ({_ffmpeg_message(error)}); check that the file is "
            "complete, or re-encode it (e.g. ffmpeg -i IN -c:v libx264 OUT.mp4)") from None
    except OSError as error:
        raise UnitselError(f"{path}: cannot be opened ({error.strerror or error})") from None


def _ffmpeg_message(error: Exception) -> str:
    text = getattr(error, "strerror", None) or str(error)
    log = getattr(error, "log", None)
    if log and log[2]:
        text = f"{text}: {log[2].strip()}"
    return text


def _video_stream(container: av.container.InputContainer, path: Path) -> av.video.VideoStream:
    streams = [s for s in container.streams.video
               if not (s.disposition & av.stream.Disposition.attached_pic)]
    if not streams:
        kinds = ", ".join(sorted({s.type for s in container.streams})) or "no streams"
        raise UnitselError(f"{path}: has no video stream ({kinds}); give a video recording")
    stream = streams[0]
    if not stream.codec_context.width or not stream.codec_context.height:
        raise UnitselError(f"{path}: the video stream has no frame size; the file is damaged")
    return stream


def _fps(stream: av.video.VideoStream) -> float:
    for rate in (stream.average_rate, stream.guessed_rate, stream.base_rate):
        if rate is not None and rate > 0:
            return float(rate)
    return 25.0


def _rotation_steps(degrees: float) -> int:
    """Quarter turns (counter-clockwise) for a display-matrix rotation in degrees."""
    return round(degrees / 90.0) % 4


def _seconds(stream: av.stream.Stream, pts: int | None) -> float | None:
    if pts is None or stream.time_base is None:
        return None
    return float(pts * stream.time_base)


def _audio_start(audio: av.audio.AudioStream, path: Path) -> float:
    """Start of the audio stream in seconds of the container's clock."""
    start = _seconds(audio, audio.start_time)
    if start is not None:
        return start
    with _open(path) as container:  # no start time in the header: the first audio packet's
        for packet in container.demux(container.streams.audio[0]):
            if packet.pts is not None:
                return float(packet.pts * audio.time_base)
    return 0.0


class VideoReader:
    """An open recording: :attr:`info` at once, then :meth:`frames` (one pass).

    Use as a context manager; :func:`probe` and :func:`iter_frames` are the one-line forms.
    Opening decodes the first frame (for the rotation and the first timestamp); it is the first
    frame :meth:`frames` yields.

    Raises
    ------
    UnitselError
        The file is missing, not a video, or no frame can be decoded.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._log = _ffmpeg_log()
        self._logged = self._log.__enter__()
        try:
            self._container = _open(self.path)
            try:
                self._start()
            except BaseException:
                self._container.close()
                raise
        except BaseException:
            self._log.__exit__(None, None, None)
            raise
        self._closed = False

    def _start(self) -> None:
        path, container = self.path, self._container
        stream = self._stream = _video_stream(container, path)
        # Small frames: one thread for decoding and for the RGB conversion (handing a small
        # frame to other threads costs more than it saves; swscale's automatic threading makes
        # GRID's conversion 2-4x slower on a busy 2-core machine).
        large = stream.codec_context.width * stream.codec_context.height >= THREADED_DECODE_PIXELS
        if large:
            stream.thread_type = "AUTO"
        else:
            stream.codec_context.thread_count = 1
        self._convert_threads = 0 if large else 1
        fps = _fps(stream)
        duration = _seconds(stream, stream.duration)
        if duration is None and container.duration is not None:
            duration = container.duration / av.time_base
        self._expected_frames = int(stream.frames or 0)
        self._expected_duration = duration
        self._decoder = container.decode(stream)
        self._first = self._next_frame(0)
        if self._first is None:
            raise UnitselError(f"{path}: the video stream has no decodable frame; the file is "
                               "empty or damaged")
        first_time = self._first.time if self._first.time is not None else 0.0
        steps = _rotation_steps(self._first.rotation)
        width, height = self._first.width, self._first.height
        if steps % 2:
            width, height = height, width
        n_frames = self._expected_frames or int((duration or 0.0) * fps + 0.5)
        audio_ref = None
        if container.streams.audio:
            audio = container.streams.audio[0]
            audio_ref = AudioRef(path=str(path), stream_index=int(audio.index),
                                 offset=float(_audio_start(audio, path) - first_time),
                                 sample_rate=int(audio.rate or 0),
                                 channels=int(audio.channels or 0))
        self.info = VideoInfo(path=str(path), fps=fps, width=int(width), height=int(height),
                              n_frames=n_frames, duration=float(duration or n_frames / fps),
                              codec=stream.codec_context.name, rotation=90 * steps,
                              audio=audio_ref)

    def _next_frame(self, decoded: int) -> av.VideoFrame | None:
        try:
            return next(self._decoder)
        except StopIteration:
            return None
        except av.FFmpegError as error:
            raise UnitselError(
                f"{self.path}: decoding failed after frame {decoded} "
                f"({_ffmpeg_message(error)}); the file is damaged or truncated") from None

    def frames(self) -> Iterator[tuple[float, np.ndarray]]:
        """Every frame once: ``(time, rgb)`` as :func:`iter_frames` describes."""
        if self._first is None:
            raise RuntimeError("VideoReader.frames() can run only once")
        fps = self.info.fps
        time_base = self._stream.time_base
        frame, self._first = self._first, None
        first_pts = frame.pts
        time = -1.0 / fps
        n = 0
        while frame is not None:
            if frame.pts is not None and first_pts is not None and time_base is not None:
                time = float((frame.pts - first_pts) * time_base)
            else:
                time = time + 1.0 / fps
            rgb = frame.to_ndarray(format="rgb24", threads=self._convert_threads)
            steps = _rotation_steps(frame.rotation)
            if steps:
                rgb = np.ascontiguousarray(np.rot90(rgb, steps))
            n += 1
            yield time, rgb
            frame = self._next_frame(n)
        self._check_complete(n, time + 1.0 / fps)

    def _check_complete(self, n: int, end: float) -> None:
        """Raise if the file stopped before its stream did (truncated download or copy)."""
        reason = _truncation_reason(self._logged(), self._container.format.name)
        expected_frames, expected_duration = self._expected_frames, self._expected_duration
        if reason is None and expected_frames > 1 and n < expected_frames - 1:
            reason = f"the container announces {expected_frames} frames but only {n} decode"
        if reason is None and expected_duration and end < expected_duration - max(
                0.5, 3 / self.info.fps):
            reason = (f"the video stream is {expected_duration:.2f} s long but frames stop at "
                      f"{end:.2f} s")
        if reason is not None:
            raise UnitselError(f"{self.path}: the file is truncated or damaged ({reason}); use "
                               "a complete copy of the recording")

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._container.close()
            self._log.__exit__(None, None, None)

    def __enter__(self) -> VideoReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def probe(path: str | Path) -> VideoInfo:
    """Frame rate, size, length and audio of a recording (decodes only its first frame).

    Raises
    ------
    UnitselError
        The file is missing, not a video, or no frame can be decoded.
    """
    with VideoReader(path) as reader:
        return reader.info


def iter_frames(path: str | Path) -> Iterator[tuple[float, np.ndarray]]:
    """Decode a recording frame by frame.

    Yields
    ------
    time : float
        Presentation time in seconds, first frame at 0 (from the frame's pts; frames without
        a pts get the previous time plus one nominal frame period).
    frame : ndarray, shape (height, width, 3), uint8
        The RGB frame, upright (display rotation applied). Rows may be padded (FFmpeg aligns
        them), so the array can be a strided view; ``np.ascontiguousarray`` if that matters.

    Raises
    ------
    UnitselError
        Unreadable file, no video stream, a decoding error (naming the frame), no frame at all,
        or a file that ends before its stream does (truncated download or copy).
    """
    with VideoReader(path) as reader:
        yield from reader.frames()
