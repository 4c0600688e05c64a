"""Hits and bounces from a ball track alone: where the ball's image path breaks.

For videos without usable sound (no audio track, or a broadcast whose hits the audio detector
does not hear), the ball track says when the ball was hit. Between hits and bounces a ball in
flight draws a smooth path in the image; each hit or bounce breaks it.

Pieces. The reported ball pixels are cut into pieces that one quadratic per coordinate fits
(over the piece's last `fit_s` seconds) within `tol`: ``tol_px`` (per 1080 rows) or
``tol_speed`` of the ball's image motion per frame, whichever is larger, since a fast ball's
blurred centroid wanders along its streak. A point that breaks a piece while the next one
still fits it is an outlier and is skipped; a gap of more than ``piece_gap_s`` ends a piece.

Candidates. Two consecutive pieces no more than ``join_gap_s`` apart meet at a candidate
event, timed where their two fits come closest. With ``onsets``, a piece with nothing to join
before it starts a one-sided candidate a frame before its first point (a serve whose toss
was not tracked, a hit while the ball was hidden), its missing side's features zero. Each
candidate is described (`FEATURES`) by how the ball moved over the ``window_s`` before and
after (velocity, acceleration and travel, in image heights per second, so neither
resolution nor frame rate matters), where in the frame it happened, how well each side fits,
and the candidates before and after it.

Classifier. A small MLP (scikit-learn) gives each candidate P(hit), P(bounce) and P(neither)
(a kink from tracking noise). It is trained on simulated broadcast tracks
(`synth.event_tracks`: the match simulator through the director's main camera, spoilt the way
trackers spoil tracks), never on the footage it is used on; its weights and the features'
normalisation are saved as safetensors. Hits are the candidates whose P(hit) is at least
``min_hit_p``; a hit within ``min_hit_gap_s`` of a likelier one is dropped. Bounces are the
other candidates whose most likely class is a bounce.

What it cannot find: a hit with no piece after it (the last shot of a point when the ball
is lost after it), or hidden in a gap longer than ``join_gap_s`` with the ball's path after
it too short to tell.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from courtnav.errors import UserError
from courtnav.model_file import metadata_json, read_safetensors, write_safetensors

FloatArray = NDArray[np.float64]

MODEL_FORMAT = "courtnav-ball-events"
MODEL_VERSION = 1
CLASSES = ("none", "hit", "bounce")
FEATURES = (
    "gap_s",
    "v_before_u",
    "v_before_v",
    "v_after_u",
    "v_after_v",
    "a_before_u",
    "a_before_v",
    "a_after_u",
    "a_after_v",
    "travel_before_u",
    "travel_before_v",
    "travel_after_u",
    "travel_after_v",
    "dv",
    "cos_turn",
    "log_speed_ratio",
    "u_from_centre",
    "v_down",
    "span_before_s",
    "span_after_s",
    "rms_before",
    "rms_after",
    "miss",
    "kick_u",
    "kick_v",
    "one_sided",
    # The neighbouring candidates (a rally alternates hits and bounces).
    "prev_dt",
    "prev_dv",
    "prev_kick_v",
    "next_dt",
    "next_dv",
    "next_kick_v",
)
# Features a camera framed another way would move: left out of the classifier's input, so
# that it judges the ball's motion only (kept in the candidate table for inspection).
POSITION_FEATURES = ("u_from_centre", "v_down")
INPUTS = tuple(f for f in FEATURES if f not in POSITION_FEATURES)
_INPUT_COLUMNS = np.array([FEATURES.index(f) for f in INPUTS])
_CONTEXT_CAP_S = 2.0


@dataclass(frozen=True)
class BallEventConfig:
    """Settings of the event finder (see the module docstring); lengths in pixels are per 1080
    image rows, times in seconds."""

    tol_px: float = 4.0
    tol_speed: float = 0.3
    fit_s: float = 0.6
    piece_gap_s: float = 0.2
    min_points: int = 4
    join_gap_s: float = 0.6
    window_s: float = 0.3
    match_s: float = 0.08
    min_hit_p: float = 0.35
    min_hit_gap_s: float = 0.3
    # One-sided candidates raised the real hits' candidate recall (0.82 -> 0.85) but not their
    # F1 (0.734 -> 0.728 within rallies): off by default (docs/results.md).
    onsets: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "onsets":
                if not isinstance(value, bool):
                    raise ValueError(f"BallEventConfig.onsets must be a bool, got {value!r}")
                continue
            if f.name == "min_points":
                if isinstance(value, bool) or not isinstance(value, int) or value < 3:
                    raise ValueError(
                        f"BallEventConfig.min_points must be an int >= 3, got {value!r}"
                    )
                continue
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not math.isfinite(value)
            ):
                raise ValueError(f"BallEventConfig.{f.name} must be a finite number, got {value!r}")
            if f.name == "min_hit_p":
                if not 0.0 <= value <= 1.0:
                    raise ValueError(f"BallEventConfig.min_hit_p must be in [0, 1], got {value}")
            elif f.name == "tol_speed":
                if value < 0:
                    raise ValueError(f"BallEventConfig.tol_speed must be >= 0, got {value}")
            elif value <= 0:
                raise ValueError(f"BallEventConfig.{f.name} must be > 0, got {value}")


def _check_track(t: FloatArray, uv: FloatArray, height: float) -> tuple[FloatArray, FloatArray]:
    t = np.asarray(t, dtype=np.float64)
    uv = np.asarray(uv, dtype=np.float64)
    if t.ndim != 1 or uv.shape != (len(t), 2):
        raise ValueError(f"t must be (N,) and uv (N, 2), got {t.shape} and {uv.shape}")
    if not np.isfinite(t).all() or (len(t) > 1 and np.any(np.diff(t) <= 0)):
        raise ValueError("t must be finite and strictly increasing")
    if not (math.isfinite(height) and height > 0):
        raise ValueError(f"height must be > 0, got {height!r}")
    return t, uv


def _fit(t: FloatArray, pts: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Quadratic (or lower, for fewer points) fit of ``pts`` (n, 2) over ``t`` (n,) centred on
    the last time: coefficients (3, 2) highest power first, and the residuals (n,)."""
    deg = min(2, len(t) - 1)
    c = np.polyfit(t - t[-1], pts, deg)
    c = np.vstack([np.zeros((2 - deg, 2)), c])
    tt = t - t[-1]
    fitted = np.outer(tt**2, c[0]) + np.outer(tt, c[1]) + c[2]
    return c, np.hypot(*(fitted - pts).T)


