"""Audio through PyAV: decoding and resampling a file's audio, and audio to mux (DESIGN.md §5.5).

Reading
    :class:`AudioFile` opens any file FFmpeg reads (wav, mp3, flac, m4a, or the audio track of a
    video) for its first audio stream; :meth:`AudioFile.chunks` decodes it and resamples it
    with PyAV to float32 at the rate and channel count asked for. It is the one decoder of
    audio files: :class:`AudioTrack` (the renderer's sound, 48 kHz) and the aligner
    (:func:`corpus_tools.aligner.load_audio`, 16 kHz mono) both read through it. FFmpeg's own
    log is captured meanwhile (:func:`unitsel.media.log.ffmpeg_log`).

Audio to mux
    :class:`AudioTrack` is a file's audio or samples in memory, resampled to
    :data:`AUDIO_RATE` (mono stays mono, more channels become stereo); :class:`AudioFeed` hands
    it out up to given times, cut or padded with silence (the encoder,
    :mod:`unitsel.media.encode`, keeps the audio up with the video).

PyAV is imported when a file is opened or samples are resampled.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np

from unitsel.errors import UnitselError
from unitsel.media.log import ffmpeg_log, ffmpeg_message

AUDIO_RATE = 48000
"""Sample rate (Hz) of :class:`AudioTrack` chunks: what the encoder writes."""
_READ_SAMPLES = 4096  # samples per chunk for in-memory audio


class AudioReadError(UnitselError):
    """FFmpeg could not open or decode a file's audio.

    The message is FFmpeg's own (:func:`unitsel.media.log.ffmpeg_message`: no errno, no file
    name); callers put it into their own sentence.

    Attributes
    ----------
    strerror : str or None
        FFmpeg's short description of the error, when it gave one.
    """

    def __init__(self, error: Exception):
        super().__init__(ffmpeg_message(error))
        self.strerror: str | None = getattr(error, "strerror", None)


def channel_layout(channels: int) -> str:
    """FFmpeg's layout name for ``channels``: ``"mono"`` for one, else ``"stereo"``."""
    return "mono" if channels <= 1 else "stereo"


def resample(frames: Iterable, sample_rate: int, channels: int) -> Iterator[np.ndarray]:
    """PyAV audio frames resampled to planar float32 at ``sample_rate`` with ``channels``.

    Parameters
    ----------
    frames : iterable of av.AudioFrame
        Any format, layout and rate; their timestamps are ignored (the samples follow on).
    sample_rate : int
    channels : {1, 2}

    Yields
    ------
    ndarray, shape (channels, n), float32
        The resampled audio in pieces, the resampler's buffered tail last.
    """
    import av

    resampler = av.AudioResampler(format="fltp", layout=channel_layout(channels),
                                  rate=sample_rate)
    for frame in frames:
        frame.pts = None
        for out in resampler.resample(frame):
            yield out.to_ndarray().reshape(channels, -1)
    for out in resampler.resample(None):
        yield out.to_ndarray().reshape(channels, -1)


