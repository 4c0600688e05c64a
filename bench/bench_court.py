"""Milliseconds per frame of the court stage on one core: full detection, tracked, carried.

Renders a short broadcast sequence (the director's moving main camera, H.264 round trip so
the frames carry compression artefacts like real ones) at 1280x720 by default, then times:

- **full**: ``detect_court`` on a frame (line pixels, candidates, hypotheses, refinement and
  the camera calibration);
- **tracked**: ``CourtTracker.update`` on consecutive frames of the moving camera, counting
  only the frames it refined from the previous fit;
- **carried**: ``CourtTracker.update`` on a frame identical to the previous one (a static
  camera), which must only check the lines and carry the fit forward.

Each figure is the median over ``--runs`` runs of the per-frame median. Run with::

    python bench/bench_court.py [--width 1280 --height 720 --frames 40 --runs 5]
    python bench/bench_court.py --real ../shared/real/tennis/clips/atp_vienna_a.mp4

cv2 and BLAS are set to one thread, so the figures are for a single core.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import av
import cv2
import numpy as np

from _common import cpu_name, h264_round_trip
from courtnav.extract.court import CourtTracker, detect_court


def synthetic_frames(
    width: int, height: int, n: int, style: str = "olympic_blue", seed: int = 1
) -> list[np.ndarray]:
    """``n`` consecutive matchplay frames of a rendered match, H.264 round-tripped."""
    from courtnav.synth.director import plan_broadcast
    from courtnav.synth.rally import generate_match
    from courtnav.synth.render import MatchplayRenderer
    from courtnav.synth.writer import state_at

    script = generate_match(40.0, 25.0, seed)
    plan = plan_broadcast(script, width, height, seed + 7919)
    matchplay = np.nonzero(plan.scene == "matchplay")[0]
    start = int(matchplay[len(matchplay) // 3])
    renderer = MatchplayRenderer(style, width, height, seed)
    frames = [
        renderer.render(plan.main_cameras[f], state_at(script, f / plan.fps)).image
        for f in range(start, start + n)
        if plan.scene[f] == "matchplay"
    ]
    return h264_round_trip(frames)


def video_frames(path: str, n: int) -> list[np.ndarray]:
    out = []
    with av.open(path) as container:
        for frame in container.decode(video=0):
            out.append(frame.to_ndarray(format="bgr24"))
            if len(out) >= n:
                break
    return out


# The clock: wall time by default; --cpu uses the process's CPU time instead, which on a
# shared, loaded machine is the fairer single-core figure (it leaves out the waits for a core).
_CLOCK = time.perf_counter


def _timed(fn, *args) -> tuple[object, float]:
    t0 = _CLOCK()
    result = fn(*args)
    return result, (_CLOCK() - t0) * 1e3


def bench(frames: list[np.ndarray], runs: int) -> dict[str, float]:
    full_runs, tracked_runs, carried_runs, methods = [], [], [], {}
    for _ in range(runs):
        full = [_timed(detect_court, f)[1] for f in frames[:3]]
        tracker = CourtTracker()
        tracked = []
        for i, frame in enumerate(frames):
            fit, ms = _timed(tracker.update, i, frame)
            if i > 0 and fit is not None and fit.method == "tracked":
                tracked.append(ms)
        methods = tracker.stats.as_dict()
        static = CourtTracker()
        static.update(0, frames[0])
        carried = []
        for i in range(1, min(len(frames), 30)):
            fit, ms = _timed(static.update, i, frames[0])
            if fit is not None and fit.method == "carried":
                carried.append(ms)
        full_runs.append(statistics.median(full))
        if tracked:
            tracked_runs.append(statistics.median(tracked))
        if carried:
            carried_runs.append(statistics.median(carried))
    return {
        "full_ms": statistics.median(full_runs),
        "tracked_ms": statistics.median(tracked_runs) if tracked_runs else float("nan"),
        "carried_ms": statistics.median(carried_runs) if carried_runs else float("nan"),
        "stats": methods,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--style", default="olympic_blue")
    parser.add_argument("--real", default=None, help="time on this video's first frames instead")
    parser.add_argument("--cpu", action="store_true", help="process CPU time, not wall time")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    global _CLOCK
    if args.cpu:
        _CLOCK = time.process_time
    if args.real:
        frames = video_frames(args.real, args.frames)
        source = args.real
    else:
        frames = synthetic_frames(args.width, args.height, args.frames, args.style)
        source = f"synthetic {args.style}"
    h, w = frames[0].shape[:2]
    result = bench(frames, args.runs)
    clock = "CPU time" if args.cpu else "wall time"
    print(
        f"court stage, {w}x{h}, {source}, {len(frames)} frames, {args.runs} runs, 1 thread, {clock}"
    )
    print(f"CPU: {cpu_name()}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"  full detection : {result['full_ms']:7.2f} ms/frame")
    print(f"  tracked frame  : {result['tracked_ms']:7.2f} ms/frame")
    print(f"  carried frame  : {result['carried_ms']:7.2f} ms/frame")
    print(f"  tracker stats over the moving sequence: {result['stats']}")


if __name__ == "__main__":
    main()
