"""`courtnav synth ...`: render synthetic broadcast matches and labelled hit clips."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from courtnav.errors import UserError

app = typer.Typer(
    help="Render synthetic broadcast matches (video, audio, exact ground truth).",
    no_args_is_help=True,
)


def _progress() -> Progress:
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeRemainingColumn(),
        transient=True,
    )


@app.command("match")
def match(
    out: Path = typer.Option(..., "--out", help="Directory to write the match into."),
    minutes: float = typer.Option(2.0, help="Length of the broadcast in minutes."),
    seed: int = typer.Option(0, help="Seed: the same seed gives the same match."),
    style: str = typer.Option("olympic_blue", help="Court style (see --list-styles)."),
    size: str = typer.Option("1280x720", help="Frame size WxH, 640x360 to 1920x1080."),
    fps: float = typer.Option(25.0, help="Frame rate: 25, 30 or 50."),
    as_json: bool = typer.Option(False, "--json", help="Print the match's meta as JSON."),
) -> None:
    """Write match.mp4, truth.parquet, events.parquet, points.parquet and meta.json to OUT."""
    from courtnav.synth.writer import MatchSpec, parse_size, write_match

    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a directory")
    try:
        width, height = parse_size(size)
        spec = MatchSpec(
            duration_s=minutes * 60.0, seed=seed, style=style, width=width, height=height, fps=fps
        )
    except ValueError as exc:
        raise UserError(str(exc)) from exc
    with _progress() as bar:
        task = bar.add_task(f"rendering {out}", total=None)

        def tick(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        meta = write_match(out, spec, progress=tick)
    if as_json:
        typer.echo(json.dumps(meta))
    else:
        fractions = ", ".join(f"{k} {v:.0%}" for k, v in sorted(meta["scene_fraction"].items()))
        typer.echo(
            f"wrote {out}: {meta['n_frames']} frames, {meta['n_points']} points, "
            f"{meta['n_hits']} hits; scenes: {fractions}"
        )


@app.command("hits")
def hits(
    out: Path = typer.Option(
        ..., "--out", help="Directory for the WAV clips, labels.csv and rallies/."
    ),
    # 2,400 + 4,800 clips (about 7 CPU-minutes) beat 600 + 1,200 on held-out matches: F1 0.927-0.931
    # over three training seeds against 0.912 (docs/results.md).
    n_hits: int = typer.Option(2400, min=1, help="Number of hit clips."),
    n_non_hits: int = typer.Option(4800, min=1, help="Number of non-hit clips."),
    # 32 five-minute tracks (16 took 108 MB and about 4 minutes on a loaded 2-core machine,
    # so some 220 MB and 8 minutes): on 12 held-out matches the rally
    # context fitted on them scored F1 0.956-0.959 over three models, on 16 tracks
    # 0.948-0.957 (docs/results.md).
    tracks: int = typer.Option(
        32,
        min=0,
        help="Whole match sound tracks written to OUT/rallies for the rally context stage "
        "(0: none; `courtnav hits train` then fits no context).",
    ),
    track_seconds: float = typer.Option(
        300.0, min=5.0, max=7200.0, help="Length of each match track in seconds."
    ),
    seed: int = typer.Option(0, help="Seed."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary."),
) -> None:
    """Write labelled audio clips (hits and non-hits) and whole match tracks with their hit
    times, for training the hit detector."""
    from courtnav.synth.audio import write_hit_clips
    from courtnav.synth.rally_tracks import RALLIES_DIR, write_rally_tracks

    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a directory")
    with _progress() as bar:
        clips_task = bar.add_task(f"writing {n_hits + n_non_hits} clips", total=n_hits + n_non_hits)
        path = write_hit_clips(
            out,
            n_hits,
            n_non_hits,
            seed,
            progress=lambda done, total: bar.update(clips_task, completed=done),
        )
        if tracks:
            tracks_task = bar.add_task(f"rendering {tracks} match tracks", total=tracks)
            write_rally_tracks(
                out / RALLIES_DIR,
                tracks,
                track_seconds,
                seed,
                progress=lambda done, total: bar.update(tracks_task, completed=done),
            )
    summary = {
        "out": str(out),
        "labels": str(path),
        "hits": n_hits,
        "non_hits": n_non_hits,
        "tracks": tracks,
    }
    typer.echo(
        json.dumps(summary)
        if as_json
        else f"wrote {n_hits} hit and {n_non_hits} non-hit clips to {out} ({path.name})"
        + (f" and {tracks} match tracks to {out / RALLIES_DIR}" if tracks else "")
    )
