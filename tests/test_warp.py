"""The warp engine (MJX's Warp implementation) on the CPU: the same labels as the mjx engine on
collector grasps and pushes, its contact-pool flags against hand-computed ones, and the
engine flag's error without warp-lang.

Warp's CPU backend is slow (it is meant for GPUs): one batch of 20 episodes per primitive, one
Warp and one MJX program each. Measured on a 2-core AMD EPYC shared with another job
(2026-12-22, Warp's kernel cache ~/.cache/warp warm): the grasp test 175 s, the push test 230 s
(123 s of CPU time for both), the pool-overflow test (two Warp programs) 639 s with the machine
loaded ~6-fold, the rest 15 s. A cold kernel cache (Warp compiling its step kernels with its
CPU compiler) added ~100 s to the first Warp program here.
"""

from __future__ import annotations

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_preafford.data.config import CollectConfig
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.sim import warp_engine

needs_warp = pytest.mark.skipif(not warp_engine.warp_installed(),
                                reason='warp-lang is not installed (pip install -e ".[warp]"): no warp engine to test')
B = 20  # one batch per primitive; >= 95 % agreement is 19 of 20


def _mixes(base: dict) -> dict:
    from mjx_preafford.data.world import SceneMix, build_worlds, load_objects
    objects = load_objects(CollectConfig(**base), base["categories"])
    return {e: SceneMix(build_worlds(CollectConfig(engine=e, **base), objects, base["categories"]))
            for e in ("warp", "mjx")}


def _run(mixes: dict, ep, scene_ids) -> dict:
    return {e: jax.tree_util.tree_map(np.asarray, m.simulate(ep, scene_ids)) for e, m in mixes.items()}


@needs_warp
@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_collector_grasps_get_the_same_labels_from_warp_as_from_mjx():
    """20 collector grasps of phones and books at the edge (half of them rim pinches), the
    first with a non-finite placement: success and invalid agree with MJX's JAX implementation
    on >= 19 of 20; the non-finite episode is invalid in Warp (nothing resets it) and never a
    success, and some grasps succeed in both."""
    base = dict(task="grasp", scenes=("edge",), categories=("phone", "book"), instances=2, signature=1)
    mixes = _mixes(base)
    assert mixes["warp"].first.sim.engine == "warp" and mixes["warp"].first.sim.shared.bank.model.impl.value == "warp"
    scene_ids = np.zeros(B, np.int32)
    ep, *_ = mixes["mjx"].sample(jax.random.key(100), scene_ids, np.arange(B, dtype=np.int32) % 4)
    pos = np.array(ep.object_pos)
    pos[0, 0] = np.nan
    out = _run(mixes, ep._replace(object_pos=pos), scene_ids)
    w, m = out["warp"], out["mjx"]
    for f in ("success", "invalid"):
        assert getattr(w, f).shape == (B,)
        assert int((getattr(w, f) == getattr(m, f)).sum()) >= 19, (f, getattr(w, f), getattr(m, f))
    assert w.invalid[0] and not w.success[0] and m.invalid[0]
    assert w.success.sum() >= 1 and m.success.sum() >= 1, (w.success, m.success)
    # Where both hold the object after the lift, it is at the same height (to a centimetre).
    both = w.success & m.success
    np.testing.assert_allclose(w.object_pos_after[both, 2], m.object_pos_after[both, 2], atol=0.01)


@needs_warp
@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_collector_pushes_get_the_same_labels_from_warp_as_from_mjx():
    """20 collector pushes of a phone in the edge and wall scenes (one shared program, scenes
    alternating): fell, unsafe and invalid agree with MJX on >= 19 of 20 each, and the pushed
    phone moves alike (median difference under a centimetre where it stays on the table)."""
    base = dict(task="pregrasp", scenes=("edge", "wall"), categories=("phone",), instances=1, signature=1)
    mixes = _mixes(base)
    scene_ids = np.arange(B, dtype=np.int32) % 2
    ep, *_ = mixes["mjx"].sample(jax.random.key(20), scene_ids, np.zeros(B, np.int32))
    out = _run(mixes, ep, scene_ids)
    w, m = out["warp"], out["mjx"]
    for f in ("fell", "unsafe", "invalid"):
        assert int((getattr(w, f) == getattr(m, f)).sum()) >= 19, (f, getattr(w, f), getattr(m, f))
    stay = ~(w.fell | m.fell | w.invalid | m.invalid)
    err = np.linalg.norm(w.object_displacement - m.object_displacement, axis=1)[stay]
    assert stay.sum() >= 10 and np.median(err) < 0.01, err
    assert np.median(np.linalg.norm(m.object_displacement[stay], axis=1)) > 0.01  # the pushes moved it


