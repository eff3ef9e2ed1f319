"""JAX's persistent compilation cache for the command-line tools (and notebooks that ask).

An MJX rollout program takes 15-90 s to compile (2-core CPU, H200); a resumed collection, a
pipeline stage run again or a second evaluation sweep of the same shapes would compile it all
again. With the cache on, XLA's compiled executables are written to disk and a later process
that builds the same program loads it instead (a pre-grasp push program's lower + compile on a
2-core CPU: 14.5 s cold, 4.6 s from the cache, the rest being tracing; BENCHMARKS.md).

Where it goes (first match):
  MJX_PREAFFORD_COMPILE_CACHE=off (or 0, none)  -> no cache
  MJX_PREAFFORD_COMPILE_CACHE=/some/folder      -> that folder
  JAX_COMPILATION_CACHE_DIR set                 -> left to JAX (the user configured it)
  otherwise                                     -> $MJX_PREAFFORD_CACHE/xla, default ~/.cache/mjx_preafford/xla

The cache holds at most `MAX_BYTES` (JAX evicts the least recently used entries). Benchmarks
call the library directly, never through here, so their compile times are cold.
"""

from __future__ import annotations

import importlib.util
import os
import pathlib
import sys

from mjx_preafford.core.cache import cache_root

MAX_BYTES = 4 << 30
_OFF = ("off", "0", "none", "false", "")


def default_dir() -> pathlib.Path:
    return cache_root() / "xla"


def enable() -> pathlib.Path | None:
    """Turns the persistent cache on as the module docstring says. -> the folder in use (None:
    off, or left to JAX's own setting). A folder that cannot be created or written is reported
    on stderr and the run goes on without the cache: it only saves time."""
    import jax
    setting = os.environ.get("MJX_PREAFFORD_COMPILE_CACHE")
    if setting is not None and setting.strip().lower() in _OFF:
        return None
    if setting is None and os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return None
    folder = pathlib.Path(setting).expanduser() if setting is not None else default_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write_probe_{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        print(f"warning: compilation cache {folder} is not writable ({exc.strerror}); compiling without it "
              "(set MJX_PREAFFORD_COMPILE_CACHE to another folder or to off)", file=sys.stderr)
        return None
    # JAX bounds the cache only with filelock (a dependency of this package); without it, JAX
    # fails every cache read, so run unbounded instead.
    if importlib.util.find_spec("filelock") is not None:
        jax.config.update("jax_compilation_cache_max_size", MAX_BYTES)
    else:
        print(f"warning: filelock is not installed; the compilation cache {folder} is not size-bounded",
              file=sys.stderr)
    jax.config.update("jax_compilation_cache_dir", str(folder))
    return folder
