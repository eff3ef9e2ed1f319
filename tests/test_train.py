"""`python -m mjx_preafford.train` at smoke size on tiny hand-made datasets: the loss falls,
the saved module is the trained one, resuming equals an uninterrupted run, training and the
relay on 2 fake devices equal one device, bad inputs are clear errors; and the per-sample
`weight` of losses.make_loss_fn."""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import shutil
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_preafford.learning import checkpoint, losses
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.nets.networks import ModuleNetConfig, init_params, matrix_to_rotation_6d
from mjx_preafford.learning.train import PRESETS, TrainRunConfig, aggregate_validation, main, parse, train
from tests.compiles import backend_compiles
from tests.synthetic import make_records, tiny_config, write_dataset, write_relay


def _assert_trees_close(a, b, atol=1e-6):
    la, lb = jax.tree_util.tree_leaves_with_path(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for (path, x), y in zip(la, lb):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), atol=atol, err_msg=jax.tree_util.keystr(path))


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("train")
    cfg = tiny_config("grasp")
    write_dataset(root / "grasp", cfg, make_records(cfg, 12, off_object=(3,)))
    write_dataset(root / "empty", cfg, None)
    pcfg = tiny_config("pregrasp")
    write_dataset(root / "pregrasp", pcfg, make_records(pcfg, 9, seed=4))
    write_relay(root / "relay", np.arange(9), np.linspace(-0.5, 1.0, 9), np.ones(9, bool))
    return root


def _cfg(data, out, **kw) -> TrainRunConfig:
    base = dict(task="grasp", data=data / "grasp", out=out, steps=6, batch=8, points=512, resolution=64,
                smoke_sized_nets=True, learning_rate=3e-3, eval_every=10, val_batches=2, checkpoint_every=3,
                log_every=5, progress=False)
    return TrainRunConfig(**{**base, **kw})


def _lines(path):
    return [json.loads(x) for x in path.read_text().splitlines()]


def test_smoke_training_lowers_the_loss_and_saves_the_trained_module(data, tmp_path):
    res = train(_cfg(data, tmp_path / "run", steps=60, eval_every=30, checkpoint_every=60))
    loss, critic = ([h[k] for h in res["history"]] for k in ("loss", "critic"))
    assert len(loss) == 60 and np.isfinite(loss).all()
    # Every batch is the whole training split (8 records): the BCE falls steadily, the total
    # (mostly the sampled cVAE reconstruction) with noise.
    assert np.mean(critic[-5:]) < 0.75 * np.mean(critic[:5]), critic
    assert np.mean(loss[-10:]) < np.mean(loss[:5]), loss
    rows = _lines(tmp_path / "run" / "metrics.jsonl")
    assert [r["step"] for r in rows if r["split"] == "train"] == list(range(1, 61))
    val = [r for r in rows if r["split"] == "val"]
    assert [r["step"] for r in val] == [30, 60] and all(0 <= r["accuracy"] <= 1 for r in val)
    # The off-object record (object 0 is a training object) is in every batch, masked, never used.
    assert res["masked"] == {"samples": 480, "invalid_cloud": 0, "far_contact": 60}
    net, params, meta = checkpoint.load_module(res["final"])
    assert net == ModuleNetConfig.smoke("grasp") and meta["step"] == 60 and meta["task"] == "grasp"
    assert meta["held_out_objects"] == ["phone_001"] and meta["trained_objects"] == ["phone_000", "phone_002"]
    _assert_trees_close(params, res["params"], atol=0)


@pytest.fixture(scope="module")
def full_run(data, tmp_path_factory):
    """Six uninterrupted steps of _cfg on one device."""
    out = tmp_path_factory.mktemp("full")
    return out, train(_cfg(data, out))


