"""The bounded cache of compiled programs."""

import pytest

from mjx_preafford.cache import LRUCache


def test_lru_cache_drops_the_least_recently_used_entry():
    c = LRUCache(maxsize=2)
    c["a"], c["b"] = 1, 2
    assert c["a"] == 1  # "a" is now the most recent
    c["c"] = 3
    assert "b" not in c and "a" in c and "c" in c and len(c) == 2
    c["a"] = 10  # rewriting refreshes too
    c["d"] = 4
    assert "c" not in c and c["a"] == 10 and c["d"] == 4
    c.clear()
    assert len(c) == 0


def test_lru_cache_rejects_a_size_below_one():
    with pytest.raises(ValueError, match="maxsize must be >= 1, got 0"):
        LRUCache(0)
