"""GraspProblem (sipcc_drake.grasp.problem): balance aggregate, constraint and its Jacobian, objective."""

from __future__ import annotations

import numpy as np
import pytest
from tolerances import VALUE_ATOL

from sipcc_drake.grasp.friction import force_directions

G = 9.8


def index_points_near_links(problem, q, distance=0.01, per_link=6, seed=0):
    """(N, 2) index rows: up to per_link cloud points within `distance` of each link at q."""
    rng = np.random.default_rng(seed)
    rows = []
    for link in range(problem.setup.num_links):
        idx, _ = problem.setup.distance.points_within(q, link, distance)
        for p in rng.permutation(idx)[:per_link]:
            rows.append((link, p))
    return np.array(rows, dtype=float)


def random_index_points(problem, n, seed):
    rng = np.random.default_rng(seed)
    links = rng.integers(0, problem.setup.num_links, n)
    points = rng.integers(0, len(problem.setup.cloud_W.points), n)
    return problem.join(links, points)


def test_aggregate_reproduces_the_wrench_sum(coarse_glass):
    """s0 + B z equals m g plus the sum of forces and of (p - com) x f computed directly."""
    prepared, problem = coarse_glass
    setup = problem.setup
    Y = random_index_points(problem, 25, seed=1)
    Z = np.random.default_rng(2).uniform(0, 1, size=(25, problem.force_dim))
    s0, B = problem.aggregate_linear(Y)
    assert s0.shape == (6,) and B.shape == (6, Z.size)
    _, points = problem.split(Y)
    p = setup.cloud_W.points[points]
    D = force_directions(setup.cloud_W.normals[points], problem.num_edges)
    f = np.einsum("nr,nrj->nj", Z, D)
    expected = np.r_[
        setup.mass * np.array([0, 0, -G]) + f.sum(axis=0), np.cross(p - setup.com_W, f).sum(axis=0)
    ]
    np.testing.assert_allclose(s0 + B @ Z.ravel(), expected, atol=1e-12)
    s, ds_dx, ds_dz = problem.aggregate(prepared.q_start, Y, Z)
    np.testing.assert_allclose(s, expected, atol=1e-12)
    assert np.all(ds_dx == 0) and ds_dx.shape == (6, problem.num_variables)
    np.testing.assert_allclose(ds_dz, B, rtol=0, atol=VALUE_ATOL)


def test_remembered_aggregates_are_the_callers_own(coarse_glass):
    """aggregate and aggregate_linear over more index sets than are remembered, with their
    results modified by the caller in between, equal a fresh problem's each time."""
    from sipcc_drake.grasp.problem import GraspProblem

    prepared, problem = coarse_glass
    fresh = lambda: GraspProblem(prepared.setup, prepared.q_start)  # noqa: E731
    sets = [random_index_points(problem, 5 + i, seed=10 + i) for i in range(6)]
    rng = np.random.default_rng(3)
    for Y in sets + sets[::-1]:
        Z = rng.uniform(0, 1, size=(len(Y), problem.force_dim))
        s0, B = problem.aggregate_linear(Y)
        s0_ref, B_ref = fresh().aggregate_linear(Y)
        # a remembered result a caller overwrote with nan would fail these (nan is never close)
        np.testing.assert_allclose(s0, s0_ref, rtol=0, atol=VALUE_ATOL)
        np.testing.assert_allclose(B, B_ref, rtol=0, atol=VALUE_ATOL)
        s0[:] = np.nan  # the caller owns what it got
        B[:] = np.nan
        s, _, B_s = problem.aggregate(prepared.q_start, Y, Z)
        np.testing.assert_allclose(s, fresh().aggregate(prepared.q_start, Y, Z)[0], rtol=0, atol=VALUE_ATOL)
        assert B_s.flags.f_contiguous == B_ref.flags.f_contiguous  # same layout, same products
        B_s[:] = np.nan
        np.testing.assert_allclose(problem.aggregate(prepared.q_start, Y, Z)[0], s, rtol=0, atol=VALUE_ATOL)