def test_resumed_training_equals_an_uninterrupted_run(data, full_run, tmp_path):
    full_dir, full = full_run
    part = train(_cfg(data, tmp_path / "part", steps=3))  # "interrupted" after 3 steps
    assert part["step"] == 3
    with backend_compiles() as compiled:
        resumed = train(_cfg(data, tmp_path / "part"))
    # The restored state is placed as a fresh one: the resumed run reuses the fresh run's programs
    # (jit keys them on placement too, so a committed restore used to compile them again).
    assert not [n for n in compiled if "train_step" in n or "eval_fn" in n], compiled
    assert resumed["step"] == 6 and [h["step"] for h in resumed["history"]] == [4, 5, 6]
    _assert_trees_close(resumed["params"], full["params"])
    _assert_trees_close(resumed["opt_state"], full["opt_state"])
    a, b = (_lines(d / "metrics.jsonl") for d in (full_dir, tmp_path / "part"))
    for x, y in zip([r for r in a if r["split"] == "train"], [r for r in b if r["split"] == "train"], strict=True):
        assert x["step"] == y["step"] and x["loss"] == pytest.approx(y["loss"], rel=1e-6)
    assert sorted(p.name for p in (full_dir / "state").iterdir()) == ["000000003", "000000006"]
    with pytest.raises(PreAffordError, match=r"differing fields: .*learning_rate: checkpoint 0.003, now 0.001.*seed"):
        train(_cfg(data, tmp_path / "part", seed=1, learning_rate=1e-3))
    longer = train(_cfg(data, tmp_path / "part", steps=7, eval_every=1))  # --steps and cadence may change
    assert longer["step"] == 7


def test_staged_training_runs_the_authors_stages_and_resumes_at_a_stage_boundary(data, tmp_path):
    """--schedule staged: separate backbones; steps 1-2 train the critic, 3-4 the proposal, 5-6
    the affordance, each network frozen once its stage ends, each stage logging its own terms.
    A run killed right after the proposal stage's last checkpoint (step 4) resumes into the
    affordance stage with a fresh optimiser, exactly as the uninterrupted run went on."""
    from mjx_preafford.nets.networks import NETWORKS
    # No validation split: one program less to compile (the stages' programs are what is tested).
    cfg = _cfg(data, tmp_path / "staged", schedule="staged", stage_steps=(2, 2), checkpoint_every=2, val_fraction=0.0)
    assert cfg.stage_starts() == {"critic": 0, "proposal": 2, "affordance": 4}
    full = train(cfg)
    rows = [r for r in _lines(tmp_path / "staged" / "metrics.jsonl") if r["split"] == "train"]
    assert [r["stage"] for r in rows] == ["critic"] * 2 + ["proposal"] * 2 + ["affordance"] * 2
    terms = {"critic": {"critic"}, "proposal": {"geometric", "kl"}, "affordance": {"affordance"}}
    for r in rows:
        assert {"critic", "geometric", "kl", "affordance"} & set(r) == terms[r["stage"]], r
    net, params, _ = checkpoint.load_module(full["final"])
    assert net.separate_backbones and net == ModuleNetConfig.smoke("grasp", separate_backbones=True)
    like = jax.eval_shape(lambda k: losses.init_train_state(net, k, cfg.nets()[1]), jax.random.key(0))
    at4 = checkpoint.load_train_state(tmp_path / "staged" / "state" / "000000004", like).params["params"]
    for name, value in params["params"].items():  # the last stage moved the affordance network alone
        same = all(np.array_equal(a, b) for a, b in zip(jax.tree_util.tree_leaves(value),
                                                         jax.tree_util.tree_leaves(at4[name])))
        assert same == (name not in NETWORKS["affordance"]), name
    killed = tmp_path / "killed"
    shutil.copytree(tmp_path / "staged", killed)
    shutil.rmtree(killed / "state" / "000000006")
    shutil.rmtree(killed / "final")
    resumed = train(dataclasses.replace(cfg, out=killed))
    assert [h["step"] for h in resumed["history"]] == [5, 6]
    _assert_trees_close(resumed["params"], full["params"])
    _assert_trees_close(resumed["opt_state"], full["opt_state"])
    with pytest.raises(PreAffordError, match="stage_starts: checkpoint .*'affordance': 4.*now .*'affordance': 5"):
        train(dataclasses.replace(cfg, out=killed, stage_steps=(2, 3), steps=7))


def test_a_training_state_from_before_the_schedules_resumes_as_joint(data, full_run, tmp_path):
    """States written before --schedule existed lack its fields in their config: they were joint
    runs, and resume as such (an old run must not be refused over fields it could not know); so
    do states written before --more-data (one dataset)."""
    full_dir, _ = full_run
    old = tmp_path / "old"
    shutil.copytree(full_dir, old)
    for state in (old / "state").iterdir():
        doc = json.loads((state / checkpoint.STATE_JSON).read_text())
        assert doc["config"].pop("stage_starts") == {"all": 0}
        assert doc["config"].pop("schedule") == "joint" and doc["config"].pop("stage_steps") == []
        assert doc["config"].pop("more_data") == [] and doc["config"].pop("more_relays") == []
        (state / checkpoint.STATE_JSON).write_text(json.dumps(doc))
    assert train(_cfg(data, old, steps=7))["step"] == 7
    with pytest.raises(PreAffordError, match="differing fields: schedule: checkpoint 'joint', now 'staged'"):
        train(_cfg(data, old, steps=8, schedule="staged"))


