"""Simulated ball tracks with their hits and bounces: training data for `extract.ball_events`.

A track is what a ball tracker reports from a broadcast's main camera: the match simulator's
ball (`synth.rally.generate_match`) seen through the director's main camera
(`synth.director.main_camera_path`), then spoilt the way trackers spoil it (`TrackerNoise`):
pixel noise that grows with the ball's image speed (a blurred ball's centroid wanders along
its streak), frames lost alone and in runs, the ball hidden for most of the frames it spends
beside a player's body (that is where it is hit), the serve's toss often not tracked at all
(slow, high, against the crowd), and the odd report somewhere else. Every
spoiling is drawn per match from a range, so no one tracker's habits are learnt.

No video is rendered: a ten-minute match at 50 fps takes a few seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from courtnav.geometry.camera import distort


def _check_range(owner: str, name: str, lo_hi: tuple[float, float], low: float, high: float):
    lo, hi = lo_hi
    if not (math.isfinite(lo) and math.isfinite(hi) and low <= lo <= hi <= high):
        raise ValueError(f"{owner}.{name} must be a range within [{low}, {high}], got {lo_hi}")


@dataclass(frozen=True)
class TrackerNoise:
    """How a simulated tracker spoils the true ball pixels; each match draws its own value
    from every range.

    ``sigma_px`` pixel noise at 1080 rows (scaled with the image height); ``blur`` extra noise
    per pixel of image motion per frame; ``dropout`` share of frames lost alone;
    ``burst_rate_hz`` and ``burst_frames`` runs of lost frames (how often, how long);
    ``occlusion`` chance that a frame with the ball within ``body_m`` of a player (and below
    ``body_top_m``) is lost; ``toss_lost`` chance that a serve's toss, from the ball's first
    frame in view to the contact, is not tracked; ``outlier`` share of frames reported
    ``outlier_px`` (at 1080 rows) or less away from the ball."""

    sigma_px: tuple[float, float] = (0.5, 2.0)
    blur: tuple[float, float] = (0.02, 0.15)
    dropout: tuple[float, float] = (0.02, 0.25)
    burst_rate_hz: tuple[float, float] = (0.1, 0.8)
    burst_frames: tuple[int, int] = (2, 15)
    occlusion: tuple[float, float] = (0.3, 0.9)
    body_m: float = 0.9
    body_top_m: float = 2.3
    # Off by default: with (0.2, 0.6) the real hits' precision fell (0.897 -> 0.812 within
    # rallies, docs/results.md), the one-sided candidates it teaches being mostly not hits.
    toss_lost: tuple[float, float] = (0.0, 0.0)
    outlier: tuple[float, float] = (0.0, 0.03)
    outlier_px: float = 300.0

    def __post_init__(self) -> None:
        own = "TrackerNoise"
        _check_range(own, "sigma_px", self.sigma_px, 0.0, 50.0)
        _check_range(own, "blur", self.blur, 0.0, 2.0)
        for name in ("dropout", "occlusion", "toss_lost", "outlier"):
            _check_range(own, name, getattr(self, name), 0.0, 1.0)
        _check_range(own, "burst_rate_hz", self.burst_rate_hz, 0.0, 50.0)
        lo, hi = self.burst_frames
        if not (isinstance(lo, int) and isinstance(hi, int) and 1 <= lo <= hi):
            raise ValueError(f"TrackerNoise.burst_frames must be ints 1 <= lo <= hi, got {lo, hi}")
        for name in ("body_m", "body_top_m", "outlier_px"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"TrackerNoise.{name} must be > 0, got {value!r}")

    @classmethod
    def none(cls) -> TrackerNoise:
        """A perfect tracker: every ball in frame, where it is."""
        zero = (0.0, 0.0)
        return cls(
            sigma_px=zero,
            blur=zero,
            dropout=zero,
            burst_rate_hz=zero,
            burst_frames=(1, 1),
            occlusion=zero,
            toss_lost=zero,
            outlier=zero,
        )


@dataclass(frozen=True)
class EventTrack:
    """One simulated match's ball track.

    ``t`` (N,) seconds; ``uv`` (N, 2) reported ball pixels, NaN where none is reported;
    ``width``, ``height`` of the image; ``events`` the true hits and bounces while the ball
    was in play (columns ``kind``, ``t``, ``frame``, ``player``)."""

    t: np.ndarray
    uv: np.ndarray
    width: int
    height: int
    events: pd.DataFrame


def _project(cameras, X: np.ndarray) -> np.ndarray:
    """Each frame's point ``X`` (N, 3) through that frame's camera -> (N, 2), NaN where the
    point is missing, behind the camera or outside the image."""
    P = np.stack([c.P for c in cameras])
    q = np.einsum("nij,nj->ni", P, np.column_stack([X, np.ones(len(X))]))
    with np.errstate(invalid="ignore", divide="ignore"):
        uv = q[:, :2] / q[:, 2:]
    uv[~(q[:, 2] > 0.1)] = np.nan
    cam = cameras[0]
    if cam.k1 != 0.0:
        uv = distort(uv, cam.k1, cam.width, cam.height, allow_nan=True)
    out = ~((uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height))
    uv[out] = np.nan
    return uv


def spoil(
    uv: np.ndarray,
    beside_body: np.ndarray,
    height: int,
    fps: float,
    noise: TrackerNoise,
    rng: np.random.Generator,
    tosses: list[tuple[int, int]] = (),
) -> np.ndarray:
    """True pixels ``uv`` (N, 2) (NaN where not in view) as a tracker would report them; see
    :class:`TrackerNoise`. ``beside_body`` (N,) marks frames with the ball next to a player;
    ``tosses`` are the [start, end) frames of the serves' tosses."""
    n = len(uv)
    out = uv.copy()
    scale = height / 1080.0
    speed = np.zeros(n)
    step = np.hypot(*np.diff(uv, axis=0).T)
    speed[1:] = np.nan_to_num(step)
    sigma = rng.uniform(*noise.sigma_px) * scale + rng.uniform(*noise.blur) * speed
    out += rng.normal(size=(n, 2)) * sigma[:, None]
    lost = rng.random(n) < rng.uniform(*noise.dropout)
    lost |= beside_body & (rng.random(n) < rng.uniform(*noise.occlusion))
    n_bursts = rng.poisson(rng.uniform(*noise.burst_rate_hz) * n / fps)
    for start in rng.integers(0, max(n, 1), n_bursts):
        lost[start : start + rng.integers(noise.burst_frames[0], noise.burst_frames[1] + 1)] = True
    toss_lost = rng.uniform(*noise.toss_lost)
    for start, end in tosses:
        if rng.random() < toss_lost:
            lost[start:end] = True
    odd = (rng.random(n) < rng.uniform(*noise.outlier)) & np.isfinite(uv[:, 0])
    angle = rng.uniform(0, 2 * np.pi, n)
    reach = rng.uniform(0.1, 1.0, n) * noise.outlier_px * scale
    out[odd] += np.column_stack([np.cos(angle), np.sin(angle)])[odd] * reach[odd, None]
    out[lost] = np.nan
    return out


