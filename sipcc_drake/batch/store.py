"""A batch's output folder: one file per finished run, and an index that always agrees with them.

Layout of OUT (docs/batch_schema.md):

* ``runs/<id>.json``: the run's result, sipcc-grasp's JSON schema (docs/result_schema.md) plus
  its index row under ``"batch"``; written whole (sipcc_drake.atomic) before the row is indexed.
* ``errors/<id>.json``: the index row of a run that ended without a result (an exception in its
  worker, or a worker that died under it); removed when a later try of the run succeeds.
* ``index.jsonl``: one JSON row per finished run, appended and fsync'd as each run ends.
* ``running/<id>.json``: where a run is being solved (host, pid, worker); removed once recorded.
* ``lock``: held (flock) by the one batch process working on the folder.

The files are the truth. On open, the index is rebuilt from them when it disagrees (a row missing
because the process was killed between the file and the row, a torn last line, a duplicate): so
a batch killed at any moment, SIGKILL included, and started again redoes no finished run, loses
no result and indexes each run once.
"""

from __future__ import annotations

import json
import logging
import os
import socket
from dataclasses import dataclass, field
from pathlib import Path

from sipcc_drake.atomic import write_text_atomic
from sipcc_drake.errors import InputError

logger = logging.getLogger(__name__)

INDEX_NAME = "index.jsonl"


@dataclass
class Repair:
    """What opening the folder found: rows kept, rows restored from files, lines dropped."""

    n_finished: int = 0
    n_restored: int = 0  # rows rebuilt from a result or error file the index lacked
    n_torn: int = 0  # index lines that were not a complete JSON row (a write cut short)
    n_duplicates: int = 0  # index rows of a run already indexed
    n_orphans: int = 0  # index rows whose file is missing (the run is redone)
    n_unreadable: int = 0  # files under runs/ or errors/ that do not parse (the run is redone)
    rewritten: bool = False
    notes: list[str] = field(default_factory=list)


def _dump(data: dict) -> str:
    return json.dumps(data, allow_nan=False, separators=(",", ":"))


