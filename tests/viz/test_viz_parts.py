"""Tests of the drawing parts that need no Meshcat: merged shapes, the stroke font, frames, JSON checks."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
from viz_helpers import small_solve

import sipcc_drake.viz as viz
from sipcc_drake.errors import InputError
from sipcc_drake.sipcc.solver import SipccState
from sipcc_drake.viz.shapes import ARROW_SIDES, arrows, merge, spheres
from sipcc_drake.viz.stroke_font import GLYPHS, text_mesh, text_segments


def test_exports_import():
    """Every name sipcc_drake.viz exports exists."""
    for name in viz.__all__:
        assert getattr(viz, name) is not None, name


def test_arrow_reaches_its_tip_and_skips_short_ones():
    """An arrow's farthest vertex is tail + vector; arrows shorter than min_length are not drawn."""
    tails = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 0.0, 0.0]])
    vectors = np.array([[0.0, 0.0, 0.1], [0.05, -0.05, 0.0], [1e-6, 0.0, 0.0]])
    vertices, faces = arrows(tails, vectors, shaft_radius=0.002, min_length=1e-4)
    per_arrow = 3 * ARROW_SIDES + 2
    assert len(vertices) == 2 * per_arrow
    assert faces.max() == len(vertices) - 1 and faces.min() == 0
    for i in range(2):
        block = vertices[i * per_arrow:(i + 1) * per_arrow]
        along = (block - tails[i]) @ (vectors[i] / np.linalg.norm(vectors[i]))
        assert along.max() == pytest.approx(np.linalg.norm(vectors[i]))
        assert along.min() == pytest.approx(0.0, abs=1e-12)


def test_spheres_and_merge_offsets():
    """Merged meshes keep every vertex and shift the second mesh's face indices past the first's."""
    a = spheres(np.zeros((2, 3)), 0.01)
    b = spheres(np.ones((1, 3)), 0.02)
    vertices, faces = merge([a, b])
    assert len(vertices) == len(a[0]) + len(b[0])
    assert np.array_equal(faces[len(a[1]):], b[1] + len(a[0]))
    assert np.allclose(np.linalg.norm(vertices[len(a[0]):] - 1.0, axis=1), 0.02)


