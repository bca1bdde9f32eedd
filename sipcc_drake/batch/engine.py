"""Running a batch's runs on Dask: local worker processes, or a distributed cluster.

Local (the default): a ``LocalCluster`` of N worker processes with one thread each, on the
loopback address (its HTTP server too, at a free port). Cluster: ``Client(scheduler_address)``
of a running ``dask scheduler`` whose ``dask worker`` processes can import sipcc_drake and reach the same
geometry cache folder (docs/batch.md). Either way a worker process lives for the whole batch
and keeps its prepared cases warm (sipcc_drake.batch.worker).

The client keeps twice as many runs submitted as the cluster has worker threads, records each
as it ends (BatchStore.record: its file, then its index row) and submits the next. The runs beyond
one per thread wait in the scheduler's queue (a local cluster hands a worker a run only when its
thread is free: worker-saturation 1.0), so a worker that finishes starts its next run at once
instead of idling for a round trip to the client, and no run waits behind another on a busy worker.
A run whose worker process dies under it (a segfault, the out-of-memory killer, the nanny's memory
limit, a kill) reaches the client as Dask's KilledWorker once the scheduler has seen it kill
``allowed_failures + 1`` workers; it is recorded as failed with that reason, never left out.
Dask is imported only here (and only when a batch runs).
"""

from __future__ import annotations

import collections
import contextlib
import datetime
import logging
import re
import signal
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from sipcc_drake.batch.spec import Run
from sipcc_drake.batch.store import BatchStore
from sipcc_drake.batch.worker import execute_run

logger = logging.getLogger(__name__)

#: Runs submitted per worker thread: one running, the rest queued in the scheduler for the moment
#: the thread frees.
SUBMITTED_PER_THREAD = 2

#: Tries of a run whose worker died before it is recorded as failed, on a local cluster (Dask's
#: allowed-failures + 1): a second try tells a run that kills its worker from bad luck.
LOCAL_TRIES = 2


class _DeathNotes(logging.Handler):
    """Keeps the nanny's messages about worker processes that died, by pid (a local cluster's
    nannies run in this process, so their log says how a worker died)."""

    _PID = re.compile(r"(?:Worker process |pid=)(\d+)")

    def __init__(self) -> None:
        super().__init__(level=logging.INFO)
        self.by_pid: dict[int, str] = {}

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        match = self._PID.search(text)
        if match and ("killed" in text or "exited" in text or "memory" in text):
            self.by_pid[int(match.group(1))] = text


def _death_note(notes: _DeathNotes | None, where: dict | None, wait_s: float = 5.0) -> str | None:
    """The nanny's message on the death of the worker process in ``where`` (its pid), waiting up to
    wait_s for it: the scheduler can report the task's KilledWorker before the nanny logs the exit."""
    if notes is None or not where or where.get("pid") is None:
        return None
    pid = int(where["pid"])
    deadline = time.monotonic() + wait_s
    while pid not in notes.by_pid and time.monotonic() < deadline:
        time.sleep(0.05)
    return notes.by_pid.get(pid)


def _signal_name(text: str) -> str:
    match = re.search(r"killed by signal (\d+)", text)
    if not match:
        return text
    try:
        return f"{text} ({signal.Signals(int(match.group(1))).name})"
    except ValueError:
        return text


@contextlib.contextmanager
def open_client(workers: int = 1, scheduler: str | None = None, *, memory_limit: str | None = "auto"):
    """A Dask Client: of a new LocalCluster (workers processes, one thread each, 127.0.0.1) or of
    the scheduler at ``tcp://HOST:PORT``. Yields (client, death notes handler or None)."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        client = Client(scheduler, timeout="30s")
        try:
            yield client, None
        finally:
            client.close()
        return
    notes = _DeathNotes()
    nanny_log = logging.getLogger("distributed.nanny")
    nanny_log.addHandler(notes)
    old_level = nanny_log.level
    nanny_log.setLevel(logging.INFO)
    config = {"distributed.scheduler.allowed-failures": LOCAL_TRIES - 1,
              "distributed.scheduler.worker-saturation": 1.0}
    try:
        with dask.config.set(config):
            # the scheduler's HTTP server (health, metrics; the dashboard with bokeh) on the loopback
            # too, at a free port: None would still start it, on 8787, warning when that is taken
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:0", memory_limit=memory_limit)
            client = Client(cluster)
            try:
                yield client, notes
            finally:
                client.close()
                cluster.close()
    finally:
        nanny_log.removeHandler(notes)
        nanny_log.setLevel(old_level)


def _capacity(client) -> int:
    """Worker threads of the cluster now (at least 1)."""
    try:
        workers = client.scheduler_info(n_workers=-1)["workers"].values()
    except TypeError:  # an older distributed without n_workers
        workers = client.scheduler_info()["workers"].values()
    return max(1, sum(int(w.get("nthreads", 1)) for w in workers))


def crashed_row(run: Run, reason: str, where: dict | None) -> dict:
    """The index row of a run whose worker died (no result)."""
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    return {"id": run.id, "index": run.index, "case": run.describe()["case"],
            "settings": run.describe()["settings"], "status": "crashed", "converged": False,
            "verified": False, "success": False, "check": None, "hold": None, "metrics": None,
            "error": reason, "worker": where, "timings": {}, "started": (where or {}).get("started"),
            "finished": now}


def run_batch(runs: Iterable[Run], store: BatchStore, client, *, cache_dir: str | Path | None = None,
              notes: _DeathNotes | None = None, on_row: Callable[[dict], None] | None = None,
              should_stop: Callable[[], bool] | None = None) -> int:
    """Run every run on the client's cluster, recording each in store as it ends; the number recorded.

    on_row(row) after each record (the progress bar); should_stop() is asked before each submit:
    True stops submitting and waits for the runs in flight (they are recorded).
    """
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    pending = collections.deque(runs)
    futures = as_completed()
    in_flight: dict = {}
    recorded = 0
    out_dir = str(store.folder.resolve())
    cache = None if cache_dir is None else str(cache_dir)

    def submit_more() -> None:
        capacity = SUBMITTED_PER_THREAD * _capacity(client)
        while pending and len(in_flight) < capacity and not (should_stop and should_stop()):
            run = pending.popleft()
            future = client.submit(execute_run, run.describe(), out_dir, cache, key=f"sipcc-run-{run.id}",
                                   pure=False, retries=0)
            in_flight[future] = run
            futures.add(future)

    submit_more()
    while in_flight:
        future = next(futures)
        run = in_flight.pop(future)
        try:
            outcome = future.result()
            row, data = outcome["row"], outcome["data"]
        except KilledWorker as e:
            where = store.running(run.id)
            why = "its worker process died while running it (a segfault, out of memory, or a kill)"
            note = _death_note(notes, where)
            if note:
                why += f": {_signal_name(note)}"
            row, data = crashed_row(run, f"{why}; Dask: {e}", where), None
        except Exception as e:  # noqa: BLE001 - anything else the cluster raised is the run's failure
            row, data = crashed_row(run, f"the cluster could not run it: {type(e).__name__}: {e}",
                                    store.running(run.id)), None
        store.record(row, data)
        recorded += 1
        if on_row is not None:
            on_row(store.rows[run.id])
        future.release()
        submit_more()
    return recorded
