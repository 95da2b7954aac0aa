"""Mouth exports: Rhubarb TSV/JSON/XML, Moho/OpenToonz .dat, seed viseme ids, lip CSV, MPEG-4 FAPs,
the unit → shape map, the registry and the CLI helpers."""

import argparse
import csv
import itertools
import json
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from unitsel.cli.cues import add_cue_arguments, write_requested_cues
from unitsel.errors import UnitselError
from unitsel.export import (
    EXPORTERS,
    MouthCue,
    MouthTrack,
    cues_from_utterance,
    export_cues,
    exporter_for_path,
    exporter_names,
    frame_cues,
    get_exporter,
)
from unitsel.export.fap import MOUTH_FAPS, FapUnits, fap_values, neutral_mouth
from unitsel.export.moho_dat import switch_keys
from unitsel.export.rhubarb_shapes import (
    CLASS_RULES,
    LABEL_RULES,
    MIN_SPLIT_SECONDS,
    SHAPES,
    ShapeCue,
    centisecond_timeline,
    parse_rule,
    rhubarb_cues,
    rule_for,
    shape_timeline,
)
from unitsel.face.canonical import MEAN_SHAPE
from unitsel.text import text_to_utterance
from unitsel.text.inventory import ENGLISH, MANDARIN, get_language
from unitsel.text.utterance import Utterance

NEUTRAL = MEAN_SHAPE[48:68].astype(np.float64)


def p(n: int) -> int:
    """Row of dlib landmark ``n`` in a (20, 2) mouth."""
    return n - 48


def make_track(items, language="zh", fps=25.0, mouth=None, n_frames=None) -> MouthTrack:
    """A track from ``(label, start, end)``; the mouth is the mean mouth unless given."""
    inventory = get_language(language)
    cues = [MouthCue(float(a), float(b), label, inventory.info(label).viseme)
            for label, a, b in items]
    end = cues[-1].end if cues else 0.0
    if n_frames is None:
        n_frames = math.ceil(end * fps - 1e-9)
    if mouth is None:
        mouth = np.repeat(NEUTRAL[None], n_frames, axis=0)
    mouth = np.asarray(mouth, dtype=np.float32)
    lips = np.stack([mouth[:, p(57), 1] - mouth[:, p(51), 1],
                     mouth[:, p(66), 1] - mouth[:, p(62), 1],
                     mouth[:, p(54), 0] - mouth[:, p(48), 0]], axis=1)
    return MouthTrack(language, fps, cues, mouth, lips.astype(np.float32))


def timeline_of(track: MouthTrack) -> list[tuple[float, float, str]]:
    return [(c.start, c.end, c.shape) for c in rhubarb_cues(track)]


def read_json(path: Path) -> list[tuple[float, float, str]]:
    data = json.loads(path.read_text(encoding="utf-8"))
    return [(c["start"], c["end"], c["value"]) for c in data["mouthCues"]]


def read_tsv(path: Path) -> list[tuple[float, float, str]]:
    rows = [line.split("\t") for line in path.read_text(encoding="utf-8").splitlines()]
    assert all(len(r) == 2 for r in rows)
    times = [float(t) for t, _ in rows]
    return [(times[i], times[i + 1], rows[i][1]) for i in range(len(rows) - 1)]


def read_xml(path: Path) -> list[tuple[float, float, str]]:
    root = ET.parse(path).getroot()
    assert root.tag == "rhubarbResult"
    return [(float(c.get("start")), float(c.get("end")), c.text)
            for c in root.find("mouthCues")]


