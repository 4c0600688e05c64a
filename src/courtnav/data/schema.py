"""Column schemas of the dataset's Parquet files, and their atomic reading and writing.

The column lists come from :mod:`courtnav.extract.episodes`, which produces the tables, so the
writer of a table and its readers cannot drift apart. Each column has a kind, stored as one
Arrow type:

==========  ============================  ==================================
kind        Arrow type                    nulls
==========  ============================  ==================================
``str``     string (large_string read)    never
``int64``   int64                         never
``float64`` double                        allowed (NaN is the missing value)
``bool``    bool                          never
``H``       fixed_size_list<double>[9]    allowed (a frame without ``H``)
==========  ============================  ==================================

Extra columns are allowed and kept. Every write goes through :mod:`courtnav.files`, so a
reader never sees half a file (``atomic_write`` and ``atomic_write_json`` are re-exported).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from courtnav.errors import UserError
from courtnav.extract.episodes import (
    EPISODE_COLUMNS,
    FRAME_COLUMNS,
    TRACK_COLUMNS,
    stack_homographies,
)
from courtnav.files import atomic_write, atomic_write_json

__all__ = [
    "EPISODES",
    "EPISODE_COLUMNS",
    "FRAMES",
    "FRAME_COLUMNS",
    "TRACKS",
    "TRACK_COLUMNS",
    "TableSpec",
    "arrow_schema",
    "atomic_write",
    "atomic_write_json",
    "merge_parquet",
    "read_json",
    "read_table",
    "to_table",
    "write_parquet",
]

H_TYPE = pa.list_(pa.float64(), 9)
_ARROW = {
    "str": pa.string(),
    "int64": pa.int64(),
    "float64": pa.float64(),
    "bool": pa.bool_(),
    "H": H_TYPE,
}
_NULLABLE = {"float64", "H"}


@dataclass(frozen=True)
class TableSpec:
    """One Parquet file of a dataset: its file ``name`` and required ``columns`` (name -> kind)."""

    name: str
    columns: dict[str, str]

    def __post_init__(self) -> None:
        unknown = {k for k in self.columns.values() if k not in _ARROW}
        if unknown:
            raise ValueError(f"TableSpec {self.name}: unknown column kinds {sorted(unknown)}")


TRACKS = TableSpec("tracks.parquet", TRACK_COLUMNS)
EPISODES = TableSpec("episodes.parquet", EPISODE_COLUMNS)
FRAMES = TableSpec("frames.parquet", FRAME_COLUMNS)


def arrow_schema(spec: TableSpec) -> pa.Schema:
    """The Arrow schema of ``spec``'s required columns, in order."""
    return pa.schema(
        [pa.field(c, _ARROW[k], nullable=k in _NULLABLE) for c, k in spec.columns.items()]
    )


# --- tables in memory ------------------------------------------------------------------------


def _column(series: pd.Series, kind: str) -> pa.Array:
    """One DataFrame column as the Arrow array of ``kind``; raises ValueError if it is not."""
    if kind == "H":
        Hs = stack_homographies(series).reshape(len(series), 9)
        missing = ~np.isfinite(Hs).all(axis=1)
        Hs[missing] = 0.0
        values = pa.array(Hs.reshape(-1), type=pa.float64())
        return pa.FixedSizeListArray.from_arrays(values, 9, mask=pa.array(missing))
    if kind == "int64":
        if not pd.api.types.is_integer_dtype(series.dtype):
            raise ValueError(f"has dtype {series.dtype}, expected an integer dtype")
        return pa.array(series.to_numpy(dtype=np.int64), type=pa.int64())
    if kind == "bool":
        if not pd.api.types.is_bool_dtype(series.dtype):
            raise ValueError(f"has dtype {series.dtype}, expected bool")
        return pa.array(series.to_numpy(dtype=bool), type=pa.bool_())
    if kind == "float64":
        if not pd.api.types.is_numeric_dtype(series.dtype) or pd.api.types.is_bool_dtype(
            series.dtype
        ):
            raise ValueError(f"has dtype {series.dtype}, expected a float dtype")
        return pa.array(series.to_numpy(dtype=np.float64, na_value=np.nan), type=pa.float64())
    arr = pa.array(series, type=pa.string(), from_pandas=True)
    if arr.null_count:
        raise ValueError("has missing values")
    return arr


def to_table(df: pd.DataFrame, spec: TableSpec) -> pa.Table:
    """``df`` as an Arrow table: required columns first with their exact types, extras after.

    Raises ValueError naming the table and the column for a missing column or a wrong dtype.
    """
    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"{spec.name}: expected a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in spec.columns if c not in df.columns]
    if missing:
        raise ValueError(f"{spec.name}: missing columns {missing}")
    arrays, names = [], []
    for name, kind in spec.columns.items():
        try:
            arrays.append(_column(df[name], kind))
        except (ValueError, TypeError, pa.ArrowException) as exc:
            raise ValueError(f"{spec.name}: column {name!r} {exc}") from exc
        names.append(name)
    for name in df.columns:
        if name in spec.columns:
            continue
        try:
            arrays.append(pa.Array.from_pandas(df[name]))
        except (TypeError, pa.ArrowException) as exc:
            raise ValueError(f"{spec.name}: extra column {name!r} cannot be stored: {exc}") from exc
        names.append(str(name))
    return pa.Table.from_arrays(arrays, names=names)


