"""Rally context for the audio hit detector: each candidate hit rescored by the sound around it.

The window classifier (`extract.hits`) hears 100 ms. In that time a soft far-side hit at the
crowd's level and a bright bounce near the microphone sound much the same, and these two are
nearly all of its misses and false alarms. The rally tells them apart: hits and bounces come
in turn (a hit, its bounce some 0.4-1 s later, the other player's hit a few tenths after
that), so what was heard in the seconds before and after a candidate says what it is.

Candidates are the peaks of the classifier's frame probabilities above
`ContextConfig.candidate_threshold` (one per `nms_s`), far below the threshold a plain
detector needs. Each gets `feature_dim` numbers: its own P(hit) and attack strength (dB);
for every bin of `bin_edges_s` around it except the one holding it, the largest P(hit) and
the largest attack (relative to the candidate's) in that bin; the median attack over the
whole span, relative to the candidate's (how far it stands over the crowd); and, for the two
nearest strong candidates (P over `strong_threshold`) before it and the two after it, how
far away each is (s) and its P (the rally's tempo, which the bins blur). A missing
neighbour is as far as the span reaches, with P 0.

What lies beyond the frames the classifier scored (a track's ends, where its window does not
fit) is unknown, not quiet: a bin wholly out there, and a neighbour that was not found where
the span reaches past the end, are NaN, and NaN counts as the training mean (it adds nothing
to the score). A broadcast clip of a few seconds is mostly such edges, and an edge read as
silence (P 0, and an attack far under the candidate's) or read from the first frames' attack
(the rise from the zero padding, some 45 dB) turned down real hits that the classifier was
sure of.

A logistic regression (scikit-learn) on the z-scored features gives each candidate's
probability of being a hit; a candidate at or over `threshold` is one. Its weights are few
and the model plain on purpose: the training rallies are synthetic, and a small linear model
learns the rhythm (how strong the neighbouring sounds are, and when) without room to learn
the renderer's finer habits. The features look only at the classifier's output and attack
strengths, so a context fitted for one classifier belongs with that classifier: it is saved
in the same model file (`HitDetector.save`).

The rhythm it learns is the simulator's (wheelchair tennis, some 2 s from hit to hit), and a
broadcast's may not be (1.25 s in the shared ATP clips), so the context does not overrule the
classifier where that is sure: a candidate whose own P(hit) is at least `sure_threshold`
scores at least that P (`RallyContext.score`). On the synthetic tracks this costs little
(a few bounces the context would have turned down); on the shared ATP clips it keeps hits of
P 0.98-1.0 that the simulator's rhythm took for bounces (docs/results.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

__all__ = [
    "ContextConfig",
    "RallyContext",
    "candidate_peaks",
    "context_features",
    "track_candidates",
]

_NEIGHBOURS = 2  # strong neighbours on each side


@dataclass(frozen=True)
class ContextConfig:
    """Which peaks are candidates and what around each is looked at.

    `bin_edges_s` (ascending, seconds relative to the candidate) must have one bin that
    holds 0: that bin is the candidate's own sound and is left out. The defaults were chosen
    on synthetic tuning matches (seeds 6001-6003; docs/results.md): bins that widen away
    from the candidate over +-2.4 s, a little more than the time between two hits.
    `nms_s` is a sound's length, not a frame's: a real hit rings for 100-200 ms in a hall
    or stadium, and its P(hit) can peak twice in that time; at 0.1 s the second peak was a
    candidate of its own, which the first one's context read as a neighbouring sound.
    `sure_threshold` (None: off) is the window P(hit) at which a candidate is kept whatever
    its context says. At 0.98 it costs about 0.001 of the cross-validated F1 on the
    synthetic tracks (two training seeds); 0.95 cost 0.005-0.006 and found one real hit
    more (docs/results.md).
    """

    candidate_threshold: float = 0.05
    nms_s: float = 0.25
    bin_edges_s: tuple[float, ...] = (
        -2.4, -1.8, -1.4, -1.0, -0.7, -0.45, -0.25, -0.1,
        0.1, 0.25, 0.45, 0.7, 1.0, 1.4, 1.8, 2.4,
    )  # fmt: skip
    strong_threshold: float = 0.3
    threshold: float = 0.5
    regularisation: float = 0.1
    sure_threshold: float | None = 0.98

    def __post_init__(self) -> None:
        owner = "ContextConfig"
        object.__setattr__(self, "bin_edges_s", tuple(float(e) for e in self.bin_edges_s))
        if not (
            isinstance(self.candidate_threshold, int | float)
            and 0.0 < self.candidate_threshold < 1.0
        ):
            raise ValueError(
                f"{owner}.candidate_threshold must be in (0, 1), got {self.candidate_threshold!r}"
            )
        for name in ("threshold", "strong_threshold"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 < value < 1.0):
                raise ValueError(f"{owner}.{name} must be in (0, 1), got {value!r}")
        sure = self.sure_threshold
        if sure is not None and not (
            isinstance(sure, int | float) and not isinstance(sure, bool) and 0.0 < sure <= 1.0
        ):
            raise ValueError(f"{owner}.sure_threshold must be in (0, 1] or None, got {sure!r}")
        for name in ("nms_s", "regularisation"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{owner}.{name} must be a finite number > 0, got {value!r}")
        edges = np.asarray(self.bin_edges_s)
        if edges.size < 3 or not np.all(np.isfinite(edges)) or np.any(np.diff(edges) <= 0):
            raise ValueError(
                f"{owner}.bin_edges_s must be at least 3 ascending finite times, got "
                f"{self.bin_edges_s}"
            )
        if not edges[0] < 0.0 < edges[-1] or np.any(edges == 0.0):
            raise ValueError(
                f"{owner}.bin_edges_s must have one bin holding 0 (the candidate's own), got "
                f"{self.bin_edges_s}"
            )

    @property
    def own_bin(self) -> int:
        """Index of the bin that holds the candidate."""
        return int(np.searchsorted(np.asarray(self.bin_edges_s), 0.0)) - 1

    @property
    def feature_dim(self) -> int:
        """Features per candidate: own P and attack, two per other bin, the median attack,
        two per strong neighbour (two before, two after)."""
        return 2 + 2 * (len(self.bin_edges_s) - 2) + 1 + 2 * 2 * _NEIGHBOURS


def _step(times: np.ndarray) -> float:
    return float(np.median(np.diff(times))) if len(times) > 1 else 1.0


def candidate_peaks(times: np.ndarray, p: np.ndarray, config: ContextConfig) -> np.ndarray:
    """Frame indices `(K,)` ascending of the peaks of `p` `(T,)` at `times` `(T,)` over
    `config.candidate_threshold`, at most one per `config.nms_s` (the highest)."""
    times = np.asarray(times, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    if times.ndim != 1 or times.shape != p.shape:
        raise ValueError(f"times and p must be matching (T,) arrays, got {times.shape}, {p.shape}")
    if len(p) < 3:
        return np.zeros(0, dtype=np.int64)
    peaks, _ = signal.find_peaks(
        np.concatenate([[0.0], p, [0.0]]),
        height=config.candidate_threshold,
        distance=max(1, int(round(config.nms_s / _step(times)))),
    )
    return (peaks - 1).astype(np.int64)


def context_features(
    times: np.ndarray,
    p: np.ndarray,
    attack: np.ndarray,
    peaks: np.ndarray,
    config: ContextConfig,
    scored: np.ndarray | None = None,
) -> np.ndarray:
    """The context of each candidate: `(K, config.feature_dim)` float64, NaN where unknown.

    `times`, `p` and `attack` `(T,)` are a track's frame times, P(hit) and attack strength
    (dB); `peaks` `(K,)` are frame indices (`candidate_peaks`). `scored` `(T,)` bool marks
    the frames the classifier scored (one run of frames; default all): the bins look at those
    alone, and what lies outside them is unknown.
    """
    times = np.asarray(times, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    attack = np.asarray(attack, dtype=np.float64)
    peaks = np.asarray(peaks, dtype=np.int64).reshape(-1)
    if not (times.ndim == 1 and times.shape == p.shape == attack.shape):
        raise ValueError(
            f"times, p and attack must be matching (T,) arrays, got {times.shape}, {p.shape}, "
            f"{attack.shape}"
        )
    first, end = 0, len(p)
    if scored is not None:
        scored = np.asarray(scored, dtype=bool)
        if scored.shape != p.shape:
            raise ValueError(f"scored must be {p.shape} like p, got {scored.shape}")
        inside = np.flatnonzero(scored)
        first, end = (int(inside[0]), int(inside[-1]) + 1) if inside.size else (0, 0)
    if peaks.size and (peaks.min() < first or peaks.max() >= end):
        raise ValueError(f"peaks must index the scored frames ({first}..{end - 1})")
    out = np.full((len(peaks), config.feature_dim), np.nan)
    if not len(peaks):
        return out
    offsets = np.round(np.asarray(config.bin_edges_s) / _step(times)).astype(np.int64)
    own = config.own_bin
    strong = peaks[p[peaks] >= config.strong_threshold]
    span = max(-config.bin_edges_s[0], config.bin_edges_s[-1])
    for row, k in enumerate(peaks):
        bounds = np.clip(k + offsets, first, end)
        values = [p[k], attack[k]]
        for b in range(len(offsets) - 1):
            if b == own:
                continue
            lo, hi = bounds[b], bounds[b + 1]
            if hi > lo:
                values += [p[lo:hi].max(), attack[lo:hi].max() - attack[k]]
            else:
                values += [np.nan, np.nan]
        values.append(np.median(attack[bounds[0] : bounds[-1]]) - attack[k])
        dt = times[strong] - times[k]
        for side in (-1.0, 1.0):
            # Beyond the candidate's own sound (its nms span), within the bins' reach.
            near = (side * dt > config.nms_s) & (side * dt <= span)
            order = np.argsort(np.abs(dt[near]))[:_NEIGHBOURS]
            found = [(abs(dt[near][j]), p[strong][near][j]) for j in order]
            reach = times[k] - times[first] if side < 0 else times[end - 1] - times[k]
            missing = (span, 0.0) if reach >= span else (np.nan, np.nan)
            for gap, q in found + [missing] * (_NEIGHBOURS - len(found)):
                values += [gap, q]
        out[row] = values
    return out


def track_candidates(
    times: np.ndarray,
    p: np.ndarray,
    attack: np.ndarray,
    config: ContextConfig,
    scored: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A track's candidates within its `scored` frames (default all) and their context:
    `(peaks (K,), features (K, config.feature_dim))`."""
    peaks = candidate_peaks(times, p, config)
    if scored is not None and peaks.size:
        peaks = peaks[np.asarray(scored, dtype=bool)[peaks]]
    return peaks, context_features(times, p, attack, peaks, config, scored)