def test_sphere_resting_on_its_bottom_point_is_balanced(coarse_sphere):
    """A normal force m g at the sphere's lowest cloud point balances it, up to the tilt of its normal."""
    _, problem = coarse_sphere
    setup = problem.setup
    points = setup.cloud_W.points
    bottom = int(np.argmin(points[:, 2]))
    Y = problem.join(np.array([0]), np.array([bottom]))
    Z = np.zeros((1, problem.force_dim))
    Z[0, problem.normal_force_index] = setup.mass * G
    s0, B = problem.aggregate_linear(Y)
    s = s0 + B @ Z.ravel()
    normal = setup.cloud_W.normals[bottom]
    tilt = np.linalg.norm(normal - [0, 0, -1])
    assert np.linalg.norm(s[:3]) <= setup.mass * G * tilt + 1e-9
    arm = points[bottom] - setup.com_W
    off_radial = np.linalg.norm(np.cross(normal, arm / np.linalg.norm(arm)))  # faceted mesh: not quite radial
    assert off_radial < 0.05
    assert np.linalg.norm(s[3:]) <= setup.mass * G * np.linalg.norm(arm) * off_radial + 1e-12
    assert np.linalg.norm(s0[:3] - [0, 0, -setup.mass * G]) < 1e-12  # s0 is the weight alone


def test_constraint_is_the_signed_distance_and_values_agree(coarse_glass):
    """constraint() and constraint_values() give the same distances, matching the link distance query."""
    prepared, problem = coarse_glass
    q = prepared.q_start
    Y = index_points_near_links(problem, q)
    g, J = problem.constraint(q, Y)
    assert J.shape == (len(Y), problem.num_variables)
    np.testing.assert_allclose(problem.constraint_values(q, Y), g, atol=1e-12)
    links, points = problem.split(Y)
    for link in np.unique(links):
        sel = links == link
        np.testing.assert_allclose(
            problem.setup.distance.link_distances(q, int(link), points[sel]), g[sel], atol=1e-12
        )


def test_constraint_jacobian_matches_finite_differences(coarse_glass):
    """D g / d q from constraint() equals central differences of constraint_values() where g is smooth."""
    prepared, problem = coarse_glass
    rng = np.random.default_rng(4)
    lower, upper = problem.variable_bounds()
    checked = 0
    for trial in range(3):
        q = prepared.q_start.copy()
        if trial:
            q[6:] = np.clip(q[6:] + rng.normal(scale=0.1, size=q.size - 6), lower[6:], upper[6:])
        Y = index_points_near_links(problem, q, distance=0.03, per_link=6, seed=trial)
        _, J = problem.constraint(q, Y)

        def fd(h):
            cols = []
            for k in range(q.size):
                e = np.zeros_like(q)
                e[k] = h
                cols.append(
                    (problem.constraint_values(q + e, Y) - problem.constraint_values(q - e, Y)) / (2 * h)
                )
            return np.column_stack(cols)

        fd_small, fd_large = fd(1e-7), fd(1e-6)
        smooth = np.all(np.abs(fd_small - fd_large) < 1e-6, axis=1)  # rows not crossing an SDF cell face
        assert smooth.mean() > 0.5
        np.testing.assert_allclose(J[smooth], fd_small[smooth], atol=2e-6)
        checked += smooth.sum()
    assert checked > 40


def test_constraint_sparsity_covers_the_jacobian(coarse_glass):
    """Every nonzero of the constraint Jacobian lies in constraint_sparsity, which is not all-true."""
    prepared, problem = coarse_glass
    rng = np.random.default_rng(5)
    names = prepared.setup.scene.q_names()
    for trial in range(3):
        q = prepared.q_start + (rng.normal(scale=0.05, size=prepared.q_start.size) if trial else 0.0)
        Y = random_index_points(problem, 60, seed=10 + trial)
        _, J = problem.constraint(q, Y)
        pattern = problem.constraint_sparsity(Y)
        assert pattern.shape == J.shape and pattern.dtype == bool
        assert not np.any((J != 0) & ~pattern)
    # the palm moves with the base alone; a finger link also with its own finger's joints only
    link_names = prepared.setup.link_names
    palm = problem.constraint_sparsity(problem.join(np.array([link_names.index("palm")]), np.array([0])))[0]
    assert {names[i] for i in np.flatnonzero(palm)} == {n for n in names if n.startswith("base_")}
    tip = problem.constraint_sparsity(problem.join(np.array([link_names.index("a_distal")]), np.array([0])))[
        0
    ]
    moving = {names[i] for i in np.flatnonzero(tip)}
    assert {"a_proximal_joint", "a_medial_joint", "a_distal_joint"} <= moving
    assert not any(n.startswith(("b_", "c_", "scissor")) for n in moving)


