"""Packages whose public names load on first use (PEP 562), so that ``import unitsel`` and each
room's ``__init__`` stay cheap and a command pays only for the stages it runs (DESIGN.md §11;
the way scikit-image and librosa use ``lazy_loader``)."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def attach(package: str, homes: Mapping[str, str]
           ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``: each name of ``homes`` is imported from its
    module (absolute, or relative to ``package``) when first asked for, then kept.

    ::

        __getattr__, __dir__ = attach(__name__, {"Corpus": "reader"})
    """

    def __getattr__(name: str) -> Any:
        home = homes.get(name)
        if home is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module = home if home.startswith("unitsel.") else f"{package}.{home}"
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *homes})

    return __getattr__, __dir__


__all__ = ["attach"]
