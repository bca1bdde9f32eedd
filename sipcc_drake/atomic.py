"""Replacing a file whole: a reader, or a crash, never sees half of it.

The results (JSON, HTML) are written to a temporary file in the same folder, flushed to disk,
then renamed over the old name. A failure on the way (a full disk, Ctrl-C) removes the
temporary file and leaves the old file as it was.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename; return the path.

    The folder is created if missing; a symbolic link is followed (its target is replaced).
    An existing file keeps its permission bits; a new one gets those open() gives. Raises
    OSError, the old file untouched and no temporary file left, when the folder or the disk
    refuses. Something that exists but is no regular file (/dev/null, a pipe) is written in
    place: a rename would put a file where it was.
    """
    path = Path(path)
    if path.exists() and not path.is_file():
        with open(path, "wb") as f:  # a folder raises IsADirectoryError here
            f.write(data)
        return path
    if path.is_symlink():
        path = path.resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = path.stat().st_mode & 0o7777
    except FileNotFoundError:
        mode = None  # os.open's 0o666 less the umask, as open() gives a new file
    fd, tmp = _create_temporary(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if mode is not None:
            os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _sync_folder(path.parent)
    return path


def write_text_atomic(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """write_bytes_atomic for text (default UTF-8)."""
    return write_bytes_atomic(path, text.encode(encoding))


def _create_temporary(path: Path) -> tuple[int, Path]:
    """Create a new hidden file beside ``path``, open for writing: (descriptor, its path)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    while True:
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue


def _sync_folder(folder: Path) -> None:
    """Flush the rename itself to disk where the platform allows it (not on Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