@needs_warp
@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_contact_pool_too_small_makes_every_episode_invalid():
    """With room for 2 contacts per episode (--max-contacts 2) the pool overflows as soon as a
    phone rests on the table (4 box-plane contacts): Warp drops contacts and sets its overflow
    bits, and every episode of the batch is invalid for unsound physics (not for a start
    contact), never a success. Grasps, then pushes of the same simulator (grasp and pre-grasp
    worlds share it): its second program works as its first."""
    from mjx_preafford.data.world import SceneMix, build_worlds, load_objects
    base = dict(scenes=("edge",), categories=("phone",), instances=1, signature=1, max_contacts=2)
    objects = load_objects(CollectConfig(**base), ("phone",))
    mixes = [SceneMix(build_worlds(CollectConfig(engine="warp", task=t, **base), objects, ("phone",)))
             for t in ("grasp", "pregrasp")]
    assert mixes[0].first.sim.shared is mixes[1].first.sim.shared
    for mix in mixes:
        ep, *_ = mix.sample(jax.random.key(3), np.zeros(4, np.int32), np.zeros(4, np.int32))
        out = jax.tree_util.tree_map(np.asarray, mix.simulate(ep, np.zeros(4, np.int32)))
        assert out.invalid.all() and not out.start_contact.any()
        assert not getattr(out, "success", np.zeros(4, bool)).any()


def _pool(geom, dist, world, nacon, overflow):
    impl = types.SimpleNamespace(contact__geom=jnp.asarray(geom, jnp.int32), contact__dist=jnp.asarray(dist, jnp.float32),
                                 contact__worldid=jnp.asarray(world, jnp.int32), nacon=jnp.asarray([nacon], jnp.int32),
                                 overflow=overflow)
    return types.SimpleNamespace(_impl=impl)


def test_pool_flags_give_each_world_its_own_contacts():
    """warp_engine.pool_flags on a hand-made pool of 3 worlds (geoms: 0 floor, 1 wall, 2 palm,
    3 object; the wall is unsafe in world 1 only). World 0: object 3 mm into the floor, palm
    touching the object; world 1: palm 1 mm into the wall; world 2: palm 2 mm *above* the wall
    (dist > 0) and, past `nacon`, a stale slot that says it penetrates. Expected by hand, per
    world: depth (0.003, 0, 0), start contact (T, T, F), unsafe (F, T, F); saturated only where
    a dropping overflow bit is set (world 2: NARROWPHASE), not for the iteration limit
    (world 0: LS_ITERATIONS). The same under vmap, as the simulator calls it."""
    geom = [[3, 0], [2, 3], [1, 2], [2, 1], [1, 2]]
    dist = [-0.003, -0.0005, -0.001, 0.002, -0.01]
    world = [0, 0, 1, 2, 2]
    overflow = jnp.asarray([1 << 10, 0, 1 << 3], jnp.int32)
    unsafe = jnp.asarray([[False, False, False, False], [False, True, False, False], [False, False, False, False]])
    gripper, obj, scenery = np.array([2]), np.array([3]), np.array([0, 1])

    def flags(w, ov, u):
        return warp_engine.pool_flags(_pool(geom, dist, world, 4, ov), w, 3, u, gripper, obj, scenery)

    for out in (jax.vmap(flags)(jnp.arange(3), overflow, unsafe),
                [np.stack(v) for v in zip(*[flags(jnp.int32(w), overflow[w], unsafe[w]) for w in range(3)])]):
        depth, start, touch, saturated = (np.asarray(v) for v in out)
        np.testing.assert_allclose(depth, [0.003, 0.0, 0.0], atol=1e-7)
        assert start.tolist() == [True, True, False]
        assert touch.tolist() == [False, True, False]
        assert saturated.tolist() == [False, False, True]


