"""Model files: safetensors round trips, and every bad file a one-line UserError naming it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from torch import nn

from courtnav.errors import UserError
from courtnav.model_file import load_weights, metadata_json, read_safetensors, write_safetensors

FORMAT = "courtnav-test-model"
META = {"format": FORMAT, "version": "3", "config": json.dumps({"hidden": [4, 2]})}

arrays = hnp.arrays(
    dtype=st.sampled_from([np.float32, np.float64, np.int64, np.uint8]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
)


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    tensors=st.dictionaries(st.text("abcxyz._0123", min_size=1, max_size=8), arrays, max_size=4),
    metadata=st.dictionaries(st.text(max_size=6), st.text(max_size=20), max_size=3),
)
def test_numpy_round_trip(tmp_path, tensors, metadata):
    path = write_safetensors(tmp_path / "sub" / "m.safetensors", tensors, metadata)
    back, meta = read_safetensors(path)
    assert meta == metadata
    assert back.keys() == tensors.keys()
    for name, value in tensors.items():
        assert back[name].dtype == value.dtype and back[name].shape == value.shape
        np.testing.assert_array_equal(back[name], value)
    assert sorted(p.name for p in path.parent.iterdir()) == ["m.safetensors"]  # no temp left


def test_torch_round_trip_replaces_the_old_file(tmp_path):
    path = tmp_path / "m.safetensors"
    write_safetensors(path, {"old": np.zeros(3)}, {"format": "old"})
    net = nn.Sequential(nn.Linear(3, 4), nn.BatchNorm1d(4))
    state = {k: v.detach() for k, v in net.state_dict().items()}
    write_safetensors(path, state, META)
    back, meta = read_safetensors(path, framework="pt", what="test model", format=FORMAT, version=3)
    assert meta == META and back.keys() == state.keys()
    assert all(torch.equal(back[k], state[k]) for k in state)
    fresh = nn.Sequential(nn.Linear(3, 4), nn.BatchNorm1d(4))
    load_weights(path, fresh, back, what="test network")
    assert all(torch.equal(fresh.state_dict()[k], state[k]) for k in state)
    assert metadata_json(path, meta, "config") == {"hidden": [4, 2]}
    assert metadata_json(path, meta, "info", default={}) == {}


def _good(path: Path) -> Path:
    return write_safetensors(path, {"w": np.ones((2, 3), np.float32)}, META)


def _read(path: Path) -> None:
    tensors, meta = read_safetensors(path, what="test model", format=FORMAT, version=3)
    metadata_json(path, meta, "config", what="test model")


def _fit(path: Path, state: dict) -> None:
    load_weights(path, nn.Linear(3, 2), state, what="test network")


def _torch_state(**changes) -> dict:
    state = {k: v.detach() for k, v in nn.Linear(3, 2).state_dict().items()}
    state.update(changes)
    return {k: v for k, v in state.items() if v is not None}


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("missing", "no such model file"),
        ("directory", "no such model file"),
        ("garbage", r"not a test model \(not a safetensors file: "),
        ("empty", "not a safetensors file"),
        ("truncated", "not a safetensors file"),
        ("huge_header", "not a safetensors file"),
        ("other_format", r"not a test model \(format 'courtnav-hit-detector'\)"),
        ("no_format", r"not a test model \(format None\)"),
        ("other_version", "test model version '2', this courtnav reads 3"),
        ("no_config", r"corrupt test model \(no 'config' in its metadata\)"),
        ("bad_json", r"corrupt test model \(metadata 'config' is not valid JSON"),
        ("missing_tensor", r"does not fit the test network \(missing \['bias'\]"),
        ("extra_tensor", r"unexpected \['extra'\]"),
        ("wrong_shape", r"tensor weight has shape \(2, 4\), expected \(2, 3\)"),
    ],
)
def test_bad_files_are_one_line_user_errors_naming_the_file(tmp_path, case, message):
    path = tmp_path / f"{case}.safetensors"
    good = _good(tmp_path / "good.safetensors").read_bytes()
    read = _read
    if case == "directory":
        path.mkdir()
    elif case == "garbage":
        path.write_bytes(b"\x80\x04 not a model at all" * 10)
    elif case == "empty":
        path.write_bytes(b"")
    elif case == "truncated":
        path.write_bytes(good[: len(good) - 5])
    elif case == "huge_header":
        path.write_bytes((2**62).to_bytes(8, "little") + good[8:])
    elif case in ("other_format", "no_format", "other_version", "no_config", "bad_json"):
        meta = {
            "other_format": {**META, "format": "courtnav-hit-detector"},
            "no_format": {k: v for k, v in META.items() if k != "format"},
            "other_version": {**META, "version": "2"},
            "no_config": {k: v for k, v in META.items() if k != "config"},
            "bad_json": {**META, "config": "{not json"},
        }[case]
        write_safetensors(path, {"w": np.ones(2)}, meta)
    elif case != "missing":
        state = {
            "missing_tensor": _torch_state(bias=None),
            "extra_tensor": _torch_state(extra=torch.zeros(1)),
            "wrong_shape": _torch_state(weight=torch.zeros(2, 4)),
        }[case]
        write_safetensors(path, state)

        def read(p):
            return _fit(p, read_safetensors(p, framework="pt")[0])

    with pytest.raises(UserError, match=message) as info:
        read(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and "\n" not in text


def test_metadata_value_of_the_wrong_type_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="m.safetensors: corrupt model file"):
        metadata_json(tmp_path / "m.safetensors", {"config": None}, "config")
