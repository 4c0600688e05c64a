"""`courtnav train DATASET --out MODEL`: cut windows, split by episode, train a policy, save it.

The dataset's episodes are split into training, validation and test episodes with the seed;
the policy is trained on the first, validated on the second (progress and early stopping), and
the held-out test episodes are planned once at the end for the Table I metrics (in metres on
the court). The model directory gets ``model.safetensors`` and ``policy.json``; the latter's
``info`` records the dataset, the mode and the split, so an evaluation can find the test
episodes again.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from courtnav.data import MODES, load_dataset
from courtnav.data.windows import (
    ACTIONS,
    CONDITIONS,
    WindowConfig,
    WindowSet,
    make_windows,
    split_by_episode,
)
from courtnav.errors import UserError

if TYPE_CHECKING:
    from courtnav.policy import Policy, TrainProgress

# The policy kinds, for the help text only: `courtnav.policy.KINDS` is the registry (it
# needs torch, which `courtnav --help` should not wait for; a test keeps the two equal).
KIND_NAMES = ("diffusion", "act", "fcr", "ae_fcr")

__all__ = ["train"]


def _choice(name: str, value: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise UserError(f"--{name} must be one of {', '.join(choices)}, got {value!r}")
    return value


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"


def _test_metrics(policy: Policy, test: WindowSet) -> dict[str, float] | None:
    """Table I metrics of the policy's plans on the test windows, or None without any."""
    if not len(test) or not test.target_mask.any():
        return None
    from courtnav.eval import trajectory_metrics

    plans = policy.plan(test.ball, test.chair)
    H = test.canonical_H if policy.window.action == "image" else None
    return trajectory_metrics(plans, test.target, test.fps, mask=test.target_mask, H=H)


