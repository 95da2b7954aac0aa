"""Our Rhubarb-style exports against Rhubarb Lip Sync's own outputs and exporter rules: the
README's example files byte for byte, ``--extendedShapes``, ``--datFrameRate`` and
``--datUsePrestonBlair`` (fixtures: ``fixtures/rhubarb/README.md``)."""

import json
import math
import random
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from unitsel.errors import UnitselError
from unitsel.export import CueOptions, MouthCue, MouthTrack, export_cues, get_exporter
from unitsel.export.rhubarb_shapes import rhubarb_cues
from unitsel.face.canonical import MEAN_SHAPE
from unitsel.text.inventory import get_language

FIXTURES = Path(__file__).parent / "fixtures" / "rhubarb"
RHUBARB_SOUND = r"C:\Users\Daniel\Desktop\av\hi\hi.wav"
OUR_SOUND = "/home/daniel/av/hi/hi.wav"
RHUBARB_FORMATS = ("rhubarb-tsv", "rhubarb-json", "rhubarb-xml", "moho-dat")


def track_of(items, fps: float, n_frames: int, language: str = "zh") -> MouthTrack:
    inventory = get_language(language)
    cues = [MouthCue(float(a), float(b), label, inventory.info(label).viseme)
            for label, a, b in items]
    mouth = np.repeat(MEAN_SHAPE[None, 48:68], n_frames, axis=0).astype(np.float32)
    return MouthTrack(language, fps, cues, mouth, np.zeros((n_frames, 3), np.float32))


def hi_track() -> MouthTrack:
    """Cues whose shapes are those of Rhubarb's "Hi" example: X D C B X over 0.47 s
    (Mandarin a = D, e = C, i = B, silence = X); 47 frames at 100 fps last 0.47 s."""
    return track_of([("sil", 0, 0.05), ("a", 0.05, 0.27), ("e", 0.27, 0.31), ("i", 0.31, 0.43),
                     ("sil", 0.43, 0.47)], fps=100.0, n_frames=47)


def fixture(name: str) -> str:
    text = (FIXTURES / name).read_text(encoding="utf-8")
    # Rhubarb wrote a Windows path; ours is a POSIX one (JSON escapes the backslashes).
    text = text.replace(RHUBARB_SOUND.replace("\\", "\\\\"), OUR_SOUND)
    return text.replace(RHUBARB_SOUND, OUR_SOUND)


@pytest.mark.parametrize(("fmt", "name"), [("rhubarb-tsv", "hi.tsv"), ("rhubarb-json", "hi.json"),
                                           ("rhubarb-xml", "hi.xml")])
def test_readme_examples_byte_for_byte(tmp_path, fmt, name):
    out = tmp_path / name
    export_cues(hi_track(), out, fmt, sound_file=OUR_SOUND)
    assert out.read_bytes() == fixture(name).encode("utf-8")


@pytest.mark.parametrize(("options", "name"), [
    (CueOptions(dat_frame_rate=24), "hi-24fps.dat"),
    (CueOptions(dat_frame_rate=24, dat_preston_blair=True), "hi-24fps-preston-blair.dat"),
])
def test_dat_as_rhubarbs_dat_exporter(tmp_path, options, name):
    out = tmp_path / "hi.dat"
    export_cues(hi_track(), out, options=options)
    assert out.read_text(encoding="utf-8") == (FIXTURES / name).read_text(encoding="utf-8")
    out2 = tmp_path / "toonz.dat"
    if options.dat_preston_blair:  # opentoonz-dat is moho-dat with Preston Blair names
        export_cues(hi_track(), out2, "opentoonz-dat", options=CueOptions(dat_frame_rate=24))
        assert out2.read_text() == out.read_text()


