"""The broadcast director: which shot is on air at every frame, and where each camera points.

A real broadcast is half matchplay from the main camera and half everything else: close-ups of
the players, crowd shots, slow-motion replays from another angle framed by a wipe graphic, and
full-screen graphics, joined by hard cuts and the odd dissolve. The director lays these over a
match script: the main camera is on air from a few seconds before each serve to a second or
two after the point ends, and the break between points is filled with cutaways. The main camera
pans, tilts and zooms about a fixed centre to follow play, with a little shake, so any two of
its frames differ by a pure image homography (DESIGN.md's canonical-view property). Its centre
and framing are drawn so that both baselines and the near baseline's width sit where real
broadcasts have them, and it tilts down (zooming out if need be) to keep a near player who
drops deep behind the baseline inside the frame, as operators do.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d, minimum_filter1d
from scipy.optimize import brentq

from courtnav.geometry import Camera, look_at
from courtnav.geometry.court import DOUBLES_HALF_WIDTH, HALF_LENGTH

SCENES = ("matchplay", "crowd", "closeup", "replay", "graphic")
CUTAWAYS = ("crowd", "closeup", "graphic")


@dataclass(frozen=True)
class Shot:
    """One shot on air: frames [start, end) of `kind`.

    Replays show script time `replay_t0 + replay_rate * (frame - start) / fps` through
    `replay_camera`. `dissolve` frames at the start blend in from the previous shot; the
    wipe graphic runs `wipe` frames either side of a replay's two cuts.
    """

    kind: str
    start: int
    end: int
    seed: int
    dissolve: int = 0
    wipe: int = 0
    replay_t0: float = float("nan")
    replay_rate: float = 0.5
    replay_camera: int = -1

    def __post_init__(self) -> None:
        if self.kind not in SCENES:
            raise ValueError(f"shot kind must be one of {SCENES}, got {self.kind!r}")
        if self.end <= self.start:
            raise ValueError(f"shot must be non-empty, got frames [{self.start}, {self.end})")


@dataclass(frozen=True)
class DirectorConfig:
    """How the broadcast is cut. Times in seconds."""

    lead_in: tuple[float, float] = (4.0, 9.0)  # main camera on air before the serve
    tail: tuple[float, float] = (1.0, 2.5)  # and after the point ends
    replay_probability: float = 0.45
    replay_source: tuple[float, float] = (2.5, 4.5)  # seconds of play a replay shows
    replay_rate: float = 0.5
    wipe_s: float = 0.5
    dissolve_probability: float = 0.2
    dissolve_s: float = 0.5
    cutaway_s: dict[str, tuple[float, float]] = field(
        default_factory=lambda: {"crowd": (2.0, 4.5), "closeup": (3.0, 7.0), "graphic": (4.0, 8.0)}
    )
    cutaway_weights: dict[str, float] = field(
        default_factory=lambda: {"crowd": 0.3, "closeup": 0.5, "graphic": 0.2}
    )
    min_gap_s: float = 3.0  # breaks shorter than this stay on the main camera
    # DESIGN.md's measurements of real broadcast cameras: 17-41 m behind the near baseline
    # (median about 21), 8-13.5 m high, 21-48 degrees wide; the near doubles baseline spans
    # 54-75 % of the width, the far baseline sits at 19-30 % of the height and the near one at
    # 71-81 %. Height, span and rows are drawn from these ranges; the distance is solved from
    # them and must land in `camera_distance`.
    camera_distance: tuple[float, float] = (17.0, 36.0)
    camera_height: tuple[float, float] = (8.5, 12.0)
    hfov_deg: tuple[float, float] = (21.0, 48.0)
    near_baseline_span: tuple[float, float] = (0.58, 0.72)
    far_baseline_height: tuple[float, float] = (0.21, 0.27)
    near_baseline_height: tuple[float, float] = (0.72, 0.78)
    # The near player's feet stay above this row (share of the height, before the lens term,
    # which moves them a few pixels further out): real main cameras keep them in frame.
    feet_bottom: float = 0.95
    fit_sigma_s: float = 0.5  # how smoothly the camera tilts/zooms to keep the player in
    k1: tuple[float, float] = (-0.03, -0.008)  # DESIGN.md: real broadcast lenses
    shake_deg: float = 0.015

    def __post_init__(self) -> None:
        if not 0 <= self.replay_probability <= 1 or not 0 <= self.dissolve_probability <= 1:
            raise ValueError("probabilities must lie in [0, 1]")
        if not 0 < self.replay_rate <= 1:
            raise ValueError(f"replay_rate must be in (0, 1], got {self.replay_rate}")
        if set(self.cutaway_s) != set(CUTAWAYS) or set(self.cutaway_weights) != set(CUTAWAYS):
            raise ValueError(f"cutaway_s and cutaway_weights need exactly the keys {CUTAWAYS}")
        shares = {
            "near_baseline_span": self.near_baseline_span,
            "far_baseline_height": self.far_baseline_height,
            "near_baseline_height": self.near_baseline_height,
        }
        ranges = {
            **shares,
            "camera_distance": self.camera_distance,
            "camera_height": self.camera_height,
            "hfov_deg": self.hfov_deg,
            "k1": self.k1,
        }
        for name, (lo, hi) in ranges.items():
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name} must be a finite (low, high) range, got {(lo, hi)}")
        for name, (lo, hi) in shares.items():
            if not 0 < lo <= hi < 1:
                raise ValueError(f"{name} must lie in (0, 1), got {(lo, hi)}")
        if not (self.far_baseline_height[1] < 0.5 < self.near_baseline_height[0]):
            raise ValueError("the far baseline must sit above the image centre, the near below")
        if not self.near_baseline_height[1] < self.feet_bottom < 1:
            raise ValueError(
                f"feet_bottom must lie between the near baseline's rows and 1, "
                f"got {self.feet_bottom}"
            )
        if self.camera_distance[0] <= 0 or self.camera_height[0] <= 0:
            raise ValueError("camera_distance and camera_height must be positive")
        if not (0 < self.hfov_deg[0] and self.hfov_deg[1] < 180):
            raise ValueError(f"hfov_deg must lie in (0, 180), got {self.hfov_deg}")
        if not self.fit_sigma_s > 0 or not self.shake_deg >= 0:
            raise ValueError("fit_sigma_s must be > 0 and shake_deg >= 0")


@dataclass
class BroadcastPlan:
    """Everything the renderer needs to know that is not in the match script."""

    fps: float
    n_frames: int
    shots: list[Shot]
    shot_index: np.ndarray  # (F,) index into shots of the shot on air
    scene: np.ndarray  # (F,) scene label of each frame (a dissolve takes the later label past
    # its midpoint)
    wipe_progress: np.ndarray  # (F,) replay wipe graphic's progress in [0, 1], NaN without one
    main_cameras: list[Camera]  # (F,) the main camera's pose at every frame, on air or not
    replay_cameras: list[Camera]  # fixed positions for replays; each pans to follow the ball
    width: int
    height: int

    def shot_at(self, frame: int) -> Shot:
        return self.shots[int(self.shot_index[frame])]


def _uniform(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(*lo_hi))


def frame_court(
    centre: np.ndarray, width: int, height: int, span: float, far_v: float
) -> tuple[float, float]:
    """Aim point y and horizontal FOV (deg) that frame the court as a broadcast does.

    `span` is the near doubles baseline's share of the image width, `far_v` the far
    baseline's height as a share of the image height. Solved by alternating bisections (each
    quantity is monotonic in one parameter when the other is fixed). Where the near baseline
    then lands depends on the camera's height and distance; :func:`place_main_camera` picks a
    centre that puts it where real broadcasts have it too.
    """
    near = np.array([[-5.485, -HALF_LENGTH, 0.0], [5.485, -HALF_LENGTH, 0.0]])
    far = np.array([[0.0, HALF_LENGTH, 0.0]])

    def camera(aim_y: float, hfov: float) -> Camera:
        return look_at(centre, np.array([0.0, aim_y, 0.0]), hfov, width, height)

    aim_y, hfov = -4.0, 40.0
    for _ in range(4):
        lo, hi = 10.0, 80.0  # wider FOV -> the baseline spans less of the frame
        for _ in range(40):
            hfov = 0.5 * (lo + hi)
            u = camera(aim_y, hfov).project(near)[:, 0]
            lo, hi = (hfov, hi) if (u[1] - u[0]) / width > span else (lo, hfov)
        lo, hi = -HALF_LENGTH, HALF_LENGTH  # aiming further -> the far baseline moves down
        for _ in range(40):
            aim_y = 0.5 * (lo + hi)
            v = camera(aim_y, hfov).project(far)[0, 1]
            lo, hi = (aim_y, hi) if v / height < far_v else (lo, aim_y)
    return aim_y, hfov


def fit_two_rows(
    phi_top: np.ndarray, phi_bottom: np.ndarray, row_top: np.ndarray, row_bottom: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Tilt and focal length that put two ground points at two image rows.

    The points lie in the camera's vertical plane (any point's row depends only on that
    plane's depression angle for a camera without roll), seen `phi_top` < `phi_bottom` radians
    below the horizon; `row_top` < 0 < `row_bottom` are the wanted rows relative to the
    principal point, in pixels. Row r of a point at depression phi is
    `f * tan(phi - tilt)`, so the ratio of the two rows fixes the tilt (monotonic between
    the two angles: bisection) and either row then fixes `f`. All arguments broadcast to one
    shape (N,); returns `(tilt (N,) radians, f (N,) pixels)`.
    """
    phi_top, phi_bottom, row_top, row_bottom = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (phi_top, phi_bottom, row_top, row_bottom))
    )
    if not (np.all(phi_top < phi_bottom) and np.all(row_top < 0) and np.all(row_bottom > 0)):
        raise ValueError(
            "fit_two_rows needs phi_top < phi_bottom and row_top < 0 < row_bottom (rows "
            "relative to the principal point), and got a pair that is not"
        )
    ratio = row_bottom / row_top  # < 0
    lo, hi = phi_top.copy(), phi_bottom.copy()
    for _ in range(60):
        tilt = 0.5 * (lo + hi)
        # tan(phi_bottom - tilt) - ratio * tan(phi_top - tilt) falls as the tilt grows.
        above = np.tan(phi_bottom - tilt) - ratio * np.tan(phi_top - tilt) > 0
        lo, hi = np.where(above, tilt, lo), np.where(above, hi, tilt)
    tilt = 0.5 * (lo + hi)
    return tilt, row_bottom / np.tan(phi_bottom - tilt)


