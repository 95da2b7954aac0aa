"""High definition: corpus building and synthesis of a 720p speaker, each next to its floor
measured in the same run (DESIGN.md §9, issue #15 item 6).

The 720p speaker is GRID speaker 1 **upscaled**: each 360x288 clip scaled 2.5x (bicubic) to
900x720 and centred in a 1280x720 frame (edges repeated), encoded as H.264 — an upscaled clip
has no more detail than the original, so this measures the cost of the pixels, not the look of
a true 720p camera.

Figures:

- corpus building (one process): frames/s next to the floor of decoding the 720p clips plus the
  68-point predictor in sequence (``bench_floor.measure_floor`` on the same clips; the
  tracker detects on the frame scaled to a 200-pixel short side and runs the predictor at full
  resolution). Target ≥ 0.6.
- synthesis (warm, with audio, saved as 720p H.264): x real time next to the encode floor
  (the same frames encoded alone, as x real time). Targets ≥ 1x real time and ≥ 0.5 of the
  floor.

    python benchmarks/bench_hd.py                 # 12 clips in the corpus, 3 held-out sentences
    python benchmarks/bench_hd.py --clips 6 --sentences 2 --repeat 1
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

DATA = Path(__file__).resolve().parents[1].parent / "shared/data/grid_s1"
SIZE = (1280, 720)
UPSCALE = 2.5
TARGET_BUILD, TARGET_RTF, TARGET_ENCODE = 0.6, 1.0, 0.5


def upscale_clip(source: Path, out: Path, size: tuple[int, int] = SIZE) -> Path:
    """``source`` scaled by :data:`UPSCALE` and centred in a ``size`` frame (edges repeated),
    encoded as H.264 at ``out``."""
    import cv2

    from unitsel.media.encode import encode_video
    from unitsel.media.video import iter_frames, probe

    width, height = size

    def frames():
        for _, rgb in iter_frames(source):
            big = cv2.resize(rgb, None, fx=UPSCALE, fy=UPSCALE, interpolation=cv2.INTER_CUBIC)
            top = (height - big.shape[0]) // 2
            left = (width - big.shape[1]) // 2
            yield cv2.copyMakeBorder(big, top, height - big.shape[0] - top, left,
                                     width - big.shape[1] - left, cv2.BORDER_REPLICATE)

    encode_video(frames(), out, probe(source).fps)
    return out


def hd_folder(names: list[str], data: Path, folder: Path) -> Path:
    """A GRID-layout folder of upscaled clips (video/NAME.mp4) with GRID's alignments."""
    (folder / "video").mkdir(parents=True)
    (folder / "align").mkdir()
    for name in names:
        upscale_clip(data / "video" / f"{name}.mpg", folder / "video" / f"{name}.mp4")
        (folder / "align" / f"{name}.align").symlink_to(data / "align" / f"{name}.align")
    return folder


def build_rate(folder: Path, output: Path) -> tuple[float, int]:
    """Frames/s of a one-process build of ``folder``: dlib's models loaded and the tracker's
    compiled checks warmed up beforehand, untimed (as ``bench_floor.measure_rate`` does): a
    one-time cost of ~1 s a process (numba's cache, imports) that the 450 frames measured here
    would not amortise and a corpus of minutes does."""
    from corpus_tools.build import build_corpus, pair_folder
    from corpus_tools.measure import measure_recording
    from unitsel.face.tracker import load_face_models

    jobs, failures = pair_folder(folder)
    if failures:
        raise SystemExit(f"unpaired clips: {failures[:2]}")
    measure_recording(jobs[0].video, models=load_face_models())
    clock = time.perf_counter()
    result = build_corpus(jobs, "en", output, show_progress=False)
    return result.frames / (time.perf_counter() - clock), result.frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clips", type=int, default=12, help="clips in the corpus (12)")
    parser.add_argument("--sentences", type=int, default=3, help="held-out sentences (3)")
    parser.add_argument("--repeat", type=int, default=2, help="rounds; the best is kept")
    parser.add_argument("--data", type=Path, default=DATA, help="the grid_s1 folder")
    args = parser.parse_args(argv)
    if not (args.data / "video").is_dir():
        print(f"bench_hd: no GRID data at {args.data}", file=sys.stderr)
        return 2
    from bench_floor import measure_floor
    from bench_render import grid_names, real_time_factor, render_rates

    from unitsel.corpus import Corpus
    from unitsel.synthesizer import Synthesizer

    names = grid_names(args.data)
    step = max(1, len(names) // (args.clips + args.sentences))
    spread = names[::step]
    corpus_names = spread[:args.clips]
    held_out = spread[args.clips:args.clips + args.sentences]
    with tempfile.TemporaryDirectory(prefix="bench_hd_") as tmp:
        root = Path(tmp)
        clock = time.perf_counter()
        folder = hd_folder(corpus_names, args.data, root / "hd")
        print(f"bench_hd: {len(corpus_names)} GRID clips upscaled to {SIZE[0]}x{SIZE[1]} in "
              f"{time.perf_counter() - clock:.0f} s; {len(held_out)} held-out sentences")
        paths = sorted((folder / "video").glob("*.mp4"))
        floors, builds = [], []
        for k in range(max(1, args.repeat)):  # floor and build alternate: the same load
            floors.append(measure_floor(paths, repeat=1))
            rate, frames = build_rate(folder, root / f"CORPUS{k}")
            builds.append(rate)
        floor = max(f["floor"] for f in floors)
        build = max(builds)
        corpus_path = root / "CORPUS0"
        out = root / "out.mp4"
        with Corpus.open(corpus_path) as corpus:
            synthesizer = Synthesizer(corpus)
            try:
                synthesizer.synthesize(alignment=args.data / "align" / f"{held_out[0]}.align"
                                       ).save(out)  # warm-up
                rates = render_rates(synthesizer, held_out, args.data, out, args.repeat)
                rtf = real_time_factor(synthesizer, held_out, args.data, out, args.repeat)
                fps = synthesizer.fps
            finally:
                synthesizer.close()
    encode_rtf = rates["floor"] / fps
    decode = max(f["decode"] for f in floors)
    predictor = max(f["predictor"] for f in floors)
    print()
    print(f"{'figure':<58}{'value':>12}{'floor':>12}{'ratio':>7}  target")
    rows = [
        ("corpus build, one process (frames/s)", build, floor, f"≥ {TARGET_BUILD:g}"),
        ("render + encode, no audio (frames/s)", rates["full"], rates["floor"], ""),
        ("whole synthesis with audio, warm (x real time)", rtf, encode_rtf,
         f"≥ {TARGET_ENCODE:g} and ≥ {TARGET_RTF:g}x real time"),
    ]
    for name, value, base, target in rows:
        print(f"{name:<58}{value:>12.2f}{base:>12.2f}{value / base:>7.2f}  {target}")
    print(f"floors: build = decode {decode:.0f} + predictor {predictor:.0f} frames/s in "
          f"sequence ({frames} frames of {len(paths)} clips); synthesis = x264 encode of the "
          f"same {SIZE[0]}x{SIZE[1]} frames alone ({rates['floor']:.0f} frames/s = "
          f"{encode_rtf:.2f}x real time at {fps:g} fps); best of {max(1, args.repeat)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