def _type_ok(actual: pa.DataType, kind: str) -> bool:
    if kind == "str":
        return pa.types.is_string(actual) or pa.types.is_large_string(actual)
    if kind == "H":
        if pa.types.is_fixed_size_list(actual):
            return actual.list_size == 9 and pa.types.is_floating(actual.value_type)
        return (pa.types.is_list(actual) or pa.types.is_large_list(actual)) and (
            pa.types.is_floating(actual.value_type)
        )
    return actual == _ARROW[kind]


def _problem(table: pa.Table, spec: TableSpec) -> str | None:
    """What is wrong with ``table`` against ``spec``, or None."""
    missing = [c for c in spec.columns if c not in table.column_names]
    if missing:
        return f"missing column{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}"
    for name, kind in spec.columns.items():
        col = table.column(name)
        if not _type_ok(col.type, kind):
            return f"column {name!r} has type {col.type}, expected {_ARROW[kind]}"
        if kind not in _NULLABLE and col.null_count:
            return f"column {name!r} has {col.null_count} missing values"
        if kind == "H" and not pa.types.is_fixed_size_list(col.type) and len(col):
            lengths = pc.list_value_length(col).to_numpy(zero_copy_only=False)
            bad = ~np.isnan(lengths.astype(np.float64)) & (lengths != 9)
            if bad.any():
                return f"column {name!r} holds a homography of {int(lengths[bad][0])} values, not 9"
    return None


# --- files -----------------------------------------------------------------------------------


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def read_table(path: Path, spec: TableSpec) -> pd.DataFrame:
    """Read and validate one Parquet file of ``spec``; UserError naming the file otherwise."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: missing")
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise UserError(f"{path}: not a readable Parquet file ({_first_line(exc)})") from exc
    problem = _problem(table, spec)
    if problem:
        raise UserError(f"{path}: {problem}")
    if "H" in spec.columns and not pa.types.is_fixed_size_list(table.column("H").type):
        index = table.column_names.index("H")
        table = table.set_column(index, "H", table.column("H").cast(H_TYPE))
    return table.to_pandas()


def read_json(path: Path) -> Any:
    """Parse a JSON file; UserError naming it when missing or not valid JSON."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: missing")
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: not valid JSON ({_first_line(exc)})") from exc


def write_parquet(path: Path, table: pa.Table) -> None:
    """Write ``table`` to ``path`` atomically."""
    with atomic_write(path, "wb") as handle:
        pq.write_table(table, handle)


def _conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """``table`` with exactly the fields of ``schema``: cast, reordered, absent ones null."""
    columns = []
    for field in schema:
        if field.name in table.column_names:
            columns.append(table.column(field.name).cast(field.type))
        else:
            columns.append(pa.nulls(len(table), field.type))
    return pa.Table.from_arrays(columns, schema=schema)


def merge_parquet(parts: Sequence[Path], dest: Path, spec: TableSpec) -> int:
    """Concatenate the Parquet files ``parts`` into ``dest`` atomically, one part at a time.

    The result has ``spec``'s columns with their types, then every extra column any part has
    (null where a part lacks it). Each part is validated first (UserError naming it). Returns
    the number of rows written.
    """
    required = arrow_schema(spec)
    extras: dict[str, pa.DataType] = {}
    for part in parts:
        try:
            schema = pq.read_schema(part)
        except (OSError, pa.ArrowException) as exc:
            raise UserError(f"{part}: not a readable Parquet file ({_first_line(exc)})") from exc
        for field in schema:
            if field.name not in spec.columns:
                known = extras.setdefault(field.name, field.type)
                if known != field.type:
                    raise UserError(
                        f"{part}: extra column {field.name!r} has type {field.type}, other "
                        f"parts have {known}"
                    )
    schema = pa.schema(list(required) + [pa.field(n, t) for n, t in extras.items()])
    rows = 0
    with atomic_write(dest, "wb") as handle, pq.ParquetWriter(handle, schema) as writer:
        for part in parts:
            try:
                table = pq.read_table(part)
            except (OSError, pa.ArrowException) as exc:
                raise UserError(
                    f"{part}: not a readable Parquet file ({_first_line(exc)})"
                ) from exc
            problem = _problem(table, spec)
            if problem:
                raise UserError(f"{part}: {problem}")
            writer.write_table(_conform(table, schema))
            rows += len(table)
    return rows
