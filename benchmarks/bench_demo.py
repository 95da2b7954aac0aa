"""What the first ``unitsel say`` spends rendering the demo speaker (issue #15, first run), next
to its floor measured in the same run.

Run from the repository root::

    python benchmarks/bench_demo.py                # 8 sentences of the shipped Mandarin script
    python benchmarks/bench_demo.py --sentences 4 --lang en

Figures (CPU seconds of this one process, OpenCV on one thread as in the build's workers; the
project's machines are shared, so CPU, not wall, is what compares across runs):

- rendering a recording of the demo speaker (:func:`corpus_tools.demo_corpus.render_recording`:
  espeak-ng, the DVM track, every frame warped and painted, x264 + AAC, the TextGrid and the
  ground-truth CSV), per frame;
- its floor: the x264 encode of the same frames alone (:func:`unitsel.media.encode.
  encode_recording` with the recordings' options, no audio), per frame;
- the demo corpus build on two cores at this run's CPU speed, estimated: the default script's
  sentences times (their rendering + ``--index-seconds`` of indexing each, ~0.7 CPU s by the
  README's profile) over two cores. On a loaded machine a CPU second does less work (the CPU
  per frame moves by a fifth from run to run here), so compare the ratio to the floor.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path


def render_speed(language: str, sentences: int, folder: Path) -> dict[str, float]:
    """CPU seconds per frame of rendering ``sentences`` of the shipped script, and of encoding
    the same frames alone."""
    import cv2

    from corpus_tools.demo_corpus import (
        CRF,
        FPS,
        default_sentences,
        render_recording,
        shipped_script,
    )
    from unitsel.media.encode import encode_recording
    from unitsel.media.video import iter_frames
    from unitsel.parametric.demo_speaker import DemoSpeaker
    from unitsel.parametric.dvm import DynamicVisemeModel

    cv2.setNumThreads(1)
    texts = (shipped_script(language, default_sentences(language), 0) or [])[:sentences]
    if not texts:
        raise SystemExit(f"no shipped {language} demo script")
    speaker, model = DemoSpeaker(seed=0), DynamicVisemeModel(language)
    render_recording(texts[0], folder / "warm-up", language, 0, True, speaker, model)
    clock, frames = time.process_time(), 0
    recordings = []
    for k, text in enumerate(texts):
        recording = render_recording(text, folder / f"demo_{k:03d}", language, k, True,
                                     speaker, model)
        recordings.append(recording)
        frames += recording.n_frames
    render = (time.process_time() - clock) / frames
    encode = 0.0
    for recording in recordings:
        images = [image for _, image in iter_frames(recording.video)]
        clock = time.process_time()
        encode_recording(iter(images), folder / "floor.mp4", speaker.frame_size, FPS,
                         {"crf": str(CRF), "preset": "veryfast"})
        encode += time.process_time() - clock
    return {"render": render, "encode": encode / frames, "frames": frames,
            "sentences": len(texts)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lang", choices=("zh", "en"), default="zh")
    parser.add_argument("--sentences", type=int, default=8)
    parser.add_argument("--index-seconds", type=float, default=0.7,
                        help="indexing CPU seconds a sentence (default 0.7, see the README)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    with tempfile.TemporaryDirectory(prefix="unitsel_demo_") as tmp:
        figures = render_speed(args.lang, args.sentences, Path(tmp))
    per_sentence = figures["frames"] / figures["sentences"]
    from corpus_tools.demo_corpus import default_sentences

    sentences = default_sentences(args.lang)
    build = sentences * (figures["render"] * per_sentence + args.index_seconds) / 2
    print(f"demo speaker, render a recording: {figures['render'] * 1000:.2f} CPU ms a frame; "
          f"floor {figures['encode'] * 1000:.2f} ms (x264 of the same frames alone); ratio "
          f"{figures['render'] / figures['encode']:.2f} ({figures['sentences']} sentences, "
          f"{figures['frames']} frames, {figures['render'] * per_sentence:.2f} CPU s a "
          f"sentence, load {os.getloadavg()[0]:.1f})")
    print(f"demo corpus build on two cores at this CPU speed, estimated: {build:.0f} s "
          f"({sentences} sentences x (render + {args.index_seconds:g} s indexing) / 2);"
          " target ≤ 60 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
