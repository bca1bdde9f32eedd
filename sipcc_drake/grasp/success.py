"""The grasp's own success conditions: what makes a balanced iterate a grasp that holds.

The paper's three absolute tests (penetration, gap, balance) are evaluated by the solver core;
this module adds the conditions of :class:`~sipcc_drake.grasp.settings.SuccessSettings`, each
measured at the returned pose with the returned forces:

* force and torque residuals relative to the object's weight m*g and size L;
* every loaded contact on its link's true surface (SceneGraph's exact point query on the
  registered collision geometry, not the solver's trilinear SDF);
* a complementarity gap that scales with the load;
* no link deeper in the object than the paper's 1 mm (L1 over links) on the exact geometry: the
  cloud points the SDF puts within its own error of a contact link are queried exactly, and so
  are those inside the bounding sphere of every collision mesh that may carry no force; what
  slips between cloud points is measured on the meshes (grasp.surface_penetration): the
  object's surface on a lattice at half the cloud spacing inside each link (a link's depth is
  the deeper of its cloud points' and its lattice samples');
* the links' corners and sharp edges no deeper in the object than the same 1 mm (L1 over links),
  the other direction, which the independent checker measures too;
* every loaded contact within a cloud spacing of a sharp object edge pushing within the
  friction cone about its link's outward normal (exact query), since the object's is undefined
  there;
* at least one loaded contact;
* no unfiltered pair of robot links overlapping (SceneGraph's pairwise signed distances).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from sipcc_drake.grasp.surface_penetration import SurfacePenetration
from sipcc_drake.sipcc.problem import SuccessCondition

logger = logging.getLogger(__name__)

#: the robot's unfiltered pairs are queried up to this signed distance (m): only overlaps matter
_PAIR_QUERY_DISTANCE = 0.0
#: a point's exact distance is looked for within this of its geometry (m); farther is +inf
#: (the query's cost grows steeply with it; figures: benchmarks/baselines/README.md)
_POINT_QUERY_DISTANCE = 0.005
#: per link, at most this many cloud points (those the SDF puts deepest) are queried exactly
_PENETRATION_CANDIDATES = 48
#: per force-free collision mesh, at most this many cloud points in its bounding sphere are queried
_CLEARANCE_CANDIDATES = 2000
#: the two exact penetration figures are tested this much (m) under their limit: the independent
#: checker measures them with trimesh on its own samples, which read deeper than libigl by up to
#: 30 um (a gripper finger's edge in the bowl's wall; 6 um on the Talos fingertips in the sphere)
_CHECKER_MARGIN = 5e-5


@dataclass(frozen=True)
class GraspFigures:
    """The figures behind the conditions, for the JSON (SI units; distances negative inside).

    contact_distances: (N,) exact signed distance of each index point to its link (nan when it
    carries no load: not queried). complementarity_gap: N*m, sum over loaded contacts of normal
    force times |exact distance|. self_penetration: m, deepest overlap of unfiltered pairs.
    """

    force_residual: float
    torque_residual: float
    n_loaded: int
    total_normal_force: float
    complementarity_gap: float
    contact_distances: np.ndarray
    max_contact_distance: float
    self_penetration: float
    #: m, L1 over links of each link's deepest exact penetration: the deeper of its candidate
    #: cloud points and the object lattice samples inside it (and the force-free meshes'); the
    #: SDF's figure instead when exact is False (the other conditions failed: not worth querying)
    penetration: float = 0.0
    penetration_exact: bool = False
    #: m, L1 over contact links of the deepest vertex or sharp-edge point inside the object; 0
    #: until exact (then the other conditions failed, and the test with them)
    link_feature_penetration: float = 0.0
    #: m, L1 over links of the candidate cloud points' exact penetration alone (and the
    #: force-free meshes'); nan unless exact
    cloud_penetration: float = float("nan")
    #: m, L1 over contact links of the deepest object lattice sample inside each; nan unless exact
    object_surface_penetration: float = float("nan")
    #: deg, the largest angle between a loaded contact's force and its link's surface normal, over
    #: the contacts within a cloud spacing of a sharp edge of the object (0 when there are none)
    edge_force_angle: float = 0.0


class GraspSuccessTest:
    """Evaluates the grasp's success conditions on a scene, at any q (one context, reused)."""

    def __init__(self, setup) -> None:
        self.setup = setup
        self.settings = setup.settings.success
        scene = setup.scene
        self._plant = scene.plant
        self._scene_graph = scene.scene_graph
        self._context = scene.diagram.CreateDefaultContext()
        self._plant_context = self._plant.GetMyMutableContextFromRoot(self._context)
        self._sg_context = self._scene_graph.GetMyContextFromRoot(self._context)
        weight = setup.mass * float(np.linalg.norm(setup.gravity_W))
        self.force_limit = self.settings.relative_force * weight
        self.torque_limit = self.settings.relative_torque * weight * setup.object_size
        # each contact link's collision geometries (a body may have several)
        self._link_geometries = [
            set(self._plant.GetCollisionGeometriesForBody(body)) for body in setup.distance.bodies
        ]
        # collision meshes of the robot that carry no force (a hand's restricted contact links, a
        # humanoid's legs) must stay out of the object too: (body, centre in B, bounding radius)
        used = {body.index() for body in setup.distance.bodies}
        inspector = self._scene_graph.model_inspector()
        self._clearance = []
        for index in self._plant.GetBodyIndices(scene.robot_instance):
            body = self._plant.get_body(index)
            if body.index() in used:
                continue
            for geometry in self._plant.GetCollisionGeometriesForBody(body):
                sphere = _bounding_sphere(inspector.GetShape(geometry))
                if sphere is None:
                    logger.warning("collision geometry %s of %s: not checked for clearance (no hull)",
                                   inspector.GetName(geometry), body.name())
                    continue
                centre_G, radius = sphere
                self._clearance.append((body, inspector.GetPoseInFrame(geometry).multiply(centre_G), radius))
        self.surface = SurfacePenetration(setup)
        self._robot_geometries = {
            geometry for index in self._plant.GetBodyIndices(scene.robot_instance)
            for geometry in self._plant.GetCollisionGeometriesForBody(self._plant.get_body(index))
        }

    def _query(self, q: np.ndarray):
        self._plant.SetPositions(self._plant_context, np.asarray(q, dtype=float))
        return self._scene_graph.get_query_output_port().Eval(self._sg_context)

    def exact_distances(self, q: np.ndarray, links: np.ndarray, points_W: np.ndarray) -> np.ndarray:
        """(N,) exact signed distance (m, negative inside) of each world point to contact link
        links[i]'s collision geometry at q; +inf when it is farther than 5 cm."""
        query = self._query(q)
        out = np.full(len(points_W), np.inf)
        for i, (link, p_W) in enumerate(zip(links, points_W)):
            wanted = self._link_geometries[int(link)]
            hits = _distances_to_point(query, np.asarray(p_W, dtype=float))
            for hit in hits:
                if hit.id_G in wanted:
                    out[i] = min(out[i], float(hit.distance))
        return out

    def self_penetration(self, q: np.ndarray) -> float:
        """Deepest overlap (m, >= 0) between two robot geometries whose pair is not filtered."""
        query = self._query(q)
        deepest = 0.0
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(_PAIR_QUERY_DISTANCE):
            if pair.id_A in self._robot_geometries and pair.id_B in self._robot_geometries:
                deepest = max(deepest, -float(pair.distance))
        return deepest

    def figures(self, problem, q: np.ndarray, Y: np.ndarray, Z: np.ndarray) -> GraspFigures:
        """Every figure the conditions test, at (q, Y, Z)."""
        setup = self.setup
        Y = np.asarray(Y)
        if len(Y):
            Z = np.asarray(Z, dtype=float).reshape(len(Y), problem.force_dim)
            normal = problem.normal_load(Z)  # summed over the load scenarios of a robust grasp
            s = problem.aggregate(q, Y, Z)[0]
            if problem.num_scenarios > 1:  # each scenario's own residual, unscaled
                s = problem.scenario_residuals(Y, Z)
        else:
            normal = np.zeros(0)
            s = np.concatenate([setup.mass * setup.gravity_W, np.zeros(3)])
            s = (s[None] + problem.scenario_wrenches).ravel()
        # every scenario's own residual must pass: the largest over them is tested
        s = np.asarray(s, dtype=float).reshape(-1, 6)
        loaded = normal > self.settings.loaded_force
        distances = np.full(len(Y), np.nan)
        gap = max_distance = 0.0
        if np.any(loaded):
            links, points = problem.split(Y[loaded])
            distances[loaded] = self.exact_distances(q, links, setup.cloud_W.points[points])
            max_distance = float(np.max(np.abs(distances[loaded])))
            # on the exact distances, as the checker measures it (unloaded points add nothing)
            gap = float(np.sum(normal[loaded] * np.abs(distances[loaded])))
        figures = GraspFigures(
            force_residual=float(np.max(np.linalg.norm(s[:, :3], axis=1))),
            torque_residual=float(np.max(np.linalg.norm(s[:, 3:], axis=1))),
            n_loaded=int(loaded.sum()),
            total_normal_force=float(np.sum(np.maximum(normal, 0.0))),
            complementarity_gap=gap,
            contact_distances=distances,
            max_contact_distance=max_distance,
            self_penetration=self.self_penetration(q),
            edge_force_angle=self.edge_force_angle(problem, q, Y, Z, loaded) if len(Y) else 0.0,
        )
        _, g_star = problem.deepest_points(q)
        sdf_penetration = float(np.sum(np.maximum(-np.asarray(g_star), 0.0)))
        if all(c.passed for c in self.conditions(figures)):
            parts = self.penetration_depths(problem, q)
            return dataclasses.replace(
                figures, penetration=float(self.exact_penetration_of(parts).sum()), penetration_exact=True,
                link_feature_penetration=float(parts["link_features"].sum()),
                cloud_penetration=float(parts["cloud"].sum() + parts["clearance"].sum()),
                object_surface_penetration=float(parts["object_surface"].sum()),
            )
        return dataclasses.replace(figures, penetration=sdf_penetration)

    @property
    def edge_force_limit(self) -> float:
        """deg, the edge_force_angle condition's limit: the friction cone's half-angle atan(mu)."""
        return float(np.degrees(np.arctan(self.setup.friction)))

    def _object_edge_tree(self):
        """A KD tree of the object's sharp-edge points in W (GraspSetup.edge_points_W), or None when
        it has none: built on first use."""
        if not hasattr(self, "_edge_tree"):
            points = np.asarray(self.setup.edge_points_W, dtype=float).reshape(-1, 3)
            self._edge_tree = cKDTree(points) if len(points) else None
        return self._edge_tree

    def edge_force_angle(self, problem, q: np.ndarray, Y: np.ndarray, Z: np.ndarray,
                         loaded: np.ndarray) -> float:
        """deg: the largest angle between a loaded contact's force (any scenario's) and its link's
        outward surface normal there, over the contacts within a cloud spacing of a sharp edge of
        the object.

        At an object edge the cloud point's normal is one face's, but the contact's normal is not
        defined by the object: a link touching the edge can only push along its own normal, within
        its friction cone. A force along a face normal that the link's surface cannot produce is a
        grasp on paper only (a gripper pinching a box on its vertical edges fell in both physics
        engines, with 48-78 % of its normal force on the edges). The solver's side of it:
        grasp.edge_contact."""
        tree = self._object_edge_tree() if np.any(loaded) else None
        if tree is None:
            return 0.0
        rows = np.flatnonzero(loaded)
        links, points = problem.split(Y[rows])
        p_W = self.setup.cloud_W.points[points]
        radius = self.setup.cloud_W.cloud_res
        near = tree.query(p_W, distance_upper_bound=radius)[0] <= radius
        if not near.any():
            return 0.0
        directions = problem.unit_wrenches(Y[rows])[:, :, :3]
        fields = problem.scenario_forces(np.asarray(Z, dtype=float).reshape(len(Y), problem.force_dim)[rows])
        query = self._query(q)
        worst = 0.0
        for k in np.flatnonzero(near):
            wanted = self._link_geometries[int(links[k])]
            hits = [h for h in _distances_to_point(query, p_W[k]) if h.id_G in wanted]
            if not hits:
                continue
            grad = np.array(min(hits, key=lambda h: float(h.distance)).grad_W, dtype=float)
            if not np.linalg.norm(grad) > 0.0:
                continue
            grad /= np.linalg.norm(grad)
            for field in fields:
                f = directions[k].T @ field[k]
                norm = float(np.linalg.norm(f))
                if norm > self.settings.loaded_force:
                    worst = max(worst, float(np.degrees(np.arccos(np.clip(f @ grad / norm, -1.0, 1.0)))))
        return worst

    def penetrating_candidates(self, problem, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(links (M,), cloud indices (M,)): per link, the cloud points the SDF puts within its own
        error (sdf_error_factor times its resolution) of the link or inside it, deepest first,
        at most _PENETRATION_CANDIDATES."""
        band = self.settings.sdf_error_factor * self.setup.settings.discretization.sdf_res
        distance = self.setup.distance
        _, g_star = distance.deepest_points(q)
        near = np.flatnonzero(np.asarray(g_star) <= band)
        links, points = [], []
        for link, (idx, d) in zip(near, distance.points_within_links(q, near, band)):
            order = np.argsort(d)[:_PENETRATION_CANDIDATES]
            links.append(np.full(order.size, link))
            points.append(idx[order])
        if not links:
            return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
        return np.concatenate(links).astype(int), np.concatenate(points).astype(int)

    def exact_penetration(self, problem, q: np.ndarray) -> np.ndarray:
        """(L + C,) the deepest exact penetration (m, >= 0) of the object into each contact link
        (its cloud points' or its lattice samples'), then into each of the C force-free meshes."""
        return self.exact_penetration_of(self.penetration_depths(problem, q))

    @staticmethod
    def exact_penetration_of(parts: dict[str, np.ndarray]) -> np.ndarray:
        """exact_penetration from penetration_depths' parts."""
        return np.concatenate([np.maximum(parts["cloud"], parts["object_surface"]), parts["clearance"]])

    def penetration_depths(self, problem, q: np.ndarray) -> dict[str, np.ndarray]:
        """Exact penetration depths (m, >= 0) at q: "cloud" (L,) of each contact link at its
        candidate cloud points, "object_surface" (L,) at the object's lattice samples near it
        (links the SDF puts within the band plus one cloud spacing of the cloud), "link_features"
        (L,) of its own vertices and sharp-edge points in the object, and "clearance" (C,) of
        each force-free collision mesh at the cloud points in its bounding sphere."""
        depths = np.zeros(self.setup.num_links)
        links, points = self.penetrating_candidates(problem, q)
        if links.size:
            d = self.exact_distances(q, links, self.setup.cloud_W.points[points])
            np.maximum.at(depths, links, np.maximum(-d, 0.0))
        reach = self.surface.band + self.setup.cloud_W.cloud_res
        _, g_star = self.setup.distance.deepest_points(q)
        near = np.flatnonzero(np.asarray(g_star) <= reach)
        return {
            "cloud": depths,
            "object_surface": self.surface.object_in_links(q, near),
            "link_features": self.surface.links_in_object(q, np.arange(self.setup.num_links)),
            "clearance": self.clearance_penetration(q),
        }

    def clearance_penetration(self, q: np.ndarray) -> np.ndarray:
        """(C,) per force-free collision mesh, the deepest exact penetration (m, >= 0) of the cloud
        points within its bounding sphere (the nearest _CLEARANCE_CANDIDATES to its centre)."""
        out = np.zeros(len(self._clearance))
        if not self._clearance:
            return out
        cloud = self.setup.cloud_W.points
        lo, hi = cloud.min(axis=0), cloud.max(axis=0)
        query = self._query(q)
        for k, (body, centre_B, radius) in enumerate(self._clearance):
            centre_W = self._plant.EvalBodyPoseInWorld(self._plant_context, body).multiply(centre_B)
            if np.linalg.norm(np.maximum(np.maximum(lo - centre_W, centre_W - hi), 0.0)) > radius:
                continue  # the sphere misses the cloud's box
            d2 = np.einsum("ij,ij->i", cloud - centre_W, cloud - centre_W)
            near = np.flatnonzero(d2 <= radius * radius)
            if near.size == 0:
                continue
            near = near[np.argsort(d2[near])[:_CLEARANCE_CANDIDATES]]
            wanted = set(self._plant.GetCollisionGeometriesForBody(body))
            deepest = 0.0
            for p_W in cloud[near]:
                for hit in query.ComputeSignedDistanceToPoint(p_W, 0.0):
                    if hit.id_G in wanted:
                        deepest = max(deepest, -float(hit.distance))
            out[k] = deepest
        return out

    def conditions(self, figures: GraspFigures) -> list[SuccessCondition]:
        """The SuccessSettings conditions on the figures, in a fixed order."""
        st = self.settings
        return [
            SuccessCondition("force_residual", figures.force_residual, self.force_limit, "N"),
            SuccessCondition("torque_residual", figures.torque_residual, self.torque_limit, "N*m"),
            SuccessCondition(
                "loaded_contacts_missing", float(max(st.min_loaded_contacts - figures.n_loaded, 0)),
                0.5, "count",
            ),
            SuccessCondition("contact_distance", figures.max_contact_distance, st.contact_distance, "m"),
            SuccessCondition(
                "complementarity_gap_per_load", figures.complementarity_gap,
                st.gap_per_newton * figures.total_normal_force, "N*m",
            ),
            SuccessCondition("complementarity_gap_exact", figures.complementarity_gap,
                             st.complementarity_gap, "N*m"),
            SuccessCondition("self_penetration", figures.self_penetration, st.self_penetration, "m"),
            SuccessCondition("edge_force_angle", figures.edge_force_angle, self.edge_force_limit, "deg"),
        ]

    def refused_between_cloud_points(self, figures: GraspFigures, object_surface: bool = False) -> bool:
        """Whether measured figures fail a penetration condition for what the cloud points cannot
        see: the links' features in the object, or (object_surface) the object's lattice in the
        links beyond what its cloud points show."""
        limit = self.settings.penetration - _CHECKER_MARGIN
        if not figures.penetration_exact:
            return False
        lattice_only = figures.penetration > limit and figures.cloud_penetration <= limit
        return bool(figures.link_feature_penetration > limit or (object_surface and lattice_only))

    def conditions_with_penetration(self, figures: GraspFigures) -> list[SuccessCondition]:
        """conditions() and the exact penetrations' (the object into the links: an SDF estimate
        until the others pass; the links' features into the object: 0 until then), each tested
        _CHECKER_MARGIN under SuccessSettings.penetration."""
        limit = self.settings.penetration - _CHECKER_MARGIN
        return self.conditions(figures) + [
            SuccessCondition("exact_penetration", figures.penetration, limit, "m"),
            SuccessCondition("feature_penetration", figures.link_feature_penetration, limit, "m"),
        ]


def _bounding_sphere(shape) -> tuple[np.ndarray, float] | None:
    """(centre (3,) in the geometry's frame, radius m) enclosing a SceneGraph shape; None when unknown."""
    if hasattr(shape, "GetConvexHull"):  # Mesh and Convex
        hull = shape.GetConvexHull()
        vertices = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    elif hasattr(shape, "size"):  # Box
        vertices = 0.5 * np.array(np.meshgrid(*[[-1.0, 1.0]] * 3)).reshape(3, -1).T * shape.size()
    elif hasattr(shape, "radius") and hasattr(shape, "length"):  # Cylinder, Capsule
        r, h = shape.radius(), shape.length()
        return np.zeros(3), float(np.hypot(r, 0.5 * h) + r)
    elif hasattr(shape, "radius"):  # Sphere
        return np.zeros(3), float(shape.radius())
    else:
        return None
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    return centre, float(np.max(np.linalg.norm(vertices - centre, axis=1)))


def _distances_to_point(query, p_W: np.ndarray) -> list:
    """SceneGraph's signed distances (m, negative inside) to p_W within _POINT_QUERY_DISTANCE.

    Drake refuses a point near a mesh edge whose two triangles fold very sharply (RuntimeError
    "very sharp edge", seen on a Psyonic hand mesh): then the query is repeated within 2 mm and
    0.5 mm (leaving the farther geometry out), and if it still fails the point gets no exact
    distance (+inf: the SDF's figures stand for it), with a warning."""
    for radius in (_POINT_QUERY_DISTANCE, 2e-3, 5e-4):
        try:
            return query.ComputeSignedDistanceToPoint(p_W, radius)
        except RuntimeError as e:
            error = e
    logger.warning("exact distance to point %s not measured (Drake: %s)", np.round(p_W, 5), error)
    return []
