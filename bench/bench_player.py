"""Milliseconds per frame of the near-player stage on one core, and its accuracy.

Speed: ``PlayerTracker.update`` (court-plane view, MOG2, silhouettes, EKF, the detector every
10 frames) on consecutive matchplay frames with the truth ``H``, for each detector asked for;
``finish`` (the whole-video smoother) is timed separately per frame. Frames come from a
rendered match directory (``--match``, e.g. ``courtnav synth match --out DIR``) or are
rendered here (the director's moving main camera, H.264 round trip) at 1280x720 by default.

Accuracy (``--evaluate``): the tracker over each whole match given, scored with
``evaluate_player`` against the truth on matchplay frames whose foot point is in the frame;
``--real DIR`` scores it on the hand-labelled real ATP clips (``player_labels.json``, ``H``
from each clip's labelled court keypoints, standing footprint).

Run with::

    python bench/bench_player.py [--frames 200 --runs 3 --detector motion,hog --cpu]
    python bench/bench_player.py --match /tmp/player-data/olympic_blue_s21 --evaluate
    python bench/bench_player.py --real ../shared/real --evaluate

cv2 and BLAS are set to one thread, so the figures are for a single core.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2
import numpy as np
import pandas as pd

from _common import cpu_name, h264_round_trip
from courtnav.extract.player import (
    PlayerConfig,
    PlayerTracker,
    evaluate_player,
    iter_truth_frames,
    track_frames,
)

# Wall time by default; --cpu uses the process's CPU time, the fairer single-core figure on
# a shared, loaded machine (it leaves out the waits for a core).
_CLOCK = time.perf_counter


def rendered_frames(width: int, height: int, n: int, style: str, seed: int = 1):
    """``n`` consecutive matchplay frames of a rendered rally with their truth ``H`` and k1."""
    from courtnav.synth.director import plan_broadcast
    from courtnav.synth.rally import generate_match
    from courtnav.synth.render import MatchplayRenderer
    from courtnav.synth.writer import state_at

    script = generate_match(60.0, 25.0, seed)
    plan = plan_broadcast(script, width, height, seed + 7919)
    matchplay = np.nonzero(plan.scene == "matchplay")[0]
    start = int(matchplay[len(matchplay) // 3])
    renderer = MatchplayRenderer(style, width, height, seed)
    idx = [f for f in range(start, start + n) if plan.scene[f] == "matchplay"]
    cams = [plan.main_cameras[f] for f in idx]
    images = h264_round_trip(
        [
            renderer.render(cam, state_at(script, f / plan.fps)).image
            for f, cam in zip(idx, cams, strict=True)
        ]
    )
    return [
        (f, f / plan.fps, img, cam.H, cam.k1) for f, img, cam in zip(idx, images, cams, strict=True)
    ]


def match_frames(match: Path, n: int):
    """The first ``n`` frames with a truth ``H`` of a rendered match directory."""
    out = []
    for frame in iter_truth_frames(match):
        if frame[3] is not None:
            out.append(frame)
        if len(out) >= n:
            break
    return out


def bench(frames, config: PlayerConfig, runs: int) -> dict[str, float]:
    per_run, finish_runs, p95_runs = [], [], []
    for _ in range(runs):
        tracker = PlayerTracker(config)
        times, rows = [], []
        for frame_index, t, bgr, H, k1 in frames:
            row = {"frame": frame_index, "t": t, "H": np.asarray(H).ravel().tolist(), "k1": k1}
            t0 = _CLOCK()
            tracker.update(frame_index, t, bgr, row)
            times.append((_CLOCK() - t0) * 1e3)
            rows.append(row)
        tracks = pd.DataFrame(rows)
        t0 = _CLOCK()
        tracker.finish(tracks)
        finish_runs.append((_CLOCK() - t0) * 1e3 / len(rows))
        per_run.append(statistics.fmean(times[1:]))
        p95_runs.append(float(np.percentile(times[1:], 95)))
    return {
        "mean_ms": statistics.median(per_run),
        "p95_ms": statistics.median(p95_runs),
        "finish_ms": statistics.median(finish_runs),
        "stats": tracker.stats,
    }


def evaluate_match(match: Path, config: PlayerConfig) -> dict:
    tracks, tracker = track_frames(iter_truth_frames(match), config)
    truth = pd.read_parquet(match / "truth.parquet").set_index("frame").loc[tracks["frame"]]
    height = json.loads((match / "meta.json").read_text())["spec"]["height"]
    matchplay = (truth["scene"] == "matchplay").to_numpy()
    in_view = matchplay & (truth["near_v"].to_numpy() <= height - 1)
    if not in_view.any():
        return {"foot_out_of_view": 1.0, "stats": tracker.stats}
    result = evaluate_player(
        tracks[["player_x", "player_y"]].to_numpy()[in_view],
        truth[["near_x", "near_y"]].to_numpy()[in_view],
    )
    result["foot_out_of_view"] = float(1 - in_view.sum() / max(matchplay.sum(), 1))
    result["stats"] = tracker.stats
    return result


def evaluate_real(real: Path, config: PlayerConfig) -> dict:
    from courtnav.extract.media import iter_frames
    from courtnav.geometry import KEYPOINT_NAMES, KEYPOINTS, fit_homography

    tennis = real / "tennis"
    court = json.loads((tennis / "court_labels.json").read_text())
    labels = json.loads((tennis / "player_labels.json").read_text())["frames"]
    preds, truths, per_clip = [], [], {}
    for entry in court["frames"]:
        clip = entry["clip"]
        # The labels' court positions come from this plain homography of the labelled
        # keypoints, applied to the seen (distorted) foot pixels: k1 = 0 keeps them comparable.
        uv = np.array([entry["keypoints"][name] for name in KEYPOINT_NAMES])
        H = fit_homography(KEYPOINTS, uv, ransac=False)
        path = real / clip
        frames = ((i, t, bgr, H, 0.0) for i, t, bgr in iter_frames(path))
        tracks, _ = track_frames(frames, config)
        by_frame = tracks.set_index("frame")
        rows = [f for f in labels if f["clip"] == clip and f["court_xy"] is not None]
        p = by_frame.loc[[f["frame_index"] for f in rows], ["player_x", "player_y"]].to_numpy()
        q = np.array([f["court_xy"] for f in rows], dtype=np.float64)
        preds.append(p)
        truths.append(q)
        per_clip[Path(clip).stem] = evaluate_player(p, q)
    overall = evaluate_player(np.vstack(preds), np.vstack(truths))
    return {"overall": overall, "clips": per_clip}


def _fmt(result: dict) -> str:
    return ", ".join(f"{k} {v:.3f}" for k, v in result.items() if isinstance(v, float))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--frames", type=int, default=200, help="frames timed (0: no timing)")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--style", default="olympic_blue")
    parser.add_argument("--detector", default="motion", help="comma-separated: motion,hog")
    parser.add_argument("--footprint", default=None, help="wheelchair | standing")
    parser.add_argument(
        "--match",
        action="append",
        type=Path,
        default=[],
        help="a rendered match directory (repeatable)",
    )
    parser.add_argument("--real", type=Path, default=None, help="the shared/real directory")
    parser.add_argument("--evaluate", action="store_true", help="score accuracy as well")
    parser.add_argument("--cpu", action="store_true", help="process CPU time, not wall time")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    global _CLOCK
    if args.cpu:
        _CLOCK = time.process_time
    clock = "CPU time" if args.cpu else "wall time"
    detectors = [d.strip() for d in args.detector.split(",") if d.strip()]
    print(
        f"CPU: {cpu_name()}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} "
        f"cores; 1 thread, {clock}"
    )

    if not args.real and args.frames > 0:
        if args.match:
            frames = match_frames(args.match[0], args.frames)
            source = str(args.match[0])
        else:
            frames = rendered_frames(args.width, args.height, args.frames, args.style)
            source = f"rendered {args.style}"
        h, w = frames[0][2].shape[:2]
        for name in detectors:
            kwargs = {"detector": name}
            if args.footprint:
                kwargs["footprint"] = args.footprint
            r = bench(frames, PlayerConfig(**kwargs), args.runs)
            print(
                f"player stage [{name}], {w}x{h}, {source}, {len(frames)} frames, "
                f"{args.runs} runs: update {r['mean_ms']:.2f} ms/frame mean "
                f"(p95 {r['p95_ms']:.2f}), finish {r['finish_ms']:.3f} ms/frame; "
                f"stats {r['stats']}"
            )

    if args.evaluate:
        for name in detectors:
            for match in args.match:
                kwargs = {"detector": name}
                if args.footprint:
                    kwargs["footprint"] = args.footprint
                r = evaluate_match(match, PlayerConfig(**kwargs))
                print(f"accuracy [{name}] {match.name}: {_fmt(r)}; stats {r['stats']}")
            if args.real:
                kwargs = {"detector": name, "footprint": args.footprint or "standing"}
                r = evaluate_real(args.real, PlayerConfig(**kwargs))
                print(f"accuracy [{name}] real ATP clips: {_fmt(r['overall'])}")
                for clip, rc in r["clips"].items():
                    print(f"    {clip}: {_fmt(rc)}")


if __name__ == "__main__":
    main()
