"""Visual confusion trees (视觉混淆树) and unit hardness (DESIGN.md §4).

Confusion trees
    Agglomerative clustering (``scipy.cluster.hierarchy``, average linkage, Euclidean) of per-unit
    mouth-shape feature vectors. The distance of two units is the cophenetic merge height of their
    leaves divided by the height of the root, so D ∈ [0, 1], D(a, a) = 0, and D is an ultrametric:
    D(a, c) ≤ max(D(a, b), D(b, c)). A label that is not a leaf of the tree has D = 1 to every
    other label (and 0 to itself). When every leaf has the same features the root height is 0 and
    distinct labels get D = 0: nothing in the features tells them apart, so they are fully
    confusable (the same rule that gives units of one static viseme class D = 0 in the default
    trees).

    Each language has two trees (:class:`ConfusionTrees`): Mandarin ``initials`` and ``finals``,
    English ``consonants`` and ``vowels``. Units of different trees have D = 1. ``sil`` is a leaf
    of the finals/vowels tree (``UnitInfo.tree``).

Default trees (:func:`default_trees`)
    Built from the static viseme classes (DESIGN.md §3). Each class has a prototype mouth shape,
    eight values in [0, 1] (:data:`MOUTH_FEATURES`); a unit's feature vector is its class sequence
    (``UnitInfo.sequence``, e.g. ``ia`` = (14, 8)) resampled by linear interpolation to three
    positions (start, middle, end) and concatenated, so a single-class unit holds its shape
    throughout and a compound final sits between its component vowels. Units of one class have
    identical vectors and merge first (at height 0, D = 0).

    Prototype mouth shapes. Columns: jaw opening, lip opening (vertical aperture), lip width
    (0 pursed, 0.5 rest, 1 spread), rounding/protrusion, lip closure (1 lips pressed together),
    labiodental contact (lower lip on upper teeth), teeth visible, tongue visible.

    Mandarin, the seed's 20 classes:

    ==  ==================  ====  ====  =====  =====  =====  =====  =====  ======  ===========
    id  units               jaw   lips  width  round  close  labio  teeth  tongue  reasoning
    ==  ==================  ====  ====  =====  =====  =====  =====  =====  ======  ===========
    0   neutral (sil)       0.10  0.05  0.50   0.10   0.60   0      0      0       relaxed lips
                                                                                   lightly
                                                                                   together
    1   b p m               0.15  0     0.50   0.10   1      0      0      0       lips must
                                                                                   close
    2   f                   0.15  0.10  0.50   0      0      1      0.60   0       lower lip on
                                                                                   upper teeth
    3   d t n l             0.30  0.30  0.55   0.05   0      0      0.50   0.30    tongue tip at
                                                                                   the ridge,
                                                                                   lips free
    4   g k h               0.35  0.30  0.50   0.05   0      0      0.40   0       tongue back,
                                                                                   lips free
    5   j q x               0.15  0.15  0.75   0.10   0      0      0.80   0.10    spread, teeth
                                                                                   near closed
    6   zh ch sh r          0.20  0.20  0.40   0.50   0      0      0.50   0.10    retroflex,
                                                                                   slight
                                                                                   protrusion
    7   z c s               0.10  0.10  0.70   0.05   0      0      0.90   0.10    teeth together
                                                                                   and visible
    8   a ang               1     1     0.60   0      0      0      0.30   0.20    widest open
    9   ai an               0.80  0.75  0.70   0      0      0      0.40   0.20    open, spreading
    10  ao                  0.80  0.75  0.40   0.45   0      0      0.20   0.10    open, rounding
    11  e eng               0.45  0.40  0.60   0.05   0      0      0.40   0.10    mid, unrounded
    12  ei en               0.35  0.30  0.70   0      0      0      0.50   0.10    mid-close,
                                                                                   spread
    13  er                  0.40  0.35  0.45   0.30   0      0      0.40   0.20    mid, curled
                                                                                   tongue
    14  i, -i after z/c/s   0.10  0.15  0.90   0      0      0      0.70   0       close, widest
                                                                                   spread
    15  o                   0.50  0.45  0.25   0.80   0      0      0.10   0       mid, rounded
    16  ou                  0.40  0.35  0.25   0.75   0      0      0.10   0       mid, rounded
    17  u                   0.15  0.10  0.10   1      0      0      0      0       close, most
                                                                                   rounded
    18  ü                   0.10  0.10  0.15   0.90   0      0      0.10   0       close, rounded
    19  -i after zh/ch/sh/r 0.20  0.20  0.50   0.30   0      0      0.50   0.10    like zh ch sh
                                                                                   r, less round
    ==  ==================  ====  ====  =====  =====  =====  =====  =====  ======  ===========

    English, the 11 Jeffers & Barley classes plus silence (``unitsel.text.inventory``):

    ==  =======================  ====  ====  =====  =====  =====  =====  =====  ======
    id  units                    jaw   lips  width  round  close  labio  teeth  tongue
    ==  =======================  ====  ====  =====  =====  =====  =====  =====  ======
    0   neutral (sil)            0.10  0.05  0.50   0.10   0.60   0      0      0
    1   f v                      0.15  0.10  0.50   0      0      1      0.60   0
    2   er ow r w uh uw          0.25  0.20  0.20   0.85   0      0      0.10   0
    3   b p m                    0.15  0     0.50   0.10   1      0      0      0
    4   aw                       0.75  0.70  0.40   0.45   0      0      0.20   0.10
    5   dh th                    0.20  0.20  0.55   0      0      0      0.80   1
    6   ch jh sh zh              0.20  0.25  0.35   0.60   0      0      0.60   0
    7   oy ao                    0.60  0.55  0.30   0.70   0      0      0.10   0
    8   s z                      0.10  0.10  0.70   0.05   0      0      0.90   0.10
    9   aa ae ah ay eh ey ih     0.55  0.50  0.70   0      0      0      0.50   0.10
        iy y
    10  d l n t                  0.30  0.30  0.55   0.05   0      0      0.50   0.30
    11  g k ng hh                0.35  0.30  0.50   0.05   0      0      0.40   0
    ==  =======================  ====  ====  =====  =====  =====  =====  =====  ======

    Reasoning for English as for Mandarin: 1 labiodental, 2 rounded and protruded (w, r, the
    back rounded vowels and r-coloured er), 3 bilabial closure, 4 an open vowel closing to round
    (as Mandarin ao), 5 the tongue tip between the teeth, 6 protruded post-alveolars, 7 open
    rounded, 8 teeth together (as z c s), 9 the broad unrounded-vowel class (prototype in the
    middle of its range, from open aa to spread iy), 10 and 11 tongue-only consonants (as
    Mandarin d t n l and g k h). Class 4 is listed for completeness: ``AW`` moves 9 → 2 and
    diphthongs use their sequence.

Corpus trees (:func:`trees_from_samples`)
    The same clustering of a corpus's own per-unit mean features. A label with fewer than
    ``min_count`` instances cannot use its default features (another scale), and leaving it out
    (D = 1 to all) would leave the search's backoff nothing to back off to. So it is placed at the
    mean of the measured members of its tree that share its default shape (same class sequence,
    e.g. ``iang`` at ``ia``), else those of its static viseme class; with neither it is left out.
    :attr:`ConfusionTrees.imputed` records which labels were placed and from which.

Hardness (:func:`estimate_hardness`)
    H(u) = clip(1 − mean_k |f_k − mean(f_u)|² / mean over all instances |f − mean(f)|², 0, 1),
    the pooled spread taken over every instance given. A unit that looks the same in every
    context is hard. Labels with fewer than ``min_count`` instances keep their default; the
    :class:`Hardness` result stores both and says which labels were estimated.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.cluster import hierarchy
from scipy.spatial.distance import pdist

from unitsel.text.inventory import Language, get_language

#: Names of the prototype mouth-shape features, in vector order (values in [0, 1]).
MOUTH_FEATURES = (
    "jaw_opening",
    "lip_opening",
    "lip_width",
    "rounding",
    "lip_closure",
    "labiodental",
    "teeth_visible",
    "tongue_visible",
)

#: Positions a unit's class sequence is resampled to (start, middle, end).
SEQUENCE_POSITIONS = 3

_NEUTRAL = (0.10, 0.05, 0.50, 0.10, 0.60, 0.0, 0.0, 0.0)
_BILABIAL = (0.15, 0.0, 0.50, 0.10, 1.0, 0.0, 0.0, 0.0)
_LABIODENTAL = (0.15, 0.10, 0.50, 0.0, 0.0, 1.0, 0.60, 0.0)
_ALVEOLAR = (0.30, 0.30, 0.55, 0.05, 0.0, 0.0, 0.50, 0.30)
_VELAR = (0.35, 0.30, 0.50, 0.05, 0.0, 0.0, 0.40, 0.0)
_SIBILANT = (0.10, 0.10, 0.70, 0.05, 0.0, 0.0, 0.90, 0.10)
_OPEN_ROUNDING = (0.80, 0.75, 0.40, 0.45, 0.0, 0.0, 0.20, 0.10)

#: Prototype mouth shape of each Mandarin viseme class (table in the module docstring).
ZH_VISEME_PROTOTYPES: dict[int, tuple[float, ...]] = {
    0: _NEUTRAL,
    1: _BILABIAL,
    2: _LABIODENTAL,
    3: _ALVEOLAR,
    4: _VELAR,
    5: (0.15, 0.15, 0.75, 0.10, 0.0, 0.0, 0.80, 0.10),
    6: (0.20, 0.20, 0.40, 0.50, 0.0, 0.0, 0.50, 0.10),
    7: _SIBILANT,
    8: (1.0, 1.0, 0.60, 0.0, 0.0, 0.0, 0.30, 0.20),
    9: (0.80, 0.75, 0.70, 0.0, 0.0, 0.0, 0.40, 0.20),
    10: _OPEN_ROUNDING,
    11: (0.45, 0.40, 0.60, 0.05, 0.0, 0.0, 0.40, 0.10),
    12: (0.35, 0.30, 0.70, 0.0, 0.0, 0.0, 0.50, 0.10),
    13: (0.40, 0.35, 0.45, 0.30, 0.0, 0.0, 0.40, 0.20),
    14: (0.10, 0.15, 0.90, 0.0, 0.0, 0.0, 0.70, 0.0),
    15: (0.50, 0.45, 0.25, 0.80, 0.0, 0.0, 0.10, 0.0),
    16: (0.40, 0.35, 0.25, 0.75, 0.0, 0.0, 0.10, 0.0),
    17: (0.15, 0.10, 0.10, 1.0, 0.0, 0.0, 0.0, 0.0),
    18: (0.10, 0.10, 0.15, 0.90, 0.0, 0.0, 0.10, 0.0),
    19: (0.20, 0.20, 0.50, 0.30, 0.0, 0.0, 0.50, 0.10),
}

#: Prototype mouth shape of each English (Jeffers & Barley) viseme class.
EN_VISEME_PROTOTYPES: dict[int, tuple[float, ...]] = {
    0: _NEUTRAL,
    1: _LABIODENTAL,
    2: (0.25, 0.20, 0.20, 0.85, 0.0, 0.0, 0.10, 0.0),
    3: _BILABIAL,
    4: (0.75, 0.70, 0.40, 0.45, 0.0, 0.0, 0.20, 0.10),
    5: (0.20, 0.20, 0.55, 0.0, 0.0, 0.0, 0.80, 1.0),
    6: (0.20, 0.25, 0.35, 0.60, 0.0, 0.0, 0.60, 0.0),
    7: (0.60, 0.55, 0.30, 0.70, 0.0, 0.0, 0.10, 0.0),
    8: _SIBILANT,
    9: (0.55, 0.50, 0.70, 0.0, 0.0, 0.0, 0.50, 0.10),
    10: _ALVEOLAR,
    11: _VELAR,
}

VISEME_PROTOTYPES = {"zh": ZH_VISEME_PROTOTYPES, "en": EN_VISEME_PROTOTYPES}

_FORMAT_TREE = "unitsel.confusion_tree"
_FORMAT_TREES = "unitsel.confusion_trees"
_FORMAT_HARDNESS = "unitsel.hardness"
_FORMAT_VERSION = 1


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _check_format(data: Mapping, expected: str) -> None:
    fmt = data.get("format", expected)
    if fmt != expected:
        raise ValueError(f"expected a {expected!r} document, got format {fmt!r}")
    version = data.get("version", _FORMAT_VERSION)
    if version != _FORMAT_VERSION:
        raise ValueError(
            f"{expected} version {version!r} is not supported (this unitsel reads version "
            f"{_FORMAT_VERSION}); rebuild the corpus statistics with this version"
        )


# --- one tree --------------------------------------------------------------------------------


class ConfusionTree:
    """A visual confusion tree over unit labels (DESIGN.md §4).

    Build one with :meth:`from_features`; the constructor takes an existing linkage (as read back
    by :meth:`from_dict`).

    Parameters
    ----------
    name : str
        The tree's name (``initials``, ``finals``, ``consonants``, ``vowels`` or any other).
    labels : sequence of str
        Leaf labels, in the order of the rows of ``features``.
    features : array_like, shape (n, d)
        The feature vector of each leaf.
    linkage : array_like, shape (n - 1, 4)
        A monotonic SciPy linkage matrix over the ``n`` leaves.

    Attributes
    ----------
    matrix : ndarray, shape (n, n)
        D between every pair of leaves, read-only, in ``labels`` order.
    root_height : float
        Merge height of the root (0 for fewer than two leaves or identical features).
    """

    def __init__(
        self, name: str, labels: Sequence[str], features: ArrayLike, linkage: ArrayLike
    ) -> None:
        self.name = str(name)
        self.labels: tuple[str, ...] = tuple(labels)
        n = len(self.labels)
        if len(set(self.labels)) != n:
            dup = sorted({x for x in self.labels if self.labels.count(x) > 1})
            raise ValueError(f"confusion tree {self.name!r}: duplicate labels {dup}")
        feats = np.asarray(features, dtype=np.float64)
        if n == 0:
            feats = feats.reshape(0, feats.shape[-1] if feats.ndim == 2 else 0)
        if feats.ndim != 2 or feats.shape[0] != n:
            raise ValueError(
                f"confusion tree {self.name!r}: features must have one row per label "
                f"({n}), got shape {feats.shape}"
            )
        _check_finite_rows(self.name, self.labels, feats)
        z = np.asarray(linkage, dtype=np.float64) if n > 1 else np.zeros((0, 4))
        if n > 1:
            if z.shape != (n - 1, 4) or not hierarchy.is_valid_linkage(z):
                raise ValueError(
                    f"confusion tree {self.name!r}: not a valid linkage matrix over {n} leaves"
                )
            if not hierarchy.is_monotonic(z):
                raise ValueError(
                    f"confusion tree {self.name!r}: linkage heights are not monotonic, so the "
                    "merge heights are not a distance; rebuild it with from_features"
                )
        self.features = _read_only(feats.copy())
        self.linkage = _read_only(z.copy())
        self._index = {label: i for i, label in enumerate(self.labels)}

        # D(a, b) = cophenetic merge height / root height (DESIGN.md §4).
        self.root_height = float(z[:, 2].max()) if n > 1 else 0.0
        matrix = np.zeros((n, n))
        if n > 1 and self.root_height > 0:
            matrix = hierarchy.cophenet(z)
            matrix = np.clip(_squareform(matrix, n) / self.root_height, 0.0, 1.0)
        self.matrix = _read_only(matrix)
        # One extra column of 1s: row lookups with index -1 (label not in the tree) give D = 1.
        self._padded = np.ones((n, n + 1))
        self._padded[:, :n] = matrix

    @classmethod
    def from_features(cls, name: str, features: Mapping[str, ArrayLike]) -> ConfusionTree:
        """Cluster per-unit feature vectors into a tree (average linkage, Euclidean).

        Parameters
        ----------
        name : str
            The tree's name.
        features : mapping of str to array_like, shape (d,)
            One feature vector per label, all of the same length and finite.

        Raises
        ------
        ValueError
            A vector with NaN/infinite values, of the wrong shape or length; the message names
            the label.
        """
        labels = list(features)
        rows = []
        width = None
        for label in labels:
            vector = np.asarray(features[label], dtype=np.float64)
            if vector.ndim != 1:
                raise ValueError(
                    f"confusion tree {name!r}: the features of {label!r} must be one vector, "
                    f"got shape {vector.shape}"
                )
            if width is None:
                width = vector.shape[0]
            elif vector.shape[0] != width:
                raise ValueError(
                    f"confusion tree {name!r}: the features of {label!r} have "
                    f"{vector.shape[0]} values, the others {width}"
                )
            rows.append(vector)
        feats = np.array(rows) if rows else np.zeros((0, 0))
        _check_finite_rows(name, labels, feats)
        z = (
            # condensed distances: an (n, n) observation array must not be read as a distance matrix
            hierarchy.linkage(pdist(feats, metric="euclidean"), method="average")
            if len(labels) > 1
            else np.zeros((0, 4))
        )
        return cls(name, labels, feats, z)

    def __len__(self) -> int:
        return len(self.labels)

    def __contains__(self, label: object) -> bool:
        return label in self._index

    def __repr__(self) -> str:
        return f"ConfusionTree({self.name!r}, {len(self)} labels)"

    def index(self, label: str) -> int:
        """Row of ``label`` in :attr:`matrix`; ``KeyError`` names a label not in the tree."""
        try:
            return self._index[label]
        except KeyError:
            raise KeyError(f"{label!r} is not a leaf of confusion tree {self.name!r}") from None

    def distance(self, a: str, b: str) -> float:
        """D(a, b) ∈ [0, 1]: 0 when equal, 1 when either label is not in the tree."""
        if a == b:
            return 0.0
        i = self._index.get(a)
        j = self._index.get(b)
        if i is None or j is None:
            return 1.0
        return float(self.matrix[i, j])

    def distances(self, a: str, others: Sequence[str]) -> np.ndarray:
        """D(a, o) for every ``o`` in ``others``, as a float array (same rules as distance)."""
        i = self._index.get(a)
        if i is None:
            return np.array([0.0 if o == a else 1.0 for o in others])
        index = self._index
        cols = np.fromiter((index.get(o, -1) for o in others), dtype=np.intp, count=len(others))
        return self._padded[i, cols]

    # JSON ------------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: name, labels, linkage matrix and features."""
        return {
            "format": _FORMAT_TREE,
            "version": _FORMAT_VERSION,
            "name": self.name,
            "labels": list(self.labels),
            "linkage": self.linkage.tolist(),
            "features": self.features.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ConfusionTree:
        """Inverse of :meth:`to_dict` (uses the stored linkage, does not re-cluster)."""
        _check_format(data, _FORMAT_TREE)
        try:
            name, labels, z, feats = data["name"], data["labels"], data["linkage"], data["features"]
        except KeyError as missing:
            raise ValueError(f"confusion tree document lacks the {missing} field") from None
        if not all(isinstance(label, str) for label in labels):
            raise ValueError(f"confusion tree {name!r}: labels must be strings")
        return cls(name, labels, feats if len(labels) else np.zeros((0, 0)), z)

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent, ensure_ascii=False)

    @classmethod
    def from_json(cls, text: str) -> ConfusionTree:
        return cls.from_dict(json.loads(text))

    # Plot ------------------------------------------------------------------------------------

    def plot(self, path: str | Path) -> Path:
        """Write the dendrogram as a PNG (y-axis: normalised distance D) and return its path."""
        from matplotlib.figure import Figure  # lazy: plotting is optional at run time

        path = Path(path)
        fig = Figure(figsize=(max(6.0, 0.32 * len(self) + 1.5), 4.5), layout="constrained")
        self._draw(fig.add_subplot())
        fig.savefig(path, format="png", dpi=120)
        return path

    def _draw(self, ax) -> None:
        n = len(self)
        if n > 1:
            z = np.array(self.linkage)
            if self.root_height > 0:
                z[:, 2] /= self.root_height
            hierarchy.dendrogram(
                z, labels=list(self.labels), ax=ax, leaf_rotation=90, leaf_font_size=10,
                color_threshold=0.7, above_threshold_color="0.4",
            )
        else:
            ax.set_xticks([5.0] * n, list(self.labels))
            ax.set_xlim(0, 10)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("normalised distance D")
        ax.set_title(self.name)


