"""The cached demo corpus of ``unitsel say``.

The demo corpus (:mod:`corpus_tools.demo_corpus`: the astronaut photo moved by the WB-DVM,
recorded and indexed through the normal corpus builder) is built on first use into the user
cache directory and reused afterwards:

- folder: ``$UNITSEL_CACHE_DIR``, else ``$XDG_CACHE_HOME/unitsel``, else ``~/.cache/unitsel``;
  the corpus is ``demo-LANG/`` there, its recordings ``demo-LANG.recordings/``, and
  ``demo-LANG.json`` says which unitsel version built it with which settings;
- ``$UNITSEL_DEMO_SENTENCES`` sets how many sentences it records (default
  :func:`corpus_tools.demo_corpus.default_sentences`; fewer build faster and cover less);
- it is rebuilt when unitsel's version, the demo speaker's
  (:data:`corpus_tools.demo_corpus.SPEAKER_VERSION`) or the scripts'
  (:data:`corpus_tools.demo_corpus.SCRIPT_VERSION`) changes, when the settings differ, with
  ``--rebuild``, and when the cached corpus does not open or its arrays do not match its index
  (a corrupted cache is detected and rebuilt, never used).

"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from corpus_tools.demo_corpus import (
    SCRIPT_VERSION,
    SPEAKER_VERSION,
    build_demo_corpus,
    default_sentences,
    speech_available,
)
from unitsel import __version__
from unitsel.corpus import Corpus
from unitsel.corpus.schema import SCHEMA_VERSION
from unitsel.errors import UnitselError
from unitsel.face.canonical import PATCH_SAMPLING
from unitsel.files import user_cache_dir

#: The most processes :func:`demo_workers` uses.
MAX_WORKERS = 8


def cache_dir() -> Path:
    """Where the demo corpus is cached (module docstring; :func:`unitsel.files.user_cache_dir`)."""
    return user_cache_dir()


def demo_workers() -> int:
    """Processes that build the demo corpus: every CPU (at most :data:`MAX_WORKERS`); this
    process only writes."""
    return max(1, min(MAX_WORKERS, os.cpu_count() or 1))


def _settings(language: str) -> dict:
    sentences = os.environ.get("UNITSEL_DEMO_SENTENCES") or default_sentences(language)
    try:
        sentences = int(sentences)
    except ValueError:
        raise UnitselError(
            f"UNITSEL_DEMO_SENTENCES must be a whole number, got {sentences!r}") from None
    return {"unitsel": __version__, "speaker": SPEAKER_VERSION, "script": SCRIPT_VERSION,
            "language": language, "sentences": sentences, "seed": 0,
            "speech": speech_available(),
            "patches": PATCH_SAMPLING, "schema": SCHEMA_VERSION}


def _usable(corpus_path: Path, stamp: Path, settings: dict) -> str | None:
    """None when the cached corpus can be used, else why it cannot."""
    if not corpus_path.exists():
        return "not built yet"
    try:
        recorded = json.loads(stamp.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "its build record is missing or unreadable"
    if recorded != settings:
        return f"it was built by unitsel {recorded.get('unitsel', '?')} with other settings"
    try:
        with Corpus.open(corpus_path) as corpus:
            n = len(corpus.frame_table)
            for array in (corpus.patches, corpus.masks, corpus.landmarks,
                          corpus.raw_landmarks):
                if len(array) != n:
                    return "its arrays do not match its index"
            if not len(corpus.units) or not corpus.units["usable"].any():
                return "it has no usable clips"
            for recording in corpus.recordings:
                if not Path(recording.path).is_file():
                    return f"its recording {recording.path} is missing"
    except (UnitselError, OSError, ValueError, KeyError) as error:
        return f"it is damaged ({error})"
    return None


def ensure_demo_corpus(language: str = "zh", *, rebuild: bool = False,
                       quiet: bool = False) -> Path:
    """The cached demo corpus of ``language``, built (or rebuilt) first when needed."""
    folder = cache_dir()
    corpus_path = folder / f"demo-{language}"
    stamp = folder / f"demo-{language}.json"
    settings = _settings(language)
    why = "--rebuild" if rebuild else _usable(corpus_path, stamp, settings)
    if why is None:
        return corpus_path
    print(f"unitsel say: building the {language} demo corpus in {corpus_path} ({why}); "
          "this happens once and takes about a minute on two cores (more on a busy machine)",
          file=sys.stderr)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UnitselError(f"cannot create the cache folder {folder} ({error}); set "
                           "UNITSEL_CACHE_DIR to a writable folder") from None
    stamp.unlink(missing_ok=True)
    if corpus_path.exists() and not (corpus_path / "index.sqlite").exists():
        raise UnitselError(f"{corpus_path} exists and is not a corpus; move it away")
    build_demo_corpus(corpus_path, language, sentences=settings["sentences"],
                      seed=settings["seed"], speech=settings["speech"],
                      show_progress=not quiet, workers=demo_workers())
    tmp = stamp.with_name(f".{stamp.name}.part")
    tmp.write_text(json.dumps(settings), encoding="utf-8")
    tmp.replace(stamp)
    return corpus_path


__all__ = ["cache_dir", "ensure_demo_corpus"]
