"""Closed-loop evaluation (evaluate.py) on the edge scene with flat phones and untrained
smoke-sized networks: physical sanity (a flat phone is not grasped), the necessity check and the
closed loop's stop, open loop's single push, no recompilation across batches, thresholds or push
counts, the Wilson interval, the tables and the CLI errors."""

import dataclasses

import jax
import numpy as np
import pytest

from mjx_preafford.learning import checkpoint
from mjx_preafford.evaluation import evaluate
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.nets.networks import ModuleNetConfig, init_params
from mjx_preafford.data.world import build_world, load_objects
from tests.compiles import backend_compiles

B = 8
BASE = evaluate.EvalConfig(random_init=True, resolution=64, points=256, top_points=4, proposals=4, max_pushes=2)


@pytest.fixture(scope="module")
def setup():
    cats = ("phone",)
    ccfg = CollectConfig(engine="mjx", task="pregrasp", categories=cats, instances=2, scenes=("edge",), signature=1)
    world = build_world("edge", load_objects(ccfg, cats), ccfg, cats)
    nets = evaluate.load_nets(BASE)
    ids = np.arange(B, dtype=np.int32) % len(world.objects)
    return world, nets, ids


def _run(setup, method="preafford", grasper="module", seed=0, **kw):
    world, nets, ids = setup
    return evaluate.run_episodes(world, nets, dataclasses.replace(BASE, **kw), method, grasper,
                                 jax.random.key(seed), ids)


def test_flat_phones_are_not_grasped_and_necessity_threshold_zero_skips_pushing(setup):
    direct = _run(setup, "no_pregrasp")
    assert not direct["invalid"].all()
    assert not direct["success"][~direct["invalid"]].any()  # flat on the table: no pinch grasp
    assert (direct["pushes"] == 0).all() and np.all(direct["moved"] < 0.01)
    # Threshold 0: every scene already counts as graspable, so PreAfford does exactly no_pregrasp.
    skipped = _run(setup, "preafford", necessity_threshold=0.0)
    assert (skipped["pushes"] == 0).all()
    for k in ("success", "invalid", "blocked_grasp"):
        np.testing.assert_array_equal(skipped[k], direct[k], err_msg=k)
    np.testing.assert_allclose(skipped["score_before"], direct["score_before"])


def test_closed_loop_pushes_until_max_and_open_loop_once(setup):
    world = setup[0]
    traces = dict(world.sim.traces), dict(evaluate.TRACES)
    # Threshold 1: an untrained critic never reaches it, so the loop runs all its pushes, but for
    # objects it pushed off the table or out of view: they are failures, pushed no further.
    def pushes_until_max_or_lost(out) -> int:
        on = ~out["invalid"] & ~out["fell"] & ~out["lost"]
        gone = ~out["invalid"] & (out["fell"] | out["lost"])
        assert (out["pushes"][on] == BASE.max_pushes).all(), out
        assert (out["pushes"][gone] >= 1).all() and not out["success"][gone].any(), out
        return int(on.sum())

    closed = _run(setup, "preafford", necessity_threshold=1.0)
    kept = pushes_until_max_or_lost(closed)
    valid = ~closed["invalid"]
    assert np.any(closed["moved"][valid] > 0.01)  # the pushes moved objects
    assert np.all(closed["score_before"] < 1.0)
    once = _run(setup, "open_loop", necessity_threshold=1.0, seed=1)
    assert (once["pushes"][~once["invalid"]] == 1).all()
    for method, seed in (("random_direction", 0), ("center_point", 1)):
        kept += pushes_until_max_or_lost(_run(setup, method, necessity_threshold=1.0, seed=seed))
    # Untrained networks' pushes drop most phones off the edge (4-8 of 8 in a run, measured over
    # seeds 0-5 and the three methods; these three runs kept 1, 4 and 3 on the table at commit
    # 4a12904, 1, 5 and 3 before it): some of the 24 stayed on and were pushed every time.
    assert kept > 0
    # Same shapes, new keys and methods (open_loop pushed with PreAfford's decision again, under
    # another key): the rollouts compiled once, the grasp decision once for every method, and the
    # push decision once for all push methods (the method is data).
    if traces[0]["push"]:  # programs shared with earlier tests: no new trace at all
        assert world.sim.traces == traces[0]
    assert world.sim.traces["push"] <= 1 and world.sim.traces["grasp"] <= 1
    assert evaluate.TRACES["grasp_step"] - traces[1]["grasp_step"] <= 1
    assert evaluate.TRACES["push_step"] - traces[1]["push_step"] <= 1
    # The threshold and the push count are the host loop's: other values compile nothing.
    before = dict(evaluate.TRACES)
    _run(setup, "preafford", necessity_threshold=0.5, max_pushes=1, seed=4)
    assert evaluate.TRACES == before
    # No push budget: the open loop's single push is not made either.
    none = _run(setup, "open_loop", necessity_threshold=1.0, max_pushes=0, seed=1)
    assert (none["pushes"] == 0).all() and np.all(none["moved"] < 0.01) and evaluate.TRACES == before


