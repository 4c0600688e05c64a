"""`courtnav demo`: the main job end to end, as far as it is built."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from courtnav.errors import UserError
from courtnav.sim import ChaseConfig, run_chase, sample_launches
from courtnav.sim.plot import plot_chases


def demo(
    out: Path = typer.Option(Path("demo-out"), help="Directory for the plot and summary."),
    launches: int = typer.Option(6, min=1, max=200, help="Number of ball launches."),
    seed: int = typer.Option(0, help="Seed for the launches."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
) -> None:
    """Launch balls from the far side; the chair chases each one with the PD controller."""
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    config = ChaseConfig()
    shots = sample_launches(launches, seed)
    results = [run_chase(launch, config) for launch in shots]
    plot = plot_chases(results, out / "chase.png")

    rows = []
    for i, (res, launch) in enumerate(zip(results, shots, strict=True)):
        first = res.bounce_times[0] if res.bounce_times else float("nan")
        rows.append(
            {
                "launch": i,
                "speed_mps": round(launch.speed, 2),
                "spin_rps": round(float(sum(s * s for s in launch.spin) ** 0.5), 1),
                "first_bounce_s": round(first, 3),
                "deadline_s": round(res.deadline, 3),
                "min_distance_m": round(res.min_distance, 3),
                "chair_top_speed_mps": round(float(abs(res.chair[:, 3]).max()), 2),
                "success": bool(res.success),
            }
        )
    summary = {
        "launches": rows,
        "success_rate": sum(r["success"] for r in rows) / len(rows),
        "success_radius_m": config.success_radius,
        "plot": str(plot),
    }
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2))
    tmp.replace(out / "summary.json")

    if as_json:
        typer.echo(json.dumps(summary))
        return
    table = Table(
        title=f"chair chasing {len(rows)} balls (success: within "
        f"{config.success_radius} m before the third bounce)"
    )
    for col in (
        "launch",
        "speed m/s",
        "spin rad/s",
        "1st bounce s",
        "3rd bounce s",
        "closest m",
        "chair top m/s",
        "success",
    ):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(
            str(r["launch"]),
            f"{r['speed_mps']:.1f}",
            f"{r['spin_rps']:.0f}",
            f"{r['first_bounce_s']:.2f}",
            f"{r['deadline_s']:.2f}",
            f"{r['min_distance_m']:.2f}",
            f"{r['chair_top_speed_mps']:.2f}",
            "yes" if r["success"] else "no",
        )
    console = Console()
    console.print(table)
    console.print(f"success rate {summary['success_rate']:.0%}; plot saved to {plot}")