class AudioFile:
    """A media file opened for its first audio stream; use as a context manager.

    Parameters
    ----------
    path : str or Path

    Attributes
    ----------
    path : Path
    stream_kinds : str
        The kinds of stream the file holds, e.g. ``"audio, video"`` (``"no streams"``).
    channels : int or None
        Channels of the first audio stream; None when the file has no audio stream.
    video_offset : float
        Seconds from the start of the first video stream to the start of the audio stream, as
        the container states them (0 when either is not stated, or there is no video).

    Raises
    ------
    AudioReadError
        FFmpeg cannot open the file.
    OSError
        The file cannot be read.
    """

    def __init__(self, path: str | Path):
        import av

        self.path = Path(path)
        self._log = ffmpeg_log()
        self._log.__enter__()
        try:
            self._container = av.open(str(self.path), mode="r")
        except av.FFmpegError as error:
            self._log.__exit__(None, None, None)
            raise AudioReadError(error) from None
        except BaseException:
            self._log.__exit__(None, None, None)
            raise
        try:
            self._describe()
        except BaseException:
            self._container.close()
            self._log.__exit__(None, None, None)
            raise
        self._closed = False

    def _describe(self) -> None:
        container = self._container
        self.stream_kinds = ", ".join(sorted({s.type for s in container.streams})) or "no streams"
        stream = self._stream = container.streams.audio[0] if container.streams.audio else None
        self.channels = None if stream is None else int(stream.codec_context.channels or 1)
        self.video_offset = 0.0
        video = [s for s in container.streams.video if s.start_time is not None]
        if stream is not None and video and stream.start_time is not None:
            self.video_offset = float(stream.start_time * stream.time_base
                                      - video[0].start_time * video[0].time_base)

    def _frames(self) -> Iterator:
        import av

        if self._stream is None:
            raise UnitselError(f"{self.path}: has no audio stream")
        try:
            yield from self._container.decode(self._stream)
        except av.FFmpegError as error:
            raise AudioReadError(error) from None

    def count_samples(self) -> tuple[int, int | None]:
        """Decode the whole stream once: its samples (per channel) and sample rate (None when
        no frame decodes).

        Raises
        ------
        AudioReadError
            A decoding error.
        """
        samples, rate = 0, None
        for frame in self._frames():
            samples += frame.samples
            rate = frame.sample_rate
        return samples, rate

    def chunks(self, sample_rate: int, channels: int) -> Iterator[np.ndarray]:
        """Decode the stream (one pass) and :func:`resample` it.

        Yields
        ------
        ndarray, shape (channels, n), float32

        Raises
        ------
        AudioReadError
            A decoding or resampling error, raised after the chunks decoded before it.
        """
        import av

        try:
            yield from resample(self._frames(), sample_rate, channels)
        except av.FFmpegError as error:
            raise AudioReadError(error) from None

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._container.close()
            finally:
                self._log.__exit__(None, None, None)

    def __enter__(self) -> AudioFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class AudioTrack:
    """Audio to mux: a media file's first audio stream, or samples in memory.

    Use :meth:`from_file` or :meth:`from_samples`. :attr:`duration` is exact (a file is decoded
    once to count its samples, which also finds damaged files before any video is made).

    Attributes
    ----------
    duration : float
        Seconds.
    channels : int
        1 or 2 (what is encoded).
    source : str
        The file, or ``"samples"``.
    """

    def __init__(self, source: str, duration: float, channels: int,
                 chunks: Callable[[], Iterator[np.ndarray]]):
        self.source = source
        self.duration = float(duration)
        self.channels = int(channels)
        self._chunks = chunks

    @classmethod
    def from_file(cls, path: str | Path) -> AudioTrack:
        """The first audio stream of ``path`` (wav, mp3, flac, a video's audio, ...).

        Raises
        ------
        UnitselError
            Missing or unreadable file, no audio stream, or no decodable sample.
        """
        path = Path(path)
        if not path.is_file():
            raise UnitselError(f"{path}: no such audio file")
        try:
            with AudioFile(path) as source:
                if source.channels is None:
                    raise UnitselError(f"{path}: has no audio stream; give a wav, mp3 or flac "
                                       "file, or a video with sound")
                channels = min(2, max(1, source.channels))
                samples, rate = source.count_samples()
        except AudioReadError as error:
            raise UnitselError(f"{path}: not a readable audio file ({error}); give a wav, mp3 "
                               "or flac file, or a video with sound") from None
        if not samples or not rate:
            raise UnitselError(f"{path}: the audio stream has no decodable samples")
        duration = samples / rate

        def chunks() -> Iterator[np.ndarray]:
            try:
                with AudioFile(path) as source:
                    yield from source.chunks(AUDIO_RATE, channels)
            except AudioReadError as error:
                raise UnitselError(f"{path}: decoding the audio failed ({error}); the file has "
                                   "changed or is damaged") from None

        return cls(str(path), duration, channels, chunks)

    @classmethod
    def from_samples(cls, samples: np.ndarray, sample_rate: int) -> AudioTrack:
        """Samples in memory: ``(N,)`` mono or ``(N, C)``, float in [-1, 1] or int16."""
        data = np.asarray(samples)
        if data.dtype.kind in "iu":
            data = data.astype(np.float32) / float(np.iinfo(data.dtype).max)
        data = data.astype(np.float32, copy=False)
        if data.ndim == 1:
            data = data[:, None]
        if data.ndim != 2 or not len(data) or not sample_rate > 0:
            raise UnitselError("audio samples must be a non-empty (N,) or (N, channels) array "
                               "with a positive sample rate")
        channels = 1 if data.shape[1] == 1 else 2
        planar = np.ascontiguousarray(data[:, :channels].T)

        def frames() -> Iterator:
            import av

            layout = channel_layout(channels)
            for start in range(0, planar.shape[1], _READ_SAMPLES):
                piece = np.ascontiguousarray(planar[:, start:start + _READ_SAMPLES])
                frame = av.AudioFrame.from_ndarray(piece, format="fltp", layout=layout)
                frame.sample_rate = int(sample_rate)
                yield frame

        def chunks() -> Iterator[np.ndarray]:
            return resample(frames(), AUDIO_RATE, channels)

        return cls("samples", len(data) / float(sample_rate), channels, chunks)

    def chunks(self) -> Iterator[np.ndarray]:
        """The whole track as ``(channels, n)`` float32 chunks at :data:`AUDIO_RATE`."""
        return self._chunks()


class AudioFeed:
    """An :class:`AudioTrack` handed out in pieces up to given times, cut or padded with silence
    to exactly the times asked for (the encoder keeps the audio up with the video)."""

    def __init__(self, audio: AudioTrack):
        self.channels = audio.channels
        self._chunks = audio.chunks()
        self._buffer = np.zeros((audio.channels, 0), dtype=np.float32)
        self._done = False
        self.sent = 0

    def until(self, seconds: float) -> np.ndarray | None:
        """``(channels, n)`` samples from the previous call up to ``seconds`` (None if none)."""
        wanted = round(seconds * AUDIO_RATE) - self.sent
        if wanted <= 0:
            return None
        pieces, have = [self._buffer], self._buffer.shape[1]
        while have < wanted and not self._done:
            chunk = next(self._chunks, None)
            if chunk is None:
                self._done = True
            else:
                pieces.append(chunk)
                have += chunk.shape[1]
        if have < wanted:  # the track has ended: silence
            pieces.append(np.zeros((self.channels, wanted - have), dtype=np.float32))
        joined = np.concatenate(pieces, axis=1) if len(pieces) > 1 else pieces[0]
        out, self._buffer = joined[:, :wanted], joined[:, wanted:]
        self.sent += wanted
        return np.ascontiguousarray(out, dtype=np.float32)


__all__ = [
    "AUDIO_RATE",
    "AudioFeed",
    "AudioFile",
    "AudioReadError",
    "AudioTrack",
    "channel_layout",
    "resample",
]
