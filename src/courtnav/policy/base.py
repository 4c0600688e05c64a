"""The one interface every planner implements (diffusion, ACT, FCR, AE+FCR).

Using a policy::

    policy = make_policy("fcr", WindowConfig("post", "image"), seed=0, train=TrainConfig(...))
    log = policy.fit(train_windows, val_windows, progress=callback)  # -> TrainLog
    plan = policy.plan(ball, chair)  # (32, 2), (2,) -> (18, 2); (B, 32, 2), (B, 2) -> (B, 18, 2)
    policy.save("model_dir")  # model.safetensors + policy.json
    policy = courtnav.policy.load("model_dir")  # any kind

``ball`` is in canonical pixels, ``chair`` in canonical pixels, and the plan comes back in the
units of the action space: canonical pixels (``action="image"``) or court metres
(``"task"``). Plans are deterministic: a stochastic policy draws its noise from a generator
seeded with ``plan(..., seed=)`` (default: the policy's seed).

Writing a policy kind: subclass :class:`Policy`, set ``kind`` (a name in :data:`KINDS`) and
``Params`` (a frozen dataclass of the kind's hyperparameters, every field with a default and
JSON-ready), decorate the class with :func:`register`, and implement three methods on
normalised tensors (every coordinate in about [-1, 1], float32, on the policy's device):

- ``build() -> torch.nn.Module``: the network(s) for ``self.config.window`` and
  ``self.params``; called once in ``__init__`` under ``torch.manual_seed(config.seed)``. The
  module is ``self.net``; its ``state_dict`` is everything that is saved as weights.
- ``loss(batch: Batch, generator: torch.Generator) -> scalar tensor``: the training loss of a
  minibatch (use ``batch.target_mask`` to leave padded steps out if you wish; draw any noise
  from ``generator``).
- ``predict(ball (B, n_ball, 2), chair (B, 2), generator) -> (B, n_chair, 2)``: the
  normalised plan; called under ``torch.no_grad()`` with ``self.net`` in eval mode.

Optional hook: ``after_step(step)`` after every optimiser step (an EMA update, say). The base
class does the rest: normaliser fitting, tensors, the shared training loop
(:func:`courtnav.policy.train.run_training`), input validation, save and load.

Files: ``save(path)`` makes the directory ``path`` with ``model.safetensors`` (``self.net``'s
state dict; the metadata names the format and kind) and ``policy.json`` (format and version,
kind, the :class:`PolicyConfig` with window config, seed, training config and the kind's
params, the :class:`~courtnav.data.windows.WindowNormalizer`, the frame rate, the canonical
camera ``P*`` the pixels belong to, the training log and ``info``). Nothing is pickled. :func:`load`
reads ``policy.json`` first, imports the kind's module (each kind registers itself on
import, so only the kind asked for is imported), builds the policy and loads the weights.
"""

from __future__ import annotations

import importlib
import json
import math
import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from courtnav import __version__
from courtnav.data.windows import WindowConfig, WindowNormalizer, WindowSet
from courtnav.errors import UserError
from courtnav.files import atomic_write_json
from courtnav.model_file import load_weights, read_safetensors, write_safetensors
from courtnav.policy.train import Batch, TrainConfig, TrainLog, TrainProgress, run_training

__all__ = [
    "CONFIG_FILE",
    "FORMAT",
    "FORMAT_VERSION",
    "KINDS",
    "WEIGHTS_FILE",
    "Batch",
    "NoParams",
    "Policy",
    "PolicyConfig",
    "TrainConfig",
    "TrainLog",
    "TrainProgress",
    "available_kinds",
    "load_policy",
    "make_policy",
    "masked_mse",
    "policy_class",
    "register",
]

KINDS: tuple[str, ...] = ("diffusion", "act", "fcr", "ae_fcr")
_MODULES = {kind: f"courtnav.policy.{kind}" for kind in KINDS}
FORMAT = "courtnav-policy"
FORMAT_VERSION = 1
WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "policy.json"
_PLAN_CHUNK = 8192  # windows per forward pass in plan(): bounds memory for big batches

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class NoParams:
    """The hyperparameters of a kind that has none."""


def _json_ready(name: str, value: Any) -> Any:
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be JSON-serialisable: {exc}") from exc


