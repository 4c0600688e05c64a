"""Diffusion planner: a conditional 1D U-Net denoises the chair's waypoints (Chi et al. 2023).

What is diffused. The network's sequence is the chair's current position followed by its
``n_chair`` next positions, in the normalised action space (canonical pixels or court
metres), padded by repeating the last waypoint up to a length the U-Net's downsampling
divides. The first element is known at plan time, so it is pinned by inpainting: at every
denoising step it is overwritten with the chair's position noised to that step's level
(with the same noise draw the sequence started from), and with the exact position at the end.
The plan is the ``n_chair`` waypoints after it, aligned with the windows' targets (frames
``i + 1 .. i + n_chair``); :meth:`DiffusionPolicy.trajectory` returns the start as well.
For ``action="task"`` the start is the chair's pixel mapped to the court through the
canonical camera's ground homography.

Condition: the normalised ball window (``n_ball * 2`` values, flattened) and the normalised
chair pixel, encoded by a small MLP inside the U-Net. Training: epsilon prediction under
diffusers' ``DDPMScheduler`` (cosine ``squaredcos_cap_v2`` betas by default); sampling with
``DDIMScheduler`` (10 steps by default) or DDPM. An exponential moving average of the weights
(with diffusion_policy's warm-up of the decay) is kept beside them, saved with them, used
for planning and for the validation loss.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray
from torch import nn

from courtnav.data.windows import WindowConfig
from courtnav.geometry.homography import apply_homography, invert_homography
from courtnav.policy.base import Batch, Policy, PolicyConfig, masked_mse, register
from courtnav.policy.unet1d import ConditionalUnet1D, UNetConfig

__all__ = [
    "BETA_SCHEDULES",
    "SAMPLERS",
    "DiffusionNet",
    "DiffusionParams",
    "DiffusionPolicy",
    "check_plan_inputs",
    "sampler_alphas",
    "start_in_action_space",
]

FloatArray = NDArray[np.float64]

BETA_SCHEDULES: tuple[str, ...] = ("squaredcos_cap_v2", "linear", "scaled_linear")
SAMPLERS: tuple[str, ...] = ("ddim", "ddpm")


def _int_at_least(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class DiffusionParams:
    """Network shape (``down_dims`` channels per U-Net level, ``kernel_size``, GroupNorm
    ``n_groups``, step and condition embedding sizes), the noise schedule
    (``num_train_timesteps``, ``beta_schedule``), sampling (``sampler`` "ddim" | "ddpm" with
    ``num_inference_steps``, ``clip_sample`` of the predicted clean sequence to [-1, 1]),
    the EMA (``ema`` on/off, decay warm-up ``ema_power``, ``ema_max_decay``), and whether the
    loss leaves out padded target steps (``masked``; off by default because every position
    of the sequence is denoised jointly, so the network must learn the padding too)."""

    down_dims: tuple[int, ...] = (32, 64)
    kernel_size: int = 5
    n_groups: int = 8
    step_embed_dim: int = 32
    cond_embed_dim: int = 64
    num_train_timesteps: int = 100
    beta_schedule: str = "squaredcos_cap_v2"
    sampler: str = "ddim"
    num_inference_steps: int = 10
    clip_sample: bool = True
    ema: bool = True
    ema_power: float = 0.75
    ema_max_decay: float = 0.9999
    masked: bool = False

    def __post_init__(self) -> None:
        try:
            dims = tuple(self.down_dims)
        except TypeError as exc:
            raise ValueError(
                f"down_dims must be a sequence of channels, got {self.down_dims!r}"
            ) from exc
        object.__setattr__(self, "down_dims", tuple(_int_at_least("down_dims", d, 1) for d in dims))
        for name in ("kernel_size", "n_groups", "step_embed_dim", "cond_embed_dim"):
            object.__setattr__(self, name, _int_at_least(name, getattr(self, name), 1))
        train_t = _int_at_least("num_train_timesteps", self.num_train_timesteps, 2)
        object.__setattr__(self, "num_train_timesteps", train_t)
        steps = _int_at_least("num_inference_steps", self.num_inference_steps, 1)
        if steps > train_t:
            raise ValueError(
                f"num_inference_steps ({steps}) must not exceed num_train_timesteps ({train_t})"
            )
        object.__setattr__(self, "num_inference_steps", steps)
        if self.beta_schedule not in BETA_SCHEDULES:
            raise ValueError(
                f"beta_schedule must be one of {BETA_SCHEDULES}, got {self.beta_schedule!r}"
            )
        if self.sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        power, decay = float(self.ema_power), float(self.ema_max_decay)
        if not (0.0 < power <= 10.0):
            raise ValueError(f"ema_power must be in (0, 10], got {self.ema_power!r}")
        if not (0.0 <= decay < 1.0):
            raise ValueError(f"ema_max_decay must be in [0, 1), got {self.ema_max_decay!r}")
        object.__setattr__(self, "ema_power", power)
        object.__setattr__(self, "ema_max_decay", decay)
        for name in ("clip_sample", "ema", "masked"):
            object.__setattr__(self, name, bool(getattr(self, name)))
        # Checks the channel / group combination now rather than at build time.
        self.unet_config(cond_dim=1)

    def unet_config(self, cond_dim: int) -> UNetConfig:
        return UNetConfig(
            action_dim=2,
            cond_dim=cond_dim,
            down_dims=self.down_dims,
            kernel_size=self.kernel_size,
            n_groups=self.n_groups,
            step_embed_dim=self.step_embed_dim,
            cond_embed_dim=self.cond_embed_dim,
        )


class DiffusionNet(nn.Module):
    """The trained U-Net ``model`` and, with ``ema``, its moving average ``ema`` (no
    gradients; updated by :meth:`update_ema`), so one state dict holds both."""

    def __init__(self, config: UNetConfig, ema: bool) -> None:
        super().__init__()
        self.model = ConditionalUnet1D(config)
        self.ema: ConditionalUnet1D | None = None
        if ema:
            self.ema = copy.deepcopy(self.model)
            self.ema.requires_grad_(False)
        self.register_buffer("ema_updates", torch.zeros((), dtype=torch.int64))

    @property
    def sampling_model(self) -> ConditionalUnet1D:
        """The weights plans come from: the average if there is one."""
        return self.ema if self.ema is not None else self.model

    @torch.no_grad()
    def update_ema(self, power: float, max_decay: float) -> float:
        """Move the average towards the current weights; returns the decay used.

        The decay ``1 - (1 + k) ** -power`` after ``k`` updates starts at 0 (a copy) and rises
        towards ``max_decay``, so a short run's average is not stuck at the initial weights.
        """
        if self.ema is None:
            return 0.0
        k = int(self.ema_updates)
        decay = min(max_decay, max(0.0, 1.0 - (1.0 + k) ** -power))
        for avg, cur in zip(self.ema.parameters(), self.model.parameters(), strict=True):
            avg.lerp_(cur.detach(), 1.0 - decay)
        for avg, cur in zip(self.ema.buffers(), self.model.buffers(), strict=True):
            avg.copy_(cur)
        self.ema_updates += 1
        return decay


def check_plan_inputs(
    ball: ArrayLike, chair: ArrayLike, n_ball: int
) -> tuple[FloatArray, FloatArray, bool]:
    """``ball (n_ball, 2) | (B, n_ball, 2)`` and ``chair (2,) | (B, 2)`` as float64 batches
    ``(B, n_ball, 2), (B, 2)`` and whether a single window was given; ValueError for wrong
    shapes or non-finite values (the same rules as :meth:`Policy.plan`)."""
    b = np.asarray(ball, dtype=np.float64)
    c = np.asarray(chair, dtype=np.float64)
    single = b.ndim == 2
    if single:
        if b.shape != (n_ball, 2):
            raise ValueError(
                f"ball must have shape ({n_ball}, 2) or (B, {n_ball}, 2), got {b.shape}"
            )
        if c.shape != (2,):
            raise ValueError(f"chair must have shape (2,) with a ({n_ball}, 2) ball, got {c.shape}")
        b, c = b[None], c[None]
    elif b.ndim == 3 and b.shape[1:] == (n_ball, 2):
        if c.shape != (len(b), 2):
            raise ValueError(
                f"chair must have shape ({len(b)}, 2) with a {b.shape} ball, got {c.shape}"
            )
    else:
        raise ValueError(f"ball must have shape ({n_ball}, 2) or (B, {n_ball}, 2), got {b.shape}")
    for name, arr in (("ball", b), ("chair", c)):
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} holds NaN or infinite values")
    return b, c, single


def start_in_action_space(
    window: WindowConfig, canonical_P: ArrayLike, chair_px: ArrayLike
) -> FloatArray:
    """The chair's current position ``(B, 2)`` in the action space's units: its canonical
    pixel itself for ``"image"``, that pixel mapped to the court ground for ``"task"``."""
    chair = np.asarray(chair_px, dtype=np.float64)
    if window.action == "image":
        return chair
    H = np.asarray(canonical_P, dtype=np.float64)[:, [0, 1, 3]]
    return np.atleast_2d(apply_homography(invert_homography(H), chair))


def make_schedulers(params: DiffusionParams) -> tuple[Any, Any]:
    """``(train, sample)`` diffusers schedulers for ``params``; the sampler's timesteps set."""
    from diffusers import DDIMScheduler, DDPMScheduler

    common = {
        "num_train_timesteps": params.num_train_timesteps,
        "beta_schedule": params.beta_schedule,
        "clip_sample": params.clip_sample,
        "prediction_type": "epsilon",
    }
    train = DDPMScheduler(**common)
    if params.sampler == "ddim":
        sample = DDIMScheduler(**common, set_alpha_to_one=True, steps_offset=0)
    else:
        sample = DDPMScheduler(**common)
    sample.set_timesteps(params.num_inference_steps)
    return train, sample


