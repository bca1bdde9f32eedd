"""Robots whose visual meshes are STL are drawn (their OBJ copies from the description intake)."""

from __future__ import annotations

import sys
from pathlib import Path

import trimesh
from pydrake.geometry import Meshcat

from sipcc_drake.models import build_scene, resolve_object, resolve_robot
from sipcc_drake.viz import GraspViewer

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for its helper modules
from example_robots import hand_urdf, requires_example_robot_data  # noqa: E402

INERTIAL = ('<inertial><mass value="0.1"/>'
            '<inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>')


def test_stl_visual_is_drawn(tmp_path):
    """A link whose only visual is an STL file gets a Meshcat object of its own."""
    trimesh.creation.box(extents=[0.03, 0.02, 0.01]).export(tmp_path / "palm.stl")
    (tmp_path / "r.urdf").write_text(
        f'<robot name="r"><link name="palm">{INERTIAL}<visual><geometry><mesh filename="palm.stl"/>'
        '</geometry></visual><collision><geometry><box size="0.03 0.02 0.01"/></geometry></collision>'
        "</link></robot>")
    scene = build_scene(resolve_robot(tmp_path / "r.urdf"), resolve_object("sphere"))
    meshcat = Meshcat()
    GraspViewer(scene, meshcat=meshcat)
    assert meshcat.HasPath("/sipcc/robot/palm/0")


@requires_example_robot_data
def test_allegro_is_drawn():
    """Allegro (STL visuals only) is drawn body by body."""
    scene = build_scene(resolve_robot(hand_urdf("allegro")), resolve_object("sphere"))
    meshcat = Meshcat()
    GraspViewer(scene, meshcat=meshcat)
    for body in ("palm_link", "link_3.0_tip", "link_15.0_tip"):
        assert meshcat.HasPath(f"/sipcc/robot/{body}/0"), body
