"""Which robot link pairs are exempt from self-collision: declared ones and those touching at rest.

A real hand's links often touch where they meet (a finger's base inside the palm's mesh, two
neighbours' meshes overlapping beyond their joint) in every posture: a self-collision bound on
such a pair can never hold. Pairs that touch (signed distance at most TOUCH_MARGIN) in the open
and default postures are found here (``touching_pairs``) and, with the pairs a hand description
declares, filtered out of the scene graph (``ignore_pairs``): the MPCC's self-collision bound,
the success test and tests/grasp_checker.py (through the result's
``self_collision_filtered_pairs``) then skip them; every other pair is kept.

Pairs are of body names of the robot; SceneGraph's own filters (bodies joined by a joint, welded
bodies) are not reported again.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

from sipcc_drake.errors import ModelError

logger = logging.getLogger(__name__)

#: Pairs closer than this, m, in a rest posture count as touching (a millimetre of slack: a pair
#: that near at rest cannot keep a positive distance while the fingers close).
TOUCH_MARGIN = 1e-3


def _robot_geometries(scene) -> dict[str, list]:
    """Body name -> its collision geometry ids, for the robot's bodies that have any."""
    plant = scene.plant
    out = {}
    for index in plant.GetBodyIndices(scene.robot_instance):
        body = plant.get_body(index)
        ids = plant.GetCollisionGeometriesForBody(body)
        if ids:
            out[body.name()] = list(ids)
    return out


def touching_pairs(scene, postures: Iterable[np.ndarray],
                   margin: float = TOUCH_MARGIN) -> list[tuple[str, str]]:
    """Sorted (a, b) body-name pairs of the robot whose collision geometries come within
    ``margin`` (m) of each other in any of the postures (q vectors), not already filtered."""
    plant, scene_graph = scene.plant, scene.scene_graph
    inspector = scene_graph.model_inspector()
    owner = {}
    for name, ids in _robot_geometries(scene).items():
        for geometry in ids:
            owner[geometry] = name
    context = scene.diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    sg_context = scene_graph.GetMyContextFromRoot(context)
    found: set[tuple[str, str]] = set()
    for q in postures:
        plant.SetPositions(plant_context, np.asarray(q, dtype=float))
        query = scene_graph.get_query_output_port().Eval(sg_context)
        try:
            pairs = query.ComputeSignedDistancePairwiseClosestPoints(margin)
        except RuntimeError as e:  # a shape pair SceneGraph cannot measure
            raise ModelError(f"robot {scene.robot.name!r}: self-collision distances could not be computed "
                             f"({e})") from e
        for pair in pairs:
            a, b = owner.get(pair.id_A), owner.get(pair.id_B)
            if a is None or b is None or a == b or inspector.CollisionFiltered(pair.id_A, pair.id_B):
                continue
            found.add(tuple(sorted((a, b))))
    return sorted(found)


def ignore_pairs(scene, pairs: Sequence[tuple[str, str]]) -> None:
    """Filter the collision of each (a, b) pair of robot body names out of the scene graph.

    Call before any context of the scene's diagram is created that should see it. ModelError for
    a name that is not a robot body with collision geometry.
    """
    geometries = _robot_geometries(scene)
    manager = scene.scene_graph.collision_filter_manager()
    for a, b in pairs:
        for name in (a, b):
            if name not in geometries:
                raise ModelError(f"self-collision pair ({a!r}, {b!r}): {name!r} is not a link of robot "
                                 f"{scene.robot.name!r} with collision geometry; those are: "
                                 f"{sorted(geometries)}")
        manager.Apply(CollisionFilterDeclaration().ExcludeBetween(
            GeometrySet(geometries[a]), GeometrySet(geometries[b])))
    if pairs:
        logger.info("self-collision ignored for %d pairs: %s", len(pairs), list(pairs))
