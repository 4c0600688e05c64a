"""The hit detector tuned on marked real hits (`extract.hit_tune`), one real clip left out.

For each of the shared ATP clips, the detector is tuned on the other clips' marked hits
(`real_events`) and its synthetic training clips (`--clips`), and then detects the hits of
the clip left out; the found and reported hits are scored against the marks as
bench_hits.py scores them (a report counts from 50 ms before to 200 ms after a marked
contact). The tuned detector keeps its rally context unless `--refit-context` names the
synthetic rally tracks to fit it on again. The untuned detector is scored in the same run.
With `--events-model`, the hits fused with the ball track (`extract.hit_fusion`, as
bench_hit_fusion.py runs it on these clips) are scored too.

A mark here is the contact seen in the frames. The tuning wants the hit as heard, so each
mark is moved to the sharpest attack in the sound 50 ms before to 200 ms after it (where the
scoring looks for it): what a listener marking the sound would put down.

Run with::

    python bench/bench_hits_tune.py --model M --clips C --real ../shared/real \
        [--seeds 0 1] [--refit-context C/rallies] [--events-model E]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_hit_fusion import real_ball, real_reports
from courtnav.extract.ball_events import BallEventModel
from courtnav.extract.hit_fusion import FusionConfig
from courtnav.extract.hit_tune import MarkedTrack, TuneConfig, tune_detector
from courtnav.extract.hits import HitDetector, attack_strength
from courtnav.extract.media import read_audio
from courtnav.synth.audio import read_hit_clips
from real_events import REAL_EVENTS, SOUND_EARLY_S, SOUND_LATE_S, event_times, score_hits


def heard_times(x: np.ndarray, rate: int, marks: np.ndarray) -> np.ndarray:
    """Each mark `(K,)` moved to the sharpest attack in the sound of its scoring span."""
    rise = attack_strength(x, rate)
    out = []
    for t in marks:
        lo = int(max(t - SOUND_EARLY_S, 0.01) * rate)
        hi = max(int(min(t + SOUND_LATE_S, len(x) / rate) * rate), lo + 1)
        out.append((lo + int(np.argmax(rise[lo:hi]))) / rate)
    return np.asarray(out)


def summary(reports: dict[str, list]) -> dict:
    out = score_hits(reports)
    return {k: out[k] for k in ("hits", "found", "reported", "at_bounce", "other")}


def clip_reports(detector: HitDetector, track: MarkedTrack, ball) -> dict[str, list]:
    """One clip's hit reports `[(t, clock)]`: the sound's, and fused with its ball track
    (`ball`: bench_hit_fusion.real_ball's, or None)."""
    found = detector.detect(track.samples, track.sample_rate)
    out = {"sound": [(float(t), "sound") for t in found]}
    if ball is not None:
        fused = real_reports(track.samples, track.sample_rate, detector, *ball, FusionConfig())
        out["fused"] = fused["fused"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--clips", type=Path, required=True, help="the synthetic training clips")
    ap.add_argument("--real", type=Path, required=True)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--refit-context", type=Path, default=None)
    ap.add_argument("--events-model", type=Path, default=None, help="also fuse with the ball")
    args = ap.parse_args()

    base = HitDetector.load(args.model)
    events_model = BallEventModel.load(args.events_model) if args.events_model else None
    rate = base.features.sample_rate
    tracks, balls = {}, {}
    for name in REAL_EVENTS:
        path = args.real / "tennis" / "clips" / f"{name}.mp4"
        x, _ = read_audio(path, rate, mono=True)
        tracks[name] = MarkedTrack(x, rate, heard_times(x, rate, event_times(name, "hit")))
        balls[name] = real_ball(path, events_model) if events_model is not None else None
    synthetic = read_hit_clips(args.clips)

    def score(reports: dict[str, dict[str, list]]) -> dict:
        kinds = next(iter(reports.values())).keys()
        return {k: summary({name: r[k] for name, r in reports.items()}) for k in kinds}

    result = {
        "untuned": score({name: clip_reports(base, t, balls[name]) for name, t in tracks.items()}),
        "tuned": {},
    }
    print(json.dumps({"untuned": result["untuned"]}), file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    for seed in args.seeds:
        reports = {}
        for left_out in tracks:
            marked = [t for name, t in tracks.items() if name != left_out]
            tuned = tune_detector(base, marked, synthetic, TuneConfig(seed=seed))
            if args.refit_context is not None:
                tuned.fit_context(args.refit_context, tuned.context.config, seed=seed)
            reports[left_out] = clip_reports(tuned, tracks[left_out], balls[left_out])
            print(left_out, reports[left_out], file=sys.stderr, flush=True)
        result["tuned"][seed] = score(reports)
        print(json.dumps({seed: result["tuned"][seed]}), file=sys.stderr, flush=True)
    result["seconds"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
