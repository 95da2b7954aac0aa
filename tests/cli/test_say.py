"""``unitsel say``: the demo corpus is built into the cache on first use, reused, and rebuilt
when damaged; a sentence outside the script becomes an mp4 of the right length."""

import subprocess
import sys

import av
import pytest

from corpus_tools.demo_cache import ensure_demo_corpus

pytestmark = pytest.mark.data  # real recordings or a corpus build: integration tests


def say(tmp_path, *args, cache):
    env = {"UNITSEL_CACHE_DIR": str(cache), "UNITSEL_DEMO_SENTENCES": "12",
           "PATH": "/usr/bin:/bin"}
    return subprocess.run([sys.executable, "-m", "unitsel", "say", *args], capture_output=True,
                          text=True, timeout=600, env=env, cwd=tmp_path)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as patch:  # the same cache for in-process calls
        patch.setenv("UNITSEL_CACHE_DIR", str(folder))
        patch.setenv("UNITSEL_DEMO_SENTENCES", "12")
        yield folder


def test_say_builds_the_demo_corpus_once_and_writes_the_video(tmp_path, cache):
    out = tmp_path / "hello.mp4"
    first = say(tmp_path, "你好，欢迎使用视觉语音合成。", "-o", str(out), "--quiet", cache=cache)
    assert first.returncode == 0, first.stderr
    assert "building the zh demo corpus" in first.stderr
    with av.open(str(out)) as container:
        frames = sum(1 for _ in container.decode(video=0))
        container.seek(0)
        samples = sum(f.samples for f in container.decode(audio=0))
        rate = container.streams.audio[0].sample_rate
        assert [s.type for s in container.streams] == ["video", "audio"]
        # the picture lasts as long as the speech
        assert abs(frames / 25 - samples / rate) < 0.1
        assert container.streams.video[0].average_rate == 25
    # the video is as long as the summary line says (its frames at 25 fps)
    assert f"{frames} frames" in first.stdout

    again = say(tmp_path, "今天天气很好。", "-o", str(tmp_path / "b.mp4"), "--quiet",
                cache=cache)
    assert again.returncode == 0, again.stderr
    assert "building" not in again.stderr


def test_a_corrupted_cache_is_rebuilt_not_used(cache):
    corpus = ensure_demo_corpus("zh", quiet=True)  # built by the test above, or now
    patches = corpus / "patches.npy"
    patches.write_bytes(patches.read_bytes()[: patches.stat().st_size // 2])
    rebuilt = ensure_demo_corpus("zh", quiet=True)
    from unitsel.corpus import Corpus

    with Corpus.open(rebuilt) as c:
        assert len(c.patches) == len(c.frame_table)


def test_text_the_demo_cannot_cover_gets_the_front_end_error(tmp_path, cache):
    result = say(tmp_path, "hello 你好", "-o", str(tmp_path / "x.mp4"), cache=cache)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "hello" in result.stderr


def test_say_dvm_baseline(tmp_path, cache):
    out = tmp_path / "dvm.mp4"
    result = say(tmp_path, "妈妈骂马。", "-o", str(out), "--method", "dvm", "--quiet", cache=cache)
    assert result.returncode == 0, result.stderr
    assert out.stat().st_size > 0
