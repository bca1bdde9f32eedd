"""Robust grasps on a known case: a box pinched between two pads, solved as a small SIPCC.

The box (weight W = 1 N, half-width a) sits between two pads that close symmetrically: x is the
gap between each pad and its face (g = x at both faces). A pad's force on the box is its normal
push and friction up or down (pyramid: up + down <= mu * normal); balance is force (x, z) and
torque about the centre of mass, as in the grasp. With mu = 0.5 the least normal forces are
known by hand for every scenario: gravity alone W / (2 mu) = 1 N per pad; gravity and a push of
W downwards needs friction W per pad, so W / mu = 2 N per pad (the extra squeeze a vertical push
of the weight needs is W / (2 mu) per pad); a push of W upwards cancels the weight: no force;
a push of W towards +x is taken by the +x pad (normal W more) while the friction still carries
the weight: 1 N and 2 N. The scenario machinery under test is the grasp's own
(grasp.scenarios.stack_scenarios, stack_cones) and the core's complementary_force_columns.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import InitializeAutoDiff

from sipcc_drake.errors import InputError
from sipcc_drake.grasp.scenarios import stack_cones, stack_scenarios
from sipcc_drake.grasp.squeeze import feed_forward_field
from sipcc_drake.sipcc import DeepestPointOracle, MpccSettings, SipccSettings, build_mpcc, solve_sipcc
from sipcc_drake.sipcc.problem import SipccProblem

W, MU, HALF_WIDTH = 1.0, 0.5, 0.05
#: N: the least forces are met to the solver's balance and complementarity tolerances
FORCE_ATOL = 2e-3
#: scenario wrenches added to the weight's [fx, fz, torque]: gravity, down, up, +x, -x
PUSHES = np.array([[0, 0, 0], [0, -W, 0], [0, W, 0], [W, 0, 0], [-W, 0, 0]], dtype=float)


class PinchedBoxProblem(SipccProblem):
    """The pinched box with S load scenarios (module docstring). Index rows [face]: 0 at -a
    (its pad pushes +x), 1 at +a (pushes -x). A field is (friction up, friction down, normal)."""

    num_variables = 1
    index_dim = 1
    normal_force_index = 2
    aggregate_is_linear = True
    num_edges = 2

    def __init__(self, pushes: np.ndarray = PUSHES) -> None:
        self.scenario_wrenches = np.asarray(pushes, dtype=float)
        self.num_scenarios = S = len(self.scenario_wrenches)
        self.field_dim = 3
        self.force_dim = 3 * S
        self.num_aggregate = 3 * S
        self.complementary_force_columns = tuple(3 * j + 2 for j in range(S))
        self.field_cone = np.array([[-1.0, -1.0, MU]])

    def variable_bounds(self):
        return np.array([-0.01]), np.array([0.05])

    def constraint(self, x, Y):
        return np.full(len(Y), float(x[0])), np.ones((len(Y), 1))

    def deepest_points(self, x):
        return np.array([[0.0], [1.0]]), np.full(2, float(x[0]))

    def conic_matrix(self, Y):
        return np.broadcast_to(stack_cones(self.field_cone, self.num_scenarios), (len(Y), self.num_scenarios,
                                                                                 self.force_dim)).copy()

    def field_aggregate(self, Y):
        """One field's balance [fx, fz, torque] = s0 + B vec(z) under gravity alone."""
        faces = np.asarray(Y)[:, 0].astype(int)
        B = np.zeros((3, 3 * len(faces)))
        for i, face in enumerate(faces):
            side = -1.0 if face == 0 else 1.0  # the face's x is side * a
            B[1, 3 * i], B[1, 3 * i + 1] = 1.0, -1.0  # friction up, down
            B[0, 3 * i + 2] = -side  # the pad pushes towards the centre
            B[2, 3 * i], B[2, 3 * i + 1] = -side * HALF_WIDTH, side * HALF_WIDTH  # r_x f_z, as x-z torque
        return np.array([0.0, -W, 0.0]), B

    def aggregate_linear(self, Y):
        s0, B = self.field_aggregate(Y)
        return stack_scenarios(s0, B, self.scenario_wrenches, self.field_dim)

    def aggregate(self, x, Y, Z):
        s0, B = self.aggregate_linear(Y)
        return s0 + B @ np.asarray(Z).ravel(), np.zeros((len(s0), 1)), B

    def objective(self, x, Y, Z):
        Z = np.asarray(Z)
        grad = np.zeros(Z.shape)
        grad[:, list(self.complementary_force_columns)] = 1.0
        return float(Z[:, list(self.complementary_force_columns)].sum() + x[0] ** 2), 2 * x, grad.ravel()

    def scenario_forces(self, Z):
        return np.asarray(Z).reshape(len(Z), self.num_scenarios, 3).transpose(1, 0, 2)


