"""Caches: a small least-recently-used cache for compiled programs held by the host, and the
folder under which on-disk caches live (`cache_root`).

Every compiled XLA program keeps memory (and, on Linux, memory mappings: a process holding too
many reaches vm.max_map_count and crashes in the next compile). Notebooks and test sessions
build many worlds and train steps; a bounded cache keeps the recent ones for reuse and lets
the old ones go.
"""

from __future__ import annotations

import collections
import os
import pathlib


def cache_root() -> pathlib.Path:
    """Where the on-disk caches live (coacd decompositions, XLA programs): $MJX_PREAFFORD_CACHE,
    default ~/.cache/mjx_preafford."""
    root = os.environ.get("MJX_PREAFFORD_CACHE")
    return pathlib.Path(root) if root else pathlib.Path.home() / ".cache" / "mjx_preafford"


class LRUCache:
    """dict-like: `key in c`, `c[key]`, `c[key] = v`, `clear()`; holds at most `maxsize` entries,
    dropping the least recently used (read or written) first."""

    def __init__(self, maxsize: int):
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize}")
        self.maxsize = maxsize
        self._data: collections.OrderedDict = collections.OrderedDict()

    def __contains__(self, key) -> bool:
        return key in self._data

    def __getitem__(self, key):
        self._data.move_to_end(key)
        return self._data[key]

    def __setitem__(self, key, value) -> None:
        self._data[key] = value
        self._data.move_to_end(key)
        while len(self._data) > self.maxsize:
            self._data.popitem(last=False)

    def __len__(self) -> int:
        return len(self._data)

    def items(self):
        return self._data.items()

    def clear(self) -> None:
        self._data.clear()