def sampler_alphas(scheduler: Any) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    """The sampler's ``timesteps (K,)`` and cumulative alphas at each step and at the step it
    moves to, ``alpha (K,)`` and ``alpha_prev (K,)`` (1 after the last step, the clean data).
    DDIM moves to ``t - T // K`` (diffusers' rule); DDPM to its ``previous_timestep``."""
    from diffusers import DDIMScheduler

    timesteps = scheduler.timesteps.numpy().astype(np.int64)
    cumprod = scheduler.alphas_cumprod.numpy().astype(np.float64)
    if isinstance(scheduler, DDIMScheduler):
        stride = scheduler.config.num_train_timesteps // scheduler.num_inference_steps
        prev = timesteps - stride
        final = float(scheduler.final_alpha_cumprod)
    else:
        prev = np.array([int(scheduler.previous_timestep(int(t))) for t in timesteps])
        final = 1.0
    alpha_prev = np.where(prev >= 0, cumprod[np.clip(prev, 0, None)], final)
    return timesteps, cumprod[timesteps], alpha_prev


@register
class DiffusionPolicy(Policy):
    """Conditional U-Net diffusion over the chair's next waypoints, start pinned."""

    kind = "diffusion"
    Params = DiffusionParams
    params: DiffusionParams
    net: DiffusionNet

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__(config)
        self.train_scheduler, self.sample_scheduler = make_schedulers(self.params)
        self._timesteps, alpha, alpha_prev = sampler_alphas(self.sample_scheduler)
        self._alpha = torch.as_tensor(alpha, dtype=torch.float32)
        self._alpha_prev = torch.as_tensor(alpha_prev, dtype=torch.float32)

    # -- shape of what is diffused -----------------------------------------------------------

    @property
    def horizon(self) -> int:
        """Length of the diffused sequence: start + ``n_chair`` waypoints, padded."""
        multiple = self.params.unet_config(1).horizon_multiple
        return -(-(1 + self.window.n_chair) // multiple) * multiple

    @property
    def cond_dim(self) -> int:
        return 2 * self.window.n_ball + 2

    def build(self) -> DiffusionNet:
        return DiffusionNet(self.params.unet_config(self.cond_dim), self.params.ema)

    def after_step(self, step: int) -> None:
        self.net.update_ema(self.params.ema_power, self.params.ema_max_decay)

    def condition(self, ball: torch.Tensor, chair: torch.Tensor) -> torch.Tensor:
        """Normalised ``ball (B, n_ball, 2)``, ``chair (B, 2)`` -> condition ``(B, C)``."""
        return torch.cat([ball.flatten(1), chair], dim=1)

    def start(self, chair: torch.Tensor) -> torch.Tensor:
        """Normalised chair pixel ``(B, 2)`` -> the normalised start of the sequence."""
        if self.normalizer is None or self.canonical_P is None:
            raise ValueError("the diffusion policy has no normaliser yet: fit or load it first")
        n = self.normalizer
        px = n.chair.inverse(chair.detach().to("cpu", torch.float64).numpy())
        start = n.target.transform(start_in_action_space(self.window, self.canonical_P, px))
        return torch.as_tensor(start, dtype=chair.dtype, device=chair.device)

    def sequence(self, start: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """``start (B, 2)`` and ``target (B, n_chair, 2)`` -> ``(B, horizon, 2)``, the tail
        padded with the last waypoint."""
        pad = self.horizon - 1 - target.shape[1]
        parts = [start[:, None], target]
        if pad:
            parts.append(target[:, -1:].expand(-1, pad, -1))
        return torch.cat(parts, dim=1)

    # -- training ------------------------------------------------------------------------------

    def loss(self, batch: Batch, generator: torch.Generator) -> torch.Tensor:
        seq = self.sequence(self.start(batch.chair), batch.target)
        device = seq.device
        noise = torch.randn(seq.shape, generator=generator, device=device)
        steps = torch.randint(
            0, self.params.num_train_timesteps, (len(seq),), generator=generator, device=device
        )
        noisy = self.train_scheduler.add_noise(seq, noise, steps)
        # Training steps fit the live weights; evaluation (the net in eval mode) measures the
        # average, which is what plans come from, so early stopping picks on it.
        model = self.net.model if self.net.training else self.net.sampling_model
        pred = model(noisy, steps, self.condition(batch.ball, batch.chair))
        if not self.params.masked:
            return (pred - noise).square().mean()
        mask = torch.ones(seq.shape[:2], dtype=torch.bool, device=device)
        mask[:, 1 : 1 + batch.target_mask.shape[1]] = batch.target_mask
        mask[:, 1 + batch.target_mask.shape[1] :] = batch.target_mask[:, -1:]
        return masked_mse(pred, noise, mask)

    # -- sampling ------------------------------------------------------------------------------

    def denoise(
        self,
        ball: torch.Tensor,
        chair: torch.Tensor,
        noise: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """The normalised sequence ``(B, horizon, 2)`` sampled from ``noise (B, horizon, 2)``
        for normalised ``ball``, ``chair``; element 0 is the start exactly. ``generator``
        draws the DDPM sampler's per-step noise (DDIM has none)."""
        if tuple(noise.shape) != (len(ball), self.horizon, 2):
            raise ValueError(
                f"noise must have shape ({len(ball)}, {self.horizon}, 2), got {tuple(noise.shape)}"
            )
        model = self.net.sampling_model
        scheduler = self.sample_scheduler
        start = self.start(chair)
        z0 = noise[:, 0]
        alpha = self._alpha.to(noise.device)
        alpha_prev = self._alpha_prev.to(noise.device)
        # The condition's share of every FiLM is the same at each step: compute it once.
        cond_film = model.cond_film(self.condition(ball, chair))
        x = noise.clone()
        x[:, 0] = alpha[0].sqrt() * start + (1 - alpha[0]).sqrt() * z0
        for k, t in enumerate(self._timesteps.tolist()):
            step = torch.full((len(x),), t, dtype=torch.int64, device=x.device)
            eps = model.trunk(x, model.step_film(step) + cond_film)
            x = scheduler.step(eps, t, x, generator=generator).prev_sample
            x[:, 0] = alpha_prev[k].sqrt() * start + (1 - alpha_prev[k]).sqrt() * z0
        x[:, 0] = start
        return x

    def predict(
        self, ball: torch.Tensor, chair: torch.Tensor, generator: torch.Generator
    ) -> torch.Tensor:
        noise = torch.randn((len(ball), self.horizon, 2), generator=generator, device=ball.device)
        x = self.denoise(ball, chair, noise, generator)
        return x[:, 1 : 1 + self.window.n_chair]

    def trajectory(
        self,
        ball: ArrayLike,
        chair: ArrayLike,
        *,
        seed: int | None = None,
        noise: ArrayLike | None = None,
    ) -> FloatArray:
        """The start followed by the plan, ``(1 + n_chair, 2)`` or ``(B, 1 + n_chair, 2)`` in
        the action space's units; element 0 is the chair's position exactly.

        Noise comes from ``seed`` (default: the policy's) as in :meth:`plan`, which returns
        ``trajectory(...)[..., 1:, :]`` for the same seed, or is given as ``noise (B,
        horizon, 2)`` (standard normal, normalised units) to compare samplers exactly.
        """
        if self.normalizer is None or self.canonical_P is None:
            raise ValueError("the diffusion policy is not trained: fit or load it first")
        b, c, single = check_plan_inputs(ball, chair, self.window.n_ball)
        device = self.device
        generator = torch.Generator(device=device).manual_seed(
            self.config.seed if seed is None else int(seed)
        )
        if noise is None:
            z = torch.randn((len(b), self.horizon, 2), generator=generator, device=device)
        else:
            z_np = np.asarray(noise, dtype=np.float32)
            if z_np.shape != (len(b), self.horizon, 2) or not np.isfinite(z_np).all():
                raise ValueError(
                    f"noise must be a finite ({len(b)}, {self.horizon}, 2) array, got {z_np.shape}"
                )
            z = torch.as_tensor(z_np, device=device)
        n = self.normalizer
        bn = torch.as_tensor(n.ball.transform(b), dtype=torch.float32, device=device)
        cn = torch.as_tensor(n.chair.transform(c), dtype=torch.float32, device=device)
        was_training = self.net.training
        self.net.eval()
        try:
            with torch.no_grad():
                x = self.denoise(bn, cn, z, generator)
        finally:
            self.net.train(was_training)
        traj = n.target.inverse(x[:, : 1 + self.window.n_chair].to("cpu", torch.float64).numpy())
        # The normalised start is exact; in float64 action units it is set from the source,
        # not from a float32 round trip through the normaliser.
        traj[:, 0] = start_in_action_space(self.window, self.canonical_P, c)
        return traj[0] if single else traj

    def plan_samples(
        self, ball: ArrayLike, chair: ArrayLike, n: int, *, seed: int | None = None
    ) -> FloatArray:
        """``n`` plans ``(n, n_chair, 2)`` for one window (``ball (n_ball, 2)``, ``chair
        (2,)``), each from its own noise; their spread (``samples.std(axis=0)``) says how sure
        the planner is."""
        n = _int_at_least("n", n, 1)
        b, c, single = check_plan_inputs(ball, chair, self.window.n_ball)
        if not single:
            raise ValueError(f"plan_samples takes one window, got a batch of {len(b)}")
        traj = self.trajectory(np.repeat(b, n, axis=0), np.repeat(c, n, axis=0), seed=seed)
        return traj[:, 1:]
