"""Bad input and a hostile environment: a clear error, and nothing lost (sipcc-grasp, table1).

Signals go to real subprocesses, sent once a line of their progress shows where they are (no
fixed sleeps); every wait is bounded. Geometry is 3 mm in the session's temporary cache unless
a test needs a cold one.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys

import pytest
from grasp_paths import REPO

import apps.sipcc_grasp as sipcc_grasp
import apps.table1 as table1
from apps._common import StopSignals, check_writable
from sipcc_drake.errors import InputError

COARSE = ["--cloud-res", "3e-3", "--sdf-res", "3e-3"]
#: A run that cannot end by itself: the gripper at the origin, the sphere 100 m away.
ENDLESS = ["--start", ",".join(["0"] * 17), "--object-pose", "100", "0", "0", "0", "0", "0",
           "--max-iters", "100000", "--restarts", "0", "--time-limit", "300"]
TIMEOUT = 240  # s, for any one subprocess: generous, the runs take a few seconds


def assert_one_error_line(code, err, *words):
    """Exit 2, no traceback, and exactly one line saying error, which holds every word."""
    assert code == 2, err
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if "error" in line]
    assert len(lines) == 1, err
    assert all(w.lower() in lines[0].lower() for w in words), lines[0]


def no_solve(monkeypatch):
    """Make preparing a case fail the test: the error must come before any work."""
    def fail(*args, **kwargs):
        raise AssertionError("prepare_case called although the input was already known to be bad")

    monkeypatch.setattr(sipcc_grasp, "prepare_case", fail)


def start(argv, cache, **kwargs):
    """sipcc-grasp as a subprocess with -v (its progress on stderr)."""
    env = {**os.environ, "SIPCC_DRAKE_CACHE": str(cache)}
    return subprocess.Popen([sys.executable, "-m", "apps.sipcc_grasp", "-v", *map(str, argv)], cwd=REPO,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def signal_when(proc, marker: str, signum: int) -> tuple[str, str]:
    """Send signum once a stderr line holds marker; (stdout, all of stderr) after the exit."""
    seen = []
    for line in proc.stderr:  # ends at EOF if the process exits first
        seen.append(line)
        if marker in line:
            proc.send_signal(signum)
            break
    try:
        out, err = proc.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return out, "".join(seen) + err


# ---------------------------------------------------------------- signals


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signal_during_the_solve_writes_the_best_iterate(grasp_cache, tmp_path, signum):
    """SIGTERM (timeout, docker stop) ends the solve as Ctrl-C does: status interrupted, the
    best iterate in the JSON, exit 1 as for any unconverged run, no traceback."""
    out_json = tmp_path / "stopped.json"
    proc = start([*ENDLESS, *COARSE, "--json", out_json], grasp_cache)
    out, err = signal_when(proc, "k=1 ", signum)
    assert proc.returncode == 1, err
    assert "Traceback" not in err
    data = json.loads(out_json.read_text())
    assert data["status"] == "interrupted" and data["iterations"] >= 2
    assert "interrupted" in out


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_start_up_is_one_line(tmp_path, signum, code):
    """Ctrl-C or SIGTERM while the geometry is built (cold cache) exits 130 / 143 with one line
    and no traceback, and writes no JSON."""
    out_json = tmp_path / "never.json"
    # the SDFs are built after the cloud, and take seconds at 0.5 mm: the signal lands in them
    proc = start(["--sdf-res", "5e-4", "--json", out_json], tmp_path / "cold_cache")
    _, err = signal_when(proc, "point cloud of", signum)
    assert proc.returncode == code, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    last = err.strip().splitlines()[-1]
    assert last == f"sipcc-grasp: interrupted ({signal.Signals(signum).name}) before a result was ready; " \
                   "nothing written"
    assert not out_json.exists()


def test_interrupt_before_the_solve_in_process(cli, monkeypatch):
    """A KeyboardInterrupt while the case is prepared: exit 130 and one line, nothing else."""
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sipcc_grasp, "prepare_case", interrupted)
    code, out, err = cli(*COARSE)
    assert code == 130 and out == ""
    assert err.strip() == "sipcc-grasp: interrupted (SIGINT) before a result was ready; nothing written"


def test_stop_signals_turn_sigterm_into_keyboard_interrupt():
    """Within StopSignals SIGTERM raises KeyboardInterrupt; within deferred() it is only noted;
    the handlers in place before are back afterwards."""
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    with StopSignals() as stop:
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)  # the handler runs as soon as os.kill returns
        assert stop.received == signal.SIGTERM and stop.exit_status == 143 and stop.name == "SIGTERM"
        with stop.deferred():
            os.kill(os.getpid(), signal.SIGINT)
        assert stop.received == signal.SIGINT and stop.exit_status == 130
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before


def test_table1_sigterm_keeps_finished_rows_and_summary(grasp_cache, tmp_path):
    """table1 under SIGTERM stops as under Ctrl-C: the finished row and the summary are written,
    exit 143."""
    far = dict(robot="gripper", object="sphere", oracle="LSO", cloud_res=3e-3, sdf_res=3e-3)
    cases = tmp_path / "cases.json"
    cases.write_text(json.dumps({"cases": [
        {**far, "name": "quick", "start": "close", "max_iters": 1},
        {**far, "name": "endless", "start": ",".join(["0"] * 17), "object_pose": [100, 0, 0, 0, 0, 0],
         "max_iters": 100000, "time_limit": 300},
    ]}))
    summary = tmp_path / "summary.json"
    env = {**os.environ, "SIPCC_DRAKE_CACHE": str(grasp_cache)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "apps.table1", "--cases", cases, "--out-dir", tmp_path / "rows",
         "--summary", summary, "--restarts", "0", "-v"],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    _, err = signal_when(proc, "k=1 ", signal.SIGTERM)  # an iteration line: the second case is running
    assert proc.returncode == 143, err
    assert "Traceback" not in err
    data = json.loads(summary.read_text())
    assert data["interrupted"] is True and data["rows"][0]["name"] == "quick"
    assert (tmp_path / "rows" / "quick.json").is_file()


# ---------------------------------------------------------------- output paths and arguments


@pytest.mark.parametrize("flag", ["--json", "--html"])
@pytest.mark.parametrize("kind", ["folder", "below a file"])
def test_unwritable_output_path_is_refused_before_the_solve(cli, tmp_path, monkeypatch, flag, kind):
    """An output path that is a folder, or lies below a file, exits 2 before any work, naming
    the flag and the path."""
    no_solve(monkeypatch)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    path = tmp_path if kind == "folder" else blocker / "sub" / "out"
    code, out, err = cli(flag, path, *COARSE)
    assert_one_error_line(code, err, flag, str(path), "folder")
    assert out == ""


def test_folder_refusing_files_is_refused_before_the_solve(cli, tmp_path, monkeypatch):
    """A folder this process cannot create files in (read-only for a user; root ignores chmod,
    so the refusal is simulated) exits 2 naming the flag, the folder and the reason."""
    no_solve(monkeypatch)
    import apps._common as common

    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(common.tempfile, "mkstemp", refuse)
    code, _, err = cli("--json", tmp_path / "new" / "r.json", *COARSE)
    assert_one_error_line(code, err, "--json", str(tmp_path), "permission denied")


def test_missing_folders_are_fine(tmp_path):
    """Folders that do not exist yet are no error: they are made when the file is written."""
    check_writable(tmp_path / "a" / "b" / "r.json", "--json")
    check_writable(tmp_path / "a" / "b", "--out-dir", folder=True)
    with pytest.raises(InputError, match="--out-dir .*is a file, not a folder"):
        (tmp_path / "f").write_text("x")
        check_writable(tmp_path / "f", "--out-dir", folder=True)


def test_json_to_dev_null_keeps_dev_null(cli):
    """--json /dev/null still works and leaves /dev/null a device (no rename over it)."""
    code, _, _ = cli("--max-iters", "1", "--restarts", "0", "--json", "/dev/null", *COARSE)
    assert code == 1
    assert not os.path.isfile("/dev/null")


def test_write_failing_after_the_solve_is_one_line(cli, tmp_path, monkeypatch):
    """A disk that fills up while the result is written: exit 2 with one line naming --json,
    the path and the reason; an earlier result at that path is untouched."""
    out_json = tmp_path / "r.json"
    out_json.write_text('{"earlier": true}')
    import sipcc_drake.atomic as atomic

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", full)
    code, out, err = cli("--max-iters", "1", "--restarts", "0", "--json", out_json, *COARSE)
    assert_one_error_line(code, err, "--json", str(out_json), "no space left")
    assert json.loads(out_json.read_text()) == {"earlier": True}
    assert "status" in out  # the summary is still printed


def test_html_failing_after_the_solve_is_one_line(cli, tmp_path, monkeypatch):
    """The HTML page failing to write is reported like the JSON (it was a traceback)."""
    import sipcc_drake.viz as viz

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(viz, "write_result_html", full)
    page = tmp_path / "r.html"
    code, _, err = cli("--max-iters", "1", "--restarts", "0", "--html", page, *COARSE)
    assert_one_error_line(code, err, "--html", str(page), "no space left")


@pytest.mark.parametrize("value", ["-1", "x", "1.5"])
def test_bad_seed_is_refused_by_the_parser(cli, monkeypatch, value):
    """--seed takes an integer >= 0 (what numpy's generators accept): else exit 2 at parsing."""
    no_solve(monkeypatch)
    code, _, err = cli("--seed", value)
    assert_one_error_line(code, err, "--seed", ">= 0", value)


def test_large_seed_is_accepted():
    """numpy seeds with any integer >= 0, however large."""
    assert sipcc_grasp.build_parser().parse_args(["--seed", str(2**70)]).seed == 2**70


@pytest.mark.parametrize("flag, make", [("--summary", "folder"), ("--out-dir", "file")])
def test_table1_unwritable_outputs_exit_2_before_any_case(tmp_path, capsys, monkeypatch, flag, make):
    """table1's --summary (a folder here) and --out-dir (a file here) are checked first."""
    monkeypatch.setattr(table1, "run_case", lambda *a, **k: pytest.fail("a case ran"))
    path = tmp_path / "x"
    if make == "folder":
        path.mkdir()
    else:
        path.write_text("x")
    code = table1.main(["--only", "sphere", flag, str(path)])
    err = capsys.readouterr().err
    assert_one_error_line(code, err, flag, str(path))


# ---------------------------------------------------------------- cache and memory


def test_cache_that_is_a_file_costs_one_warning(tmp_path):
    """SIPCC_DRAKE_CACHE naming a regular file: the run completes (exit 1 at one iteration)
    with one warning naming it, no traceback, and the JSON written."""
    blocker = tmp_path / "cache"
    blocker.write_text("not a folder")
    out_json = tmp_path / "r.json"
    env = {**os.environ, "SIPCC_DRAKE_CACHE": str(blocker)}
    proc = subprocess.run(
        [sys.executable, "-m", "apps.sipcc_grasp", "--max-iters", "1", "--restarts", "0", "--json", out_json,
         *COARSE],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=TIMEOUT,
    )
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    warnings = [line for line in proc.stderr.splitlines() if line.startswith("WARNING")]
    assert len(warnings) == 1 and str(blocker) in warnings[0] and "not a folder" in warnings[0]
    assert json.loads(out_json.read_text())["status"] == "max_iterations"


@pytest.fixture
def plenty_of_memory(monkeypatch):
    """The machine's own memory out of the way: the budget is SIPCC_DRAKE_MEMORY_LIMIT."""
    from sipcc_drake import memory

    monkeypatch.setattr(memory, "_meminfo_available", lambda: 1 << 50)
    monkeypatch.setattr(memory, "_cgroup_room", lambda: None)


def test_cloud_too_fine_for_memory_is_refused(cli, monkeypatch, plenty_of_memory):
    """--cloud-res 5e-5 (20 GB to sample the sphere) exits 2 with one line giving the estimate
    and the finest spacing that fits the budget (8 GiB here, set by SIPCC_DRAKE_MEMORY_LIMIT)."""
    monkeypatch.setenv("SIPCC_DRAKE_MEMORY_LIMIT", "8G")
    code, _, err = cli("--object", "sphere", "--cloud-res", "5e-5", "--sdf-res", "3e-3")
    assert_one_error_line(code, err, "spacing 5e-05 m", "21.9 GB", "8.59 GB", "finest spacing that fits is 8")


def test_sdf_too_fine_for_memory_is_refused(cli, monkeypatch, tmp_path, plenty_of_memory):
    """--sdf-res finer than memory allows exits 2 naming the link mesh and a resolution that fits."""
    monkeypatch.setenv("SIPCC_DRAKE_MEMORY_LIMIT", "100M")
    monkeypatch.setenv("SIPCC_DRAKE_CACHE", str(tmp_path / "cache"))  # cold: the SDFs are built
    code, _, err = cli("--cloud-res", "3e-3", "--sdf-res", "3e-4")
    assert_one_error_line(code, err, "_collision.obj: SDF resolution 0.0003 m", "finest resolution that fits")


# ---------------------------------------------------------------- make


@pytest.mark.skipif(shutil.which("make") is None, reason="make not installed")
@pytest.mark.parametrize("target, args, command", [
    ("table1", "--only sphere --restarts 0", "-m apps.table1 --only sphere --restarts 0"),
    ("demo", "--out /tmp/demo", "-m apps.demo --out /tmp/demo"),
])
def test_make_passes_args(target, args, command):
    """make TARGET ARGS="..." hands the flags to the app (make itself would reject them)."""
    done = subprocess.run(["make", "-n", "-o", ".venv/.installed", target, f"ARGS={args}"],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert command in done.stdout, done.stdout + done.stderr
