"""The stable-grasp SIPCC (paper Sec. IV): a robot holds a fixed object in balance.

x is the robot's configuration q. An index point is a row ``[link, point]``:
contact link ``link`` against object cloud point ``point``. g is the point's
signed distance to the link (negative inside). z = (6 friction-edge
magnitudes, normal magnitude) >= 0; complementarity acts on the normal.
Because the object is fixed and index points lie on it, force and torque
balance are linear in z and independent of q.
"""

from __future__ import annotations

import logging

import numpy as np
from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint

from sipcc_drake.errors import InputError
from sipcc_drake.geometry.recent import RecentResults
from sipcc_drake.grasp.edge_contact import EdgeContact
from sipcc_drake.grasp.feature_clearance import FeatureClearance
from sipcc_drake.grasp.friction import force_directions, pyramid_matrix
from sipcc_drake.grasp.setup import GraspSetup
from sipcc_drake.grasp.success import GraspFigures, GraspSuccessTest
from sipcc_drake.sipcc.problem import SipccProblem

logger = logging.getLogger(__name__)

#: Gauss-Newton steps of GraspProblem.refine at most (each one exact query per loaded contact)
_REFINE_STEPS = 4
#: Levenberg-Marquardt damping of GraspProblem.refine, relative to the largest diagonal of J J^T
_REFINE_DAMPING = 1e-3


