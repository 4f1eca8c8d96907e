"""Checkpoint files: round trip, integrity, mismatch, and atomic replacement."""

from __future__ import annotations

import os

import numpy as np
import pytest

from psrab.run.checkpoint import CheckpointError, load_checkpoint, save_checkpoint


def test_round_trip_keeps_arrays_and_header(tmp_path):
    arrays = {"theta": np.arange(5, dtype=np.float32), "step": np.asarray(7), "key": np.array([1, 2], np.uint32)}
    header = {"algorithm": "es", "episodes": 640, "rng": {"state": 2**100, "inc": 3}}
    save_checkpoint(tmp_path / "c.npz", arrays, header)
    loaded, loaded_header = load_checkpoint(tmp_path / "c.npz", {"algorithm": "es"})
    assert loaded.keys() == arrays.keys()
    for name, value in arrays.items():
        np.testing.assert_array_equal(loaded[name], value)
        assert loaded[name].dtype == value.dtype
    assert loaded_header["episodes"] == 640 and loaded_header["rng"]["state"] == 2**100


@pytest.mark.parametrize("damage", ["truncate", "flip", "empty"])
def test_damaged_files_are_refused(tmp_path, damage):
    path = tmp_path / "c.npz"
    save_checkpoint(path, {"w": np.random.default_rng(0).normal(size=5000)}, {"algorithm": "td3"})
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "flip":
        middle = len(data) // 2
        path.write_bytes(data[:middle] + bytes([data[middle] ^ 0xFF]) + data[middle + 1 :])
    else:
        path.write_bytes(b"")
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_checkpoint(path)


def test_mismatched_checkpoint_is_refused_naming_the_field(tmp_path):
    save_checkpoint(tmp_path / "c.npz", {"w": np.zeros(3)}, {"task": "pick-and-lift", "hidden_sizes": [400, 300]})
    with pytest.raises(CheckpointError, match="made for task = 'pick-and-lift', but this run has task = 'reach'"):
        load_checkpoint(tmp_path / "c.npz", {"task": "reach"})
    with pytest.raises(CheckpointError, match="hidden_sizes"):
        load_checkpoint(tmp_path / "c.npz", {"hidden_sizes": (64, 64)})


def test_pickled_content_is_never_loaded(tmp_path):
    path = tmp_path / "evil.npz"
    np.savez(path, __header__=np.array('{"format_version": 1}'), payload=np.array([object()], dtype=object))
    with pytest.raises(CheckpointError):
        load_checkpoint(path)


def test_missing_file_and_foreign_npz_are_refused(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "none.npz")
    np.savez(tmp_path / "plain.npz", w=np.zeros(2))
    with pytest.raises(CheckpointError, match="not a psrab checkpoint"):
        load_checkpoint(tmp_path / "plain.npz")


def test_a_failed_write_leaves_the_previous_checkpoint(tmp_path, monkeypatch):
    path = tmp_path / "c.npz"
    save_checkpoint(path, {"w": np.ones(3)}, {"episodes": 1})

    def crash(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="disk full"):
        save_checkpoint(path, {"w": np.full(3, 2.0)}, {"episodes": 2})
    monkeypatch.undo()
    arrays, header = load_checkpoint(path)
    np.testing.assert_array_equal(arrays["w"], np.ones(3)) and header["episodes"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["c.npz"]  # no temporary file left behind


def test_parts_join_into_flat_names_and_split_back():
    from psrab.run.checkpoint import join_parts, split_parts

    parts = {"buffer": {"obs": np.zeros((2, 3)), "size": np.asarray(2)}, "td3": {"actor.0.w": np.ones(4)}}
    flat = join_parts(parts)
    assert sorted(flat) == ["buffer.obs", "buffer.size", "td3.actor.0.w"]  # the names checkpoints always had
    back = split_parts(flat)
    assert back.keys() == parts.keys() and back["td3"].keys() == {"actor.0.w"}
    with pytest.raises(ValueError, match=r"without '\.', got 'a\.b'"):
        join_parts({"a.b": {}})
    with pytest.raises(CheckpointError, match="'theta' belongs to no part"):
        split_parts({"theta": np.zeros(1)})
