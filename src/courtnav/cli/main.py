"""The `courtnav` command. Thin: parse options, call the library, print."""

from __future__ import annotations

import sys

import typer

from courtnav import __version__
from courtnav.cli import ball, benchmark, hits, synth
from courtnav.cli.demo import demo
from courtnav.cli.extract import extract
from courtnav.cli.review import review
from courtnav.cli.train import train
from courtnav.errors import UserError

app = typer.Typer(
    name="courtnav",
    help="Learn wheelchair tennis navigation from broadcast video, and drive a chair with it.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"courtnav {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """courtnav: extract, learn, transfer and test wheelchair tennis navigation."""


app.command(
    help="Launch a few balls and let the chair chase each one; print a table, save a plot."
)(demo)
app.add_typer(synth.app, name="synth")
app.add_typer(benchmark.app, name="benchmark")
app.add_typer(hits.app, name="hits")
app.add_typer(ball.app, name="ball")
app.command(help="Extract episodes from broadcast videos into a dataset (resumable).")(extract)
app.command(help="Train an image-space planner (diffusion, ACT, FCR, AE+FCR) on a dataset.")(train)
app.command(help="List flagged episodes of a dataset and record accept/reject decisions.")(review)


def main() -> None:
    """Entry point: user mistakes become one line on stderr and exit code 2."""
    try:
        app()
    except UserError as exc:
        typer.echo(f"courtnav: error: {exc}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