@pytest.fixture(scope="module")
def solved():
    problem = PinchedBoxProblem()
    result = solve_sipcc(problem, np.array([0.01]), DeepestPointOracle(), SipccSettings())
    return problem, result


def _normals(problem, result) -> np.ndarray:
    """(S, 2) each scenario's normal force on face 0 and face 1."""
    Y, fields = result.index_points, problem.scenario_forces(result.forces)
    out = np.zeros((problem.num_scenarios, 2))
    for i, face in enumerate(Y[:, 0].astype(int)):
        out[:, face] += fields[:, i, 2]
    return out


def test_pinched_box_needs_the_squeeze_of_each_push(solved):
    """Every scenario gets its own least normal forces: W/(2 mu) per pad for gravity, W/mu for a
    downward push of W, none for an upward one, W/(2 mu) and W + W/(2 mu) for a sideways one."""
    problem, result = solved
    assert result.status.value == "converged", result.reason
    normals = _normals(problem, result)
    # the pads touch: the gap times the load is within the success test's complementarity gap
    assert 0.0 <= result.x[0] * normals.sum() < SipccSettings().termination.complementarity_gap_tolerance
    least = W / (2 * MU)
    expected = [[least, least], [W / MU, W / MU], [0.0, 0.0], [least, W + least], [W + least, least]]
    np.testing.assert_allclose(normals, expected, atol=FORCE_ATOL)


def test_pinched_box_every_scenario_balances_on_its_own_field(solved):
    """Each scenario's three balance rows vanish with its own field alone, and every field is
    inside its friction pyramid."""
    problem, result = solved
    s = problem.aggregate(result.x, result.index_points, result.forces)[0].reshape(-1, 3)
    np.testing.assert_allclose(s, 0.0, atol=1e-3)
    fields = problem.scenario_forces(result.forces)
    assert np.all(MU * fields[:, :, 2] - fields[:, :, 0] - fields[:, :, 1] >= -1e-9)


def test_squeeze_is_the_push_down_field_in_gravity_balance(solved):
    """The feed-forward squeezes each pad with W/mu (what the downward push needs) while balancing
    the weight alone: friction W/2 per pad, no net horizontal force."""
    problem, result = solved
    field = feed_forward_field(problem, result.index_points, result.forces)
    s0, B = problem.field_aggregate(result.index_points)
    np.testing.assert_allclose(s0 + B @ field.ravel(), 0.0, atol=1e-6)
    per_face = np.zeros(2)
    for i, face in enumerate(result.index_points[:, 0].astype(int)):
        per_face[face] += field[i, 2]
    np.testing.assert_allclose(per_face, [W / MU, W / MU], atol=FORCE_ATOL)


def test_summed_complementarity_rows_and_jacobian():
    """The MPCC's complementarity row of a point is g times the sum of its S normal forces, and
    its declared sparsity covers the Jacobian (every normal column of the point, no other)."""
    problem = PinchedBoxProblem()
    Y = np.array([[0.0], [1.0]])
    rng = np.random.default_rng(3)
    Z = rng.uniform(0.1, 1.0, (2, problem.force_dim))
    mpcc = build_mpcc(problem, np.array([0.02]), Y, Z, 1e-3, MpccSettings())
    evaluator = mpcc.bindings["contact"].evaluator()
    columns = list(problem.complementary_force_columns)
    v = np.concatenate([[0.02], Z[:, columns].ravel()])
    values = np.asarray(evaluator.Eval(v), dtype=float)
    np.testing.assert_allclose(values[2:], 0.02 * Z[:, columns].sum(axis=1), atol=1e-15)
    out = evaluator.Eval(InitializeAutoDiff(v))
    J = np.array([[d for d in row.derivatives()] for row in out])
    pattern = set(evaluator.gradient_sparsity_pattern())
    rows, cols = np.nonzero(np.abs(J) > 0)
    assert all((r, c) in pattern for r, c in zip(rows, cols))
    S = problem.num_scenarios
    np.testing.assert_allclose(J[2, 1 : 1 + S], 0.02, atol=1e-15)
    np.testing.assert_allclose(J[2, 1 + S :], 0.0, atol=1e-15)


def test_warm_start_from_a_solution_converges_at_once(solved):
    """solve_sipcc started at a solution's (x, Y, Z) passes the success test in its first outer
    iteration and keeps the forces; initial_forces of the wrong shape is an InputError."""
    problem, result = solved
    warm = solve_sipcc(problem, result.x, DeepestPointOracle(), SipccSettings(),
                       initial_index_points=result.index_points, initial_forces=result.forces)
    assert warm.status.value == "converged" and warm.iterations <= 1, warm.reason
    np.testing.assert_allclose(_normals(problem, warm), _normals(problem, result), atol=FORCE_ATOL)
    with pytest.raises(InputError, match="initial_forces has shape"):
        solve_sipcc(problem, result.x, DeepestPointOracle(), SipccSettings(),
                    initial_index_points=result.index_points, initial_forces=result.forces[:, :3])