def check_rhubarb_json(path: Path, duration: float, sound_file: str | None = None) -> list:
    """The structure of Rhubarb's README "JSON format" and its json-exporter.cpp."""
    text = path.read_text(encoding="utf-8")
    data = json.loads(text)
    assert set(data) == {"metadata", "mouthCues"}
    assert set(data["metadata"]) == {"soundFile", "duration"}
    assert isinstance(data["metadata"]["soundFile"], str)
    if sound_file is not None:
        assert data["metadata"]["soundFile"] == os.path.abspath(sound_file)
    assert isinstance(data["metadata"]["duration"], float)
    assert data["metadata"]["duration"] == math.floor(duration * 100 + 1e-6) / 100
    cues = data["mouthCues"]
    assert cues and all(set(c) == {"start", "end", "value"} for c in cues)
    assert all(isinstance(c["start"], float) and isinstance(c["end"], float) for c in cues)
    assert all(c["value"] in SHAPES for c in cues)
    assert cues[0]["start"] == 0.0
    assert cues[-1]["end"] == data["metadata"]["duration"]
    for a, b in itertools.pairwise(cues):
        assert a["end"] == b["start"]  # contiguous: no gap, no overlap
        assert a["value"] != b["value"]  # same shapes merged
    for c in cues:
        assert c["start"] < c["end"]
        for t in (c["start"], c["end"]):
            assert abs(t * 100 - round(t * 100)) < 1e-9  # Rhubarb's 0.01 s steps
    # Rhubarb's layout: one cue per line, times with two decimals.
    assert '    { "start": 0.00, "end": ' in text
    return cues


# --- the shape map ---------------------------------------------------------------------------


@pytest.mark.parametrize("inventory", [MANDARIN, ENGLISH], ids=["zh", "en"])
def test_every_unit_and_class_has_a_shape_rule(inventory):
    rules = LABEL_RULES[inventory.code]
    assert set(rules) == set(inventory.units)
    assert set(CLASS_RULES[inventory.code]) == set(inventory.viseme_names)
    for rule, reason in [*rules.values(), *CLASS_RULES[inventory.code].values()]:
        assert reason
        for r in (rule, rule.short) if rule.short else (rule,):
            assert all(s in SHAPES for s in r.shapes)
            assert len(r.bounds) == len(r.shapes) - 1
            assert list(r.bounds) == sorted(r.bounds) and all(0 < b < 1 for b in r.bounds)


@pytest.mark.parametrize(("language", "label", "shape"), [
    ("zh", "b", "A"), ("zh", "m", "A"), ("zh", "f", "G"), ("zh", "l", "H"), ("zh", "d", "B"),
    ("zh", "a", "D"), ("zh", "o", "E"), ("zh", "u", "F"), ("zh", "v", "F"), ("zh", "i", "B"),
    ("zh", "er", "E"), ("zh", "sil", "X"), ("zh", "ang", "D"),
    ("en", "P", "A"), ("en", "V", "G"), ("en", "L", "H"), ("en", "AA", "D"), ("en", "EH", "C"),
    ("en", "AO", "E"), ("en", "UW", "F"), ("en", "W", "F"), ("en", "IY", "B"), ("en", "sil", "X"),
])
def test_single_shapes_follow_rhubarb(language, label, shape):
    rule = rule_for(language, label, get_language(language).info(label).viseme)
    assert rule.split(0.0, 0.3) == [ShapeCue(0.0, 0.3, shape)]


def test_diphthongs_and_compound_finals_move_through_shapes():
    ai = rule_for("zh", "ai", 9).split(1.0, 1.2)
    assert [c.shape for c in ai] == ["D", "B"]
    assert ai[0].end == pytest.approx(1.12) and ai[1].end == 1.2
    iao = rule_for("zh", "iao", 10).split(0.0, 0.4)
    assert [(c.shape, round(c.start, 6)) for c in iao] == [("B", 0.0), ("D", 0.1), ("E", 0.28)]
    # Too short to split: only the longest shape.
    assert rule_for("zh", "ia", 8).split(0.0, MIN_SPLIT_SECONDS / 2) == [
        ShapeCue(0.0, MIN_SPLIT_SECONDS / 2, "D")]


def test_english_duration_rules_as_in_rhubarb():
    assert rule_for("en", "AH", 9).split(0, 0.1)[0].shape == "C"
    assert rule_for("en", "AH", 9).split(0, 0.3)[0].shape == "D"
    assert [c.shape for c in rule_for("en", "AY", 9).split(0, 0.15)] == ["C", "B"]
    assert [c.shape for c in rule_for("en", "AY", 9).split(0, 0.25)] == ["D", "B"]
    assert rule_for("en", "ER", 2).split(0, 0.05)[0].shape == "B"
    assert rule_for("en", "ER", 2).split(0, 0.10)[0].shape == "E"


