"""Visual confusion trees (视觉混淆树) (DESIGN.md §4).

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
    Built from the static viseme classes (DESIGN.md §3): each unit's feature vector is its
    class sequence of prototype mouth shapes resampled to start, middle and end
    (:func:`unitsel.select.viseme_tables.default_features`, where the prototype tables and their
    reasoning are). Units of one class have identical vectors and merge first (at height 0,
    D = 0).

Corpus trees (:func:`trees_from_samples`)
    The same clustering of a corpus's own per-unit mean features. A label with fewer than
    ``min_count`` instances cannot use its default features (another scale), and leaving it out
    (D = 1 to all) would leave the search's backoff nothing to back off to. So it is placed at the
    mean of the measured members of its tree that share its default shape (same class sequence,
    e.g. ``iang`` at ``ia``), else those of its static viseme class; with neither it is left out.
    :attr:`ConfusionTrees.imputed` records which labels were placed and from which.

Stored trees (:func:`corpus_trees`)
    A corpus stores its trees as JSON (the ``trees`` statistics): the leaves, their features
    and the linkage, so reading them back does not cluster again. SciPy's clustering is
    imported only to cluster or to draw a tree; the cophenetic distances of a stored linkage are
    read off its merges directly (the same merge heights).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from unitsel.select.statistics import FORMAT_VERSION, check_format, sample_arrays
from unitsel.select.viseme_tables import default_features
from unitsel.text.inventory import Language, get_language

_FORMAT_TREE = "unitsel.confusion_tree"
_FORMAT_TREES = "unitsel.confusion_trees"


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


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
            if z.shape != (n - 1, 4) or not is_valid_linkage(z):
                raise ValueError(
                    f"confusion tree {self.name!r}: not a valid linkage matrix over {n} leaves"
                )
            if not np.all(z[1:, 2] >= z[:-1, 2]):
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
            matrix = np.clip(cophenetic_matrix(z) / self.root_height, 0.0, 1.0)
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
        from scipy.cluster import hierarchy  # lazy: only clustering and drawing import it
        from scipy.spatial.distance import pdist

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
            "version": FORMAT_VERSION,
            "name": self.name,
            "labels": list(self.labels),
            "linkage": self.linkage.tolist(),
            "features": self.features.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ConfusionTree:
        """Inverse of :meth:`to_dict` (uses the stored linkage, does not re-cluster)."""
        check_format(data, _FORMAT_TREE)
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
            from scipy.cluster import hierarchy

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


def is_valid_linkage(linkage: np.ndarray) -> bool:
    """Whether a float64 linkage matrix is well formed, by the rules of
    ``scipy.cluster.hierarchy.is_valid_linkage`` (without importing SciPy's clustering).

    Parameters
    ----------
    linkage : ndarray, shape (n - 1, 4), float64
        Merges of ``n`` leaves: the two clusters merged, their merge height and the size of the
        new cluster.

    Returns
    -------
    bool
        False for negative cluster indices, heights or counts, a cluster larger than ``n``, a
        cluster used before it is formed or used twice; True for a single merge.
    """
    rows = linkage.shape[0]
    if rows < 2:
        return True
    merged = linkage[:, :2]
    return not (
        np.any(merged < 0)
        or np.any(linkage[:, 2] < 0)
        or np.any(linkage[:, 3] < 0)
        or np.any(linkage[:, 3] > rows + 1)
        or np.any(merged.max(axis=1) >= np.arange(rows + 1, 2 * rows + 1, dtype=np.float64))
        or np.unique(merged, equal_nan=False).size < 2 * rows
    )


def cophenetic_matrix(linkage: np.ndarray) -> np.ndarray:
    """The cophenetic distances of a valid linkage (``scipy.cluster.hierarchy.cophenet``) as a
    square matrix: for two leaves, the height of the merge that first joins them.

    Parameters
    ----------
    linkage : ndarray, shape (n - 1, 4)
        A valid linkage matrix (:func:`is_valid_linkage`) over ``n >= 2`` leaves.

    Returns
    -------
    ndarray, shape (n, n)
        Merge heights, copied from the linkage (0 on the diagonal).
    """
    n = linkage.shape[0] + 1
    matrix = np.zeros((n, n))
    if n == 2:
        matrix[0, 1] = matrix[1, 0] = linkage[0, 2]
        return matrix
    members = [np.array([leaf]) for leaf in range(n)]
    for a, b, height, _ in linkage:
        left, right = members[int(a)], members[int(b)]
        matrix[np.ix_(left, right)] = height
        matrix[np.ix_(right, left)] = height
        members.append(np.concatenate([left, right]))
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
            "version": FORMAT_VERSION,
            "language": self.language,
            "source": self.source,
            "trees": {name: tree.to_dict() for name, tree in self.trees.items()},
            "imputed": {label: list(src) for label, src in self.imputed.items()},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ConfusionTrees:
        check_format(data, _FORMAT_TREES)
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


def default_trees(language: str) -> ConfusionTrees:
    """Confusion trees from the static viseme classes (module docstring, DESIGN.md §3–4).

    They depend only on the inventory's default features, so once clustered they are kept in
    the user cache (``trees/default-LANG-SHA.json``, keyed by the features and SciPy's
    version) and read back from there: a selection that backs off then need not import
    ``scipy.cluster`` (0.3-1 s). A cache that cannot be read or written is ignored."""
    import hashlib

    from unitsel.files import cached, package_version, user_cache_dir

    inventory = get_language(language)
    features = default_features(language)
    groups = {name: {u: np.asarray(features[u], dtype=np.float64).tolist()
                     for u in inventory.labels(name)} for name in inventory.trees}
    key = hashlib.sha1(json.dumps([inventory.code, groups, FORMAT_VERSION,
                                   package_version("scipy")]).encode()).hexdigest()[:20]

    def load(path: Path) -> ConfusionTrees:
        try:
            trees = ConfusionTrees.from_dict(json.loads(path.read_text(encoding="utf-8")))
        except (KeyError, TypeError) as error:
            raise ValueError(f"{path}: {error}") from None
        if trees.source != "default" or set(trees.trees) != set(groups):
            raise ValueError(f"{path}: not the default trees of {inventory.code}")
        return trees

    def build() -> ConfusionTrees:
        return ConfusionTrees(inventory.code, {
            name: ConfusionTree.from_features(name, group) for name, group in groups.items()
        }, source="default")

    return cached(user_cache_dir() / "trees" / f"default-{inventory.code}-{key}.json", load,
                  build, lambda trees, tmp: tmp.write_text(trees.to_json(), encoding="utf-8"))


# --- corpus trees ---------------------------------------------------------------------------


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
    arrays = sample_arrays(samples)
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


def corpus_trees(corpus) -> ConfusionTrees:
    """The confusion trees a corpus stores (its ``trees`` statistics, clustered from its own
    measurements when it was built; DESIGN.md §4).

    Parameters
    ----------
    corpus : unitsel.corpus.Corpus

    Raises
    ------
    UnitselError
        When the corpus has no trees statistics (:meth:`unitsel.corpus.Corpus.stat`), or
        they do not decode (the corpus is damaged).
    """
    from unitsel.corpus.validate import decode_stat

    return decode_stat(corpus, "trees", ConfusionTrees.from_dict)


__all__ = [
    "ConfusionTree",
    "ConfusionTrees",
    "cophenetic_matrix",
    "corpus_trees",
    "default_trees",
    "is_valid_linkage",
    "trees_from_samples",
]
