"""The five hands of example-robot-data load unmodified up to their contact geometry (link SDFs).

Each is given as the package installed it (its own URDF, package:// URIs, STL and COLLADA
meshes, primitives, open meshes, bad mimic tags), with no package path and no edit; a hand
inside a whole robot names its links as the contact links. Coarse grids keep it fast.
"""

from __future__ import annotations

import numpy as np
import pytest
from example_robots import HANDS, hand_links, hand_urdf, requires_example_robot_data
from pydrake.math import RigidTransform

from sipcc_drake.grasp.settings import DiscretizationSettings, GraspSettings
from sipcc_drake.grasp.setup import build_grasp_setup
from sipcc_drake.models import resolve_object, resolve_robot

COARSE = GraspSettings(discretization=DiscretizationSettings(cloud_res=5e-3, sdf_res=4e-3))


@requires_example_robot_data
@pytest.mark.parametrize("hand", sorted(HANDS))
def test_hand_loads_to_its_link_sdfs(hand):
    """Every collision geometry of the hand's links becomes a contact link with a built SDF."""
    urdf = hand_urdf(hand)
    before = urdf.read_bytes()
    names = hand_links(hand)
    robot = resolve_robot(urdf)
    setup = build_grasp_setup(robot, resolve_object("sphere"), RigidTransform([0.0, 0.0, 0.5]), COARSE,
                              contact_link_names=names)
    assert urdf.read_bytes() == before  # never modified
    assert set(setup.link_names) == set(names)
    assert len(setup.sdfs) == setup.num_links >= len(names)
    for sdf, resolution in zip(setup.sdfs, setup.sdf_resolutions):
        assert sdf.spacing == pytest.approx(resolution) and resolution >= 4e-3
        assert np.min(sdf.values) < 0.0 < np.max(sdf.values)  # a closed mesh: an inside and an outside


@requires_example_robot_data
def test_allegro_primitives_are_its_contact_geometry():
    """Allegro's collision geometry is boxes and spheres only: all 21 become contact links."""
    robot = resolve_robot(hand_urdf("allegro"))
    setup = build_grasp_setup(robot, resolve_object("sphere"), RigidTransform([0.0, 0.0, 0.5]), COARSE)
    assert setup.num_links == 21
    assert {body.name() for body in setup.distance.bodies} == set(hand_links("allegro"))
