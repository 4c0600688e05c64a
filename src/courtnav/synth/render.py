"""What the broadcast main camera sees during play: court, arena, net, players, ball, overlays.

:class:`MatchplayRenderer` draws one frame per :meth:`~MatchplayRenderer.render` call for any
:class:`~courtnav.geometry.Camera` and :class:`FrameState`, and returns the image with its
ground truth (:class:`RenderOutput`). Everything is drawn in the *seen* (distorted) image of the
camera: its ``k1`` bends the court lines, and every pixel position in the truth comes from
``camera.project``.

How a frame is made, and why it is fast (one core; ``bench/bench_render.py`` measures it):

1. **Static arena** (ground with its texture and painted lines, net shadow, back and side walls
   with sponsor boards, stands with a crowd, umpire, line judges, ball kids) does not change
   while a broadcast camera pans and zooms about its fixed centre. So it is drawn once into a
   wide pinhole *reference view* from that centre (supersampled 2x and area-averaged, so lines
   a pixel thin stay smooth and unbroken), and every frame is one ``cv2.remap`` of it: each seen
   pixel is undistorted (DESIGN.md's radial model, a map precomputed per size and ``k1``) and
   carried into the reference by the rotation-and-zoom homography ``K_ref R_ref R^T K^-1``. The
   surround therefore moves exactly as a real one does when the camera pans. The reference's
   orientation and focal length are the frame camera's rounded to a grid (0.3 of the field
   of view, an eighth of an octave of zoom), so a slow pan reuses one reference for many
   frames, a new one is drawn (about a second) only past a grid step or at a new centre, and
   a frame never depends on the frames drawn before it. A camera that has not moved at all
   reuses the previous background outright.
2. **Shadows** of the ball and the players on the ground.
3. **Objects** in depth order (painter's algorithm): players (seated wheelchair figures projected
   from 3D body points, so their size is their perspective size), the ball (a capsule along its
   projected path over the exposure, its brightness spread so the streak holds the energy of
   one ball) and the net (mesh tint, white band, centre strap, posts) between the objects on
   either side of it.
4. **Camera effects**: a slow brightness drift (lighting), then sensor noise (precomputed tiles,
   offset per frame). H.264 compression is the writer's job.
5. **Overlays** (not lit, not noisy, not distorted): the scoreboard box and a broadcaster logo.

Truth rules (``ball_visible`` is False when any holds):

- ``"outside"``: no ball, the ball at or behind the camera plane, or its centre's projection
  outside the image ``[0, W-1] x [0, H-1]``;
- ``"net"``: the ball is on the other side of the net plane (``y = 0``) from the camera and the
  ray from the camera to its centre crosses that plane between the posts (``|x| <= NET_POST_X``)
  below the top of the band (``0 <= z <= net_top_z(x)``). The mesh is see-through in the image
  (the ball stays faintly visible through its tint), but a detector cannot rely on it there;
- ``"player"``: a player is drawn in front of the ball (nearer the camera) and the ball's centre
  pixel falls on that player's opaque silhouette (torso, head, limbs, seat; not the see-through
  wheel discs or racket strings);
- ``"overlay"``: the ball's centre pixel is under the scoreboard box.

``ball_pixel`` is ``camera.project`` of the ball centre at the frame time (NaN without a ball);
the motion streak is centred on it (the exposure runs from ``t - e/2`` to ``t + e/2``).
``player_pixels`` are the projected foot points: the midpoint between the two big wheels' ground
contacts, which is the chair position ``(x, y)`` of the state.

Known simplifications: static people (umpire, ball kids) are part of the background, so a far
player who passes behind the umpire's chair is drawn over it; a ball that bounces within the
exposure is mirrored at the ground rather than simulated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from courtnav.geometry import (
    COURT_LINES,
    DOUBLES_HALF_WIDTH,
    HALF_LENGTH,
    LINE_WIDTHS,
    NET_HEIGHT_POST,
    NET_POST_X,
    RUNOFF,
    Camera,
    broadcast_camera,
    net_top_z,
    undistort,
)
from courtnav.synth.styles import Colour, Style, get_style

__all__ = [
    "BALL_RADIUS",
    "MAX_SIZE",
    "MIN_SIZE",
    "FrameState",
    "MatchplayRenderer",
    "RenderOutput",
    "player_body_points",
]

FloatArray = NDArray[np.float64]

BALL_RADIUS = 0.0335  # m (6.7 cm ball)
MIN_SIZE = (640, 360)
MAX_SIZE = (1920, 1080)
GRAVITY = 9.81

# Arena layout (m): sponsor-board walls a little outside the run-off rectangle (tour courts
# leave room beside the court for the umpire, benches and ball kids), stands behind them.
_WALL_X, _WALL_Y = RUNOFF[1] + 2.0, RUNOFF[3] + 1.5
_WALL_HEIGHT = 1.0
_STAND_GAP = 1.2  # walkway between the boards and the first row
_STAND_RISE = 0.7  # the first row sits this far above the board top
_STAND_DEPTH = 22.0  # along the slope
_STAND_SLOPE = math.radians(30.0)

# Reference view: how much wider than the frame (pan room) and how finely it is drawn.
_REF_MARGIN = 1.6
_REF_SUPERSAMPLE = 2
_REF_CACHE = 4
_NET_CELL = 0.045  # m, net mesh squares
_MAP_STEP = 8  # px between the exactly computed nodes of the per-frame remap

# Wheelchair and seated body (m), chair frame: origin at the foot point (midpoint of the big
# wheels' ground contacts), f forward along the heading, r to the chair's right, z up.
_WHEEL_RADIUS = 0.32
_TRACK = 0.70  # distance between the big wheels' ground contacts
_CAMBER = math.radians(16.0)
_CASTER_RADIUS = 0.065
_HIP_HEIGHT = 0.54
_TORSO_LENGTH = 0.42
_NECK = 0.12
_HEAD_RADIUS = 0.11
_ARM_LENGTH = 0.58
_RACKET_LENGTH = 0.68
_RACKET_HOOP = (0.17, 0.13)  # semi-axes of the head, along and across the racket

# Swing keyframes over the phase s (0 rest, 0.5 contact): racket-arm azimuth (from forward
# towards the racket side), elevation, extra racket tilt up, and the trunk turn (+ = racket
# shoulder back).
_SWING_S = np.array([0.0, 0.15, 0.32, 0.5, 0.68, 0.85, 1.0])
_SWING_AZIMUTH = np.radians([25.0, 90.0, 150.0, 75.0, -10.0, -55.0, -70.0])
_SWING_ELEVATION = np.radians([-45.0, -25.0, -5.0, -18.0, 15.0, 40.0, 50.0])
_SWING_TILT = np.array([1.3, 0.9, 0.5, 0.1, 0.5, 1.0, 1.2])
_SWING_TURN = np.radians([0.0, 25.0, 55.0, 10.0, -35.0, -50.0, -50.0])
_SWING_LEAN = np.radians([8.0, 12.0, 15.0, 22.0, 18.0, 12.0, 10.0])

_NAMES = (
    "Moreau",
    "Kovac",
    "Tanaka",
    "Silva",
    "Okafor",
    "Lindqvist",
    "Novak",
    "Haddad",
    "Brennan",
    "Ivanova",
    "Rossi",
    "Meyer",
    "Duarte",
    "Sato",
)

_SHIFT = 4  # fixed-point bits for cv2 drawing (1/16 px)
_ONE = 1 << _SHIFT


# --- frame state and output ------------------------------------------------------------------


def _vector(value: ArrayLike, name: str, shape: tuple[int, ...], allow_nan: bool) -> FloatArray:
    arr = np.array(value, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if np.isinf(arr).any() or (not allow_nan and np.isnan(arr).any()):
        raise ValueError(f"{name} must be finite{' or NaN' if allow_nan else ''}, got {arr}")
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True)
class FrameState:
    """What is on court at time ``t`` (s).

    ``ball_position`` (3,) and ``ball_velocity`` (3,) in the court frame, all NaN when no ball
    is in play; ``players`` (2, 5) wheelchair states ``(x, y, heading, v, omega)`` with index 0
    the near player; ``swing`` (2,) racket phase in [0, 1] (0 rest, 0.5 contact);
    ``handedness`` (2,) +1 right-handed, -1 left-handed; ``score_text`` the scoreboard text
    ("6-4 2-1 30-15": per token, the first number belongs to row 0). ``names`` and ``server``
    (0, 1 or -1 for no marker) are optional scoreboard extras.
    """

    t: float
    ball_position: FloatArray
    ball_velocity: FloatArray
    players: FloatArray
    swing: FloatArray
    handedness: FloatArray
    score_text: str = ""
    names: tuple[str, str] | None = None
    server: int = -1

    def __post_init__(self) -> None:
        if not math.isfinite(float(self.t)):
            raise ValueError(f"t must be finite, got {self.t}")
        object.__setattr__(self, "t", float(self.t))
        pos = _vector(self.ball_position, "ball_position", (3,), allow_nan=True)
        vel = _vector(self.ball_velocity, "ball_velocity", (3,), allow_nan=True)
        if np.isnan(pos).any() and not np.isnan(pos).all():
            raise ValueError(f"ball_position must be all finite or all NaN, got {pos}")
        if np.isfinite(pos).all() and np.isnan(vel).any():
            raise ValueError(f"ball_velocity must be finite when the ball is in play, got {vel}")
        players = _vector(self.players, "players", (2, 5), allow_nan=False)
        swing = _vector(self.swing, "swing", (2,), allow_nan=False)
        if ((swing < 0) | (swing > 1)).any():
            raise ValueError(f"swing must lie in [0, 1], got {swing}")
        hand = _vector(self.handedness, "handedness", (2,), allow_nan=False)
        if not np.isin(hand, (-1.0, 1.0)).all():
            raise ValueError(f"handedness must be +1 or -1, got {hand}")
        if not isinstance(self.score_text, str):
            raise ValueError(f"score_text must be a string, got {self.score_text!r}")
        if self.names is not None and (
            len(self.names) != 2 or not all(isinstance(n, str) for n in self.names)
        ):
            raise ValueError(f"names must be two strings, got {self.names!r}")
        if self.server not in (-1, 0, 1):
            raise ValueError(f"server must be -1, 0 or 1, got {self.server!r}")
        object.__setattr__(self, "ball_position", pos)
        object.__setattr__(self, "ball_velocity", vel)
        object.__setattr__(self, "players", players)
        object.__setattr__(self, "swing", swing)
        object.__setattr__(self, "handedness", hand)

    @property
    def has_ball(self) -> bool:
        return bool(np.isfinite(self.ball_position).all())


@dataclass(frozen=True)
class RenderOutput:
    """One rendered frame and its truth.

    ``image`` (H, W, 3) uint8 BGR; ``ball_pixel`` (2,) projected ball centre in the seen image
    (NaN without a ball or behind the camera); ``ball_visible`` (in view and not hidden, see
    the module notes); ``ball_occluder`` why not: "" when visible, else "outside", "net",
    "player" or "overlay"; ``ball_radius_px`` the ball's projected radius (NaN without one);
    ``player_pixels`` (2, 2) projected foot points (NaN rows behind the camera).
    """

    image: NDArray[np.uint8]
    ball_pixel: FloatArray
    ball_visible: bool
    player_pixels: FloatArray
    ball_occluder: str = ""
    ball_radius_px: float = math.nan


# --- small geometry helpers ------------------------------------------------------------------


def _clip_near(X: FloatArray, R: FloatArray, t: FloatArray, z_min: float) -> FloatArray:
    """Polygon ``X`` (N, 3) clipped to the half-space in front of the camera (depth >= z_min).

    Sutherland-Hodgman against one plane; returns (M, 3), M = 0 when all of it is behind.
    """
    depth = X @ R[2] + t[2]
    out: list[FloatArray] = []
    n = len(X)
    for i in range(n):
        a, b = X[i], X[(i + 1) % n]
        da, db = depth[i], depth[(i + 1) % n]
        if da >= z_min:
            out.append(a)
        if (da >= z_min) != (db >= z_min):
            out.append(a + (b - a) * (z_min - da) / (db - da))
    return np.array(out) if out else np.zeros((0, 3))


def _fixed(uv: FloatArray) -> NDArray[np.int32]:
    """Pixel coordinates (N, 2) -> cv2 fixed-point int32 (N, 2) with ``_SHIFT`` bits."""
    return np.round(uv * _ONE).astype(np.int32)


def _px_per_m(camera: Camera | _Projection, X: FloatArray) -> FloatArray:
    """Image scale (px per m) at world points ``X`` (N, 3) for objects facing the camera."""
    return camera.K[0, 0] / np.maximum(camera.depth(X), 1e-6)


def _bbox(uv: FloatArray, pad: float, width: int, height: int) -> tuple[int, int, int, int] | None:
    """Integer ROI ``(x0, y0, x1, y1)`` around ``uv`` (N, 2) grown by ``pad``, in the image."""
    ok = np.isfinite(uv).all(axis=1)
    if not ok.any():
        return None
    lo = np.floor(uv[ok].min(axis=0) - pad).astype(int)
    hi = np.ceil(uv[ok].max(axis=0) + pad).astype(int) + 1
    x0, y0 = max(lo[0], 0), max(lo[1], 0)
    x1, y1 = min(hi[0], width), min(hi[1], height)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1, y1


def _rng_for_frame(seed: int, t: float) -> np.random.Generator:
    """Per-frame generator that depends only on (seed, t), so frames render in any order."""
    bits = int(np.array(t, dtype=np.float64).view(np.uint64))
    return np.random.default_rng([seed, bits & 0xFFFFFFFF, bits >> 32])


def _shadow_on_ground(X: FloatArray, light: FloatArray) -> FloatArray:
    """Points ``X`` (N, 3) moved along the light direction onto the ground ``z = 0``."""
    out = X.copy()
    out[:, :2] -= X[:, 2:3] * (light[:2] / light[2])
    out[:, 2] = 0.0
    return out


class _Projection:
    """``Camera.project`` and ``depth`` for drawing, without the per-call overhead.

    The seen radius solves the same cubic as :func:`courtnav.geometry.distort` by Newton's
    method from a second-order start (two or three steps inside the frame), agreeing with it
    to 1e-9 px at a fraction of the cost on small point sets. The truth (``ball_pixel``,
    ``player_pixels``) still comes from the camera itself.
    """

    def __init__(self, camera: Camera) -> None:
        self.K, self.R, self.t = camera.K, camera.R, camera.t
        self.k1, self.width, self.height = camera.k1, camera.width, camera.height
        self._c = np.array([(camera.width - 1) / 2.0, (camera.height - 1) / 2.0])
        self._half = camera.width / 2.0
        self._r_max = (2.0 / 3.0) * math.sqrt(-1.0 / (3.0 * self.k1)) if self.k1 < 0 else math.inf

    def depth(self, X: ArrayLike) -> FloatArray:
        X = np.asarray(X, dtype=np.float64)
        return X @ self.R[2] + self.t[2]

    def project(self, X: ArrayLike, behind: str = "nan") -> FloatArray:
        X = np.asarray(X, dtype=np.float64)
        single = X.ndim == 1
        Xc = np.atleast_2d(X) @ self.R.T + self.t
        with np.errstate(invalid="ignore", divide="ignore"):
            q = Xc @ self.K.T
            uv = q[:, :2] / q[:, 2:]
        uv[~(Xc[:, 2] > 1e-9)] = np.nan
        if self.k1 != 0.0:
            d = (uv - self._c) / self._half
            r_u = np.sqrt((d**2).sum(axis=1))
            k1 = self.k1
            r_fold = math.sqrt(-1.0 / (3.0 * k1)) if k1 < 0 else math.inf
            # The series start is good wherever the lens term is small (all of a real frame).
            small = np.abs(k1) * r_u**2 < 0.1
            series = r_u * (1.0 - k1 * r_u**2 + 3.0 * k1**2 * r_u**4)
            rho = np.minimum(np.where(small, series, r_u), r_fold)
            for _ in range(30):  # two or three steps inside the frame, more near the fold
                slope = 1.0 + 3.0 * k1 * rho**2
                # At the fold (slope 0) the point has no seen position: it becomes NaN below.
                step = (rho * (1.0 + k1 * rho**2) - r_u) / np.where(slope > 0, slope, np.inf)
                rho = np.clip(rho - step, 0.0, r_fold)
                if not (np.abs(step) > 1e-13).any():
                    break
            with np.errstate(invalid="ignore", divide="ignore"):
                scale = np.where(r_u > 0, rho / np.where(r_u > 0, r_u, 1.0), 1.0)
            uv = self._c + d * (scale * self._half)[:, None]
            uv[r_u > self._r_max] = np.nan
        return uv[0] if single else uv


# --- 3D parts: the drawing primitives of people and chairs ----------------------------------


class _Part(NamedTuple):
    """One primitive in world coordinates.

    kind: "hull" (filled convex hull), "poly" (filled polygon in point order), "line" (open
    polyline), "loop" (closed polyline), "sphere" (points[0] centre); ``width`` is the line
    width or sphere radius in metres; ``alpha`` < 1 blends (see-through parts); ``opaque``
    parts make up the silhouette that hides the ball.
    """

    kind: str
    points: FloatArray
    width: float
    colour: Colour
    alpha: float = 1.0
    opaque: bool = False


@dataclass(frozen=True)
class _Kit:
    shirt: Colour
    shorts: Colour
    skin: Colour
    hair: Colour
    shoe: Colour
    frame: Colour
    tyre: Colour
    racket: Colour


def _circle3d(
    centre: FloatArray, a: FloatArray, b: FloatArray, radius: float, n: int
) -> FloatArray:
    phi = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return centre + radius * (np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b)


def _unit(v: FloatArray) -> FloatArray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v


def _rotz(v: FloatArray, angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def _swing_pose(s: float) -> tuple[float, float, float, float, float]:
    """(azimuth, elevation, racket tilt, trunk turn, lean) of the swing phase ``s``."""
    return tuple(  # type: ignore[return-value]
        float(np.interp(s, _SWING_S, k))
        for k in (_SWING_AZIMUTH, _SWING_ELEVATION, _SWING_TILT, _SWING_TURN, _SWING_LEAN)
    )


def player_body_points(state: ArrayLike, swing: float, handedness: float) -> dict[str, FloatArray]:
    """Key 3D points (m, court frame) of a seated wheelchair player.

    ``state`` (5,) is ``(x, y, heading, v, omega)``. Returns a dict of (3,) points: ``foot``
    (midpoint of the big wheels' ground contacts), ``hip``, ``shoulder`` (centre),
    ``head`` (centre), ``head_top``, ``hand`` (racket hand), ``racket_head`` (centre of the
    strings), ``left_hub`` and ``right_hub``; and the unit vectors ``f`` (chair forward),
    ``r`` (chair right), ``f_t``, ``r_t``, ``up_t`` (trunk axes), ``arm_dir``, ``racket_dir``.
    """
    st = _vector(state, "state", (5,), allow_nan=False)
    if not 0.0 <= swing <= 1.0:
        raise ValueError(f"swing must lie in [0, 1], got {swing}")
    if handedness not in (-1.0, 1.0):
        raise ValueError(f"handedness must be +1 or -1, got {handedness}")
    return _body(st, float(swing), float(handedness))


def _body(st: FloatArray, swing: float, hand: float) -> dict[str, FloatArray]:
    x, y, heading = st[0], st[1], st[2]
    f = np.array([math.cos(heading), math.sin(heading), 0.0])
    r = np.array([math.sin(heading), -math.cos(heading), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    foot = np.array([x, y, 0.0])
    azimuth, elevation, tilt, turn, lean = _swing_pose(swing)
    # The trunk turns about the vertical: the racket shoulder goes back in the backswing.
    turn_angle = hand * turn
    f_t, r_t = _rotz(f, turn_angle), _rotz(r, turn_angle)
    hip = foot + 0.05 * f + _HIP_HEIGHT * z
    up_t = math.cos(lean) * z + math.sin(lean) * f_t
    shoulder = hip + _TORSO_LENGTH * up_t
    head = shoulder + (_NECK + _HEAD_RADIUS) * up_t
    s_racket = shoulder + hand * 0.19 * r_t
    arm_dir = (
        math.cos(elevation) * (math.cos(azimuth) * f + math.sin(azimuth) * hand * r)
        + math.sin(elevation) * z
    )
    hand_pt = s_racket + _ARM_LENGTH * arm_dir
    racket_dir = _unit(arm_dir + tilt * z)
    racket_head = hand_pt + (_RACKET_LENGTH - _RACKET_HOOP[0]) * racket_dir
    hubs = {}
    for name, side in (("left_hub", -1.0), ("right_hub", 1.0)):
        contact = foot + side * _TRACK / 2 * r
        hubs[name] = contact + _WHEEL_RADIUS * (
            math.cos(_CAMBER) * z - side * math.sin(_CAMBER) * r
        )
    return {
        "foot": foot,
        "hip": hip,
        "shoulder": shoulder,
        "head": head,
        "head_top": head + _HEAD_RADIUS * np.array([0.0, 0.0, 1.0]),
        "hand": hand_pt,
        "racket_head": racket_head,
        "racket_dir": racket_dir,
        "arm_dir": arm_dir,
        "f": f,
        "r": r,
        "f_t": f_t,
        "r_t": r_t,
        "up_t": up_t,
        **hubs,
    }


def _player_parts(st: FloatArray, swing: float, hand: float, kit: _Kit) -> list[_Part]:
    """The primitives of a seated player in a tennis wheelchair (see ``_body`` for the frame)."""
    b = _body(st, swing, hand)
    f, r, f_t, r_t, up_t = b["f"], b["r"], b["f_t"], b["r_t"], b["up_t"]
    z = np.array([0.0, 0.0, 1.0])
    foot, hip, shoulder = b["foot"], b["hip"], b["shoulder"]
    parts: list[_Part] = []

    # Big cambered wheels: see-through spoke disc, tyre, hub.
    for side, hub in ((-1.0, b["left_hub"]), (1.0, b["right_hub"])):
        wheel_up = math.cos(_CAMBER) * z - side * math.sin(_CAMBER) * r
        rim = _circle3d(hub, f, wheel_up, _WHEEL_RADIUS - 0.02, 20)
        parts.append(_Part("poly", rim, 0.0, kit.frame, alpha=0.35))
        parts.append(_Part("loop", rim, 0.04, kit.tyre))
        push = _circle3d(hub + side * 0.03 * r, f, wheel_up, _WHEEL_RADIUS - 0.05, 16)
        parts.append(_Part("loop", push, 0.015, (160, 160, 165)))
        parts.append(_Part("sphere", hub[None], 0.03, (170, 170, 175)))
    # Front casters and their forks.
    for side in (-1.0, 1.0):
        c = foot + 0.50 * f + side * 0.17 * r + _CASTER_RADIUS * z
        parts.append(_Part("loop", _circle3d(c, f, z, _CASTER_RADIUS, 10), 0.025, kit.tyre))
        parts.append(_Part("line", np.stack([c, c + 0.17 * z - 0.03 * f]), 0.02, kit.frame))
    # Frame: side tubes down to the footrest, footrest, seat and low backrest.
    seat_z = 0.50
    for side in (-1.0, 1.0):
        tube = np.stack(
            [
                foot - 0.08 * f + side * 0.19 * r + 0.46 * z,
                foot + 0.42 * f + side * 0.15 * r + 0.40 * z,
                foot + 0.52 * f + side * 0.11 * r + 0.13 * z,
            ]
        )
        parts.append(_Part("line", tube, 0.03, kit.frame))
    parts.append(
        _Part(
            "line",
            np.stack([foot + 0.53 * f - 0.12 * r, foot + 0.53 * f + 0.12 * r]) + 0.12 * z,
            0.05,
            kit.frame,
        )
    )
    seat = np.stack(
        [
            foot + a * f + s * 0.20 * r + seat_z * z
            for a, s in ((-0.08, -1), (0.36, -1), (0.36, 1), (-0.08, 1))
        ]
    )
    parts.append(_Part("poly", seat, 0.0, kit.frame, opaque=True))
    back = np.stack(
        [
            foot - 0.09 * f + s * 0.17 * r + h * z
            for s, h in ((-1, seat_z), (-1, 0.68), (1, 0.68), (1, seat_z))
        ]
    )
    parts.append(_Part("poly", back, 0.0, kit.frame, opaque=True))

    # Legs: thighs forward at seat height, shins down to the footrest.
    for side in (-1.0, 1.0):
        knee = foot + 0.42 * f + side * 0.10 * r + 0.58 * z
        ankle = foot + 0.50 * f + side * 0.09 * r + 0.17 * z
        parts.append(
            _Part("line", np.stack([hip + side * 0.10 * r, knee]), 0.15, kit.shorts, opaque=True)
        )
        parts.append(_Part("line", np.stack([knee, ankle]), 0.10, kit.skin, opaque=True))
        parts.append(_Part("sphere", (ankle + 0.04 * f - 0.02 * z)[None], 0.055, kit.shoe))

    # Torso as a box (its hull is the right silhouette from any side), head with hair.
    corners = [
        c + sr * w * r_t + sf * d * f_t
        for c, w, d in ((hip, 0.16, 0.10), (shoulder, 0.20, 0.11))
        for sr in (-1, 1)
        for sf in (-1, 1)
    ]
    parts.append(_Part("hull", np.stack(corners), 0.0, kit.shirt, opaque=True))
    head = b["head"]
    parts.append(_Part("line", np.stack([shoulder, head]), 0.10, kit.skin, opaque=True))
    parts.append(_Part("sphere", head[None], _HEAD_RADIUS, kit.skin, opaque=True))
    parts.append(
        _Part("sphere", (head + 0.01 * up_t - 0.03 * f_t)[None], 0.1, kit.hair, opaque=True)
    )

    # Racket arm and racket.
    s_racket = shoulder + hand * 0.19 * r_t
    hand_pt, arm_dir = b["hand"], b["arm_dir"]
    elbow = s_racket + 0.5 * _ARM_LENGTH * arm_dir - 0.04 * z
    parts.append(_Part("line", np.stack([s_racket, elbow]), 0.09, kit.skin, opaque=True))
    parts.append(_Part("line", np.stack([elbow, hand_pt]), 0.07, kit.skin, opaque=True))
    e = b["racket_dir"]
    hoop_a, hoop_b = _RACKET_HOOP
    throat = hand_pt + (_RACKET_LENGTH - 2 * hoop_a) * e
    parts.append(_Part("line", np.stack([hand_pt, throat]), 0.03, kit.racket))
    # The string face looks forward (towards the net through the stroke): its normal is the
    # trunk's forward direction made perpendicular to the racket.
    normal = f_t - (f_t @ e) * e
    if np.linalg.norm(normal) < 0.2:
        normal = z - (z @ e) * e
    side_axis = _unit(np.cross(e, _unit(normal)))
    phi = np.linspace(0, 2 * math.pi, 16, endpoint=False)
    ring = (
        b["racket_head"]
        + np.outer(np.cos(phi), hoop_a * e)
        + np.outer(np.sin(phi), hoop_b * side_axis)
    )
    parts.append(_Part("poly", ring, 0.0, (225, 225, 225), alpha=0.35))
    parts.append(_Part("loop", ring, 0.02, kit.racket))

    # Other arm: on the push rim at rest, out for balance through the swing.
    s_other = shoulder - hand * 0.19 * r_t
    other_hub = b["right_hub"] if hand < 0 else b["left_hub"]
    rest_hand = other_hub + 0.26 * (0.5 * f + 0.85 * z) - hand * 0.05 * r
    balance_hand = s_other + 0.5 * (0.7 * f_t - 0.45 * hand * r_t - 0.3 * z)
    w = math.sin(math.pi * swing) ** 2
    o_hand = (1 - w) * rest_hand + w * balance_hand
    o_elbow = 0.5 * (s_other + o_hand) + 0.08 * (-hand * r_t) - 0.05 * z
    parts.append(_Part("line", np.stack([s_other, o_elbow]), 0.09, kit.skin, opaque=True))
    parts.append(_Part("line", np.stack([o_elbow, o_hand]), 0.07, kit.skin, opaque=True))
    return parts


def _standing_person(
    foot: FloatArray, facing: float, shirt: Colour, trousers: Colour, skin: Colour, crouch: bool
) -> list[_Part]:
    """A standing (or crouching) official or ball kid, for the static background."""
    f = np.array([math.cos(facing), math.sin(facing), 0.0])
    r = np.array([math.sin(facing), -math.cos(facing), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    hip_h, torso = (0.45, 0.45) if crouch else (0.9, 0.55)
    hip = foot + hip_h * z
    shoulder = hip + torso * z + (0.15 * f if crouch else 0.0)
    parts = []
    for side in (-1.0, 1.0):
        knee = foot + side * 0.1 * r + (0.35 * f + 0.4 * z if crouch else 0.48 * z)
        parts.append(_Part("line", np.stack([hip + side * 0.1 * r, knee]), 0.14, trousers))
        parts.append(_Part("line", np.stack([knee, foot + side * 0.1 * r]), 0.12, trousers))
        arm_end = shoulder + side * 0.22 * r + (0.35 * f - 0.1 * z if crouch else -0.55 * z)
        parts.append(_Part("line", np.stack([shoulder + side * 0.2 * r, arm_end]), 0.08, shirt))
    corners = [
        c + sr * 0.18 * r + sf * 0.1 * f
        for c in (hip, shoulder)
        for sr in (-1, 1)
        for sf in (-1, 1)
    ]
    parts.append(_Part("hull", np.stack(corners), 0.0, shirt))
    parts.append(_Part("sphere", (shoulder + 0.2 * z)[None], 0.11, skin))
    return parts


def _umpire_chair(x: float, colour: Colour, shirt: Colour, skin: Colour) -> list[_Part]:
    """A high umpire's chair beside the net post at lateral position ``x``, umpire seated."""
    z = np.array([0.0, 0.0, 1.0])
    base = np.array([x, 0.0, 0.0])
    seat_h = 1.8
    parts = []
    for dx in (-0.35, 0.35):
        for dy in (-0.35, 0.35):
            foot = base + [dx, dy, 0.0]
            parts.append(
                _Part("line", np.stack([foot, base + [dx * 0.7, dy * 0.7, seat_h]]), 0.05, colour)
            )
    platform = np.stack(
        [base + [sx * 0.32, sy * 0.32, seat_h] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    parts.append(_Part("poly", platform, 0.0, colour))
    parts.append(
        _Part(
            "line", np.stack([base + [0.0, -0.35, 0.2], base + [0.0, -0.35, seat_h]]), 0.08, colour
        )
    )
    hip = base + seat_h * z + [0.0, 0.0, 0.1]
    shoulder = hip + 0.55 * z
    corners = [
        c + [sx * 0.1, sy * 0.19, 0.0] for c in (hip, shoulder) for sx in (-1, 1) for sy in (-1, 1)
    ]
    parts.append(_Part("hull", np.stack(corners), 0.0, shirt))
    parts.append(_Part("sphere", (shoulder + 0.22 * z)[None], 0.11, skin))
    return parts


# --- drawing -----------------------------------------------------------------------------------


def _draw_parts(
    img: NDArray[np.uint8],
    camera: Camera | _Projection,
    parts: Sequence[_Part],
    mask: NDArray[np.uint8] | None = None,
    offset: tuple[int, int] = (0, 0),
) -> None:
    """Draw ``parts`` far to near into ``img`` (or, with ``mask``, their opaque silhouette).

    ``offset`` (x0, y0) is subtracted from pixel positions, for drawing into a region of
    interest. All points are projected in one call.
    """
    if not parts:
        return
    pts = np.concatenate([p.points for p in parts])
    uv = camera.project(pts, behind="nan")
    depth = camera.depth(pts)
    uv = uv - np.asarray(offset, dtype=np.float64)
    scale = camera.K[0, 0] / np.maximum(depth, 1e-6)
    counts = np.array([len(p.points) for p in parts])
    bounds = np.concatenate([[0], np.cumsum(counts)])
    mean_depth = np.add.reduceat(depth, bounds[:-1]) / counts
    for i in np.argsort(-mean_depth, kind="stable"):
        part = parts[i]
        a, b = bounds[i], bounds[i + 1]
        p_uv = uv[a:b]
        if not np.isfinite(p_uv).all() or (depth[a:b] <= 0.05).any():
            continue
        if mask is not None:
            if part.opaque:
                _draw_primitive(mask, part, p_uv, scale[a:b], 255)
            continue
        if part.alpha >= 1.0:
            _draw_primitive(img, part, p_uv, scale[a:b], part.colour)
        else:
            box = _bbox(p_uv, 2.0, img.shape[1], img.shape[0])
            if box is None:
                continue
            x0, y0, x1, y1 = box
            roi = img[y0:y1, x0:x1]
            layer = roi.copy()
            _draw_primitive(layer, part, p_uv - [x0, y0], scale[a:b], part.colour)
            cv2.addWeighted(layer, part.alpha, roi, 1.0 - part.alpha, 0.0, dst=roi)


def _draw_primitive(
    img: NDArray[np.uint8], part: _Part, uv: FloatArray, scale: FloatArray, colour
) -> None:
    colour = colour if isinstance(colour, int) else tuple(int(c) for c in colour)
    if part.kind == "sphere":
        radius = part.width * float(scale[0])
        cv2.circle(
            img,
            tuple(_fixed(uv[0])),
            max(int(round(radius * _ONE)), _ONE // 2),
            colour,
            -1,
            cv2.LINE_AA,
            _SHIFT,
        )
        return
    pts = _fixed(uv)
    if part.kind == "hull":
        cv2.fillConvexPoly(img, cv2.convexHull(pts), colour, cv2.LINE_AA, _SHIFT)
    elif part.kind == "poly":
        cv2.fillPoly(img, [pts], colour, cv2.LINE_AA, _SHIFT)
    else:
        thickness = max(1, int(round(part.width * float(scale.mean()))))
        cv2.polylines(img, [pts], part.kind == "loop", colour, thickness, cv2.LINE_AA, _SHIFT)


def _blend_polygon(
    img: NDArray[np.uint8], uv_list: Sequence[FloatArray], colour: Colour, alpha: float
) -> None:
    """Alpha-blend filled polygons (each (N, 2) pixels) of one colour into ``img``."""
    if alpha <= 0 or not uv_list:
        return
    box = _bbox(np.concatenate(uv_list), 2.0, img.shape[1], img.shape[0])
    if box is None:
        return
    x0, y0, x1, y1 = box
    roi = img[y0:y1, x0:x1]
    layer = roi.copy()
    cv2.fillPoly(
        layer,
        [_fixed(uv - [x0, y0]) for uv in uv_list],
        tuple(int(c) for c in colour),
        cv2.LINE_AA,
        _SHIFT,
    )
    cv2.addWeighted(layer, alpha, roi, 1.0 - alpha, 0.0, dst=roi)


def _draw_streak(
    img: NDArray[np.uint8],
    path: FloatArray,
    radius: float,
    colour: Colour,
    alpha: float,
    gain: float = 1.0,
) -> None:
    """A ball of ``radius`` px swept along ``path`` (N, 2) px, its light spread over the streak.

    Each pixel's coverage is its overlap with the capsule (distance to the polyline within the
    radius, anti-aliased over one pixel); the opacity is ``alpha * min(1, gain * 2r / (2r +
    length))``: the ball's light spread over the streak, clipped where an object ``gain`` times
    brighter than the frame's white saturates the sensor.
    """
    path = path[np.isfinite(path).all(axis=1)]
    if len(path) == 0 or radius <= 0:
        return
    box = _bbox(path, radius + 2.0, img.shape[1], img.shape[0])
    if box is None:
        return
    x0, y0, x1, y1 = box
    xs, ys = np.meshgrid(np.arange(x0, x1, dtype=np.float64), np.arange(y0, y1, dtype=np.float64))
    q = np.column_stack([xs.ravel(), ys.ravel()])
    if len(path) == 1:
        dist = np.linalg.norm(q - path[0], axis=1)
        length = 0.0
    else:
        a, b = path[:-1], path[1:]
        ab = b - a
        ab2 = np.maximum((ab**2).sum(axis=1), 1e-12)
        s = np.clip(((q[:, None, :] - a[None]) * ab[None]).sum(axis=2) / ab2[None], 0.0, 1.0)
        closest = a[None] + s[..., None] * ab[None]
        dist = np.linalg.norm(q[:, None, :] - closest, axis=2).min(axis=1)
        length = float(np.linalg.norm(ab, axis=1).sum())
    # Coverage of a pixel by a disc: linear ramp over one pixel at the rim; a sub-pixel ball
    # covers at most its area.
    cover = np.clip(radius + 0.5 - dist, 0.0, 1.0) * min(1.0, math.pi * radius**2)
    weight = alpha * cover * min(1.0, gain * 2 * radius / (2 * radius + length))
    weight = np.minimum(weight, 1.0).reshape(y1 - y0, x1 - x0, 1)
    roi = img[y0:y1, x0:x1].astype(np.float32)
    roi += (np.asarray(colour, np.float32) - roi) * weight.astype(np.float32)
    img[y0:y1, x0:x1] = np.clip(roi + 0.5, 0, 255).astype(np.uint8)


def _put_text_fit(
    img: NDArray[np.uint8],
    text: str,
    box: tuple[int, int, int, int],
    colour: Colour,
    font: int = cv2.FONT_HERSHEY_DUPLEX,
    fill: float = 0.6,
) -> None:
    """Draw ``text`` centred in ``box`` (x0, y0, x1, y1) at the largest size that fits."""
    x0, y0, x1, y1 = box
    w, h = x1 - x0, y1 - y0
    if w <= 2 or h <= 2 or not text:
        return
    (tw, th), _ = cv2.getTextSize(text, font, 1.0, 2)
    scale = min(fill * h / th, 0.9 * w / tw)
    thickness = max(1, int(round(scale * 2)))
    (tw, th), _ = cv2.getTextSize(text, font, scale, thickness)
    org = (x0 + (w - tw) // 2, y0 + (h + th) // 2)
    cv2.putText(img, text, org, font, scale, tuple(int(c) for c in colour), thickness, cv2.LINE_AA)


# --- textures of the static arena -------------------------------------------------------------


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], cell: float) -> FloatArray:
    """Zero-mean unit-ish noise of feature size ``cell`` texels, shape (h, w) float32."""
    h, w = shape
    gh, gw = max(2, int(h / cell) + 2), max(2, int(w / cell) + 2)
    coarse = rng.standard_normal((gh, gw)).astype(np.float32)
    return cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)


@dataclass(frozen=True)
class _Plane:
    """A textured planar patch: ``texture`` pixel (row i, col j) has its centre at
    ``origin + (j + 0.5) / ppm * u + (i + 0.5) / ppm * v``; ``outline`` (N, 3) is the drawn
    region (defaults to the texture's rectangle)."""

    origin: FloatArray
    u: FloatArray
    v: FloatArray
    ppm: float
    texture: NDArray[np.uint8]
    outline: FloatArray | None = None

    def corners(self) -> FloatArray:
        h, w = self.texture.shape[:2]
        lu, lv = w / self.ppm, h / self.ppm
        o, u, v = self.origin, self.u, self.v
        return np.stack([o, o + lu * u, o + lu * u + lv * v, o + lv * v])


def _warp_plane(img: NDArray[np.uint8], plane: _Plane, camera: Camera) -> None:
    """Draw ``plane`` into the pinhole image ``img`` of ``camera`` (k1 ignored)."""
    outline = plane.outline if plane.outline is not None else plane.corners()
    clipped = _clip_near(outline, camera.R, camera.t, 0.05)
    if len(clipped) < 3:
        return
    q = (clipped @ camera.R.T + camera.t) @ camera.K.T
    uv = q[:, :2] / q[:, 2:]
    height, width = img.shape[:2]
    box = _bbox(uv, 1.0, width, height)
    if box is None:
        return
    x0, y0, x1, y1 = box
    step = 1.0 / plane.ppm
    origin = plane.origin + 0.5 * step * (plane.u + plane.v)
    M = np.column_stack(
        [camera.R @ (plane.u * step), camera.R @ (plane.v * step), camera.R @ origin + camera.t]
    )
    H = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]]) @ camera.K @ M
    warped = cv2.warpPerspective(
        plane.texture,
        H,
        (x1 - x0, y1 - y0),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillPoly(mask, [_fixed(uv - [x0, y0])], 255, cv2.LINE_8, _SHIFT)
    cv2.copyTo(warped, mask, img[y0:y1, x0:x1])


def _ground_texture(style: Style, rng: np.random.Generator, ppm: float) -> _Plane:
    """Top-down image of the ground inside the walls: surround, court, wear, marks, venue text.

    Lines are not in it: they are drawn as exact polygons in the reference view.
    """
    xmin, xmax, ymin, ymax = -_WALL_X, _WALL_X, -_WALL_Y, _WALL_Y
    w, h = int(math.ceil((xmax - xmin) * ppm)), int(math.ceil((ymax - ymin) * ppm))
    tex = np.empty((h, w, 3), np.float32)
    tex[:] = style.surround

    def col(x: float) -> int:
        return int(round((x - xmin) * ppm))

    def row(y: float) -> int:
        return int(round((ymax - y) * ppm))

    tex[
        row(HALF_LENGTH + 0.05) : row(-HALF_LENGTH - 0.05),
        col(-DOUBLES_HALF_WIDTH - 0.05) : col(DOUBLES_HALF_WIDTH + 0.05),
    ] = style.court
    k = style.texture_strength
    shade = k * (
        0.6 * _smooth_noise(rng, (h, w), 3.0 * ppm) + 0.4 * _smooth_noise(rng, (h, w), 0.5 * ppm)
    )
    shade += 0.25 * k * rng.standard_normal((h, w)).astype(np.float32)
    # Wear where the players stand most, behind the baseline centres.
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    gx, gy = xs / ppm + xmin, ymax - ys / ppm
    for yc in (-HALF_LENGTH - 1.0, HALF_LENGTH + 1.0):
        blob = np.exp(-0.5 * ((gx / 2.5) ** 2 + ((gy - yc) / 1.3) ** 2))
        shade += (1.5 if style.surface == "hard" else -1.2) * k * blob
    if style.surface == "clay":
        # Sliding marks and footprints: short dark and light strokes, densest near the baselines.
        marks = np.zeros((h, w), np.float32)
        for _ in range(int(0.5 * (xmax - xmin) * (ymax - ymin))):
            yc = rng.choice([-1, 1]) * abs(rng.normal(HALF_LENGTH - 2.0, 4.0))
            xc = rng.normal(0.0, 3.5)
            ang = rng.uniform(0, math.pi)
            length = rng.uniform(0.2, 1.6)
            dx, dy = 0.5 * length * math.cos(ang), 0.5 * length * math.sin(ang)
            p0 = (int((xc - dx - xmin) * ppm), int((ymax - yc + dy) * ppm))
            p1 = (int((xc + dx - xmin) * ppm), int((ymax - yc - dy) * ppm))
            cv2.line(
                marks,
                p0,
                p1,
                float(rng.choice([-1.5, 1.0]) * k),
                max(1, int(rng.uniform(0.04, 0.2) * ppm)),
            )
        shade += cv2.GaussianBlur(marks, (0, 0), max(0.5, 0.03 * ppm))
    tex += shade[..., None] * np.array([1.0, 0.97, 0.94], np.float32)
    # The floodlights aim at the court: the run-off darkens a little towards the walls.
    tex *= (1.0 - 0.08 * (0.5 * (gx / xmax) ** 2 + 0.5 * (gy / ymax) ** 2))[..., None]
    img = np.clip(tex, 0, 255).astype(np.uint8)
    # Venue name painted on the run-off behind each baseline and beside the court.
    text = style.venue_text
    for xc, yc, tw in (
        (0.0, -HALF_LENGTH - 3.6, 5.0),
        (0.0, HALF_LENGTH + 3.2, 4.0),
        (-7.3, -3.0, 2.4),
        (7.3, -3.0, 2.4),
    ):
        box = (col(xc - tw / 2), row(yc + 0.45), col(xc + tw / 2), row(yc - 0.45))
        layer = img.copy()
        _put_text_fit(layer, text, box, style.line, fill=0.8)
        cv2.addWeighted(layer, 0.85, img, 0.15, 0.0, dst=img)
    return _Plane(
        origin=np.array([xmin, ymax, 0.0]),
        u=np.array([1.0, 0.0, 0.0]),
        v=np.array([0.0, -1.0, 0.0]),
        ppm=ppm,
        texture=img,
    )


def _board_texture(
    style: Style, rng: np.random.Generator, length: float, ppm: float
) -> NDArray[np.uint8]:
    """Sponsor boards along a wall ``length`` m long and ``_WALL_HEIGHT`` high."""
    w, h = int(math.ceil(length * ppm)), max(4, int(math.ceil(_WALL_HEIGHT * ppm)))
    tex = np.empty((h, w, 3), np.uint8)
    tex[:] = style.wall
    pos = rng.uniform(0.0, 1.0)
    while pos < length:
        size = rng.uniform(2.5, 5.0)
        x0, x1 = int(pos * ppm), int(min(pos + size, length) * ppm)
        colour = style.board_colours[rng.integers(len(style.board_colours))]
        tex[int(0.08 * h) : int(0.92 * h), x0:x1] = colour
        word = style.sponsor_words[rng.integers(len(style.sponsor_words))]
        text_colour = style.board_text if sum(colour) < 450 else (30, 30, 30)
        _put_text_fit(
            tex,
            word,
            (x0 + int(0.1 * ppm), int(0.1 * h), x1 - int(0.1 * ppm), int(0.9 * h)),
            text_colour,
            fill=0.55,
        )
        pos += size + rng.uniform(0.3, 2.0)
    return tex


def _crowd_texture(
    style: Style, rng: np.random.Generator, length: float, ppm: float
) -> NDArray[np.uint8]:
    """Rows of seats with spectators, ``length`` m wide and ``_STAND_DEPTH`` m up the slope."""
    w, h = int(math.ceil(length * ppm)), int(math.ceil(_STAND_DEPTH * ppm))
    tex = np.empty((h, w, 3), np.uint8)
    tex[:] = style.stand
    row_depth, seat = 0.9, 0.55
    n_rows = int(_STAND_DEPTH / row_depth)
    seat_colour = tuple(int(0.8 * c) for c in style.stand)
    palette = style.crowd_palette
    skins = style.skin_palette
    for i in range(n_rows):
        y_row = int((i + 1) * row_depth * ppm)  # bottom of the row (rows run top to bottom)
        cv2.line(
            tex,
            (0, y_row),
            (w, y_row),
            tuple(int(0.6 * c) for c in style.stand),
            max(1, int(0.06 * ppm)),
        )
        n_seats = int(length / seat)
        occupied = rng.random(n_seats) < 0.9
        jitter = rng.normal(0.0, 0.05, n_seats)
        kit = rng.integers(len(palette), size=n_seats)
        skin = rng.integers(len(skins), size=n_seats)
        for j in np.flatnonzero(occupied):
            cx = int(((j + 0.5) * seat + jitter[j]) * ppm)
            body = (max(1, int(0.25 * ppm)), max(1, int(0.4 * ppm)))
            cv2.ellipse(tex, (cx, y_row), body, 0, 180, 360, palette[kit[j]], -1)
            cv2.circle(
                tex, (cx, y_row - int(0.5 * ppm)), max(1, int(0.11 * ppm)), skins[skin[j]], -1
            )
        for j in np.flatnonzero(~occupied):
            cx = int(((j + 0.5) * seat) * ppm)
            cv2.rectangle(
                tex,
                (cx - int(0.2 * ppm), y_row - int(0.45 * ppm)),
                (cx + int(0.2 * ppm), y_row),
                seat_colour,
                -1,
            )
    # The stands are lit less than the court, and less the higher the row.
    fade = np.linspace(0.55, 0.85, h, dtype=np.float32)[:, None, None]
    return (tex * fade).astype(np.uint8)


@dataclass(frozen=True)
class _Side:
    """One side of the arena: its wall and stand planes and which way the wall faces."""

    wall: _Plane
    stand: _Plane
    inward: FloatArray  # unit normal of the wall face, pointing into the court
    wall_offset: float  # the wall plane is dot(inward, X) + wall_offset = 0


def _arena_sides(
    style: Style, rng: np.random.Generator, ppm_wall: float, ppm_crowd: float
) -> list[_Side]:
    sides = []
    cos_s, sin_s = math.cos(_STAND_SLOPE), math.sin(_STAND_SLOPE)
    run = _STAND_GAP + _STAND_DEPTH * cos_s  # horizontal reach of a stand behind its wall
    for inward, half_len, dist in (
        (np.array([0.0, -1.0, 0.0]), _WALL_X, _WALL_Y),  # far
        (np.array([0.0, 1.0, 0.0]), _WALL_X, _WALL_Y),  # near
        (np.array([1.0, 0.0, 0.0]), _WALL_Y, _WALL_X),  # left
        (np.array([-1.0, 0.0, 0.0]), _WALL_Y, _WALL_X),  # right
    ):
        out = -inward
        # Facing the wall from the court, u runs left to right so that text reads normally.
        u = np.cross(out, [0.0, 0.0, 1.0])
        z = np.array([0.0, 0.0, 1.0])
        wall_origin = out * dist - u * half_len + _WALL_HEIGHT * z
        wall = _Plane(
            wall_origin, u, -z, ppm_wall, _board_texture(style, rng, 2 * half_len, ppm_wall)
        )
        # The stand rises outwards; its texture runs from the top row down to the first row and
        # is wide enough for the corners, where neighbouring stands meet on the diagonals.
        slope = out * cos_s + z * sin_s
        bottom_c = out * (dist + _STAND_GAP) + (_WALL_HEIGHT + _STAND_RISE) * z
        top_c = bottom_c + _STAND_DEPTH * slope
        top_half = half_len + run
        stand_origin = top_c - u * top_half
        outline = np.stack(
            [
                top_c - u * top_half,
                top_c + u * top_half,
                bottom_c + u * (half_len + _STAND_GAP),
                bottom_c - u * (half_len + _STAND_GAP),
            ]
        )
        stand = _Plane(
            stand_origin,
            u,
            -slope,
            ppm_crowd,
            _crowd_texture(style, rng, 2 * top_half, ppm_crowd),
            outline,
        )
        sides.append(_Side(wall, stand, inward, dist))
    return sides


def _net_outline(n: int = 17) -> tuple[FloatArray, FloatArray]:
    """Top of the band (n, 3) from post to post and the net's ground line (n, 3)."""
    xs = np.linspace(-NET_POST_X, NET_POST_X, n)
    top = np.column_stack([xs, np.zeros(n), net_top_z(xs)])
    bottom = np.column_stack([xs, np.zeros(n), np.zeros(n)])
    return top, bottom


# --- scoreboard ------------------------------------------------------------------------------


def _split_score(score_text: str) -> list[tuple[str, str]]:
    """'6-4 2-1 30-15' -> [('6', '4'), ('2', '1'), ('30', '15')]; a token without '-' goes
    to both rows."""
    cells = []
    for token in score_text.split():
        if "-" in token:
            a, _, b = token.partition("-")
            cells.append((a, b))
        else:
            cells.append((token, token))
    return cells


class _Overlay:
    """Scoreboard box (two names, set scores, current set highlighted, points) and a
    broadcaster logo; sizes are fractions of the frame height. Cached per content."""

    def __init__(self, style: Style, width: int, height: int) -> None:
        self.style, self.width, self.height = style, width, height
        self.row_h = max(12, int(round(0.042 * height)))
        self._cache: dict[tuple, tuple[NDArray[np.uint8], NDArray[np.float32], int, int]] = {}
        self._logo = self._make_logo()

    def box(
        self, names: tuple[str, str], score_text: str, server: int
    ) -> tuple[int, int, int, int]:
        patch, _, x0, y0 = self._board(names, score_text, server)
        return x0, y0, x0 + patch.shape[1], y0 + patch.shape[0]

    def _board(self, names: tuple[str, str], score_text: str, server: int):
        key = (names, score_text, server)
        if key in self._cache:
            return self._cache[key]
        st, rh = self.style, self.row_h
        font, scale = cv2.FONT_HERSHEY_DUPLEX, 1.0
        (_, th), _ = cv2.getTextSize("Hg", font, 1.0, 1)
        scale = 0.5 * rh / th
        thick = max(1, int(round(scale * 1.6)))
        pad = int(0.3 * rh)
        name_w = max(cv2.getTextSize(n or " ", font, scale, thick)[0][0] for n in names)
        cells = _split_score(score_text)
        cell_ws = [
            max(cv2.getTextSize(c or "0", font, scale, thick)[0][0] for c in cell) + pad
            for cell in cells
        ]
        marker_w = int(0.5 * rh)
        w = marker_w + name_w + 2 * pad + sum(cell_ws) + pad
        h = 2 * rh
        patch = np.empty((h, w, 3), np.uint8)
        patch[:] = st.scoreboard_background
        alpha = np.full((h, w), st.scoreboard_alpha, np.float32)
        for i, name in enumerate(names):
            base = (i + 1) * rh - int(0.28 * rh)
            cv2.putText(
                patch,
                name,
                (marker_w + pad, base),
                font,
                scale,
                st.scoreboard_text,
                thick,
                cv2.LINE_AA,
            )
            if server == i:
                c = (marker_w // 2 + 1, i * rh + rh // 2)
                tri = np.array(
                    [
                        [c[0] - rh // 8, c[1] - rh // 6],
                        [c[0] + rh // 8, c[1]],
                        [c[0] - rh // 8, c[1] + rh // 6],
                    ]
                )
                cv2.fillConvexPoly(patch, tri, st.scoreboard_accent, cv2.LINE_AA)
        x = marker_w + name_w + 2 * pad
        for k, (cell, cw) in enumerate(zip(cells, cell_ws, strict=True)):
            # The current set (the one before the points) gets the accent box, like ATP boards.
            current = len(cells) >= 2 and k == len(cells) - 2
            if current:
                patch[int(0.08 * rh) : h - int(0.08 * rh), x : x + cw - pad // 3] = (
                    st.scoreboard_accent
                )
            colour = st.scoreboard_accent_text if current else st.scoreboard_text
            for i, value in enumerate(cell):
                (tw, _), _ = cv2.getTextSize(value, font, scale, thick)
                base = (i + 1) * rh - int(0.28 * rh)
                cv2.putText(
                    patch,
                    value,
                    (x + (cw - pad // 3 - tw) // 2, base),
                    font,
                    scale,
                    colour,
                    thick,
                    cv2.LINE_AA,
                )
            x += cw
        alpha[patch.astype(np.int16).sum(axis=2) != sum(st.scoreboard_background)] = 1.0
        if st.scoreboard_corner == "top_left":
            x0, y0 = int(0.05 * self.width), int(0.06 * self.height)
        else:
            x0, y0 = int(0.1 * self.width), int(0.92 * self.height) - h
        w = min(w, self.width - x0)
        entry = (patch[:, :w], alpha[:, :w, None], x0, y0)
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[key] = entry
        return entry

    def _make_logo(self):
        text = "CN TENNIS TV"
        font = cv2.FONT_HERSHEY_DUPLEX | cv2.FONT_ITALIC
        h = max(8, int(0.03 * self.height))
        (tw, th), _ = cv2.getTextSize(text, font, 1.0, 2)
        scale = h / th
        thick = max(1, int(round(scale * 1.5)))
        (tw, th), base = cv2.getTextSize(text, font, scale, thick)
        patch = np.zeros((th + base + 4, tw + 4, 3), np.uint8)
        cv2.putText(patch, text, (2, th + 2), font, scale, (255, 255, 255), thick, cv2.LINE_AA)
        alpha = (patch.max(axis=2, keepdims=True).astype(np.float32) / 255.0) * 0.9
        if self.style.scoreboard_corner == "top_left":
            x0 = self.width - int(0.04 * self.width) - patch.shape[1]
        else:
            x0 = int(0.035 * self.width)
        return patch, alpha, x0, int(0.045 * self.height)

    def draw(
        self, img: NDArray[np.uint8], names: tuple[str, str], score_text: str, server: int
    ) -> None:
        for patch, alpha, x0, y0 in (self._logo, self._board(names, score_text, server)):
            h, w = patch.shape[:2]
            roi = img[y0 : y0 + h, x0 : x0 + w].astype(np.float32)
            roi += (patch.astype(np.float32) - roi) * alpha
            img[y0 : y0 + h, x0 : x0 + w] = (roi + 0.5).astype(np.uint8)


# --- the renderer ----------------------------------------------------------------------------


@dataclass
class _Reference:
    """A wide supersampled-then-reduced pinhole view of the static arena from one centre."""

    camera: Camera
    image: NDArray[np.uint8]


class MatchplayRenderer:
    """Renders the broadcast main camera's view of play for one venue ``style``.

    ``width`` x ``height`` from 640x360 to 1920x1080; ``seed`` fixes the venue's textures,
    crowd, kits and the per-frame noise (a frame depends only on seed, camera and state).
    ``fps`` sets the default exposure (one frame period); ``names`` the scoreboard names
    (default: two drawn from the seed).
    """

    def __init__(
        self,
        style: Style | str,
        width: int,
        height: int,
        seed: int,
        *,
        fps: float = 25.0,
        names: tuple[str, str] | None = None,
    ) -> None:
        self.style = get_style(style) if isinstance(style, str) else style
        if not isinstance(self.style, Style):
            raise ValueError(f"style must be a Style or a style name, got {style!r}")
        for name, value, lo, hi in (
            ("width", width, MIN_SIZE[0], MAX_SIZE[0]),
            ("height", height, MIN_SIZE[1], MAX_SIZE[1]),
        ):
            if (
                isinstance(value, bool)
                or not isinstance(value, int | np.integer)
                or not lo <= value <= hi
            ):
                raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be positive, got {fps}")
        self.width, self.height, self.seed, self.fps = (
            int(width),
            int(height),
            int(seed),
            float(fps),
        )
        rng = np.random.default_rng(self.seed)
        if names is None:
            picks = rng.choice(len(_NAMES), size=2, replace=False)
            names = (_NAMES[picks[0]], _NAMES[picks[1]])
        elif len(names) != 2 or not all(isinstance(n, str) for n in names):
            raise ValueError(f"names must be two strings, got {names!r}")
        self.names = tuple(names)
        st = self.style
        shirts = rng.choice(len(st.kit_palette), size=2, replace=False)
        self.kits = tuple(
            _Kit(
                shirt=st.kit_palette[shirts[i]],
                shorts=(40, 40, 45) if sum(st.kit_palette[shirts[i]]) > 300 else (235, 235, 235),
                skin=st.skin_palette[rng.integers(len(st.skin_palette))],
                hair=(25, 30, 40),
                shoe=(240, 240, 240),
                frame=st.chair_frame,
                tyre=st.tyre,
                racket=((30, 30, 30), (40, 40, 180), (160, 90, 20))[rng.integers(3)],
            )
            for i in range(2)
        )
        self._light = np.asarray(st.light_direction, np.float64)
        self._light_phase = rng.uniform(0, 2 * math.pi, size=2)
        self._texture_rng_seed = int(rng.integers(2**31))
        self._umpire_x = float(rng.choice([-1.0, 1.0])) * (NET_POST_X + 1.2)
        # Sensor noise: mostly luminance, a little chroma; split into the positive and negative
        # parts so a frame adds it with two saturating uint8 operations.
        self._pad = 64
        noise = None
        if st.noise_sigma > 0:
            shape = (self.height + self._pad, self.width + self._pad)
            luma = rng.standard_normal(shape + (1,), dtype=np.float32)
            chroma = rng.standard_normal(shape + (3,), dtype=np.float32)
            n = st.noise_sigma * (0.9 * luma + 0.45 * chroma)
            noise = (np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8))
        self._noise = noise
        self._overlay = _Overlay(st, self.width, self.height)
        self._sides: list[_Side] | None = None
        self._ground: _Plane | None = None
        self._static_people: list[_Part] | None = None
        self._references: dict[tuple, _Reference] = {}
        self._coarse_maps: dict[float, NDArray[np.float64]] = {}
        self._last_bg: tuple[Camera, NDArray[np.uint8]] | None = None

    # -- static arena

    def _textures(self) -> None:
        """Build the arena textures once.

        Their resolution suits the default broadcast view at this frame size (and the
        reference's supersampling), whatever camera comes first, so that frames never depend
        on the order they are drawn in.
        """
        if self._ground is not None:
            return
        rng = np.random.default_rng(self._texture_rng_seed)
        view = broadcast_camera(self.width, self.height)
        f = view.K[0, 0] * _REF_SUPERSAMPLE
        c = view.centre
        dist_ground = float(np.hypot(c[1] + HALF_LENGTH, c[2]))
        dist_wall = float(np.hypot(_WALL_Y - c[1], c[2]))
        # The ground texture holds only low-frequency shading and paint (the lines are exact
        # polygons), so about a third of the near court's resolution is plenty.
        self._ground = _ground_texture(
            self.style, rng, float(np.clip(0.35 * f / dist_ground, 20, 60))
        )
        ppm_wall = float(np.clip(f / dist_wall, 25, 150))
        self._sides = _arena_sides(
            self.style, rng, ppm_wall, float(np.clip(0.8 * ppm_wall, 20, 60))
        )
        st = self.style
        skin = st.skin_palette[0]
        kid = st.crowd_palette[2]
        people: list[_Part] = []
        people += _umpire_chair(self._umpire_x, (60, 60, 60), (230, 230, 230), skin)
        for sx in (-1.0, 1.0):
            people += _standing_person(
                np.array([sx * (NET_POST_X + 0.8), 0.6, 0.0]),
                math.pi if sx > 0 else 0.0,
                kid,
                (40, 40, 40),
                skin,
                crouch=True,
            )
            people += _standing_person(
                np.array([sx * 6.5, _WALL_Y - 0.6, 0.0]),
                -math.pi / 2,
                kid,
                (40, 40, 40),
                skin,
                crouch=False,
            )
            people += _standing_person(
                np.array([sx * 3.2, _WALL_Y - 0.5, 0.0]),
                -math.pi / 2,
                (50, 50, 50),
                (60, 60, 60),
                skin,
                crouch=False,
            )
        self._static_people = people

    def _draw_static(self, camera: Camera) -> NDArray[np.uint8]:
        """The static arena in the pinhole image of ``camera`` (k1 = 0), uint8 BGR."""
        self._textures()
        assert (
            self._sides is not None and self._ground is not None and self._static_people is not None
        )
        img = np.empty((camera.height, camera.width, 3), np.uint8)
        img[:] = self.style.arena_background
        centre = camera.centre
        inside = [float(side.inward @ centre + side.wall_offset) > 0 for side in self._sides]

        def stand_visible(side: _Side) -> bool:
            # The seen face of a stand points up and into the court; a camera under it (in a
            # camera pit cut into the stand) does not see it.
            p = side.stand
            normal = np.cross(p.u, p.v)
            normal = normal if normal[2] > 0 else -normal
            return float(normal @ (centre - p.origin)) > 0

        for side, ins in zip(self._sides, inside, strict=True):
            if ins:
                if stand_visible(side):
                    _warp_plane(img, side.stand, camera)
                _warp_plane(img, side.wall, camera)
        _warp_plane(img, self._ground, camera)
        self._draw_lines(img, camera)
        self._draw_net_shadow(img, camera)
        _draw_parts(img, camera, self._static_people)
        for side, ins in zip(self._sides, inside, strict=True):
            if not ins:
                back = _Plane(
                    side.wall.origin,
                    side.wall.u,
                    side.wall.v,
                    side.wall.ppm,
                    np.full_like(side.wall.texture, 40),
                )
                _warp_plane(img, back, camera)
                if stand_visible(side):
                    _warp_plane(img, side.stand, camera)
        return img

    def _draw_lines(self, img: NDArray[np.uint8], camera: Camera) -> None:
        """Every painted line as its exact ground rectangle (ITF widths), blended."""
        polys = []
        for name, seg in COURT_LINES.items():
            half = LINE_WIDTHS[name] / 2
            a, b = np.asarray(seg[0], float), np.asarray(seg[1], float)
            d = _unit(np.append(b - a, 0.0))[:2]
            n = np.array([-d[1], d[0]])
            # Extend by half a width so the corners of meeting lines are filled.
            a2, b2 = a - d * half, b + d * half
            quad = np.stack([a2 + n * half, b2 + n * half, b2 - n * half, a2 - n * half])
            X = np.column_stack([quad, np.zeros(4)])
            X = _clip_near(X, camera.R, camera.t, 0.05)
            if len(X) < 3:
                continue
            q = (X @ camera.R.T + camera.t) @ camera.K.T
            polys.append(q[:, :2] / q[:, 2:])
        layer = img.copy()
        colour = tuple(int(c) for c in self.style.line)
        # One call per line: fillPoly with several contours leaves their overlaps (the
        # corners, the centre marks) unfilled.
        for p in polys:
            cv2.fillConvexPoly(layer, _fixed(p), colour, cv2.LINE_AA, _SHIFT)
        a = self.style.line_alpha
        cv2.addWeighted(layer, a, img, 1.0 - a, 0.0, dst=img)

    def _draw_net_shadow(self, img: NDArray[np.uint8], camera: Camera) -> None:
        top, bottom = _net_outline()
        shadow = np.concatenate([bottom, _shadow_on_ground(top, self._light)[::-1]])
        X = _clip_near(shadow, camera.R, camera.t, 0.05)
        if len(X) < 3:
            return
        q = (X @ camera.R.T + camera.t) @ camera.K.T
        # The mesh lets most light through; its shadow is faint.
        _blend_polygon(img, [q[:, :2] / q[:, 2:]], (0, 0, 0), 0.5 * self.style.shadow_strength)

    def _reference_view(self, camera: Camera) -> tuple[tuple, FloatArray, float, float]:
        """The reference view for ``camera``: (cache key, R_ref, focal, aspect).

        Its orientation and focal length are ``camera``'s rounded to a grid (yaw and pitch in
        steps of 0.3 of the field of view, roll in 2 degree steps, focal in eighths of an
        octave), so the view, and therefore every frame's pixels, depend only on that frame's
        camera and never on which frames were drawn before.
        """
        centre = camera.centre
        aspect = float(camera.K[1, 1] / camera.K[0, 0])
        # Rounded up, so the reference is never coarser than the frame (sampling it finer
        # would soften thin lines).
        f_index = math.ceil(8 * math.log2(camera.K[0, 0]) - 1e-9)
        f_ref = 2.0 ** (f_index / 8)
        fwd = camera.R[2]
        base = (tuple(np.round(centre, 6)), f_index, round(aspect, 6))
        if abs(fwd[2]) > 0.995:  # looking straight up or down: no yaw to round
            return (*base, "exact", hash(camera)), camera.R, f_ref, aspect
        # Steps of 0.3 of the field of view leave the frame at most 0.15 of it off the
        # reference's centre; the 0.3 margin on every side holds that plus the lens and the
        # stretch of wide views (every view up to a 55 degree field of view fits).
        yaw_step = 0.6 * math.atan(camera.width / 2 / f_ref)
        pitch_step = 0.6 * math.atan(camera.height / 2 / (f_ref * aspect))
        z = np.array([0.0, 0.0, 1.0])
        right_h = _unit(np.cross(fwd, z))
        down_h = np.cross(fwd, right_h)
        yaw = math.atan2(fwd[0], fwd[1])
        pitch = math.asin(float(np.clip(fwd[2], -1.0, 1.0)))
        roll = math.atan2(float(camera.R[0] @ down_h), float(camera.R[0] @ right_h))
        yi, pi = round(yaw / yaw_step), round(pitch / pitch_step)
        ri = round(roll / math.radians(2.0))
        yaw, pitch, roll = yi * yaw_step, pi * pitch_step, ri * math.radians(2.0)
        fwd_q = np.array(
            [math.cos(pitch) * math.sin(yaw), math.cos(pitch) * math.cos(yaw), math.sin(pitch)]
        )
        right = _unit(np.cross(fwd_q, z))
        down = np.cross(fwd_q, right)
        c, s_ = math.cos(roll), math.sin(roll)
        R_ref = np.stack([c * right + s_ * down, -s_ * right + c * down, fwd_q])
        return (*base, yi, pi, ri), R_ref, f_ref, aspect

    def _reference_for(self, camera: Camera) -> tuple[_Reference, FloatArray]:
        """A reference view covering ``camera``, and the homography frame pinhole -> reference."""
        key, R_ref, f_ref, aspect = self._reference_view(camera)
        ref = self._references.pop(key, None)
        if ref is None:
            ref = self._build_reference(camera.centre, R_ref, f_ref, aspect)
        M = ref.camera.K @ ref.camera.R @ camera.R.T @ np.linalg.inv(camera.K)
        if not self._covers(ref, M, camera):
            # Only views wider than broadcast ones get here: draw this exact view.
            key = (*key[:3], "exact", hash(camera))
            ref = self._references.pop(key, None) or self._build_reference(
                camera.centre, camera.R, camera.K[0, 0], aspect
            )
            M = ref.camera.K @ ref.camera.R @ camera.R.T @ np.linalg.inv(camera.K)
        self._references[key] = ref  # most recently used last
        while len(self._references) > _REF_CACHE:
            self._references.pop(next(iter(self._references)))
        return ref, M

    @staticmethod
    def _covers(ref: _Reference, M: FloatArray, camera: Camera) -> bool:
        """Whether every seen pixel of ``camera`` falls inside ``ref`` (checked on the border)."""
        W, H = camera.width, camera.height
        n = 9
        border = np.concatenate(
            [
                np.column_stack([np.linspace(0, W - 1, n), np.zeros(n)]),
                np.column_stack([np.linspace(0, W - 1, n), np.full(n, H - 1)]),
                np.column_stack([np.zeros(n), np.linspace(0, H - 1, n)]),
                np.column_stack([np.full(n, W - 1), np.linspace(0, H - 1, n)]),
            ]
        )
        pin = undistort(border, camera.k1, W, H)
        q = np.column_stack([pin, np.ones(len(pin))]) @ M.T
        if (q[:, 2] <= 0).any():
            return False
        p = q[:, :2] / q[:, 2:]
        return bool(
            (p >= 0).all()
            and (p[:, 0] <= ref.camera.width - 1).all()
            and (p[:, 1] <= ref.camera.height - 1).all()
        )

    def _build_reference(
        self, centre: FloatArray, R: FloatArray, f: float, aspect: float
    ) -> _Reference:
        """Draw the static arena from ``centre`` with orientation ``R`` and focal ``f``."""
        ss = _REF_SUPERSAMPLE
        w = int(math.ceil(self.width * _REF_MARGIN))
        h = int(math.ceil(self.height * _REF_MARGIN))
        t = -R @ centre
        K_big = np.array(
            [[f * ss, 0, (w * ss - 1) / 2], [0, f * ss * aspect, (h * ss - 1) / 2], [0, 0, 1.0]]
        )
        big = Camera(K=K_big, R=R, t=t, width=w * ss, height=h * ss)
        image = self._draw_static(big)
        sigma = self.style.blur_sigma * self.width * ss
        if sigma > 0.3:
            image = cv2.GaussianBlur(image, (0, 0), sigma)
        # Area reduction by an integer factor: pixel centres map as u_small = (u + 0.5)/ss - 0.5.
        image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
        S = np.array([[1 / ss, 0, 0.5 / ss - 0.5], [0, 1 / ss, 0.5 / ss - 0.5], [0, 0, 1.0]])
        small = Camera(K=S @ K_big, R=R, t=t, width=w, height=h)
        return _Reference(camera=small, image=image)

    def _coarse_pinhole(self, k1: float) -> NDArray[np.float64]:
        """Pinhole positions (Hc, Wc, 2) of a coarse grid of seen pixels, for ``k1``.

        Grid node ``j`` sits at seen coordinate ``(j - 1 + 0.5) * s - 0.5`` (one node of
        margin), exactly where ``cv2.resize`` by ``s`` puts its samples, so resizing a map
        computed on the nodes is bilinear interpolation between them with nothing clamped
        inside the frame. The map is smooth (a homography after a cubic radial term), so
        interpolating over ``s`` = 8 px errs by about 0.003 px.
        """
        if k1 not in self._coarse_maps:
            s = _MAP_STEP
            wc, hc = -(-self.width // s) + 2, -(-self.height // s) + 2
            xs = (np.arange(wc) - 0.5) * s - 0.5
            ys = (np.arange(hc) - 0.5) * s - 0.5
            u, v = np.meshgrid(xs, ys)
            uv = np.stack([u.ravel(), v.ravel()], axis=1)
            pin = undistort(uv, k1, self.width, self.height) if k1 != 0 else uv
            if len(self._coarse_maps) > 8:
                self._coarse_maps.clear()
            self._coarse_maps[k1] = pin.reshape(hc, wc, 2)
        return self._coarse_maps[k1]

    def background(self, camera: Camera) -> NDArray[np.uint8]:
        """The static arena as ``camera`` sees it (distorted), (H, W, 3) uint8; a fresh copy."""
        self._check_camera(camera)
        if self._last_bg is not None and self._last_bg[0] == camera:
            return self._last_bg[1].copy()
        ref, M = self._reference_for(camera)
        pin = self._coarse_pinhole(camera.k1)
        q = pin @ M[:, :2].T + M[:, 2]
        coarse = (q[..., :2] / q[..., 2:]).astype(np.float32)
        s = _MAP_STEP
        hc, wc = coarse.shape[:2]
        fine = cv2.resize(coarse, (wc * s, hc * s), interpolation=cv2.INTER_LINEAR)
        coords = fine[s : s + self.height, s : s + self.width]
        bg = cv2.remap(ref.image, coords, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        self._last_bg = (camera, bg)
        return bg.copy()

    def _check_camera(self, camera: Camera) -> None:
        if not isinstance(camera, Camera):
            raise ValueError(
                f"camera must be a courtnav.geometry.Camera, got {type(camera).__name__}"
            )
        if (camera.width, camera.height) != (self.width, self.height):
            raise ValueError(
                f"camera is {camera.width}x{camera.height} "
                f"but the renderer is {self.width}x{self.height}"
            )

    # -- dynamic layers

    def _ball_path(
        self, state: FrameState, exposure: float, camera: Camera | _Projection
    ) -> tuple[FloatArray, FloatArray]:
        """Ball centres (N, 3) over the exposure (centred on ``state.t``) and their pixels."""
        p, v = state.ball_position, state.ball_velocity
        n = 1
        if exposure > 0 and np.linalg.norm(v) > 0:
            # Enough samples that the projected path is smooth (about one per 3 px of streak).
            ends = p + np.outer([-0.5, 0.5], v * exposure)
            uv_ends = camera.project(ends, behind="nan")
            length = (
                float(np.linalg.norm(uv_ends[1] - uv_ends[0]))
                if np.isfinite(uv_ends).all()
                else 0.0
            )
            n = int(np.clip(length / 3.0, 2, 40)) + 1
        tau = np.linspace(-0.5, 0.5, n)[:, None] * exposure if n > 1 else np.zeros((1, 1))
        X = p + v * tau + 0.5 * np.array([0.0, 0.0, -GRAVITY]) * tau**2
        # A bounce within the exposure: mirror the path at the ground.
        below = X[:, 2] < BALL_RADIUS
        X[below, 2] = 2 * BALL_RADIUS - X[below, 2]
        return X, camera.project(X, behind="nan")

    def _ball_shadow(self, img: NDArray[np.uint8], camera: _Projection, X: FloatArray) -> None:
        height = float(X[len(X) // 2, 2])
        S = _shadow_on_ground(X, self._light)
        uv = camera.project(S, behind="nan")
        mid = S[len(S) // 2]
        r = BALL_RADIUS * (1.0 + 0.15 * height) * float(_px_per_m(camera, mid[None])[0])
        # The shadow fades and softens as the ball rises.
        strength = self.style.shadow_strength * float(np.clip(1.2 - height / 4.0, 0.25, 1.0))
        # Foreshortening squashes the shadow vertically; drawing it as a disc of the same area
        # is close enough at these sizes.
        _draw_streak(img, uv, max(r * 0.8, 0.5), (0, 0, 0), strength)

    def _player_shadow(
        self, img: NDArray[np.uint8], camera: _Projection, parts: list[_Part]
    ) -> None:
        chair = [p for p in parts if not p.opaque or p.kind == "poly"]
        body = [p for p in parts if p.opaque and p.kind != "poly"]
        polys = []
        for group in (chair, body):
            if not group:
                continue
            S = _shadow_on_ground(np.concatenate([p.points for p in group]), self._light)
            uv = camera.project(S, behind="nan")
            uv = uv[np.isfinite(uv).all(axis=1)]
            if len(uv) >= 3:
                polys.append(
                    cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2).astype(np.float64)
                )
        _blend_polygon(img, polys, (0, 0, 0), self.style.shadow_strength)

    def _draw_mesh_strings(self, img: NDArray[np.uint8], camera: _Projection, alpha: float) -> None:
        """The net's strings (``_NET_CELL`` squares) as 1 px lines, alpha-blended."""
        xs = np.arange(-NET_POST_X, NET_POST_X + 1e-9, _NET_CELL)
        top = net_top_z(xs) - 0.06
        verticals = np.stack(
            [
                np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)]),
                np.column_stack([xs, np.zeros_like(xs), top]),
            ],
            axis=1,
        )
        zs = np.arange(_NET_CELL, 0.84, _NET_CELL)
        hx = np.linspace(-NET_POST_X, NET_POST_X, 17)
        horizontals = np.stack(
            [np.column_stack([hx, np.zeros_like(hx), np.full_like(hx, z)]) for z in zs]
        )
        n_v = verticals.shape[0] * 2
        uv = camera.project(
            np.concatenate([verticals.reshape(-1, 3), horizontals.reshape(-1, 3)]), behind="nan"
        )
        if not np.isfinite(uv).all():
            return
        box = _bbox(uv, 2.0, img.shape[1], img.shape[0])
        if box is None:
            return
        x0, y0, x1, y1 = box
        uv = uv - [x0, y0]
        lines = list(_fixed(uv[:n_v]).reshape(-1, 2, 2)) + list(
            _fixed(uv[n_v:]).reshape(len(zs), -1, 2)
        )
        roi = img[y0:y1, x0:x1]
        layer = roi.copy()
        cv2.polylines(
            layer, lines, False, tuple(int(c) for c in self.style.net_mesh), 1, cv2.LINE_AA, _SHIFT
        )
        cv2.addWeighted(layer, alpha, roi, 1.0 - alpha, 0.0, dst=roi)

    def _draw_net(self, img: NDArray[np.uint8], camera: _Projection) -> None:
        st = self.style
        top, bottom = _net_outline()
        band_h = 0.06
        below_band = top - [0.0, 0.0, band_h]
        mesh = camera.project(np.concatenate([below_band, bottom[::-1]]), behind="nan")
        if np.isfinite(mesh).all():
            spacing = _NET_CELL * float(_px_per_m(camera, np.array([[0.0, 0.0, 0.5]]))[0])
            if spacing >= 2.5:
                # Close enough to resolve the mesh: faint tint plus the strings themselves.
                _blend_polygon(img, [mesh], st.net_mesh, 0.3 * st.net_mesh_alpha)
                self._draw_mesh_strings(img, camera, min(1.0, 1.6 * st.net_mesh_alpha))
            else:
                _blend_polygon(img, [mesh], st.net_mesh, st.net_mesh_alpha)
            # The top of the mesh hangs doubled under the band: a darker strip.
            strip = camera.project(
                np.concatenate([below_band, (below_band - [0, 0, 0.12])[::-1]]), behind="nan"
            )
            _blend_polygon(img, [strip], st.net_mesh, 0.5 * st.net_mesh_alpha)
        parts = [
            _Part("poly", np.concatenate([top, below_band[::-1]]), 0.0, st.net_band),
            _Part(
                "poly",
                np.array(
                    [
                        [-0.025, 0, 0],
                        [0.025, 0, 0],
                        [0.025, 0, net_top_z(0.0)],
                        [-0.025, 0, net_top_z(0.0)],
                    ]
                ),
                0.0,
                st.net_band,
            ),
        ]
        for sx in (-1.0, 1.0):
            x = sx * NET_POST_X
            post = np.array(
                [
                    [x - 0.05, 0, 0],
                    [x + 0.05, 0, 0],
                    [x + 0.05, 0, NET_HEIGHT_POST + 0.03],
                    [x - 0.05, 0, NET_HEIGHT_POST + 0.03],
                ]
            )
            parts.append(_Part("poly", post, 0.0, st.net_post))
            # Sponsor panels hang on the mesh beside each post.
            xi = sx * (NET_POST_X - 0.15)
            xo = sx * (NET_POST_X - 1.15)
            panel = np.array([[xo, 0, 0.22], [xi, 0, 0.22], [xi, 0, 0.82], [xo, 0, 0.82]])
            parts.append(_Part("poly", panel, 0.0, st.board_colours[-1]))
        _draw_parts(img, camera, parts)

    def _lighting_gain(self, t: float) -> float:
        """Brightness gain at time ``t``: two slow sinusoids spanning the style's range."""
        lo, hi = self.style.lighting_range
        mid, amp = 0.5 * (lo + hi), 0.5 * (hi - lo)
        period = self.style.lighting_period_s
        ph = self._light_phase
        slow = math.sin(2 * math.pi * t / period + ph[0])
        faster = math.sin(2 * math.pi * t / (0.37 * period) + ph[1])
        return mid + amp * (0.75 * slow + 0.25 * faster)

    def render(
        self, camera: Camera, state: FrameState, exposure: float | None = None
    ) -> RenderOutput:
        """Render ``state`` as ``camera`` sees it; ``exposure`` (s) defaults to ``1 / fps``."""
        self._check_camera(camera)
        if not isinstance(state, FrameState):
            raise ValueError(f"state must be a FrameState, got {type(state).__name__}")
        exposure = 1.0 / self.fps if exposure is None else float(exposure)
        if not (math.isfinite(exposure) and 0.0 <= exposure <= 1.0):
            raise ValueError(f"exposure must be in [0, 1] s, got {exposure}")
        st = self.style
        img = self.background(camera)
        proj = _Projection(camera)  # the same pixels as camera.project, cheaper to call
        W, H = self.width, self.height
        names = state.names if state.names is not None else self.names

        players = [
            _player_parts(
                state.players[i], float(state.swing[i]), float(state.handedness[i]), self.kits[i]
            )
            for i in range(2)
        ]
        foot = np.column_stack([state.players[:, :2], np.zeros(2)])
        player_pixels = camera.project(foot, behind="nan")
        player_depth = camera.depth(foot)

        ball_pixel = np.full(2, np.nan)
        ball_radius = math.nan
        occluder = "outside"
        ball_X = ball_uv = None
        cam_y = float(camera.centre[1])
        if state.has_ball:
            depth = float(camera.depth(state.ball_position))
            if depth > 0.05:
                ball_pixel = camera.project(state.ball_position)
                ball_radius = BALL_RADIUS * camera.K[0, 0] / depth
                ball_X, ball_uv = self._ball_path(state, exposure, proj)
                u, v = ball_pixel
                occluder = "" if (0 <= u <= W - 1 and 0 <= v <= H - 1) else "outside"
                if occluder == "" and self._behind_net(camera.centre, state.ball_position):
                    occluder = "net"

        # Shadows lie on the ground under everything else.
        for parts in players:
            self._player_shadow(img, proj, parts)
        if ball_X is not None:
            self._ball_shadow(img, proj, ball_X)

        # Painter's order: far side of the net first, then the net, then the near side.
        items: list[tuple[bool, float, str, int]] = []
        for i in range(2):
            if np.isfinite(player_depth[i]) and player_depth[i] > 0.05:
                items.append(
                    (self._across_net(cam_y, foot[i, 1]), float(player_depth[i]), "player", i)
                )
        if ball_X is not None:
            items.append(
                (
                    self._across_net(cam_y, state.ball_position[1]),
                    float(camera.depth(state.ball_position)),
                    "ball",
                    0,
                )
            )
        items.append((True, -math.inf, "net", 0))
        items.sort(key=lambda it: (not it[0], -it[1]))
        ball_drawn = False
        for _, _, kind, i in items:
            if kind == "net":
                self._draw_net(img, proj)
            elif kind == "ball":
                assert ball_uv is not None and ball_X is not None
                r = BALL_RADIUS * _px_per_m(proj, ball_X)
                _draw_streak(img, ball_uv, float(np.nanmean(r)), st.ball, 1.0, st.ball_gain)
                ball_drawn = True
            else:
                _draw_parts(img, proj, players[i])
                if ball_drawn and occluder == "" and self._hides(proj, players[i], ball_pixel):
                    occluder = "player"

        gain = self._lighting_gain(state.t)
        if gain != 1.0:
            cv2.convertScaleAbs(img, dst=img, alpha=gain)
        if self._noise is not None:
            rng = _rng_for_frame(self.seed, state.t)
            dy, dx = rng.integers(0, self._pad, size=2)
            pos, neg = self._noise
            cv2.add(img, pos[dy : dy + H, dx : dx + W], dst=img)
            dy, dx = rng.integers(0, self._pad, size=2)
            cv2.subtract(img, neg[dy : dy + H, dx : dx + W], dst=img)
        self._overlay.draw(img, names, state.score_text, state.server)
        if occluder == "":
            x0, y0, x1, y1 = self._overlay.box(names, state.score_text, state.server)
            if x0 <= ball_pixel[0] < x1 and y0 <= ball_pixel[1] < y1:
                occluder = "overlay"
        return RenderOutput(
            image=img,
            ball_pixel=ball_pixel,
            ball_visible=occluder == "",
            player_pixels=player_pixels,
            ball_occluder=occluder if state.has_ball else "outside",
            ball_radius_px=float(ball_radius),
        )

    @staticmethod
    def _across_net(cam_y: float, y: float) -> bool:
        """Whether a point at court ``y`` is on the other side of the net plane from the camera."""
        return cam_y * y < 0

    @staticmethod
    def _behind_net(centre: FloatArray, ball: FloatArray) -> bool:
        """The net rule of the module notes: the camera-to-ball ray crosses the net plane
        between the posts, below the band's top, with the ball beyond it."""
        cy, by = float(centre[1]), float(ball[1])
        if cy * by >= 0:
            return False
        s = cy / (cy - by)
        x, z = (centre + s * (ball - centre))[[0, 2]]
        return bool(abs(x) <= NET_POST_X and 0.0 <= z <= float(net_top_z(min(abs(x), NET_POST_X))))

    def _hides(self, camera: _Projection, parts: list[_Part], ball_pixel: FloatArray) -> bool:
        """Whether the ball's centre pixel lies on the opaque silhouette of ``parts``."""
        pts = camera.project(np.concatenate([p.points for p in parts if p.opaque]), behind="nan")
        box = _bbox(pts, 0.05 * self.height, self.width, self.height)
        if box is None:
            return False
        x0, y0, x1, y1 = box
        u, v = int(round(ball_pixel[0])), int(round(ball_pixel[1]))
        if not (x0 <= u < x1 and y0 <= v < y1):
            return False
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        _draw_parts(mask, camera, parts, mask=mask, offset=(x0, y0))
        return bool(mask[v - y0, u - x0] >= 128)
