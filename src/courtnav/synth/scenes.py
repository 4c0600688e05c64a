"""Broadcast cutaways: the frames between points that the matchplay filter must throw away.

About half of a real broadcast is not the main camera: crowd shots, close-ups of a player
resting in the chair, full-screen statistics graphics, and replays from another angle framed by
a wipe. The first extraction stage (mean shift over resized, blurred, greyscale frames) has to
remove them, so they must differ from matchplay the way real cutaways do -- layout, texture,
colour spread -- and not by some quirk of this renderer (a uniform colour, no noise, a fixed
palette). Every shot therefore samples its layout, colours, framing and motion from
`shot_seed`.

Speed: each shot builds its static layers once (stands, defocused background, player sprite,
graphic panel) and caches them; a frame is then one or three affine warps plus cheap
animation, well over 60 frames/s at 1280x720 on one core.
"""

from __future__ import annotations

import functools
import math
from collections import OrderedDict
from dataclasses import dataclass

import cv2
import numpy as np

from courtnav.synth.styles import Style

KINDS = ("crowd", "closeup", "graphic")
MIN_SIZE = (640, 360)  # (width, height)
MAX_SIZE = (1920, 1080)
REPLAY_WIPE_CUT = 0.5  # wipe progress at which the band hides the whole frame: cut here

_CACHE_SHOTS = 4  # a dissolve needs two shots at once; a little more avoids rebuild churn

# Natural colours, BGR.
_SKIN = np.array(
    [
        (189, 224, 255),
        (148, 205, 255),
        (134, 192, 234),
        (105, 172, 224),
        (125, 194, 241),
        (66, 134, 198),
        (36, 85, 141),
        (30, 56, 92),
    ],
    dtype=np.float64,
)
_HAIR = np.array(
    [(10, 15, 20), (25, 40, 60), (40, 75, 110), (80, 140, 180), (150, 200, 220), (130, 130, 130)],
    dtype=np.float64,
)
_CLOTHES = np.array(
    [
        (245, 245, 245),
        (30, 30, 30),
        (90, 40, 20),
        (128, 128, 128),
        (40, 40, 200),
        (220, 170, 90),
        (40, 210, 240),
        (60, 140, 40),
        (180, 130, 240),
        (150, 190, 210),
        (200, 110, 40),
        (70, 70, 140),
    ],
    dtype=np.float64,
)
_BOARD_BASES = np.array(
    [(40, 110, 20), (120, 50, 10), (20, 20, 20), (235, 235, 235), (30, 30, 170), (90, 30, 60)],
    dtype=np.float64,
)
_SYLLABLES = (
    "ka ro mi ten vel dar lu sen bor an ti gro mar nel zo ber ris ha qui sta pel dov ez "
    "ian mo ric lan fe tor"
).split()
_COUNTRIES = (
    "FRA GBR JPN NED USA ARG BEL AUS GER ESP ITA CHN BRA SWE POL CHI RSA KOR ISR AUT".split()
)
# Statistic -> (low, high) plausible values for one player; "%" marks percentages.
_STATS = {
    "Aces": (0, 15),
    "Double faults": (0, 8),
    "1st serve in %": (45, 80),
    "1st serve pts won %": (50, 85),
    "2nd serve pts won %": (30, 65),
    "Break points won": (0, 6),
    "Winners": (4, 45),
    "Unforced errors": (5, 40),
    "Net points won %": (40, 90),
    "Total points won": (30, 120),
    "Max speed km/h": (150, 205),
    "Avg 1st serve km/h": (130, 185),
}
_FONTS = (cv2.FONT_HERSHEY_SIMPLEX, cv2.FONT_HERSHEY_DUPLEX, cv2.FONT_HERSHEY_TRIPLEX)


# --------------------------------------------------------------------------------------------
# Small helpers


def _bgr(c) -> tuple[int, int, int]:
    b, g, r = (min(max(float(v), 0.0), 255.0) for v in np.asarray(c).reshape(3))
    return (int(b), int(g), int(r))


def _jitter_colour(rng: np.random.Generator, c, spread: float) -> np.ndarray:
    """c scaled in brightness and nudged per channel, so a palette gives many colours."""
    c = np.asarray(c, dtype=np.float64)
    out = c * rng.uniform(1 - spread, 1 + spread) + rng.normal(0, 40 * spread, 3)
    return np.minimum(np.maximum(out, 0.0), 255.0)  # np.clip's overhead adds up per spectator


def _random_hue(rng: np.random.Generator, sat: tuple[float, float], val: tuple[float, float]):
    hsv = np.uint8([[[rng.integers(0, 180), rng.uniform(*sat) * 255, rng.uniform(*val) * 255]]])
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0].astype(np.float64)


def _contrast_text(bg) -> tuple[int, int, int]:
    luma = 0.114 * bg[0] + 0.587 * bg[1] + 0.299 * bg[2]
    return (20, 20, 20) if luma > 150 else (245, 245, 245)


def _word(rng: np.random.Generator, n: tuple[int, int] = (2, 3)) -> str:
    k = int(rng.integers(n[0], n[1] + 1))
    return "".join(str(rng.choice(_SYLLABLES)) for _ in range(k))


def _name(rng: np.random.Generator) -> str:
    return f"{chr(65 + int(rng.integers(0, 26)))}. {_word(rng).capitalize()}"


def _ease(x: float) -> float:
    """Ease-out cubic on [0, 1]: graphics decelerate into place."""
    x = min(max(x, 0.0), 1.0)
    return 1.0 - (1.0 - x) ** 3


def _settle(t: float, span: float) -> float:
    """A slow camera move that starts at unit speed and eases to a stop: span * tanh(t / span)."""
    return span * math.tanh(t / span)


def _affine(scale: tuple[float, float], angle_deg: float, src_c, dst_c) -> np.ndarray:
    """(2, 3) matrix taking a source image to the frame: scale and rotate about src_c -> dst_c."""
    a = math.radians(angle_deg)
    ca, sa = math.cos(a), math.sin(a)
    lin = np.array([[ca, -sa], [sa, ca]]) @ np.diag(scale)
    off = np.asarray(dst_c, dtype=np.float64) - lin @ np.asarray(src_c, dtype=np.float64)
    return np.hstack([lin, off[:, None]]).astype(np.float32)


