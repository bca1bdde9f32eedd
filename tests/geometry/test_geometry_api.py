"""The geometry package exports its public names."""

from __future__ import annotations

import sipcc_drake.geometry as geometry


def test_every_exported_name_imports():
    """Every name in sipcc_drake.geometry.__all__ exists."""
    for name in geometry.__all__:
        assert getattr(geometry, name) is not None, name
    assert {"RobotObjectDistance", "SignedDistanceField", "ObjectPointCloud"} <= set(geometry.__all__)


def test_old_cache_name_is_the_cache_module():
    """sipcc_drake.geometry._cache (imported by sipcc_drake/physics/) is the cache module itself."""
    from sipcc_drake.geometry import _cache, cache
    from sipcc_drake.geometry._cache import default_cache_dir

    assert _cache is cache
    assert default_cache_dir is cache.default_cache_dir
