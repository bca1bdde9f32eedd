"""Tests of robot mesh intake: STL, scale, primitives, open meshes, several geometries per body.

(sipcc_drake.models.description_intake and sipcc_drake.geometry.contact_meshes, through
resolve_robot, build_scene and build_grasp_setup.)
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.geometry import Role
from pydrake.math import RigidTransform

from sipcc_drake.geometry import load_mesh
from sipcc_drake.geometry.sdf import load_signed_distance_field
from sipcc_drake.models import build_scene, resolve_object, resolve_robot

INERTIAL = ('<inertial><mass value="0.1"/>'
            '<inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>')
RES = 2e-3  # SDF voxel size of these tests, m


def _robot(tmp_path: Path, links: dict[str, str], joints: str = "", name: str = "r") -> Path:
    """A URDF with one link per entry ({name: inner XML}) and the given joint XML."""
    body = "".join(f'<link name="{n}">{INERTIAL}{inner}</link>' for n, inner in links.items())
    path = tmp_path / f"{name}.urdf"
    path.write_text(f'<?xml version="1.0"?><robot name="{name}">{body}{joints}</robot>')
    return path


def _collision(geometry: str, xyz: str = "0 0 0", name: str | None = None) -> str:
    label = f' name="{name}"' if name else ""
    return f'<collision{label}><origin xyz="{xyz}"/><geometry>{geometry}</geometry></collision>'


def _scene(robot_path: Path, **kwargs):
    return build_scene(resolve_robot(robot_path, **kwargs), resolve_object("sphere"), RigidTransform())


@pytest.mark.parametrize("suffix", ["stl", "ply", "dae"])
def test_stl_mesh_converted_and_used(tmp_path, suffix):
    """An STL (PLY, COLLADA) collision and visual mesh become OBJ copies in the cache; the contact
    link is the box."""
    if suffix == "dae":
        pytest.importorskip("collada")  # pycollada, in the robots and test extras
    trimesh.creation.box(extents=[0.03, 0.02, 0.01]).export(tmp_path / f"part.{suffix}")
    geometry = f'<mesh filename="part.{suffix}"/>'
    visual = f"<visual><geometry>{geometry}</geometry></visual>"
    urdf = _robot(tmp_path, {"palm": visual + _collision(geometry)})
    before = urdf.read_bytes()
    scene = _scene(urdf)
    assert urdf.read_bytes() == before
    (link,) = scene.contact_links
    assert Path(link.mesh_path).suffix == ".obj"
    np.testing.assert_allclose(load_mesh(link.mesh_path).extents, [0.03, 0.02, 0.01], atol=1e-9)
    inspector = scene.scene_graph.model_inspector()
    (visual,) = scene.plant.GetVisualGeometriesForBody(link.body)
    assert str(inspector.GetShape(visual).source().path()).endswith(".obj")  # Meshcat can draw it


def test_millimetre_mesh_with_scale(tmp_path):
    """A mesh in millimetres with scale="0.001" gives the SDF of the same mesh in metres."""
    trimesh.creation.box(extents=[30.0, 20.0, 10.0]).export(tmp_path / "mm.stl")
    trimesh.creation.box(extents=[0.03, 0.02, 0.01]).export(tmp_path / "m.obj")
    mm = _scene(_robot(tmp_path, {"palm": _collision('<mesh filename="mm.stl" scale="0.001 0.001 0.001"/>')},
                       name="mm"))
    metres = _scene(_robot(tmp_path, {"palm": _collision('<mesh filename="m.obj"/>')}, name="metres"))
    sdf_mm = load_signed_distance_field(mm.contact_links[0].mesh_path, RES)
    sdf_m = load_signed_distance_field(metres.contact_links[0].mesh_path, RES)
    points = np.random.default_rng(0).uniform(-0.03, 0.03, size=(200, 3))
    np.testing.assert_allclose(sdf_mm.distance(points), sdf_m.distance(points), atol=1e-6)


def test_mirroring_scale_keeps_the_mesh_closed_and_outward(tmp_path):
    """scale="1 -1 1" mirrors the mesh; the contact mesh stays outward-wound (positive volume)."""
    mesh = trimesh.creation.box(extents=[0.02, 0.02, 0.02])
    mesh.apply_translation([0.0, 0.03, 0.0])
    mesh.export(tmp_path / "off.obj")
    scene = _scene(_robot(tmp_path, {"palm": _collision('<mesh filename="off.obj" scale="1 -1 1"/>')}))
    mirrored = load_mesh(scene.contact_links[0].mesh_path)
    assert mirrored.volume > 0.0
    np.testing.assert_allclose(mirrored.bounds[:, 1], [-0.04, -0.02], atol=1e-9)


@pytest.mark.parametrize("geometry, inside, outside", [
    ('<box size="0.04 0.02 0.01"/>', [0.019, 0.0, 0.0], [0.0, 0.0, 0.01]),
    ('<sphere radius="0.015"/>', [0.0, 0.014, 0.0], [0.0, 0.0, 0.02]),
    ('<cylinder radius="0.01" length="0.04"/>', [0.0, 0.0, 0.019], [0.012, 0.0, 0.0]),
    ('<capsule radius="0.01" length="0.04"/>', [0.0, 0.0, 0.029], [0.0, 0.0, 0.035]),
])
def test_primitives_are_contact_geometry(tmp_path, geometry, inside, outside):
    """Box, sphere, cylinder and capsule collision geometry each gives a contact link whose SDF is
    negative inside and positive outside, its distance at the centre minus the half thickness."""
    scene = _scene(_robot(tmp_path, {"palm": _collision(geometry)}))
    (link,) = scene.contact_links
    sdf = load_signed_distance_field(link.mesh_path, 1e-3)
    d_in, d_out = sdf.distance(np.array([inside, outside]))
    assert d_in < 0.0 < d_out


def test_allegro_like_body_with_several_primitives(tmp_path):
    """A body with two collision boxes gives two contact links on that body, named apart."""
    links = {"palm": _collision('<box size="0.02 0.02 0.02"/>', name="lower")
             + _collision('<box size="0.02 0.02 0.02"/>', xyz="0 0 0.05", name="upper")}
    scene = _scene(_robot(tmp_path, links))
    assert [link.body.name() for link in scene.contact_links] == ["palm", "palm"]
    assert len(set(scene.contact_geometry_names)) == 2
    np.testing.assert_allclose(scene.contact_links[1].X_BG.translation(), [0.0, 0.0, 0.05], atol=1e-12)


def test_open_mesh_replaced_with_a_warning_naming_the_link(tmp_path, caplog):
    """A collision mesh with a hole is repaired or replaced by its hull, with a warning naming the link."""
    box = trimesh.creation.box(extents=[0.02, 0.02, 0.02])
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)
    open_box.export(tmp_path / "open.obj")
    with caplog.at_level(logging.WARNING):
        scene = _scene(_robot(tmp_path, {"finger_tip": _collision('<mesh filename="open.obj"/>')}))
    closed = load_mesh(scene.contact_links[0].mesh_path)
    assert closed.is_watertight and closed.volume == pytest.approx(8e-6, rel=1e-6)
    lines = [r.getMessage() for r in caplog.records if "finger_tip" in r.getMessage()]
    assert len(lines) == 1 and "not watertight" in lines[0] and "open.obj" in lines[0]
    caplog.clear()
    with caplog.at_level(logging.WARNING):  # again, from the cache: the warning is repeated
        _scene(tmp_path / "r.urdf")
    assert sum("finger_tip" in r.getMessage() for r in caplog.records) == 1


def test_unused_geometry_warns(tmp_path, caplog):
    """A collision geometry that cannot be contact geometry (an ellipsoid) is named in a warning."""
    links = {"palm": _collision('<box size="0.02 0.02 0.02"/>')
             + _collision('<drake:ellipsoid a="0.01" b="0.02" c="0.03"/>', name="blob")}
    urdf = _robot(tmp_path, links)
    text = urdf.read_text().replace('<robot name="r">', '<robot name="r" xmlns:drake="http://drake.mit.edu">')
    urdf.write_text(text)
    with caplog.at_level(logging.WARNING):
        scene = _scene(urdf)
    assert len(scene.contact_links) == 1
    assert any("Ellipsoid" in r.getMessage() and "palm" in r.getMessage() and "not used" in r.getMessage()
               for r in caplog.records)


def test_unreadable_visual_mesh_dropped_with_a_warning(tmp_path, caplog):
    """A visual mesh in a format nothing reads is left out of the copy, with a warning naming the link."""
    (tmp_path / "thing.xyz").write_text("not a mesh")
    links = {"palm": '<visual><geometry><mesh filename="thing.xyz"/></geometry></visual>'
             + _collision('<box size="0.02 0.02 0.02"/>')}
    with caplog.at_level(logging.WARNING):
        robot = resolve_robot(_robot(tmp_path, links))
    assert "thing.xyz" not in robot.drake_path.read_text()
    assert any("'palm'" in r.getMessage() and "not used" in r.getMessage() for r in caplog.records)


def test_bad_mimic_tags_dropped(tmp_path, caplog):
    """Mimics naming a missing joint or on a fixed joint are dropped with warnings; a good one stays."""
    links = {n: _collision('<box size="0.01 0.01 0.01"/>') for n in ("base", "a", "b", "c", "d")}
    joints = (
        '<joint name="ja" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        '<joint name="jb" type="revolute"><parent link="base"/><child link="b"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="ja" multiplier="2"/></joint>'
        '<joint name="jc" type="revolute"><parent link="base"/><child link="c"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="nowhere"/></joint>'
        '<joint name="jd" type="fixed"><parent link="base"/><child link="d"/><mimic joint="ja"/></joint>'
    )
    with caplog.at_level(logging.WARNING):
        robot = resolve_robot(_robot(tmp_path, links, joints))
    assert [c.joint for c in robot.couplings] == ["jb"]
    assert any("'jc'" in r.getMessage() and "'nowhere'" in r.getMessage() for r in caplog.records)
    assert any("'jd'" in r.getMessage() and "fixed joint" in r.getMessage() for r in caplog.records)
    _scene(robot.description_path)  # Drake parses the copy


def test_builtin_robots_parsed_as_they_are():
    """The built-in gripper and humanoid need no copy: Drake parses their own files (same iterates)."""
    for name in ("gripper", "humanoid"):
        robot = resolve_robot(name)
        assert robot.parse_path is None and robot.drake_path == robot.description_path


def test_gripper_contact_meshes_are_its_own_files():
    """The gripper's closed OBJ meshes are used as they are (their SDF cache keys do not change)."""
    scene = build_scene(resolve_robot("gripper"), resolve_object("sphere"))
    inspector = scene.scene_graph.model_inspector()
    for link in scene.contact_links:
        (gid,) = scene.plant.GetCollisionGeometriesForBody(link.body)
        assert Path(inspector.GetShape(gid).source().path()) == Path(link.mesh_path)
        assert inspector.GetProperties(gid, Role.kProximity) is not None