def test_unknown_label_falls_back_to_its_class():
    assert rule_for("zh", "not-a-unit", 1).split(0, 0.2)[0].shape == "A"
    assert rule_for("en", "XX", 1).split(0, 0.2)[0].shape == "G"
    with pytest.raises(UnitselError, match="no Rhubarb mouth shape"):
        rule_for("zh", "not-a-unit", 99)


def test_rule_syntax_errors():
    assert parse_rule("C 0.6 B <0.20> D 0.6 B").short.shapes == ("C", "B")
    for bad in ("", "D B", "D 0.6", "D 1.5 B", "D 0.6 B 0.5 C", "Q"):
        with pytest.raises(ValueError):
            parse_rule(bad)


def test_extended_shapes_fall_back_to_basic_shapes():
    track = make_track([("sil", 0, 0.2), ("f", 0.2, 0.3), ("a", 0.3, 0.5), ("l", 0.5, 0.6),
                        ("a", 0.6, 0.8), ("sil", 0.8, 1.0)])
    assert [c.shape for c in shape_timeline(track)] == ["X", "G", "D", "H", "D", "X"]
    # Rhubarb's getBasicShape: G -> A, H -> C, X -> A.
    assert [c.shape for c in shape_timeline(track, "")] == ["A", "D", "C", "D", "A"]
    assert [c.shape for c in shape_timeline(track, "x")] == ["X", "A", "D", "C", "D", "X"]
    with pytest.raises(UnitselError, match="'Q' is not a Rhubarb mouth shape"):
        shape_timeline(track, "GQ")


# --- Rhubarb TSV / JSON / XML ----------------------------------------------------------------


def test_repeated_shapes_merge(tmp_path):
    # b m p are all A; d t n are all B; two silences are one X.
    track = make_track([("sil", 0, 0.1), ("sil", 0.1, 0.2), ("b", 0.2, 0.3), ("m", 0.3, 0.4),
                        ("p", 0.4, 0.5), ("d", 0.5, 0.6), ("t", 0.6, 0.7), ("n", 0.7, 0.8),
                        ("a", 0.8, 1.0), ("sil", 1.0, 1.2)])
    path = tmp_path / "cues.json"
    export_cues(track, path)
    cues = check_rhubarb_json(path, track.duration)
    assert [(c["start"], c["end"], c["value"]) for c in cues] == [
        (0.0, 0.2, "X"), (0.2, 0.5, "A"), (0.5, 0.8, "B"), (0.8, 1.0, "D"), (1.0, 1.2, "X")]


def test_tsv_xml_and_json_hold_the_same_cues(tmp_path):
    track = make_track([("sil", 0, 0.25), ("n", 0.25, 0.325), ("i", 0.325, 0.49),
                        ("h", 0.49, 0.565), ("ao", 0.565, 0.75), ("sil", 0.75, 0.9498)],
                       fps=30.0)  # 29 frames: the video lasts 0.9667 s
    expected = timeline_of(track)
    for name in ("rhubarb-tsv", "rhubarb-json", "rhubarb-xml"):
        export_cues(track, tmp_path / f"out-{name}", name, sound_file="speech.wav")
    assert read_json(tmp_path / "out-rhubarb-json") == expected
    assert read_tsv(tmp_path / "out-rhubarb-tsv") == expected
    assert read_xml(tmp_path / "out-rhubarb-xml") == expected
    # the video's duration truncated to 0.01 s
    assert expected[0][0] == 0.0 and expected[-1][1] == 0.96
    # TSV ends with the end time and the idle shape; XML metadata like JSON's.
    assert (tmp_path / "out-rhubarb-tsv").read_text().endswith("0.96\tX\n")
    meta = ET.parse(tmp_path / "out-rhubarb-xml").getroot().find("metadata")
    assert meta.find("soundFile").text == os.path.abspath("speech.wav")
    assert meta.find("duration").text == "0.96"
    check_rhubarb_json(tmp_path / "out-rhubarb-json", track.media_duration, "speech.wav")


