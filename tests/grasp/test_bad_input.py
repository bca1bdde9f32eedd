"""Bad input to the apps (sipcc-grasp, table1, sipcc-view): exit 2 and one line naming the flag or file.

Each case of issue 12 part 3 with the sphere and the gripper: malformed files that used to end in
a traceback, messages that blamed the wrong thing (a module, a file the user did not give, an
argument the command line cannot pass), and nonsense that used to be accepted silently. Most
run main() in this process on 3 mm geometry; three go through a real subprocess.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from grasp_paths import REPO

from apps import sipcc_grasp, sipcc_view, table1
from sipcc_drake.errors import InputError, MeshError
from sipcc_drake.geometry.mesh_io import load_mesh
from sipcc_drake.models import resolve_object

COARSE = ["--cloud-res", "3e-3", "--sdf-res", "3e-3", "--max-iters", "1", "--restarts", "0"]
SPHERE_MESH = REPO / "models/objects/sphere.obj"
GRIPPER = REPO / "models/gripper/gripper.urdf"
Q_NAMES = [
    "base_roll", "base_pitch", "base_yaw", "base_x", "base_y", "base_z",
    "a_proximal_joint", "a_medial_joint", "a_distal_joint", "scissor_b",
    "b_proximal_joint", "b_medial_joint", "b_distal_joint", "scissor_c",
    "c_proximal_joint", "c_medial_joint", "c_distal_joint",
]
LATIN1 = b'{"q": "caf\xe9"}'  # not UTF-8
TETRAHEDRON = "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\n"
INERTIAL = ('<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>'
            "</inertial>")


@pytest.fixture
def run_app(grasp_cache, monkeypatch, capsys):
    """Run an app's main(argv) in this process with the session's cache: (exit code, stderr)."""
    monkeypatch.setenv("SIPCC_DRAKE_CACHE", str(grasp_cache))

    def run(app, *argv):
        try:
            code = app.main([str(a) for a in argv])
        except SystemExit as e:  # argparse errors
            code = e.code
        return code, capsys.readouterr().err

    return run


def assert_one_line(code, err, *words, absent=()):
    """Exit 2, stderr one line (no traceback, no warning) holding every word and none of absent."""
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0], err
    assert all(w.lower() in lines[0].lower() for w in words), lines[0]
    assert not any(w.lower() in lines[0].lower() for w in absent), lines[0]


def _write(path, content):
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def _start_file(tmp_path, **changes):
    """A start JSON shaped as a sipcc-grasp result of the gripper, with fields changed."""
    data = {"robot": {"name": "gripper", "urdf": str(GRIPPER)}, "q_names": list(Q_NAMES),
            "q_vector": [0.0] * len(Q_NAMES), **changes}
    return _write(tmp_path / "start.json", json.dumps(data))


CLOSED_TETRAHEDRON_FACES = "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"
ROBOT_JOINTED_TO_WORLD = (f'<robot name="r"><link name="world"/><link name="a">{INERTIAL}</link>'
                          '<joint name="j" type="fixed"><parent link="world"/><child link="a"/></joint>'
                          "</robot>")
OTHER_ROBOT_START = json.dumps({"robot": {"name": "hand2", "urdf": "/x/hand2.urdf"}, "q_names": Q_NAMES,
                                "q_vector": [0.0] * 17})
OTHER_NAMES_START = json.dumps({"robot": {"name": "gripper"}, "q_vector": [0.0] * 17,
                                "q_names": [n.replace("joint", "j") for n in Q_NAMES]})
GARBAGE = b"\x00\x01garbage\xff\xfe" * 50
BARE = ["--mass", "1"]  # a bare mesh needs a mass

# name -> (files to write {name: content}, argv with {dir} for tmp_path, words, words absent)
GRASP_CASES = {
    "start not UTF-8": (
        {"s.json": LATIN1}, ["--start", "{dir}/s.json"], ["{dir}/s.json", "UTF-8"], []),
    "object sidecar not UTF-8": (
        {"o.json": LATIN1}, ["--object", "{dir}/o.json"], ["{dir}/o.json", "UTF-8"], []),
    "object sidecar a number": (
        {"o.json": "5"}, ["--object", "{dir}/o.json"], ["{dir}/o.json", "JSON object", "a number"], []),
    "start a directory": (
        {}, ["--start", "{dir}"], ["{dir}", "directory"], []),
    "garbage obj": (
        {"g.obj": GARBAGE}, ["--object", "{dir}/g.obj", *BARE],
        ["{dir}/g.obj", "not a readable OBJ mesh"], ["charset", "module"]),
    "garbage stl": (
        {"g.stl": GARBAGE}, ["--object", "{dir}/g.stl", *BARE],
        ["{dir}/g.stl", "not a readable STL mesh"], ["charset", "module"]),
    "text without triangles": (
        {"t.obj": "hello\n"}, ["--object", "{dir}/t.obj", *BARE],
        ["{dir}/t.obj", "not a readable OBJ mesh", "no triangles"], []),
    "NaN vertex": (
        {"n.obj": TETRAHEDRON.replace("0.05\n", "nan\n") + CLOSED_TETRAHEDRON_FACES},
        ["--object", "{dir}/n.obj", *BARE], ["{dir}/n.obj", "non-finite"], ["watertight"]),
    "open mesh": (
        {"h.obj": TETRAHEDRON + "f 1 3 2\nf 1 2 4\nf 2 3 4\n"}, ["--object", "{dir}/h.obj", *BARE],
        ["{dir}/h.obj", "not watertight", "repaired file"], ["require_watertight"]),
    "robot without links": (
        {"r.urdf": '<robot name="r"></robot>'}, ["--robot", "{dir}/r.urdf", "--start", "0"],
        ["{dir}/r.urdf", "no links"], ["floating_base"]),
    "robot jointed to world": (
        {"r.urdf": ROBOT_JOINTED_TO_WORLD}, ["--robot", "{dir}/r.urdf", "--start", "0"],
        ["{dir}/r.urdf", "world", "remove that joint"], ["floating_base"]),
    "robot without collision meshes": (
        {"r.urdf": f'<robot name="r"><link name="a">{INERTIAL}</link></robot>'},
        ["--robot", "{dir}/r.urdf", "--start", "0,0,0,0,0,0"],
        ["{dir}/r.urdf", "no collision mesh"], ["RobotObjectDistance"]),
    "start of another robot": (
        {"s.json": OTHER_ROBOT_START}, ["--start", "{dir}/s.json"],
        ["{dir}/s.json", "'hand2'", "'gripper'"], []),
    "start with other q_names": (
        {"s.json": OTHER_NAMES_START}, ["--start", "{dir}/s.json"],
        ["{dir}/s.json", "q_names", "'a_proximal_j'", "'a_proximal_joint'"], []),
}


@pytest.mark.parametrize("name", list(GRASP_CASES))
def test_bad_file_names_the_file(run_app, tmp_path, name):
    """A malformed file given to sipcc-grasp ends in exit 2 and one line naming it and its fault.

    Never a traceback, nor a cause the user cannot act on.
    """
    files, argv, words, absent = GRASP_CASES[name]
    for file_name, content in files.items():
        _write(tmp_path / file_name, content)
    code, err = run_app(sipcc_grasp, *COARSE, *(a.format(dir=tmp_path) for a in argv))
    assert_one_line(code, err, *(w.format(dir=tmp_path) for w in words), absent=absent)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--mass", "-1"], ["--mass", "-1", "> 0"]),
        (["--mass", "0"], ["--mass", "> 0"]),
        (["--mass", "inf"], ["--mass", "finite"]),
        (["--mass", "nan"], ["--mass", "finite"]),
        (["--object", SPHERE_MESH], ["--mass is required", "sphere.obj"]),
        (["--friction", "inf"], ["--friction", ">= 0"]),
        (["--friction", "-1"], ["--friction", ">= 0"]),
        (["--com", "nan", "0", "0"], ["--com", "finite"]),
        (["--com", "5", "5", "5"], ["--com", "bounding box", "[-0.063, 0.063]"]),
        (["--object-pose", "1e300", "0", "0", "0", "0", "0"], ["--object-pose", "100 m"]),
        (["--object-pose", "0", "0", "0", "1e300", "0", "0"], ["--object-pose", "2*pi"]),
        (["--object-pose", "100.1", "0", "0", "0", "0", "0"], ["--object-pose", "100 m"]),
        (["--cloud-res", "0"], ["--cloud-res", "> 0"]),
        (["--cloud-res", "nan"], ["--cloud-res", "finite"]),
        (["--cloud-res", "inf"], ["--cloud-res", "finite"]),
        (["--sdf-res", "-1"], ["--sdf-res", "> 0"]),
        (["--max-iters", "-5"], ["--max-iters", ">= 1"]),
        (["--time-limit", "0"], ["--time-limit", "> 0"]),
        (["--time-limit", "nan"], ["--time-limit", "finite"]),
        (["--time-limit", "inf"], ["--time-limit", "finite"]),
        (["--start", "abc"], ["--start", "'abc'", "close, far"]),
    ],
)
def test_bad_value_names_the_flag(run_app, argv, words):
    """A value outside what is accepted is blamed on the flag that gave it, saying what is accepted.

    Not on the object's file, nor on a library field such as cloud_res; and the check comes
    before the value could overflow (no RuntimeWarning).
    """
    code, err = run_app(sipcc_grasp, *COARSE, *argv)
    assert_one_line(code, err, *words, absent=["sphere.json", "cloud_res", "sdf_res", "Warning"])


def test_a_start_file_of_the_same_robot_is_accepted(run_app, tmp_path):
    """A start file whose robot and q_names are the gripper's is used (the run goes on to exit 1)."""
    code, err = run_app(sipcc_grasp, *COARSE, "--start", _start_file(tmp_path))
    assert code == 1, err