class RallyContext:
    """A fitted context model: z-scoring `(F,)`, logistic weights `(F,)` and bias."""

    def __init__(
        self,
        config: ContextConfig,
        mean: np.ndarray,
        std: np.ndarray,
        weight: np.ndarray,
        bias: float,
    ) -> None:
        dim = config.feature_dim
        arrays = {}
        for name, value in (("mean", mean), ("std", std), ("weight", weight)):
            value = np.asarray(value, dtype=np.float64).reshape(-1)
            if value.shape != (dim,) or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be ({dim},) and finite, got {value.shape}")
            arrays[name] = value
        if not np.all(arrays["std"] > 0):
            raise ValueError("std must be > 0")
        if not math.isfinite(float(bias)):
            raise ValueError(f"bias must be finite, got {bias}")
        self.config = config
        self.mean, self.std, self.weight = arrays["mean"], arrays["std"], arrays["weight"]
        self.bias = float(bias)

    @classmethod
    def fit(cls, features: np.ndarray, labels: np.ndarray, config: ContextConfig) -> RallyContext:
        """Fit on candidates' `features` `(K, F)` (NaN: unknown) and `labels` `(K,)` (1 hit,
        0 not).

        Raises ValueError unless both labels are present.
        """
        from sklearn.linear_model import LogisticRegression

        features = np.asarray(features, dtype=np.float64)
        labels = np.asarray(labels).reshape(-1).astype(np.int64)
        if features.ndim != 2 or features.shape != (len(labels), config.feature_dim):
            raise ValueError(
                f"features must be ({len(labels)}, {config.feature_dim}), got {features.shape}"
            )
        if np.any(np.isinf(features)):
            raise ValueError("features hold infinite values")
        if set(np.unique(labels)) != {0, 1}:
            raise ValueError("labels must hold both 0 (not a hit) and 1 (a hit)")
        known = ~np.isnan(features)
        count = known.sum(axis=0)
        filled = np.where(known, features, 0.0)
        # A feature never known in training (every track shorter than the span) keeps mean 0
        # and std 1; its z is then 0 wherever it is unknown.
        mean = filled.sum(axis=0) / np.maximum(count, 1)
        var = (np.where(known, features - mean, 0.0) ** 2).sum(axis=0) / np.maximum(count, 1)
        std = np.where(count > 0, np.maximum(np.sqrt(var), 1e-6), 1.0)
        model = LogisticRegression(C=config.regularisation, max_iter=5000)
        model.fit(cls._z(features, mean, std), labels)
        return cls(config, mean, std, model.coef_[0], float(model.intercept_[0]))

    @staticmethod
    def _z(features: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
        """z-scores `(K, F)`, 0 (the training mean) where a feature is unknown."""
        return np.nan_to_num((features - mean) / std, nan=0.0)

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """The logistic model's P(hit) `(K,)` of candidates' `features` `(K, F)` (NaN:
        unknown), before `sure_threshold` (`score` applies it)."""
        features = np.asarray(features, dtype=np.float64)
        if features.ndim != 2 or features.shape[1] != self.config.feature_dim:
            raise ValueError(
                f"features must be (K, {self.config.feature_dim}), got {features.shape}"
            )
        z = self._z(features, self.mean, self.std) @ self.weight + self.bias
        return 1.0 / (1.0 + np.exp(-np.clip(z, -60.0, 60.0)))

    def keep_sure(self, own_p: np.ndarray, probabilities: np.ndarray) -> np.ndarray:
        """`probabilities` `(K,)` raised to the candidates' own window P(hit) `own_p` `(K,)`
        where that is at least `config.sure_threshold`."""
        own_p = np.asarray(own_p, dtype=np.float64)
        probabilities = np.asarray(probabilities, dtype=np.float64)
        sure = self.config.sure_threshold
        if sure is None:
            return probabilities.copy()
        return np.where(own_p >= sure, np.maximum(probabilities, own_p), probabilities)

    def score(
        self,
        times: np.ndarray,
        p: np.ndarray,
        attack: np.ndarray,
        scored: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """A track's candidates and their P(hit) in context: `(peaks (K,), probabilities
        (K,))`. `scored` `(T,)` bool marks the frames the classifier scored (default all)."""
        peaks, features = track_candidates(times, p, attack, self.config, scored)
        return peaks, self.keep_sure(np.asarray(p)[peaks], self.probabilities(features))

    def arrays(self) -> dict[str, np.ndarray]:
        """The fitted numbers by name (for a model file): mean, std, weight `(F,)`, bias `(1,)`."""
        return {
            "mean": self.mean.copy(),
            "std": self.std.copy(),
            "weight": self.weight.copy(),
            "bias": np.array([self.bias]),
        }

    @classmethod
    def from_arrays(cls, config: ContextConfig, arrays: dict[str, np.ndarray]) -> RallyContext:
        """The inverse of `arrays`; ValueError for missing or malformed entries."""
        missing = {"mean", "std", "weight", "bias"} - set(arrays)
        if missing:
            raise ValueError(f"rally context lacks {sorted(missing)}")
        bias = np.asarray(arrays["bias"], dtype=np.float64).reshape(-1)
        if bias.shape != (1,):
            raise ValueError(f"bias must hold one number, got {bias.shape}")
        n = np.asarray(arrays["weight"]).size
        if n != config.feature_dim:
            raise ValueError(
                f"the rally context was fitted on {n} features per candidate and this version "
                f"computes {config.feature_dim}: fit it again (courtnav hits train)"
            )
        return cls(config, arrays["mean"], arrays["std"], arrays["weight"], float(bias[0]))
