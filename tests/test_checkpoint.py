"""checkpoint: module and training-state folders round-trip exactly; bad paths are clear errors."""

from __future__ import annotations

import dataclasses
import gc
import time
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_preafford.learning import checkpoint as ck
from mjx_preafford.learning.losses import TrainConfig, init_train_state
from mjx_preafford.nets.networks import ModuleNetConfig
from mjx_preafford.nets.pointnet2 import BackboneConfig

SMOKE = ModuleNetConfig.smoke("push")


@pytest.fixture(scope="module")
def state():
    params, opt_state = init_train_state(SMOKE, jax.random.key(0), TrainConfig.smoke())
    # Non-trivial optimiser moments, so a restore that zeroed them would be seen.
    opt_state = jax.tree_util.tree_map(lambda x: x + 0.5 if x.dtype == jnp.float32 else x + 3, opt_state)
    return params, opt_state


def _equal(a, b):
    la, lb = jax.tree_util.tree_leaves_with_path(a), jax.tree_util.tree_leaves(b)
    assert jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
    for (path, x), y in zip(la, lb):
        assert np.asarray(x).dtype == np.asarray(y).dtype, jax.tree_util.keystr(path)
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=jax.tree_util.keystr(path))


ODD_BACKBONE = dataclasses.replace(BackboneConfig(), radii=(0.1, 0.3, 0.7, 1.1), norm="none")


@pytest.mark.parametrize("config", [ModuleNetConfig(), ModuleNetConfig(action="push", hidden_dim=64), SMOKE,
                                    ModuleNetConfig(backbone=ODD_BACKBONE)])
def test_net_config_round_trips_through_json(config):
    text = json.dumps(ck.net_config_to_json(config))
    back = ck.net_config_from_json(json.loads(text))
    assert back == config and hash(back) == hash(config)
    assert isinstance(back.backbone.sa_mlps[0], tuple) and isinstance(back.backbone, BackboneConfig)


def test_net_config_json_with_unknown_fields_is_an_error():
    d = ck.net_config_to_json(SMOKE)
    d["backbone"]["width"] = 3
    with pytest.raises(ck.CheckpointError, match=r"net_config.backbone has fields \['width'\]"):
        ck.net_config_from_json(d)
    with pytest.raises(ck.CheckpointError, match="not a valid ModuleNetConfig"):
        ck.net_config_from_json({**ck.net_config_to_json(SMOKE), "action": "throw"})


def test_a_net_config_saved_before_the_length_unit_reads_lengths_in_metres():
    """Modules saved without `length_unit` were trained on lengths in metres: they load with 1.0."""
    d = ck.net_config_to_json(SMOKE)
    assert d["backbone"]["length_unit"] == 0.1
    del d["backbone"]["length_unit"]
    assert ck.net_config_from_json(d).backbone.length_unit == 1.0


def test_module_round_trip(state, tmp_path):
    params, opt_state = state
    path = ck.save_module(tmp_path / "m", params, SMOKE, step=17, meta={"data": "runs/x", "lr": 1e-3},
                          opt_state=opt_state)
    config, restored, meta = ck.load_module(path)
    assert config == SMOKE
    _equal(params, restored)
    assert meta["step"] == 17 and meta["data"] == "runs/x" and meta["lr"] == 1e-3
    assert meta["versions"]["orbax-checkpoint"] and meta["versions"]["jax"] == jax.__version__
    _equal(opt_state, ck.load_module_opt_state(path, opt_state))
    # Saving again replaces the folder whole (no leftovers of the old one).
    ck.save_module(path, params, SMOKE, step=18, meta={})
    assert ck.load_module(path)[2]["step"] == 18 and "data" not in ck.load_module(path)[2]
    with pytest.raises(ck.CheckpointError, match="without an optimiser state"):
        ck.load_module_opt_state(path, opt_state)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m"]


