"""The cue options of ``unitsel synth``/``say`` on the real command: ``--cues -`` on stdout, a
FIFO written in place, Rhubarb's ``--extended-shapes`` / ``--dat-frame-rate`` /
``--dat-preston-blair``, ``soundFile`` and ``duration``, and every option checked before any
video exists. The parametric ``--method dvm`` needs no corpus."""

import json
import os
import re
import stat
import subprocess
import sys
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import av
import pytest

from unitsel.cli.main import main

SENTENCE = "你好"


def synth(cwd, *args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "unitsel", "synth", "--method", "dvm", SENTENCE,
                           "--quiet", *args], capture_output=True, text=True, timeout=600, cwd=cwd)


def video_seconds(path) -> float:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = sum(1 for _ in container.decode(video=0))
        return frames / float(stream.average_rate)


def test_cues_dash_prints_the_tsv_on_stdout_and_writes_no_file(tmp_path):
    done = synth(tmp_path, "--no-audio", "-o", "out.mp4", "--cues", "-", "--cues-format",
                 "rhubarb-tsv")
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]  # no file named "-"
    lines = done.stdout.splitlines()
    rows = [line.split("\t") for line in lines]
    assert len(rows) >= 3 and all(len(r) == 2 for r in rows)
    assert rows[0] == ["0.00", "X"] and rows[-1][1] == "X"
    times = [float(t) for t, _ in rows]
    assert times == sorted(times)
    assert times[-1] == pytest.approx(int(video_seconds(tmp_path / "out.mp4") * 100) / 100)
    assert "-> out.mp4" in done.stderr and "cues -> stdout" in done.stderr  # not in stdout


def test_fifo_receives_the_whole_tsv_and_stays_a_fifo(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    fifo = tmp_path / "pipe.tsv"
    os.mkfifo(fifo)
    got: list[bytes] = []

    def read():
        with open(fifo, "rb") as handle:
            got.append(handle.read())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    shapes_only = ["--cues", "a.tsv", "--cues", "a.json", "--cues", "a.xml", "--cues", "a.dat",
                   "--extended-shapes", ""]
    code = main(["synth", "--method", "dvm", SENTENCE, "--quiet", "-o", "out.mp4",
                 "--cues", str(fifo), *shapes_only, "--dat-frame-rate", "24"])
    reader.join(timeout=60)
    assert code == 0, capsys.readouterr().err
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    # the FIFO got exactly what the regular TSV file holds
    assert got == [(tmp_path / "a.tsv").read_bytes()]
    # --extended-shapes "": only the six basic shapes in every Rhubarb format
    tsv = [line.split("\t")[1] for line in (tmp_path / "a.tsv").read_text().splitlines()]
    data = json.loads((tmp_path / "a.json").read_text())
    xml = [c.text for c in ET.parse(tmp_path / "a.xml").getroot().find("mouthCues")]
    dat = [line.split(" ")[1] for line in (tmp_path / "a.dat").read_text().splitlines()[1:]]
    for shapes in (tsv, [c["value"] for c in data["mouthCues"]], xml, dat):
        assert shapes and set(shapes) <= set("ABCDEF"), shapes
    # soundFile: no --audio, so the mp4 that carries espeak-ng's sound; duration: the video's
    assert data["metadata"]["soundFile"] == str(tmp_path / "out.mp4")
    assert data["metadata"]["duration"] == int(video_seconds(tmp_path / "out.mp4") * 100) / 100
    # .dat at Rhubarb's 24 fps: the closing key is 1 + int(24 * duration)
    last = (tmp_path / "a.dat").read_text().splitlines()[-1]
    assert int(last.split(" ")[0]) == 1 + int(24 * data["metadata"]["duration"] + 1e-6)


BAD_OPTIONS = [
    (["--cues", "cues.txt"], "cannot tell the cue format"),
    (["--cues", "cues.json", "--cues-format", "srt"], "unknown cue format 'srt'"),
    (["--cues", "missing/cues.json"], "the folder missing does not exist"),
    (["--cues", ".", "--cues-format", "rhubarb-tsv"], "is a folder; give a file name"),
    (["--cues", "-"], "standard output has no suffix"),
    (["--cues", "out.mp4", "--cues-format", "rhubarb-tsv"], "the video's -o path"),
    (["--cues", "a.json", "--extended-shapes", "GZ"], "'Z' is not a Rhubarb mouth shape"),
    (["--cues", "a.dat", "--dat-frame-rate", "0"], "--dat-frame-rate must be"),
    (["--cues", "a.json", "--dat-frame-rate", "24"], "--dat-frame-rate applies to .dat"),
    (["--cues", "a.json", "--dat-preston-blair"], "--dat-preston-blair applies to .dat"),
    (["--cues", "-", "--cues", "-", "--cues-format", "rhubarb-tsv"], "--cues-format applies"),
    (["--cues", "a.json", "--cues", "-"], "standard output has no suffix"),
    (["--cues", "-", "--cues", "-"], "can be given once"),
    (["-o", "-", "--cues", "-", "--cues-format", "rhubarb-tsv"], "both write to standard output"),
]
SYNTH_ONLY = [(["--speaker", "KY25A"], "--speaker chooses tiers of the --alignment"),
              (["--tier", "phones"], "--tier chooses tiers of the --alignment")]


@pytest.mark.parametrize(("command", "argv", "message"),
                         [("synth", *case) for case in BAD_OPTIONS + SYNTH_ONLY]
                         + [("say", *case) for case in BAD_OPTIONS])
def test_bad_options_exit_2_before_any_video(tmp_path, monkeypatch, capsys, command, argv,
                                             message):
    monkeypatch.chdir(tmp_path)
    extra = ["--method", "dvm"] if command == "synth" else []
    code = main([command, SENTENCE, *extra, "-o", "out.mp4", "--quiet", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert f"unitsel {command}: error:" in err
    assert re.search(message, err), err
    assert not (tmp_path / "out.mp4").exists()
    assert [p.name for p in tmp_path.iterdir()] == []  # nothing at all was written


def test_synth_reads_a_multi_speaker_textgrid_with_speaker(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    grid = Path(__file__).resolve().parents[1] / "alignment" / "fixtures" / "mfa" / \
        "two_speakers.TextGrid"
    base = ["synth", "--method", "dvm", "--alignment", str(grid), "--lang", "en", "--quiet",
            "-o", "out.mp4", "--cues", "a.json"]
    assert main(base) == 2
    err = capsys.readouterr().err
    assert "'KY25A'" in err and "'IVR'" in err and "--speaker NAME" in err
    assert not (tmp_path / "out.mp4").exists()
    assert main([*base, "--speaker", "IVR"]) == 0, capsys.readouterr().err
    data = json.loads((tmp_path / "a.json").read_text())
    assert data["metadata"]["duration"] == 1.2  # the TextGrid's 1.2 s, 30 frames
    assert data["metadata"]["soundFile"] == ""  # an alignment without --audio: no sound
    shapes = [c["value"] for c in data["mouthCues"]]
    assert "A" in shapes and "D" in shapes  # IVR's "mom": M AA M
    assert "G" not in shapes and "H" not in shapes  # not KY25A's "bin blue" (B IH N B L UW)
