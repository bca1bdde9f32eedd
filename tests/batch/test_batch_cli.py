"""apps/sipcc_batch.py (sipcc-batch) on a 2-worker LocalCluster, after a SIGKILL, with crashing runs.

The runs are tiny (the sphere at 3 mm geometry, one outer iteration, no restarts): what is tested
is the bookkeeping, not the grasps.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_checks import assert_clean_error

from apps import sipcc_batch
from sipcc_drake.batch import BatchStore, load_spec
from sipcc_drake.batch.worker import FAULT_ENV

pytest.importorskip("distributed")
REPO = Path(__file__).resolve().parents[2]
#: no hold check: these runs test the bookkeeping (one iteration converges nothing to settle anyway)
TINY = {"cloud_res": 3e-3, "sdf_res": 3e-3, "restarts": 0, "max_iters": 1, "check_cloud_spacing": 3e-3,
        "hold_check": False}


def _spec(tmp_path: Path, starts: list, name: str = "spec.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps({"name": "tiny", "objects": ["sphere"], "starts": starts, "settings": TINY}))
    return path


def _main(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = sipcc_batch.main(argv)
    return code, out.getvalue()


def _index_rows(folder: Path) -> list[dict]:
    return [json.loads(x) for x in (folder / "index.jsonl").read_text().splitlines() if x.strip()]


@pytest.fixture(scope="module")
def faulty_batch(tmp_path_factory):
    """(spec path, out folder, exit code, stdout) of a 3-run batch on 2 local workers, in which one
    run raises and one kills its worker with SIGSEGV."""
    tmp = tmp_path_factory.mktemp("faulty")
    spec = _spec(tmp, ["close", "far", "circle:0:0.005"])
    runs = load_spec(spec).runs
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(FAULT_ENV, f"raise:{runs[1].id},segv:{runs[2].id}")
        code, stdout = _main([str(spec), "--out", str(tmp / "out"), "-j", "2", "--no-progress"])
    return spec, tmp / "out", code, stdout


def test_every_run_is_indexed_once_with_its_verdict(faulty_batch):
    """Each run has one index row; the run that ran has its checker verdict and result file."""
    spec, out, code, _ = faulty_batch
    rows = _index_rows(out)
    ids = [r.id for r in load_spec(spec).runs]
    assert code == 1 and sorted(r["id"] for r in rows) == sorted(ids) and len(rows) == 3
    ok = next(r for r in rows if r["id"] == ids[0])
    assert ok["status"] not in ("error", "crashed") and ok["check"]["verdict"] in ("pass", "fail")
    assert ok["success"] == (ok["converged"] and ok["verified"])
    assert ok["worker"]["worker"].startswith("tcp://127.0.0.1:")
    data = json.loads((out / "runs" / f"{ids[0]}.json").read_text())
    assert data["batch"] == ok and data["status"] == ok["status"] and "metrics" in data


def test_a_raising_run_is_an_error_with_its_reason(faulty_batch):
    """A run whose code raises is recorded with status error and the exception, in errors/."""
    spec, out, _, _ = faulty_batch
    rid = load_spec(spec).runs[1].id
    row = next(r for r in _index_rows(out) if r["id"] == rid)
    assert row["status"] == "error" and "RuntimeError: fault injected" in row["error"]
    assert (out / "errors" / f"{rid}.json").is_file() and not (out / "runs" / f"{rid}.json").exists()


def test_a_run_that_kills_its_worker_is_recorded_as_crashed(faulty_batch):
    """A run whose worker process dies (SIGSEGV) is recorded as crashed, naming the signal."""
    spec, out, _, stdout = faulty_batch
    rid = load_spec(spec).runs[2].id
    row = next(r for r in _index_rows(out) if r["id"] == rid)
    assert row["status"] == "crashed" and "died" in row["error"] and "SIGSEGV" in row["error"], row["error"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["counts"]["crashed"] == 1 and summary["counts"]["error"] == 1
    assert summary["counts"]["success"] <= 1 and "crashed 1" in stdout


def test_a_second_start_runs_nothing_and_retry_reruns_the_failures(faulty_batch):
    """Started again, a finished batch redoes nothing; --retry-failed reruns only the failed runs."""
    spec, out, _, _ = faulty_batch
    before = _index_rows(out)
    code, stdout = _main([str(spec), "--out", str(out), "--no-progress"])
    assert "3 finished before, 0 to run" in stdout and _index_rows(out) == before
    code, stdout = _main([str(spec), "--out", str(out), "--no-progress", "--retry-failed", "-j", "2"])
    after = {r["id"]: r for r in _index_rows(out)}
    assert "2 to run" in stdout and len(after) == 3 and len(_index_rows(out)) == 3
    kept = load_spec(spec).runs[0].id  # the run that ran the first time is not redone
    assert after[kept] == next(r for r in before if r["id"] == kept)
    assert all(r["status"] not in ("error", "crashed") for r in after.values())
    assert not list((out / "errors").glob("*.json"))


def test_resume_after_sigkill_loses_and_duplicates_nothing(tmp_path):
    """A batch killed with SIGKILL after its first row and started again ends with every run indexed
    once, each row equal to its file's, and the rows written before the kill untouched."""
    spec = _spec(tmp_path, ["close", "far", "circle:0:0.005", "circle:180:0.005"])
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "apps.sipcc_batch", str(spec), "--out", str(out), "-j", "1",
            "--no-progress"]
    proc = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    index = out / "index.jsonl"
    deadline = time.monotonic() + 400
    while time.monotonic() < deadline and proc.poll() is None:
        if index.is_file() and index.read_text().count("\n") >= 1:
            break
        time.sleep(0.2)
    assert proc.poll() is None, "the batch ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    first = {r["id"]: r for r in _index_rows(out)}
    assert 1 <= len(first) < 4
    done = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=900)
    assert done.returncode in (0, 1), done.stderr[-2000:]
    rows = _index_rows(out)
    ids = [r.id for r in load_spec(spec).runs]
    assert sorted(r["id"] for r in rows) == sorted(ids), "a run is lost or indexed twice"
    for row in rows:
        if row["id"] in first:
            assert row == first[row["id"]], "a run finished before the kill was redone"
        assert json.loads((out / "runs" / f"{row['id']}.json").read_text())["batch"] == row
    store = BatchStore(out)
    assert not store.open().rewritten


