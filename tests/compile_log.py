"""Where the suite's time goes: a log of every XLA compile, by test. A diagnostic, off by default.

    python -m pytest -n 2 --dist loadgroup --no-loadscope-reorder -p tests.compile_log
    python -m tests.compile_log        # compile seconds per test file and the 20 costliest tests

Each process (xdist worker) appends to `$MJX_PREAFFORD_COMPILE_LOG/<worker>.tsv` (default
folder /tmp/mjx-preafford-compile-log; remove it between runs): time, test id (with ::setup
or ::teardown for fixtures), logger and jax's message. The messages come from
`jax_log_compiles`: "Compiling <fun> with global shapes and types ...", "Finished XLA
compilation of <fun> in <s> sec" (persistent-cache loads included: 0.01-1.4 s each, 20 of
them, in the run below) and the tracing and lowering times. On the 2-core Xeon (2026-12-17) XLA compiles were 2640 s of the
suite's ~3700 s worker time. Tried there and left out: compiling the suite at
`--xla_backend_optimization_level=1 --xla_llvm_disable_expensive_passes=true` cut the network
tests' first four programs from 86 s to 53 s, but the whole suite not measurably (1287 s against
1290 s, fresh clone, back to back): the MJX programs that dominate hardly compile faster.
`-O0` (47 s) moved the two-device training test's parameters 6e-3 off the one-device run's,
where -O1 and -O2 agree to 1e-7.

With MJX_PREAFFORD_COMPILE_LOG_KEYS=1 the messages are kept whole (not cut at 600 characters)
and the log adds, per compile, the persistent cache's hit or miss and the hash of each part of
its key (`jax._src.cache_key` at DEBUG: computation, compile options, XLA flags, ...): what
showed, on 2026-12-17, that a program one worker compiled was missed by the other because its
computation hash differed (tests/conftest.py).
"""

from __future__ import annotations

import collections
import logging
import os
import pathlib
import re
import time

FOLDER = pathlib.Path(os.environ.get("MJX_PREAFFORD_COMPILE_LOG", "/tmp/mjx-preafford-compile-log"))
_LOGGERS = ("jax._src.interpreters.pxla", "jax._src.dispatch", "jax._src.compiler")
_current = {"id": "<collection>"}
_KEYS = os.environ.get("MJX_PREAFFORD_COMPILE_LOG_KEYS", "") not in ("", "0")


class _ToFile(logging.Handler):
    def __init__(self, path: pathlib.Path):
        super().__init__(logging.WARNING)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.file = open(path, "a", buffering=1)

    def emit(self, record):
        msg = record.getMessage().replace("\t", " ").replace("\n", " ")
        msg = msg if _KEYS else msg[:600]
        self.file.write(f"{time.time():.2f}\t{_current['id']}\t{record.name}\t{msg}\n")


def pytest_configure(config):
    import jax

    jax.config.update("jax_log_compiles", True)
    handler = _ToFile(FOLDER / f"{os.environ.get('PYTEST_XDIST_WORKER', 'main')}.tsv")
    if _KEYS:
        handler.setLevel(logging.DEBUG)
        keys = logging.getLogger("jax._src.cache_key")
        keys.setLevel(logging.DEBUG)
        keys.addHandler(handler)
        keys.propagate = False
        logging.getLogger("jax._src.compiler").setLevel(logging.DEBUG)  # the cache's hit / miss lines
    for name in _LOGGERS:
        logger = logging.getLogger(name)
        logger.addHandler(handler)
        logger.propagate = False  # the warnings would otherwise flood pytest's captured logs


def pytest_runtest_setup(item):
    _current["id"] = item.nodeid + "::setup"


def pytest_runtest_call(item):
    _current["id"] = item.nodeid


def pytest_runtest_teardown(item):
    _current["id"] = item.nodeid + "::teardown"


COMPILED = re.compile(r"Finished XLA compilation of (\S+) in ([\d.]+) sec")


def compile_seconds(folder: pathlib.Path = FOLDER) -> tuple[collections.Counter, collections.Counter]:
    """-> (XLA compile seconds per test file, per test id) over every worker's log in `folder`."""
    per_file, per_test = collections.Counter(), collections.Counter()
    for path in sorted(folder.glob("*.tsv")):
        for line in path.read_text().splitlines():
            _, test, _, msg = line.split("\t", 3)
            if m := COMPILED.match(msg):
                per_file[test.split("::")[0]] += float(m.group(2))
                per_test[test] += float(m.group(2))
    return per_file, per_test


if __name__ == "__main__":
    per_file, per_test = compile_seconds()
    print(f"XLA compile seconds, {sum(per_file.values()):.0f} in all ({FOLDER})")
    for name, s in per_file.most_common():
        print(f"{s:8.1f}  {name}")
    print("costliest tests:")
    for name, s in per_test.most_common(20):
        print(f"{s:8.1f}  {name}")