def index_point_ids(Y: np.ndarray, num_links: int, num_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Grasp index points (N, 2) float ``[link, cloud point]`` -> (link ids, point ids), int64 (N,).

    The solver core keeps every problem's index points as float rows (see SipccProblem); the
    grasp's rows hold integer ids, and this is the one place they are turned back into ids.
    InputError unless Y is (N, 2) of whole numbers with links in [0, num_links) and cloud
    points in [0, num_points).
    """
    Y = np.asarray(Y)
    if Y.ndim != 2 or Y.shape[1] != 2:
        raise InputError(f"grasp index points must be an (N, 2) array of [link, cloud point] ids, "
                         f"got shape {Y.shape}")
    if not len(Y):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    # the cast is exact for whole numbers; NaN and inf fail the comparison (checked before the cast)
    ids = Y.astype(np.int64) if np.isfinite(Y).all() else None
    if ids is None or not (ids == Y).all():
        raise InputError("grasp index points must hold whole-number [link, cloud point] ids, "
                         "got fractional or non-finite entries")
    low, high = ids.min(axis=0), ids.max(axis=0)
    for column, count, what in ((0, num_links, "link"), (1, num_points, "cloud point")):
        if low[column] < 0 or high[column] >= count:
            raise InputError(f"grasp index points: {what} ids must be in [0, {count}), "
                             f"got {int(low[column])}..{int(high[column])}")
    links, points = ids[:, 0].copy(), ids[:, 1].copy()
    return links, points


class GraspProblem(SipccProblem):
    """SIPCC of a robot holding an object in force and torque balance under gravity."""

    index_dim = 2
    num_aggregate = 6
    aggregate_is_linear = True
    #: load scenarios, each with its own force field (RobustGraspProblem: 1 + disturbances)
    num_scenarios = 1
    scenario_names: tuple[str, ...] = ("gravity",)
    #: (S, 6) what each scenario adds to the weight's wrench, N and N*m (here none)
    scenario_wrenches = np.zeros((1, 6))

    def __init__(self, setup: GraspSetup, q_start: np.ndarray) -> None:
        self.setup = setup
        plant = setup.plant
        self.num_variables = plant.num_positions()
        q_start = np.asarray(q_start, dtype=float)
        if q_start.shape != (self.num_variables,) or not np.all(np.isfinite(q_start)):
            raise InputError(
                f"start configuration must be {self.num_variables} finite numbers, "
                f"got shape {q_start.shape}"
            )
        self.q_start = q_start
        contact = setup.settings.contact
        self.num_edges = contact.num_friction_edges
        self.force_dim = self.num_edges + 1
        self.normal_force_index = self.num_edges
        self._pyramid = pyramid_matrix(setup.friction * (1.0 - contact.friction_margin), self.num_edges)
        self._lower, self._upper = setup.scene.joint_limits()
        self._link_columns = self._link_dependencies()
        #: the load-gated rows and narrowed pyramids at the object's sharp edges (grasp.edge_contact)
        self.edge_contact = EdgeContact(setup, setup.settings.edge_contact, self._link_columns)
        self._edge_pyramid = pyramid_matrix(
            self.edge_contact.friction(setup.friction * (1.0 - contact.friction_margin)), self.num_edges)
        objective = setup.settings.objective
        self._start_weight = objective.start_weight
        self._force_weight = objective.force_weight
        self._aggregate_memo: RecentResults[tuple[np.ndarray, np.ndarray]] = RecentResults(4)
        #: (spacing, cloud indices) of the last thinned cloud (guard_points)
        self._thinned: tuple[float, np.ndarray] | None = None
        self._success_test: GraspSuccessTest | None = None
        self._figures_memo: RecentResults[GraspFigures] = RecentResults(4)
        self._feature_clearance: FeatureClearance | None = None
        #: the success test refused an iterate for its links' features (feature_rows_active)
        self._features_refused = False
        #: the success test refused an iterate for a push at an object edge (edge_rows_active)
        self._edge_refused = False

    # ----- helpers ----------------------------------------------------------
    def _link_dependencies(self) -> np.ndarray:
        """(L, n) bool: the position entries that move each contact link."""
        plant = self.setup.plant
        parent_joint = {}
        for index in plant.GetJointIndices():
            joint = plant.get_joint(index)
            parent_joint[joint.child_body().index()] = joint
        columns = np.zeros((self.setup.num_links, self.num_variables), dtype=bool)
        world = plant.world_body().index()
        for i, body in enumerate(self.setup.distance.bodies):
            current = body.index()
            while current != world and current in parent_joint:
                joint = parent_joint[current]
                start, count = joint.position_start(), joint.num_positions()
                columns[i, start : start + count] = True
                current = joint.parent_body().index()
        return columns

    def split(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index-point rows to (link indices, cloud point indices), both int (N,), checked by
        index_point_ids (whole numbers, within this setup's links and cloud)."""
        return index_point_ids(Y, self.setup.num_links, len(self.setup.cloud_W.points))

    @staticmethod
    def join(links: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(N, 2) float index-point rows from link and point indices (the inverse of split)."""
        return np.column_stack([links, points]).astype(float)

    def unit_wrenches(self, Y: np.ndarray) -> np.ndarray:
        """(N, r, 6): the wrench [force; torque about the CoM] of a unit z component at each point."""
        _, points = self.split(Y)
        # per call, not for the whole cloud up front (10^5 points: tens of ms at every setup)
        directions = force_directions(self.setup.cloud_W.normals[points], self.num_edges)  # (N, r, 3)
        arms = self.setup.cloud_W.points[points] - self.setup.com_W  # (N, 3)
        torques = np.cross(arms[:, None, :], directions)
        return np.concatenate([directions, torques], axis=2)

    def scenario_forces(self, Z: np.ndarray) -> np.ndarray:
        """(S, N, r) the force field of each load scenario in Z (here S = 1: Z itself)."""
        return np.asarray(Z, dtype=float)[None]

    def scenario_residuals(self, Y: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """(S, 6) each scenario's balance residual [force N; torque N*m] (here S = 1)."""
        s0, B = self._aggregate_matrices(Y)
        return (s0 + B @ np.asarray(Z, dtype=float).ravel()).reshape(1, 6)

    # ----- SipccProblem -----------------------------------------------------
    def variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint limits of q, (nq,) each (copies)."""
        return self._lower.copy(), self._upper.copy()

    def constraint(self, x: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances (N,) m of the index points to their links at q = x, and d/dq (N, nq)."""
        links, points = self.split(Y)
        return self.setup.distance.distances(x, links, points)

    def constraint_values(self, x: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """The signed distances of constraint, without the gradient."""
        links, points = self.split(Y)
        return self.setup.distance.distances_only(x, links, points)

    def constraint_sparsity(self, Y: np.ndarray) -> np.ndarray:
        """(N, nq) bool: the entries of q that move each index point's link."""
        links, _ = self.split(Y)
        return self._link_columns[links]

    def deepest_points(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each link's deepest cloud point at q = x: index points (L, 2) and their distances (L,) m."""
        points, values = self.setup.distance.deepest_points(x)
        links = np.arange(len(points))
        return self.join(links, points), np.asarray(values, dtype=float)

    def violating_points(self, x: np.ndarray, threshold: float, max_per_group: int) -> np.ndarray:
        """Per link, up to max_per_group cloud points at or below threshold, spread by
        farthest-point order."""
        links, points = [], []
        distance = self.setup.distance
        cloud = self.setup.cloud_W.points
        _, g_star = distance.deepest_points(x)
        violating = np.flatnonzero(g_star <= threshold)
        for link, (idx, d) in zip(violating, distance.points_within_links(x, violating, threshold)):
            if idx.size == 0:
                continue
            near = cloud.take(idx, axis=0)
            chosen = [int(np.argmin(d))]  # the deepest first, then the farthest from those chosen
            gap = np.linalg.norm(near - near[chosen[0]], axis=1)
            while len(chosen) < min(max_per_group, idx.size):
                nxt = int(np.argmax(gap))
                if gap[nxt] <= 0.0:
                    break
                chosen.append(nxt)
                gap = np.minimum(gap, np.linalg.norm(near - near[nxt], axis=1))
            links.extend([link] * len(chosen))
            points.extend(idx[chosen].tolist())
        return self.join(np.array(links, dtype=int), np.array(points, dtype=int))

    def guard_points(self, x: np.ndarray) -> np.ndarray:
        """Per link within reach, its closest points of the thinned cloud (GuardPointSettings);
        none for a solid object, where a link entering it is caught by its deepest point."""
        settings = self.setup.settings.guards
        if not self.setup.wall_thickness < settings.max_wall_thickness:
            return np.zeros((0, self.index_dim))
        distance = self.setup.distance
        subset = self._thinned_cloud(settings.spacing)
        _, g_star = distance.deepest_points(x)
        links, points = [], []
        for link in np.flatnonzero(g_star <= settings.distance).tolist():
            p_G = distance.points_in_link_frame(x, link, subset)
            near = np.flatnonzero(distance.box_distances_in_link_frame(link, p_G) <= settings.distance)
            if not near.size:
                continue
            g = distance.field_set.distance(np.full(near.size, link), p_G[near])
            order = np.argsort(g, kind="stable")
            order = order[g[order] <= settings.distance][: settings.max_per_link]
            links.extend([link] * order.size)
            points.extend(subset[near[order]].tolist())
        return self.join(np.array(links, dtype=int), np.array(points, dtype=int))

    def _thinned_cloud(self, spacing: float) -> np.ndarray:
        """Cloud indices, the first point of each occupied spacing-sized cube (sorted)."""
        if self._thinned is None or self._thinned[0] != spacing:
            cloud = self.setup.cloud_W.points
            cells = np.floor((cloud - cloud.min(axis=0)) / spacing).astype(np.int64)
            dims = cells.max(axis=0) + 1
            keys = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
            _, first = np.unique(keys, return_index=True)
            self._thinned = (spacing, np.sort(first))
        return self._thinned[1]

    def index_distance(self, Y_a: np.ndarray, Y_b: np.ndarray) -> np.ndarray:
        """(N_a, N_b) distances in m between the index points' cloud points; inf across links."""
        links_a, points_a = self.split(Y_a)
        links_b, points_b = self.split(Y_b)
        cloud = self.setup.cloud_W.points
        diff = cloud[points_a][:, None, :] - cloud[points_b][None, :, :]
        dist = np.linalg.norm(diff, axis=2)
        dist[links_a[:, None] != links_b[None, :]] = np.inf
        return dist

    def conic_matrix(self, Y: np.ndarray) -> np.ndarray:
        """The friction pyramid's rows for each index point, (N, m_h, r).

        An index point on a link that must stay clear (GraspSetup.clear_links) gets the row
        -sum(z) >= 0 instead, which with z >= 0 leaves it no force.
        """
        A = np.broadcast_to(self._pyramid, (len(Y),) + self._pyramid.shape).copy()
        if len(Y) and self.edge_rows_active:
            _, points = self.split(Y)
            A[self.edge_contact.near_edge(points)] = self._edge_pyramid
        if self.setup.clear_links and len(Y):
            links, _ = self.split(Y)
            A[np.isin(links, self.setup.clear_links)] = -1.0
        return A

    def gated_row_points(self, Y: np.ndarray) -> np.ndarray:
        """The index points near an object's sharp edge that have a probe (grasp.edge_contact)."""
        if not len(Y) or not self.edge_rows_active:
            return np.zeros(0, dtype=np.int64)
        return self.edge_contact.rows(*self.split(Y))

    def gated_rows(self, x: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The edge rows h (K,) m at q = x, with dh/dq (K, nq): a link pushing at an edge point
        lies flush on its face (grasp.edge_contact)."""
        rows = self.gated_row_points(Y)
        if not rows.size:
            return np.zeros(0), np.zeros((0, self.num_variables))
        links, points = self.split(Y)
        return self.edge_contact.values_and_jacobian(x, links, points, rows)

    def gated_rows_values(self, x: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """h of gated_rows without its Jacobian."""
        rows = self.gated_row_points(Y)
        if not rows.size:
            return np.zeros(0)
        links, points = self.split(Y)
        return self.edge_contact.values(x, links, points, rows)

    def gated_rows_sparsity(self, Y: np.ndarray) -> np.ndarray:
        """(K, nq) bool: the entries of q that move each edge row's link."""
        rows = self.gated_row_points(Y)
        links, _ = self.split(Y)
        return self.edge_contact.sparsity(links, rows)

    def aggregate_linear(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The balance s = s0 + B vec(Z): s0 (6,) the weight's wrench, B (6, N r) the unit wrenches."""
        s0, B = self._aggregate_matrices(Y)
        return s0.copy(), B.copy(order="K")  # the layout of B (a transposed view) kept

    def _aggregate_matrices(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s0, B) of aggregate_linear, kept for the last few index sets (the line search
        evaluates s at several trials with one Y): not to be modified by the caller."""
        Y = np.asarray(Y)
        key = (Y.shape, Y.dtype.str, Y.tobytes())
        memo = self._aggregate_memo.get(key)
        if memo is not None:
            return memo
        s0 = np.concatenate([self.setup.mass * self.setup.gravity_W, np.zeros(3)])
        wrenches = self.unit_wrenches(Y)  # (N, r, 6)
        B = wrenches.reshape(-1, 6).T  # column i*r + j
        self._aggregate_memo.put(key, (s0, B))
        return s0, B

    def aggregate(self, x, Y, Z):
        """The balance residual s (6,), N and N*m, with ds/dx (zero) and ds/dZ."""
        s0, B = self._aggregate_matrices(Y)
        s = s0 + B @ np.asarray(Z, dtype=float).ravel()
        return s, np.zeros((6, self.num_variables)), B.copy(order="K")

    def objective(self, x, Y, Z):
        """The weighted squared distance from the start plus the weighted normal forces, with its
        gradients in x and vec(Z)."""
        dq = np.asarray(x, dtype=float) - self.q_start
        Z = np.asarray(Z, dtype=float)
        f = self._start_weight * float(dq @ dq)
        grad_x = 2.0 * self._start_weight * dq
        grad_z = np.zeros(Z.size)
        if Z.size:
            f += self._force_weight * float(Z[:, self.normal_force_index].sum())
            grad_z.reshape(Z.shape)[:, self.normal_force_index] = self._force_weight
        return f, grad_x, grad_z

    def objective_closed_form(self, Y):
        """objective as (Q, b, c, w): x^T Q x / 2 + b . x + c + w . vec(Z)."""
        n = self.num_variables
        w = self._start_weight
        Q = 2.0 * w * np.eye(n)
        b = -2.0 * w * self.q_start
        c = w * float(self.q_start @ self.q_start)
        weights = np.zeros((len(Y), self.force_dim))
        weights[:, self.normal_force_index] = self._force_weight
        return Q, b, c, weights.ravel()

    def add_extra_constraints(self, prog, x_vars):
        """The mimic couplings as linear equalities and, when enabled, the self-collision bound and
        the links' sharp features kept out of the object (FeatureClearanceSettings)."""
        bindings = []
        for joint, mimicked, multiplier, offset in self.setup.scene.robot.couplings:
            plant = self.setup.plant
            a = plant.GetJointByName(joint).position_start()
            b = plant.GetJointByName(mimicked).position_start()
            # q_a - multiplier * q_b = offset
            bindings.append(
                prog.AddLinearEqualityConstraint(
                    np.array([[1.0, -float(multiplier)]]),
                    np.array([float(offset)]),
                    [x_vars[a], x_vars[b]],
                )
            )
        settings = self.setup.settings.self_collision
        if settings.enabled:
            constraint = self._self_collision_constraint()
            if constraint is not None:
                bindings.append(prog.AddConstraint(constraint, x_vars))
        if self.feature_rows_active:
            bindings.append(self.feature_clearance.add_to(prog, x_vars))
        return bindings

    @property
    def feature_rows_active(self) -> bool:
        """Whether the MPCCs get the feature rows: when enabled, from the start with from_start,
        else once the success test has refused an iterate for what lies between the cloud points
        (GraspSuccessTest.refused_between_cloud_points; the rows then
        join every later MPCC of this solve; the merit, whose constraints are fixed at the start
        of a solve, does not see them). A grasp whose links never go in that way (the gripper's,
        the humanoid's: Table I) is solved as without them."""
        settings = self.setup.settings.feature_clearance
        return settings.enabled and (settings.from_start or self._features_refused)

    @property
    def edge_rows_active(self) -> bool:
        """Whether the MPCCs get the edge rows and narrowed pyramids (grasp.edge_contact): with
        EdgeContactSettings.from_start (the default) from the first, else once the success test
        has refused an iterate for a push at an object edge outside its link's cone
        (edge_force_angle); they then join every later MPCC of this solve."""
        settings = self.setup.settings.edge_contact
        return self.edge_contact.active and (settings.from_start or self._edge_refused)

    @property
    def feature_clearance(self) -> FeatureClearance:
        """The links' sharp features kept out of the object (grasp.feature_clearance), built on first use."""
        if self._feature_clearance is None:
            self._feature_clearance = FeatureClearance(
                self.setup, self.setup.settings.feature_clearance, self._link_columns
            )
        return self._feature_clearance

    def _self_collision_constraint(self):
        if getattr(self, "_collision_constraint", None) is None:
            settings = self.setup.settings.self_collision
            scene = self.setup.scene
            self._diagram_context = scene.diagram.CreateDefaultContext()
            plant_context = scene.plant.GetMyMutableContextFromRoot(self._diagram_context)
            try:
                self._collision_constraint = MinimumDistanceLowerBoundConstraint(
                    scene.plant,
                    settings.min_distance,
                    plant_context,
                    None,
                    settings.influence_distance,
                )
            except RuntimeError as e:  # no candidate pairs: nothing to avoid
                logger.warning("self-collision constraint not added: %s", e)
                self._collision_constraint = False
        return self._collision_constraint or None

    def success_conditions(self, x, Y, Z):
        """The grasp's success conditions at (x, Y, Z), penetration included."""
        return self.success_test.conditions_with_penetration(self.success_figures(x, Y, Z))

    def refine(self, x, Y, Z):
        """q moved (damped Gauss-Newton) so that every loaded contact's exact distance to its link
        is zero and no cloud point is exactly inside a link: the SDF's trilinear error, tenths
        of a millimetre at coarse grids, then separates neither. Y and Z, and with them the
        balance (independent of q), are unchanged; the caller re-tests everything. None when
        nothing is loaded."""
        Y = np.asarray(Y)
        if not len(Y):
            return None
        Z = np.asarray(Z, dtype=float).reshape(len(Y), self.force_dim)
        success = self.setup.settings.success
        loaded = self.normal_load(Z) > success.loaded_force  # in any scenario
        if not np.any(loaded):
            return None
        test = self.success_test
        cloud = self.setup.cloud_W.points
        links, points = self.split(Y[loaded])
        target = 0.1 * success.contact_distance
        q = np.asarray(x, dtype=float).copy()
        for _ in range(_REFINE_STEPS):
            d = test.exact_distances(q, links, cloud[points])
            if not np.all(np.isfinite(d)):
                return None
            # cloud points exactly inside a link are pushed out to its surface as well
            c_links, c_points = test.penetrating_candidates(self, q)
            c_d = test.exact_distances(q, c_links, cloud[c_points]) if c_links.size else np.zeros(0)
            inside = np.isfinite(c_d) & (c_d < -target)
            if np.max(np.abs(d)) <= target and not np.any(inside):
                break
            rows_links = np.concatenate([links, c_links[inside]])
            rows_points = np.concatenate([points, c_points[inside]])
            residual = np.concatenate([d, c_d[inside]])
            _, J = self.constraint(q, self.join(rows_links, rows_points))  # the SDF's gradient
            # damped least norm: several contacts on one rigid link make J nearly rank-deficient
            JJt = J @ J.T
            damping = _REFINE_DAMPING * max(float(np.max(np.diag(JJt))), 1e-12)
            dq = J.T @ np.linalg.solve(JJt + damping * np.eye(len(residual)), -residual)
            q = np.clip(q + dq, self._lower, self._upper)
        return q

    @property
    def success_test(self) -> GraspSuccessTest:
        """The grasp's success test, built on first use."""
        if self._success_test is None:
            self._success_test = GraspSuccessTest(self.setup)
        return self._success_test

    def success_figures(self, x, Y, Z) -> GraspFigures:
        """The figures of the grasp's success conditions at (x, Y, Z) (the last few kept)."""
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (x, Y, Z)]
        key = tuple((a.shape, a.tobytes()) for a in arrays)
        figures = self._figures_memo.get(key)
        if figures is None:
            figures = self.success_test.figures(self, *arrays)
            self._figures_memo.put(key, figures)
            if (not self._edge_refused and self.edge_contact.active
                    and figures.edge_force_angle > self.success_test.edge_force_limit):
                logger.info("a loaded contact at an object edge pushes %.3g deg from its link's normal: "
                            "edge rows join the MPCC", figures.edge_force_angle)
                self._edge_refused = True
            if (figures.penetration_exact and not self._features_refused
                    and self.success_test.refused_between_cloud_points(
                        figures, self.setup.settings.feature_clearance.object_features)):
                logger.info("%.3g mm of links in the object, %.3g mm of it in them between its cloud points: "
                            "feature rows join the MPCC", 1e3 * figures.link_feature_penetration,
                            1e3 * figures.penetration)
                self._features_refused = True
        return figures

    def describe_index_points(self, Y: np.ndarray) -> list[str]:
        """"link:point" for each index point."""
        links, points = self.split(Y)
        return [f"{self.setup.link_names[link]}:{p}" for link, p in zip(links, points)]