def test_bounds_are_the_joint_limits(coarse_glass):
    """variable_bounds() are the scene's joint limits and contain the start."""
    prepared, problem = coarse_glass
    lower, upper = problem.variable_bounds()
    scene_lower, scene_upper = prepared.setup.scene.joint_limits()
    np.testing.assert_allclose(lower, scene_lower, rtol=0, atol=VALUE_ATOL)
    np.testing.assert_allclose(upper, scene_upper, rtol=0, atol=VALUE_ATOL)
    assert np.all((lower <= prepared.q_start) & (prepared.q_start <= upper))


def test_objective_gradient_and_closed_form(coarse_glass):
    """objective() has its finite-difference gradient and equals 0.5 x'Qx + b'x + c + w'z (closed form)."""
    prepared, problem = coarse_glass
    rng = np.random.default_rng(6)
    Y = random_index_points(problem, 5, seed=7)
    Z = rng.uniform(0, 1, (5, problem.force_dim))
    x = prepared.q_start + rng.normal(scale=0.1, size=prepared.q_start.size)
    f, grad_x, grad_z = problem.objective(x, Y, Z)
    h = 1e-6
    fd_x = [
        (problem.objective(x + h * e, Y, Z)[0] - problem.objective(x - h * e, Y, Z)[0]) / (2 * h)
        for e in np.eye(x.size)
    ]
    np.testing.assert_allclose(grad_x, fd_x, atol=1e-7)
    fd_z = [
        (
            problem.objective(x, Y, Z + h * e.reshape(Z.shape))[0]
            - problem.objective(x, Y, Z - h * e.reshape(Z.shape))[0]
        )
        / (2 * h)
        for e in np.eye(Z.size)
    ]
    np.testing.assert_allclose(grad_z, fd_z, atol=1e-7)
    Q, b, c, w = problem.objective_closed_form(Y)
    np.testing.assert_allclose(f, 0.5 * x @ Q @ x + b @ x + c + w @ Z.ravel(), rtol=1e-10)
    assert f > 0 and np.all(grad_z.reshape(Z.shape)[:, : problem.num_edges] == 0)


def test_violating_points_are_penetrating_capped_per_link_and_spread(coarse_sphere):
    """After pushing the gripper into the sphere, violating_points returns only penetrating points,
    at most the cap per link, the deepest one of each link first, and no two alike."""
    prepared, problem = coarse_sphere
    q = prepared.q_start.copy()
    names = prepared.setup.scene.q_names()
    q[names.index("base_x")] += 0.04  # 4 cm towards the sphere: fingers and palm go in
    _, g_star = problem.deepest_points(q)
    assert np.sum(g_star < 0) >= 2
    Y = problem.violating_points(q, 0.0, 5)
    links, points = problem.split(Y)
    g = problem.constraint_values(q, Y)
    assert len(Y) > 0 and np.all(g <= 0.0)
    for link in np.unique(links):
        mine = links == link
        assert mine.sum() <= 5
        assert np.isclose(g[mine][0], g_star[link])  # the deepest first
        assert len(np.unique(points[mine])) == mine.sum()
    assert set(np.unique(links)) == set(np.flatnonzero(g_star <= 0.0))


def test_index_points_convert_to_ids_through_one_checked_helper():
    """Float [link, point] rows give int64 ids; a fractional, non-finite or out-of-range row, or
    a wrong shape, is an InputError saying what is accepted."""
    from sipcc_drake.errors import InputError
    from sipcc_drake.grasp import index_point_ids

    links, points = index_point_ids(np.array([[0.0, 5.0], [2.0, 9.0]]), 3, 10)
    assert links.dtype == points.dtype == np.int64
    assert links.tolist() == [0, 2] and points.tolist() == [5, 9]
    assert index_point_ids(np.zeros((0, 2)), 3, 10)[0].shape == (0,)
    for Y, words in [
        (np.array([[0.0, 1.5]]), "whole-number"),
        (np.array([[np.nan, 1.0]]), "whole-number"),
        (np.array([[3.0, 1.0]]), "link ids must be in [0, 3)"),
        (np.array([[0.0, 10.0]]), "cloud point ids must be in [0, 10)"),
        (np.array([[0.0, -1.0]]), "cloud point ids must be in [0, 10)"),
        (np.zeros((2, 3)), "(N, 2)"),
    ]:
        with pytest.raises(InputError) as error:
            index_point_ids(Y, 3, 10)
        assert words in str(error.value)
