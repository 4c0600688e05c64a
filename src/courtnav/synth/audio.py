"""The broadcast sound of a synthetic match, and labelled hit clips for the audio hit detector.

`render_audio` turns a match script into a stereo 48 kHz track aligned with the video: racket
hits, softer bounces, the odd wheelchair-tyre squeak, crowd ambience that hushes during play,
applause after every point, commentary-like speech between points (and sometimes over play),
and the umpire's calls ("out", "fault", and the score after each point). Every layer draws from
its own random stream, so switching one off leaves the others sample-for-sample the same.

The hit detector trained on these sounds is run on real broadcast audio, so the sounds were
tuned against ten racket hits of the shared real ATP clips (clips 3, 4, 5 and 8, each seen
as a contact in the frames), measured the same way on synthetic rallies:

- per band (300-1500 Hz, 1.5-3 kHz, 3-9 kHz), the mean energy of the first 25 ms over the
  median 1 ms energy of the 300 ms before: real medians 15 / 15 / 17 dB (3-9 kHz: 8-30 dB),
  these 16 / 11 / 18 dB; the 1 ms peak: real 28 / 25 / 30 dB, these 25 / 20 / 29 dB;
- how long a hit stays 3 dB over that background at 3-9 kHz: real median 72 ms (12-200),
  these 70 ms: a short direct sound (down 20 dB in about 10 ms) and then the stadium's
  reflections and tail (`_room_answer`), not a bare click;
- `hit_features` (20 ms window from the onset; the 1 ms envelope above 300 Hz; the 5 ms
  peak energy over the median 5 ms energy of the half second before): centroid real median
  770 Hz (490-3200), these 1030 Hz; decay to -20 dB real 8.5 ms, these 12 ms; level over the
  background real median 22 dB, these 20 dB (p10-p90 16-28 dB). With the pop below (match
  tracks of seeds 1-2): centroid 1250 Hz, decay 8 ms, level 22 dB; at the 20 marked real
  hits: 790 Hz, 8.5 ms, 16.5 dB (the real crowd has more rumble under 300 Hz).
- `hit_band_levels`, per band as the detector's log-mel features see a hit (the 20 ms from
  the onset over the 300 ms before), at the 20 hits marked in the clips' frames
  (`bench/real_events.py`, each at the sharp onset in its span loudest at 3-9 kHz): real
  medians 16.7 / 14.3 / 12.5 dB at 0.3-0.8 / 0.8-2.2 / 3-9 kHz. The strings and click alone
  gave 19.1 / 9.1 / 17.4 (match tracks of seeds 1-3): too little between the strings and
  the click, too much click. The ball's pop (`hit_sound`), a smaller share for the click,
  duller room tails and hits 2 dB louder (`AudioParams.hit_over_crowd_db` 32) give 18.1 /
  16.6 / 16.4.

A broadcast microphone hears nearly all hits: only `faint_hit_fraction` (3 %) are 10 dB down.
Bounces have the hit's bright click (near the microphone a real bounce rises at 3-9 kHz as a
hit does; far ones are duller) but none of the strings' and frame's modes, and sit some 8 dB
under a hit. `write_hit_clips` makes its training clips with the match track's own sounds,
level model (`_hit_level_db`, `_bounce`) and broadcast chain, so a clip is a stretch of match;
then, so that a detector learns hits rather than this renderer, `ClipVariety` adds what real
broadcasts have: the AAC codec the match writer and real clips use (`aac_round_trip`, random
bit rate; its pre-echo puts energy just before an attack), softer attacks, random colour and
level, and a louder crowd in some clips.

The crowd's long-term spectrum follows the real clips' (flat 150 Hz-1.5 kHz, about 12 dB per
octave down either side, band-limited near 16 kHz as the codec does; median frame centroid
2.3 kHz here, 2.1-3.1 kHz in the real clips). `hit_features` and `sharp_onsets` are the
measures, kept here so the comparison can be rerun (tests do, where the real clips exist).

Timing. A hit's sound starts at sample `round(t * sample_rate)` of its event time `t`, so in
a clean render it is within half a sample of the ground truth. Real broadcast sound is not
frame-exact (DESIGN.md): `AudioParams.offset_s` shifts every event-driven sound by a constant
per-match offset, and `AudioParams.sound_delay` delays hits and bounces by the ball's distance
to a microphone near the court over the speed of sound. Both are off by default.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import av
import numpy as np
import soundfile as sf
from scipy import signal

SAMPLE_RATE = 48000
SPEED_OF_SOUND = 343.0
LAYERS = ("hits", "bounces", "squeaks", "crowd", "applause", "commentary", "umpire")
SHOTS = ("serve", "topspin", "flat", "slice", "")
CLIP_LABELS = ("hit", "none")
NON_HIT_KINDS = ("bounce", "crowd", "speech", "applause", "silence", "squeak")
LABELS_HEADER = ("file", "label", "onset_s")

# A hit at this speed with a flat stroke has peak amplitude 1 from `hit_sound`.
REFERENCE_HIT_SPEED = 30.0
# No hit in a match track peaks above this (before panning).
HIT_PEAK_CEILING_DBFS = -3.0

# Per stroke: level (dB), brightness (scales the transient's low-pass cut-off) and how long the
# string modes ring (scales their decay). Slices are brushed and softer; serves are hit hardest.
_SHOT_PROFILES: dict[str, tuple[float, float, float]] = {
    "serve": (2.0, 1.25, 1.0),
    "flat": (0.0, 1.1, 1.0),
    "topspin": (-1.0, 1.0, 0.9),
    "slice": (-3.0, 0.8, 0.75),
    "": (0.0, 1.0, 1.0),
}

# Vowel formants (F1, F2, F3 in Hz) of an adult voice, enough to make speech-like spectra.
_VOWELS = np.array(
    [
        (730, 1090, 2440),  # a
        (530, 1840, 2480),  # e
        (270, 2290, 3010),  # i
        (570, 840, 2410),  # o
        (300, 870, 2240),  # u
        (500, 1500, 2500),  # schwa
        (660, 1720, 2410),  # ae
    ],
    dtype=np.float64,
)

# Syllables in the words an umpire says for each game-score token.
_SCORE_SYLLABLES = {"0": 1, "15": 2, "30": 2, "40": 2, "AD": 3, "A": 3}


def _rng(seed: int | np.random.Generator) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"seed must be an int or numpy Generator, got {type(seed).__name__}")
    return np.random.default_rng(int(seed))


def _check_sample_rate(sample_rate: int) -> int:
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, int | np.integer):
        raise ValueError(f"sample_rate must be an int, got {sample_rate!r}")
    if not 8000 <= sample_rate <= 192000:
        raise ValueError(f"sample_rate must be in [8000, 192000] Hz, got {sample_rate}")
    return int(sample_rate)


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value}")
    return value


def _db(gain_db: float | np.ndarray) -> Any:
    return 10.0 ** (np.asarray(gain_db) / 20.0)


def _sos(kind: str, hz: float | tuple[float, float], sample_rate: int, order: int = 2):
    """Butterworth second-order sections, with cut-offs clipped below Nyquist."""
    nyq = sample_rate / 2.0
    hz_arr = np.clip(np.atleast_1d(np.asarray(hz, dtype=np.float64)), 1.0, 0.95 * nyq)
    wn = hz_arr[0] if hz_arr.size == 1 else hz_arr
    return signal.butter(order, wn, btype=kind, fs=sample_rate, output="sos")


def _filter(x: np.ndarray, kind: str, hz, sample_rate: int, order: int = 2) -> np.ndarray:
    return signal.sosfilt(_sos(kind, hz, sample_rate, order), x, axis=0)


def _attack(n_attack: int, n: int) -> np.ndarray:
    """Raised-cosine ramp over the first `n_attack` samples, 1 after: `(n,)`."""
    ramp = np.ones(n)
    k = min(n_attack, n)
    ramp[:k] = 0.5 - 0.5 * np.cos(np.pi * (np.arange(k) + 1) / (k + 1))
    return ramp


def _smooth_random(
    rng: np.random.Generator, n: int, sample_rate: int, rate_hz: float
) -> np.ndarray:
    """Zero-mean random curve (knots of unit variance) varying at about `rate_hz`: `(n,)`
    float32.

    Straight lines between random knots: smooth enough for level curves, and built as one
    broadcast product, which at full sample rate is far cheaper than a filter or np.interp.
    """
    step = max(int(sample_rate / rate_hz), 1)
    n_knots = n // step + 2
    knots = rng.standard_normal(n_knots).astype(np.float32)
    frac = np.arange(min(step, n), dtype=np.float32) / np.float32(step)
    curve = knots[:-1, None] + np.diff(knots)[:, None] * frac[None, :]
    return curve.reshape(-1)[:n]


# ----------------------------------------------------------------------------------------------
# Parameters
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AudioParams:
    """Levels and timing of a match's sound.

    Levels are in dBFS. `crowd_dbfs` is the RMS of the crowd between points (it hushes by
    `crowd_hush_db` during play); each match draws its own crowd level within
    +-`crowd_spread_db`. A reference hit (flat, 30 m/s, near player) peaks `hit_over_crowd_db`
    above the crowd RMS, every hit varies by `hit_sd_db`, the far player's by
    `far_attenuation_db` less, and a fraction `faint_hit_fraction` of hits is another
    `faint_hit_db` down (a mishit, or one the crowd's noise buries; a broadcast microphone
    hears nearly all). Bounces sit `bounce_db` above their own level (`bounce_sound` is
    already about 8 dB under a hit);
    squeaks come at `squeak_rate_hz` during play. Applause peaks near `applause_dbfs` RMS,
    commentary talks at `commentary_dbfs` RMS (6 dB lower over play, which it talks over in a
    share `commentary_over_play` of points) and the umpire calls at `umpire_dbfs` peak (line
    calls 4 dB louder). `broadcast_lowpass_hz` is the codec's band limit.

    Timing: `offset_s` is a per-match constant added to every event-driven sound (positive =
    sound late), at most 0.5 s; `sound_delay` adds the travel time from the ball at a hit or
    bounce to `mic_position` (court frame, metres) at `speed_of_sound`. Keep both at their
    defaults for sound that starts within 1 ms of each event.

    `layers` picks what is mixed (a subset of `LAYERS`), e.g. `("hits",)` for a clean render.
    """

    crowd_dbfs: float = -41.0
    crowd_spread_db: float = 3.0
    crowd_hush_db: float = 4.0
    hit_over_crowd_db: float = 32.0
    hit_sd_db: float = 4.0
    far_attenuation_db: float = 5.0
    faint_hit_fraction: float = 0.03
    faint_hit_db: float = 10.0
    bounce_db: float = 0.0
    squeak_rate_hz: float = 0.25
    applause_dbfs: float = -27.0
    commentary_dbfs: float = -27.0
    commentary_over_play: float = 0.25
    umpire_dbfs: float = -25.0
    offset_s: float = 0.0
    sound_delay: bool = False
    mic_position: tuple[float, float, float] = (0.0, -14.5, 0.8)
    speed_of_sound: float = SPEED_OF_SOUND
    broadcast_lowpass_hz: float = 15500.0
    layers: tuple[str, ...] = LAYERS

    def __post_init__(self) -> None:
        for name in (
            "crowd_dbfs",
            "crowd_spread_db",
            "crowd_hush_db",
            "hit_over_crowd_db",
            "hit_sd_db",
            "far_attenuation_db",
            "faint_hit_db",
            "bounce_db",
            "applause_dbfs",
            "commentary_dbfs",
            "umpire_dbfs",
            "offset_s",
        ):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"AudioParams.{name} must be finite, got {getattr(self, name)}")
        for name in ("crowd_dbfs", "applause_dbfs", "commentary_dbfs", "umpire_dbfs"):
            if getattr(self, name) > 0:
                raise ValueError(f"AudioParams.{name} must be <= 0 dBFS, got {getattr(self, name)}")
        for name in ("crowd_spread_db", "crowd_hush_db", "hit_sd_db", "faint_hit_db"):
            if getattr(self, name) < 0:
                raise ValueError(f"AudioParams.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("faint_hit_fraction", "commentary_over_play"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"AudioParams.{name} must be in [0, 1], got {getattr(self, name)}")
        if not 0.0 <= self.squeak_rate_hz <= 10.0:
            raise ValueError(
                f"AudioParams.squeak_rate_hz must be in [0, 10], got {self.squeak_rate_hz}"
            )
        if abs(self.offset_s) > 0.5:
            raise ValueError(f"AudioParams.offset_s must be within +-0.5 s, got {self.offset_s}")
        mic = np.asarray(self.mic_position, dtype=np.float64)
        if mic.shape != (3,) or not np.all(np.isfinite(mic)):
            raise ValueError(
                f"AudioParams.mic_position must be 3 finite numbers, got {self.mic_position}"
            )
        _check_positive("AudioParams.speed_of_sound", self.speed_of_sound)
        _check_positive("AudioParams.broadcast_lowpass_hz", self.broadcast_lowpass_hz)
        unknown = set(self.layers) - set(LAYERS)
        if unknown:
            raise ValueError(f"AudioParams.layers has unknown {sorted(unknown)}; known: {LAYERS}")


@dataclass(frozen=True)
class PlayerTimbre:
    """The sound of one player's racket: string-bed and frame modes and the ball's thump.

    `mode_hz`, `mode_decay_s` and `mode_gain` are matching tuples (the modes ring at 500 Hz-2
    kHz for a few ms); `transient_hz` is the low-pass cut-off of the impact click and
    `thump_hz` the ball's own low resonance.
    """

    mode_hz: tuple[float, ...] = (560.0, 1100.0, 1750.0)
    mode_decay_s: tuple[float, ...] = (0.004, 0.003, 0.002)
    mode_gain: tuple[float, ...] = (1.0, 0.5, 0.3)
    transient_hz: float = 8000.0
    thump_hz: float = 330.0

    def __post_init__(self) -> None:
        n = len(self.mode_hz)
        if n == 0 or len(self.mode_decay_s) != n or len(self.mode_gain) != n:
            raise ValueError(
                "PlayerTimbre.mode_hz, mode_decay_s and mode_gain must be non-empty and of "
                f"equal length, got {len(self.mode_hz)}, {len(self.mode_decay_s)}, "
                f"{len(self.mode_gain)}"
            )
        for name in ("mode_hz", "mode_decay_s", "mode_gain"):
            values = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all(np.isfinite(values)) or np.any(values <= 0):
                raise ValueError(f"PlayerTimbre.{name} must be positive and finite, got {values}")
        _check_positive("PlayerTimbre.transient_hz", self.transient_hz)
        _check_positive("PlayerTimbre.thump_hz", self.thump_hz)

    @classmethod
    def sample(cls, rng: np.random.Generator) -> PlayerTimbre:
        """A random racket: string bed 470-680 Hz, frame modes up to 2.1 kHz."""
        string_hz = rng.uniform(470.0, 680.0)
        return cls(
            mode_hz=(string_hz, rng.uniform(950.0, 1350.0), rng.uniform(1500.0, 2100.0)),
            mode_decay_s=(
                rng.uniform(0.0025, 0.0055),
                rng.uniform(0.0018, 0.004),
                rng.uniform(0.0012, 0.003),
            ),
            mode_gain=(1.0, rng.uniform(0.3, 0.7), rng.uniform(0.15, 0.45)),
            transient_hz=rng.uniform(3000.0, 8000.0),
            thump_hz=rng.uniform(250.0, 420.0),
        )


# ----------------------------------------------------------------------------------------------
# Elementary sounds: mono, onset at index 0
# ----------------------------------------------------------------------------------------------


def _decaying_noise(rng, n: int, tau_s: float, sample_rate: int) -> np.ndarray:
    t = np.arange(n) / sample_rate
    return rng.standard_normal(n) * np.exp(-t / tau_s)


def _contact_noise(
    rng: np.random.Generator, n: int, rise_s: float, tau_s: float, sample_rate: int
) -> np.ndarray:
    """Noise that builds up over `rise_s` (the ball on the strings or the court, 1-5 ms) and
    then decays with time constant `tau_s`: `(n,)`, unit peak. Real broadcast hits rise some
    20 dB over 2-8 ms, not within a sample: in the shared ATP clips the energy of the 1 ms
    after a hit's onset is only 11-13 dB (median) over that of the 5 ms before it."""
    t = np.arange(n) / sample_rate
    x = rng.standard_normal(n) * np.exp(-np.maximum(t - rise_s, 0.0) / tau_s)
    x *= _build_up(rise_s, n, sample_rate)
    return x / (np.max(np.abs(x)) + 1e-12)


