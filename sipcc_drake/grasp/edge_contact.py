"""Contacts at an object's sharp edges: only a link lying flush on the point's face may push there.

A cloud point within a spacing or two of a sharp edge carries the normal of its own face (the
friction pyramid and the balance use it), but a link touching the edge at a tilt pushes along
its own normal, within its own cone: the force the MPCC gives such a point is one the link
cannot apply (a gripper pinching a box on its vertical edges squeezed 10-24 N, half of it on
the edges, and the box fell in both physics engines). For each such index point [link, point]
the grasp adds one load-gated row (SipccProblem.gated_rows)

    h(q) = g(q, [link, probe]) - g(q, [link, point]) - |p_probe - p_point| sin(max_tilt) <= 0,

with probe the cloud point a little farther from the edge on the same face
(geometry.edge_probes) and g the same SDF distance the contact rows use (its q-gradient comes
with it). A link flush on the face has the same distance at both; one tilted by a about the
edge opens a gap of about |p_probe - p_point| sin(a) over the face. The points' pyramids are
narrowed to tan(atan(mu) - max_tilt): a force in them lies inside the cone about any link
normal within max_tilt of the face's.
"""

from __future__ import annotations

import numpy as np

from sipcc_drake.geometry.edge_probes import NO_EDGE
from sipcc_drake.grasp.settings import EdgeContactSettings
from sipcc_drake.grasp.setup import GraspSetup


def narrowed_friction(friction: float, max_tilt_deg: float) -> float:
    """tan(atan(friction) - max_tilt), at least 0: the pyramid at an edge point (friction: the
    coefficient the other points use; max_tilt_deg: degrees)."""
    return float(np.tan(max(np.arctan(friction) - np.radians(max_tilt_deg), 0.0)))


class EdgeContact:
    """The load-gated rows and narrowed pyramids of the index points near an object's sharp edges.

    setup: its edge_probes (GraspSetup) say which cloud points are near an edge and where their
    probes are; settings: EdgeContactSettings. link_columns: (L, n) bool, the entries of q that
    move each contact link (the rows' sparsity).
    """

    def __init__(self, setup: GraspSetup, settings: EdgeContactSettings, link_columns: np.ndarray) -> None:
        self.setup, self.settings, self.link_columns = setup, settings, link_columns
        probes = np.asarray(setup.edge_probes, dtype=np.int64)
        if probes.shape != (len(setup.cloud_W.points),):  # a setup built without them
            probes = np.full(len(setup.cloud_W.points), NO_EDGE, dtype=np.int64)
        self.probes = probes
        self._sin_tilt = float(np.sin(np.radians(settings.max_tilt_deg)))

    @property
    def active(self) -> bool:
        """Whether any cloud point is near a sharp edge and the settings ask for the rows."""
        return bool(self.settings.enabled and np.any(self.probes != NO_EDGE))

    def near_edge(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: which cloud points (indices (N,)) lie near a sharp edge (probe or not)."""
        if not self.settings.enabled:
            return np.zeros(len(points), dtype=bool)
        return self.probes[np.asarray(points, dtype=np.int64)] != NO_EDGE

    def rows(self, links: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(K,) int: the index points (links, points: (N,) ids) that get a row: near an edge, with a
        probe, on a link that may carry force."""
        if not self.settings.enabled or not len(points):
            return np.zeros(0, dtype=np.int64)
        gated = self.probes[points] >= 0
        if self.setup.clear_links:
            gated &= ~np.isin(links, self.setup.clear_links)
        return np.flatnonzero(gated)

    def _pairs(self, links: np.ndarray, points: np.ndarray, rows: np.ndarray):
        links, points = links[rows], points[rows]
        probes = self.probes[points]
        cloud = self.setup.cloud_W.points
        allowance = np.linalg.norm(cloud[probes] - cloud[points], axis=1) * self._sin_tilt
        return links, points, probes, allowance

    def values(self, q: np.ndarray, links: np.ndarray, points: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(K,) m: h at q of the rows (indices into links, points), negative where a link may push."""
        links, points, probes, allowance = self._pairs(links, points, rows)
        distance = self.setup.distance
        both = distance.distances_only(q, np.concatenate([links, links]), np.concatenate([probes, points]))
        K = len(rows)
        return both[:K] - both[K:] - allowance

    def values_and_jacobian(self, q: np.ndarray, links: np.ndarray, points: np.ndarray,
                            rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """h (K,) m and dh/dq (K, n) of the rows."""
        links, points, probes, allowance = self._pairs(links, points, rows)
        g, J = self.setup.distance.distances(q, np.concatenate([links, links]),
                                             np.concatenate([probes, points]))
        g, J = np.asarray(g, dtype=float).ravel(), np.asarray(J, dtype=float)
        K = len(rows)
        return g[:K] - g[K:] - allowance, J[:K] - J[K:]

    def sparsity(self, links: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(K, n) bool: the entries of q that move each row's link."""
        return self.link_columns[links[rows]]

    def friction(self, friction: float) -> float:
        """The narrowed pyramid coefficient of the points near an edge (narrowed_friction)."""
        return narrowed_friction(friction, self.settings.max_tilt_deg)