@dataclass(frozen=True)
class MainFraming:
    """The main camera's nominal framing: centre (3,), tilt below the horizon (radians) and
    focal length (pixels) of a camera looking straight down the centre line."""

    centre: np.ndarray
    tilt: float
    focal: float
    width: int
    height: int

    def __post_init__(self) -> None:
        centre = np.asarray(self.centre, dtype=np.float64)
        if centre.shape != (3,) or not np.isfinite(centre).all() or centre[2] <= 0:
            raise ValueError(f"centre must be 3 finite numbers above the ground, got {centre}")
        if not 0 < self.tilt < np.pi / 2:
            raise ValueError(f"tilt must lie in (0, pi/2) radians, got {self.tilt}")
        if not (np.isfinite(self.focal) and self.focal > 0):
            raise ValueError(f"focal must be a positive number of pixels, got {self.focal}")
        object.__setattr__(self, "centre", centre)

    @property
    def hfov_deg(self) -> float:
        return float(np.degrees(2 * np.arctan(self.width / (2 * self.focal))))


def _depression(centre: np.ndarray, depth: np.ndarray) -> np.ndarray:
    return np.arctan2(centre[2], depth)


def frame_rows(
    centre: np.ndarray, width: int, height: int, far_v: float, near_v: float
) -> MainFraming:
    """The camera at `centre` tilted and zoomed so that, looking down the centre line, the far
    baseline sits at `far_v` and the near baseline at `near_v` of the image height."""
    if not 0 < far_v < 0.5 < near_v < 1:
        raise ValueError(f"need 0 < far_v < 0.5 < near_v < 1, got far_v={far_v}, near_v={near_v}")
    centre = np.asarray(centre, dtype=np.float64)
    if centre.shape != (3,) or not np.isfinite(centre).all() or centre[1] >= -HALF_LENGTH:
        raise ValueError(f"centre must be 3 finite numbers behind the near baseline, got {centre}")
    cy = (height - 1) / 2.0
    tilt, f = fit_two_rows(
        _depression(centre, HALF_LENGTH - centre[1]),
        _depression(centre, -HALF_LENGTH - centre[1]),
        far_v * height - cy,
        near_v * height - cy,
    )
    return MainFraming(centre, float(tilt), float(f), width, height)