def test_networks_from_a_checkpoint_run_the_programs_of_fresh_ones(setup, tmp_path):
    """A checkpoint restores parameters committed to a device, fresh ones are not; jit keys its
    programs on that, so run_episodes places both alike and the toy pipeline's evaluation of
    trained networks compiles no decision program that this file's did not."""
    world, nets, ids = setup
    _run(setup, "preafford", necessity_threshold=1.0, max_pushes=1, seed=5)
    loaded = []
    for name, (net, params) in zip(("g", "p"), nets):
        checkpoint.save_module(tmp_path / name, params, net, step=0, meta={})
        net2, params2, _ = checkpoint.load_module(tmp_path / name)
        assert net2 == net
        loaded.append((net2, params2))
    with backend_compiles() as compiled:
        out = evaluate.run_episodes(world, tuple(loaded), dataclasses.replace(BASE, necessity_threshold=1.0,
                                                                              max_pushes=1),
                                    "preafford", "module", jax.random.key(5), ids)
    assert not [n for n in compiled if "_step" in n], compiled
    again = _run(setup, "preafford", necessity_threshold=1.0, max_pushes=1, seed=5)
    np.testing.assert_array_equal(out["pushes"], again["pushes"])
    np.testing.assert_allclose(out["score_before"], again["score_before"], rtol=1e-6)


def test_objects_pushed_out_of_view_or_off_the_table_are_failures(setup, monkeypatch):
    """A push that carries the object out of every camera point's view (here 5 m sideways) or off
    the table (1 m down) ends the episode as a failure: not voided (before, out of view was
    invalid), pushed no further, never a success, whatever the physics of its grasp; every
    other episode of the batch runs exactly as without them."""
    world = setup[0]
    plain = _run(setup, "preafford", necessity_threshold=1.0)
    valid = ~plain["invalid"]
    away = np.flatnonzero(valid & ~plain["fell"])[0]  # on the table after its first push
    down = np.flatnonzero(valid & (np.arange(B) != away))[0]
    assert valid.sum() >= 3, plain  # sideways, down, and one left alone at least
    real = world.sim.push

    def push(ep):  # the first push of `away` and `down` goes wrong (later ones are masked out)
        out = real(ep)
        return out._replace(object_pos_after=out.object_pos_after.at[away, 0].add(5.0).at[down, 2].add(-1.0))

    monkeypatch.setattr(world.sim, "push", push)
    res = _run(setup, "preafford", necessity_threshold=1.0)
    assert res["lost"].tolist() == [i == away for i in range(B)], res["lost"]
    assert res["fell"][down] and not res["fell"][away] and not res["lost"][down]
    assert not res["invalid"][[away, down]].any() and not res["success"][[away, down]].any()
    assert res["pushes"][away] == res["pushes"][down] == 1
    rest = np.setdiff1d(np.arange(B), [away, down])
    for k in ("success", "invalid", "pushes", "fell", "lost", "blocked_grasp"):
        np.testing.assert_array_equal(res[k][rest], plain[k][rest], err_msg=k)
    np.testing.assert_allclose(res["moved"][rest], plain["moved"][rest], rtol=1e-6)

