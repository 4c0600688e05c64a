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
from courtnav.extract.pipeline import ExtractConfig, extract_video, parse_oracle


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
    as_json: bool = typer.Option(False, "--json", help="Print the run's summary as JSON."),
) -> None:
    """Run the six extraction stages over each video and write the episode dataset.

    Videos already finished in OUT are skipped, so an interrupted run resumes. A video that
    cannot be read is reported and the others go on; the exit code is 1 if any failed.
    """
    try:
        config = ExtractConfig(
            oracle=parse_oracle(oracle), hits_model=str(hits_model) if hits_model else None
        )
    except ValueError as exc:
        raise UserError(str(exc)) from exc
    if hits_model is not None and not hits_model.is_file():
        raise UserError(f"{hits_model}: no such model file")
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
    if as_json:
        typer.echo(json.dumps(summary))
    else:
        for r in results:
            stages = ", ".join(f"{k} {v:.1f}s" for k, v in r["stage_seconds"].items())
            typer.echo(
                f"{r['video_id']}: {r['frames_read']} frames, {r['frames_matchplay']} "
                f"matchplay, {r['hits']} hits, {r['episodes']} episodes "
                f"({r['episodes_flagged']} flagged); no court {r['no_court']}, ball lost "
                f"{r['ball_lost']}, player lost {r['player_lost']}; {stages}"
            )
        typer.echo(f"dataset {out}: {manifest.counts}")
    if failures:
        raise typer.Exit(1)
