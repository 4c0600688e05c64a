"""`courtnav ball ...`: train the TrackNet ball network on synthetic matches, track a video,
and find hits and bounces in a ball track."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from courtnav.errors import UserError

app = typer.Typer(
    help="Ball tracking: train the TrackNet network on synthetic matches, track a video; "
    "find hits and bounces in a ball track.",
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

    from courtnav.extract.ball import make_ball_tracker
    from courtnav.extract.media import iter_frames, probe

    info = probe(video)
    tracker = make_ball_tracker(None if model is None else str(model))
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
        tracks = tracker.track(
            iter_frames(video), lambda index: bar.update(task, completed=index + 1)
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    tracks[["frame", "t", "ball_u", "ball_v", "ball_visible"]].to_csv(out, index=False)
    if as_json:
        typer.echo(json.dumps({"csv": str(out), **tracker.stats}))
    else:
        seen = int(tracks["ball_visible"].sum())
        typer.echo(f"wrote {out}: ball in {seen} of {len(tracks)} frames")


@app.command("events-train")
def events_train(
    out: Path = typer.Option(..., "--out", help="Model file to write (.safetensors)."),
    tracks: int = typer.Option(
        48, min=2, help="Simulated match tracks to learn from (every 8th is held out)."
    ),
    minutes: float = typer.Option(10.0, min=0.5, max=120.0, help="Length of each track."),
    seed: int = typer.Option(0, min=0, help="Seed: the same seed and sizes give the same model."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary instead of text."),
) -> None:
    """Train the ball-track event finder on simulated ball tracks and save it to OUT.

    It finds hits and bounces where the ball's image path breaks. The tracks are the match
    simulator's ball through the director's main camera, spoilt as ball trackers spoil them;
    their frame rates cycle through 25, 30, 50 and 60 fps. No video is rendered (some 7 s
    per 10-minute track).
    """
    from courtnav.extract.ball_events import fit_ball_events
    from courtnav.synth.event_tracks import simulate_event_track

    if out.exists() and out.is_dir():
        raise UserError(f"{out}: is a directory; give a model file path")
    console = Console(stderr=True)
    rng_seeds = [seed * 100_003 + 1000 + k for k in range(tracks)]
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeRemainingColumn(),
        console=console,
        transient=as_json,
    ) as bar:
        task = bar.add_task("simulating tracks", total=tracks)
        simulated = []
        for k, track_seed in enumerate(rng_seeds):
            fps = (25.0, 30.0, 50.0, 60.0)[k % 4]
            simulated.append(simulate_event_track(60.0 * minutes, fps, track_seed))
            bar.update(task, completed=k + 1)
        fit_task = bar.add_task("finding candidates", total=tracks)
        model, info = fit_ball_events(
            simulated,
            seed=seed,
            progress=lambda done, total: bar.update(fit_task, completed=done),
        )
    model.save(out)
    summary = {"model": str(out), **info}
    if as_json:
        typer.echo(json.dumps(summary))
        return
    line = f"saved {out}: {info['tracks']} tracks, {info['candidates']} candidates"
    val = info.get("validation")
    if val:
        line += (
            f"; held-out hits P {val['hit']['precision']:.3f} R {val['hit']['recall']:.3f} "
            f"F1 {val['hit']['f1']:.3f}, bounces F1 {val['bounce']['f1']:.3f} "
            f"({val['tracks']} tracks)"
        )
    typer.echo(line)


@app.command("events")
def events(
    track_csv: Path = typer.Argument(
        ..., help="Ball track CSV with columns t, ball_u, ball_v, ball_visible (`ball track`)."
    ),
    model: Path = typer.Option(..., "--model", help="Model from `courtnav ball events-train`."),
    height: int = typer.Option(
        ..., "--height", min=16, help="Height in pixels of the video the track came from."
    ),
    width: int | None = typer.Option(
        None, "--width", min=16, help="Its width (default: 16/9 of the height)."
    ),
    out: Path | None = typer.Option(None, "--out", help="Also write the events to this CSV."),
    as_json: bool = typer.Option(
        False, "--json", help='Print {"hits": [s, ...], "bounces": [s, ...]}.'
    ),
) -> None:
    """Find hits and bounces in a ball track: where the ball's image path breaks."""
    import pandas as pd

    from courtnav.extract.ball_events import BallEventModel
    from courtnav.files import atomic_write

    finder = BallEventModel.load(model)
    try:
        table = pd.read_csv(track_csv)
    except (OSError, ValueError) as exc:
        raise UserError(f"{track_csv}: cannot read the ball track ({exc})") from exc
    missing = [c for c in ("t", "ball_u", "ball_v", "ball_visible") if c not in table]
    if missing:
        raise UserError(f"{track_csv}: missing column(s) {missing}")
    t = pd.to_numeric(table["t"], errors="coerce").to_numpy(dtype=float)
    if len(t) == 0 or not np.isfinite(t).all() or (np.diff(t) <= 0).any():
        raise UserError(f"{track_csv}: column t must hold increasing times (s)")
    visible = table["ball_visible"].astype(str).str.lower().isin(["true", "1"]).to_numpy()
    uv = np.array(table[["ball_u", "ball_v"]].apply(pd.to_numeric, errors="coerce"), dtype=float)
    uv[~visible] = np.nan
    found = finder.find_events(t, uv, float(height), float(width or height * 16 / 9))
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(out) as handle:
            found.to_csv(handle, index=False)
    hits = found.loc[found["kind"] == "hit", "t"].round(3).tolist()
    bounces = found.loc[found["kind"] == "bounce", "t"].round(3).tolist()
    if as_json:
        typer.echo(json.dumps({"hits": hits, "bounces": bounces}))
    else:
        typer.echo(f"{len(hits)} hits, {len(bounces)} bounces in {track_csv}")
        if hits:
            typer.echo("hits (s): " + " ".join(f"{h:.3f}" for h in hits))
