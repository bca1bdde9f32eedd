"""The robust grasp SIPCC: one pose, one force field per load scenario (grasp/scenarios.py).

x is q as in GraspProblem; an index point is [link, cloud point] as there. The force variables
of a point are S fields of r = num_edges + 1 components each, z_i = (z_i^0, ..., z_i^{S-1}), so
force_dim = S r; field 0 carries the object's weight alone, field j >= 1 the weight plus the
disturbance w_j. Every field has its own friction pyramid and its own force and torque balance
(6 rows each, linear in Z as before: 6 S rows). Complementarity acts on the sum of the S normal
forces (SipccProblem.complementary_force_columns): with every normal force >= 0,
g * sum_j z_N^j = 0 holds exactly when g * z_N^j = 0 for every j, so a point carries force in
any scenario only where it touches. The oracles score the S balance residuals together
(oracles._GraspOracle._balance); the success test holds per scenario (success.py takes the
largest residual over the fields).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sipcc_drake.grasp.contact_capacity import contact_capacity
from sipcc_drake.grasp.friction import pyramid_matrix
from sipcc_drake.grasp.problem import GraspProblem
from sipcc_drake.grasp.scenarios import RobustSettings, stack_cones, stack_scenarios
from sipcc_drake.grasp.setup import GraspSetup


class RobustGraspProblem(GraspProblem):
    """GraspProblem with S = 1 + D force fields per index point (gravity, then D disturbances)."""

    def __init__(self, setup: GraspSetup, q_start: np.ndarray, robust: RobustSettings) -> None:
        super().__init__(setup, q_start)
        self.robust = robust
        weight = setup.mass * float(np.linalg.norm(setup.gravity_W))
        disturbances, names = robust.disturbances(weight)
        #: (S, 6) what each scenario adds to the weight's wrench (row 0: nothing), N and N*m
        self.scenario_wrenches = np.vstack([np.zeros((1, 6)), disturbances])
        #: the scenarios' names: "gravity", then the disturbances'
        self.scenario_names = ("gravity",) + tuple(names)
        self.num_scenarios = S = len(self.scenario_wrenches)
        #: r, the components of one field
        self.field_dim = r = self.force_dim
        self.force_dim = S * r
        # scenario 0's normal is "the" normal force (contacts, figures of the nominal field)
        self.normal_force_index = self.num_edges
        self.complementary_force_columns = tuple(j * r + self.num_edges for j in range(S))
        self.num_aggregate = 6 * S
        if robust.solve.friction_margin > 0.0:  # every field leaves that fraction of mu unused
            kept = (1.0 - setup.settings.contact.friction_margin) * (1.0 - robust.solve.friction_margin)
            self._pyramid = pyramid_matrix(setup.friction * kept, self.num_edges)
            self._edge_pyramid = pyramid_matrix(
                self.edge_contact.friction(setup.friction * kept), self.num_edges)
        #: (1, r) one field's friction pyramid row (away from the object's sharp edges)
        self.field_cone = self._pyramid
        # GraspProblem.conic_matrix places these per point: every field of an edge point gets the
        # narrowed pyramid, a link that must stay clear gets no force in any field
        self._pyramid = stack_cones(self.field_cone, S)
        self._edge_pyramid = stack_cones(self._edge_pyramid, S)
        #: 1/N, the weight of each scenario's normal forces: the mean over scenarios, weighed
        #: force_weight_factor times as heavily as a plain grasp's (RobustSolveSettings)
        self._scenario_force_weight = self._force_weight * robust.solve.force_weight_factor / S

    # ----- the fields -------------------------------------------------------
    def scenario_forces(self, Z: np.ndarray) -> np.ndarray:
        """(S, N, r) the S force fields of Z (N, S r)."""
        Z = np.asarray(Z, dtype=float)
        return Z.reshape(len(Z), self.num_scenarios, self.field_dim).transpose(1, 0, 2)

    def field_aggregate(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s0 (6,), B (6, N r)) of one field under gravity alone (GraspProblem's balance)."""
        s0 = np.concatenate([self.setup.mass * self.setup.gravity_W, np.zeros(3)])
        return s0, self.unit_wrenches(Y).reshape(-1, 6).T

    def scenario_residuals(self, Y: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """(S, 6) each scenario's balance residual [force N; torque N*m] with its own field
        (unscaled: the aggregate's rows times S)."""
        s0, B = self._aggregate_matrices(Y)
        s = (s0 + B @ np.asarray(Z, dtype=float).ravel()) * self.num_scenarios
        return s.reshape(self.num_scenarios, 6)

    # ----- SipccProblem -----------------------------------------------------
    def _aggregate_matrices(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s0 (6S,), B (6S, N S r)): each scenario's balance on its own field, divided by S
        (memoised).

        The division keeps the aggregate's weight in the merit function (paper eq. (5)) and in
        the paper's balance test that of one field: the L1 norm of s is the mean over scenarios
        of each one's L1 residual. Unscaled, S = 7 fields of unbalanced weight outweighed the
        penetration term, and the line search took steps that put links centimetres deep.
        The equality s = 0 is the same; scenario_residuals gives the unscaled residuals.
        """
        Y = np.asarray(Y)
        key = (Y.shape, Y.dtype.str, Y.tobytes())
        memo = self._aggregate_memo.get(key)
        if memo is not None:
            return memo
        s0, B = self.field_aggregate(Y)
        s0, B = stack_scenarios(s0, B, self.scenario_wrenches, self.field_dim)
        stacked = (s0 / self.num_scenarios, B / self.num_scenarios)
        self._aggregate_memo.put(key, stacked)
        return stacked

    def aggregate(self, x, Y, Z):
        """The S balance residuals divided by S (6S,), with ds/dx (zero) and ds/dZ."""
        s0, B = self._aggregate_matrices(Y)
        s = s0 + B @ np.asarray(Z, dtype=float).ravel()
        return s, np.zeros((self.num_aggregate, self.num_variables)), B.copy()

    def objective(self, x, Y, Z):
        """The start-distance term plus the force weight times force_weight_factor times the mean
        over scenarios of the normal forces, with its gradients."""
        dq = np.asarray(x, dtype=float) - self.q_start
        Z = np.asarray(Z, dtype=float)
        f = self._start_weight * float(dq @ dq)
        grad_x = 2.0 * self._start_weight * dq
        grad_z = np.zeros(Z.size)
        if Z.size:
            weight = self._scenario_force_weight
            columns = list(self.complementary_force_columns)
            f += weight * float(Z[:, columns].sum())
            grad_z.reshape(Z.shape)[:, columns] = weight
        return f, grad_x, grad_z

    def objective_closed_form(self, Y):
        """objective as (Q, b, c, w)."""
        Q, b, c, _ = super().objective_closed_form(Y)
        weights = np.zeros((len(Y), self.force_dim))
        weights[:, list(self.complementary_force_columns)] = self._scenario_force_weight
        return Q, b, c, weights.ravel()


def warm_start_from(result, num_scenarios: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q (n,), Y (N, 2), Z (N, S r)) to start a robust solve from a grasp result: its pose, its
    index points, and its forces: a plain result's gravity field as every scenario's field (the
    disturbed scenarios' balance is then off by their wrench alone), a robust result's S fields."""
    Y = np.asarray(result.sipcc.index_points, dtype=float)
    Z = np.asarray(result.sipcc.forces, dtype=float).reshape(len(Y), result.problem.force_dim)
    if result.problem.num_scenarios == 1:
        Z = np.tile(Z, (1, num_scenarios))
    return np.asarray(result.q, dtype=float).copy(), Y, Z


def robust_solver_settings(settings, num_scenarios: int):
    """settings (SipccSettings) for a robust solve: SNOPT's minor-iteration limit times S, and
    the elastic aggregate's weight (when there is one) times S.

    An MPCC of S fields has S times the force variables and conic rows of a plain one; with the
    plain limit (10,000) its solves stopped on the minor limit (SNOPT code 31) before their
    major-iteration limit, even at 200 majors, on the gripper and the sphere. The aggregate rows
    are divided by S (RobustGraspProblem._aggregate_matrices): times S, the slack's weight per
    newton of a scenario's residual is a plain grasp's.
    """
    mpcc = dataclasses.replace(
        settings.mpcc, minor_iterations_limit=int(settings.mpcc.minor_iterations_limit * num_scenarios))
    if mpcc.aggregate_elastic_weight is not None:
        weight = mpcc.aggregate_elastic_weight * num_scenarios
        mpcc = dataclasses.replace(mpcc, aggregate_elastic_weight=weight)
    return dataclasses.replace(settings, mpcc=mpcc)


def solve_from_plain(setup, q_start, robust, *, oracle, settings, callback=None, x0=None):
    """The robust grasp solved in stages (RobustSolveSettings): the plain grasp from the start;
    when its contacts cannot hold the disturbances (grasp/contact_capacity.py), plain grasps from
    the other starts (RobustSettings.other_starts, at most other_plain_starts of them) until one
    converges with contacts that can, which then replaces it (its setup and start too; together
    at most other_starts_time_factor times the first plain stage's seconds); then the
    robust grasp from the plain result, for at most direct_iterations; if that did not converge,
    the ramp: from the plain result again, the disturbances scaled by each fraction of the ramp in
    turn, each stage started from the last. Once a robust stage has converged, the margin ramp:
    the full disturbances at each friction margin of margin_ramp in turn, each from the last
    converged stage, until one does not converge.

    Each stage gets at most settings.termination's outer iterations (the direct stage, the
    ramp's stages before its last and the margin stages at most direct_iterations, a margin
    stage also at most margin_time_factor times the seconds of the stages before it); its
    wall-clock limit holds for all the stages together (every stage gets at least a millisecond).
    The returned GraspResult is the last converged margin stage's, else the last stage's; its
    ``stages`` lists the others in the order they ran ("plain", "plain far", "direct", "ramp x0.2",
    ..., "margin 0.1", ...: status, iterations, seconds, friction margin; a plain stage's
    ``capacity``, another start's ``start``), which its total_time_s and total_iterations count;
    settings.robust.solve.friction_margin_reached is the returned stage's margin.
    """
    import time

    from sipcc_drake.grasp.solve import solve_grasp

    t0 = time.perf_counter()
    plan = robust.solve
    single = dataclasses.replace(robust, solve=dataclasses.replace(plan, from_plain=False))
    num_scenarios = 1 + len(robust.disturbances(1.0)[0])
    term = settings.termination
    stages: list[dict] = []

    def run(label, start, robust_settings, cap=None, seconds=math.inf, where=(setup, q_start), first=x0):
        budget = dataclasses.replace(
            term, max_outer_iterations=term.max_outer_iterations if cap is None
            else min(cap, term.max_outer_iterations),
            time_limit_s=max(1e-3, min(seconds, term.time_limit_s - (time.perf_counter() - t0))))
        new_stage = getattr(callback, "new_stage", None)  # grasp.restarts' stall detector
        if new_stage is not None:
            new_stage()
        if start is not None:
            q0, Y0, Z0 = warm_start_from(start, num_scenarios)
            kwargs = {"x0": q0, "warm_start": (Y0, Z0) if len(Y0) else None}
        else:
            kwargs = {"x0": first}
        result = solve_grasp(
            where[0], where[1], oracle=oracle, settings=dataclasses.replace(settings, termination=budget),
            callback=callback, robust=robust_settings, **kwargs)
        margin = None if robust_settings is None else float(robust_settings.solve.friction_margin)
        stages.append({"stage": label, "status": result.status, "converged": bool(result.converged),
                       "iterations": int(result.sipcc.iterations),
                       "time_s": float(result.sipcc.total_time_s), "friction_margin": margin})
        return result

    def holds(result) -> bool:
        """Whether a converged plain result's contacts can hold the disturbances (recorded in its stage)."""
        if not result.converged:
            return False
        problem = RobustGraspProblem(result.problem.setup, result.problem.q_start, single)
        capacity = contact_capacity(problem, result.q, plan.capacity_distance, plan.capacity_tolerance)
        stages[-1]["capacity"] = capacity.describe()
        return capacity.holds

    plain = run("plain", None, None)
    where = (setup, q_start)
    if plan.other_plain_starts and robust.other_starts is not None and plain.converged and not holds(plain):
        allowed = plan.other_starts_time_factor * stages[0]["time_s"]
        for attempt in range(1, plan.other_plain_starts + 1):
            left = allowed - sum(stage["time_s"] for stage in stages[1:])
            other = robust.other_starts(attempt) if left > 0 else None
            if other is None or time.perf_counter() - t0 >= term.time_limit_s:
                break
            other_setup, other_q, label = other
            candidate = run(f"plain {label}", None, None, seconds=left, where=(other_setup, other_q),
                            first=None)
            stages[-1]["start"] = label
            if holds(candidate):
                plain, where = candidate, (other_setup, other_q)
                break
    result = None
    if plan.direct_iterations > 0:
        result = run("direct", plain, single, cap=plan.direct_iterations if plan.ramp else None, where=where)
    if (result is None or not result.converged) and plan.ramp:
        previous = plain
        for fraction in plan.ramp:
            cap = None if fraction == plan.ramp[-1] else plan.direct_iterations or None
            previous = result = run(f"ramp x{fraction:g}", previous, single.scaled(fraction), cap=cap,
                                    where=where)
    returned = len(stages) - 1
    if result.converged:
        for margin in (m for m in plan.margin_ramp if m > plan.friction_margin):
            narrowed = dataclasses.replace(
                single, solve=dataclasses.replace(single.solve, friction_margin=margin, margin_ramp=()))
            spent = sum(stage["time_s"] for stage in stages)
            attempt = run(f"margin {margin:g}", result, narrowed, cap=plan.direct_iterations or None,
                          seconds=plan.margin_time_factor * spent, where=where)
            if not attempt.converged:
                break
            result, returned = attempt, len(stages) - 1
    result.stages = stages[:returned] + stages[returned + 1:]
    result.settings["robust"] = robust.describe()
    result.settings["robust"]["solve"]["friction_margin_reached"] = stages[returned]["friction_margin"]
    return result
