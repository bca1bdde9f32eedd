"""Suite-wide setup: every test runs with a temporary geometry cache, never the user's.

SIPCC_DRAKE_CACHE points, for the whole pytest session, at one temporary directory that starts
empty (whatever the environment set it to): the library's default cache and every subprocess a
test starts (which inherit the environment) use it. Tests share it, so each SDF grid, point
cloud and parsed mesh is built once per session; tests that check the cache itself pass their
own cache_dir.
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def session_cache(tmp_path_factory):
    """The session's geometry cache directory, also $SIPCC_DRAKE_CACHE while the session runs."""
    path = tmp_path_factory.mktemp("sipcc_drake_cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SIPCC_DRAKE_CACHE", str(path))
        yield path