def track_pieces(t: FloatArray, uv: FloatArray, height: float, config: BallEventConfig) -> list:
    """Index arrays (into ``t``) of the smooth pieces of a track (see the module docstring);
    ``uv`` (N, 2) NaN where no ball is reported."""
    t, uv = _check_track(t, uv, height)
    scale = height / 1080.0
    idx = np.nonzero(np.isfinite(uv).all(axis=1))[0]
    pieces: list[list[int]] = []
    cur: list[int] = []

    def fits(points: list[int]) -> bool:
        pts = np.asarray(points)
        recent = pts[t[pts] >= t[pts[-1]] - config.fit_s]
        if len(recent) < 4:
            recent = pts[-4:]
        _, res = _fit(t[recent], uv[recent])
        steps = np.hypot(*np.diff(uv[recent], axis=0).T) / np.maximum(np.diff(recent), 1)
        tol = max(config.tol_px * scale, config.tol_speed * float(np.median(steps)))
        return float(res.max()) <= tol

    k = 0
    while k < len(idx):
        i = int(idx[k])
        if cur and t[i] - t[cur[-1]] > config.piece_gap_s:
            pieces.append(cur)
            cur = []
        if len(cur) < 3 or fits(cur + [i]):
            cur.append(i)
        elif (
            k + 1 < len(idx)
            and t[idx[k + 1]] - t[cur[-1]] <= config.piece_gap_s
            and fits(cur + [int(idx[k + 1])])
        ):
            pass  # an outlier: the piece goes on past it
        else:
            pieces.append(cur)
            cur = [i]
        k += 1
    if cur:
        pieces.append(cur)
    return [np.asarray(p) for p in pieces if len(p) >= config.min_points]


