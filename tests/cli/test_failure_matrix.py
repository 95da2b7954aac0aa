"""Bad input and faults, tried as a user would (issue 13): every case exits 2 with one
``PROG COMMAND: error:`` line naming the culprit, shows no traceback, and leaves nothing under the
final name. The quick cases run the commands in this process; streams, size limits and kill -9
run them in subprocesses; the cases that need a corpus or real recordings are marked ``data``.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import shutil
import signal
import sqlite3
import stat
import subprocess
import sys
import time
import wave
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
GRID = DATA / "grid_s1"
needs_grid = pytest.mark.skipif(not GRID.is_dir(), reason=f"GRID test data not found at {GRID}")

LONG_WORD = "q" * 10_000
TEXTGRID_1E9 = """File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 1e9
tiers? <exists>
size = 1
item []:
    item [1]:
        class = "IntervalTier"
        name = "phones"
        xmin = 0
        xmax = 1e9
        intervals: size = 2
        intervals [1]:
            xmin = 0
            xmax = 0.5
            text = "sil"
        intervals [2]:
            xmin = 0.5
            xmax = 0.7
            text = "n"
"""


# --- running the commands -----------------------------------------------------------------


def run_in_process(capsys, tool: str, *args) -> tuple[int, str, str]:
    """``(status, stdout, stderr)`` of ``unitsel`` or ``corpus-tools`` run in this process."""
    if tool == "unitsel":
        from unitsel.cli.main import main
    else:
        from corpus_tools.cli.commands import main
    capsys.readouterr()
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def run_subprocess(tool: str, *args, limit_bytes: int | None = None, timeout: float = 300,
                   **kwargs) -> subprocess.CompletedProcess:
    module = "unitsel" if tool == "unitsel" else "corpus_tools"

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    kwargs.setdefault("capture_output", True)
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], text=True,
                          timeout=timeout, preexec_fn=limit if limit_bytes else None, **kwargs)


def assert_clear_error(status: int, err: str, prog: str, needle: str, *absent: Path) -> str:
    """The contract of every case; returns the first line of the message."""
    assert status == 2, err
    assert "Traceback" not in err, err
    first = err.splitlines()[0] if err else ""
    assert first.startswith(f"{prog}: error: "), err
    assert needle in first, (needle, err)
    assert len(first) < 500, f"{len(first)} characters: {first[:200]}..."
    for path in absent:
        assert not path.exists(), f"{path} was left behind"
        assert not list(path.parent.glob(f".{path.name}.*")), f"temporaries of {path} left"
    return first


# --- inputs made on the spot --------------------------------------------------------------


@pytest.fixture
def files(tmp_path) -> dict[str, Path]:
    """Bad alignment and media files of every kind the matrix tries."""
    made: dict[str, Path] = {}

    def put(name: str, content: str | bytes) -> None:
        path = tmp_path / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
        made[name] = path

    put("empty.TextGrid", "")
    put("garbage.TextGrid", "this is not a TextGrid\n" * 3)
    put("binary.TextGrid", bytes(range(256)) * 4)
    put("badlabel.lab", "0 1000000 sil\n1000000 2000000 QQ\n2000000 3000000 sil\n")
    put("reversed.lab", "0 1000000 sil\n3000000 2000000 b\n")
    put("overlap.lab", "0 2000000 sil\n1000000 3000000 b\n")
    put("negative.lab", "-1000000 1000000 sil\n1000000 2000000 b\n")
    put("nan.lab", "0 nan sil\n")
    put("huge.lab", "0 1000000 sil\n1000000 2000000 b\n2000000 10000000000000000000 sil\n")
    put("xmax.TextGrid", TEXTGRID_1E9)
    put("broken.json", '{"units": [')
    put("words.align", "zero one sil\n")
    put("unknown.xyz", "\x00\x01 nothing anyone knows\n")
    put("clip.mpg", b"\x00\x00\x01\xba not really a video")
    put("zero.mp4", b"")
    put("text.mp4", "this is not a video\n" * 100)
    (tmp_path / "folder.TextGrid").mkdir()
    made["folder.TextGrid"] = tmp_path / "folder.TextGrid"
    (tmp_path / "emptydir").mkdir()
    made["emptydir"] = tmp_path / "emptydir"
    with wave.open(str(tmp_path / "audio.mp4"), "wb") as out:  # sound only, named .mp4
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(16000)
        out.writeframes(np.zeros(16000, "<i2").tobytes())
    made["audio.mp4"] = tmp_path / "audio.mp4"
    good = tmp_path / "good.lab"
    good.write_text("0 1000000 sil\n1000000 2000000 b\n2000000 3000000 sil\n")
    made["good.lab"] = good
    return made


# --- text and alignments: `unitsel units` ----------------------------------------------------

UNITS_CASES = [
    (("units", ""), "empty"),
    (("units", "你好😀"), "😀"),
    (("units", "hello zzyzxq wug", "--lang", "en"), "zzyzxq"),
    (("units", f"hello {LONG_WORD}", "--lang", "en"), "qqq…qqq"),
    (("units", "你好", "--rate", "0"), "--rate"),
    (("units", "你好", "--rate", "-3"), "--rate"),
    (("units", "你好", "--alignment", "{good.lab}"), "not both"),
    (("units",), "give a TEXT"),
    (("units", "--alignment", "{tmp}/missing.TextGrid"), "missing.TextGrid"),
    (("units", "--alignment", "{folder.TextGrid}"), "folder.TextGrid"),
    (("units", "--alignment", "{empty.TextGrid}"), "empty.TextGrid"),
    (("units", "--alignment", "{garbage.TextGrid}"), "garbage.TextGrid"),
    (("units", "--alignment", "{binary.TextGrid}"), "binary.TextGrid"),
    (("units", "--alignment", "{badlabel.lab}", "--lang", "en"), "QQ"),
    (("units", "--alignment", "{reversed.lab}", "--lang", "en"), "before it starts"),
    (("units", "--alignment", "{overlap.lab}", "--lang", "en"), "overlaps"),
    (("units", "--alignment", "{negative.lab}", "--lang", "en"), "negative"),
    (("units", "--alignment", "{nan.lab}", "--lang", "en"), "nan.lab"),
    (("units", "--alignment", "{huge.lab}", "--lang", "en"), "line 3"),
    (("units", "--alignment", "{xmax.TextGrid}"), "xmax.TextGrid"),
    (("units", "--alignment", "{broken.json}"), "broken.json"),
    (("units", "--alignment", "{words.align}"), "words.align"),
    (("units", "--alignment", "{unknown.xyz}"), "unknown.xyz"),
    (("units", "--alignment", "{clip.mpg}"), "clip.mpg: this is a recording (.mpg), not an "
     "alignment"),
    (("units", "你好", "-o", "{emptydir}"), "emptydir is a folder"),
    (("units", "你好", "-o", "{tmp}/missing/u.txt"), "does not exist"),
    (("units", "你好", "--format", "textgrid", "-o", "{emptydir}"), "emptydir is a folder"),
]


def _expand(args, files, tmp_path) -> list[str]:
    names = {"tmp": str(tmp_path), **{k: str(v) for k, v in files.items()}}
    out = []
    for a in args:
        for key, value in names.items():
            a = a.replace("{" + key + "}", value)
        out.append(a)
    return out


@pytest.mark.parametrize("args, needle", UNITS_CASES, ids=[
    f"{i}-{'_'.join(a[1:3])[:30]}" for i, (a, _) in enumerate(UNITS_CASES)])
def test_units_mistakes(capsys, files, tmp_path, args, needle):
    status, _, err = run_in_process(capsys, "unitsel", *_expand(args, files, tmp_path))
    assert_clear_error(status, err, "unitsel units", needle)


@pytest.mark.parametrize("args, command, needle", [
    (["unitsel", "units", "hello", "--lang", "eng"], "unitsel units", "invalid choice: 'eng'"),
    (["unitsel", "synth", "x", "--beta", "abc"], "unitsel synth", "invalid float value: 'abc'"),
    (["unitsel", "units", "x", "--no-such-option"], "unitsel units",
     "unrecognized arguments: --no-such-option"),
    (["unitsel", "say", "x", "--outptu", "e.mp4"], "unitsel say",
     "unrecognized arguments: --outptu e.mp4"),
    (["unitsel", "--no-such-option"], "unitsel", "unrecognized arguments: --no-such-option"),
    (["unitsel", "--bogus", "say", "hi"], "unitsel", "unrecognized arguments: --bogus"),
    (["corpus-tools", "info", "x.corpus", "--chek"], "corpus-tools info",
     "unrecognized arguments: --chek"),
    (["unitsel", "nosuchcommand"], "unitsel", "invalid choice: 'nosuchcommand'"),
    (["corpus-tools", "build", "folder", "--lang", "xx"], "corpus-tools build",
     "invalid choice: 'xx'"),
    (["corpus-tools", "info"], "corpus-tools info",
     "the following arguments are required: CORPUS"),
])
def test_command_line_mistakes_are_one_line(capsys, args, command, needle):
    """argparse's own errors too (unitsel.cli.boundary.CommandParser): one line naming the
    option and pointing at --help, no usage block before it, exit status 2."""
    with pytest.raises(SystemExit) as exit_:
        run_in_process(capsys, *args)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"{command}: error: ") and needle in err, err
    assert err.rstrip().endswith(f"(see {command} --help)"), err


def test_a_huge_alignment_is_refused_before_anything_is_allocated(capsys, files):
    """The limit names the interval (1e12 s) or the TextGrid's xmax (1e9 s)."""
    for name, needle in (("huge.lab", "1e+12 s"), ("xmax.TextGrid", "1e+09 s")):
        status, _, err = run_in_process(capsys, "unitsel", "units", "--alignment",
                                        files[name], "--lang", "en" if ".lab" in name else "zh")
        first = assert_clear_error(status, err, "unitsel units", needle)
        assert "3 hours" in first


