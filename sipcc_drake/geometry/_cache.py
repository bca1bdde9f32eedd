"""The old, private name of sipcc_drake.geometry.cache, kept for sipcc_drake/physics/.

Importing it gives the cache module itself (one module object under both names), so
``from sipcc_drake.geometry import _cache`` and ``from sipcc_drake.geometry._cache import
default_cache_dir`` keep working. New code imports sipcc_drake.geometry.cache.
"""

import sys

from sipcc_drake.geometry import cache

sys.modules[__name__] = cache
