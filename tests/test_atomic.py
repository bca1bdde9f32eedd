"""Results are replaced whole (sipcc_drake.atomic): a failed write keeps the earlier file."""

from __future__ import annotations

import errno
import json
import math
import os
import stat

import pytest

from apps._common import write_json
from sipcc_drake import atomic
from sipcc_drake.atomic import write_text_atomic


def _leftovers(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_write_creates_folder_and_file(tmp_path):
    """A new file in a new folder holds exactly the text, with the permissions open() gives it."""
    path = tmp_path / "a" / "b" / "out.json"
    write_text_atomic(path, "{}\n")
    assert path.read_text() == "{}\n"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    assert _leftovers(path.parent) == []


def test_replacing_keeps_permissions(tmp_path):
    """Replacing a file keeps its permission bits (a rename would otherwise reset them)."""
    path = tmp_path / "out.html"
    path.write_text("old")
    path.chmod(0o640)
    write_text_atomic(path, "new")
    assert path.read_text() == "new" and stat.S_IMODE(path.stat().st_mode) == 0o640


@pytest.mark.parametrize("stage", ["write", "fsync", "replace"])
def test_full_disk_keeps_the_old_file(tmp_path, monkeypatch, stage):
    """A disk that fills up while writing, syncing or renaming leaves the old file whole and no
    temporary file behind."""
    path = tmp_path / "result.json"
    path.write_text('{"old": true}')

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    if stage == "write":
        monkeypatch.setattr(atomic.os, "fdopen", lambda fd, mode: _FailingFile(fd))
    else:
        monkeypatch.setattr(atomic.os, stage, full)
    with pytest.raises(OSError, match="No space left"):
        write_text_atomic(path, "x" * 100_000)
    assert path.read_text() == '{"old": true}'
    assert _leftovers(tmp_path) == []


_fdopen = os.fdopen


class _FailingFile:
    """A file that takes 16 kB and then reports the disk full."""

    def __init__(self, fd):
        self._f = _fdopen(fd, "wb")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()

    def write(self, data):
        self._f.write(data[:16384])
        raise OSError(errno.ENOSPC, "No space left on device")


def test_interrupt_while_writing_keeps_the_old_file(tmp_path, monkeypatch):
    """Ctrl-C (or SIGTERM turned into it) in the middle of a write also leaves the old file."""
    path = tmp_path / "result.json"
    path.write_text("old")

    def interrupt(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic.os, "fsync", interrupt)
    with pytest.raises(KeyboardInterrupt):
        write_text_atomic(path, "new")
    assert path.read_text() == "old" and _leftovers(tmp_path) == []


def test_write_json_rejects_nan_before_touching_the_file(tmp_path):
    """write_json builds the whole text first: a value strict JSON cannot hold leaves the file."""
    path = tmp_path / "r.json"
    write_json({"a": 1}, path)
    with pytest.raises(ValueError):
        write_json({"a": math.nan}, path)
    assert json.loads(path.read_text()) == {"a": 1}


def test_symlink_target_is_replaced(tmp_path):
    """A result path that is a symbolic link keeps being one: its target gets the new text."""
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_text_atomic(link, "new")
    assert link.is_symlink() and target.read_text() == "new"


def test_device_is_written_in_place():
    """/dev/null (no regular file) is written to, not renamed over: it stays a device."""
    write_text_atomic("/dev/null", "discarded")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_folder_is_an_error(tmp_path):
    """A folder given as the file to write raises OSError and stays a folder."""
    with pytest.raises(IsADirectoryError):
        write_text_atomic(tmp_path, "x")
    assert tmp_path.is_dir()
