"""Installed versions of the packages a result depends on (recorded in manifests and checkpoints)."""

from __future__ import annotations

import contextlib
import importlib.metadata
import platform


def package_versions(names) -> dict[str, str]:
    """{"python": ..., name: version} for each installed distribution in `names`."""
    out = {"python": platform.python_version()}
    for name in names:
        with contextlib.suppress(importlib.metadata.PackageNotFoundError):
            out[name] = importlib.metadata.version(name)
    return out