@dataclass(frozen=True)
class PolicyConfig:
    """Everything that defines a policy before training: its ``kind``, the ``window`` it
    plans from, the ``seed`` (weights init, minibatch order, noise), the ``train`` budget and
    optimiser, and the kind's hyperparameters ``params`` (a JSON-ready mapping checked
    against the kind's ``Params`` dataclass; missing ones take their defaults)."""

    kind: str
    window: WindowConfig = field(default_factory=WindowConfig)
    seed: int = 0
    train: TrainConfig = field(default_factory=TrainConfig)
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if not isinstance(self.window, WindowConfig):
            raise ValueError(f"window must be a WindowConfig, got {type(self.window).__name__}")
        if not isinstance(self.train, TrainConfig):
            raise ValueError(f"train must be a TrainConfig, got {type(self.train).__name__}")
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, (int, np.integer))
            or not (0 <= self.seed < 2**63)
        ):
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))
        if not isinstance(self.params, Mapping):
            raise ValueError(f"params must be a mapping, got {type(self.params).__name__}")
        object.__setattr__(self, "params", _json_ready("params", dict(self.params)))

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "window": self.window.to_dict(),
            "seed": self.seed,
            "train": self.train.to_dict(),
            "params": dict(self.params),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PolicyConfig:
        """Inverse of :meth:`to_dict`; ValueError for a missing or bad field."""
        if not isinstance(data, Mapping) or "kind" not in data:
            raise ValueError("a policy config must be an object with a 'kind'")
        return cls(
            kind=data["kind"],
            window=WindowConfig.from_dict(data.get("window", {})),
            seed=data.get("seed", 0),
            train=TrainConfig.from_dict(dict(data.get("train", {}))),
            params=data.get("params", {}),
        )


P = TypeVar("P")


def _parse_params(params_type: type[P], data: Mapping[str, Any]) -> P:
    names = {f.name for f in fields(params_type)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"unknown {params_type.__name__} fields {unknown}; known: {sorted(names)}")
    return params_type(**data)