class BatchStore:
    """The output folder of a batch (module docstring)."""

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self.runs_dir = self.folder / "runs"
        self.errors_dir = self.folder / "errors"
        self.running_dir = self.folder / "running"
        self.index_path = self.folder / INDEX_NAME
        self.rows: dict[str, dict] = {}  # id -> the index row, in index order
        self.repair = Repair()

    # ------------------------------------------------------------------ opening

    def open(self) -> Repair:
        """Take the folder's lock, create the folders, read the files and the index, rebuild the
        index if they disagree.

        InputError when another process holds the lock (one batch per folder at a time: two would
        both run the same runs). The lock (``lock``, flock) goes with this process, however it ends.
        """
        self.folder.mkdir(parents=True, exist_ok=True)
        self._lock()
        for d in (self.runs_dir, self.errors_dir, self.running_dir):
            d.mkdir(parents=True, exist_ok=True)
        rep = Repair()
        truth: dict[str, dict] = {}
        for d, is_result in ((self.errors_dir, False), (self.runs_dir, True)):  # a result wins
            for path in sorted(d.glob("*.json")):
                row = self._row_of_file(path, is_result)
                if row is None:
                    rep.n_unreadable += 1
                    rep.notes.append(f"{path}: not a complete batch file; the run is redone")
                    continue
                truth[row["id"]] = row
        indexed: dict[str, dict] = {}
        lines = self._index_lines()
        for k, line in enumerate(lines):
            try:
                row = json.loads(line)
                rid = row["id"]
            except (ValueError, TypeError, KeyError):
                rep.n_torn += 1
                rep.notes.append(f"{self.index_path}: line {k + 1} is not a complete row; dropped")
                continue
            if rid in indexed:
                rep.n_duplicates += 1
                continue
            if rid not in truth:
                rep.n_orphans += 1
                rep.notes.append(f"{self.index_path}: run {rid} has no result or error file; it is redone")
                continue
            indexed[rid] = truth[rid]
        restored = [rid for rid in truth if rid not in indexed]
        rep.n_restored = len(restored)
        restored.sort(key=lambda rid: (truth[rid].get("index", 0), rid))
        self.rows = {**indexed, **{rid: truth[rid] for rid in restored}}
        rep.n_finished = len(self.rows)
        agrees = [_dump(r) for r in self.rows.values()] == [x for x in lines]
        if not agrees:
            write_text_atomic(self.index_path, "".join(_dump(r) + "\n" for r in self.rows.values()))
            rep.rewritten = True
        for stale in self.running_dir.glob("*.json"):  # from a process that is gone
            stale.unlink(missing_ok=True)
        self.repair = rep
        return rep

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            return
        path = self.folder / "lock"
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            os.close(fd)
            try:
                holder = path.read_text().strip() or "another process"
            except OSError:
                holder = "another process"
            raise InputError(f"--out {self.folder}: another sipcc-batch ({holder}) is running on this "
                             "folder; wait for it or give another folder") from e
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}".encode())
        self._lock_fd = fd  # held until this process ends or close()

    def close(self) -> None:
        """Release the folder's lock."""
        fd = getattr(self, "_lock_fd", None)
        if fd is not None:
            os.close(fd)
            self._lock_fd = None

    def _index_lines(self) -> list[str]:
        try:
            raw = self.index_path.read_bytes()
        except FileNotFoundError:
            return []
        return [x for x in raw.decode("utf-8", errors="replace").split("\n") if x.strip()]

    @staticmethod
    def _row_of_file(path: Path, is_result: bool) -> dict | None:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            row = data["batch"] if is_result else data
            if not (isinstance(row, dict) and row.get("id") == path.stem):
                return None
            return row
        except (OSError, ValueError, KeyError, TypeError):
            return None

    # ------------------------------------------------------------------ recording

    def finished(self, run_id: str) -> bool:
        """The run has a result or an error recorded."""
        return run_id in self.rows

    def result_path(self, run_id: str) -> Path:
        """runs/<id>.json."""
        return self.runs_dir / f"{run_id}.json"

    def record(self, row: dict, data: dict | None) -> None:
        """Record a finished run: its file (runs/ with the result, else errors/), then its index row.

        row: the index row (row["id"] the run's id); data: the result JSON, or None for a run that
        ended without one. A run recorded before (a retried failure) is replaced in the index.
        """
        rid = row["id"]
        if data is not None:
            row = {**row, "result": f"runs/{rid}.json"}
            text = json.dumps({**data, "batch": row}, indent=1, allow_nan=False)
            write_text_atomic(self.result_path(rid), text)
            (self.errors_dir / f"{rid}.json").unlink(missing_ok=True)
        else:
            row = {**row, "result": None}
            write_text_atomic(self.errors_dir / f"{rid}.json", json.dumps(row, indent=1, allow_nan=False))
        replaced = rid in self.rows
        self.rows[rid] = row
        if replaced:  # a retry: the index holds each run once
            self.rows[rid] = self.rows.pop(rid)
            write_text_atomic(self.index_path, "".join(_dump(r) + "\n" for r in self.rows.values()))
        else:
            self._append(row)
        self.clear_running(rid)

    def _append(self, row: dict) -> None:
        line = (_dump(row) + "\n").encode("utf-8")
        fd = os.open(self.index_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            if os.fstat(fd).st_size > 0:  # a torn last line (no newline) must not swallow this row
                with open(self.index_path, "rb") as f:
                    f.seek(-1, os.SEEK_END)
                    if f.read(1) != b"\n":
                        line = b"\n" + line
            os.write(fd, line)
            os.fsync(fd)
        finally:
            os.close(fd)

    def mark_running(self, run_id: str, where: dict) -> None:
        """Note that a worker has started the run (host, pid, worker address)."""
        write_text_atomic(self.running_dir / f"{run_id}.json", json.dumps(where))

    def running(self, run_id: str) -> dict | None:
        """Where the run was started, if it is noted."""
        try:
            return json.loads((self.running_dir / f"{run_id}.json").read_text())
        except (OSError, ValueError):
            return None

    def clear_running(self, run_id: str) -> None:
        """Drop the run's running note."""
        (self.running_dir / f"{run_id}.json").unlink(missing_ok=True)
