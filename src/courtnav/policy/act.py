"""ACT: action chunking with transformers (Zhao et al. 2023) as a chair planner.

A conditional VAE over the chair's next ``n_chair`` waypoints (one "chunk"):

- the **CVAE encoder** (training only) reads a [CLS] token, the chair token, the ball tokens
  and the target waypoints, and gives the posterior ``N(mu, sigma)`` of a latent ``z`` from
  the [CLS] output;
- the **observation encoder** reads the ``z`` token, the chair token and the ball tokens
  (each a linear embedding plus a learned position embedding; a ball token covers
  ``ball_patch`` consecutive steps, which keeps the sequences short: attention cost grows
  with their square);
- the **decoder**: ``n_chair`` learned query tokens attend to the encoder's output and each
  gives one waypoint through a linear head.

Loss: L1 between the plan and the target over the real target steps plus ``kl_weight``
times the KL divergence of the posterior from ``N(0, I)``. At plan time ``z = 0``, the prior's
mean, so plans are deterministic. The validation loss (the shared loop calls the loss with
the network in eval mode) is the L1 of that ``z = 0`` plan, the quantity planning depends on,
so early stopping selects on it.

For sequential use, :func:`temporal_ensemble` and :class:`TemporalEnsembler` combine the
overlapping chunks planned at successive frames with exponential weights, as ACT does.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray
from torch import nn

from courtnav.policy.base import Batch, Policy, register

__all__ = [
    "ACTNet",
    "ACTParams",
    "ACTPolicy",
    "TemporalEnsembler",
    "kl_to_standard_normal",
    "masked_l1",
    "temporal_ensemble",
]

FloatArray = NDArray[np.float64]


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class ACTParams:
    """Transformer width ``d_model``, attention ``n_heads``, layers of the CVAE encoder,
    observation encoder and decoder, ``feedforward`` width, ``dropout``, ``latent`` size,
    ``kl_weight``, ball steps per token ``ball_patch`` (the window is edge-padded to a
    multiple), and whether the L1 leaves out padded target steps (``masked``)."""

    d_model: int = 128
    n_heads: int = 4
    cvae_layers: int = 2
    encoder_layers: int = 2
    decoder_layers: int = 2
    feedforward: int = 256
    dropout: float = 0.1
    latent: int = 32
    kl_weight: float = 10.0
    ball_patch: int = 4
    masked: bool = True

    def __post_init__(self) -> None:
        for name in (
            "ball_patch",
            "d_model",
            "n_heads",
            "cvae_layers",
            "encoder_layers",
            "decoder_layers",
            "feedforward",
            "latent",
        ):
            object.__setattr__(self, name, _positive_int(name, getattr(self, name)))
        if self.d_model % self.n_heads:
            raise ValueError(f"d_model ({self.d_model}) must divide by n_heads ({self.n_heads})")
        dropout = float(self.dropout)
        if not (0.0 <= dropout < 1.0):
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout!r}")
        weight = float(self.kl_weight)
        if not (0.0 <= weight < float("inf")):
            raise ValueError(f"kl_weight must be a finite number >= 0, got {self.kl_weight!r}")
        object.__setattr__(self, "dropout", dropout)
        object.__setattr__(self, "kl_weight", weight)
        object.__setattr__(self, "masked", bool(self.masked))


def _encoder(p: ACTParams, layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(
        p.d_model, p.n_heads, p.feedforward, p.dropout, batch_first=True, norm_first=True
    )
    return nn.TransformerEncoder(
        layer, layers, norm=nn.LayerNorm(p.d_model), enable_nested_tensor=False
    )


def _embedding(*shape: int) -> nn.Parameter:
    return nn.Parameter(torch.randn(*shape) * 0.02)


class ACTNet(nn.Module):
    """CVAE encoder, observation encoder and query decoder of ACT (see the module docstring).

    Shapes: ``ball (B, n_ball, 2)``, ``chair (B, 2)``, ``target (B, n_chair, 2)``, ``z (B,
    latent)``, all normalised.
    """

    def __init__(self, n_ball: int, n_chair: int, p: ACTParams) -> None:
        super().__init__()
        d = p.d_model
        self.n_ball, self.n_chair, self.latent = n_ball, n_chair, p.latent
        self.patch = p.ball_patch
        self.n_tokens = -(-n_ball // p.ball_patch)
        # The CVAE encoder has its own input embeddings: it is dropped at plan time.
        self.cvae_ball = nn.Linear(2 * p.ball_patch, d)
        self.cvae_chair = nn.Linear(2, d)
        self.cvae_action = nn.Linear(2, d)
        self.cls = _embedding(1, 1, d)
        self.cvae_pos = _embedding(1, 2 + self.n_tokens + n_chair, d)
        self.cvae_encoder = _encoder(p, p.cvae_layers)
        self.to_posterior = nn.Linear(d, 2 * p.latent)

        self.ball_in = nn.Linear(2 * p.ball_patch, d)
        self.chair_in = nn.Linear(2, d)
        self.latent_in = nn.Linear(p.latent, d)
        self.encoder_pos = _embedding(1, 2 + self.n_tokens, d)
        self.encoder = _encoder(p, p.encoder_layers)
        self.queries = _embedding(1, n_chair, d)
        layer = nn.TransformerDecoderLayer(
            d, p.n_heads, p.feedforward, p.dropout, batch_first=True, norm_first=True
        )
        self.decoder = nn.TransformerDecoder(layer, p.decoder_layers, norm=nn.LayerNorm(d))
        self.head = nn.Linear(d, 2)

    def patches(self, ball: torch.Tensor) -> torch.Tensor:
        """``ball (B, n_ball, 2)`` -> ``(B, n_tokens, 2 * ball_patch)``, the last step
        repeated to fill the last patch."""
        pad = self.n_tokens * self.patch - ball.shape[1]
        if pad:
            ball = torch.cat([ball, ball[:, -1:].expand(-1, pad, -1)], dim=1)
        return ball.reshape(len(ball), self.n_tokens, 2 * self.patch)

    def posterior(
        self,
        ball: torch.Tensor,
        chair: torch.Tensor,
        target: torch.Tensor,
        target_mask: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mu, logvar)``, each ``(B, latent)``; target steps where ``target_mask`` is
        False are hidden from the attention."""
        tokens = torch.cat(
            [
                self.cls.expand(len(ball), -1, -1),
                self.cvae_chair(chair)[:, None],
                self.cvae_ball(self.patches(ball)),
                self.cvae_action(target),
            ],
            dim=1,
        )
        padding = None
        if target_mask is not None:
            seen = torch.zeros((len(ball), 2 + self.n_tokens), dtype=torch.bool, device=ball.device)
            padding = torch.cat([seen, ~target_mask], dim=1)
        h = self.cvae_encoder(tokens + self.cvae_pos, src_key_padding_mask=padding)
        mu, logvar = self.to_posterior(h[:, 0]).chunk(2, dim=-1)
        return mu, logvar

    def decode(self, ball: torch.Tensor, chair: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """The chunk ``(B, n_chair, 2)`` for the condition and latent ``z``."""
        tokens = torch.cat(
            [
                self.latent_in(z)[:, None],
                self.chair_in(chair)[:, None],
                self.ball_in(self.patches(ball)),
            ],
            dim=1,
        )
        memory = self.encoder(tokens + self.encoder_pos)
        out = self.decoder(self.queries.expand(len(ball), -1, -1), memory)
        return self.head(out)


def masked_l1(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean absolute error of ``pred`` against ``target`` (B, T, D) over the steps where
    ``mask`` (B, T) is True."""
    weight = mask.to(pred.dtype).unsqueeze(-1)
    err = (pred - target).abs() * weight
    return err.sum() / (weight.sum() * pred.shape[-1]).clamp_min(1.0)


def kl_to_standard_normal(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, exp(logvar)) || N(0, I)) summed over the latent, averaged over the batch."""
    return (-0.5 * (1 + logvar - mu.square() - logvar.exp())).sum(dim=-1).mean()


@register
class ACTPolicy(Policy):
    """Transformer CVAE over the chair's next ``n_chair`` waypoints; ``z = 0`` at plan time."""

    kind = "act"
    Params = ACTParams
    params: ACTParams
    net: ACTNet

    def build(self) -> ACTNet:
        return ACTNet(self.window.n_ball, self.window.n_chair, self.params)

    def loss(self, batch: Batch, generator: torch.Generator) -> torch.Tensor:
        mask = batch.target_mask if self.params.masked else torch.ones_like(batch.target_mask)
        if not self.net.training:
            z = torch.zeros((len(batch), self.params.latent), device=batch.ball.device)
            return masked_l1(self.net.decode(batch.ball, batch.chair, z), batch.target, mask)
        mu, logvar = self.net.posterior(
            batch.ball, batch.chair, batch.target, mask if self.params.masked else None
        )
        eps = torch.randn(mu.shape, generator=generator, device=mu.device)
        z = mu + (0.5 * logvar).exp() * eps
        pred = self.net.decode(batch.ball, batch.chair, z)
        kl = kl_to_standard_normal(mu, logvar)
        return masked_l1(pred, batch.target, mask) + self.params.kl_weight * kl

    def predict(
        self, ball: torch.Tensor, chair: torch.Tensor, generator: torch.Generator
    ) -> torch.Tensor:
        z = torch.zeros((len(ball), self.params.latent), device=ball.device)
        return self.net.decode(ball, chair, z)


# --- temporal ensembling -------------------------------------------------------------------


def temporal_ensemble(chunks: ArrayLike, m: float = 0.01) -> FloatArray:
    """Combine ``chunks (K, T, D)`` planned at K successive steps (oldest first, each one
    step after the previous) into one ``(T, D)`` plan aligned with the newest chunk.

    Waypoint ``j`` of the newest chunk is the time that chunk ``k`` predicted as its waypoint
    ``j + (K - 1 - k)``; it is averaged over the chunks that reach that far, weighted by
    ``exp(-m * i)`` with ``i`` counting from the oldest of them (ACT's scheme: ``m > 0``
    favours older predictions and smooths the motion, ``m = 0`` is a plain mean).
    """
    c = np.asarray(chunks, dtype=np.float64)
    if c.ndim != 3 or c.shape[0] < 1 or c.shape[1] < 1:
        raise ValueError(f"chunks must have shape (K, T, D) with K, T >= 1, got {c.shape}")
    if not np.isfinite(c).all():
        raise ValueError("chunks holds NaN or infinite values")
    m = float(m)
    if not np.isfinite(m) or m < 0:
        raise ValueError(f"m must be a finite number >= 0, got {m}")
    k_count, horizon, _ = c.shape
    out = np.empty(c.shape[1:])
    for j in range(horizon):
        # chunk k saw this time as its waypoint j + (K-1-k), which exists while < T
        ages = np.arange(k_count)
        index = j + (k_count - 1 - ages)
        ok = index < horizon
        values = c[ages[ok], index[ok]]
        weights = np.exp(-m * np.arange(ok.sum()))
        out[j] = weights @ values / weights.sum()
    return out


class TemporalEnsembler:
    """Keeps the last ``horizon`` chunks of a sequential planner and returns their ensemble
    (:func:`temporal_ensemble`) as each new chunk arrives; call :meth:`reset` between
    episodes."""

    def __init__(self, horizon: int, m: float = 0.01) -> None:
        self.horizon = _positive_int("horizon", horizon)
        m = float(m)
        if not np.isfinite(m) or m < 0:
            raise ValueError(f"m must be a finite number >= 0, got {m}")
        self.m = m
        self._chunks: deque[FloatArray] = deque(maxlen=self.horizon)

    def reset(self) -> None:
        self._chunks.clear()

    def __len__(self) -> int:
        return len(self._chunks)

    def update(self, chunk: ArrayLike) -> FloatArray:
        """Add ``chunk (horizon, D)`` planned one step after the previous one; returns the
        ensembled ``(horizon, D)`` plan."""
        c = np.asarray(chunk, dtype=np.float64)
        if c.ndim != 2 or c.shape[0] != self.horizon:
            raise ValueError(f"chunk must have shape ({self.horizon}, D), got {c.shape}")
        if self._chunks and c.shape != self._chunks[-1].shape:
            raise ValueError(
                f"chunk has shape {c.shape}, the previous ones {self._chunks[-1].shape}"
            )
        self._chunks.append(c.copy())
        return temporal_ensemble(np.stack(self._chunks), self.m)
