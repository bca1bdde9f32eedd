"""apps/table1.py (make table1): its cases file, case selection, table and summary."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from grasp_paths import REPO

from apps import table1, table1_rows
from sipcc_drake.errors import InputError


def test_cases_file_has_the_gripper_rows_of_table_one():
    """The committed cases are wine glass and bowl (close, far) and the sphere, with the paper's times."""
    rows = table1.load_cases()
    gripper = {(r["object"], r["start"]): r for r in rows if r["robot"] == "gripper" and not r.get("group")}
    assert set(gripper) == {
        ("wineglass", "close"),
        ("wineglass", "far"),
        ("bowl", "close"),
        ("bowl", "far"),
        ("sphere", "close"),
    }
    paper_times = {key: (r["paper"] or {}).get("time_s") for key, r in gripper.items()}
    assert paper_times == {
        ("wineglass", "close"): 33.6,
        ("wineglass", "far"): 53.1,
        ("bowl", "close"): 17.8,
        ("bowl", "far"): 9.9,
        ("sphere", "close"): None,
    }
    assert all(r["oracle"] == "LSO" for r in rows)
    humanoid = [r for r in rows if r.get("group") == "humanoid"]
    assert {r["start"] for r in humanoid} == {"close", "far"}
    assert {r["paper"]["time_s"] for r in humanoid} == {199.3, 246.3}


def test_humanoid_rows_run_only_when_asked():
    """Without the humanoid flag only ungrouped rows are selected; with it the humanoid rows join."""
    rows = table1.load_cases()
    without = table1.select_cases(rows, humanoid=False, only=None)
    with_ = table1.select_cases(rows, humanoid=True, only=None)
    assert all(not r.get("group") for r in without)
    assert {r["name"] for r in with_} - {r["name"] for r in without} == {
        r["name"] for r in rows if r.get("group") == "humanoid"
    }
    assert [r["name"] for r in table1.select_cases(rows, humanoid=False, only=["bowl"])] == [
        "gripper_bowl_close",
        "gripper_bowl_far",
    ]
    with pytest.raises(InputError, match="no case matches"):
        table1.select_cases(rows, humanoid=False, only=["teapot"])


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "not found"),
        ("[1,", "not valid JSON"),
        ('{"cases": [{"name": "a"}]}', "lacks"),
        (
            '{"cases": ['
            + ",".join(['{"name": "a", "robot": "r", "object": "o", "start": "close", "oracle": "LSO"}'] * 2)
            + "]}",
            "twice",
        ),
    ],
)
def test_bad_cases_file_is_input_error(tmp_path, content, message):
    """A missing, malformed or incomplete cases file raises InputError naming the file."""
    path = tmp_path / "cases.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(InputError, match=message) as info:
        table1.load_cases(path)
    assert str(path) in str(info.value)


def test_format_table_has_table_one_columns():
    """The table carries Table I's columns, the paper's time beside ours, and a row for a failed case."""
    row = {
        "name": "x",
        "robot": "gripper",
        "object": "bowl",
        "start": "far",
        "oracle": "LSO",
        "paper": {"time_s": 9.9},
        "status": "converged",
        "converged": True,
        "n_cloud_points": 100,
        "dof": 17,
        "iterations": 8,
        "attempts": 2,
        "time_s": 1.234,
        "complementarity_gap": 1e-4,
        "balance_residual": 2e-3,
        "penetration_m": 5e-4,
        "n_contacts": 7,
        "avg_index_points": 50.0,
        "avg_active_index_points": 4.5,
        "check": "pass",
    }
    error = {
        "name": "y",
        "robot": "gripper",
        "object": "teapot",
        "start": "close",
        "oracle": "LSO",
        "paper": None,
        "status": "error",
        "error": "unknown object",
        "check": "n/a",
    }
    text = table1.format_table([row, error])
    header = text.splitlines()[0]
    for column in (
        "case",
        "# in PC",
        "DoF",
        "start",
        "iters",
        "tries",
        "time (s)",
        "paper (s)",
        "comp gap",
        "bal res",
        "pen (m)",
        "# contacts",
        "avg index",
        "avg active",
        "check",
    ):
        assert column in header
    assert "1.23" in text and "9.9" in text and "error" in text.splitlines()[-1]


def test_main_runs_a_case_writes_json_and_fails_unconverged(tmp_path, capsys):
    """One sphere row limited to one iteration: a progress line, its JSON, a summary, and exit 1."""
    code = table1.main(
        [
            "--only",
            "gripper_sphere_close",
            "--max-iters",
            "1",
            "--out-dir",
            str(tmp_path / "t"),
            "--summary",
            str(tmp_path / "summary.json"),
        ]
    )
    out = capsys.readouterr().out
    assert code == 1
    assert "[1/1] gripper_sphere_close: max_iterations" in out and "checker FAIL" in out
    data = json.loads((tmp_path / "t" / "gripper_sphere_close.json").read_text())
    assert data["status"] == "max_iterations" and data["settings"]["table1_case"] == "gripper_sphere_close"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["all_converged_and_checked"] is False and len(summary["rows"]) == 1
    assert summary["rows"][0]["check_failures"]


def test_main_rejects_unknown_case_with_exit_2(capsys):
    """--only naming no case is bad input: exit 2 with one error line."""
    assert table1.main(["--only", "teapot"]) == 2
    assert capsys.readouterr().err.startswith("table1: error:")


def test_main_rejects_negative_restarts_with_exit_2(capsys):
    """--restarts -1 is bad input: exit 2 with one error line naming the flag."""
    assert table1.main(["--restarts", "-1", "--only", "gripper_sphere_close"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("table1: error:") and "--restarts" in err


def test_reader_closing_stdout_keeps_every_case(tmp_path):
    """Piped into a reader that stops after one line (`| head -1`), table1 still runs every case,
    writes their JSONs and the summary, keeps its exit code and prints no traceback."""
    summary = tmp_path / "summary.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "apps.table1", "--only", "gripper_sphere_close", "gripper_wineglass_far",
         "--max-iters", "1", "--out-dir", str(tmp_path / "t"), "--summary", str(summary)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    proc.stdout.readline()
    proc.stdout.close()
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1 and "Traceback" not in err, err
    assert len(json.loads(summary.read_text())["rows"]) == 2
    written = {p.name for p in (tmp_path / "t").iterdir()}
    assert written == {"gripper_sphere_close.json", "gripper_wineglass_far.json"}


def test_hold_columns_read_each_engines_judged_run():
    """The 'holds' and 'pushes' columns come from each engine's judged run of the hold report."""
    def run(ff, settled, pushes):
        return {"feed_forward": ff, "settle": {"passed": settled},
                "pushes": [{"passed": p} for p in pushes]}

    hold = {"wall_time_s": 3.0, "engines": {
        "drake": {"judged_feed_forward": True,
                  "runs": [run(True, True, [1, 1, 0, 0, 1, 1]), run(False, False, [])]},
        "mujoco": {"judged_feed_forward": True, "runs": [run(True, False, [0] * 6)]},
    }}
    columns = table1_rows.hold_columns(hold)
    assert columns["holds"] == {"drake": True, "mujoco": False}
    assert columns["pushes_passed"] == {"drake": [4, 6], "mujoco": [0, 6]}
    assert table1_rows.holds_text(columns) == "d:yes m:NO"
    assert table1_rows.pushes_text(columns) == "d:4/6 m:0/6"
    assert table1_rows.hold_columns(None)["holds"] is None
    error = {"error": "hold check not run: x"}
    assert table1_rows.hold_columns(error)["hold_error"] == "hold check not run: x"
