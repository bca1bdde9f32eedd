"""Computed starts (close, far) from the object's geometry alone: clear of it, palm facing it."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from sipcc_drake.grasp.case import GraspCase, prepare_case

COARSE = 3e-3


def prepared(grasp_cache, obj, start, **kw):
    return prepare_case(
        GraspCase(object=obj, start=start, cloud_res=COARSE, sdf_res=COARSE, **kw), cache_dir=grasp_cache
    )


def palm_face(prep, q):
    """World position of the palm face centre and the palm's outward normal in W at q."""
    plant = prep.setup.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    X_WB = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("palm"))
    normal_W = X_WB.rotation().multiply(prep.palm.normal_B)
    return X_WB.multiply(prep.palm.face_offset * prep.palm.normal_B), normal_W, X_WB


def clearance(prep, q):
    """Least signed distance, m, of the object cloud to any contact link at q."""
    _, g = prep.setup.distance.deepest_points(q)
    return float(np.min(g))


@pytest.fixture(scope="module", params=["sphere", "wineglass", "bowl"])
def starts(request, grasp_cache):
    """The close and far starts of one built-in object (3 mm geometry)."""
    close = prepared(grasp_cache, request.param, "close")
    far = prepared(grasp_cache, request.param, "far")
    return close, far


def test_starts_do_not_penetrate(starts):
    """Neither start puts any link inside the object: every cloud point is outside every link."""
    for prep in starts:
        assert clearance(prep, prep.q_start) > 0.0


def test_far_start_is_further_than_close(starts):
    """The far start's palm face and nearest link are both further from the object than the close start's."""
    close, far = starts
    com = close.setup.com_W
    d_close = np.linalg.norm(palm_face(close, close.q_start)[0] - com)
    d_far = np.linalg.norm(palm_face(far, far.q_start)[0] - com)
    assert d_far > d_close
    assert clearance(far, far.q_start) > clearance(close, close.q_start)


def test_palm_faces_the_object(starts):
    """At both starts the palm's outward normal points at the centre of mass (within 30 degrees)."""
    for prep in starts:
        face, normal, _ = palm_face(prep, prep.q_start)
        to_com = prep.setup.com_W - face
        cosine = normal @ to_com / np.linalg.norm(to_com)
        assert cosine > np.cos(np.deg2rad(30))


def test_far_start_is_turned(starts):
    """The far start's palm is rotated against the close start's (by more than 10 degrees)."""
    close, far = starts
    R_close = palm_face(close, close.q_start)[2].rotation()
    R_far = palm_face(far, far.q_start)[2].rotation()
    angle = np.arccos(np.clip((np.trace(R_close.inverse().multiply(R_far).matrix()) - 1) / 2, -1, 1))
    assert angle > np.deg2rad(10)


def test_starts_within_joint_limits(starts):
    """Both starts lie inside the joint limits (so solve_grasp accepts them)."""
    for prep in starts:
        lower, upper = prep.setup.scene.joint_limits()
        assert np.all((lower <= prep.q_start) & (prep.q_start <= upper))


def test_start_follows_the_object_pose(grasp_cache):
    """Moving the object moves the close start's palm by the same translation."""
    here = prepared(grasp_cache, "sphere", "close")
    there = prepared(grasp_cache, "sphere", "close", object_pose=(0.1, -0.2, 0.3, 0.0, 0.0, 0.0))
    shift = palm_face(there, there.q_start)[0] - palm_face(here, here.q_start)[0]
    np.testing.assert_allclose(shift, [0.1, -0.2, 0.3], atol=1e-6)


def test_a_new_bare_mesh_gets_computed_starts(grasp_cache, tmp_path):
    """A box given as a bare OBJ with a mass gets clear, palm-facing close and far starts."""
    path = tmp_path / "box.obj"
    trimesh.creation.box(extents=(0.06, 0.08, 0.12)).export(path)
    for kind in ("close", "far"):
        prep = prepared(grasp_cache, str(path), kind, mass=0.2)
        assert clearance(prep, prep.q_start) > 0.0
        face, normal, _ = palm_face(prep, prep.q_start)
        assert normal @ (prep.setup.com_W - face) > 0
