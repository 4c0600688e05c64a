"""Scoring event times against the truth: one-to-one matching within a tolerance.

Shared by the audio hit detector (`extract.hits`) and the ball-track event finder
(`extract.ball_events`); numpy and scipy only, so neither needs the other's dependencies.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment


def evaluate_hits(
    pred_times: np.ndarray, true_times: np.ndarray, tolerance: float = 0.04
) -> dict[str, Any]:
    """One-to-one matching of predicted to true hit times within `tolerance` seconds.

    The matching has the most pairs possible, and among those the least total |offset|
    (scipy's linear_sum_assignment). Returns precision, recall, f1, tp, fp, fn and
    `offsets` `(tp,)` (pred - true of each matched pair, ordered by true time). With no
    predictions precision is 1; with no true hits recall is 1.
    """
    pred = np.asarray(pred_times, dtype=np.float64).reshape(-1)
    true = np.asarray(true_times, dtype=np.float64).reshape(-1)
    for name, arr in (("pred_times", pred), ("true_times", true)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} holds NaN or infinite values")
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be > 0, got {tolerance}")
    offsets = np.zeros(0)
    if len(pred) and len(true):
        diff = pred[:, None] - true[None, :]
        allowed = np.abs(diff) <= tolerance
        # A forbidden pair costs more than all allowed pairs together, so the assignment first
        # maximises the number of allowed pairs and then minimises their total offset.
        big = tolerance * (min(len(pred), len(true)) + 1)
        rows, cols = linear_sum_assignment(np.where(allowed, np.abs(diff), big))
        ok = allowed[rows, cols]
        rows, cols = rows[ok], cols[ok]
        order = np.argsort(cols)
        offsets = diff[rows[order], cols[order]]
    tp = len(offsets)
    fp, fn = len(pred) - tp, len(true) - tp
    precision = tp / len(pred) if len(pred) else 1.0
    recall = tp / len(true) if len(true) else 1.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return {
        "precision": precision,
        "recall": recall,
        "f1": f1,
        "tp": tp,
        "fp": fp,
        "fn": fn,
        "offsets": offsets,
    }