def test_a_long_culprit_is_cut_with_an_ellipsis(capsys):
    status, _, err = run_in_process(capsys, "unitsel", "units", f"hello {LONG_WORD}", "--lang",
                                    "en")
    first = assert_clear_error(status, err, "unitsel units", "…")
    assert "10000 characters" in first and len(first) < 400


# --- options of synth, found before any work ---------------------------------------------------

SYNTH_CASES = [
    ((), "give the video"),
    (("-o", "{tmp}/out.avi"), ".mp4"),
    (("-o", "{emptydir}"), "emptydir"),
    (("-o", "{tmp}/no/such/out.mp4"), "does not exist"),
    (("-o", "{tmp}/out.mp4", "--cues", "{tmp}/cues.xyz"), "cues.xyz"),
    (("-o", "{tmp}/out.mp4", "--cues", "{tmp}/c.txt", "--cues-format", "nope"), "nope"),
    (("-o", "{tmp}/out.mp4", "--cues-format", "rhubarb-tsv"), "--cues-format"),
    (("-o", "{tmp}/out.mp4", "--cues", "{emptydir}", "--cues-format", "rhubarb-tsv"),
     "emptydir"),
    (("-o", "{tmp}/out.mp4", "--alpha", "2"), "--alpha"),
    (("-o", "{tmp}/out.mp4", "--beta", "-1"), "--beta"),
    (("-o", "{tmp}/out.mp4", "--fps", "1e9"), "--fps"),
    (("-o", "{tmp}/out.mp4", "--fps", "0"), "--fps"),
    (("-o", "{tmp}/out.mp4", "--morph-frames", "100000"), "--morph-frames"),
    (("-o", "{tmp}/out.mp4", "--no-audio", "--audio", "{tmp}/a.wav"), "--no-audio"),
    (("-o", "{tmp}/out.mp4", "-c", "{tmp}/none.corpus"), "no such corpus"),
    (("-o", "{tmp}/out.mp4", "-c", "{good.lab}"), "is a file"),
    (("-o", "{tmp}/out.mp4", "-c", "{emptydir}"), "not a unitsel corpus"),
    (("--frames", "{good.lab}"), "good.lab is a file"),
    (("-o", "{tmp}/out.mp4", "--frames", "{tmp}/f"), "not both"),
]


