"""Unit hardness H(u) (DESIGN.md §4): the inventory defaults, the corpus estimator, and the
hardness a corpus stores.

Hardness (:func:`estimate_hardness`)
    H(u) = clip(1 − mean_k |f_k − mean(f_u)|² / mean over all instances |f − mean(f)|², 0, 1),
    the pooled spread taken over every instance given. A unit that looks the same in every
    context is hard. Labels with fewer than ``min_count`` instances keep their default; the
    :class:`Hardness` result stores both and says which labels were estimated.

A corpus stores its :class:`Hardness` as JSON (the ``hardness`` statistics written by
``corpus_tools.stats``); :func:`corpus_hardness` decodes it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from unitsel.select.statistics import FORMAT_VERSION, check_format, sample_arrays
from unitsel.text.inventory import get_language

_FORMAT_HARDNESS = "unitsel.hardness"

HARD_UNIT = 0.6
"""Hardness from which a unit dictates the mouth (the default bilabials, labiodentals and
rounded vowels, DESIGN.md §4): the renderer's join morph leaves a run holding one a frame
unblended (:mod:`unitsel.render.timewarp`), and one shorter than a frame still gets a frame
(:func:`unitsel.corpus.clips.visible_times`, the renderer's and the guide's)."""


def default_hardness(language: str) -> dict[str, float]:
    """The inventory's default hardness H(u) of every unit (``UnitInfo.hardness``)."""
    return {label: info.hardness for label, info in get_language(language).units.items()}


@dataclass
class Hardness:
    """Unit hardness with its provenance (DESIGN.md §4: store both, say which is used).

    Attributes
    ----------
    values : dict of str to float
        The hardness to use: the estimate for labels in ``estimated``, else the default.
    estimated : set of str
        Labels whose value was estimated from samples.
    source : str
        ``"default"``, or what the estimates were measured on (``"corpus"``).
    defaults : dict of str to float
        The defaults the estimates replace.
    counts : dict of str to int
        Instances per label seen by the estimator.
    """

    values: dict[str, float]
    estimated: set[str] = field(default_factory=set)
    source: str = "default"
    defaults: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)

    @classmethod
    def default(cls, language: str) -> Hardness:
        """The inventory defaults, nothing estimated."""
        values = default_hardness(language)
        return cls(dict(values), set(), "default", dict(values), {})

    def __getitem__(self, label: str) -> float:
        return self.values[label]

    def __contains__(self, label: object) -> bool:
        return label in self.values

    def get(self, label: str, default: float | None = None) -> float | None:
        return self.values.get(label, default)

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": _FORMAT_HARDNESS,
            "version": FORMAT_VERSION,
            "source": self.source,
            "values": dict(self.values),
            "estimated": sorted(self.estimated),
            "defaults": dict(self.defaults),
            "counts": dict(self.counts),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Hardness:
        check_format(data, _FORMAT_HARDNESS)
        try:
            values = {str(k): float(v) for k, v in data["values"].items()}
        except KeyError:
            raise ValueError("hardness document lacks the 'values' field") from None
        estimated = set(data.get("estimated", ()))
        if not estimated <= set(values):
            raise ValueError(
                f"hardness document: estimated labels {sorted(estimated - set(values))} "
                "have no value"
            )
        return cls(
            values,
            estimated,
            str(data.get("source", "default")),
            {str(k): float(v) for k, v in data.get("defaults", {}).items()},
            {str(k): int(v) for k, v in data.get("counts", {}).items()},
        )

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent, ensure_ascii=False)

    @classmethod
    def from_json(cls, text: str) -> Hardness:
        return cls.from_dict(json.loads(text))


def estimate_hardness(
    samples: Mapping[str, ArrayLike],
    defaults: Mapping[str, float] | None = None,
    min_count: int = 3,
    source: str = "corpus",
    prior_clips: float = 0.0,
) -> Hardness:
    """Estimate H(u) from the mouth-shape features of each unit's instances (DESIGN.md §4).

    H(u) = clip(1 − mean_k |f_k − mean(f_u)|² / mean over all instances |f − mean(f)|², 0, 1)

    With ``prior_clips = k > 0`` the estimate is shrunk toward the label's default H₀(u) as if
    the default came from ``k`` clips of its own, and the spread of the ``n`` instances is
    taken unbiased (``n / (n - 1)`` times the mean squared deviation: a few clips always sit
    closer to their own mean than to the unit's):

        H(u) = (n · Ĥ(u) + k · H₀(u)) / (n + k)

    so three clips no longer make a label look hard, and hundreds keep their own estimate.

    Parameters
    ----------
    samples : mapping of str to array_like, shape (n_k, d)
        Feature vectors of the instances of each unit; all instances (also of labels below
        ``min_count``) make up the pooled spread.
    defaults : mapping of str to float, optional
        Hardness kept by labels with fewer than ``min_count`` instances (e.g.
        :func:`default_hardness`). A label with neither is left out of ``values``.
    min_count : int
        Instances a label needs to be estimated.
    source : str
        Recorded in the result.
    prior_clips : float
        Pseudo-count k of the shrinkage toward ``defaults`` (0: none; labels without a default
        are never shrunk).

    Returns
    -------
    Hardness
        When the pooled spread is 0 (every instance identical) nothing can be told apart and
        every label keeps its default (``estimated`` is empty).
    """
    if min_count < 1:
        raise ValueError(f"min_count must be at least 1, got {min_count}")
    if not prior_clips >= 0:
        raise ValueError(f"prior_clips must be 0 or more, got {prior_clips}")
    arrays = sample_arrays(samples)
    defaults = {str(k): float(v) for k, v in (defaults or {}).items()}
    counts = {label: len(a) for label, a in arrays.items()}
    values = dict(defaults)
    estimated: set[str] = set()
    pooled = [a for a in arrays.values() if len(a)]
    if pooled:
        everything = np.concatenate(pooled)
        total_spread = float(np.mean(np.sum((everything - everything.mean(axis=0)) ** 2, axis=1)))
        if total_spread > 0:
            for label, a in arrays.items():
                if len(a) < min_count:
                    continue
                unit_spread = float(np.mean(np.sum((a - a.mean(axis=0)) ** 2, axis=1)))
                prior = defaults.get(label)
                if prior_clips > 0 and prior is not None:
                    n = len(a)
                    unbiased = unit_spread * n / (n - 1) if n > 1 else total_spread
                    own = float(np.clip(1.0 - unbiased / total_spread, 0.0, 1.0))
                    values[label] = (n * own + prior_clips * prior) / (n + prior_clips)
                else:
                    values[label] = float(np.clip(1.0 - unit_spread / total_spread, 0.0, 1.0))
                estimated.add(label)
    return Hardness(values, estimated, source if estimated else "default", defaults, counts)


def corpus_hardness(corpus) -> Hardness:
    """The hardness a corpus stores (its ``hardness`` statistics, DESIGN.md §4): estimated from
    the corpus for the labels in ``estimated``, the inventory default elsewhere.

    Parameters
    ----------
    corpus : unitsel.corpus.Corpus

    Raises
    ------
    UnitselError
        When the corpus has no hardness statistics (:meth:`unitsel.corpus.Corpus.stat`), or
        they do not decode (the corpus is damaged).
    """
    from unitsel.corpus.validate import decode_stat

    return decode_stat(corpus, "hardness", Hardness.from_dict)


__all__ = ["HARD_UNIT", "Hardness", "corpus_hardness", "default_hardness", "estimate_hardness"]