def near_span(framing: MainFraming) -> float:
    """The near doubles baseline's share of the image width under `framing` (pinhole)."""
    c, tilt = framing.centre, framing.tilt
    depth = (-HALF_LENGTH - c[1]) * np.cos(tilt) + c[2] * np.sin(tilt)
    return float(2 * framing.focal * DOUBLES_HALF_WIDTH / depth / framing.width)


def _framing_at(
    distance: float, x: float, z: float, width: int, height: int, far_v: float, near_v: float
) -> MainFraming:
    centre = np.array([x, -HALF_LENGTH - distance, z])
    return frame_rows(centre, width, height, far_v, near_v)


def place_main_camera(
    width: int, height: int, rng: np.random.Generator, config: DirectorConfig
) -> MainFraming:
    """Where the main camera stands and how it frames the court.

    Height, the near baseline's span and both baselines' rows are drawn from the config's
    ranges (DESIGN.md's measurements); the distance behind the baseline is then solved so that
    all three hold at once (the near baseline's span grows with the distance once the rows
    are fixed). Fixing only the span and the far baseline, and drawing height and distance
    independently, put the near baseline anywhere from 66 % to below the bottom of the frame.
    Draws whose solved distance or field of view falls outside the real ranges are redrawn.
    """
    for _ in range(200):
        z = _uniform(rng, config.camera_height)
        span = _uniform(rng, config.near_baseline_span)
        far_v = _uniform(rng, config.far_baseline_height)
        near_v = _uniform(rng, config.near_baseline_height)
        x = rng.uniform(-0.15, 0.15)
        at = partial(_framing_at, x=x, z=z, width=width, height=height, far_v=far_v, near_v=near_v)
        lo, hi = config.camera_distance
        if not near_span(at(lo)) <= span <= near_span(at(hi)):
            continue
        distance = brentq(lambda d, at=at, span=span: near_span(at(d)) - span, lo, hi, xtol=1e-6)
        out = at(distance)
        if config.hfov_deg[0] <= out.hfov_deg <= config.hfov_deg[1]:
            return out
    raise ValueError(f"no main camera fits the config's framing ranges: {config}")