def test_missing_or_corrupt_module_is_a_clear_error(state, tmp_path):
    params, _ = state
    with pytest.raises(ck.CheckpointError, match=f"no module checkpoint at {tmp_path / 'none'}"):
        ck.load_module(tmp_path / "none")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ck.CheckpointError, match="empty is not a module checkpoint"):
        ck.load_module(tmp_path / "empty")
    path = ck.save_module(tmp_path / "m", params, SMOKE, step=1, meta={})
    (path / "module.json").write_text("{ torn")
    with pytest.raises(ck.CheckpointError, match=r"m/module.json is corrupt"):
        ck.load_module(path)
    path = ck.save_module(tmp_path / "m2", params, SMOKE, step=1, meta={})
    doc = json.loads((path / "module.json").read_text())
    doc["net_config"]["hidden_dim"] = 48  # params of another network
    (path / "module.json").write_text(json.dumps(doc))
    with pytest.raises(ck.CheckpointError,
                       match=r"m2/params holds params of another structure .*saved \[\[32\], 'float32'\], "
                             r"expected \[\[48\]"):
        ck.load_module(path)
    with pytest.raises(ck.CheckpointError, match="meta must be JSON-serialisable"):
        ck.save_module(tmp_path / "m4", params, SMOKE, step=1, meta={"x": object()})


# orbax leaves its reader's coroutines unfinished when the data is garbage: expected here.
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_corrupt_array_data_is_a_clear_error(state, tmp_path):
    path = ck.save_module(tmp_path / "m3", state[0], SMOKE, step=1, meta={})
    files = [f for f in (path / "params").rglob("*") if f.is_file() and f.parent.name == "d"]  # the array data
    assert files
    for f in files:
        f.write_bytes(b"garbage")
    with pytest.raises(ck.CheckpointError, match="cannot restore params from .*m3/params .*corrupt"):
        ck.load_module(path)
    time.sleep(0.2)  # its reader threads end (no assertion depends on this) ...
    gc.collect()  # ... so that their warnings come inside this test


def test_train_state_round_trip_keeps_the_newest(state, tmp_path):
    params, opt_state = state
    rng = np.random.default_rng(123)
    rng.random(5)
    host = {"sampler": {"rng": rng.bit_generator.state, "cursor": 4}}  # 128-bit ints in JSON
    assert ck.latest_train_state(tmp_path / "s") is None
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / ".tmp-000000009-1").mkdir()  # a killed save: never taken as a state
    for step in (1, 2, 3):
        ck.save_train_state(tmp_path / "s", step=step, params=params, opt_state=opt_state, host=host,
                            config={"seed": 0})
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == ["000000002", "000000003"]
    latest = ck.latest_train_state(tmp_path / "s")
    assert latest.name == "000000003"
    assert ck.read_train_state_info(latest)["config"] == {"seed": 0}
    like = jax.eval_shape(lambda: (params, opt_state))
    got = ck.load_train_state(latest, like)
    assert got.step == 3 and got.config == {"seed": 0}
    _equal(params, got.params)
    _equal(opt_state, got.opt_state)
    again = np.random.default_rng(0)
    again.bit_generator.state = got.host["sampler"]["rng"]
    np.testing.assert_array_equal(again.random(3), rng.random(3))


def test_train_state_errors(state, tmp_path):
    params, opt_state = state
    path = ck.save_train_state(tmp_path, step=5, params=params, opt_state=opt_state, host={}, config={})
    other = init_train_state(ModuleNetConfig.smoke("grasp"), jax.random.key(0), TrainConfig.smoke())
    with pytest.raises(ck.CheckpointError,
                       match=r"000000005/arrays holds training state of another structure .*\['params'\]"):
        ck.load_train_state(path, jax.eval_shape(lambda: other))
    (path / "state.json").unlink()
    with pytest.raises(ck.CheckpointError, match="000000005 is not a training state"):
        ck.load_train_state(path, (params, opt_state))
    (tmp_path / "file").write_text("")
    with pytest.raises(ck.CheckpointError, match="cannot create the checkpoint folder .*file/x"):
        ck.save_train_state(tmp_path / "file" / "x", step=1, params=params, opt_state=opt_state, host={}, config={})