def test_stroke_font_lies_in_its_plane_and_knows_the_label_characters():
    """Text is flat in the plane through the origin spanned by right and up; label characters have glyphs."""
    for character in "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ.-+=:/":
        assert GLYPHS.get(character), character
    assert len(text_segments("   ")) == 0 and len(text_segments("~")) == 0
    origin = np.array([1.0, 2.0, 3.0])
    right, up = np.array([1.0, 1.0, 0.0]), np.array([0.0, 0.0, 2.0])
    vertices, faces = text_mesh("K 3\nGAP 1.0E-02", origin, right, up, 0.01)
    normal = np.cross([1.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    assert len(faces) > 0
    assert np.allclose((vertices - origin) @ normal, 0.0)
    assert np.ptp(vertices[:, 2]) > 0.01  # two lines: taller than one capital


def synthetic_iterate(seed: int = 0):
    """(prepared case, problem, q, Y, Z): index points on every link and random non-negative forces.

    The solver's own iterates may carry no force while it is being tuned; the drawing maths
    must hold for any Y and Z.
    """
    pc, result, _ = small_solve()
    rng = np.random.default_rng(seed)
    n = 40
    links = rng.integers(0, pc.setup.num_links, n)
    points = rng.choice(len(pc.setup.cloud_W.points), n, replace=False)
    Y = np.column_stack([links, points]).astype(float)
    Z = rng.uniform(0.0, 2.0, (n, 7))
    Z[::3, 6] = 0.0  # some points carry no normal force
    return pc, result.problem, result.q, Y, Z


def test_frame_forces_match_the_problem_wrenches():
    """A frame's normal + friction force at each index point is unit_wrenches(Y)[i, :, :3].T @ Z[i]."""
    pc, problem, q, Y, Z = synthetic_iterate()
    frame = viz.frame_from_forces(pc.setup, q, Y, Z)
    directions = problem.unit_wrenches(Y)[:, :, :3]
    expected = np.einsum("nrk,nr->nk", directions, Z)
    assert np.allclose(frame.normal_forces_W + frame.friction_forces_W, expected, atol=1e-12)
    assert np.allclose(frame.normal_forces_W, Z[:, 6:7] * directions[:, 6, :], atol=1e-12)
    assert np.array_equal(frame.carrying, Z[:, 6] > 1e-6)
    assert np.array_equal(frame.points_W, pc.setup.cloud_W.points[Y[:, 1].astype(int)])


def test_recorder_keeps_one_frame_per_outer_iteration():
    """The FrameRecorder used as callback holds one frame per outer iteration, numbered k = 0, 1, ..."""
    _, result, frames = small_solve()
    assert [f.k for f in frames] == list(range(result.sipcc.iterations))
    assert all(f.label.startswith(f"K {f.k}") for f in frames)


def test_recorder_labels_the_attempts_of_a_restarted_solve():
    """When k starts again from 0 (a fresh attempt), the frames from then on say which attempt they show."""
    pc, result, _ = small_solve(max_iters=2)
    (record,) = result.sipcc.history[-1:]
    recorder = viz.FrameRecorder(pc.setup)
    for k in (0, 1, 2, 0, 1, 0):
        state = SipccState(k=k, x=pc.q_start, Y=np.zeros((0, 2)), Z=np.zeros((0, 7)),
                           metrics=result.sipcc.metrics)
        recorder(dataclasses.replace(record, k=k), state)
    labels = [f.label.splitlines()[0] for f in recorder.frames]
    assert [lab.split("  MERIT")[0] for lab in labels] == [
        "K 0", "K 1", "K 2", "TRY 2  K 0", "TRY 2  K 1", "TRY 3  K 0"]
    assert recorder.errors == 0


def test_frame_from_json_contacts_splits_normal_and_friction():
    """From JSON contacts, the normal part is -normal_force * normal_W and the parts add up to force_W."""
    pc, _, q, Y, Z = synthetic_iterate(1)
    frame = viz.frame_from_forces(pc.setup, q, Y, Z)
    normals = pc.setup.cloud_W.normals[Y[:, 1].astype(int)]
    contacts = [{"link": "x", "point_W": p.tolist(), "normal_W": n.tolist(), "force_W": (a + b).tolist(),
                 "normal_force": float(z)}
                for p, n, a, b, z in zip(frame.points_W, normals, frame.normal_forces_W,
                                         frame.friction_forces_W, Z[:, 6])]
    again = viz.frame_from_contacts(q, contacts)
    assert np.allclose(again.normal_forces_W, frame.normal_forces_W)
    assert np.allclose(again.friction_forces_W, frame.friction_forces_W)
    assert np.array_equal(again.carrying, frame.carrying)
    assert np.allclose(np.einsum("nk,nk->n", again.friction_forces_W, normals), 0.0, atol=1e-9)
    with pytest.raises(InputError, match=r"contacts\[0\]"):
        viz.frame_from_contacts(q, [{"point_W": [0, 0, 0]}])


def test_result_json_checks_name_the_missing_field():
    """A result missing a needed field, or with a short q_vector, is rejected naming that field."""
    _, result, _ = small_solve()
    data = result.to_json()
    viz.check_result_json(data)
    broken = copy.deepcopy(data)
    del broken["object"]["mesh"]
    with pytest.raises(InputError, match="object.mesh"):
        viz.check_result_json(broken)
    broken = copy.deepcopy(data)
    broken["q_vector"] = broken["q_vector"][:-1]
    with pytest.raises(InputError, match="q_vector"):
        viz.check_result_json(broken)
    with pytest.raises(InputError, match="JSON object"):
        viz.check_result_json([1, 2])


def test_json_history_with_q_gives_one_frame_per_iteration():
    """History entries with q_vector and index_points, and q_start, each become a frame before the final."""
    pc, result, frames = small_solve()
    data = result.to_json()
    assert np.allclose(data["q_start"], pc.q_start)  # the result carries its own start and iterates
    assert len(viz.frames_from_result_json(data)) == len(data["history"]) + 2
    data["q_start"] = [float(v) for v in pc.q_start]
    for entry, frame in zip(data["history"], frames):
        entry["q_vector"] = frame.q.tolist()
        entry["index_points"] = [
            {"point_W": p.tolist(), "normal_W": (-n / max(np.linalg.norm(n), 1e-12)).tolist(),
             "force_W": (n + f).tolist(), "normal_force": float(np.linalg.norm(n))}
            for p, n, f in zip(frame.points_W, frame.normal_forces_W, frame.friction_forces_W)]
    drawn = viz.frames_from_result_json(data)
    assert [f.k for f in drawn] == [-1, *range(len(frames)), None]
    assert np.allclose(drawn[1].q, frames[0].q)
    assert np.allclose(drawn[2].normal_forces_W, frames[1].normal_forces_W)
    assert np.array_equal(drawn[2].carrying, frames[1].carrying)


def test_recorder_frames_carry_the_iterations_guard_points():
    """The state's guard points become the frame's guards_W (their cloud points) and the label counts them."""
    pc, result, _ = small_solve(max_iters=1)
    (record,) = result.sipcc.history[-1:]
    guards = np.array([[0, 5], [1, 17], [1, 40]])
    recorder = viz.FrameRecorder(pc.setup)
    recorder(record, SipccState(k=0, x=pc.q_start, Y=np.zeros((0, 2)), Z=np.zeros((0, 7)),
                                metrics=result.sipcc.metrics, guards=guards))
    recorder(record, SipccState(k=1, x=pc.q_start, Y=np.zeros((0, 2)), Z=np.zeros((0, 7)),
                                metrics=result.sipcc.metrics))
    with_guards, without = recorder.frames
    np.testing.assert_array_equal(with_guards.guards_W, pc.setup.cloud_W.points[[5, 17, 40]])
    assert "GUARDS 3" in with_guards.label
    assert without.guards_W.shape == (0, 3) and "GUARDS" not in without.label
    assert recorder.errors == 0
