"""``corpus-tools build --transcript``: the built-in aligner makes the alignments."""

from pathlib import Path

import numpy as np
import pytest

from corpus_tools.cli import main
from unitsel.alignment import read_alignment
from unitsel.corpus import Corpus

pytestmark = pytest.mark.data  # real recordings or a corpus build: integration tests

GRID = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "grid_s1"
NAMES = ["bbaf5a", "lgbs7s", "pwax7a"]


@pytest.fixture(scope="module")
def grid():
    if not (GRID / "video").is_dir():
        pytest.skip(f"GRID data not found at {GRID} (../shared/data is absent)")
    return GRID


def test_build_from_transcripts_aligns_and_indexes(grid, tmp_path):
    args = []
    for name in NAMES:
        words = [w for _, _, w in (line.split() for line in
                                   (grid / "align" / f"{name}.align").read_text().splitlines())
                 if w not in ("sil", "sp")]
        transcript = tmp_path / f"{name}.txt"
        transcript.write_text(" ".join(words) + "\n")
        args += [str(grid / "video" / f"{name}.mpg"), "--transcript", str(transcript)]
    output = tmp_path / "corpus"
    assert main(["build", *args, "--lang", "en", "-o", str(output), "-q"]) == 0

    corpus = Corpus.open(output)
    assert len(corpus.recordings) == len(NAMES)
    for name in NAMES:
        made = read_alignment(tmp_path / "corpus.alignments" / f"{name}.TextGrid", "en")
        reference = read_alignment(grid / "align" / f"{name}.align", "en")
        speech = [u.label for u in made if u.label != "sil"]
        assert speech == [u.label for u in reference if u.label != "sil"]
        # the aligner's phones sit near the reference's: median boundary error under 60 ms
        ends = np.array([u.end for u in made if u.label != "sil"])
        ref_ends = np.array([u.end for u in reference if u.label != "sil"])
        assert np.median(np.abs(ends - ref_ends)) < 0.06


def test_transcripts_and_alignments_do_not_mix(grid, tmp_path, capsys):
    video = str(grid / "video" / f"{NAMES[0]}.mpg")
    code = main(["build", video, "--transcript", "x.txt", video, "--alignment", "y.align",
                 "--lang", "en", "-o", str(tmp_path / "c")])
    assert code == 2
    assert "not a mix" in capsys.readouterr().err


def test_a_recording_that_cannot_be_aligned_is_listed_and_keep_going_builds_the_rest(
        grid, tmp_path):
    args = []
    for name in NAMES[:2]:
        words = [w for _, _, w in (line.split() for line in
                                   (grid / "align" / f"{name}.align").read_text().splitlines())
                 if w not in ("sil", "sp")]
        args += [str(grid / "video" / f"{name}.mpg"), "--transcript", " ".join(words)]
    wrong = tmp_path / "wrong.txt"  # far too long to be this 3 s clip's transcript
    wrong.write_text("This transcript is a whole paragraph, " * 8 + "and not what was said.\n")
    args += [str(grid / "video" / f"{NAMES[2]}.mpg"), "--transcript", str(wrong)]
    output = tmp_path / "corpus"
    assert main(["build", *args, "--lang", "en", "-o", str(output), "-q"]) == 2
    assert not output.exists()
    assert main(["build", *args, "--keep-going", "--lang", "en", "-o", str(output), "-q"]) == 0
    with Corpus.open(output) as corpus:
        assert sorted(Path(r.path).stem for r in corpus.recordings) == sorted(NAMES[:2])
