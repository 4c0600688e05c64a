"""A 1D temporal U-Net denoiser with FiLM conditioning, sized for millisecond planning.

The design follows diffusion_policy's ConditionalUnet1D (Chi et al. 2023): residual blocks of
Conv1d + GroupNorm + Mish over the time axis, each modulated by a FiLM scale and bias computed
from one global vector (the diffusion-step embedding joined to the condition), a strided-conv
downsampling between levels and a transposed-conv upsampling back with skip connections.

Every block's FiLM is split into a diffusion-step part and a condition part (see
:class:`ConditionalUnet1D`), so that sampling computes the condition's part once per plan,
looks the step's part up in a table over the few inference steps, and runs only ``trunk``
inside the denoising loop: the exported ONNX denoiser is that trunk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class UNetConfig:
    """Shape of the denoiser.

    ``down_dims`` are the channels per level; every level but the last halves the time axis,
    so the horizon the network sees must divide by ``2 ** (len(down_dims) - 1)``.
    """

    action_dim: int = 2
    cond_dim: int = 66
    down_dims: tuple[int, ...] = (64, 128)
    kernel_size: int = 5
    n_groups: int = 8
    step_embed_dim: int = 32
    cond_embed_dim: int = 64

    def __post_init__(self) -> None:
        if self.action_dim < 1 or self.cond_dim < 1:
            raise ValueError(
                f"action_dim and cond_dim must be >= 1, got {self.action_dim}, {self.cond_dim}"
            )
        if not self.down_dims or any(d < 1 for d in self.down_dims):
            raise ValueError(f"down_dims must be positive channel counts, got {self.down_dims}")
        if any(d % self.n_groups for d in self.down_dims):
            raise ValueError(
                f"down_dims {self.down_dims} must all divide by n_groups={self.n_groups}"
            )
        if self.kernel_size < 1 or self.kernel_size % 2 == 0:
            raise ValueError(f"kernel_size must be odd and positive, got {self.kernel_size}")
        if self.step_embed_dim < 4 or self.step_embed_dim % 2:
            raise ValueError(f"step_embed_dim must be even and >= 4, got {self.step_embed_dim}")
        if self.cond_embed_dim < 1:
            raise ValueError(f"cond_embed_dim must be >= 1, got {self.cond_embed_dim}")

    @property
    def horizon_multiple(self) -> int:
        """The time axis length must be a multiple of this."""
        return 2 ** (len(self.down_dims) - 1)


class SinusoidalStepEmbedding(nn.Module):
    """Transformer-style sin/cos features of the (integer) diffusion step, ``(B,) -> (B, D)``."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        half = dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / (half - 1))
        self.register_buffer("freqs", freqs, persistent=False)

    def forward(self, step: torch.Tensor) -> torch.Tensor:
        angles = step.to(torch.float32)[:, None] * self.freqs[None, :]
        return torch.cat([angles.sin(), angles.cos()], dim=-1)


class ConvBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish, length preserved."""

    def __init__(self, in_ch: int, out_ch: int, kernel_size: int, n_groups: int) -> None:
        super().__init__()
        self.block = nn.Sequential(
            nn.Conv1d(in_ch, out_ch, kernel_size, padding=kernel_size // 2),
            nn.GroupNorm(n_groups, out_ch),
            nn.Mish(),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.block(x)


class FiLMResidualBlock(nn.Module):
    """Two conv blocks with a per-channel FiLM ``scale * h + bias`` between them."""

    def __init__(self, in_ch: int, out_ch: int, kernel_size: int, n_groups: int) -> None:
        super().__init__()
        self.conv1 = ConvBlock(in_ch, out_ch, kernel_size, n_groups)
        self.conv2 = ConvBlock(out_ch, out_ch, kernel_size, n_groups)
        self.skip = nn.Conv1d(in_ch, out_ch, 1) if in_ch != out_ch else nn.Identity()
        self.out_ch = out_ch

    def forward(self, x: torch.Tensor, scale: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        h = self.conv2(scale * self.conv1(x) + bias)
        return h + self.skip(x)


class ConditionalUnet1D(nn.Module):
    """Predicts the noise in a noisy action sequence given the diffusion step and condition.

    ``forward(sample (B, T, A), step (B,), cond (B, C)) -> (B, T, A)``; T must be a multiple
    of ``config.horizon_multiple``.

    Every residual block's FiLM is one linear map of ``Mish([step_embedding, cond_embedding])``
    as in diffusion_policy; all blocks' maps are stacked into one, and its weight is split by
    input into a step part and a condition part, so ``film = step_film(step) +
    cond_film(cond)``. The sum is the same function, but at sampling time the step part is a
    table over the few inference steps and the condition part is computed once per plan,
    leaving ``trunk(sample, film)`` as the only work inside the denoising loop.
    """

    def __init__(self, config: UNetConfig) -> None:
        super().__init__()
        self.config = config
        k, g = config.kernel_size, config.n_groups
        self.step_embed = nn.Sequential(
            SinusoidalStepEmbedding(config.step_embed_dim),
            nn.Linear(config.step_embed_dim, 4 * config.step_embed_dim),
            nn.Mish(),
            nn.Linear(4 * config.step_embed_dim, config.step_embed_dim),
            nn.Mish(),
        )
        self.cond_encoder = nn.Sequential(
            nn.Linear(config.cond_dim, 2 * config.cond_embed_dim),
            nn.Mish(),
            nn.Linear(2 * config.cond_embed_dim, config.cond_embed_dim),
            nn.Mish(),
        )
        dims = (config.action_dim, *config.down_dims)
        levels = list(zip(dims[:-1], dims[1:], strict=True))

        blocks: list[FiLMResidualBlock] = []
        self.down = nn.ModuleList()
        self.downsample = nn.ModuleList()
        for i, (cin, cout) in enumerate(levels):
            pair = nn.ModuleList(
                [FiLMResidualBlock(cin, cout, k, g), FiLMResidualBlock(cout, cout, k, g)]
            )
            self.down.append(pair)
            blocks.extend(pair)
            last = i == len(levels) - 1
            self.downsample.append(
                nn.Identity() if last else nn.Conv1d(cout, cout, 3, stride=2, padding=1)
            )
        mid = config.down_dims[-1]
        self.mid = nn.ModuleList(
            [FiLMResidualBlock(mid, mid, k, g), FiLMResidualBlock(mid, mid, k, g)]
        )
        blocks.extend(self.mid)
        self.up = nn.ModuleList()
        self.upsample = nn.ModuleList()
        for cin, cout in reversed(levels[1:]):
            pair = nn.ModuleList(
                [FiLMResidualBlock(2 * cout, cin, k, g), FiLMResidualBlock(cin, cin, k, g)]
            )
            self.up.append(pair)
            blocks.extend(pair)
            self.upsample.append(nn.ConvTranspose1d(cin, cin, 4, stride=2, padding=1))
        start = config.down_dims[0]
        self.head = nn.Sequential(
            ConvBlock(start, start, k, g), nn.Conv1d(start, config.action_dim, 1)
        )

        # Each block reads [scale | bias] from its own slice of the film vector.
        offsets = [0]
        for block in blocks:
            offsets.append(offsets[-1] + 2 * block.out_ch)
        self._film_slices = [(a, b) for a, b in zip(offsets[:-1], offsets[1:], strict=True)]
        self.film_dim = offsets[-1]
        self.step_film_proj = nn.Linear(config.step_embed_dim, self.film_dim, bias=False)
        self.cond_film_proj = nn.Linear(config.cond_embed_dim, self.film_dim)

    def step_film(self, step: torch.Tensor) -> torch.Tensor:
        """The diffusion-step part of every block's FiLM, ``(B,) -> (B, film_dim)``."""
        return self.step_film_proj(self.step_embed(step))

    def cond_film(self, cond: torch.Tensor) -> torch.Tensor:
        """The condition part of every block's FiLM, ``(B, C) -> (B, film_dim)``."""
        return self.cond_film_proj(self.cond_encoder(cond))

    def trunk(self, sample: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        """Noise prediction from the summed FiLM vector, ``(B, T, A), (B, F) -> (B, T, A)``."""
        film = film.unsqueeze(-1)
        pieces = iter(self._film_slices)

        def apply(block: FiLMResidualBlock, x: torch.Tensor) -> torch.Tensor:
            a, b = next(pieces)
            scale, bias = film[:, a:b].chunk(2, dim=1)
            return block(x, scale, bias)

        x = sample.transpose(1, 2)
        skips = []
        for pair, downsample in zip(self.down, self.downsample, strict=True):
            for block in pair:
                x = apply(block, x)
            skips.append(x)
            x = downsample(x)
        for block in self.mid:
            x = apply(block, x)
        for pair, upsample in zip(self.up, self.upsample, strict=True):
            x = torch.cat([x, skips.pop()], dim=1)
            for block in pair:
                x = apply(block, x)
            x = upsample(x)
        return self.head(x).transpose(1, 2)

    def forward(self, sample: torch.Tensor, step: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        if sample.ndim != 3 or sample.shape[-1] != self.config.action_dim:
            raise ValueError(
                f"sample must be (B, T, {self.config.action_dim}), got {tuple(sample.shape)}"
            )
        if sample.shape[1] % self.config.horizon_multiple:
            raise ValueError(
                f"sample horizon {sample.shape[1]} must be a multiple of "
                f"{self.config.horizon_multiple}"
            )
        return self.trunk(sample, self.step_film(step) + self.cond_film(cond))
