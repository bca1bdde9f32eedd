"""The grasp's own success conditions (grasp/success.py): scale-aware balance, contacts on the
links' true surfaces, something held, no self-overlap; and the refinement that meets them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from grasp_paths import load_checker

from sipcc_drake.grasp.problem import GraspProblem
from sipcc_drake.grasp.settings import default_grasp_solver_settings
from sipcc_drake.grasp.solve import solve_grasp
from sipcc_drake.sipcc import evaluate_success


def _names(metrics):
    return set(metrics.failed_conditions())


def test_limits_scale_with_the_objects_weight_and_size(coarse_sphere):
    """The force limit is 1e-3 m g and the torque limit 1e-3 m g L, L the mesh's bounding-box diagonal."""
    prepared, problem = coarse_sphere
    setup = prepared.setup
    weight = setup.mass * np.linalg.norm(setup.gravity_W)
    radius = 0.5 * setup.object_size / np.sqrt(3.0)  # a sphere's box diagonal is 2 r sqrt(3)
    assert radius == pytest.approx(0.063, abs=2e-3)
    assert problem.success_test.force_limit == pytest.approx(1e-3 * weight, rel=1e-12)
    assert problem.success_test.torque_limit == pytest.approx(1e-3 * weight * setup.object_size, rel=1e-12)


def test_a_light_object_is_not_held_by_nothing(coarse_sphere):
    """With 0.5 g the start (no contact) passes the paper's balance test, but not ours:
    nothing carries force."""
    prepared, _ = coarse_sphere
    light = GraspProblem(dataclasses.replace(prepared.setup, mass=5e-4), prepared.q_start)
    term = default_grasp_solver_settings().termination
    metrics, passed = evaluate_success(light, prepared.q_start, np.zeros((0, 2)), np.zeros((0, 7)), term)
    assert metrics.balance_residual < term.balance_tolerance  # the paper's test alone would pass
    assert not passed
    assert "loaded_contacts_missing" in _names(metrics)


def test_exact_distances_agree_with_the_sdf_near_the_links(coarse_sphere):
    """Exact point distances to a link agree with its 3 mm SDF to within the grid's error within
    4 mm of the link, are negative inside, and +inf beyond the 5 mm query reach."""
    prepared, problem = coarse_sphere
    setup = prepared.setup
    q = prepared.q_start
    context = setup.plant.CreateDefaultContext()
    setup.plant.SetPositions(context, q)
    X_WG = setup.plant.EvalBodyPoseInWorld(context, setup.distance.bodies[0]).multiply(setup.distance.X_BG[0])
    sdf = setup.sdfs[0]
    rng = np.random.default_rng(0)
    p_G = rng.uniform(sdf.lower + 0.01, sdf.upper - 0.01, size=(400, 3))
    g = sdf.distance(p_G)
    exact = problem.success_test.exact_distances(q, np.zeros(len(p_G), dtype=int), X_WG.multiply(p_G.T).T)
    near = np.abs(g) < 4e-3
    assert near.sum() >= 20 and (g < 0).sum() >= 5
    np.testing.assert_allclose(exact[near], g[near], atol=1e-3)  # a 3 mm grid's trilinear error
    assert np.all(exact[g < -1e-3] < 0)
    assert np.all(np.isinf(exact[g > 6e-3]))


def test_converged_coarse_grasp_meets_every_condition_and_the_checker(coarse_sphere):
    """On 3 mm geometry, where the SDF is off by tenths of a millimetre, a converged grasp still has
    its loaded contacts within 0.2 mm of the true link surfaces: the checker agrees."""
    prepared, _ = coarse_sphere
    result = solve_grasp(prepared.setup, prepared.q_start, settings=prepared.solver_settings(max_iters=60))
    assert result.converged, result.sipcc.reason
    m = result.metrics
    assert m.success and m.paper_success
    assert all(c["passed"] for c in m.conditions.values())
    assert m.n_loaded_contacts >= 1
    assert m.max_contact_distance_m <= 2e-4
    assert m.force_residual_N <= 1e-3 * prepared.setup.mass * 9.8
    report = load_checker()(result.to_json())
    assert report.passed, report.failures
    assert report.max_contact_distance <= 2e-4


def test_refinement_moves_loaded_contacts_onto_the_true_surface(coarse_sphere):
    """GraspProblem.refine takes loaded contacts that the SDF puts on the surface but are not,
    to within the 0.2 mm of the success test, with Y and Z unchanged."""
    prepared, problem = coarse_sphere
    result = solve_grasp(prepared.setup, prepared.q_start, settings=prepared.solver_settings(max_iters=60))
    sip = result.sipcc
    x, Y, Z = sip.x, sip.index_points, sip.forces
    loaded = Z[:, problem.normal_force_index] > 1e-6
    links, points = problem.split(Y[loaded])
    p_W = prepared.setup.cloud_W.points[points]
    # push the hand 0.4 mm away along the mean contact normal: loaded contacts are then 0.4 mm off
    shifted = x.copy()
    normals = prepared.setup.cloud_W.normals[points]
    names = prepared.setup.scene.q_names()
    base = [names.index(n) for n in ("base_x", "base_y", "base_z")]
    direction = normals.mean(axis=0)
    shifted[base] += 4e-4 * direction / np.linalg.norm(direction)
    before = problem.success_test.exact_distances(shifted, links, p_W)
    assert np.max(np.abs(before)) > 2e-4
    refined = problem.refine(shifted, Y, Z)
    after = problem.success_test.exact_distances(refined, links, p_W)
    # two contacts on one rigid link cannot both be exact; the success test asks 0.2 mm
    assert np.max(np.abs(after)) <= prepared.setup.settings.success.contact_distance