def test_unsound_counts_the_episodes_that_physics_voided_during_the_policy(setup, monkeypatch):
    """An episode whose push goes unsound is invalid (neither success nor failure) and counted
    `unsound`; one whose object no camera point sees before any push is invalid, not unsound."""
    world = setup[0]
    plain = _run(setup, "preafford", necessity_threshold=1.0)
    valid = np.flatnonzero(~plain["invalid"])
    blown, unseen = valid[0], valid[1]
    real_push, real_render, renders = world.sim.push, world.render, []

    def push(ep):
        out = real_push(ep)
        return out._replace(invalid=out.invalid.at[blown].set(True), start_contact=out.start_contact.at[blown].set(False))

    def render(*args, **kwargs):
        cloud = real_render(*args, **kwargs)
        renders.append(1)
        return cloud._replace(valid=cloud.valid.at[unseen].set(False)) if len(renders) == 1 else cloud

    monkeypatch.setattr(world.sim, "push", push)
    monkeypatch.setattr(world, "render", render)
    res = _run(setup, "preafford", necessity_threshold=1.0)
    assert res["invalid"][[blown, unseen]].all() and not res["success"][[blown, unseen]].any()
    assert res["unsound"].tolist() == (plain["unsound"] | (np.arange(B) == blown)).tolist()
    np.testing.assert_array_equal(plain["unsound"], plain["invalid"])  # every object seen at the start


def test_sampler_grasper_runs_and_no_pregrasp_never_asks_the_push_module(setup, monkeypatch):
    def no_push(*args, **kwargs):
        raise AssertionError("no_pregrasp ran the push module")

    monkeypatch.setattr(evaluate, "push_step", no_push)
    out = _run(setup, "no_pregrasp", grasper="sampler")
    assert out["success"].shape == (B,) and not out["success"][~out["invalid"]].any()


def test_wilson_interval_hand_computed():
    lo, hi = evaluate.wilson(0, 10)
    assert lo == 0.0 and abs(hi - 0.2775) < 1e-3
    lo, hi = evaluate.wilson(5, 10)
    assert abs(lo - 0.2366) < 1e-3 and abs(hi - 0.7634) < 1e-3
    assert evaluate.wilson(0, 0) == (0.0, 1.0)


def _save_modules(tmp_path, grasp_meta, push_meta):
    paths = []
    for name, meta in (("grasp", grasp_meta), ("push", push_meta)):
        net = ModuleNetConfig.smoke(name)
        checkpoint.save_module(tmp_path / name, init_params(net, jax.random.key(0)), net, step=1, meta=meta)
        paths.append(tmp_path / name)
    return paths


def test_objects_a_module_was_trained_on_are_an_error_before_any_compile(tmp_path, monkeypatch):
    """The seen split must be scored on shapes the modules did not train on: the checkpoints list
    their trained objects, and evaluation instances among them stop the sweep, naming them,
    before a world is built (--first-instance moves past them; --allow-trained-objects lets them)."""
    g, p = _save_modules(tmp_path, {"trained_objects": ["phone_000", "phone_001"]},
                         {"trained_objects": ["book_000", "phone_011"]})
    monkeypatch.setattr(evaluate, "build_worlds", lambda *a: pytest.fail("a world was built"))
    cfg = evaluate.EvalConfig(grasp=g, push=p, categories=("phone",), instances=2, scenes=("edge",))
    with pytest.raises(evaluate.PreAffordError, match=r"push module was trained on 1 of the custom split's 2 "
                                                      r"objects \(phone_011\).*--first-instance"):
        evaluate.sweep(cfg)  # instances 10 and 11 by default
    with pytest.raises(evaluate.PreAffordError, match=r"grasp module was trained on 2 .*phone_000, phone_001"):
        evaluate.sweep(dataclasses.replace(cfg, first_instance=0))
    metas = evaluate.module_metas(cfg)
    objects = load_objects(CollectConfig(categories=("phone",), instances=2, first_instance=12), ("phone",))
    assert [o.name for o in objects] == ["phone_012", "phone_013"]
    evaluate.check_unseen_objects(cfg, metas, "seen", objects)  # past both modules' objects: fine
    evaluate.check_unseen_objects(dataclasses.replace(cfg, allow_trained_objects=True), metas, "seen",
                                  load_objects(CollectConfig(categories=("phone",), instances=2), ("phone",)))


class _StubWorld:
    """What the sweep reads of a world when run_episodes is stubbed: its scene and categories."""

    def __init__(self, scene, objects):
        self.scene, self.category_names = scene, tuple(dict.fromkeys(o.category for o in objects))
        self.category_of = np.array([self.category_names.index(o.category) for o in objects])


