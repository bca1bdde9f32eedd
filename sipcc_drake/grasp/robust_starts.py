"""Other starts for a robust grasp whose plain grasp cannot hold the disturbances (ours).

grasp/robust.py solves the plain grasp first and starts the robust stages from it; when that
grasp's contacts cannot hold the pushes at all (grasp/contact_capacity.py), a plain grasp from
another start may (RobustSolveSettings.other_plain_starts). The other starts of a case, in order:

1. the case's other named start: far for close, close for far (the gripper's sidecar placements,
   the humanoid's named starts). From the far start the gripper's fingers reach the sphere before
   its palm does: a three-finger grasp where the close start gives a cradle on the palm;
2. the auto start candidates (grasp/auto_starts.py), without the first when the case's start is
   close or auto (it is the close placement, or the start itself).
"""

from __future__ import annotations

import dataclasses
import logging

from sipcc_drake.errors import SipccError
from sipcc_drake.grasp.auto_starts import rank_candidates
from sipcc_drake.grasp.case_start import resolve_start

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

    def other_starts(i: int):
        if i < 1:
            return None
        if i <= len(named):
            return named[i - 1]
        index = i - len(named) - 1 + skip
        return with_candidates.next_start(index) if index < num_candidates else None

    return other_starts