def test_gaps_become_idle_and_cues_round_to_centiseconds(tmp_path):
    mouth_cues = [MouthCue(0.3, 0.5, "b", 1), MouthCue(0.7, 0.9, "a", 8),
                  MouthCue(0.9, 0.903, "i", 14), MouthCue(0.903, 1.1, "a", 8)]
    track = MouthTrack("zh", 25.0, mouth_cues, np.repeat(NEUTRAL[None], 28, 0),
                       np.zeros((28, 3)))
    export_cues(track, tmp_path / "gaps.json")
    cues = check_rhubarb_json(tmp_path / "gaps.json", 1.12)
    # The 3 ms "i" vanishes at 0.01 s resolution and the two "a" join; the video's last frame
    # (28 frames: 1.12 s) after the cues is idle.
    assert [(c["start"], c["end"], c["value"]) for c in cues] == [
        (0.0, 0.3, "X"), (0.3, 0.5, "A"), (0.5, 0.7, "X"), (0.7, 1.1, "D"), (1.1, 1.12, "X")]


def test_empty_track_gives_rhubarbs_dummy_cue(tmp_path):
    track = MouthTrack("zh", 25.0, [], np.zeros((0, 20, 2)), np.zeros((0, 3)))
    export_cues(track, tmp_path / "empty.json")
    data = json.loads((tmp_path / "empty.json").read_text())
    assert data["mouthCues"] == [{"start": 0.0, "end": 0.0, "value": "X"}]
    export_cues(track, tmp_path / "empty.tsv")
    assert (tmp_path / "empty.tsv").read_text() == "0.00\tX\n0.00\tX\n"
    export_cues(track, tmp_path / "empty.fap")
    assert (tmp_path / "empty.fap").read_text() == "2.1 unitsel 25 0\n"


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(sorted(MANDARIN.units)),
                          st.integers(min_value=0, max_value=40),
                          st.integers(min_value=0, max_value=30)),
                min_size=1, max_size=25))
def test_rhubarb_timeline_is_always_valid(units):
    t, items = 0.0, []
    for label, gap, length in units:
        start = t + gap / 200
        items.append((label, start, start + length / 100))
        t = start + length / 100
    track = make_track(items, n_frames=3)
    cues = centisecond_timeline(shape_timeline(track), track.duration)
    assert cues[0].start == 0.0
    assert cues[-1].end == math.floor(track.duration * 100 + 1e-6) / 100
    for a, b in itertools.pairwise(cues):
        assert a.end == b.start and a.shape != b.shape
    assert all(c.shape in SHAPES for c in cues)
    assert all(c.end > c.start for c in cues) or cues == [ShapeCue(0.0, 0.0, "X")]


# --- Moho / OpenToonz .dat -------------------------------------------------------------------


def read_dat(path: Path) -> list[tuple[int, str]]:
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0] == "MohoSwitch1"
    keys = [(int(a), b) for a, b in (line.split(" ") for line in lines[1:])]
    assert [k for k, _ in keys] == sorted({k for k, _ in keys})  # strictly increasing
    return keys


def test_moho_dat_keys_on_frames_from_one(tmp_path):
    # Frame-aligned cues at 25 fps: sil frames 0-4, b 5-7, a 8-14, sil 15-19.
    track = make_track([("sil", 0, 0.2), ("b", 0.2, 0.32), ("a", 0.32, 0.6), ("sil", 0.6, 0.8)])
    export_cues(track, tmp_path / "out.dat")
    assert read_dat(tmp_path / "out.dat") == [(1, "X"), (6, "A"), (9, "D"), (16, "X"),
                                              (21, "X")]
    export_cues(track, tmp_path / "toonz.dat", "opentoonz-dat")
    assert read_dat(tmp_path / "toonz.dat") == [(1, "rest"), (6, "MBP"), (9, "AI"),
                                                (16, "rest"), (21, "rest")]


def test_moho_dat_frame_shows_the_shape_covering_most_of_it():
    # At 10 fps a 0.04 s "b" inside frame 2 loses to the "a" that fills the rest of it.
    track = make_track([("sil", 0, 0.2), ("b", 0.2, 0.24), ("a", 0.24, 0.5), ("sil", 0.5, 0.6)],
                       fps=10.0)
    assert switch_keys(track) == [(1, "X"), (3, "D"), (6, "X"), (7, "X")]


# --- seed viseme ids -------------------------------------------------------------------------


