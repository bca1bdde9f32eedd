"""Other starts for a robust grasp whose plain grasp cannot hold the disturbances (ours).

grasp/robust.py solves the plain grasp first and starts the robust stages from it; when that
grasp's contacts cannot hold the pushes at all (grasp/contact_capacity.py), a plain grasp from
another start may (RobustSolveSettings.other_plain_starts). The other starts of a case, in order:

1. the first pinch site of a thin wall of the object (grasp/pinch_starts.py), for a hand with a
   palm on a floating base: the fingers on both faces of the wall hold a push in any direction
   through their squeeze. The gripper's bowl (cloud seed 0, restarts on): the plain grasps from
   the close and far starts and from the other eleven auto candidates either fail the capacity
   check (0.018 to 0.099 of a push left, limit 0.0098) or, from above, do not converge; its rim
   pinch converges in 13 iterations and passes. An object without a thin wall (the sphere, the
   box) has no site, and the list starts at 2;
2. the case's other named start: far for close, close for far (the gripper's sidecar placements,
   the humanoid's named starts). From the far start the gripper's fingers reach the sphere before
   its palm does: a three-finger grasp where the close start gives a cradle on the palm;
3. the auto start candidates (grasp/auto_starts.py), without the first when the case's start is
   close or auto (it is the close placement, or the start itself).

The pinch sites are searched when the first other start is asked for (a second or so on a
cloud of 170,000 points), not when the list is made: a plain grasp that holds never needs them.
"""

from __future__ import annotations

import dataclasses
import logging

from sipcc_drake.errors import SipccError
from sipcc_drake.grasp.auto_starts import rank_candidates
from sipcc_drake.grasp.case_start import resolve_start
from sipcc_drake.grasp.pinch_starts import pinch_configuration, pinch_sites
from sipcc_drake.grasp.sidecar import sidecar_standoff

logger = logging.getLogger(__name__)

#: the named start tried first for a case started from each
_OTHER_NAMED = {"close": "far", "far": "close"}


def other_starts_of(prepared):
    """other_starts(i) -> (setup, q_start, label) or None, i = 1, 2, ... (RobustSettings.other_starts)
    for a grasp.case.PreparedCase: the starts of the module docstring (a named start is resolved
    here, a candidate when asked for)."""
    start = str(prepared.case.start).strip()
    palm = prepared.palm
    named = []
    other = _OTHER_NAMED.get(start)
    if other is not None:
        try:
            named.append((prepared.setup, resolve_start(other, prepared.setup, palm, prepared.robot_defaults),
                          other))
        except SipccError as e:  # a robot without that start: the candidates only
            logger.info("no %s start for the robust grasp's other plain grasps: %s", other, e)
    with_candidates, skip, num_candidates = prepared, 0, 0
    if palm is not None and prepared.setup.scene.robot.floating_base:
        candidates = prepared.candidates or rank_candidates(
            prepared.setup.cloud_W.points, palm.opening, palm.grip_in_palm())
        with_candidates = dataclasses.replace(prepared, candidates=candidates)
        skip = 1 if start in ("close", "auto") else 0
        num_candidates = len(candidates)

    pinches: list = []  # [] until asked for; then [the first pinch start] or [None]

    def pinch():
        if not pinches:
            sites = [] if palm is None or not prepared.setup.scene.robot.floating_base else pinch_sites(
                prepared.setup.cloud_W.points, prepared.setup.com_W, palm)
            if sites:
                standoff = sidecar_standoff(prepared.robot_defaults)
                q = pinch_configuration(prepared.setup, palm, sites[0], standoff)
                pinches.append((*prepared.placed(q), sites[0].label))
            else:
                pinches.append(None)
        return pinches[0]

    def other_starts(i: int):
        if i < 1:
            return None
        first = pinch()
        if first is not None:
            if i == 1:
                return first
            i -= 1
        if i <= len(named):
            return named[i - 1]
        index = i - len(named) - 1 + skip
        return with_candidates.next_start(index) if index < num_candidates else None

    return other_starts
