"""courtnav.data: the episode dataset on disk, its schema, and the review decisions.

- :mod:`.schema`: the columns and Arrow types of tracks, episodes and frames, atomic I/O.
- :mod:`.dataset`: ``DatasetWriter`` (per-video parts, resumable, ``finalise``),
  ``load_dataset`` (validated, ``"automatic"`` or ``"semi"``), ``Manifest``, ``SourceInfo``.
- :mod:`.review`: ``review.json`` decisions (accepted / rejected) and episode status.
- :mod:`.windows`: learning windows (32 ball steps, 18 chair steps), split, normalisation.
"""

from courtnav.data.dataset import (
    MANIFEST_FILE,
    MODES,
    SCHEMA_VERSION,
    Dataset,
    DatasetWriter,
    Manifest,
    SourceInfo,
    default_canonical_camera,
    file_sha256,
    load_dataset,
    read_episodes,
    read_manifest,
)
from courtnav.data.review import (
    DECISIONS,
    REVIEW_FILE,
    STATUSES,
    Review,
    apply_review,
    read_review,
    update_review,
    write_review,
)
from courtnav.data.schema import (
    EPISODE_COLUMNS,
    EPISODES,
    FRAME_COLUMNS,
    FRAMES,
    TRACK_COLUMNS,
    TRACKS,
    TableSpec,
    read_table,
    to_table,
)
from courtnav.data.windows import (
    ACTIONS,
    CONDITIONS,
    Normalizer,
    WindowConfig,
    WindowNormalizer,
    WindowSet,
    make_windows,
    split_by_episode,
)

__all__ = [
    "ACTIONS",
    "CONDITIONS",
    "Normalizer",
    "WindowConfig",
    "WindowNormalizer",
    "WindowSet",
    "make_windows",
    "split_by_episode",
    "DECISIONS",
    "EPISODES",
    "EPISODE_COLUMNS",
    "FRAMES",
    "FRAME_COLUMNS",
    "MANIFEST_FILE",
    "MODES",
    "REVIEW_FILE",
    "SCHEMA_VERSION",
    "STATUSES",
    "TRACKS",
    "TRACK_COLUMNS",
    "Dataset",
    "DatasetWriter",
    "Manifest",
    "Review",
    "SourceInfo",
    "TableSpec",
    "apply_review",
    "default_canonical_camera",
    "file_sha256",
    "load_dataset",
    "read_episodes",
    "read_manifest",
    "read_review",
    "read_table",
    "to_table",
    "update_review",
    "write_review",
]
