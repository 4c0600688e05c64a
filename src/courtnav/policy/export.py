"""The diffusion planner without PyTorch at plan time: ONNX graphs and a numpy DDIM loop.

Planning costs ``num_inference_steps`` denoiser calls, so the denoiser is what must be fast.
Two graphs are exported from the (EMA) U-Net with ``torch.onnx.export``:

- ``condition.onnx``: the condition ``(B, C)`` -> its share of every block's FiLM
  ``(B, F)``, run once per plan;
- ``denoiser.onnx``: ``sample (B, horizon, 2)`` and the summed FiLM ``(B, F)`` -> predicted
  noise ``(B, horizon, 2)``, run at every step.

The diffusion-step share of the FiLM is a table over the sampler's few timesteps, computed at
export (see :class:`~courtnav.policy.unet1d.ConditionalUnet1D`), and the DDIM update
(deterministic, eta = 0) runs in numpy on the scheduler's cumulative alphas, precomputed. The
start of the sequence is pinned exactly as in :meth:`DiffusionPolicy.denoise`.

A saved planner is a directory: the two graphs and ``planner.json`` (window config,
normaliser, canonical camera, sampler arrays, the step table, the seed).
"""

from __future__ import annotations

import io
import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from courtnav.data.windows import WindowConfig, WindowNormalizer
from courtnav.errors import UserError
from courtnav.policy.diffusion import (
    DiffusionPolicy,
    check_plan_inputs,
    sampler_alphas,
    start_in_action_space,
)
from courtnav.policy.unet1d import ConditionalUnet1D

__all__ = [
    "CONDITION_FILE",
    "DENOISER_FILE",
    "EXPORT_FORMAT",
    "OPSET",
    "PLANNER_FILE",
    "OnnxPlanner",
    "export_diffusion",
    "onnx_session",
]

EXPORT_FORMAT = "courtnav-onnx-planner"
CONDITION_FILE = "condition.onnx"
DENOISER_FILE = "denoiser.onnx"
PLANNER_FILE = "planner.json"
# Opset 18 keeps GroupNorm as InstanceNormalization + affine, which onnxruntime's CPU kernels
# run faster here than opset 21's GroupNormalization.
OPSET = 18

FloatArray = NDArray[np.float64]


def onnx_session(model: bytes | str | os.PathLike[str], threads: int = 1) -> Any:
    """An onnxruntime CPU session for ``model`` (bytes or a path) on ``threads`` threads."""
    import onnxruntime as ort

    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be a positive integer, got {threads!r}")
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.log_severity_level = 3
    source = model if isinstance(model, bytes) else str(model)
    return ort.InferenceSession(source, options, providers=["CPUExecutionProvider"])


def _onnx_bytes(
    module: Any, args: tuple[Any, ...], names: list[str], output: str, dynamo: bool
) -> bytes:
    """``module`` traced on ``args`` into ONNX bytes, batch dimension dynamic.

    The TorchScript exporter (``dynamo=False``) is deprecated but exports these graphs in a
    few seconds; the dynamo exporter gives an equally fast graph and takes several times as
    long. Their warnings (the deprecation, tracer notes on shape checks) are silenced here.
    """
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if dynamo:
            batch = torch.export.Dim("batch", min=1)
            program = torch.onnx.export(
                module,
                args,
                input_names=names,
                output_names=[output],
                dynamic_shapes={name: {0: batch} for name in names},
                opset_version=OPSET,
                dynamo=True,
                verbose=False,
            )
            program.save(buffer)
        else:
            torch.onnx.export(
                module,
                args,
                buffer,
                input_names=names,
                output_names=[output],
                dynamic_axes={name: {0: "batch"} for name in [*names, output]},
                opset_version=OPSET,
                dynamo=False,
            )
    return buffer.getvalue()


class _Condition(torch.nn.Module):
    """``cond (B, C) -> cond_film (B, F)`` of a U-Net, as a module to export."""

    def __init__(self, model: ConditionalUnet1D) -> None:
        super().__init__()
        self.model = model

    def forward(self, cond: torch.Tensor) -> torch.Tensor:
        return self.model.cond_film(cond)