def _put_text(img, text, org, scale, colour, thickness, font=cv2.FONT_HERSHEY_DUPLEX, align="l"):
    """cv2.putText anchored left/centre/right ("l", "c", "r") at the baseline point `org`."""
    (w, _), _ = cv2.getTextSize(text, font, scale, thickness)
    x = org[0] - (w if align == "r" else w // 2 if align == "c" else 0)
    cv2.putText(img, text, (int(x), int(org[1])), font, scale, colour, thickness, cv2.LINE_AA)
    return w


def _font_scale(font: int, height_px: float, thickness: int = 1) -> float:
    """The putText scale that makes a capital letter about `height_px` tall."""
    (_, h), _ = cv2.getTextSize("H", font, 1.0, thickness)
    return height_px / max(h, 1)


@dataclass(frozen=True)
class _Shake:
    """Band-limited handheld shake: a sum of sines per axis (x px, y px, roll deg)."""

    amp: np.ndarray  # (3,)
    freq: np.ndarray  # (3, K) Hz
    phase: np.ndarray  # (3, K)

    @classmethod
    def sample(cls, rng: np.random.Generator, amp_px: float, roll_deg: float) -> _Shake:
        k = 3
        w = rng.uniform(0.5, 1.0, (3, k))
        w /= w.sum(axis=1, keepdims=True)
        amp = np.array([amp_px, amp_px, roll_deg])[:, None] * w
        return cls(amp=amp, freq=rng.uniform(0.15, 1.6, (3, k)), phase=rng.uniform(0, 6.3, (3, k)))

    def at(self, t: float) -> tuple[float, float, float]:
        v = (self.amp * np.sin(2 * np.pi * self.freq * t + self.phase)).sum(axis=1)
        return float(v[0]), float(v[1]), float(v[2])


class _NoiseBank:
    """Sensor noise without drawing fresh Gaussians per frame: random crops of one field."""

    PAD = 48

    def __init__(self, width: int, height: int, sigma: float, seed: int) -> None:
        rng = np.random.default_rng([seed, 7919])
        # Half resolution then upscaled: broadcast noise is correlated over a pixel or two
        # after demosaicing and compression.
        h, w = (height + self.PAD) // 2 + 1, (width + self.PAD) // 2 + 1
        n = rng.normal(0.0, sigma, (h, w, 3)).astype(np.float32)
        n = cv2.resize(n, (w * 2, h * 2), interpolation=cv2.INTER_LINEAR)
        n = np.clip(np.rint(n), -255, 255)
        self.pos = np.clip(n, 0, 255).astype(np.uint8)
        self.neg = np.clip(-n, 0, 255).astype(np.uint8)
        self.width, self.height = width, height

    def apply(self, frame: np.ndarray, key: tuple[int, ...]) -> np.ndarray:
        rng = np.random.default_rng(list(key))
        dx, dy = (int(v) for v in rng.integers(0, self.PAD, 2))
        sl = (slice(dy, dy + self.height), slice(dx, dx + self.width))
        cv2.add(frame, self.pos[sl], dst=frame)
        cv2.subtract(frame, self.neg[sl], dst=frame)
        return frame


class _Layer:
    """A colour layer with its alpha mask, drawn together (sprites: player, wipe band)."""

    def __init__(self, height: int, width: int) -> None:
        self.img = np.zeros((height, width, 3), np.uint8)
        self.mask = np.zeros((height, width), np.uint8)

    def ellipse(self, c, axes, angle, colour, alpha=255, thickness=-1, arc=(0, 360)) -> None:
        c = (int(round(c[0])), int(round(c[1])))
        axes = (max(1, int(round(axes[0]))), max(1, int(round(axes[1]))))
        th = thickness if thickness < 0 else max(1, int(round(thickness)))
        cv2.ellipse(self.img, c, axes, angle, arc[0], arc[1], _bgr(colour), th, cv2.LINE_AA)
        cv2.ellipse(self.mask, c, axes, angle, arc[0], arc[1], int(alpha), th, cv2.LINE_AA)

    def poly(self, pts, colour, alpha=255) -> None:
        p = np.round(np.asarray(pts, dtype=np.float64)).astype(np.int32)[None]
        cv2.fillPoly(self.img, p, _bgr(colour), cv2.LINE_AA)
        cv2.fillPoly(self.mask, p, int(alpha), cv2.LINE_AA)

    def line(self, a, b, colour, thickness, alpha=255) -> None:
        a = (int(round(a[0])), int(round(a[1])))
        b = (int(round(b[0])), int(round(b[1])))
        th = max(1, int(round(thickness)))
        cv2.line(self.img, a, b, _bgr(colour), th, cv2.LINE_AA)
        cv2.line(self.mask, a, b, int(alpha), th, cv2.LINE_AA)

    def premultiplied(self) -> tuple[np.ndarray, np.ndarray]:
        """(colour * alpha, 255 - alpha as 3 channels) for `_over`."""
        a = self.mask.astype(np.float32) / 255.0
        pm = np.rint(self.img.astype(np.float32) * a[..., None]).astype(np.uint8)
        inv = cv2.merge([255 - self.mask] * 3)
        return pm, inv


def _over(base: np.ndarray, pm: np.ndarray, inv: np.ndarray) -> np.ndarray:
    """Alpha-composite a premultiplied sprite over `base` in place (all (h, w, 3) uint8)."""
    cv2.multiply(base, inv, dst=base, scale=1.0 / 255.0)
    cv2.add(base, pm, dst=base)
    return base


def _lighting(h: int, w: int, rng: np.random.Generator, gain: float, side: float) -> np.ndarray:
    """(h, w, 1) float32 light field: exposure gain, a side-to-side ramp, a soft vignette."""
    x = np.linspace(-1, 1, w, dtype=np.float32)[None, :]
    y = np.linspace(-1, 1, h, dtype=np.float32)[:, None]
    ramp = 1.0 + side * x + rng.uniform(-0.12, 0.12) * y
    vig = 1.0 - rng.uniform(0.05, 0.25) * (x**2 + y**2) / 2
    return (gain * ramp * vig)[..., None].astype(np.float32)


def _grain(rng: np.random.Generator, h: int, w: int, sigma_px: float, amount: float):
    """(h, w, 1) float32 multiplicative texture of relative strength `amount` and grain size
    `sigma_px`: fabric, grime, uneven light."""
    f = max(1, int(sigma_px))  # draw coarse grain small and upscale it
    g = rng.normal(0.0, 1.0, (h // f + 2, w // f + 2)).astype(np.float32)
    g = cv2.GaussianBlur(g, (0, 0), max(sigma_px / f, 0.5))
    g = cv2.resize(g, (w, h), interpolation=cv2.INTER_LINEAR)
    return (1.0 + amount * g / max(float(g.std()), 1e-6))[..., None]


def _soft_blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """A wide Gaussian blur done at reduced size: the same look for a fraction of the cost."""
    f = int(max(1, min(8, sigma // 2)))
    if f == 1:
        return cv2.GaussianBlur(img, (0, 0), sigma)
    h, w = img.shape[:2]
    small = cv2.resize(img, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), sigma / f)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def _shade(img: np.ndarray, light: np.ndarray) -> np.ndarray:
    return np.clip(img.astype(np.float32) * light, 0, 255).astype(np.uint8)


def _colour_cast(rng: np.random.Generator) -> np.ndarray:
    """Per-shot white balance: cameras and venues differ a little in colour temperature."""
    warm = rng.normal(0, 0.05)
    return np.array([1 - warm, 1.0, 1 + warm], dtype=np.float32) * rng.uniform(0.97, 1.03, 3)


# --------------------------------------------------------------------------------------------
# Crowd


class _CrowdShot:
    """Tiered stands of seated spectators seen by a long lens that pans and zooms slowly."""

    PAN_S = 8.0  # camera moves ease to a stop over about this long

    def __init__(self, rng: np.random.Generator, width: int, height: int, col: Style):
        self.width, self.height = width, height
        s = height / 720.0
        self.tilt = float(rng.uniform(-9, 9)) if rng.random() < 0.6 else 0.0
        self.zoom0 = float(rng.uniform(1.0, 1.12))
        self.zoom_rate = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.0, 0.012))
        self.pan_v = np.array(
            [rng.uniform(-1, 1) * 0.035 * width, rng.uniform(-1, 1) * 0.01 * height]
        )
        self.shake = _Shake.sample(rng, amp_px=rng.uniform(0.3, 1.5) * s, roll_deg=0.03)

        # Canvas: the rotated view at zoom 1 plus everywhere the pan and zoom-out can reach.
        a = math.radians(abs(self.tilt))
        view_w = width * math.cos(a) + height * math.sin(a)
        view_h = width * math.sin(a) + height * math.cos(a)
        zmin = max(1.0, self.zoom0 - abs(self.zoom_rate) * self.PAN_S)
        reach = np.abs(self.pan_v) * self.PAN_S + 4 * s
        cw = int(math.ceil(view_w / zmin + 2 * reach[0])) + 8
        ch = int(math.ceil(view_h / zmin + 2 * reach[1])) + 8
        self.centre0 = np.array([cw / 2.0, ch / 2.0]) - self.pan_v * self.PAN_S * 0.5
        canvas, movers = _draw_stands(rng, cw, ch, s, col)
        self.canvas = canvas
        self.movers = movers  # (M, 7): x, y, half_w, half_h, amp, freq, phase

    def frame(self, t: float) -> np.ndarray:
        w, h = self.width, self.height
        dx, dy, roll = self.shake.at(t)
        z = max(1.0, self.zoom0 + self.zoom_rate * _settle(t, self.PAN_S))
        c = self.centre0 + self.pan_v * _settle(t, self.PAN_S)
        m = _affine((z, z), self.tilt + roll, c, (w / 2 + dx, h / 2 + dy))
        out = cv2.warpAffine(
            self.canvas, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101
        )
        self._bob_heads(out, m, z, t)
        return out

    def _bob_heads(self, out: np.ndarray, m: np.ndarray, z: float, t: float) -> None:
        """Shift a few spectators' head boxes by whole pixels: fidgeting, chatting, clapping."""
        mv = self.movers
        if len(mv) == 0:
            return
        uv = mv[:, :2] @ m[:, :2].T + m[:, 2]
        shift = mv[:, 4] * z * np.sin(2 * np.pi * mv[:, 5] * t + mv[:, 6])
        dys = np.rint(shift).astype(int)
        dxs = np.rint(0.4 * shift * np.cos(mv[:, 6])).astype(int)
        hw = np.ceil(mv[:, 2] * z).astype(int)
        hh = np.ceil(mv[:, 3] * z).astype(int)
        h, w = out.shape[:2]
        for i in np.flatnonzero((dys != 0) | (dxs != 0)):
            x0, y0 = int(uv[i, 0]) - hw[i], int(uv[i, 1]) - hh[i]
            x1, y1 = x0 + 2 * hw[i], y0 + 2 * hh[i]
            dx, dy = int(dxs[i]), int(dys[i])
            # Keep source and destination inside the frame.
            x0c, y0c = max(x0, -min(dx, 0), 0), max(y0, -min(dy, 0), 0)
            x1c, y1c = min(x1, w - max(dx, 0), w), min(y1, h - max(dy, 0), h)
            if x1c <= x0c or y1c <= y0c:
                continue
            patch = out[y0c:y1c, x0c:x1c].copy()
            out[y0c + dy : y1c + dy, x0c + dx : x1c + dx] = patch


def _draw_stands(rng, cw: int, ch: int, s: float, col: Style):
    """The static stands canvas (ch, cw, 3) and the (M, 7) table of spectators that move."""
    stand = np.asarray(col.stand)
    canvas = np.empty((ch, cw, 3), np.uint8)
    canvas[:] = _bgr(_jitter_colour(rng, stand, 0.15))
    palette = np.vstack([np.asarray(col.crowd_palette, dtype=np.float64), _CLOTHES])
    # Some crowds lean to a colour (fans of one player, a sunny day's whites).
    if rng.random() < 0.3:
        palette = np.vstack(
            [palette, np.repeat(_random_hue(rng, (0.4, 0.9), (0.5, 0.9))[None], 6, 0)]
        )

    skins = np.vstack([np.asarray(col.skin_palette, dtype=np.float64), _SKIN])
    floor_h = int(rng.uniform(0.0, 0.07) * ch) if rng.random() < 0.5 else 0
    board_h = 0
    pitch0 = rng.uniform(0.07, 0.16) * ch / 1.15  # front row pitch: how tight the shot is
    if rng.random() < 0.55:
        board_h = int(pitch0 * rng.uniform(0.8, 1.6))
    shrink = rng.uniform(0.0, 0.03)  # upper rows are farther away, so smaller
    seat_ratio = rng.uniform(0.68, 0.9)
    occupancy = rng.uniform(0.7, 0.98)

    # Row baselines from the front (bottom) up; a roof or upper wall may close the top.
    rows = []
    y = ch - floor_h - board_h - rng.uniform(0.0, 0.3) * pitch0
    roof = rng.uniform(0.0, 0.35) * ch if rng.random() < 0.3 else -1.3 * pitch0
    r = 0
    while y > roof:
        p = pitch0 * max(0.55, 1.0 - shrink * r)
        rows.append((y, p))
        y -= p
        r += 1
    if roof > 0:
        canvas[: int(roof + pitch0)] = _bgr(_jitter_colour(rng, col.arena_background, 0.2))
        for _ in range(int(rng.integers(0, 12))):  # lamps and exit signs in the dark
            lx, ly = int(rng.uniform(0, cw)), int(rng.uniform(0, max(roof, 1)))
            cv2.circle(canvas, (lx, ly), max(1, int(rng.uniform(1, 4) * s)), (230, 240, 250), -1)

    # Aisles split the stand into sections with their own seat colour.
    aisles = []
    if rng.random() < 0.55:
        for _ in range(int(rng.integers(1, 3))):
            aisles.append((rng.uniform(0.1, 0.9) * cw, pitch0 * seat_ratio * rng.uniform(1.1, 1.6)))
    seat_colours = [_jitter_colour(rng, stand, 0.25) for _ in range(len(aisles) + 1)]
    if rng.random() < 0.25:
        seat_colours = [_random_hue(rng, (0.3, 0.8), (0.3, 0.7)) for _ in seat_colours]
    edges = sorted(a[0] for a in aisles)
    rail_every = int(rng.integers(3, 7))
    concrete = _bgr(_jitter_colour(rng, (95, 100, 105), 0.25))
    rail_col = _bgr(_jitter_colour(rng, (190, 190, 190), 0.2))
    lw = max(1, int(round(1.5 * s)))
    top = max(0, int(rows[-1][0] - rows[-1][1])) if rows else 0
    for ax, aw in aisles:  # stairs: concrete steps with a handrail
        x0, x1 = int(ax - aw / 2), int(ax + aw / 2)
        cv2.rectangle(canvas, (x0, top), (x1, ch), concrete, -1)
        for yb, _ in rows:
            cv2.line(canvas, (x0, int(yb)), (x1, int(yb)), _bgr(np.asarray(concrete) * 0.6), lw)
        cv2.line(canvas, (int(ax), top), (int(ax), ch), rail_col, lw + 1, cv2.LINE_AA)

    movers = []
    move_prob = rng.uniform(0.05, 0.2)
    for r in range(len(rows) - 1, -1, -1):  # back rows first: the front rows hide them
        yb, p = rows[r]
        riser = int(0.16 * p)
        cv2.rectangle(canvas, (0, int(yb)), (cw, int(yb) + riser), concrete, -1)
        pitch = p * seat_ratio
        x = rng.uniform(0, pitch) + (pitch / 2 if r % 2 else 0)
        while x < cw + pitch:
            if any(abs(x - ax) < aw / 2 for ax, aw in aisles):
                x += pitch
                continue
            section = int(np.searchsorted(edges, x))
            seat_c = _bgr(_jitter_colour(rng, seat_colours[section], 0.06))
            cv2.rectangle(
                canvas,
                (int(x - 0.42 * pitch), int(yb - 0.5 * p)),
                (int(x + 0.42 * pitch), int(yb)),
                seat_c,
                -1,
            )
            if rng.random() < occupancy:
                head = _draw_spectator(canvas, rng, x, yb, p, pitch, palette, skins)
                if rng.random() < move_prob:
                    movers.append(
                        (
                            head[0],
                            head[1],
                            0.5 * pitch,
                            0.45 * p,
                            rng.uniform(0.6, 2.4) * s,
                            rng.uniform(0.3, 1.4),
                            rng.uniform(0, 6.3),
                        )
                    )
            x += pitch
        if r % rail_every == 0:
            ry = int(yb - 0.05 * p)
            cv2.line(canvas, (0, ry), (cw, ry), rail_col, lw + 1, cv2.LINE_AA)
            post = int(pitch * rng.integers(3, 7))
            for px in range(int(rng.uniform(0, post)), cw, post):
                cv2.line(canvas, (px, ry), (px, int(yb + riser)), rail_col, lw, cv2.LINE_AA)

    if board_h:
        _draw_board(canvas, rng, ch - floor_h - board_h, board_h, col)
    if floor_h:
        canvas[ch - floor_h :] = _bgr(_jitter_colour(rng, col.surround, 0.1))

    # Lens softness and a shallow depth of field around one band of rows.
    sharp = cv2.GaussianBlur(canvas, (0, 0), 0.6 * s + 0.3)
    soft = _soft_blur(canvas, rng.uniform(1.5, 4.0) * s)
    focus = rng.uniform(0.3, 0.8) * ch
    depth = rng.uniform(0.35, 0.9) * ch
    wgt = np.clip(np.abs(np.arange(ch, dtype=np.float32) - focus) / depth, 0, 1)[:, None, None]
    canvas = sharp * (1 - wgt) + soft * wgt

    lo, hi = col.lighting_range
    gain = rng.uniform(lo, hi) * rng.uniform(0.55, 1.0)  # stands are lit less than the court
    light = _lighting(ch, cw, rng, gain, rng.uniform(-0.2, 0.2))
    if rng.random() < 0.3:  # sun and shade across an open stand
        xx = np.arange(cw, dtype=np.float32)[None, :]
        yy = np.arange(ch, dtype=np.float32)[:, None]
        edge = rng.uniform(0.2, 0.8) * cw + (yy - ch / 2) * rng.uniform(-1, 1)
        step = 0.5 * (1 + np.tanh((xx - edge) / (16 * s)))
        light = light * (1.0 - rng.uniform(0.3, 0.5) * step)[..., None]
    canvas = np.clip(
        canvas * light * _colour_cast(rng) * _grain(rng, ch, cw, 0.8 * s + 0.5, 0.04), 0, 255
    )
    canvas = canvas.astype(np.uint8)
    return canvas, np.array(movers, dtype=np.float64).reshape(-1, 7)


def _draw_spectator(canvas, rng, x, yb, p, pitch, palette, skins) -> tuple[float, float]:
    """One seated spectator on the seat at (x, yb), row pitch p; returns the head centre.

    Seated people seen from the court: shoulders about a seat wide, the head a fifth of the
    row pitch, the body running down behind the heads of the row in front.
    """
    base = _jitter_colour(rng, palette[rng.integers(len(palette))], 0.15)
    shirt, shade = _bgr(base), _bgr(base * rng.uniform(0.55, 0.8))
    skin_c = _jitter_colour(rng, skins[rng.integers(len(skins))], 0.08)
    skin = _bgr(skin_c)
    hair = _bgr(_jitter_colour(rng, _HAIR[rng.integers(len(_HAIR))], 0.1))
    size = rng.uniform(0.88, 1.12)
    bw = pitch * rng.uniform(0.4, 0.54) * size  # shoulder half-width
    ys = yb - p * rng.uniform(0.55, 0.7) * size  # shoulder line
    x = x + rng.normal(0, 0.06 * pitch)
    aa = cv2.LINE_AA
    cv2.ellipse(
        canvas, (int(x), int(ys + 0.12 * p)), (int(bw), int(0.15 * p)), 0, 180, 360, shirt, -1, aa
    )
    cv2.rectangle(
        canvas, (int(x - bw), int(ys + 0.12 * p)), (int(x + bw), int(yb + 0.2 * p)), shirt, -1
    )
    arm = max(1, int(0.22 * pitch))
    sleeve = skin if rng.random() < 0.3 else shade
    for sd in (-1, 1):  # arms hang at the sides, a shade darker than the front
        cv2.line(
            canvas,
            (int(x + sd * 0.82 * bw), int(ys + 0.2 * p)),
            (int(x + sd * 0.72 * bw), int(yb + 0.1 * p)),
            sleeve,
            arm,
            aa,
        )
    if rng.random() < 0.35:  # open jacket, stripe or print: a second colour on the front
        second = _bgr(_jitter_colour(rng, palette[rng.integers(len(palette))], 0.2))
        cv2.rectangle(
            canvas,
            (int(x - 0.25 * bw), int(ys + 0.1 * p)),
            (int(x + 0.25 * bw), int(yb + 0.2 * p)),
            second,
            -1,
        )
    if rng.random() < 0.05:  # an arm up: clapping, waving, pointing a phone
        sd = rng.choice([-1, 1])
        cv2.line(
            canvas,
            (int(x + sd * 0.8 * bw), int(ys + 0.15 * p)),
            (int(x + sd * 1.05 * bw), int(ys - 0.55 * p)),
            sleeve,
            arm,
            aa,
        )
        cv2.circle(
            canvas,
            (int(x + sd * 1.05 * bw), int(ys - 0.55 * p)),
            max(1, int(0.55 * arm)),
            skin,
            -1,
            aa,
        )
    hr = 0.19 * p * size
    hx, hy = x + rng.normal(0, 0.05 * pitch), ys - 0.85 * hr
    c = (int(hx), int(hy))
    cv2.ellipse(canvas, c, (int(0.8 * hr), int(hr)), 0, 0, 360, skin, -1, aa)
    u = rng.random()
    if u < 0.15:  # cap or hat
        cap = _bgr(_jitter_colour(rng, palette[rng.integers(len(palette))], 0.2))
        cv2.ellipse(canvas, c, (int(0.9 * hr), int(0.8 * hr)), 0, 180, 360, cap, -1, aa)
        brim = 1.6 * hr if rng.random() < 0.3 else 1.1 * hr
        cv2.line(
            canvas,
            (int(hx - brim), int(hy)),
            (int(hx + brim), int(hy)),
            cap,
            max(1, int(0.22 * hr)),
        )
    elif u < 0.25:  # turned away: the back of the head
        cv2.ellipse(canvas, c, (int(0.82 * hr), int(0.95 * hr)), 0, 0, 360, hair, -1, aa)
    elif u < 0.92:
        cv2.ellipse(
            canvas,
            (c[0], int(hy - 0.15 * hr)),
            (int(0.85 * hr), int(0.85 * hr)),
            0,
            180,
            360,
            hair,
            -1,
            aa,
        )
    if u >= 0.25:
        cv2.line(
            canvas,
            (int(hx - 0.4 * hr), int(hy + 0.55 * hr)),
            (int(hx + 0.4 * hr), int(hy + 0.55 * hr)),
            _bgr(skin_c * 0.7),
            max(1, int(0.12 * hr)),
        )
    if rng.random() < 0.1:  # sunglasses
        cv2.line(
            canvas,
            (int(hx - 0.5 * hr), int(hy)),
            (int(hx + 0.5 * hr), int(hy)),
            (15, 15, 15),
            max(1, int(0.25 * hr)),
        )
    if rng.random() < 0.03:  # a phone screen
        cv2.rectangle(
            canvas,
            (int(hx + 0.6 * hr), int(hy + 0.2 * hr)),
            (int(hx + 1.1 * hr), int(hy + 1.0 * hr)),
            (235, 225, 215),
            -1,
        )
    return hx, hy


def _board_base(rng, col: Style) -> np.ndarray:
    """A board colour: the venue's own boards mostly, now and then another sponsor's."""
    if rng.random() < 0.75:
        return np.asarray(col.board_colours[rng.integers(len(col.board_colours))], dtype=np.float64)
    return _BOARD_BASES[rng.integers(len(_BOARD_BASES))]


def _draw_board(canvas, rng, y0: int, bh: int, col: Style) -> None:
    """A perimeter sponsor board: a flat panel with a repeated wordmark."""
    base = _jitter_colour(rng, _board_base(rng, col), 0.1)
    cw = canvas.shape[1]
    canvas[y0 : y0 + bh] = _bgr(base)
    cv2.line(canvas, (0, y0), (cw, y0), _bgr(base * 0.6), max(1, bh // 20))
    words = col.sponsor_words
    text = str(words[rng.integers(len(words))]) if rng.random() < 0.8 else _word(rng).upper()
    font = _FONTS[rng.integers(len(_FONTS))]
    th = max(1, int(bh * 0.06))
    scale = _font_scale(font, bh * rng.uniform(0.35, 0.55), th)
    u = rng.random()
    colour = (
        col.board_text
        if u < 0.4
        else _contrast_text(base)
        if u < 0.75
        else _bgr(_random_hue(rng, (0.6, 1), (0.8, 1)))
    )
    if abs(float(np.mean(colour)) - float(np.mean(base))) < 60:
        colour = _contrast_text(base)
    (tw, _), _ = cv2.getTextSize(text, font, scale, th)
    gap = int(tw * rng.uniform(0.6, 1.6)) + 1
    x = int(rng.uniform(-tw, 0))
    while x < cw:
        _put_text(canvas, text, (x, int(y0 + bh * 0.68)), scale, colour, th, font)
        x += tw + gap


# --------------------------------------------------------------------------------------------
# Close-up


class _CloseupShot:
    """A seated wheelchair player, close, against a defocused court and crowd."""

    DRIFT_S = 6.0

    def __init__(self, rng: np.random.Generator, width: int, height: int, col: Style):
        self.width, self.height = width, height
        s = height / 720.0
        margin = 0.07
        cw, ch = int(width * (1 + 2 * margin)), int(height * (1 + 2 * margin))
        self.centre = np.array([cw / 2.0, ch / 2.0])
        self.drift = np.array(
            [rng.uniform(-1, 1) * 0.006 * width, rng.uniform(-1, 1) * 0.003 * height]
        )
        self.zoom_rate = float(rng.uniform(-0.002, 0.006))
        self.parallax = float(rng.uniform(0.3, 0.7))  # background moves less under a dolly drift
        self.shake = _Shake.sample(
            rng, amp_px=rng.uniform(1.0, 4.0) * s, roll_deg=rng.uniform(0.05, 0.3)
        )
        self.breath = (
            float(rng.uniform(0.2, 0.4)),
            float(rng.uniform(0, 6.3)),
            float(rng.uniform(0.003, 0.008)),
        )
        self.sway = (
            float(rng.uniform(0.1, 0.3)),
            float(rng.uniform(0, 6.3)),
            float(rng.uniform(0.5, 3.0) * s),
        )

        self.background = _defocused_background(rng, cw, ch, s, col)
        layer, base_y = _draw_player(rng, cw, ch, height, col)
        # Round the flat shapes: darker towards the silhouette's edges, faint cloth texture.
        edge = _soft_blur(layer.mask, 0.03 * height).astype(np.float32) / 255.0
        layer.img = _shade(
            layer.img, (0.55 + 0.45 * edge[..., None]) * _grain(rng, ch, cw, 0.02 * height, 0.05)
        )
        light = _lighting(ch, cw, rng, rng.uniform(*col.lighting_range), rng.uniform(-0.25, 0.25))
        layer.img = _shade(layer.img, light * _colour_cast(rng))
        layer.img = cv2.GaussianBlur(layer.img, (0, 0), 0.5 * s + 0.2)
        layer.mask = cv2.GaussianBlur(layer.mask, (0, 0), 0.8 * s + 0.3)
        self.sprite, self.sprite_inv = layer.premultiplied()
        ys, xs = np.nonzero(layer.mask)
        self.sprite_box = np.array(  # (4, 2) corners of the sprite in the canvas
            [
                [xs.min(), ys.min()],
                [xs.max(), ys.min()],
                [xs.min(), ys.max()],
                [xs.max(), ys.max()],
            ],
            dtype=np.float64,
        )
        self.base_y = base_y  # breathing scales about the seat

    def frame(self, t: float) -> np.ndarray:
        w, h = self.width, self.height
        dx, dy, roll = self.shake.at(t)
        z = 1.0 + self.zoom_rate * _settle(t, self.DRIFT_S)
        d = self.drift * _settle(t, self.DRIFT_S)
        dst = (w / 2 + dx, h / 2 + dy)
        m_bg = _affine((z, z), roll, self.centre + self.parallax * d, dst)
        out = cv2.warpAffine(
            self.background, m_bg, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101
        )
        f, ph, a = self.breath
        sf, sph, sa = self.sway
        breathe = 1.0 + a * math.sin(2 * math.pi * f * t + ph)
        src_c = (self.centre[0] + d[0] - sa * math.sin(2 * math.pi * sf * t + sph), self.base_y)
        m_fg = _affine(
            (z, z * breathe),
            roll,
            src_c,
            (dst[0], dst[1] + z * (self.base_y - self.centre[1] - d[1])),
        )
        # Warp the sprite only over its own bounding box in the frame.
        uv = self.sprite_box @ m_fg[:, :2].T + m_fg[:, 2]
        x0, y0 = max(int(uv[:, 0].min()) - 2, 0), max(int(uv[:, 1].min()) - 2, 0)
        x1, y1 = min(int(uv[:, 0].max()) + 3, w), min(int(uv[:, 1].max()) + 3, h)
        if x1 <= x0 or y1 <= y0:
            return out
        m_roi = m_fg.copy()
        m_roi[:, 2] -= (x0, y0)
        size = (x1 - x0, y1 - y0)
        pm = cv2.warpAffine(self.sprite, m_roi, size, flags=cv2.INTER_LINEAR, borderValue=0)
        inv = cv2.warpAffine(
            self.sprite_inv, m_roi, size, flags=cv2.INTER_LINEAR, borderValue=(255, 255, 255)
        )
        _over(out[y0:y1, x0:x1], pm, inv)
        return out


def _defocused_background(rng, cw: int, ch: int, s: float, col: Style) -> np.ndarray:
    """(ch, cw, 3) court, boards and stands far out of focus behind a close-up."""
    f = 8  # draw small, blur small, upscale: a large defocus blur for almost nothing
    w, h = cw // f + 1, ch // f + 1
    img = np.empty((h, w, 3), np.uint8)
    horizon = int(rng.uniform(0.3, 0.7) * h)
    board_h = int(rng.uniform(0.06, 0.18) * h)
    floor = col.court if rng.random() < 0.5 else col.surround
    img[:] = _bgr(_jitter_colour(rng, col.stand, 0.2) * rng.uniform(0.4, 0.9))
    # Crowd: speckles of clothing and skin, rows of them.
    palette = np.vstack([np.asarray(col.crowd_palette), _CLOTHES, _SKIN])
    n = int(w * (horizon - board_h) * rng.uniform(0.15, 0.5))
    for _ in range(n):
        c = _bgr(palette[rng.integers(len(palette))] * rng.uniform(0.5, 1.0))
        x, y = int(rng.integers(0, w)), int(rng.integers(0, max(1, horizon - board_h)))
        cv2.circle(img, (x, y), int(rng.integers(1, 3)), c, -1)
    base = _board_base(rng, col)
    cv2.rectangle(img, (0, horizon - board_h), (w, horizon), _bgr(base), -1)
    for _ in range(int(rng.integers(2, 8))):  # wordmarks: bright blobs on the board
        x = int(rng.integers(0, w))
        cv2.rectangle(
            img,
            (x, horizon - int(0.7 * board_h)),
            (x + int(rng.integers(3, 12)), horizon - int(0.3 * board_h)),
            _contrast_text(base),
            -1,
        )
    img[horizon:] = _bgr(_jitter_colour(rng, floor, 0.1))
    if rng.random() < 0.7:  # a court line running across the floor
        y = int(rng.uniform(horizon + 2, h - 1))
        cv2.line(
            img, (0, y), (w, y + int(rng.uniform(-0.2, 0.2) * h)), (240, 240, 240), max(1, h // 60)
        )
    for _ in range(int(rng.integers(0, 4))):  # other people near the court: ball kids, officials
        x = int(rng.integers(0, w))
        c = _bgr(_CLOTHES[rng.integers(len(_CLOTHES))])
        cv2.rectangle(
            img, (x, horizon - int(0.2 * h)), (x + max(2, w // 40), horizon + int(0.05 * h)), c, -1
        )
    img = cv2.GaussianBlur(img, (0, 0), rng.uniform(1.0, 2.2))
    img = cv2.resize(img, (cw, ch), interpolation=cv2.INTER_CUBIC)
    out = img.astype(np.float32)
    for _ in range(int(rng.integers(0, 10))):  # bokeh: out-of-focus highlights
        r = int(rng.uniform(10, 45) * s)
        x, y = int(rng.integers(0, cw)), int(rng.integers(0, int(0.6 * ch)))
        disc = np.zeros((2 * r + 1, 2 * r + 1), np.float32)
        cv2.circle(disc, (r, r), r, 1.0, -1, cv2.LINE_AA)
        y0, y1, x0, x1 = max(0, y - r), min(ch, y + r + 1), max(0, x - r), min(cw, x + r + 1)
        d = disc[y0 - (y - r) : y1 - (y - r), x0 - (x - r) : x1 - (x - r), None]
        out[y0:y1, x0:x1] += d * rng.uniform(20, 70)
    lo, hi = col.lighting_range
    light = _lighting(
        ch, cw, rng, rng.uniform(lo, hi) * rng.uniform(0.6, 1.0), rng.uniform(-0.2, 0.2)
    )
    return np.clip(out * light * _colour_cast(rng), 0, 255).astype(np.uint8)


def _draw_player(rng, cw: int, ch: int, height: int, col: Style) -> tuple[_Layer, float]:
    """The player sprite: head, torso, arms, racket, wheel rims; returns (layer, seat y)."""
    L = _Layer(ch, cw)
    r = height * rng.uniform(0.085, 0.14)  # head radius sets the scale of everything
    yaw = float(rng.uniform(-0.8, 0.8))  # turned left/right of the camera
    side = 1.0 if yaw >= 0 else -1.0
    hx = cw / 2 + rng.uniform(-0.22, 0.22) * cw
    hy = (ch - height) / 2 + max(height * rng.uniform(0.2, 0.36), 1.2 * r)
    skins = np.vstack([np.asarray(col.skin_palette, dtype=np.float64), _SKIN])
    kit = np.asarray(col.kit_palette, dtype=np.float64)
    skin = _jitter_colour(rng, skins[rng.integers(len(skins))], 0.08)
    hair = _jitter_colour(rng, _HAIR[rng.integers(len(_HAIR))], 0.1)
    u = rng.random()
    shirt = kit[rng.integers(len(kit))] if u < 0.5 else _random_hue(rng, (0.2, 0.9), (0.3, 0.95))
    shirt = _jitter_colour(rng, shirt, 0.05)
    trim = _random_hue(rng, (0.5, 1.0), (0.5, 1.0))
    shorts = _jitter_colour(rng, kit[rng.integers(len(kit))], 0.1)
    chair = _jitter_colour(
        rng,
        col.chair_frame if rng.random() < 0.5 else _random_hue(rng, (0.2, 0.9), (0.2, 0.8)),
        0.1,
    )
    tyre = np.asarray(col.tyre, dtype=np.float64)

    ys = hy + 1.5 * r  # shoulder line
    seat = ys + 4.6 * r
    half_sh = 2.1 * r
    sl, sr = hx - half_sh * (1 - 0.2 * yaw), hx + half_sh * (1 + 0.2 * yaw)
    wheel_r = 2.9 * r
    flat = 0.25 + 0.5 * abs(yaw)  # wheels are near edge-on from the front

    def wheel(cx: float) -> None:
        cy = seat + 0.8 * r
        ax = (wheel_r * flat, wheel_r)
        tilt = -8.0 if cx > hx else 8.0  # camber: the tops lean in
        L.ellipse((cx, cy), ax, tilt, tyre, thickness=0.35 * r)
        L.ellipse((cx, cy), (ax[0] * 0.86, ax[1] * 0.86), tilt, (190, 190, 195), thickness=0.08 * r)
        L.ellipse((cx, cy), (ax[0] * 1.05, ax[1] * 1.05), tilt, (170, 170, 175), thickness=0.1 * r)
        for k in range(10):
            a = math.radians(36 * k + 7)
            L.line(
                (cx, cy),
                (cx + ax[0] * 0.85 * math.cos(a), cy + ax[1] * 0.85 * math.sin(a)),
                (160, 160, 165),
                max(1, 0.04 * r),
            )

    far_x, near_x = hx - side * (half_sh + 0.9 * r), hx + side * (half_sh + 0.9 * r)
    wheel(far_x)
    L.poly(
        [
            (hx - 2.2 * r, ys + 0.5 * r),
            (hx + 2.2 * r, ys + 0.5 * r),
            (hx + 2.0 * r, seat),
            (hx - 2.0 * r, seat),
        ],
        chair,
    )
    # Torso and shoulders, then the lap (thighs towards the camera).
    torso = [
        (sl, ys + 0.35 * r),
        (sr, ys + 0.35 * r),
        (hx + 1.75 * r, seat - 0.6 * r),
        (hx - 1.75 * r, seat - 0.6 * r),
    ]
    L.poly(torso, shirt)
    L.ellipse(
        (hx + 0.2 * yaw * r, ys + 0.4 * r), (half_sh * 1.02, 0.55 * r), 0, shirt, arc=(180, 360)
    )
    L.poly(
        [
            (hx - 1.9 * r, seat - 0.8 * r),
            (hx + 1.9 * r, seat - 0.8 * r),
            (hx + 2.3 * r, ch),
            (hx - 2.3 * r, ch),
        ],
        shorts,
    )
    if rng.random() < 0.5:  # a stripe or panel in the trim colour
        y = ys + rng.uniform(0.6, 2.0) * r
        L.line((sl + 0.3 * r, y), (sr - 0.3 * r, y), trim, 0.3 * r)
    if rng.random() < 0.7:  # sponsor patch
        px = hx + side * 0.9 * r
        L.poly(
            [
                (px - 0.35 * r, ys + 0.9 * r),
                (px + 0.35 * r, ys + 0.9 * r),
                (px + 0.35 * r, ys + 1.3 * r),
                (px - 0.35 * r, ys + 1.3 * r),
            ],
            trim,
        )
    # Neck and collar.
    L.poly(
        [
            (hx - 0.38 * r, hy + 0.5 * r),
            (hx + 0.38 * r, hy + 0.5 * r),
            (hx + 0.45 * r, ys + 0.2 * r),
            (hx - 0.45 * r, ys + 0.2 * r),
        ],
        skin * 0.85,
    )
    L.ellipse(
        (hx, ys + 0.05 * r),
        (0.6 * r, 0.35 * r),
        0,
        trim if rng.random() < 0.5 else shirt * 0.8,
        thickness=0.15 * r,
        arc=(0, 180),
    )
    if rng.random() < 0.3:  # towel over the shoulders
        towel = _jitter_colour(
            rng, [(240, 240, 240), (200, 120, 40), (40, 40, 40)][rng.integers(3)], 0.05
        )
        # Round the back of the neck, both ends hanging down the chest.
        L.ellipse(
            (hx, ys - 0.1 * r), (0.85 * r, 0.5 * r), 0, towel, thickness=0.4 * r, arc=(0, 180)
        )
        for sd in (-1, 1):
            L.line(
                (hx + sd * 0.8 * r, ys + 0.2 * r), (hx + sd * 0.9 * r, ys + 2.0 * r), towel, 0.6 * r
            )

    # Arms: the racket arm on the near side, the other resting on the push rim or lap.
    pose = rng.choice(["rest", "racket_up", "racket_lap", "bottle"])
    sleeve = shirt if rng.random() < 0.8 else skin
    for arm_side in (-side, side):
        shoulder = np.array([sl if arm_side < 0 else sr, ys + 0.45 * r])
        elbow = shoulder + np.array([arm_side * 0.5 * r, 2.1 * r])
        hand = np.array([hx + arm_side * 2.3 * r, seat - 0.9 * r])
        if arm_side == side and pose == "racket_up":
            hand = np.array([hx + side * 1.1 * r, ys + 2.3 * r])
        elif arm_side == -side and pose == "bottle":
            hand = np.array([hx - side * 1.2 * r, ys + 2.5 * r])
        L.line(shoulder, elbow, skin, 0.7 * r)
        L.line(shoulder, shoulder + 0.45 * (elbow - shoulder), sleeve, 0.85 * r)
        L.line(elbow, hand, skin, 0.6 * r)
        L.ellipse(hand, (0.36 * r, 0.3 * r), 0, skin * 0.95)
        if arm_side == side and pose != "bottle":
            _racket(L, rng, hand, r, pose == "racket_up", side)
        if arm_side == -side and pose == "bottle":
            bottle = _jitter_colour(
                rng, [(220, 200, 170), (40, 160, 40), (180, 60, 30)][rng.integers(3)], 0.1
            )
            L.poly(
                [
                    (hand[0] - 0.3 * r, hand[1] - 1.6 * r),
                    (hand[0] + 0.3 * r, hand[1] - 1.6 * r),
                    (hand[0] + 0.3 * r, hand[1] + 0.4 * r),
                    (hand[0] - 0.3 * r, hand[1] + 0.4 * r),
                ],
                bottle,
                alpha=230,
            )
            L.line(
                (hand[0], hand[1] - 1.6 * r), (hand[0], hand[1] - 1.9 * r), (240, 240, 240), 0.3 * r
            )
            L.ellipse(hand, (0.36 * r, 0.3 * r), 0, skin * 0.95)  # the fingers round it
    wheel(near_x)

    # Head: face, features, then hair or cap or headband.
    L.ellipse((hx, hy), (0.82 * r, r), 0, skin)
    ear_x = hx - side * 0.8 * r
    L.ellipse((ear_x, hy + 0.05 * r), (0.16 * r, 0.28 * r), 0, skin * 0.9)
    fx = hx + yaw * 0.3 * r
    dark = skin * 0.45
    for ex in (-0.3, 0.3):
        L.ellipse((fx + ex * r, hy - 0.05 * r), (0.11 * r, 0.055 * r), 0, (40, 35, 35))
        L.line(
            (fx + (ex - 0.14) * r, hy - 0.22 * r),
            (fx + (ex + 0.14) * r, hy - 0.24 * r),
            hair * 0.8,
            0.07 * r,
        )
    L.line(
        (fx + 0.04 * side * r, hy + 0.02 * r),
        (fx + 0.1 * side * r, hy + 0.3 * r),
        skin * 0.75,
        0.07 * r,
    )
    L.line((fx - 0.18 * r, hy + 0.55 * r), (fx + 0.18 * r, hy + 0.55 * r), dark, 0.06 * r)
    if rng.random() < 0.25:  # beard shadow
        L.ellipse((hx, hy + 0.45 * r), (0.65 * r, 0.5 * r), 0, hair * 0.9, alpha=150, arc=(0, 180))
    head = rng.random()
    if head < 0.35:  # cap, brim towards the camera
        cap = _random_hue(rng, (0.0, 0.8), (0.2, 1.0))
        L.ellipse((hx, hy - 0.3 * r), (0.88 * r, 0.85 * r), 0, cap, arc=(180, 360))
        L.ellipse((fx, hy - 0.3 * r), (0.95 * r, 0.2 * r), 0, cap * 0.8)
    else:
        L.ellipse((hx, hy - 0.25 * r), (0.86 * r, 0.82 * r), 0, hair, arc=(180, 360))
        if head < 0.6:  # headband
            L.line((hx - 0.82 * r, hy - 0.45 * r), (hx + 0.82 * r, hy - 0.45 * r), trim, 0.22 * r)
    return L, seat


def _racket(L: _Layer, rng, hand: np.ndarray, r: float, upright: bool, side: float) -> None:
    """A racket held at `hand`: grip, throat, head frame and a string bed you can see through."""
    ang = math.radians(
        rng.uniform(-110, -70)
        if upright
        else rng.uniform(150, 200)
        if side > 0
        else rng.uniform(-20, 30)
    )
    d = np.array([math.cos(ang), math.sin(ang)])
    frame = _jitter_colour(
        rng,
        [(20, 20, 20), (150, 60, 20), (30, 30, 180), (30, 200, 230), (240, 240, 240)][
            rng.integers(5)
        ],
        0.1,
    )
    grip_end = hand + d * 1.4 * r
    L.line(hand - d * 0.3 * r, grip_end, (30, 30, 30), 0.28 * r)
    head_c = grip_end + d * 1.6 * r
    ax = (1.55 * r, 1.15 * r * rng.uniform(0.4, 1.0))  # along the shaft, across (foreshortened)
    deg = math.degrees(ang)
    L.line(grip_end, head_c - d * 1.3 * r + np.array([-d[1], d[0]]) * 0.5 * r, frame, 0.16 * r)
    L.line(grip_end, head_c - d * 1.3 * r - np.array([-d[1], d[0]]) * 0.5 * r, frame, 0.16 * r)
    # Strings: a grid clipped to the head's ellipse, drawn into the layer only where inside.
    inner = np.zeros_like(L.mask)
    c = (int(head_c[0]), int(head_c[1]))
    cv2.ellipse(inner, c, (int(ax[0] * 0.92), int(ax[1] * 0.92)), deg, 0, 360, 255, -1)
    grid = np.zeros_like(L.mask)
    step = max(2, int(0.2 * r))
    x0, x1 = int(head_c[0] - 2 * r), int(head_c[0] + 2 * r)
    y0, y1 = int(head_c[1] - 2 * r), int(head_c[1] + 2 * r)
    for x in range(x0, x1, step):
        cv2.line(grid, (x, y0), (x, y1), 200, 1)
    for y in range(y0, y1, step):
        cv2.line(grid, (x0, y), (x1, y), 200, 1)
    strings = cv2.min(grid, inner)
    sel = strings > 0
    L.img[sel] = (215, 215, 215)
    L.mask[sel] = np.maximum(L.mask[sel], strings[sel])
    L.ellipse(head_c, ax, deg, frame, thickness=0.16 * r)


# --------------------------------------------------------------------------------------------
# Full-screen graphics


@dataclass(frozen=True)
class _Reveal:
    """A part of a graphic that animates in from `t0`: a row uncovering, a bar growing.

    rect (x0, y0, x1, y1) in panel pixels, corners included; until it is revealed it is
    painted `hide`, or restored from the panel as it was before its body was drawn when hide
    is None. grow "" uncovers the whole rect at t0; "left", "right", "up" grow a bar of colour
    `fill` over 0.5 s in that direction.
    """

    t0: float
    rect: tuple[int, int, int, int]
    hide: tuple[int, int, int] | None
    fill: tuple[int, int, int] = (0, 0, 0)
    grow: str = ""

    GROW_S = 0.5

    def __post_init__(self) -> None:
        if self.grow not in ("", "left", "right", "up"):
            raise ValueError(f"grow must be '', 'left', 'right' or 'up', got {self.grow!r}")

    @property
    def done(self) -> float:
        return self.t0 + (self.GROW_S if self.grow else 0.0)

    def paint(self, panel: np.ndarray, clean: np.ndarray, t: float) -> None:
        """Paint this element's state at time t over the finished panel."""
        x0, y0, x1, y1 = self.rect
        if t >= self.done:
            return
        if self.hide is None:
            panel[y0 : y1 + 1, x0 : x1 + 1] = clean[y0 : y1 + 1, x0 : x1 + 1]
        else:
            cv2.rectangle(panel, (x0, y0), (x1, y1), self.hide, -1)
        k = _ease((t - self.t0) / self.GROW_S) if self.grow else 0.0
        if k <= 0:
            return
        if self.grow == "left":
            x0 = int(round(x1 - k * (x1 - x0)))
        elif self.grow == "right":
            x1 = int(round(x0 + k * (x1 - x0)))
        else:
            y0 = int(round(y1 - k * (y1 - y0)))
        cv2.rectangle(panel, (x0, y0), (x1, y1), self.fill, -1)


class _GraphicShot:
    """A full-screen broadcast graphic: statistics, a player card, a score summary or a chart."""

    TEMPLATES = ("stats", "player_card", "score_summary", "bar_chart")
    IN_S = 0.6
    OUT_S = 0.45

    def __init__(self, rng: np.random.Generator, width: int, height: int, col: Style):
        self.width, self.height = width, height
        self.template = str(rng.choice(self.TEMPLATES))
        # The broadcaster's own colours mostly; other shows' graphics, light panels too.
        u = rng.random()
        if u < 0.45:
            panel_c = np.asarray(col.scoreboard_background, dtype=np.float64)
        elif u < 0.82:
            panel_c = _random_hue(rng, (0.3, 0.9), (0.15, 0.6))
        else:
            panel_c = _random_hue(rng, (0.0, 0.15), (0.85, 0.97))
        accent = (
            np.asarray(col.scoreboard_accent)
            if rng.random() < 0.5
            else _random_hue(rng, (0.6, 1.0), (0.6, 1.0))
        )
        self.theme = (_jitter_colour(rng, panel_c, 0.1), _jitter_colour(rng, accent, 0.1))
        self.drift_px = float(rng.uniform(0.01, 0.03) * width)  # per second
        self.bg = _graphic_background(rng, width + int(0.3 * width), height, col, self.theme)
        pw = int(width * rng.uniform(0.55, 0.9))
        ph = int(height * rng.uniform(0.55, 0.85))
        self.panel, self.clean, self.reveals, self.header_h = _draw_panel(
            rng, self.template, pw, ph, height, self.theme, col
        )
        cx = rng.uniform(0.5 * pw, width - 0.5 * pw) if rng.random() < 0.4 else width / 2
        self.pos = (int(cx - pw / 2), int((height - ph) / 2 + rng.uniform(-0.05, 0.05) * height))
        self.enter = str(rng.choice(["left", "right", "bottom", "top"]))
        self.shadow = int(rng.uniform(0.006, 0.015) * height)
        self.glint = (
            float(rng.uniform(2.0, 4.0)),  # seconds between glints
            max(2, int(rng.uniform(0.04, 0.1) * pw)),  # width in pixels
            float(rng.uniform(25, 60)),  # brightening in levels
        )
        self.animated_until = max((r.done for r in self.reveals), default=0.0)

    def frame(self, t: float, duration: float | None) -> np.ndarray:
        w, h = self.width, self.height
        x0 = int(min(self.drift_px * t, self.bg.shape[1] - w))
        out = self.bg[:, x0 : x0 + w].copy()
        k = _ease(t / self.IN_S)
        if duration is not None and t > duration - self.OUT_S:
            k = min(k, _ease((duration - t) / self.OUT_S))
        ph, pw = self.panel.shape[:2]
        dist = {
            "left": (-(self.pos[0] + pw), 0),
            "right": (w - self.pos[0], 0),
            "bottom": (0, h - self.pos[1]),
            "top": (0, -(self.pos[1] + ph)),
        }[self.enter]
        px = int(round(self.pos[0] + (1 - k) * dist[0]))
        py = int(round(self.pos[1] + (1 - k) * dist[1]))
        panel = self.panel
        if t < self.animated_until:
            panel = self._animate(t)
        s = self.shadow
        _paste(out, None, px + s, py + s, (pw, ph), darken=0.55)
        _paste(out, panel, px, py)
        self._shine(out, t, px, py)
        return out

    def _shine(self, out: np.ndarray, t: float, px: int, py: int) -> None:
        """A glint crossing the header bar now and then: graphics are never quite still."""
        period, band, lift = self.glint
        phase = (t - self.IN_S) % period
        if t < self.IN_S or phase > 0.6:
            return
        pw = self.panel.shape[1]
        x = int(px - band + phase / 0.6 * (pw + band))
        x0, x1 = max(x, px, 0), min(x + band, px + pw, out.shape[1])
        y0, y1 = max(py, 0), min(py + self.header_h, out.shape[0])
        if x1 > x0 and y1 > y0:
            roi = out[y0:y1, x0:x1]
            cv2.add(roi, (lift, lift, lift, 0), dst=roi)

    def _animate(self, t: float) -> np.ndarray:
        """The panel with rows not yet uncovered and bars part grown."""
        panel = self.panel.copy()
        for r in self.reveals:
            r.paint(panel, self.clean, t)
        return panel


def _paste(out: np.ndarray, img: np.ndarray | None, x: int, y: int, size=None, darken=1.0) -> None:
    """Paste `img` at (x, y) clipped to the frame; with img None darken a `size` rectangle."""
    h, w = out.shape[:2]
    pw, ph = (img.shape[1], img.shape[0]) if img is not None else size
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + pw, w), min(y + ph, h)
    if x1 <= x0 or y1 <= y0:
        return
    if img is None:
        roi = out[y0:y1, x0:x1]
        cv2.convertScaleAbs(roi, dst=roi, alpha=darken)
    else:
        out[y0:y1, x0:x1] = img[y0 - y : y1 - y, x0 - x : x1 - x]


def _graphic_background(rng, w: int, h: int, col: Style, theme) -> np.ndarray:
    """(h, w, 3) behind a graphic: a gradient with a pattern, or a dimmed blurred court."""
    panel, accent = theme
    kind = rng.choice(["gradient", "court", "dark"])
    if kind == "court":
        small = np.empty((h // 8 + 1, w // 8 + 1, 3), np.uint8)
        small[:] = _bgr(col.surround)
        sh, sw = small.shape[:2]
        quad = np.array(
            [
                [0.3 * sw, 0.15 * sh],
                [0.7 * sw, 0.15 * sh],
                [0.95 * sw, 0.95 * sh],
                [0.05 * sw, 0.95 * sh],
            ]
        )
        quad = (quad + rng.normal(0, 0.05 * sw, quad.shape)).astype(np.int32)
        cv2.fillPoly(small, quad[None], _bgr(col.court))
        cv2.polylines(small, quad[None], True, (240, 240, 240), 1)
        img = cv2.resize(
            cv2.GaussianBlur(small, (0, 0), 1.5), (w, h), interpolation=cv2.INTER_LINEAR
        ).astype(np.float32)
        tint = np.asarray(panel, dtype=np.float32)
        a = rng.uniform(0.4, 0.7)
        img = img * (1 - a) * rng.uniform(0.4, 0.8) + tint * a
    else:
        top = panel * (rng.uniform(0.6, 1.2) if kind == "gradient" else rng.uniform(0.15, 0.35))
        bottom = _jitter_colour(rng, panel, 0.2) * (
            rng.uniform(0.3, 0.7) if kind == "gradient" else 0.1
        )
        y = np.linspace(0, 1, h, dtype=np.float32)[:, None, None]
        x = np.linspace(0, 1, w, dtype=np.float32)[None, :, None]
        mix = np.clip(0.7 * y + 0.3 * x * rng.uniform(-1, 1), 0, 1)
        img = (
            top[None, None].astype(np.float32) * (1 - mix)
            + bottom[None, None].astype(np.float32) * mix
        )
        img = np.broadcast_to(img, (h, w, 3)).copy()
    # Diagonal light bands: the slow drift of the crop across them is the graphic's motion.
    pattern = np.zeros((h, w), np.float32)
    n = int(rng.integers(2, 7))
    for _ in range(n):
        x0 = int(rng.uniform(0, w))
        wd = int(rng.uniform(0.02, 0.15) * w)
        slant = int(rng.uniform(0.2, 0.8) * h)
        pts = np.array([[x0, h], [x0 + wd, h], [x0 + wd + slant, 0], [x0 + slant, 0]], np.int32)
        cv2.fillPoly(pattern, pts[None], float(rng.uniform(0.05, 0.15)), cv2.LINE_AA)
    img = img * (1 + pattern[..., None]) + (
        np.asarray(accent, dtype=np.float32) * pattern[..., None] * 0.5
    )
    if rng.random() < 0.5:  # the broadcaster's emblem, huge and faint
        ring = np.zeros((h, w), np.float32)
        cv2.circle(
            ring,
            (int(rng.uniform(0.1, 0.9) * w), int(rng.uniform(0.2, 0.8) * h)),
            int(rng.uniform(0.3, 0.6) * h),
            0.08,
            max(2, h // 30),
            cv2.LINE_AA,
        )
        img += ring[..., None] * 255
    return np.clip(img, 0, 255).astype(np.uint8)


def _draw_panel(rng, template: str, pw: int, ph: int, height: int, theme, col: Style):
    """The panel image (ph, pw, 3) and the reveals that animate it in."""
    panel_c, accent = theme
    base = np.asarray(panel_c, dtype=np.float32)
    y = np.linspace(0, 1, ph, dtype=np.float32)[:, None, None]
    img = np.clip(base * (1.15 - 0.3 * y) + 8, 0, 255).astype(np.uint8)
    img = np.broadcast_to(img, (ph, pw, 3)).copy()
    text = _contrast_text(base)
    acc_text = _contrast_text(accent)
    font = _FONTS[rng.integers(len(_FONTS))]
    th = max(1, int(round(height / 500)))
    header_h = int(ph * rng.uniform(0.11, 0.16))
    cv2.rectangle(img, (0, 0), (pw, header_h), _bgr(accent), -1)
    title = {
        "stats": rng.choice(["MATCH STATISTICS", "SET STATISTICS", "SERVE STATS", "LAST SET"]),
        "player_card": rng.choice(["PLAYER PROFILE", "ON COURT", "HEAD TO HEAD"]),
        "score_summary": rng.choice(["MATCH SUMMARY", "SCORE", "SET SUMMARY", "RESULT"]),
        "bar_chart": rng.choice(["SERVE SPEED", "POINTS WON", "RALLY LENGTH", "DISTANCE COVERED"]),
    }[template]
    ts = _font_scale(font, header_h * 0.42, th + 1)
    _put_text(img, str(title), (int(0.04 * pw), int(header_h * 0.71)), ts, acc_text, th + 1, font)
    footer_h = int(ph * 0.07)
    cv2.rectangle(img, (0, ph - footer_h), (pw, ph), _bgr(base * 0.6), -1)
    venue = col.venue_text if rng.random() < 0.7 else _word(rng).upper()
    _put_text(
        img,
        f"{venue} OPEN {int(rng.integers(2015, 2031))}",
        (int(0.04 * pw), ph - int(footer_h * 0.3)),
        _font_scale(font, footer_h * 0.4, th),
        text,
        th,
        font,
    )
    body = (header_h, ph - footer_h)
    clean = img.copy()
    names = (_name(rng).upper(), _name(rng).upper())
    reveals: list[_Reveal] = []
    if template == "stats":
        _stats_table(img, rng, body, names, theme, font, th, reveals)
    elif template == "player_card":
        _player_card(img, rng, body, names[0], theme, font, th, reveals)
    elif template == "score_summary":
        _score_summary(img, rng, body, names, theme, font, th, reveals)
    else:
        _bar_chart(img, rng, body, names, theme, font, th, reveals, str(title))
    cv2.rectangle(img, (0, 0), (pw - 1, ph - 1), _bgr(accent), max(1, th))
    return img, clean, reveals, header_h


def _row_bg(base, i: int) -> tuple[int, int, int]:
    return _bgr(np.asarray(base) * (1.0 if i % 2 else 0.82) + (10 if i % 2 else 0))


def _stats_table(img, rng, body, names, theme, font, th, reveals) -> None:
    ph, pw = img.shape[:2]
    panel_c, accent = theme
    other = _random_hue(rng, (0.5, 1.0), (0.6, 1.0))
    y0, y1 = body
    head = int((y1 - y0) * 0.14)
    ns = _font_scale(font, head * 0.4, th)
    _put_text(
        img, names[0], (int(0.05 * pw), y0 + int(head * 0.7)), ns, _contrast_text(panel_c), th, font
    )
    _put_text(
        img,
        names[1],
        (int(0.95 * pw), y0 + int(head * 0.7)),
        ns,
        _contrast_text(panel_c),
        th,
        font,
        "r",
    )
    n = int(rng.integers(4, 9))
    labels = rng.choice(list(_STATS), n, replace=False)
    rh = (y1 - y0 - head) / n
    for i, label in enumerate(labels):
        ya, yb = int(y0 + head + i * rh), int(y0 + head + (i + 1) * rh)
        bg = _row_bg(panel_c, i)
        cv2.rectangle(img, (0, ya), (pw, yb), bg, -1)
        lo, hi = _STATS[str(label)]
        a, b = (int(v) for v in rng.integers(lo, hi + 1, 2))
        unit = "%" if label.endswith("%") else ""
        sa, sb = f"{a}{unit}", f"{b}{unit}"
        label = label.removesuffix(" %")
        tcol = _contrast_text(np.asarray(bg, dtype=np.float64))
        ts = _font_scale(font, rh * 0.3, th)
        _put_text(img, str(label), (pw // 2, int(ya + rh * 0.45)), ts, tcol, th, font, "c")
        _put_text(img, sa, (int(0.05 * pw), int(ya + rh * 0.45)), ts * 1.2, tcol, th + 1, font)
        _put_text(img, sb, (int(0.95 * pw), int(ya + rh * 0.45)), ts * 1.2, tcol, th + 1, font, "r")
        # Two bars meeting in the middle, each as long as its share.
        by0, by1 = int(ya + rh * 0.62), int(ya + rh * 0.8)
        share = a / max(a + b, 1)
        half = 0.4 * pw
        left = (int(pw / 2 - 0.02 * pw - half * share), by0, int(pw / 2 - 0.02 * pw), by1)
        right = (int(pw / 2 + 0.02 * pw), by0, int(pw / 2 + 0.02 * pw + half * (1 - share)), by1)
        t0 = _GraphicShot.IN_S * 0.5 + 0.07 * i
        reveals.append(_Reveal(t0, (0, ya, pw - 1, yb), None))
        reveals.append(_Reveal(t0 + 0.1, left, bg, _bgr(accent), "left"))
        reveals.append(_Reveal(t0 + 0.1, right, bg, _bgr(other), "right"))
        cv2.rectangle(img, left[:2], left[2:], _bgr(accent), -1)
        cv2.rectangle(img, right[:2], right[2:], _bgr(other), -1)


def _player_card(img, rng, body, name, theme, font, th, reveals) -> None:
    ph, pw = img.shape[:2]
    panel_c, accent = theme
    y0, y1 = body
    # Photo box: a head-and-shoulders silhouette on a gradient (no face detail at this size).
    bw = int(min(0.35 * pw, 0.8 * (y1 - y0)))
    bx0, by0, by1 = int(0.04 * pw), y0 + int(0.06 * (y1 - y0)), y1 - int(0.06 * (y1 - y0))
    photo_bg = _jitter_colour(rng, accent, 0.3)
    cv2.rectangle(img, (bx0, by0), (bx0 + bw, by1), _bgr(photo_bg * 0.7), -1)
    cx, bh = bx0 + bw // 2, by1 - by0
    shirt = _random_hue(rng, (0.3, 0.9), (0.4, 0.9))
    skin = _SKIN[rng.integers(len(_SKIN))]
    cv2.ellipse(
        img, (cx, by1), (int(0.42 * bw), int(0.32 * bh)), 0, 180, 360, _bgr(shirt), -1, cv2.LINE_AA
    )
    cv2.ellipse(
        img,
        (cx, by0 + int(0.42 * bh)),
        (int(0.17 * bw), int(0.21 * bh)),
        0,
        0,
        360,
        _bgr(skin),
        -1,
        cv2.LINE_AA,
    )
    cv2.ellipse(
        img,
        (cx, by0 + int(0.36 * bh)),
        (int(0.18 * bw), int(0.17 * bh)),
        0,
        180,
        360,
        _bgr(_HAIR[rng.integers(len(_HAIR))]),
        -1,
        cv2.LINE_AA,
    )
    tx = bx0 + bw + int(0.05 * pw)
    tcol = _contrast_text(panel_c)
    ns = _font_scale(font, (y1 - y0) * 0.09, th + 1)
    _put_text(img, name, (tx, y0 + int(0.17 * (y1 - y0))), ns, tcol, th + 1, font)
    # Flag: three bands.
    fy = y0 + int(0.24 * (y1 - y0))
    fh = int(0.07 * (y1 - y0))
    for k in range(3):
        cv2.rectangle(
            img,
            (tx + k * fh // 2, fy),
            (tx + (k + 1) * fh // 2, fy + fh),
            _bgr(_random_hue(rng, (0.0, 1.0), (0.5, 1.0))),
            -1,
        )
    _put_text(
        img,
        str(rng.choice(_COUNTRIES)),
        (tx + int(1.8 * fh), fy + int(0.85 * fh)),
        _font_scale(font, fh * 0.7, th),
        tcol,
        th,
        font,
    )
    facts = [
        ("AGE", str(int(rng.integers(18, 40)))),
        ("RANKING", str(int(rng.integers(1, 60)))),
        ("TITLES", str(int(rng.integers(0, 25)))),
        ("PLAYS", str(rng.choice(["Right-handed", "Left-handed"]))),
        ("SEASON W/L", f"{int(rng.integers(5, 40))}-{int(rng.integers(2, 20))}"),
    ]
    n = int(rng.integers(3, 6))
    ry0 = fy + int(1.6 * fh)
    rh = (y1 - ry0 - int(0.04 * (y1 - y0))) / n
    for i, (k, v) in enumerate(facts[:n]):
        ya, yb = int(ry0 + i * rh), int(ry0 + (i + 1) * rh)
        bg = _row_bg(panel_c, i)
        cv2.rectangle(img, (tx - int(0.02 * pw), ya), (pw - int(0.03 * pw), yb), bg, -1)
        c = _contrast_text(np.asarray(bg, dtype=np.float64))
        fs = _font_scale(font, rh * 0.33, th)
        _put_text(img, k, (tx, int(ya + rh * 0.65)), fs, c, th, font)
        _put_text(
            img, v, (pw - int(0.06 * pw), int(ya + rh * 0.65)), fs * 1.1, c, th + 1, font, "r"
        )
        reveals.append(
            _Reveal(
                _GraphicShot.IN_S * 0.6 + 0.09 * i,
                (tx - int(0.02 * pw), ya, pw - int(0.03 * pw), yb),
                None,
            )
        )


def _set_score(rng: np.random.Generator) -> tuple[int, int]:
    """A finished set's games: 6-0 .. 6-4, 7-5 or 7-6, either way round."""
    loser = int(rng.integers(0, 7))
    won = (6, loser) if loser <= 4 else (7, loser)
    return won if rng.random() < 0.5 else (won[1], won[0])


def _score_summary(img, rng, body, names, theme, font, th, reveals) -> None:
    ph, pw = img.shape[:2]
    panel_c, accent = theme
    y0, y1 = body
    n_sets = int(rng.integers(2, 4))
    games = [_set_score(rng) for _ in range(n_sets - 1)]
    games.append((int(rng.integers(0, 6)), int(rng.integers(0, 6))))  # the set in play
    col0 = int(0.55 * pw)
    cwid = (pw - col0 - int(0.03 * pw)) / n_sets
    hdr = int(0.18 * (y1 - y0))
    tcol = _contrast_text(panel_c)
    hs = _font_scale(font, hdr * 0.35, th)
    for k in range(n_sets):
        _put_text(
            img,
            f"SET {k + 1}",
            (int(col0 + (k + 0.5) * cwid), y0 + int(0.7 * hdr)),
            hs,
            tcol,
            th,
            font,
            "c",
        )
    rh = (y1 - y0 - hdr) * rng.uniform(0.28, 0.36)
    for i in range(2):
        ya, yb = int(y0 + hdr + i * rh), int(y0 + hdr + (i + 1) * rh)
        bg = _row_bg(panel_c, i)
        cv2.rectangle(img, (0, ya), (pw, yb), bg, -1)
        c = _contrast_text(np.asarray(bg, dtype=np.float64))
        fs = _font_scale(font, rh * 0.3, th + 1)
        _put_text(img, names[i], (int(0.05 * pw), int(ya + 0.65 * rh)), fs, c, th + 1, font)
        for k, g in enumerate(games):
            won = g[i] > g[1 - i]
            cx = int(col0 + (k + 0.5) * cwid)
            if won:
                cv2.rectangle(
                    img,
                    (int(cx - 0.35 * cwid), int(ya + 0.15 * rh)),
                    (int(cx + 0.35 * cwid), int(yb - 0.15 * rh)),
                    _bgr(accent),
                    -1,
                )
            c2 = _contrast_text(accent) if won else c
            _put_text(img, str(g[i]), (cx, int(ya + 0.68 * rh)), fs * 1.3, c2, th + 1, font, "c")
        reveals.append(_Reveal(_GraphicShot.IN_S * 0.5 + 0.15 * i, (0, ya, pw - 1, yb), None))
    yy = int(y0 + hdr + 2 * rh + 0.35 * (y1 - y0 - hdr - 2 * rh))
    _put_text(
        img,
        f"MATCH TIME {int(rng.integers(0, 3))}:{int(rng.integers(0, 60)):02d}",
        (int(0.05 * pw), yy),
        hs,
        tcol,
        th,
        font,
    )


def _bar_chart(img, rng, body, names, theme, font, th, reveals, title: str) -> None:
    """Paired vertical bars per set/game/rally band, with a legend naming the two players."""
    ph, pw = img.shape[:2]
    panel_c, accent = theme
    other = _random_hue(rng, (0.5, 1.0), (0.6, 1.0))
    y0, y1 = body
    bh = y1 - y0
    tcol = _contrast_text(panel_c)
    fs = _font_scale(font, 0.045 * bh, th)
    # Legend along the top of the body.
    lx, ly = int(0.06 * pw), int(y0 + 0.12 * bh)
    for j, fill in enumerate((accent, other)):
        sq = int(0.045 * bh)
        cv2.rectangle(img, (lx, ly - sq), (lx + sq, ly), _bgr(fill), -1)
        lx += sq + int(0.015 * pw)
        lx += _put_text(img, names[j], (lx, ly), fs, tcol, th, font) + int(0.05 * pw)
    base_y, top_y = int(y1 - 0.16 * bh), int(y0 + 0.22 * bh)
    cv2.line(img, (int(0.06 * pw), base_y), (int(0.94 * pw), base_y), tcol, th)
    n = int(rng.integers(4, 9))
    slot = 0.88 * pw / n
    vals = rng.uniform(0.2, 1.0, (n, 2))
    # Rally lengths come in bands of shots; the others per game of the set.
    label = "{}+" if title == "RALLY LENGTH" else "G{}"
    for i in range(n):
        for j, fill in enumerate((accent, other)):
            x0 = int(0.06 * pw + i * slot + (0.15 + 0.37 * j) * slot)
            x1 = int(x0 + 0.3 * slot)
            yt = int(base_y - vals[i, j] * (base_y - top_y))
            cv2.rectangle(img, (x0, yt), (x1, base_y - 1), _bgr(fill), -1)
            t0 = _GraphicShot.IN_S * 0.5 + 0.05 * i
            reveals.append(_Reveal(t0, (x0, yt, x1, base_y - 1), None, _bgr(fill), "up"))
        text = label.format(3 * i if title == "RALLY LENGTH" else i + 1)
        cx = int(0.06 * pw + (i + 0.5) * slot)
        _put_text(img, text, (cx, base_y + int(0.08 * bh)), fs, tcol, th, font, "c")


# --------------------------------------------------------------------------------------------
# The renderer


class CutawayRenderer:
    """Renders crowd, close-up and full-screen graphic shots for one broadcast.

    style: the venue's `Style`; width x height from 640x360 to 1920x1080; seed: the
    broadcast's seed. `render(kind, t_in_shot, shot_seed)` is a pure function of (seed, kind,
    shot_seed, t_in_shot); static layers are cached per shot.
    """

    def __init__(self, style: Style, width: int, height: int, seed: int = 0) -> None:
        if not isinstance(style, Style):
            raise ValueError(f"style must be a Style, got {type(style).__name__}")
        if not (
            MIN_SIZE[0] <= int(width) <= MAX_SIZE[0] and MIN_SIZE[1] <= int(height) <= MAX_SIZE[1]
        ):
            raise ValueError(
                f"width x height must lie within {MIN_SIZE} .. {MAX_SIZE}, got {width}x{height}"
            )
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        self.style = style
        self.width, self.height, self.seed = int(width), int(height), int(seed)
        self._shots: OrderedDict[tuple[str, int], object] = OrderedDict()
        self._noise: _NoiseBank | None = None

    def render(
        self, kind: str, t_in_shot: float, shot_seed: int, shot_duration: float | None = None
    ) -> np.ndarray:
        """(H, W, 3) uint8 BGR frame of a `kind` shot, `t_in_shot` seconds after its cut.

        shot_duration (optional): the shot's length, so graphics can animate out before it
        ends; without it they stay on screen.
        """
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        t = float(t_in_shot)
        if not (math.isfinite(t) and t >= 0):
            raise ValueError(f"t_in_shot must be finite and >= 0, got {t_in_shot}")
        if (
            isinstance(shot_seed, bool)
            or not isinstance(shot_seed, int | np.integer)
            or shot_seed < 0
        ):
            raise ValueError(f"shot_seed must be a non-negative integer, got {shot_seed}")
        if shot_duration is not None and not (math.isfinite(shot_duration) and shot_duration > 0):
            raise ValueError(f"shot_duration must be positive, got {shot_duration}")
        shot = self._shot(kind, int(shot_seed))
        if kind == "graphic":
            return shot.frame(t, shot_duration)
        frame = shot.frame(t)
        if self.style.noise_sigma > 0:
            if self._noise is None:
                self._noise = _NoiseBank(self.width, self.height, self.style.noise_sigma, self.seed)
            self._noise.apply(
                frame, (self.seed, int(shot_seed), KINDS.index(kind), int(round(t * 1000)))
            )
        return frame

    def _shot(self, kind: str, shot_seed: int):
        key = (kind, shot_seed)
        if key in self._shots:
            self._shots.move_to_end(key)
            return self._shots[key]
        rng = np.random.default_rng([self.seed, KINDS.index(kind), shot_seed])
        cls = {"crowd": _CrowdShot, "closeup": _CloseupShot, "graphic": _GraphicShot}[kind]
        shot = cls(rng, self.width, self.height, self.style)
        self._shots[key] = shot
        while len(self._shots) > _CACHE_SHOTS:
            self._shots.popitem(last=False)
        return shot


# --------------------------------------------------------------------------------------------
# Transitions and replay furniture


def _check_frame(frame: np.ndarray, name: str = "frame") -> np.ndarray:
    if (
        not isinstance(frame, np.ndarray)
        or frame.dtype != np.uint8
        or frame.ndim != 3
        or frame.shape[2] != 3
    ):
        got = getattr(frame, "shape", type(frame).__name__), getattr(frame, "dtype", "")
        raise ValueError(f"{name} must be an (H, W, 3) uint8 image, got {got}")
    return frame


def _replay_colours(style: Style | None) -> tuple[tuple[int, int, int], ...]:
    """(band, accent, text) colours of the replay graphics: the broadcaster's scoreboard ones."""
    if style is None:
        return (150, 60, 10), (40, 200, 240), (255, 255, 255)
    if not isinstance(style, Style):
        raise ValueError(f"style must be a Style or None, got {type(style).__name__}")
    return style.scoreboard_background, style.scoreboard_accent, style.scoreboard_text


@functools.lru_cache(maxsize=8)
def _wipe_band(width: int, height: int, colours) -> tuple[np.ndarray, np.ndarray, int]:
    """The wipe: a slanted band with edge streaks and a ball emblem; (pm, inv, slant)."""
    band_c, accent, text_c = colours
    slant = int(0.25 * height)
    core = width + 2 * slant + int(0.1 * width)
    bw = core + slant
    L = _Layer(height, bw)

    def para(x0: float, wd: float, colour, alpha=255) -> None:
        L.poly(
            [(x0 + slant, 0), (x0 + slant + wd, 0), (x0 + wd, height), (x0, height)], colour, alpha
        )

    para(0, core, band_c)
    stripe = 0.03 * width
    para(0, stripe, accent)
    para(core - stripe, stripe, accent)
    para(2 * stripe, 0.4 * stripe, accent, 200)
    para(core - 2.4 * stripe, 0.4 * stripe, accent, 200)
    # Streaks trailing the band's edges, half transparent.
    para(-2.2 * stripe, 0.8 * stripe, band_c, 140)
    para(core + 1.4 * stripe, 0.8 * stripe, band_c, 140)
    cx, cy = bw // 2, height // 2
    r = int(0.18 * height)
    L.ellipse((cx, cy - 0.15 * height), (r, r), 0, accent)
    L.ellipse(
        (cx - 1.2 * r, cy - 0.15 * height),
        (r, r),
        0,
        (255, 255, 255),
        thickness=0.08 * r,
        arc=(-60, 60),
    )
    L.ellipse(
        (cx + 1.2 * r, cy - 0.15 * height),
        (r, r),
        0,
        (255, 255, 255),
        thickness=0.08 * r,
        arc=(120, 240),
    )
    th = max(2, height // 120)
    font = cv2.FONT_HERSHEY_DUPLEX
    scale = _font_scale(font, 0.1 * height, th)
    (tw, _), _ = cv2.getTextSize("REPLAY", font, scale, th)
    org = (cx - tw // 2, int(cy + 0.22 * height))
    cv2.putText(L.img, "REPLAY", org, font, scale, text_c, th, cv2.LINE_AA)
    pm, inv = L.premultiplied()
    return pm, inv, slant


def replay_wipe(frame: np.ndarray, progress: float, style=None) -> np.ndarray:
    """The replay transition drawn over `frame` (H, W, 3) uint8 at `progress` in [0, 1].

    A slanted band carrying the emblem sweeps left to right: off screen at 0 and 1, covering
    the whole frame around `REPLAY_WIPE_CUT` (0.5), where the director should switch between
    live play and the replay underneath. Returns a new frame.
    """
    _check_frame(frame)
    p = float(progress)
    if not (math.isfinite(p) and 0.0 <= p <= 1.0):
        raise ValueError(f"progress must be in [0, 1], got {progress}")
    h, w = frame.shape[:2]
    pm, inv, _ = _wipe_band(w, h, _replay_colours(style))
    bw = pm.shape[1]
    # Ease in and out: the band slows while it covers the frame, as broadcast wipes do.
    e = 0.5 - 0.5 * math.cos(math.pi * p)
    x = int(round(-bw + e * (w + bw)))
    out = frame.copy()
    x0, x1 = max(x, 0), min(x + bw, w)
    if x1 > x0:
        _over(out[:, x0:x1], pm[:, x0 - x : x1 - x], inv[:, x0 - x : x1 - x])
    return out


@functools.lru_cache(maxsize=8)
def _badge(width: int, height: int, colours) -> tuple[np.ndarray, np.ndarray, int, int]:
    band_c, accent, text_c = colours
    s = height / 720.0
    font = cv2.FONT_HERSHEY_DUPLEX
    th = max(1, int(round(2 * s)))
    scale = _font_scale(font, 18 * s, th)
    (tw, tht), _ = cv2.getTextSize("REPLAY", font, scale, th)
    pad = int(10 * s)
    icon = int(16 * s)
    bw, bh = tw + icon + 3 * pad, tht + 2 * pad
    L = _Layer(bh, bw)
    rr = max(2, int(5 * s))
    L.poly(
        [
            (rr, 0),
            (bw - rr, 0),
            (bw, rr),
            (bw, bh - rr),
            (bw - rr, bh),
            (rr, bh),
            (0, bh - rr),
            (0, rr),
        ],
        band_c,
        235,
    )
    L.poly(
        [(0, rr), (rr, 0), (int(4 * s) + rr, 0), (int(4 * s) + rr, bh), (rr, bh), (0, bh - rr)],
        accent,
    )
    tri = [
        (pad + int(4 * s), pad),
        (pad + int(4 * s) + icon, bh // 2),
        (pad + int(4 * s), bh - pad),
    ]
    L.poly(tri, accent)
    cv2.putText(
        L.img,
        "REPLAY",
        (2 * pad + icon + int(4 * s), pad + tht),
        font,
        scale,
        text_c,
        th,
        cv2.LINE_AA,
    )
    cv2.putText(
        L.mask,
        "REPLAY",
        (2 * pad + icon + int(4 * s), pad + tht),
        font,
        scale,
        255,
        th,
        cv2.LINE_AA,
    )
    pm, inv = L.premultiplied()
    return pm, inv, int(width - bw - 30 * s), int(28 * s)


def replay_badge(frame: np.ndarray, style=None) -> np.ndarray:
    """`frame` with the small "REPLAY" badge in its top right corner (a new frame)."""
    _check_frame(frame)
    h, w = frame.shape[:2]
    pm, inv, x, y = _badge(w, h, _replay_colours(style))
    bh, bw = pm.shape[:2]
    out = frame.copy()
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + bw, w), min(y + bh, h)
    if x1 > x0 and y1 > y0:
        _over(
            out[y0:y1, x0:x1],
            pm[y0 - y : y1 - y, x0 - x : x1 - x],
            inv[y0 - y : y1 - y, x0 - x : x1 - x],
        )
    return out


def dissolve(a: np.ndarray, b: np.ndarray, alpha: float) -> np.ndarray:
    """(1 - alpha) * a + alpha * b for two (H, W, 3) uint8 frames; exactly a at 0, b at 1."""
    _check_frame(a, "a")
    _check_frame(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"a and b must have the same shape, got {a.shape} and {b.shape}")
    al = float(alpha)
    if not (math.isfinite(al) and 0.0 <= al <= 1.0):
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    if al == 0.0:
        return a.copy()
    if al == 1.0:
        return b.copy()
    return cv2.addWeighted(a, 1.0 - al, b, al, 0.0)
