"""`python -m mjx_preafford.relay` on a tiny hand-made pre-grasp dataset with an untrained
(smoke-sized) grasp module: targets follow p_d p_r p_s (c2_after - c2_before) with scores
recomputed independently, an unmoved object gets exactly 0, a fallen one no credit (also when
it fell out of view), one pushed out of view loses its whole score, a cloud before the push
without the object is invalid, an interrupted relay
resumes to the same records, and the pre-grasp module trains on the result."""

import math

import jax
import numpy as np
import pytest

from mjx_preafford.learning import checkpoint
from mjx_preafford.policy import relay
from mjx_preafford.perception.camera import Camera, Intrinsics
from mjx_preafford.data.dataset import DatasetWriter, open_dataset
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.nets.networks import ModuleNetConfig, init_params
from mjx_preafford.perception.banks import make_object_bank, make_scene_bank
from mjx_preafford.perception.pointcloud import CloudConfig, render_clouds
from mjx_preafford.policy.policy import PolicyConfig, grasp_score
from mjx_preafford.data.world import load_objects
from tests.synthetic import make_records, tiny_config, write_dataset

N, RES, PTS = 10, 64, 256
STILL, FELL, FAR, CARRIED, BLIND, FELL_AWAY, HIDDEN = 3, 4, 5, 6, 7, 8, 9


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("relay")
    cfg = tiny_config("pregrasp")
    rec = make_records(cfg, N, seed=3, look_away=(BLIND,))
    rec["pos_after"][STILL], rec["quat_after"][STILL] = rec["pos_before"][STILL], rec["quat_before"][STILL]
    rec["fell"][FELL] = True
    rec["object_push_displacement"][FAR] = [0.03, 0.04, 0.0]
    rec["object_displacement"][FAR] = [0.3, 0.4, 0.0]  # the whole episode's: not p_d's window
    rec["rotation"][FAR] = math.pi / 2
    # p_d reads the object's displacement relative to the gripper's over the push phase (Delta
    # x_go): the gripper pushed FAR's object 0.1 m along -y, so it moved (0.03, 0.14) relative
    # to it; CARRIED moved with it.
    rec["gripper_displacement"][FAR] = [0.0, -0.1, 0.0]
    rec["object_push_displacement"][CARRIED] = rec["gripper_displacement"][CARRIED] = [0.2, 0.1, 0.0]
    # 3 m below the table: no camera sees the object after the push (fallen, or not).
    rec["fell"][FELL_AWAY] = True
    for i in (FELL_AWAY, HIDDEN):
        rec["pos_after"][i] = rec["pos_before"][i] + [0.0, 0.0, -3.0]
    write_dataset(root / "pregrasp", cfg, rec)
    net = ModuleNetConfig.smoke("grasp")
    params = init_params(net, jax.random.key(4))
    checkpoint.save_module(root / "grasp", params, net, step=0,
                           meta={"train_config": {"points": PTS, "resolution": RES}})
    return root, cfg, rec, net, params


def _run(root, out, **kw):
    cfg = relay.RelayRunConfig(pregrasp=root / "pregrasp", grasp=root / "grasp", out=out, batch=4, top_points=4,
                               proposals=3, progress=False, **kw)
    return cfg, relay.relay(cfg)


def _columns(path):
    ds = open_dataset(path)
    return {k: ds[k] for k in relay.COLUMNS}


