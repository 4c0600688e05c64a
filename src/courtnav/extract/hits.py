"""The audio ball-hit detector: a small MLP over short-window spectral features.

Features. The sound is resampled to `HitFeatureConfig.sample_rate` and cut into STFT frames
(`n_fft` samples, one every `hop_s`). Every frame gives a log-mel spectrum (`n_mels` bands,
dB), its MFCCs (`n_mfcc`, the DCT of that log-mel spectrum), a chromagram (`n_chroma`) and,
per band of `attack_bands_hz`, the sharpest attack within the frame (`attack_strength`: the
rise of the band's energy from the 5 ms before a sample to the 1 ms after it; a 23 ms STFT
frame cannot see a 1 ms click, and that click is what a racket hit is). A candidate time is
a frame; its window is the `n_window` frames from `pre_s` before it to `window_s - pre_s`
after (30 ms before, 70 ms after by default), a little of what precedes an attack and most
of the hit's ring and decay. The window's frames are concatenated in time order (not
summarised: a hit is "quiet, then a click", and the order is what tells a hit at the
window's centre from one at its edge). The log-mel spectra and MFCCs are taken relative to
the window's floor (per band, its quietest frame), so what the classifier sees is how sound
rises over what is under it, not the broadcast's level or the colour of its crowd. The
`n_window * frame_dim` numbers are z-scored with the mean and std of the training windows.
The STFT and per-frame features are computed once for a whole track (in blocks, so memory
stays bounded); windows are then slices of that array.

Classifier. Linear layers of 256, 128 and 2 units with ReLU and dropout, trained with
class-weighted cross-entropy on windows cut from labelled clips (the
`courtnav.synth.audio.read_hit_clips` layout): the windows at a hit's onset
(+-`jitter_frames`) are hits; windows of `none` clips (bounces, squeaks, crowd, speech,
applause, silence) and windows of hit clips at least `negative_gap_frames` from the onset
are not. Training clips are augmented (see `augment`: gain, noise, codec-like band limits,
reverberation and reflections, gating; no brightening of hits alone, since bounces near the
microphone are as bright as hits), non-hit clips are mixed with
one another, hits overlaid with non-hits, and hits reversed in time serve as non-hits.

Detection. The hit probability of every frame of a track; peaks above `threshold` with
non-maximum suppression over `nms_s`; optionally (`min_contrast_db`, off by default) a peak
kept only if its attack stands out from the half second around it (`attack_contrast`, which
rejects claps in applause and consonants in
commentary); each refined to the sharpest attack within `refine_s`, so hit times are good
to a millisecond or two.

Rally context. A model may also carry a rally context stage (`extract.hit_context`), fitted
on whole match tracks with their hit times (`fit_context`; `train` fits it when the clips
directory has a `rallies/` folder of such tracks). Then the candidates are the peaks of the
frame probabilities over a low threshold, each kept or not by its context P(hit): what was
heard in the seconds around it, which tells a soft far-side hit from a bright bounce near
the microphone where the 100 ms window cannot.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import librosa
import numpy as np
import soundfile as sf
import torch
from scipy import signal
from scipy.fft import dct
from torch import nn

from courtnav.errors import UserError
from courtnav.extract.event_match import evaluate_hits
from courtnav.extract.hit_adapt import (
    DomainHead,
    adversarial_weight,
    broadcast_centres,
    reverse_gradient,
)
from courtnav.extract.hit_context import (
    ContextConfig,
    RallyContext,
    track_candidates,
)
from courtnav.model_file import load_weights, metadata_json, read_safetensors, write_safetensors

MODEL_FORMAT = "courtnav-hit-detector"
MODEL_VERSION = 1
_HIDDEN = (256, 128)

# ----------------------------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------------------------


def _finite_positive(owner: str, name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")
    if value <= 0:
        raise ValueError(f"{owner}.{name} must be > 0, got {value}")


def _int_at_least(owner: str, name: str, value: int, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{owner}.{name} must be an int >= {low}, got {value!r}")


def _positive_int(owner: str, name: str, value: int) -> None:
    _int_at_least(owner, name, value, 1)


@dataclass(frozen=True)
class HitFeatureConfig:
    """How a window of sound becomes the classifier's input (see the module docstring)."""

    sample_rate: int = 22050
    n_fft: int = 512
    hop_s: float = 0.01
    window_s: float = 0.1
    pre_s: float = 0.03
    n_mfcc: int = 20
    n_chroma: int = 12
    n_mels: int = 40
    fmin: float = 60.0
    fmax: float = 10000.0
    attack_bands_hz: tuple[float, ...] = (300.0, 1500.0, 4000.0)
    floor_db: float = -90.0

    def __post_init__(self) -> None:
        owner = "HitFeatureConfig"
        object.__setattr__(self, "attack_bands_hz", tuple(float(b) for b in self.attack_bands_hz))
        edges = np.asarray(self.attack_bands_hz)
        if edges.size and (
            not np.all(np.isfinite(edges))
            or np.any(np.diff(edges) <= 0)
            or edges[0] <= 0
            or edges[-1] >= 0.45 * self.sample_rate
        ):
            raise ValueError(
                f"{owner}.attack_bands_hz must be ascending band edges in (0, 0.45 * "
                f"sample_rate), got {self.attack_bands_hz}"
            )
        if not (math.isfinite(self.floor_db) and -200.0 <= self.floor_db <= -20.0):
            raise ValueError(f"{owner}.floor_db must be in [-200, -20] dB, got {self.floor_db}")
        for name in ("sample_rate", "n_fft", "n_mfcc", "n_chroma", "n_mels"):
            _positive_int(owner, name, getattr(self, name))
        for name in ("hop_s", "window_s", "pre_s", "fmin", "fmax"):
            _finite_positive(owner, name, getattr(self, name))
        if not 4000 <= self.sample_rate <= 96000:
            raise ValueError(
                f"{owner}.sample_rate must be in [4000, 96000], got {self.sample_rate}"
            )
        if self.n_fft < 64 or self.n_fft & (self.n_fft - 1):
            raise ValueError(f"{owner}.n_fft must be a power of two >= 64, got {self.n_fft}")
        if self.hop_length < 1 or self.hop_length > self.n_fft:
            raise ValueError(
                f"{owner}.hop_s gives a hop of {self.hop_length} samples; need 1..n_fft"
            )
        if self.n_window < 2:
            raise ValueError(f"{owner}.window_s must span at least two hops, got {self.window_s}")
        if not self.pre_s < self.window_s:
            raise ValueError(f"{owner}.pre_s ({self.pre_s}) must be less than window_s")
        if self.n_mfcc > self.n_mels:
            raise ValueError(f"{owner}.n_mfcc ({self.n_mfcc}) must be <= n_mels ({self.n_mels})")
        if not self.fmin < self.fmax <= self.sample_rate / 2:
            raise ValueError(
                f"{owner}.fmin < fmax <= sample_rate / 2 needed, got {self.fmin}, {self.fmax}"
            )

    @property
    def hop_length(self) -> int:
        return int(round(self.hop_s * self.sample_rate))

    @property
    def frame_s(self) -> float:
        """The exact hop in seconds (hop_s rounded to whole samples)."""
        return self.hop_length / self.sample_rate

    @property
    def n_window(self) -> int:
        """Frames per window."""
        return int(round(self.window_s / self.hop_s))

    @property
    def n_pre(self) -> int:
        """Frames of the window before the candidate frame."""
        return int(round(self.pre_s / self.hop_s))

    @property
    def bands(self) -> list[tuple[float, float | None]]:
        """The attack bands (low, high) in Hz, the last open above (high None)."""
        edges = list(self.attack_bands_hz)
        return [(lo, hi) for lo, hi in zip(edges, edges[1:] + [None], strict=True)]

    @property
    def frame_dim(self) -> int:
        return self.n_mels + self.n_mfcc + self.n_chroma + len(self.attack_bands_hz)

    @property
    def dim(self) -> int:
        """Length of one window's feature vector."""
        return self.n_window * self.frame_dim


