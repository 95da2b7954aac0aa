"""Imported once by the fork server of the demo corpus's pool (``corpus_tools.demo_corpus``):
what a measuring worker needs (:mod:`corpus_tools.worker_preload`) plus the demo speaker's
prepared photo and the DVM, so each worker renders from its first sentence on."""

from __future__ import annotations

import contextlib

import corpus_tools.worker_preload  # noqa: F401
import unitsel.parametric.dvm  # noqa: F401
from unitsel.errors import UnitselError
from unitsel.parametric.photo import prepared_face

with contextlib.suppress(UnitselError):  # each rendering reports it
    prepared_face()
