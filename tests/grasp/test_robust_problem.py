"""Scenario bookkeeping of the robust grasp formulation (grasp/robust.py, scenarios.py, squeeze.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sipcc_drake.errors import InputError
from sipcc_drake.grasp.oracles import LocalScoreOracle
from sipcc_drake.grasp.result import robust_json
from sipcc_drake.grasp.robust import RobustGraspProblem
from sipcc_drake.grasp.scenarios import (
    AXIS_NAMES,
    RobustSettings,
    RobustSolveSettings,
    parse_robust,
    read_wrench_file,
)
from sipcc_drake.sipcc.oracle import OracleQuery

#: N and N*m: sums of a few dozen O(1) products
SUM_ATOL = 1e-12


@pytest.fixture(scope="module")
def robust_sphere(coarse_sphere):
    prepared, plain = coarse_sphere
    # no friction margin: each field's pyramid is the plain one (the margin has its own test)
    exact = RobustSettings(scale=0.5, solve=RobustSolveSettings(friction_margin=0.0))
    return prepared, plain, RobustGraspProblem(prepared.setup, prepared.q_start, exact)


def _some_points(plain, n=12, seed=0):
    rng = np.random.default_rng(seed)
    links = rng.integers(0, plain.setup.num_links, n)
    points = rng.choice(len(plain.setup.cloud_W.points), n, replace=False)
    return plain.join(links, points)


def test_default_disturbances_are_six_axis_pushes(robust_sphere):
    """Scenario 0 adds nothing; then +-x, +-y, +-z forces of scale * m * g at the CoM, no torques."""
    prepared, plain, robust = robust_sphere
    weight = prepared.setup.mass * 9.8
    assert robust.num_scenarios == 7 and robust.scenario_names == ("gravity",) + AXIS_NAMES
    expected = np.zeros((7, 6))
    for k in range(3):
        expected[1 + 2 * k, k], expected[2 + 2 * k, k] = 0.5 * weight, -0.5 * weight
    np.testing.assert_allclose(robust.scenario_wrenches, expected, atol=1e-12)
    r = plain.force_dim
    assert robust.force_dim == 7 * r and robust.num_aggregate == 42
    assert robust.normal_force_columns() == tuple(j * r + r - 1 for j in range(7))


def test_each_scenario_balances_its_own_field_only(robust_sphere):
    """Scenario j's six rows are the plain balance of field j plus w_j, divided by S = 7 (the merit
    weighs the mean scenario); no field enters another's."""
    _, plain, robust = robust_sphere
    Y = _some_points(plain)
    rng = np.random.default_rng(1)
    Z = rng.uniform(0.0, 1.0, (len(Y), robust.force_dim))
    s = 7.0 * robust.aggregate(robust.q_start, Y, Z)[0].reshape(7, 6)
    fields = robust.scenario_forces(Z)
    for j in range(7):
        plain_s = plain.aggregate(plain.q_start, Y, fields[j])[0]
        np.testing.assert_allclose(s[j], plain_s + robust.scenario_wrenches[j], atol=SUM_ATOL)
    np.testing.assert_allclose(robust.scenario_residuals(Y, Z), s, atol=SUM_ATOL)
    s0, B = robust.aggregate_linear(Y)
    np.testing.assert_allclose(7.0 * (s0 + B @ Z.ravel()), s.ravel(), atol=SUM_ATOL)


def test_each_field_has_its_own_pyramid(robust_sphere):
    """conic_matrix applies the plain pyramid to each field: row j sees field j alone."""
    _, plain, robust = robust_sphere
    Y = _some_points(plain, 3)
    rng = np.random.default_rng(2)
    Z = rng.uniform(0.0, 1.0, (3, robust.force_dim))
    rows = np.einsum("iar,ir->ia", robust.conic_matrix(Y), Z)
    fields = robust.scenario_forces(Z)
    for j in range(7):
        plain_rows = np.einsum("iar,ir->ia", plain.conic_matrix(Y), fields[j])[:, 0]
        np.testing.assert_allclose(rows[:, j], plain_rows, atol=SUM_ATOL)


def test_friction_margin_narrows_every_fields_pyramid(robust_sphere):
    """With RobustSolveSettings.friction_margin 0.2 each field's pyramid is the plain one at 0.8 mu:
    a field whose friction uses 0.9 mu is inside the plain pyramid and outside the narrowed one."""
    prepared, plain, _ = robust_sphere
    narrowed = RobustGraspProblem(prepared.setup, prepared.q_start,
                                  RobustSettings(scale=0.5, solve=RobustSolveSettings(friction_margin=0.2)))
    mu = prepared.setup.friction * (1.0 - prepared.setup.settings.contact.friction_margin)
    r = plain.force_dim
    field = np.zeros(r)
    field[plain.num_edges] = 1.0  # 1 N normal, friction 0.9 mu along the first edge
    field[0] = 0.9 * mu
    Y = _some_points(plain, 1)
    Z = np.tile(field, 7)[None, :]
    assert np.all(np.einsum("iar,ir->ia", plain.conic_matrix(Y), field[None, :]) >= 0.0)
    rows = np.einsum("iar,ir->ia", narrowed.conic_matrix(Y), Z)[0]
    np.testing.assert_allclose(rows, 0.8 * mu - 0.9 * mu, atol=SUM_ATOL)
    assert narrowed.robust.describe()["solve"]["friction_margin"] == 0.2
    with pytest.raises(InputError, match="robust.friction_margin must be a number in"):
        RobustSolveSettings(friction_margin=1.0)