def test_com_just_inside_the_box_margin_is_accepted():
    """A centre of mass on the bounding box, or within 1 % of its size outside, is accepted.

    Beyond, the library's error carries the field com, so that an app can name its own flag.
    """
    for com in ([0.0, 0.0, 0.063], [0.064, 0.0, 0.0]):
        np.testing.assert_allclose(resolve_object("sphere", com=com).com_O, com, atol=0)
    with pytest.raises(InputError) as info:
        resolve_object("sphere", com=[0.0, 0.0, 0.07])
    assert info.value.field == "com"
    assert info.value.named("--com").startswith("--com (0, 0, 0.07) m lies outside")


def test_a_bad_value_read_from_a_file_names_the_file(tmp_path):
    """A mass that is wrong in an object sidecar names the sidecar (the user did not give --mass)."""
    sidecar = _write(tmp_path / "ball.json", json.dumps({"mesh": str(SPHERE_MESH), "mass": -2}))
    with pytest.raises(InputError) as info:
        resolve_object(sidecar)
    assert info.value.field is None and str(sidecar) in str(info.value) and "mass" in str(info.value)


def test_non_finite_vertex_is_reported_by_load_mesh(tmp_path):
    """load_mesh refuses a vertex with a NaN coordinate for what it is, not as an open mesh."""
    path = _write(tmp_path / "n.obj", TETRAHEDRON.replace("0.05\n", "inf\n") + CLOSED_TETRAHEDRON_FACES)
    with pytest.raises(MeshError, match="non-finite"):
        load_mesh(path, cache_dir=tmp_path / "cache")


