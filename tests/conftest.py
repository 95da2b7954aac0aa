"""Shared fixtures: the real data folder and one small GRID corpus for the whole session."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
GRID = DATA / "grid_s1"

#: Ten GRID sentences covering every command, colour and preposition and most adverbs; the
#: selection, rendering and synthesis tests draw from a corpus of these and hold others out.
SMALL_CORPUS_CLIPS = ("bbaf3s", "lgbm4p", "pbwp6n", "srab1s", "bwim5s", "lrik3s", "pgid5s",
                      "swao5s", "sgio6n", "lwbz4n")


@pytest.fixture(scope="session")
def small_grid_corpus(tmp_path_factory) -> Path:
    """Path of a corpus built once from :data:`SMALL_CORPUS_CLIPS` (skips without the data)."""
    if not GRID.is_dir():
        pytest.skip(f"GRID test data not found at {GRID} (see README.md: Getting the test data)")
    from corpus_tools.build import build_corpus, pair_folder

    root = tmp_path_factory.mktemp("small_grid")
    (root / "in" / "video").mkdir(parents=True)
    (root / "in" / "align").mkdir()
    for name in SMALL_CORPUS_CLIPS:
        (root / "in" / "video" / f"{name}.mpg").symlink_to(GRID / "video" / f"{name}.mpg")
        (root / "in" / "align" / f"{name}.align").symlink_to(GRID / "align" / f"{name}.align")
    jobs, failures = pair_folder(root / "in")
    assert not failures
    result = build_corpus(jobs, "en", root / "CORPUS", show_progress=False)
    assert result.ok and result.recordings == len(SMALL_CORPUS_CLIPS)
    return root / "CORPUS"


#: The sentences of the small demo corpus shared by the demo-speaker tests. The fourth gives
#: the articulation test's 慢慢 (m + an) a context of its own and its 怕 a "p" at all: without it
#: that "m" was joined between two "an" of other sentences, and "p" backed off to an "m", each
#: at the closure target's edge (0.030-0.039 against 0.03; 0.009 with it).
DEMO_TEXTS = ("爸爸妈妈去北京。", "我们看看博物馆", "五月的风吹过湖", "慢慢吃面包，不怕。")


@pytest.fixture(scope="session")
def demo(tmp_path_factory):
    """A demo corpus of :data:`DEMO_TEXTS` (``DemoCorpusResult``), built once through the
    normal indexer."""
    from corpus_tools import demo_corpus

    output = tmp_path_factory.mktemp("demo") / "corpus"
    return demo_corpus.build_demo_corpus(output, "zh", texts=list(DEMO_TEXTS), seed=0)


def pytest_collection_modifyitems(items) -> None:
    """Mark every test that draws on the small GRID corpus as ``data`` (the module-level
    ``pytestmark`` of the integration modules marks the rest): ``pytest -m "not data"`` runs the
    fast unit tests alone."""
    for item in items:
        if "small_grid_corpus" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.data)
