"""Where exports go: ``-`` (stdout), FIFOs and devices written in place, symlinks followed,
regular files replaced atomically, and the checks made before any writing."""

import os
import stat
import threading

import numpy as np
import pytest

from unitsel.errors import UnitselError
from unitsel.export import MouthCue, MouthTrack, check_output_path, export_cues, write_output
from unitsel.export.output import is_stdout


def hi_track() -> MouthTrack:
    """Rhubarb's "Hi" example shapes (X D C B X, 0.47 s at 100 fps; see test_rhubarb_compat)."""
    cues = [MouthCue(0, 0.05, "sil", 0), MouthCue(0.05, 0.27, "a", 8),
            MouthCue(0.27, 0.31, "e", 11), MouthCue(0.31, 0.43, "i", 14),
            MouthCue(0.43, 0.47, "sil", 0)]
    return MouthTrack("zh", 100.0, cues, np.zeros((47, 20, 2)), np.zeros((47, 3)))


TSV = "0.00\tX\n0.05\tD\n0.27\tC\n0.31\tB\n0.43\tX\n0.47\tX\n"


def test_dash_is_stdout_and_makes_no_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    export_cues(hi_track(), "-", "rhubarb-tsv")
    assert capsys.readouterr().out == TSV
    assert list(tmp_path.iterdir()) == []
    assert is_stdout("-") and not is_stdout("./-")
    with pytest.raises(UnitselError, match="standard output has no suffix"):
        export_cues(hi_track(), "-")


def read_fifo(path, into: list) -> threading.Thread:
    def run():
        with open(path, "rb") as handle:
            into.append(handle.read())

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_fifo_gets_the_whole_text_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "cues.tsv"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = read_fifo(fifo, got)
    export_cues(hi_track(), fifo)
    reader.join(timeout=20)
    assert got == [TSV.encode()]
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cues.tsv"]  # no temporary left


def test_character_device_is_written_in_place():
    # /dev/null stands for /dev/stdout, a terminal or any device: opened, never replaced.
    before = os.stat("/dev/null")
    write_output("/dev/null", TSV)
    check_output_path("/dev/null")
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino


def test_symlink_stays_a_link_and_its_target_is_replaced(tmp_path):
    target = tmp_path / "real" / "cues.tsv"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "link.tsv"
    link.symlink_to(target)
    export_cues(hi_track(), link)
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == TSV
    # a dangling link makes the file it points to
    dangling = tmp_path / "new.tsv"
    dangling.symlink_to(tmp_path / "real" / "made.tsv")
    export_cues(hi_track(), dangling)
    assert dangling.is_symlink() and (tmp_path / "real" / "made.tsv").read_text() == TSV


def test_symlink_to_a_fifo_writes_the_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    link = tmp_path / "cues.tsv"
    link.symlink_to(fifo)
    got: list[bytes] = []
    reader = read_fifo(fifo, got)
    export_cues(hi_track(), link)
    reader.join(timeout=20)
    assert got == [TSV.encode()] and link.is_symlink() and stat.S_ISFIFO(fifo.stat().st_mode)


def test_paths_checked_before_writing(tmp_path):
    check_output_path(tmp_path / "fine.tsv")
    check_output_path("-")
    with pytest.raises(UnitselError, match="is a folder; give a file name"):
        check_output_path(tmp_path, "cues")
    with pytest.raises(UnitselError, match=r"the folder .*missing does not exist"):
        check_output_path(tmp_path / "missing" / "a.tsv")
    link = tmp_path / "to-missing.tsv"
    link.symlink_to(tmp_path / "missing" / "a.tsv")
    with pytest.raises(UnitselError, match="does not exist"):
        check_output_path(link)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["to-missing.tsv"]


@pytest.mark.parametrize("into", ["pipe", "file"])
def test_dev_stdout_is_written_in_place(tmp_path, into):
    # /dev/stdout -> /proc/self/fd/1 -> a pipe or the file the shell redirected into: written
    # through, never replaced (as root, replacing /dev/stdout itself would break the machine)
    import subprocess
    import sys

    code = ("from unitsel.export.output import write_output; "
            "write_output('/dev/stdout', 'a\\tX\\n')")
    if into == "pipe":
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              timeout=60)
        assert done.returncode == 0, done.stderr
        assert done.stdout == "a\tX\n"
    else:
        out = tmp_path / "out.txt"
        with out.open("w") as handle:
            inode = out.stat().st_ino
            done = subprocess.run([sys.executable, "-c", code], stdout=handle,
                                  stderr=subprocess.PIPE, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        assert out.read_text() == "a\tX\n" and out.stat().st_ino == inode
        assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]
    assert os.path.islink("/dev/stdout") or stat.S_ISCHR(os.stat("/dev/stdout").st_mode)
