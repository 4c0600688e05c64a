"""The paper's Table I: every imitation policy on the same held-out episodes, several seeds.

Each row is a (policy, condition, action space) triple; each is trained on the automatic
dataset (every episode) and on the semi-automatic one (episodes rejected in review.json left
out), with several seeds. The episodes review kept are split by episode with the seed; the
rejected ones are extra training data for the automatic dataset. So the test episodes of a
seed are the same for both datasets and every row, and the numbers compare down a column.
All metrics are in metres on the court: image-space plans are mapped through the canonical
camera's H^-1 first.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from courtnav.data import WindowConfig, WindowSet, load_dataset, make_windows, split_by_episode
from courtnav.eval.metrics import to_court, trajectory_metrics
from courtnav.geometry.court import COURT_LINES
from courtnav.policy import make_policy
from courtnav.policy.train import TrainConfig, TrainLog

METRICS = ("rmse", "dtw", "icp", "jerk")
MODES = ("semi", "automatic")


@dataclass(frozen=True)
class Row:
    """One row of Table I."""

    label: str
    kind: str
    condition: str
    action: str

    @property
    def name(self) -> str:
        space = "I_space" if self.action == "image" else "T_space"
        return f"{self.label} {self.condition.capitalize()} 2D {space}"


TABLE_I: tuple[Row, ...] = (
    Row("Diffusion", "diffusion", "pre", "image"),
    Row("Diffusion", "diffusion", "post", "image"),
    Row("ACT", "act", "pre", "image"),
    Row("ACT", "act", "post", "image"),
    Row("FCR", "fcr", "pre", "image"),
    Row("FCR", "fcr", "post", "image"),
    Row("AE+FCR", "ae_fcr", "pre", "image"),
    Row("Diffusion", "diffusion", "post", "task"),
)


@dataclass
class RunResult:
    """One trained row on one dataset mode and seed, with its test plans for the figure."""

    row: Row
    mode: str
    seed: int
    metrics: dict[str, float]
    plans_m: np.ndarray  # (N, 18, 2) court metres
    truth_m: np.ndarray  # (N, 18, 2)
    chair_m: np.ndarray  # (N, 2)
    seconds: float  # wall time of fit + plan
    log: TrainLog | None = None


def flattening_step(history: Sequence[dict], fraction: float = 0.95) -> int | None:
    """The first evaluated step by which the validation loss has made ``fraction`` of its
    whole drop (from the first evaluation to the best one): where the curve flattens.

    ``history`` is :attr:`TrainLog.history`; None when it has no validation losses. A curve
    that never drops flattens at its first evaluation.
    """
    if not (0.0 < fraction <= 1.0):
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
    points = [(h["step"], h["val_loss"]) for h in history if h.get("val_loss") is not None]
    if not points:
        return None
    first, best = points[0][1], min(v for _, v in points)
    level = first - fraction * (first - best)
    return next(step for step, v in points if v <= level + 1e-12)


def _split(windows: WindowSet, seed: int, rejected: set[str]):
    """(train, val, test, extra): the episodes review kept are split by episode with `seed`;
    the rejected ones (`extra`) are training data of the automatic dataset only, so every
    mode and row of a seed is tested on the same kept episodes."""
    kept = windows.of_episodes([e for e in windows.episodes if e not in rejected])
    extra = windows.of_episodes([e for e in windows.episodes if e in rejected])
    train, val, test = split_by_episode(kept, (0.7, 0.15, 0.15), seed=seed)
    return train, val, test, extra


def _concat(a: WindowSet, b: WindowSet) -> WindowSet:
    """The windows of `a` followed by those of `b` (same config)."""
    if not len(b):
        return a
    return WindowSet(
        config=a.config,
        ball=np.concatenate([a.ball, b.ball]),
        ball_mask=np.concatenate([a.ball_mask, b.ball_mask]),
        chair=np.concatenate([a.chair, b.chair]),
        target=np.concatenate([a.target, b.target]),
        target_mask=np.concatenate([a.target_mask, b.target_mask]),
        episode_id=np.concatenate([a.episode_id, b.episode_id]),
        frame=np.concatenate([a.frame, b.frame]),
        fps=a.fps,
        canonical_P=a.canonical_P,
    )


def run_table(
    dataset: Path,
    seeds: Sequence[int],
    train: TrainConfig,
    rows: Sequence[Row] = TABLE_I,
    modes: Sequence[str] = MODES,
    progress: Callable[[str], None] | None = None,
    on_result: Callable[[list[RunResult]], None] | None = None,
) -> list[RunResult]:
    """Train and test every row on every mode and seed. ``on_result(results so far)`` runs
    after each training run (the CLI rewrites its tables then, so a long benchmark that is
    stopped keeps the runs it finished)."""
    import time

    auto = load_dataset(dataset, mode="automatic")
    semi_ids = set(load_dataset(dataset, mode="semi").episodes["episode_id"])
    rejected = set(auto.episodes["episode_id"]) - semi_ids
    windows: dict[tuple[str, str], WindowSet] = {}
    results: list[RunResult] = []
    for row in rows:
        key = (row.condition, row.action)
        if key not in windows:
            windows[key] = make_windows(auto, WindowConfig(row.condition, row.action))
        for seed in seeds:
            train_w, val_w, test_w, extra = _split(windows[key], seed, rejected)
            if not len(test_w):
                raise ValueError(f"{dataset}: seed {seed} leaves no test episode")
            for mode in modes:
                tr = train_w if mode == "semi" else _concat(train_w, extra)
                va = val_w
                if progress is not None:
                    progress(f"{row.name} / {mode} / seed {seed}: {len(tr)} windows")
                start = time.perf_counter()
                policy = make_policy(
                    row.kind, WindowConfig(row.condition, row.action), seed=seed, train=train
                )
                log = policy.fit(tr, va)
                plans = policy.plan(test_w.ball, test_w.chair)
                H = test_w.canonical_H if row.action == "image" else None
                metrics = trajectory_metrics(
                    plans, test_w.target, test_w.fps, mask=test_w.target_mask, H=H
                )
                chair_m = to_court(test_w.chair[:, None, :], test_w.canonical_H)[:, 0]
                results.append(
                    RunResult(
                        row,
                        mode,
                        seed,
                        metrics,
                        to_court(plans, H),
                        to_court(test_w.target, H),
                        chair_m,
                        time.perf_counter() - start,
                        log,
                    )
                )
                if progress is not None:
                    done = results[-1]
                    progress(
                        f"  {done.seconds:.0f} s, best val loss {log.best_val_loss} at step "
                        f"{log.best_step}, RMSE {done.metrics['rmse']:.3f} m"
                    )
                if on_result is not None:
                    on_result(list(results))
    return results


def summarise(results: Sequence[RunResult]) -> pd.DataFrame:
    """Mean and standard deviation over seeds: one row per (mode, Table I row)."""
    records = [
        {"mode": r.mode, "method": r.row.name, "seed": r.seed, **r.metrics, "train_s": r.seconds}
        for r in results
    ]
    df = pd.DataFrame(records)
    order = {row.name: i for i, row in enumerate(TABLE_I)}
    agg = (
        df.groupby(["mode", "method"], sort=False)
        .agg(
            **{f"{m}_mean": (m, "mean") for m in METRICS},
            **{f"{m}_std": (m, "std") for m in METRICS},
            seeds=("seed", "count"),
            train_s=("train_s", "mean"),
        )
        .reset_index()
    )
    agg["order"] = agg["method"].map(order)
    return agg.sort_values(["mode", "order"], ascending=[False, True]).drop(columns="order")


def runs_frame(results: Sequence[RunResult]) -> pd.DataFrame:
    """One row per training run: metrics, wall seconds, steps, best and final validation loss
    and the step where the validation curve flattens (:func:`flattening_step`)."""
    records = []
    for r in results:
        log = r.log
        records.append(
            {
                "mode": r.mode,
                "method": r.row.name,
                "seed": r.seed,
                **r.metrics,
                "train_s": r.seconds,
                "steps": log.steps if log else None,
                "best_step": log.best_step if log else None,
                "best_val_loss": log.best_val_loss if log else None,
                "final_val_loss": log.final_val_loss if log else None,
                "flat_step": flattening_step(log.history) if log else None,
            }
        )
    return pd.DataFrame(records)


def history_frame(results: Sequence[RunResult]) -> pd.DataFrame:
    """Every evaluation of every run: mode, method, seed, step, train_loss, val_loss."""
    records = [
        {"mode": r.mode, "method": r.row.name, "seed": r.seed, **h}
        for r in results
        if r.log is not None
        for h in r.log.history
    ]
    return pd.DataFrame(
        records, columns=["mode", "method", "seed", "step", "epoch", "train_loss", "val_loss"]
    )


def to_markdown(summary: pd.DataFrame) -> str:
    """Table I as Markdown: mean ± std per metric (m, m, m, m/s³)."""
    lines = [
        "| data | method | RMSE (m) | DTW | ICP (m) | jerk (m/s³) | seeds |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in summary.itertuples():
        cells = []
        for m in METRICS:
            mean, std = getattr(r, f"{m}_mean"), getattr(r, f"{m}_std")
            cells.append(f"{mean:.3f} ± {0.0 if np.isnan(std) else std:.3f}")
        lines.append(f"| {r.mode} | {r.method} | " + " | ".join(cells) + f" | {r.seeds} |")
    return "\n".join(lines) + "\n"


def plot_paths(results: Sequence[RunResult], path: Path, n_windows: int = 6) -> Path:
    """Figure 6-style plot: predicted vs ground-truth chair paths on the court, per method.

    One panel per Table I row (semi-automatic data, first seed), the same test windows in
    each: evenly spaced through the test set.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = [r for r in results if r.mode == "semi" and r.seed == results[0].seed] or list(results)
    cols = 4
    rows = int(np.ceil(len(chosen) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 4.6 * rows), squeeze=False)
    for ax, res in zip(axes.flat, chosen, strict=False):
        for seg in COURT_LINES.values():
            seg = np.asarray(seg)
            ax.plot(seg[:, 0], seg[:, 1], color="0.6", lw=0.8)
        pick = np.linspace(0, len(res.plans_m) - 1, min(n_windows, len(res.plans_m))).astype(int)
        for k, i in enumerate(pick):
            c = plt.get_cmap("tab10")(k % 10)
            ax.plot(res.truth_m[i, :, 0], res.truth_m[i, :, 1], color=c, lw=2.0, alpha=0.5)
            ax.plot(res.plans_m[i, :, 0], res.plans_m[i, :, 1], color=c, lw=1.0, ls="--")
            ax.plot(*res.chair_m[i], "o", color=c, ms=3)
        ax.set_xlim(-7, 7)
        ax.set_ylim(-16, -3)
        ax.set_aspect("equal")
        ax.set_title(f"{res.row.name}\nRMSE {res.metrics['rmse']:.2f} m", fontsize=9)
    for ax in list(axes.flat)[len(chosen) :]:
        ax.axis("off")
    fig.suptitle("near-court chair paths: ground truth (solid) vs plan (dashed), 18 steps")
    path = Path(path)
    tmp = path.with_suffix(".tmp" + path.suffix)
    fig.savefig(tmp, dpi=100, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return path