TWO_DEVICES = """
import pathlib, sys
import jax, numpy as np
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.policy.relay import relay
from mjx_preafford.learning.train import train
from tests.test_train import _cfg, _relay_cfg
data, out, grasp = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), pathlib.Path(sys.argv[3])
assert jax.local_device_count() == 2, jax.devices()
try:
    train(_cfg(data, out / "odd", batch=7))
except PreAffordError as exc:
    print("ERROR:", exc)
res = train(_cfg(data, out / "run"))  # resumes the one-device state of step 3
assert [h["step"] for h in res["history"]] == [4, 5, 6]
leaves = jax.tree_util.tree_leaves(res["params"])
assert all(len(x.sharding.device_set) == 2 and x.sharding.is_fully_replicated for x in leaves)
np.savez(out / "params.npz", *[np.asarray(x) for x in leaves])
relay(_relay_cfg(data, grasp, out / "relay"))
# Evaluation splits its rollouts over the devices too: a batch they do not divide fails at once.
from mjx_preafford.evaluation import evaluate
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.data.world import build_world, load_objects
try:
    # A tiny sweep: should the check regress, the failure comes after building one small world, not all.
    evaluate.sweep(evaluate.EvalConfig(random_init=True, batch=3, scenes=("edge",), categories=("phone",),
                                       instances=1, signature=1))
except PreAffordError as exc:
    print("SWEEP ERROR:", exc)
ccfg = CollectConfig(engine="mjx", task="pregrasp", categories=("phone",), instances=1, scenes=("edge",), signature=1)
world = build_world("edge", load_objects(ccfg, ("phone",)), ccfg, ("phone",))
try:
    evaluate.run_episodes(world, None, evaluate.EvalConfig(), "preafford", "module", jax.random.key(0),
                          np.zeros(5, np.int32))
except PreAffordError as exc:
    print("EPISODES ERROR:", exc)
from jax.sharding import PartitionSpec
assert len(world.batch_sharding(4).device_set) == 2 and world.batch_sharding(4).spec == PartitionSpec("batch")
# Every stage of an episode splits the batch: render, decisions, rollouts; the closed loop renders
# the pushed phones (poses split by the push rollout) again before the grasp.
ecfg = evaluate.EvalConfig(random_init=True, resolution=64, points=256, top_points=4, proposals=4, max_pushes=1,
                           necessity_threshold=1.0)
nets, ids = evaluate.load_nets(ecfg), np.zeros(2, np.int32)
res = evaluate.run_episodes(world, nets, ecfg, "preafford", "module", jax.random.key(3), ids)
valid = ~res["invalid"]
assert valid.any() and (res["pushes"][valid] == 1).all() and not res["success"][valid].any(), res
# ... and the split batch's clouds and decisions equal those of the batch on the first device.
ep, *_ = world.sample(jax.random.key(4), jax.numpy.asarray(ids))
cams = world.cameras(jax.random.key(5), ep.object_pos)
def decide():
    cloud = world.render(jax.random.key(6), ids, ep.object_pos, ep.object_quat, cams, ecfg.points, ecfg.resolution)
    (g, params_g), (p, params_p) = nets
    _, (params_g, params_p) = world.place(cloud.points, (params_g, params_p))
    score, grasp = evaluate.grasp_step(params_g, cloud, jax.random.key(7), net=g, pcfg=ecfg.policy.sampling_only())
    push = evaluate.push_step(params_p, cloud, jax.random.key(8), np.int32(0), net=p, pcfg=ecfg.policy.sampling_only())
    return cloud, score, grasp, push
split = decide()
assert all(len(x.sharding.device_set) == 2 for x in (split[0].points, split[1], split[3])), split[0].points.sharding
# A batch of several render chunks (64 episodes) stays split: XLA alone would gather it and
# render the whole batch on each device (output replicated).
many = np.zeros(256, np.int32)
big = world.render(jax.random.key(9), many, np.repeat(np.asarray(ep.object_pos[:1]), 256, 0),
                   np.repeat(np.asarray(ep.object_quat[:1]), 256, 0),
                   jax.tree_util.tree_map(lambda x: np.repeat(np.asarray(x[:1]), 256, 0), cams), 32, 16)
assert big.points.sharding.spec == PartitionSpec("batch") and big.points.shape == (256, 32, 4), big.points.sharding
world.devices = world.devices[:1]
first = decide()
assert all(x.sharding.device_set == {jax.devices()[0]} for x in (first[0].points, first[1], first[3]))
for a, b in zip(jax.tree_util.tree_leaves(split), jax.tree_util.tree_leaves(first), strict=True):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-5)
"""