@dataclass(frozen=True)
class HitDetectConfig:
    """Peak picking.

    A hit where the probability peaks above `threshold`, at most one within `nms_s` (the most
    probable). A peak must also stand out from its surroundings: its attack (the largest
    per-frame attack strength within 20 ms) at least `min_contrast_db` above the 90th
    percentile of the attacks within `context_s` around it (None, the default, turns this
    off). A racket hit is the one sharp sound of its moment during play; claps in applause,
    a commentator's consonants and crowd flutter come in crowds of similar ones. Kept peaks
    are refined to
    the sharpest attack within `refine_s` (0 turns refinement off) of the energy above
    `refine_highpass_hz`.
    """

    # Chosen on three tuning matches (seeds 6001-6003, never evaluation seeds) for models
    # trained on `courtnav synth hits`' default 2,400 + 4,800 clips, three training seeds:
    # F1 0.944 / 0.950 / 0.938 at 0.7, 0.931 / 0.923 / 0.916 at 0.85, 0.934 / 0.916 / 0.938
    # at 0.5. The attack-contrast check dropped more hits than false alarms at every
    # threshold (hits build up over a few ms, as real ones do), so it is off.
    threshold: float = 0.7
    nms_s: float = 0.1
    min_contrast_db: float | None = None
    context_s: float = 0.5
    refine_s: float = 0.03
    refine_highpass_hz: float = 300.0

    def __post_init__(self) -> None:
        owner = "HitDetectConfig"
        if not (isinstance(self.threshold, int | float) and 0.0 < self.threshold < 1.0):
            raise ValueError(f"{owner}.threshold must be in (0, 1), got {self.threshold!r}")
        _finite_positive(owner, "nms_s", self.nms_s)
        _finite_positive(owner, "context_s", self.context_s)
        _finite_positive(owner, "refine_highpass_hz", self.refine_highpass_hz)
        if self.min_contrast_db is not None and not (
            isinstance(self.min_contrast_db, int | float) and math.isfinite(self.min_contrast_db)
        ):
            raise ValueError(
                f"{owner}.min_contrast_db must be a finite number or None, got "
                f"{self.min_contrast_db!r}"
            )
        if not (math.isfinite(self.refine_s) and 0.0 <= self.refine_s <= 0.2):
            raise ValueError(f"{owner}.refine_s must be in [0, 0.2] s, got {self.refine_s}")


@dataclass(frozen=True)
class HitTrainConfig:
    """Training: Adam on cross-entropy with non-hits weighted `negative_weight`, keeping the
    weights of the epoch with the lowest validation loss. `val_fraction` of the clips (per
    label) are held out before any augmentation; the training clips are augmented as
    `_training_windows` says. Deterministic per `seed`."""

    epochs: int = 30
    batch_size: int = 256
    learning_rate: float = 1e-3
    weight_decay: float = 1e-4
    dropout: float = 0.3
    val_fraction: float = 0.15
    augment_copies: int = 2
    mix_copies: int = 2
    overlay_copies: int = 1
    reverse_hits: bool = True
    negative_weight: float = 2.0
    jitter_frames: int = 1
    negative_gap_frames: int = 4
    seed: int = 0
    adapt_weight: float = 0.3
    adapt_windows: int = 100_000

    def __post_init__(self) -> None:
        owner = "HitTrainConfig"
        for name in ("epochs", "batch_size", "negative_gap_frames"):
            _positive_int(owner, name, getattr(self, name))
        if not isinstance(self.reverse_hits, bool):
            raise ValueError(f"{owner}.reverse_hits must be a bool, got {self.reverse_hits!r}")
        if not (
            isinstance(self.negative_weight, int | float)
            and math.isfinite(self.negative_weight)
            and self.negative_weight > 0
        ):
            raise ValueError(f"{owner}.negative_weight must be > 0, got {self.negative_weight!r}")
        for name in ("augment_copies", "mix_copies", "overlay_copies", "jitter_frames", "seed"):
            _int_at_least(owner, name, getattr(self, name), 0)
        for name in ("learning_rate", "weight_decay"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{owner}.{name} must be finite and >= 0, got {value!r}")
        if self.learning_rate <= 0:
            raise ValueError(f"{owner}.learning_rate must be > 0, got {self.learning_rate}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"{owner}.dropout must be in [0, 1), got {self.dropout}")
        if not 0.0 < self.val_fraction < 0.5:
            raise ValueError(f"{owner}.val_fraction must be in (0, 0.5), got {self.val_fraction}")
        if not (
            isinstance(self.adapt_weight, int | float)
            and math.isfinite(self.adapt_weight)
            and 0.0 <= self.adapt_weight <= 10.0
        ):
            raise ValueError(f"{owner}.adapt_weight must be in [0, 10], got {self.adapt_weight!r}")
        _positive_int(owner, "adapt_windows", self.adapt_windows)
        if self.negative_gap_frames <= self.jitter_frames:
            raise ValueError(
                f"{owner}.negative_gap_frames ({self.negative_gap_frames}) must exceed "
                f"jitter_frames ({self.jitter_frames})"
            )


def _from_dict(cls, data: dict) -> Any:
    names = {f.name for f in fields(cls)}
    unknown = set(data) - names
    if unknown:
        raise ValueError(f"{cls.__name__} has no fields {sorted(unknown)}")
    return cls(**data)


# ----------------------------------------------------------------------------------------------
# Features
# ----------------------------------------------------------------------------------------------


def _as_mono(samples: np.ndarray, name: str = "samples") -> np.ndarray:
    x = np.asarray(samples)
    if x.ndim == 2:
        x = x.mean(axis=1)
    if x.ndim != 1:
        raise ValueError(f"{name} must be (N,) or (N, C) audio, got shape {np.shape(samples)}")
    if not np.issubdtype(x.dtype, np.floating) and not np.issubdtype(x.dtype, np.integer):
        raise ValueError(f"{name} must be numeric audio, got dtype {x.dtype}")
    x = x.astype(np.float32)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} holds NaN or infinite values")
    return x


def _check_rate(sample_rate: int) -> int:
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, int | np.integer):
        raise ValueError(f"sample_rate must be an int, got {sample_rate!r}")
    if not 1000 <= sample_rate <= 192000:
        raise ValueError(f"sample_rate must be in [1000, 192000] Hz, got {sample_rate}")
    return int(sample_rate)


def resample_for(samples: np.ndarray, sample_rate: int, config: HitFeatureConfig) -> np.ndarray:
    """Mono float32 `(N,)` at `config.sample_rate` (soxr, which keeps onsets in place)."""
    x = _as_mono(samples)
    sample_rate = _check_rate(sample_rate)
    if sample_rate == config.sample_rate:
        return x
    return librosa.resample(
        x, orig_sr=sample_rate, target_sr=config.sample_rate, res_type="soxr_hq"
    ).astype(np.float32)


def frame_times(n_frames: int, config: HitFeatureConfig) -> np.ndarray:
    """Centre time (s) of each STFT frame: `(n_frames,)`, frame k at k * hop."""
    return np.arange(n_frames) * config.frame_s


# Per-frame features are computed in blocks of this many frames so a long match never holds
# its whole complex spectrogram at once.
_BLOCK_FRAMES = 8192


