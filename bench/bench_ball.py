"""Frames per second of each ball tracker on the CPU, at 1280x720 by default.

Times, per frame, over consecutive matchplay frames of a synthetic match (``--match DIR`` from
``courtnav synth match``, or a short sequence rendered here and H.264 round-tripped like a
broadcast) or of a real video (``--video``):

- **classic**: ``BallTracker.update`` (the default tracker's per-frame work: the detector and
  the re-detection near online tracks) plus its share of the whole-video trajectory stage
  (``link_tracks`` time / frames); **classic, no re-detection** the same with
  ``RedetectConfig(enabled=False)``, timed in the same runs (the ratio is printed);
- **single**: ``detect_single``, the appearance-only detector for single images;
- **tracknet-small**: ``NetworkDetector`` with our default reduced-width TrackNet (random
  weights: the cost does not depend on them);
- **tracknet-public**: the same with the public TrackNet's full widths (``--public``; slow).

Each figure is the median over ``--runs`` runs of the mean ms per frame. cv2 and torch are
set to ``--threads`` threads (1 by default: the pipeline's other stages need the other core).
Run with::

    python bench/bench_ball.py [--match DIR] [--frames 100] [--runs 5] [--public] [--cpu]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2
import numpy as np
import torch

from _common import cpu_name, h264_round_trip
from courtnav.extract.ball import (
    BallConfig,
    BallTracker,
    RedetectConfig,
    detect_single,
)
from courtnav.extract.media import iter_frames
from courtnav.extract.tracknet import NetworkDetector, TrackNetConfig, TrackNetModel

_CLOCK = time.perf_counter


def match_frames(match: Path, n: int) -> list[np.ndarray]:
    """``n`` consecutive matchplay frames from the middle of a synthetic match."""
    import pandas as pd

    truth = pd.read_parquet(match / "truth.parquet")
    main = np.nonzero((truth["scene"] == "matchplay").to_numpy())[0]
    # The longest run of matchplay frames, from its middle.
    runs = np.split(main, np.nonzero(np.diff(main) > 1)[0] + 1)
    run = max(runs, key=len)
    start = int(run[max(0, len(run) // 2 - n // 2)])
    out = []
    for index, _, bgr in iter_frames(match / "match.mp4"):
        if index >= start:
            out.append(bgr)
        if len(out) >= n:
            break
    return out


def rendered_frames(n: int, style: str = "olympic_blue", seed: int = 3) -> list[np.ndarray]:
    """``n`` consecutive matchplay frames rendered here (1280x720), H.264 round-tripped."""
    from courtnav.synth.director import plan_broadcast
    from courtnav.synth.rally import generate_match
    from courtnav.synth.render import MatchplayRenderer
    from courtnav.synth.writer import state_at

    script = generate_match(40.0, 25.0, seed)
    plan = plan_broadcast(script, 1280, 720, seed + 7919)
    main = np.nonzero(plan.scene == "matchplay")[0]
    start = int(main[len(main) // 3])
    renderer = MatchplayRenderer(style, 1280, 720, seed)
    frames = [
        renderer.render(plan.main_cameras[f], state_at(script, f / plan.fps)).image
        for f in range(start, start + n)
        if plan.scene[f] == "matchplay"
    ]
    return h264_round_trip(frames)


def _per_frame_ms(fn, frames: list[np.ndarray]) -> float:
    t0 = _CLOCK()
    for f in frames:
        fn(f)
    return (_CLOCK() - t0) * 1e3 / len(frames)


def bench_classic(frames: list[np.ndarray], redetect: bool = True) -> tuple[float, float]:
    """(per-frame stage ms/frame, trajectory stage ms/frame)."""
    tracker = BallTracker(BallConfig(redetect=RedetectConfig(enabled=redetect)))
    t0 = _CLOCK()
    for k, f in enumerate(frames):
        tracker.update(k, k / 25.0, f, {})
    detect_ms = (_CLOCK() - t0) * 1e3 / len(frames)
    t0 = _CLOCK()
    tracker.track_arrays()
    return detect_ms, (_CLOCK() - t0) * 1e3 / len(frames)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--match", type=Path, default=None, help="synthetic match directory")
    parser.add_argument("--video", type=Path, default=None, help="time on this video instead")
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--net-frames", type=int, default=6, help="frames for the networks")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--public", action="store_true", help="also time the full TrackNet")
    parser.add_argument("--cpu", action="store_true", help="process CPU time, not wall time")
    args = parser.parse_args()
    cv2.setNumThreads(args.threads)
    torch.set_num_threads(args.threads)
    global _CLOCK
    if args.cpu:
        _CLOCK = time.process_time
    if args.video:
        frames = []
        for _, _, bgr in iter_frames(args.video):
            frames.append(bgr)
            if len(frames) >= args.frames:
                break
        source = str(args.video)
    elif args.match:
        frames, source = match_frames(args.match, args.frames), str(args.match)
    else:
        frames, source = rendered_frames(args.frames), "rendered olympic_blue"
    h, w = frames[0].shape[:2]
    rows: dict[str, list[float]] = {
        "classic": [],
        "classic per frame": [],
        "classic trajectory": [],
        "classic, no re-detection": [],
        "single": [],
    }
    nets = {"tracknet-small": TrackNetModel(TrackNetConfig())}
    if args.public:
        nets["tracknet-public"] = TrackNetModel(
            TrackNetConfig(widths=(64, 128, 256, 512), out_channels=256)
        )
    for name in nets:
        rows[name] = []
    for _ in range(args.runs):
        detect_ms, link_ms = bench_classic(frames)
        rows["classic per frame"].append(detect_ms)
        rows["classic trajectory"].append(link_ms)
        rows["classic"].append(detect_ms + link_ms)
        plain_ms, plain_link_ms = bench_classic(frames, redetect=False)
        rows["classic, no re-detection"].append(plain_ms + plain_link_ms)
        rows["single"].append(_per_frame_ms(detect_single, frames[: min(30, len(frames))]))
        for name, model in nets.items():
            det = NetworkDetector(model, threads=args.threads)
            rows[name].append(_per_frame_ms(det.detect, frames[: args.net_frames]))
    clock = "CPU time" if args.cpu else "wall time"
    print(
        f"ball trackers, {w}x{h}, {source}, {len(frames)} frames, {args.runs} runs, "
        f"{args.threads} thread(s), {clock}"
    )
    print(f"CPU: {cpu_name()}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for name, values in rows.items():
        ms = statistics.median(values)
        print(f"  {name:24s}: {ms:8.2f} ms/frame  {1000 / ms:8.1f} fps")
    ratio = statistics.median(rows["classic"]) / statistics.median(rows["classic, no re-detection"])
    print(f"  re-detection costs x{ratio:.2f} of the classic tracker without it")


if __name__ == "__main__":
    main()
