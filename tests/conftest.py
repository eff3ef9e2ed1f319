"""Shared fixtures. MJX compiles slowly on 2 cores (10-60 s a program), so compiled programs
live in session-scoped fixtures and every test that can reuses them."""

from __future__ import annotations

import os

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def tmp_cache(tmp_path_factory):
    """A decomposition cache folder private to the test session."""
    return tmp_path_factory.mktemp("coacd_cache")


class SimCase:
    """A compiled Simulator and what built it (scene, objects, MjModels)."""

    def __init__(self, scene: str, objects):
        from mjx_preafford.batched import stack_models
        from mjx_preafford.scene import ModelIndex, build_model
        from mjx_preafford.sim import Simulator

        self.scene, self.objects = scene, objects
        self.models = [build_model(scene, o, "boxes") for o in objects]
        self.index = ModelIndex.from_model(self.models[0], scene)
        self.sim = Simulator(self.models[0], stack_models(self.models, [o.name for o in objects]), self.index)


@pytest.fixture(scope="session")
def edge_case():
    """Edge scene, three phones and an upright carton: all 1-box objects, one program."""
    from mjx_preafford.objects import make_object

    return SimCase("edge", [make_object("phone", 0), make_object("phone", 1), make_object("phone", 2),
                            make_object("box", 0)])
