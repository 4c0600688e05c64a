"""`courtnav review DATASET`: list flagged episodes, record accept/reject decisions."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pandas as pd
import typer
from rich.console import Console
from rich.table import Table

from courtnav.data import read_episodes, update_review
from courtnav.errors import UserError


def _rows(episodes: pd.DataFrame) -> list[dict[str, Any]]:
    def number(x: float) -> float | None:
        return None if math.isnan(x) else round(float(x), 3)

    return [
        {
            "episode_id": e.episode_id,
            "video_id": e.video_id,
            "start_frame": int(e.start_frame),
            "end_frame": int(e.end_frame),
            "t_start": number(e.t_start),
            "t_end": number(e.t_end),
            "far_hit_t": number(e.far_hit_t),
            "near_hit_t": number(e.near_hit_t),
            "status": e.status,
            "flags": [f for f in str(e.flags).split(",") if f],
        }
        for e in episodes.itertuples(index=False)
    ]


def review(
    dataset: Path = typer.Argument(
        ..., metavar="DATASET", help="Dataset directory (from courtnav extract)."
    ),
    ids: list[str] = typer.Argument(
        None,
        metavar="ID",
        help="More episode ids for the one --accept, --reject or --reset given.",
        show_default=False,
    ),
    accept: list[str] = typer.Option(
        [], "--accept", metavar="ID", help="Accept an episode (repeat, or list ids after it)."
    ),
    reject: list[str] = typer.Option(
        [], "--reject", metavar="ID", help="Reject an episode: left out of the semi dataset."
    ),
    reset: list[str] = typer.Option(
        [], "--reset", metavar="ID", help="Forget the decision on an episode (back to auto)."
    ),
    show_all: bool = typer.Option(False, "--all", help="List every episode, not only flagged."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """List the flagged episodes of DATASET and record review decisions in its review.json.

    Rejected episodes are left out of the semi-automatic dataset. Several ids may follow one
    option: courtnav review DATASET --reject ID ID ...
    """
    extra = list(ids or [])
    actions = {"accept": list(accept), "reject": list(reject), "reset": list(reset)}
    if extra:
        used = [name for name, given in actions.items() if given]
        if len(used) != 1:
            raise UserError(
                "episode ids after DATASET need exactly one of --accept, --reject or --reset "
                f"(got {', '.join('--' + u for u in used) or 'none'}); put each id after its "
                "own option to mix them"
            )
        actions[used[0]] += extra

    _, episodes, _ = read_episodes(dataset)
    if any(actions.values()):
        update_review(dataset, episodes["episode_id"], **actions)
        _, episodes, _ = read_episodes(dataset)

    shown = episodes if show_all else episodes[episodes["flags"] != ""]
    statuses = episodes["status"].value_counts()
    counts = {
        "episodes": len(episodes),
        "flagged": int((episodes["flags"] != "").sum()),
        **{s: int(statuses.get(s, 0)) for s in ("auto", "accepted", "rejected")},
    }
    changed = {
        "accepted": actions["accept"],
        "rejected": actions["reject"],
        "reset": actions["reset"],
    }
    if as_json:
        summary = {"dataset": str(dataset), "changed": changed, "counts": counts}
        typer.echo(json.dumps({**summary, "episodes": _rows(shown)}))
        return

    for verb, done in changed.items():
        if done:
            typer.echo(f"{verb} {len(done)}: {' '.join(done)}")
    rows = _rows(shown)
    what = "episodes" if show_all else "flagged episodes"
    if not rows:
        typer.echo(f"no {what} ({counts['episodes']} episodes in all)")
        return
    table = Table(title=f"{len(rows)} {what} of {counts['episodes']} in {dataset}")
    table.add_column("episode", no_wrap=True)
    table.add_column("video", no_wrap=True)
    table.add_column("start s", justify="right")
    table.add_column("end s", justify="right")
    table.add_column("frames", justify="right", no_wrap=True)
    table.add_column("status")
    table.add_column("flags", overflow="fold")
    for r in rows:
        table.add_row(
            r["episode_id"],
            r["video_id"],
            f"{r['t_start']:.2f}",
            f"{r['t_end']:.2f}",
            f"{r['start_frame']}-{r['end_frame']}",
            r["status"],
            ", ".join(r["flags"]) or "-",
        )
    console = Console()
    # Piped output gets rich's 80 columns otherwise, which folds the flags needlessly.
    (console if console.is_terminal else Console(width=120)).print(table)
    typer.echo(
        f"{counts['accepted']} accepted, {counts['rejected']} rejected, {counts['auto']} auto"
    )