def _stub_sweep(monkeypatch, outcome=lambda method, ids: (np.zeros(len(ids), bool), np.zeros(len(ids), np.int32))):
    """Stubs the episodes (outcome(method, ids) -> success, pushes), the worlds and the networks;
    -> the list of run_episodes calls (scene, method, grasper, key data, ids)."""
    calls = []

    def record(world, nets, cfg, method, grasper, key, ids):
        calls.append((world.scene, method, grasper, np.asarray(jax.random.key_data(key)).tolist(), ids.tolist()))
        n = len(ids)
        success, pushes = outcome(method, ids)
        z = np.zeros(n, bool)
        return dict(success=success, invalid=z, unsound=z, pushes=pushes, fell=z, lost=z, unsafe=z,
                    blocked_grasp=z, score_before=np.full(n, 0.5))

    monkeypatch.setattr(evaluate, "run_episodes", record)
    monkeypatch.setattr(evaluate, "build_worlds",
                        lambda ccfg, objects, cats: {s: _StubWorld(s, objects) for s in ccfg.scenes})
    monkeypatch.setattr(evaluate, "load_nets", lambda cfg: None)
    return calls


def test_a_cells_episodes_do_not_depend_on_the_other_scenes_swept(monkeypatch):
    """The wall cell of a sweep over edge and wall meets the objects and keys of a sweep over the
    wall alone, the same for every method; the two scenes, every batch, and the seen and unseen
    splits draw apart (the episodes themselves are stubbed: only their inputs are compared)."""
    calls = _stub_sweep(monkeypatch)
    cfg = evaluate.EvalConfig(random_init=True, categories=("phone", "book"), instances=2, batch=4, episodes=2,
                              methods=("no_pregrasp", "preafford"), tables=("2",), progress=False)
    inputs = {}
    for scenes in (("edge", "wall"), ("wall",)):
        calls.clear()
        evaluate.sweep(dataclasses.replace(cfg, scenes=scenes))
        inputs[scenes] = {(scene, method): [c[3:] for c in calls if c[:2] == (scene, method)]
                          for scene in scenes for method in cfg.methods}
    both, wall = inputs["edge", "wall"], inputs["wall",]
    assert both["wall", "preafford"] == wall["wall", "preafford"] == wall["wall", "no_pregrasp"]
    assert len(wall["wall", "preafford"]) == 2  # 4 objects x 2 episodes, batches of 4
    keys = [k for scene in ("edge", "wall") for k, _ in both[scene, "preafford"]]
    assert len({str(k) for k in keys}) == 4
    assert both["edge", "preafford"] != both["wall", "preafford"]
    seen, unseen, easy = (np.asarray(jax.random.key_data(evaluate.cell_streams(0, split, "wall", d)[1]))
                          for split, d in (("seen", "hard"), ("unseen", "hard"), ("seen", "easy")))
    assert not np.array_equal(seen, unseen) and not np.array_equal(seen, easy)


def test_every_object_instance_gets_its_episodes():
    """--episodes is per object instance: each index exactly that often, shuffled, padded from
    the start to whole batches."""
    ids = evaluate.episode_ids(np.random.default_rng(0), objects=5, per_object=3, batch=4)
    assert len(ids) == 16 and ids.dtype == np.int32
    np.testing.assert_array_equal(np.bincount(ids[:15], minlength=5), [3] * 5)
    np.testing.assert_array_equal(ids[15:], ids[:1])
    assert not np.array_equal(ids[:15], np.sort(ids[:15]))  # mixed across batches


def test_methods_name_their_push_and_loop():
    plans = {m: evaluate.method_plan(m) for m in evaluate.METHODS}
    assert plans == {"no_pregrasp": (None, False), "preafford": ("preafford", False), "open_loop": ("preafford", True),
                     "random_direction": ("random_direction", False), "center_point": ("center_point", False),
                     "random_direction_open_loop": ("random_direction", True),
                     "center_point_open_loop": ("center_point", True)}
    with pytest.raises(evaluate.PreAffordError, match="unknown method 'teleport'"):
        evaluate.method_plan("teleport")