def _build_up(rise_s: float, n: int, sample_rate: int) -> np.ndarray:
    """1 - exp(-3 t / rise_s): `(n,)`, 95 % of the way up after `rise_s`. It leaves zero at
    once (a tenth of the way up within 4 % of `rise_s`), so a sound still starts at its event
    time to well under a millisecond, however slowly it builds."""
    return -np.expm1(-3.0 * np.arange(n) / (rise_s * sample_rate))


def _room_answer(
    rng: np.random.Generator, direct: np.ndarray, sample_rate: int, decay_s: float
) -> np.ndarray:
    """What a stadium adds to a sound `direct` `(n,)`: `(n,)`.

    A few early reflections (the court, the stands, the umpire's chair: 3-40 ms later, 8-18
    dB down, duller than the direct sound) and a diffuse tail of decaying noise (`decay_s`
    time constant) over 300 Hz-8 kHz, some 20 dB under the peak. On the real broadcasts a
    hit stays above the crowd for 20-200 ms (median 70 ms at 3-9 kHz), though it falls 20
    dB within about 10 ms: the direct sound is short, the room is not.
    """
    n = len(direct)
    out = np.zeros(n)
    for _ in range(int(rng.integers(2, 6))):
        delay = int(rng.uniform(0.003, 0.04) * sample_rate)
        if delay < n:
            echo = _filter(direct[: n - delay], "lowpass", rng.uniform(2500.0, 9000.0), sample_rate)
            out[delay:] += _db(rng.uniform(-18.0, -8.0)) * echo
    tail = _decaying_noise(rng, n, decay_s, sample_rate)
    tail = _filter(tail, "bandpass", (300.0, rng.uniform(2500.0, 6000.0)), sample_rate)
    tail *= _attack(int(rng.uniform(0.002, 0.008) * sample_rate), n)
    peak = np.max(np.abs(direct)) + 1e-12
    tail *= peak * _db(rng.uniform(-26.0, -17.0)) / (np.max(np.abs(tail)) + 1e-12)
    return out + tail


def hit_sound(
    rng: np.random.Generator,
    sample_rate: int = SAMPLE_RATE,
    speed: float = REFERENCE_HIT_SPEED,
    shot: str = "flat",
    timbre: PlayerTimbre | None = None,
) -> np.ndarray:
    """One racket hit as a broadcast microphone hears it, starting at index 0: `(n,)` float32,
    0.25 s long.

    A sharp broadband click (the impact, under a millisecond, reaching up to 5-15 kHz) over
    the damped string and frame modes of `timbre` and the ball's low thump, followed by the
    stadium's reflections and tail (`_room_answer`). Faster and flatter shots are louder and
    brighter. A flat 30 m/s hit peaks at 1.0; others scale from there.
    """
    sample_rate = _check_sample_rate(sample_rate)
    speed = _check_positive("speed", speed)
    if shot not in _SHOT_PROFILES:
        raise ValueError(f"shot must be one of {SHOTS}, got {shot!r}")
    timbre = timbre if timbre is not None else PlayerTimbre.sample(rng)
    gain_db, brightness, ring = _SHOT_PROFILES[shot]
    speed_ratio = speed / REFERENCE_HIT_SPEED
    n = int(0.25 * sample_rate)
    t = np.arange(n) / sample_rate

    click_hz = timbre.transient_hz * brightness * np.clip(speed_ratio, 0.5, 2.0) ** 0.4
    rise_s = rng.uniform(0.001, 0.008)
    click = _contact_noise(rng, n, rise_s, rng.uniform(0.0005, 0.0014), sample_rate)
    click = _filter(
        _filter(click, "lowpass", click_hz, sample_rate), "highpass", 150.0, sample_rate
    )
    click /= np.max(np.abs(click[: int(rise_s * sample_rate) + int(0.003 * sample_rate)])) + 1e-12

    # The strings, frame and ball ring down from when the ball leaves the strings.
    after = np.maximum(t - rise_s, 0.0)
    modes = np.zeros(n)
    for hz, tau, g in zip(timbre.mode_hz, timbre.mode_decay_s, timbre.mode_gain, strict=True):
        f = hz * rng.uniform(0.97, 1.03)
        modes += (
            g
            * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
            * np.exp(-after / (tau * ring))
        )
    modes /= np.max(np.abs(modes)) + 1e-12

    thump_tau = rng.uniform(0.0015, 0.003)
    thump = np.sin(2 * np.pi * timbre.thump_hz * rng.uniform(0.95, 1.05) * t) * np.exp(
        -after / thump_tau
    )

    # The ball's own "pock": its shell buckling and springing back on the strings, a burst at
    # 0.8-2.5 kHz. Over their first 20 ms the marked real hits stand 14 dB over the crowd at
    # 0.8-2.2 kHz, between the strings' band and the click's (`hit_band_levels`); the
    # strings and click alone left the middle 8-10 dB under both.
    pop_hz = rng.uniform(900.0, 1800.0)
    pop = _contact_noise(rng, n, rise_s, rng.uniform(0.001, 0.003), sample_rate)
    pop = _filter(pop, "bandpass", (pop_hz / 1.6, pop_hz * 1.6), sample_rate)
    pop /= np.max(np.abs(pop)) + 1e-12

    brush = 0.0
    if shot in ("topspin", "slice"):
        # The strings brushing up or under the ball: a little longer, hissier contact.
        brush = 0.25 * _filter(
            _decaying_noise(rng, n, 0.003, sample_rate), "bandpass", (1500.0, 6000.0), sample_rate
        )

    direct = (
        rng.uniform(0.35, 0.7) * click
        + rng.uniform(0.6, 1.0) * modes
        + rng.uniform(0.5, 0.9) * thump
        + rng.uniform(0.9, 2.1) * pop
        + brush
    )
    direct *= _build_up(rise_s, n, sample_rate)
    x = direct + _room_answer(rng, direct, sample_rate, rng.uniform(0.015, 0.06))
    x *= _attack(int(0.02 * sample_rate), n)[::-1]  # the tail fades out instead of stopping
    x /= np.max(np.abs(x)) + 1e-12
    level_db = gain_db + 14.0 * math.log10(speed_ratio)
    return (x * _db(level_db)).astype(np.float32)