def test_targets_follow_the_relay_formula_with_independent_scores(inputs, tmp_path):
    root, cfg, rec, net, params = inputs
    rcfg, summary = _run(root, tmp_path / "relay")
    got = _columns(tmp_path / "relay")
    assert summary["records"] == N and got["record"].tolist() == list(range(N))
    # Independent scores: render both poses with pointcloud.render_clouds and score with
    # policy.grasp_score, batch by batch with the relay's keys.
    objects = load_objects(cfg, cfg.category_list())
    intr = Intrinsics(RES, RES, 35.0)
    obank, sbank = make_object_bank(objects, intrinsics=intr), make_scene_bank(["edge"])
    pcfg = PolicyConfig(top_points=4, proposals=3)
    score = jax.jit(grasp_score, static_argnums=(0, 4))  # op by op: ~500 one-op compiles, ~45 s
    for b in range(math.ceil(N / 4)):
        idx = np.resize(np.arange(4 * b, min(N, 4 * b + 4)), 4)
        keys = jax.random.split(jax.random.fold_in(jax.random.key(0), b), 4)
        cams = Camera(rec["camera_rotation"][idx], rec["camera_position"][idx])
        scores = []
        for when in ("before", "after"):
            pc = render_clouds(obank, sbank, rec["object"][idx], np.zeros(4, np.int32), rec[f"pos_{when}"][idx],
                               rec[f"quat_{when}"][idx], cams, keys, intrinsics=intr, config=CloudConfig.for_points(PTS))
            s = np.asarray(score(net, params, pc.points, jax.random.fold_in(keys[0], 1), pcfg)[0])
            scores.append(np.where(np.asarray(pc.valid), s, np.nan))  # no object point: no score
        k = min(N, 4 * b + 4) - 4 * b
        np.testing.assert_allclose(got["score_before"][4 * b:4 * b + k], scores[0][:k], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(got["score_after"][4 * b:4 * b + k], scores[1][:k], rtol=1e-5, atol=1e-6)
    unseen = [i for i in range(N) if np.isnan(got["score_after"][i])]
    assert unseen == [BLIND, FELL_AWAY, HIDDEN] and np.isnan(got["score_before"]).tolist() == [
        i == BLIND for i in range(N)]
    ok = got["valid"]
    # Out of view after a safe push: nothing left to grasp, c2_after = 0 (hand-set here).
    after = np.where(np.isnan(got["score_after"]), 0.0, got["score_after"])
    expect = got["p_d"] * got["p_r"] * got["p_s"] * (after - got["score_before"])
    np.testing.assert_allclose(got["target"][ok & ~np.isnan(expect)], expect[ok & ~np.isnan(expect)], rtol=1e-6,
                               atol=1e-7)
    assert got["target"][STILL] == 0.0 and got["score_after"][STILL] == got["score_before"][STILL]
    assert got["p_s"][FELL] == 0.0 and got["target"][FELL] == 0.0
    # The authors' constants: p_d's scale 0.15 m, no rotation term.
    np.testing.assert_allclose([got["p_d"][FAR], got["p_r"][FAR]], [math.exp(-math.hypot(0.03, 0.14) / 0.15), 1.0],
                               rtol=1e-5)
    assert got["p_d"][CARRIED] == 1.0 and (got["p_r"] == 1.0).all()
    # A success raised the graspability by more than 40 % of max(c2_before, 0.25), safely.
    gain = after - got["score_before"]
    expect_success = ok & (got["p_s"] > 0) & (gain > 0.4 * np.maximum(got["score_before"], 0.25))
    np.testing.assert_array_equal(got["success"], expect_success)
    assert summary["successes"] == int(expect_success.sum())
    # Out of view after the push: a fallen object's push is still worth 0 (p_s), not dropped; an
    # unfallen one lost its whole graspability (target -p_d p_r c2_before < 0, valid); a push
    # whose cloud before missed the object is invalid.
    assert ok[FELL_AWAY] and got["p_s"][FELL_AWAY] == 0.0 and got["target"][FELL_AWAY] == 0.0
    assert ok[HIDDEN] and got["p_s"][HIDDEN] == 1.0 and got["score_before"][HIDDEN] > 0
    assert got["target"][HIDDEN] == pytest.approx(-got["p_d"][HIDDEN] * got["p_r"][HIDDEN]
                                                  * got["score_before"][HIDDEN], rel=1e-6)
    assert not ok[BLIND] and ok.sum() == N - 1
    assert abs(summary["mean_target"] - got["target"][ok].mean()) < 1e-6


def test_interrupted_relay_resumes_to_the_same_records(inputs, tmp_path, monkeypatch):
    root = inputs[0]
    _run(root, tmp_path / "full")
    real_append, calls = DatasetWriter.append, []

    def append_then_die(self, *a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt  # the second batch never commits
        return real_append(self, *a, **k)

    monkeypatch.setattr(DatasetWriter, "append", append_then_die)
    with pytest.raises(KeyboardInterrupt):
        _run(root, tmp_path / "part")
    monkeypatch.setattr(DatasetWriter, "append", real_append)
    assert len(open_dataset(tmp_path / "part")) == 4
    _run(root, tmp_path / "part")
    a, b = _columns(tmp_path / "full"), _columns(tmp_path / "part")
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_bad_inputs(inputs, tmp_path):
    root = inputs[0]
    push = ModuleNetConfig.smoke("push")
    checkpoint.save_module(tmp_path / "push", init_params(push, jax.random.key(0)), push, step=0, meta={})
    with pytest.raises(PreAffordError, match="push module; the relay needs the grasp module"):
        relay.relay(relay.RelayRunConfig(pregrasp=root / "pregrasp", grasp=tmp_path / "push", out=tmp_path / "o",
                                         progress=False))
    args = ["--pregrasp", str(root / "pregrasp"), "--grasp", str(root / "grasp"), "--out", str(tmp_path / "r"),
            "--batch", "4", "--proposals", "3", "--no-progress"]
    relay.main(args + ["--top-points", "4"])
    with pytest.raises(SystemExit, match="another config"):  # the same --out with other settings
        relay.main(args + ["--top-points", "2"])
    with pytest.raises(SystemExit, match="error: no dataset at .*nothing-here"):
        relay.main(["--pregrasp", str(root / "nothing-here"), "--grasp", str(root / "grasp"), "--out",
                    str(tmp_path / "r2"), "--no-progress"])
    for flags, message in [(["--top-points", "0"], "--top-points must be >= 1, got 0"),
                           (["--batch", "-2"], "--batch must be >= 0, got -2"),
                           (["--seed", str(2**32)], "--seed must lie in 0 .. 4294967295, got 4294967296"),
                           (["--resolution", "3"], "--resolution must be 0 .* or >= 8, got 3")]:
        with pytest.raises(SystemExit, match=message):  # before the checkpoint is read
            relay.main(["--pregrasp", str(root / "pregrasp"), "--grasp", str(tmp_path / "missing"), "--out",
                        str(tmp_path / "r4"), "--no-progress"] + flags)
    with pytest.raises(SystemExit, match="--top-points 20 exceeds the 16 points per cloud"):
        relay.main(["--pregrasp", str(root / "pregrasp"), "--grasp", str(root / "grasp"), "--out", str(tmp_path / "r5"),
                    "--no-progress", "--points", "16", "--top-points", "20"])
    gcfg = tiny_config("grasp")
    write_dataset(tmp_path / "grasp_data", gcfg, make_records(gcfg, 2))
    with pytest.raises(SystemExit, match="holds a grasp dataset, not pregrasp"):
        relay.main(["--pregrasp", str(tmp_path / "grasp_data"), "--grasp", str(root / "grasp"), "--out",
                    str(tmp_path / "r3"), "--no-progress"])


def test_pregrasp_module_trains_on_the_relay(inputs, tmp_path):
    from mjx_preafford.learning.train import main
    root = inputs[0]
    _run(root, tmp_path / "relay")
    main(["--preset", "smoke", "--task", "pregrasp", "--data", str(root / "pregrasp"), "--relay",
          str(tmp_path / "relay"), "--out", str(tmp_path / "push"), "--steps", "3", "--resolution", str(RES),
          "--no-progress"])
    net, _, meta = checkpoint.load_module(tmp_path / "push" / "final")
    assert net.action == "push" and meta["step"] == 3


def test_push_success_and_penalties_hand_computed():
    """The paper's successful push (graspability up by > 40 %, here of max(c2_before, 0.25)) and
    the authors' penalties (p_d scale 0.15 m, p_r only behind its flag), against hand numbers."""
    before = np.array([0.1, 0.1, 0.5, 0.5, 0.1, np.nan])
    after = np.array([0.35, 0.19, 0.71, 0.69, 0.9, 0.9])
    p_s = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 1.0])
    # gains 0.25 > 0.1; 0.09 < 0.1; 0.21 > 0.2; 0.19 < 0.2; unsafe; no score before.
    assert np.asarray(relay.push_success(before, after, p_s)).tolist() == [True, False, True, False, False, False]
    go = np.array([[0.09, 0.12, 0.5]])  # |xy| = 0.15 m: p_d = exp(-1); z is ignored
    rot, no = np.array([math.pi / 2]), np.array([False])
    p_d, p_r, p_s = (np.asarray(x) for x in relay.penalties(go, rot, no, no))
    np.testing.assert_allclose([p_d[0], p_r[0], p_s[0]], [math.exp(-1.0), 1.0, 1.0], rtol=1e-6)
    on = relay.RelayConfig(rotation=True)
    np.testing.assert_allclose(np.asarray(relay.penalties(go, rot, no, no, on)[1]), [math.exp(-1.0)], rtol=1e-6)
    target = relay.relay_target(np.array([0.2]), np.array([0.6]), go, rot, no, no)[0]
    np.testing.assert_allclose(np.asarray(target), [0.4 * math.exp(-1.0)], rtol=1e-6)
    # A fall is worth nothing whatever the scores.
    assert float(relay.relay_target(np.array([0.2]), np.array([0.9]), go, rot, np.array([True]), no)[0][0]) == 0.0
