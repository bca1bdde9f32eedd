"""The on-disk cache for geometry that is slow to build (SDF grids, point clouds)."""

from __future__ import annotations

import atexit
import functools
import hashlib
import io
import logging
import math
import os
import shutil
import struct
import tempfile
import zipfile
from pathlib import Path

import numpy as np

logger = logging.getLogger(__name__)


def default_cache_dir() -> Path:
    """$SIPCC_DRAKE_CACHE if set, else $XDG_CACHE_HOME/sipcc_drake, else ~/.cache/sipcc_drake."""
    env = os.environ.get("SIPCC_DRAKE_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "sipcc_drake"
    return Path.home() / ".cache" / "sipcc_drake"


def resolve_cache_dir(cache_dir: str | Path | None) -> Path:
    """The given directory, or default_cache_dir() when None."""
    return Path(cache_dir) if cache_dir is not None else default_cache_dir()


def cache_key(*parts: object) -> str:
    """A short stable hex key from the repr of each part (digests, floats, versions)."""
    h = hashlib.sha256("|".join(repr(p) for p in parts).encode())
    return h.hexdigest()[:32]


#: Each array's data starts at a multiple of this many bytes in a file save_npz_atomic writes
#: (the .npy header is already padded to it), so try_load_npz can map it aligned.
ALIGN = 64

_PAD_ID = 0xD935  # zip extra-field id of alignment padding (the one Android's zipalign uses)
_PAD_MARK = struct.pack("<H", _PAD_ID)


def save_npz_atomic(path: Path, **arrays: np.ndarray) -> None:
    """Write an .npz next to its final name, then rename: readers never see half a file.

    A plain uncompressed .npz (np.load reads it), but with each member's data ALIGN-aligned
    in the file through a padding extra field.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp.npz")
    os.close(fd)
    try:
        with open(tmp, "wb") as f, zipfile.ZipFile(f, "w", zipfile.ZIP_STORED) as archive:
            for name, value in arrays.items():
                buffer = io.BytesIO()
                np.lib.format.write_array(buffer, np.asanyarray(value), allow_pickle=True)  # as np.savez
                data = buffer.getbuffer()
                info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_STORED
                start = f.tell() + _LOCAL_HEADER.size + len(info.filename.encode())
                pad = -(start + 4) % ALIGN  # 4: the padding field's own id and length
                info.extra = struct.pack("<HH", _PAD_ID, pad) + bytes(pad)
                archive.writestr(info, data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


#: Cache folders that refused a write in this process, each warned about once; later entries
#: for them are not attempted (each would fail the same way, maybe after writing megabytes).
_unwritable: set[Path] = set()


def cache_unwritable(folder: Path, error: OSError) -> None:
    """Log once per folder that the cache cannot be written, why, and that the run goes on."""
    folder = Path(folder)
    if folder in _unwritable:
        return
    _unwritable.add(folder)
    if folder.exists() and not folder.is_dir():
        reason = "it is a file, not a folder"
    else:
        reason = error.strerror or str(error)
    logger.warning(
        "geometry cache %s cannot be written (%s); carrying on without caching, so what it would "
        "keep is computed again next run (set SIPCC_DRAKE_CACHE to a writable folder)", folder, reason,
    )


@functools.cache
def scratch_dir() -> Path:
    """Return a folder of this process's own, removed at exit.

    What an unwritable cache would hold goes there when a file is needed all the same (the OBJ
    copy of an STL mesh for Drake).
    """
    folder = Path(tempfile.mkdtemp(prefix="sipcc_drake_"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


def store_npz(path: Path, **arrays: np.ndarray) -> bool:
    """save_npz_atomic, or False after a warning (cache_unwritable) when the folder refuses.

    A cache that cannot be written costs time, never the run: the caller has its arrays.
    """
    if path.parent in _unwritable:
        return False
    try:
        save_npz_atomic(path, **arrays)
    except OSError as e:
        cache_unwritable(path.parent, e)
        return False
    return True


def try_load_npz(path: Path) -> dict[str, np.ndarray] | None:
    """The arrays of a cached .npz, or None if absent or unreadable (then it is rebuilt).

    Arrays of MMAP_MIN_BYTES or more are memory-mapped copy-on-write (writable, private)
    rather than read: a warm setup reads ~30 MB of SDF grids and clouds, and np.load copies
    each one out of the zip member and checks its CRC (several times slower than mapping it
    and copying it once where it is used). Entries are only ever replaced whole
    (save_npz_atomic), so a mapping never sees a file change under it. An entry whose large
    arrays are not aligned (written by np.savez before) is read with np.load and rewritten
    aligned; compressed or unusual members also fall back to np.load.
    """
    try:
        if not path.is_file():
            return None
    except OSError:  # a folder it may not search reads as empty (a write then warns, once)
        return None
    try:
        arrays = _map_npz(path)
        if arrays is None:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
                members = data.zip.infolist()
                upgrade = all(m.compress_type == zipfile.ZIP_STORED and not m.extra.startswith(_PAD_MARK)
                              for m in members)  # np.savez-written, not ours: rewrite once
            if upgrade:
                try:
                    save_npz_atomic(path, **arrays)
                except OSError as e:  # read-only cache: it stays readable, only slower
                    logger.debug("cache file %s not rewritten aligned (%s)", path, e)
        return arrays
    except Exception as e:  # a corrupt cache entry is rebuilt, not fatal
        logger.warning("cache file %s unreadable (%s); rebuilding", path, e)
        return None


#: Arrays at least this large (bytes) are memory-mapped by try_load_npz.
MMAP_MIN_BYTES = 1 << 16

_LOCAL_HEADER = struct.Struct("<4s22xHH")  # signature, then file name and extra field lengths


def _map_npz(path: Path) -> dict[str, np.ndarray] | None:
    """The arrays of an uncompressed .npz (np.savez), large ones mapped; None if not that."""
    out: dict[str, np.ndarray] = {}
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        with zipfile.ZipFile(f) as archive:
            members = archive.infolist()
        for info in members:
            if info.compress_type != zipfile.ZIP_STORED or not info.filename.endswith(".npy"):
                return None
            f.seek(info.header_offset)
            signature, name_len, extra_len = _LOCAL_HEADER.unpack(f.read(_LOCAL_HEADER.size))
            if signature != b"PK\x03\x04":
                raise ValueError(f"member {info.filename} has no local header")
            start = info.header_offset + _LOCAL_HEADER.size + name_len + extra_len
            f.seek(start)
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
            else:
                return None
            if dtype.hasobject:
                raise ValueError(f"member {info.filename} holds Python objects")
            offset = f.tell()
            count = math.prod(shape)
            nbytes = count * dtype.itemsize
            if offset + nbytes > min(start + info.file_size, size):
                raise ValueError(f"member {info.filename} is truncated")
            order = "F" if fortran else "C"
            if nbytes >= MMAP_MIN_BYTES and offset % max(ALIGN, dtype.alignment) != 0:
                return None  # not written by save_npz_atomic: a mapping would be misaligned
            if nbytes >= MMAP_MIN_BYTES:
                array = np.memmap(f, dtype=dtype, mode="c", offset=offset, shape=shape, order=order)
                array = np.asarray(array)  # a plain ndarray view; the mapping lives as long as it
            else:
                array = np.fromfile(f, dtype=dtype, count=count).reshape(shape, order=order)
            out[info.filename[: -len(".npy")]] = array
    return out
