"""RecentResults, the small memo of the geometry's last answers."""

import pytest

from sipcc_drake.geometry.recent import RecentResults


def test_keeps_the_most_recently_used_keys():
    """Beyond its size the least recently used key goes; a get counts as a use."""
    memo = RecentResults(2)
    memo.put("a", 1)
    memo.put("b", 2)
    assert memo.get("a") == 1  # a is now the most recent
    memo.put("c", 3)
    assert memo.get("b") is None and memo.get("a") == 1 and memo.get("c") == 3
    assert len(memo) == 2


def test_put_again_replaces_and_refreshes():
    """Putting a key again replaces its value and makes it the most recent."""
    memo = RecentResults(2)
    memo.put("a", 1)
    memo.put("b", 2)
    memo.put("a", 10)
    memo.put("c", 3)
    assert memo.get("a") == 10 and memo.get("b") is None


def test_size_must_be_positive():
    """A memo of no entries is a mistake, said at construction."""
    with pytest.raises(ValueError, match="size"):
        RecentResults(0)
