"""Extraction step 1: keep the frames that show match play from the main broadcast camera.

As in the paper, every frame is made small, Gaussian-filtered, turned grey and its intensity
rescaled, and the frames of a video are clustered by Mean Shift with a flat kernel; the
cluster that is match play is kept. The main camera returns to nearly the same view for most of
a broadcast, so its frames pile up into one dense mode, while close-ups, crowd shots, graphics
and replays from other angles are each a different picture.

Per frame (:func:`preprocess`, streaming, 1.2-1.6 ms of CPU at 1280x720 measured on a busy
machine): the frame is
turned grey and area-averaged to ``line_width`` pixels across. At that size a *court-line
test* looks for the painted court: pixels brighter by ``line_threshold`` than both pixels 2
to either side (a line thinner than 4 pixels: wide bright things fail), ``cv2.HoughLinesP``
on them, and four numbers kept: the long near-horizontal segments (baselines, service lines),
the long segments leaning like "/" and like "\\" at 30-80 degrees (the left and right
sidelines seen from behind the court), and a 0/1 *trapezoid* flag: a "/" segment on the left
and a "\\" one on the right that, extended, meet above both (converging in perspective), with a
horizontal segment between them below that apex. A frame with the flag is *court-like*. The
grey frame is then area-resized to ``width x height`` (64x36), blurred with ``blur_sigma``,
and its intensity stretched so that its ``rescale_percentiles`` map to 0 and 1 (clipped),
which makes the clustering blind to exposure. The feature vector is the ``width * height``
pixels followed by the four line numbers: ``feature_dim`` float32 (2308; 1.7 GB for two
hours at 25 fps).

Per video (:func:`fit_predict`):

1. **Sample and reduce.** At most ``sample_size`` frames, evenly spaced in time, are the fit
   sample; PCA to ``pca_components`` dimensions is fitted on it (Mean Shift's bin seeding and
   neighbour searches break down in 2304 dimensions) and applied to every frame.
2. **Bandwidth.** Distances are RMS grey differences per pixel (0..1, in the PCA space), so a
   bandwidth means the same at every frame size. Unless ``bandwidth`` is given it is
   ``estimate_bandwidth(quantile=bandwidth_quantile)`` on the sample (0.1: about the spread
   within one shot), clipped to ``[min_bandwidth, max_bandwidth]`` = [0.15, 0.2]: the floor
   keeps a video that is all match play (its frames differ by 0.01-0.14 RMS as the camera
   pans and zooms) in one cluster; the ceiling keeps the kernel well inside the gap to other
   shots (0.3-0.6 RMS from the main view), which a larger estimate (a broadcast with little
   match play and varied cutaways) would bridge, merging everything into one cluster.
3. **Mean Shift** (scikit-learn, flat kernel, bin seeding) on the sample gives the modes;
   every frame gets the nearest mode, or -1 (an orphan, in no cluster) when that is more
   than ``orphan_factor`` bandwidths away, as a shot that the sample missed would be.
4. **Which cluster is match play.** A cluster is a *candidate* when at least
   ``court_fraction`` of its frames are court-like. The match-play cluster is the candidate
   with the most frames in *long runs* (consecutive frames of the cluster lasting at least
   ``min_segment_s``): the main camera stays on air for whole points and keeps returning to
   the same view, while other court views (replays) are brief and spread over several
   angles. A candidate the main camera *pans into without a cut* is the same shot that Mean
   Shift split off and is kept too: where the sequence passes between it and a kept
   cluster, at least half the passages change by under ``cut_change`` RMS between two
   court-like frames (a cut, or a replay wipe hiding one, does not). Within the kept
   clusters, a run of frames (one cluster, no cut inside: no change over ``cut_change``)
   whose median distance to its mode exceeds
   max(``run_spread_factor`` x the cluster's median distance, ``min_run_radius``) is
   dropped: the main camera's shots are centred on its mode even while it pans, while
   another camera on a similar picture (a reverse-angle replay: a court is symmetric) sits
   to one side of it for a whole shot. Without a candidate nothing is kept: a video with no
   court in it has no match play.
5. **Segments.** On the per-frame keep/drop sequence, any run shorter than ``min_run_s``
   takes the label of its neighbours (shortest runs first, so flicker across a dissolve or a
   wipe goes away); then match-play segments shorter than ``min_segment_s`` are dropped unless
   they are the whole video. Segments are ``(start, end)`` frame ranges, end exclusive.

Limits: a replay shown from the main camera itself (slow motion of the same view) is kept; a
video whose only court view is another camera's (a replay from behind the far baseline) keeps
that view.

What the filter relies on is broadcast grammar, not the renderer's colours: one main camera
on air in long stretches, and a painted court (thin bright converging lines) in its view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray
from sklearn.cluster import MeanShift, estimate_bandwidth
from sklearn.decomposition import PCA
from threadpoolctl import threadpool_limits

N_LINE_FEATURES = 4  # horizontal lines, "/" lines, "\\" lines, trapezoid (0/1)
_LINE_TAU = 2  # px at line_width: a court line is brighter than the pixels 2 px either side
_HORIZONTAL_DEG = 8.0  # |angle| below this: a baseline or service line
_SLANT_DEG = (30.0, 80.0)  # |angle| in this range: a sideline in perspective
_CHUNK = 8192  # frames per block when projecting and assigning, to bound temporary memory


def _number(
    owner: str, name: str, value, lo: float, hi: float = math.inf, lo_open: bool = False
) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")
    if value < lo or (lo_open and value == lo) or value > hi:
        bound = f"({lo}, {hi}]" if lo_open else f"[{lo}, {hi}]"
        raise ValueError(f"{owner}.{name} must lie in {bound}, got {value}")


@dataclass(frozen=True)
class MatchplayConfig:
    """Settings of the matchplay filter. Sizes in pixels, times in seconds, bandwidths as RMS
    grey difference per pixel of the rescaled (0..1) small frames."""

    width: int = 64
    height: int = 36
    blur_sigma: float = 1.0  # px of the small frame
    rescale_percentiles: tuple[float, float] = (1.0, 99.0)
    line_width: int = 160  # working width of the court-line test
    line_threshold: float = 8.0  # grey levels a line pixel beats both neighbours by
    line_min_length: float = 0.15  # shortest Hough segment, share of line_width
    line_votes: int = 15  # Hough accumulator threshold
    line_max_gap: int = 4  # px: dashed-looking lines of a low-contrast court still join
    sample_size: int = 2000  # frames Mean Shift and PCA are fitted on
    pca_components: int = 16
    bandwidth: float | None = None  # None: the estimate, clipped (module docstring, step 2)
    bandwidth_quantile: float = 0.1
    min_bandwidth: float = 0.15
    max_bandwidth: float = 0.2
    orphan_factor: float = 1.5  # bandwidths from the nearest mode beyond which: no cluster
    cut_change: float = 0.05  # consecutive frames changing less than this: no cut between
    run_spread_factor: float = 2.0  # off-centre runs (step 4), in cluster spreads
    min_run_radius: float = 0.1
    court_fraction: float = 0.5  # share of court-like frames that makes a candidate cluster
    min_run_s: float = 0.5
    min_segment_s: float = 2.0

    def __post_init__(self) -> None:
        own = "MatchplayConfig"
        for name in (
            "width",
            "height",
            "line_width",
            "line_votes",
            "line_max_gap",
            "sample_size",
            "pca_components",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{own}.{name} must be an integer, got {value!r}")
        if self.width < 8 or self.height < 8:
            raise ValueError(
                f"{own}: the small frame must be at least 8x8, got {self.width}x{self.height}"
            )
        if self.line_width < 32:
            raise ValueError(f"{own}.line_width must be >= 32, got {self.line_width}")
        if self.line_votes < 1 or self.line_max_gap < 0:
            raise ValueError(f"{own}: line_votes must be >= 1 and line_max_gap >= 0")
        if self.sample_size < 2:
            raise ValueError(f"{own}.sample_size must be >= 2, got {self.sample_size}")
        if self.pca_components < 1:
            raise ValueError(f"{own}.pca_components must be >= 1, got {self.pca_components}")
        _number(own, "blur_sigma", self.blur_sigma, 0.0)
        lo, hi = self.rescale_percentiles
        _number(own, "rescale_percentiles[0]", lo, 0.0, 100.0)
        _number(own, "rescale_percentiles[1]", hi, 0.0, 100.0)
        if not lo < hi:
            raise ValueError(f"{own}.rescale_percentiles must be increasing, got {(lo, hi)}")
        _number(own, "line_threshold", self.line_threshold, 0.0, 255.0)
        _number(own, "line_min_length", self.line_min_length, 0.0, 1.0, lo_open=True)
        if self.bandwidth is not None:
            _number(own, "bandwidth", self.bandwidth, 0.0, 1.0, lo_open=True)
        _number(own, "bandwidth_quantile", self.bandwidth_quantile, 0.0, 1.0, lo_open=True)
        _number(own, "min_bandwidth", self.min_bandwidth, 0.0, 1.0, lo_open=True)
        _number(own, "max_bandwidth", self.max_bandwidth, self.min_bandwidth, 1.0)
        _number(own, "orphan_factor", self.orphan_factor, 1.0)
        _number(own, "cut_change", self.cut_change, 0.0, 1.0)
        _number(own, "run_spread_factor", self.run_spread_factor, 1.0)
        _number(own, "min_run_radius", self.min_run_radius, 0.0, 1.0)
        _number(own, "court_fraction", self.court_fraction, 0.0, 1.0, lo_open=True)
        _number(own, "min_run_s", self.min_run_s, 0.0)
        _number(own, "min_segment_s", self.min_segment_s, 0.0)

    @property
    def n_pixels(self) -> int:
        return self.width * self.height

    @property
    def feature_dim(self) -> int:
        """Length D of a frame's feature vector: the small frame's pixels, then line numbers."""
        return self.n_pixels + N_LINE_FEATURES


# ----------------------------------------------------------------------------------------------
# Per frame
# ----------------------------------------------------------------------------------------------


def _check_bgr(bgr) -> NDArray[np.uint8]:
    img = np.asarray(bgr)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"bgr must be an (H, W, 3) image, got shape {img.shape}")
    if img.dtype != np.uint8:
        raise ValueError(f"bgr must be uint8, got {img.dtype}")
    if img.shape[0] < 16 or img.shape[1] < 16:
        raise ValueError(f"bgr must be at least 16x16 pixels, got {img.shape[1]}x{img.shape[0]}")
    return img


def court_lines(grey: NDArray[np.uint8], config: MatchplayConfig | None = None) -> NDArray:
    """The court-line numbers of a grey frame (H, W) uint8 at the working size: (4,) float32
    = (horizontal lines, "/" lines, "\\" lines, trapezoid found 0/1)."""
    config = config or MatchplayConfig()
    g = np.asarray(grey)
    if g.ndim != 2 or g.dtype != np.uint8:
        raise ValueError(f"grey must be a (H, W) uint8 image, got {g.shape} {g.dtype}")
    if min(g.shape) <= 2 * _LINE_TAU:
        raise ValueError(f"grey is too small for the line test: {g.shape}")
    h, w = g.shape
    tau = _LINE_TAU
    p = cv2.copyMakeBorder(g, tau, tau, tau, tau, cv2.BORDER_REPLICATE)
    centre = p[tau : tau + h, tau : tau + w]
    # A painted line is brighter than the surface on both sides; wide bright things are not.
    across_u = cv2.min(
        cv2.subtract(centre, p[tau : tau + h, :w]),
        cv2.subtract(centre, p[tau : tau + h, 2 * tau :]),
    )
    across_v = cv2.min(
        cv2.subtract(centre, p[:h, tau : tau + w]),
        cv2.subtract(centre, p[2 * tau :, tau : tau + w]),
    )
    _, mask = cv2.threshold(
        cv2.max(across_u, across_v), float(config.line_threshold), 255, cv2.THRESH_BINARY
    )
    segs = cv2.HoughLinesP(
        mask,
        1,
        np.pi / 180,
        config.line_votes,
        minLineLength=max(2, round(config.line_min_length * w)),
        maxLineGap=config.line_max_gap,
    )
    out = np.zeros(N_LINE_FEATURES, dtype=np.float32)
    if segs is None:
        return out
    s = segs[:, 0, :].astype(np.float64)
    dx, dy = s[:, 2] - s[:, 0], s[:, 3] - s[:, 1]
    angle = (np.degrees(np.arctan2(dy, dx)) + 90.0) % 180.0 - 90.0  # image v points down
    horizontal = np.abs(angle) < _HORIZONTAL_DEG
    slant = (np.abs(angle) > _SLANT_DEG[0]) & (np.abs(angle) < _SLANT_DEG[1])
    slash = s[slant & (angle < 0)]  # "/": up the image going right, a left sideline
    backslash = s[slant & (angle > 0)]  # "\\": a right sideline
    out[:3] = horizontal.sum(), len(slash), len(backslash)
    out[3] = float(_trapezoid(slash, backslash, s[horizontal]))
    return out


def _trapezoid(left: NDArray, right: NDArray, horizontal: NDArray) -> bool:
    """Whether segments (K, 4), (M, 4), (N, 4) leaning "/", leaning "\\" and horizontal make a
    court in perspective: a "/" line on the left and a "\\" one on the right that,
    extended, meet above both, with a horizontal line crossing the space between them below
    that apex (a baseline or service line between the sidelines)."""
    if len(left) == 0 or len(right) == 0 or len(horizontal) == 0:
        return False
    # Each line as u = u1 + (v - v1) * g, with g = du/dv (finite: no line here is horizontal).
    gl = (left[:, 2] - left[:, 0]) / (left[:, 3] - left[:, 1])  # (K,)
    gr = (right[:, 2] - right[:, 0]) / (right[:, 3] - right[:, 1])  # (M,)
    ul0, vl0 = left[:, 0][:, None], left[:, 1][:, None]
    ur0, vr0 = right[:, 0][None, :], right[:, 1][None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        apex = (ur0 - ul0 + gl[:, None] * vl0 - gr[None, :] * vr0) / (gl[:, None] - gr[None, :])
    top = np.minimum(left[:, [1, 3]].min(1)[:, None], right[:, [1, 3]].min(1)[None, :])
    order = (left[:, 0] + left[:, 2])[:, None] < (right[:, 0] + right[:, 2])[None, :]
    i, j = np.nonzero(order & np.isfinite(apex) & (apex < top))  # pairs meeting above both
    if len(i) == 0:
        return False
    hu = 0.5 * (horizontal[:, 0] + horizontal[:, 2])[None, :]
    hv = 0.5 * (horizontal[:, 1] + horizontal[:, 3])[None, :]
    ul = left[i, 0][:, None] + (hv - left[i, 1][:, None]) * gl[i][:, None]
    ur = right[j, 0][:, None] + (hv - right[j, 1][:, None]) * gr[j][:, None]
    between = (hv > apex[i, j][:, None]) & (ul < hu) & (hu < ur)
    return bool(between.any())


def is_court_like(features: NDArray) -> NDArray[np.bool_]:
    """Per frame (F,) bool from features (F, D): the court-line trapezoid was found."""
    return np.asarray(features)[..., -1] > 0.5


def _shrink(grey: NDArray[np.uint8], width: int, height: int) -> NDArray[np.uint8]:
    """Area-average `grey` down to (height, width). Halvings by bilinear resize (exactly a 2x2
    box average) first: reading a full-size frame once, on one channel, is most of the cost."""
    g = grey
    while g.shape[1] >= 2 * width and g.shape[0] >= 2 * height:
        g = cv2.resize(g, (g.shape[1] // 2, g.shape[0] // 2), interpolation=cv2.INTER_LINEAR)
    return cv2.resize(g, (width, height), interpolation=cv2.INTER_AREA)


def preprocess(bgr: NDArray[np.uint8], config: MatchplayConfig | None = None) -> NDArray:
    """Feature vector (D,) float32 of one frame (H, W, 3) uint8 BGR: the rescaled small grey
    frame (height x width, row-major) followed by the court-line numbers."""
    config = config or MatchplayConfig()
    img = _check_bgr(bgr)
    h, w = img.shape[:2]
    lw = config.line_width
    lh = max(2 * _LINE_TAU + 1, round(lw * h / w))
    grey = _shrink(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), lw, lh)
    lines = court_lines(grey, config)
    small = cv2.resize(grey, (config.width, config.height), interpolation=cv2.INTER_AREA)
    small = small.astype(np.float32)
    if config.blur_sigma > 0:
        small = cv2.GaussianBlur(small, (0, 0), config.blur_sigma, borderType=cv2.BORDER_REPLICATE)
    lo, hi = np.percentile(small, config.rescale_percentiles)
    # A flat frame (a black slate) has no contrast to stretch: keep it flat, not noise.
    scale = 1.0 / max(float(hi - lo), 1.0)
    small = np.clip((small - lo) * scale, 0.0, 1.0)
    return np.concatenate([small.reshape(-1), lines]).astype(np.float32, copy=False)


# ----------------------------------------------------------------------------------------------
# Per video
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ClusterInfo:
    """One Mean Shift cluster: frames assigned, share court-like, frames in runs of at least
    min_segment_s, median RMS distance of its frames to its mode (spread), median RMS change
    between consecutive member frames, mode distance (RMS) to the match-play mode."""

    label: int
    frames: int
    court_fraction: float
    long_run_frames: int
    spread: float
    frame_change: float
    distance_to_matchplay: float


@dataclass(frozen=True)
class MatchplayResult:
    """What fit_predict finds. `labels` (F,) int64 is each frame's cluster (-1: orphan);
    `segments` the kept (start, end) frame ranges, end exclusive."""

    matchplay: NDArray[np.bool_]
    segments: list[tuple[int, int]]
    labels: NDArray[np.int64]
    matchplay_cluster: int  # -1 when no cluster is match play
    matchplay_clusters: tuple[int, ...]
    clusters: tuple[ClusterInfo, ...]
    bandwidth: float
    explanation: str
    stats: dict = field(default_factory=dict)

    @property
    def removed_fraction(self) -> float:
        return float(1.0 - self.matchplay.mean()) if len(self.matchplay) else 0.0


def _check_features(features, config: MatchplayConfig) -> NDArray[np.float32]:
    x = np.asarray(features)
    if x.ndim != 2:
        raise ValueError(f"features must be (F, D), got shape {x.shape}")
    if x.shape[0] < 1:
        raise ValueError("features must hold at least one frame")
    if x.shape[1] != config.feature_dim:
        raise ValueError(
            f"features must have D = {config.feature_dim} columns for a "
            f"{config.width}x{config.height} frame, got {x.shape[1]}"
        )
    if not np.issubdtype(x.dtype, np.floating):
        raise ValueError(f"features must be floating point, got {x.dtype}")
    if not np.all(np.isfinite(x)):
        raise ValueError("features contain NaN or infinite values")
    return x.astype(np.float32, copy=False)


def _check_fps(fps) -> None:
    if (
        isinstance(fps, bool)
        or not isinstance(fps, int | float | np.integer | np.floating)
        or not math.isfinite(fps)
        or fps <= 0
    ):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")


def _runs(values: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """(starts, lengths, values) of the runs of equal values in a 1-D array."""
    v = np.asarray(values)
    if len(v) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, v[:0]
    change = np.flatnonzero(v[1:] != v[:-1]) + 1
    starts = np.concatenate([[0], change])
    lengths = np.diff(np.concatenate([starts, [len(v)]]))
    return starts, lengths, v[starts]


def smooth_segments(
    keep: NDArray[np.bool_], fps: float, min_run_s: float = 0.5, min_segment_s: float = 2.0
) -> NDArray[np.bool_]:
    """The segment rule on a per-frame keep (F,) bool sequence (see the module docstring):
    runs shorter than min_run_s take their neighbours' label, shortest first; then kept
    segments shorter than min_segment_s are dropped unless they span the whole sequence."""
    k = np.asarray(keep)
    if k.ndim != 1 or k.dtype != np.bool_:
        raise ValueError(f"keep must be a (F,) bool array, got {k.shape} {k.dtype}")
    _check_fps(fps)
    k = k.copy()
    min_run = round(min_run_s * fps)
    while True:
        starts, lengths, _ = _runs(k)
        if len(lengths) < 2:
            break
        i = int(np.argmin(lengths))  # first of the shortest, so the result is deterministic
        if lengths[i] >= min_run:
            break
        # Flipping a run of a two-valued sequence merges it with both neighbours.
        k[starts[i] : starts[i] + lengths[i]] = ~k[starts[i]]
    starts, lengths, values = _runs(k)
    min_segment = round(min_segment_s * fps)
    for s, n, v in zip(starts, lengths, values, strict=True):
        if v and n < min_segment and n < len(k):
            k[s : s + n] = False
    return k


def segments_of(keep: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The (start, end) frame ranges, end exclusive, where keep (F,) is True."""
    starts, lengths, values = _runs(np.asarray(keep, dtype=bool))
    return [(int(s), int(s + n)) for s, n, v in zip(starts, lengths, values, strict=True) if v]


