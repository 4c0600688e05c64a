"""Visual styles of the synthetic broadcast: court surface, surround, arena and overlays.

A :class:`Style` holds every colour and strength the renderers use, so a venue is one value
and the renderers hold no colour constants of their own. Colours are BGR ``uint8`` triples
(OpenCV order). The surface colours were read off the real ATP clips in
``shared/real/tennis/clips`` (median pixel values of the court, the run-off and the lines at
labelled court points), then rounded:

======================  ====================================  ===========================
style                   court (inside the doubles lines)      surround (run-off)
======================  ====================================  ===========================
``olympic_blue``        blue (Miami, Vienna)                   green-blue (Miami)
``green_hard``          green (Paris court)                    darker green
``clay``                orange-red clay (Rome, Monte Carlo)    the same clay
``indoor_grey``         dark green-teal                        grey (Paris)
``purple_hard``         blue-violet (Shanghai)                 light green (Shanghai)
======================  ====================================  ===========================

``indoor_grey`` is the held-out style: no extraction stage is developed or tuned on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

__all__ = ["STYLES", "Colour", "Style", "get_style"]

Colour = tuple[int, int, int]
ScoreboardCorner = Literal["top_left", "bottom_left"]
SurfaceKind = Literal["hard", "clay"]


def _check_colour(name: str, value: object) -> None:
    if (
        not isinstance(value, tuple)
        or len(value) != 3
        or not all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255 for c in value)
    ):
        raise ValueError(f"{name} must be a BGR triple of ints in 0..255, got {value!r}")


def _check_range(name: str, value: float, lo: float, hi: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{name} must be a finite number in [{lo}, {hi}], got {value!r}")


@dataclass(frozen=True)
class Style:
    """Everything a venue looks like. Colours are BGR uint8 triples.

    Strengths: ``noise_sigma`` is the sensor noise standard deviation in 8-bit levels;
    ``texture_strength`` the amplitude (levels) of the surface's colour variation;
    ``lighting_range`` the (low, high) brightness gain the slow lighting drift moves between,
    with ``lighting_period_s`` its period; ``shadow_strength`` the fraction of light a shadow
    takes away; ``light_direction`` points from the court towards the (main) light, ``z > 0``;
    ``ball_gain`` how much brighter than the frame's white the ball is, so that a short motion
    streak still saturates as real broadcast balls do.
    Scales that depend on the image (text size, blur) are fractions of the frame, never pixels.
    """

    name: str
    court: Colour
    surround: Colour
    line: Colour
    net_mesh: Colour
    net_band: Colour
    net_post: Colour
    wall: Colour
    stand: Colour
    arena_background: Colour
    crowd_palette: tuple[Colour, ...]
    board_colours: tuple[Colour, ...]
    board_text: Colour
    scoreboard_background: Colour
    scoreboard_text: Colour
    scoreboard_accent: Colour
    scoreboard_accent_text: Colour
    surface: SurfaceKind = "hard"
    ball: Colour = (80, 235, 215)
    ball_gain: float = 2.5
    chair_frame: Colour = (45, 40, 40)
    tyre: Colour = (25, 25, 28)
    kit_palette: tuple[Colour, ...] = (
        (245, 245, 245),
        (40, 40, 200),
        (150, 70, 20),
        (30, 30, 30),
        (60, 170, 240),
        (120, 160, 40),
    )
    skin_palette: tuple[Colour, ...] = ((150, 180, 225), (110, 145, 195), (70, 95, 140))
    lighting_range: tuple[float, float] = (0.94, 1.05)
    lighting_period_s: float = 47.0
    noise_sigma: float = 2.5
    texture_strength: float = 5.0
    net_mesh_alpha: float = 0.45
    shadow_strength: float = 0.35
    light_direction: tuple[float, float, float] = (0.15, -0.25, 1.0)
    scoreboard_corner: ScoreboardCorner = "top_left"
    scoreboard_alpha: float = 0.88
    venue_text: str = "COURTNAV"
    line_alpha: float = 0.95
    blur_sigma: float = 0.0006
    sponsor_words: tuple[str, ...] = field(
        default=(
            "AURELIA",
            "NORDVIK",
            "KESTREL",
            "VELOX",
            "MERIDIAN",
            "ZENTAR",
            "HALCYON",
            "ORBITA",
        )
    )

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        for attr in (
            "court",
            "surround",
            "line",
            "net_mesh",
            "net_band",
            "net_post",
            "wall",
            "stand",
            "arena_background",
            "board_text",
            "scoreboard_background",
            "scoreboard_text",
            "scoreboard_accent",
            "scoreboard_accent_text",
            "ball",
            "chair_frame",
            "tyre",
        ):
            _check_colour(attr, getattr(self, attr))
        for attr in ("crowd_palette", "board_colours", "kit_palette", "skin_palette"):
            palette = getattr(self, attr)
            if not isinstance(palette, tuple) or len(palette) < 2:
                raise ValueError(f"{attr} must be a tuple of at least 2 colours, got {palette!r}")
            for i, colour in enumerate(palette):
                _check_colour(f"{attr}[{i}]", colour)
        if self.surface not in ("hard", "clay"):
            raise ValueError(f"surface must be 'hard' or 'clay', got {self.surface!r}")
        if self.scoreboard_corner not in ("top_left", "bottom_left"):
            raise ValueError(
                f"scoreboard_corner must be 'top_left' or 'bottom_left', "
                f"got {self.scoreboard_corner!r}"
            )
        lo, hi = self.lighting_range
        _check_range("lighting_range[0]", lo, 0.3, 2.0)
        _check_range("lighting_range[1]", hi, 0.3, 2.0)
        if lo > hi:
            raise ValueError(f"lighting_range must be (low, high) with low <= high, got {lo, hi}")
        _check_range("lighting_period_s", self.lighting_period_s, 1e-3, 1e6)
        _check_range("noise_sigma", self.noise_sigma, 0.0, 30.0)
        _check_range("texture_strength", self.texture_strength, 0.0, 60.0)
        _check_range("net_mesh_alpha", self.net_mesh_alpha, 0.0, 1.0)
        _check_range("shadow_strength", self.shadow_strength, 0.0, 1.0)
        _check_range("scoreboard_alpha", self.scoreboard_alpha, 0.0, 1.0)
        _check_range("line_alpha", self.line_alpha, 0.0, 1.0)
        _check_range("ball_gain", self.ball_gain, 1.0, 20.0)
        _check_range("blur_sigma", self.blur_sigma, 0.0, 0.01)
        light = self.light_direction
        if len(light) != 3 or not all(math.isfinite(c) for c in light) or light[2] <= 0:
            raise ValueError(f"light_direction must be 3 finite numbers with z > 0, got {light!r}")
        if not self.sponsor_words or not all(isinstance(w, str) and w for w in self.sponsor_words):
            raise ValueError("sponsor_words must be a non-empty tuple of non-empty strings")


_DARK_SCOREBOARD = {
    "scoreboard_background": (38, 26, 20),
    "scoreboard_text": (250, 250, 250),
    "scoreboard_accent": (40, 190, 235),
    "scoreboard_accent_text": (20, 20, 20),
}
_CROWD = (
    (40, 40, 45),
    (200, 200, 205),
    (60, 60, 150),
    (140, 90, 40),
    (90, 120, 150),
    (30, 30, 30),
    (170, 150, 130),
    (70, 110, 60),
)

STYLES: dict[str, Style] = {
    style.name: style
    for style in (
        Style(
            name="olympic_blue",
            court=(150, 110, 76),
            surround=(156, 144, 98),
            line=(246, 244, 240),
            net_mesh=(30, 30, 32),
            net_band=(245, 245, 245),
            net_post=(60, 55, 40),
            wall=(110, 60, 25),
            stand=(70, 60, 55),
            arena_background=(35, 30, 28),
            crowd_palette=_CROWD,
            board_colours=((120, 60, 20), (150, 80, 20), (40, 40, 150)),
            board_text=(250, 250, 250),
            venue_text="OLYMPIA",
            light_direction=(0.25, -0.35, 1.0),
            **_DARK_SCOREBOARD,
        ),
        Style(
            name="green_hard",
            court=(112, 128, 84),
            surround=(82, 108, 66),
            line=(242, 242, 236),
            net_mesh=(28, 32, 28),
            net_band=(242, 244, 244),
            net_post=(40, 70, 40),
            wall=(55, 95, 40),
            stand=(60, 62, 58),
            arena_background=(30, 32, 30),
            crowd_palette=_CROWD,
            board_colours=((50, 100, 35), (30, 70, 25), (200, 200, 200)),
            board_text=(245, 245, 245),
            venue_text="EVERGREEN",
            light_direction=(-0.2, -0.3, 1.0),
            **_DARK_SCOREBOARD,
        ),
        Style(
            name="clay",
            court=(68, 98, 190),
            surround=(62, 88, 182),
            line=(196, 222, 238),
            net_mesh=(30, 30, 30),
            net_band=(235, 240, 242),
            net_post=(40, 70, 30),
            wall=(40, 85, 35),
            stand=(55, 60, 65),
            arena_background=(40, 45, 40),
            crowd_palette=_CROWD,
            board_colours=((40, 85, 35), (30, 65, 25), (30, 30, 30)),
            board_text=(240, 245, 245),
            surface="clay",
            scoreboard_corner="bottom_left",
            texture_strength=9.0,
            venue_text="TERRA",
            light_direction=(0.5, 0.2, 1.0),
            shadow_strength=0.45,
            line_alpha=0.88,
            **_DARK_SCOREBOARD,
        ),
        Style(
            name="indoor_grey",
            court=(114, 122, 86),
            surround=(92, 86, 88),
            line=(232, 230, 225),
            net_mesh=(30, 30, 30),
            net_band=(238, 238, 238),
            net_post=(200, 200, 200),
            wall=(40, 75, 30),
            stand=(45, 40, 40),
            arena_background=(22, 20, 20),
            crowd_palette=_CROWD,
            board_colours=((40, 75, 30), (35, 35, 35), (220, 220, 220)),
            board_text=(235, 240, 240),
            lighting_range=(0.88, 1.02),
            noise_sigma=3.5,
            texture_strength=3.0,
            shadow_strength=0.2,
            light_direction=(0.0, 0.0, 1.0),
            venue_text="HALLE",
            scoreboard_corner="bottom_left",
            **_DARK_SCOREBOARD,
        ),
        Style(
            name="purple_hard",
            court=(150, 106, 114),
            surround=(128, 184, 155),
            line=(250, 250, 248),
            net_mesh=(35, 30, 30),
            net_band=(245, 245, 245),
            net_post=(50, 80, 30),
            wall=(70, 130, 40),
            stand=(60, 40, 130),
            arena_background=(40, 30, 35),
            crowd_palette=_CROWD,
            board_colours=((70, 130, 40), (60, 110, 30), (160, 90, 30)),
            board_text=(250, 250, 250),
            venue_text="LOTUS",
            shadow_strength=0.25,
            light_direction=(0.1, 0.1, 1.0),
            **_DARK_SCOREBOARD,
        ),
    )
}


def get_style(name: str) -> Style:
    """The style called ``name``; a ValueError lists the known names otherwise."""
    try:
        return STYLES[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown style {name!r}; known styles: {', '.join(sorted(STYLES))}"
        ) from None
