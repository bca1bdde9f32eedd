"""The sipcc-grasp command line (apps/sipcc_grasp.py): exit codes, error messages, limits, hard cases.

Exit 0 converged, 1 not converged (the best iterate still written), 2 bad input with a one-line
error on stderr and no traceback. Most runs call main() in this process on 3 mm geometry in a
temporary cache; two go through a real subprocess to see what a shell user sees.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from cli_checks import assert_clean_error
from grasp_paths import REPO

COARSE = ["--cloud-res", "3e-3", "--sdf-res", "3e-3"]
N_Q = 17  # the gripper's q: 6 base + 11 joints


def start_values(**changes):
    """A comma-separated q of the gripper: base at the origin, joints 0, with named entries changed."""
    order = [
        "base_roll",
        "base_pitch",
        "base_yaw",
        "base_x",
        "base_y",
        "base_z",
        "a_proximal_joint",
        "a_medial_joint",
        "a_distal_joint",
        "scissor_b",
        "b_proximal_joint",
        "b_medial_joint",
        "b_distal_joint",
        "scissor_c",
        "c_proximal_joint",
        "c_medial_joint",
        "c_distal_joint",
    ]
    q = [changes.get(name, 0.0) for name in order]
    return ",".join(str(v) for v in q)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--object", "/nonexistent/thing.obj", "--mass", "1"], ["/nonexistent/thing.obj"]),
        (["--object", "teapot"], ["teapot", "wineglass"]),
        (["--object", REPO / "models/objects/sphere.obj", "--mass", "-1"], ["mass"]),
        (["--object", REPO / "models/objects/sphere.obj"], ["mass is required"]),
        (["--friction", "-0.1"], ["friction", "-0.1"]),
        (["--friction", "nan"], ["friction"]),
        (["--start", start_values(base_x=float("nan"))], ["--start", "not finite"]),
        (["--start", "1,2,3"], ["--start", "17"]),
        (["--start", start_values(a_medial_joint=3.0)], ["joint limits", "a_medial_joint"]),
        (["--start", "/nonexistent/start.json"], ["/nonexistent/start.json", "not found"]),
        (["--object-pose", "nan", "0", "0", "0", "0", "0"], ["--object-pose"]),
        (["--robot", "/nonexistent/robot.urdf"], ["/nonexistent/robot.urdf"]),
        (["--max-iters", "0"], ["--max-iters"]),
        (["--time-limit", "-1"], ["--time-limit"]),
        (["--cloud-res", "0"], ["--cloud-res"]),
        (["--oracle", "XYZ"], ["--oracle", "XYZ"]),
        (["--restarts", "-1"], ["--restarts", "-1"]),
    ],
)
def test_bad_input_exits_2_with_one_line(cli, argv, words):
    """Each kind of bad input gives exit 2 and a single stderr line that names what was wrong."""
    code, _, err = cli(*COARSE, *argv)  # coarse geometry first: a case's own value comes later and wins
    assert_clean_error(code, err, *words)


@pytest.mark.parametrize(
    "content", ['{"q": {"a_medial_joint": "abc"}}', '{"q": ["a", 1]}', "[1, 2", '{"q": 5}']
)
def test_bad_start_file_exits_2(cli, tmp_path, content):
    """A start file that is not JSON, or whose values are not numbers, is bad input (exit 2), not a crash."""
    path = tmp_path / "start.json"
    path.write_text(content)
    code, _, err = cli("--start", path, *COARSE)
    assert_clean_error(code, err, str(path))


def test_unwritable_json_path_exits_2(cli):
    """A --json path that cannot be created is reported as bad input before the solve."""
    code, out, err = cli("--max-iters", "1", "--json", "/etc/passwd/out.json", *COARSE)
    assert_clean_error(code, err, "--json", "/etc/passwd/out.json")
    assert "status" not in out  # no solve ran


def test_not_converged_exits_1_and_writes_the_best_iterate(cli, tmp_path):
    """--max-iters 1 ends unconverged with exit 1, still printing the summary and writing the JSON."""
    out_json = tmp_path / "one.json"
    code, out, _ = cli("--max-iters", "1", "--json", out_json, *COARSE)
    assert code == 1
    assert "max_iterations" in out and "contacts" in out
    data = json.loads(out_json.read_text())
    assert data["status"] == "max_iterations" and data["iterations"] == 1
    assert len(data["q_vector"]) == N_Q and not data["metrics"]["success"]


def test_converged_exits_0(cli, tmp_path):
    """The wine glass from the close start (paper resolution) passes the success test: exit 0
    (--no-hold-check: the exit code is tested here, the hold in test_hold_default_cli.py)."""
    out_json = tmp_path / "glass.json"
    code, out, _ = cli("--object", "wineglass", "--start", "close", "--no-hold-check", "--json", out_json)
    data = json.loads(out_json.read_text())
    assert code == 0, data["reason"]
    assert data["status"] == "converged" and data["metrics"]["success"]
    assert out.startswith("status      converged")


def test_time_limit_is_honoured(cli, tmp_path):
    """--time-limit 0.5 stops with status time_limit soon after, writing the best iterate (exit 1)."""
    out_json = tmp_path / "limited.json"
    code, _, _ = cli("--object", "bowl", "--start", "far", "--time-limit", "0.5", "--json", out_json, *COARSE)
    data = json.loads(out_json.read_text())
    assert code == 1
    assert data["status"] == "time_limit"
    assert data["time_s"] < 0.5 + 5.0  # at most one MPCC solve past the limit
    assert data["settings"]["sipcc"]["termination"]["time_limit_s"] == 0.5
    assert len(data["q_vector"]) == N_Q and all(np.isfinite(data["q_vector"]))


def test_object_out_of_reach_is_not_converged(cli, tmp_path):
    """An object 100 m from the start cannot be reached in 20 iterations: not converged, exit 1."""
    start = tmp_path / "start.json"
    code, _, _ = cli("--object", "sphere", "--max-iters", "1", "--json", start, *COARSE)
    out_json = tmp_path / "away.json"
    code, _, _ = cli(
        "--object",
        "sphere",
        "--start",
        start,
        "--object-pose",
        "100",
        "0",
        "0",
        "0",
        "0",
        "0",
        "--max-iters",
        "20",
        "--json",
        out_json,
        *COARSE,
    )
    data = json.loads(out_json.read_text())
    assert code == 1 and data["status"] == "max_iterations"
    assert not data["contacts"]
    assert data["metrics"]["balance_residual"] == pytest.approx(9.8)  # the whole weight unbalanced


def test_frictionless_sphere_ends(cli, tmp_path):
    """With friction 0 the run ends by itself; if it claims success, every force is purely normal."""
    out_json = tmp_path / "mu0.json"
    code, _, _ = cli(
        "--object", "sphere", "--friction", "0", "--max-iters", "30", "--no-hold-check", "--json", out_json,
        *COARSE
    )
    data = json.loads(out_json.read_text())
    assert data["friction"] == 0.0
    assert code == (0 if data["status"] == "converged" and data["metrics"]["success"] else 1)
    for c in data["contacts"]:
        f, n = np.array(c["force_W"]), np.array(c["normal_W"])
        assert np.linalg.norm(f - (f @ n) * n) <= 1e-9 * max(1.0, np.linalg.norm(f))


def test_shell_sees_exit_2_and_no_traceback(grasp_cache):
    """Run as a program, a missing mesh exits 2 with one stderr line and no traceback."""
    env = {**os.environ, "SIPCC_DRAKE_CACHE": str(grasp_cache)}
    proc = subprocess.run(
        [sys.executable, "-m", "apps.sipcc_grasp", "--object", "/nonexistent/m.obj", "--mass", "1"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("sipcc-grasp: error:") and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_shell_sees_exit_1_when_not_converged(grasp_cache, tmp_path):
    """Run as a program, --max-iters 1 exits 1 and the JSON it writes is strict JSON."""
    env = {**os.environ, "SIPCC_DRAKE_CACHE": str(grasp_cache)}
    out_json = tmp_path / "r.json"
    proc = subprocess.run(
        [sys.executable, "-m", "apps.sipcc_grasp", "--max-iters", "1", "--json", str(out_json), *COARSE],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1, proc.stderr
    json.loads(out_json.read_text(), parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))


def test_reader_closing_stdout_loses_no_result(grasp_cache, tmp_path):
    """Piped into a reader that stops after one line (`| head -1`), the run still writes its JSON,
    keeps its exit code and prints no traceback."""
    env = {**os.environ, "SIPCC_DRAKE_CACHE": str(grasp_cache)}
    out_json = tmp_path / "piped.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "apps.sipcc_grasp", "--max-iters", "1", "--json", str(out_json), *COARSE],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    proc.stdout.readline()
    proc.stdout.close()  # the reader goes away before the summary is through
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "Traceback" not in err, err
    assert json.loads(out_json.read_text())["status"] == "max_iterations"


def test_no_guards_turns_the_guard_points_off(cli, tmp_path):
    """On the thin-walled wine glass the MPCCs carry guard points by default and none with
    --no-guards; the JSON records both the setting and the object's wall thickness."""
    counts = {}
    for flag in ((), ("--no-guards",)):
        out_json = tmp_path / f"glass{len(flag)}.json"
        cli("--object", "wineglass", "--max-iters", "2", "--restarts", "0", "--json", out_json,
            *flag, *COARSE)
        data = json.loads(out_json.read_text())
        assert data["object"]["wall_thickness"] < 5e-3
        assert data["settings"]["sipcc"]["guards"]["enabled"] is (not flag)
        counts[bool(flag)] = [h["n_guards"] for h in data["history"]]
    assert sum(counts[False]) > 0 and sum(counts[True]) == 0


def test_a_very_light_object_is_not_held_by_nothing(cli, tmp_path):
    """0.5 g weighs less than the paper's balance tolerance; the run must not call the untouched
    start converged: converged means at least one loaded contact, and the checker agrees."""
    out_json = tmp_path / "light.json"
    code, _, _ = cli("--object", "sphere", "--mass", "0.0005", "--max-iters", "12", "--restarts", "0",
                     "--no-hold-check", "--json", out_json, *COARSE)
    data = json.loads(out_json.read_text())
    assert data["metrics"]["conditions"]["loaded_contacts_missing"]["limit"] == 0.5
    if data["status"] == "converged":
        assert code == 0 and data["iterations"] > 1
        assert data["metrics"]["n_loaded_contacts"] >= 1
        from conftest import load_checker

        report = load_checker()(data)
        assert report.passed, report.failures
    else:
        assert code == 1
        assert not data["metrics"]["success"]
