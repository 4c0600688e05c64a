"""Top-down court plots of chases (ball ground tracks, chair paths, bounces)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from courtnav.geometry.court import COURT_LINES, NET_POINTS
from courtnav.sim.chase import ChaseResult


def draw_court(ax) -> None:
    """Draw the court lines and the net on a matplotlib axis, court frame in metres."""
    for seg in COURT_LINES.values():
        seg = np.asarray(seg)
        ax.plot(seg[:, 0], seg[:, 1], color="0.35", lw=1.0)
    posts = np.asarray(NET_POINTS)[1:, :2]
    ax.plot(posts[:, 0], posts[:, 1], color="0.1", lw=1.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_chases(results: Sequence[ChaseResult], path: Path) -> Path:
    """Save one figure with every chase drawn on the court; returns the path written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 9))
    draw_court(ax)
    colours = plt.get_cmap("tab10")
    for i, res in enumerate(results):
        c = colours(i % 10)
        ax.plot(res.ball[:, 0], res.ball[:, 1], ls="--", color=c, lw=1.0)
        ax.plot(
            res.chair[:, 0],
            res.chair[:, 1],
            color=c,
            lw=2.0,
            label=f"{i}: {'hit' if res.success else 'miss'} ({res.min_distance:.2f} m)",
        )
        ax.plot(*res.chair[0, :2], "o", color=c, ms=4)
        ax.plot(*res.chair[-1, :2], "s", color=c, ms=5)
        bounces = np.asarray(
            [
                res.ball[np.argmin(np.abs(res.t - tb)), :2]
                for tb in res.bounce_times
                if tb <= res.deadline
            ]
        )
        if len(bounces):
            ax.plot(bounces[:, 0], bounces[:, 1], "x", color=c, ms=6)
    ax.set_ylim(-17.5, 14.5)
    ax.set_xlim(-9, 9)
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title("ball ground tracks (dashed), chair paths (solid), bounces (x)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp" + path.suffix)
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return path
