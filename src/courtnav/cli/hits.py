"""`courtnav hits ...`: train the audio hit detector on labelled clips, find hits in a video."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from courtnav.errors import UserError

app = typer.Typer(
    help="Audio ball-hit detector: train on labelled clips, detect hit times in a video.",
    no_args_is_help=True,
)


def _progress(as_json: bool) -> Progress:
    """A progress bar on stderr whose tasks carry `unit` and `losses` fields; gone when
    done with --json, so that stdout and the terminal hold only the summary."""
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[unit]} {task.completed}/{task.total}"),
        TextColumn("{task.fields[losses]}"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=as_json,
    )


@app.command("train")
def train(
    clips_dir: Path = typer.Argument(
        ..., help="Directory of audio clips with labels.csv (file,label,onset_s)."
    ),
    out: Path = typer.Option(..., "--out", help="Model file to write (.safetensors)."),
    epochs: int = typer.Option(30, min=1, max=1000, help="Training epochs."),
    seed: int = typer.Option(0, min=0, help="Seed: the same seed and clips give the same model."),
    adapt: list[Path] = typer.Option(
        [],
        "--adapt",
        help="A broadcast video (or audio file) whose sound to adapt the detector to, no "
        "labels needed: the videos you will extract. Repeat for more. Synthetic clips alone "
        "give a detector that hears few real hits; hits you mark (`courtnav hits tune`) "
        "did more for it on real clips than this did.",
    ),
    adapt_weight: float = typer.Option(
        0.3, min=0.0, max=10.0, help="Weight of the adaptation (0: none)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary instead of text."),
) -> None:
    """Train the hit detector on CLIPS_DIR and save it to OUT."""
    from courtnav.extract.hits import HitDetector, HitFeatureConfig, HitTrainConfig
    from courtnav.extract.media import read_audio

    if out.exists() and out.is_dir():
        raise UserError(f"{out}: is a directory; give a model file path")
    rate = HitFeatureConfig().sample_rate
    # Read first, so that an unreadable video fails before the long part.
    adapt_to = [read_audio(path, rate, mono=True) for path in adapt]
    with _progress(as_json) as bar:
        task = bar.add_task(
            f"training on {clips_dir}", total=epochs, unit="epoch", losses="reading clips"
        )

        def tick(epoch: int, total: int, train_loss: float, val_loss: float) -> None:
            bar.update(
                task,
                completed=epoch,
                losses=f"train loss {train_loss:.4f}  val loss {val_loss:.4f}",
            )

        context_task = None

        def context_tick(done: int, total: int) -> None:
            nonlocal context_task
            if context_task is None:
                context_task = bar.add_task(
                    "fitting the rally context", total=total, unit="track", losses=""
                )
            bar.update(context_task, completed=done)

        detector = HitDetector.train(
            clips_dir,
            training=HitTrainConfig(epochs=epochs, seed=seed, adapt_weight=adapt_weight),
            progress=tick,
            context_progress=context_tick,
            adapt_to=adapt_to,
        )
    detector.save(out)
    info = detector.info
    summary = {
        "model": str(out),
        "clips": info["clips"],
        "train_windows": info["train_windows"],
        "val_windows": info["val_windows"],
        "best_epoch": info["best_epoch"],
        "val_loss": round(info["val_loss"], 5),
        "val_accuracy": round(info["val_accuracy"], 4),
        "val_hit_recall": round(info["val_hit_recall"], 4),
        "context": info.get("context"),
        "adapted": info.get("adapted"),
    }
    if as_json:
        typer.echo(json.dumps(summary))
    else:
        typer.echo(
            f"saved {out}: best epoch {summary['best_epoch']}, val loss {summary['val_loss']}, "
            f"val accuracy {summary['val_accuracy']:.1%}, "
            f"hit recall {summary['val_hit_recall']:.1%}"
        )
        adapted = summary["adapted"]
        if adapted is not None:
            typer.echo(
                f"adapted to {adapted['seconds']:.0f} s of broadcast sound in "
                f"{adapted['tracks']} files ({adapted['windows']} windows; domain loss "
                f"{adapted['last_domain_loss']:.3f}, 0.693 when it cannot tell them apart)"
            )
        context = summary["context"]
        if context is None:
            typer.echo(f"no rally context: {clips_dir}/rallies has no labels.csv")
        elif "cv_f1" in context:
            typer.echo(
                f"rally context from {context['tracks']} tracks: threshold "
                f"{context['threshold']}, {context['folds']}-fold cross-validated F1 "
                f"{context['cv_f1']:.3f} ({context['cv_f1_without']:.3f} without it)"
            )


@app.command("detect")
def detect(
    video: Path = typer.Argument(..., help="Video (or audio) file whose sound to search."),
    model: Path = typer.Option(..., "--model", help="Model file from `courtnav hits train`."),
    threshold: float | None = typer.Option(
        None,
        min=0.01,
        max=0.99,
        help="Hit probability threshold (default: the model's); with a rally context, the "
        "threshold on its probability.",
    ),
    no_context: bool = typer.Option(
        False,
        "--no-context",
        help="Pick peaks of the window probabilities alone, ignoring the model's rally context.",
    ),
    as_json: bool = typer.Option(False, "--json", help='Print {"hits": [seconds, ...]}.'),
) -> None:
    """Print the times (seconds) of the ball hits heard in VIDEO."""
    from courtnav.extract.hits import HitDetector

    detector = HitDetector.load(model)
    found = detector.detect_file(video, threshold, use_context=not no_context)
    hits = [round(float(t), 4) for t in found]
    if as_json:
        typer.echo(json.dumps({"hits": hits}))
        return
    typer.echo(f"{len(hits)} hits in {video}")
    for t in hits:
        typer.echo(f"{t:10.3f}")


@app.command("tune")
def tune(
    model: Path = typer.Argument(..., help="Model file from `courtnav hits train`."),
    marked_dir: Path = typer.Argument(
        ...,
        help="Directory of your own broadcasts' sound (videos or audio files) with labels.csv "
        "(file,t): one row per hit as heard, in seconds; every hit in a file must be marked.",
    ),
    clips: Path = typer.Option(
        ...,
        "--clips",
        help="The synthetic clips the model was trained on (`courtnav synth hits`): a sample "
        "of them keeps what it learnt there, and their rallies/ refit its rally context.",
    ),
    out: Path = typer.Option(..., "--out", help="Tuned model file to write (.safetensors)."),
    epochs: int = typer.Option(6, min=1, max=100, help="Tuning epochs."),
    seed: int = typer.Option(0, min=0, help="Seed: the same seed and data give the same model."),
    keep_context: bool = typer.Option(
        False,
        "--keep-context",
        help="Keep the model's rally context as it is instead of fitting it again on "
        "CLIPS/rallies with its settings (faster; but it was fitted for the untuned network).",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary instead of text."),
) -> None:
    """Tune a trained hit detector on hits marked in your own broadcasts' sound."""
    from courtnav.extract.hit_tune import MarkedTrack, TuneConfig, tune_detector
    from courtnav.extract.hits import HitDetector
    from courtnav.extract.media import read_audio
    from courtnav.synth.audio import read_hit_clips
    from courtnav.synth.rally_tracks import RALLIES_DIR, read_rally_tracks

    if out.exists() and out.is_dir():
        raise UserError(f"{out}: is a directory; give a model file path")
    detector = HitDetector.load(model)
    rate = detector.features.sample_rate
    sound: dict[Path, object] = {}  # samples, read once while labels.csv is checked

    def duration_of(path: Path) -> float:
        sound[path] = read_audio(path, rate, mono=True)[0]
        return len(sound[path]) / rate

    try:
        marked = [
            MarkedTrack(sound[t.path], rate, t.hits)
            for t in read_rally_tracks(marked_dir, duration_of)
        ]
        synthetic = read_hit_clips(clips)
    except (FileNotFoundError, ValueError) as exc:
        raise UserError(str(exc)) from exc
    if not marked:
        raise UserError(f"{marked_dir}: labels.csv lists no files")
    rallies = clips / RALLIES_DIR
    refit = not keep_context and detector.context is not None and (rallies / "labels.csv").is_file()
    with _progress(as_json) as bar:
        task = bar.add_task(
            f"tuning on {marked_dir}", total=epochs, unit="epoch", losses="reading clips"
        )

        def tick(epoch: int, total: int, loss: float) -> None:
            bar.update(task, completed=epoch, losses=f"loss {loss:.4f}")

        tuned = tune_detector(
            detector, marked, synthetic, TuneConfig(epochs=epochs, seed=seed), tick
        )
        if refit:
            context_task = bar.add_task(
                "fitting the rally context", total=None, unit="track", losses=""
            )
            tuned.fit_context(
                rallies,
                tuned.context.config,
                seed=seed,
                progress=lambda done, total: bar.update(context_task, completed=done, total=total),
            )
    tuned.save(out)
    summary = {
        "model": str(out),
        **{k: tuned.info["tuned"][k] for k in ("tracks", "hits", "seconds")},
        "context": "refitted" if refit else ("kept" if tuned.context is not None else None),
    }
    if as_json:
        typer.echo(json.dumps(summary))
        return
    typer.echo(
        f"saved {out}: tuned on {summary['hits']} marked hits in {summary['tracks']} files "
        f"({summary['seconds']:.0f} s of sound); rally context {summary['context'] or 'none'}"
    )
