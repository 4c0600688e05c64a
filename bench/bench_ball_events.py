"""F1 of the ball-track event finder (extract/ball_events.py) on real and held-out tracks.

Real: the shared Roland-Garros 2025 final points (``tennis/rg2025_points``: an automatic
tracker's ball pixels at 1920x1080 with hand-labelled hits and bounces), read with
`read_action_track`, at ``--fps`` (50: the hits of a rally come a median 60 frames apart).
Scored over whole points (the ball bounced before a serve and picked up after a point
included) and, as ``rally``, from 0.5 s before each point's first labelled event to 0.5 s
after its last. Halves: ``even`` and ``odd`` points by file number.
Real clips (``--clips``, with ``--real``): the shared ATP clips through the classic ball
tracker, then the event finder, against every hit marked in their frames
(`real_events.REAL_EVENTS`), a reported hit counting within 100 ms of one.
Synthetic: ``--synthetic N`` held-out simulated tracks (seeds 9000 up, never used in
training), at 25, 30, 50 and 60 fps in turn.

Events match one to one within ``--tolerance`` seconds (`extract.hits.evaluate_hits`).

    python bench/bench_ball_events.py --model M [--real ../shared/real [--clips]] [--synthetic 8]

Train the model first: ``courtnav ball events-train --out M``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from courtnav.extract.ball_events import BallEventModel, f1_of, read_action_track
from courtnav.extract.hits import evaluate_hits

KINDS = ("hit", "bounce")


def _add(total: dict, key: str, pred: np.ndarray, true: np.ndarray, tol: float) -> None:
    r = evaluate_hits(pred, true, tol)
    acc = total.setdefault(key, [0, 0, 0])
    acc[0] += r["tp"]
    acc[1] += r["fp"]
    acc[2] += r["fn"]


def _summary(total: dict) -> dict:
    out = {}
    for key, (tp, fp, fn) in sorted(total.items()):
        scores = {k: round(v, 3) for k, v in f1_of(tp, fp, fn).items()}
        out[key] = {**scores, "tp": tp, "fp": fp, "fn": fn}
    return out


def real(model: BallEventModel, root: Path, fps: float, tol: float) -> dict:
    files = sorted(
        (root / "tennis" / "rg2025_points").glob("*.json"),
        key=lambda p: int(p.stem.rsplit("_", 1)[-1]),
    )
    if not files:
        raise SystemExit(f"{root}: no tennis/rg2025_points/*.json")
    total: dict = {}
    n_frames, seconds = 0, 0.0
    for path in files:
        frames, uv, actions = read_action_track(path)
        t = (frames - frames[0]) / fps
        start = time.perf_counter()
        found = model.find_events(t, uv, 1080.0, 1920.0)
        seconds += time.perf_counter() - start
        n_frames += len(t)
        half = "even" if int(path.stem.rsplit("_", 1)[-1]) % 2 == 0 else "odd"
        labelled = np.nonzero(actions != "air")[0]
        for kind in KINDS:
            true = t[actions == kind]
            pred = found.loc[found["kind"] == kind, "t"].to_numpy()
            for key in (f"{kind}", f"{kind} {half}"):
                _add(total, key, pred, true, tol)
            if len(labelled):
                lo, hi = t[labelled[0]] - 0.5, t[labelled[-1]] + 0.5
                _add(total, f"{kind} rally", pred[(pred >= lo) & (pred <= hi)], true, tol)
    speed = {"frames": n_frames, "ms_per_1000_frames": round(1e6 * seconds / n_frames, 1)}
    return {"points": len(files), "fps": fps, **speed, **_summary(total)}


def real_clips(model: BallEventModel, root: Path) -> dict:
    from courtnav.extract.ball import BallTracker
    from courtnav.extract.media import iter_frames, probe
    from real_events import REAL_EVENTS, score_hits

    reports = {}
    for name in REAL_EVENTS:
        path = root / "tennis" / "clips" / f"{name}.mp4"
        info = probe(path)
        tracks = BallTracker().track(iter_frames(path))
        seen = tracks["ball_visible"].to_numpy(dtype=bool)
        uv = np.where(seen[:, None], tracks[["ball_u", "ball_v"]].to_numpy(dtype=float), np.nan)
        events = model.find_events(tracks["t"].to_numpy(dtype=float), uv, info.height, info.width)
        found = events.loc[events["kind"] == "hit", "t"].to_numpy()
        reports[name] = [(float(t), "picture") for t in found]
    return score_hits(reports)


def synthetic(model: BallEventModel, n: int, minutes: float, tol: float) -> dict:
    from courtnav.synth.event_tracks import simulate_event_track

    total: dict = {}
    n_frames, seconds = 0, 0.0
    for k in range(n):
        fps = (25.0, 30.0, 50.0, 60.0)[k % 4]
        track = simulate_event_track(60.0 * minutes, fps, 9000 + k)
        start = time.perf_counter()
        found = model.find_events(track.t, track.uv, track.height, track.width)
        seconds += time.perf_counter() - start
        n_frames += len(track.t)
        for kind in KINDS:
            true = track.events.loc[track.events["kind"] == kind, "t"].to_numpy()
            pred = found.loc[found["kind"] == kind, "t"].to_numpy()
            _add(total, kind, pred, true, tol)
            _add(total, f"{kind} {fps:g}fps", pred, true, tol)
    speed = {"frames": n_frames, "ms_per_1000_frames": round(1e6 * seconds / n_frames, 1)}
    return {"tracks": n, "minutes": minutes, **speed, **_summary(total)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", type=Path, required=True, help="a ball event model (.safetensors)")
    ap.add_argument("--real", type=Path, default=None, help="the shared real folder")
    ap.add_argument("--fps", type=float, default=50.0, help="frame rate of the real points")
    ap.add_argument("--clips", action="store_true", help="also the real ATP clips (--real)")
    ap.add_argument("--synthetic", type=int, default=0, help="held-out simulated tracks")
    ap.add_argument("--minutes", type=float, default=10.0, help="length of each simulated track")
    ap.add_argument("--tolerance", type=float, default=0.08, help="match window (s)")
    args = ap.parse_args()
    model = BallEventModel.load(args.model)
    report: dict = {}
    if args.real is not None:
        report["real"] = real(model, args.real, args.fps, args.tolerance)
        if args.clips:
            report["real_clips"] = real_clips(model, args.real)
    if args.synthetic:
        report["synthetic"] = synthetic(model, args.synthetic, args.minutes, args.tolerance)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
