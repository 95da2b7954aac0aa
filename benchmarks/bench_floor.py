"""Speed of measuring recordings against its floor, decode + shape predictor (DESIGN.md §9).

Run from the repository root::

    python benchmarks/bench_floor.py --clips 20

On GRID clips (``../shared/data/grid_s1/video``) it measures, in one run and on one process:
decoding to RGB frames (``unitsel.media.video.iter_frames``), the dlib 68-point shape predictor
alone (on the box of one detection per clip, frames already decoded to gray), the HOG detector
alone (no upsampling), and the whole ``corpus_tools.measure.measure_recording``. The floor is
decode and predictor in sequence, ``1 / (1/decode + 1/predictor)``; each figure is printed next
to it with the ratio. Every timing is the best of ``--repeat`` rounds (the machines are shared).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import cv2
import numpy as np

from corpus_tools.measure import measure_recording
from unitsel.face.tracker import load_face_models
from unitsel.media.video import iter_frames

DATA = Path(__file__).resolve().parents[1].parent / "shared/data/grid_s1"
DETECTION_STRIDE = 5
"""The HOG detector is timed on every 5th frame (it is slow, and frames look alike)."""


def grid_clips(n: int | None = None, data: Path = DATA) -> list[Path]:
    """The first ``n`` GRID clips (all when ``n`` is None), in name order."""
    paths = sorted((data / "video").glob("*.mpg"))
    return paths if n is None else paths[:n]


def _best_rate(run: Callable[[], int], repeat: int) -> float:
    """Frames per second of ``run`` (which returns its frame count): best of ``repeat``."""
    best = 0.0
    for _ in range(max(1, repeat)):
        start = time.perf_counter()
        frames = run()
        best = max(best, frames / (time.perf_counter() - start))
    return best


def decode_rate(paths: Sequence[Path], repeat: int = 2) -> float:
    """Frames/s of decoding to RGB arrays."""
    def run() -> int:
        return sum(1 for path in paths for _ in iter_frames(path))
    return _best_rate(run, repeat)


def _gray_clips(paths: Sequence[Path]) -> list[list[np.ndarray]]:
    return [[cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) for _, rgb in iter_frames(path)]
            for path in paths]


def predictor_rate(clips: Sequence[Sequence[np.ndarray]], repeat: int = 2) -> float:
    """Frames/s of the 68-point shape predictor alone, on one detection's box per clip."""
    models = load_face_models()
    boxes = []
    for frames in clips:
        for gray in frames:  # the first frame with a face
            found = models.detector(gray, 1)
            if len(found):
                boxes.append(found[0])
                break
        else:
            boxes.append(None)

    def run() -> int:
        n = 0
        for frames, box in zip(clips, boxes, strict=True):
            if box is None:
                continue
            for gray in frames:
                models.predictor(gray, box)
            n += len(frames)
        return n
    return _best_rate(run, repeat)


def detector_rate(clips: Sequence[Sequence[np.ndarray]], repeat: int = 1) -> float:
    """Frames/s of the HOG frontal detector without upsampling (every 5th frame)."""
    models = load_face_models()
    frames = [gray for clip in clips for gray in clip[::DETECTION_STRIDE]]

    def run() -> int:
        for gray in frames:
            models.detector(gray, 0)
        return len(frames)
    return _best_rate(run, repeat)


def measure_floor(paths: Sequence[Path], repeat: int = 2) -> dict[str, float]:
    """Decode, predictor and detector rates and the floor, frames/s.

    Returns
    -------
    dict
        ``decode``, ``predictor``, ``detector`` and ``floor`` (decode and predictor in
        sequence: ``1 / (1/decode + 1/predictor)``).
    """
    load_face_models()
    decode = decode_rate(paths, repeat)
    clips = _gray_clips(paths)
    predictor = predictor_rate(clips, repeat)
    detector = detector_rate(clips)
    floor = 1.0 / (1.0 / decode + 1.0 / predictor)
    return {"decode": decode, "predictor": predictor, "detector": detector, "floor": floor}


def measure_rate(paths: Sequence[Path], repeat: int = 2) -> float:
    """Frames/s of ``measure_recording`` over ``paths`` (models loaded and the tracker's
    compiled checks warmed up beforehand, untimed)."""
    models = load_face_models()
    measure_recording(paths[0], models=models)

    def run() -> int:
        return sum(measure_recording(path, models=models).n_frames for path in paths)
    return _best_rate(run, repeat)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clips", type=int, default=20, help="GRID clips to use (default 20)")
    parser.add_argument("--repeat", type=int, default=2,
                        help="rounds (each times every step once; the best is kept)")
    parser.add_argument("--data", type=Path, default=DATA, help="the grid_s1 folder")
    args = parser.parse_args(argv)
    paths = grid_clips(args.clips, args.data)
    if not paths:
        print(f"no GRID clips in {args.data / 'video'}; see ../shared/data/README.md",
              file=sys.stderr)
        return 2
    # Floor and measurement alternate, round by round, so that both see the same machine load.
    rounds = []
    for _ in range(max(1, args.repeat)):
        floor = measure_floor(paths, repeat=1)
        floor["measure"] = measure_rate(paths, repeat=1)
        rounds.append(floor)
    best = {key: max(r[key] for r in rounds) for key in rounds[0]}
    n_frames = sum(1 for path in paths for _ in iter_frames(path))
    print(f"{len(paths)} GRID clips, {n_frames} frames, one process; best of {len(rounds)} "
          "rounds")
    print(f"{'step':<34}{'frames/s':>10}{'floor':>10}{'ratio':>8}")
    rows = [("decode to RGB", "decode"), ("shape predictor (68 points)", "predictor"),
            ("HOG detection, no upsampling", "detector"),
            ("measure_recording (everything)", "measure")]
    for name, key in rows:
        print(f"{name:<34}{best[key]:>10.0f}{best['floor']:>10.0f}"
              f"{best[key] / best['floor']:>8.2f}")
    print("floor = decode + predictor in sequence = 1 / (1/decode + 1/predictor)")
    print("measure_recording / floor per round: "
          + " ".join(f"{r['measure'] / r['floor']:.2f}" for r in rounds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
