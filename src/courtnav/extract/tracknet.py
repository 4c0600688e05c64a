"""A TrackNet ball heatmap network: three consecutive frames in, the ball's heatmap out.

The layout is the public PyTorch TrackNet for tennis (yastrebksv/TrackNet, ``BallTrackerNet``):
nine input channels (the frames ``t``, ``t-1``, ``t-2``, BGR each, scaled to [0, 1], at
640x360), a VGG-style encoder of 3x3 convolution blocks (``conv1``..``conv10``, each
``Conv2d -> ReLU -> BatchNorm2d`` in a ``block`` Sequential, three 2x2 max pools) and a mirrored
decoder (``conv11``..``conv18``, nearest-neighbour 2x upsampling), ending in ``out_channels``
maps at the input resolution. Module and parameter names are that model's, so its state dict
(a user's file: nothing is downloaded) loads as it is: 256 output classes per pixel, the
heatmap being the arg-max class / 255.

Our own default is the same network at a quarter of the width with one output map (a sigmoid
heatmap, trained with a focal-weighted binary cross-entropy on a Gaussian target), small
enough to train on a CPU from synthetic matches (``train_tracknet``, on crops around the
ball) and saved as safetensors with its config in the file's metadata.

:class:`NetworkDetector` turns heatmap peaks into candidates of ``courtnav.extract.ball`` (the
same trajectory stage links them): threshold, connected components, heat-weighted centroid.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import torch
from numpy.typing import NDArray
from torch import nn

from courtnav.errors import UserError
from courtnav.extract.ball import (
    N_CAND,
    FrameCandidates,
    _check_bgr,
    _check_int,
    _check_positive,
    evaluate_ball,
)
from courtnav.model_file import load_weights, metadata_json, read_safetensors, write_safetensors

FORMAT = "courtnav-tracknet"
PUBLIC_WIDTHS = (64, 128, 256, 512)
PUBLIC_CLASSES = 256
N_BLOCKS = 18


# --- the network -------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackNetConfig:
    """The network's shape and read-out.

    ``widths`` channels at the four resolutions (the public model: 64, 128, 256, 512);
    ``out_channels`` 1 (sigmoid heatmap) or 256 (the public model's per-pixel classes);
    ``height``/``width`` of the network input (frames are resized to it); ``sigma`` of the
    Gaussian target in input pixels; ``threshold`` heat a peak needs to be a candidate.
    """

    widths: tuple[int, int, int, int] = (16, 32, 64, 128)
    out_channels: int = 1
    height: int = 360
    width: int = 640
    sigma: float = 2.5
    threshold: float = 0.5

    def __post_init__(self) -> None:
        widths = tuple(self.widths)
        if len(widths) != 4:
            raise ValueError(f"TrackNetConfig.widths must have 4 entries, got {widths}")
        for w in widths:
            _check_int("TrackNetConfig", "widths entry", w, 1)
        object.__setattr__(self, "widths", widths)
        if self.out_channels not in (1, PUBLIC_CLASSES):
            raise ValueError(
                f"TrackNetConfig.out_channels must be 1 or 256, got {self.out_channels}"
            )
        for name in ("height", "width"):
            value = getattr(self, name)
            _check_int("TrackNetConfig", name, value, 16)
            if value % 8:
                raise ValueError(f"TrackNetConfig.{name} must be a multiple of 8, got {value}")
        _check_positive("TrackNetConfig", "sigma", self.sigma)
        if not 0 < self.threshold < 1:
            raise ValueError(f"TrackNetConfig.threshold must be in (0, 1), got {self.threshold}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> TrackNetConfig:
        known = {k: data[k] for k in cls.__dataclass_fields__ if k in data}
        if "widths" in known:
            known["widths"] = tuple(known["widths"])
        return cls(**known)


class ConvBlock(nn.Module):
    """3x3 convolution, ReLU, batch norm (in that order, as the public model)."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.block = nn.Sequential(
            nn.Conv2d(in_channels, out_channels, kernel_size=3, padding=1, bias=True),
            nn.ReLU(),
            nn.BatchNorm2d(out_channels),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.block(x)


class BallTrackerNet(nn.Module):
    """TrackNet: (B, 9, H, W) frames -> (B, out_channels, H, W) logits."""

    def __init__(self, widths: Sequence[int] = PUBLIC_WIDTHS, out_channels: int = 256) -> None:
        super().__init__()
        a, b, c, d = widths
        chans = [
            (9, a),
            (a, a),
            (a, b),
            (b, b),
            (b, c),
            (c, c),
            (c, c),
            (c, d),
            (d, d),
            (d, d),
            (d, c),
            (c, c),
            (c, c),
            (c, b),
            (b, b),
            (b, a),
            (a, a),
            (a, out_channels),
        ]
        for k, (cin, cout) in enumerate(chans, start=1):
            setattr(self, f"conv{k}", ConvBlock(cin, cout))
        for k in (1, 2, 3):
            setattr(self, f"pool{k}", nn.MaxPool2d(kernel_size=2, stride=2))
            setattr(self, f"ups{k}", nn.Upsample(scale_factor=2))
        self.out_channels = out_channels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        stages = [
            (1, 2, "pool1"),
            (3, 4, "pool2"),
            (5, 7, "pool3"),
            (8, 10, "ups1"),
            (11, 13, "ups2"),
            (14, 15, "ups3"),
            (16, 18, None),
        ]
        for first, last, after in stages:
            for k in range(first, last + 1):
                x = getattr(self, f"conv{k}")(x)
            if after is not None:
                x = getattr(self, after)(x)
        return x


def heatmap(logits: torch.Tensor) -> torch.Tensor:
    """(B, C, H, W) logits -> (B, H, W) heat in [0, 1]: the sigmoid of a single map, or for the
    public 256-class model its arg-max class / 255."""
    if logits.shape[1] == 1:
        return torch.sigmoid(logits[:, 0])
    return logits.argmax(dim=1).to(torch.float32) / (logits.shape[1] - 1)


def _expected_shapes(widths: Sequence[int], out_channels: int) -> dict[str, tuple[int, ...]]:
    net = BallTrackerNet(widths, out_channels)
    return {k: tuple(v.shape) for k, v in net.state_dict().items()}


@contextmanager
def _threads(n: int | None):
    before = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


class TrackNetModel:
    """A network with its config: frames in, heatmaps and candidates out; save and load."""

    def __init__(
        self,
        config: TrackNetConfig | None = None,
        net: BallTrackerNet | None = None,
        info: dict | None = None,
    ) -> None:
        self.config = config or TrackNetConfig()
        self.net = net or BallTrackerNet(self.config.widths, self.config.out_channels)
        if self.net.out_channels != self.config.out_channels:
            raise ValueError("net.out_channels does not match config.out_channels")
        self.net.eval()
        self.info = dict(info or {})

    # -- inference -----------------------------------------------------------------------------

    def prepare(self, bgr: NDArray[np.uint8]) -> NDArray[np.float32]:
        """One frame -> (3, height, width) float32 in [0, 1], BGR order (the public model's)."""
        bgr = _check_bgr(bgr)
        cfg = self.config
        img = bgr
        if bgr.shape[:2] != (cfg.height, cfg.width):
            shrink = bgr.shape[1] > cfg.width
            interp = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
            img = cv2.resize(bgr, (cfg.width, cfg.height), interpolation=interp)
        return np.ascontiguousarray(img.transpose(2, 0, 1), dtype=np.float32) / 255.0

    def predict(self, stacks: NDArray[np.float32]) -> NDArray[np.float32]:
        """(B, 9, height, width) stacked frames (t, t-1, t-2) -> (B, height, width) heat."""
        x = np.asarray(stacks, dtype=np.float32)
        if x.ndim != 4 or x.shape[1] != 9 or x.shape[2] % 8 or x.shape[3] % 8:
            raise ValueError(f"stacks must be (B, 9, H, W) with H, W multiples of 8, got {x.shape}")
        with torch.no_grad():
            return heatmap(self.net(torch.from_numpy(x))).numpy()

    def candidates(
        self, heat: NDArray[np.float32], frame_size: tuple[int, int], max_candidates: int = 8
    ) -> NDArray[np.float64]:
        """Heat (h, w) -> candidates (K, 8) in the pixels of a frame of ``frame_size``
        (height, width): components above the threshold, heat-weighted centroids, score
        ``3 x peak heat``."""
        return heat_candidates(heat, self.config.threshold, frame_size, max_candidates)

    # -- files ---------------------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> Path:
        """Write safetensors weights with the config (and training info) as metadata."""
        path = Path(path)
        if path.is_dir():
            raise UserError(f"{path}: is a directory; give a model file path")
        tensors = {k: v.detach().contiguous().clone() for k, v in self.net.state_dict().items()}
        metadata = {
            "format": FORMAT,
            "config": json.dumps(self.config.to_dict()),
            "info": json.dumps(self.info, default=_jsonable),
        }
        return write_safetensors(path, tensors, metadata)


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def heat_candidates(
    heat: NDArray, threshold: float, frame_size: tuple[int, int], max_candidates: int = 8
) -> NDArray[np.float64]:
    """Peaks of a heatmap (h, w) as ball candidates (K, 8) in a frame of ``frame_size``
    (height, width): connected components of heat >= ``threshold``, each at its heat-weighted
    centroid, score 3 x its peak heat, best first."""
    heat = np.asarray(heat, dtype=np.float32)
    if heat.ndim != 2:
        raise ValueError(f"heat must be (h, w), got {heat.shape}")
    if not np.isfinite(heat).all():
        raise ValueError("heat must be finite")
    H, W = frame_size
    mask = (heat >= threshold).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return np.zeros((0, N_CAND))
    from scipy import ndimage

    ids = np.arange(1, n)
    peak = np.asarray(ndimage.maximum(heat, labels, ids), dtype=np.float64)
    com = np.asarray(ndimage.center_of_mass(heat, labels, ids), dtype=np.float64).reshape(-1, 2)
    sx, sy = W / heat.shape[1], H / heat.shape[0]
    u = (com[:, 1] + 0.5) * sx - 0.5
    v = (com[:, 0] + 0.5) * sy - 0.5
    area = stats[1:, cv2.CC_STAT_AREA] * sx * sy
    order = np.argsort(-peak)[:max_candidates]
    zeros = np.zeros(len(order))
    return np.column_stack(
        [
            u[order],
            v[order],
            3.0 * peak[order],
            area[order],
            255.0 * peak[order],
            zeros,
            np.ones(len(order)),
            zeros,
            zeros,
        ]
    )


# --- loading -----------------------------------------------------------------------------------


def load_ball_model(path: str | os.PathLike) -> TrackNetModel:
    """A TrackNet from ``path``: our safetensors file, or a PyTorch state dict in the public
    TrackNet layout (``torch.load(weights_only=True)``; widths and classes read from it).
    UserError naming the file for anything else."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such model file")
    # A safetensors file starts with the 8-byte length of its JSON header, then "{".
    with open(path, "rb") as fh:
        head = fh.read(9)
    if len(head) == 9 and head[8:9] == b"{":
        return _load_safetensors(path)
    return load_public_tracknet(path)


def _load_safetensors(path: Path) -> TrackNetModel:
    what = "courtnav TrackNet model"
    tensors, metadata = read_safetensors(path, framework="pt", what=what, format=FORMAT)
    try:
        config = TrackNetConfig.from_dict(metadata_json(path, metadata, "config", what=what))
    except (KeyError, ValueError, TypeError) as exc:
        raise UserError(f"{path}: bad TrackNet config in the metadata ({exc})") from exc
    info = metadata_json(path, metadata, "info", what=what, default={})
    net = BallTrackerNet(config.widths, config.out_channels)
    load_weights(path, net, tensors, what="TrackNet network")
    return TrackNetModel(config, net, info)


def load_public_tracknet(path: str | os.PathLike, threshold: float = 0.5) -> TrackNetModel:
    """The public PyTorch TrackNet (yastrebksv/TrackNet ``BallTrackerNet``) from its state dict
    at ``path``; its widths and output classes are read from the tensors, the input is 640x360.
    UserError naming the file when it is not such a state dict."""
    path = Path(path)
    try:
        state = torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception as exc:  # pickle, zip and torch errors all mean "not a state dict"
        raise UserError(
            f"{path}: not a PyTorch state dict that loads with weights_only=True "
            f"({type(exc).__name__}: {exc})"
        ) from exc
    if isinstance(state, dict):
        for key in ("state_dict", "model_state_dict", "model"):
            if isinstance(state.get(key), dict):
                state = state[key]
                break
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise UserError(f"{path}: not a state dict of tensors (got {type(state).__name__})")
    state = {k.removeprefix("module."): v for k, v in state.items()}
    try:
        widths = tuple(int(state[f"conv{k}.block.0.weight"].shape[0]) for k in (1, 3, 5, 8))
        out_channels = int(state["conv18.block.0.weight"].shape[0])
    except KeyError as exc:
        raise UserError(
            f"{path}: not a TrackNet state dict (no {exc.args[0]}; expected the "
            f"BallTrackerNet layout conv1..conv18.block.0/2)"
        ) from exc
    try:
        config = TrackNetConfig(widths=widths, out_channels=out_channels, threshold=threshold)
    except ValueError as exc:
        raise UserError(f"{path}: unsupported TrackNet shape ({exc})") from exc
    net = BallTrackerNet(widths, out_channels)
    load_weights(path, net, state, what="TrackNet network")
    return TrackNetModel(config, net, {"source": str(path), "layout": "yastrebksv/TrackNet"})


# --- the pipeline detector ---------------------------------------------------------------------


class NetworkDetector:
    """Candidates from a TrackNet over the latest three distinct frames (``ball.Detector``).

    The first two frames of a shot repeat the earliest frame in the missing slots; a frame
    with (almost) no change is a repeat, like the classic detector's test."""

    def __init__(
        self, model: TrackNetModel, max_candidates: int = 8, threads: int | None = None
    ) -> None:
        self.model = model
        self.max_candidates = max_candidates
        self.threads = threads
        self.reset()

    def reset(self) -> None:
        self._frames: list[NDArray[np.float32]] = []

    def detect(self, bgr: NDArray[np.uint8]) -> FrameCandidates:
        x = self.model.prepare(bgr)
        status = "ok"
        if self._frames:
            changed = int((np.abs(x - self._frames[-1]).max(axis=0) > 12 / 255).sum())
            if changed <= 8 * x.shape[1] * x.shape[2] / (640 * 360):
                return FrameCandidates(np.zeros((0, N_CAND)), "duplicate")
            if float(np.abs(x - self._frames[-1]).mean()) > 25 / 255:
                self._frames = []
                status = "cut"
        self._frames = ([x] + self._frames)[:3]
        frames = self._frames + [self._frames[-1]] * (3 - len(self._frames))
        with _threads(self.threads):
            heat = self.model.predict(np.concatenate(frames)[None])[0]
        cands = self.model.candidates(heat, bgr.shape[:2], self.max_candidates)
        return FrameCandidates(cands, status)


# --- training ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class BallTrainConfig:
    """Training on synthetic matches: ``samples_per_match`` frames drawn from each match's
    matchplay frames (``positive_fraction`` with the ball visible), cut to ``crop`` (height,
    width, network input px) windows around the ball (anywhere for the others), the latest
    ``val_fraction`` of each match's frames for validation; Adam with ``learning_rate``,
    ``batch_size``; ``epochs``; ``seed``; ``threads`` for torch (None: torch's default)."""

    epochs: int = 10
    batch_size: int = 8
    learning_rate: float = 2e-3
    samples_per_match: int = 400
    positive_fraction: float = 0.85
    crop: tuple[int, int] = (96, 160)
    val_fraction: float = 0.15
    seed: int = 0
    threads: int | None = None

    def __post_init__(self) -> None:
        own = "BallTrainConfig"
        _check_int(own, "epochs", self.epochs, 1)
        _check_int(own, "batch_size", self.batch_size, 1)
        _check_int(own, "samples_per_match", self.samples_per_match, 4)
        _check_int(own, "seed", self.seed, 0)
        _check_positive(own, "learning_rate", self.learning_rate)
        if not 0 <= self.positive_fraction <= 1:
            raise ValueError(f"{own}.positive_fraction must be in [0, 1]")
        if not 0 < self.val_fraction < 0.5:
            raise ValueError(f"{own}.val_fraction must be in (0, 0.5)")
        crop = tuple(self.crop)
        if len(crop) != 2 or any(
            isinstance(c, bool) or not isinstance(c, int) or c < 16 or c % 8 for c in crop
        ):
            raise ValueError(f"{own}.crop must be (height, width), multiples of 8 >= 16")
        object.__setattr__(self, "crop", crop)
        if self.threads is not None:
            _check_int(own, "threads", self.threads, 1)


@dataclass
class _Samples:
    x: NDArray[np.float32]  # (N, 9, h, w)
    uv: NDArray[np.float64]  # (N, 2) ball in crop pixels (network input scale), NaN if none
    scale: NDArray[np.float64]  # (N,) frame px per network px, for errors in frame pixels


TrainProgress = Callable[[int, int, float, float, float], None]


def _read_truth(match_dir: Path) -> tuple[pd.DataFrame, Path]:
    video, truth_path = match_dir / "match.mp4", match_dir / "truth.parquet"
    if not video.is_file() or not truth_path.is_file():
        raise UserError(
            f"{match_dir}: not a synthetic match (needs match.mp4 and truth.parquet, "
            f"from `courtnav synth match`)"
        )
    try:
        truth = pd.read_parquet(truth_path)
    except Exception as exc:
        raise UserError(f"{truth_path}: cannot read the ground truth ({exc})") from exc
    needed = {"frame", "scene", "shot", "ball_u", "ball_v", "ball_visible"}
    if not needed <= set(truth.columns):
        raise UserError(f"{truth_path}: missing columns {sorted(needed - set(truth.columns))}")
    return truth.sort_values("frame").reset_index(drop=True), video


def _match_samples(
    match_dir: Path, net: TrackNetConfig, cfg: BallTrainConfig, rng: np.random.Generator
) -> tuple[_Samples, _Samples]:
    """Crops of three consecutive frames from one match: (train, validation)."""
    from courtnav.extract.media import iter_frames, probe

    truth, video = _read_truth(match_dir)
    info = probe(video)
    frame = truth["frame"].to_numpy()
    main = (truth["scene"] == "matchplay").to_numpy()
    shot = truth["shot"].to_numpy()
    ok = np.zeros(len(truth), bool)
    ok[2:] = main[2:] & main[1:-1] & main[:-2] & (shot[2:] == shot[:-2])
    visible = truth["ball_visible"].to_numpy(bool)
    pos, neg = np.nonzero(ok & visible)[0], np.nonzero(ok & ~visible)[0]
    n_pos = min(len(pos), int(round(cfg.samples_per_match * cfg.positive_fraction)))
    n_neg = min(len(neg), cfg.samples_per_match - n_pos)
    rows = np.sort(
        np.concatenate(
            [rng.choice(pos, n_pos, replace=False), rng.choice(neg, n_neg, replace=False)]
        )
    )
    if len(rows) < 4:
        raise UserError(f"{match_dir}: too few matchplay frames to train on")
    sx, sy = net.width / info.width, net.height / info.height
    ch, cw = cfg.crop
    uv_net = np.column_stack(
        [
            (truth["ball_u"].to_numpy() + 0.5) * sx - 0.5,
            (truth["ball_v"].to_numpy() + 0.5) * sy - 0.5,
        ]
    )
    # Each sample's crop corner: the ball somewhere inside (a random offset), or anywhere.
    corner = np.zeros((len(rows), 2), int)
    for k, r in enumerate(rows):
        if visible[r] and np.isfinite(uv_net[r]).all():
            cx = uv_net[r, 0] - rng.uniform(0.15, 0.85) * cw
            cy = uv_net[r, 1] - rng.uniform(0.15, 0.85) * ch
        else:
            cx, cy = rng.uniform(0, net.width - cw), rng.uniform(0, net.height - ch)
        corner[k] = (int(np.clip(cx, 0, net.width - cw)), int(np.clip(cy, 0, net.height - ch)))
    want: dict[int, list[tuple[int, int]]] = {}
    for k, r in enumerate(rows):
        for slot in range(3):
            want.setdefault(int(frame[r - slot]), []).append((k, slot))
    x = np.zeros((len(rows), 9, ch, cw), np.float32)
    model = TrackNetModel(net)
    last = max(want)
    for index, _, bgr in iter_frames(video):
        if index in want:
            img = model.prepare(bgr)
            for k, slot in want[index]:
                x0, y0 = corner[k]
                x[k, 3 * slot : 3 * slot + 3] = img[:, y0 : y0 + ch, x0 : x0 + cw]
        if index >= last:
            break
    uv = np.where(visible[rows, None], uv_net[rows] - corner, np.nan)
    scale = np.full(len(rows), 0.5 * (1 / sx + 1 / sy))
    # The latest frames of the match validate: neighbouring frames are nearly alike.
    split = frame[rows] >= np.quantile(frame[main], 1 - cfg.val_fraction)
    pick = lambda m: _Samples(x[m], uv[m], scale[m])  # noqa: E731
    return pick(~split), pick(split)


def _targets(uv: NDArray[np.float64], shape: tuple[int, int], sigma: float) -> torch.Tensor:
    """Gaussian heat targets (N, h, w) peaking at 1 on each ``uv`` (none where NaN)."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    out = np.zeros((len(uv), h, w), np.float32)
    for k, (u, v) in enumerate(uv):
        if np.isfinite(u):
            out[k] = np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * sigma**2))
    return torch.from_numpy(out)


def focal_bce(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """TrackNetV2's weighted binary cross-entropy: each pixel's loss weighted by how wrong it
    is, so the few ball pixels are not drowned by the background. logits (B, 1, h, w),
    target (B, h, w) in [0, 1]."""
    p = torch.sigmoid(logits[:, 0]).clamp(1e-6, 1 - 1e-6)
    loss = -(target * (1 - p) ** 2 * torch.log(p) + (1 - target) * p**2 * torch.log(1 - p))
    return loss.mean()


def _crop_scores(model: TrackNetModel, data: _Samples, tol_px: float = 4.0) -> dict:
    """Detection scores on validation crops (the best peak, errors in frame pixels)."""
    heat = np.concatenate([model.predict(data.x[i : i + 32]) for i in range(0, len(data.x), 32)])
    pred = np.full((len(heat), 2), np.nan)
    for k, h in enumerate(heat):
        c = heat_candidates(h, model.config.threshold, h.shape, 1)
        if len(c):
            pred[k] = c[0, :2]
    pv = np.isfinite(pred).all(axis=1)
    tv = np.isfinite(data.uv).all(axis=1)
    s = data.scale[:, None]
    return evaluate_ball(np.nan_to_num(pred) * s, pv, np.nan_to_num(data.uv) * s, tv, tol_px)


def train_tracknet(
    match_dirs: Sequence[str | os.PathLike],
    net: TrackNetConfig | None = None,
    training: BallTrainConfig | None = None,
    progress: TrainProgress | None = None,
) -> TrackNetModel:
    """Train a TrackNet on synthetic matches (directories from ``courtnav synth match``).

    ``progress(epoch, epochs, train_loss, val_loss, val_f1)`` after each epoch; the weights of
    the epoch with the lowest validation loss are kept. ``model.info`` holds the sample
    counts, the best epoch, its validation loss and its validation precision/recall/F1 within
    4 px (frame pixels, on the validation crops)."""
    net = net or TrackNetConfig()
    cfg = training or BallTrainConfig()
    if not match_dirs:
        raise UserError("give at least one synthetic match directory to train on")
    if net.out_channels != 1:
        raise ValueError("training supports the single-map (sigmoid) network only")
    start = time.perf_counter()
    rng = np.random.default_rng(cfg.seed)
    parts = [_match_samples(Path(d), net, cfg, rng) for d in match_dirs]
    train = _Samples(
        *(np.concatenate([getattr(p[0], f) for p in parts]) for f in ("x", "uv", "scale"))
    )
    val = _Samples(
        *(np.concatenate([getattr(p[1], f) for p in parts]) for f in ("x", "uv", "scale"))
    )
    if len(val.x) == 0:
        raise UserError("no validation frames: give longer matches")
    shape = cfg.crop
    val_t = _targets(val.uv, shape, net.sigma)
    model = TrackNetModel(net)
    best: tuple[float, dict | None, int, dict] = (math.inf, None, 0, {})
    history = []
    with torch.random.fork_rng(devices=[]), _threads(cfg.threads):
        torch.manual_seed(cfg.seed)
        model.net = BallTrackerNet(net.widths, net.out_channels)
        # Start from "no ball anywhere" (heat ~2 %), as for focal losses in detectors: a
        # sigmoid at 0.5 everywhere spends the first hundreds of steps only pushing the
        # background down.
        with torch.no_grad():
            model.net.conv18.block[2].bias.fill_(-4.0)
        optimiser = torch.optim.Adam(model.net.parameters(), lr=cfg.learning_rate)
        order = torch.Generator().manual_seed(cfg.seed)
        for epoch in range(1, cfg.epochs + 1):
            model.net.train()
            perm = torch.randperm(len(train.x), generator=order).numpy()
            total = 0.0
            for i in range(0, len(perm), cfg.batch_size):
                idx = perm[i : i + cfg.batch_size]
                xb, uvb = train.x[idx], train.uv[idx].copy()
                flip = rng.random(len(idx)) < 0.5
                xb = np.where(flip[:, None, None, None], xb[..., ::-1], xb)
                uvb[flip, 0] = shape[1] - 1 - uvb[flip, 0]
                loss = focal_bce(
                    model.net(torch.from_numpy(np.ascontiguousarray(xb))),
                    _targets(uvb, shape, net.sigma),
                )
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
                total += float(loss.detach()) * len(idx)
            model.net.eval()
            with torch.no_grad():
                val_loss = float(
                    np.mean(
                        [
                            float(
                                focal_bce(
                                    model.net(torch.from_numpy(val.x[i : i + 32])),
                                    val_t[i : i + 32],
                                )
                            )
                            * len(val.x[i : i + 32])
                            for i in range(0, len(val.x), 32)
                        ]
                    )
                    * math.ceil(len(val.x) / 32)
                    / len(val.x)
                )
            scores = _crop_scores(model, val)
            train_loss = total / len(perm)
            history.append(
                {
                    "epoch": epoch,
                    "train_loss": train_loss,
                    "val_loss": val_loss,
                    "val_f1": scores["f1"],
                }
            )
            if val_loss < best[0]:
                state = {k: v.clone() for k, v in model.net.state_dict().items()}
                best = (val_loss, state, epoch, scores)
            if progress is not None:
                progress(epoch, cfg.epochs, train_loss, val_loss, scores["f1"])
    assert best[1] is not None
    model.net.load_state_dict(best[1])
    model.net.eval()
    model.info = {
        "matches": [str(d) for d in match_dirs],
        "train_samples": len(train.x),
        "val_samples": len(val.x),
        "best_epoch": best[2],
        "val_loss": best[0],
        "val_precision": best[3]["precision"],
        "val_recall": best[3]["recall"],
        "val_f1": best[3]["f1"],
        "val_median_error_px": best[3]["median_error_px"],
        "history": history,
        "training": asdict(cfg),
        "seconds": time.perf_counter() - start,
    }
    return model
