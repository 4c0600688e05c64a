"""Tuning a trained hit detector on hits marked in the user's own broadcasts.

The detector learns from synthetic clips, and real broadcast sound differs from them (the
hall, the microphones, the players): on the shared ATP clips it hears an eighth to a
quarter of the hits that a listener does. A user who marks the hits in a few seconds of
their own footage can close part of that gap. `tune_detector` goes on training the
detector's network from its trained weights on windows of those marked tracks, mixed with
windows of a sample of its synthetic training clips so that it keeps what it learnt there:

- a marked track's hit windows are the frames within `jitter_frames` of each mark, after
  the mark is moved to the sharpest attack within `snap_s` (a mark placed by ear or from
  the picture is off by tens of milliseconds; the windows want the attack's frame);
- its non-hit windows are all its frames at least `negative_gap_frames` from every mark,
  so every hit in a marked track must be marked: an unmarked one teaches "not a hit";
- the marked windows are drawn `marked_weight` times as often as the synthetic ones (a few
  dozen marked hits beside thousands of synthetic ones would otherwise change nothing).

The normalisation stays the detector's, since the network's weights were learnt on windows
z-scored that way. The rally context is carried over as it is; `courtnav hits tune` then
fits it again on the synthetic rally tracks (`HitDetector.fit_context`), since it was
fitted for the untuned network's probabilities. Leave-one-clip-out on the 7 shared ATP
clips measures what it gains on a broadcast not marked (`bench/bench_hits_tune.py`): tuned
on the other clips' 17-21 hits, 9-11 of the 23 hits found by sound, against 3-6 untuned
(two base classifiers), with 13-18 reports against 4-7 (docs/results.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from courtnav.errors import UserError
from courtnav.extract.hits import (
    HitDetector,
    HitFeatureConfig,
    HitMLP,
    _int_at_least,
    _one_thread,
    _read_clip,
    clip_windows,
    frame_features,
    refine_onsets,
    resample_for,
    valid_centres,
    window_features,
)

__all__ = ["MarkedTrack", "TuneConfig", "marked_windows", "tune_detector"]


class MarkedTrack(NamedTuple):
    """Broadcast sound with every hit in it marked: samples `(N,)`, its rate, hit times (s)
    `(K,)` as heard."""

    samples: np.ndarray
    sample_rate: int
    hits: np.ndarray


@dataclass(frozen=True)
class TuneConfig:
    """How `tune_detector` trains (see the module docstring).

    The defaults were chosen on the shared ATP clips, leave one clip out (docs/results.md);
    with 7 clips and 23 hits that choice is rough, and the figures measured with it are
    optimistic.
    """

    epochs: int = 6
    learning_rate: float = 3e-4
    weight_decay: float = 1e-4
    batch_size: int = 256
    marked_weight: int = 50
    synthetic_clips: int = 2000
    snap_s: float = 0.03
    jitter_frames: int = 1
    negative_gap_frames: int = 4
    negative_weight: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        owner = "TuneConfig"
        for name in ("epochs", "batch_size", "marked_weight", "negative_gap_frames"):
            _int_at_least(owner, name, getattr(self, name), 1)
        for name in ("synthetic_clips", "jitter_frames", "seed"):
            _int_at_least(owner, name, getattr(self, name), 0)
        if self.negative_gap_frames <= self.jitter_frames:
            raise ValueError(
                f"{owner}.negative_gap_frames ({self.negative_gap_frames}) must exceed "
                f"jitter_frames ({self.jitter_frames})"
            )
        for name, low, high in (
            ("learning_rate", 1e-7, 1.0),
            ("weight_decay", 0.0, 1.0),
            ("snap_s", 0.0, 0.2),
            ("negative_weight", 1e-3, 1e3),
        ):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not math.isfinite(value)
                or not low <= value <= high
            ):
                raise ValueError(f"{owner}.{name} must be in [{low}, {high}], got {value!r}")


def marked_windows(
    track: MarkedTrack, features: HitFeatureConfig, config: TuneConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Training windows of one marked track: `(windows (M, dim), labels (M,), onsets (K,))`,
    the onsets being the marks moved to their attack (s, at `features.sample_rate`)."""
    x = resample_for(track.samples, track.sample_rate, features)
    hits = np.asarray(track.hits, dtype=np.float64).reshape(-1)
    onsets = refine_onsets(x, features.sample_rate, hits, config.snap_s)
    centres = valid_centres(len(x), features)
    if centres.size == 0:
        return np.zeros((0, features.dim), np.float32), np.zeros(0, np.int64), onsets
    if onsets.size:
        at = np.round(onsets / features.frame_s).astype(np.int64)
        dist = np.abs(centres[:, None] - at[None, :]).min(axis=1)
    else:
        dist = np.full(len(centres), np.iinfo(np.int64).max)
    keep = (dist <= config.jitter_frames) | (dist >= config.negative_gap_frames)
    centres, dist = centres[keep], dist[keep]
    windows = window_features(frame_features(x, features), centres, features)
    return windows, (dist <= config.jitter_frames).astype(np.int64), onsets