def _project(x: NDArray, pca: PCA | None, n_pixels: int) -> NDArray[np.float64]:
    """(F, k) coordinates of the frames' pixels in the PCA space, in blocks."""
    pixels = x[:, :n_pixels]
    if pca is None:
        return np.zeros((len(x), 1))
    return np.concatenate([pca.transform(pixels[i : i + _CHUNK]) for i in range(0, len(x), _CHUNK)])


def _frame_changes(pixels: NDArray) -> NDArray[np.float64]:
    """(F - 1,) Euclidean change between consecutive frames of pixels (F, P), in blocks."""
    out = np.empty(max(len(pixels) - 1, 0))
    for i in range(0, len(out), _CHUNK):
        j = min(i + _CHUNK, len(out))
        out[i:j] = np.sqrt(((pixels[i + 1 : j + 1] - pixels[i:j]) ** 2).sum(1))
    return out


def _assign(z: NDArray, modes: NDArray) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Nearest mode (F,) and its distance (F,) for points z (F, k), modes (C, k)."""
    labels = np.empty(len(z), dtype=np.int64)
    dist = np.empty(len(z))
    m2 = (modes**2).sum(1)
    for i in range(0, len(z), _CHUNK):
        block = z[i : i + _CHUNK]
        d2 = (block**2).sum(1)[:, None] - 2.0 * block @ modes.T + m2[None, :]
        j = np.argmin(d2, axis=1)
        labels[i : i + len(block)] = j
        dist[i : i + len(block)] = np.sqrt(np.maximum(d2[np.arange(len(block)), j], 0.0))
    return labels, dist


def _same_shot_clusters(
    main: int,
    candidates: list[int],
    labels: NDArray,
    step: NDArray,
    court: NDArray,
    cut_change: float,
) -> tuple[int, ...]:
    """`main` and every court-like cluster that the main camera moves into without a cut.

    Mean Shift can split one camera's view when it pans or zooms far. A split-off cluster
    is the same shot when, where the frame sequence passes between it and the kept clusters,
    at least half the passages are continuous: a change of under `cut_change` RMS between two
    court-like frames. A cut (or a wipe, whose band hides the court) is not continuous.
    """
    chosen = {main}
    a, b = labels[:-1], labels[1:]
    smooth = (step < cut_change) & court[:-1] & court[1:]
    grew = True
    while grew:
        grew = False
        for c in candidates:
            if c in chosen:
                continue
            inside = np.isin(a, list(chosen))
            passes = (inside & (b == c)) | ((a == c) & np.isin(b, list(chosen)))
            if passes.any() and smooth[passes].mean() >= 0.5:
                chosen.add(c)
                grew = True
    return tuple(sorted(chosen))


def _off_centre_runs(
    labels: NDArray,
    dist: NDArray,
    step: NDArray,
    chosen: tuple[int, ...],
    infos: list[ClusterInfo],
    config: MatchplayConfig,
) -> NDArray[np.bool_]:
    """(F,) True on runs of a kept cluster that sit off its centre: the run's median RMS
    distance to the mode is over max(run_spread_factor x the cluster's spread, min_run_radius).
    A run is a stretch of one cluster's frames with no cut inside (no change over cut_change).

    The main camera's shots are centred on its mode even while it pans (a shot's median
    stays within 1.5 spreads of it), but another camera with a similar picture (a replay from
    behind the other baseline: a court is symmetric) can fall inside the bandwidth, a whole
    shot of frames to one side of the mode.
    """
    boundary = (labels[1:] != labels[:-1]) | (step > config.cut_change)
    run_id = np.concatenate([[0], np.cumsum(boundary)])
    starts, lengths, _ = _runs(run_id)
    out = np.zeros(len(labels), dtype=bool)
    for s, n in zip(starts, lengths, strict=True):
        c = int(labels[s])
        if c not in chosen:
            continue
        radius = max(config.run_spread_factor * infos[c].spread, config.min_run_radius)
        if np.median(dist[s : s + n]) > radius:
            out[s : s + n] = True
    return out


def _fit_modes(
    x: NDArray, sample: NDArray, config: MatchplayConfig
) -> tuple[NDArray, NDArray, float, str, int]:
    """PCA on the sample, every frame projected (F, k), the Mean Shift modes (C, k) of the
    sample, the bandwidth (RMS) and how it was chosen, and k (0 without PCA: no variance)."""
    rms = 1.0 / math.sqrt(config.n_pixels)
    pixels = x[sample, : config.n_pixels]
    k = min(config.pca_components, len(sample) - 1, config.n_pixels)
    spread = float(pixels.std(axis=0).max()) if len(sample) > 1 else 0.0
    pca = None
    if k >= 1 and spread > 1e-6:
        pca = PCA(n_components=k, svd_solver="randomized", random_state=0).fit(pixels)
    z = _project(x, pca, config.n_pixels)
    z_sample = z[sample]
    if config.bandwidth is not None:
        bandwidth, rule = config.bandwidth, "given"
    else:
        estimate = (
            estimate_bandwidth(z_sample, quantile=config.bandwidth_quantile) * rms
            if pca is not None
            else 0.0
        )
        bandwidth = float(np.clip(estimate, config.min_bandwidth, config.max_bandwidth))
        rule = (
            f"estimate {estimate:.3f} clipped to [{config.min_bandwidth}, {config.max_bandwidth}]"
        )
    if pca is not None:
        shift = MeanShift(bandwidth=bandwidth / rms, bin_seeding=True, cluster_all=True)
        modes = shift.fit(z_sample).cluster_centers_
    else:
        modes = z_sample[:1]
    return z, modes, float(bandwidth), rule, 0 if pca is None else k


def fit_predict(
    features: NDArray, fps: float, config: MatchplayConfig | None = None
) -> MatchplayResult:
    """Cluster a video's frame features (F, D) from :func:`preprocess` and say which frames are
    match play. `fps` is the video's frame rate (it sets the run and segment lengths)."""
    config = config or MatchplayConfig()
    x = _check_features(features, config)
    _check_fps(fps)
    n = len(x)
    rms = 1.0 / math.sqrt(config.n_pixels)  # Euclidean distance over the pixels -> RMS

    sample = np.unique(np.linspace(0, n - 1, min(n, config.sample_size)).round().astype(int))
    # One thread: the fit is on at most sample_size x pca_components numbers, where thread
    # start-up and barriers cost more than they win, and on a busy machine (the pipeline's
    # other stages) OpenMP's waiting threads turned a 0.6 s CPU fit into a minute.
    with threadpool_limits(limits=1):
        z, modes, bandwidth, rule, k = _fit_modes(x, sample, config)
    labels, dist = _assign(z, modes)
    labels[dist * rms > config.orphan_factor * bandwidth] = -1

    court = is_court_like(x)
    min_segment = max(1, round(config.min_segment_s * fps))
    starts, lengths, values = _runs(labels)
    long_runs = np.bincount(
        values[(lengths >= min_segment) & (values >= 0)],
        weights=lengths[(lengths >= min_segment) & (values >= 0)],
        minlength=len(modes),
    )
    step = _frame_changes(x[:, : config.n_pixels]) * rms
    same = labels[1:] == labels[:-1]
    frames = np.bincount(labels[labels >= 0], minlength=len(modes))
    court_frac = np.bincount(
        labels[labels >= 0], weights=court[labels >= 0], minlength=len(modes)
    ) / np.maximum(frames, 1)
    candidates = [
        c for c in range(len(modes)) if frames[c] > 0 and court_frac[c] >= config.court_fraction
    ]

    if candidates:
        main = max(candidates, key=lambda c: (long_runs[c], frames[c], -c))
        chosen = _same_shot_clusters(main, candidates, labels, step, court, config.cut_change)
        to_main = np.sqrt(((modes - modes[main]) ** 2).sum(1)) * rms
    else:
        main, chosen = -1, ()
        to_main = np.full(len(modes), np.nan)

    infos = []
    for c in range(len(modes)):
        member_steps = step[same & (labels[:-1] == c)]
        infos.append(
            ClusterInfo(
                label=c,
                frames=int(frames[c]),
                court_fraction=float(court_frac[c]),
                long_run_frames=int(long_runs[c]),
                spread=float(np.median(dist[labels == c]) * rms) if frames[c] else 0.0,
                frame_change=float(np.median(member_steps)) if len(member_steps) else 0.0,
                distance_to_matchplay=float(to_main[c]),
            )
        )

    raw = np.isin(labels, chosen)
    rejected = _off_centre_runs(labels, dist * rms, step, chosen, infos, config)
    raw &= ~rejected
    keep = smooth_segments(raw, fps, config.min_run_s, config.min_segment_s)
    if main >= 0:
        info = infos[main]
        explanation = (
            f"cluster {main} of {len(modes)} is match play: {info.frames} frames, "
            f"{info.court_fraction:.0%} court-like, {info.long_run_frames} in runs of "
            f">= {config.min_segment_s:g} s (most of {len(candidates)} court-like clusters)"
        )
        if rejected.any():
            explanation += (
                f"; {int(rejected.sum())} of its frames dropped as runs off its "
                f"centre (another camera on a similar view)"
            )
        if len(chosen) > 1:
            explanation += (
                f"; clusters {[c for c in chosen if c != main]} kept too (the "
                f"main camera pans into them without a cut)"
            )
    else:
        explanation = f"no match play: none of {len(modes)} clusters is court-like"
    explanation += f"; bandwidth {bandwidth:.3f} RMS ({rule})"
    return MatchplayResult(
        matchplay=keep,
        segments=segments_of(keep),
        labels=labels,
        matchplay_cluster=int(main),
        matchplay_clusters=tuple(int(c) for c in chosen),
        clusters=tuple(infos),
        bandwidth=bandwidth,
        explanation=explanation,
        stats={
            "sample": len(sample),
            "pca_components": k,
            "orphans": int((labels < 0).sum()),
            "off_centre_frames": int(rejected.sum()),
            "smoothed_frames": int((raw != keep).sum()),
        },
    )


