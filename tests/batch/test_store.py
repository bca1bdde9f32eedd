"""sipcc_drake.batch.store: the index always agrees with the run files, whatever a kill left behind."""

from __future__ import annotations

import json

from sipcc_drake.batch import BatchStore


def _row(rid: str, index: int, status: str = "converged") -> dict:
    return {"id": rid, "index": index, "status": status, "success": status == "converged"}


def _index_ids(store: BatchStore) -> list[str]:
    return [json.loads(x)["id"] for x in store.index_path.read_text().splitlines() if x.strip()]


def _filled(tmp_path) -> BatchStore:
    store = BatchStore(tmp_path / "out")
    store.open()
    store.record(_row("a" * 16, 0), {"status": "converged", "metrics": {}})
    store.record(_row("b" * 16, 1, "crashed"), None)
    store.record(_row("c" * 16, 2), {"status": "converged", "metrics": {}})
    return store


def test_record_writes_the_file_then_one_row(tmp_path):
    """A result goes to runs/, a failure to errors/, each with one index row that equals the file's."""
    store = _filled(tmp_path)
    assert _index_ids(store) == ["a" * 16, "b" * 16, "c" * 16]
    data = json.loads(store.result_path("a" * 16).read_text())
    first = json.loads(store.index_path.read_text().splitlines()[0])
    assert data["batch"] == first and first["result"] == f"runs/{'a' * 16}.json"
    assert json.loads((store.errors_dir / f"{'b' * 16}.json").read_text())["result"] is None


def test_reopen_of_a_clean_folder_changes_nothing(tmp_path):
    """Opening a folder whose index agrees with its files keeps the index byte for byte."""
    store = _filled(tmp_path)
    before = store.index_path.read_bytes()
    store.close()
    again = BatchStore(store.folder)
    repair = again.open()
    assert not repair.rewritten and again.index_path.read_bytes() == before and repair.n_finished == 3


def test_row_lost_after_its_file_is_restored(tmp_path):
    """Killed between the result file and its row: the row is rebuilt from the file on open."""
    store = _filled(tmp_path)
    lines = store.index_path.read_text().splitlines()
    store.index_path.write_text("\n".join(lines[:2]) + "\n")
    store.close()
    again = BatchStore(store.folder)
    repair = again.open()
    assert repair.n_restored == 1 and repair.rewritten
    assert _index_ids(again) == ["a" * 16, "b" * 16, "c" * 16]


def test_torn_last_line_and_duplicates_are_dropped(tmp_path):
    """A half-written last line and a row written twice leave one row per run."""
    store = _filled(tmp_path)
    text = store.index_path.read_text()
    lines = text.splitlines()
    store.index_path.write_text(text + lines[0] + "\n" + lines[1][: len(lines[1]) // 2])
    store.close()
    again = BatchStore(store.folder)
    repair = again.open()
    assert repair.n_torn == 1 and repair.n_duplicates == 1
    assert _index_ids(again) == ["a" * 16, "b" * 16, "c" * 16]


def test_append_after_a_torn_line_starts_a_new_line(tmp_path):
    """A row appended after a torn line (no newline) is a line of its own, readable on reopen."""
    store = _filled(tmp_path)
    with open(store.index_path, "a") as f:
        f.write('{"id": "torn')
    store.record(_row("d" * 16, 3), {"status": "converged", "metrics": {}})
    store.close()
    again = BatchStore(store.folder)
    again.open()
    assert _index_ids(again) == ["a" * 16, "b" * 16, "c" * 16, "d" * 16]


def test_rows_without_a_file_are_redone(tmp_path):
    """A row whose result file is gone is dropped, so that the run is run again."""
    store = _filled(tmp_path)
    store.result_path("c" * 16).unlink()
    store.close()
    again = BatchStore(store.folder)
    repair = again.open()
    assert repair.n_orphans == 1 and not again.finished("c" * 16) and again.finished("a" * 16)


def test_a_retried_failure_replaces_its_row(tmp_path):
    """A crashed run that succeeds on a retry has one row (the new one) and no error file."""
    store = _filled(tmp_path)
    store.record(_row("b" * 16, 1), {"status": "converged", "metrics": {}})
    assert _index_ids(store).count("b" * 16) == 1
    assert not (store.errors_dir / f"{'b' * 16}.json").exists()
    store.close()
    again = BatchStore(store.folder)
    again.open()
    assert again.rows["b" * 16]["status"] == "converged"


def test_hold_verdict_counts_the_judged_runs_pushes():
    """The hold column: held and settled as reported, pushes passed over the judged run's pushes."""
    from sipcc_drake.batch import hold_verdict

    pushes = [{"direction": d, "passed": d != "-z"} for d in ("+x", "-x", "+y", "-y", "+z", "-z")]
    report = {"held": False, "settled": True, "accepted_on": "settle",
              "engines": {"drake": {"runs": [{"pushes": pushes}, {"pushes": []}]}}}
    verdict = hold_verdict(report)
    assert verdict == {"held": False, "settled": True, "pushes_passed": 5, "pushes": 6,
                       "accepted_on": "settle"}
    assert hold_verdict(None) is None
    assert hold_verdict({"error": "hold check not run: x", "held": None})["held"] is None


def test_one_batch_per_folder(tmp_path):
    """A second store on a folder another holds open is refused, naming the holder; free after close."""
    import pytest

    from sipcc_drake.errors import InputError

    first = BatchStore(tmp_path / "out")
    first.open()
    with pytest.raises(InputError, match="another sipcc-batch"):
        BatchStore(tmp_path / "out").open()
    first.close()
    BatchStore(tmp_path / "out").open()