def _synthetic_windows(
    clips: Sequence[Any], features: HitFeatureConfig, config: TuneConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Unaugmented windows of `config.synthetic_clips` of `clips` drawn at random."""
    picked = rng.permutation(len(clips))[: config.synthetic_clips]
    xs, ys = [np.zeros((0, features.dim), np.float32)], [np.zeros(0, np.int64)]
    for k in np.sort(picked):
        clip = clips[int(k)]
        audio = _read_clip(clip.path, features)
        x, y = clip_windows(
            audio, clip.label, clip.onset_s, features, config.jitter_frames,
            config.negative_gap_frames,
        )  # fmt: skip
        xs.append(x)
        ys.append(y)
    return np.concatenate(xs), np.concatenate(ys)


def tune_detector(
    detector: HitDetector,
    marked: Sequence[MarkedTrack],
    synthetic: Sequence[Any] = (),
    config: TuneConfig | None = None,
    progress: Callable[[int, int, float], None] | None = None,
) -> HitDetector:
    """A copy of `detector` whose network has gone on training on `marked` tracks and a
    sample of `synthetic` clips (`synth.audio.read_hit_clips`' rows), with the same
    normalisation, detection settings and rally context (refit it with `fit_context`).
    `progress` is called with (epoch, epochs, mean loss) after each epoch. UserError when
    the marked tracks hold no hit or no non-hit window."""
    config = config if config is not None else TuneConfig()
    features = detector.features
    parts = [marked_windows(track, features, config) for track in marked]
    mx = np.concatenate([np.zeros((0, features.dim), np.float32)] + [p[0] for p in parts])
    my = np.concatenate([np.zeros(0, np.int64)] + [p[1] for p in parts])
    if not (np.any(my == 1) and np.any(my == 0)):
        raise UserError(
            "the marked tracks give no windows of both kinds: mark at least one hit, in "
            f"sound longer than {features.window_s + features.n_fft / features.sample_rate:.2f} s"
        )
    rng = np.random.default_rng(config.seed)
    sx, sy = _synthetic_windows(synthetic, features, config, rng)
    x = torch.from_numpy(
        ((np.concatenate([sx, mx]) - detector.mean) / detector.std).astype(np.float32)
    )
    y = torch.from_numpy(np.concatenate([sy, my]))
    # Every epoch sees each synthetic window once and each marked one `marked_weight` times.
    pool = np.concatenate(
        [np.arange(len(sx)), np.tile(np.arange(len(sx), len(x)), config.marked_weight)]
    )
    model = HitMLP(features.dim, float(detector.model.net[2].p))
    model.load_state_dict(detector.model.state_dict())
    weight = torch.tensor([config.negative_weight, 1.0])
    with torch.random.fork_rng(devices=[]), _one_thread():
        torch.manual_seed(config.seed)
        optimiser = torch.optim.Adam(
            model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
        )
        model.train()
        for epoch in range(1, config.epochs + 1):
            order = torch.from_numpy(pool[rng.permutation(len(pool))])
            total = 0.0
            for i in range(0, len(order), config.batch_size):
                idx = order[i : i + config.batch_size]
                loss = nn.functional.cross_entropy(model(x[idx]), y[idx], weight=weight)
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
                total += float(loss.detach()) * len(idx)
            if progress is not None:
                progress(epoch, config.epochs, total / len(order))
        model.eval()
    info = dict(detector.info)
    info["tuned"] = {
        "tracks": len(marked),
        "hits": int(sum(len(p[2]) for p in parts)),
        "seconds": round(sum(len(t.samples) / t.sample_rate for t in marked), 1),
        "marked_windows": int(len(mx)),
        "synthetic_windows": int(len(sx)),
        "config": asdict(config),
    }
    return HitDetector(
        model, features, detector.mean, detector.std, detector.detection, info, detector.context
    )
