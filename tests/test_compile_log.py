"""tests/compile_log.py: the diagnostic plugin logs each compile under the test that caused it."""

import os
import pathlib
import subprocess
import sys

PROBE = '''
import jax, jax.numpy as jnp

def test_compiles_one_program():
    assert float(jax.jit(lambda x: jnp.sin(x) * 3)(1.0)) != 0

def test_compiles_nothing():
    assert 1 + 1 == 2
'''


def _run_probe(tmp_path, **env_extra):
    (tmp_path / "test_probe.py").write_text(PROBE)
    root = pathlib.Path(__file__).parents[1]
    env = dict(os.environ, MJX_PREAFFORD_COMPILE_LOG=str(tmp_path / "log"), JAX_PLATFORMS="cpu",
               PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]), **env_extra)
    env.pop("PYTEST_XDIST_WORKER", None)
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "tests.compile_log", "-p", "no:cacheprovider",
                           "--rootdir", str(tmp_path), str(tmp_path / "test_probe.py")],
                          env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


def test_each_compile_is_logged_under_its_test(tmp_path):
    from tests.compile_log import compile_seconds

    _run_probe(tmp_path)
    assert [p.name for p in (tmp_path / "log").iterdir()] == ["main.tsv"]
    per_file, per_test = compile_seconds(tmp_path / "log")
    assert list(per_file) == ["test_probe.py"]
    assert list(per_test) == ["test_probe.py::test_compiles_one_program"]  # and nothing under the other test
    assert 0 < per_test["test_probe.py::test_compiles_one_program"] < 60


def test_keys_mode_logs_the_cache_key_parts_and_the_miss(tmp_path):
    """MJX_PREAFFORD_COMPILE_LOG_KEYS=1 (with a persistent cache, as the suite has): the probe's
    program gets its key-part hashes and a cache miss, under its own test."""
    _run_probe(tmp_path, MJX_PREAFFORD_COMPILE_LOG_KEYS="1", JAX_COMPILATION_CACHE_DIR=str(tmp_path / "xla"))
    rows = [line.split("\t") for line in (tmp_path / "log" / "main.tsv").read_text().splitlines()]
    parts = {r[3].split(":")[0] for r in rows if r[2] == "jax._src.cache_key" and "hash of serialized" in r[3]}
    assert {"get_cache_key hash of serialized computation", "get_cache_key hash of serialized XLA flags"} <= parts
    misses = [r for r in rows if "PERSISTENT COMPILATION CACHE MISS" in r[3]]
    assert misses and all(r[1] == "test_probe.py::test_compiles_one_program" for r in misses)
