"""`from mjx_preafford.core.warp_quiet import mjx`: mujoco.mjx without the two lines its import
prints to stdout where warp-lang is not installed ("Failed to import warp: No module named
'warp'" and the same for mujoco_warp). This package runs MJX's JAX implementation, which needs
no Warp, so every command printed them twice for nothing. Only those two exact lines are
dropped: anything else the import prints (another import error of Warp, a warning) still shows.
"""

from __future__ import annotations

import contextlib
import io
import sys

DROPPED = ("Failed to import warp: No module named 'warp'",
           "Failed to import mujoco_warp: No module named 'warp'")


def drop_warp_lines(text: str) -> str:
    """text without the lines that are exactly one of DROPPED."""
    return "".join(line for line in text.splitlines(keepends=True) if line.rstrip("\r\n") not in DROPPED)


def import_mjx():
    """mujoco.mjx, imported with its stdout filtered through `drop_warp_lines` (once: a module
    already imported is returned as it is)."""
    if "mujoco.mjx" in sys.modules:
        return sys.modules["mujoco.mjx"]
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed):
            from mujoco import mjx
    finally:
        sys.stdout.write(drop_warp_lines(printed.getvalue()))
    return mjx


mjx = import_mjx()
