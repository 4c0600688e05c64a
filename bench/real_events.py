"""Hits and bounces in the shared ATP clips (``../shared/real/tennis/clips``), marked by eye
in the frames, and the scoring of hit reports against them.

Every racket contact and every bounce seen in the 7 clips (session 7): the frame where the
ball meets the strings or the ground (the first frame after, where it falls between frames
or in a repeated frame), that frame's time as ``media.iter_frames`` gives it, the hitter's
side (near: bottom of the picture), and whether the mark is sure. 23 hits (19 sure), 16
bounces (11 sure). Shots before a clip's first frame are not marked. A "likely" mark is a
contact hidden by the player or off the picture, inferred from the ball's path or the
swing. The marks are ours; the footage stays in ``../shared/real``.

Broadcast sound lags the picture (40-100 ms on most of these clips, about 180 ms on
``atp_artlabss_5``), so a hit timed from the sound counts when it is between
``SOUND_EARLY_S`` before and ``SOUND_LATE_S`` after a marked hit, and one timed from the
picture within ``PICTURE_TOL_S`` of it. Each marked hit takes at most one report.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

SOUND_EARLY_S = 0.05
SOUND_LATE_S = 0.2
PICTURE_TOL_S = 0.1

# clip: ((kind, frame, time_s, side, sure), ...)
REAL_EVENTS: dict[str, tuple[tuple[str, int, float, str, bool], ...]] = {
    "atp_artlabss_3": (
        ("hit", 41, 1.400, "near", True),  # serve
        ("bounce", 55, 1.867, "", True),
        ("hit", 74, 2.500, "far", True),
    ),
    "atp_artlabss_4": (
        ("hit", 1, 0.033, "near", True),  # serve
        ("bounce", 13, 0.433, "", True),
        ("hit", 21, 0.700, "far", True),
        ("bounce", 58, 1.933, "", False),  # half-volley: under the racket
        ("hit", 59, 1.967, "near", True),
        ("bounce", 105, 3.500, "", False),  # half-volley
        ("hit", 106, 3.533, "far", True),
    ),
    "atp_artlabss_5": (
        ("hit", 3, 0.100, "near", True),
        ("bounce", 47, 1.567, "", True),
        ("hit", 57, 1.900, "far", True),
        ("bounce", 81, 2.700, "", True),
        ("hit", 93, 3.100, "near", True),
    ),
    "atp_artlabss_6": (
        ("hit", 11, 0.367, "near", True),
        ("bounce", 36, 1.200, "", True),
        ("hit", 50, 1.667, "far", True),
        ("bounce", 76, 2.533, "", True),
        ("hit", 87, 2.900, "near", True),
    ),
    "atp_artlabss_8": (
        ("hit", 18, 0.600, "near", True),
        ("bounce", 41, 1.367, "", True),
        ("hit", 62, 2.067, "far", False),  # ball against the line judge
        ("bounce", 102, 3.400, "", True),
        ("hit", 114, 3.800, "near", True),
        ("bounce", 135, 4.500, "", True),  # hidden, from the path
        ("bounce", 158, 5.267, "", False),  # second bounce of a winner
    ),
    "atp_vienna_a": (
        ("bounce", 55, 0.917, "", True),
        ("hit", 86, 1.433, "far", True),
        ("bounce", 135, 2.250, "", True),
        ("hit", 161, 2.683, "near", True),
    ),
    "atp_vienna_b": (  # a net rally of lobs and smashes, zooming and panning camera
        ("hit", 137, 2.283, "near", True),  # smash
        ("hit", 176, 2.933, "far", False),
        ("hit", 213, 3.550, "near", False),  # from a gap in the track
        ("bounce", 288, 4.800, "", False),  # or a net cord
        ("hit", 340, 5.667, "far", False),
        ("hit", 381, 6.350, "near", True),
        ("hit", 431, 7.183, "far", True),  # smash, from the swing
        ("bounce", 440, 7.333, "", False),
    ),
}


def event_times(clip: str, kind: str) -> np.ndarray:
    """Picture times (s) of the marked events of ``kind`` in ``clip``: `(K,)` ascending."""
    return np.array([t for k, _, t, _, _ in REAL_EVENTS[clip] if k == kind], dtype=np.float64)


def score_hits(reports: dict[str, Iterable[tuple[float, str]]]) -> dict:
    """Hit reports ``{clip: [(t, clock), ...]}`` (clock ``"sound"`` or ``"picture"``) against
    the marked hits of the clips given: found, missed, and the reports at no marked hit,
    told apart by whether a marked bounce would explain them (the same windows)."""
    found = missed = at_bounce = other = 0
    per_clip = {}
    for clip, rep in reports.items():
        hits, bounces = event_times(clip, "hit"), event_times(clip, "bounce")
        used = np.zeros(len(hits), dtype=bool)
        counts = {"found": 0, "at_bounce": 0, "other": 0}
        for t, clock in sorted(rep):
            if clock == "sound":
                lo, hi = -SOUND_LATE_S, SOUND_EARLY_S  # event time - report time
            elif clock == "picture":
                lo, hi = -PICTURE_TOL_S, PICTURE_TOL_S
            else:
                raise ValueError(f"clock must be 'sound' or 'picture', got {clock!r}")
            d = hits - t
            free = np.flatnonzero(~used & (d >= lo) & (d <= hi))
            if free.size:
                used[free[np.argmin(np.abs(d[free]))]] = True
                counts["found"] += 1
            elif np.any(((bounces - t) >= lo) & ((bounces - t) <= hi)):
                counts["at_bounce"] += 1
            else:
                counts["other"] += 1
        counts["hits"] = len(hits)
        per_clip[clip] = counts
        found += counts["found"]
        missed += len(hits) - counts["found"]
        at_bounce += counts["at_bounce"]
        other += counts["other"]
    reported = found + at_bounce + other
    return {
        "hits": found + missed,
        "found": found,
        "reported": reported,
        "at_bounce": at_bounce,
        "other": other,
        "recall": round(found / max(found + missed, 1), 3),
        "precision": round(found / reported, 3) if reported else None,
        "per_clip": per_clip,
    }
