"""`courtnav benchmark ...`: the paper's tables on our data."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from courtnav.errors import UserError

app = typer.Typer(help="Reproduce the paper's tables on a dataset.", no_args_is_help=True)


@app.command("imitation")
def imitation(
    dataset: Path = typer.Argument(..., help="Dataset directory (from courtnav extract)."),
    out: Path = typer.Option(
        ..., "--out", help="Directory for table.md, table.csv, runs.csv, history.csv, paths.png."
    ),
    seeds: int = typer.Option(3, min=1, help="Seeds per row (split, weights, noise)."),
    steps: int = typer.Option(1500, min=1, help="Optimiser steps per training run."),
    rows: str = typer.Option("", help="Only these policy kinds, comma-separated (default all)."),
    threads: int = typer.Option(2, min=1, help="Torch CPU threads."),
    as_json: bool = typer.Option(False, "--json", help="Print the table as JSON."),
) -> None:
    """Train and test every Table I row on the semi-automatic and automatic datasets."""
    import torch

    from courtnav.eval.imitation import (
        TABLE_I,
        history_frame,
        plot_paths,
        run_table,
        runs_frame,
        summarise,
        to_markdown,
    )
    from courtnav.policy.train import TrainConfig

    torch.set_num_threads(threads)
    chosen = TABLE_I
    if rows:
        kinds = {k.strip() for k in rows.split(",") if k.strip()}
        chosen = tuple(r for r in TABLE_I if r.kind in kinds)
        if not chosen:
            raise UserError(f"--rows {rows!r} names no Table I policy kind")
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    say = (lambda msg: None) if as_json else (lambda msg: typer.echo(msg, err=True))

    def write(results: list) -> None:
        summary = summarise(results)
        files = (
            ("table.md", to_markdown(summary)),
            ("table.csv", summary.to_csv(index=False)),
            ("runs.csv", runs_frame(results).to_csv(index=False)),
            ("history.csv", history_frame(results).to_csv(index=False)),
        )
        for name, text in files:
            tmp = out / (name + ".tmp")
            tmp.write_text(text)
            tmp.replace(out / name)

    try:
        results = run_table(
            dataset,
            list(range(seeds)),
            TrainConfig(steps=steps),
            chosen,
            progress=say,
            on_result=write,
        )
    except ValueError as exc:
        raise UserError(str(exc)) from exc
    summary = summarise(results)
    table = to_markdown(summary)
    plot_paths(results, out / "paths.png")
    if as_json:
        typer.echo(json.dumps({"rows": summary.to_dict(orient="records"), "out": str(out)}))
    else:
        typer.echo(table)
