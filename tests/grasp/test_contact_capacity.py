"""The contact capacity check (grasp/contact_capacity.py) on a known case: a box between two pads.

The box (weight W = 1 N, half-width a) has a pad at each side face; x = (gap of the -a face's pad,
gap of the +a face's pad), m. A pad's force is its normal push toward the centre and friction up
or down (up + down <= mu * normal, mu = 0.5); balance is force (x, z) and torque about the centre,
per scenario (gravity alone, then pushes of W down and of W along +x). With both pads touching,
normal forces are free and every scenario balances: the contacts can hold. With one pad apart,
nothing balances the other pad's normal push, so not even the weight is held.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

from sipcc_drake.grasp.contact_capacity import contact_capacity
from sipcc_drake.grasp.scenarios import stack_cones, stack_scenarios
from sipcc_drake.sipcc.problem import SipccProblem

W, MU, HALF_WIDTH, GRAVITY = 1.0, 0.5, 0.05, 9.8
#: scenario wrenches added to the weight's [fx, fz, torque]: gravity, a push of W down, one along +x
PUSHES = np.array([[0, 0, 0], [0, -W, 0], [W, 0, 0]], dtype=float)
#: N and N*m: the polish QP's tolerance on a balance it can meet
BALANCE_ATOL = 1e-5


class TwoPadBox(SipccProblem):
    """The module docstring's box. Index rows [face]: 0 at -a, 1 at +a. A field: (up, down, normal)."""

    num_variables = 2
    index_dim = 1
    normal_force_index = 2
    aggregate_is_linear = True
    num_edges = 2

    def __init__(self) -> None:
        self.scenario_wrenches = PUSHES
        self.num_scenarios = S = len(PUSHES)
        self.force_dim = 3 * S
        self.num_aggregate = 3 * S
        self.complementary_force_columns = tuple(3 * j + 2 for j in range(S))
        self.setup = types.SimpleNamespace(mass=W / GRAVITY, gravity_W=np.array([0.0, 0.0, -GRAVITY]))

    def variable_bounds(self):
        return np.zeros(2), np.full(2, 0.05)

    def constraint_values(self, x, Y):
        return np.asarray(x, dtype=float)[np.asarray(Y)[:, 0].astype(int)]

    def constraint(self, x, Y):
        faces = np.asarray(Y)[:, 0].astype(int)
        return self.constraint_values(x, Y), np.eye(2)[faces]

    def deepest_points(self, x):
        return np.array([[0.0], [1.0]]), np.asarray(x, dtype=float)

    def violating_points(self, x, threshold, max_per_group):
        faces = [face for face in (0, 1) if x[face] <= threshold]
        return np.array(faces, dtype=float).reshape(-1, 1)

    def conic_matrix(self, Y):
        cones = stack_cones(np.array([[-1.0, -1.0, MU]]), self.num_scenarios)
        return np.broadcast_to(cones, (len(Y),) + cones.shape).copy()

    def aggregate_linear(self, Y):
        faces = np.asarray(Y)[:, 0].astype(int)
        B = np.zeros((3, 3 * len(faces)))
        for i, face in enumerate(faces):
            side = -1.0 if face == 0 else 1.0  # the face's x is side * a
            B[1, 3 * i], B[1, 3 * i + 1] = 1.0, -1.0
            B[0, 3 * i + 2] = -side
            B[2, 3 * i], B[2, 3 * i + 1] = -side * HALF_WIDTH, side * HALF_WIDTH
        return stack_scenarios(np.array([0.0, -W, 0.0]), B, self.scenario_wrenches, 3)

    def aggregate(self, x, Y, Z):
        s0, B = self.aggregate_linear(Y)
        return s0 + B @ np.asarray(Z).ravel(), np.zeros((len(s0), 2)), B

    def scenario_residuals(self, Y, Z):
        s0, B = self.aggregate_linear(Y)
        return (s0 + B @ np.asarray(Z, dtype=float).ravel()).reshape(self.num_scenarios, 3)

    def objective(self, x, Y, Z):
        return 0.0, np.zeros(2), np.zeros(np.size(Z))


def test_two_touching_pads_hold_every_push():
    """With both pads touching, the best fields balance gravity and both pushes."""
    capacity = contact_capacity(TwoPadBox(), np.zeros(2), distance=1e-3, tolerance=0.01)
    assert capacity.holds
    assert capacity.num_points == 2
    np.testing.assert_allclose(capacity.residuals, 0.0, atol=BALANCE_ATOL)
    assert capacity.describe()["holds"] is True


def test_one_pad_apart_holds_nothing():
    """With the +a pad 5 mm off (beyond the 1 mm counted as contact), the -a pad alone cannot
    balance even the weight: every scenario's residual is a sizeable part of W."""
    capacity = contact_capacity(TwoPadBox(), np.array([0.0, 5e-3]), distance=1e-3, tolerance=0.01)
    assert not capacity.holds
    assert capacity.num_points == 1
    assert float(capacity.residuals.min()) > 0.3 * W
    np.testing.assert_allclose(capacity.residuals[0], 1.21, atol=0.01)  # n = 0.4 W by hand, plus torque


def test_no_contact_at_all_cannot_hold():
    """Both pads apart: no index point, and the check says it cannot hold (infinite residuals)."""
    capacity = contact_capacity(TwoPadBox(), np.full(2, 5e-3), distance=1e-3, tolerance=0.01)
    assert not capacity.holds and capacity.num_points == 0
    assert np.all(np.isinf(capacity.residuals))


@pytest.mark.parametrize("tolerance, holds", [(0.01, False), (2.0, False), (2.5, True)])
def test_the_tolerance_is_a_fraction_of_the_weight(tolerance, holds):
    """The limit is tolerance * m g: one pad's residuals (1.2 W under gravity, 2.42 W with the push
    down: the least squares balance of one normal force and its friction) pass at 2.5, not at 2."""
    capacity = contact_capacity(TwoPadBox(), np.array([0.0, 5e-3]), distance=1e-3, tolerance=tolerance)
    assert capacity.holds is holds
    assert capacity.limit == pytest.approx(tolerance * W, rel=1e-12)
