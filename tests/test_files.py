"""courtnav.files: a file is written whole or not at all."""

from __future__ import annotations

import json

import pytest

from courtnav.files import atomic_write, atomic_write_json


@pytest.mark.parametrize("mode, data", [("w", "new text"), ("wb", b"\x00new bytes")])
def test_atomic_write_replaces_the_target(tmp_path, mode, data):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with atomic_write(target, mode) as handle:
        handle.write(data)
        assert target.read_bytes() == b"old"  # nothing visible before the end
    assert target.read_bytes() == (data.encode() if isinstance(data, str) else data)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "labels.csv"
    target.write_text("old\n")
    with pytest.raises(RuntimeError, match="crash"):
        with atomic_write(target) as handle:
            handle.write("half of the new")
            raise RuntimeError("crash")
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["labels.csv"]


def test_atomic_write_json_round_trips_and_refuses_nan(tmp_path):
    target = tmp_path / "review.json"
    atomic_write_json(target, {"a": [1, 2.5], "b": None})
    assert json.loads(target.read_text()) == {"a": [1, 2.5], "b": None}
    with pytest.raises(ValueError):
        atomic_write_json(target, {"a": float("nan")})
    assert json.loads(target.read_text()) == {"a": [1, 2.5], "b": None}


def test_the_dataset_schema_re_exports_the_same_writers():
    from courtnav.data import schema

    assert schema.atomic_write is atomic_write
    assert schema.atomic_write_json is atomic_write_json
