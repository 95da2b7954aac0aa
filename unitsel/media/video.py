"""Decoding recordings with PyAV: stream facts, frames in order, random access (DESIGN.md §6).

Any container and codec FFmpeg reads (mp4, mov, avi, mkv, webm, MPEG-1/2 program streams, ...).
Frame times come from the presentation timestamps, shifted so that the first frame is at 0;
a display-matrix rotation (phone videos) is applied, so frames come out upright.

FFmpeg's own log (for example MPEG-1's "ac-tex damaged" concealment warnings) never reaches the
terminal: while a file is decoded it is captured (:func:`unitsel.media.log.ffmpeg_log`), and
only the demuxer's reports of a cut-off or corrupt stream are used, to raise
:class:`UnitselError`.

Sequential reading
    :class:`VideoReader`, :func:`probe` and :func:`iter_frames`: one pass over every frame.

Random access (:class:`VideoFrames`, the background track of DESIGN.md §5.3)
    Frames are decoded when first needed, in blocks of :data:`BLOCK_FRAMES`, and a few blocks
    are kept (at most :data:`CACHE_BYTES`): a forward pass decodes straight through, a
    backward pass seeks to a key frame before the block (checked against the frames'
    timestamps; when a seek lands late it seeks further back, down to re-opening the file). A
    short stretch stays cached entirely, so it is decoded once.

PyAV is imported when a file is opened.
"""

from __future__ import annotations

import contextlib
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from unitsel.errors import UnitselError
from unitsel.media.log import LogMessage, ffmpeg_log, ffmpeg_message

if TYPE_CHECKING:
    import av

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


BLOCK_FRAMES = 16
"""Frames :class:`VideoFrames` decodes at a time."""
CACHE_BYTES = 160 * 2**20
"""Most bytes of decoded frames one :class:`VideoFrames` keeps."""


# --- truncated files -------------------------------------------------------------------------


def _truncation_reason(messages: list[LogMessage], container_name: str) -> str | None:
    """The demuxer's report of a cut-off or corrupt stream, if it made one."""
    demuxer_names = {container_name, *container_name.split(",")}
    for _level, name, message in messages:
        text = message.strip().splitlines()[0] if message.strip() else ""
        if name in demuxer_names and any(sign in text.lower() for sign in _TRUNCATION_SIGNS):
            return f"FFmpeg's {name} demuxer: {text!r}"
    return None


# --- opening and probing --------------------------------------------------------------------


def _open(path: Path) -> av.container.InputContainer:
    import av

    if not path.exists():
        raise UnitselError(f"{path}: no such video file")
    if not path.is_file():
        raise UnitselError(f"{path}: not a file")
    try:
        return av.open(str(path), mode="r")
    except av.FFmpegError as error:
        raise UnitselError(
            f"{path}: not a readable video ({ffmpeg_message(error)}); check that the file is "
            "complete, or re-encode it (e.g. ffmpeg -i IN -c:v libx264 OUT.mp4)") from None
    except OSError as error:
        raise UnitselError(f"{path}: cannot be opened ({error.strerror or error})") from None


def _video_stream(container: av.container.InputContainer, path: Path) -> av.video.VideoStream:
    import av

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
        self._log = ffmpeg_log()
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
        import av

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
        import av

        try:
            return next(self._decoder)
        except StopIteration:
            return None
        except av.FFmpegError as error:
            raise UnitselError(
                f"{self.path}: decoding failed after frame {decoded} "
                f"({ffmpeg_message(error)}); the file is damaged or truncated") from None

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


def load_pyav() -> None:
    """Import PyAV now rather than at the first file opened: for a process about to fork
    workers that all use it (``unitsel batch``), so they inherit it instead of each importing
    it."""
    import av  # noqa: F401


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


# --- random access --------------------------------------------------------------------------


