"""Accuracy of the ball tracker on a synthetic match: precision and recall against the truth.

    python bench/eval_ball.py MATCH_DIR [--frames N] [--model WEIGHTS] [--tol 4] [--work-width W]
        [--max-downscale F]

MATCH_DIR is the output of `courtnav synth match`. The tracker (classic, or the TrackNet at
``--model``) runs over the first ``--frames`` frames as the pipeline runs it, with the truth's
matchplay labels, and is scored on matchplay frames within ``--tol`` pixels. Also prints the
process CPU time per frame (torch and OpenCV on one thread).
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2
import numpy as np
import pandas as pd
import torch

from courtnav.extract.ball import BallConfig, evaluate_ball, make_ball_tracker
from courtnav.extract.media import iter_frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("match_dir", type=Path)
    parser.add_argument("--frames", type=int, default=0, help="first N frames (0: all)")
    parser.add_argument("--model", default=None, help="TrackNet weights (default: classic)")
    parser.add_argument("--tol", type=float, default=4.0, help="pixels")
    parser.add_argument(
        "--work-width", type=int, default=None, help="the classic detector's work_width"
    )
    parser.add_argument(
        "--max-downscale", type=float, default=None, help="its max_downscale (inf: none)"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)

    truth = pd.read_parquet(args.match_dir / "truth.parquet").set_index("frame")
    config = BallConfig()
    changes = {"work_width": args.work_width, "max_downscale": args.max_downscale}
    changes = {k: v for k, v in changes.items() if v is not None}
    config = replace(config, detector=replace(config.detector, **changes))
    tracker = make_ball_tracker(args.model, config)
    rows = []
    start = time.process_time()
    for i, t, bgr in iter_frames(args.match_dir / "match.mp4"):
        if args.frames and i >= args.frames:
            break
        row = {"frame": i, "t": t, "matchplay": truth.loc[i, "scene"] == "matchplay"}
        tracker.update(i, t, bgr, row)
        rows.append(row)
    tracks = tracker.finish(pd.DataFrame(rows))
    ms = (time.process_time() - start) * 1e3 / len(rows)

    seen = truth.loc[tracks["frame"]]
    matchplay = (seen["scene"] == "matchplay").to_numpy()
    truth_vis = seen["ball_visible"].to_numpy(bool) & matchplay
    truth_uv = np.where(truth_vis[:, None], seen[["ball_u", "ball_v"]].to_numpy(), 0.0)
    pred_uv = np.nan_to_num(tracks[["ball_u", "ball_v"]].to_numpy())
    pred_vis = tracks["ball_visible"].to_numpy(bool) & matchplay
    scores = evaluate_ball(pred_uv, pred_vis, truth_uv, truth_vis, tol_px=args.tol)
    name = "TrackNet " + str(args.model) if args.model else "classic"
    print(
        f"{args.match_dir.name} [{name}] precision {scores['precision']:.3f} recall "
        f"{scores['recall']:.3f} median {scores['median_error_px']:.2f} px "
        f"({scores['n_truth']} frames with the ball) {ms:.1f} ms/frame CPU"
    )


if __name__ == "__main__":
    main()