def test_links_that_carry_no_force_must_stay_out_too(coarse_sphere, grasp_cache):
    """With only the palm allowed to carry force, fingers pushed into the sphere are still seen, on
    the exact geometry, about as deep as the all-links SDF puts them."""
    from sipcc_drake.grasp.setup import build_grasp_setup

    prepared, problem = coarse_sphere
    setup = prepared.setup
    palm_only = build_grasp_setup(
        setup.scene.robot, setup.scene.object, setup.scene.X_WO, setup.settings,
        cache_dir=grasp_cache, contact_link_names=["palm"],
    )
    restricted = GraspProblem(palm_only, prepared.q_start)
    names = setup.scene.q_names()
    q = prepared.q_start.copy()
    centre = setup.com_W
    context = setup.plant.CreateDefaultContext()
    setup.plant.SetPositions(context, q)
    palm = setup.plant.GetBodyByName("palm")
    towards = centre - setup.plant.EvalBodyPoseInWorld(context, palm).translation()
    base = [names.index(n) for n in ("base_x", "base_y", "base_z")]
    q[base] += 0.02 * towards / np.linalg.norm(towards)  # 2 cm closer: fingers inside the sphere
    _, g_star = problem.deepest_points(q)
    sdf_depth = dict(zip(setup.link_names, np.maximum(-g_star, 0.0)))
    exact = restricted.success_test.clearance_penetration(q)
    clear_names = [body.name() for body, _, _ in restricted.success_test._clearance]
    deep = [n for n in clear_names if sdf_depth.get(n, 0.0) > 5e-3]
    assert deep, sdf_depth
    for name in deep:
        assert exact[clear_names.index(name)] == pytest.approx(sdf_depth[name], abs=2e-3)
    assert exact.sum() > 5e-3


def test_overlapping_fingers_fail_the_self_penetration_condition(coarse_sphere):
    """The open start has no self-overlap; fingers crossed into each other (about 12 mm) fail."""
    prepared, problem = coarse_sphere
    test = problem.success_test
    assert test.self_penetration(prepared.q_start) == pytest.approx(0.0, abs=1e-9)
    q = prepared.q_start.copy()
    q[6:] = [0.51, 0.2, -0.31, -0.25, 0.45, 1.0, 0.41, -0.2, 0.21, 0.5, 0.78]  # fingers b and c crossed
    depth = test.self_penetration(q)
    assert depth > 5e-3
    figures = dataclasses.replace(test.figures(problem, prepared.q_start, np.zeros((0, 2)), np.zeros((0, 7))),
                                  self_penetration=depth)
    failed = {c.name for c in test.conditions(figures) if not c.passed}
    assert "self_penetration" in failed


def test_friction_margin_narrows_the_solvers_pyramid(coarse_sphere):
    """With friction_margin 0.3 the solver's pyramid admits 0.7 mu: a force at the full cone is refused."""
    prepared, _ = coarse_sphere
    setup = prepared.setup
    contact = dataclasses.replace(setup.settings.contact, friction_margin=0.3)
    settings = dataclasses.replace(setup.settings, contact=contact)
    narrowed = GraspProblem(dataclasses.replace(setup, settings=settings), prepared.q_start)
    A = narrowed.conic_matrix(np.zeros((1, 2), dtype=int))[0]
    z = np.zeros(narrowed.force_dim)
    z[narrowed.normal_force_index] = 1.0
    z[0] = 0.7 * setup.friction
    assert A @ z == pytest.approx(0.0, abs=1e-12)  # at the narrowed edge
    z[0] = setup.friction
    assert (A @ z).min() < 0  # the true cone's edge is outside


def test_a_hard_squeeze_must_meet_the_papers_gap_on_the_exact_distances(coarse_sphere):
    """500 N of squeeze, each contact 56 um off its link's true surface: 2.8e-2 N*m of gap passes
    the per-load limit (2e-4 m x 500 N = 0.1 N*m) but not the paper's 1e-2 on the exact distances
    (the checker's test), though the SDF's own distances may put it under 1e-2."""
    prepared, problem = coarse_sphere
    test = problem.success_test
    figures = dataclasses.replace(
        test.figures(problem, prepared.q_start, np.zeros((0, 2)), np.zeros((0, 7))),
        total_normal_force=500.0, complementarity_gap=2.8e-2,
    )
    failed = {c.name for c in test.conditions(figures) if not c.passed}
    assert failed >= {"complementarity_gap_exact"}
    assert "complementarity_gap_per_load" not in failed
    under = dataclasses.replace(figures, complementarity_gap=0.9e-2)
    assert "complementarity_gap_exact" not in {c.name for c in test.conditions(under) if not c.passed}
