"""Printing, writing, signals and output-path checks shared by the command-line apps.

Nothing the library needs.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import json
import math
import os
import signal
import sys
import tempfile
import threading
from pathlib import Path

from sipcc_drake.atomic import write_text_atomic
from sipcc_drake.errors import InputError


def drop_stdout() -> None:
    """Send the rest of stdout to the null device: its reader has gone away (`| head`).

    The results still go to their files; without this the next print, or the flush at exit,
    raises BrokenPipeError.
    """
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def emit(*args, **kwargs) -> None:
    """print(..., flush=True) to stdout, going quiet once stdout's reader has gone away."""
    try:
        print(*args, **kwargs, flush=True)
    except BrokenPipeError:
        drop_stdout()


class StopSignals:
    """SIGINT and SIGTERM both raise KeyboardInterrupt; the one received sets the exit status.

    SIGTERM is what `timeout`, batch schedulers and `docker stop` send; Python's default ends
    the process at once (exit 143, nothing written). Within this context it is Ctrl-C: a solve
    in progress ends with status interrupted and its best iterate is written. Within
    deferred(), a signal is only noted, so that the files being written are finished. A signal
    ignored when the process started (nohup, a background job) stays ignored; outside the main
    thread nothing is installed.
    """

    def __init__(self) -> None:
        self.received: int | None = None
        self._deferring = False
        self._previous: dict[int, object] = {}

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                if signal.getsignal(signum) is not signal.SIG_IGN:
                    self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame: object) -> None:
        self.received = signum
        if not self._deferring:
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def deferred(self):
        """Note a signal arriving in this block instead of raising (see exit_status)."""
        self._deferring = True
        try:
            yield
        finally:
            self._deferring = False

    @property
    def name(self) -> str:
        """SIGINT or SIGTERM: the signal received (SIGINT for a KeyboardInterrupt raised otherwise)."""
        return signal.Signals(self.received or signal.SIGINT).name

    @property
    def exit_status(self) -> int:
        """128 + the signal's number, as a shell reports a process the signal ended: 130, 143."""
        return 128 + int(self.received or signal.SIGINT)


class OneLineErrorParser(argparse.ArgumentParser):
    """argparse whose errors are one line (no usage block): exit 2."""

    def error(self, message: str):
        """Print `PROG: error: MESSAGE (see --help)` and exit 2."""
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def whole_number(text: str, minimum: int = 0, what: str = "an integer") -> int:
    """Parse a whole number >= minimum for argparse; the error says ``expected WHAT >= MINIMUM``."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what} >= {minimum}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected {what} >= {minimum}, got {text!r}")
    return value


def finite_number(text: str, what: str, valid=lambda value: True) -> float:
    """Parse a finite float with valid(value) for argparse; the error says ``expected WHAT``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not (math.isfinite(value) and valid(value)):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    """Parse an integer >= 0 for argparse (a seed: numpy's generators take any such integer)."""
    return whole_number(text)


def check_writable(path: Path, flag: str, *, folder: bool = False) -> None:
    """InputError naming flag and path unless a file (folder=True: a folder) can be written there.

    Run before the work, so that a solve of minutes is not lost to a typo: the path must not be
    a folder (a file, for folder=True), and the nearest folder on the way that exists must be a
    folder this process can create a file in (the missing ones are made when the file is written).
    """
    path = Path(path)
    if folder and path.exists() and not path.is_dir():
        raise InputError(f"{flag} {path}: is a file, not a folder")
    if not folder and path.is_dir():
        raise InputError(f"{flag} {path}: is a folder; give the name of a file to write")
    if not folder and path.exists() and not path.is_file():  # /dev/null, a pipe: written in place
        if not os.access(path, os.W_OK):
            raise InputError(f"{flag} {path}: not writable")
        return
    existing = path if folder else path.parent
    while not existing.exists():  # (False too below a file: /etc/passwd/out)
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{flag} {path}: {existing} is a file, not a folder")
    try:  # a file made and removed says more than os.access (root, read-only mounts, /proc)
        fd, probe = tempfile.mkstemp(dir=existing, prefix=".sipcc-write-test-")
    except OSError as e:
        raise InputError(f"{flag} {path}: cannot create a file in {existing} ({e.strerror or e})") from e
    os.close(fd)
    os.unlink(probe)


def write_json(data: dict, path: Path) -> None:
    """Write ``data`` as strict JSON, replacing ``path`` whole (an earlier file survives a failure)."""
    write_text_atomic(path, json.dumps(data, indent=1, allow_nan=False))


def print_summary(data: dict) -> None:
    """One screen: status, time, iterations, contacts per link, metrics."""
    m = data["metrics"]
    t = data["timings"]
    print(f"status      {data['status']}  ({data['reason']})")
    print(f"robot       {data['robot']['name']}   object {data['object']['name']}"
          f"   cloud points {data['n_cloud_points']}")
    print(f"time        {data['time_s']:.2f} s  (oracle {t['oracle_s']:.2f}, MPCC {t['mpcc_s']:.2f},"
          f" line search {t['line_search_s']:.2f}); iterations {data['iterations']}")
    print(f"index pts   avg {data['avg_index_points']:.1f}, avg active {data['avg_active_index_points']:.1f}")
    if data.get("attempts"):
        print(f"attempts    {len(data['attempts'])}: " + ", ".join(a["status"] for a in data["attempts"])
              + f"  (all attempts: {data['total_time_s']:.2f} s, {data['total_iterations']} iterations)")
    if data.get("stages"):
        print("stages      before this one: " + ", ".join(
            f"{s['stage']} {s['status']} {s['iterations']} it. {s['time_s']:.1f} s" for s in data["stages"])
              + f"  (all stages: {data['total_time_s']:.2f} s, {data['total_iterations']} iterations)")
    print(f"penetration {m['penetration_m']:.2e} m   comp gap {m['complementarity_gap']:.2e} N*m"
          f"   balance {m['balance_residual']:.2e}   success {m['success']}")
    per_link = collections.Counter(c["link"] for c in data["contacts"])
    print(f"contacts    {len(data['contacts'])}: "
          + (", ".join(f"{k} x{v}" for k, v in sorted(per_link.items())) or "none"))
