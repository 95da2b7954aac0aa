"""The ``unitsel`` command as a user runs it: output formats and clear errors, no tracebacks."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "unitsel", *args], capture_output=True,
                          text=True, timeout=120)


def test_units_table_for_the_sample_sentence():
    result = run("units", "你好，欢迎。")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].split()[:4] == ["#", "start", "end", "unit"]
    labels = [line.split()[3] for line in lines[1:]]
    assert labels == ["sil", "n", "i", "h", "ao", "sil", "h", "uan", "ing", "sil"]
    assert labels[-1] == "sil"


def test_units_json_and_textgrid_round_trip(tmp_path):
    result = run("units", "ni3 hao3 shi4 jie4", "--format", "json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert [u["label"] for u in data["units"]] == ["sil", "n", "i", "h", "ao", "sh", "iii",
                                                    "j", "ie", "sil"]
    out = tmp_path / "u.TextGrid"
    written = run("units", "ni3 hao3", "--format", "textgrid", "-o", str(out))
    assert written.returncode == 0 and written.stdout == f"6 units -> {out}\n"  # as say confirms
    again = run("units", "--alignment", str(out), "--format", "json")
    assert again.returncode == 0, again.stderr
    assert [u["label"] for u in json.loads(again.stdout)["units"]] == ["sil", "n", "i", "h", "ao",
                                                                       "sil"]


@pytest.mark.parametrize(
    "args, needle",
    [
        (("units", ""), "empty"),
        (("units", "你好😀"), "😀"),
        (("units", "hello zzyzxq wug", "--lang", "en"), "zzyzxq"),
        (("units", "--alignment", "/nonexistent/file.TextGrid"), "/nonexistent/file.TextGrid"),
        (("units", "你好", "--rate", "0"), "--rate"),
    ],
)
def test_bad_input_gives_one_clear_line_and_status_2(args, needle):
    result = run(*args)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert needle in result.stderr


def test_a_long_message_keeps_its_advice_and_a_huge_line_is_cut():
    from unitsel.errors import MAX_LINE, error_text

    advice = "x" * 500 + "; nothing was written"
    assert error_text(advice) == advice
    assert len(error_text("y" * 50_000)) < MAX_LINE + 40
    grid, mandarin = (DATA / "grid_s1" / "video" / "bbaf3s.mpg",
                      DATA / "charsiu_zh" / "SSB00050015.TextGrid")
    if not (grid.exists() and mandarin.exists()):
        pytest.skip(f"shared data not found at {DATA} (../shared/data is absent)")
    result = subprocess.run([sys.executable, "-m", "corpus_tools", "build", str(grid),
                             "--alignment", str(mandarin), "--lang", "en", "-o", "unused.corpus"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "give --lang zh" in result.stderr and "…" not in result.stderr, result.stderr


def test_grid_alignment_defaults_to_english():
    path = DATA / "grid_s1" / "align" / "bbaf3s.align"
    if not path.exists():
        pytest.skip(f"GRID data not found at {path.parent} (../shared/data is absent)")
    result = run("units", "--alignment", str(path))
    assert result.returncode == 0, result.stderr
    assert " B " in result.stdout and "consonant" in result.stdout


def test_outputs_get_ordinary_permissions(tmp_path):
    """Atomic writes go through a private temporary file; the result must not stay private."""
    import os

    from unitsel.files import temporary_file

    out = tmp_path / "units.txt"
    assert run("units", "你好", "-o", str(out)).returncode == 0
    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~mask
    assert temporary_file(tmp_path / "x.mp4").stat().st_mode & 0o777 == 0o666 & ~mask


def test_grid_alignment_with_a_mandarin_corpus_names_the_real_mismatch(demo, tmp_path):
    """The input's language defaults to the alignment's own where its format fixes one, so a
    GRID alignment given to a Mandarin corpus is refused once, for the languages, not read as
    Mandarin ("GRID alignments are English: read them with 'en'", then a second error)."""
    path = DATA / "grid_s1" / "align" / "bbaf3s.align"
    if not path.exists():
        pytest.skip(f"GRID data not found at {path.parent} (../shared/data is absent)")
    for command in (("select",), ("synth", "--no-audio", "-o", str(tmp_path / "x.mp4"))):
        result = run(*command, "--alignment", str(path), "-c", str(demo.output))
        assert result.returncode == 2, result.stderr
        assert "the utterance is English but the corpus" in result.stderr, result.stderr
        assert "Mandarin" in result.stderr and "Traceback" not in result.stderr