class _Denoiser(torch.nn.Module):
    """``sample (B, T, 2), film (B, F) -> eps (B, T, 2)`` of a U-Net, as a module to export."""

    def __init__(self, model: ConditionalUnet1D) -> None:
        super().__init__()
        self.model = model

    def forward(self, sample: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        return self.model.trunk(sample, film)


@dataclass(frozen=True)
class _Sampler:
    """The numpy side of the planner: DDIM coefficients per step and the FiLM step table."""

    timesteps: NDArray[np.int64]  # (K,)
    alpha: NDArray[np.float32]  # (K,) cumulative alpha at each step
    alpha_prev: NDArray[np.float32]  # (K,) at the step it moves to
    step_film: NDArray[np.float32]  # (K, F)
    clip_sample: bool
    horizon: int

    def __post_init__(self) -> None:
        k = len(self.timesteps)
        for name in ("alpha", "alpha_prev"):
            value = getattr(self, name)
            if value.shape != (k,) or not ((value > 0) & (value <= 1)).all():
                raise ValueError(f"{name} must be ({k},) values in (0, 1], got {value}")
        if self.step_film.ndim != 2 or len(self.step_film) != k:
            raise ValueError(f"step_film must be ({k}, F), got {self.step_film.shape}")


def export_diffusion(
    policy: DiffusionPolicy,
    path: str | os.PathLike[str] | None = None,
    *,
    dynamo: bool = False,
    threads: int = 1,
) -> OnnxPlanner:
    """The ONNX planner of a trained :class:`DiffusionPolicy` on ``threads`` threads, saved
    to the directory ``path`` too when given; ``dynamo`` picks torch's newer exporter. Only
    the DDIM sampler exports (DDPM draws fresh noise at every step)."""
    if not isinstance(policy, DiffusionPolicy):
        raise ValueError(f"policy must be a DiffusionPolicy, got {type(policy).__name__}")
    if policy.normalizer is None or policy.canonical_P is None:
        raise ValueError("the diffusion policy is not trained: fit or load it first")
    if policy.params.sampler != "ddim":
        raise ValueError(
            f"only the ddim sampler exports, this policy samples with {policy.params.sampler!r}"
        )
    timesteps, alpha, alpha_prev = sampler_alphas(policy.sample_scheduler)
    model = policy.net.sampling_model
    device = policy.device
    was_training = model.training
    model.eval().to("cpu")

    try:
        with torch.no_grad():
            steps = torch.as_tensor(timesteps, dtype=torch.int64)
            step_film = model.step_film(steps).numpy().astype(np.float32)
            cond = torch.zeros((2, policy.cond_dim))
            sample = torch.zeros((2, policy.horizon, 2))
            film = torch.zeros((2, model.film_dim))
            condition = _onnx_bytes(
                _Condition(model).eval(), (cond,), ["cond"], "cond_film", dynamo
            )
            denoiser = _onnx_bytes(
                _Denoiser(model).eval(), (sample, film), ["sample", "film"], "eps", dynamo
            )
    finally:
        model.train(was_training).to(device)
    sampler = _Sampler(
        timesteps=timesteps,
        alpha=alpha.astype(np.float32),
        alpha_prev=alpha_prev.astype(np.float32),
        step_film=step_film,
        clip_sample=policy.params.clip_sample,
        horizon=policy.horizon,
    )
    planner = OnnxPlanner(
        condition,
        denoiser,
        sampler,
        window=policy.window,
        normalizer=policy.normalizer,
        canonical_P=np.asarray(policy.canonical_P),
        seed=policy.config.seed,
        threads=threads,
    )
    if path is not None:
        planner.save(path)
    return planner


class OnnxPlanner:
    """Plans like :meth:`DiffusionPolicy.plan` with onnxruntime and numpy only.

    ``plan(ball, chair, seed=None)`` and ``trajectory(ball, chair, seed=None, noise=None)``
    take and return what the policy's do; the noise for a seed comes from numpy's generator,
    so plans equal the policy's for the same ``noise``, not for the same seed.
    """

    def __init__(
        self,
        condition: bytes,
        denoiser: bytes,
        sampler: _Sampler,
        *,
        window: WindowConfig,
        normalizer: WindowNormalizer,
        canonical_P: ArrayLike,
        seed: int = 0,
        threads: int = 1,
    ) -> None:
        self._condition_bytes, self._denoiser_bytes = condition, denoiser
        self.sampler = sampler
        self.window = window
        self.normalizer = normalizer
        self.canonical_P = np.asarray(canonical_P, dtype=np.float64)
        if self.canonical_P.shape != (3, 4):
            raise ValueError(f"canonical_P must be (3, 4), got {self.canonical_P.shape}")
        self.seed = int(seed)
        self.threads = threads
        self._condition = onnx_session(condition, threads)
        self._denoiser = onnx_session(denoiser, threads)
        # DDIM (eta = 0): x0 = (x - sqrt(1 - a) eps) / sqrt(a), then
        # x_prev = sqrt(a_prev) x0 + sqrt(1 - a_prev) eps; the roots once, in float64.
        alpha = sampler.alpha.astype(np.float64)
        alpha_prev = sampler.alpha_prev.astype(np.float64)
        self._sqrt_alpha = np.sqrt(alpha).astype(np.float32)
        self._sqrt_one_minus = np.sqrt(1 - alpha).astype(np.float32)
        self._sqrt_alpha_prev = np.sqrt(alpha_prev).astype(np.float32)
        self._sqrt_one_minus_prev = np.sqrt(1 - alpha_prev).astype(np.float32)

    @property
    def horizon(self) -> int:
        return self.sampler.horizon

    @property
    def num_inference_steps(self) -> int:
        return len(self.sampler.timesteps)

    def set_threads(self, threads: int) -> None:
        """Rebuild the sessions on ``threads`` threads (1 for latency, more for batches)."""
        self._condition = onnx_session(self._condition_bytes, threads)
        self._denoiser = onnx_session(self._denoiser_bytes, threads)
        self.threads = threads

    def denoise(
        self, ball: NDArray[np.float32], chair: NDArray[np.float32], noise: NDArray[np.float32]
    ) -> NDArray[np.float32]:
        """Normalised sequence ``(B, horizon, 2)`` from normalised ``ball (B, n_ball, 2)``,
        ``chair (B, 2)`` and ``noise (B, horizon, 2)`` (all float32)."""
        s = self.sampler
        px = self.normalizer.chair.inverse(chair)
        start = self.normalizer.target.transform(
            start_in_action_space(self.window, self.canonical_P, px)
        ).astype(np.float32)
        cond = np.concatenate([ball.reshape(len(ball), -1), chair], axis=1)
        cond_film = self._condition.run(None, {"cond": cond})[0]
        z0 = noise[:, 0]
        x = noise.copy()
        x[:, 0] = self._sqrt_alpha[0] * start + self._sqrt_one_minus[0] * z0
        for k in range(len(s.timesteps)):
            film = cond_film + s.step_film[k]
            eps = self._denoiser.run(None, {"sample": x, "film": film})[0]
            x0 = (x - self._sqrt_one_minus[k] * eps) / self._sqrt_alpha[k]
            if s.clip_sample:
                np.clip(x0, -1.0, 1.0, out=x0)
            x = self._sqrt_alpha_prev[k] * x0 + self._sqrt_one_minus_prev[k] * eps
            x[:, 0] = self._sqrt_alpha_prev[k] * start + self._sqrt_one_minus_prev[k] * z0
        x[:, 0] = start
        return x

    def trajectory(
        self,
        ball: ArrayLike,
        chair: ArrayLike,
        *,
        seed: int | None = None,
        noise: ArrayLike | None = None,
    ) -> FloatArray:
        """The start and the plan, ``(1 + n_chair, 2)`` or ``(B, 1 + n_chair, 2)``, as
        :meth:`DiffusionPolicy.trajectory`."""
        b, c, single = check_plan_inputs(ball, chair, self.window.n_ball)
        shape = (len(b), self.horizon, 2)
        if noise is None:
            rng = np.random.default_rng(self.seed if seed is None else int(seed))
            z = rng.standard_normal(shape, dtype=np.float32)
        else:
            z = np.asarray(noise, dtype=np.float32)
            if z.shape != shape or not np.isfinite(z).all():
                raise ValueError(f"noise must be a finite {shape} array, got {z.shape}")
        n = self.normalizer
        x = self.denoise(
            n.ball.transform(b).astype(np.float32), n.chair.transform(c).astype(np.float32), z
        )
        traj = n.target.inverse(x[:, : 1 + self.window.n_chair].astype(np.float64))
        traj[:, 0] = start_in_action_space(self.window, self.canonical_P, c)
        return traj[0] if single else traj

    def plan(self, ball: ArrayLike, chair: ArrayLike, *, seed: int | None = None) -> FloatArray:
        """The chair's next ``n_chair`` positions, ``(n_chair, 2)`` or ``(B, n_chair, 2)``."""
        return self.trajectory(ball, chair, seed=seed)[..., 1:, :]

    # -- files -------------------------------------------------------------------------------

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the two graphs and ``planner.json`` into the directory ``path``."""
        root = Path(path)
        if root.exists() and not root.is_dir():
            raise UserError(f"{root}: exists and is not a directory")
        root.mkdir(parents=True, exist_ok=True)
        s = self.sampler
        meta = {
            "format": EXPORT_FORMAT,
            "window": self.window.to_dict(),
            "normalizer": self.normalizer.to_dict(),
            "canonical_P": self.canonical_P.tolist(),
            "seed": self.seed,
            "horizon": s.horizon,
            "clip_sample": s.clip_sample,
            "timesteps": s.timesteps.tolist(),
            "alpha": s.alpha.tolist(),
            "alpha_prev": s.alpha_prev.tolist(),
            "step_film": s.step_film.tolist(),
        }
        for name, data in (
            (CONDITION_FILE, self._condition_bytes),
            (DENOISER_FILE, self._denoiser_bytes),
            (PLANNER_FILE, (json.dumps(meta) + "\n").encode()),
        ):
            tmp = root / f".{name}.tmp-{os.getpid()}"
            try:
                tmp.write_bytes(data)
                os.replace(tmp, root / name)
            finally:
                tmp.unlink(missing_ok=True)
        return root

    @classmethod
    def load(cls, path: str | os.PathLike[str], threads: int = 1) -> OnnxPlanner:
        """A planner saved by :meth:`save`; UserError naming the file for a bad one."""
        root = Path(path)
        meta_path = root / PLANNER_FILE
        try:
            meta = json.loads(meta_path.read_text())
            condition = (root / CONDITION_FILE).read_bytes()
            denoiser = (root / DENOISER_FILE).read_bytes()
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise UserError(f"{root}: not a readable ONNX planner ({exc})") from exc
        if not isinstance(meta, dict) or meta.get("format") != EXPORT_FORMAT:
            raise UserError(f"{meta_path}: not a courtnav ONNX planner")
        try:
            sampler = _Sampler(
                timesteps=np.asarray(meta["timesteps"], dtype=np.int64),
                alpha=np.asarray(meta["alpha"], dtype=np.float32),
                alpha_prev=np.asarray(meta["alpha_prev"], dtype=np.float32),
                step_film=np.asarray(meta["step_film"], dtype=np.float32),
                clip_sample=bool(meta["clip_sample"]),
                horizon=int(meta["horizon"]),
            )
            return cls(
                condition,
                denoiser,
                sampler,
                window=WindowConfig.from_dict(meta["window"]),
                normalizer=WindowNormalizer.from_dict(meta["normalizer"]),
                canonical_P=meta["canonical_P"],
                seed=int(meta["seed"]),
                threads=threads,
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(f"{meta_path}: bad planner ({type(exc).__name__}: {exc})") from exc
