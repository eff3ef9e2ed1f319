"""Shared fixtures. MJX compiles slowly on 2 cores (10-60 s a program), so compiled programs
live in session-scoped fixtures and every test that can reuses them."""

from __future__ import annotations

import gc
import os

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
# The CLIs turn on a persistent compilation cache in ~/.cache; the suite must not write there
# (tests/test_cache.py checks the cache in processes of its own).
os.environ.setdefault("MJX_PREAFFORD_COMPILE_CACHE", "off")

import pytest  # noqa: E402


# A persistent XLA cache private to this test run and shared by its xdist workers: test files
# that build the same program on different workers (or after the map budget below dropped the
# in-memory caches) load it instead of compiling it again. The first process to import this
# file (the xdist controller, or the only process) makes the folder; workers inherit it through
# the environment and the controller removes it when the run ends. A hit needs the very same
# HLO, and that can depend on what the process traced before: the edge + wall push program of
# test_sim.py, alone, after test_pipeline.py, after test_evaluate.py + test_explore.py or after
# test_sim.py's earlier tests, is test_collect.py's (a hit); after all of them in one process (the
# suite's order on that worker) it lowers an inner take with its modulus as an argument instead
# of a constant, gets another key and compiles (2-core AMD EPYC, 2026-12-17, jax 0.10.2;
# XLA_FLAGS=--xla_dump_to shows the two modules). Cause not found.
_OWN_CACHE = "MJX_PREAFFORD_TEST_XLA_DIR" not in os.environ
if _OWN_CACHE:
    import tempfile
    os.environ["MJX_PREAFFORD_TEST_XLA_DIR"] = tempfile.mkdtemp(prefix="mjx-preafford-tests-xla-")
import jax  # noqa: E402

jax.config.update("jax_compilation_cache_dir", os.environ["MJX_PREAFFORD_TEST_XLA_DIR"])


def pytest_unconfigure(config):
    import shutil
    if _OWN_CACHE and not hasattr(config, "workerinput"):
        shutil.rmtree(os.environ["MJX_PREAFFORD_TEST_XLA_DIR"], ignore_errors=True)


# The xdist unit of work (README command 2: `--dist loadgroup`): one test file, so that a file's
# module fixtures and compiled programs are built once on one worker, except that the files
# building the same pre-grasp phone / edge world with the same 8-episode batches (evaluation,
# the notebook, the toy pipeline) form one unit and run one after another in one process: the
# later ones find its simulator and rollout programs compiled instead of compiling them at the
# same time on the other worker.
SHARED_PHONE_EDGE_WORLD = ("test_evaluate.py", "test_explore.py", "test_pipeline.py")

# Units in the order they are handed to the workers (README command 2 passes
# --no-loadscope-reorder, which keeps this order): the longest first, so that no worker starts a
# long unit while the other runs out of work. xdist's own order (most tests first) put the
# ~800 s phone / edge group twelfth, and one worker ran it alone at the end (2-core Xeon,
# 2026-12-17 10:45 UTC: 2169 s with xdist's order for ~1920 s of work per worker; 11:25 UTC in
# this order, fresh clone: 1829 s for ~1790 s). Listed by their --durations there; units not
# listed are shorter and follow in file order.
LONGEST_UNITS_FIRST = ("phone_edge_world", "test_collect.py", "test_train.py", "test_sim.py", "test_networks.py",
                       "test_relay.py", "test_policy.py", "test_grasp_sampling.py")


def _unit(item) -> str:
    name = item.path.name
    return "phone_edge_world" if name in SHARED_PHONE_EDGE_WORLD else name


def pytest_collection_modifyitems(items):
    for item in items:
        item.add_marker(pytest.mark.xdist_group(_unit(item)))
    rank = {u: i for i, u in enumerate(LONGEST_UNITS_FIRST)}
    items.sort(key=lambda item: rank.get(_unit(item), len(rank)))  # stable: each file's order is kept


# Every compiled XLA CPU program holds memory mappings; a whole suite in one process reaches
# Linux's default limit (vm.max_map_count = 65530) and LLVM then crashes (SIGSEGV) in the next
# compile. Measured: ~13k mappings after three test modules. Past this budget, the project's
# program caches are dropped after a module (later modules build again what they need and load
# most compiled programs from the run's persistent cache above).
MAP_BUDGET = 30_000


def _map_count() -> int:
    try:
        with open("/proc/self/maps") as f:
            return sum(1 for _ in f)
    except OSError:  # not Linux
        return 0


@pytest.fixture(autouse=True, scope="module")
def _bounded_compiled_programs():
    yield
    if _map_count() > MAP_BUDGET:
        from mjx_preafford.learning import train
        from mjx_preafford.data import world
        world._CACHE.clear()
        world._SIMULATORS.clear()
        train._COMPILED.clear()
        jax.clear_caches()
        gc.collect()


@pytest.fixture(scope="session")
def tmp_cache(tmp_path_factory):
    """A decomposition cache folder private to the test session."""
    return tmp_path_factory.mktemp("coacd_cache")


class SimCase:
    """A compiled Simulator and what built it (scene, objects, MjModels)."""

    def __init__(self, scene: str, objects):
        from mjx_preafford.sim.batched import stack_models
        from mjx_preafford.sim.scene import ModelIndex, build_model
        from mjx_preafford.sim import Simulator

        self.scene, self.objects = scene, objects
        # MuJoCo C models carry the contact sensors of the c engine; MJX's bank is built without.
        self.models = [build_model(scene, o, "boxes", contact_sensors=True) for o in objects]
        plain = [build_model(scene, o, "boxes") for o in objects]
        self.index = ModelIndex.from_model(self.models[0], scene)
        self.sim = Simulator(plain[0], stack_models(plain, [o.name for o in objects]), self.index)


@pytest.fixture(scope="session")
def edge_case():
    """Edge scene, three phones and an upright carton: all 1-box objects, one program."""
    from mjx_preafford.objects import make_object

    return SimCase("edge", [make_object("phone", 0), make_object("phone", 1), make_object("phone", 2),
                            make_object("box", 0)])
