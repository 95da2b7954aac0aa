"""What both synthesisers share (unitsel.synthesis, unitsel.render.mesh; DESIGN.md §5.2, §7,
§10): the parametric synthesiser reads its inputs as unit selection does and refuses the same
things with the same messages; its result keeps the same contract (save, summary, frames);
the packages load their names lazily."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from unitsel import text_to_utterance
from unitsel.errors import AlignmentError, UnitselError
from unitsel.media.audio import AudioTrack
from unitsel.synthesis.inputs import read_inputs
from unitsel.synthesis.result import VideoResult
from unitsel.text.utterance import Utterance


@pytest.fixture(scope="module")
def parametric():
    from unitsel.parametric.synthesizer import ParametricSynthesizer

    return ParametricSynthesizer("zh")


def silence(seconds: float) -> AudioTrack:
    return AudioTrack.from_samples(np.zeros(round(16000 * seconds), np.float32), 16000)


def test_read_inputs_refuses_missing_and_conflicting_inputs(tmp_path):
    common = {"audio": None, "lang": "zh", "fps": 25.0}
    with pytest.raises(UnitselError, match=r"^nothing to say: give a text, an alignment file or "
                                           r"an utterance$"):
        read_inputs(text=None, alignment=None, utterance=None, **common)
    with pytest.raises(UnitselError, match=r"^give one of text, alignment or utterance, not "
                                           r"text and alignment$"):
        read_inputs(text="你好", alignment=tmp_path / "a.lab", utterance=None, **common)
    inputs = read_inputs(text="你好", alignment=None, utterance=None, no_audio=True, **common)
    assert len(inputs.utterance) and inputs.audio is None and not inputs.notes
    assert inputs.n_frames == round(inputs.utterance.end * 25)
    # an alignment without its audio: a silent video, and a note that says so
    lab = tmp_path / "a.lab"
    lab.write_text("0 2000000 sil\n2000000 4000000 a1\n4000000 6000000 sil\n",
                   encoding="utf-8")
    silent = read_inputs(text=None, alignment=lab, utterance=None, **common)
    assert silent.audio is None and silent.notes == [
        "no audio was given with the alignment: the video is silent"]
    assert not read_inputs(text=None, alignment=lab, utterance=None, no_audio=True,
                           **common).notes


def test_parametric_checks_its_inputs_as_unit_selection_does(parametric, tmp_path,
                                                             monkeypatch):
    with pytest.raises(UnitselError, match=r"^nothing to say"):
        parametric.synthesize()
    with pytest.raises(UnitselError, match=r"not text and alignment$"):
        parametric.synthesize(text="你好", alignment=tmp_path / "a.lab")
    with pytest.raises(UnitselError, match="needs the audio's alignment"):
        parametric.synthesize(text="你好", audio=silence(1.0))
    # the alignment is read through the validated path: empty or inconsistent is an error
    import unitsel.alignment

    units = text_to_utterance("你好", "zh")
    overlapping = dataclasses.replace(
        units, units=(units.units[0], dataclasses.replace(units.units[1], start=0.0),
                      *units.units[2:]))
    for given, message in ((Utterance("zh", ()), "the alignment has no units"),
                           (overlapping, "starts at 0.000 s before the previous unit ends")):
        monkeypatch.setattr(unitsel.alignment, "read_alignment", lambda path, lang, u=given: u)
        with pytest.raises(AlignmentError, match=message):
            parametric.synthesize(alignment=tmp_path / "a.lab")


def test_parametric_checks_the_audio_length(parametric):
    units = text_to_utterance("你好", "zh")
    with pytest.raises(UnitselError, match=r"s longer; check that they belong together.*"
                                           r"--fit-audio"):
        parametric.synthesize(utterance=units, audio=silence(units.end + 3))
    fitted = parametric.synthesize(utterance=units, audio=silence(units.end + 3),
                                   fit_audio=True)
    assert any("trimmed" in note for note in fitted.notes)
    close = parametric.synthesize(utterance=units, audio=silence(units.end + 0.1))
    assert not close.notes


def test_the_result_contract(parametric, tmp_path):
    from unitsel.parametric.synthesizer import ParametricResult
    from unitsel.synthesizer import SynthesisResult

    assert issubclass(SynthesisResult, VideoResult) and issubclass(ParametricResult, VideoResult)
    assert SynthesisResult.renders_ahead and not ParametricResult.renders_ahead
    result = parametric.synthesize(text="你好", no_audio=True)
    assert isinstance(result, VideoResult)
    assert result.duration == result.n_frames / result.fps
    assert result.summary() == (f"{len(result.utterance)} units, parametric (WB-DVM on the "
                                f"demo speaker); {result.n_frames} frames "
                                f"({result.duration:.2f} s at 25 fps)")
    with pytest.raises(UnitselError, match=r"^give either an output file \(\.mp4\) or "
                                           r"frames_dir, not neither$"):
        result.save()
    with pytest.raises(UnitselError, match=r"not both$"):
        result.save(tmp_path / "out.mp4", frames_dir=tmp_path / "frames")
    written = []
    result.save(frames_dir=tmp_path / "frames", progress=written.append)
    assert written == list(range(1, result.n_frames + 1))
    assert len(sorted((tmp_path / "frames").glob("*.png"))) == result.n_frames
    assert "save" in result.timings and "real time" in result.summary()
    assert len(result.cues.mouth) == result.n_frames


def test_mesh_warp_identity_and_degenerate_modes():
    import cv2

    from unitsel.render.mesh import piecewise_affine_warp

    rng = np.random.default_rng(1)
    image = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    corners = np.array([[-0.5, -0.5], [29.5, -0.5], [29.5, 19.5], [-0.5, 19.5], [10, 10]])
    triangles = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    for degenerate, border in (("skip", cv2.BORDER_REPLICATE),
                               ("least_squares", cv2.BORDER_REFLECT)):
        same = piecewise_affine_warp(image, corners, corners, triangles, degenerate=degenerate,
                                     border_mode=border)
        np.testing.assert_array_equal(same, image)
    with pytest.raises(ValueError, match="degenerate="):
        piecewise_affine_warp(image, corners, corners, triangles, degenerate="drop")


def test_packages_load_their_names_lazily():
    code = ("import sys, unitsel.parametric, unitsel.synthesis; "
            "print(sorted(m for m in sys.modules if m.startswith('unitsel.parametric.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
    import importlib

    import unitsel.parametric
    import unitsel.synthesis

    for package in (unitsel.parametric, unitsel.synthesis):
        for name in package.__all__:
            value = getattr(package, name)
            home = importlib.import_module(f"{package.__name__}.{package._HOMES[name]}")
            assert getattr(home, name) is value
