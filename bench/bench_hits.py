"""F1 of the audio hit detector within +-40 ms on held-out synthetic matches and real clips.

Synthetic: for each seed, `generate_match(duration, 25 fps, seed)` and its sound alone
(`render_audio`; the video style does not enter the sound, so no frames are rendered), once
with every layer and once with the hits alone, which tells which hits are audible
(`audible_hits`). F1 is given over all hits ("all") and over the audible ones ("audible":
predictions at an inaudible hit count neither way). Renders are cached in `--cache` (.npy).

Real: the shared ATP clips' original sound through `detect`, against every hit marked in
their frames (`real_events.REAL_EVENTS`: 23 hits, 16 bounces), a sound-timed hit counting
from 50 ms before to 200 ms after the contact seen (broadcast sound lags the picture).
Reports at no marked hit are told apart by whether a marked bounce explains them.

Run with::

    python bench/bench_hits.py --model /tmp/m.safetensors --seeds $(seq 7001 7012) \
        --cache /tmp/hits-eval [--real ../shared/real] [--threshold 0.5]
    python bench/bench_hits.py --model /tmp/m.safetensors --seeds 6001 6002 6003 --sweep

Train the model first: ``courtnav synth hits --out CLIPS --seed 1`` (clips, and 32 match
tracks in CLIPS/rallies) then ``courtnav hits train CLIPS --out /tmp/m.safetensors --epochs
12``, which fits the rally context on the tracks and picks its threshold by
cross-validation over them. Seeds 7001-7012 are kept for evaluation: no training clip,
track or tuning run uses them; the plain peak picking (``--no-context``) is tuned with
``--sweep`` on seeds 6001-6003. ``--fit-context TRACKS`` fits a context onto a model trained
without one (as training would have, the classifier being the same).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from courtnav.extract.hits import (
    HitDetector,
    audible_hits,
    evaluate_hits,
    pick_hits,
    resample_for,
)
from courtnav.extract.media import read_audio

SAMPLE_RATE = 48000


def match_audio(seed: int, duration: float, cache: Path | None):
    """(full (N, 2), hits only (N, 2), true hit times (K,)) of one held-out match."""
    from courtnav.synth.audio import AudioParams, render_audio
    from courtnav.synth.rally import generate_match

    script = generate_match(duration, 25.0, seed)
    true = script.events.loc[script.events["kind"] == "hit", "t"].to_numpy()
    paths = None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
        paths = [cache / f"match_{seed}_{duration:g}_{part}.npy" for part in ("full", "hits")]
        if all(p.is_file() for p in paths):
            return np.load(paths[0]), np.load(paths[1]), true
    full = render_audio(script, duration, SAMPLE_RATE, seed=seed)
    hits = render_audio(
        script, duration, SAMPLE_RATE, seed=seed, params=AudioParams(layers=("hits",))
    )
    if paths is not None:
        np.save(paths[0], full)
        np.save(paths[1], hits)
    return full, hits, true


def synthetic(detector: HitDetector, seeds, duration, cache, threshold) -> dict:
    totals = {"all": np.zeros(3, int), "audible": np.zeros(3, int)}
    offsets, per_match = [], []
    for seed in seeds:
        full, hits_only, true = match_audio(seed, duration, cache)
        pred = detector.detect(full, SAMPLE_RATE, threshold)
        r = evaluate_hits(pred, true)
        offsets.append(r["offsets"])
        totals["all"] += (r["tp"], r["fp"], r["fn"])
        heard = audible_hits(full, hits_only, true, SAMPLE_RATE)
        near_faint = np.array(
            [np.min(np.abs(true[~heard] - p), initial=1.0) <= 0.04 for p in pred], dtype=bool
        )
        ra = evaluate_hits(pred[~near_faint], true[heard])
        totals["audible"] += (ra["tp"], ra["fp"], ra["fn"])
        per_match.append(
            {"seed": seed, "hits": len(true), "audible": int(heard.sum()), "f1": round(r["f1"], 4)}
            | {k: r[k] for k in ("tp", "fp", "fn")}
        )
    f1 = {k: round(2 * tp / max(2 * tp + fp + fn, 1), 4) for k, (tp, fp, fn) in totals.items()}
    off = np.abs(np.concatenate(offsets)) * 1e3
    return {
        "matches": per_match,
        "tp_fp_fn": {k: v.tolist() for k, v in totals.items()},
        "f1": f1,
        "offset_ms_median": round(float(np.median(off)), 2) if off.size else None,
        "offset_ms_p95": round(float(np.percentile(off, 95)), 2) if off.size else None,
    }


def sweep(detector: HitDetector, seeds, duration, cache, thresholds, contrasts) -> list[dict]:
    """F1 over all hits of the matches for each (threshold, min_contrast_db) of peak picking;
    the frame probabilities are computed once per match."""
    from dataclasses import replace

    tracks = []
    for seed in seeds:
        full, _, true = match_audio(seed, duration, cache)
        x = resample_for(full, SAMPLE_RATE, detector.features)
        tracks.append((x, *detector._probabilities(x), true))
    rows = []
    for threshold in thresholds:
        for contrast in contrasts:
            config = replace(detector.detection, threshold=threshold, min_contrast_db=contrast)
            tp = fp = fn = 0
            for x, times, p, attack, true in tracks:
                pred = pick_hits(x, detector.features.sample_rate, times, p, config, attack)
                r = evaluate_hits(pred, true)
                tp, fp, fn = tp + r["tp"], fp + r["fp"], fn + r["fn"]
            f1 = 2 * tp / max(2 * tp + fp + fn, 1)
            rows.append(
                {
                    "threshold": threshold,
                    "contrast": contrast,
                    "tp_fp_fn": [tp, fp, fn],
                    "f1": round(f1, 4),
                }
            )
    return rows


def real(detector: HitDetector, root: Path, threshold) -> dict:
    from real_events import REAL_EVENTS, SOUND_EARLY_S, SOUND_LATE_S, event_times, score_hits

    reports, p_at = {}, {}
    for name in REAL_EVENTS:
        clip = root / "tennis" / "clips" / f"{name}.mp4"
        if not clip.is_file():
            continue
        x, rate = read_audio(clip, detector.features.sample_rate, mono=True)
        found = detector.detect(x, rate, threshold)
        reports[name] = [(float(t), "sound") for t in found]
        # How close a missed hit came: the highest P(hit) where its sound can be.
        times, p = detector.probabilities(x, rate)
        heard = [
            (times >= t - SOUND_EARLY_S) & (times <= t + SOUND_LATE_S)
            for t in event_times(name, "hit")
        ]
        p_at[name] = [round(float(p[w].max(initial=0.0)), 3) for w in heard]
    out = score_hits(reports)
    out["p_at_hits"] = p_at
    out["found_at"] = {k: [round(t, 3) for t, _ in v] for k, v in reports.items()}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--seeds", type=int, nargs="*", default=list(range(7001, 7013)))
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--cache", type=Path, default=None)
    ap.add_argument("--real", type=Path, default=None, help="the shared real folder")
    ap.add_argument("--threshold", type=float, default=None)
    ap.add_argument(
        "--no-context",
        action="store_true",
        help="peak picking on the window probabilities alone, ignoring a rally context",
    )
    ap.add_argument(
        "--fit-context",
        type=Path,
        default=None,
        metavar="TRACKS",
        help="first fit the rally context on these tracks (as `courtnav hits train` does on "
        "CLIPS/rallies), replacing the model's",
    )
    ap.add_argument(
        "--contrast",
        default=None,
        help="peak picking's min_contrast_db, or 'none' to turn the check off (default: model's)",
    )
    ap.add_argument(
        "--sweep",
        action="store_true",
        help="F1 over a grid of thresholds and attack contrasts instead (for tuning seeds)",
    )
    args = ap.parse_args()
    detector = HitDetector.load(args.model)
    if args.fit_context is not None:
        print(json.dumps({"fit_context": detector.fit_context(args.fit_context)}), flush=True)
    if args.no_context:
        detector.context = None
    if args.contrast is not None:
        from dataclasses import replace

        contrast = None if args.contrast.lower() == "none" else float(args.contrast)
        detector.detection = replace(detector.detection, min_contrast_db=contrast)
    t0 = time.perf_counter()
    report = {
        "model": str(args.model),
        "context": detector.context is not None,
        "threshold": args.threshold
        or (detector.context.config if detector.context else detector.detection).threshold,
        "min_contrast_db": detector.detection.min_contrast_db,
    }
    if args.sweep:
        grid = sweep(
            detector,
            args.seeds,
            args.duration,
            args.cache,
            [0.3, 0.5, 0.7, 0.85, 0.95],
            [None, 3.0, 6.0, 9.0],
        )
        print(json.dumps(grid))
        return
    if args.seeds:
        report["synthetic"] = synthetic(
            detector, args.seeds, args.duration, args.cache, args.threshold
        )
    if args.real is not None:
        report["real"] = real(detector, args.real, args.threshold)
    report["seconds"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
