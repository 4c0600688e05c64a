"""The broadcast director: which shot is on air at every frame, and where each camera points.

A real broadcast is half matchplay from the main camera and half everything else: close-ups of
the players, crowd shots, slow-motion replays from another angle framed by a wipe graphic, and
full-screen graphics, joined by hard cuts and the odd dissolve. The director lays these over a
match script: the main camera is on air from a few seconds before each serve to a second or
two after the point ends, and the break between points is filled with cutaways. The main camera
pans, tilts and zooms about a fixed centre to follow play, with a little shake, so any two of
its frames differ by a pure image homography (DESIGN.md's canonical-view property).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d

from courtnav.geometry import Camera, look_at
from courtnav.geometry.court import HALF_LENGTH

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
    # (median about 21), 8-13.5 m high; the near doubles baseline spans 54-75 % of the width
    # and the far baseline sits at 19-30 % of the height.
    camera_distance: tuple[float, float] = (17.0, 28.0)
    camera_height: tuple[float, float] = (8.5, 13.0)
    near_baseline_span: tuple[float, float] = (0.58, 0.72)
    far_baseline_height: tuple[float, float] = (0.20, 0.28)
    k1: tuple[float, float] = (-0.03, -0.008)  # DESIGN.md: real broadcast lenses
    shake_deg: float = 0.015

    def __post_init__(self) -> None:
        if not 0 <= self.replay_probability <= 1 or not 0 <= self.dissolve_probability <= 1:
            raise ValueError("probabilities must lie in [0, 1]")
        if not 0 < self.replay_rate <= 1:
            raise ValueError(f"replay_rate must be in (0, 1], got {self.replay_rate}")
        if set(self.cutaway_s) != set(CUTAWAYS) or set(self.cutaway_weights) != set(CUTAWAYS):
            raise ValueError(f"cutaway_s and cutaway_weights need exactly the keys {CUTAWAYS}")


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
    quantity is monotonic in one parameter when the other is fixed).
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


def _follow_target(script, sigma_frames: float, aim_y: float) -> np.ndarray:
    """(F, 3) smooth look-at points: the main camera follows play laterally and in depth."""
    ball = np.asarray(script.ball_position, dtype=np.float64)
    players = np.asarray(script.player_state, dtype=np.float64)[:, :, :2]
    centre_x = np.nanmean(np.column_stack([ball[:, 0], players[:, 0, 0], players[:, 1, 0]]), axis=1)
    centre_x = np.nan_to_num(centre_x, nan=0.0)
    depth = np.where(np.isfinite(ball[:, 1]), ball[:, 1], 0.0)
    x = gaussian_filter1d(0.35 * centre_x, sigma_frames, mode="nearest")
    y = gaussian_filter1d(aim_y + 0.08 * depth, sigma_frames, mode="nearest")
    return np.column_stack([x, y, np.zeros_like(x)])


def main_camera_path(
    script, width: int, height: int, rng: np.random.Generator, config: DirectorConfig
) -> list[Camera]:
    """The main camera at every frame: fixed centre, slow pan/tilt/zoom following play."""
    fps = float(script.fps)
    n = len(script.t)
    centre = np.array(
        [
            rng.uniform(-0.15, 0.15),
            -HALF_LENGTH - _uniform(rng, config.camera_distance),
            _uniform(rng, config.camera_height),
        ]
    )
    aim_y, hfov0 = frame_court(
        centre,
        width,
        height,
        span=_uniform(rng, config.near_baseline_span),
        far_v=_uniform(rng, config.far_baseline_height),
    )
    k1 = _uniform(rng, config.k1)
    target = _follow_target(script, sigma_frames=1.2 * fps, aim_y=aim_y)
    # Zoom drifts a few percent over tens of seconds, as operators reframe.
    zoom = 1.0 + 0.04 * np.sin(2 * np.pi * script.t / rng.uniform(25, 60) + rng.uniform(0, 6))
    # Shake: small, band-limited pointing noise (a few hundredths of a degree).
    shake = gaussian_filter1d(rng.normal(0, 1, (n, 2)), sigma=2.0, axis=0)
    shake *= config.shake_deg / max(shake.std(), 1e-9)
    dist = np.linalg.norm(target - centre, axis=1)
    offsets = np.radians(shake) * dist[:, None]
    cameras = []
    for i in range(n):
        aim = target[i] + np.array([offsets[i, 0], 0.0, offsets[i, 1]])
        cameras.append(look_at(centre, aim, hfov0 / zoom[i], width, height, k1=k1))
    return cameras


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