def train(
    dataset: Path = typer.Argument(
        ..., metavar="DATASET", help="Dataset directory (from courtnav extract)."
    ),
    out: Path = typer.Option(
        ..., "--out", "-o", metavar="MODEL", help="Model directory to write (made if missing)."
    ),
    policy: str = typer.Option(..., "--policy", help=f"Policy kind: {' | '.join(KIND_NAMES)}."),
    condition: str = typer.Option(
        "post", "--condition", help="Ball window: pre (the 32 steps up to now) | post (from now)."
    ),
    action: str = typer.Option(
        "image", "--action", help="Plan space: image (canonical pixels) | task (court metres)."
    ),
    mode: str = typer.Option(
        "automatic", "--mode", help="automatic (every episode) | semi (rejected ones left out)."
    ),
    steps: int | None = typer.Option(None, "--steps", help="Budget in optimiser steps."),
    epochs: int | None = typer.Option(
        None, "--epochs", help="Budget in passes over the training windows (not with --steps)."
    ),
    patience: int | None = typer.Option(
        None,
        "--patience",
        help="Stop early after this many validations without a better loss (default: off).",
    ),
    eval_every: int | None = typer.Option(
        None, "--eval-every", help="Steps between validations (default: once per epoch)."
    ),
    batch_size: int = typer.Option(256, "--batch-size", help="Windows per minibatch."),
    lr: float = typer.Option(1e-3, "--lr", help="AdamW learning rate."),
    weight_decay: float = typer.Option(1e-4, "--weight-decay", help="AdamW weight decay."),
    val_fraction: float = typer.Option(0.15, "--val", help="Fraction of episodes to validate."),
    test_fraction: float = typer.Option(0.15, "--test", help="Fraction of episodes held out."),
    seed: int = typer.Option(0, "--seed", help="Seed of the split, weights, batches and noise."),
    device: str = typer.Option("cpu", "--device", help="Torch device (cpu, cuda, ...)."),
    threads: int | None = typer.Option(
        None, "--threads", help="Torch CPU threads (default: torch's choice)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object, no progress."),
) -> None:
    """Train a planner on DATASET's episodes and save it to MODEL.

    Reproducible: the same dataset, options and --seed give the same model.
    """
    import torch

    from courtnav.policy import KINDS, TrainConfig, make_policy

    _choice("policy", policy, KINDS)
    window = WindowConfig(
        _choice("condition", condition, CONDITIONS), _choice("action", action, ACTIONS)
    )
    _choice("mode", mode, MODES)
    if threads is not None:
        if threads < 1:
            raise UserError(f"--threads must be at least 1, got {threads}")
        torch.set_num_threads(threads)
    try:
        budget = TrainConfig(
            steps=steps,
            epochs=epochs,
            batch_size=batch_size,
            lr=lr,
            weight_decay=weight_decay,
            patience=patience,
            eval_every=eval_every,
            device=device,
        )
    except ValueError as exc:
        raise UserError(str(exc).replace("steps or epochs", "--steps or --epochs")) from exc
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise UserError(f"--device {device}: CUDA is not available here")
    fractions = (1.0 - val_fraction - test_fraction, val_fraction, test_fraction)
    if min(fractions) < 0 or not all(math.isfinite(f) for f in fractions):
        raise UserError(
            f"--val and --test must be fractions summing to less than 1, got {val_fraction} "
            f"and {test_fraction}"
        )

    model = make_policy(policy, window, seed=seed, train=budget)  # UserError if unavailable
    data = load_dataset(dataset, mode=mode)
    try:
        windows = make_windows(data, window)
    except ValueError as exc:
        raise UserError(str(exc)) from exc
    train_set, val_set, test_set = split_by_episode(windows, fractions, seed=seed)
    if not len(train_set):
        raise UserError(
            f"{dataset}: {len(windows.episodes)} usable episodes leave none for training"
        )
    split = {
        "train": len(train_set.episodes),
        "val": len(val_set.episodes),
        "test": len(test_set.episodes),
    }
    total = budget.total_steps(len(train_set))
    if not as_json:
        typer.echo(
            f"training {policy} ({condition}, {action}) on {len(train_set)} windows of "
            f"{split['train']} episodes; validating on {len(val_set)} windows of "
            f"{split['val']}, testing on {len(test_set)} of {split['test']}; "
            f"{total} steps, {model.n_parameters} parameters"
        )
        if not len(val_set):
            typer.echo("no validation episodes: training the whole budget without validation")

    started = time.perf_counter()
    progress_bar: Progress | None = None
    task = None

    def show(p: TrainProgress) -> None:
        if progress_bar is not None and task is not None:
            progress_bar.update(
                task,
                completed=p.step,
                loss=_fmt(p.train_loss),
                val=_fmt(p.val_loss),
                best=_fmt(p.best_val_loss),
            )

    try:
        if as_json:
            log = model.fit(train_set, val_set)
        else:
            progress_bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("loss {task.fields[loss]}  val {task.fields[val]}"),
                TextColumn("best {task.fields[best]}"),
                TimeElapsedColumn(),
                console=Console(stderr=True),
            )
            with progress_bar:
                task = progress_bar.add_task(policy, total=total, loss="-", val="-", best="-")
                log = model.fit(train_set, val_set, progress=show)
    except RuntimeError as exc:
        raise UserError(f"training failed: {exc}") from exc

    metrics = _test_metrics(model, test_set)
    model.info = {
        "dataset": str(dataset),
        "mode": mode,
        "split": {
            "seed": seed,
            "fractions": list(fractions),
            "train": train_set.episodes,
            "val": val_set.episodes,
            "test": test_set.episodes,
        },
        "test_metrics": metrics,
    }
    model.save(out)
    summary = {
        "model": str(out),
        "policy": policy,
        "condition": condition,
        "action": action,
        "mode": mode,
        "seed": seed,
        "windows": {"train": len(train_set), "val": len(val_set), "test": len(test_set)},
        "episodes": split,
        "steps": log.steps,
        "total_steps": log.total_steps,
        "epochs": round(log.epochs, 3),
        "stopped_early": log.stopped_early,
        "final_train_loss": log.final_train_loss,
        "final_val_loss": log.final_val_loss,
        "best_val_loss": log.best_val_loss,
        "best_step": log.best_step,
        "test_metrics": metrics,
        "seconds": round(time.perf_counter() - started, 3),
    }
    if as_json:
        typer.echo(json.dumps(summary))
        return
    stop = " (stopped early)" if log.stopped_early else ""
    typer.echo(
        f"trained {log.steps} steps{stop} in {summary['seconds']:.1f} s: train loss "
        f"{_fmt(log.final_train_loss)}, val loss {_fmt(log.final_val_loss)}, best "
        f"{_fmt(log.best_val_loss)} at step {log.best_step if log.best_step else '-'}"
    )
    if metrics is not None:
        typer.echo(
            "test: RMSE {rmse:.3f} m, DTW {dtw:.3f}, ICP {icp:.3f} m, jerk {jerk:.3f} m/s^3".format(
                **metrics
            )
        )
    typer.echo(f"saved {out}")
