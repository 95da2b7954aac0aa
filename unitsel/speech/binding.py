"""The espeak-ng library through ctypes: loading, the synthesis call, its events (DESIGN.md §3).

libespeak-ng and its data come from the ``espeakng-loader`` wheel (no system package), loaded
with ctypes by :func:`synthesize` (importing this module loads nothing) and initialised in
synchronous mode with ``espeakINITIALIZE_PHONEME_EVENTS``; the synth callback collects the
samples and the WORD and PHONEME events (positions in samples) as :class:`EspeakEvent` objects.

espeak-ng is not stateless: the same text comes out up to a pitch period (~12 ms a phoneme)
longer or shorter depending on what the library spoke before (its wave generator's phase and
pitch flutter live in static variables; neither ``espeak_ng_SetRandSeed`` nor re-initialising
resets them), and its random numbers (the breath noise of voice variants) are seeded from the
clock. So every synthesis loads the library afresh, seeds its random numbers with
:data:`RANDOM_SEED` and unloads it after (``espeak_Terminate``, then ``dlclose``,
``FreeLibrary`` on Windows): the same text, voice, rate and pitch give the same samples
whatever the process spoke before, in any order, in any worker, at any time. It costs about
3 ms a synthesis and ~3.4 KB of memory that espeak-ng's own terminate does not free (its voice
and translator; ~3.4 MB per 1,000 syntheses in a long-lived studio or batch worker; measured on
this machine, 1.3 KB of it the initialisation alone). The library keeps global state (voice,
parameters, callback), so every synthesis holds one module-wide lock.
"""

from __future__ import annotations

import ctypes
import sys
import threading
from dataclasses import dataclass

import numpy as np

# --- espeak-ng's C interface (speak_lib.h) ---------------------------------------------------

_AUDIO_OUTPUT_SYNCHRONOUS = 2
_INITIALIZE_PHONEME_EVENTS = 0x0001
_INITIALIZE_DONT_EXIT = 0x8000
_CHARS_UTF8 = 1
_PHONEMES_INPUT = 0x100  # [[...]] in the text is phoneme input
_POS_CHARACTER = 1
_PARAM_RATE, _PARAM_PITCH = 1, 3
_EVENT_LIST_TERMINATED = 0
#: The seed of espeak-ng's random numbers (the breath noise of voice variants such as ``f3``),
#: set after every initialisation: espeak-ng seeds them from the clock, so a variant's speech
#: changed from one second to the next (and the aligner's DTW against it with it).
RANDOM_SEED = 1
#: :attr:`EspeakEvent.kind` of a word and of a phoneme (espeakEVENT_WORD, espeakEVENT_PHONEME).
EVENT_WORD, EVENT_PHONEME = 1, 7


class _EventId(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p),
                ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("unique_identifier", ctypes.c_uint),
                ("text_position", ctypes.c_int), ("length", ctypes.c_int),
                ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                ("user_data", ctypes.c_void_p), ("id", _EventId)]


_SynthCallback = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int,
                                  ctypes.POINTER(_Event))


@dataclass(frozen=True)
class EspeakEvent:
    """One WORD or PHONEME event of a synthesis.

    Attributes
    ----------
    kind : int
        :data:`EVENT_WORD` or :data:`EVENT_PHONEME`.
    text_position : int
        1-based character position in the input text.
    sample : int
        Position in the output, in samples.
    name : str
        The phoneme's mnemonic (``""`` for words).
    """

    kind: int
    text_position: int
    sample: int
    name: str


