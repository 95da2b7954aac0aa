"""unitsel studio (unitsel.studio, ``unitsel studio``): the JSON API answers a playable mp4, the
same selection as ``unitsel select`` for the same input and every cue format; bad input answers
400 with the command line's message; renders queue one at a time; the command binds to
127.0.0.1 and removes its files on exit; and the page plays the video in headless Chromium.

The server runs on a free port over the session's small GRID corpus (tests/conftest.py)."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
import uuid
from pathlib import Path

import pytest

from unitsel.cli.main import main as unitsel_main

pytestmark = pytest.mark.data  # a corpus build and whole syntheses

GRID = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "grid_s1"
HELD_OUT = "bgit5s"  # "bin green in t five soon": not in the small corpus
IN_CORPUS = "bbaf3s"  # a recording of the small corpus
SENTENCE = "set white with p two now"
CHROMIUM = Path("/usr/bin/chromium")
#: The launch options of the browser test (Debian's chromium, never a downloaded browser).
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]

pytest.importorskip("starlette", reason="the studio's web stack is not installed: pip install "
                    "'.[studio]'")
pytest.importorskip("uvicorn", reason="the studio's web stack is not installed")


@pytest.fixture(scope="session")
def studio_server(small_grid_corpus):
    """A running :class:`unitsel.studio.server.StudioServer` on 127.0.0.1 and a free port."""
    from unitsel.studio.jobs import Studio
    from unitsel.studio.server import StudioServer

    server = StudioServer(Studio(small_grid_corpus), "127.0.0.1", 0).start()
    yield server
    server.stop()
    assert not server.studio.workdir.exists(), "the temporary folder outlived the server"


def fetch(url: str, body: bytes | None = None, content_type: str | None = None,
          timeout: float = 300) -> tuple[int, str, bytes]:
    """(status, content type, body) of a GET, or of a POST when ``body`` is given."""
    request = urllib.request.Request(url, data=body, method="POST" if body is not None else "GET")
    if content_type:
        request.add_header("Content-Type", content_type)
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            return response.status, response.headers.get("Content-Type", ""), response.read()
    except urllib.error.HTTPError as error:
        return error.code, error.headers.get("Content-Type", ""), error.read()


def post_json(base: str, payload: dict) -> tuple[int, dict]:
    status, _, body = fetch(base + "api/synthesize", json.dumps(payload).encode(),
                            "application/json")
    return status, json.loads(body)


def post_form(base: str, fields: dict, files: dict[str, tuple[str, bytes]]) -> tuple[int, dict]:
    """A multipart/form-data POST to /api/synthesize, as the page's upload sends."""
    boundary = uuid.uuid4().hex
    parts = []
    for key, value in fields.items():
        parts.append(f'--{boundary}\r\nContent-Disposition: form-data; name="{key}"\r\n\r\n'
                     f"{value}\r\n".encode())
    for key, (name, data) in files.items():
        parts.append(f'--{boundary}\r\nContent-Disposition: form-data; name="{key}"; '
                     f'filename="{name}"\r\nContent-Type: application/octet-stream\r\n\r\n'
                     .encode() + data + b"\r\n")
    parts.append(f"--{boundary}--\r\n".encode())
    status, _, body = fetch(base + "api/synthesize", b"".join(parts),
                            f"multipart/form-data; boundary={boundary}")
    return status, json.loads(body)


def cli_select(corpus: Path, tmp_path: Path, *args: str) -> dict:
    """The JSON of ``unitsel select ... --json`` (the command line, in process)."""
    out = tmp_path / f"select-{uuid.uuid4().hex}.json"
    assert unitsel_main(["select", *args, "-c", str(corpus), "--json", "-o", str(out)]) == 0
    return json.loads(out.read_text(encoding="utf-8"))


def cli_error(capsys, *argv: str) -> str:
    """The message the command line prints after ``error:`` for ``argv`` (exit status 2)."""
    capsys.readouterr()
    assert unitsel_main(list(argv)) == 2
    line = capsys.readouterr().err.strip()
    return line.split(": error: ", 1)[1]


