"""The small demo corpus shared by the demo-speaker tests."""

from __future__ import annotations

import pytest

from corpus_tools import demo_corpus

DEMO_TEXTS = ("爸爸妈妈去北京。", "我们看看博物馆", "五月的风吹过湖")


@pytest.fixture(scope="session")
def demo(tmp_path_factory) -> demo_corpus.DemoCorpusResult:
    """A demo corpus of :data:`DEMO_TEXTS`, built once through the normal indexer."""
    output = tmp_path_factory.mktemp("demo") / "corpus"
    return demo_corpus.build_demo_corpus(output, "zh", texts=list(DEMO_TEXTS), seed=0)
