"""The on-disk cache for geometry that is slow to build (SDF grids, point clouds)."""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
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


def save_npz_atomic(path: Path, **arrays: np.ndarray) -> None:
    """Write an .npz next to its final name, then rename: readers never see half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp.npz")
    os.close(fd)
    try:
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def try_load_npz(path: Path) -> dict[str, np.ndarray] | None:
    """The arrays of a cached .npz, or None if absent or unreadable (then it is rebuilt)."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except Exception as e:  # a corrupt cache entry is rebuilt, not fatal
        logger.warning("cache file %s unreadable (%s); rebuilding", path, e)
        return None