class VideoFrames:
    """Random access to the RGB frames of one video, decoded lazily (module docstring).

    Use as a context manager, or :meth:`close` it.

    Parameters
    ----------
    path : str or Path
    n_frames : int, optional
        Frames the video has, when known (else the container's count).
    """

    def __init__(self, path: str | Path, n_frames: int | None = None):
        self.path = Path(path)
        info = probe(self.path)
        self.fps = info.fps
        self.width, self.height = info.width, info.height
        self.n_frames = int(n_frames if n_frames is not None else info.n_frames)
        frame_bytes = max(1, self.width * self.height * 3)
        self._capacity = max(2, CACHE_BYTES // (BLOCK_FRAMES * frame_bytes))
        self._cache: OrderedDict[int, list[np.ndarray]] = OrderedDict()
        self._container = None
        self._log = None
        self._decoder = None
        self._stream = None
        self._first_pts: int | None = None
        self._next = 0  # index of the next frame the decoder will give
        self._pending: tuple[int, np.ndarray] | None = None

    # -- public --

    def frame(self, index: int) -> np.ndarray:
        """RGB frame ``index`` (``0 .. n_frames - 1``), read-only (cached)."""
        if not 0 <= index < max(self.n_frames, 1):
            raise IndexError(f"{self.path}: frame {index} of {self.n_frames}")
        block = index // BLOCK_FRAMES
        frames = self._cache.get(block)
        if frames is None:
            frames = self._decode_block(block)
            self._cache[block] = frames
            while len(self._cache) > self._capacity:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(block)
        return frames[index - block * BLOCK_FRAMES]

    def close(self) -> None:
        self._close_container()
        self._cache.clear()

    def __enter__(self) -> VideoFrames:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- decoding --

    def _reopen(self) -> None:
        self._close_container()
        self._log = ffmpeg_log()  # FFmpeg's warnings ("ac-tex damaged") stay off the terminal
        self._log.__enter__()
        self._container = _open(self.path)
        self._stream = _video_stream(self._container, self.path)
        self._stream.codec_context.thread_count = 1
        self._decoder = self._container.decode(self._stream)
        self._next = 0
        self._pending = None
        first = self._read()
        if first is None:
            raise UnitselError(f"{self.path}: no decodable frame")
        self._pending = first

    def _close_container(self) -> None:
        if self._container is not None:
            with contextlib.suppress(Exception):
                self._container.close()
            self._container = None
        if self._log is not None:
            self._log.__exit__(None, None, None)
            self._log = None

    def _index_of(self, frame) -> int:
        if frame.pts is None or self._first_pts is None or self._stream.time_base is None:
            return self._next
        return round(float((frame.pts - self._first_pts) * self._stream.time_base) * self.fps)

    def _read(self) -> tuple[int, np.ndarray] | None:
        if self._pending is not None:
            item, self._pending = self._pending, None
            self._next = item[0] + 1
            return item
        import av

        try:
            frame = next(self._decoder)
        except StopIteration:
            return None
        except av.FFmpegError as error:
            raise UnitselError(f"{self.path}: decoding failed near frame {self._next} "
                               f"({ffmpeg_message(error)}); the file is damaged") from None
        if self._first_pts is None:
            self._first_pts = frame.pts
        index = self._index_of(frame)
        rgb = frame.to_ndarray(format="rgb24")
        steps = _rotation_steps(frame.rotation)
        rgb = np.ascontiguousarray(np.rot90(rgb, steps) if steps else rgb)
        rgb.setflags(write=False)
        self._next = index + 1
        return index, rgb

    def _seek(self, index: int) -> None:
        """Position the decoder at or before frame ``index``."""
        if self._container is None or index == 0 or self._first_pts is None:
            self._reopen()
            return
        stream = self._stream
        back = 1.0
        while True:
            seconds = index / self.fps - back
            if seconds <= 0:
                self._reopen()
                return
            target = self._first_pts + int(seconds / float(stream.time_base))
            try:
                self._container.seek(target, stream=stream, backward=True, any_frame=False)
            except Exception:  # a container that cannot seek: decode from the start
                self._reopen()
                return
            self._decoder = self._container.decode(stream)
            self._pending = None
            self._next = -1
            first = self._read()
            if first is not None and first[0] <= index:
                self._pending = first
                self._next = first[0]
                return
            back *= 2.0

    def _decode_block(self, block: int) -> list[np.ndarray]:
        start = block * BLOCK_FRAMES
        stop = min(start + BLOCK_FRAMES, max(self.n_frames, start + 1))
        if self._container is None or not (self._next <= start <= self._next + 2 * BLOCK_FRAMES):
            self._seek(start)
        slots: list[np.ndarray | None] = [None] * (stop - start)
        while True:
            item = self._read()
            if item is None:
                break
            index, rgb = item
            if index < start:
                continue
            if index >= stop:
                self._pending = item
                self._next = index
                break
            slots[index - start] = rgb
            if index == stop - 1:
                break
        known = [k for k, s in enumerate(slots) if s is not None]
        if not known:
            raise UnitselError(f"{self.path}: frames {start}–{stop - 1} cannot be decoded; the "
                               "file is damaged or shorter than it says")
        # a frame the decoder skipped (timestamp gap) shows its nearest decoded neighbour
        return [slots[min(known, key=lambda j, k=k: abs(j - k))] if s is None else s
                for k, s in enumerate(slots)]


__all__ = [
    "BLOCK_FRAMES",
    "CACHE_BYTES",
    "THREADED_DECODE_PIXELS",
    "AudioRef",
    "VideoFrames",
    "VideoInfo",
    "VideoReader",
    "iter_frames",
    "load_pyav",
    "probe",
]
