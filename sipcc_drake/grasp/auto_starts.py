"""Start candidates around the object for ``--start auto`` (ours; the paper places starts by hand).

A candidate is an approach direction a (the way the palm moves toward the object, world) and a
closing direction c (the palm's closing axis, perpendicular to a), in this order:

1. from the four sides (a = +x, +y, -x, -y), c vertical (+z: the lone finger on top);
2. from the four sides, c horizontal (c = z x a);
3. from above (a = -z), c = +x, then +y;
4. from below (a = +z), c = +x, then +y.

Each is ranked by whether the object's extent along the hand's grip axis (the span of its cloud
along the line on which the fingers close: c for a hand with an opposed finger, a x c for a
parallel gripper whose fingers spread across its closing axis; PalmSpec.grip_B) is at most the
hand's opening (PalmSpec.opening): those that fit come first, and among them the narrow ones
(extent at most NARROW_FACTOR times the narrowest that fits) before the wider ones; the others
after, each group in the order above (so for an object no candidate fits, the first is the
``close`` start: from -x facing +x, the lone finger on top). Narrow first because the fingers
then wrap the object's thinnest section, where they reach around it: the Allegro hand opens
0.31 m, so every grip on the box (0.06 x 0.16 x 0.21 m) fits, and gripping its 0.21 m height
first (the listed order) failed at seed 0, its 0.06 m width first converged. For a sphere every
extent is the same, so the listed order stands. The first is the start; the restarts after a
stall take the next ones in turn (grasp.restarts, ``next_start``).

Each is placed as the close start is (grasp.starts.palm_pose_along): the palm face ``standoff``
in front of the object's nearest point in front of it, level with the centre of mass, in the
pre-grasp posture, then backed off along a until no link is closer than half the standoff.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sipcc_drake.grasp.starts import PalmSpec, back_off_along, configuration_from, palm_pose_along

_X, _Y, _Z = np.eye(3)

#: A fitting candidate is narrow when its extent is at most this factor times the narrowest
#: fitting extent (10 %: a sphere's extents, equal up to its cloud's sampling, stay one group).
NARROW_FACTOR = 1.1


@dataclass(frozen=True)
class ApproachCandidate:
    """One way to bring the palm to the object.

    label: e.g. "side+x/closing+z". approach_W, closing_W: (3,) unit, world. extent: m, the
    object's span along the grip axis. fits: extent <= the hand's opening (False when the
    opening is unknown).
    """

    label: str
    approach_W: tuple[float, float, float]
    closing_W: tuple[float, float, float]
    extent: float
    fits: bool

    def to_json(self) -> dict:
        """The candidate as plain JSON (the result's settings.hand.candidates)."""
        return {"label": self.label, "approach_W": list(self.approach_W), "closing_W": list(self.closing_W),
                "extent": self.extent, "fits": self.fits}


def _name(v: np.ndarray) -> str:
    axis = int(np.argmax(np.abs(v)))
    return ("+" if v[axis] > 0 else "-") + "xyz"[axis]


def candidate_directions() -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(label, approach, closing) of every candidate in the module docstring's order."""
    sides = [_X, _Y, -_X, -_Y]
    out = [(f"side{_name(a)}/closing+z", a, _Z) for a in sides]
    out += [(f"side{_name(a)}/closing{_name(np.cross(_Z, a))}", a, np.cross(_Z, a)) for a in sides]
    out += [(f"above/closing{_name(c)}", -_Z, c) for c in (_X, _Y)]
    out += [(f"below/closing{_name(c)}", _Z, c) for c in (_X, _Y)]
    return out


def rank_candidates(points_W: np.ndarray, opening: float | None,
                    grip: tuple[float, float] = (1.0, 0.0)) -> list[ApproachCandidate]:
    """The candidates for an object with surface points points_W (N, 3) m, ranked (see module):
    fitting and narrow, fitting, the rest.

    grip: the grip axis's components along the closing axis and along approach x closing
    (PalmSpec.grip_in_palm; the default is the closing axis itself).
    """
    points_W = np.asarray(points_W, dtype=float)
    out = []
    for label, a, c in candidate_directions():
        along = points_W @ (grip[0] * c + grip[1] * np.cross(a, c))
        extent = float(along.max() - along.min())
        fits = opening is not None and extent <= opening
        out.append(ApproachCandidate(label, tuple(float(v) for v in a), tuple(float(v) for v in c),
                                     extent, bool(fits)))
    fitting = [cand.extent for cand in out if cand.fits]
    narrowest = min(fitting, default=0.0)
    # stable: the order above within each group
    return sorted(out, key=lambda cand: (not cand.fits, cand.extent > NARROW_FACTOR * narrowest))


def candidate_configuration(setup, palm: PalmSpec, candidate: ApproachCandidate,
                            standoff: float) -> np.ndarray:
    """q of a candidate for the robot of ``setup`` (base entries about its scene's reference).

    The start is moved back along the approach until no link is closer than half the default
    standoff (grasp.starts.back_off_along).
    """
    X_WB = palm_pose_along(setup.cloud_W.points, setup.com_W, palm, candidate.approach_W,
                           candidate.closing_W, standoff)
    q = configuration_from(setup.scene, X_WB, palm.joints["close"])
    return back_off_along(setup, q, candidate.approach_W)
