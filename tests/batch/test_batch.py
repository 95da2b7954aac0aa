"""``unitsel batch``: a job list rendered from one corpus, invalid rows reported by line,
finished outputs skipped, a ``kill -9`` resumed, and the same selections on Dask."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import GRID

from unitsel.batch.jobs import read_jobs
from unitsel.batch.runner import BatchSettings, run_batch
from unitsel.cli.main import main
from unitsel.media.video import iter_frames

#: Held-out GRID sentences (not in the small corpus) for alignment + audio jobs.
HELD_OUT = ("bbal8p", "braf9s", "lbid2n", "lrwf3a", "pgak5a", "pwbd9a")


def _pair(name: str, **extra) -> dict:
    return {"name": name, "alignment": str(GRID / "align" / f"{name}.align"),
            "audio": str(GRID / "video" / f"{name}.mpg"), **extra}


def _write_jsonl(path: Path, rows: list) -> Path:
    path.write_text("".join(json.dumps(r, ensure_ascii=False) + "\n" for r in rows),
                    encoding="utf-8")
    return path


def _four_jobs(tmp_path: Path) -> Path:
    return _write_jsonl(tmp_path / "jobs.jsonl", [
        _pair(HELD_OUT[0]),
        {"name": "spoken", "text": "bin blue at f two now", "lang": "en"},
        {"name": "broken", "text": "bin blue", "lang": "fr"},
        _pair(HELD_OUT[1], alpha=0.5),
    ])


def _frames(path: Path) -> int:
    return sum(1 for _ in iter_frames(path))


def _summary(outdir: Path) -> dict:
    return {j["name"]: j for j in
            json.loads((outdir / "batch-summary.json").read_text(encoding="utf-8"))["jobs"]}


def test_job_list_errors_name_their_line(tmp_path):
    jobs = _write_jsonl(tmp_path / "jobs.jsonl", [
        {"text": "hello", "rate": -1}, {"alignment": "missing.align"}, {"txt": "x"},
        {"text": "a", "alignment": "b"}, {"text": "ok", "name": "a/b"},
        {"text": "fine", "name": "fine"}, {"text": "again", "name": "fine"}])
    with jobs.open("a", encoding="utf-8") as f:
        f.write("{not json\n")
    valid, invalid = read_jobs(jobs)
    assert [j.name for j in valid] == ["fine"]
    reasons = {bad.line: bad.reason for bad in invalid}
    assert "jobs.jsonl:1: 'rate' must be a positive number" in reasons[1]
    assert "missing.align: no such file" in reasons[2]
    assert "unknown key 'txt'" in reasons[3]
    assert "not both" in reasons[4]
    assert "cannot be a file name" in reasons[5]
    assert "already used on line 6" in reasons[7]
    assert "not valid JSON" in reasons[8]
    csv_jobs = tmp_path / "jobs.csv"
    csv_jobs.write_text("name,text,lang\none,bin blue,en\ntwo,,en\n", encoding="utf-8")
    valid, invalid = read_jobs(csv_jobs)
    assert [j.name for j in valid] == ["one"]
    assert invalid[0].line == 3 and "give a 'text'" in invalid[0].reason


_PREPARED = r"""
import json, sys
from unitsel.batch.jobs import read_jobs
from unitsel.batch.runner import BatchSettings, prepare_fork
jobs, _ = read_jobs(sys.argv[1])
prepare_fork(jobs, BatchSettings(corpus=sys.argv[2], outdir="unused", alpha=0.2, beta=2.0))
print(json.dumps([m in sys.modules for m in ("av", "unitsel.synthesizer", "unitsel.alignment",
                                             "unitsel.text.mandarin")]))