def _side(t: FloatArray, uv: FloatArray, piece: NDArray, at_end: bool, window: float, scale):
    """Velocity (2,), acceleration (2,), travel (2,) (all in heights, per s), span (s) and RMS
    residual (heights) of the ``window`` seconds of ``piece`` next to the event."""
    tp = t[piece]
    sel = piece[tp >= tp[-1] - window] if at_end else piece[tp <= tp[0] + window]
    if len(sel) < 3:
        sel = piece[-3:] if at_end else piece[:3]
    ts, ps = t[sel], uv[sel] / scale
    ref = ts[-1] if at_end else ts[0]
    deg = min(2, len(ts) - 1)
    c = np.polyfit(ts - ref, ps, deg)
    c = np.vstack([np.zeros((2 - deg, 2)), c])
    tt = ts - ref
    res = np.hypot(*(np.outer(tt**2, c[0]) + np.outer(tt, c[1]) + c[2] - ps).T)
    travel = ps[-1] - ps[0]
    return c, c[1], 2 * c[0], travel, float(ts[-1] - ts[0]), float(np.sqrt(np.mean(res**2)))


def candidate_events(
    t: FloatArray, uv: FloatArray, height: float, width: float, config: BallEventConfig
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Candidate events of one track: times (K,), pixels (K, 2) and features (K, len(FEATURES))."""
    t, uv = _check_track(t, uv, height)
    pieces = track_pieces(t, uv, height, config)
    times, where, feats = [], [], []
    for a, b in zip(pieces[:-1], pieces[1:], strict=True):
        gap = t[b[0]] - t[a[-1]]
        if gap > config.join_gap_s:
            continue
        ca, va, aa, tra, spa, rmsa = _side(t, uv, a, True, config.window_s, height)
        cb, vb, ab, trb, spb, rmsb = _side(t, uv, b, False, config.window_s, height)
        # Where the two fits come closest, from just before the first piece ends to just
        # after the second begins (a hit hidden by the player lies in between).
        lo, hi = t[a[-1]] - 0.02, t[b[0]] + 0.02
        grid = np.linspace(lo, hi, 25)
        pa = np.outer((grid - t[a[-1]]) ** 2, ca[0]) + np.outer(grid - t[a[-1]], ca[1]) + ca[2]
        pb = np.outer((grid - t[b[0]]) ** 2, cb[0]) + np.outer(grid - t[b[0]], cb[1]) + cb[2]
        d = np.hypot(*(pa - pb).T)
        j = int(np.argmin(d))
        te = float(grid[j])
        sa, sb = float(np.hypot(*va)), float(np.hypot(*vb))
        dv = vb - va
        feats.append(
            [
                gap,
                *va,
                *vb,
                *aa,
                *ab,
                *tra,
                *trb,
                float(np.hypot(*dv)),
                float(np.dot(va, vb) / max(sa * sb, 1e-9)),
                math.log(max(sb, 1e-3) / max(sa, 1e-3)),
                float(0.5 * (pa[j, 0] + pb[j, 0]) - 0.5 * width / height),
                float(0.5 * (pa[j, 1] + pb[j, 1])),
                spa,
                spb,
                rmsa,
                rmsb,
                float(d[j]),
                *(dv / max(float(np.hypot(*dv)), 1e-9)),
                0.0,
            ]
        )
        times.append(te)
        where.append(0.5 * (pa[j] + pb[j]) * height)
    if config.onsets:
        for k, b in enumerate(pieces):
            gap = t[b[0]] - t[pieces[k - 1][-1]] if k else np.inf
            if gap > config.join_gap_s:
                te, at, row = _onset(t, uv, b, min(gap, _CONTEXT_CAP_S), height, width, config)
                times.append(te)
                where.append(at)
                feats.append(row)
    if not times:
        return np.zeros(0), np.zeros((0, 2)), np.zeros((0, len(FEATURES)))
    order = np.argsort(times, kind="stable")
    times_a = np.asarray(times)[order]
    base = np.asarray(feats, dtype=np.float64)[order]
    where_a = np.asarray(where)[order]
    return times_a, where_a, np.column_stack([base, _context(times_a, base)])


def _onset(t, uv, piece, gap: float, height: float, width: float, config: BallEventConfig):
    """A one-sided candidate where ``piece`` starts with nothing before it to join (a serve
    whose toss was not tracked, a hit after the ball was hidden): its time (a frame before
    the first point), pixel (2,) and base features, the missing side's all zero."""
    cb, vb, ab, trb, spb, rmsb = _side(t, uv, piece, False, config.window_s, height)
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    sb = float(np.hypot(*vb))
    row = [
        gap,
        0.0,
        0.0,
        *vb,
        0.0,
        0.0,
        *ab,
        0.0,
        0.0,
        *trb,
        sb,
        0.0,
        0.0,
        float(cb[2, 0] - 0.5 * width / height),
        float(cb[2, 1]),
        0.0,
        spb,
        0.0,
        rmsb,
        0.0,
        *(vb / max(sb, 1e-9)),
        1.0,
    ]
    return float(t[piece[0]] - step), cb[2] * height, row


def _context(times: FloatArray, base: FloatArray) -> FloatArray:
    """Per candidate (K,), the time to the previous and next candidate (capped at
    `_CONTEXT_CAP_S`) and their kick size and vertical kick direction (0 where there is
    none within the cap)."""
    dv, kick_v = base[:, FEATURES.index("dv")], base[:, FEATURES.index("kick_v")]
    out = np.zeros((len(times), 6))
    for k, step in ((0, -1), (3, 1)):
        nb = np.arange(len(times)) + step
        ok = (nb >= 0) & (nb < len(times))
        nb = np.clip(nb, 0, len(times) - 1)
        dt = np.where(ok, np.abs(times[nb] - times), _CONTEXT_CAP_S)
        near = dt < _CONTEXT_CAP_S
        out[:, k] = np.minimum(dt, _CONTEXT_CAP_S)
        out[:, k + 1] = np.where(near, dv[nb], 0.0)
        out[:, k + 2] = np.where(near, kick_v[nb], 0.0)
    return out


def label_candidates(times: FloatArray, events: pd.DataFrame, match_s: float) -> NDArray[np.int64]:
    """Class index (`CLASSES`) of each candidate: the kind of the nearest true event within
    ``match_s`` (columns ``kind``, ``t``), else ``none``."""
    labels = np.zeros(len(times), dtype=np.int64)
    if not len(events) or not len(times):
        return labels
    et = events["t"].to_numpy(dtype=np.float64)
    kinds = events["kind"].to_numpy()
    # A track holds a few thousand candidates and events at most: the full table is cheap.
    j = np.argmin(np.abs(np.asarray(times)[:, None] - et[None, :]), axis=1)
    close = np.abs(et[j] - times) <= match_s
    labels[close] = [CLASSES.index(k) for k in kinds[j[close]]]
    return labels


def training_candidates(
    t: FloatArray,
    uv: FloatArray,
    height: float,
    width: float,
    events: pd.DataFrame,
    config: BallEventConfig,
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Features (K, D) and class labels (K,) of one labelled track's candidates."""
    times, _, feats = candidate_events(t, uv, height, width, config)
    return feats, label_candidates(times, events, config.match_s)


def score_events(found: pd.DataFrame, events: pd.DataFrame, tolerance: float) -> dict:
    """Counts (tp, fp, fn) per kind (``hit``, ``bounce``) of ``found`` events against the true
    ``events`` (columns ``kind``, ``t``), matched one to one within ``tolerance`` s."""
    from courtnav.extract.event_match import evaluate_hits

    out = {}
    for kind in ("hit", "bounce"):
        r = evaluate_hits(
            found.loc[found["kind"] == kind, "t"].to_numpy(dtype=np.float64),
            events.loc[events["kind"] == kind, "t"].to_numpy(dtype=np.float64),
            tolerance,
        )
        out[kind] = (r["tp"], r["fp"], r["fn"])
    return out


def f1_of(tp: int, fp: int, fn: int) -> dict[str, float]:
    """Precision, recall and F1 of summed counts (1.0 where a ratio has nothing to count)."""
    p = tp / (tp + fp) if tp + fp else 1.0
    r = tp / (tp + fn) if tp + fn else 1.0
    return {"precision": p, "recall": r, "f1": 2 * p * r / (p + r) if p + r else 0.0}


def fit_ball_events(
    tracks: Sequence,
    config: BallEventConfig | None = None,
    seed: int = 0,
    validation_every: int = 8,
    hidden: tuple[int, ...] = (64, 32),
    progress=None,
) -> tuple[BallEventModel, dict]:
    """Train a model on labelled ``tracks`` (each with ``t``, ``uv``, ``width``, ``height`` and
    ``events``, as `synth.event_tracks.EventTrack`). Every ``validation_every``-th track is held
    out and scored (``info["validation"]``: hit and bounce precision, recall and F1 within
    ``config.match_s``); 0 holds none out. ``progress(done, total)`` after each track's
    candidates."""
    config = config or BallEventConfig()
    if validation_every < 0 or validation_every == 1:
        raise ValueError(f"validation_every must be 0 or >= 2, got {validation_every}")
    train_f, train_l, held = [], [], []
    for k, tr in enumerate(tracks):
        if validation_every and k % validation_every == validation_every - 1:
            held.append(tr)
        else:
            feats, labels = training_candidates(tr.t, tr.uv, tr.height, tr.width, tr.events, config)
            train_f.append(feats)
            train_l.append(labels)
        if progress is not None:
            progress(k + 1, len(tracks))
    if not train_f:
        raise ValueError("no training tracks")
    features, labels = np.concatenate(train_f), np.concatenate(train_l)
    model = BallEventModel.fit(features, labels, config, seed=seed, hidden=hidden)
    per_class = np.bincount(labels, minlength=len(CLASSES)).tolist()
    info: dict = {
        "tracks": len(train_f),
        "candidates": int(len(labels)),
        "candidates_per_class": dict(zip(CLASSES, per_class, strict=True)),
    }
    if held:
        totals = {"hit": [0, 0, 0], "bounce": [0, 0, 0]}
        for tr in held:
            found = model.find_events(tr.t, tr.uv, tr.height, tr.width)
            for kind, counts in score_events(found, tr.events, config.match_s).items():
                totals[kind] = [a + b for a, b in zip(totals[kind], counts, strict=True)]
        info["validation"] = {
            "tracks": len(held),
            **{k: {**f1_of(*c), "tp": c[0], "fp": c[1], "fn": c[2]} for k, c in totals.items()},
        }
    return model, info


class BallEventModel:
    """The candidate classifier: an MLP over the standardised `INPUTS` of each candidate's
    `FEATURES`, three `CLASSES`."""

    def __init__(
        self,
        mean: FloatArray,
        std: FloatArray,
        weights: Sequence[FloatArray],
        biases: Sequence[FloatArray],
        config: BallEventConfig | None = None,
    ) -> None:
        self.mean = np.asarray(mean, dtype=np.float64)
        self.std = np.asarray(std, dtype=np.float64)
        self.weights = [np.asarray(w, dtype=np.float64) for w in weights]
        self.biases = [np.asarray(b, dtype=np.float64) for b in biases]
        self.config = config or BallEventConfig()
        if self.mean.shape != (len(INPUTS),) or self.std.shape != (len(INPUTS),):
            raise ValueError(f"mean and std must be ({len(INPUTS)},)")
        if not self.weights or self.weights[0].shape[0] != len(INPUTS):
            raise ValueError(f"the first layer must take {len(INPUTS)} inputs")
        if self.weights[-1].shape[1] != len(CLASSES):
            raise ValueError(f"the last layer must give {len(CLASSES)} classes")

    @classmethod
    def fit(
        cls,
        features: FloatArray,
        labels: NDArray[np.int64],
        config: BallEventConfig | None = None,
        seed: int = 0,
        hidden: tuple[int, ...] = (64, 32),
    ) -> BallEventModel:
        """Train on candidate ``features`` (K, D) with class ``labels`` (K,)."""
        from sklearn.neural_network import MLPClassifier

        features = np.asarray(features, dtype=np.float64)
        labels = np.asarray(labels)
        if features.ndim != 2 or features.shape[1] != len(FEATURES) or len(labels) != len(features):
            raise ValueError(f"features must be (K, {len(FEATURES)}) with K labels")
        present = set(np.unique(labels).tolist())
        if present != set(range(len(CLASSES))):
            raise ValueError(f"training needs candidates of every class {CLASSES}, got {present}")
        x = features[:, _INPUT_COLUMNS]
        mean, std = x.mean(axis=0), x.std(axis=0) + 1e-9
        clf = MLPClassifier(
            hidden_layer_sizes=hidden,
            alpha=1e-3,
            max_iter=400,
            early_stopping=True,
            random_state=seed,
        )
        clf.fit((x - mean) / std, labels)
        return cls(mean, std, clf.coefs_, clf.intercepts_, config)

    def probabilities(self, features: FloatArray) -> FloatArray:
        """P of each class (K, 3) for candidate ``features`` (K, D)."""
        x = (np.asarray(features, dtype=np.float64)[:, _INPUT_COLUMNS] - self.mean) / self.std
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            x = np.maximum(x @ w + b, 0.0)
        z = x @ self.weights[-1] + self.biases[-1]
        z -= z.max(axis=1, keepdims=True)
        e = np.exp(z)
        return e / e.sum(axis=1, keepdims=True)

    def find_events(
        self, t: FloatArray, uv: FloatArray, height: float, width: float
    ) -> pd.DataFrame:
        """Hits and bounces of one track: columns ``t``, ``kind``, ``u``, ``v``, ``p_hit``,
        ``p_bounce``, in time order. ``t`` (N,) seconds, ``uv`` (N, 2) NaN where no ball."""
        cfg = self.config
        times, where, feats = candidate_events(t, uv, height, width, cfg)
        columns = ["t", "kind", "u", "v", "p_hit", "p_bounce"]
        if not len(times):
            return pd.DataFrame(
                {c: pd.Series(dtype=object if c == "kind" else float) for c in columns}
            )
        p = self.probabilities(feats)
        kind = np.asarray(CLASSES, dtype=object)[np.argmax(p, axis=1)]
        kind[kind == "hit"] = "none"
        kind[p[:, 1] >= cfg.min_hit_p] = "hit"
        # Of hits closer than min_hit_gap_s, the likelier stays.
        for k in np.argsort(-p[:, 1]):
            if kind[k] != "hit":
                continue
            close = (np.abs(times - times[k]) < cfg.min_hit_gap_s) & (kind == "hit")
            close[k] = False
            kind[close] = "none"
        keep = kind != "none"
        return pd.DataFrame(
            {
                "t": times[keep],
                "kind": kind[keep],
                "u": where[keep, 0],
                "v": where[keep, 1],
                "p_hit": p[keep, 1],
                "p_bounce": p[keep, 2],
            }
        )

    def save(self, path: str | os.PathLike) -> Path:
        """Write the model to ``path`` (safetensors), atomically."""
        tensors = {"mean": self.mean, "std": self.std}
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            tensors[f"w{k}"], tensors[f"b{k}"] = w, b
        meta = {
            "format": MODEL_FORMAT,
            "version": str(MODEL_VERSION),
            "features": json.dumps(list(INPUTS)),
            "config": json.dumps(asdict(self.config)),
            "layers": str(len(self.weights)),
        }
        return write_safetensors(path, tensors, meta)

    @classmethod
    def load(cls, path: str | os.PathLike) -> BallEventModel:
        """Read a model written by :meth:`save`; a wrong or damaged file is a UserError."""
        what = "ball event model"
        tensors, meta = read_safetensors(
            path, what=what, format=MODEL_FORMAT, version=MODEL_VERSION
        )
        if metadata_json(path, meta, "features", what=what, default=[]) != list(INPUTS):
            raise UserError(f"{path}: made with other features; train it again")
        config = metadata_json(path, meta, "config", what=what)
        try:
            n = int(meta["layers"])
            return cls(
                tensors["mean"],
                tensors["std"],
                [tensors[f"w{k}"] for k in range(n)],
                [tensors[f"b{k}"] for k in range(n)],
                BallEventConfig(**config),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(f"{path}: corrupt {what} ({exc})") from exc


def read_action_track(path: str | os.PathLike) -> tuple[NDArray[np.int64], FloatArray, NDArray]:
    """A labelled ball track in the per-frame JSON layout ``{frame: {"x", "y", "visible",
    "action"}}`` (action ``air``, ``hit`` or ``bounce``; the shared Roland-Garros points):
    frames (N,) from the first to the last key, pixels (N, 2) (NaN where not visible, and at
    labelled frames whose position was interpolated by the labeller rather than tracked:
    non-integer pixels), and actions (N,) as strings (``air`` for missing frames)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        keys = sorted(int(k) for k in data)
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: not a ball action track ({exc})") from exc
    if not keys:
        raise UserError(f"{path}: no frames")
    frames = np.arange(keys[0], keys[-1] + 1)
    uv = np.full((len(frames), 2), np.nan)
    actions = np.full(len(frames), "air", dtype=object)
    for k in keys:
        row = data[str(k)]
        try:
            x, y, action = row.get("x"), row.get("y"), row.get("action", "air")
        except AttributeError as exc:
            raise UserError(f"{path}: frame {k} is not an object") from exc
        if action not in ("air", "hit", "bounce"):
            raise UserError(f"{path}: frame {k} has unknown action {action!r}")
        actions[k - keys[0]] = action
        tracked = action == "air" or (float(x).is_integer() and float(y).is_integer())
        if row.get("visible") and x is not None and y is not None and tracked:
            uv[k - keys[0]] = (float(x), float(y))
    return frames, uv, actions