def _relay_cfg(data, grasp, out):
    from mjx_preafford.policy.relay import RelayRunConfig
    return RelayRunConfig(pregrasp=data / "pregrasp", grasp=grasp, out=out, batch=4, top_points=3, proposals=2,
                          progress=False)


def test_two_local_devices_train_and_relay_as_one(data, full_run, tmp_path):
    """Data parallel on 2 fake CPU devices: a one-device state of step 3 resumed there to step
    6, every batch split over both devices, the parameters replicated; the losses and parameters
    equal the uninterrupted one-device run's up to float rounding (XLA sums the halves'
    gradients in another order; measured 2e-5 at most, while one Adam step of a gradient
    computed on half the batch alone moves parameters by up to the learning rate, 3e-3), and so
    do the relay's scores with the trained module (each device rendering its part). Evaluation
    runs closed-loop episodes with every stage split over both devices, and its clouds and
    decisions equal the first device's alone. A batch the devices do not divide is a clear
    error, in training and in evaluation (before anything is compiled)."""
    from mjx_preafford.data.dataset import open_dataset
    from mjx_preafford.policy.relay import relay
    full_dir, full = full_run
    assert train(_cfg(data, tmp_path / "run", steps=3))["step"] == 3
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    proc = subprocess.run([sys.executable, "-c", TWO_DEVICES, str(data), str(tmp_path), str(full["final"])], env=env,
                          text=True, capture_output=True, timeout=600, cwd=pathlib.Path(__file__).parents[1])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ERROR: --batch 7 is not divisible by the 2 local devices" in proc.stdout
    assert "SWEEP ERROR: --batch 3 is not divisible by the 2 local devices" in proc.stdout
    assert "EPISODES ERROR: --batch 5 is not divisible by the 2 local devices" in proc.stdout
    two = np.load(tmp_path / "params.npz")
    _assert_trees_close([two[f"arr_{i}"] for i in range(len(two.files))], jax.tree_util.tree_leaves(full["params"]),
                        atol=1e-3)
    a, b = (_lines(d / "metrics.jsonl") for d in (full_dir, tmp_path / "run"))
    # The same train steps 1-6 and the same validation at step 6 (the 3-step run also validated at its end).
    a, b = ([r for r in rows if r["split"] == "train" or r["step"] == 6] for rows in (a, b))
    assert [(r["split"], r["step"]) for r in a] == [(r["split"], r["step"]) for r in b]
    for x, y in zip(a, b):
        assert x["loss"] == pytest.approx(y["loss"], rel=1e-4), (x, y)
    relay(_relay_cfg(data, full["final"], tmp_path / "relay_one"))
    one, two = open_dataset(tmp_path / "relay_one"), open_dataset(tmp_path / "relay")
    assert len(one) == len(two) == 9
    # Per record the same score up to rounding; a top-affordance choice between near-tied points
    # (tiny nets after 6 steps, whose affordance is nearly flat) can amplify that in one record
    # (measured: one of 9 off by 2e-4 with LayerNorm in the backbone, by 1.8e-3 without), while
    # the other records agree to 1e-7.
    for k in ("score_before", "score_after", "target"):
        off = np.abs(two[k] - one[k])
        assert off.max() < 5e-3 and (off > 1e-5).sum() <= 1, (k, off)
    np.testing.assert_array_equal(two["valid"], one["valid"])