def test_seed_visemes_list_every_cue(tmp_path):
    zh = make_track([("sil", 0, 0.2), ("zh", 0.2, 0.3), ("iii", 0.3, 0.5), ("sil", 0.5, 0.6)])
    export_cues(zh, tmp_path / "zh.visemes.csv")
    rows = list(csv.DictReader((tmp_path / "zh.visemes.csv").open(encoding="utf-8")))
    assert [(float(r["start"]), float(r["end"]), r["label"], int(r["viseme"])) for r in rows] == [
        (0.0, 0.2, "sil", 0), (0.2, 0.3, "zh", 6), (0.3, 0.5, "iii", 19), (0.5, 0.6, "sil", 0)]
    assert {r["classes"] for r in rows} == {"seed-zh"}
    assert rows[1]["viseme_name"] == "zh ch sh r"
    en = make_track([("sil", 0, 0.2), ("F", 0.2, 0.3), ("AA", 0.3, 0.5)], language="en")
    export_cues(en, tmp_path / "en.visemes.csv")
    rows = list(csv.DictReader((tmp_path / "en.visemes.csv").open(encoding="utf-8")))
    assert [int(r["viseme"]) for r in rows] == [0, 1, 9]
    assert {r["classes"] for r in rows} == {"jeffers-barley-en"}


# --- lip CSV ---------------------------------------------------------------------------------