ROW = {"name": "a", "robot": "gripper", "object": "sphere", "start": "close", "oracle": "LSO"}


@pytest.mark.parametrize(
    "content, words",
    [
        (LATIN1, ["UTF-8"]),
        ('{"cases": [1, "x"]}', ["row 0", "a number", "JSON object"]),
        ("[1, 2]", ["an array", "'cases'"]),
        ('{"cases": 5}', ["'cases'"]),
        (json.dumps({"cases": [{**ROW, "name": 3}]}), ["row 0", "name"]),
        (None, ["directory"]),
    ],
)
def test_table1_bad_cases_file(run_app, tmp_path, content, words):
    """table1 --cases not UTF-8, not {'cases': [objects]} or a directory: exit 2, one line naming it."""
    path = tmp_path if content is None else _write(tmp_path / "cases.json", content)
    code, err = run_app(table1, "--cases", path, "--list")
    assert_one_line(code, err, str(path), *words)


@pytest.mark.parametrize("argv", [["--max-iters", "0"], ["--time-limit", "nan"], ["--time-limit", "-1"]])
def test_table1_bad_limits_exit_2(run_app, argv):
    """table1's own --max-iters and --time-limit are checked before any case runs, naming the flag."""
    code, err = run_app(table1, *argv, "--list")
    assert_one_line(code, err, argv[0])


