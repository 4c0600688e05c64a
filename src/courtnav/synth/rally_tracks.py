"""Whole match sound tracks with their hit times, for the hit detector's rally context.

The window classifier learns from short clips; its rally context (`extract.hit_context`)
learns from what comes before and after a hit, so it needs whole stretches of matches. A
track here is the sound of `generate_match` as the match writer renders it (`render_audio`:
play, breaks, crowd, commentary, applause), through the broadcast's AAC codec at a random
bit rate, mono at `TRACK_RATE`, with the times at which its hits are heard.

Layout (also what a user writes for tracks labelled by hand): audio files beside
`labels.csv`, header `file,t`, one row per hit (seconds from the track's start); a track
without hits has one row with an empty `t`.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import soundfile as sf
from scipy import signal

from courtnav.synth.audio import (
    SAMPLE_RATE,
    ClipVariety,
    aac_bit_rate,
    aac_round_trip,
    event_audio_times,
    render_audio,
)

__all__ = [
    "RALLIES_DIR",
    "TRACK_LABELS_HEADER",
    "TRACK_RATE",
    "RallyTrack",
    "read_rally_tracks",
    "write_rally_tracks",
]

TRACK_LABELS_HEADER = ("file", "t")
# Where `courtnav synth hits` puts the tracks, and where `courtnav hits train` looks for them.
RALLIES_DIR = "rallies"
# The hit detector's own rate (HitFeatureConfig.sample_rate): a 48 kHz track would be twice
# the size and resampled to this anyway.
TRACK_RATE = 22050
# Match seeds are drawn at or above this, clear of the evaluation (7001-) and tuning (6001-)
# seeds of bench/bench_hits.py.
_MIN_MATCH_SEED = 100_000


class RallyTrack(NamedTuple):
    """One labelled track: its audio path and the times (s) of its hits `(K,)`."""

    path: Path
    hits: np.ndarray


def write_rally_tracks(
    out_dir: str | os.PathLike,
    n_tracks: int,
    duration_s: float,
    seed: int,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write `n_tracks` synthetic match tracks of `duration_s` and their labels.csv to
    `out_dir`; returns `out_dir`. Deterministic per seed. Each track is written atomically
    (`files.atomic_write`), and labels.csv last, so a reader never sees labels
    without their tracks; `progress` is called with (done, total) after each track."""
    from courtnav.files import atomic_write
    from courtnav.synth.rally import generate_match

    if isinstance(n_tracks, bool) or not isinstance(n_tracks, int) or n_tracks < 0:
        raise ValueError(f"n_tracks must be a non-negative int, got {n_tracks!r}")
    if not (isinstance(duration_s, int | float) and math.isfinite(duration_s)):
        raise ValueError(f"duration_s must be a finite number, got {duration_s!r}")
    if not 5.0 <= duration_s <= 7200.0:
        raise ValueError(f"duration_s must be in [5, 7200] s, got {duration_s}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    kbps_range = ClipVariety().codec_kbps or (128.0, 128.0)
    rows: list[tuple[str, str]] = []
    for k in range(n_tracks):
        match_seed = int(rng.integers(_MIN_MATCH_SEED, 2**31 - 1))
        script = generate_match(float(duration_s), 25.0, match_seed)
        sound = render_audio(script, float(duration_s), SAMPLE_RATE, seed=match_seed)
        kbps = rng.uniform(*kbps_range)
        sound = aac_round_trip(sound, SAMPLE_RATE, aac_bit_rate(kbps)).mean(axis=1)
        sound = signal.resample_poly(sound, TRACK_RATE, SAMPLE_RATE)
        sound *= min(1.0, 0.95 / max(float(np.max(np.abs(sound))), 1e-9))
        events = script.events.loc[script.events["kind"] == "hit"]
        heard = np.sort(event_audio_times(events))
        heard = heard[(heard >= 0.0) & (heard < duration_s)]
        name = f"track_{k:03d}.flac"
        with atomic_write(out / name, "wb") as f:
            sf.write(f, sound.astype(np.float32), TRACK_RATE, subtype="PCM_16", format="FLAC")
        rows += [(name, f"{t:.6f}") for t in heard] or [(name, "")]
        if progress is not None:
            progress(k + 1, n_tracks)
    with atomic_write(out / "labels.csv") as f:
        writer = csv.writer(f)
        writer.writerow(TRACK_LABELS_HEADER)
        writer.writerows(rows)
    return out


def _audio_duration(path: Path) -> float:
    try:
        return float(sf.info(str(path)).duration)
    except (sf.LibsndfileError, RuntimeError) as exc:
        raise ValueError(f"{path}: cannot be read as audio ({exc})") from exc


def read_rally_tracks(
    directory: str | os.PathLike, duration_of: Callable[[Path], float] = _audio_duration
) -> list[RallyTrack]:
    """The labelled tracks of `directory` in labels.csv order of first appearance.

    `duration_of` gives a track's length in seconds (default: the audio file's, by
    soundfile; a caller reading videos passes its own) and raises ValueError for a file it
    cannot read. Raises FileNotFoundError for a missing directory, labels.csv or track, and
    ValueError naming the line for anything malformed (a bad header, a time that is not a
    finite number >= 0, a time past the track's end).
    """
    root = Path(directory)
    labels_path = root / "labels.csv"
    if not labels_path.is_file():
        raise FileNotFoundError(
            f"{labels_path} is missing: expected a CSV with header {','.join(TRACK_LABELS_HEADER)}"
        )
    with open(labels_path, newline="") as f:
        rows = list(csv.reader(f))
    header = tuple(cell.strip() for cell in rows[0]) if rows else ()
    if header != TRACK_LABELS_HEADER:
        raise ValueError(
            f"{labels_path} has header {','.join(header)!r}, expected "
            f"{','.join(TRACK_LABELS_HEADER)!r}"
        )
    hits: dict[str, list[float]] = {}
    durations: dict[str, float] = {}
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        where = f"{labels_path} line {line}"
        if len(row) != 2:
            raise ValueError(f"{where}: expected 2 fields, got {len(row)}")
        name, text = row[0].strip(), row[1].strip()
        if not name or Path(name).is_absolute() or ".." in Path(name).parts:
            raise ValueError(f"{where}: file must be a path relative to {root}, got {name!r}")
        if name not in hits:
            path = root / name
            if not path.is_file():
                raise FileNotFoundError(f"{where}: track {path} does not exist")
            durations[name] = duration_of(path)
            hits[name] = []
        if not text:
            continue
        try:
            t = float(text)
        except ValueError:
            raise ValueError(f"{where}: t must be a number of seconds, got {text!r}") from None
        if not (math.isfinite(t) and 0.0 <= t <= durations[name]):
            raise ValueError(
                f"{where}: t {text} is outside the track (0 to {durations[name]:.3f} s)"
            )
        hits[name].append(t)
    return [
        RallyTrack(root / name, np.sort(np.asarray(ts, dtype=np.float64)))
        for name, ts in hits.items()
    ]
