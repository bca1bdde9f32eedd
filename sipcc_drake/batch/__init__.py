"""Batch grasp generation: a spec of many runs, solved in parallel, each result checked and kept.

spec: the spec file read, checked and expanded into runs with stable ids (docs/batch_schema.md).
store: the output folder (a file per run, an index that agrees with them, repaired on open).
worker: one run in a worker process (prepare, solve, independent check, hold verdict).
engine: the runs on Dask, local worker processes or a distributed cluster (Dask is imported
only there).
"""

from sipcc_drake.batch.spec import BatchSpec, Run, RunSettings, expand_spec, load_spec, run_id
from sipcc_drake.batch.store import BatchStore, Repair
from sipcc_drake.batch.worker import execute_run, hold_verdict

__all__ = [
    "BatchSpec",
    "BatchStore",
    "Repair",
    "Run",
    "RunSettings",
    "execute_run",
    "expand_spec",
    "hold_verdict",
    "load_spec",
    "run_id",
]