def classify(
    frames_small, fps: float = 25.0, config: MatchplayConfig | None = None
) -> NDArray[np.bool_]:
    """Match play or not (F,) bool for a stack of BGR frames (F, H, W, 3) uint8, in order."""
    frames = np.asarray(frames_small)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"frames_small must be (F, H, W, 3), got shape {frames.shape}")
    if len(frames) == 0:
        raise ValueError("frames_small must hold at least one frame")
    config = config or MatchplayConfig()
    features = np.stack([preprocess(f, config) for f in frames])
    return fit_predict(features, fps, config).matchplay


@dataclass(frozen=True)
class MatchplayFilter:
    """The filter as one object: its config and the three calls of this module."""

    config: MatchplayConfig = field(default_factory=MatchplayConfig)

    def preprocess(self, bgr: NDArray[np.uint8]) -> NDArray:
        return preprocess(bgr, self.config)

    def fit_predict(self, features: NDArray, fps: float) -> MatchplayResult:
        return fit_predict(features, fps, self.config)

    def classify(self, frames_small, fps: float = 25.0) -> NDArray[np.bool_]:
        return classify(frames_small, fps, self.config)


def evaluate_matchplay(pred, scene_labels) -> dict:
    """Frame scores of a prediction (F,) bool against scene labels (F,) str ("matchplay" is
    positive, any other scene negative): accuracy, precision, recall, removed_fraction
    (predicted negative), and the truth's removable fraction for comparison. Precision is NaN
    when nothing is predicted match play, recall NaN when the truth has none."""
    p = np.asarray(pred)
    s = np.asarray(scene_labels)
    if p.ndim != 1 or s.ndim != 1 or len(p) != len(s):
        raise ValueError(
            f"pred and scene_labels must be 1-D of equal length, got {p.shape} and {s.shape}"
        )
    if len(p) == 0:
        raise ValueError("pred must hold at least one frame")
    if p.dtype != np.bool_:
        raise ValueError(f"pred must be bool, got {p.dtype}")
    truth = s.astype(str) == "matchplay"
    tp = int((p & truth).sum())
    return {
        "accuracy": float((p == truth).mean()),
        "precision": tp / int(p.sum()) if p.any() else float("nan"),
        "recall": tp / int(truth.sum()) if truth.any() else float("nan"),
        "removed_fraction": float(1.0 - p.mean()),
        "true_removed_fraction": float(1.0 - truth.mean()),
    }