def bounce_sound(
    rng: np.random.Generator,
    sample_rate: int = SAMPLE_RATE,
    speed: float = 15.0,
    brightness: float = 1.0,
) -> np.ndarray:
    """One ball bounce on the court, starting at index 0: `(n,)` float32, 0.12 s long.

    The ball slapping the court: a click as sharp as a hit's (near a microphone a bounce on
    the real broadcasts is as bright as a hit), a low-passed thud and the ball's own 150-400
    Hz ring, with the room's answer; no string or frame modes, which is what a hit has and a
    bounce has not. `brightness` in (0, 1] scales the click's cut-off (distant bounces are
    duller). Softer than a hit: a 15 m/s bounce peaks about 8 dB below a reference hit.
    """
    sample_rate = _check_sample_rate(sample_rate)
    speed = _check_positive("speed", speed)
    if not (math.isfinite(brightness) and 0.0 < brightness <= 1.0):
        raise ValueError(f"brightness must be in (0, 1], got {brightness}")
    n = int(0.12 * sample_rate)
    t = np.arange(n) / sample_rate
    rise_s = rng.uniform(0.0008, 0.004)
    click = _contact_noise(rng, n, rise_s, rng.uniform(0.0003, 0.0008), sample_rate)
    click = _filter(click, "lowpass", brightness * rng.uniform(5000.0, 12000.0), sample_rate)
    click = _filter(click, "highpass", 200.0, sample_rate)
    click /= np.max(np.abs(click)) + 1e-12
    thud = _decaying_noise(rng, n, rng.uniform(0.0008, 0.0016), sample_rate)
    thud = _filter(thud, "lowpass", rng.uniform(900.0, 1600.0), sample_rate, order=4)
    thud /= np.max(np.abs(thud)) + 1e-12
    ring = np.sin(2 * np.pi * rng.uniform(150.0, 400.0) * t) * np.exp(
        -t / rng.uniform(0.002, 0.004)
    )
    direct = (
        rng.uniform(0.6, 1.3) * click + rng.uniform(0.6, 1.0) * thud + rng.uniform(0.3, 0.6) * ring
    )
    direct *= _build_up(rise_s, n, sample_rate)
    x = direct + _room_answer(rng, direct, sample_rate, rng.uniform(0.008, 0.03))
    x *= _attack(int(0.015 * sample_rate), n)[::-1]
    x /= np.max(np.abs(x)) + 1e-12
    level_db = -8.0 + 12.0 * math.log10(speed / 15.0) + rng.normal(0.0, 1.5)
    return (x * _db(level_db)).astype(np.float32)