@pytest.mark.parametrize("args, needle", SYNTH_CASES, ids=[
    f"{i}-{'_'.join(a[2:4]).replace('/', '')[:30]}" for i, (a, _) in enumerate(SYNTH_CASES)])
def test_synth_mistakes_leave_no_output(capsys, files, tmp_path, args, needle):
    names = {"tmp": str(tmp_path), **{k: str(v) for k, v in files.items()}}
    argv = ["synth", "bin blue at f two now", "--quiet"]
    for a in args:
        for key, value in names.items():
            a = a.replace("{" + key + "}", value)
        argv.append(a)
    if "-c" not in argv:
        argv += ["-c", str(tmp_path / "none.corpus")]  # the options are checked before it
    status, _, err = run_in_process(capsys, "unitsel", *argv)
    assert_clear_error(status, err, "unitsel synth", needle, tmp_path / "out.mp4",
                       tmp_path / "cues.xyz")


def test_synth_names_every_missing_input(capsys, small_grid_corpus, tmp_path):
    """An alignment and its audio both missing: one message names both files."""
    status, _, err = run_in_process(capsys, "unitsel", "synth", "--alignment",
                                    tmp_path / "gone.align", "--audio", tmp_path / "gone.wav",
                                    "-c", small_grid_corpus, "-o", tmp_path / "out.mp4",
                                    "--quiet")
    first = assert_clear_error(status, err, "unitsel synth", "gone.align", tmp_path / "out.mp4")
    assert "gone.wav" in first, first


