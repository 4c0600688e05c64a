"""`courtnav extract VIDEO... --out DATASET`: broadcast videos in, an episode dataset out."""

from __future__ import annotations

import json
import re
import time
from collections import Counter
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from courtnav.data import DatasetWriter, Manifest, SourceInfo
from courtnav.errors import UserError


def video_ids(paths: list[Path]) -> list[str]:
    """Dataset ids for the videos: the file stem, prefixed by its folder where stems clash
    (every synthetic match is a `match.mp4`)."""
    stems = Counter(p.stem for p in paths)
    ids = []
    for p in paths:
        raw = f"{p.parent.name}_{p.stem}" if stems[p.stem] > 1 else p.stem
        ids.append(re.sub(r"[^A-Za-z0-9_.-]", "_", raw).lstrip("_.-") or "video")
    if len(set(ids)) != len(ids):
        dup = next(i for i, c in Counter(ids).items() if c > 1)
        raise UserError(f"two videos would share the dataset id {dup!r}; rename one")
    return ids


def extract(
    videos: list[Path] = typer.Argument(..., help="Broadcast video files (any FFmpeg format)."),
    out: Path = typer.Option(..., "--out", help="Dataset directory to write (resumable)."),
    oracle: str = typer.Option(
        "", help="Take stages from a synthetic match's truth: any of court,ball,player,hits."
    ),
    hits_model: Path | None = typer.Option(
        None, "--hits-model", help="Hit detector from `courtnav hits train` (safetensors)."
    ),
    events_model: Path | None = typer.Option(
        None,
        "--events-model",
        help="Find the hits in the ball track, with this model from `courtnav ball "
        "events-train` (safetensors): instead of the sound, for videos without usable sound; "
        "with --hits-model too, in the sound and the ball track together (a weak sound "
        "confirmed by a break in the ball's path, a clear ball hit the sound missed).",
    ),
    ball_model: Path | None = typer.Option(
        None,
        "--ball-model",
        help="TrackNet weights for the ball stage: ours from `courtnav ball train` "
        "(.safetensors) or the public PyTorch TrackNet's state dict. Default: the classic "
        "tracker (no weights).",
    ),
    annotate: Path | None = typer.Option(
        None,
        "--annotate",
        metavar="OUT.mp4",
        help="Also write an annotated video (.mp4/.mkv/.mov) of each video after extraction: "
        "court model, ball and trail, near player, hits, matchplay, episode, court map, with "
        "the video's sound. With "
        "several VIDEOs, one file each: OUT stem + '_' + video id (e.g. ann_match.mp4).",
    ),
    annotate_frames: int = typer.Option(
        0,
        "--annotate-frames",
        min=0,
        metavar="N",
        help="With --annotate: also save N evenly spaced annotated matchplay frames per video "
        "as PNGs in '<OUT stem>_frames/'.",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the run's summary as JSON."),
) -> None:
    """Run the six extraction stages over each video and write the episode dataset.

    Videos already finished in OUT are skipped, so an interrupted run resumes. A video that
    cannot be read is reported and the others go on; the exit code is 1 if any failed.
    """
    # Imported here: the stages pull in scikit-learn, OpenCV and torch, which `--help` of
    # every other command should not wait for.
    from courtnav.extract.annotate import check_annotate_path
    from courtnav.extract.pipeline import ExtractConfig, extract_video, parse_oracle

    try:
        config = ExtractConfig(
            oracle=parse_oracle(oracle),
            hits_model=str(hits_model) if hits_model else None,
            ball_model=str(ball_model) if ball_model else None,
            events_model=str(events_model) if events_model else None,
        )
    except ValueError as exc:
        raise UserError(str(exc)) from exc
    if hits_model is not None and not hits_model.is_file():
        raise UserError(f"{hits_model}: no such model file")
    if events_model is not None:
        from courtnav.extract.ball_events import BallEventModel

        BallEventModel.load(events_model)  # a bad model fails here, not once per video
    if ball_model is not None:
        from courtnav.extract.tracknet import load_ball_model

        load_ball_model(ball_model)  # a bad weights file fails here, not once per video
    if annotate is not None:
        check_annotate_path(annotate)  # a bad path fails now, not after the extraction
    elif annotate_frames:
        raise UserError("--annotate-frames needs --annotate OUT.mp4")
    writer = DatasetWriter(out, Manifest(config=config.to_dict()))
    canonical_H = writer.base.canonical_H
    console = Console(stderr=True)
    results, failures, skipped = [], [], []
    started = time.perf_counter()
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        for path, vid in zip(videos, video_ids(videos), strict=True):
            if writer.has_video(vid):
                skipped.append(vid)
                continue
            task = bar.add_task(f"{vid}", total=None)

            def tick(stage: str, done: int, total: int | None, task=task, vid=vid) -> None:
                bar.update(task, description=f"{vid}: {stage}", completed=done, total=total)

            try:
                res = extract_video(path, vid, config, canonical_H, progress=tick)
                source = SourceInfo.from_file(
                    vid,
                    path,
                    res.info.fps,
                    res.info.width,
                    res.info.height,
                    res.summary["frames_read"],
                )
                writer.write_video(vid, source, res.tracks, res.episodes, res.frames)
                results.append(res.summary)
            except UserError as exc:
                failures.append({"video": str(path), "error": str(exc)})
                console.print(f"courtnav: error: {exc}")
            bar.remove_task(task)
    manifest = writer.finalise()
    annotated = []
    if annotate is not None:
        annotated = _write_annotated(
            out, annotate, videos, annotate_frames, writer, failures, console
        )
    summary = {
        "dataset": str(out),
        "videos": results,
        "skipped_done": skipped,
        "failed": failures,
        "counts": dict(manifest.counts),
        "frames_read": sum(r["frames_read"] for r in results),
        "frames_matchplay": sum(r["frames_matchplay"] for r in results),
        "episodes": sum(r["episodes"] for r in results),
        "seconds": round(time.perf_counter() - started, 2),
    }
    if annotate is not None:
        summary["annotated"] = annotated
    if as_json:
        typer.echo(json.dumps(summary))
    else:
        for r in results:
            stages = ", ".join(f"{k} {v:.1f}s" for k, v in r["stage_seconds"].items())
            typer.echo(
                f"{r['video_id']}: {r['frames_read']} frames, {r['frames_matchplay']} "
                f"matchplay, {r['hits']} hits (from the {r.get('hits_from', 'sound')}), "
                f"{r['episodes']} episodes "
                f"({r['episodes_flagged']} flagged); no court {r['no_court']}, ball lost "
                f"{r['ball_lost']}, player lost {r['player_lost']}; {stages}"
            )
        typer.echo(f"dataset {out}: {manifest.counts}")
        for a in annotated:
            pngs = f" and {len(a['pngs'])} PNG frames" if a["pngs"] else ""
            typer.echo(f"annotated {a['video_id']}: {a['path']} ({a['frames']} frames){pngs}")
    if failures:
        raise typer.Exit(1)


def _write_annotated(
    dataset: Path,
    annotate: Path,
    videos: list[Path],
    n_frames: int,
    writer: DatasetWriter,
    failures: list[dict],
    console: Console,
) -> list[dict]:
    """The annotated videos of the VIDEOs that are in the dataset now (extracted in this run
    or before), named after all the VIDEOs given; failures are reported and added."""
    from courtnav.extract.annotate import annotate_dataset, annotated_paths

    ids = video_ids(videos)
    todo = {v: p for p, v in zip(videos, ids, strict=True) if writer.has_video(v)}

    def failed(vid: str, exc: UserError) -> None:
        failures.append({"video": str(todo[vid]), "error": f"annotate: {exc}"})
        console.print(f"courtnav: error: {exc}")

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        tasks: dict[str, int] = {}

        def tick(vid: str, done: int, total: int) -> None:
            if vid not in tasks:
                tasks[vid] = bar.add_task(f"{vid}: annotate", total=total)
            bar.update(tasks[vid], completed=done, total=total)

        results = annotate_dataset(
            dataset,
            annotate,
            todo,
            outputs=annotated_paths(annotate, ids),
            png_frames=n_frames,
            progress=tick,
            on_error=failed,
        )
    return [r.to_dict() for r in results]
