"""Model files: safetensors read and written once, every failure a one-line UserError.

The hit detector, the ball event model, TrackNet, the policies and the court keypoint
network all keep their weights in safetensors files, most with string metadata (JSON in
some fields). A user may hand any of them a missing path, some other file, a file cut short
or one from another courtnav; each of those is a :class:`~courtnav.errors.UserError` that
names the file and says what is wrong, never a traceback from safetensors, json or torch.

``what`` in every function is the noun the messages use for the file or network, e.g.
``"courtnav hit detector"``: ``"{path}: not a courtnav hit detector (format 'x')"``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from courtnav.errors import UserError
from courtnav.files import atomic_write

__all__ = ["load_weights", "metadata_json", "read_safetensors", "write_safetensors"]

_REQUIRED = object()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def read_safetensors(
    path: str | os.PathLike,
    *,
    framework: Literal["numpy", "pt"] = "numpy",
    what: str = "model file",
    format: str | None = None,
    version: int | str | None = None,
) -> tuple[dict[str, Any], dict[str, str]]:
    """Every tensor of the safetensors file ``path`` (numpy arrays, or torch tensors for
    ``framework="pt"``) and its metadata (``{}`` when it has none).

    With ``format`` (and ``version``), the metadata's ``"format"`` (``"version"``) must be
    that string, so a file of another kind or from another courtnav is refused by name.
    UserError naming ``path`` when it is missing, not a readable safetensors file (not
    safetensors at all, cut short, a dtype ``framework`` lacks) or of another format.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such model file")
    from safetensors import safe_open

    try:
        with safe_open(str(path), framework=framework) as handle:
            metadata = dict(handle.metadata() or {})
            tensors = {name: handle.get_tensor(name) for name in handle.keys()}
    except Exception as exc:  # safetensors, numpy and torch each raise their own types
        raise UserError(
            f"{path}: not a {what} (not a safetensors file: {_first_line(exc)})"
        ) from exc
    if format is not None and metadata.get("format") != format:
        raise UserError(f"{path}: not a {what} (format {metadata.get('format')!r})")
    if version is not None and metadata.get("version") != str(version):
        raise UserError(
            f"{path}: {what} version {metadata.get('version')!r}, this courtnav reads {version}"
        )
    return tensors, metadata


def write_safetensors(
    path: str | os.PathLike, tensors: Mapping[str, Any], metadata: Mapping[str, str] | None = None
) -> Path:
    """Write ``tensors`` (all numpy arrays, or all torch tensors) and string ``metadata`` to
    ``path`` as safetensors, atomically (a reader never sees half a file); returns ``path``.
    Its folder is made if missing."""
    path = Path(path)
    # safetensors 0.8 writes an unreadable header for no tensors with metadata {}.
    meta = dict(metadata) if metadata else None
    if all(isinstance(v, np.ndarray) for v in tensors.values()):
        from safetensors.numpy import save

        # np.require, not np.ascontiguousarray: that one makes 0-d arrays 1-d.
        blob = save({k: np.require(v, requirements="C") for k, v in tensors.items()}, metadata=meta)
    else:
        from safetensors.torch import save

        blob = save({k: v.contiguous() for k, v in tensors.items()}, metadata=meta)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "wb") as handle:
        handle.write(blob)
    return path


def metadata_json(
    path: str | os.PathLike,
    metadata: Mapping[str, str],
    key: str,
    *,
    what: str = "model file",
    default: Any = _REQUIRED,
) -> Any:
    """The JSON value in ``metadata[key]`` of the file ``path``; ``default`` when the key is
    absent and a default is given. UserError naming ``path`` and ``key`` when the key is
    missing (without a default) or its value is not valid JSON."""
    if key not in metadata:
        if default is _REQUIRED:
            raise UserError(f"{path}: corrupt {what} (no {key!r} in its metadata)")
        return default
    try:
        return json.loads(metadata[key])
    except (TypeError, json.JSONDecodeError) as exc:
        raise UserError(
            f"{path}: corrupt {what} (metadata {key!r} is not valid JSON: {_first_line(exc)})"
        ) from exc


def load_weights(path: str | os.PathLike, net: Any, state: Mapping[str, Any], *, what: str) -> None:
    """Load the torch tensors ``state`` into the module ``net``, exactly (same names, same
    shapes; values cast to the module's dtypes). UserError naming ``path`` and the first
    missing, unexpected or misshapen tensors when the file's weights do not fit ``net``."""
    expected = {name: tuple(value.shape) for name, value in net.state_dict().items()}
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise UserError(
            f"{path}: state dict does not fit the {what} (missing {missing[:4]}, "
            f"unexpected {unexpected[:4]})"
        )
    for name, shape in expected.items():
        if tuple(state[name].shape) != shape:
            raise UserError(
                f"{path}: state dict does not fit the {what} (tensor {name} has shape "
                f"{tuple(state[name].shape)}, expected {shape})"
            )
    net.load_state_dict(dict(state), strict=True)
