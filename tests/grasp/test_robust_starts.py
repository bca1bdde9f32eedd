"""The other starts a robust grasp's plain grasp may come from (grasp/robust_starts.py)."""

from __future__ import annotations

import numpy as np

from sipcc_drake.grasp.auto_starts import rank_candidates
from sipcc_drake.grasp.case_start import resolve_start
from sipcc_drake.grasp.robust_starts import other_starts_of

#: rad and m: the same start resolved twice
Q_ATOL = 1e-12


def test_a_close_start_offers_far_then_the_auto_candidates_after_the_first(coarse_sphere):
    """From the close start: 1 is the far start (in the case's own setup), 2 and on are the auto
    candidates from the second (the first is the close placement), and then there are no more."""
    prepared, _ = coarse_sphere
    others = other_starts_of(prepared)
    setup, q, label = others(1)
    assert label == "far" and setup is prepared.setup
    far = resolve_start("far", prepared.setup, prepared.palm, prepared.robot_defaults)
    np.testing.assert_allclose(q, far, rtol=0, atol=Q_ATOL)
    assert not np.allclose(q, prepared.q_start)
    candidates = rank_candidates(prepared.setup.cloud_W.points, prepared.palm.opening,
                                 prepared.palm.grip_in_palm())
    assert others(2)[2] == candidates[1].label
    assert others(len(candidates))[2] == candidates[-1].label
    assert others(len(candidates) + 1) is None
    assert others(0) is None
