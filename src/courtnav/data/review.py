"""Review decisions: which episodes a person accepted or rejected, kept in review.json.

The file is one JSON object, episode id -> ``"accepted"`` | ``"rejected"`` (DESIGN.md); an
episode without an entry has status ``"auto"``. The review CLI and, later, the review page
write it; :func:`courtnav.data.load_dataset` reads it into the episodes' ``status`` column and
leaves the rejected episodes out of the semi-automatic dataset.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from courtnav.data.schema import atomic_write_json, read_json
from courtnav.errors import UserError

__all__ = [
    "DECISIONS",
    "REVIEW_FILE",
    "STATUSES",
    "Review",
    "apply_review",
    "read_review",
    "update_review",
    "write_review",
]

REVIEW_FILE = "review.json"
DECISIONS: tuple[str, ...] = ("accepted", "rejected")
STATUSES: tuple[str, ...] = ("auto", *DECISIONS)


@dataclass(frozen=True)
class Review:
    """Decisions ``{episode_id: "accepted" | "rejected"}``; ids without one are ``"auto"``."""

    decisions: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.decisions, Mapping):
            raise ValueError(
                f"decisions must map episode ids to decisions, got {type(self.decisions).__name__}"
            )
        clean: dict[str, str] = {}
        for key, value in self.decisions.items():
            if not isinstance(key, str) or not key:
                raise ValueError(f"decisions: episode id {key!r} is not a non-empty string")
            if value not in DECISIONS:
                raise ValueError(
                    f"decisions: {key!r} has decision {value!r}, expected one of {DECISIONS}"
                )
            clean[key] = value
        object.__setattr__(self, "decisions", dict(sorted(clean.items())))

    def status(self, episode_id: str) -> str:
        """``"auto"``, ``"accepted"`` or ``"rejected"``."""
        return self.decisions.get(episode_id, "auto")

    def update(
        self,
        accept: Iterable[str] = (),
        reject: Iterable[str] = (),
        reset: Iterable[str] = (),
        known_ids: Iterable[str] | None = None,
    ) -> Review:
        """A new Review with ``accept``/``reject`` recorded and ``reset`` ids back to auto.

        With ``known_ids`` every id must be one of them, except that ``reset`` may also clear
        a stale decision for an id that is no longer in the dataset. An id in two of the lists
        raises ValueError, as does an unknown one (all of them named).
        """
        lists = {"accept": list(accept), "reject": list(reject), "reset": list(reset)}
        seen: dict[str, str] = {}
        for action, ids in lists.items():
            for i in ids:
                if not isinstance(i, str) or not i:
                    raise ValueError(f"{action}: episode id {i!r} is not a non-empty string")
                if seen.get(i, action) != action:
                    raise ValueError(f"episode id {i!r} is given to both {seen[i]} and {action}")
                seen[i] = action
        if known_ids is not None:
            known = set(known_ids)
            unknown = [
                i
                for action, ids in lists.items()
                for i in ids
                if i not in known and not (action == "reset" and i in self.decisions)
            ]
            if unknown:
                shown = ", ".join(repr(i) for i in dict.fromkeys(unknown))
                raise ValueError(f"unknown episode id{'s' if len(unknown) > 1 else ''} {shown}")
        decisions = dict(self.decisions)
        decisions.update({i: "accepted" for i in lists["accept"]})
        decisions.update({i: "rejected" for i in lists["reject"]})
        for i in lists["reset"]:
            decisions.pop(i, None)
        return Review(decisions)

    def counts(self) -> dict[str, int]:
        """How many episodes each decision has."""
        values = list(self.decisions.values())
        return {d: values.count(d) for d in DECISIONS}


def read_review(dataset_dir: Path) -> Review:
    """The decisions in ``dataset_dir/review.json``; empty where the file is absent.

    A file that is not a JSON object of id -> decision raises UserError naming it.
    """
    path = Path(dataset_dir) / REVIEW_FILE
    if not path.exists():
        return Review()
    data = read_json(path)
    if not isinstance(data, dict):
        raise UserError(f"{path}: expected a JSON object of episode id -> decision")
    try:
        return Review(data)
    except ValueError as exc:
        raise UserError(f"{path}: {exc}") from exc


def write_review(dataset_dir: Path, review: Review) -> Path:
    """Write ``review`` to ``dataset_dir/review.json`` atomically; returns the path."""
    path = Path(dataset_dir) / REVIEW_FILE
    atomic_write_json(path, dict(review.decisions))
    return path


def update_review(
    dataset_dir: Path,
    known_ids: Iterable[str],
    accept: Iterable[str] = (),
    reject: Iterable[str] = (),
    reset: Iterable[str] = (),
) -> Review:
    """Record decisions in ``dataset_dir/review.json`` (see :meth:`Review.update`).

    Unknown ids or conflicting lists raise UserError naming the dataset, and nothing is
    written. Returns the new state.
    """
    current = read_review(dataset_dir)
    try:
        new = current.update(accept, reject, reset, known_ids=known_ids)
    except ValueError as exc:
        raise UserError(f"{dataset_dir}: {exc}") from exc
    if new != current or not (Path(dataset_dir) / REVIEW_FILE).exists():
        write_review(dataset_dir, new)
    return new


def apply_review(episodes: pd.DataFrame, review: Review) -> pd.DataFrame:
    """A copy of ``episodes`` whose ``status`` column follows ``review``."""
    if "episode_id" not in episodes.columns:
        raise ValueError("episodes has no 'episode_id' column")
    out = episodes.copy()
    out["status"] = pd.Series(
        [review.status(i) for i in out["episode_id"]], index=out.index, dtype="str"
    )
    return out