def test_an_unreadable_audio_file_is_named_in_words_not_errno(capsys, small_grid_corpus,
                                                             tmp_path):
    """FFmpeg's text without PyAV's errno and repeated file name."""
    junk = tmp_path / "junk.wav"
    junk.write_text("not audio\n")
    status, _, err = run_in_process(capsys, "unitsel", "synth", "--alignment",
                                    GRID / "align" / "bbaf3s.align", "--audio", junk, "--lang",
                                    "en", "-c", small_grid_corpus, "-o", tmp_path / "out.mp4",
                                    "--quiet")
    first = assert_clear_error(status, err, "unitsel synth", "junk.wav: not a readable audio "
                               "file (Invalid data found when processing input)",
                               tmp_path / "out.mp4")
    assert "Errno" not in first and first.count("junk.wav") == 1, first


# --- corpus-tools build: quick refusals ------------------------------------------------------


def test_build_mistakes(capsys, files, tmp_path):
    f = files
    out = tmp_path / "C.corpus"
    (tmp_path / "afile").write_text("x")
    cases = [
        (("build", f["emptydir"], "--lang", "en", "-o", out), "emptydir"),
        (("build", tmp_path / "nothing.mp4", "--alignment", f["good.lab"], "--lang", "en",
          "-o", out), "nothing.mp4"),
        (("build", f["emptydir"], "--alignment", f["good.lab"], "--lang", "en", "-o", out),
         "emptydir is a folder"),
        (("build", f["zero.mp4"], "--lang", "en", "-o", out), "1 video(s) but 0"),
        (("build", tmp_path / "nothere", "--lang", "en", "-o", out),
         "nothere: no such file or folder"),
        (("build", f["zero.mp4"], "--alignment", f["good.lab"], "--lang", "en", "-o", out,
          "--workers", "0"), "--workers"),
        (("build", f["zero.mp4"], "--alignment", f["good.lab"], "--lang", "en", "-o",
          tmp_path / "afile"), "afile is a file"),
        (("build", f["zero.mp4"], "--alignment", f["good.lab"], "--lang", "en", "-o",
          tmp_path / "no" / "C"), "does not exist"),
        (("build", f["zero.mp4"], "--alignment", f["good.lab"], "--lang", "en", "-o", out,
          "--append"), "no corpus to append"),
        (("build", f["zero.mp4"], "--alignment", f["good.lab"], "--transcript", f["good.lab"],
          "--lang", "en", "-o", out), "not a mix"),
        (("build", f["zero.mp4"], "--alignment", tmp_path / "none.lab", "--lang", "en", "-o",
          out), "zero.mp4"),
        (("build", f["zero.mp4"], "--alignment", f["badlabel.lab"], "--lang", "en", "-o", out),
         "QQ"),
        (("build", f["zero.mp4"], "--alignment", f["huge.lab"], "--lang", "en", "-o", out),
         "3 hours"),
        (("build", f["zero.mp4"], "--alignment", f["good.lab"], "--lang", "en", "-o", out),
         "zero.mp4"),
        (("build", f["text.mp4"], "--alignment", f["good.lab"], "--lang", "en", "-o", out),
         "text.mp4"),
        (("build", f["audio.mp4"], "--alignment", f["good.lab"], "--lang", "en", "-o", out),
         "audio.mp4"),
        (("info", f["emptydir"]), "not a unitsel corpus"),
        (("info", tmp_path / "none.corpus"), "no such corpus"),
        (("report", tmp_path / "none.corpus", "-o", tmp_path / "r"), "no such corpus"),
        (("report", tmp_path / "none.corpus", "-o", tmp_path / "no" / "r"), "does not exist"),
        (("align", f["zero.mp4"], f["good.lab"], f["text.mp4"], f["good.lab"], "--lang", "en",
          "-o", tmp_path / "no" / "aligned"), "no such folder"),
    ]
    for args, needle in cases:
        status, _, err = run_in_process(capsys, "corpus-tools", *args)
        first = assert_clear_error(status, err, f"corpus-tools {args[0]}", needle, out)
        if args[0] == "build" and "video(s)" not in first and "--" not in needle:
            # one recording: its name and the reason on the first line, nothing more
            assert len(err.splitlines()) == 1, err


