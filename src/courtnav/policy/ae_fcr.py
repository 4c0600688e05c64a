"""AE+FCR: an autoencoder compresses the ball window to a code, and a fully connected network
maps the code and the chair's position to the chair's waypoints.

Training is joint, in one loop: the loss is the plan error (mean squared error over the real
target steps, as in :mod:`.fcr`) plus ``recon_weight`` times the autoencoder's reconstruction
error of the whole ball window (the input as given, padding included, since that is what the
code must carry). The plan error reaches the encoder too, so the code keeps what the plan needs
while the reconstruction term keeps it a faithful summary of the ball's path. At plan time
the decoder is not used.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from courtnav.policy.base import Batch, Policy, masked_mse, register
from courtnav.policy.fcr import check_common, check_layers, mlp

__all__ = ["AEFCRParams", "AEFCRPolicy", "AEFCRNet"]


@dataclass(frozen=True)
class AEFCRParams:
    """``encoder`` widths (the decoder mirrors them), ``latent`` code size, the regressor's
    ``hidden`` widths, ``activation``, ``dropout`` (regressor only), ``recon_weight`` of the
    reconstruction loss, and ``masked`` as in FCR."""

    encoder: tuple[int, ...] = (256, 128)
    latent: int = 16
    hidden: tuple[int, ...] = (256, 256)
    activation: str = "relu"
    dropout: float = 0.0
    recon_weight: float = 1.0
    masked: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", check_common(self.hidden, self.activation, self.dropout))
        object.__setattr__(self, "encoder", check_layers("encoder", self.encoder))
        if isinstance(self.latent, bool) or not isinstance(self.latent, int) or self.latent < 1:
            raise ValueError(f"latent must be a positive integer, got {self.latent!r}")
        weight = float(self.recon_weight)
        if not (weight >= 0 and weight < float("inf")):
            raise ValueError(f"recon_weight must be a finite number >= 0, got {self.recon_weight}")
        object.__setattr__(self, "recon_weight", weight)
        object.__setattr__(self, "dropout", float(self.dropout))
        object.__setattr__(self, "masked", bool(self.masked))


class AEFCRNet(nn.Module):
    """Encoder, decoder and regressor of AE+FCR."""

    def __init__(self, n_ball: int, n_chair: int, p: AEFCRParams) -> None:
        super().__init__()
        self.n_ball, self.n_chair = n_ball, n_chair
        self.encoder = mlp((n_ball * 2, *p.encoder, p.latent), p.activation)
        self.decoder = mlp((p.latent, *reversed(p.encoder), n_ball * 2), p.activation)
        self.regressor = mlp((p.latent + 2, *p.hidden, n_chair * 2), p.activation, p.dropout)

    def encode(self, ball: torch.Tensor) -> torch.Tensor:
        """Code ``(B, latent)`` of ``ball (B, n_ball, 2)``."""
        return self.encoder(ball.flatten(1))

    def decode(self, code: torch.Tensor) -> torch.Tensor:
        """Ball window ``(B, n_ball, 2)`` from a code."""
        return self.decoder(code).view(len(code), self.n_ball, 2)

    def plan(self, code: torch.Tensor, chair: torch.Tensor) -> torch.Tensor:
        """Waypoints ``(B, n_chair, 2)`` from a code and the chair ``(B, 2)``."""
        return self.regressor(torch.cat([code, chair], dim=1)).view(len(code), self.n_chair, 2)


@register
class AEFCRPolicy(Policy):
    """Autoencoded ball window + fully connected regression to the next ``n_chair`` steps."""

    kind = "ae_fcr"
    Params = AEFCRParams
    params: AEFCRParams
    net: AEFCRNet

    def build(self) -> nn.Module:
        return AEFCRNet(self.window.n_ball, self.window.n_chair, self.params)

    def loss(self, batch: Batch, generator: torch.Generator) -> torch.Tensor:
        code = self.net.encode(batch.ball)
        pred = self.net.plan(code, batch.chair)
        mask = batch.target_mask if self.params.masked else torch.ones_like(batch.target_mask)
        plan_loss = masked_mse(pred, batch.target, mask)
        recon_loss = (self.net.decode(code) - batch.ball).square().mean()
        return plan_loss + self.params.recon_weight * recon_loss

    def predict(
        self, ball: torch.Tensor, chair: torch.Tensor, generator: torch.Generator
    ) -> torch.Tensor:
        return self.net.plan(self.net.encode(ball), chair)
