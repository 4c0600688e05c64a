"""Ball hits from the sound and the ball track together.

The audio detector (`extract.hits`) times a hit to a millisecond when it hears it, but on
real broadcasts many hits sound too soft, or too unlike the synthetic training sounds, to
pass its threshold. The ball track (`extract.ball_events`) sees most hits as a break in the
ball's image path, timed to a frame or two, but also breaks at bounces and tracking kinks.
Each says something the other cannot, so the rule is a plain vote:

1. A sound candidate scoring at least `FusionConfig.sound_threshold` (the detector's own
   threshold: on its own it is a hit) is a hit.
2. A weaker sound candidate, down to `sound_floor`, is a hit when a ball-track candidate
   with P(hit) of at least `confirm_p` lies within its window, timed at the sound.
3. With `bounce_veto_p`, a candidate of 1 or 2 whose window holds a ball-track candidate
   with P(bounce) at least that is dropped: the ball says it bounced.
4. With `ball_only_p`, a ball-track candidate with P(hit) at least that and no hit of 1-2
   within `ball_gap_s` is a hit, timed by the ball track.
5. Of hits closer than `nms_s`, the best-scoring stays.

Windows. A ball-track candidate at `tb` lies within the window of a sound at `ts` when
`-window_s <= ts - tb <= window_s + sound_lag_s`: broadcast sound runs up to `sound_lag_s`
behind the picture (40-100 ms on the shared ATP clips; 0 in the synthetic matches).
Hits of rule 4 stay on the picture's clock.

Sound candidates are what `HitDetector.candidates` gives: with a rally context in the
detector model, every context candidate scored by its context P(hit); otherwise every peak
of the frame probabilities above a floor scored by its P(hit); each refined to its attack
as the detector refines. Ball-track candidates (`ball_candidates`) are every break of the ball's
path that the event model scores, whatever its likeliest class.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = [
    "FusionConfig",
    "ball_candidates",
    "fuse_hit_table",
    "fuse_hits",
]


def _probability(owner: str, name: str, value, none_ok: bool = False) -> None:
    if value is None and none_ok:
        return
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 <= value <= 1.0:
        allowed = "[0, 1] or None" if none_ok else "[0, 1]"
        raise ValueError(f"{owner}.{name} must be in {allowed}, got {value!r}")


def _seconds(owner: str, name: str, value, low: float, high: float) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not math.isfinite(value)
        or not low <= value <= high
    ):
        raise ValueError(f"{owner}.{name} must be in [{low}, {high}] s, got {value!r}")


@dataclass(frozen=True)
class FusionConfig:
    """The fusion rule's settings (see the module docstring).

    `sound_threshold` is the detector's own (`courtnav extract` sets it from the hit model).
    The rest were chosen by `bench/bench_hit_fusion.py --sweep` on the synthetic tuning
    matches 6001-6003 only (83 hits), for a detector with a rally context: F1 0.964 against
    0.926 for the sound alone there. Where F1 was flat (floor 0.1-0.3, ball-only 0.8-0.95)
    the middle was taken; any break confirming (confirm_p 0) beat 0.3-0.8, the wider window
    0.1 s beat 0.04-0.06, and the bounce veto at 0.99 beat none (two loud bounces heard as
    hits), 0.97 and 0.995.
    """

    sound_threshold: float = 0.45
    sound_floor: float = 0.2
    confirm_p: float = 0.0
    window_s: float = 0.1
    sound_lag_s: float = 0.1
    bounce_veto_p: float | None = 0.99
    ball_only_p: float | None = 0.9
    ball_gap_s: float = 0.3
    nms_s: float = 0.1

    def __post_init__(self) -> None:
        owner = "FusionConfig"
        _probability(owner, "sound_threshold", self.sound_threshold)
        _probability(owner, "sound_floor", self.sound_floor)
        _probability(owner, "confirm_p", self.confirm_p)
        _probability(owner, "bounce_veto_p", self.bounce_veto_p, none_ok=True)
        _probability(owner, "ball_only_p", self.ball_only_p, none_ok=True)
        if self.sound_floor > self.sound_threshold:
            raise ValueError(
                f"{owner}.sound_floor ({self.sound_floor}) must not exceed sound_threshold "
                f"({self.sound_threshold})"
            )
        _seconds(owner, "window_s", self.window_s, 0.0, 1.0)
        _seconds(owner, "sound_lag_s", self.sound_lag_s, 0.0, 0.5)
        _seconds(owner, "ball_gap_s", self.ball_gap_s, 0.0, 2.0)
        _seconds(owner, "nms_s", self.nms_s, 0.0, 1.0)


def _times(name: str, values) -> np.ndarray:
    out = np.asarray(values, dtype=np.float64)
    if out.ndim != 1:
        raise ValueError(f"{name} must be a (K,) array, got shape {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} holds NaN or infinite values")
    return out


def _check_events(events: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, p_hit, p_bounce) `(M,)` of ball-track candidates, in time order."""
    if not isinstance(events, pd.DataFrame):
        raise ValueError(f"events must be a DataFrame, got {type(events).__name__}")
    missing = {"t", "p_hit", "p_bounce"} - set(events.columns)
    if missing:
        raise ValueError(f"events lacks columns {sorted(missing)}")
    t = _times("events.t", events["t"])
    p_hit = _times("events.p_hit", events["p_hit"])
    p_bounce = _times("events.p_bounce", events["p_bounce"])
    if np.any((p_hit < 0) | (p_hit > 1) | (p_bounce < 0) | (p_bounce > 1)):
        raise ValueError("events.p_hit and events.p_bounce must be in [0, 1]")
    order = np.argsort(t, kind="stable")
    return t[order], p_hit[order], p_bounce[order]


