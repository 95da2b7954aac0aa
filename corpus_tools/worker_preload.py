"""Imported once by the fork server of a :class:`corpus_tools.pool.MeasurePool`: what every
measuring worker needs — the measuring code, dlib's face models, OpenCV on one thread — loaded
before the workers are forked from it, so each starts in milliseconds and shares the models'
memory instead of spending ~3 s of CPU loading its own."""

from __future__ import annotations

import contextlib

import cv2

import corpus_tools.measure  # noqa: F401  (imports the tracker: dlib, numba)
from unitsel.errors import UnitselError
from unitsel.face.tracker import load_face_models

cv2.setNumThreads(1)
with contextlib.suppress(UnitselError):  # a missing model: every measurement reports it
    load_face_models()
