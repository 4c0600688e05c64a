"""The training loop every policy shares: AdamW on minibatches, a fixed budget of steps or
epochs, optional early stopping on validation loss, seeded, with a progress callback.

The loop knows nothing about a policy's architecture: it gets a ``torch.nn.Module`` whose
parameters it optimises, a ``loss_fn(batch, generator) -> scalar tensor`` and the training and
validation :class:`Batch` (normalised tensors of whole splits, sliced into minibatches here).

Reproducibility: one seed fixes the minibatch order (a CPU ``torch.Generator``), the noise a
loss draws (its own generator, passed to ``loss_fn``), and torch's global RNG (dropout) inside
``torch.random.fork_rng`` so the caller's random state is left as it was. Validation uses a
fresh generator with the same seed at every evaluation, so a stochastic loss (diffusion noise)
is measured on the same draws each time and evaluations compare.

Budget: ``steps`` optimiser steps, or ``epochs`` passes over the training split (one epoch is
``ceil(N / batch_size)`` steps). With ``patience`` set and a validation split given, training
stops after ``patience`` evaluations without a lower validation loss and the weights of the
best evaluation are restored; without it the whole budget runs and the final weights stay.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import torch

__all__ = [
    "DEFAULT_STEPS",
    "SCHEDULES",
    "Batch",
    "TrainConfig",
    "TrainLog",
    "TrainProgress",
    "run_training",
]

DEFAULT_STEPS = 2000
SCHEDULES: tuple[str, ...] = ("constant", "cosine")


def _optional_count(name: str, value: Any) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer or None, got {value!r}")
    return int(value)


def _positive(name: str, value: Any, allow_zero: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        raise ValueError(
            f"{name} must be a {'non-negative' if allow_zero else 'positive'} number, got {value!r}"
        )
    return x


@dataclass(frozen=True)
class TrainConfig:
    """How to train: budget (``steps`` or ``epochs``, not both; neither means
    :data:`DEFAULT_STEPS` steps), minibatch size, AdamW ``lr`` and ``weight_decay``, learning
    rate ``schedule`` ("constant" | "cosine" to 0 over the budget) after ``warmup_steps`` of
    linear warm-up, gradient-norm clipping (None: off), early stopping ``patience`` in
    evaluations (None: fixed budget), ``eval_every`` steps between validation passes (None:
    once per epoch), and the torch ``device``."""

    steps: int | None = None
    epochs: int | None = None
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-4
    schedule: str = "constant"
    warmup_steps: int = 0
    max_grad_norm: float | None = 1.0
    patience: int | None = None
    eval_every: int | None = None
    device: str = "cpu"

    def __post_init__(self) -> None:
        steps = _optional_count("steps", self.steps)
        epochs = _optional_count("epochs", self.epochs)
        if steps is not None and epochs is not None:
            raise ValueError(f"give steps or epochs, not both (got {steps} and {epochs})")
        if steps is None and epochs is None:
            steps = DEFAULT_STEPS
        object.__setattr__(self, "steps", steps)
        object.__setattr__(self, "epochs", epochs)
        bs = _optional_count("batch_size", self.batch_size)
        if bs is None:
            raise ValueError("batch_size must be a positive integer")
        object.__setattr__(self, "lr", _positive("lr", self.lr))
        object.__setattr__(self, "weight_decay", _positive("weight_decay", self.weight_decay, True))
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {self.schedule!r}")
        if (
            isinstance(self.warmup_steps, bool)
            or not isinstance(self.warmup_steps, int)
            or (self.warmup_steps < 0)
        ):
            raise ValueError(f"warmup_steps must be an integer >= 0, got {self.warmup_steps!r}")
        if self.max_grad_norm is not None:
            object.__setattr__(
                self, "max_grad_norm", _positive("max_grad_norm", self.max_grad_norm)
            )
        object.__setattr__(self, "patience", _optional_count("patience", self.patience))
        object.__setattr__(self, "eval_every", _optional_count("eval_every", self.eval_every))
        try:
            torch.device(self.device)
        except (RuntimeError, TypeError) as exc:
            raise ValueError(f"device {self.device!r} is not a torch device: {exc}") from exc

    def total_steps(self, n_train: int) -> int:
        """Optimiser steps of the budget for a training split of ``n_train`` windows."""
        if self.steps is not None:
            return self.steps
        return int(self.epochs or 0) * self.steps_per_epoch(n_train)

    def steps_per_epoch(self, n_train: int) -> int:
        return max(1, math.ceil(n_train / self.batch_size))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"train config has unknown fields {sorted(unknown)}")
        return cls(**data)


@dataclass(frozen=True)
class Batch:
    """Normalised windows as tensors (see :class:`courtnav.data.windows.WindowSet`):
    ``ball (B, n_ball, 2)``, ``ball_mask (B, n_ball)`` bool, ``chair (B, 2)``,
    ``target (B, n_chair, 2)``, ``target_mask (B, n_chair)`` bool; floats are float32."""

    ball: torch.Tensor
    ball_mask: torch.Tensor
    chair: torch.Tensor
    target: torch.Tensor
    target_mask: torch.Tensor

    def __post_init__(self) -> None:
        n = self.ball.shape[0]
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, torch.Tensor) or value.shape[0] != n:
                raise ValueError(f"{f.name} must be a tensor with {n} rows")

    def __len__(self) -> int:
        return int(self.ball.shape[0])

    def index(self, idx: torch.Tensor) -> Batch:
        """The rows ``idx`` (an integer tensor on any device)."""
        idx = idx.to(self.ball.device)
        return Batch(*(getattr(self, f.name)[idx] for f in fields(self)))

    def to(self, device: torch.device | str) -> Batch:
        return Batch(*(getattr(self, f.name).to(device) for f in fields(self)))


@dataclass(frozen=True)
class TrainProgress:
    """What the progress callback gets after every optimiser step. ``train_loss`` is this
    step's loss; ``val_loss`` the latest evaluation's (None before the first or without a
    validation split); ``evaluated`` whether this step ran one."""

    step: int
    total_steps: int
    epoch: float
    train_loss: float
    val_loss: float | None
    best_val_loss: float | None
    evaluated: bool
    elapsed_s: float


@dataclass
class TrainLog:
    """The record of one training run: ``history`` has one entry per evaluation (``step``,
    ``epoch``, ``train_loss`` averaged since the previous entry, ``val_loss`` or None)."""

    steps: int = 0
    total_steps: int = 0
    epochs: float = 0.0
    history: list[dict[str, Any]] = field(default_factory=list)
    best_step: int | None = None
    best_val_loss: float | None = None
    stopped_early: bool = False
    seconds: float = 0.0

    @property
    def final_train_loss(self) -> float | None:
        return self.history[-1]["train_loss"] if self.history else None

    @property
    def final_val_loss(self) -> float | None:
        return self.history[-1]["val_loss"] if self.history else None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainLog:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


def _lr_factor(config: TrainConfig, step: int, total: int) -> float:
    """Multiplier of the base learning rate at optimiser step ``step`` (0-based)."""
    if step < config.warmup_steps:
        return (step + 1) / config.warmup_steps
    if config.schedule == "cosine":
        span = max(1, total - config.warmup_steps)
        return 0.5 * (1.0 + math.cos(math.pi * min(1.0, (step - config.warmup_steps) / span)))
    return 1.0


def _evaluate(
    module: torch.nn.Module,
    loss_fn: Callable[[Batch, torch.Generator], torch.Tensor],
    val: Batch,
    batch_size: int,
    seed: int,
    device: torch.device,
) -> float:
    """Mean validation loss over ``val`` in minibatches, weighted by their sizes."""
    was_training = module.training
    module.eval()
    generator = torch.Generator(device=device).manual_seed(seed)
    total, count = 0.0, 0
    with torch.no_grad():
        for start in range(0, len(val), batch_size):
            part = val.index(torch.arange(start, min(len(val), start + batch_size)))
            total += float(loss_fn(part, generator)) * len(part)
            count += len(part)
    module.train(was_training)
    return total / count


def run_training(
    module: torch.nn.Module,
    loss_fn: Callable[[Batch, torch.Generator], torch.Tensor],
    train: Batch,
    val: Batch | None,
    config: TrainConfig,
    seed: int,
    progress: Callable[[TrainProgress], None] | None = None,
    after_step: Callable[[int], None] | None = None,
) -> TrainLog:
    """Optimise ``module``'s parameters on ``loss_fn`` over ``train``; returns the log.

    ``after_step(step)`` runs after every optimiser step (an EMA update, say). Raises
    ValueError for an empty training split and RuntimeError when the loss stops being finite.
    """
    if not len(train):
        raise ValueError("train is empty: nothing to train on")
    device = torch.device(config.device)
    module.to(device)
    train = train.to(device)
    val = val.to(device) if val is not None and len(val) else None
    total = config.total_steps(len(train))
    per_epoch = config.steps_per_epoch(len(train))
    eval_every = config.eval_every or per_epoch
    batch_size = min(config.batch_size, len(train))
    log = TrainLog(total_steps=total)
    params = [p for p in module.parameters() if p.requires_grad]
    if not params:
        raise ValueError("module has no trainable parameters")
    started = time.perf_counter()

    cuda = [device.index or 0] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=cuda):
        torch.manual_seed(seed)
        optimiser = torch.optim.AdamW(params, lr=config.lr, weight_decay=config.weight_decay)
        order_rng = torch.Generator().manual_seed(seed)
        loss_rng = torch.Generator(device=device).manual_seed(seed + 1)
        best_state: dict[str, torch.Tensor] | None = None
        since_best = 0
        order = torch.randperm(len(train), generator=order_rng)
        cursor = 0
        running, running_n = 0.0, 0
        val_loss: float | None = None
        module.train()
        for step in range(total):
            if cursor >= len(train):
                order = torch.randperm(len(train), generator=order_rng)
                cursor = 0
            idx = order[cursor : cursor + batch_size]
            cursor += batch_size
            for group in optimiser.param_groups:
                group["lr"] = config.lr * _lr_factor(config, step, total)
            loss = loss_fn(train.index(idx), loss_rng)
            if not torch.isfinite(loss):
                raise RuntimeError(
                    f"training diverged: the loss is {float(loss)} at step {step + 1}; try a "
                    "lower learning rate"
                )
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            if config.max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(params, config.max_grad_norm)
            optimiser.step()
            if after_step is not None:
                after_step(step)
            value = float(loss.detach())
            running += value
            running_n += 1

            done = step + 1
            evaluated = done % eval_every == 0 or done == total
            stop = False
            if evaluated:
                val_loss = (
                    _evaluate(module, loss_fn, val, config.batch_size, seed + 2, device)
                    if val is not None
                    else None
                )
                log.history.append(
                    {
                        "step": done,
                        "epoch": done / per_epoch,
                        "train_loss": running / running_n,
                        "val_loss": val_loss,
                    }
                )
                running, running_n = 0.0, 0
                if val_loss is not None:
                    if log.best_val_loss is None or val_loss < log.best_val_loss:
                        log.best_val_loss, log.best_step, since_best = val_loss, done, 0
                        if config.patience is not None:
                            best_state = copy.deepcopy(module.state_dict())
                    else:
                        since_best += 1
                        stop = config.patience is not None and since_best >= config.patience
            log.steps, log.epochs = done, done / per_epoch
            if progress is not None:
                progress(
                    TrainProgress(
                        step=done,
                        total_steps=total,
                        epoch=done / per_epoch,
                        train_loss=value,
                        val_loss=val_loss,
                        best_val_loss=log.best_val_loss,
                        evaluated=evaluated,
                        elapsed_s=time.perf_counter() - started,
                    )
                )
            if stop:
                log.stopped_early = True
                break
        if best_state is not None:
            module.load_state_dict(best_state)
    module.eval()
    log.seconds = time.perf_counter() - started
    return log