def frame_features(x: np.ndarray, config: HitFeatureConfig) -> np.ndarray:
    """Per-frame features of mono audio at `config.sample_rate`: `(T, frame_dim)` float32.

    Frame k is centred on sample k * hop (the signal is zero-padded by n_fft / 2 at both ends),
    T = 1 + N // hop. Columns: log-mel (dB, floored at `floor_db`), MFCCs, chroma, and per
    attack band the largest `attack_strength` (dB) within the frame's hop.
    """
    x = _as_mono(x, "x")
    hop, n_fft = config.hop_length, config.n_fft
    padded = np.pad(x, (n_fft // 2, n_fft // 2))
    n_frames = 1 + len(x) // hop
    mel_basis = librosa.filters.mel(
        sr=config.sample_rate,
        n_fft=n_fft,
        n_mels=config.n_mels,
        fmin=config.fmin,
        fmax=config.fmax,
    )
    amin = 10.0 ** (config.floor_db / 10.0)
    # The band filters need a few ms to settle and the rise looks 5 ms back: a block's attack
    # features come from its samples plus this margin on both sides.
    margin = int(0.05 * config.sample_rate)
    out = np.empty((n_frames, config.frame_dim), dtype=np.float32)
    for k0 in range(0, n_frames, _BLOCK_FRAMES):
        k1 = min(k0 + _BLOCK_FRAMES, n_frames)
        seg = padded[k0 * hop : (k1 - 1) * hop + n_fft]
        if len(seg) < n_fft:
            seg = np.pad(seg, (0, n_fft - len(seg)))
        power = (
            np.abs(librosa.stft(seg, n_fft=n_fft, hop_length=hop, center=False, window="hann")) ** 2
        )[:, : k1 - k0]
        log_mel = librosa.power_to_db(mel_basis @ power, ref=1.0, amin=amin, top_db=None)
        mfcc = librosa.feature.mfcc(S=log_mel, n_mfcc=config.n_mfcc)
        chroma = librosa.feature.chroma_stft(
            S=power, sr=config.sample_rate, n_fft=n_fft, n_chroma=config.n_chroma, tuning=0.0
        )
        parts = [log_mel.T, mfcc.T, chroma.T]
        if config.attack_bands_hz:
            s0 = max(k0 * hop - hop // 2 - margin, 0)
            s1 = min((k1 - 1) * hop + hop - hop // 2 + margin, len(x))
            span = np.arange(k0, k1)[:, None] * hop - hop // 2 + np.arange(hop)[None, :]
            span = np.clip(span, 0, len(x) - 1) - s0
            for lo, hi in config.bands:
                rise = attack_strength(x[s0:s1], config.sample_rate, lo, hi)
                parts.append(
                    np.clip(rise[np.clip(span, 0, len(rise) - 1)].max(axis=1), -30, 50)[:, None]
                )
        out[k0:k1] = np.concatenate(parts, axis=1)
    return out


def window_features(
    frames: np.ndarray, centres: np.ndarray, config: HitFeatureConfig
) -> np.ndarray:
    """The windows around frames `centres` `(M,)` int: `(M, config.dim)` float32.

    Each row is frames `c - n_pre .. c - n_pre + n_window - 1` concatenated in time order;
    every centre must have its whole window inside `frames` `(T, frame_dim)`.
    """
    frames = np.asarray(frames, dtype=np.float32)
    if frames.ndim != 2 or frames.shape[1] != config.frame_dim:
        raise ValueError(f"frames must be (T, {config.frame_dim}), got {frames.shape}")
    centres = np.asarray(centres, dtype=np.int64).reshape(-1)
    lo = centres - config.n_pre
    if centres.size and (lo.min() < 0 or lo.max() + config.n_window > len(frames)):
        raise ValueError("centres must have their whole window inside frames")
    index = lo[:, None] + np.arange(config.n_window)[None, :]
    windows = frames[index]
    # Every frame's log-mel spectrum relative to the window's floor (per band, its quietest
    # frame), and its MFCCs likewise (the DCT is linear, so this is the MFCC of the relative
    # spectrum): what the classifier sees is how sound rises over whatever is under it, not
    # the broadcast's level or the colour of its crowd, which differ from match to match.
    mel = windows[:, :, : config.n_mels]
    floor = mel.min(axis=1, keepdims=True)
    windows[:, :, : config.n_mels] = mel - floor
    mfcc = slice(config.n_mels, config.n_mels + config.n_mfcc)
    windows[:, :, mfcc] -= dct(floor, type=2, norm="ortho", axis=2)[:, :, : config.n_mfcc]
    return windows.reshape(len(centres), config.dim)


def _scored_range(n_frames: int, config: HitFeatureConfig) -> tuple[int, int]:
    """The first and last frame whose window lies within `n_frames` frames."""
    return config.n_pre, n_frames - (config.n_window - config.n_pre)


def scored_frames(n_frames: int, config: HitFeatureConfig) -> np.ndarray:
    """Which of a track's `n_frames` frames the detector scores (their whole window is in the
    track): `(n_frames,)` bool. The rest have P(hit) 0 and an attack measured against the
    padding, and the rally context treats them as unknown."""
    first, last = _scored_range(n_frames, config)
    mask = np.zeros(n_frames, dtype=bool)
    mask[max(first, 0) : max(last + 1, 0)] = True
    return mask


def valid_centres(n_samples: int, config: HitFeatureConfig) -> np.ndarray:
    """Frames whose whole window lies on real samples (no STFT padding): `(M,)` int."""
    hop, half = config.hop_length, config.n_fft // 2
    first_frame = -(-half // hop)  # the first frame whose STFT support starts at sample >= 0
    last_frame = (n_samples - half) // hop  # the last whose support ends at sample <= N
    lo = first_frame + config.n_pre
    hi = last_frame - (config.n_window - config.n_pre - 1)
    return np.arange(lo, hi + 1) if hi >= lo else np.zeros(0, dtype=np.int64)


# ----------------------------------------------------------------------------------------------
# Onsets
# ----------------------------------------------------------------------------------------------


def attack_strength(
    x: np.ndarray, sample_rate: int, low_hz: float = 300.0, high_hz: float | None = None
) -> np.ndarray:
    """At each sample, the rise in dB of the energy in the band `low_hz`..`high_hz` (open
    above with None) from the 5 ms before it to the 1 ms after it: `(N,)` float32. A racket
    hit's attack is its maximum."""
    x = _as_mono(x, "x")
    if high_hz is None:
        sos = signal.butter(4, low_hz, btype="highpass", fs=sample_rate, output="sos")
    else:
        sos = signal.butter(2, (low_hz, high_hz), btype="bandpass", fs=sample_rate, output="sos")
    e = signal.sosfilt(sos, x.astype(np.float64)) ** 2
    c = np.concatenate([[0.0], np.cumsum(e)])
    n = len(x)
    after, before = max(int(0.001 * sample_rate), 1), max(int(0.005 * sample_rate), 1)
    i = np.arange(n)
    e_after = (c[np.minimum(i + after, n)] - c[i]) / after
    e_before = (c[i] - c[np.maximum(i - before, 0)]) / before
    floor = 1e-11
    return (10.0 * np.log10((e_after + floor) / (e_before + floor))).astype(np.float32)


def refine_onsets(
    x: np.ndarray,
    sample_rate: int,
    times: np.ndarray,
    search_s: float = 0.03,
    highpass_hz: float = 300.0,
) -> np.ndarray:
    """Each of `times` `(K,)` moved to the sharpest attack within +-`search_s`: `(K,)`."""
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    if times.size == 0 or search_s <= 0:
        return times.copy()
    x = _as_mono(x, "x")
    half = int(round(search_s * sample_rate))
    pad = half + int(0.025 * sample_rate) + 1
    refined = times.copy()
    for k, t in enumerate(times):
        centre = int(round(t * sample_rate))
        lo, hi = max(centre - pad, 0), min(centre + pad, len(x))
        if hi - lo < 4:
            continue
        rise = attack_strength(x[lo:hi], sample_rate, highpass_hz)
        a, b = max(centre - half - lo, 0), min(centre + half - lo + 1, hi - lo)
        if b > a:
            refined[k] = (lo + a + int(np.argmax(rise[a:b]))) / sample_rate
    return refined


# ----------------------------------------------------------------------------------------------
# Training data
# ----------------------------------------------------------------------------------------------


def _sos_filter(x: np.ndarray, kind: str, hz: float, sample_rate: int) -> np.ndarray:
    sos = signal.butter(4, hz, btype=kind, fs=sample_rate, output="sos")
    return signal.sosfilt(sos, x).astype(np.float32)


def augment(
    x: np.ndarray, sample_rate: int, rng: np.random.Generator, onset_s: float | None = None
) -> np.ndarray:
    """One random broadcast-like variant of a clip, onset kept in place: `(N,)` float32.

    Gain -18..+8 dB; with some probability each: a codec-like low-pass (3.5-11 kHz), a
    high-pass (80-400 Hz), reverberation (decaying noise, RT60 0.3-1.5 s, 8-25 ms pre-delay,
    -22..-8 dB), 1-4 reflections (4-60 ms, -16..-6 dB, now and then a late echo at 60-180
    ms), added coloured noise, and a gate
    (the sound before a random moment 10-40 dB down, released over 1-20 ms) so that sound
    starting out of a quiet moment is seen too. A clip's `onset_s` (hit clips) keeps the gate
    at least 10 ms before the hit.
    """
    x = _as_mono(x, "x").astype(np.float64)
    n = len(x)
    rms = float(np.sqrt(np.mean(x**2))) + 1e-9
    gate_hi = n / sample_rate if onset_s is None else onset_s - 0.01
    if rng.random() < 0.3 and gate_hi > 0.02:
        at = int(rng.uniform(0.01, gate_hi) * sample_rate)
        ramp = max(int(rng.uniform(0.001, 0.02) * sample_rate), 1)
        depth = 10 ** (-rng.uniform(10.0, 40.0) / 20)
        env = np.ones(n)
        env[:at] = depth
        env[at : at + ramp] = np.linspace(depth, 1.0, len(env[at : at + ramp]))
        x = x * env
    if rng.random() < 0.5:
        rt60 = rng.uniform(0.3, 1.5)
        t = np.arange(int(rt60 * sample_rate / 3)) / sample_rate
        ir = rng.standard_normal(len(t)) * np.exp(-6.9 * t / rt60)
        ir = _sos_filter(ir, "lowpass", rng.uniform(2000.0, 6000.0), sample_rate)
        ir = ir * 10 ** (rng.uniform(-22.0, -8.0) / 20) / (np.sqrt(np.sum(ir**2)) + 1e-12)
        delay = int(rng.uniform(0.008, 0.025) * sample_rate)
        wet = signal.oaconvolve(x, ir)[: max(n - delay, 0)]
        x = x.copy()
        x[delay : delay + len(wet)] += wet
    if rng.random() < 0.5:
        # Early reflections (and now and then a late echo): a stadium's walls and roof answer
        # a hit with copies a few to tens of milliseconds later, nearly as loud.
        y = x.copy()
        for _ in range(int(rng.integers(1, 5))):
            late = rng.random() < 0.2
            delay = int(
                (rng.uniform(0.06, 0.18) if late else rng.uniform(0.004, 0.06)) * sample_rate
            )
            if 0 < delay < n:
                gain = 10 ** (rng.uniform(-16.0, -6.0) / 20)
                y[delay:] += gain * x[: n - delay]
        x = y
    if rng.random() < 0.4:
        noise = _sos_filter(
            rng.standard_normal(n), "lowpass", rng.uniform(800.0, 6000.0), sample_rate
        )
        noise *= rms * 10 ** (rng.uniform(-25.0, -3.0) / 20) / (np.std(noise) + 1e-12)
        x = x + noise
    if rng.random() < 0.5:
        cut = rng.uniform(3500.0, min(11000.0, 0.45 * sample_rate))
        x = _sos_filter(x, "lowpass", cut, sample_rate)
    if rng.random() < 0.3:
        x = _sos_filter(x, "highpass", rng.uniform(80.0, 400.0), sample_rate)
    x = x * 10 ** (rng.uniform(-18.0, 8.0) / 20)
    return np.clip(x, -1.0, 1.0).astype(np.float32)


@dataclass
class _Windows:
    features: list[np.ndarray] = field(default_factory=list)
    labels: list[np.ndarray] = field(default_factory=list)

    def add(self, feats: np.ndarray, label: np.ndarray) -> None:
        self.features.append(feats)
        self.labels.append(label)

    def arrays(self, dim: int) -> tuple[np.ndarray, np.ndarray]:
        if not self.features:
            return np.zeros((0, dim), np.float32), np.zeros(0, np.int64)
        return np.concatenate(self.features), np.concatenate(self.labels).astype(np.int64)


def _read_clip(path: Path, config: HitFeatureConfig) -> np.ndarray:
    try:
        data, rate = sf.read(str(path), dtype="float32", always_2d=True)
    except (sf.LibsndfileError, RuntimeError, OSError) as exc:
        raise UserError(f"{path}: cannot be read as audio ({exc})") from exc
    if data.shape[0] == 0:
        raise UserError(f"{path}: empty audio clip")
    return resample_for(data, int(rate), config)


def clip_windows(
    x: np.ndarray,
    label: str,
    onset_s: float | None,
    config: HitFeatureConfig,
    jitter_frames: int = 1,
    negative_gap_frames: int = 4,
) -> tuple[np.ndarray, np.ndarray]:
    """Training windows of one clip at `config.sample_rate`: `(features (M, dim), labels (M,))`.

    A `hit` clip gives its onset's frame +-`jitter_frames` as hits and its frames at least
    `negative_gap_frames` from the onset as non-hits; a `none` clip gives all its frames as
    non-hits. Only windows wholly inside the clip are used. A hit without a known onset is
    taken at the sharpest attack of the clip.
    """
    centres = valid_centres(len(x), config)
    if centres.size == 0:
        return np.zeros((0, config.dim), np.float32), np.zeros(0, np.int64)
    frames = frame_features(x, config)
    if label == "none":
        return window_features(frames, centres, config), np.zeros(len(centres), np.int64)
    if onset_s is None:
        # The first 10 ms rise from the filter's rest, not from the sound.
        skip = int(0.01 * config.sample_rate)
        rise = attack_strength(x, config.sample_rate)[skip:]
        onset_s = (skip + float(np.argmax(rise))) / config.sample_rate
    onset_frame = int(round(onset_s / config.frame_s))
    dist = np.abs(centres - onset_frame)
    keep = (dist <= jitter_frames) | (dist >= negative_gap_frames)
    centres, dist = centres[keep], dist[keep]
    labels = (dist <= jitter_frames).astype(np.int64)
    return window_features(frames, centres, config), labels


# ----------------------------------------------------------------------------------------------
# Model
# ----------------------------------------------------------------------------------------------


@contextmanager
def _one_thread() -> Iterator[None]:
    """Torch on one thread: this MLP is too small to gain from more, and OpenMP workers
    spinning on busy cores made it ten times slower."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


class HitMLP(nn.Module):
    """`dim` -> 256 -> 128 -> 2 with ReLU and dropout; outputs logits (none, hit)."""

    def __init__(self, dim: int, dropout: float = 0.3) -> None:
        super().__init__()
        h1, h2 = _HIDDEN
        self.net = nn.Sequential(
            nn.Linear(dim, h1),
            nn.ReLU(),
            nn.Dropout(dropout),
            nn.Linear(h1, h2),
            nn.ReLU(),
            nn.Dropout(dropout),
            nn.Linear(h2, 2),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    def hidden(self, x: torch.Tensor) -> torch.Tensor:
        """The last hidden layer `(B, 128)` of z-scored windows `(B, dim)`."""
        return self.net[:5](x)

    def head(self, h: torch.Tensor) -> torch.Tensor:
        """Logits `(B, 2)` from the last hidden layer `(B, 128)`."""
        return self.net[5:](h)


TrainProgress = Callable[[int, int, float, float], None]
"""Called after every epoch with (epoch, epochs, train_loss, val_loss)."""


def _split(labels: Sequence[str], fraction: float, rng: np.random.Generator) -> np.ndarray:
    """A boolean validation mask over clips, stratified by label, at least one per label."""
    labels = np.asarray(labels)
    val = np.zeros(len(labels), dtype=bool)
    for value in np.unique(labels):
        idx = np.nonzero(labels == value)[0]
        k = max(1, int(round(fraction * len(idx)))) if len(idx) > 1 else 0
        val[rng.permutation(idx)[:k]] = True
    return val


def _mean_loss(
    model: nn.Module, x: torch.Tensor, y: torch.Tensor, weight: torch.Tensor, batch: int
) -> float:
    """Class-weighted mean cross-entropy, as in training, without dropout."""
    model.eval()
    total = 0.0
    with torch.no_grad():
        for i in range(0, len(x), batch):
            logits = model(x[i : i + batch])
            losses = nn.functional.cross_entropy(logits, y[i : i + batch], reduction="none")
            total += float((losses * weight[y[i : i + batch]]).sum())
    return total / max(float(weight[y].sum()), 1e-12)


def _training_windows(
    clips: Sequence[Any],
    audio: Sequence[np.ndarray],
    is_val: np.ndarray,
    features: HitFeatureConfig,
    training: HitTrainConfig,
    rng: np.random.Generator,
) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """(features, labels) of the training and of the validation windows.

    Validation clips are used as they are. Each training clip is used as is and
    `augment_copies` times augmented; each training `none` clip also `mix_copies` times mixed
    with another (a sum of non-hits is a non-hit: commentary over applause over crowd); each
    training hit clip `overlay_copies` times overlaid with a non-hit 0-20 dB down (a squeak or
    a voice over a hit) and, with `reverse_hits`, once reversed in time as a non-hit (a sound
    that swells and stops dead is not a hit: only the attack is).
    """
    sr = features.sample_rate
    window_args = (features, training.jitter_frames, training.negative_gap_frames)
    train_w, val_w = _Windows(), _Windows()
    nones = [k for k, clip in enumerate(clips) if clip.label == "none" and not is_val[k]]
    for k, (clip, x) in enumerate(zip(clips, audio, strict=True)):
        if is_val[k]:
            val_w.add(*clip_windows(x, clip.label, clip.onset_s, *window_args))
            continue
        variants = [(x, clip.label, clip.onset_s)]
        variants += [
            (augment(x, sr, rng, clip.onset_s), clip.label, clip.onset_s)
            for _ in range(training.augment_copies)
        ]
        if clip.label == "none" and len(nones) > 1:
            for _ in range(training.mix_copies):
                y = audio[nones[int(rng.integers(len(nones)))]]
                n = min(len(x), len(y))
                gain = 10 ** (rng.uniform(-10.0, 10.0) / 20) * _rms(x[:n]) / (_rms(y[:n]) + 1e-9)
                variants.append((augment(x[:n] + gain * y[:n], sr, rng), "none", None))
        if clip.label == "hit" and nones:
            for _ in range(training.overlay_copies):
                y = audio[nones[int(rng.integers(len(nones)))]]
                n = min(len(x), len(y))
                gain = 10 ** (rng.uniform(-20.0, 0.0) / 20) * _rms(x[:n]) / (_rms(y[:n]) + 1e-9)
                mixed = augment(x[:n] + gain * y[:n], sr, rng, clip.onset_s)
                variants.append((mixed, "hit", clip.onset_s))
        if clip.label == "hit" and training.reverse_hits:
            variants.append((np.ascontiguousarray(x[::-1]), "none", None))
        for v, label, onset in variants:
            train_w.add(*clip_windows(v, label, onset, *window_args))
    return train_w.arrays(features.dim), val_w.arrays(features.dim)


def broadcast_windows(
    tracks: Sequence[tuple[np.ndarray, int]],
    features: HitFeatureConfig,
    limit: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """Raw windows `(M, dim)`, M <= `limit`, drawn evenly over the whole sound of `tracks`
    ((samples `(N,)` or `(N, C)`, sample rate) each): what `HitDetector.train` adapts to."""
    xs = [resample_for(samples, rate, features) for samples, rate in tracks]
    centres = [valid_centres(len(x), features) for x in xs]
    chosen = broadcast_centres([len(c) for c in centres], limit, rng)
    parts = [
        window_features(frame_features(x, features), c[k], features)
        for x, c, k in zip(xs, centres, chosen, strict=True)
        if len(k)
    ]
    if not parts:
        raise ValueError(
            f"the sound to adapt to is shorter than one window ({features.window_s} s)"
        )
    return np.concatenate(parts)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x, dtype=np.float64))))


def _fit(
    x_train: np.ndarray,
    y_train: np.ndarray,
    x_val: np.ndarray,
    y_val: np.ndarray,
    features: HitFeatureConfig,
    training: HitTrainConfig,
    progress: TrainProgress | None = None,
    target: np.ndarray | None = None,
) -> tuple[HitMLP, np.ndarray, np.ndarray, dict]:
    """The MLP trained on z-scored windows: (model, mean (dim,), std (dim,), info).

    With `target` `(M, dim)`, unlabelled windows of the broadcasts the detector is for, and
    `training.adapt_weight` > 0, the hidden features are also trained against a domain head
    that tells those from the training windows (`extract.hit_adapt`). The normalisation stays
    the training windows'."""
    mean = x_train.mean(axis=0)
    std = np.maximum(x_train.std(axis=0), 1e-3)
    xt = torch.from_numpy((x_train - mean) / std)
    xv = torch.from_numpy((x_val - mean) / std)
    yt, yv = torch.from_numpy(y_train), torch.from_numpy(y_val)
    adapt = target is not None and len(target) > 0 and training.adapt_weight > 0
    xb = torch.from_numpy(((target - mean) / std).astype(np.float32)) if adapt else None
    with torch.random.fork_rng(devices=[]), _one_thread():
        torch.manual_seed(training.seed)
        model = HitMLP(features.dim, training.dropout)
        # Made only when used: its initialisation would draw from the seeded generator and
        # change the dropout of a training without adaptation.
        domain = DomainHead(_HIDDEN[1]) if adapt else None
        params = list(model.parameters()) + (list(domain.parameters()) if domain else [])
        optimiser = torch.optim.Adam(
            params, lr=training.learning_rate, weight_decay=training.weight_decay
        )
        order = torch.Generator().manual_seed(training.seed)
        # Non-hits outweigh hits: a match has a thousand non-hit windows to each hit.
        weight = torch.tensor([training.negative_weight, 1.0])
        best: tuple[float, dict | None, int] = (math.inf, None, 0)
        history = []
        steps = training.epochs * math.ceil(len(xt) / training.batch_size)
        step = 0
        domain_loss = math.nan
        for epoch in range(1, training.epochs + 1):
            model.train()
            perm = torch.randperm(len(xt), generator=order)
            total, total_domain = 0.0, 0.0
            for i in range(0, len(xt), training.batch_size):
                idx = perm[i : i + training.batch_size]
                h = model.hidden(xt[idx])
                loss = nn.functional.cross_entropy(model.head(h), yt[idx], weight=weight)
                total += float(loss.detach()) * len(idx)
                if domain is not None:
                    # As many broadcast windows as synthetic ones in every batch.
                    pick = torch.randint(len(xb), (len(idx),), generator=order)
                    both = torch.cat([h, model.hidden(xb[pick])])
                    whose = torch.cat([torch.zeros(len(idx)), torch.ones(len(idx))]).long()
                    lam = adversarial_weight(step / steps, training.adapt_weight)
                    d_loss = nn.functional.cross_entropy(domain(reverse_gradient(both, lam)), whose)
                    loss = loss + d_loss
                    total_domain += float(d_loss.detach()) * len(idx)
                step += 1
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
            train_loss = total / len(xt)
            if adapt:
                # Near log 2 (0.693) when the head cannot tell synthetic from broadcast.
                domain_loss = total_domain / len(xt)
            val_loss = _mean_loss(model, xv, yv, weight, 4096)
            history.append((train_loss, val_loss))
            if val_loss < best[0]:
                best = (val_loss, {k: v.clone() for k, v in model.state_dict().items()}, epoch)
            if progress is not None:
                progress(epoch, training.epochs, train_loss, val_loss)
        model.load_state_dict(best[1])
        model.eval()
        with torch.no_grad():
            pred = model(xv).argmax(dim=1)
    info = {
        "train_windows": int(len(xt)),
        "val_windows": int(len(xv)),
        "best_epoch": best[2],
        "val_loss": best[0],
        "val_accuracy": float((pred == yv).float().mean()),
        "val_hit_recall": float((pred[yv == 1] == 1).float().mean()),
        "val_none_accuracy": float((pred[yv == 0] == 0).float().mean()),
        "history": history,
        "training": asdict(training),
    }
    if adapt:
        info["adapted"] = {"windows": int(len(xb)), "last_domain_loss": round(domain_loss, 4)}
    return model, mean, std, info


class HitDetector:
    """A trained hit classifier with its feature settings, normalisation and peak picking."""

    def __init__(
        self,
        model: HitMLP,
        features: HitFeatureConfig,
        mean: np.ndarray,
        std: np.ndarray,
        detection: HitDetectConfig | None = None,
        info: dict | None = None,
        context: RallyContext | None = None,
    ) -> None:
        mean = np.asarray(mean, dtype=np.float32).reshape(-1)
        std = np.asarray(std, dtype=np.float32).reshape(-1)
        if mean.shape != (features.dim,) or std.shape != (features.dim,):
            raise ValueError(
                f"mean and std must be ({features.dim},), got {mean.shape} and {std.shape}"
            )
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std)) and np.all(std > 0)):
            raise ValueError("mean must be finite and std finite and > 0")
        self.model = model.eval()
        self.features = features
        self.mean = mean
        self.std = std
        self.detection = detection if detection is not None else HitDetectConfig()
        self.info = dict(info or {})
        # The rally context stage (None: peak picking on the window probabilities alone).
        self.context = context

    # -- training --------------------------------------------------------------------------

    @classmethod
    def train(
        cls,
        clips_dir: str | os.PathLike,
        features: HitFeatureConfig | None = None,
        training: HitTrainConfig | None = None,
        detection: HitDetectConfig | None = None,
        progress: TrainProgress | None = None,
        context_progress: Callable[[int, int], None] | None = None,
        adapt_to: Sequence[tuple[np.ndarray, int]] = (),
    ) -> HitDetector:
        """Train on the labelled clips of `clips_dir` (labels.csv + audio files, the layout of
        `courtnav.synth.audio.write_hit_clips`), then, when `clips_dir/rallies` holds labelled
        tracks, fit the rally context on them (`fit_context`; `context_progress` as there).
        `adapt_to`, unlabelled broadcast sound ((samples, sample rate) each), adapts the
        classifier to it (`extract.hit_adapt`; up to `training.adapt_windows` windows of it,
        `training.adapt_weight`).
        Raises UserError for a missing or malformed directory or one without both labels."""
        from courtnav.synth.audio import read_hit_clips

        features = features if features is not None else HitFeatureConfig()
        training = training if training is not None else HitTrainConfig()
        try:
            clips = read_hit_clips(clips_dir)
        except (FileNotFoundError, ValueError) as exc:
            raise UserError(str(exc)) from exc
        labels = [c.label for c in clips]
        for needed in ("hit", "none"):
            if needed not in labels:
                raise UserError(f"{clips_dir}: labels.csv has no '{needed}' clips; need both")
        rng = np.random.default_rng(training.seed)
        is_val = _split(labels, training.val_fraction, rng)
        audio = [_read_clip(clip.path, features) for clip in clips]
        train_w, val_w = _training_windows(clips, audio, is_val, features, training, rng)
        x_train, y_train = train_w
        x_val, y_val = val_w
        for name, y in (("training", y_train), ("validation", y_val)):
            if not (np.any(y == 1) and np.any(y == 0)):
                raise UserError(
                    f"{clips_dir}: the {name} clips give no windows of both kinds (clips must "
                    f"be at least {features.window_s + features.n_fft / features.sample_rate:.2f}"
                    " s long with the onset inside)"
                )
        target = None
        if adapt_to and training.adapt_weight > 0:
            # Its own stream of draws, so that the clips' split and augmentation stay those of
            # the same seed without adaptation.
            own = np.random.default_rng([training.seed, 1])
            try:
                target = broadcast_windows(adapt_to, features, training.adapt_windows, own)
            except ValueError as exc:
                raise UserError(str(exc)) from exc
        model, mean, std, info = _fit(
            x_train, y_train, x_val, y_val, features, training, progress, target
        )
        info = {"clips": len(clips), **info}
        if "adapted" in info:
            seconds = sum(len(samples) / rate for samples, rate in adapt_to)
            info["adapted"] = {
                "tracks": len(adapt_to),
                "seconds": round(seconds, 1),
                **info["adapted"],
            }
        detector = cls(model, features, mean, std, detection, info)
        from courtnav.synth.rally_tracks import RALLIES_DIR

        rallies = Path(clips_dir) / RALLIES_DIR
        if (rallies / "labels.csv").is_file():
            detector.fit_context(rallies, seed=training.seed, progress=context_progress)
        return detector

    def fit_context(
        self,
        tracks_dir: str | os.PathLike,
        config: ContextConfig | None = None,
        folds: int = 4,
        seed: int = 0,
        tolerance: float = 0.04,
        progress: Callable[[int, int], None] | None = None,
    ) -> dict:
        """Fit the rally context stage on the labelled tracks of `tracks_dir` (the layout of
        `courtnav.synth.rally_tracks`) and use it from now on; returns what was measured.

        The threshold is chosen by cross-validation over whole tracks: the tracks are dealt
        into `folds` groups, each group's candidates scored by a model fitted on the others,
        and the threshold is the one with the best F1 (hits within `tolerance`) over all of
        them. The weights are then fitted on every track. With one track the threshold is
        `config.threshold`. UserError for an unreadable directory or candidates of one kind
        only. `progress` is called with (tracks done, tracks) as each track is heard.
        """
        from courtnav.synth.rally_tracks import read_rally_tracks

        config = config if config is not None else ContextConfig()
        if isinstance(folds, bool) or not isinstance(folds, int) or folds < 2:
            raise ValueError(f"folds must be an int >= 2, got {folds!r}")
        try:
            tracks = read_rally_tracks(tracks_dir)
        except (FileNotFoundError, ValueError) as exc:
            raise UserError(str(exc)) from exc
        if not tracks:
            raise UserError(f"{tracks_dir}: labels.csv lists no tracks")
        curves, feats, labels = [], [], []
        for track in tracks:
            x = _read_clip(track.path, self.features)
            times, p, attack = self._probabilities(x)
            scored = scored_frames(len(times), self.features)
            peaks, features = track_candidates(times, p, attack, config, scored)
            near = np.abs(times[peaks][:, None] - track.hits[None, :]) <= tolerance
            curves.append((x, times, p, attack, peaks, track.hits))
            feats.append(features)
            labels.append(near.any(axis=1).astype(np.int64))
            if progress is not None:
                progress(len(curves), len(tracks))

        def fit(which: Sequence[int]) -> RallyContext:
            x = np.concatenate([feats[k] for k in which])
            y = np.concatenate([labels[k] for k in which])
            try:
                return RallyContext.fit(x, y, config)
            except ValueError as exc:
                raise UserError(f"{tracks_dir}: cannot fit the rally context ({exc})") from exc

        context = fit(range(len(curves)))
        info: dict[str, Any] = {"tracks": len(curves)}
        if len(curves) > 1:
            rate = self.features.sample_rate
            group = np.random.default_rng(seed).permutation(len(curves)) % min(folds, len(curves))
            held_out = [np.zeros(0)] * len(curves)
            for g in np.unique(group):
                model = fit(np.flatnonzero(group != g))
                for k in np.flatnonzero(group == g):
                    _, _, p, _, peaks, _ = curves[k]
                    held_out[k] = model.keep_sure(p[peaks], model.probabilities(feats[k]))

            def f1(threshold: float, plain: bool = False) -> float:
                tp = fp = fn = 0
                for k, (x, times, p, attack, peaks, hits) in enumerate(curves):
                    if plain:
                        det = replace(self.detection, threshold=threshold)
                        pred = pick_hits(x, rate, times, p, det, attack)
                    else:
                        keep = held_out[k] >= threshold
                        pred = _refine_kept(
                            x, rate, times[peaks[keep]], held_out[k][keep], self.detection,
                            config.nms_s,
                        )  # fmt: skip
                    r = evaluate_hits(pred, hits, tolerance)
                    tp, fp, fn = tp + r["tp"], fp + r["fp"], fn + r["fn"]
                return 2 * tp / max(2 * tp + fp + fn, 1)

            grid = np.round(np.arange(0.1, 0.951, 0.05), 2)
            scores = np.array([f1(float(t)) for t in grid])
            # The middle of the best thresholds: where F1 is flat, the edge of the run is the
            # threshold most likely to lose on other tracks.
            tied = grid[scores >= scores.max() - 1e-9]
            best = float(tied[len(tied) // 2])
            context = RallyContext(
                replace(config, threshold=best),
                context.mean,
                context.std,
                context.weight,
                context.bias,
            )
            info |= {
                "folds": int(min(folds, len(curves))),
                "threshold": best,
                "cv_f1": round(float(scores.max()), 4),
                "cv_f1_without": round(f1(self.detection.threshold, plain=True), 4),
            }
        self.context = context
        self.info["context"] = info
        return info

    # -- files -----------------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> Path:
        """Write the model as safetensors, its configs and normalisation inside; returns path."""
        tensors = {
            f"model.{k}": v.detach().contiguous() for k, v in self.model.state_dict().items()
        }
        tensors["feature_mean"] = torch.from_numpy(self.mean.copy())
        tensors["feature_std"] = torch.from_numpy(self.std.copy())
        if self.context is not None:
            for name, value in self.context.arrays().items():
                tensors[f"context.{name}"] = torch.from_numpy(value)
        config = {
            "features": asdict(self.features),
            "detection": asdict(self.detection),
            "context": asdict(self.context.config) if self.context is not None else None,
            "hidden": list(_HIDDEN),
            "dropout": float(self.model.net[2].p),
            "info": self.info,
        }
        metadata = {
            "format": MODEL_FORMAT,
            "version": str(MODEL_VERSION),
            "config": json.dumps(config),
        }
        return write_safetensors(path, tensors, metadata)

    @classmethod
    def load(cls, path: str | os.PathLike) -> HitDetector:
        """Read a model written by `save`; UserError naming the file for anything else."""
        what = "courtnav hit detector"
        tensors, metadata = read_safetensors(
            path, framework="pt", what=what, format=MODEL_FORMAT, version=MODEL_VERSION
        )
        config = metadata_json(path, metadata, "config", what=what)
        try:
            features = _from_dict(HitFeatureConfig, config["features"])
            detection = _from_dict(HitDetectConfig, config["detection"])
            if list(config["hidden"]) != list(_HIDDEN):
                raise ValueError(f"hidden layers {config['hidden']}, expected {list(_HIDDEN)}")
            model = HitMLP(features.dim, float(config["dropout"]))
            state = {k[len("model.") :]: v for k, v in tensors.items() if k.startswith("model.")}
            load_weights(path, model, state, what="hit detector network")
            if not all(torch.isfinite(v).all() for v in state.values()):
                raise ValueError("non-finite weights")
            context = None
            if config.get("context") is not None:
                context = RallyContext.from_arrays(
                    _from_dict(ContextConfig, config["context"]),
                    {
                        k[len("context.") :]: v.numpy()
                        for k, v in tensors.items()
                        if k.startswith("context.")
                    },
                )
            return cls(
                model,
                features,
                tensors["feature_mean"].numpy(),
                tensors["feature_std"].numpy(),
                detection,
                config.get("info", {}),
                context,
            )
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise UserError(f"{path}: corrupt {what} ({exc.__class__.__name__}: {exc})") from exc

    # -- inference -------------------------------------------------------------------------

    def window_probabilities(self, windows: np.ndarray) -> np.ndarray:
        """P(hit) of raw window features `(M, dim)`: `(M,)` float64."""
        windows = np.asarray(windows, dtype=np.float32)
        if windows.ndim != 2 or windows.shape[1] != self.features.dim:
            raise ValueError(f"windows must be (M, {self.features.dim}), got {windows.shape}")
        out = np.empty(len(windows))
        with torch.no_grad(), _one_thread():
            for i in range(0, len(windows), 8192):
                z = torch.from_numpy((windows[i : i + 8192] - self.mean) / self.std)
                out[i : i + 8192] = torch.softmax(self.model(z), dim=1)[:, 1].double().numpy()
        return out

    def probabilities(self, samples: np.ndarray, sample_rate: int) -> tuple[np.ndarray, np.ndarray]:
        """P(hit) at every frame of a track: `(times (T,), p (T,))`, 0 where no whole window."""
        x = resample_for(samples, sample_rate, self.features)
        return self._probabilities(x)[:2]

    def _probabilities(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(times (T,), P(hit) (T,), attack (T,): each frame's largest band attack, dB).
        P is 0 outside `scored_frames`."""
        cfg = self.features
        frames = frame_features(x, cfg)
        p = np.zeros(len(frames))
        first, last = _scored_range(len(frames), cfg)
        for c0 in range(first, last + 1, 16384):
            centres = np.arange(c0, min(c0 + 16384, last + 1))
            p[centres] = self.window_probabilities(window_features(frames, centres, cfg))
        n_att = len(cfg.attack_bands_hz)
        attack = frames[:, -n_att:].max(axis=1) if n_att else np.zeros(len(frames))
        return frame_times(len(frames), cfg), p, attack.astype(np.float64)

    def detect(
        self,
        samples: np.ndarray,
        sample_rate: int,
        threshold: float | None = None,
        use_context: bool = True,
    ) -> np.ndarray:
        """Hit times in seconds from the first sample of `samples` `(N,)` or `(N, C)`: `(K,)`
        float64, ascending.

        With a rally context stage (and `use_context`), candidates are kept by their context
        P(hit) and `threshold` overrides the context's; otherwise by their window P(hit) and
        `threshold` overrides `detection.threshold`.
        """
        x = resample_for(samples, sample_rate, self.features)
        times, p, attack = self._probabilities(x)
        rate = self.features.sample_rate
        if self.context is not None and use_context:
            return pick_hits_in_context(
                x, rate, times, p, attack, self.context, self.detection, threshold,
                scored_frames(len(times), self.features),
            )  # fmt: skip
        det = self.detection
        if threshold is not None:
            det = replace(det, threshold=threshold)
        return pick_hits(x, rate, times, p, det, attack)

    def candidates(
        self, samples: np.ndarray, sample_rate: int, floor: float = 0.05
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """Every hit candidate of `samples` `(N,)` or `(N, C)`, kept or not, for a caller
        that weighs them with other evidence (`extract.hit_fusion`): `(times (K,) s
        ascending, scores (K,), threshold)`.

        With a rally context the candidates are the context's, scored by its P(hit), and
        `threshold` is the context's; otherwise the peaks of the frame P(hit) over `floor`
        (one per `detection.nms_s`, past the contrast test when it is set), scored by P(hit),
        and `threshold` is `detection.threshold`. Times are refined to the attack as
        `detect` refines them, so the candidates at or over `threshold` are its hits.
        """
        x = resample_for(samples, sample_rate, self.features)
        times, p, attack = self._probabilities(x)
        det = self.detection
        if self.context is not None:
            peaks, score = self.context.score(
                times, p, attack, scored_frames(len(times), self.features)
            )
            threshold = self.context.config.threshold
        else:
            if len(p) < 3:
                return np.zeros(0), np.zeros(0), float(det.threshold)
            step = float(np.median(np.diff(times)))
            peaks, _ = signal.find_peaks(
                np.concatenate([[0.0], p, [0.0]]),
                height=floor,
                distance=max(1, int(round(det.nms_s / step))),
            )
            peaks -= 1
            if det.min_contrast_db is not None and len(peaks):
                contrast = attack_contrast(attack, peaks, int(round(det.context_s / step)))
                peaks = peaks[contrast >= det.min_contrast_db]
            score = p[peaks]
            threshold = det.threshold
        rate = self.features.sample_rate
        refined = refine_onsets(x, rate, times[peaks], det.refine_s, det.refine_highpass_hz)
        order = np.argsort(refined, kind="stable")
        return refined[order], np.asarray(score, dtype=np.float64)[order], float(threshold)

    def detect_file(
        self,
        video_path: str | os.PathLike,
        threshold: float | None = None,
        use_context: bool = True,
    ) -> np.ndarray:
        """Hit times (s, on the video's clock) in the sound of a video or audio file: `(K,)`."""
        from courtnav.extract.media import read_audio

        x, rate = read_audio(video_path, self.features.sample_rate, mono=True)
        return self.detect(x, rate, threshold, use_context)


def pick_hits(
    x: np.ndarray,
    sample_rate: int,
    times: np.ndarray,
    p: np.ndarray,
    config: HitDetectConfig,
    attack: np.ndarray | None = None,
) -> np.ndarray:
    """Hit times `(K,)` ascending from frame probabilities `p` `(T,)` at `times` `(T,)`.

    Peaks above the threshold, one per `nms_s`; with `attack` `(T,)` (each frame's attack
    strength, dB) and `config.min_contrast_db` set, only peaks that stand out from their
    context; each refined to its attack in `x` `(N,)`.
    """
    times = np.asarray(times, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    if times.shape != p.shape or times.ndim != 1:
        raise ValueError(f"times and p must be matching (T,) arrays, got {times.shape}, {p.shape}")
    if len(p) < 3:
        return np.zeros(0)
    step = float(np.median(np.diff(times)))
    peaks, _ = signal.find_peaks(
        np.concatenate([[0.0], p, [0.0]]),
        height=config.threshold,
        distance=max(1, int(round(config.nms_s / step))),
    )
    peaks -= 1
    if attack is not None and config.min_contrast_db is not None and len(peaks):
        attack = np.asarray(attack, dtype=np.float64)
        if attack.shape != p.shape:
            raise ValueError(f"attack must be {p.shape} like p, got {attack.shape}")
        contrast = attack_contrast(attack, peaks, int(round(config.context_s / step)))
        peaks = peaks[contrast >= config.min_contrast_db]
    return _refine_kept(x, sample_rate, times[peaks], p[peaks], config, config.nms_s)


def pick_hits_in_context(
    x: np.ndarray,
    sample_rate: int,
    times: np.ndarray,
    p: np.ndarray,
    attack: np.ndarray,
    context: RallyContext,
    detection: HitDetectConfig,
    threshold: float | None = None,
    scored: np.ndarray | None = None,
) -> np.ndarray:
    """Hit times `(K,)` ascending: the candidates of `p` `(T,)` whose rally context P(hit)
    is at least `threshold` (default `context.config.threshold`), refined to their attack in
    `x` `(N,)` as `pick_hits` does with `detection`'s refinement settings, one per
    `context.config.nms_s` (the most probable). `scored` `(T,)` bool: the frames the
    classifier scored (`scored_frames`; default all)."""
    threshold = context.config.threshold if threshold is None else float(threshold)
    if not 0.0 < threshold < 1.0:
        raise ValueError(f"threshold must be in (0, 1), got {threshold}")
    peaks, probability = context.score(times, p, attack, scored)
    keep = probability >= threshold
    return _refine_kept(
        x, sample_rate, times[peaks[keep]], probability[keep], detection, context.config.nms_s
    )


def _refine_kept(
    x: np.ndarray,
    sample_rate: int,
    times: np.ndarray,
    scores: np.ndarray,
    detection: HitDetectConfig,
    nms_s: float,
) -> np.ndarray:
    """Kept candidates at `times` `(K,)` refined to their attack, the best-scoring one per
    `nms_s`: `(K',)` ascending."""
    hit_t = refine_onsets(x, sample_rate, times, detection.refine_s, detection.refine_highpass_hz)
    return _suppress(hit_t, scores, nms_s)


def attack_contrast(attack: np.ndarray, frames: np.ndarray, context: int) -> np.ndarray:
    """How far each candidate frame's attack stands out, dB: `(K,)` for `frames` `(K,)`.

    The largest `attack` `(T,)` within 2 frames of the candidate less the 90th percentile of
    `attack` over the `context` frames either side (the 3 frames either side of the
    candidate left out, being the candidate's own sound).
    """
    attack = np.asarray(attack, dtype=np.float64)
    out = np.empty(len(frames))
    n = len(attack)
    for i, k in enumerate(np.asarray(frames, dtype=np.int64)):
        own = attack[max(k - 2, 0) : k + 3].max()
        around = np.concatenate(
            [attack[max(k - context, 0) : max(k - 3, 0)], attack[min(k + 4, n) : k + context + 1]]
        )
        out[i] = own - (np.percentile(around, 90) if around.size else -np.inf)
    return out


def _suppress(times: np.ndarray, scores: np.ndarray, gap: float) -> np.ndarray:
    """Greedy non-maximum suppression: the best-scoring time first, none within `gap`."""
    keep: list[float] = []
    for k in np.argsort(-scores, kind="stable"):
        if all(abs(times[k] - t) >= gap for t in keep):
            keep.append(float(times[k]))
    return np.sort(np.asarray(keep, dtype=np.float64))


# ----------------------------------------------------------------------------------------------
# Evaluation
# ----------------------------------------------------------------------------------------------


def audible_hits(
    full: np.ndarray,
    hits_only: np.ndarray,
    times: np.ndarray,
    sample_rate: int,
    min_db: float = 6.0,
) -> np.ndarray:
    """Which hits of a synthetic track rise `min_db` over the rest of its mix: `(K,)` bool.

    `full` and `hits_only` `(N,)` or `(N, C)` are the same render with all layers and with
    the hits alone; a hit at `times` `(K,)` (s) is audible when the highest 5 ms energy of
    its first 25 ms in `hits_only` is `min_db` over the median 5 ms energy of the rest of the
    mix within 0.3 s of it.
    """
    hits = _as_mono(hits_only, "hits_only").astype(np.float64)
    mix = _as_mono(full, "full").astype(np.float64)
    if len(mix) != len(hits):
        raise ValueError(f"full and hits_only differ in length: {len(mix)} vs {len(hits)}")
    rest = mix - hits
    sample_rate = _check_rate(sample_rate)
    w = max(int(0.005 * sample_rate), 1)
    box = np.ones(w) / w
    out = np.zeros(len(np.atleast_1d(times)), dtype=bool)
    for k, t in enumerate(np.atleast_1d(np.asarray(times, dtype=np.float64))):
        i = int(round(t * sample_rate))
        own = hits[max(i, 0) : i + 5 * w]
        around = rest[max(i - 60 * w, 0) : i + 60 * w]
        if len(own) < w or len(around) < w:
            continue
        peak = np.convolve(own**2, box, "valid").max()
        floor = np.median(np.convolve(around**2, box, "valid")) + 1e-20
        out[k] = 10.0 * np.log10(peak / floor + 1e-20) >= min_db
    return out


__all__ = [
    "MODEL_FORMAT",
    "HitDetectConfig",
    "HitDetector",
    "HitFeatureConfig",
    "HitMLP",
    "HitTrainConfig",
    "attack_contrast",
    "attack_strength",
    "audible_hits",
    "augment",
    "clip_windows",
    "evaluate_hits",
    "frame_features",
    "frame_times",
    "pick_hits",
    "pick_hits_in_context",
    "refine_onsets",
    "resample_for",
    "scored_frames",
    "valid_centres",
    "window_features",
]