def _window_max(
    ts: np.ndarray, tb: np.ndarray, values: np.ndarray, before: float, after: float
) -> np.ndarray:
    """Per sound time `ts` `(K,)`, the largest of `values` `(M,)` over the ball times `tb`
    (sorted) with `-after <= ts - tb <= before`; -1 where none is."""
    lo = np.searchsorted(tb, ts - before, side="left")
    hi = np.searchsorted(tb, ts + after, side="right")
    return np.array([values[a:b].max(initial=-1.0) for a, b in zip(lo, hi, strict=True)])


def _suppress(times: np.ndarray, scores: np.ndarray, gap: float) -> np.ndarray:
    """Indices kept by greedy non-maximum suppression (best score first, none within gap)."""
    kept: list[int] = []
    for k in np.argsort(-scores, kind="stable"):
        if all(abs(times[k] - times[j]) >= gap for j in kept):
            kept.append(int(k))
    return np.sort(np.asarray(kept, dtype=np.int64))


def fuse_hit_table(
    sound_t: np.ndarray,
    sound_p: np.ndarray,
    events: pd.DataFrame,
    config: FusionConfig | None = None,
) -> pd.DataFrame:
    """The hits of the fusion rule with where each came from.

    `sound_t`, `sound_p` `(K,)`: sound candidate times (s) and scores (`HitDetector.candidates`);
    `events`: ball-track candidates with columns ``t``, ``p_hit``, ``p_bounce``
    (`ball_candidates`, or `BallEventModel.find_events`). Returns columns ``t`` (s),
    ``source`` (``sound``, ``sound+ball`` or ``ball``), ``p_sound`` (NaN for ``ball``) and
    ``p_hit`` (the best ball-track P(hit) in the window, NaN where none), in time order.
    """
    config = config or FusionConfig()
    ts = _times("sound_t", sound_t)
    ps = _times("sound_p", sound_p)
    if ts.shape != ps.shape:
        raise ValueError(f"sound_t and sound_p must match, got {ts.shape} and {ps.shape}")
    if np.any((ps < 0) | (ps > 1)):
        raise ValueError("sound_p must be in [0, 1]")
    tb, pb_hit, pb_bounce = _check_events(events)
    before, after = config.window_s + config.sound_lag_s, config.window_s
    near_hit = _window_max(ts, tb, pb_hit, before, after)
    near_bounce = _window_max(ts, tb, pb_bounce, before, after)

    alone = ps >= config.sound_threshold
    confirmed = ~alone & (ps >= config.sound_floor) & (near_hit >= config.confirm_p)
    kept = alone | confirmed
    if config.bounce_veto_p is not None:
        kept &= near_bounce < config.bounce_veto_p
    hit_t, hit_p = ts[kept], ps[kept]
    source = np.where(confirmed[kept] | (near_hit[kept] >= config.confirm_p), "sound+ball", "sound")
    ball_p = np.where(near_hit[kept] >= 0, near_hit[kept], np.nan)
    chosen = _suppress(hit_t, hit_p, config.nms_s)
    table = pd.DataFrame(
        {
            "t": hit_t[chosen],
            "source": source[chosen],
            "p_sound": hit_p[chosen],
            "p_hit": ball_p[chosen],
        }
    )

    if config.ball_only_p is not None:
        strong = np.flatnonzero(pb_hit >= config.ball_only_p)
        heard = table["t"].to_numpy()
        # The same window as above seen from the ball: sound may lag it.
        lo = np.searchsorted(heard, tb[strong] - config.ball_gap_s, side="left")
        hi = np.searchsorted(heard, tb[strong] + config.ball_gap_s + config.sound_lag_s, "right")
        lone = strong[hi == lo]
        lone = lone[_suppress(tb[lone], pb_hit[lone], config.ball_gap_s)]
        ball = pd.DataFrame(
            {"t": tb[lone], "source": "ball", "p_sound": np.nan, "p_hit": pb_hit[lone]}
        )
        table = pd.concat([table, ball], ignore_index=True) if len(ball) else table
    return table.sort_values("t", kind="stable").reset_index(drop=True)


def fuse_hits(
    sound_t: np.ndarray,
    sound_p: np.ndarray,
    events: pd.DataFrame,
    config: FusionConfig | None = None,
) -> np.ndarray:
    """Hit times (s) `(H,)` ascending of the fusion rule; arguments as `fuse_hit_table`."""
    return fuse_hit_table(sound_t, sound_p, events, config)["t"].to_numpy(dtype=np.float64)


def ball_candidates(model, t: np.ndarray, uv: np.ndarray, height: float, width: float):
    """Every break of a ball track scored by a `BallEventModel`: DataFrame with columns
    ``t``, ``p_hit``, ``p_bounce``, ``p_none`` in time order. `t` `(N,)` s, `uv` `(N, 2)`
    pixels, NaN where no ball (unlike `find_events`, no candidate is dropped)."""
    from courtnav.extract.ball_events import candidate_events

    times, _, feats = candidate_events(t, uv, height, width, model.config)
    p = model.probabilities(feats) if len(times) else np.zeros((0, 3))
    return pd.DataFrame({"t": times, "p_hit": p[:, 1], "p_bounce": p[:, 2], "p_none": p[:, 0]})