def squeak_sound(rng: np.random.Generator, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """A tyre or shoe squeak on the court surface: `(n,)` float32, 40-160 ms, peak about 0.2.

    A wobbling 1-3 kHz tone with a few harmonics and a rough edge.
    """
    sample_rate = _check_sample_rate(sample_rate)
    n = int(rng.uniform(0.04, 0.16) * sample_rate)
    t = np.arange(n) / sample_rate
    f0 = rng.uniform(900.0, 2800.0) * (1 + rng.uniform(-0.25, 0.25) * t / t[-1])
    f0 = f0 * (1 + 0.03 * np.sin(2 * np.pi * rng.uniform(20, 60) * t))
    phase = 2 * np.pi * np.cumsum(f0) / sample_rate
    x = sum((0.6**k) * np.sin((k + 1) * phase) for k in range(4))
    x = x + 0.2 * rng.standard_normal(n)
    x *= np.hanning(n) ** 0.5
    x /= np.max(np.abs(x)) + 1e-12
    return (0.2 * x).astype(np.float32)


def _clap_kernels(rng: np.random.Generator, k: int, sample_rate: int) -> list[np.ndarray]:
    """`k` different hand claps: short noise bursts centred 0.8-2.8 kHz, unit peak."""
    n = int(0.03 * sample_rate)
    kernels = []
    for _ in range(k):
        centre = rng.uniform(800.0, 2800.0)
        x = _decaying_noise(rng, n, rng.uniform(0.002, 0.006), sample_rate)
        x = _filter(x, "bandpass", (centre / 1.8, centre * 1.8), sample_rate)
        x *= _attack(int(0.0004 * sample_rate), n)
        kernels.append(x / (np.max(np.abs(x)) + 1e-12))
    return kernels


def applause(
    rng: np.random.Generator,
    duration_s: float,
    sample_rate: int = SAMPLE_RATE,
    n_clappers: int = 60,
    swell: bool = True,
) -> np.ndarray:
    """Many people clapping at random: `(n, 2)` float32, RMS about 0.1 at full swell.

    Each of a few clap sounds is driven by its own Poisson train (about 4 claps a second per
    clapper, random strengths) in each channel. With `swell` the clapping rises over a few
    tenths of a second and dies away by `duration_s` (2-5 s after a point, typically);
    without it the clapping is steady (for clips cut from the middle of an ovation).
    """
    sample_rate = _check_sample_rate(sample_rate)
    duration_s = _check_positive("duration_s", duration_s)
    if n_clappers < 1:
        raise ValueError(f"n_clappers must be >= 1, got {n_clappers}")
    n = int(round(duration_s * sample_rate))
    t = np.arange(n) / sample_rate
    if swell:
        rise = rng.uniform(0.15, 0.45)
        envelope = (1 - np.exp(-t / rise)) * np.exp(-t / (0.3 * duration_s))
        envelope *= np.cos(0.5 * np.pi * np.clip((t - 0.8 * duration_s) / (0.2 * duration_s), 0, 1))
        envelope /= envelope.max() + 1e-12
    else:
        envelope = np.ones(n)
    kernels = _clap_kernels(rng, 8, sample_rate)
    # Claps as a Poisson process of rate n_clappers * 4 Hz * envelope: a Poisson count, then
    # times drawn from the envelope by inverse CDF (much cheaper than a draw per sample).
    cdf = np.cumsum(envelope)
    expected = n_clappers * 4.0 * cdf[-1] / sample_rate / len(kernels)
    out = np.zeros((n, 2))
    m = len(kernels[0])
    for kernel in kernels:
        for ch in range(2):
            count = rng.poisson(expected)
            at = np.searchsorted(cdf, rng.random(count) * cdf[-1])
            # Sparse: a few hundred claps, so adding them in place beats a convolution.
            index = (at[:, None] + np.arange(m)[None, :]).ravel()
            values = (rng.lognormal(0.0, 0.5, count)[:, None] * kernel[None, :]).ravel()
            out[:, ch] += np.bincount(index, weights=values, minlength=n + m)[:n]

    # The many distant clappers blur into a hiss under the distinct near claps.
    hiss = _filter(rng.standard_normal((n, 2)), "bandpass", (500.0, 5000.0), sample_rate)
    out += 0.6 * hiss * envelope[:, None] * np.sqrt(n_clappers / 60.0)
    full = out[envelope > 0.5] if np.any(envelope > 0.5) else out
    out *= 0.1 / (np.sqrt(np.mean(full**2)) + 1e-12)
    return out.astype(np.float32)


@dataclass(frozen=True)
class Voice:
    """A speaker: mean pitch `f0_hz`, formant scale (shorter vocal tracts are higher), the
    share of voiced sound `voicing` and syllables per second `rate_hz`."""

    f0_hz: float = 120.0
    formant_scale: float = 1.0
    voicing: float = 0.8
    rate_hz: float = 5.0

    def __post_init__(self) -> None:
        if not 60.0 <= self.f0_hz <= 400.0:
            raise ValueError(f"Voice.f0_hz must be in [60, 400], got {self.f0_hz}")
        if not 0.7 <= self.formant_scale <= 1.4:
            raise ValueError(f"Voice.formant_scale must be in [0.7, 1.4], got {self.formant_scale}")
        if not 0.0 <= self.voicing <= 1.0:
            raise ValueError(f"Voice.voicing must be in [0, 1], got {self.voicing}")
        if not 1.0 <= self.rate_hz <= 10.0:
            raise ValueError(f"Voice.rate_hz must be in [1, 10], got {self.rate_hz}")

    @classmethod
    def sample(cls, rng: np.random.Generator) -> Voice:
        """Mostly lower voices, as in most commentary boxes, some higher."""
        low = rng.random() < 0.7
        f0 = rng.uniform(95.0, 145.0) if low else rng.uniform(175.0, 240.0)
        scale = rng.uniform(0.95, 1.05) if low else rng.uniform(1.1, 1.2)
        return cls(f0, scale, rng.uniform(0.7, 0.9), rng.uniform(4.0, 6.0))


def _syllable(
    rng: np.random.Generator,
    voice: Voice,
    duration_s: float,
    f0_hz: float,
    sample_rate: int,
    consonant: bool,
    f0_end_hz: float | None = None,
) -> np.ndarray:
    """One syllable: a pitched pulse train plus breath through three vowel formants, with an
    optional fricative or plosive burst in front. Unit peak, `(n,)`."""
    n = max(int(duration_s * sample_rate), 16)
    f1, f2, f3 = _VOWELS[rng.integers(len(_VOWELS))] * voice.formant_scale
    end = f0_hz if f0_end_hz is None else f0_end_hz
    f0 = np.linspace(f0_hz, end, n) * (1 + 0.01 * rng.standard_normal(n).cumsum() / np.sqrt(n))
    cycles = np.floor(np.cumsum(f0) / sample_rate)
    pulses = np.diff(cycles, prepend=0.0)
    # One pole at 200 Hz: the glottal roll-off less the lips' lift, about -6 dB per octave.
    source = signal.lfilter([1.0], [1.0, -math.exp(-2 * math.pi * 200.0 / sample_rate)], pulses)
    source = voice.voicing * source / (np.std(source) + 1e-12)
    source += (1 - voice.voicing) * rng.standard_normal(n)
    vowel = np.zeros(n)
    for hz, gain, q in ((f1, 1.0, 5.0), (f2, 0.5, 8.0), (f3, 0.25, 10.0)):
        if hz < 0.45 * sample_rate:
            b, a = signal.iirpeak(hz, q, fs=sample_rate)
            vowel += gain * signal.lfilter(b, a, source)
    n_a, n_r = min(int(0.02 * sample_rate), n), min(int(0.04 * sample_rate), n)
    envelope = np.ones(n)
    envelope[:n_a] = np.linspace(0, 1, n_a)
    envelope[n - n_r :] *= np.linspace(1, 0, n_r)
    vowel *= envelope
    vowel /= np.max(np.abs(vowel)) + 1e-12
    if not consonant:
        return vowel
    if rng.random() < 0.5:  # a fricative: a hiss of 30-80 ms
        m = int(rng.uniform(0.03, 0.08) * sample_rate)
        band = (rng.uniform(2500.0, 4000.0), 8000.0)
        burst = _filter(rng.standard_normal(m), "bandpass", band, sample_rate) * np.hanning(m)
    else:  # a plosive: a click of 5-15 ms
        m = int(rng.uniform(0.005, 0.015) * sample_rate)
        burst = _filter(rng.standard_normal(m), "highpass", 1000.0, sample_rate)
        burst *= np.exp(-np.arange(m) / (0.3 * m))
    burst *= rng.uniform(0.2, 0.5) / (np.max(np.abs(burst)) + 1e-12)
    return np.concatenate([burst, vowel])


def speech_noise(
    rng: np.random.Generator,
    duration_s: float,
    sample_rate: int = SAMPLE_RATE,
    voice: Voice | None = None,
    pauses: bool = True,
) -> np.ndarray:
    """Commentary-like babble of one voice: `(n,)` float32, RMS about 0.1 while speaking.

    Phrases of 3-14 syllables at the voice's rhythm with a falling pitch line, separated by
    pauses of 0.25-1.2 s (`pauses=False` talks through). It has the spectra and rhythm of
    speech, no words.
    """
    sample_rate = _check_sample_rate(sample_rate)
    duration_s = _check_positive("duration_s", duration_s)
    voice = voice if voice is not None else Voice.sample(rng)
    n = int(round(duration_s * sample_rate))
    out = np.zeros(n)
    pos = int(rng.uniform(0.0, 0.15) * sample_rate) if pauses else 0
    while pos < n:
        n_syllables = int(rng.integers(3, 15))
        declination = rng.uniform(0.75, 0.95)
        for k in range(n_syllables):
            f0 = voice.f0_hz * (1 + (declination - 1) * k / n_syllables) * rng.uniform(0.9, 1.15)
            dur = float(np.clip(rng.gamma(6.0, 1.0 / (6.0 * voice.rate_hz)), 0.07, 0.45))
            syl = rng.uniform(0.5, 1.0) * _syllable(
                rng, voice, dur, f0, sample_rate, bool(rng.random() < 0.6)
            )
            m = min(len(syl), n - pos)
            out[pos : pos + m] += syl[:m]
            pos += len(syl) + int(rng.uniform(0.0, 0.04) * sample_rate)
            if pos >= n:
                break
        pos += int(rng.uniform(0.25, 1.2) * sample_rate) if pauses else 0
    spoken = np.abs(out) > 1e-4
    if np.any(spoken):
        out *= 0.1 / (np.sqrt(np.mean(out[spoken] ** 2)) + 1e-12)
    return out.astype(np.float32)


def umpire_call(
    rng: np.random.Generator,
    call: str,
    sample_rate: int = SAMPLE_RATE,
    voice: Voice | None = None,
) -> np.ndarray:
    """What the umpire says: `(n,)` float32, unit peak.

    `call` is "out" or "fault" (one loud syllable falling in pitch, as line calls are shouted),
    or a score text like "6-4 2-1 30-15": a short voiced tone sequence of as many syllables as
    the game score's words ("thir-ty fif-teen"), steady in pitch with a falling last syllable.
    """
    sample_rate = _check_sample_rate(sample_rate)
    if not isinstance(call, str) or not call.strip():
        raise ValueError(f"call must be 'out', 'fault' or a score text, got {call!r}")
    voice = voice if voice is not None else Voice(f0_hz=rng.uniform(110.0, 210.0), voicing=0.95)
    if call in ("out", "fault"):
        f0 = voice.f0_hz * 1.6
        dur = 0.3 if call == "out" else 0.42
        syl = _syllable(rng, voice, dur, f0, sample_rate, call == "fault", f0_end_hz=0.8 * f0)
        return (syl / (np.max(np.abs(syl)) + 1e-12)).astype(np.float32)
    words = [_SCORE_SYLLABLES.get(token.upper(), 2) for token in call.split()[-1].split("-")]
    parts = []
    for w, n_syllables in enumerate(words):
        for k in range(n_syllables):
            last = w == len(words) - 1 and k == n_syllables - 1
            f0 = voice.f0_hz * (1.1 if w == 0 and k == 0 else 1.0)
            dur = rng.uniform(0.16, 0.26) * (1.5 if last else 1.0)
            end = 0.8 * f0 if last else f0
            consonant = bool(rng.random() < 0.4)
            parts.append(_syllable(rng, voice, dur, f0, sample_rate, consonant, f0_end_hz=end))
            parts.append(np.zeros(int(rng.uniform(0.01, 0.04) * sample_rate)))
        parts.append(np.zeros(int(rng.uniform(0.05, 0.12) * sample_rate)))
    x = np.concatenate(parts)
    return (x / (np.max(np.abs(x)) + 1e-12)).astype(np.float32)


def crowd_ambience(
    rng: np.random.Generator,
    duration_s: float,
    sample_rate: int = SAMPLE_RATE,
    hush_spans: Iterable[tuple[float, float]] = (),
    hush_db: float = 4.0,
) -> np.ndarray:
    """A stadium's ambience: `(n, 2)` float32 at RMS 0.1 overall.

    Broadband noise tilted like a large room, a low rumble, and the murmur of many distant
    conversations (speech-band noise with a syllable-rate flutter), drifting slowly in level.
    During `hush_spans` (seconds; points in play) the crowd drops by `hush_db`, easing in and
    out over half a second.
    """
    sample_rate = _check_sample_rate(sample_rate)
    duration_s = _check_positive("duration_s", duration_s)
    if not math.isfinite(hush_db) or hush_db < 0:
        raise ValueError(f"hush_db must be >= 0 and finite, got {hush_db}")
    n = int(round(duration_s * sample_rate))

    def band(kind: str, hz, order: int = 2) -> np.ndarray:
        # Single-precision filtering halves the memory traffic; these poles (70 Hz and up at
        # 48 kHz) sit far enough inside the unit circle for float32 sections to stay stable.
        sos = _sos(kind, hz, sample_rate, order).astype(np.float32)
        # Uniform white noise: filtered, it is as Gaussian as Gaussian noise, at a tenth of
        # the cost of drawing normals.
        white = rng.random((2, n), dtype=np.float32) - np.float32(0.5)
        # Unit variance from the filter's noise gain (uniform noise has variance 1/12): a
        # second's impulse response costs nothing next to a pass over the whole track.
        impulse = np.zeros(sample_rate)
        impulse[0] = 1.0
        std = math.sqrt(np.sum(signal.sosfilt(sos.astype(np.float64), impulse) ** 2) / 12.0)
        return signal.sosfilt(sos, white, axis=-1) * np.float32(1.0 / std)

    def gain(level_db: np.ndarray) -> np.ndarray:
        return np.exp(level_db * np.float32(math.log(10.0) / 20.0))

    # Shaped on the shared real broadcasts: flat from about 150 Hz to 1.5 kHz, falling some
    # 12 dB per octave either side; the rumble of the venue varies from match to match.
    mix = band("bandpass", (150.0, 1600.0))
    mix += np.float32(_db(rng.uniform(-14.0, -6.0))) * band("bandpass", (70.0, 220.0))
    murmur = band("bandpass", (220.0, 2200.0))
    for ch in range(2):
        murmur[ch] *= np.abs(1.0 + 0.6 * _smooth_random(rng, n, sample_rate, 5.0))
    mix += np.float32(_db(rng.uniform(-6.0, 0.0))) * murmur
    del murmur
    hush = np.zeros(n, dtype=np.float32)
    ease = int(0.5 * sample_rate)
    for t0, t1 in hush_spans:
        # Down over the half second from t0, back up over the half second after t1.
        a, b = int(round(t0 * sample_rate)), int(round(t1 * sample_rate)) + ease
        lo, hi = max(a, 0), min(b, n)
        if hi > lo:
            k = np.arange(lo, hi)
            depth = np.minimum(np.clip((k - a) / ease, 0, 1), np.clip((b - k) / ease, 0, 1))
            hush[lo:hi] = np.maximum(hush[lo:hi], depth)
    mix *= gain(2.0 * _smooth_random(rng, n, sample_rate, 0.1) - np.float32(hush_db) * hush)
    # The RMS of every 7th sample is as good an estimate as all of them, at a seventh the cost.
    rms = np.sqrt(np.mean(np.square(mix[:, ::7], dtype=np.float64)))
    mix *= np.float32(0.1 / (rms + 1e-12))
    return np.ascontiguousarray(mix.T)


# ----------------------------------------------------------------------------------------------
# The match track
# ----------------------------------------------------------------------------------------------


def _stereo(x: np.ndarray, pan: float) -> np.ndarray:
    """Constant-power pan of `(n,)` to `(n, 2)`, pan in [-1 (left), 1 (right)]."""
    angle = (np.clip(pan, -1.0, 1.0) + 1.0) * np.pi / 4.0
    return np.stack([x * np.cos(angle), x * np.sin(angle)], axis=1)


def _add(out: np.ndarray, start: int, sound: np.ndarray) -> None:
    """Adds `sound` (`(m,)` or `(m, 2)`) into `out` `(N, 2)` from sample `start`, clipped."""
    sound = sound if sound.ndim == 2 else np.stack([sound, sound], axis=1)
    lo, hi = max(start, 0), min(start + len(sound), len(out))
    if hi > lo:
        out[lo:hi] += sound[lo - start : hi - start]


def event_audio_times(events, params: AudioParams | None = None) -> np.ndarray:
    """When each event is heard: `t` plus the offset and (optional) sound travel time, `(E,)`."""
    params = params if params is not None else AudioParams()
    t = np.asarray(events["t"], dtype=np.float64) + params.offset_s
    if params.sound_delay:
        xyz = np.stack([np.asarray(events[c], dtype=np.float64) for c in ("x", "y", "z")], axis=1)
        dist = np.linalg.norm(xyz - np.asarray(params.mic_position), axis=1)
        t = t + np.where(np.isfinite(dist), dist, 0.0) / params.speed_of_sound
    return t


def _player_identities(script: Any, events) -> np.ndarray:
    """Which of the two players (0 or 1) made each event: the near player is index 0 until a
    changeover swaps ends, so the sides are mapped back to people by the changeovers seen."""
    ends = sorted(float(t1) for _, t1 in getattr(script, "changeovers", ()) or ())
    t = np.asarray(events["t"], dtype=np.float64)
    swaps = np.searchsorted(np.asarray(ends), t, side="right") % 2
    is_far = (np.asarray(events["player"]) == "far").astype(int)
    return is_far ^ swaps


def _check_script(script: Any) -> None:
    for name in ("events", "points"):
        if not hasattr(script, name):
            raise ValueError(f"script has no {name!r} table")
    missing = {"kind", "t", "player", "speed", "shot", "point_id", "x", "y", "z"} - set(
        script.events.columns
    )
    if missing:
        raise ValueError(f"script.events lacks columns {sorted(missing)}")
    missing = {"point_id", "t_start", "t_end", "reason", "score"} - set(script.points.columns)
    if missing:
        raise ValueError(f"script.points lacks columns {sorted(missing)}")
    t = np.asarray(script.events["t"], dtype=np.float64)
    if not np.all(np.isfinite(t)):
        raise ValueError("script.events.t must be finite")


def _hit_level_db(
    rng: np.random.Generator, params: AudioParams, crowd_db: float, far: bool, sound: np.ndarray
) -> float:
    """The gain (dB) that puts one `hit_sound` into a track whose crowd is at `crowd_db`.

    The one level model of hits, shared by the match track and the training clips: the
    reference hit `hit_over_crowd_db` over the crowd, spread by `hit_sd_db`, the far player
    `far_attenuation_db` down, a few faint ones, and no peak above the broadcast's ceiling.
    """
    level = crowd_db + params.hit_over_crowd_db + rng.normal(0.0, params.hit_sd_db)
    level -= params.far_attenuation_db if far else 0.0
    if rng.random() < params.faint_hit_fraction:
        level -= params.faint_hit_db * rng.uniform(0.8, 1.2)
    # Broadcast mixes ride the hits below full scale (the real clips peak near -6 dBFS).
    peak_db = 20.0 * math.log10(float(np.max(np.abs(sound))) + 1e-12)
    return min(level, HIT_PEAK_CEILING_DBFS - peak_db)


def _bounce(
    rng: np.random.Generator, params: AudioParams, crowd_db: float, far: bool, speed: float, sr: int
) -> np.ndarray:
    """One bounce at its level in a track whose crowd is at `crowd_db`: `(n,)` (the bounce
    model shared by the match track and the training clips). Bounces on the far half are
    quieter and duller; near ones are as bright as hits."""
    brightness = rng.uniform(0.3, 0.7) if far else rng.uniform(0.7, 1.0)
    level = crowd_db + params.hit_over_crowd_db + params.bounce_db
    level += rng.normal(0.0, params.hit_sd_db) - (params.far_attenuation_db if far else 0.0)
    return bounce_sound(rng, sr, speed, brightness) * _db(level)


def _render_hits(script, n, sr, rng, params, crowd_db) -> np.ndarray:
    out = np.zeros((n, 2), dtype=np.float32)
    events = script.events
    hits = events[events["kind"] == "hit"]
    if len(hits) == 0:
        return out
    timbres = [PlayerTimbre.sample(rng), PlayerTimbre.sample(rng)]
    who = _player_identities(script, hits)
    times = event_audio_times(hits, params)
    for (_, row), person, t in zip(hits.iterrows(), who, times, strict=True):
        speed = float(row["speed"]) if np.isfinite(row["speed"]) and row["speed"] > 0 else 25.0
        shot = row["shot"] if row["shot"] in _SHOT_PROFILES else ""
        sound = hit_sound(rng, sr, speed, shot, timbres[person])
        level = _hit_level_db(rng, params, crowd_db, row["player"] == "far", sound)
        pan = 0.6 * float(np.nan_to_num(row["x"])) / 5.5
        _add(out, int(round(t * sr)), _stereo(sound * _db(level), pan))
    return out


def _render_bounces(script, n, sr, rng, params, crowd_db) -> np.ndarray:
    out = np.zeros((n, 2), dtype=np.float32)
    events = script.events
    bounces = events[events["kind"] == "bounce"]
    for (_, row), t in zip(bounces.iterrows(), event_audio_times(bounces, params), strict=True):
        speed = float(row["speed"]) if np.isfinite(row["speed"]) and row["speed"] > 0 else 15.0
        far = float(np.nan_to_num(row["y"])) > 0
        pan = 0.6 * float(np.nan_to_num(row["x"])) / 5.5
        _add(out, int(round(t * sr)), _stereo(_bounce(rng, params, crowd_db, far, speed, sr), pan))
    return out


def _play_spans(script) -> list[tuple[float, float]]:
    return [
        (float(a), float(b))
        for a, b in zip(script.points["t_start"], script.points["t_end"], strict=True)
    ]


def _render_squeaks(script, n, sr, rng, params, crowd_db) -> np.ndarray:
    out = np.zeros((n, 2), dtype=np.float32)
    for t0, t1 in _play_spans(script):
        count = rng.poisson(params.squeak_rate_hz * max(t1 - t0, 0.0))
        for t in rng.uniform(t0, t1, count) + params.offset_s:
            level = crowd_db + rng.uniform(8.0, 22.0)
            _add(
                out,
                int(round(t * sr)),
                _stereo(squeak_sound(rng, sr) / 0.2 * _db(level), rng.uniform(-0.6, 0.6)),
            )
    return out


def _render_crowd(script, n, sr, rng, params, crowd_db) -> np.ndarray:
    spans = [(a + params.offset_s, b + params.offset_s) for a, b in _play_spans(script)]
    x = crowd_ambience(rng, n / sr, sr, hush_spans=spans, hush_db=params.crowd_hush_db)
    return x * np.float32(_db(crowd_db) / 0.1)


# How loudly the crowd applauds each way of ending a point (relative).
_APPLAUSE_DB = {
    "winner": 0.0,
    "error": -4.0,
    "double_bounce": -1.0,
    "net": -4.0,
    "out": -3.0,
    "double_fault": -7.0,
}


def _render_applause(script, n, sr, rng, params, crowd_db) -> np.ndarray:
    out = np.zeros((n, 2), dtype=np.float32)
    for _, point in script.points.iterrows():
        t = float(point["t_end"]) + params.offset_s + rng.uniform(0.1, 0.4)
        clap = applause(rng, rng.uniform(2.0, 5.0), sr, n_clappers=int(rng.integers(30, 150)))
        level = (
            params.applause_dbfs
            + _APPLAUSE_DB.get(str(point["reason"]), -3.0)
            + rng.normal(0.0, 2.0)
        )
        _add(out, int(round(t * sr)), clap * np.float32(_db(level) / 0.1))
    return out


def _talk_spans(script, duration_s, rng, params) -> list[tuple[float, float, float]]:
    """(start, end, gain dB) of commentary: most breaks between points, sometimes over play."""
    points = script.points.sort_values("t_start")
    starts = [float(s) for s in points["t_start"]] + [duration_s + 2.0]
    ends = [0.0] + [float(e) for e in points["t_end"]]
    spans = []
    for gap_start, gap_end in zip(ends, starts, strict=True):
        a = gap_start + rng.uniform(1.0, 2.5) if gap_start > 0 else rng.uniform(0.3, 1.0)
        b = min(gap_end - 0.4, duration_s)
        if b - a > 0.6 and rng.random() < 0.85:
            spans.append((a, b, 0.0))
    for t0, t1 in _play_spans(script):
        if t1 - t0 > 1.5 and rng.random() < params.commentary_over_play:
            a = rng.uniform(t0, t1 - 1.0)
            spans.append((a, min(a + rng.uniform(1.0, 3.0), t1), -6.0))
    return spans


def _render_commentary(script, n, sr, rng, params, crowd_db) -> np.ndarray:
    out = np.zeros((n, 2), dtype=np.float32)
    voices = [Voice.sample(rng) for _ in range(int(rng.integers(1, 3)))]
    pans = rng.uniform(-0.15, 0.15, len(voices))
    for a, b, gain_db in _talk_spans(script, n / sr, rng, params):
        k = int(rng.integers(len(voices)))
        speech = speech_noise(rng, b - a, sr, voices[k])
        level = params.commentary_dbfs + gain_db + rng.normal(0.0, 1.5)
        _add(
            out, int(round((a + params.offset_s) * sr)), _stereo(speech * _db(level) / 0.1, pans[k])
        )
    return out


def _umpire_line_calls(script) -> list[tuple[float, str]]:
    """(time heard, "out" | "fault") for each bounce an umpire would call."""
    events = script.events
    calls = []
    for _, point in script.points.iterrows():
        mine = events[events["point_id"] == point["point_id"]].sort_values("t")
        serves = mine[(mine["kind"] == "hit") & (mine["shot"] == "serve")]
        if len(serves) >= 2:
            # The first serve missed: the bounce after it and before the second serve is a fault.
            t_first, t_second = float(serves["t"].iloc[0]), float(serves["t"].iloc[1])
            fault = mine[
                (mine["kind"] == "bounce") & (mine["t"] > t_first) & (mine["t"] < t_second)
            ]
            if len(fault):
                calls.append((float(fault["t"].iloc[0]), "fault"))
        if point["reason"] in ("out", "double_fault"):
            last = mine[(mine["kind"] == "bounce") & (mine["t"] <= float(point["t_end"]) + 0.5)]
            t = float(last["t"].iloc[-1]) if len(last) else float(point["t_end"])
            calls.append((t, "out" if point["reason"] == "out" else "fault"))
    return calls


def _render_umpire(script, n, sr, rng, params, crowd_db) -> np.ndarray:
    out = np.zeros((n, 2), dtype=np.float32)
    voice = Voice(
        f0_hz=rng.uniform(110.0, 210.0), formant_scale=rng.uniform(0.95, 1.15), voicing=0.95
    )
    pan = rng.uniform(-0.3, 0.3)
    for t, call in _umpire_line_calls(script):
        t_heard = t + params.offset_s + rng.uniform(0.15, 0.35)
        sound = umpire_call(rng, call, sr, voice) * _db(params.umpire_dbfs + 4.0)
        _add(out, int(round(t_heard * sr)), _stereo(sound, pan))
    for _, point in script.points.iterrows():
        score = str(point["score"]).strip()
        if not score:
            continue
        t_heard = float(point["t_end"]) + params.offset_s + rng.uniform(1.5, 3.0)
        _add(
            out,
            int(round(t_heard * sr)),
            _stereo(umpire_call(rng, score, sr, voice) * _db(params.umpire_dbfs), pan),
        )
    return out


_LAYER_RENDERERS = {
    "hits": _render_hits,
    "bounces": _render_bounces,
    "squeaks": _render_squeaks,
    "crowd": _render_crowd,
    "applause": _render_applause,
    "commentary": _render_commentary,
    "umpire": _render_umpire,
}


def _broadcast_chain(x: np.ndarray, sample_rate: int, lowpass_hz: float) -> np.ndarray:
    """What the broadcast does to the mix: the codec's band limit (the real clips stop sharply
    near 16 kHz) and a soft limiter that keeps every sample inside (-1, 1). `(N, 2)` float32
    in and out. (No rumble filter: the crowd, the only low source, is band-passed already.)"""
    y = x.astype(np.float32, copy=True)
    if lowpass_hz < 0.45 * sample_rate:
        # float32 sections are ample for poles this far from z = 1, at half the memory traffic.
        sos = _sos("lowpass", lowpass_hz, sample_rate, order=6).astype(np.float32)
        # A -200 dBFS offset: without it the filter state ringing down in the silence of a
        # sparse layer (hits only) reaches subnormal floats, which are a hundred times slower.
        # (DC, as the low-pass passes it: a Nyquist-rate dither meets its zeros at z = -1.)
        for ch in range(y.shape[1]):
            y[:, ch] = signal.sosfilt(sos, np.ascontiguousarray(y[:, ch]) + np.float32(1e-10))
    knee = np.float32(0.9)
    over = np.abs(y) > knee
    if np.any(over):
        a = np.abs(y[over])
        y[over] = np.sign(y[over]) * (knee + (1 - knee) * np.tanh((a - knee) / (1 - knee)))
    return y


def render_audio(
    script: Any,
    duration_s: float,
    sample_rate: int = SAMPLE_RATE,
    seed: int | np.random.Generator = 0,
    params: AudioParams | None = None,
) -> np.ndarray:
    """The match's broadcast sound: `(N, 2)` float32 in [-1, 1], N = round(duration_s * sr).

    `script` needs `events` (kind, t, player, speed, shot, point_id, x, y, z) and `points`
    (point_id, t_start, t_end, reason, score) as in `MatchScript`; `changeovers` is used when
    present to keep each player's racket sound across ends. Each hit's sound starts at sample
    round((t + offset) * sample_rate) (plus the travel delay where enabled); see
    `AudioParams`. Deterministic per seed; each layer has its own random stream.
    """
    sample_rate = _check_sample_rate(sample_rate)
    duration_s = _check_positive("duration_s", duration_s)
    params = params if params is not None else AudioParams()
    _check_script(script)
    n = int(round(duration_s * sample_rate))
    if isinstance(seed, np.random.Generator):
        entropy = int(seed.integers(2**63))
    else:
        _rng(seed)  # type check
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        entropy = int(seed)
    root = np.random.SeedSequence(entropy)
    match_rng, *layer_seeds = (np.random.default_rng(s) for s in root.spawn(1 + len(LAYERS)))
    crowd_db = params.crowd_dbfs + match_rng.uniform(
        -params.crowd_spread_db, params.crowd_spread_db
    )
    mix = np.zeros((n, 2), dtype=np.float32)
    for name, rng in zip(LAYERS, layer_seeds, strict=True):
        if name in params.layers:
            mix += _LAYER_RENDERERS[name](script, n, sample_rate, rng, params, crowd_db)
    return _broadcast_chain(mix, sample_rate, params.broadcast_lowpass_hz)


# ----------------------------------------------------------------------------------------------
# Measuring hit sounds (how the sounds above were tuned against real broadcasts)
# ----------------------------------------------------------------------------------------------

HIT_FEATURES = ("centroid_hz", "decay10_ms", "decay20_ms", "snr_db")
# The bands of `hit_band_levels`: the strings, the ball's pop, the click.
HIT_BANDS_HZ = ((300.0, 800.0), (800.0, 2200.0), (3000.0, 9000.0))


def _envelope_db(mono: np.ndarray, sample_rate: int) -> tuple[np.ndarray, int]:
    """Energy above 300 Hz (below it crowd rumble hides the click) per 1 ms, in dB: `(M,)`."""
    sos = _sos("highpass", 300.0, sample_rate, order=4)
    high = signal.sosfiltfilt(sos, np.asarray(mono, dtype=np.float64))
    hop = max(int(round(0.001 * sample_rate)), 1)
    m = len(high) // hop
    energy = np.mean(high[: m * hop].reshape(m, hop) ** 2, axis=1)
    return 10.0 * np.log10(energy + 1e-12), hop


def _check_mono(mono: np.ndarray) -> np.ndarray:
    mono = np.asarray(mono, dtype=np.float64)
    if mono.ndim != 1 or len(mono) == 0 or not np.all(np.isfinite(mono)):
        raise ValueError(f"mono must be a non-empty finite 1-D array, got shape {mono.shape}")
    return mono


def sharp_onsets(mono: np.ndarray, sample_rate: int, min_rise_db: float = 18.0) -> np.ndarray:
    """Times (s) where the 1 ms energy above 300 Hz jumps `min_rise_db` over its mean of the
    preceding 3-30 ms: the clear racket hits (and some bounces) of a broadcast, `(K,)`.

    At most one every 80 ms; the first 0.1 s and the last 0.15 s are left out.
    """
    mono = _check_mono(mono)
    sample_rate = _check_sample_rate(sample_rate)
    env, hop = _envelope_db(mono, sample_rate)
    csum = np.concatenate([[0.0], np.cumsum(env)])
    i = np.arange(len(env))
    lo, hi = np.clip(i - 30, 0, None), np.clip(i - 3, 1, None)
    before = (csum[hi] - csum[lo]) / np.maximum(hi - lo, 1)
    peaks, _ = signal.find_peaks(env - before, height=min_rise_db, distance=80)
    peaks = peaks[(peaks > 100) & (peaks < len(env) - 150)]
    return peaks * hop / sample_rate


def hit_features(mono: np.ndarray, sample_rate: int, times: Sequence[float]) -> np.ndarray:
    """What a hit sounds like at each of `times` (its onset, s): `(K, 4)` of HIT_FEATURES.

    - centroid_hz: spectral centroid of the 20 ms (Hann) from 2 ms before the envelope peak;
    - decay10_ms / decay20_ms: from the peak of the 1 ms envelope above 300 Hz until it falls
      10 / 20 dB, or to 3 dB over the median of the 300 ms before (NaN if not within 200 ms);
    - snr_db: the highest 5 ms energy within 5 ms of the peak over the median 5 ms energy of
      the half second before (ending 20 ms before the hit).
    """
    mono = _check_mono(mono)
    sample_rate = _check_sample_rate(sample_rate)
    times = np.atleast_1d(np.asarray(times, dtype=np.float64))
    if times.ndim != 1 or not np.all(np.isfinite(times)):
        raise ValueError("times must be a finite 1-D sequence of seconds")
    env, hop = _envelope_db(mono, sample_rate)
    n_win = int(0.02 * sample_rate)
    window = np.hanning(n_win)
    freqs = np.fft.rfftfreq(n_win, 1.0 / sample_rate)
    w5 = max(int(0.005 * sample_rate), 1)
    energy5 = np.convolve(mono**2, np.ones(w5) / w5, "valid")
    out = np.full((len(times), len(HIT_FEATURES)), np.nan)
    for k, t in enumerate(times):
        i0 = int(t * sample_rate / hop)
        if i0 < 40 or i0 + 210 > len(env):
            continue
        peak = i0 - 3 + int(np.argmax(env[i0 - 3 : i0 + 8]))
        floor = np.median(env[max(0, peak - 300) : peak - 10])
        after = env[peak : peak + 200]
        for col, drop in ((1, 10.0), (2, 20.0)):
            below = np.nonzero(after < max(env[peak] - drop, floor + 3.0))[0]
            out[k, col] = float(below[0]) * hop / sample_rate * 1000.0 if len(below) else np.nan
        s = peak * hop
        start = s - int(0.002 * sample_rate)
        seg = mono[start : start + n_win]
        if start >= 0 and len(seg) == n_win:
            power = np.abs(np.fft.rfft(seg * window)) ** 2
            keep = freqs > 50.0
            out[k, 0] = float(np.sum(freqs[keep] * power[keep]) / (np.sum(power[keep]) + 1e-30))
        back = energy5[max(0, s - int(0.5 * sample_rate)) : max(0, s - int(0.02 * sample_rate))]
        near = energy5[max(0, s - w5) : s + w5]
        if len(back) and len(near):
            out[k, 3] = float(10.0 * np.log10(near.max() / (np.median(back) + 1e-20) + 1e-20))
    return out


def hit_band_levels(
    mono: np.ndarray,
    sample_rate: int,
    times: Sequence[float],
    bands: Sequence[tuple[float, float]] = HIT_BANDS_HZ,
) -> np.ndarray:
    """How far a hit stands over what precedes it, per band: `(K, len(bands))` dB.

    Per band, the energy of the 20 ms from each of `times` (an onset, s) over the median
    energy of the 20 ms spans of the 300 ms before; NaN where the track does not hold that
    span. Per band and over 20 ms, because that is what the hit detector's log-mel features
    see (23 ms frames, per band over the window's floor): a 1 ms peak measures the click
    alone, and a full-band ratio is dominated by the crowd's low rumble, which the real
    broadcasts have more of than the renderer.
    """
    mono = _check_mono(mono)
    sample_rate = _check_sample_rate(sample_rate)
    times = np.atleast_1d(np.asarray(times, dtype=np.float64))
    if times.ndim != 1 or not np.all(np.isfinite(times)):
        raise ValueError("times must be a finite 1-D sequence of seconds")
    hop = max(int(round(0.001 * sample_rate)), 1)
    out = np.full((len(times), len(bands)), np.nan)
    for b, (lo, hi) in enumerate(bands):
        if not 0 < lo < hi < sample_rate / 2:
            raise ValueError(f"band {(lo, hi)} must be within (0, {sample_rate / 2}) Hz")
        y = signal.sosfiltfilt(_sos("bandpass", (lo, hi), sample_rate, order=4), mono)
        m = len(y) // hop
        energy = np.mean(y[: m * hop].reshape(m, hop) ** 2, axis=1)
        span = np.convolve(energy, np.ones(20) / 20, "valid")  # span[i]: the 20 ms from i
        for k, t in enumerate(times):
            i0 = int(round(t * sample_rate / hop))
            if i0 < 320 or i0 >= len(span):
                continue
            before = np.median(span[i0 - 320 : i0 - 20]) + 1e-14
            out[k, b] = float(10.0 * np.log10(span[i0] / before + 1e-14))
    return out


# ----------------------------------------------------------------------------------------------
# Labelled hit clips
# ----------------------------------------------------------------------------------------------


class HitClip(NamedTuple):
    """One labelled clip: its WAV path, "hit" or "none", and where the hit starts (s)."""

    path: Path
    label: str
    onset_s: float | None


def _clip_background(
    rng: np.random.Generator,
    kind: str,
    n: int,
    sample_rate: int,
    params: AudioParams,
    crowd_db: float,
) -> np.ndarray:
    """`(n, 2)` of a match track's non-event sound at its match level, as `render_audio`
    mixes it: "play" (the hushed crowd, now and then commentary over it), "crowd" (between
    points), "speech" (commentary between points), "applause" (after a point) or "silence"
    (a muted feed's faint hiss)."""
    dur = n / sample_rate
    if kind == "silence":
        hiss = _filter(rng.standard_normal(n), "lowpass", 4000.0, sample_rate)
        hiss *= _db(rng.uniform(-75.0, -60.0)) / (np.std(hiss) + 1e-12)
        return np.stack([hiss, hiss], axis=1)
    hush = [(-1.0, dur + 1.0)] if kind == "play" else []
    x = crowd_ambience(rng, dur, sample_rate, hush_spans=hush, hush_db=params.crowd_hush_db)
    x = x.astype(np.float64) * (_db(crowd_db) / 0.1)
    talk = kind == "speech" or (kind == "play" and rng.random() < params.commentary_over_play)
    if talk:
        # A window of a longer stretch of talk, one with more speech in it than most.
        long = speech_noise(rng, max(2.0, 4 * dur), sample_rate, pauses=False).astype(np.float64)
        csum = np.concatenate([[0.0], np.cumsum(long**2)])
        starts = np.arange(0, len(long) - n + 1, max(n // 8, 1))
        energy = csum[starts + n] - csum[starts]
        start = int(rng.choice(starts[energy >= np.median(energy)]))
        level = params.commentary_dbfs - (6.0 if kind == "play" else 0.0) + rng.normal(0.0, 1.5)
        x += (long[start : start + n] * (_db(level) / 0.1))[:, None]
    if kind == "applause":
        clap = applause(rng, dur, sample_rate, n_clappers=int(rng.integers(30, 150)), swell=False)
        level = params.applause_dbfs + rng.uniform(-7.0, 0.0) + rng.normal(0.0, 2.0)
        x += clap * (_db(level) / 0.1)
    return x


def _write_wav(path: Path, x: np.ndarray, sample_rate: int) -> None:
    peak = np.max(np.abs(x))
    x = x * (0.95 / peak) if peak > 0.95 else x
    tmp = path.with_name(path.name + ".tmp")
    sf.write(tmp, x.astype(np.float32), sample_rate, subtype="PCM_16", format="WAV")
    os.replace(tmp, path)


@dataclass(frozen=True)
class ClipVariety:
    """How much the training clips vary beyond the match track's own model.

    A detector trained only on the renderer's sounds learns the renderer, so every clip also
    goes through what a real broadcast does and the renderer may not: the AAC codec at a
    random `codec_kbps` bit rate (stereo, drawn per clip; the real clips are 128-196 kbps,
    the match writer's default is 128), whose pre-echo puts energy just before an attack.
    A share `smear_fraction` of hits and bounces has its attack smeared (a raised-cosine
    rise over `smear_ms`, then a short low-pass of the direct sound: real attacks rise some
    5-10 dB less steeply than the renderer's); a share `eq_fraction` of clips is coloured by
    random shelves and a peak of up to `eq_db`; every clip's level moves by `level_db`; and
    a share `loud_crowd_fraction` has a louder, unhushed crowd, `loud_crowd_db` up (the
    real clips' hits stand only 11-13 dB over their crowd). A share `long_tail_fraction` of
    hits and bounces rings on in a livelier stadium (the real hits stay 10-15 dB over the
    crowd for 150 ms and more, the renderer's for some 40 ms; this tail gets a few dB of
    that, and a louder one measured worse: see `_long_tail`), and a share `grunt_fraction`
    of hits has the player's grunt 0-100 ms after it (as many `none` clips have a lone one,
    so that a voice is no sign of a hit). Hits and non-hits get the same treatment, so none
    of it tells one from the other. A share `lead_in_fraction` of hits and bounces has
    sound rising over the 5-30 ms before the onset (many real hits do: the swing, the shoes,
    a coarser coding upstream), and a share `recode_fraction` of clips is coded twice (a
    contribution feed re-encoded for distribution). `ClipVariety.none()` switches it off.
    """

    codec_kbps: tuple[float, float] | None = (96.0, 192.0)
    smear_fraction: float = 0.5
    smear_ms: tuple[float, float] = (1.0, 8.0)
    eq_fraction: float = 0.7
    eq_db: float = 6.0
    level_db: tuple[float, float] = (-8.0, 4.0)
    loud_crowd_fraction: float = 0.35
    loud_crowd_db: tuple[float, float] = (6.0, 14.0)
    long_tail_fraction: float = 0.5
    grunt_fraction: float = 0.3
    # Off by default: with 0.4 and 0.3 (model m7 of issue 4) the real clips gained nothing
    # (2 of 10 verified hits either way) and the held-out matches lost (F1 0.889, not 0.921).
    lead_in_fraction: float = 0.0
    recode_fraction: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "smear_fraction",
            "eq_fraction",
            "loud_crowd_fraction",
            "long_tail_fraction",
            "grunt_fraction",
            "lead_in_fraction",
            "recode_fraction",
        ):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"ClipVariety.{name} must be in [0, 1], got {getattr(self, name)}")
        if not (math.isfinite(self.eq_db) and 0.0 <= self.eq_db <= 24.0):
            raise ValueError(f"ClipVariety.eq_db must be in [0, 24] dB, got {self.eq_db}")
        ranges = {
            "smear_ms": (self.smear_ms, 0.0, 50.0),
            "level_db": (self.level_db, -40.0, 20.0),
            "loud_crowd_db": (self.loud_crowd_db, 0.0, 40.0),
        }
        if self.codec_kbps is not None:
            ranges["codec_kbps"] = (self.codec_kbps, 32.0, 512.0)
        for name, (pair, lo, hi) in ranges.items():
            a = np.asarray(pair, dtype=np.float64)
            if a.shape != (2,) or not np.all(np.isfinite(a)) or not lo <= a[0] <= a[1] <= hi:
                raise ValueError(
                    f"ClipVariety.{name} must be (low, high) with {lo} <= low <= high <= {hi}, "
                    f"got {pair!r}"
                )

    @classmethod
    def none(cls) -> ClipVariety:
        """Clips exactly as the match track's model makes them (no codec, no extra variety)."""
        return cls(
            codec_kbps=None,
            smear_fraction=0.0,
            eq_fraction=0.0,
            level_db=(0.0, 0.0),
            loud_crowd_fraction=0.0,
            long_tail_fraction=0.0,
            grunt_fraction=0.0,
            lead_in_fraction=0.0,
            recode_fraction=0.0,
        )


def aac_bit_rate(kbps: float) -> int:
    """``kbps`` (a drawn bit rate, kbit/s) as the bit rate in bit/s an AAC encoder is set to:
    the nearest multiple of 8 kbit/s, the steps broadcasters' encoders are set in."""
    return int(round(float(kbps) / 8.0)) * 8000


def aac_round_trip(x: np.ndarray, sample_rate: int, bit_rate: int) -> np.ndarray:
    """`x` `(N, 2)` or `(N,)` float through an AAC encode and decode (PyAV, in memory, the
    codec the match writer and real broadcasts use): the same shape, float32, time-aligned
    (the MP4 container's edit list drops the encoder's priming samples)."""
    sample_rate = _check_sample_rate(sample_rate)
    if isinstance(bit_rate, bool) or not isinstance(bit_rate, int | np.integer):
        raise ValueError(f"bit_rate must be an int (bit/s), got {bit_rate!r}")
    if not 16000 <= bit_rate <= 512000:
        raise ValueError(f"bit_rate must be in [16000, 512000] bit/s, got {bit_rate}")
    arr = np.asarray(x, dtype=np.float32)
    mono = arr.ndim == 1
    stereo = np.stack([arr, arr], axis=1) if mono else arr
    if stereo.ndim != 2 or stereo.shape[1] != 2 or len(stereo) == 0:
        raise ValueError(f"x must be (N,) or (N, 2) with N > 0, got shape {arr.shape}")
    if not np.all(np.isfinite(stereo)):
        raise ValueError("x must be finite")
    buf = io.BytesIO()
    with av.open(buf, "w", format="mp4") as container:
        stream = container.add_stream("aac", rate=sample_rate, layout="stereo")
        stream.bit_rate = int(bit_rate)
        for pos in range(0, len(stereo), 1024):
            block = np.ascontiguousarray(stereo[pos : pos + 1024].T)
            frame = av.AudioFrame.from_ndarray(block, format="fltp", layout="stereo")
            frame.sample_rate, frame.pts = sample_rate, pos
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    buf.seek(0)
    with av.open(buf) as container:
        y = np.concatenate([f.to_ndarray() for f in container.decode(audio=0)], axis=1).T
    out = np.zeros_like(stereo)
    m = min(len(out), len(y))
    out[:m] = y[:m]
    return out[:, 0].copy() if mono else out


def _smear(rng: np.random.Generator, sound: np.ndarray, sr: int, smear_ms) -> np.ndarray:
    """A softer attack: a raised-cosine rise, and the first 20 ms (the direct sound, not the
    room's answer) low-passed a little, as a distant or off-axis microphone hears it."""
    rise = int(rng.uniform(*smear_ms) * 1e-3 * sr)
    y = sound * _attack(rise, len(sound))
    head = min(len(y), int(0.02 * sr))
    dull = _filter(y, "lowpass", rng.uniform(2500.0, 7000.0), sr)
    fade = np.ones(len(y))
    fade[:head] = 0.0
    fade[head : head + head] = np.linspace(0.0, 1.0, len(fade[head : head + head]))
    mix = rng.uniform(0.3, 1.0)
    return (1 - mix * (1 - fade)) * y + mix * (1 - fade) * dull


def _long_tail(rng: np.random.Generator, sound: np.ndarray, sr: int) -> np.ndarray:
    """`sound` `(n,)` with a livelier stadium's tail added (decaying noise, 40-200 ms time
    constant, its peak 10-22 dB under the sound's), lengthened to hold it: `(max(n, 0.5 s),)`."""
    m = max(len(sound), int(0.5 * sr))
    tail = _decaying_noise(rng, m, rng.uniform(0.04, 0.2), sr)
    tail = _filter(tail, "bandpass", (rng.uniform(150.0, 400.0), rng.uniform(1500.0, 4000.0)), sr)
    tail *= _attack(int(rng.uniform(0.003, 0.02) * sr), m)
    # Peak-relative, so its RMS starts some 12 dB lower still. (Set by its first 10 ms RMS
    # instead, as loud as the real tails look, it measured worse on both the held-out matches,
    # F1 0.871, and the real clips, 1 of 10: model m8 of issue 4.)
    tail *= np.max(np.abs(sound)) * _db(rng.uniform(-22.0, -10.0)) / (np.max(np.abs(tail)) + 1e-12)
    tail[: len(sound)] += sound
    return tail


def _lead_in(rng: np.random.Generator, sound: np.ndarray, sr: int) -> tuple[np.ndarray, int]:
    """`sound` `(n,)` with a swell of its own band-limited noise over the 5-30 ms before it
    (8-22 dB under its peak): `(m + n,)` and m, the samples put in front."""
    m = int(rng.uniform(0.005, 0.03) * sr)
    swell = _filter(rng.standard_normal(m), "bandpass", (300.0, rng.uniform(3000.0, 9000.0)), sr)
    swell *= np.exp(rng.uniform(2.0, 5.0) * (np.arange(m) / m - 1.0))
    swell *= np.max(np.abs(sound)) * _db(rng.uniform(-22.0, -8.0)) / (np.max(np.abs(swell)) + 1e-12)
    return np.concatenate([swell, sound]), m


def _grunt(rng: np.random.Generator, sr: int) -> np.ndarray:
    """A player's grunt or shout: one loud vowel of 0.12-0.45 s, falling in pitch. Unit peak."""
    voice = Voice(rng.uniform(140.0, 350.0), rng.uniform(0.9, 1.25), rng.uniform(0.6, 0.95))
    f0 = voice.f0_hz
    return _syllable(rng, voice, rng.uniform(0.12, 0.45), f0, sr, False, f0 * rng.uniform(0.6, 0.9))


def _random_eq(rng: np.random.Generator, x: np.ndarray, sr: int, eq_db: float) -> np.ndarray:
    """`(n, 2)` coloured by a low shelf, a high shelf and one peak, each up to +-`eq_db`
    (the broadcast's microphones and mixing desk, which differ from one venue to the next)."""
    y = x
    for kind, hz in (("low", rng.uniform(150.0, 600.0)), ("high", rng.uniform(2000.0, 8000.0))):
        g = _db(rng.uniform(-eq_db, eq_db)) - 1.0
        y = y + g * _filter(y, "lowpass" if kind == "low" else "highpass", hz, sr)
    centre = rng.uniform(300.0, 6000.0)
    band = _filter(y, "bandpass", (centre / 1.4, centre * 1.4), sr)
    return y + (_db(rng.uniform(-eq_db, eq_db)) - 1.0) * band


def _clip(
    rng: np.random.Generator,
    kind: str,
    n: int,
    sample_rate: int,
    params: AudioParams,
    onset: int,
    variety: ClipVariety,
) -> np.ndarray:
    """One training clip `(n,)` mono, cut from a match track as `render_audio` would make it:
    a hit (at sample `onset`), a bounce, a squeak, or one of `_clip_background`'s kinds;
    then `variety`'s codec, attacks, colour and level."""
    crowd_db = params.crowd_dbfs + rng.uniform(-params.crowd_spread_db, params.crowd_spread_db)
    event = kind in ("hit", "bounce", "squeak")
    bg_kind = "play" if event else kind
    bg_db = crowd_db
    if bg_kind in ("play", "crowd") and rng.random() < variety.loud_crowd_fraction:
        # A loud venue: the crowd over play as loud as between points and then some.
        bg_kind, bg_db = "crowd", crowd_db + rng.uniform(*variety.loud_crowd_db)
    x = _clip_background(rng, bg_kind, n, sample_rate, params, bg_db)
    pan = rng.uniform(-0.6, 0.6)
    far = bool(rng.random() < 0.5)

    def soften(s: np.ndarray) -> np.ndarray:
        if rng.random() < variety.smear_fraction:
            return _smear(rng, s, sample_rate, variety.smear_ms)
        return s

    if kind == "hit":
        shot = str(rng.choice(SHOTS[:4], p=[0.2, 0.4, 0.2, 0.2]))
        speed = rng.uniform(40.0, 60.0) if shot == "serve" else rng.uniform(12.0, 40.0)
        sound = hit_sound(rng, sample_rate, speed, shot, PlayerTimbre.sample(rng))
        sound = soften(sound * _db(_hit_level_db(rng, params, crowd_db, far, sound)))
        # The ball lands 0.3-0.7 s either side of a hit: in a long clip, a bounce may be in it.
        gap = int(rng.uniform(0.3, 0.7) * sample_rate) * (1 if rng.random() < 0.5 else -1)
        if 0 <= onset + gap < n - int(0.01 * sample_rate):
            bounce = _bounce(rng, params, crowd_db, not far, rng.uniform(8.0, 30.0), sample_rate)
            _add(x, onset + gap, _stereo(soften(bounce), rng.uniform(-0.6, 0.6)))
    elif kind == "bounce":
        sound = soften(_bounce(rng, params, crowd_db, far, rng.uniform(8.0, 30.0), sample_rate))
    elif kind == "squeak":
        sound = squeak_sound(rng, sample_rate) / 0.2 * _db(crowd_db + rng.uniform(8.0, 22.0))
    if event:
        lead = 0
        if kind != "squeak" and rng.random() < variety.long_tail_fraction:
            sound = _long_tail(rng, sound, sample_rate)
        # (No draw when off, so that clips with and without the option otherwise agree.)
        if (
            kind != "squeak"
            and variety.lead_in_fraction > 0
            and rng.random() < variety.lead_in_fraction
        ):
            sound, lead = _lead_in(rng, sound, sample_rate)
        _add(x, onset - lead, _stereo(sound, pan))
    # A grunt after a hit; as often in non-hits (a lone one, anywhere), so it tells nothing.
    if rng.random() < variety.grunt_fraction and kind != "silence":
        peak_db = crowd_db + params.hit_over_crowd_db + rng.uniform(-14.0, -2.0)
        if kind == "hit":
            at = onset + int(rng.uniform(0.0, 0.1) * sample_rate)
        else:
            at = int(rng.uniform(0.0, 0.9) * n)
        _add(x, at, _stereo(_grunt(rng, sample_rate) * _db(peak_db), pan))
    if rng.random() < variety.eq_fraction:
        x = _random_eq(rng, x, sample_rate, variety.eq_db)
    x = x * _db(rng.uniform(*variety.level_db))
    y = _broadcast_chain(x.astype(np.float32), sample_rate, params.broadcast_lowpass_hz)
    if variety.codec_kbps is not None:
        kbps = rng.uniform(*variety.codec_kbps)
        y = aac_round_trip(y, sample_rate, aac_bit_rate(kbps))
        if variety.recode_fraction > 0 and rng.random() < variety.recode_fraction:
            kbps = rng.uniform(*variety.codec_kbps)
            y = aac_round_trip(y, sample_rate, aac_bit_rate(kbps))
    return y.mean(axis=1)


def write_hit_clips(
    out_dir: str | os.PathLike,
    n_hits: int,
    n_non_hits: int,
    seed: int | np.random.Generator,
    clip_s: float = 0.4,
    sample_rate: int = SAMPLE_RATE,
    params: AudioParams | None = None,
    variety: ClipVariety | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Labelled training clips for the audio hit detector; returns `out_dir` as a Path.

    Writes `clip_00000.wav`... (16-bit PCM mono, in shuffled order so names tell nothing) and
    `labels.csv` with columns `file,label,onset_s`. The clips are short stretches of match
    sound made with the match track's own sounds, levels and broadcast chain (`params`, as
    `render_audio` uses them): `hit` clips hold one racket hit starting at `onset_s` over the
    hushed crowd of play (now and then commentary, and maybe the bounce before or after it);
    `none` clips hold a bounce, a squeak, the crowd, commentary, applause or near silence
    (empty onset). The clips are written first and labels.csv last by rename, so a reader
    never sees labels without their clips. Deterministic per seed. Every clip then goes
    through `variety` (default `ClipVariety()`): the broadcast's AAC codec at a random bit
    rate, softer attacks, random colour and level, sometimes a louder crowd; pass
    `ClipVariety.none()` for clips exactly as the match track's model makes them.
    `progress`, when given, is called with (clips written, clips) every 50 clips and at the
    end.
    """
    for name, value in (("n_hits", n_hits), ("n_non_hits", n_non_hits)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise ValueError(f"{name} must be a non-negative int, got {value!r}")
    sample_rate = _check_sample_rate(sample_rate)
    clip_s = _check_positive("clip_s", clip_s)
    if not 0.05 <= clip_s <= 10.0:
        raise ValueError(f"clip_s must be in [0.05, 10] s, got {clip_s}")
    params = params if params is not None else AudioParams()
    variety = variety if variety is not None else ClipVariety()
    rng = _rng(seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = int(round(clip_s * sample_rate))
    # Onsets where the detector's window (up to 50 ms before, 100 ms after) fits, if it can.
    lo = min(0.05, 0.25 * clip_s)
    hi = max(lo, clip_s - 0.12)
    labels = ["hit"] * n_hits + ["none"] * n_non_hits
    order = rng.permutation(len(labels))
    rows: list[tuple[str, str, str]] = []
    for index, k in enumerate(order):
        name = f"clip_{index:05d}.wav"
        onset = int(rng.uniform(lo, hi) * sample_rate)
        if labels[k] == "hit":
            x = _clip(rng, "hit", n, sample_rate, params, onset, variety)
            rows.append((name, "hit", f"{onset / sample_rate:.6f}"))
        else:
            kind = str(rng.choice(NON_HIT_KINDS, p=[0.35, 0.1, 0.2, 0.15, 0.1, 0.1]))
            x = _clip(
                rng,
                "play" if kind == "crowd" and rng.random() < 0.5 else kind,
                n,
                sample_rate,
                params,
                onset,
                variety,
            )
            rows.append((name, "none", ""))
        _write_wav(out / name, x, sample_rate)
        if progress is not None and ((index + 1) % 50 == 0 or index + 1 == len(order)):
            progress(index + 1, len(order))
    from courtnav.files import atomic_write

    with atomic_write(out / "labels.csv") as f:
        writer = csv.writer(f)
        writer.writerow(LABELS_HEADER)
        writer.writerows(rows)
    return out


def read_hit_clips(directory: str | os.PathLike) -> list[HitClip]:
    """The labelled clips of `directory`: `[(path, label, onset_s)]` in labels.csv order.

    The layout is `write_hit_clips`' and what a user makes for clips labelled by hand: audio
    files beside `labels.csv` with header `file,label,onset_s` (or just `file,label`), label
    `hit` or `none`, onset in seconds from the clip start (empty for `none`; may be empty for
    a hand-labelled `hit` whose onset is unknown). Raises FileNotFoundError for a missing
    directory, labels.csv or clip, and ValueError naming the line for anything malformed.
    """
    root = Path(directory)
    if not root.is_dir():
        raise FileNotFoundError(f"hit clip directory {root} does not exist")
    labels_path = root / "labels.csv"
    if not labels_path.is_file():
        raise FileNotFoundError(
            f"{labels_path} is missing: expected a CSV with header {','.join(LABELS_HEADER)}"
        )
    with open(labels_path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{labels_path} is empty: expected header {','.join(LABELS_HEADER)}")
    header = tuple(cell.strip() for cell in rows[0])
    if header not in (LABELS_HEADER, LABELS_HEADER[:2]):
        raise ValueError(
            f"{labels_path} has header {','.join(header)!r}, expected {','.join(LABELS_HEADER)!r}"
        )
    clips: list[HitClip] = []
    seen: set[str] = set()
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        where = f"{labels_path} line {line}"
        if len(row) != len(header):
            raise ValueError(f"{where}: expected {len(header)} fields, got {len(row)}")
        name, label = row[0].strip(), row[1].strip()
        onset_text = row[2].strip() if len(row) > 2 else ""
        if label not in CLIP_LABELS:
            raise ValueError(f"{where}: label must be one of {CLIP_LABELS}, got {label!r}")
        if not name or Path(name).is_absolute() or ".." in Path(name).parts:
            raise ValueError(f"{where}: file must be a path relative to {root}, got {name!r}")
        if name in seen:
            raise ValueError(f"{where}: file {name!r} is listed twice")
        seen.add(name)
        path = root / name
        if not path.is_file():
            raise FileNotFoundError(f"{where}: clip {path} does not exist")
        onset: float | None = None
        if onset_text:
            if label == "none":
                raise ValueError(f"{where}: a 'none' clip has no onset, got {onset_text!r}")
            try:
                onset = float(onset_text)
            except ValueError:
                raise ValueError(f"{where}: onset_s must be a number, got {onset_text!r}") from None
            duration = sf.info(str(path)).duration
            if not math.isfinite(onset) or not 0.0 <= onset < duration:
                raise ValueError(
                    f"{where}: onset_s {onset} is outside the clip (0 to {duration:.3f} s)"
                )
        clips.append(HitClip(path, label, onset))
    return clips


__all__ = [
    "CLIP_LABELS",
    "HIT_BANDS_HZ",
    "HIT_FEATURES",
    "LAYERS",
    "NON_HIT_KINDS",
    "SAMPLE_RATE",
    "SHOTS",
    "SPEED_OF_SOUND",
    "AudioParams",
    "ClipVariety",
    "HitClip",
    "PlayerTimbre",
    "Voice",
    "aac_round_trip",
    "applause",
    "bounce_sound",
    "crowd_ambience",
    "event_audio_times",
    "hit_band_levels",
    "hit_features",
    "hit_sound",
    "read_hit_clips",
    "render_audio",
    "sharp_onsets",
    "speech_noise",
    "squeak_sound",
    "umpire_call",
    "write_hit_clips",
]