@pytest.mark.parametrize("argv, words", [
    (["--out", "OUT", "-j", "0"], ["-j"]),
    (["--out", "OUT", "--scheduler", "localhost"], ["--scheduler"]),
])
def test_bad_flags_exit_2(tmp_path, capsys, argv, words):
    """A bad flag is one error line and exit 2."""
    spec = _spec(tmp_path, ["close"])
    argv = [str(spec)] + [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    with pytest.raises(SystemExit) as info:
        sipcc_batch.main(argv)
    assert_clean_error(info.value.code, capsys.readouterr().err, *words)


def test_bad_spec_exits_2_naming_the_field(tmp_path, capsys):
    """A spec with a bad field exits 2 before any run, naming the file and the field."""
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"objects": ["sphere"], "starts": ["close"], "settings": {"oracle": "XYZ"}}))
    code = sipcc_batch.main([str(path), "--out", str(tmp_path / "out")])
    assert_clean_error(code, capsys.readouterr().err, "bad.json", "settings.oracle")
    assert not (tmp_path / "out").exists()


def test_dry_run_lists_the_runs(tmp_path):
    """--dry-run prints one line per run with its id and runs nothing."""
    spec = _spec(tmp_path, ["close", {"circle": {"angles_deg": [0, 90], "gaps_m": [0.005]}}])
    code, stdout = _main([str(spec), "--out", str(tmp_path / "out"), "--dry-run"])
    ids = [r.id for r in load_spec(spec).runs]
    assert code == 0 and all(i in stdout for i in ids) and "3 runs" in stdout
    assert not (tmp_path / "out").exists()
