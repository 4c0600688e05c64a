"""Domain-adversarial training of the hit classifier toward the broadcasts it will hear.

The classifier learns hits from synthetic clips, and on real broadcast sound it hardly calls
any (2 of the 23 marked hits of the shared ATP clips): the renderer's hits are brighter,
sharper and shorter than a broadcast's, and no renderer gets every venue, microphone and
codec right. A user has what it lacks, though: hours of the very broadcasts to be extracted,
unlabelled. Given their sound, training also fits a small domain head that tells the
synthetic windows from the broadcast ones on the classifier's last hidden layer, through a
gradient reversal (Ganin & Lempitsky, "Unsupervised domain adaptation by backpropagation",
2015): the layer is pushed toward features the head cannot tell apart, so that what tells
hits from non-hits in the synthetic windows may hold in the broadcast ones as well. No labels
of the broadcast are used; the synthetic labels alone say what a hit is. On the shared ATP
clips it lets the detector hear 5-7 of 23 marked hits instead of 2, at some cost in false
reports and in F1 on synthetic matches (docs/results.md), though a linear probe still tells
the two domains' features apart: what it does is measured, not explained.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

__all__ = ["DomainHead", "adversarial_weight", "broadcast_centres", "reverse_gradient"]


class _Reverse(torch.autograd.Function):
    """Identity forward; the gradient times ``-weight`` backward."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: float) -> torch.Tensor:
        ctx.weight = weight
        return x.view_as(x)

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor, None]:
        return -ctx.weight * grad, None


def reverse_gradient(x: torch.Tensor, weight: float) -> torch.Tensor:
    """``x`` unchanged, with its gradient reversed and scaled by ``weight`` on the way back."""
    return _Reverse.apply(x, weight)


class DomainHead(nn.Module):
    """``dim`` hidden features `(B, dim)` -> logits `(B, 2)`: synthetic (0) or broadcast (1)."""

    def __init__(self, dim: int, hidden: int = 64) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(dim, hidden), nn.ReLU(), nn.Linear(hidden, 2))

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return self.net(h)


def adversarial_weight(progress: float, weight: float) -> float:
    """The gradient reversal's weight at ``progress`` (0 to 1) through training: from 0 up to
    ``weight`` as 2 / (1 + exp(-10 p)) - 1 (the paper's schedule), so the domain head has
    learnt something before its gradient shapes the features."""
    p = min(max(progress, 0.0), 1.0)
    return weight * (2.0 / (1.0 + math.exp(-10.0 * p)) - 1.0)


def broadcast_centres(
    n_centres: Sequence[int], limit: int, rng: np.random.Generator
) -> list[np.ndarray]:
    """Which window centres of each track to use, at most ``limit`` over all: per track
    ``k``, sorted indices into its ``n_centres[k]`` valid centres. Drawn evenly over all the
    tracks' windows, so an hour of sound weighs sixty times a minute."""
    sizes = np.asarray(n_centres, dtype=np.int64)
    if sizes.ndim != 1 or np.any(sizes < 0):
        raise ValueError(f"n_centres must be counts >= 0, got {n_centres!r}")
    if limit < 1:
        raise ValueError(f"limit must be >= 1, got {limit}")
    total = int(sizes.sum())
    if total <= limit:
        return [np.arange(n) for n in sizes]
    picked = np.sort(rng.choice(total, size=limit, replace=False))
    starts = np.concatenate([[0], np.cumsum(sizes)])
    return [
        picked[(picked >= a) & (picked < b)] - a
        for a, b in zip(starts[:-1], starts[1:], strict=True)
    ]
