"""`courtnav ball ...`: train the TrackNet ball network on synthetic matches, track a video."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from courtnav.errors import UserError

app = typer.Typer(
    help="Ball tracking: train the TrackNet network on synthetic matches, track a video.",
    no_args_is_help=True,
)


@app.command("train")
def train(
    match_dirs: list[Path] = typer.Argument(
        ..., help="Synthetic match directories (from `courtnav synth match`) to train on."
    ),
    out: Path = typer.Option(..., "--out", help="Model file to write (.safetensors)."),
    epochs: int = typer.Option(10, min=1, max=1000, help="Training epochs."),
    samples: int = typer.Option(400, min=4, help="Training frames drawn from each match."),
    seed: int = typer.Option(0, min=0, help="Seed: the same seed and matches give the same model."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary instead of text."),
) -> None:
    """Train the TrackNet ball network (reduced width, one heatmap) and save it to OUT."""
    from courtnav.extract.tracknet import BallTrainConfig, train_tracknet

    if out.exists() and out.is_dir():
        raise UserError(f"{out}: is a directory; give a model file path")
    for d in match_dirs:
        if not d.is_dir():
            raise UserError(f"{d}: not a directory (a synthetic match from `courtnav synth match`)")
    console = Console(stderr=True)
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("epoch {task.completed}/{task.total}"),
        TextColumn("{task.fields[losses]}"),
        TimeRemainingColumn(),
        console=console,
        transient=as_json,
    ) as bar:
        task = bar.add_task("training", total=epochs, losses="reading frames")

        def tick(epoch: int, total: int, train_loss: float, val_loss: float, f1: float) -> None:
            bar.update(
                task,
                completed=epoch,
                losses=f"train loss {train_loss:.5f}  val loss {val_loss:.5f}  val F1 {f1:.3f}",
            )

        model = train_tracknet(
            match_dirs,
            training=BallTrainConfig(epochs=epochs, samples_per_match=samples, seed=seed),
            progress=tick,
        )
    model.save(out)
    info = model.info
    summary = {
        "model": str(out),
        "matches": len(match_dirs),
        "train_samples": info["train_samples"],
        "val_samples": info["val_samples"],
        "best_epoch": info["best_epoch"],
        "val_loss": round(info["val_loss"], 6),
        "val_precision": round(info["val_precision"], 4),
        "val_recall": round(info["val_recall"], 4),
        "val_f1": round(info["val_f1"], 4),
        "seconds": round(info["seconds"], 1),
    }
    if as_json:
        typer.echo(json.dumps(summary))
    else:
        typer.echo(
            f"saved {out}: best epoch {summary['best_epoch']}, val loss {summary['val_loss']}, "
            f"val precision {summary['val_precision']:.1%}, recall {summary['val_recall']:.1%}, "
            f"F1 {summary['val_f1']:.3f} (within 4 px, on validation crops)"
        )


@app.command("track")
def track(
    video: Path = typer.Argument(..., help="Broadcast video to track the ball in."),
    out: Path = typer.Option(
        ..., "--out", help="CSV to write: frame,t,ball_u,ball_v,ball_visible."
    ),
    model: Path | None = typer.Option(
        None,
        "--model",
        help="TrackNet weights (ours or the public PyTorch TrackNet's state "
        "dict); without it the classic tracker runs.",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the stage's counts as JSON."),
) -> None:
    """Track the ball through every frame of VIDEO and write its pixel per frame."""
    import pandas as pd

    from courtnav.extract.ball import make_ball_tracker
    from courtnav.extract.media import iter_frames, probe

    info = probe(video)
    tracker = make_ball_tracker(None if model is None else str(model))
    rows = []
    console = Console(stderr=True)
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} frames"),
        TimeRemainingColumn(),
        console=console,
        transient=as_json,
    ) as bar:
        task = bar.add_task(f"tracking {video.name}", total=info.n_frames)
        for index, t, bgr in iter_frames(video):
            row = {"frame": index, "t": t}
            tracker.update(index, t, bgr, row)
            rows.append(row)
            bar.update(task, completed=index + 1)
    tracks = tracker.finish(pd.DataFrame(rows))
    out.parent.mkdir(parents=True, exist_ok=True)
    tracks[["frame", "t", "ball_u", "ball_v", "ball_visible"]].to_csv(out, index=False)
    if as_json:
        typer.echo(json.dumps({"csv": str(out), **tracker.stats}))
    else:
        seen = int(tracks["ball_visible"].sum())
        typer.echo(f"wrote {out}: ball in {seen} of {len(tracks)} frames")