def _smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    return gaussian_filter1d(x, sigma_frames, mode="nearest")


def keep_near_player_in(
    framing: MainFraming,
    pan: np.ndarray,
    tilt: np.ndarray,
    focal: np.ndarray,
    near_xy: np.ndarray,
    feet_v: float,
    far_v: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame tilt and focal length (N,) that keep the near player's feet at or above row
    `feet_v` (share of the height) of the camera panned by `pan` (N,) radians.

    An operator tilts down to follow a player who drops deep behind the baseline, and zooms
    out when tilting alone would push the far baseline above row `far_v`. Frames that need
    nothing keep `tilt` and `focal`. `near_xy` (N, 2) court positions of the near player.
    """
    pan, tilt, focal = (np.asarray(a, dtype=np.float64) for a in (pan, tilt, focal))
    near_xy = np.asarray(near_xy, dtype=np.float64)
    n = pan.shape[0] if pan.ndim == 1 else -1
    if tilt.shape != (n,) or focal.shape != (n,) or near_xy.shape != (n, 2):
        raise ValueError(
            f"pan, tilt, focal must be (N,) and near_xy (N, 2), got {pan.shape}, {tilt.shape}, "
            f"{focal.shape}, {near_xy.shape}"
        )
    c = framing.centre
    cy = (framing.height - 1) / 2.0
    bottom = feet_v * framing.height - cy
    top = far_v * framing.height - cy
    ahead = np.column_stack([np.sin(pan), np.cos(pan)])
    phi_feet = _depression(c, np.einsum("ij,ij->i", near_xy - c[:2], ahead))
    phi_far = _depression(c, (HALF_LENGTH - c[1]) * np.cos(pan) - c[0] * np.sin(pan))
    need_tilt = np.fmax(tilt, phi_feet - np.arctan(bottom / focal))
    new_focal = focal.copy()
    # Tilting alone would lift the far baseline out of the broadcast's range: zoom out too.
    squeezed = (need_tilt > tilt) & (focal * np.tan(phi_far - need_tilt) < top)
    if squeezed.any():
        t2, f2 = fit_two_rows(phi_far[squeezed], phi_feet[squeezed], top, bottom)
        need_tilt[squeezed] = t2
        new_focal[squeezed] = np.minimum(f2, focal[squeezed])
    return need_tilt, new_focal


def main_camera_path(
    script, width: int, height: int, rng: np.random.Generator, config: DirectorConfig
) -> list[Camera]:
    """The main camera at every frame: fixed centre, slow pan/tilt/zoom following play.

    It pans after the ball and both players, tilts a little with the ball's depth, drifts in
    zoom as operators reframe, and tilts down (zooming out if need be) whenever the near
    player would otherwise drop out of the bottom of the frame.
    """
    fps = float(script.fps)
    n = len(script.t)
    framing = place_main_camera(width, height, rng, config)
    c = framing.centre
    k1 = _uniform(rng, config.k1)
    sigma = 1.2 * fps

    ball = np.asarray(script.ball_position, dtype=np.float64)
    near_xy = np.asarray(script.player_state, dtype=np.float64)[:, 0, :2]
    players_x = np.asarray(script.player_state, dtype=np.float64)[:, :, 0]
    centre_x = np.nanmean(np.column_stack([ball[:, 0], players_x]), axis=1)
    aim_x = _smooth(0.35 * np.nan_to_num(centre_x, nan=0.0), sigma)
    aim_depth = c[2] / np.tan(framing.tilt)  # ground distance to the nominal aim point
    depth = _smooth(aim_depth + 0.08 * np.where(np.isfinite(ball[:, 1]), ball[:, 1], 0.0), sigma)
    pan = np.arctan2(aim_x - c[0], depth)
    tilt = np.arctan2(c[2], np.hypot(aim_x - c[0], depth))
    # Zoom drifts a few percent over tens of seconds, as operators reframe.
    zoom = 1.0 + 0.04 * np.sin(2 * np.pi * script.t / rng.uniform(25, 60) + rng.uniform(0, 6))
    focal = framing.focal * zoom

    need_tilt, need_focal = keep_near_player_in(
        framing, pan, tilt, focal, near_xy, config.feet_bottom, config.far_baseline_height[0]
    )
    # The correction is widened before smoothing so that the smooth move still covers every
    # frame that needed it: the camera starts tilting down before the player gets there.
    reach = int(round(2.5 * config.fit_sigma_s * fps)) * 2 + 1
    extra_tilt = maximum_filter1d(need_tilt - tilt, reach, mode="nearest")
    zoom_out = minimum_filter1d(need_focal / focal, reach, mode="nearest")
    tilt = tilt + _smooth(extra_tilt, config.fit_sigma_s * fps)
    focal = focal * _smooth(zoom_out, config.fit_sigma_s * fps)

    # Shake: small, band-limited pointing noise (a few hundredths of a degree).
    shake = gaussian_filter1d(rng.normal(0, 1, (n, 2)), sigma=2.0, axis=0)
    shake *= np.radians(config.shake_deg) / max(shake.std(), 1e-9)
    pan, tilt = pan + shake[:, 0], tilt + shake[:, 1]
    forward = np.column_stack(
        [np.cos(tilt) * np.sin(pan), np.cos(tilt) * np.cos(pan), -np.sin(tilt)]
    )
    hfov = np.degrees(2 * np.arctan(width / (2 * focal)))
    return [look_at(c, c + forward[i], hfov[i], width, height, k1=k1) for i in range(n)]


def replay_cameras(width: int, height: int, rng: np.random.Generator) -> list[Camera]:
    """Other angles used for replays: high behind the far end, low beside the net, a corner."""
    spots = [
        (np.array([0.0, HALF_LENGTH + 14.0, 9.0]), 45.0),
        (np.array([-11.0, 0.5, 2.5]), 60.0),
        (np.array([9.5, -HALF_LENGTH - 6.0, 6.0]), 50.0),
        (np.array([0.0, -HALF_LENGTH - 5.0, 2.0]), 55.0),
    ]
    out = []
    for pos, fov in spots:
        jitter = rng.normal(0, 0.3, 3)
        out.append(look_at(pos + jitter, np.array([0.0, 0.0, 0.5]), fov, width, height))
    return out


def replay_view(base: Camera, target: np.ndarray) -> Camera:
    """The replay camera `base` turned towards `target` (3,), same centre and zoom."""
    hfov = 2 * np.degrees(np.arctan(base.width / (2 * base.K[0, 0])))
    return look_at(base.centre, target, hfov, base.width, base.height, k1=base.k1)


def _cutaway_sequence(
    rng: np.random.Generator, seconds: float, config: DirectorConfig, changeover: bool
) -> list[tuple[str, float]]:
    kinds = list(CUTAWAYS)
    weights = np.array([config.cutaway_weights[k] for k in kinds], dtype=np.float64)
    if changeover:
        weights = weights * np.array([1.0, 1.0, 2.5])  # stats and score graphics at changeovers
    weights /= weights.sum()
    seq: list[tuple[str, float]] = []
    left = seconds
    prev = ""
    while left > 1.0:
        kind = str(rng.choice(kinds, p=weights))
        if kind == prev:
            continue
        length = min(left, _uniform(rng, config.cutaway_s[kind]))
        seq.append((kind, length))
        left -= length
        prev = kind
    if seq and left > 0:
        seq[-1] = (seq[-1][0], seq[-1][1] + left)
    return seq


def plan_broadcast(
    script,
    width: int,
    height: int,
    seed: int | np.random.Generator = 0,
    config: DirectorConfig | None = None,
) -> BroadcastPlan:
    """Cut the broadcast of `script` (a MatchScript) into shots and aim the cameras."""
    config = config or DirectorConfig()
    rng = np.random.default_rng(seed)
    fps = float(script.fps)
    n = len(script.t)
    duration = n / fps

    # Spans of the main camera: around each point; everything else is a break.
    spans: list[tuple[float, float]] = []
    for row in script.points.itertuples():
        spans.append(
            (
                max(0.0, row.t_start - _uniform(rng, config.lead_in)),
                min(duration, row.t_end + _uniform(rng, config.tail)),
            )
        )
    spans.sort()
    merged: list[list[float]] = []
    for a, b in spans:
        if merged and a - merged[-1][1] < config.min_gap_s:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    if not merged:
        merged = [[0.0, duration]]

    changeovers = list(getattr(script, "changeovers", []) or [])
    timeline: list[tuple[str, float, float, dict]] = []  # kind, t0, t1, extras
    cursor = 0.0
    point_ends = list(script.points.t_end) if len(script.points) else []
    for a, b in merged:
        if a > cursor:
            timeline.extend(_break_shots(rng, cursor, a, fps, config, point_ends, changeovers))
        timeline.append(("matchplay", a, b, {}))
        cursor = b
    if cursor < duration:
        timeline.extend(_break_shots(rng, cursor, duration, fps, config, point_ends, changeovers))

    shots: list[Shot] = []
    for kind, t0, t1, extra in timeline:
        start, end = round(t0 * fps), round(t1 * fps)
        if shots and start < shots[-1].end:
            start = shots[-1].end
        end = min(end, n)
        if end <= start:
            continue
        dissolve = 0
        if (
            shots
            and kind != "replay"
            and shots[-1].kind != "replay"
            and rng.random() < config.dissolve_probability
        ):
            dissolve = min(round(config.dissolve_s * fps), (end - start) // 2)
        shots.append(
            Shot(
                kind=kind,
                start=start,
                end=end,
                seed=int(rng.integers(2**31)),
                dissolve=dissolve,
                **extra,
            )
        )
    # Close any rounding gaps so every frame has a shot.
    fixed: list[Shot] = []
    for i, s in enumerate(shots):
        start = 0 if i == 0 else fixed[-1].end
        end = n if i == len(shots) - 1 else s.end
        fixed.append(Shot(**{**s.__dict__, "start": start, "end": max(end, start + 1)}))
    shots = fixed

    shot_index = np.empty(n, dtype=np.int64)
    scene = np.empty(n, dtype=object)
    for i, s in enumerate(shots):
        shot_index[s.start : s.end] = i
        scene[s.start : s.end] = s.kind
        if s.dissolve and i > 0:
            half = s.start + s.dissolve // 2
            scene[s.start : half] = shots[i - 1].kind
    # Replay wipes straddle the cut into and out of each replay: the band covers the frame
    # (progress 0.5) exactly at the cut, so the switch underneath is hidden, as on air.
    wipe = np.full(n, np.nan)
    for s in shots:
        if s.kind != "replay" or not s.wipe:
            continue
        for cut in (s.start, s.end):
            frames = np.arange(cut - s.wipe, cut + s.wipe)
            keep = (frames >= 0) & (frames < n)
            wipe[frames[keep]] = ((frames - (cut - s.wipe) + 0.5) / (2 * s.wipe))[keep]
            scene[frames[keep]] = "replay"
    return BroadcastPlan(
        fps=fps,
        wipe_progress=wipe,
        n_frames=n,
        shots=shots,
        shot_index=shot_index,
        scene=scene,
        main_cameras=main_camera_path(script, width, height, rng, config),
        replay_cameras=replay_cameras(width, height, rng),
        width=width,
        height=height,
    )


def _break_shots(
    rng,
    t0: float,
    t1: float,
    fps: float,
    config: DirectorConfig,
    point_ends: list[float],
    changeovers: list[tuple[float, float]],
) -> list[tuple[str, float, float, dict]]:
    """Fill the break [t0, t1) with a replay of the point just ended and cutaways."""
    out: list[tuple[str, float, float, dict]] = []
    cursor = t0
    ended = [e for e in point_ends if e <= t0 + 1e-6]
    changeover = any(a - 5.0 <= t0 <= b for a, b in changeovers)
    if ended and rng.random() < config.replay_probability:
        source = _uniform(rng, config.replay_source)
        length = source / config.replay_rate + 2 * config.wipe_s
        if length < (t1 - t0) - 1.0:
            extra = {
                "replay_t0": max(0.0, ended[-1] - source),
                "replay_rate": config.replay_rate,
                "wipe": max(1, round(0.5 * config.wipe_s * fps)),
                "replay_camera": int(rng.integers(4)),
            }
            out.append(("replay", cursor, cursor + length, extra))
            cursor += length
    for kind, length in _cutaway_sequence(rng, t1 - cursor, config, changeover):
        out.append((kind, cursor, cursor + length, {}))
        cursor += length
    if cursor < t1:
        if out:
            k, a, _, e = out[-1]
            out[-1] = (k, a, t1, e)
        else:
            out.append(("matchplay", t0, t1, {}))
    return out
