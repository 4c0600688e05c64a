"""FCR: a fully connected regression network from the condition to the chair's waypoints.

The input is the ball window (``n_ball * 2`` values) and the chair's current position (2),
all normalised to about [-1, 1]; the output is the ``n_chair * 2`` normalised target. The loss
is the mean squared error over the target steps that are real samples (``target_mask``):
steps padded past an episode's end or interpolated across a gap do not count
(``masked=False`` trains on every step, padding included).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import nn

from courtnav.policy.base import Batch, Policy, masked_mse, register

__all__ = ["ACTIVATIONS", "FCRParams", "FCRPolicy", "check_layers", "mlp"]

ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "gelu": nn.GELU, "mish": nn.Mish}


def check_layers(name: str, value: Sequence[int]) -> tuple[int, ...]:
    """``value`` as a tuple of positive layer widths (JSON gives lists); ValueError if not."""
    try:
        widths = tuple(value)
    except TypeError as exc:
        raise ValueError(f"{name} must be a sequence of layer widths, got {value!r}") from exc
    if not widths or any(isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in widths):
        raise ValueError(f"{name} must be positive integers, got {value!r}")
    return widths


def mlp(sizes: Sequence[int], activation: str = "relu", dropout: float = 0.0) -> nn.Sequential:
    """Linear layers through ``sizes`` (input, hidden..., output) with ``activation`` and
    ``dropout`` between them and nothing after the last."""
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(ACTIVATIONS[activation]())
            if dropout > 0:
                layers.append(nn.Dropout(dropout))
    return nn.Sequential(*layers)


def check_common(hidden: Sequence[int], activation: str, dropout: float) -> tuple[int, ...]:
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
    if not (0.0 <= float(dropout) < 1.0):
        raise ValueError(f"dropout must be in [0, 1), got {dropout!r}")
    return check_layers("hidden", hidden)


@dataclass(frozen=True)
class FCRParams:
    """``hidden`` layer widths, ``activation`` ("relu" | "gelu" | "mish"), ``dropout``, and
    whether the loss leaves out the padded and interpolated target steps (``masked``)."""

    hidden: tuple[int, ...] = (256, 256, 256)
    activation: str = "relu"
    dropout: float = 0.0
    masked: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", check_common(self.hidden, self.activation, self.dropout))
        object.__setattr__(self, "dropout", float(self.dropout))
        object.__setattr__(self, "masked", bool(self.masked))


@register
class FCRPolicy(Policy):
    """Fully connected regression from (ball window, chair) to the next ``n_chair`` steps."""

    kind = "fcr"
    Params = FCRParams
    params: FCRParams

    def build(self) -> nn.Module:
        w, p = self.window, self.params
        return mlp((w.n_ball * 2 + 2, *p.hidden, w.n_chair * 2), p.activation, p.dropout)

    def _forward(self, ball: torch.Tensor, chair: torch.Tensor) -> torch.Tensor:
        x = torch.cat([ball.flatten(1), chair], dim=1)
        return self.net(x).view(len(x), self.window.n_chair, 2)

    def loss(self, batch: Batch, generator: torch.Generator) -> torch.Tensor:
        pred = self._forward(batch.ball, batch.chair)
        mask = batch.target_mask if self.params.masked else torch.ones_like(batch.target_mask)
        return masked_mse(pred, batch.target, mask)

    def predict(
        self, ball: torch.Tensor, chair: torch.Tensor, generator: torch.Generator
    ) -> torch.Tensor:
        return self._forward(ball, chair)
