"""What a user waits for: whole-process times of the commands (issue #15), each next to its
floor measured in the same run.

Run from the repository root::

    python benchmarks/bench_cli.py                 # 5 runs of each, 20-clip GRID corpus
    python benchmarks/bench_cli.py --repeat 3 --no-say

Figures (the median of ``--repeat`` fresh processes, wall clock; CPU time beside it, since the
project's machines are shared). The commands run as on a user's machine, where Python keeps the
compiled bytecode of the modules it imports: ``PYTHONDONTWRITEBYTECODE``, which this project's
sandbox sets, is removed from their environment (with it, every process recompiles the
project's ~80 modules that it imports: ~0.15 s of CPU), and the first, untimed, run writes the
caches:

- ``unitsel units "bin blue at f two now" --lang en``, next to the interpreter starting and
  importing unitsel (target ≤ 0.6 s);
- ``unitsel synth --alignment X.align --audio X.mpg -c CORPUS -o out.mp4`` of a 3 s GRID
  sentence, next to the **plain transcode** of the same clip in a fresh process: PyAV
  decoding it and libx264 + AAC encoding it again through :mod:`unitsel.media` (the same
  encoder and settings the synthesis uses; target ≤ 3x);
- ``unitsel say`` warm (the demo corpus already cached) of a ~4 s Mandarin and a ~4 s English
  sentence, next to the plain transcode of the video it wrote (target ≤ 1.5 s). Skipped when
  the demo corpus of that language is not cached (building it takes minutes).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

DATA = Path(__file__).resolve().parents[1].parent / "shared/data/grid_s1"
UNITS_TEXT = "bin blue at f two now"
SAY_TEXTS = {"zh": "你好，欢迎使用视觉语音合成。",
             "en": "please say the quick brown fox jumps over the lazy dog"}
TARGETS = {"units": 0.6, "synth": 3.0, "say": 1.5}
GRID_SENTENCE = "bbal8p"

_TRANSCODE = """
import sys
from unitsel.media.audio import AudioTrack
from unitsel.media.encode import encode_video
from unitsel.media.video import iter_frames, probe
source, out = sys.argv[1:3]
encode_video((frame for _, frame in iter_frames(source)), out, probe(source).fps,
             AudioTrack.from_file(source))
"""


def user_environment() -> dict[str, str]:
    """This environment as a user's Python has it: bytecode caches written (module docstring)."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def whole_process(argv: Sequence[str], repeat: int) -> dict[str, float]:
    """Median wall and CPU seconds (user + system) of ``argv`` run ``repeat`` times."""
    walls, cpus = [], []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        clock = time.perf_counter()
        done = subprocess.run(list(argv), capture_output=True, text=True,
                              env=user_environment())
        walls.append(time.perf_counter() - clock)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(argv)} failed:\n{done.stderr}")
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return {"wall": statistics.median(walls), "cpu": statistics.median(cpus),
            "walls": walls, "cpus": cpus}


def unitsel_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "unitsel", *args]


def transcode(source: Path, out: Path, repeat: int) -> dict[str, float]:
    """The plain transcode of ``source`` in a fresh process (module docstring)."""
    return whole_process([sys.executable, "-c", _TRANSCODE, str(source), str(out)], repeat)


