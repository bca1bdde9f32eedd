"""The geometry package exports its public names."""

from __future__ import annotations

import sipcc_drake.geometry as geometry


def test_every_exported_name_imports():
    """Every name in sipcc_drake.geometry.__all__ exists."""
    for name in geometry.__all__:
        assert getattr(geometry, name) is not None, name
    assert {"RobotObjectDistance", "SignedDistanceField", "ObjectPointCloud"} <= set(geometry.__all__)