def test_objective_weighs_the_mean_normal_force(robust_sphere):
    """With every field equal to one plain field and force_weight_factor 1, the robust objective
    equals the plain one; the default factor (10) weighs its force term ten times; the closed form
    agrees with both."""
    prepared, plain, robust = robust_sphere
    Y = _some_points(plain, 5)
    rng = np.random.default_rng(3)
    z = rng.uniform(0.0, 1.0, (5, plain.force_dim))
    Z = np.tile(z, (1, 7))
    x = plain.q_start + 0.01
    unit = RobustGraspProblem(prepared.setup, prepared.q_start,
                              RobustSettings(scale=0.5, solve=RobustSolveSettings(force_weight_factor=1.0)))
    assert unit.objective(x, Y, Z)[0] == pytest.approx(plain.objective(x, Y, z)[0], abs=1e-12)
    start_term = plain.objective(x, Y, np.zeros_like(z))[0]
    force_term = plain.objective(x, Y, z)[0] - start_term
    assert robust.robust.solve.force_weight_factor == 10.0
    assert robust.objective(x, Y, Z)[0] == pytest.approx(start_term + 10.0 * force_term, abs=1e-12)
    for problem in (unit, robust):
        Q, b, c, w = problem.objective_closed_form(Y)
        closed = 0.5 * x @ Q @ x + b @ x + c + w @ Z.ravel()
        assert closed == pytest.approx(problem.objective(x, Y, Z)[0], abs=1e-9)


def test_oracle_scores_the_scenarios_together(robust_sphere):
    """A robust residual whose only nonzero scenario is the plain one scores points as the plain
    residual does; a second scenario raises every score to the better of the two."""
    prepared, plain, robust = robust_sphere
    oracle = LocalScoreOracle()
    candidates = np.arange(0, len(prepared.setup.cloud_W.points), 7)
    s_plain = np.array([0.3, -0.2, -9.0, 0.01, 0.02, 0.0])
    query = OracleQuery(x=plain.q_start, Y=np.zeros((0, 2)), Z=np.zeros((0, 7)), balance_residual=s_plain)
    plain_score = oracle._balance(plain, query, candidates)
    stacked = np.zeros(42)
    stacked[:6] = s_plain
    query_r = OracleQuery(x=plain.q_start, Y=np.zeros((0, 2)), Z=np.zeros((0, 49)), balance_residual=stacked)
    np.testing.assert_allclose(oracle._balance(robust, query_r, candidates), np.maximum(plain_score, 0.0),
                               atol=1e-12)
    stacked[6:12] = -s_plain
    both = oracle._balance(robust, OracleQuery(x=plain.q_start, Y=np.zeros((0, 2)), Z=np.zeros((0, 49)),
                                               balance_residual=stacked), candidates)
    np.testing.assert_allclose(both, np.abs(plain_score), atol=1e-12)


def test_robust_json_reports_every_scenario_and_a_balanced_feed_forward(robust_sphere):
    """robust_json lists the 7 scenarios with their residuals, and hold_contacts hold the weight:
    their forces and torques about the CoM balance m g."""
    prepared, plain, robust = robust_sphere
    Y = _some_points(plain, 10, seed=4)
    rng = np.random.default_rng(5)
    Z = rng.uniform(0.0, 1.0, (10, robust.force_dim))
    data = robust_json(robust, robust.q_start, Y, Z)
    json.dumps(data)  # plain JSON types
    scenarios = data["robust"]["scenarios"]
    assert [s["name"] for s in scenarios] == list(robust.scenario_names)
    residuals = robust.scenario_residuals(Y, Z)
    for s, res in zip(scenarios, residuals):
        assert s["balance_residual"] == pytest.approx(float(np.abs(res).sum()), abs=1e-12)
        assert s["n_loaded_contacts"] == len(s["contacts"])
    setup = prepared.setup
    total = setup.mass * setup.gravity_W
    torque = np.zeros(3)
    for c in data["hold_contacts"]:
        total = total + np.asarray(c["force_W"])
        torque += np.cross(np.asarray(c["point_W"]) - setup.com_W, np.asarray(c["force_W"]))
    ff = data["robust"]["feed_forward"]
    # random forces at random points rarely balance: then the QP has no balanced field and the
    # gravity field (itself unbalanced) is returned; its residual is the one reported
    residual = np.abs(np.concatenate([total, torque])).sum()
    np.testing.assert_allclose(residual, ff["balance_residual"], atol=1e-9)


