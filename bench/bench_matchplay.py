"""Matchplay filter timings: preprocess per frame, and fit_predict on a whole match.

    .venv/bin/python bench/bench_matchplay.py VIDEO [--size 1280x720] [--minutes 10]

Every frame of VIDEO is decoded (not timed), resized to --size when it differs (not timed) and
preprocessed (timed); fit_predict then runs on the video's features, repeated end to end up
to --minutes when the video is shorter. Wall and CPU seconds of this process are both
printed: on a shared machine the CPU time is the steadier figure.
"""

from __future__ import annotations

import argparse
import time

import av
import cv2
import numpy as np

from courtnav.extract.matchplay import MatchplayConfig, fit_predict, preprocess


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("video")
    ap.add_argument("--size", default="1280x720", help="WxH the frames are preprocessed at")
    ap.add_argument("--minutes", type=float, default=10.0)
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    config = MatchplayConfig()

    feats, wall, cpu = [], 0.0, 0.0
    with av.open(args.video) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        fps = float(stream.average_rate)
        for frame in container.decode(stream):
            img = frame.to_ndarray(format="bgr24")
            if (img.shape[1], img.shape[0]) != size:
                img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
            w0, c0 = time.perf_counter(), time.process_time()
            feats.append(preprocess(img, config))
            wall += time.perf_counter() - w0
            cpu += time.process_time() - c0
    n = len(feats)
    print(
        f"preprocess {size[0]}x{size[1]}: {1000 * wall / n:.2f} ms/frame wall, "
        f"{1000 * cpu / n:.2f} ms/frame CPU ({n} frames)"
    )

    want = max(n, round(args.minutes * 60 * fps))
    features = np.stack(feats)
    features = np.concatenate([features] * -(-want // n))[:want]
    w0, c0 = time.perf_counter(), time.process_time()
    result = fit_predict(features, fps, config)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    print(
        f"fit_predict {want} frames ({want / fps / 60:.1f} min at {fps:g} fps): {wall:.2f} s "
        f"wall, {cpu:.2f} s CPU; {len(result.clusters)} clusters; features "
        f"{features.nbytes / 1e6:.0f} MB"
    )


if __name__ == "__main__":
    main()
