"""Encode: H.264 mp4 with AAC audio through PyAV, or PNG frames (DESIGN.md §5.5).

Video
    libx264, ``yuv420p``, preset ``veryfast``, CRF 20 (:data:`VIDEO_OPTIONS`; one encoder
    thread below :data:`THREADED_ENCODE_PIXELS`; from :data:`FAST_ANALYSIS_PIXELS` up, the
    cheaper motion search of :data:`FAST_ANALYSIS`), the frame rate as an exact fraction (29.97 →
    30000/1001), ``+faststart`` so players can start before the whole file has arrived. RGB is
    converted to BT.601 limited-range yuv420p with OpenCV (what swscale does, in half the
    time). yuv420p needs an even width and height: an odd last column or row is cropped.
    x264's output can differ in a few bits from run to run on the same frames (seen on this
    project's machines even on one thread); the pictures are the same to the eye.

Audio
    Any file FFmpeg reads (wav, mp3, flac, m4a, or the audio track of a video) or samples in
    memory (:class:`unitsel.media.audio.AudioTrack`), decoded and resampled with PyAV to 48 kHz
    (mono stays mono, more channels become stereo) and encoded as AAC (:data:`AUDIO_BITRATE`,
    :data:`AUDIO_OPTIONS`). The track is cut or padded with silence to exactly the video's
    length (the caller decides whether a difference is acceptable).

Streaming and atomic output
    Frames and audio are pulled one at a time and muxed as they come (the audio is kept up with
    the video), so memory does not grow with the length. The file is written under a temporary
    name next to the output (``.NAME.PID-XXXX.part``, beside a symlink's target) and renamed
    over it only when complete; on any error or interruption the partial file is removed, and
    one left by a killed process is removed by the next write beside it
    (``unitsel.files.remove_stale_temporaries``). A stream (``-``, a FIFO, a device) is written
    in place as a fragmented mp4, which needs no seeking back. ``frames_dir`` output goes
    through a temporary folder the same way.

Recordings (:func:`encode_recording`)
    The demo corpus's recordings (:mod:`corpus_tools.demo_corpus`) are written plainly, as a
    camera's file would be: FFmpeg's own RGB conversion, the x264 options given (x264's own
    threads), no ``+faststart``, written in place; mono audio at its own sample rate, after the
    video.

PyAV is imported when a file is written.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import time
import wave
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np

from unitsel.errors import UnitselError
from unitsel.files import (
    is_stream,
    output_target,
    remove_stale_temporaries,
    temporary_file,
    temporary_folder,
)
from unitsel.media.audio import AUDIO_RATE, AudioFeed, AudioTrack, channel_layout
from unitsel.media.log import ffmpeg_message

VIDEO_CODEC = "libx264"
VIDEO_OPTIONS = {"preset": "veryfast", "crf": "20"}
THREADED_ENCODE_PIXELS = 640 * 480
"""Frames smaller than this (VGA) are encoded on one x264 thread: the renderer's thread fills
the other core, and on 2 cores a single encoder thread beside it gave ~20 % more frames/s than
x264's own frame threads on GRID's 360x288 (``benchmarks/bench_render.py``), and took the
demo's 512x512 ``unitsel say`` of a 4 s sentence from 1.53 to 1.34 s (whole process, medians
of 6 alternating runs, 2026-12-17); 1280x720 is faster on x264's threads. Sizes in between
were not measured."""
FAST_ANALYSIS_PIXELS = 960 * 540
"""Frames of at least this area (qHD; 720p and 1080p) are encoded with :data:`FAST_ANALYSIS`."""
FAST_ANALYSIS = "me=dia:subme=1:partitions=i8x8,i4x4"
"""x264's ``superfast`` analysis (diamond motion search, one subpixel refinement, no
inter-partitions below 16x16) under ``veryfast``'s rate control (macroblock tree, 10-frame
lookahead). Measured on 150 rendered 1280x720 frames (two held-out GRID sentences from an
upscaled 720p corpus, ``benchmarks/bench_hd.py``'s speaker): 40 % less encoder CPU (30.9 →
18.6 ms a frame, median of 3, loaded machine; 20.9 → 12.1 in another run), the file 0.5 %
larger, PSNR against the rendered frames 42.85 → 42.75 dB. Smaller frames (GRID's 360x288, the
demo's 512x512) keep ``veryfast``'s own analysis, and their output does not change."""
PIXEL_FORMAT = "yuv420p"
AUDIO_BITRATE = 128000
AUDIO_OPTIONS = {"aac_coder": "fast"}
"""FFmpeg's AAC encoder with its fast coder: ~2.5x faster than the default two-loop search,
transparent for speech at 128 kb/s."""
VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov")
FRAME_PATTERN = "frame_{:06d}.png"
AUDIO_FILE = "audio.wav"


# --- rendering ahead ---------------------------------------------------------------------------


def render_ahead(frames: Iterable[np.ndarray], depth: int = 4) -> Iterator[np.ndarray]:
    """``frames``, produced by a worker thread up to ``depth`` frames ahead of the consumer.

    Rendering is mostly OpenCV and numpy, which release the GIL, so it runs beside the encoder
    on a second core. An exception in the worker is raised here, at the frame it happened;
    when the consumer stops early (error, interruption) the worker stops too.
    """
    import queue
    import threading

    items: queue.Queue = queue.Queue(maxsize=max(1, depth))
    stop = threading.Event()
    done = object()

    def work() -> None:
        try:
            for frame in frames:
                while not stop.is_set():
                    try:
                        items.put(("frame", frame), timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            items.put(("end", done))
        except BaseException as error:  # handed to the consumer, raised there
            items.put(("error", error))

    worker = threading.Thread(target=work, name="unitsel-render", daemon=True)
    worker.start()
    try:
        while True:
            kind, value = items.get()
            if kind == "frame":
                yield value
            elif kind == "end":
                return
            else:
                raise value
    finally:
        stop.set()
        with contextlib.suppress(queue.Empty):
            while True:
                items.get_nowait()
        worker.join(timeout=5.0)


# --- output paths ------------------------------------------------------------------------------


def _check_parent(path: Path, what: str) -> None:
    parent = path.parent
    if not parent.exists():
        raise UnitselError(f"{path}: the folder {parent} does not exist; create it or write "
                           f"the {what} elsewhere")
    if not parent.is_dir():
        raise UnitselError(f"{path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UnitselError(f"{path}: the folder {parent} is not writable")


def _temporary_file(path: Path) -> Path:
    try:
        return temporary_file(path)
    except OSError as error:
        raise UnitselError(f"{path}: cannot write there ({error.strerror or error})") from None


def _even(frame: np.ndarray) -> np.ndarray:
    height, width = frame.shape[:2]
    if height % 2 or width % 2:
        frame = frame[:height - height % 2, :width - width % 2]
    return frame


def _rate(fps: float) -> Fraction:
    """The frame rate as a fraction (NTSC rates exact)."""
    for base in (24, 30, 60, 120):
        if abs(fps - base * 1000 / 1001) < 1e-3:
            return Fraction(base * 1000, 1001)
    return Fraction(fps).limit_denominator(1000)


@dataclass(frozen=True)
class EncodeStats:
    """What an encode wrote: frames, seconds of video, wall-clock seconds, output path."""

    frames: int
    duration: float
    seconds: float
    path: Path


# --- mp4 ---------------------------------------------------------------------------------------


def check_video_path(path: str | Path) -> Path:
    """Raise ``UnitselError`` unless an mp4 can be written at ``path`` (before any rendering).
    A stream (``-``, a FIFO, a device: ``unitsel.files.is_stream``) needs no suffix."""
    if is_stream(path):
        return Path(path)
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise UnitselError(f"{path}: the output must be an .mp4 (or .m4v, .mov) file; to write "
                           "PNG frames give --frames DIR instead")
    if path.is_dir():
        raise UnitselError(f"{path} is a folder; give a file name ending in .mp4")
    _check_parent(path, "video")
    target, _ = output_target(path)
    remove_stale_temporaries(target)  # what a killed run left: gone before this one starts
    return path


def encode_video(
    frames: Iterable[np.ndarray],
    path: str | Path,
    fps: float,
    audio: AudioTrack | None = None,
    on_frame: Callable[[int], None] | None = None,
    options: dict[str, str] | None = None,
) -> EncodeStats:
    """Encode RGB frames (and audio) into an H.264 mp4 at ``path``, atomically.

    Parameters
    ----------
    frames : iterable of ndarray, shape (H, W, 3), uint8
        Pulled one at a time; all must have the size of the first.
    path : str or Path
        ``.mp4``, ``.m4v`` or ``.mov``; replaced only when the new file is complete.
    fps : float
    audio : AudioTrack, optional
        Muxed as AAC, cut or padded with silence to the video's length.
    on_frame : callable, optional
        Called with the number of frames written so far, after each frame.
    options : dict, optional
        libx264 options replacing :data:`VIDEO_OPTIONS`.

    Raises
    ------
    UnitselError
        For an output that cannot be written; nothing is left behind under ``path``.
    """
    import av

    path = check_video_path(path)
    clock = time.perf_counter()
    target, streamed = output_target(path)
    # A stream cannot be seeked back into for +faststart: it gets a fragmented mp4, written
    # as it comes; a file (or a symlink's target) is written beside itself and renamed.
    temporary = target if streamed else _temporary_file(target)
    flags = "frag_keyframe+empty_moov" if streamed else "+faststart"
    container = None
    count = 0
    try:
        container = av.open(str(temporary), mode="w", format="mov" if path.suffix.lower() ==
                            ".mov" else "mp4", options={"movflags": flags})
        rate = _rate(float(fps))
        video = sound = feed = None
        for frame in frames:
            frame = _even(np.asarray(frame))
            if video is None:
                height, width = frame.shape[:2]
                if width < 2 or height < 2:
                    raise UnitselError(f"{path}: frames of {width}x{height} pixels are too small "
                                       "to encode")
                video = container.add_stream(VIDEO_CODEC, rate=rate)
                video.width, video.height = width, height
                video.pix_fmt = PIXEL_FORMAT
                settings = dict(VIDEO_OPTIONS if options is None else options)
                if width * height < THREADED_ENCODE_PIXELS:
                    settings.setdefault("threads", "1")
                if options is None and width * height >= FAST_ANALYSIS_PIXELS:
                    settings["x264-params"] = FAST_ANALYSIS  # a caller's options stay theirs
                video.options = settings
                video.codec_context.time_base = 1 / rate
                if audio is not None:
                    sound = container.add_stream("aac", rate=AUDIO_RATE,
                                                 layout=channel_layout(audio.channels))
                    sound.bit_rate = AUDIO_BITRATE
                    sound.options = dict(AUDIO_OPTIONS)
                    feed = AudioFeed(audio)
            elif frame.shape[:2] != (video.height, video.width):
                raise ValueError(f"frame {count} is {frame.shape[1]}x{frame.shape[0]}, the video "
                                 f"{video.width}x{video.height}")
            # OpenCV's BT.601 limited-range conversion: what swscale does for rgb24 -> yuv420p
            # (to within chroma rounding), in less than half the time
            yuv = cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2YUV_I420)
            picture = av.VideoFrame.from_ndarray(yuv, format=PIXEL_FORMAT)
            picture.pts = count
            for packet in video.encode(picture):
                container.mux(packet)
            count += 1
            if feed is not None:
                _mux_audio(container, sound, feed, feed.until(count / float(fps)))
            if on_frame is not None:
                on_frame(count)
        if video is None:
            raise UnitselError(f"{path}: no frames to encode")
        for packet in video.encode():
            container.mux(packet)
        if sound is not None:
            for packet in sound.encode():
                container.mux(packet)
        container.close()
        container = None
        if not streamed:
            os.replace(temporary, target)
    except av.FFmpegError as error:
        raise UnitselError(f"{path}: writing the video failed ({ffmpeg_message(error)})"
                           ) from None
    except OSError as error:
        raise UnitselError(f"{path}: writing the video failed ({error.strerror or error})"
                           ) from None
    finally:
        if container is not None:
            with contextlib.suppress(Exception):
                container.close()
        if not streamed:
            temporary.unlink(missing_ok=True)
    return EncodeStats(count, count / float(fps), time.perf_counter() - clock, path)


def _mux_audio(container, stream, feed: AudioFeed, samples: np.ndarray | None) -> None:
    import av

    if samples is None or not samples.shape[1]:
        return
    layout = channel_layout(samples.shape[0])
    frame = av.AudioFrame.from_ndarray(samples, format="fltp", layout=layout)
    frame.sample_rate = AUDIO_RATE
    frame.pts = feed.sent - samples.shape[1]
    frame.time_base = Fraction(1, AUDIO_RATE)
    for packet in stream.encode(frame):
        container.mux(packet)


def encode_recording(
    frames: Iterable[np.ndarray],
    path: str | Path,
    size: tuple[int, int],
    fps: int,
    options: dict[str, str],
    samples: np.ndarray | None = None,
    sample_rate: int | None = None,
) -> int:
    """Encode RGB frames (streamed) plainly as an H.264 mp4, with AAC audio if given.

    Parameters
    ----------
    frames : iterable of ndarray, shape (height, width, 3), uint8
    path : str or Path
        The mp4, written in place (not atomically).
    size : (int, int)
        Width and height of the frames (even).
    fps : int
    options : dict
        libx264 options, as they are (e.g. ``{"crf": "18", "preset": "veryfast"}``).
    samples : ndarray, shape (N,), optional
        Mono audio, float in [-1, 1]; encoded as AAC (:data:`AUDIO_OPTIONS`) at ``sample_rate``
        after the video.
    sample_rate : int, optional

    Returns
    -------
    int
        The number of frames written.
    """
    import av

    width, height = size
    n = 0
    with av.open(str(path), "w") as container:
        video = container.add_stream(VIDEO_CODEC, rate=fps)
        video.width, video.height = width, height
        video.pix_fmt = PIXEL_FORMAT
        video.options = dict(options)
        audio = None
        if samples is not None and sample_rate:
            audio = container.add_stream("aac", rate=int(sample_rate), layout="mono")
            audio.options = dict(AUDIO_OPTIONS)
        for rgb in frames:
            for packet in video.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")):
                container.mux(packet)
            n += 1
        for packet in video.encode():
            container.mux(packet)
        if audio is not None:
            frame = av.AudioFrame.from_ndarray(np.asarray(samples, np.float32)[None],
                                               format="flt", layout="mono")
            frame.sample_rate = int(sample_rate)
            resampler = av.AudioResampler(format=audio.format.name, layout="mono",
                                          rate=int(sample_rate))
            for chunk in [*resampler.resample(frame), *resampler.resample(None)]:
                for packet in audio.encode(chunk):
                    container.mux(packet)
            for packet in audio.encode():
                container.mux(packet)
    return n


# --- PNG frames --------------------------------------------------------------------------------


def check_frames_dir(directory: str | Path) -> Path:
    """Raise ``UnitselError`` unless PNG frames can be written to ``directory``."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise UnitselError(f"{directory} is a file, not a folder for PNG frames")
    if directory.is_dir():
        foreign = [p.name for p in directory.iterdir()
                   if not (p.name.startswith("frame_") and p.suffix == ".png")
                   and p.name != AUDIO_FILE]
        if foreign:
            raise UnitselError(f"{directory} holds other files ({', '.join(sorted(foreign)[:3])}"
                               f"{', ...' if len(foreign) > 3 else ''}); give an empty or new "
                               "folder for the frames")
    _check_parent(directory, "frames")
    return directory


def write_frames(
    frames: Iterable[np.ndarray],
    directory: str | Path,
    fps: float,
    audio: AudioTrack | None = None,
    on_frame: Callable[[int], None] | None = None,
) -> EncodeStats:
    """Write RGB frames as ``frame_000000.png, ...`` (and ``audio.wav``) into ``directory``.

    The folder is written under a temporary name next to it and renamed when complete; an
    existing folder of frames from an earlier run is replaced (through a symlink: the folder it
    points to).
    """
    directory = check_frames_dir(directory)
    shown = directory
    if directory.is_symlink():  # replace the folder the link points to; the link stays
        directory = Path(os.path.realpath(directory))
    clock = time.perf_counter()
    try:
        temporary = temporary_folder(directory)
    except OSError as error:
        raise UnitselError(f"{directory}: cannot write there ({error.strerror or error})"
                           ) from None
    count = 0
    try:
        for frame in frames:
            bgr = cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2BGR)
            target = temporary / FRAME_PATTERN.format(count)
            if not cv2.imwrite(str(target), bgr, [cv2.IMWRITE_PNG_COMPRESSION, 3]):
                raise UnitselError(f"{directory}: cannot write {target.name}")
            count += 1
            if on_frame is not None:
                on_frame(count)
        if audio is not None:  # the audio cut or padded to the frames' length, second by second
            feed, end = AudioFeed(audio), count / float(fps)
            with wave.open(str(temporary / AUDIO_FILE), "wb") as out:
                out.setnchannels(audio.channels)
                out.setsampwidth(2)
                out.setframerate(AUDIO_RATE)
                for second in range(1, int(np.ceil(end)) + 1):
                    samples = feed.until(min(float(second), end))
                    if samples is not None:
                        pcm = np.clip(np.round(samples.T * 32767.0), -32768, 32767)
                        out.writeframes(pcm.astype("<i2").tobytes())
        if directory.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{directory.name}.{os.getpid()}-",
                                        suffix=".old", dir=directory.parent))
            old.rmdir()
            os.replace(directory, old)
            os.replace(temporary, directory)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(temporary, directory)
    except OSError as error:
        raise UnitselError(f"{directory}: writing frames failed ({error.strerror or error})"
                           ) from None
    finally:
        if temporary.exists():
            shutil.rmtree(temporary, ignore_errors=True)
    return EncodeStats(count, count / float(fps), time.perf_counter() - clock, shown)


__all__ = [
    "AUDIO_BITRATE",
    "AUDIO_OPTIONS",
    "FAST_ANALYSIS",
    "FAST_ANALYSIS_PIXELS",
    "FRAME_PATTERN",
    "THREADED_ENCODE_PIXELS",
    "VIDEO_OPTIONS",
    "EncodeStats",
    "check_frames_dir",
    "check_video_path",
    "encode_recording",
    "encode_video",
    "render_ahead",
    "write_frames",
]
