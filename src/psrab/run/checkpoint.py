"""Checkpoints as plain ``.npz`` files: arrays plus a JSON header, never pickle.

A checkpoint from someone else must not run code, so it is loaded with ``allow_pickle=False``; the
header (algorithm, task, network shapes, counters) travels as a JSON string inside the archive.
Writes go to a temporary file in the same folder, are flushed to disk, then renamed over the old
checkpoint, so a crash mid-write leaves the previous good checkpoint in place. Loading checks the
archive's integrity (zip CRCs) and that the header matches what the caller expects.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

HEADER_KEY = "__header__"
FORMAT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: missing, corrupt, truncated, or made for another run."""


def save_checkpoint(path: str | Path, arrays: Mapping[str, np.ndarray], header: Mapping[str, Any]) -> None:
    """Atomically write ``arrays`` and the JSON-serialisable ``header`` to ``path`` (an .npz file)."""
    path = Path(path)
    if HEADER_KEY in arrays:
        raise ValueError(f"array name {HEADER_KEY!r} is reserved")
    document = json.dumps({"format_version": FORMAT_VERSION, **header}, sort_keys=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(descriptor, "wb") as file:
            np.savez(file, **{HEADER_KEY: np.array(document)}, **{k: np.asarray(v) for k, v in arrays.items()})
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def load_checkpoint(
    path: str | Path, expect: Mapping[str, Any] | None = None
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a checkpoint: its arrays and header, after checking integrity and ``expect``.

    Args:
        path: the .npz file.
        expect: header entries that must match (e.g. ``{"algorithm": "td3", "task": "reach"}``).
    Raises:
        CheckpointError: naming the file and what is wrong with it.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as error:
        raise CheckpointError(f"checkpoint {path} is corrupt or truncated ({error})") from error
    if HEADER_KEY not in arrays:
        raise CheckpointError(f"checkpoint {path} has no header: not a psrab checkpoint")
    header = json.loads(str(arrays.pop(HEADER_KEY)))
    if header.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"checkpoint {path} has format version {header.get('format_version')}, expected {FORMAT_VERSION}"
        )
    for key, value in (expect or {}).items():
        if _jsonable(value) != header.get(key):
            raise CheckpointError(
                f"checkpoint {path} was made for {key} = {header.get(key)!r}, but this run has {key} = {value!r}"
            )
    return arrays, header


def _jsonable(value: Any) -> Any:
    return json.loads(json.dumps(value))


def join_parts(parts: Mapping[str, Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Named parts of named arrays as one flat mapping, array ``name`` of part ``part`` stored as ``part.name``."""
    for part in parts:
        if not part or "." in part:
            raise ValueError(f"a checkpoint part needs a name without '.', got {part!r}")
    return {f"{part}.{name}": np.asarray(value) for part, arrays in parts.items() for name, value in arrays.items()}


def split_parts(arrays: Mapping[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """The inverse of :func:`join_parts`: ``part.name`` (split at the first '.') back into parts.

    Raises:
        CheckpointError: an array name without a part.
    """
    parts: dict[str, dict[str, np.ndarray]] = {}
    for key, value in arrays.items():
        part, dot, name = key.partition(".")
        if not dot:
            raise CheckpointError(f"checkpoint array {key!r} belongs to no part (expected '<part>.<name>')")
        parts.setdefault(part, {})[name] = value
    return parts
