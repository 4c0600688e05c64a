"""Learning windows cut from the episodes of a dataset, their split, and their normalisation.

A window is one training example for a planner, taken at every frame ``i`` of an episode:

- the **condition**: ``n_ball`` (32) ball positions in the canonical image (pixels), either
  the ``n_ball`` frames up to and including ``i`` (``condition="pre"``: what has been seen) or
  the ``n_ball`` frames from ``i`` on (``"post"``: the ball's future, which at run time comes
  from the trajectory prediction), plus the chair's position at ``i`` in canonical pixels
  (both actions: the condition always lives in image space);
- the **target**: the chair's positions at frames ``i + 1 .. i + n_chair`` (18), in canonical
  pixels (``action="image"``) or court metres (``action="task"``: ``player_x, player_y``).

Missing samples. A ball sample counts when the frame says ``ball_visible`` and its canonical
pixel is finite; a chair sample when its canonical pixel (and, for ``"task"``, its court
position) is finite. Gaps inside an episode are filled by linear interpolation in frame
number, and samples before the first or after the last good one hold that edge value.
Windows that reach past an episode's ends are padded by repeating the episode's first (pre)
or last (post, target) value. Every array is therefore NaN-free, and the masks say which
samples are real: ``ball_mask`` / ``target_mask`` are True for a measured sample inside the
episode and False for a padded or interpolated one. An episode without a single good ball or
chair sample gives no windows, and an episode's last frame gives none (it has no future).

Splits are by episode, never by frame, because windows of one episode overlap and would leak
between training and test. :class:`Normalizer` maps each coordinate's training min/max to
[-1, 1]; :class:`WindowNormalizer` holds one for the ball, the chair and the target, is fitted
on the training split only, and is saved with the model (``to_dict`` / ``from_dict``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from courtnav.data.dataset import Dataset

__all__ = [
    "ACTIONS",
    "CONDITIONS",
    "Normalizer",
    "WindowConfig",
    "WindowNormalizer",
    "WindowSet",
    "make_windows",
    "split_by_episode",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

CONDITIONS: tuple[str, ...] = ("pre", "post")
ACTIONS: tuple[str, ...] = ("image", "task")


def _count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class WindowConfig:
    """What a window holds: the ball ``condition`` ("pre" | "post"), the ``action`` space of
    the target ("image" canonical pixels | "task" court metres), and the window lengths."""

    condition: str = "post"
    action: str = "image"
    n_ball: int = 32
    n_chair: int = 18

    def __post_init__(self) -> None:
        if self.condition not in CONDITIONS:
            raise ValueError(f"condition must be one of {CONDITIONS}, got {self.condition!r}")
        if self.action not in ACTIONS:
            raise ValueError(f"action must be one of {ACTIONS}, got {self.action!r}")
        object.__setattr__(self, "n_ball", _count("n_ball", self.n_ball))
        object.__setattr__(self, "n_chair", _count("n_chair", self.n_chair))

    def to_dict(self) -> dict[str, Any]:
        return {
            "condition": self.condition,
            "action": self.action,
            "n_ball": self.n_ball,
            "n_chair": self.n_chair,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> WindowConfig:
        """Inverse of :meth:`to_dict`; ValueError for unknown or bad fields."""
        if not isinstance(data, Mapping):
            raise ValueError(f"window config must be an object, got {type(data).__name__}")
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"window config has unknown fields {sorted(unknown)}")
        return cls(**data)


def _array(name: str, value: ArrayLike, shape: tuple[int | None, ...], dtype: Any) -> NDArray:
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim != len(shape) or any(
        s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
    ):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    return arr


@dataclass(frozen=True, eq=False)
class WindowSet:
    """``N`` windows (see the module docstring).

    ``ball (N, n_ball, 2)`` canonical pixels, ``ball_mask (N, n_ball)``, ``chair (N, 2)``
    canonical pixels, ``target (N, n_chair, 2)`` (pixels or metres by ``config.action``),
    ``target_mask (N, n_chair)``, ``episode_id (N,)`` str, ``frame (N,)`` int64 (the window's
    current frame), ``fps`` the frame rate (one window step), ``canonical_P (3, 4)`` the
    canonical camera the pixels belong to.
    """

    config: WindowConfig
    ball: FloatArray
    ball_mask: BoolArray
    chair: FloatArray
    target: FloatArray
    target_mask: BoolArray
    episode_id: NDArray[np.str_]
    frame: NDArray[np.int64]
    fps: float
    canonical_P: FloatArray = field(repr=False)

    def __post_init__(self) -> None:
        c = self.config
        ball = _array("ball", self.ball, (None, c.n_ball, 2), np.float64)
        n = len(ball)
        arrays = {
            "ball": ball,
            "ball_mask": _array("ball_mask", self.ball_mask, (n, c.n_ball), bool),
            "chair": _array("chair", self.chair, (n, 2), np.float64),
            "target": _array("target", self.target, (n, c.n_chair, 2), np.float64),
            "target_mask": _array("target_mask", self.target_mask, (n, c.n_chair), bool),
            "episode_id": _array("episode_id", self.episode_id, (n,), str),
            "frame": _array("frame", self.frame, (n,), np.int64),
            "canonical_P": _array("canonical_P", self.canonical_P, (3, 4), np.float64),
        }
        for name in ("ball", "chair", "target", "canonical_P"):
            if not np.isfinite(arrays[name]).all():
                raise ValueError(f"{name} holds NaN or infinite values")
        fps = float(self.fps)
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a positive number, got {self.fps!r}")
        for name, arr in arrays.items():
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "fps", fps)

    def __len__(self) -> int:
        return len(self.ball)

    @property
    def canonical_H(self) -> FloatArray:
        """(3, 3) ground homography of the canonical camera, court -> canonical pixels."""
        return self.canonical_P[:, [0, 1, 3]]

    @property
    def episodes(self) -> list[str]:
        """The distinct episode ids, in order of first appearance."""
        return list(dict.fromkeys(self.episode_id.tolist()))

    def take(self, index: ArrayLike) -> WindowSet:
        """The windows at ``index`` (integer indices or a boolean mask of length N)."""
        idx = np.asarray(index)
        if idx.dtype == bool and idx.shape != (len(self),):
            raise ValueError(f"index mask must have shape ({len(self)},), got {idx.shape}")
        return WindowSet(
            config=self.config,
            ball=self.ball[idx],
            ball_mask=self.ball_mask[idx],
            chair=self.chair[idx],
            target=self.target[idx],
            target_mask=self.target_mask[idx],
            episode_id=self.episode_id[idx],
            frame=self.frame[idx],
            fps=self.fps,
            canonical_P=self.canonical_P,
        )

    def of_episodes(self, episode_ids: Sequence[str]) -> WindowSet:
        """The windows of the given episodes, in their original order."""
        return self.take(np.isin(self.episode_id, np.asarray(list(episode_ids), dtype=str)))


# --- cutting windows -------------------------------------------------------------------------


def _fill(frame: NDArray[np.int64], values: FloatArray, ok: BoolArray) -> FloatArray:
    """``values (L, D)`` with the rows where ``ok`` is False interpolated linearly in frame
    number between good rows, and held at the edge value outside them."""
    good = frame[ok].astype(np.float64)
    return np.column_stack(
        [np.interp(frame.astype(np.float64), good, values[ok, d]) for d in range(values.shape[1])]
    )


def _gather(
    values: FloatArray, ok: BoolArray, index: NDArray[np.int64]
) -> tuple[FloatArray, BoolArray]:
    """``values[index]`` with indices outside ``[0, L)`` clamped to the edge (the padding),
    and the mask of real samples: inside the episode and measured."""
    inside = (index >= 0) & (index < len(values))
    clamped = np.clip(index, 0, len(values) - 1)
    return values[clamped], inside & ok[clamped]


def _fps(dataset: Dataset, video_ids: set[str]) -> float:
    rates = {s.fps for s in dataset.manifest.sources if s.video_id in video_ids}
    if len(rates) > 1:
        raise ValueError(
            f"the dataset's videos have different frame rates {sorted(rates)}: one window "
            "step must be one frame period, so make windows per frame rate"
        )
    if rates:
        return rates.pop()
    t = np.sort(dataset.frames["t"].to_numpy(dtype=np.float64))
    steps = np.diff(t)
    steps = steps[steps > 0]
    if not len(steps):
        raise ValueError("cannot tell the frame rate: no sources and fewer than two frame times")
    return float(1.0 / np.median(steps))


def make_windows(dataset: Dataset, config: WindowConfig) -> WindowSet:
    """Every window of every usable episode of ``dataset`` (see the module docstring).

    Windows come in episode order (``dataset.episodes``) then frame order. Raises ValueError
    when no episode gives a window.
    """
    if not isinstance(config, WindowConfig):
        raise ValueError(f"config must be a WindowConfig, got {type(config).__name__}")
    nb, nc = config.n_ball, config.n_chair
    ball_off = np.arange(-nb + 1, 1) if config.condition == "pre" else np.arange(nb)
    chair_off = np.arange(1, nc + 1)
    frames = dataset.frames.sort_values(["episode_id", "frame"], kind="stable")
    groups = dict(tuple(frames.groupby("episode_id", sort=False)))
    parts: dict[str, list[NDArray]] = {
        k: [] for k in ("ball", "ball_mask", "chair", "target", "target_mask", "eid", "frame")
    }
    used_videos: set[str] = set()
    for eid, video_id in zip(
        dataset.episodes["episode_id"], dataset.episodes["video_id"], strict=True
    ):
        g = groups.get(eid)
        if g is None or len(g) < 2:
            continue
        frame = g["frame"].to_numpy(dtype=np.int64)
        ball = g[["ball_uc", "ball_vc"]].to_numpy(dtype=np.float64)
        ball_ok = g["ball_visible"].to_numpy(dtype=bool) & np.isfinite(ball).all(axis=1)
        chair = g[["player_uc", "player_vc"]].to_numpy(dtype=np.float64)
        chair_ok = np.isfinite(chair).all(axis=1)
        if config.action == "task":
            goal = g[["player_x", "player_y"]].to_numpy(dtype=np.float64)
            goal_ok = chair_ok & np.isfinite(goal).all(axis=1)
        else:
            goal, goal_ok = chair, chair_ok
        if not (ball_ok.any() and chair_ok.any() and goal_ok.any()):
            continue
        ball, chair = _fill(frame, ball, ball_ok), _fill(frame, chair, chair_ok)
        goal = chair if config.action == "image" else _fill(frame, goal, goal_ok)

        now = np.arange(len(g) - 1)  # the last frame has no future to learn
        b, bm = _gather(ball, ball_ok, now[:, None] + ball_off)
        t, tm = _gather(goal, goal_ok, now[:, None] + chair_off)
        parts["ball"].append(b)
        parts["ball_mask"].append(bm)
        parts["chair"].append(chair[now])
        parts["target"].append(t)
        parts["target_mask"].append(tm)
        parts["eid"].append(np.full(len(now), eid, dtype=object))
        parts["frame"].append(frame[now])
        used_videos.add(str(video_id))
    if not parts["ball"]:
        raise ValueError(
            f"no windows in {dataset.path} ({dataset.mode}): no episode has two frames with a "
            "ball and a chair"
        )
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    return WindowSet(
        config=config,
        ball=cat["ball"],
        ball_mask=cat["ball_mask"],
        chair=cat["chair"],
        target=cat["target"],
        target_mask=cat["target_mask"],
        episode_id=cat["eid"].astype(str),
        frame=cat["frame"],
        fps=_fps(dataset, used_videos),
        canonical_P=dataset.manifest.canonical_P,
    )


def _split_counts(n: int, fractions: tuple[float, ...]) -> list[int]:
    """Largest-remainder counts of ``n`` items; every nonzero fraction gets at least one item
    while there are enough to go round."""
    exact = [f * n for f in fractions]
    counts = [math.floor(e) for e in exact]
    for i in sorted(range(len(exact)), key=lambda i: counts[i] - exact[i])[: n - sum(counts)]:
        counts[i] += 1
    for i, f in enumerate(fractions):
        if f > 0 and counts[i] == 0:
            donor = max(range(len(counts)), key=lambda j: counts[j])
            if counts[donor] > 1:
                counts[donor] -= 1
                counts[i] += 1
    return counts


def split_by_episode(
    windows: WindowSet,
    fractions: tuple[float, float, float] = (0.7, 0.15, 0.15),
    seed: int | np.random.Generator = 0,
) -> tuple[WindowSet, WindowSet, WindowSet]:
    """Split ``windows`` into (train, val, test) by episode, never by frame.

    Episodes are shuffled with ``seed`` and dealt out by ``fractions`` (summing to 1) by
    count of episodes; each nonzero fraction gets at least one episode when there are enough.
    """
    fr = tuple(float(f) for f in fractions)
    if len(fr) != 3 or any(not math.isfinite(f) or f < 0 for f in fr):
        raise ValueError(f"fractions must be three non-negative numbers, got {fractions!r}")
    if abs(sum(fr) - 1.0) > 1e-6:
        raise ValueError(f"fractions must sum to 1, got {sum(fr)}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    ids = sorted(windows.episodes)  # sorted first: the split depends on the seed alone
    order = [ids[i] for i in rng.permutation(len(ids))]
    n_train, n_val, _ = _split_counts(len(ids), fr)
    groups = (order[:n_train], order[n_train : n_train + n_val], order[n_train + n_val :])
    train, val, test = (windows.of_episodes(g) for g in groups)
    return train, val, test


# --- normalisation ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Normalizer:
    """Per-coordinate affine map of ``[low, high]`` onto ``[-1, 1]``; ``low``, ``high`` (D,)."""

    low: FloatArray
    high: FloatArray

    def __post_init__(self) -> None:
        low = np.array(self.low, dtype=np.float64).reshape(-1)
        high = np.array(self.high, dtype=np.float64).reshape(-1)
        if low.shape != high.shape or not len(low):
            raise ValueError(
                f"low and high must be equal-length vectors, got {low.shape}, {high.shape}"
            )
        if not (np.isfinite(low).all() and np.isfinite(high).all()) or (high <= low).any():
            raise ValueError(f"need finite low < high per coordinate, got {low} and {high}")
        low.flags.writeable = False
        high.flags.writeable = False
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    @classmethod
    def fit(cls, x: ArrayLike) -> Normalizer:
        """Fit to the min/max of ``x (..., D)``; a constant coordinate gets a unit range
        centred on its value, so it maps to 0 rather than dividing by zero."""
        arr = np.asarray(x, dtype=np.float64)
        if arr.ndim < 1 or arr.size == 0:
            raise ValueError(f"x must be a non-empty (..., D) array, got shape {arr.shape}")
        flat = arr.reshape(-1, arr.shape[-1])
        if not np.isfinite(flat).all():
            raise ValueError("x holds NaN or infinite values")
        low, high = flat.min(axis=0), flat.max(axis=0)
        flat_axis = high - low < 1e-9 * np.maximum(1.0, np.abs(high))
        low = np.where(flat_axis, low - 0.5, low)
        high = np.where(flat_axis, high + 0.5, high)
        return cls(low, high)

    def _check(self, x: ArrayLike) -> FloatArray:
        arr = np.asarray(x, dtype=np.float64)
        if arr.ndim < 1 or arr.shape[-1] != len(self.low):
            raise ValueError(f"x must have shape (..., {len(self.low)}), got {arr.shape}")
        return arr

    def transform(self, x: ArrayLike) -> FloatArray:
        """``x (..., D)`` mapped to the normalised space."""
        return 2.0 * (self._check(x) - self.low) / (self.high - self.low) - 1.0

    def inverse(self, y: ArrayLike) -> FloatArray:
        """Inverse of :meth:`transform`."""
        return (self._check(y) + 1.0) * 0.5 * (self.high - self.low) + self.low

    def to_dict(self) -> dict[str, list[float]]:
        return {"low": self.low.tolist(), "high": self.high.tolist()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Normalizer:
        if not isinstance(data, Mapping) or not {"low", "high"} <= set(data):
            raise ValueError("a normalizer must be an object with 'low' and 'high'")
        return cls(np.asarray(data["low"], float), np.asarray(data["high"], float))


@dataclass(frozen=True, eq=False)
class WindowNormalizer:
    """The three normalisers a policy needs: ball pixels, chair pixels, target (D = 2 each)."""

    ball: Normalizer
    chair: Normalizer
    target: Normalizer

    @classmethod
    def fit(cls, windows: WindowSet) -> WindowNormalizer:
        """Fit on ``windows`` (the training split). Padded and interpolated samples are
        copies of or between real ones, so they do not move the min/max."""
        if not len(windows):
            raise ValueError("windows is empty: nothing to fit a normaliser on")
        return cls(
            Normalizer.fit(windows.ball),
            Normalizer.fit(windows.chair),
            Normalizer.fit(windows.target),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "ball": self.ball.to_dict(),
            "chair": self.chair.to_dict(),
            "target": self.target.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> WindowNormalizer:
        if not isinstance(data, Mapping) or not {"ball", "chair", "target"} <= set(data):
            raise ValueError("a window normalizer must hold 'ball', 'chair' and 'target'")
        return cls(*(Normalizer.from_dict(data[k]) for k in ("ball", "chair", "target")))