def cli_speed(corpus: Path, data: Path, repeat: int, folder: Path, say: bool = True,
              log: Callable[[str], None] = print, sentence: str = GRID_SENTENCE
              ) -> tuple[list[dict], dict]:
    """The rows of the speed table (:func:`benchmarks.speed.row`) and the raw figures;
    ``sentence``: the GRID recording synthesised (held out of ``corpus``)."""
    from benchmarks.speed import row

    raw: dict = {"repeat": repeat}
    log("cli: unitsel units")
    whole_process(unitsel_command("units", UNITS_TEXT, "--lang", "en"), 1)  # bytecode caches
    raw["start"] = whole_process([sys.executable, "-c", "import unitsel"], repeat)
    raw["units"] = whole_process(unitsel_command("units", UNITS_TEXT, "--lang", "en"), repeat)
    rows = [_row(row, "unitsel units (English)", raw["units"], raw["start"],
                 "python -c 'import unitsel'", f"≤ {TARGETS['units']:g} s")]

    log("cli: unitsel synth of a GRID sentence and its transcode")
    clip = data / "video" / f"{sentence}.mpg"
    out = folder / "synth.mp4"
    synth = unitsel_command(
        "synth", "--alignment", str(data / "align" / f"{sentence}.align"), "--audio",
        str(clip), "-c", str(corpus), "-o", str(out), "--quiet")
    whole_process(synth, 1)  # the bytecode caches of the synthesis modules
    raw["synth"] = whole_process(synth, repeat)
    raw["synth_transcode"] = transcode(clip, folder / "transcode.mp4", repeat)
    rows.append(_row(row, "unitsel synth, 3 s GRID sentence", raw["synth"],
                     raw["synth_transcode"], "plain transcode of the clip",
                     f"≤ {TARGETS['synth']:g}x"))

    if say:
        from unitsel.files import user_cache_dir

        for lang, text in SAY_TEXTS.items():
            if not (user_cache_dir() / f"demo-{lang}").is_dir():
                log(f"cli: no cached {lang} demo corpus; unitsel say --lang {lang} not timed")
                continue
            log(f"cli: unitsel say --lang {lang}, warm")
            said = folder / f"say-{lang}.mp4"
            command = unitsel_command("say", text, "--lang", lang, "-o", str(said), "--quiet")
            whole_process(command, 1)  # warm: the demo corpus and the caches are ready
            raw[f"say_{lang}"] = whole_process(command, repeat)
            raw[f"say_{lang}_transcode"] = transcode(said, folder / f"t-{lang}.mp4", repeat)
            from unitsel.media.video import probe

            raw[f"say_{lang}_seconds"] = probe(said).duration
            rows.append(_row(row, f"unitsel say --lang {lang}, warm "
                             f"({raw[f'say_{lang}_seconds']:.1f} s sentence)", raw[f"say_{lang}"],
                             raw[f"say_{lang}_transcode"], "plain transcode of its video",
                             f"≤ {TARGETS['say']:g} s"))
    return rows, raw


def _row(row, figure: str, measured: dict, floor: dict, floor_label: str, target: str
         ) -> dict:
    return row("cli", f"{figure}, whole process (CPU {measured['cpu']:.2f} s; floor CPU "
               f"{floor['cpu']:.2f} s)", measured["wall"], "s", floor["wall"], floor_label,
               target, higher_is_better=False)


#: Per mode of ``python -m benchmarks``: runs of each command, whether ``say`` is timed, batch
#: jobs (held-out sentences), and whether ``batch --dask`` is timed.
MODES = {"tiny": {"repeat": 1, "say": False, "jobs": 2, "dask": False},
         "quick": {"repeat": 3, "say": True, "jobs": 6, "dask": False},
         "full": {"repeat": 5, "say": True, "jobs": 12, "dask": True}}


def startup_speed(mode: str, corpus: Path, held_out: Sequence[str], data: Path,
                  log: Callable[[str], None]) -> tuple[list[dict], dict]:
    """The whole-process figures of this module and of :mod:`benchmarks.bench_batch` for a
    mode of ``python -m benchmarks`` (the speed suite's corpus and held-out sentences)."""
    from benchmarks.bench_batch import batch_speed

    size = MODES[mode]
    with tempfile.TemporaryDirectory(prefix="unitsel_startup_") as tmp:
        rows, raw = cli_speed(corpus, data, size["repeat"], Path(tmp), size["say"], log,
                              sentence=held_out[0])
        batch_rows, batch_raw = batch_speed(corpus, list(held_out)[:size["jobs"]], data,
                                            Path(tmp), 2, size["dask"], log)
    return rows + batch_rows, {"cli": raw, "batch": batch_raw}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=20, help="GRID recordings in the corpus")
    parser.add_argument("--repeat", type=int, default=5, help="runs of each command (median)")
    parser.add_argument("--no-say", action="store_true", help="leave out unitsel say")
    parser.add_argument("--data", type=Path, default=DATA)
    args = parser.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from benchmarks.bench_render import build_grid_corpus, grid_names

    names = [n for n in grid_names(args.data) if n != GRID_SENTENCE][:args.clips]
    with tempfile.TemporaryDirectory(prefix="unitsel_cli_") as tmp:
        corpus = build_grid_corpus(names, args.data, Path(tmp))
        rows, _ = cli_speed(corpus, args.data, args.repeat, Path(tmp), not args.no_say,
                            log=lambda m: print(m, file=sys.stderr))
    for r in rows:
        print(f"{r['figure']}: {r['value']:.2f} s; floor {r['floor']:.2f} s "
              f"({r['floor_label']}); ratio {r['ratio']:.2f}; target {r['target']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