def test_table_iv_counts_pushed_episodes_and_shares_table_ii_cells(monkeypatch, tmp_path):
    """Table IV on stubbed episodes with known pushes: PreAfford pushes objects of even index and
    grasps those of index 0 mod 3, so the pre-grasping and success rates are hand-countable; its
    hard multi cell is Table II's preafford multi cell (run once); a second sweep with --out
    resumes every cell from disk and calls no episode, another --seed runs them again, and so do
    other objects under the same settings."""
    outcome = lambda method, ids: (ids % 3 == 0, np.where(ids % 2 == 0, 1, 0).astype(np.int32))  # noqa: E731
    calls = _stub_sweep(monkeypatch, outcome)
    cfg = evaluate.EvalConfig(random_init=True, splits=("seen",), scenes=("multi",), methods=("preafford",),
                              tables=("2", "4"), instances=2, episodes=3, batch=5, progress=False, out=tmp_path)
    rows = evaluate.sweep(cfg)
    easy, hard = (len(evaluate.split_categories("seen", d)) * 2 for d in ("easy", "hard"))
    assert len(calls) == sum(-(-n * 3 // 5) for n in (easy, hard))  # the hard multi cell ran once, for both tables
    iv = {r["difficulty"]: r for r in rows if r["table"] == "4"}
    for d, n in (("easy", easy), ("hard", hard)):
        ids = np.repeat(np.arange(n), 3)
        assert iv[d]["valid"] == 3 * n
        assert iv[d]["pregrasp_episodes"] == int((ids % 2 == 0).sum())
        assert iv[d]["successes"] == int((ids % 3 == 0).sum())
    ii = next(r for r in rows if r["table"] == "2")
    assert ii["successes"] == iv["hard"]["successes"] and ii["cell"] == iv["hard"]["cell"]
    text = evaluate.format_tables(rows)
    assert "### Table IV: compatibility on the multi scene, PreAfford (%)" in text
    assert "| | seen easy | seen hard |" in text
    k, m = iv["easy"]["pregrasp_episodes"], iv["easy"]["valid"]
    lo, hi = evaluate.wilson(k, m)
    assert f"| pre-grasping rate | {100 * k / m:.1f} [{100 * lo:.1f}, {100 * hi:.1f}] |" in text
    calls.clear()
    assert [r["successes"] for r in evaluate.sweep(cfg)] == [r["successes"] for r in rows]
    assert calls == []
    evaluate.sweep(dataclasses.replace(cfg, seed=1))
    assert len(calls) > 0
    # Kept cells of other objects (a generator changed under the same settings) run again.
    calls.clear()
    monkeypatch.setattr(evaluate.sweep_cells, "objects_digest", lambda objects: "other objects")
    evaluate.sweep(cfg)
    assert len(calls) > 0


def test_clouds_follow_what_the_modules_were_trained_on(setup, tmp_path):
    """--points / --resolution 0 take the modules' training settings; modules trained on other
    clouds need them given; given ones win; --random-init falls back to 8192 points at 448 px."""
    clouds = lambda points, res: {"train_config": {"points": points, "resolution": res}}  # noqa: E731
    g, p = _save_modules(tmp_path, clouds(512, 96), clouds(512, 96))
    cfg = evaluate.EvalConfig(grasp=g, push=p)
    got = evaluate.cloud_settings(cfg, evaluate.module_metas(cfg))
    assert (got.points, got.resolution) == (512, 96)
    got = evaluate.cloud_settings(dataclasses.replace(cfg, resolution=64), evaluate.module_metas(cfg))
    assert (got.points, got.resolution) == (512, 64)
    metas = {"grasp": clouds(512, 96), "push": clouds(256, 96)}
    with pytest.raises(evaluate.PreAffordError, match=r"other --points \(grasp: 512, push: 256\): pass --points"):
        evaluate.cloud_settings(cfg, metas)
    assert evaluate.cloud_settings(dataclasses.replace(cfg, points=300), metas).points == 300
    got = evaluate.cloud_settings(evaluate.EvalConfig(random_init=True), {})
    assert (got.points, got.resolution) == (8192, 448)
    with pytest.raises(evaluate.PreAffordError, match="run_episodes needs the cloud size: points 0"):
        evaluate.run_episodes(setup[0], None, evaluate.EvalConfig(random_init=True), "preafford", "module",
                              jax.random.key(0), np.zeros(8, np.int32))


def test_tables_format():
    """Cells: rate [Wilson 95 %] (n); Avg: the mean of the scenes' rates with the pooled counts'
    interval (hand-computed: 5/10 -> [23.7, 76.3], 0/10 -> [0.0, 27.8], 10/20 -> [29.9, 70.1])."""
    rows = [dict(table="2", split="seen", scene=s, method=m, grasper="module", valid=10, invalid=i, successes=k,
                 success_rate=k / 10) for s in ("edge", "wall") for m, i, k in (("no_pregrasp", 0, 0), ("preafford", 2, 5))]
    rows.append(dict(table="sampler", split="seen", scene="edge", method="preafford", grasper="sampler", valid=0, invalid=4,
                     successes=0, success_rate=None))
    text = evaluate.format_tables(rows)
    assert "| method | edge | wall | Avg |" in text
    assert "| preafford | 50.0 [23.7, 76.3] (n=10, 2 invalid) | 50.0 [23.7, 76.3] (n=10, 2 invalid) | 50.0 [29.9, 70.1] |" in text
    assert "| no_pregrasp | 0.0 [0.0, 27.8] (n=10) | 0.0 [0.0, 27.8] (n=10) | 0.0 [0.0, 16.1] |" in text
    assert "preafford + sampler | - (n=0, 4 invalid) | - |" in text
    assert "paired_success_rate" not in text  # no paired counts given: nothing to say
    for r in rows[:4]:
        r["paired_valid"] = 8  # preafford lost 2 episodes no_pregrasp kept
    assert "results.json's `paired_success_rate`" in evaluate.format_tables(rows)


def test_calibration_bins_the_necessity_score_against_the_direct_grasp():
    score = np.array([0.05, 0.1, 0.3, 0.85, 0.9, 1.0])
    success = np.array([False, True, False, True, True, False])
    row = evaluate.calibration_row("seen", "edge", score, success, 0.8)
    assert row["table"] == "calibration" and row["above_threshold"] == 3 and row["episodes"] == 6
    assert [(b["episodes"], b["direct_successes"]) for b in row["bins"]] == [(2, 1), (1, 0), (0, 0), (0, 0), (3, 2)]
    assert row["bins"][4]["success_rate"] == pytest.approx(2 / 3) and row["bins"][2]["success_rate"] is None
    text = evaluate.format_tables([row])
    assert "| seen | edge | 6 | 0.53 | 3 | 1/2 | 0/1 | 0/0 | 0/0 | 2/3 |" in text


def test_config_errors(tmp_path):
    with pytest.raises(SystemExit, match="unknown scene"):
        evaluate.main(["--random-init", "--scenes", "edge", "roof"])
    with pytest.raises(SystemExit, match="unknown method"):
        evaluate.main(["--random-init", "--methods", "teleport"])
    with pytest.raises(SystemExit, match="--grasp CHECKPOINT is required"):
        evaluate.main([])
    with pytest.raises(SystemExit, match="does not exist"):
        evaluate.main(["--grasp", str(tmp_path / "g"), "--push", str(tmp_path / "p")])
    # Sizes and policy settings are checked before any world is built (each named as its flag;
    # --instances 0 used to fail deep in the object loader, the others after the first batch began).
    for flags, message in [(["--instances", "0"], "--instances must be >= 1, got 0"),
                           (["--max-pushes", "-1"], "--max-pushes must be >= 0, got -1"),
                           (["--seed", "-3"], "--seed must lie in 0 .. 4294967295, got -3"),
                           (["--top-points", "0"], "--top-points must be >= 1, got 0"),
                           (["--points", "-1"], "--points must be >= 0, got -1"),
                           (["--resolution", "4"], r"--resolution must be 0 \(the modules' own\) or >= 8, got 4"),
                           (["--first-instance", "-1"], "--first-instance must be >= 0, got -1"),
                           (["--shapenet-root", str(tmp_path / "nowhere")], "does not exist or is not a folder"),
                           (["--necessity-threshold", "1.5"], r"--necessity-threshold must lie in \[0, 1\], got 1.5"),
                           (["--methods", "preafford", "no_pregrasp", "preafford"], "--methods names 'preafford' twice"),
                           (["--categories", "phone", "phone"], "--categories names 'phone' twice: phone phone"),
                           (["--points", "8"], "--top-points 10 exceeds the 8 points per cloud"),
                           (["--signature", "3"], r"--signature must be 0 \(automatic\) or one of")]:
        with pytest.raises(SystemExit, match=message):
            evaluate.main(["--random-init"] + flags)
    # run_episodes is public (notebooks): a misspelt method is an error, not the closed loop.
    with pytest.raises(evaluate.PreAffordError, match=r"method 'open-loop' / grasper 'module'; choose from"):
        evaluate.run_episodes(None, None, evaluate.EvalConfig(random_init=True), "open-loop", "module",
                              jax.random.key(0), np.zeros(8, np.int32))
    push = ModuleNetConfig.smoke("push")
    params = init_params(push, jax.random.key(0))
    checkpoint.save_module(tmp_path / "p", params, push, step=0, meta={})
    cfg = evaluate.EvalConfig(grasp=tmp_path / "p", push=tmp_path / "p")
    with pytest.raises(Exception, match="holds a push module, not a grasp module"):
        evaluate.load_nets(cfg.validate())
