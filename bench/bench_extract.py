"""Frames per second of `courtnav extract` on one synthetic match, beside decode-only speed.

    python bench/bench_extract.py MATCH_DIR [--oracle court,ball,player,hits] [--runs 3]
        [--hits-model M | --events-model M]

MATCH_DIR is the output of `courtnav synth match` (match.mp4 + truth). Both figures come from
the same file in the same process, so their ratio says what the stages cost on top of the
decode. The median of --runs runs is printed with the machine's CPU model.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from _common import cpu_name
from courtnav.data import default_canonical_camera
from courtnav.extract.media import iter_frames
from courtnav.extract.pipeline import ExtractConfig, extract_video, parse_oracle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("match_dir", type=Path)
    parser.add_argument("--oracle", default="hits")
    parser.add_argument("--hits-model", default=None)
    parser.add_argument("--events-model", default=None, help="hits from the ball track")
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    video = args.match_dir / "match.mp4"
    config = ExtractConfig(
        oracle=parse_oracle(args.oracle),
        hits_model=args.hits_model,
        events_model=args.events_model,
    )
    H = default_canonical_camera().H

    decode, full, stages = [], [], []
    for _ in range(args.runs):
        start = time.perf_counter()
        n = sum(1 for _ in iter_frames(video))
        decode.append(n / (time.perf_counter() - start))
        start = time.perf_counter()
        res = extract_video(video, "bench", config, H)
        full.append(res.summary["frames_read"] / (time.perf_counter() - start))
        stages.append(res.summary["stage_seconds"])
    report = {
        "video": str(video),
        "frames": n,
        "oracle": list(config.oracle),
        "decode_fps_median": round(statistics.median(decode), 1),
        "extract_fps_median": round(statistics.median(full), 1),
        "ratio_extract_to_decode": round(statistics.median(full) / statistics.median(decode), 3),
        "stage_seconds_last_run": stages[-1],
        "runs": args.runs,
        "cpu": cpu_name(),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
