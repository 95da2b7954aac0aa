"""Golden synthesis: two fixed inputs give the same selection and the same rendered frames as
recorded in ``tests/golden.json``.

The inputs: a held-out GRID sentence from its own alignment on the small GRID corpus, and a
Mandarin sentence on a three-sentence demo corpus (timed without espeak-ng, whose speech would
tie the record to one release of its library and voices). The frames are hashed before
encoding (x264 is not byte-reproducible).

The demo corpus's recordings are H.264 files, and libx264 has been seen (once, under load) not
to reproduce its bitstream bit for bit, which moves decoded pixels by a fraction of a grey
level. So the demo case also records 8×8 grey thumbnails of its frames: when its hash differs,
every thumbnail must still be within :data:`THUMBNAIL_TOLERANCE` grey levels of the record (a
real change of the rendering moves them by much more). The GRID case decodes the corpus's real
MPEG files and is held to the hash alone.

A change that is *meant* to change the output (a new cost term, a rendering fix) rewrites the
record with ``python tests/test_golden.py --write`` and says so in its commit; a restructuring
must leave it alone.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest

if __name__ == "__main__":  # python tests/test_golden.py --write
    sys.path[:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).parent)]

from conftest import GRID, SMALL_CORPUS_CLIPS

pytestmark = pytest.mark.data

RECORD = Path(__file__).with_name("golden.json")
GRID_SENTENCE = "bbal8p"  # not in the small corpus
DEMO_TEXTS = ("爸爸妈妈去北京。", "我们看看博物馆", "五月的风吹过湖")
DEMO_SENTENCE = "妈妈不怕，宝宝吃饭。"


THUMBNAIL_TOLERANCE = 1.0
"""Grey levels (0–255) an 8×8 thumbnail of a demo frame may move when its hash differs."""


def _fingerprint(result, thumbnails: bool = False) -> dict:
    import cv2

    digest = hashlib.sha256()
    small = []
    for frame in result.frames():
        digest.update(frame.tobytes())
        if thumbnails:
            grey = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY).astype("float32")
            small.append([round(float(x), 2) for x in
                          cv2.resize(grey, (8, 8), interpolation=cv2.INTER_AREA).ravel()])
    out = {"clips": [int(c) for c in result.selection.clips],
           "labels": [u.label for u in result.selection.units],
           "n_frames": int(result.n_frames),
           "frames_sha256": digest.hexdigest()}
    if thumbnails:
        out["thumbnails"] = small
    return out


def grid_fingerprint(corpus_path: Path) -> dict:
    from unitsel import Corpus, Synthesizer

    assert GRID_SENTENCE not in SMALL_CORPUS_CLIPS
    with Corpus.open(corpus_path) as corpus:
        synthesizer = Synthesizer(corpus)
        try:
            result = synthesizer.synthesize(alignment=GRID / "align" / f"{GRID_SENTENCE}.align")
            return _fingerprint(result)
        finally:
            synthesizer.close()


def demo_fingerprint(folder: Path) -> dict:
    from corpus_tools.demo_corpus import build_demo_corpus
    from unitsel import Corpus, Synthesizer

    output = folder / "demo"
    build_demo_corpus(output, "zh", texts=DEMO_TEXTS, seed=0, speech=False)
    with Corpus.open(output) as corpus:
        synthesizer = Synthesizer(corpus)
        try:
            return _fingerprint(synthesizer.synthesize(text=DEMO_SENTENCE, no_audio=True),
                                thumbnails=True)
        finally:
            synthesizer.close()


def _expected(name: str) -> dict:
    return json.loads(RECORD.read_text(encoding="utf-8"))[name]


def test_grid_alignment_selects_and_renders_as_recorded(small_grid_corpus):
    got = grid_fingerprint(small_grid_corpus)
    expected = _expected("grid")
    assert got["labels"] == expected["labels"]
    assert got["clips"] == expected["clips"]
    assert got["n_frames"] == expected["n_frames"]
    assert got["frames_sha256"] == expected["frames_sha256"]


def test_demo_sentence_selects_and_renders_as_recorded(tmp_path):
    import numpy as np

    got = demo_fingerprint(tmp_path)
    expected = _expected("demo")
    assert got["labels"] == expected["labels"]
    assert got["clips"] == expected["clips"]
    assert got["n_frames"] == expected["n_frames"]
    if got["frames_sha256"] != expected["frames_sha256"]:  # see the module docstring
        moved = np.abs(np.array(got["thumbnails"]) - np.array(expected["thumbnails"]))
        assert moved.max() <= THUMBNAIL_TOLERANCE, (
            f"demo frames changed: thumbnails moved by up to {moved.max():.2f} grey levels")


def _write() -> None:  # pragma: no cover - run by hand
    import tempfile

    from corpus_tools.build import build_corpus, pair_folder

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "in" / "video").mkdir(parents=True)
        (root / "in" / "align").mkdir()
        for name in SMALL_CORPUS_CLIPS:
            (root / "in" / "video" / f"{name}.mpg").symlink_to(GRID / "video" / f"{name}.mpg")
            (root / "in" / "align" / f"{name}.align").symlink_to(
                GRID / "align" / f"{name}.align")
        jobs, _ = pair_folder(root / "in")
        build_corpus(jobs, "en", root / "CORPUS", show_progress=False)
        record = json.loads(RECORD.read_text(encoding="utf-8")) if RECORD.exists() else {}
        record.update(grid=grid_fingerprint(root / "CORPUS"), demo=demo_fingerprint(root))
    lines = [f"  {json.dumps(name)}: {json.dumps(entry, ensure_ascii=False)}"
             for name, entry in record.items()]  # one line per case
    RECORD.write_text("{\n" + ",\n".join(lines) + "\n}\n", encoding="utf-8")
    print(f"wrote {RECORD}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_golden.py --write")
    _write()