def test_build_into_an_unwritable_folder(capsys, files, tmp_path):
    folder = tmp_path / "locked"
    folder.mkdir()
    if os.geteuid() != 0:
        folder.chmod(0o555)
    else:  # root writes anywhere a mode allows: use a folder the kernel refuses
        try:
            (Path("/sys") / ".probe").mkdir()
        except OSError:
            folder = Path("/sys")
        else:
            pytest.skip("no unwritable folder available")
    out = folder / "C.corpus"
    grid = GRID / "video" / "bbaf3s.mpg"
    video = grid if grid.exists() else files["zero.mp4"]
    status, _, err = run_in_process(capsys, "corpus-tools", "build", video, "--alignment",
                                    files["good.lab"], "--lang", "en", "-o", out)
    assert_clear_error(status, err, "corpus-tools build", str(out))
    status, _, err = run_in_process(capsys, "unitsel", "units", "你好", "-o", folder / "u.txt")
    assert_clear_error(status, err, "unitsel units", "u.txt")


# --- outputs: streams, links, full disks, size limits ----------------------------------------


def test_stdout_on_a_full_disk_or_over_the_size_limit(tmp_path):
    with open("/dev/full", "w") as full:
        result = run_subprocess("unitsel", "units", "你好", stdout=full, stderr=subprocess.PIPE,
                                capture_output=False)
    assert_clear_error(result.returncode, result.stderr, "unitsel units", "standard output")
    assert "disk is full" in result.stderr
    result = run_subprocess("unitsel", "units", "你好", "--format", "json", "-o", "/dev/full")
    assert_clear_error(result.returncode, result.stderr, "unitsel units", "/dev/full")
    with open(tmp_path / "out.txt", "w") as out:  # one large write, cut by RLIMIT_FSIZE
        result = run_subprocess("unitsel", "units", "你好" * 300, stdout=out,
                                stderr=subprocess.PIPE, capture_output=False, limit_bytes=2000)
    assert_clear_error(result.returncode, result.stderr, "unitsel units", "standard output")
    assert "file-size limit" in result.stderr
    result = run_subprocess("unitsel", "units", "你好" * 300, "-o", tmp_path / "u.txt",
                            limit_bytes=2000)
    assert_clear_error(result.returncode, result.stderr, "unitsel units", "u.txt",
                       tmp_path / "u.txt")


def test_outputs_through_symlinks_fifos_and_devices(tmp_path, capsys):
    real = tmp_path / "real.txt"
    real.write_text("old\n")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    status, _, err = run_in_process(capsys, "unitsel", "units", "你好", "-o", link)
    assert status == 0, err
    assert link.is_symlink() and os.readlink(link) == str(real)  # the link stays ...
    assert "sil" in real.read_text()  # ... and the file it points to is written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.txt", "real.txt"]

    fifo = tmp_path / "fifo.txt"
    os.mkfifo(fifo)
    reader = subprocess.Popen(["cat", str(fifo)], stdout=subprocess.PIPE, text=True)
    result = run_subprocess("unitsel", "units", "你好", "-o", fifo, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "sil" in reader.communicate(timeout=30)[0]
    assert stat.S_ISFIFO(fifo.lstat().st_mode)  # still a FIFO, nothing beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo.txt", "link.txt", "real.txt"]

    for target in ("/dev/stdout", "-"):
        result = run_subprocess("unitsel", "units", "你好", "--format", "json", "-o", target)
        assert result.returncode == 0, result.stderr
        assert json.loads(result.stdout)["units"][0]["label"] == "sil"
    assert Path("/dev/stdout").is_symlink() or stat.S_ISCHR(os.stat("/dev/stdout").st_mode)
    result = run_subprocess("unitsel", "units", "你好", "-o", "/dev/null")
    assert result.returncode == 0 and stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path):
    from unitsel.files import STALE_AGE, remove_stale_temporaries, write_atomically

    target = tmp_path / "out.mp4"
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = tmp_path / f".out.mp4.{dead.pid}-abcd.part"
    stale.write_bytes(b"half")
    live = tmp_path / f".out.mp4.{os.getppid()}-abcd.part"  # a live process: kept
    live.write_bytes(b"half")
    legacy = tmp_path / ".out.mp4.x1y2.part"  # no PID (an older unitsel): removed when old
    legacy.write_bytes(b"half")
    old = time.time() - STALE_AGE - 10
    os.utime(legacy, (old, old))
    other = tmp_path / ".other.mp4.1-abcd.part"  # another output's: not ours to remove
    other.write_bytes(b"x")
    removed = remove_stale_temporaries(target)
    assert sorted(removed) == sorted([stale, legacy])
    assert live.exists() and other.exists()
    write_atomically(target, lambda tmp: tmp.write_bytes(b"done"))
    assert target.read_bytes() == b"done"