def chosen(units: list[dict]) -> list[tuple]:
    return [(u["label"], u["clip"], u["clip_label"], u["recording_name"], u["position"],
             round(u["visual_distance"], 9), round(u["shape_distance"], 9)) for u in units]


def check_mp4(base: str, url: str, n_frames: int) -> None:
    """The URL serves an H.264 mp4 of ``n_frames`` frames."""
    import av

    status, kind, body = fetch(base + url.lstrip("/"))
    assert status == 200 and kind == "video/mp4"
    assert body[4:8] == b"ftyp"
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"studio-{uuid.uuid4().hex}.mp4"
    try:
        path.write_bytes(body)
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            assert stream.codec_context.name == "h264"
            assert sum(1 for _ in container.decode(stream)) == n_frames
    finally:
        path.unlink(missing_ok=True)


def test_text_answers_an_mp4_and_the_selection_of_unitsel_select(studio_server,
                                                                   small_grid_corpus, tmp_path):
    base = studio_server.url
    status, answer = post_json(base, {"text": SENTENCE, "lang": "en", "alpha": 0.3,
                                      "beta": 1.5, "rate": 1.1, "speech": False})
    assert status == 200, answer
    assert set(answer) >= {"video", "cues", "units", "selection", "lips", "fps", "duration"}
    check_mp4(base, answer["video"], answer["n_frames"])
    expected = cli_select(small_grid_corpus, tmp_path, SENTENCE, "--lang", "en", "--alpha",
                          "0.3", "--beta", "1.5", "--rate", "1.1")
    assert chosen(answer["selection"]) == chosen(expected["units"])
    assert [u["label"] for u in answer["units"]] == [u["label"] for u in expected["units"]]
    assert len(answer["lips"]["synthesis"]) == answer["n_frames"]
    assert answer["lips"]["recording"] is None
    for unit in answer["selection"]:
        first, last = unit["source_frames"]
        assert 0 <= first <= last
        assert unit["join"] == (unit["index"] > 0 and not unit["natural_join"])
    assert sum(u["join"] for u in answer["selection"]) == answer["n_joins"]
    # every cue format of unitsel.export, served
    from unitsel.export import EXPORTERS

    assert set(answer["cues"]) == set(EXPORTERS)
    for name, url in answer["cues"].items():
        status, _, body = fetch(base + url.lstrip("/"))
        assert status == 200 and body, name
    rhubarb = json.loads(fetch(base + answer["cues"]["rhubarb-json"].lstrip("/"))[2])
    assert rhubarb["metadata"]["duration"] == pytest.approx(answer["duration"], abs=1e-3)
    # the frames of a chosen clip, as a PNG strip
    status, kind, png = fetch(base + answer["selection"][1]["strip"].lstrip("/"))
    assert status == 200 and kind == "image/png" and png[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_uploaded_alignment_selects_as_unitsel_select_does(studio_server, small_grid_corpus,
                                                                tmp_path):
    base = studio_server.url
    align = GRID / "align" / f"{HELD_OUT}.align"
    status, answer = post_form(base, {"alpha": "0.2", "beta": "2"},
                               {"alignment": (align.name, align.read_bytes())})
    assert status == 200, answer
    expected = cli_select(small_grid_corpus, tmp_path, "--alignment", str(align))
    assert chosen(answer["selection"]) == chosen(expected["units"])
    assert answer["lips"]["recording"] is None  # held out: no recording of it in the corpus
    # an alignment named after a corpus recording is plotted beside that recording's track,
    # which is the corpus's measured track at the output frames
    own = GRID / "align" / f"{IN_CORPUS}.align"
    status, answer = post_form(base, {}, {"alignment": (own.name, own.read_bytes())})
    assert status == 200, answer
    real = answer["lips"]["recording"]
    assert real["name"] == IN_CORPUS
    assert len(real["inner_height"]) == answer["n_frames"]
    assert any(v is not None and v > 0 for v in real["inner_height"])


def test_an_uploaded_recording_is_measured_and_plotted_beside_the_synthesis(studio_server):
    base = studio_server.url
    # held out: its own video, measured by the studio; its sound is the video's
    align, video = GRID / "align" / f"{HELD_OUT}.align", GRID / "video" / f"{HELD_OUT}.mpg"
    status, answer = post_form(base, {}, {"alignment": (align.name, align.read_bytes()),
                                          "video": (video.name, video.read_bytes())})
    assert status == 200, answer
    assert answer["has_audio"]
    real = answer["lips"]["recording"]
    assert real["name"] == HELD_OUT and real["source"].startswith("measured")
    assert len(real["inner_height"]) == answer["n_frames"]
    assert sum(v is not None for v in real["inner_height"]) >= answer["n_frames"] - 2
    assert 0.3 < real["correlation"] <= 1  # a selection follows the real mouth
    # a corpus recording measured by the studio matches the corpus builder's measurement
    align, video = GRID / "align" / f"{IN_CORPUS}.align", GRID / "video" / f"{IN_CORPUS}.mpg"
    measured = post_form(base, {}, {"alignment": (align.name, align.read_bytes()),
                                    "video": (video.name, video.read_bytes())})[1]
    corpus = post_form(base, {}, {"alignment": (align.name, align.read_bytes())})[1]
    pairs = [(x, y) for x, y in zip(measured["lips"]["recording"]["inner_height"],
                                    corpus["lips"]["recording"]["inner_height"], strict=True)
             if x is not None and y is not None]
    assert len(pairs) >= measured["n_frames"] - 2
    import numpy as np

    x, y = np.array(pairs).T
    assert np.abs(x - y).max() < 1e-3  # the same tracker and measures as corpus-tools build


def test_bad_input_answers_400_with_the_command_lines_message(studio_server, small_grid_corpus,
                                                              capsys):
    base = studio_server.url
    corpus = str(small_grid_corpus)
    for text in ("bin blue qzxv now", "😀"):
        status, answer = post_json(base, {"text": text, "lang": "en"})
        assert status == 400
        assert answer["error"] == cli_error(capsys, "select", text, "-c", corpus, "--lang",
                                            "en")
    status, answer = post_json(base, {"text": "bin blue", "alpha": 1.5})
    assert status == 400 and answer["error"] == "alpha must be in [0, 1], got 1.5"
    status, answer = post_json(base, {"text": "bin blue", "rate": "fast"})
    assert status == 400 and answer["error"] == "rate must be a number, got 'fast'"
    from unitsel.studio.jobs import MAX_TEXT_CHARS

    status, answer = post_json(base, {"text": "bin blue " * MAX_TEXT_CHARS})
    assert status == 400
    assert answer["error"].startswith(f"the text has {9 * MAX_TEXT_CHARS} characters; the "
                                      f"studio takes at most {MAX_TEXT_CHARS}")
    status, answer = post_json(base, {})
    assert status == 400 and "give a text to say" in answer["error"]
    status, _, body = fetch(base + "api/synthesize", b"not json", "application/json")
    assert status == 400 and "not JSON" in json.loads(body)["error"]
    status, _, body = fetch(base + "api/clips/999999.png")
    assert status == 404 and "no clip 999999" in json.loads(body)["error"]
    # a malformed upload gets the alignment reader's message, naming the file and line
    status, answer = post_form(base, {}, {"alignment": ("broken.align", b"0 100 bin\nzz\n")})
    assert status == 400 and answer["error"].startswith("broken.align"), answer
    # an upload named like an output is kept apart from it
    align = GRID / "align" / f"{HELD_OUT}.align"
    video = GRID / "video" / f"{HELD_OUT}.mpg"
    status, answer = post_form(base, {}, {"alignment": (align.name, align.read_bytes()),
                                          "audio": ("speech.mp4", video.read_bytes())})
    assert status == 200 and answer["has_audio"], answer


def test_concurrent_requests_render_one_at_a_time(studio_server):
    base = studio_server.url
    answers: list[dict] = []
    seen_waiting = []

    def request(text: str) -> None:
        answers.append(post_json(base, {"text": text, "lang": "en", "speech": False})[1])

    threads = [threading.Thread(target=request, args=(t,))
               for t in ("bin blue at f two now", "lay green by g three again")]
    for thread in threads:
        thread.start()
    while any(t.is_alive() for t in threads):
        seen_waiting.append(json.loads(fetch(base + "api/status")[2])["waiting"])
        time.sleep(0.05)
    assert sorted(a["queued_behind"] for a in answers) == [0, 1]
    assert max(seen_waiting) == 1  # the status said one request was waiting
    assert json.loads(fetch(base + "api/status")[2])["rendering"] is False


def test_a_long_session_keeps_only_the_newest_answers(small_grid_corpus, tmp_path,
                                                       monkeypatch):
    """Each answer's files live in their own folder; starting a new one removes the folders
    beyond unitsel.studio.jobs.KEEP_ANSWERS (here 2), oldest first, so the disk does not fill."""
    from unitsel.studio import jobs

    monkeypatch.setattr(jobs, "KEEP_ANSWERS", 2)
    theirs = tmp_path / "job-of-the-caller"  # not the studio's: never removed
    theirs.mkdir()
    studio = jobs.Studio(small_grid_corpus, workdir=tmp_path)
    try:
        videos = []
        for word in ("two", "four", "six"):
            request = jobs.read_request({"text": f"bin blue at f {word} now", "lang": "en",
                                         "speech": False}, "en")
            answer = studio.synthesize(request, lambda path: str(path))
            videos.append(Path(answer["video"]))
        assert len([p for p in tmp_path.iterdir() if p.name.startswith("job-")]) == 3
        assert not videos[0].exists() and videos[1].is_file() and videos[2].is_file()
        assert theirs.is_dir()
    finally:
        studio.close()
    assert tmp_path.is_dir()  # a folder the caller gave is theirs


def test_the_corpus_summary(studio_server, small_grid_corpus):
    from conftest import SMALL_CORPUS_CLIPS

    status, _, body = fetch(studio_server.url + "api/corpus")
    summary = json.loads(body)
    assert status == 200 and summary["language"] == "en"
    assert sorted(r["name"] for r in summary["recordings"]) == sorted(SMALL_CORPUS_CLIPS)
    assert summary["n_units"] == sum(r["units"] for r in summary["recordings"])
    assert set(summary["missing"]) == {k for k, v in summary["coverage"].items() if v == 0}
    status, kind, page = fetch(studio_server.url)
    assert status == 200 and kind.startswith("text/html")
    assert re.search(rb"https?://", page) is None  # nothing loaded from the internet
    for name in ("studio.js", "studio.css"):
        status, _, text = fetch(studio_server.url + f"static/{name}")
        assert status == 200 and re.search(rb"https?://", text) is None


def test_the_command_binds_to_localhost_says_so_and_cleans_up(small_grid_corpus):
    process = subprocess.Popen(
        [sys.executable, "-m", "unitsel", "studio", "-c", str(small_grid_corpus), "--port",
         "0"], stderr=subprocess.PIPE, text=True)
    try:
        line = process.stderr.readline()
        assert "at http://127.0.0.1:" in line and "this machine only" in line, line
        url = re.search(r"at (http://\S+/)", line).group(1)
        workdir = Path(re.search(r"generated files in (\S+),", line).group(1))
        assert workdir.is_dir()
        status, _, body = fetch(url + "api/corpus")
        assert status == 200 and json.loads(body)["language"] == "en"
    finally:
        process.send_signal(signal.SIGINT)
        assert process.wait(60) == 0
    assert "stopped" in process.stderr.read()
    assert not workdir.exists()


def test_a_terminated_server_removes_its_files(small_grid_corpus):
    process = subprocess.Popen(
        [sys.executable, "-m", "unitsel", "studio", "-c", str(small_grid_corpus), "--port",
         "0"], stderr=subprocess.PIPE, text=True)
    try:
        line = process.stderr.readline()
        workdir = Path(re.search(r"generated files in (\S+),", line).group(1))
        assert workdir.is_dir()
    finally:
        process.terminate()
        process.wait(60)
    assert not workdir.exists()


def test_a_missing_web_stack_is_named(monkeypatch, capsys, small_grid_corpus):
    from unitsel.cli import studio

    monkeypatch.setitem(studio.WEB_STACK, "unitsel_no_such_module", "no-such-package")
    assert unitsel_main(["studio", "-c", str(small_grid_corpus)]) == 2
    err = capsys.readouterr().err
    assert "no-such-package not installed" in err and "pip install 'unitsel[studio]'" in err


def test_the_page_plays_the_video_in_headless_chromium(studio_server, tmp_path):
    if not CHROMIUM.exists():
        pytest.skip(f"no Chromium at {CHROMIUM} (Debian's chromium package; .ci/run installs "
                    "it with apt-get)")
    playwright = pytest.importorskip("playwright.sync_api",
                                     reason="playwright is not installed (the dev extra)")
    shot = tmp_path / "studio.png"
    with playwright.sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=str(CHROMIUM), headless=True,
            args=CHROMIUM_ARGS, viewport={"width": 1280, "height": 1000})
        try:
            page = context.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda error: errors.append(str(error)))
            page.goto(studio_server.url)
            page.wait_for_function("document.getElementById('lang').value === 'en'")
            page.fill("#text", "bin blue at f two now")
            with page.expect_response("**/api/synthesize", timeout=300_000) as response:
                page.click("#synthesize")
            answer = response.value.json()
            page.wait_for_function("document.getElementById('video').readyState === 4",
                                   timeout=120_000)
            duration = page.evaluate("document.getElementById('video').duration")
            assert duration == pytest.approx(answer["duration"], abs=1.5 / answer["fps"])
            assert page.locator("#timeline .unit").count() == len(answer["selection"])
            page.locator("#timeline .unit").nth(2).click()
            page.wait_for_function("document.getElementById('unit-strip').complete && "
                                   "document.getElementById('unit-strip').naturalWidth > 0")
            current = page.evaluate("document.getElementById('video').currentTime")
            assert current == pytest.approx(answer["selection"][2]["start"], abs=1 / answer["fps"])
            page.evaluate("document.getElementById('video').play()")
            page.wait_for_function("document.getElementById('video').currentTime > "
                                   f"{current + 0.2}", timeout=30_000)
            page.screenshot(path=str(shot), full_page=True)
            # a bad text shows the command line's message in the page
            page.fill("#text", "bin blue qzxv now")
            page.click("#synthesize")
            page.wait_for_function("!document.getElementById('error').hidden")
            assert "qzxv" in page.inner_text("#error")
            assert not errors, errors
        finally:
            context.close()
    assert shot.stat().st_size > 10_000
    keep = os.environ.get("UNITSEL_STUDIO_SCREENSHOT")
    if keep:
        shutil.copy(shot, keep)


def test_an_uploaded_grid_alignment_is_english_input_whatever_the_corpus():
    """As on the command line (unitsel.alignment.alignment_language): without a lang field, a
    GRID .align upload is English input, so a Mandarin corpus refuses it for the languages."""
    from unitsel.studio import jobs

    upload = jobs.Upload("bbaf3s.align", b"0 18000 sil\n18000 24000 bin\n24000 74500 sil\n")
    assert jobs.read_request({}, "zh", alignment=upload).lang == "en"
    assert jobs.read_request({"lang": "zh"}, "zh", alignment=upload).lang == "zh"
    textgrid = jobs.Upload("x.TextGrid", b"")
    assert jobs.read_request({}, "zh", alignment=textgrid).lang == "zh"