def _result(**object_changes):
    """The least a sipcc-view result needs: the gripper at q = 0 beside the sphere, no contacts."""
    return {"robot": {"name": "gripper", "urdf": str(GRIPPER)}, "q_names": list(Q_NAMES),
            "q_vector": [0.0] * len(Q_NAMES), "contacts": [],
            "object": {"mesh": str(SPHERE_MESH), "X_WO": np.eye(4).tolist(), "mass": 1.0, **object_changes}}


@pytest.mark.parametrize(
    "data, words",
    [
        (_result(mass="heavy"), ["object.mass", "'heavy'"]),
        (_result(mass=-1), ["object.mass", "> 0"]),
        (_result(com_W="x"), ["object.com_W", "3 finite numbers"]),
        (_result(com_W=[5, 5, 5]), ["object.com_W", "bounding box"]),
        ({**_result(), "friction": "x"}, ["friction", ">= 0"]),
        ({**_result(), "q_names": "abc"}, ["q_names", "list"]),
        ({**_result(), "metrics": "x"}, ["metrics", "JSON object"]),
        ({**_result(), "history": "x"}, ["history", "list"]),
        ({**_result(), "history": [{"k": "x"}]}, ["history[0].k"]),
        ({**_result(), "robot": {"urdf": 5}}, ["robot.urdf", "file path"]),
    ],
)
def test_view_names_the_malformed_field(run_app, tmp_path, data, words):
    """sipcc-view on a result with a malformed field: exit 2 and one line naming the field."""
    path = _write(tmp_path / "result.json", json.dumps(data))
    code, err = run_app(sipcc_view, path, "--html", tmp_path / "out.html")
    assert_one_line(code, err, *words)
    assert not (tmp_path / "out.html").exists()


def _shell(grasp_cache, module, *argv):
    env = {**os.environ, "SIPCC_DRAKE_CACHE": str(grasp_cache)}
    return subprocess.run([sys.executable, "-m", module, *map(str, argv)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=120)


def test_shell_sees_exit_2_for_a_garbage_mesh(grasp_cache, tmp_path):
    """Run as a program, sipcc-grasp on a binary garbage .obj exits 2 with one line naming it."""
    path = _write(tmp_path / "g.obj", b"\x00\xff" * 100)
    proc = _shell(grasp_cache, "apps.sipcc_grasp", "--object", path, "--mass", "1")
    assert_one_line(proc.returncode, proc.stderr, str(path), "not a readable OBJ mesh")


def test_shell_sees_exit_2_for_a_cases_file_not_utf8(grasp_cache, tmp_path):
    """Run as a program, table1 --cases on a file that is not UTF-8 exits 2 with one line."""
    path = _write(tmp_path / "cases.json", LATIN1)
    proc = _shell(grasp_cache, "apps.table1", "--cases", path, "--list")
    assert_one_line(proc.returncode, proc.stderr, str(path), "UTF-8")


def test_shell_sees_exit_2_for_a_view_of_a_string_mass(grasp_cache, tmp_path):
    """Run as a program, sipcc-view on a result whose mass is a string exits 2 with one line."""
    path = _write(tmp_path / "result.json", json.dumps(_result(mass="1 kg")))
    proc = _shell(grasp_cache, "apps.sipcc_view", path, "--html", tmp_path / "out.html")
    assert_one_line(proc.returncode, proc.stderr, str(path), "object.mass")
