"""The bounded in-memory cache of compiled programs, and the persistent compilation cache the
command-line tools turn on (each run in a fresh process: JAX reads its cache setting once)."""

import os
import subprocess
import sys

import pytest

from mjx_preafford.core.cache import LRUCache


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



# A CLI-shaped run: cli.run turns the cache on, then one small program compiles; JAX's monitoring
# events say whether its executable came from the disk cache.
CLI_RUN = """
import jax, jax.numpy as jnp
events = []
jax.monitoring.register_event_listener(lambda event, **kw: events.append(event))
from mjx_preafford.core import cli
cli.run(lambda: jax.jit(lambda x: jnp.sin(x) * 2 + 1)(jnp.arange(3.0)).block_until_ready())
print('HITS', events.count('/jax/compilation_cache/cache_hits'))
"""


def _cli_run(tmp_path, **run_env) -> tuple[int, str]:
    """-> (cache hits, stderr) of CLI_RUN in a fresh process, HOME inside tmp_path."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("MJX_PREAFFORD_COMPILE_CACHE", "MJX_PREAFFORD_CACHE", "JAX_COMPILATION_CACHE_DIR")}
    env.update(JAX_PLATFORMS="cpu", JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0", HOME=str(tmp_path / "home"),
               **run_env)
    proc = subprocess.run([sys.executable, "-c", CLI_RUN], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return int(proc.stdout.split("HITS")[1]), proc.stderr


def test_a_later_cli_process_loads_programs_from_the_cache(tmp_path):
    folder = tmp_path / "xla"
    assert _cli_run(tmp_path, MJX_PREAFFORD_COMPILE_CACHE=str(folder))[0] == 0  # cold: compiled, written
    assert any(p.name.endswith("-cache") for p in folder.iterdir())
    assert _cli_run(tmp_path, MJX_PREAFFORD_COMPILE_CACHE=str(folder))[0] >= 1  # warm: loaded
    # The default folder is ~/.cache/mjx_preafford/xla.
    _cli_run(tmp_path)
    assert any((tmp_path / "home" / ".cache" / "mjx_preafford" / "xla").iterdir())


def test_the_cache_can_be_turned_off_and_a_bad_folder_only_warns(tmp_path):
    assert _cli_run(tmp_path, MJX_PREAFFORD_COMPILE_CACHE="off")[0] == 0
    assert not (tmp_path / "home" / ".cache").exists()
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    hits, err = _cli_run(tmp_path, MJX_PREAFFORD_COMPILE_CACHE=str(blocker / "xla"))
    assert hits == 0 and f"compilation cache {blocker / 'xla'} is not writable" in err
    assert "Traceback" not in err