@pytest.mark.parametrize("args, message", [
    (["--data", "{root}/nothing"], "error: no dataset at .*nothing"),
    (["--data", "{root}/pregrasp"], "holds a pregrasp dataset, not grasp"),
    (["--task", "pregrasp", "--data", "{root}/grasp", "--relay", "{root}/relay"],
     "holds a grasp dataset, not pregrasp"),
    (["--task", "pregrasp", "--data", "{root}/pregrasp"], "run `python -m mjx_preafford.relay`"),
    (["--data", "{root}/empty"], "empty dataset"),
    (["--out", "{root}/grasp/manifest.json/out"], "cannot write to --out"),
    (["--batch", "9"], "--batch 9 is larger than the 8 usable training records"),
    (["--points", "32"], "--points 32 is below the 64 centres"),
    (["--affordance-topk", "9"], r"--affordance-topk must lie in 0 \.\. 8 \(the proposals drawn per point\), got 9"),
    (["--lr-decay", "0"], r"--lr-decay must lie in \(0, 1\], got 0.0"),
    (["--lr-decay-every", "-1"], "--lr-decay-every must be >= 0, got -1"),
    (["--affordance-points", "-1"], "--affordance-points must be >= 0, got -1"),
    (["--split-seed", str(2**32)], "--split-seed must lie in 0 .. 4294967295, got 4294967296"),
    (["--stage-steps", "2", "2"], "--stage-steps 2 2 is only for --schedule staged"),
    (["--schedule", "staged", "--stage-steps", "3"], r"--stage-steps takes two step counts >= 1 \(critic, proposal\), "
                                                      "got 3"),
    (["--schedule", "staged", "--steps", "4", "--stage-steps", "2", "2"],
     "--steps 4 leaves no step to the affordance stage after --stage-steps 2 2"),
    (["--more-data", "{root}/pregrasp"], r"--more-data is only for --task pregrasp"),
    (["--task", "pregrasp", "--data", "{root}/pregrasp", "--relay", "{root}/relay", "--more-data", "{root}/pregrasp"],
     r"--more-relays names 0 relay dataset\(s\) for the 1 of --more-data: give one per dataset"),
])
def test_bad_inputs_are_clear_errors(data, tmp_path, args, message):
    argv = ["--preset", "smoke", "--data", f"{data}/grasp", "--out", str(tmp_path / "o"), "--no-progress"]
    with pytest.raises(SystemExit, match=message):
        main(argv + [a.format(root=data) for a in args])


def test_cli_trains_the_pregrasp_module(data, tmp_path):
    assert parse(["--preset", "smoke"]) == PRESETS["smoke"]
    main(["--preset", "smoke", "--task", "pregrasp", "--data", str(data / "pregrasp"), "--relay", str(data / "relay"),
          "--out", str(tmp_path / "push"), "--steps", "4", "--resolution", "64", "--no-progress"])
    net, params, meta = checkpoint.load_module(tmp_path / "push" / "final")
    assert net.action == "push" and meta["step"] == 4
    assert np.isfinite(meta["val"]["l1"]) and meta["relay"].endswith("relay")


def test_validation_weighs_the_cvae_terms_by_their_own_samples():
    """Two batches of 4 usable samples: one success with geometric error 2.0, and three with
    1.0: the mean over the 4 proposal samples is (2 + 3) / 4 = 1.25 (weighing by usable samples
    gave 1.5); a batch without a success (its cVAE terms 0) does not pull them down, while the
    critic term averages all 12 usable samples."""
    rows = [dict(loss=3.0, critic=0.3, geometric=2.0, kl=0.4, weight=4.0, proposal_weight=1.0),
            dict(loss=2.0, critic=0.6, geometric=1.0, kl=0.2, weight=4.0, proposal_weight=3.0),
            dict(loss=0.9, critic=0.9, geometric=0.0, kl=0.0, weight=4.0, proposal_weight=0.0)]
    agg = aggregate_validation(rows)
    assert agg["geometric"] == pytest.approx(1.25) and agg["kl"] == pytest.approx((0.4 + 0.6) / 4)
    assert agg["critic"] == pytest.approx(0.6) and agg["loss"] == pytest.approx(5.9 / 3)
    assert agg["samples"] == 12.0 and set(agg) == {"loss", "critic", "geometric", "kl", "samples"}
    none = aggregate_validation([dict(rows[2])])
    assert none["geometric"] is None and none["kl"] is None and none["critic"] == pytest.approx(0.9)
    json.dumps(none, allow_nan=False)  # what the checkpoint's meta and metrics.jsonl need