"""


def test_outdir_is_made_in_a_folder_that_exists(tmp_path, capsys):
    jobs = _write_jsonl(tmp_path / "jobs.jsonl", [{"name": "a", "text": "bin blue", "lang": "en"}])
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    missing = tmp_path / "typo" / "out"
    assert main(["batch", str(jobs), "-c", str(corpus), "-o", str(missing)]) == 2
    assert f"the folder {missing.parent} does not exist" in capsys.readouterr().err
    assert not missing.parent.exists()


def test_the_parent_imports_what_the_jobs_need_before_the_workers_fork(small_grid_corpus,
                                                                       tmp_path):
    """PyAV, the alignment readers and the front end of each text job's language (a job
    without ``lang`` speaks the corpus's, English here; the Mandarin front end only for a
    Mandarin job): each worker inherits them instead of importing
    them (0.3-0.6 s of CPU each)."""
    def imported(rows: list) -> list[bool]:
        jobs = _write_jsonl(tmp_path / "jobs.jsonl", rows)
        done = subprocess.run([sys.executable, "-c", _PREPARED, str(jobs),
                               str(small_grid_corpus)], capture_output=True, text=True,
                              check=True)
        return json.loads(done.stdout)

    assert imported([_pair(HELD_OUT[0])]) == [True, True, True, False]
    assert imported([{"name": "a", "text": "bin blue"}])[3] is False
    assert imported([{"name": "a", "text": "bin blue"},
                     {"name": "b", "text": "你好", "lang": "zh"}])[3] is True


def test_batch_renders_the_valid_jobs_and_resumes(small_grid_corpus, tmp_path, capsys):
    jobs, out = _four_jobs(tmp_path), tmp_path / "out"
    status = main(["batch", str(jobs), "-c", str(small_grid_corpus), "-o", str(out),
                   "--workers", "2", "--quiet"])
    printed = capsys.readouterr().out
    assert status == 2  # one job invalid
    assert sorted(p.name for p in out.glob("*.mp4")) == sorted(
        [f"{HELD_OUT[0]}.mp4", "spoken.mp4", f"{HELD_OUT[1]}.mp4"])
    summary = _summary(out)
    assert summary["broken"]["status"] == "invalid"
    assert "jobs.jsonl:3: 'lang' must be one of zh, en, got 'fr'" in summary["broken"]["reason"]
    assert "jobs.jsonl:3: 'lang' must be one of zh, en" in printed
    for name in (HELD_OUT[0], "spoken", HELD_OUT[1]):
        job = summary[name]
        assert job["status"] == "done" and job["joins"] >= 0 and job["real_time_factor"] > 0
        assert _frames(out / f"{name}.mp4") == round(job["duration"] * 25)
    assert (out / "batch-summary.csv").read_text(encoding="utf-8").startswith(
        "name,line,status,seconds,duration,real_time_factor,joins,backoffs,reason")

    stamps = {p.name: p.stat().st_mtime_ns for p in out.glob("*.mp4")}
    status = main(["batch", str(jobs), "-c", str(small_grid_corpus), "-o", str(out),
                   "--quiet"])
    assert status == 2
    assert "nothing rendered (every valid job's video was there" in capsys.readouterr().out
    again = _summary(out)
    assert [again[n]["status"] for n in (HELD_OUT[0], "spoken", HELD_OUT[1])] == ["skipped"] * 3
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.mp4")} == stamps

    valid = _write_jsonl(tmp_path / "valid.jsonl", [_pair(HELD_OUT[0])])
    assert main(["batch", str(valid), "-c", str(small_grid_corpus), "-o", str(out),
                 "--quiet"]) == 0


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def test_kill_9_mid_batch_then_rerun_finishes_with_no_partial_output(small_grid_corpus,
                                                                      tmp_path):
    jobs = _write_jsonl(tmp_path / "jobs.jsonl", [_pair(n) for n in HELD_OUT])
    out = tmp_path / "out"
    command = [sys.executable, "-m", "unitsel", "batch", str(jobs), "-c",
               str(small_grid_corpus), "-o", str(out), "--workers", "2", "--quiet"]
    batch = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 180
    workers: list[int] = []
    while time.monotonic() < deadline and batch.poll() is None:
        workers = _children(batch.pid) or workers
        if list(out.glob("*.mp4")) and list(out.glob(".*.part")):
            break  # one video finished, another in flight
        time.sleep(0.05)
    assert batch.poll() is None, batch.stderr.read().decode()
    os.kill(batch.pid, signal.SIGKILL)
    batch.wait()
    finished = sorted(p.name for p in out.glob("*.mp4"))
    assert 0 < len(finished) < len(HELD_OUT)
    time.sleep(2.0)  # the workers watch their parent every 0.5 s
    for pid in workers:
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(
            f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1][:3], f"worker {pid} still runs"
    for name in finished:  # every name holds a whole video
        assert _frames(out / name) > 50

    rerun = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    summary = _summary(out)
    assert sorted(p.name for p in out.glob("*.mp4")) == sorted(f"{n}.mp4" for n in HELD_OUT)
    assert {summary[n.removesuffix(".mp4")]["status"] for n in finished} == {"skipped"}
    assert not list(out.glob(".*.part"))
    for name in HELD_OUT:
        job = summary[name]
        if job["status"] == "done":
            assert _frames(out / f"{name}.mp4") == round(job["duration"] * 25)


def test_dask_local_cluster_gives_the_local_selections(small_grid_corpus, tmp_path):
    pytest.importorskip("distributed")
    jobs, _ = read_jobs(_write_jsonl(tmp_path / "jobs.jsonl", [
        _pair(HELD_OUT[2]), _pair(HELD_OUT[3], beta=0.0),
        {"name": "spoken", "text": "set white with p two now", "lang": "en"}]))
    runs = {}
    for engine in ("local", "dask"):
        settings = BatchSettings(corpus=str(small_grid_corpus), outdir=str(tmp_path / engine),
                                 alpha=0.2, beta=2.0)
        outcomes = run_batch(jobs, settings, workers=2, engine=engine)
        assert [o.status for o in outcomes] == ["done"] * 3, [o.reason for o in outcomes]
        runs[engine] = {o.name: (o.clips, o.joins, o.backoffs) for o in outcomes}
        if engine == "dask":
            assert len({o.worker for o in outcomes}) >= 1
    assert runs["dask"] == runs["local"]
    assert all(len(clips) > 5 for clips, _, _ in runs["local"].values())


def test_a_dead_worker_loses_only_its_jobs_in_flight(small_grid_corpus, tmp_path):
    jobs = _write_jsonl(tmp_path / "jobs.jsonl", [_pair(n) for n in HELD_OUT])
    out = tmp_path / "out"
    command = [sys.executable, "-m", "unitsel", "batch", str(jobs), "-c",
               str(small_grid_corpus), "-o", str(out), "--workers", "2", "--quiet"]
    batch = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    deadline = time.monotonic() + 180
    killed = None
    while time.monotonic() < deadline and batch.poll() is None and killed is None:
        workers = _children(batch.pid)
        if workers and list(out.glob(".*.part")):
            killed = workers[0]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    assert killed is not None, "no worker seen rendering"
    stdout, stderr = batch.communicate(timeout=300)
    assert batch.returncode == 1, stderr  # a job's worker died
    summary = _summary(out)
    crashed = [n for n, j in summary.items() if j["status"] == "crashed"]
    assert 1 <= len(crashed) <= 2, summary  # only the jobs in flight
    assert all("a worker process died" in summary[n]["reason"] for n in crashed)
    assert {j["status"] for n, j in summary.items() if n not in crashed} == {"done"}
    assert "crashed" in stdout
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert {_summary(out)[n]["status"] for n in crashed} == {"done"}