def _squareform(condensed: np.ndarray, n: int) -> np.ndarray:
    matrix = np.zeros((n, n))
    rows, cols = np.triu_indices(n, k=1)
    matrix[rows, cols] = condensed
    matrix[cols, rows] = condensed
    return matrix


def _check_finite_rows(name: str, labels: Sequence[str], feats: np.ndarray) -> None:
    if feats.size and not np.isfinite(feats).all():
        bad = [labels[i] for i in np.flatnonzero(~np.isfinite(feats).all(axis=1))]
        raise ValueError(
            f"confusion tree {name!r}: the features of {', '.join(map(repr, bad))} contain "
            "NaN or infinite values; drop the unmeasurable instances before averaging"
        )


# --- the two trees of a language ------------------------------------------------------------


@dataclass
class ConfusionTrees:
    """The two confusion trees of a language (DESIGN.md §4).

    Parameters
    ----------
    language : str
        ``"zh"`` (trees ``initials``, ``finals``) or ``"en"`` (``consonants``, ``vowels``).
    trees : dict of str to ConfusionTree
        Keyed by tree name; each leaf must belong to that tree in the inventory
        (``UnitInfo.tree``). A tree not given is empty (D = 1 between its units).
    source : str
        Where the trees come from: ``"default"`` (static viseme classes) or ``"corpus"``.
    imputed : dict of str to list of str
        Labels placed at the mean of measured labels (corpus trees), and those labels.
    """

    language: str
    trees: dict[str, ConfusionTree]
    source: str = "default"
    imputed: dict[str, list[str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        inventory = get_language(self.language)
        self._inventory = inventory
        self.trees = dict(self.trees)
        unknown = set(self.trees) - set(inventory.trees)
        if unknown:
            raise ValueError(
                f"{inventory.name} has the confusion trees {', '.join(inventory.trees)}, "
                f"not {', '.join(sorted(unknown))}"
            )
        for name in inventory.trees:
            self.trees.setdefault(name, ConfusionTree(name, [], np.zeros((0, 0)), []))
        for name, tree in self.trees.items():
            if tree.name != name:
                raise ValueError(f"the tree stored as {name!r} is named {tree.name!r}")
            for label in tree.labels:
                if label not in inventory:
                    raise ValueError(
                        f"confusion tree {name!r}: {label!r} is not a {inventory.name} unit"
                    )
                if inventory.units[label].tree != name:
                    raise ValueError(
                        f"confusion tree {name!r}: {label!r} belongs to the "
                        f"{inventory.units[label].tree!r} tree"
                    )

    def tree_of(self, label: str) -> ConfusionTree | None:
        """The tree ``label`` belongs to, or None for a label not in the inventory."""
        info = self._inventory.units.get(label)
        return None if info is None else self.trees[info.tree]

    def distance(self, a: str, b: str) -> float:
        """D(a, b): the tree distance, 1 for units of different trees or not in their tree."""
        if a == b:
            return 0.0
        tree = self.tree_of(a)
        # Labels are unique across a language's trees, so a unit of another tree is never a leaf.
        return 1.0 if tree is None else tree.distance(a, b)

    def distances(self, a: str, others: Sequence[str]) -> np.ndarray:
        """D(a, o) for every ``o`` in ``others`` (vectorised :meth:`distance`)."""
        tree = self.tree_of(a)
        if tree is None:
            return np.array([0.0 if o == a else 1.0 for o in others])
        return tree.distances(a, others)

    def distance_matrix(self, labels: Sequence[str]) -> np.ndarray:
        """D between every pair of ``labels``, shape (len(labels), len(labels))."""
        return np.array([self.distances(a, labels) for a in labels]).reshape(
            len(labels), len(labels)
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": _FORMAT_TREES,
            "version": _FORMAT_VERSION,
            "language": self.language,
            "source": self.source,
            "trees": {name: tree.to_dict() for name, tree in self.trees.items()},
            "imputed": {label: list(src) for label, src in self.imputed.items()},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ConfusionTrees:
        _check_format(data, _FORMAT_TREES)
        try:
            trees = {name: ConfusionTree.from_dict(t) for name, t in data["trees"].items()}
            return cls(data["language"], trees, data.get("source", "default"),
                       {k: list(v) for k, v in data.get("imputed", {}).items()})
        except KeyError as missing:
            raise ValueError(f"confusion trees document lacks the {missing} field") from None

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent, ensure_ascii=False)

    @classmethod
    def from_json(cls, text: str) -> ConfusionTrees:
        return cls.from_dict(json.loads(text))

    def plot(self, path: str | Path) -> Path:
        """Write both dendrograms into one PNG and return its path."""
        from matplotlib.figure import Figure

        path = Path(path)
        names = self._inventory.trees
        widths = [max(4.0, 0.32 * len(self.trees[n]) + 1.0) for n in names]
        fig = Figure(figsize=(sum(widths), 4.5), layout="constrained")
        axes = fig.subplots(1, 2, width_ratios=widths)
        for ax, name in zip(axes, names, strict=True):
            self.trees[name]._draw(ax)
        fig.suptitle(f"{self._inventory.name} confusion trees ({self.source})")
        fig.savefig(path, format="png", dpi=120)
        return path


# --- default trees ----------------------------------------------------------------------------


def _resample(prototypes: np.ndarray, positions: int = SEQUENCE_POSITIONS) -> np.ndarray:
    """Linear interpolation of a (L, m) class sequence to (positions, m)."""
    if len(prototypes) == 1:
        return np.repeat(prototypes, positions, axis=0)
    src = np.linspace(0.0, 1.0, len(prototypes))
    dst = np.linspace(0.0, 1.0, positions)
    return np.stack([np.interp(dst, src, column) for column in prototypes.T], axis=1)


def default_features(language: str) -> dict[str, np.ndarray]:
    """Each unit's default shape feature: its class sequence resampled to start/middle/end.

    Returns
    -------
    dict of str to ndarray, shape (SEQUENCE_POSITIONS * len(MOUTH_FEATURES),)
    """
    inventory = get_language(language)
    prototypes = VISEME_PROTOTYPES[inventory.code]
    features = {}
    for label, info in inventory.units.items():
        sequence = np.array([prototypes[c] for c in info.sequence], dtype=np.float64)
        features[label] = _resample(sequence).ravel()
    return features


def default_trees(language: str) -> ConfusionTrees:
    """Confusion trees from the static viseme classes (module docstring, DESIGN.md §3–4)."""
    inventory = get_language(language)
    features = default_features(language)
    trees = {
        name: ConfusionTree.from_features(name, {u: features[u] for u in inventory.labels(name)})
        for name in inventory.trees
    }
    return ConfusionTrees(inventory.code, trees, source="default")


# --- corpus samples ---------------------------------------------------------------------------


def _sample_arrays(samples: Mapping[str, ArrayLike]) -> dict[str, np.ndarray]:
    """Validate samples[label] as (n_k, d) finite arrays of one common d."""
    arrays: dict[str, np.ndarray] = {}
    width = None
    for label, value in samples.items():
        array = np.asarray(value, dtype=np.float64)
        if array.size == 0:
            arrays[label] = array.reshape(0, width or 0)
            continue
        if array.ndim != 2:
            raise ValueError(
                f"samples of {label!r} must be an (instances, features) array, "
                f"got shape {array.shape}"
            )
        if width is None:
            width = array.shape[1]
        elif array.shape[1] != width:
            raise ValueError(
                f"samples of {label!r} have {array.shape[1]} features, the others {width}"
            )
        finite = np.isfinite(array).all(axis=1)
        if not finite.all():
            raise ValueError(
                f"samples of {label!r}: instance {int(np.flatnonzero(~finite)[0])} has NaN or "
                "infinite features; drop frames without a reliable face before estimating"
            )
        arrays[label] = array
    if width is not None:
        arrays = {k: v.reshape(len(v), width) for k, v in arrays.items()}
    return arrays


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
            "version": _FORMAT_VERSION,
            "source": self.source,
            "values": dict(self.values),
            "estimated": sorted(self.estimated),
            "defaults": dict(self.defaults),
            "counts": dict(self.counts),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Hardness:
        _check_format(data, _FORMAT_HARDNESS)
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
) -> Hardness:
    """Estimate H(u) from the mouth-shape features of each unit's instances (DESIGN.md §4).

    H(u) = clip(1 − mean_k |f_k − mean(f_u)|² / mean over all instances |f − mean(f)|², 0, 1)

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

    Returns
    -------
    Hardness
        When the pooled spread is 0 (every instance identical) nothing can be told apart and
        every label keeps its default (``estimated`` is empty).
    """
    if min_count < 1:
        raise ValueError(f"min_count must be at least 1, got {min_count}")
    arrays = _sample_arrays(samples)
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
                values[label] = float(np.clip(1.0 - unit_spread / total_spread, 0.0, 1.0))
                estimated.add(label)
    return Hardness(values, estimated, source if estimated else "default", defaults, counts)


def trees_from_samples(
    language: str, samples: Mapping[str, ArrayLike], min_count: int = 3
) -> ConfusionTrees:
    """Confusion trees clustered from a corpus's own per-unit mean features (DESIGN.md §4).

    Labels with at least ``min_count`` instances are leaves at their mean feature. Every other
    unit of the inventory is placed at the mean of the measured units of its tree with the same
    default shape (class sequence), else of its static viseme class, else left out (D = 1 to all
    others); :attr:`ConfusionTrees.imputed` lists the placed ones.

    Raises
    ------
    ValueError
        A label not in the inventory, or malformed samples (the message names the label).
    """
    if min_count < 1:
        raise ValueError(f"min_count must be at least 1, got {min_count}")
    inventory: Language = get_language(language)
    unknown = [label for label in samples if label not in inventory]
    if unknown:
        raise ValueError(
            f"samples for {', '.join(map(repr, unknown))}, which are not {inventory.name} units"
        )
    arrays = _sample_arrays(samples)
    means = {label: a.mean(axis=0) for label, a in arrays.items() if len(a) >= min_count}
    shapes = {label: f.tobytes() for label, f in default_features(inventory.code).items()}

    trees: dict[str, ConfusionTree] = {}
    imputed: dict[str, list[str]] = {}
    for name in inventory.trees:
        labels = inventory.labels(name)
        measured = [u for u in labels if u in means]
        features: dict[str, np.ndarray] = {}
        for label in labels:
            if label in means:
                features[label] = means[label]
                continue
            info = inventory.units[label]
            same_shape = [u for u in measured if shapes[u] == shapes[label]]
            same_class = [u for u in measured if inventory.units[u].viseme == info.viseme]
            donors = same_shape or same_class
            if donors:
                features[label] = np.mean([means[u] for u in donors], axis=0)
                imputed[label] = donors
        trees[name] = ConfusionTree.from_features(name, features)
    return ConfusionTrees(inventory.code, trees, source="corpus", imputed=imputed)
