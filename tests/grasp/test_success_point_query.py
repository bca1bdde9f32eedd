"""The success test's exact point query survives Drake's "very sharp edge" refusal."""

import logging

import numpy as np
import pytest

from sipcc_drake.grasp import success


class _Query:
    """A stand-in for SceneGraph's QueryObject that refuses radii above `works_below`."""

    def __init__(self, works_below):
        self.works_below, self.radii = works_below, []

    def ComputeSignedDistanceToPoint(self, p_W, radius):  # noqa: N802 (Drake's name)
        self.radii.append(radius)
        if radius > self.works_below:
            raise RuntimeError("very sharp edge")
        return ["hit"]


def test_a_refused_query_is_retried_at_smaller_radii():
    query = _Query(works_below=1e-3)
    assert success._distances_to_point(query, np.zeros(3)) == ["hit"]
    assert query.radii == pytest.approx([success._POINT_QUERY_DISTANCE, 2e-3, 5e-4])


def test_a_point_refused_at_every_radius_gets_no_distance_and_a_warning(caplog):
    query = _Query(works_below=0.0)
    with caplog.at_level(logging.WARNING, logger=success.logger.name):
        assert success._distances_to_point(query, np.zeros(3)) == []
    assert "not measured" in caplog.text and "very sharp edge" in caplog.text
