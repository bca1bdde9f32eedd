"""Starts that pinch a thin wall of the object between the fingers (ours; the paper has none).

The approach candidates (grasp.auto_starts) centre the palm on the object's centre of mass. On a
wide thin-walled object that gives cradles: the gripper's bowl (0.26 m across, 3 mm wall) rests
on its fingers under the foot ring, and such contacts cannot hold a sideways push of half its
weight (grasp/contact_capacity.py). A pinch of the wall, fingers on both of its faces, can resist
a push in any direction through the squeeze. This module finds where such a pinch fits and
places the palm there.

A pinch site, for an approach direction a and closing direction c (the candidates' twelve,
auto_starts.candidate_directions) and the hand's grip axis g (c, or across it for a parallel
gripper; PalmSpec.grip_in_palm): in the strip of the object's cloud across g as wide as the palm
(|p . (a x g)| <= the palm's smaller half-extent, about the centre of mass), a window along g as
wide as the hand's opening (PalmSpec.opening), and in it the band of points within ``depth`` of
the first point the palm meets along a. The window is a site when that band is at most
``thin_fraction`` of the opening thick along g and leaves at least ``clearance_fraction`` of
the opening free on each side of it, so that the open fingers reach past both faces of the wall.
The palm is then centred on the band (along g) and placed as a candidate is
(grasp.starts.palm_pose_along): facing along a, its face a standoff in front of the band, but in
the open (``far``) posture, backed off until no link is closer than half the standoff. Open, the
fingers reach past both faces of the wall; in the ``close`` posture the gripper's fingertips are
19 mm apart, the back-off lifts them 4 cm above the bowl's rim, and the plain solve from there
stalled (60 iterations, the palm on the rim), where from the open posture it converged in 13 to
a grasp of five links on both faces whose contacts hold all six pushes.

Sites are ranked by their distance from the centre of mass across a (the lever of the weight
about the pinch), then by thickness, then in the directions' order. A solid object (the sphere,
the box) has none: its first band reaches across the whole window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sipcc_drake.grasp.auto_starts import candidate_directions
from sipcc_drake.grasp.starts import PalmSpec, back_off_along, configuration_from, palm_pose_along


@dataclass(frozen=True)
class PinchSettings:
    """Where a pinch fits (see the module docstring).

    depth_fraction: the band is the points within this fraction of the opening of the first
        point met along the approach (dimensionless; 0.5: the fingers grip the wall as deep as
        half their opening).
    thin_fraction: a band at most this fraction of the opening thick along the grip axis is a
        wall (dimensionless; 0.5).
    clearance_fraction: free room the band must leave inside the window on each side, a fraction
        of the opening (dimensionless; 0.2).
    step_fraction: the windows' centres are this fraction of the opening apart along the grip
        axis (dimensionless; 0.125).
    max_sites: at most this many sites are returned (count; 4).
    """

    depth_fraction: float = 0.5
    thin_fraction: float = 0.5
    clearance_fraction: float = 0.2
    step_fraction: float = 0.125
    max_sites: int = 4


@dataclass(frozen=True)
class PinchCandidate:
    """A pinch site.

    label: e.g. "pinch above/closing+x". approach_W, closing_W: (3,) unit, world. site_W: (3,) m,
    a point on the palm's centre line (the band's middle along the grip axis, the centre of mass
    across it). thickness: m, the band's extent along the grip axis. lever: m, the site's
    distance from the centre of mass across the approach.
    """

    label: str
    approach_W: tuple[float, float, float]
    closing_W: tuple[float, float, float]
    site_W: tuple[float, float, float]
    thickness: float
    lever: float


def _band(u: np.ndarray, h: np.ndarray, center: float, opening: float, depth: float):
    """(lo, hi) along g of the band of the window about center, or None for an empty window."""
    window = np.abs(u - center) <= 0.5 * opening
    if not np.any(window):
        return None
    front = h[window].min()
    band = window & (h <= front + depth)
    return float(u[band].min()), float(u[band].max())


def _is_wall(band, center: float, opening: float, settings: PinchSettings) -> bool:
    if band is None:
        return False
    lo, hi = band
    room = settings.clearance_fraction * opening
    return (hi - lo <= settings.thin_fraction * opening and lo >= center - 0.5 * opening + room
            and hi <= center + 0.5 * opening - room)


def pinch_sites(points_W: np.ndarray, com_W: np.ndarray, palm: PalmSpec,
                settings: PinchSettings = PinchSettings()) -> list[PinchCandidate]:
    """The pinch sites of an object with surface points points_W (N, 3) m and centre of mass
    com_W (3,) m for a hand with the palm ``palm``, ranked (module docstring); [] when the hand's
    opening is unknown or nothing is thin enough."""
    opening = palm.opening
    if opening is None or not opening > 0:
        return []
    points_W = np.asarray(points_W, dtype=float)
    com_W = np.asarray(com_W, dtype=float)
    rel = points_W - com_W
    grip = palm.grip_in_palm()
    half_width = min(palm.half_extents)
    depth = settings.depth_fraction * opening
    found: list[tuple[float, float, int, PinchCandidate]] = []
    for order, (label, a, c) in enumerate(candidate_directions()):
        g = grip[0] * c + grip[1] * np.cross(a, c)
        g = g / np.linalg.norm(g)
        strip = np.abs(rel @ np.cross(a, g)) <= half_width
        if not np.any(strip):
            continue
        u, h = rel[strip] @ g, rel[strip] @ a
        step = settings.step_fraction * opening
        centers = np.arange(u.min() - 0.5 * opening, u.max() + 0.5 * opening + step, step)
        sites: list[tuple[float, float]] = []  # (middle, thickness) of each wall found
        for center in centers:
            band = _band(u, h, center, opening, depth)
            if not _is_wall(band, center, opening, settings):
                continue
            middle = 0.5 * (band[0] + band[1])
            recentred = _band(u, h, middle, opening, depth)  # the palm is put on the band's middle
            if not _is_wall(recentred, middle, opening, settings):
                continue
            thickness = recentred[1] - recentred[0]
            if all(abs(middle - m) > 0.5 * opening for m, _ in sites):
                sites.append((middle, thickness))
        for middle, thickness in sites:
            site = com_W + middle * g
            lever = float(np.linalg.norm((site - com_W) - ((site - com_W) @ a) * a))
            candidate = PinchCandidate(f"pinch {label}", tuple(float(v) for v in a),
                                       tuple(float(v) for v in c), tuple(float(v) for v in site),
                                       float(thickness), lever)
            found.append((round(lever, 4), round(thickness, 4), order, candidate))
    found.sort(key=lambda item: item[:3])
    return [item[3] for item in found[:settings.max_sites]]


def pinch_configuration(setup, palm: PalmSpec, candidate: PinchCandidate, standoff: float) -> np.ndarray:
    """q of a pinch candidate for the robot of ``setup`` (base entries about its scene's reference):
    the palm on the line through the site along the approach, facing along it, in the open
    (``far``) posture, backed off along the approach until no link is closer than half the default
    standoff."""
    X_WB = palm_pose_along(setup.cloud_W.points, np.asarray(candidate.site_W), palm, candidate.approach_W,
                           candidate.closing_W, standoff)
    q = configuration_from(setup.scene, X_WB, palm.joints["far"])
    return back_off_along(setup, q, candidate.approach_W)