def test_a_bug_shows_its_traceback_and_asks_for_a_report(capsys, monkeypatch):
    from unitsel.cli import main as cli

    def broken(args):
        raise RuntimeError("an internal mistake")

    parser = cli.build_parser()
    args = parser.parse_args(["units", "你好"])
    args.run = broken
    from unitsel.cli.boundary import run_command

    status = run_command("unitsel", args, args.run)
    err = capsys.readouterr().err
    assert status == 1
    assert "Traceback" in err and "RuntimeError: an internal mistake" in err
    assert "please report it" in err.splitlines()[-1]


# --- corpora: damaged, hand-edited, read by two processes -----------------------------------


def damage(corpus: Path, tmp_path: Path, name: str, sql: str | None = None,
           edit=None) -> Path:
    copy = tmp_path / name
    shutil.copytree(corpus, copy)
    if sql is not None:
        db = sqlite3.connect(copy / "index.sqlite")
        db.execute(sql)
        db.commit()
        db.close()
    if edit is not None:
        edit(copy)
    return copy


def _truncate(copy: Path) -> None:
    p = copy / "patches.npy"
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _object_array(copy: Path) -> None:
    np.save(copy / "masks.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)


DAMAGE = [
    ("schema-text", "UPDATE meta SET value = 'x' WHERE key = 'schema_version'", None,
     "schema version 'x' is not a number"),
    ("schema-newer", "UPDATE meta SET value = '99' WHERE key = 'schema_version'", None,
     "schema version 99"),
    ("no-patch-height", "DELETE FROM meta WHERE key = 'patch_height'", None, "patch_height"),
    ("no-language", "DELETE FROM meta WHERE key = 'language'", None, "language"),
    ("language-fr", "UPDATE meta SET value = 'fr' WHERE key = 'language'", None, "'fr'"),
    ("geometry", "UPDATE meta SET value = '{' WHERE key = 'patch_geometry'", None,
     "patch_geometry"),
    ("stats-garbage", "UPDATE stats SET json = '{garbage' WHERE name = 'coverage'", None,
     "coverage statistics are not valid JSON"),
    ("ranges-list", "UPDATE stats SET json = '[1]' WHERE name = 'shape_ranges'", None,
     "shape_ranges"),
    ("notes", "UPDATE recordings SET notes = '{' WHERE id = 0", None, "does not decode"),
    ("no-units-table", "DROP TABLE units", None, "index.sqlite"),
    ("truncated-array", None, _truncate, "patches.npy"),
    ("missing-array", None, lambda c: (c / "landmarks.npy").unlink(), "landmarks.npy"),
    ("pickled-array", None, _object_array, "masks.npy"),
    ("index-garbage", None, lambda c: (c / "index.sqlite").write_bytes(b"\x00" * 4096),
     "index.sqlite"),
]


@pytest.mark.data
@pytest.mark.parametrize("name, sql, edit, needle", DAMAGE, ids=[d[0] for d in DAMAGE])
def test_a_damaged_corpus_is_named_not_a_traceback(capsys, small_grid_corpus, tmp_path, name,
                                                   sql, edit, needle):
    copy = damage(small_grid_corpus, tmp_path, name, sql, edit)
    for tool, args in (("corpus-tools", ("info", copy)),
                       ("unitsel", ("select", "bin blue", "-c", copy))):
        status, _, err = run_in_process(capsys, tool, *args)
        first = assert_clear_error(status, err, f"{tool} {args[0]}", needle)
        assert str(copy) in first
        assert "rebuild" in first


SEARCH_DAMAGE = [
    ("hardness", "UPDATE stats SET json = '{\"a\": 1}' WHERE name = 'hardness'"),
    ("trees", "UPDATE stats SET json = '{\"a\": 1}' WHERE name = 'trees'"),
    ("duration_model", "UPDATE stats SET json = '{\"a\": 1}' WHERE name = 'duration_model'"),
]


@pytest.mark.data
@pytest.mark.parametrize("name, sql", SEARCH_DAMAGE, ids=[d[0] for d in SEARCH_DAMAGE])
def test_statistics_the_search_decodes(capsys, small_grid_corpus, tmp_path, name, sql):
    copy = damage(small_grid_corpus, tmp_path, name, sql)
    status, _, err = run_in_process(capsys, "unitsel", "select", "bin blue at f two now", "-c",
                                    copy)
    assert_clear_error(status, err, "unitsel select", f"its {name} statistics do not decode")
    status, _, err = run_in_process(capsys, "corpus-tools", "info", copy, "--check")
    assert_clear_error(status, err, "corpus-tools info", f"its {name} statistics")


@pytest.mark.data
def test_info_check_verifies_the_whole_corpus(capsys, small_grid_corpus, tmp_path):
    status, out, err = run_in_process(capsys, "corpus-tools", "info", small_grid_corpus,
                                      "--check")
    assert status == 0 and ": ok (" in out, err
    copy = damage(small_grid_corpus, tmp_path, "frames",
                  "UPDATE units SET first_frame = 100000 WHERE id = 3")
    status, out, err = run_in_process(capsys, "corpus-tools", "info", copy)
    assert status == 0  # the quick open does not read every row ...
    status, _, err = run_in_process(capsys, "corpus-tools", "info", copy, "--check")
    assert_clear_error(status, err, "corpus-tools info", "unit 3")  # ... --check does


@pytest.mark.data
def test_a_huge_alignment_in_synth_is_refused_before_allocating(capsys, small_grid_corpus,
                                                                 files, tmp_path):
    out = tmp_path / "out.mp4"
    for name, lang in (("huge.lab", "en"), ("xmax.TextGrid", "zh")):
        status, _, err = run_in_process(capsys, "unitsel", "synth", "--alignment", files[name],
                                        "--lang", lang, "-c", small_grid_corpus, "-o", out,
                                        "--quiet")
        assert_clear_error(status, err, "unitsel synth", "3 hours", out)
    status, _, err = run_in_process(capsys, "unitsel", "synth", "bin blue", "--rate", "1e-9",
                                    "--no-audio", "-c", small_grid_corpus, "-o", out, "--quiet")
    assert_clear_error(status, err, "unitsel synth", "hours", out)


@pytest.mark.data
def test_info_on_a_full_stdout(small_grid_corpus):
    with open("/dev/full", "w") as full:
        result = run_subprocess("corpus-tools", "info", small_grid_corpus, stdout=full,
                                stderr=subprocess.PIPE, capture_output=False)
    assert_clear_error(result.returncode, result.stderr, "corpus-tools info", "standard output")


@pytest.mark.data
def test_two_processes_read_one_corpus_and_agree(small_grid_corpus):
    args = ("select", "set white with p two now", "-c", small_grid_corpus, "--json")
    procs = [subprocess.Popen([sys.executable, "-m", "unitsel", *map(str, args)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert outs[0][0] == outs[1][0]  # deterministic, and neither disturbed the other
    assert json.loads(outs[0][0])["units"]


# --- builds: a failing recording, a size limit, a symlinked output, kill -9 --------------------


def grid_folder(root: Path, names) -> Path:
    (root / "video").mkdir(parents=True)
    (root / "align").mkdir()
    for name in names:
        (root / "video" / f"{name}.mpg").symlink_to(GRID / "video" / f"{name}.mpg")
        (root / "align" / f"{name}.align").symlink_to(GRID / "align" / f"{name}.align")
    return root


def tree_hash(path: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(path.iterdir())}


def beside(path: Path) -> list[str]:
    return sorted(p.name for p in path.parent.iterdir() if p.name.startswith(f".{path.name}."))


@pytest.mark.data
@needs_grid
def test_one_failing_recording_fails_the_build_and_keeps_the_old_corpus(
        small_grid_corpus, files, tmp_path):
    existing = tmp_path / "C.corpus"
    shutil.copytree(small_grid_corpus, existing)
    before = tree_hash(existing)
    good = GRID / "video" / "bbaf3s.mpg"
    truncated = tmp_path / "truncated.mpg"
    truncated.write_bytes(good.read_bytes()[:60_000])
    result = run_subprocess("corpus-tools", "build", good, "--alignment",
                            GRID / "align" / "bbaf3s.align", truncated, "--alignment",
                            GRID / "align" / "bbaf3s.align", "--lang", "en", "-o", existing,
                            "-q")
    first = assert_clear_error(result.returncode, result.stderr, "corpus-tools build",
                               "truncated.mpg")
    assert "nothing was written" in first and "is unchanged" in first
    assert tree_hash(existing) == before and not beside(existing)


@pytest.mark.data
@needs_grid
def test_a_file_size_limit_during_the_build(tmp_path):
    folder = grid_folder(tmp_path / "in", ["bbaf3s"])
    out = tmp_path / "C.corpus"
    result = run_subprocess("corpus-tools", "build", folder, "--lang", "en", "-o", out, "-q",
                            limit_bytes=200_000)
    first = assert_clear_error(result.returncode, result.stderr, "corpus-tools build",
                               "file-size limit", out)
    assert str(out) in first


@pytest.mark.data
@needs_grid
def test_a_symlinked_corpus_is_replaced_where_it_points(small_grid_corpus, tmp_path):
    real = tmp_path / "real.corpus"
    shutil.copytree(small_grid_corpus, real)
    link = tmp_path / "link.corpus"
    link.symlink_to(real)
    folder = grid_folder(tmp_path / "in", ["bbaf3s"])
    result = run_subprocess("corpus-tools", "build", folder, "--lang", "en", "-o", link, "-q")
    assert result.returncode == 0, result.stderr
    assert link.is_symlink() and os.readlink(link) == str(real)
    from unitsel.corpus import Corpus

    with Corpus.open(link) as corpus:
        assert len(corpus.recordings) == 1  # the new corpus, where the link points
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in", "link.corpus", "real.corpus"]


def _children(pid: int) -> list[tuple[int, str]]:
    """``(pid, start time)`` of the processes whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append((int(entry.name), fields[19]))
    return found


def _descendants(pid: int) -> list[tuple[int, str]]:
    """``(pid, start time)`` of the processes below ``pid``, at any depth."""
    found, todo = [], [pid]
    while todo:
        children = _children(todo.pop())
        found += children
        todo += [child for child, _ in children]
    return found


def _alive(pid: int, start: str) -> bool:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[19] == start and fields[0] not in ("Z", "X")


@pytest.mark.data
@needs_grid
def test_kill_9_of_a_two_worker_build_leaves_no_process_and_the_old_corpus(
        small_grid_corpus, tmp_path):
    existing = tmp_path / "C.corpus"
    shutil.copytree(small_grid_corpus, existing)
    before = tree_hash(existing)
    names = sorted(p.stem for p in (GRID / "video").glob("*.mpg"))[:12]
    folder = grid_folder(tmp_path / "in", names)
    proc = subprocess.Popen([sys.executable, "-m", "corpus_tools", "build", str(folder),
                             "--lang", "en", "-o", str(existing), "--workers", "2", "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None and not list(
                tmp_path.glob(".C.corpus.tmp-*/patches.npy")):
            time.sleep(0.05)
        time.sleep(1.0)  # the workers are measuring
        kids = _descendants(proc.pid)  # the fork server's workers are grandchildren
        assert proc.poll() is None and len(kids) >= 2, "the build ended before the kill"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    deadline = time.time() + 5
    while time.time() < deadline and any(_alive(*k) for k in kids):
        time.sleep(0.1)
    assert not [k for k in kids if _alive(*k)], "orphans of the killed build still run"
    assert tree_hash(existing) == before

    small = grid_folder(tmp_path / "again", ["bbaf3s"])
    result = run_subprocess("corpus-tools", "build", small, "--lang", "en", "-o", existing,
                            "--workers", "2", "-q")
    assert result.returncode == 0, result.stderr
    assert not beside(existing), beside(existing)  # the killed build's folder is gone too


@pytest.mark.data
@needs_grid
def test_kill_9_of_synth_leaves_a_part_that_the_next_run_removes(small_grid_corpus, tmp_path):
    out = tmp_path / "out.mp4"
    args = ["synth", "--alignment", str(GRID / "align" / "bbaf3s.align"), "--lang", "en",
            "--no-audio", "-c", str(small_grid_corpus), "-o", str(out), "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "unitsel", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None and not beside(out):
            time.sleep(0.01)
        assert proc.poll() is None, "the synthesis ended before the kill"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    left = beside(out)
    assert left and not out.exists()  # what kill -9 leaves ...
    assert left[0].startswith(f".out.mp4.{proc.pid}-")
    cues = tmp_path / "real.json"
    link = tmp_path / "cues.json"
    link.symlink_to(cues)
    result = run_subprocess("unitsel", *args, "--cues", link)
    assert result.returncode == 0, result.stderr
    assert not beside(out)  # ... the next run removes
    assert link.is_symlink() and json.loads(cues.read_text())  # cues through the link
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cues.json", "out.mp4", "real.json"]
