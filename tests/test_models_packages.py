"""Tests of package URI resolution (sipcc_drake.models.packages) through resolve_robot."""

from __future__ import annotations

from pathlib import Path

import pytest
import trimesh

from sipcc_drake.errors import InputError, ModelError, UnresolvedPackageError
from sipcc_drake.models import resolve_robot
from sipcc_drake.models.packages import PackageResolver, parse_package_path

URDF = """<?xml version="1.0"?>
<robot name="{name}">
  <link name="palm">
    <inertial><mass value="0.1"/>
      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="{uri}"/></geometry></collision>
  </link>
</robot>
"""


def _package(root: Path, folder: str, xml_name: str | None = None) -> Path:
    """A package folder with meshes/cube.obj (and a package.xml named xml_name if given)."""
    pkg = root / folder
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "urdf").mkdir()
    trimesh.creation.box(extents=[0.02, 0.02, 0.02]).export(pkg / "meshes" / "cube.obj")
    if xml_name:
        (pkg / "package.xml").write_text(f"<package format='3'><name>{xml_name}</name></package>")
    return pkg


def _urdf(path: Path, uri: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(URDF.format(name="r", uri=uri))
    return path


def _mesh_uri_in_copy(robot) -> str:
    text = Path(robot.drake_path).read_text()
    return text.split('filename="', 1)[1].split('"', 1)[0]


def test_package_path_argument_resolves_uri(tmp_path):
    """package://NAME/... resolves through a NAME=DIR given by the caller; the file is not edited."""
    pkg = _package(tmp_path, "somewhere")
    urdf = _urdf(tmp_path / "elsewhere" / "r.urdf", "package://my_hand/meshes/cube.obj")
    before = urdf.read_bytes()
    robot = resolve_robot(urdf, package_paths=[f"my_hand={pkg}"])
    assert _mesh_uri_in_copy(robot) == str((pkg / "meshes" / "cube.obj").resolve())
    assert robot.parse_path is not None and robot.parse_path != robot.description_path
    assert urdf.read_bytes() == before


def test_triple_slash_and_installed_layout(tmp_path):
    """package:///NAME/... and a share/NAME layout above the URDF resolve with no argument."""
    share = tmp_path / "share"
    pkg = _package(share, "example-data", xml_name="another_name")
    urdf = _urdf(pkg / "robots" / "r.urdf", "package:///example-data/meshes/cube.obj")
    robot = resolve_robot(urdf)
    assert _mesh_uri_in_copy(robot) == str((pkg / "meshes" / "cube.obj").resolve())


def test_package_xml_above_the_urdf(tmp_path):
    """A package.xml in a folder above the URDF maps its <name> to that folder."""
    pkg = _package(tmp_path, "folder_with_other_name", xml_name="described")
    urdf = _urdf(pkg / "urdf" / "r.urdf", "package://described/meshes/cube.obj")
    assert _mesh_uri_in_copy(resolve_robot(urdf)) == str((pkg / "meshes" / "cube.obj").resolve())


def test_ros_package_path(tmp_path, monkeypatch):
    """A package on ROS_PACKAGE_PATH (a folder holding it, or found by its package.xml) resolves."""
    _package(tmp_path / "ws", "pkg_dir", xml_name="ros_pkg")
    urdf = _urdf(tmp_path / "lone" / "r.urdf", "package://ros_pkg/meshes/cube.obj")
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws"))
    robot = resolve_robot(urdf)
    assert _mesh_uri_in_copy(robot) == str((tmp_path / "ws" / "pkg_dir" / "meshes" / "cube.obj").resolve())


def test_unresolvable_package_names_package_and_paths(tmp_path, monkeypatch):
    """A package found nowhere is an InputError naming the package and every place searched."""
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ros"))
    urdf = _urdf(tmp_path / "a" / "r.urdf", "package://missing_pkg/meshes/cube.obj")
    with pytest.raises(UnresolvedPackageError) as info:
        resolve_robot(urdf, package_paths={"other": str(tmp_path)})
    message = str(info.value)
    assert isinstance(info.value, InputError) and isinstance(info.value, ModelError)
    assert "'missing_pkg'" in message and "--package-path" in message
    assert f"other={tmp_path}" in message and str(tmp_path / "ros") in message


def test_missing_file_in_a_found_package(tmp_path):
    """A URI whose package exists but whose file does not: ModelError naming the URI and the path."""
    pkg = _package(tmp_path, "p")
    urdf = _urdf(tmp_path / "r.urdf", "package://p/meshes/nope.obj")
    with pytest.raises(ModelError, match="nope.obj.*does not exist"):
        resolve_robot(urdf, package_paths=[f"p={pkg}"])


@pytest.mark.parametrize("text", ["noequals", "=dir", "name=", "a/b=/tmp"])
def test_bad_package_path_text(text):
    """--package-path text that is not NAME=DIR is refused naming what is accepted."""
    with pytest.raises(InputError, match="NAME=DIR"):
        parse_package_path(text)


def test_package_path_to_a_missing_folder(tmp_path):
    """--package-path naming a folder that does not exist is refused naming it."""
    with pytest.raises(InputError, match="is not a folder"):
        parse_package_path(f"x={tmp_path / 'absent'}")


def test_relative_and_file_uris(tmp_path):
    """Relative paths resolve against the URDF's folder, file:// URIs as absolute paths."""
    pkg = _package(tmp_path, "p")
    resolver = PackageResolver(pkg / "urdf" / "r.urdf")
    cube = (pkg / "meshes" / "cube.obj").resolve()
    assert resolver.resolve("../meshes/cube.obj") == cube
    assert resolver.resolve(f"file://{cube}") == cube
    with pytest.raises(ModelError, match="unsupported scheme"):
        resolver.resolve("http://example.com/cube.obj")