def _tosses(script) -> list[tuple[int, int]]:
    """[start, end) frames of each point's toss: from the ball's first frame in view in the
    point to its serve's contact (inclusive)."""
    out = []
    seen = np.isfinite(np.asarray(script.ball_position, dtype=np.float64)).all(axis=1)
    point = np.asarray(script.point_id)
    hits = script.events[script.events["kind"] == "hit"]
    for pid, first in hits.groupby("point_id")["frame"].min().items():
        frames = np.nonzero((point == pid) & seen)[0]
        if len(frames) and frames[0] <= first:
            out.append((int(frames[0]), int(first) + 1))
    return out


def event_track_of(
    script,
    width: int,
    height: int,
    noise: TrackerNoise | None,
    rng: np.random.Generator,
) -> EventTrack:
    """The spoilt ball track of an existing match ``script`` (`synth.rally.generate_match`)
    through the director's main camera, and its true events: so that the same match's sound
    (`synth.audio.render_audio`) and ball track can be had together. ``rng`` draws the
    camera path and the spoiling; ``noise`` None is the default `TrackerNoise`."""
    from courtnav.synth.director import DirectorConfig, main_camera_path

    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    noise = noise or TrackerNoise()
    cameras = main_camera_path(script, width, height, rng, DirectorConfig())
    ball = np.asarray(script.ball_position, dtype=np.float64)
    uv = _project(cameras, np.nan_to_num(ball, nan=0.0))
    uv[~np.isfinite(ball).all(axis=1)] = np.nan
    players = np.asarray(script.player_state, dtype=np.float64)[:, :, :2]
    near_body = np.hypot(*(ball[:, None, :2] - players).transpose(2, 0, 1)).min(axis=1)
    beside = np.nan_to_num(near_body, nan=np.inf) <= noise.body_m
    beside &= np.nan_to_num(ball[:, 2], nan=np.inf) <= noise.body_top_m
    spoilt = spoil(uv, beside, height, float(script.fps), noise, rng, _tosses(script))
    # A tracker reports pixels of the image only.
    inside = (spoilt >= 0).all(axis=1) & (spoilt[:, 0] < width) & (spoilt[:, 1] < height)
    spoilt[~inside] = np.nan
    ev = script.events
    events = ev.loc[ev["kind"].isin(["hit", "bounce"]), ["kind", "t", "frame", "player"]]
    return EventTrack(
        np.asarray(script.t, dtype=np.float64), spoilt, width, height, events.reset_index(drop=True)
    )


def simulate_event_track(
    duration_s: float,
    fps: float,
    seed: int,
    width: int = 1280,
    height: int = 720,
    noise: TrackerNoise | None = None,
) -> EventTrack:
    """One match of ``duration_s`` at ``fps``: its spoilt ball track and true events."""
    from courtnav.synth.rally import generate_match

    rng = np.random.default_rng(seed)
    script = generate_match(float(duration_s), float(fps), int(rng.integers(2**31 - 1)))
    return event_track_of(script, width, height, noise, rng)