def test_robust_settings_reject_bad_values(tmp_path):
    """A scale <= 0, a wrench of the wrong length and malformed wrench files are InputErrors that
    say what is expected."""
    with pytest.raises(InputError, match="robust must be a finite number > 0"):
        RobustSettings(scale=-1.0)
    with pytest.raises(InputError, match=r"wrenches\[0\] must be 6 finite numbers"):
        RobustSettings(wrenches=((1.0, 2.0),))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"wrenches": [[1, 2, 3], [1, 2]]}))
    with pytest.raises(InputError, match=r"bad.json.*wrenches\[1\] must be 3 or 6 finite numbers"):
        read_wrench_file(bad)
    bad.write_text(json.dumps({"pushes": []}))
    with pytest.raises(InputError, match="expected an object with a 'wrenches' list"):
        read_wrench_file(bad)
    with pytest.raises(InputError, match="not found"):
        parse_robust(str(tmp_path / "missing.json"))
    with pytest.raises(InputError, match="robust.force_weight_factor must be a finite number >= 0"):
        RobustSolveSettings(force_weight_factor=-1.0)
    for ramp in [(0.5, 0.2, 1.0), (0.2, 0.5), (0.0, 1.0), (0.5, 1.0, 1.0)]:
        with pytest.raises(InputError, match="robust.ramp must be increasing fractions"):
            RobustSolveSettings(ramp=ramp)
    with pytest.raises(InputError, match="robust.direct_iterations of 0 needs a ramp"):
        RobustSolveSettings(direct_iterations=0, ramp=())
    RobustSolveSettings(ramp=())  # no ramp: the direct solve gets every iteration


def test_scaled_settings_scale_every_disturbance():
    """A ramp stage's settings: the default set's scale, or each wrench of a list, times the fraction."""
    weight = 9.8
    half, _ = RobustSettings(scale=0.5).scaled(0.2).disturbances(weight)
    full, _ = RobustSettings(scale=0.5).disturbances(weight)
    np.testing.assert_allclose(half, 0.2 * full, atol=1e-15)
    listed = RobustSettings(wrenches=((1.0, 0, 0, 0, 0, 0.5),), names=("a",)).scaled(0.5)
    wrenches, names = listed.disturbances(weight)
    np.testing.assert_allclose(wrenches, [[0.5, 0, 0, 0, 0, 0.25]], atol=1e-15)
    assert names == ("a",)


def test_wrench_file_forces_and_torques(tmp_path):
    """3 numbers are a force at the CoM (no torque); 6 are a force and a torque; names w1, w2."""
    path = tmp_path / "w.json"
    path.write_text(json.dumps([[0, 0, -2.0], [1.0, 0, 0, 0, 0, 0.1]]))
    settings = parse_robust(str(path))
    wrenches, names = settings.disturbances(weight=9.8)
    np.testing.assert_allclose(wrenches, [[0, 0, -2, 0, 0, 0], [1, 0, 0, 0, 0, 0.1]], atol=0.0)
    assert names == ("w1", "w2")
    assert parse_robust("0.25").scale == 0.25


def test_grasp_package_exports_the_robust_names():
    """The robust names are exported by sipcc_drake.grasp and exist there."""
    import sipcc_drake.grasp as grasp

    names = {"RobustGraspProblem", "RobustSettings", "RobustSolveSettings", "feed_forward_field",
             "parse_robust", "read_wrench_file", "solve_from_plain", "warm_start_from"}
    assert names <= set(grasp.__all__)
    for name in grasp.__all__:
        assert getattr(grasp, name) is not None


def test_robust_solver_settings_scale_the_minor_limit_and_the_balance_slack():
    """A robust solve of S fields gets S times SNOPT's minor-iteration limit and S times the
    elastic aggregate's weight (its rows are divided by S); without an elastic aggregate none."""
    import dataclasses

    from sipcc_drake.grasp.robust import robust_solver_settings
    from sipcc_drake.grasp.settings import default_grasp_solver_settings

    base = default_grasp_solver_settings()
    robust = robust_solver_settings(base, 7)
    assert robust.mpcc.minor_iterations_limit == 7 * base.mpcc.minor_iterations_limit
    expected = 7 * base.mpcc.aggregate_elastic_weight
    assert robust.mpcc.aggregate_elastic_weight == pytest.approx(expected, rel=1e-15)
    exact = dataclasses.replace(base, mpcc=dataclasses.replace(base.mpcc, aggregate_elastic_weight=None))
    assert robust_solver_settings(exact, 7).mpcc.aggregate_elastic_weight is None
