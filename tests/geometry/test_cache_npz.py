"""Tests of the cache's .npz reader (sipcc_drake.geometry.cache): same arrays as np.load, safe fallbacks."""

from __future__ import annotations

import logging

import numpy as np

from sipcc_drake.geometry import cache


def _sample_arrays() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    return {
        "big_f32": rng.standard_normal(50_000).astype(np.float32),  # mapped
        "big_f64_2d": rng.standard_normal((20_000, 3)),  # mapped
        "fortran": np.asfortranarray(rng.standard_normal((200, 100))),  # mapped, F order
        "small_i64": np.arange(12, dtype=np.int64).reshape(3, 4),
        "scalar": np.array(0.00125),
        "text": np.array("0123456789abcdef" * 4),
        "empty": np.zeros((0, 3)),
        "flags": np.array([True, False]),
    }


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        assert np.array_equal(a[k], b[k]), k


def test_reader_matches_np_load(tmp_path):
    """try_load_npz returns exactly np.load's arrays (dtype, shape, order, values), large ones mapped."""
    path = tmp_path / "entry.npz"
    arrays = _sample_arrays()
    cache.save_npz_atomic(path, **arrays)
    loaded = cache.try_load_npz(path)
    with np.load(path) as ref:
        _assert_same(loaded, {k: ref[k] for k in ref.files})
    _assert_same(loaded, arrays)
    assert loaded["fortran"].flags.f_contiguous
    assert type(loaded["big_f32"]) is np.ndarray  # a plain array, not an np.memmap


def test_mapped_arrays_are_private(tmp_path):
    """Writing into a loaded (mapped) array changes neither the file nor a second load."""
    path = tmp_path / "entry.npz"
    cache.save_npz_atomic(path, values=np.zeros(100_000, dtype=np.float32))
    first = cache.try_load_npz(path)["values"]
    first[:10] = 7.0
    assert np.all(cache.try_load_npz(path)["values"] == 0.0)
    with np.load(path) as ref:
        assert np.all(ref["values"] == 0.0)


def test_compressed_entry_falls_back(tmp_path):
    """A compressed .npz (not what save_npz_atomic writes) still loads, through np.load."""
    path = tmp_path / "entry.npz"
    arrays = _sample_arrays()
    np.savez_compressed(path, **arrays)
    _assert_same(cache.try_load_npz(path), arrays)


def test_replaced_entry_keeps_old_mapping(tmp_path):
    """Replacing an entry (as a rebuild does) leaves arrays mapped from the old file intact."""
    path = tmp_path / "entry.npz"
    cache.save_npz_atomic(path, values=np.full(100_000, 1.0))
    old = cache.try_load_npz(path)["values"]
    cache.save_npz_atomic(path, values=np.full(100_000, 2.0))
    assert np.all(old == 1.0)
    assert np.all(cache.try_load_npz(path)["values"] == 2.0)


def test_truncated_or_garbage_entry_is_none(tmp_path, caplog):
    """A truncated or non-zip file gives None (rebuild) with a warning, never a crash."""
    path = tmp_path / "entry.npz"
    cache.save_npz_atomic(path, values=np.arange(100_000, dtype=np.float64))
    data = path.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: len(data) // 2])
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with caplog.at_level(logging.WARNING):
        assert cache.try_load_npz(cut) is None
        assert cache.try_load_npz(garbage) is None
        assert cache.try_load_npz(tmp_path / "absent.npz") is None
    assert "unreadable" in caplog.text


def test_written_arrays_are_aligned(tmp_path):
    """save_npz_atomic places every array's data ALIGN-aligned, so the mapped arrays are aligned."""
    path = tmp_path / "entry.npz"
    cache.save_npz_atomic(path, **_sample_arrays())
    loaded = cache.try_load_npz(path)
    for name, array in loaded.items():
        assert array.flags.aligned, name
        if array.nbytes >= cache.MMAP_MIN_BYTES:
            assert array.ctypes.data % cache.ALIGN == 0, name


def test_np_savez_entry_is_read_then_rewritten_aligned(tmp_path):
    """An entry written by plain np.savez (unaligned) loads exactly, and is rewritten aligned once."""
    path = tmp_path / "entry.npz"
    arrays = _sample_arrays()
    np.savez(path, **arrays)
    assert cache._map_npz(path) is None  # its large members are not aligned
    _assert_same(cache.try_load_npz(path), arrays)
    assert cache._map_npz(path) is not None  # rewritten in the aligned layout
    _assert_same(cache.try_load_npz(path), arrays)