def rhubarb_dat(cues, end: float, rate: float, idle: str, slack: float = 1e-6) -> str:
    """``DatExporter::exportAnimation`` of rhubarb/src/exporters/DatExporter.cpp, line by line,
    except for ``slack``: Rhubarb's ``toFrameNumber`` truncates ``rate * seconds``, so that
    25 * 1.16 = 28.999999999999996 puts the key of a cue at 1.16 s one frame early; we add
    ``slack`` first (``slack=0`` is Rhubarb exactly)."""
    lines = ["MohoSwitch1"]
    last = 0
    for start, _, shape in cues:
        frame = 1 + int(rate * start + slack)
        if frame == last:
            continue
        lines.append(f"{frame} {shape}")
        last = frame
    frame = 1 + int(rate * end + slack)
    if frame == last:
        frame += 1
    lines.append(f"{frame} {idle}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("extended", ["GHX", ""])
def test_dat_equals_rhubarbs_on_frame_aligned_cues(seed, extended):
    # Cues on 25 fps frame boundaries (multiples of 0.04 s, which Rhubarb's 0.01 s timeline
    # holds exactly): both rules give one key per change, and the files are the same.
    rng = random.Random(seed)
    labels = ["sil", "b", "a", "f", "l", "e", "i", "u", "o", "zh", "ong"]  # one shape each
    items, frame = [], 0
    for _ in range(rng.randint(1, 12)):
        length = rng.randint(1, 8)
        items.append((rng.choice(labels), frame * 0.04, (frame + length) * 0.04))
        frame += length
    track = track_of(items, fps=25.0, n_frames=frame)
    options = CueOptions(extended_shapes=extended)
    cues = [(c.start, c.end, c.shape) for c in rhubarb_cues(track, options)]
    idle = "X" if "X" in extended else "A"
    text = get_exporter("moho-dat").to_text(track, options=options)
    assert text == rhubarb_dat(cues, track.media_duration, 25.0, idle)


def test_dat_keys_do_not_fall_a_frame_early_as_rhubarbs_can():
    track = track_of([("sil", 0, 1.16), ("a", 1.16, 1.4)], fps=25.0, n_frames=35)
    cues = [(c.start, c.end, c.shape) for c in rhubarb_cues(track)]
    ours = get_exporter("moho-dat").to_text(track)
    assert ours == "MohoSwitch1\n1 X\n30 D\n36 X\n"  # frame 30 shows 1.16-1.20 s
    assert rhubarb_dat(cues, 1.4, 25.0, "X", slack=0) == "MohoSwitch1\n1 X\n29 D\n36 X\n"
    assert ours == rhubarb_dat(cues, 1.4, 25.0, "X")


# --- --extendedShapes --------------------------------------------------------------------------


def spoken_track() -> MouthTrack:
    """f, l and pauses: every extended shape G, H and X appears with the defaults."""
    return track_of([("sil", 0, 0.2), ("f", 0.2, 0.3), ("a", 0.3, 0.5), ("l", 0.5, 0.6),
                     ("a", 0.6, 0.8), ("sil", 0.8, 1.0), ("b", 1.0, 1.1), ("u", 1.1, 1.3),
                     ("sil", 1.3, 1.5)], fps=25.0, n_frames=38)


def shapes_in(path: Path, fmt: str) -> list[str]:
    text = path.read_text(encoding="utf-8")
    if fmt == "rhubarb-tsv":
        return [line.split("\t")[1] for line in text.splitlines()]
    if fmt == "rhubarb-json":
        return [c["value"] for c in json.loads(text)["mouthCues"]]
    if fmt == "rhubarb-xml":
        return [c.text for c in ET.fromstring(text).find("mouthCues")]
    return [line.split(" ")[1] for line in text.splitlines()[1:]]


@pytest.mark.parametrize("fmt", RHUBARB_FORMATS)
@pytest.mark.parametrize(("extended", "allowed"), [
    ("GHX", set("ABCDEFGHX")), ("", set("ABCDEF")), ("GX", set("ABCDEFGX")),
    ("h", set("ABCDEFH")), ("XGHABC", set("ABCDEFGHX"))])
def test_extended_shapes_in_every_rhubarb_format(tmp_path, fmt, extended, allowed):
    out = tmp_path / f"cues.{fmt}"
    export_cues(spoken_track(), out, fmt, options=CueOptions(extended_shapes=extended))
    shapes = shapes_in(out, fmt)
    assert set(shapes) <= allowed
    # every extended shape asked for is used (the track has f, l and pauses)
    assert set(shapes) >= (set("GHX") & allowed)
    # the closing idle line: X, or A without X (Rhubarb's TSV and .dat)
    assert shapes[-1] == ("X" if "X" in allowed else "A")


def test_basic_shapes_only_as_rhubarbs_get_basic_shape(tmp_path):
    # Rhubarb's getBasicShape: G -> A, H -> C, X -> A, then equal neighbours join.
    full = rhubarb_cues(spoken_track())
    basic = rhubarb_cues(spoken_track(), CueOptions(extended_shapes=""))
    assert [c.shape for c in full] == ["X", "G", "D", "H", "D", "X", "A", "F", "X"]
    assert [c.shape for c in basic] == ["A", "D", "C", "D", "A", "F", "A"]
    assert basic[-1].end == full[-1].end == 1.52  # the video's 38 frames


def test_bad_options_are_named():
    with pytest.raises(UnitselError, match=r"--extended-shapes 'GQ': 'Q' is not a Rhubarb"):
        CueOptions(extended_shapes="GQ")
    for rate in (0, -24, math.nan, math.inf, 5000):
        with pytest.raises(UnitselError, match="--dat-frame-rate must be"):
            CueOptions(dat_frame_rate=rate)
    assert CueOptions(extended_shapes=" xg ").extended_shapes == "GX"


# --- the JSON/XML structure, field by field ----------------------------------------------------


def test_json_and_xml_structure_field_by_field(tmp_path):
    track = spoken_track()
    export_cues(track, tmp_path / "a.json", sound_file="speech.wav")
    export_cues(track, tmp_path / "a.xml", sound_file="speech.wav")
    data = json.loads((tmp_path / "a.json").read_text(encoding="utf-8"))
    assert list(data) == ["metadata", "mouthCues"]
    assert list(data["metadata"]) == ["soundFile", "duration"]
    assert data["metadata"]["soundFile"] == str(Path("speech.wav").resolve())
    assert data["metadata"]["duration"] == 1.52 == track.media_duration
    for cue in data["mouthCues"]:
        assert list(cue) == ["start", "end", "value"]
    text = (tmp_path / "a.json").read_text(encoding="utf-8")
    assert re.search(r'^    \{ "start": \d+\.\d\d, "end": \d+\.\d\d, "value": "[A-HX]" \}',
                     text, re.MULTILINE)
    root = ET.parse(tmp_path / "a.xml").getroot()
    assert root.tag == "rhubarbResult" and [e.tag for e in root] == ["metadata", "mouthCues"]
    meta = root.find("metadata")
    assert [e.tag for e in meta] == ["soundFile", "duration"]
    assert meta.find("soundFile").text == data["metadata"]["soundFile"]
    assert meta.find("duration").text == "1.52"
    xml_cues = [(float(c.get("start")), float(c.get("end")), c.text)
                for c in root.find("mouthCues")]
    assert all(sorted(c.attrib) == ["end", "start"] for c in root.find("mouthCues"))
    assert xml_cues == [(c["start"], c["end"], c["value"]) for c in data["mouthCues"]]
