"""Hits from the sound, from the ball track, and from both (`extract.hit_fusion`).

Synthetic: for each seed, `generate_match(duration, 25 fps, seed)`; its sound
(`render_audio`, cached in `--cache` as bench_hits.py caches it) through the hit detector,
and its ball track through the director's main camera, spoilt as a tracker spoils it
(`synth.event_tracks.event_track_of`, noise drawn from the seed), through the ball event
model. F1 within +-40 ms over all true hits of: the detector alone (`HitDetector.detect`'s
hits), the ball track alone (`BallEventModel.find_events`' hits) and the fusion. Tuning
seeds (6001-6003) and held-out seeds (7001-7012) are reported apart; `--sweep` scores a
grid of fusion settings on the tuning seeds only (that is how the defaults were chosen).

Real: the shared ATP clips, sound via `read_audio`, ball track from `courtnav extract`'s
court, ball and player stages (`check_ball_real.pipeline_tracks`), against every hit marked
in their frames (`real_events`: a sound-timed hit counts from 50 ms before to 200 ms after
the contact seen, since broadcast sound lags the picture; a ball-timed one within 100 ms),
one to one. Reports at no marked hit are told apart by whether a marked bounce explains
them.

Run with::

    python bench/bench_hit_fusion.py --hits-model /tmp/s4/mA_c32.safetensors \
        --events-model /tmp/s5/ev_final.safetensors --cache /tmp/fusion/cache \
        --real /work/shared/real [--sweep]
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_hits import SAMPLE_RATE, match_audio
from courtnav.extract.ball_events import BallEventModel
from courtnav.extract.event_match import evaluate_hits
from courtnav.extract.hit_fusion import (
    FusionConfig,
    ball_candidates,
    fuse_hit_table,
)
from courtnav.extract.hits import HitDetector

TUNING = (6001, 6002, 6003)
HELD_OUT = tuple(range(7001, 7013))


def synthetic_match(seed: int, duration: float, cache, detector, events_model) -> dict:
    """One match's sound candidates, ball-track candidates and hits, and true hits."""
    from courtnav.synth.event_tracks import TrackerNoise, event_track_of
    from courtnav.synth.rally import generate_match

    full, _, true = match_audio(seed, duration, cache)
    sound_t, sound_p, threshold = detector.candidates(full, SAMPLE_RATE)
    script = generate_match(duration, 25.0, seed)
    track = event_track_of(script, 1280, 720, TrackerNoise(), np.random.default_rng(seed))
    args = (track.t, track.uv, track.height, track.width)
    found = events_model.find_events(*args)
    return {
        "seed": seed,
        "sound_t": sound_t,
        "sound_p": sound_p,
        "threshold": threshold,
        "ball": ball_candidates(events_model, *args),
        "ball_hits": found.loc[found["kind"] == "hit", "t"].to_numpy(dtype=np.float64),
        "true": true,
    }


def sound_only(config: FusionConfig) -> FusionConfig:
    """The fusion rule reduced to the detector alone (its own threshold, no ball track)."""
    return replace(config, sound_floor=config.sound_threshold, bounce_veto_p=None, ball_only_p=None)


def _f1(tp: int, fp: int, fn: int) -> float:
    return round(2 * tp / max(2 * tp + fp + fn, 1), 4)


def score(matches: list[dict], config: FusionConfig) -> dict:
    """tp, fp, fn and F1 (+-40 ms) over `matches` of the sound alone, ball alone, fused."""
    totals = {"sound": np.zeros(3, int), "ball": np.zeros(3, int), "fused": np.zeros(3, int)}
    for m in matches:
        cfg = replace(config, sound_threshold=m["threshold"])
        preds = {
            "sound": fuse_hit_table(m["sound_t"], m["sound_p"], m["ball"], sound_only(cfg))["t"],
            "ball": m["ball_hits"],
            "fused": fuse_hit_table(m["sound_t"], m["sound_p"], m["ball"], cfg)["t"],
        }
        for name, pred in preds.items():
            r = evaluate_hits(np.asarray(pred, dtype=np.float64), m["true"])
            totals[name] += (r["tp"], r["fp"], r["fn"])
    return {k: {"tp_fp_fn": v.tolist(), "f1": _f1(*v)} for k, v in totals.items()}


