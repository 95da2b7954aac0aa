"""The corpus format: schema, writer and the one reader (DESIGN.md §6).

A corpus is one directory: an SQLite index (meta, recordings, frames, units and statistics
tables) and five memory-mappable ``.npy`` arrays of per-frame patches, masks and landmarks
(normalised, measured, image).

Modules
    :mod:`unitsel.corpus.schema`
        The layout (file names, SQL schema, dtypes, schema version) and the records the writer
        takes and the reader gives.
    :mod:`unitsel.corpus.arrays`
        The ``.npy`` files the writer grows frame by frame.
    :mod:`unitsel.corpus.writer`
        :class:`CorpusWriter` (writes into a temporary directory, renamed into place when
        complete) and the recovery of interrupted builds.
    :mod:`unitsel.corpus.reader`
        :class:`Corpus`, the only reader (:meth:`Corpus.open`).

The corpus stores its statistics as data (:meth:`Corpus.stat`); the search decodes them into its
own types (``unitsel.select``), so this room never imports the rooms above it.
"""

from __future__ import annotations

from unitsel.corpus.reader import Corpus
from unitsel.corpus.schema import (
    ARRAY_FILES,
    CONTEXT_FIELDS,
    FRAME_DTYPE,
    IMAGE_LANDMARKS_FILE,
    INDEX_FILE,
    LANDMARKS_FILE,
    MASKS_FILE,
    MOUTH_POINTS,
    PATCHES_FILE,
    RAW_LANDMARKS_FILE,
    REQUIRED_STATS,
    REST_SOURCES,
    SCHEMA_VERSION,
    UNIT_DTYPE,
    AudioSource,
    ClipFrames,
    CorpusShapeRanges,
    MouthOffset,
    MouthReference,
    RecordingInfo,
    RecordingLike,
    UnitClip,
    lip_summary,
)
from unitsel.corpus.writer import CorpusWriter, is_corpus, recover_interrupted

__all__ = [
    "ARRAY_FILES",
    "CONTEXT_FIELDS",
    "FRAME_DTYPE",
    "IMAGE_LANDMARKS_FILE",
    "INDEX_FILE",
    "LANDMARKS_FILE",
    "MASKS_FILE",
    "MOUTH_POINTS",
    "PATCHES_FILE",
    "RAW_LANDMARKS_FILE",
    "REQUIRED_STATS",
    "REST_SOURCES",
    "SCHEMA_VERSION",
    "UNIT_DTYPE",
    "AudioSource",
    "ClipFrames",
    "Corpus",
    "CorpusShapeRanges",
    "CorpusWriter",
    "MouthOffset",
    "MouthReference",
    "RecordingInfo",
    "RecordingLike",
    "UnitClip",
    "is_corpus",
    "lip_summary",
    "recover_interrupted",
]
