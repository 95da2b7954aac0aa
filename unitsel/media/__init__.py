"""Media: the one home of video and audio I/O through PyAV (DESIGN.md §2, §5.5, §6).

:mod:`~unitsel.media.log`
    FFmpeg's log, captured while a file is open (:func:`ffmpeg_log`).
:mod:`~unitsel.media.video`
    Reading recordings: :func:`probe`, :func:`iter_frames` / :class:`VideoReader` in order,
    :class:`VideoFrames` for random access.
:mod:`~unitsel.media.audio`
    Decoding and resampling audio (:class:`AudioFile`), audio to mux (:class:`AudioTrack`,
    :class:`AudioFeed`).
:mod:`~unitsel.media.encode`
    Writing: H.264/AAC mp4 (:func:`encode_video`, :func:`encode_recording`), PNG frames
    (:func:`write_frames`).

The names are loaded on first use: importing :mod:`unitsel.media` imports neither PyAV nor
OpenCV (PyAV is imported when a file is opened).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from unitsel.lazy import attach

_HOMES = {
    "log": ("LogMessage", "ffmpeg_log"),
    "video": ("AudioRef", "VideoFrames", "VideoInfo", "VideoReader", "iter_frames", "probe"),
    "audio": ("AUDIO_RATE", "AudioFeed", "AudioFile", "AudioReadError", "AudioTrack",
              "channel_layout", "resample"),
    "encode": ("VIDEO_OPTIONS", "EncodeStats", "check_frames_dir", "check_video_path",
               "encode_recording", "encode_video", "render_ahead", "write_frames"),
}
_MODULE_OF = {name: module for module, names in _HOMES.items() for name in names}

if TYPE_CHECKING:
    from unitsel.media.audio import (
        AUDIO_RATE,
        AudioFeed,
        AudioFile,
        AudioReadError,
        AudioTrack,
        channel_layout,
        resample,
    )
    from unitsel.media.encode import (
        VIDEO_OPTIONS,
        EncodeStats,
        check_frames_dir,
        check_video_path,
        encode_recording,
        encode_video,
        render_ahead,
        write_frames,
    )
    from unitsel.media.log import LogMessage, ffmpeg_log
    from unitsel.media.video import (
        AudioRef,
        VideoFrames,
        VideoInfo,
        VideoReader,
        iter_frames,
        probe,
    )


__getattr__, __dir__ = attach(__name__, _MODULE_OF)


__all__ = [
    "AUDIO_RATE",
    "VIDEO_OPTIONS",
    "AudioFeed",
    "AudioFile",
    "AudioReadError",
    "AudioRef",
    "AudioTrack",
    "EncodeStats",
    "LogMessage",
    "VideoFrames",
    "VideoInfo",
    "VideoReader",
    "channel_layout",
    "check_frames_dir",
    "check_video_path",
    "encode_recording",
    "encode_video",
    "ffmpeg_log",
    "iter_frames",
    "probe",
    "render_ahead",
    "resample",
    "write_frames",
]