def test_loss_weight_masks_samples_out():
    cfg = ModuleNetConfig.smoke("grasp")
    params = init_params(cfg, jax.random.key(0))
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(4, 3, 3)))
    batch = dict(xyz=jnp.asarray(rng.uniform(-0.3, 0.3, (4, 128, 3)), jnp.float32), flag=jnp.ones((4, 128)),
                 contact_idx=jnp.asarray([3, 7, 1, 9], jnp.int32),
                 action=matrix_to_rotation_6d(jnp.asarray(q, jnp.float32)),
                 target=jnp.asarray([1.0, 0.0, 1.0, 0.0]), affordance_target=jnp.asarray([0.2, 0.7, 0.1, 0.9]))
    loss_fn = jax.jit(losses.make_loss_fn(cfg, losses.TrainConfig.smoke()))
    key = jax.random.key(1)
    _, plain = loss_fn(params, batch, key)
    _, ones = loss_fn(params, dict(batch, weight=jnp.ones(4)), key)
    for k in plain:
        assert float(ones[k]) == pytest.approx(float(plain[k]), rel=1e-6), k
    w = jnp.asarray([1.0, 1.0, 0.0, 0.0])
    _, masked = loss_fn(params, dict(batch, weight=w), key)
    sub = {k: v[:2] for k, v in batch.items()}
    _, first_two = loss_fn(params, sub, key)
    for k in ("critic", "affordance"):  # no per-sample noise in these terms
        assert float(masked[k]) == pytest.approx(float(first_two[k]), rel=1e-5), k
    # Masked rows may hold anything: no term moves when they change.
    junk = dict(batch, weight=w, target=jnp.asarray([1.0, 0.0, 0.0, 1.0]),
                affordance_target=jnp.asarray([0.2, 0.7, 0.8, 0.0]),
                action=batch["action"].at[2:].set(jnp.asarray([0.0, 1, 0, 1, 0, 0])))
    _, moved = loss_fn(params, junk, key)
    for k in masked:
        assert float(moved[k]) == pytest.approx(float(masked[k]), rel=1e-6), k
    assert float(masked["critic"]) != pytest.approx(float(plain["critic"]), rel=1e-3)


def test_validation_ignores_padded_points():
    """eval_fn honours the `valid (B, N)` padding mask as the loss does: padded points moved far
    away (valid False) change neither the loss terms nor the critic accuracy / L1, while the same
    move without the mask does change them (the mask is what holds them still)."""
    from mjx_preafford.learning.train import make_eval_fn
    rng = np.random.default_rng(2)
    n, n_valid = 128, 96
    xyz = rng.uniform(-0.3, 0.3, (4, n, 3)).astype(np.float32)
    moved = xyz.copy()
    moved[:, n_valid:] = rng.uniform(-3, 3, (4, n - n_valid, 3))
    valid = jnp.asarray(np.arange(n)[None].repeat(4, 0) < n_valid)
    key = jax.random.key(1)
    for action in ("grasp", "push"):
        cfg = ModuleNetConfig.smoke(action)
        params = init_params(cfg, jax.random.key(0))
        if action == "grasp":
            q, _ = np.linalg.qr(rng.normal(size=(4, 3, 3)))
            act, target = matrix_to_rotation_6d(jnp.asarray(q, jnp.float32)), jnp.asarray([1.0, 0.0, 1.0, 0.0])
        else:
            act, target = jnp.asarray(rng.normal(0, 0.05, (4, 2)), jnp.float32), jnp.asarray([0.4, -0.1, 0.8, 0.0])
        batch = dict(flag=jnp.ones((4, n)), contact_idx=jnp.asarray([3, 7, 1, 9], jnp.int32), action=act,
                     target=target, weight=jnp.ones(4), affordance_target=jnp.asarray([0.2, 0.7, 0.1, 0.9]))
        eval_fn = jax.jit(make_eval_fn(cfg, losses.TrainConfig.smoke()))
        a = eval_fn(params, dict(batch, xyz=jnp.asarray(xyz), valid=valid), key)
        b = eval_fn(params, dict(batch, xyz=jnp.asarray(moved), valid=valid), key)
        c = eval_fn(params, dict(batch, xyz=jnp.asarray(moved)), key)
        score = "accuracy" if action == "grasp" else "l1"
        assert score in a
        for k in a:
            assert float(b[k]) == pytest.approx(float(a[k]), rel=1e-5, abs=1e-6), (action, k)
        assert any(float(c[k]) != pytest.approx(float(a[k]), rel=1e-4) for k in ("critic", score)), action


def test_config_is_frozen_and_validated(data, tmp_path):
    cfg = _cfg(data, tmp_path)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.steps = 3  # type: ignore[misc]
    with pytest.raises(PreAffordError, match="--relay is only for --task pregrasp"):
        dataclasses.replace(cfg, relay=data / "relay").validate()
    with pytest.raises(PreAffordError, match="--steps must be >= 1"):
        dataclasses.replace(cfg, steps=0).validate()