def masked_mse(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean squared error of ``pred`` against ``target`` (B, T, D) over the steps where
    ``mask`` (B, T) is True; 0 (with a gradient) where no step is."""
    weight = mask.to(pred.dtype).unsqueeze(-1)
    err = (pred - target).square() * weight
    return err.sum() / (weight.sum() * pred.shape[-1]).clamp_min(1.0)


# --- the interface ---------------------------------------------------------------------------


class Policy(ABC):
    """A planner from (ball window, chair position) to the chair's next waypoints.

    See the module docstring for the contract of the abstract methods. Attributes after
    ``fit`` or ``load``: ``normalizer`` (WindowNormalizer), ``fps``, ``canonical_P (3, 4)``,
    ``train_log``; before, ``normalizer`` is None and ``plan`` / ``save`` raise. ``info`` is
    a free-form JSON-ready dict saved with the model.
    """

    kind: ClassVar[str]
    Params: ClassVar[type[Any]] = NoParams

    def __init__(self, config: PolicyConfig) -> None:
        if not isinstance(config, PolicyConfig):
            raise ValueError(f"config must be a PolicyConfig, got {type(config).__name__}")
        if config.kind != self.kind:
            raise ValueError(f"config.kind is {config.kind!r}, this is a {self.kind!r} policy")
        self.params = _parse_params(self.Params, config.params)
        # The stored config lists every hyperparameter, defaults included, so a saved model
        # says exactly what it is even after the defaults change.
        self.config = replace(config, params=asdict(self.params))
        self.normalizer: WindowNormalizer | None = None
        self.fps: float | None = None
        self.canonical_P: FloatArray | None = None
        self.train_log: TrainLog | None = None
        # Free-form, JSON-ready notes saved with the model (the CLI puts the dataset and the
        # episode split here, so an evaluation can find the held-out episodes again).
        self.info: dict[str, Any] = {}
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.config.seed)
            self.net: torch.nn.Module = self.build()
        if not isinstance(self.net, torch.nn.Module):
            raise TypeError(f"{type(self).__name__}.build() must return a torch.nn.Module")
        self.net.eval()

    # -- what a kind implements --------------------------------------------------------------

    @abstractmethod
    def build(self) -> torch.nn.Module:
        """The network(s) of this policy (``self.config.window``, ``self.params``)."""

    @abstractmethod
    def loss(self, batch: Batch, generator: torch.Generator) -> torch.Tensor:
        """Scalar training loss of a normalised minibatch."""

    @abstractmethod
    def predict(
        self, ball: torch.Tensor, chair: torch.Tensor, generator: torch.Generator
    ) -> torch.Tensor:
        """Normalised plan ``(B, n_chair, 2)`` from normalised ``ball (B, n_ball, 2)`` and
        ``chair (B, 2)``."""

    def after_step(self, step: int) -> None:  # noqa: B027 (an optional hook, not abstract)
        """Called after every optimiser step; nothing by default."""

    # -- shared behaviour --------------------------------------------------------------------

    @property
    def window(self) -> WindowConfig:
        return self.config.window

    @property
    def is_fitted(self) -> bool:
        return self.normalizer is not None

    @property
    def device(self) -> torch.device:
        for tensor in self.net.state_dict().values():
            return tensor.device
        return torch.device("cpu")

    @property
    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.net.parameters())

    def to(self, device: torch.device | str) -> Policy:
        """Move the network to ``device``; returns self."""
        self.net.to(device)
        return self

    def batch(self, windows: WindowSet) -> Batch:
        """``windows`` normalised with this policy's normaliser, as tensors on its device."""
        if self.normalizer is None:
            raise ValueError(f"the {self.kind} policy has no normaliser yet: fit it first")
        self._check_windows("windows", windows)
        n = self.normalizer

        def f32(x: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(np.ascontiguousarray(x, dtype=np.float32), device=self.device)

        return Batch(
            ball=f32(n.ball.transform(windows.ball)),
            ball_mask=torch.as_tensor(np.array(windows.ball_mask), device=self.device),
            chair=f32(n.chair.transform(windows.chair)),
            target=f32(n.target.transform(windows.target)),
            target_mask=torch.as_tensor(np.array(windows.target_mask), device=self.device),
        )

    def _check_windows(self, name: str, windows: WindowSet) -> None:
        if not isinstance(windows, WindowSet):
            raise ValueError(f"{name} must be a WindowSet, got {type(windows).__name__}")
        if windows.config != self.window:
            raise ValueError(
                f"{name} were cut with {windows.config}, this policy plans from {self.window}"
            )

    def fit(
        self,
        train: WindowSet,
        val: WindowSet | None = None,
        progress: Callable[[TrainProgress], None] | None = None,
    ) -> TrainLog:
        """Fit the normaliser on ``train``, then train ``self.net`` (continuing from its
        current weights) with the shared loop; ``val`` drives evaluation and early stopping.
        Returns the log, also kept as ``self.train_log``."""
        self._check_windows("train", train)
        if not len(train):
            raise ValueError("train is empty: nothing to fit")
        if val is not None:
            self._check_windows("val", val)
            if val.fps != train.fps:
                raise ValueError(f"val has {val.fps} fps, train {train.fps}")
        self.normalizer = WindowNormalizer.fit(train)
        self.fps, self.canonical_P = train.fps, np.array(train.canonical_P)
        self.net.to(self.config.train.device)
        log = run_training(
            self.net,
            self.loss,
            self.batch(train),
            self.batch(val) if val is not None and len(val) else None,
            self.config.train,
            self.config.seed,
            progress=progress,
            after_step=self.after_step,
        )
        self.train_log = log
        return log

    def plan(self, ball: ArrayLike, chair: ArrayLike, *, seed: int | None = None) -> FloatArray:
        """The chair's next ``n_chair`` positions.

        ``ball (n_ball, 2)`` and ``chair (2,)`` give ``(n_chair, 2)``; ``ball (B, n_ball, 2)``
        and ``chair (B, 2)`` give ``(B, n_chair, 2)``. Inputs in canonical pixels, output in
        the action space's units. ValueError for wrong shapes or non-finite values.
        """
        if self.normalizer is None:
            raise ValueError(f"the {self.kind} policy is not trained: fit or load it first")
        nb, nc = self.window.n_ball, self.window.n_chair
        b = np.asarray(ball, dtype=np.float64)
        c = np.asarray(chair, dtype=np.float64)
        single = b.ndim == 2
        if single:
            if b.shape != (nb, 2):
                raise ValueError(f"ball must have shape ({nb}, 2) or (B, {nb}, 2), got {b.shape}")
            if c.shape != (2,):
                raise ValueError(f"chair must have shape (2,) with a ({nb}, 2) ball, got {c.shape}")
            b, c = b[None], c[None]
        elif b.ndim == 3 and b.shape[1:] == (nb, 2):
            if c.shape != (len(b), 2):
                raise ValueError(
                    f"chair must have shape ({len(b)}, 2) with a {b.shape} ball, got {c.shape}"
                )
        else:
            raise ValueError(f"ball must have shape ({nb}, 2) or (B, {nb}, 2), got {b.shape}")
        for name, arr in (("ball", b), ("chair", c)):
            if not np.isfinite(arr).all():
                raise ValueError(f"{name} holds NaN or infinite values")
        if not len(b):
            return np.empty((0, nc, 2))

        device = self.device
        generator = torch.Generator(device=device).manual_seed(
            self.config.seed if seed is None else int(seed)
        )
        bn = torch.as_tensor(self.normalizer.ball.transform(b), dtype=torch.float32)
        cn = torch.as_tensor(self.normalizer.chair.transform(c), dtype=torch.float32)
        was_training = self.net.training
        self.net.eval()
        outputs = []
        try:
            with torch.no_grad():
                for start in range(0, len(bn), _PLAN_CHUNK):
                    sl = slice(start, start + _PLAN_CHUNK)
                    out = self.predict(bn[sl].to(device), cn[sl].to(device), generator)
                    if tuple(out.shape) != (len(bn[sl]), nc, 2):
                        raise RuntimeError(
                            f"{type(self).__name__}.predict returned shape {tuple(out.shape)}, "
                            f"expected {(len(bn[sl]), nc, 2)}"
                        )
                    outputs.append(out.detach().to("cpu", torch.float64).numpy())
        finally:
            self.net.train(was_training)
        plan = self.normalizer.target.inverse(np.concatenate(outputs))
        return plan[0] if single else plan

    # -- files -------------------------------------------------------------------------------

    def metadata(self) -> dict[str, Any]:
        """What ``policy.json`` holds."""
        if self.normalizer is None or self.fps is None or self.canonical_P is None:
            raise ValueError(f"the {self.kind} policy is not trained: nothing to save")
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "kind": self.kind,
            "courtnav_version": __version__,
            "config": self.config.to_dict(),
            "normalizer": self.normalizer.to_dict(),
            "fps": self.fps,
            "canonical_P": np.asarray(self.canonical_P).tolist(),
            "n_parameters": self.n_parameters,
            "train_log": self.train_log.to_dict() if self.train_log is not None else None,
            "info": self.info,
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the trained policy into the directory ``path`` (made if missing); returns it.

        Each file is written beside its final name and moved into place when complete.
        """
        meta = _json_ready("policy metadata", self.metadata())
        root = Path(path)
        if root.exists() and not root.is_dir():
            raise UserError(f"{root}: exists and is not a directory")
        root.mkdir(parents=True, exist_ok=True)
        state = {k: v.detach().to("cpu").contiguous() for k, v in self.net.state_dict().items()}
        write_safetensors(root / WEIGHTS_FILE, state, {"format": FORMAT, "kind": self.kind})
        atomic_write_json(root / CONFIG_FILE, meta)
        return root

    @classmethod
    def load(cls, path: str | os.PathLike[str], device: str | None = None) -> Policy:
        """A policy saved by :meth:`save` (``path``: its directory or a file in it), on
        ``device`` (default CPU). From a subclass, the saved kind must be that subclass's."""
        policy = load_policy(path, device=device)
        if cls is not Policy and not isinstance(policy, cls):
            raise UserError(f"{path}: holds a {policy.kind!r} policy, not {cls.kind!r}")
        return policy


# --- registry and files ----------------------------------------------------------------------

_REGISTRY: dict[str, type[Policy]] = {}
T = TypeVar("T", bound=type[Policy])


def register(cls: T) -> T:
    """Class decorator: make ``cls`` the policy of kind ``cls.kind``."""
    kind = getattr(cls, "kind", None)
    if kind not in KINDS:
        raise ValueError(f"{cls.__name__}.kind must be one of {KINDS}, got {kind!r}")
    if not (isinstance(cls, type) and issubclass(cls, Policy)):
        raise ValueError(f"{cls!r} is not a Policy subclass")
    if not is_dataclass(cls.Params):
        raise ValueError(f"{cls.__name__}.Params must be a dataclass type")
    _REGISTRY[kind] = cls
    return cls


def policy_class(kind: str) -> type[Policy]:
    """The class of policy ``kind``, importing its module the first time.

    ValueError for a name not in :data:`KINDS`; UserError when the kind's module cannot be
    imported (not written yet, or a dependency missing), naming the module and the reason.
    """
    if kind not in KINDS:
        raise ValueError(f"policy kind must be one of {KINDS}, got {kind!r}")
    if kind not in _REGISTRY:
        module = _MODULES[kind]
        try:
            importlib.import_module(module)
        except Exception as exc:  # any failure to import means the kind is unavailable
            raise UserError(
                f"policy kind {kind!r} is not available: importing {module} failed "
                f"({type(exc).__name__}: {exc})"
            ) from exc
        if kind not in _REGISTRY:
            raise UserError(f"policy kind {kind!r} is not available: {module} registers no policy")
    return _REGISTRY[kind]


def available_kinds() -> list[str]:
    """The kinds whose modules import, in :data:`KINDS` order (imports each one)."""
    out = []
    for kind in KINDS:
        try:
            policy_class(kind)
        except UserError:
            continue
        out.append(kind)
    return out


def make_policy(
    kind: str,
    window: WindowConfig | None = None,
    *,
    seed: int = 0,
    train: TrainConfig | None = None,
    **params: Any,
) -> Policy:
    """A fresh, untrained policy of ``kind``; ``params`` are the kind's hyperparameters."""
    config = PolicyConfig(
        kind=kind,
        window=window or WindowConfig(),
        seed=seed,
        train=train or TrainConfig(),
        params=params,
    )
    return policy_class(kind)(config)


def _config_path(path: Path) -> Path:
    if path.is_dir():
        return path / CONFIG_FILE
    if path.is_file():
        return path.parent / CONFIG_FILE
    raise UserError(f"{path}: no such model directory")


def load_policy(path: str | os.PathLike[str], device: str | None = None) -> Policy:
    """The trained policy of any kind saved at ``path`` (a model directory, or a file in it).

    UserError naming the file for anything that is not a courtnav policy of this format.
    """
    config_path = _config_path(Path(path))
    root = config_path.parent
    if not config_path.is_file():
        raise UserError(f"{config_path}: missing (not a courtnav model directory)")
    try:
        meta = json.loads(config_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{config_path}: not valid JSON ({exc})") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise UserError(f"{config_path}: not a courtnav policy (format is not {FORMAT!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        raise UserError(
            f"{config_path}: policy format version {meta.get('format_version')!r}, this "
            f"courtnav reads version {FORMAT_VERSION}"
        )
    try:
        config = PolicyConfig.from_dict(meta["config"])
        normalizer = WindowNormalizer.from_dict(meta["normalizer"])
        fps = float(meta["fps"])
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be positive, got {fps}")
        canonical_P = np.asarray(meta["canonical_P"], dtype=np.float64)
        if canonical_P.shape != (3, 4) or not np.isfinite(canonical_P).all():
            raise ValueError(f"canonical_P must be a finite (3, 4) matrix, got {canonical_P.shape}")
        train_log = TrainLog.from_dict(meta["train_log"]) if meta.get("train_log") else None
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(f"{config_path}: bad policy config ({type(exc).__name__}: {exc})") from exc
    cls = policy_class(config.kind)
    try:
        policy = cls(config)
    except (TypeError, ValueError) as exc:
        raise UserError(f"{config_path}: bad {config.kind} params ({exc})") from exc

    weights = root / WEIGHTS_FILE
    state, _ = read_safetensors(weights, framework="pt", what="courtnav policy's weights")
    load_weights(weights, policy.net, state, what=f"{config.kind} network")
    policy.net.to(device or "cpu")
    policy.net.eval()
    policy.normalizer, policy.fps, policy.canonical_P = normalizer, fps, canonical_P
    policy.train_log = train_log
    policy.info = dict(meta.get("info") or {})
    return policy