class _Espeak:
    """The library, loaded and initialised for one synthesis (:func:`synthesize`), used under
    :data:`_LOCK`, then closed (:meth:`close`)."""

    def __init__(self) -> None:
        import espeakng_loader

        lib = ctypes.CDLL(espeakng_loader.get_library_path())
        lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p,
                                          ctypes.c_int]
        lib.espeak_Initialize.restype = ctypes.c_int
        lib.espeak_SetSynthCallback.argtypes = [_SynthCallback]
        lib.espeak_SetSynthCallback.restype = None
        lib.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
        lib.espeak_SetVoiceByName.restype = ctypes.c_int
        lib.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.espeak_SetParameter.restype = ctypes.c_int
        lib.espeak_Synth.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint,
                                     ctypes.c_int, ctypes.c_uint, ctypes.c_uint,
                                     ctypes.c_void_p, ctypes.c_void_p]
        lib.espeak_Synth.restype = ctypes.c_int
        lib.espeak_Terminate.restype = ctypes.c_int
        lib.espeak_ng_SetRandSeed.argtypes = [ctypes.c_long]
        lib.espeak_ng_SetRandSeed.restype = None
        data = espeakng_loader.get_data_path().encode()
        rate = lib.espeak_Initialize(_AUDIO_OUTPUT_SYNCHRONOUS, 0, data,
                                     _INITIALIZE_PHONEME_EVENTS | _INITIALIZE_DONT_EXIT)
        if rate <= 0:
            _unload(lib._handle)  # or every later load would reuse this one's state
            raise RuntimeError(f"espeak-ng failed to initialise (data at {data.decode()!r})")
        lib.espeak_ng_SetRandSeed(RANDOM_SEED)  # else seeded from the clock
        self.lib = lib
        self.sample_rate = int(rate)
        self._chunks: list[np.ndarray] = []
        self._events: list[EspeakEvent] = []
        self._callback = _SynthCallback(self._collect)  # kept alive as long as the library
        lib.espeak_SetSynthCallback(self._callback)

    def _collect(self, wav, n_samples: int, events) -> int:
        if n_samples > 0 and wav:
            self._chunks.append(np.ctypeslib.as_array(wav, shape=(n_samples,)).copy())
        i = 0
        while events[i].type != _EVENT_LIST_TERMINATED:
            event = events[i]
            if event.type == EVENT_WORD:
                self._events.append(EspeakEvent(EVENT_WORD, event.text_position, event.sample, ""))
            elif event.type == EVENT_PHONEME:
                name = event.id.string.decode("utf-8", errors="replace")
                self._events.append(EspeakEvent(EVENT_PHONEME, event.text_position,
                                              event.sample, name))
            i += 1
        return 0  # continue synthesis

    def synthesize(self, voice: str, text: str, wpm: int,
                   pitch: int) -> tuple[np.ndarray, list[EspeakEvent]]:
        """int16 samples and the WORD/PHONEME events of ``text`` spoken by ``voice``."""
        if self.lib.espeak_SetVoiceByName(voice.encode()) != 0:
            raise RuntimeError(f"espeak-ng has no voice {voice!r}")
        self.lib.espeak_SetParameter(_PARAM_RATE, int(wpm), 0)
        self.lib.espeak_SetParameter(_PARAM_PITCH, int(pitch), 0)
        self._chunks, self._events = [], []
        data = text.encode("utf-8")
        status = self.lib.espeak_Synth(data, len(data) + 1, 0, _POS_CHARACTER, 0,
                                       _CHARS_UTF8 | _PHONEMES_INPUT, None, None)
        if status != 0:
            raise RuntimeError(f"espeak-ng failed to synthesise {text!r} (error {status})")
        chunks, events = self._chunks, self._events
        self._chunks, self._events = [], []
        samples = np.concatenate(chunks) if chunks else np.zeros(0, np.int16)
        return samples, events

    def close(self) -> None:
        """Terminate espeak-ng and unload the library, so the next load starts from its
        initial state."""
        self.lib.espeak_Terminate()
        handle, self.lib = self.lib._handle, None
        _unload(handle)


def _unload(handle: int) -> None:
    """Unload a library ctypes loaded (``dlclose``; ``FreeLibrary`` on Windows)."""
    import _ctypes  # CPython's own ctypes core: its dlclose/FreeLibrary have no public name

    if sys.platform == "win32":
        _ctypes.FreeLibrary(handle)
    else:
        _ctypes.dlclose(handle)


_LOCK = threading.Lock()


def synthesize(text: str, voice: str, wpm: int, pitch: int
               ) -> tuple[np.ndarray, list[EspeakEvent], int]:
    """Speak ``text`` with espeak-ng, loaded and initialised for this call alone (its output
    depends on nothing but the arguments).

    Parameters
    ----------
    text : str
        espeak-ng's input; ``[[...]]`` is phoneme input.
    voice : str
        A voice name, with an optional ``+variant``.
    wpm : int
        Speaking rate, words per minute.
    pitch : int
        Base pitch, 0–100.

    Returns
    -------
    samples : ndarray of int16
    events : list of EspeakEvent
        The WORD and PHONEME events, in order.
    sample_rate : int

    Raises
    ------
    RuntimeError
        When espeak-ng fails to initialise, lacks the voice or fails to synthesise.
    OSError
        When the library cannot be loaded.
    """
    with _LOCK:
        engine = _Espeak()
        try:
            samples, events = engine.synthesize(voice, text, wpm, pitch)
        finally:
            engine.close()
        return samples, events, engine.sample_rate


__all__ = ["EVENT_PHONEME", "EVENT_WORD", "EspeakEvent", "synthesize"]