def test_the_data_template_sizes_the_pool_per_world():
    """The cap per episode is the model's max_contact_points (64, MJX's cap), 256 without one;
    constraint rows: 4 per pyramidal condim-3 contact plus the 2 finger limits and a row per dof
    (hand-counted for the phone-at-the-edge model: 14 dofs)."""
    from mjx_preafford.objects import make_object
    from mjx_preafford.sim.scene import build_model
    obj = make_object("phone", 0)
    capped, uncapped = build_model("edge", obj, "boxes", k=1), build_model("edge", obj, "boxes", k=1, max_contacts=0)
    assert warp_engine.contacts_per_world(capped) == 64 and warp_engine.contacts_per_world(uncapped) == 256
    assert capped.nv == 14 and int(capped.jnt_limited.sum()) == 2
    assert warp_engine.constraint_rows(capped, 64) == 64 * 4 + 2 + 14


@needs_warp
def test_overflow_bits_are_mujoco_warps():
    from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType as O
    assert warp_engine.DROPPING_BITS == int(O.NEFC | O.NJMAX_NNZ | O.BROADPHASE | O.NARROWPHASE | O.CCD | O.EPA_HORIZON)
    assert warp_engine.ITERATION_BITS == int(O.ITERATIONS | O.LS_ITERATIONS)
    assert int(O.ALL) == warp_engine.DROPPING_BITS | warp_engine.ITERATION_BITS | int(O.HFIELD | O.CONTACT_MATCH
                                                                                     | O.NVMAX | O.TACTILE)


def test_engine_warp_without_warp_lang_is_a_one_line_error_before_any_work(monkeypatch, tmp_path):
    """With warp-lang failing to import (MJX then marks Warp as not installed): collect
    --engine warp exits with one line naming the fix before it loads an object or writes a file;
    resolve_engine and the config say the same; the other engines do not need warp."""
    from mujoco.mjx import warp as mjx_warp

    from mjx_preafford.data import collect, world
    from mjx_preafford.sim import resolve_engine
    monkeypatch.setattr(mjx_warp, "WARP_INSTALLED", False)

    def no_objects(*a, **k):
        raise AssertionError("objects were loaded before the engine was checked")

    monkeypatch.setattr(world, "load_objects", no_objects)
    monkeypatch.setattr(collect, "load_objects", no_objects, raising=False)
    out = tmp_path / "ds"
    with pytest.raises(SystemExit) as exc:
        collect.main(["--preset", "smoke", "--engine", "warp", "--out", str(out)])
    msg = str(exc.value)
    assert msg.startswith("error: --engine warp needs the warp-lang package") and "\n" not in msg
    assert 'pip install -e ".[warp]"' in msg and not out.exists()
    with pytest.raises(PreAffordError, match=r'pip install -e "\.\[warp\]"'):
        resolve_engine("warp")
    with pytest.raises(PreAffordError, match="warp-lang"):
        CollectConfig(engine="warp").validate()
    assert resolve_engine("c") == "c" and resolve_engine("mjx") == "mjx"
    CollectConfig(engine="c").validate()


def test_auto_picks_warp_on_one_gpu_with_warp_lang_else_mjx_and_c_without_a_gpu(monkeypatch):
    """`auto` by what bench/bench_engines.py measured on an H200 (warp fastest there): warp on a
    GPU with warp-lang and one local device; mjx on a GPU without warp-lang or with several
    devices (Warp's batch stays on one); c without a GPU, warp-lang or not."""
    from mujoco.mjx import warp as mjx_warp

    from mjx_preafford.sim import resolve_engine
    for backend, installed, devices, want in (("gpu", True, 1, "warp"), ("cuda", True, 1, "warp"),
                                              ("gpu", False, 1, "mjx"), ("gpu", True, 2, "mjx"),
                                              ("cpu", True, 1, "c"), ("cpu", False, 1, "c")):
        monkeypatch.setattr(jax, "default_backend", lambda b=backend: b)
        monkeypatch.setattr(jax, "local_device_count", lambda d=devices: d)
        monkeypatch.setattr(mjx_warp, "WARP_INSTALLED", installed)
        assert resolve_engine("auto") == want, (backend, installed, devices)