def test_lip_csv_has_a_row_per_frame(tmp_path):
    rng = np.random.default_rng(0)
    mouth = NEUTRAL[None] + rng.normal(0, 0.01, (12, 20, 2))
    track = make_track([("sil", 0, 0.2), ("a", 0.2, 0.48)], mouth=mouth)
    track.mouth[3, 5, 1] = np.nan
    export_cues(track, tmp_path / "out.lips.csv")
    with (tmp_path / "out.lips.csv").open(encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = list(reader)
    assert header[:5] == ["frame", "time", "outer_height", "inner_height", "width"]
    assert header[5:9] == ["x48", "y48", "x49", "y49"] and header[-1] == "y67"
    assert len(rows) == track.n_frames == 12
    assert all(len(r) == 2 + 3 + 40 for r in rows)
    assert [int(r[0]) for r in rows] == list(range(12))
    assert float(rows[5][1]) == pytest.approx(5 / 25)
    values = np.array([[float(v) if v else np.nan for v in r[2:]] for r in rows])
    np.testing.assert_allclose(values[:, :3], track.lips, atol=1e-6)
    np.testing.assert_allclose(values[:, 3:].reshape(12, 20, 2), track.mouth, atol=1e-6)
    assert rows[3][2 + 3 + 2 * 5 + 1] == ""  # NaN is an empty field


# --- MPEG-4 FAPs -----------------------------------------------------------------------------


def read_fap(path: Path) -> tuple[list[str], list[tuple[int, dict[int, int]]]]:
    lines = path.read_text(encoding="utf-8").splitlines()
    header = lines[0].split()
    frames = []
    for mask_line, value_line in zip(lines[1::2], lines[2::2], strict=True):
        mask = [int(v) for v in mask_line.split()]
        assert len(mask) == 68 and set(mask) <= {0, 1}
        values = [int(v) for v in value_line.split()]
        flagged = [i + 1 for i, m in enumerate(mask) if m]
        assert len(values) == 1 + len(flagged)
        frames.append((values[0], dict(zip(flagged, values[1:], strict=True))))
    assert len(frames) == int(header[3])
    return header, frames


def fap_units(neutral=NEUTRAL) -> tuple[float, float]:
    """MNS0 and MW0 as fap.py documents them."""
    return neutral[p(62), 1] - MEAN_SHAPE[33, 1], neutral[p(54), 0] - neutral[p(48), 0]


def test_fap_known_displacements_give_known_values(tmp_path):
    mns0, mw0 = fap_units()
    mouth = np.repeat(NEUTRAL[None], 15, axis=0)
    lower_lip = [p(n) for n in (55, 56, 57, 58, 59, 65, 66, 67)]
    mouth[5:10][:, lower_lip, 1] += 0.25 * mns0  # jaw and lower lip down by 0.25 MNS
    mouth[7, p(62), 1] += 0.125 * mns0  # top inner lip down by 0.125 MNS
    mouth[8, p(54), 0] += 0.125 * mw0  # outer corners out by 0.125 MW ...
    mouth[8, p(48), 0] -= 0.125 * mw0
    mouth[8, [p(48), p(54)], 1] -= 0.5 * mns0  # ... and up by 0.5 MNS
    mouth[12][:, 1] -= 0.1 * mns0  # the whole mouth up: the jaw cannot close past neutral
    track = make_track([("sil", 0, 0.2), ("a", 0.2, 0.4), ("sil", 0.4, 0.6)], mouth=mouth)
    export_cues(track, tmp_path / "out.fap", sound_file="my speech.wav")
    header, frames = read_fap(tmp_path / "out.fap")
    assert header == ["2.1", "my_speech", "25", "15"]
    assert [i for i, _ in frames] == list(range(15))  # frame numbers from 0
    ours = {f.number for f in MOUTH_FAPS}
    assert ours == set(range(3, 14)) | set(range(51, 61))
    assert all(set(v) == ours for _, v in frames)
    for i in (0, 1, 2, 3, 4, 10, 11, 13, 14):  # neutral (silence) frames: all zero
        assert set(frames[i][1].values()) == {0}
    jaw = frames[5][1]
    assert jaw[3] == 256  # open_jaw: 1024 * 0.25
    for fap in (5, 10, 11, 52, 57, 58):  # raise_b_*: up is positive
        assert jaw[fap] == -256
    assert {v for k, v in jaw.items() if k not in (3, 5, 10, 11, 52, 57, 58)} == {0}
    assert frames[7][1][4] == 128 and frames[7][1][3] == 256  # lower_t_midlip: down positive
    corners = frames[8][1]
    assert corners[53] == corners[54] == 128  # stretch_l/r_cornerlip_o: outwards positive
    assert corners[59] == corners[60] == 512  # raise_l/r_cornerlip_o: up positive
    up = frames[12][1]
    assert up[3] == 0  # open_jaw is unidirectional
    assert up[4] == up[51] == up[55] == up[56] == -102  # top lip up: 1024 * -0.1, rounded
    assert up[5] == up[52] == up[12] == up[59] == 102


def test_fap_neutral_face_and_units():
    mouth = np.repeat(NEUTRAL[None], 10, axis=0)
    mouth[:, :, 1] += 0.01  # every frame, silence included, 0.01 lower
    mouth[6:, :, 1] += 0.05
    track = make_track([("sil", 0, 0.2), ("a", 0.2, 0.4)], mouth=mouth)
    neutral = neutral_mouth(track)  # the silence frames 0-4
    np.testing.assert_allclose(neutral, NEUTRAL + np.array([0.0, 0.01]), atol=1e-6)
    values, units = fap_values(track)
    mns0, mw0 = fap_units(neutral)
    assert units == FapUnits(pytest.approx(mns0 / 1024), pytest.approx(mw0 / 1024))
    assert np.all(values[:5] == 0)
    open_jaw = [f.number for f in MOUTH_FAPS].index(3)
    np.testing.assert_allclose(values[6:, open_jaw], 0.05 / units.MNS, rtol=1e-4)
    # Without silence the first frame is the neutral face; an explicit neutral wins.
    no_silence = make_track([("a", 0, 0.4)], mouth=mouth)
    np.testing.assert_allclose(neutral_mouth(no_silence), mouth[0], atol=1e-6)
    values, _ = fap_values(no_silence, neutral=NEUTRAL)
    assert values[0, open_jaw] == pytest.approx(0.01 / (fap_units()[0] / 1024), rel=1e-4)


def test_fap_frames_without_landmarks_flag_nothing(tmp_path):
    mouth = np.repeat(NEUTRAL[None], 6, axis=0)
    mouth[4] = np.nan
    track = make_track([("sil", 0, 0.24)], mouth=mouth)
    export_cues(track, tmp_path / "nan.fap")
    _, frames = read_fap(tmp_path / "nan.fap")
    assert frames[4] == (4, {})
    assert set(frames[3][1].values()) == {0}
    nothing = make_track([("sil", 0, 0.08)], mouth=np.full((2, 20, 2), np.nan))
    with pytest.raises(UnitselError, match="neutral face"):
        export_cues(nothing, tmp_path / "nothing.fap")


# --- tracks from real utterances ---------------------------------------------------------------


def synthetic_track(utterance: Utterance, fps: float = 25.0) -> MouthTrack:
    """Cues from ``utterance`` and a mouth that opens for vowels and closes for silence."""
    cues = cues_from_utterance(utterance)
    track = make_track([], language=utterance.language, fps=fps,
                       n_frames=math.ceil(cues[-1].end * fps))
    index = frame_cues(MouthTrack(utterance.language, fps, cues, track.mouth, track.lips))
    kinds = [get_language(utterance.language).info(c.label).kind.value for c in cues]
    opening = np.array([0.15 if kinds[i] in ("final", "vowel") else 0.03 if kinds[i] in (
        "initial", "consonant") else 0.0 for i in index])
    mouth = np.repeat(NEUTRAL[None], len(index), axis=0)
    mouth[:, [p(n) for n in (55, 56, 57, 58, 59, 65, 66, 67)], 1] += opening[:, None]
    return make_track([(c.label, c.start, c.end) for c in cues], utterance.language, fps, mouth)


@pytest.mark.parametrize(("text", "language"), [("你好，欢迎使用视觉语音合成。", "zh"),
                                                ("Bin blue at F two now.", "en")])
def test_every_format_from_a_real_utterance(tmp_path, text, language):
    utterance = text_to_utterance(text, language)
    track = synthetic_track(utterance)
    assert track.duration == pytest.approx(utterance.end)
    written = {name: export_cues(track, tmp_path / f"out{e.suffix}", sound_file="a.wav")
               for name, e in EXPORTERS.items() if name != "opentoonz-dat"}
    assert {exporter_for_path(path).name for path in written.values()} == set(written)
    cues = check_rhubarb_json(written["rhubarb-json"], track.media_duration, "a.wav")
    assert read_tsv(written["rhubarb-tsv"]) == read_xml(written["rhubarb-xml"]) == [
        (c["start"], c["end"], c["value"]) for c in cues]
    shapes = {c["value"] for c in cues}
    assert "X" in shapes and len(shapes) >= 4
    rows = list(csv.DictReader(written["seed-visemes"].open(encoding="utf-8")))
    assert [r["label"] for r in rows] == utterance.labels
    assert [int(r["viseme"]) for r in rows] == [u.viseme for u in utterance]
    header, frames = read_fap(written["fap"])
    assert int(header[3]) == track.n_frames
    open_jaw = [v[3] for _, v in frames]
    assert max(open_jaw) > 300 and min(open_jaw) == 0
    keys = read_dat(written["moho-dat"])
    assert keys[0] == (1, "X") and keys[-1][1] == "X"


def test_cues_from_utterance_fill_gaps_with_silence():
    utterance = Utterance.from_labels("zh", [("b", 0.3, 0.4), ("a", 0.5, 0.7)])
    assert cues_from_utterance(utterance) == [
        MouthCue(0.0, 0.3, "sil", 0), MouthCue(0.3, 0.4, "b", 1), MouthCue(0.4, 0.5, "sil", 0),
        MouthCue(0.5, 0.7, "a", 8)]


def test_frame_cues():
    track = make_track([("sil", 0, 0.08), ("b", 0.08, 0.2)], n_frames=7)
    assert frame_cues(track).tolist() == [0, 0, 1, 1, 1, -1, -1]


# --- the track contract ----------------------------------------------------------------------


@pytest.mark.parametrize(("change", "message"), [
    ({"cues": [MouthCue(0, 0.2, "a", 8), MouthCue(0.1, 0.3, "b", 1)]}, "cue 2 .* starts before"),
    ({"cues": [MouthCue(0.2, 0.1, "a", 8)]}, "cue 1 .* 0 <= start <= end"),
    ({"cues": [MouthCue(0, 0.1, "a", 20)]}, "viseme class 20"),
    ({"cues": [MouthCue(0, math.nan, "a", 8)]}, "not a number"),
    ({"language": "fr"}, "unknown language"),
    ({"fps": 0}, "frame rate"),
    ({"mouth": np.zeros((5, 68, 2))}, r"shape \(F, 20, 2\)"),
    ({"lips": np.zeros((4, 3))}, "5 frames of mouth landmarks but 4"),
])
def test_malformed_tracks_are_named(tmp_path, change, message):
    base = {"language": "zh", "fps": 25.0, "cues": [MouthCue(0, 0.2, "a", 8)],
            "mouth": np.zeros((5, 20, 2)), "lips": np.zeros((5, 3))}
    track = MouthTrack(**{**base, **change})
    with pytest.raises(UnitselError, match=message):
        export_cues(track, tmp_path / "bad.json")
    assert not (tmp_path / "bad.json").exists()


# --- the registry, atomic writes and the CLI helpers -----------------------------------------


def test_registry():
    assert exporter_names() == ["rhubarb-tsv", "rhubarb-json", "rhubarb-xml", "moho-dat",
                                "opentoonz-dat", "seed-visemes", "lip-csv", "fap"]
    for name, exporter in EXPORTERS.items():
        assert exporter.name == name and exporter.suffix.startswith(".")
        assert exporter.description
        assert get_exporter(name.upper()) is exporter
    assert exporter_for_path("a/b/Speech.JSON").name == "rhubarb-json"
    assert exporter_for_path("x.dat").name == "moho-dat"
    assert exporter_for_path("x.lips.csv").name == "lip-csv"
    assert exporter_for_path("x.visemes.csv").name == "seed-visemes"
    with pytest.raises(UnitselError, match=r"unknown cue format 'srt'.*rhubarb-json"):
        get_exporter("srt")
    with pytest.raises(UnitselError, match=r"x\.csv: cannot tell the cue format.*lip-csv"):
        exporter_for_path("x.csv")


def test_export_cues_errors(tmp_path):
    track = make_track([("sil", 0, 0.2)])
    with pytest.raises(UnitselError, match="known formats: rhubarb-tsv"):
        export_cues(track, tmp_path / "out.json", "rhubarb")
    with pytest.raises(UnitselError, match="cannot tell the cue format"):
        export_cues(track, tmp_path / "out.txt")
    with pytest.raises(UnitselError, match="does not exist"):
        export_cues(track, tmp_path / "missing" / "out.json")
    with pytest.raises(UnitselError, match="is a folder; give a file name"):
        export_cues(track, tmp_path, "rhubarb-json")
    export_cues(track, tmp_path / "out.txt", "rhubarb-tsv")
    assert (tmp_path / "out.txt").read_text() == "0.00\tX\n0.20\tX\n"


def test_writes_are_atomic(tmp_path, monkeypatch):
    track = make_track([("sil", 0, 0.2), ("a", 0.2, 0.4)])
    target = tmp_path / "cues.json"
    target.write_text("old")

    def fail(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(UnitselError, match="No space left on device"):
        export_cues(track, target)
    assert target.read_text() == "old"
    assert sorted(tmp_path.iterdir()) == [target]  # the temporary file is gone
    monkeypatch.undo()
    export_cues(track, target)
    check_rhubarb_json(target, 0.4)
    assert sorted(tmp_path.iterdir()) == [target]


def test_cli_helpers(tmp_path):
    parser = argparse.ArgumentParser()
    parser.add_argument("--audio")
    add_cue_arguments(parser)
    track = make_track([("sil", 0, 0.2), ("a", 0.2, 0.4), ("sil", 0.4, 0.6)])
    args = parser.parse_args(["--cues", str(tmp_path / "a.json"), "--cues",
                              str(tmp_path / "a.fap"), "--audio", "speech.wav"])
    assert write_requested_cues(args, track) == [tmp_path / "a.json", tmp_path / "a.fap"]
    check_rhubarb_json(tmp_path / "a.json", 0.6, "speech.wav")
    assert (tmp_path / "a.fap").read_text().startswith("2.1 speech 25 15\n")
    args = parser.parse_args(["--cues", str(tmp_path / "a.txt"), "--cues-format", "moho-dat"])
    write_requested_cues(args, track)
    assert (tmp_path / "a.txt").read_text().startswith("MohoSwitch1\n1 X\n")
    assert write_requested_cues(parser.parse_args([]), track) == []
    for argv, message in [(["--cues-format", "fap"], "needs a --cues FILE"),
                          (["--cues", "a.fap", "--cues", "b.fap", "--cues-format", "fap"],
                           "applies to one --cues file"),
                          (["--cues", str(tmp_path / "x.mp4")], "cannot tell the cue format"),
                          (["--cues", "x.fap", "--cues-format", "nope"], "unknown cue format")]:
        with pytest.raises(UnitselError, match=message):
            write_requested_cues(parser.parse_args(argv), track)