SWEEP = {
    "sound_floor": [0.05, 0.1, 0.2, 0.3],
    "confirm_p": [0.0, 0.3, 0.5, 0.8],
    "window_s": [0.04, 0.06, 0.1, 0.15],
    "bounce_veto_p": [None, 0.9, 0.97, 0.99, 0.995],
    "ball_only_p": [None, 0.8, 0.9, 0.95, 0.99],
}


def sweep(matches: list[dict], base: FusionConfig) -> list[dict]:
    """Fused F1 on `matches` for every combination of `SWEEP`, best first."""
    rows = []
    names = list(SWEEP)
    for values in itertools.product(*SWEEP.values()):
        config = replace(base, **dict(zip(names, values, strict=True)))
        fused = score(matches, config)["fused"]
        rows.append({**dict(zip(names, values, strict=True)), **fused})
    return sorted(rows, key=lambda r: -r["f1"])


def real_ball(path: Path, events_model) -> tuple[pd.DataFrame, pd.DataFrame]:
    """A real clip's ball-track candidates and the ball track's own hits, from `courtnav
    extract`'s court, ball and player stages."""
    from check_ball_real import pipeline_tracks
    from courtnav.extract.media import probe

    tracks, info = pipeline_tracks(path), probe(path)
    ok = tracks["ball_visible"].to_numpy(dtype=bool)
    uv = np.where(ok[:, None], tracks[["ball_u", "ball_v"]].to_numpy(dtype=float), np.nan)
    t = tracks["t"].to_numpy(dtype=np.float64)
    found = events_model.find_events(t, uv, info.height, info.width)
    return ball_candidates(events_model, t, uv, info.height, info.width), found


def real_reports(x, rate, detector, ball, found, config: FusionConfig) -> dict[str, list]:
    """One real clip's hit reports `[(t, clock)]` from the sound, the ball track and both."""
    sound_t, sound_p, threshold = detector.candidates(x, rate)
    cfg = replace(config, sound_threshold=threshold)
    tables = {
        "sound": fuse_hit_table(sound_t, sound_p, ball, sound_only(cfg)),
        "ball": pd.DataFrame({"t": found.loc[found["kind"] == "hit", "t"], "source": "ball"}),
        "fused": fuse_hit_table(sound_t, sound_p, ball, cfg),
    }
    return {
        k: [
            (float(t), "picture" if s == "ball" else "sound")
            for t, s in zip(table["t"], table["source"], strict=True)
        ]
        for k, table in tables.items()
    }


def real(root: Path, detector, events_model, config: FusionConfig) -> dict:
    from courtnav.extract.media import read_audio
    from real_events import REAL_EVENTS, score_hits

    reports: dict[str, dict] = {"sound": {}, "ball": {}, "fused": {}}
    for name in REAL_EVENTS:
        path = root / "tennis" / "clips" / f"{name}.mp4"
        if not path.is_file():
            continue
        x, rate = read_audio(path, detector.features.sample_rate, mono=True)
        ball, found = real_ball(path, events_model)
        for k, rep in real_reports(x, rate, detector, ball, found, config).items():
            reports[k][name] = rep
    return {k: score_hits(v) for k, v in reports.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hits-model", type=Path, required=True)
    ap.add_argument("--events-model", type=Path, required=True)
    ap.add_argument("--tuning-seeds", type=int, nargs="*", default=list(TUNING))
    ap.add_argument("--seeds", type=int, nargs="*", default=list(HELD_OUT))
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--cache", type=Path, default=None)
    ap.add_argument("--real", type=Path, default=None, help="the shared real folder")
    ap.add_argument("--sweep", action="store_true", help="grid of settings on the tuning seeds")
    args = ap.parse_args()
    detector = HitDetector.load(args.hits_model)
    events_model = BallEventModel.load(args.events_model)
    config = FusionConfig()
    t0 = time.perf_counter()

    def matches(seeds):
        return [
            synthetic_match(s, args.duration, args.cache, detector, events_model) for s in seeds
        ]

    tuning = matches(args.tuning_seeds)
    if args.sweep:
        rows = sweep(tuning, config)
        print(json.dumps({"tuning_seeds": args.tuning_seeds, "top": rows[:25]}, indent=1))
        return
    report: dict = {"config": asdict(config), "tuning": score(tuning, config)}
    if args.seeds:
        report["held_out"] = score(matches(args.seeds), config)
    if args.real is not None:
        report["real"] = real(args.real, detector, events_model, config)
    report["seconds"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
