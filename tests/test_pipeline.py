"""`python -m mjx_preafford.pipeline` end to end at toy size (phones and books on the edge table,
phones in the evaluation): every stage writes its folder, two push rounds are collected, relayed
and trained on, the tables come out, and a second run skips the finished work. Its collections
build the worlds of tests/test_collect.py's TINY runs (phones and books, 2 instances, 1 box,
edge, batch 8) and its evaluation that of tests/test_evaluate.py (phones): the run's persistent
XLA cache then holds their programs. The push rounds' rule and their resumption are also tested
on stand-in collect and relay stages that compile nothing (FakeStages)."""

import dataclasses
import json
import shutil

import numpy as np
import pytest

from mjx_preafford.experiment import pipeline
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.data.dataset import Column, DatasetWriter, open_dataset
from mjx_preafford.learning.checkpoint import load_module_meta
from mjx_preafford.evaluation.evaluate import EvalConfig
from mjx_preafford.policy.relay import RelayRunConfig
from mjx_preafford.learning.train import TrainRunConfig


def _toy(out) -> pipeline.PipelineConfig:
    data = dict(categories=("phone", "book"), scenes=("edge",), instances=2, signature=1, batch=8, successes=2,
                failures=12, max_batches=2, progress=False)
    nets = dict(steps=2, resolution=64, smoke_sized_nets=True, eval_every=2, val_batches=1, checkpoint_every=2,
                log_every=1, progress=False)
    return pipeline.PipelineConfig(
        # Two push rounds: the relay finds nowhere near the 10,000 successes asked.
        out=out, push_rounds=2, grasp_data=CollectConfig(**data),
        grasp_model=TrainRunConfig(batch=1, points=256, **nets),
        push_data=CollectConfig(task="pregrasp", **data), relay=RelayRunConfig(batch=8, top_points=4, proposals=3,
                                                                              progress=False),
        # The smoke preset's batch and points: the pre-grasp training step of tests/test_train.py
        # and tests/test_relay.py.
        push_model=TrainRunConfig(task="pregrasp", batch=4, points=512, **nets),
        evaluate=EvalConfig(categories=("phone",), scenes=("edge",), methods=("no_pregrasp", "preafford"), signature=1,
                            tables=("2",), episodes=4, batch=8, instances=2, resolution=64, points=256,
                            top_points=4, proposals=4, max_pushes=1))


def test_toy_pipeline_runs_every_stage_and_resumes(tmp_path):
    cfg = _toy(tmp_path)
    log = []
    rows = pipeline.run(cfg, log=log.append)
    for stage in ("grasp_data", "push_data", "relay"):
        assert len(open_dataset(tmp_path / stage)) > 0, stage
    assert (tmp_path / "grasp_model" / "final").is_dir() and (tmp_path / "push_model" / "final").is_dir()
    calibration = [r for r in rows if r["table"] == "calibration"]
    rows = [r for r in rows if r["table"] != "calibration"]
    assert {(r["method"], r["scene"], r["split"]) for r in rows} == {("no_pregrasp", "edge", "custom"),
                                                                     ("preafford", "edge", "custom")}
    assert {(r["scene"], r["split"]) for r in calibration} == {("edge", "custom")}  # the necessity score's table
    saved = [r for r in json.loads((tmp_path / "evaluate" / "results.json").read_text()) if r["table"] != "calibration"]
    assert [r["successes"] for r in saved] == [r["successes"] for r in rows]
    # Both methods met the same 8 phones (instances 10, 11: not the collections' 0, 1); the paired
    # rates count the episodes valid for both.
    assert len({r["paired_valid"] for r in rows}) == 1 and all(r["paired_valid"] <= r["valid"] for r in rows)
    assert all(r["first_instance"] == 10 for r in rows)
    assert "| preafford |" in (tmp_path / "evaluate" / "tables.md").read_text()
    for data, relay in ("push_data", "relay"), ("push_data_round2", "relay_round2"):
        assert len(open_dataset(tmp_path / relay)) == len(open_dataset(tmp_path / data))  # a relay row per record
    # Two push rounds (the 10,000 successes asked are out of reach), both trained on.
    rounds = json.loads((tmp_path / "push_rounds.json").read_text())
    records = len(open_dataset(tmp_path / "push_data")) + len(open_dataset(tmp_path / "push_data_round2"))
    assert len(rounds["rounds"]) == 2 and rounds["records"] == records and not rounds["reached"]
    assert any(line.startswith("== push rounds: 2 of at most 2 ran") for line in log)
    trained = load_module_meta(tmp_path / "push_model" / "final")["train_config"]
    assert trained["more_data"] == [str(tmp_path / "push_data_round2")]
    # Run again: the datasets are complete and the models trained, so nothing is added.
    names = ("grasp_data", "push_data", "relay", "push_data_round2", "relay_round2")
    before = {s: len(open_dataset(tmp_path / s)) for s in names}
    pipeline.run(dataclasses.replace(cfg, stages=("grasp_data", "push_data", "relay")), log=log.append)
    assert before == {s: len(open_dataset(tmp_path / s)) for s in before}
    # A run killed between the rounds (round 1 relayed, round 2 not begun) collects and relays
    # round 2 again into the same records.
    columns = {"push_data_round2": ("object", "action", "pos_after"), "relay_round2": ("record", "target")}
    old = {(s, c): open_dataset(tmp_path / s)[c] for s, cols in columns.items() for c in cols}
    for s in columns:
        shutil.rmtree(tmp_path / s)
    pipeline.run(dataclasses.replace(cfg, stages=("push_data", "relay")), log=log.append)
    for (s, c), v in old.items():
        np.testing.assert_array_equal(open_dataset(tmp_path / s)[c], v, err_msg=f"{s}/{c}")


def test_an_evaluation_on_the_collected_instances_is_refused_before_any_stage(tmp_path):
    cfg = _toy(tmp_path)
    cfg = dataclasses.replace(cfg, evaluate=dataclasses.replace(cfg.evaluate, first_instance=1))
    with pytest.raises(pipeline.PreAffordError, match=r"instances 1 \.\. 2 overlap the grasp_data stage's 0 \.\. 1.*"
                                                      r"--evaluate.first-instance 2"):
        pipeline.run(cfg)
    assert not any(tmp_path.iterdir())  # nothing collected
    pipeline.check(dataclasses.replace(cfg, evaluate=dataclasses.replace(cfg.evaluate, first_instance=2)).resolved())


def test_linking_folders_come_from_out(tmp_path):
    cfg = pipeline.PipelineConfig(out=tmp_path, grasp_model=TrainRunConfig(data=tmp_path / "elsewhere")).resolved()
    assert cfg.grasp_model.data == tmp_path / "grasp_data" and cfg.relay.grasp == tmp_path / "grasp_model" / "final"
    assert cfg.push_model.relay == tmp_path / "relay" and cfg.evaluate.push == tmp_path / "push_model" / "final"
    assert cfg.grasp_data.task == "grasp" and cfg.push_data.task == "pregrasp" and cfg.push_model.task == "pregrasp"
    # The evaluation meets the kind of objects the modules were trained on: the push data's
    # ShapeNet folder, unless it names its own.
    shapenet = pipeline.PipelineConfig(out=tmp_path, push_data=CollectConfig(shapenet_root=tmp_path / "sn"))
    assert shapenet.resolved().evaluate.shapenet_root == tmp_path / "sn"
    own = dataclasses.replace(shapenet, evaluate=EvalConfig(shapenet_root=tmp_path / "other"))
    assert own.resolved().evaluate.shapenet_root == tmp_path / "other"
    with pytest.raises(SystemExit, match="--preset needs one of"):
        pipeline.parse(["--preset", "huge"])
    smoke = pipeline.parse(["--preset", "smoke", "--grasp-data.batch", "32"])
    assert smoke.grasp_data.batch == 32 and smoke.grasp_model.smoke_sized_nets
    # Every stage's settings are checked before the first stage runs (nothing is written).
    for flags, message in [(["--evaluate.max-pushes", "-1"], r"evaluate stage \(--evaluate\.\*\): --max-pushes must"),
                           (["--relay.top-points", "0"], r"relay stage .*--top-points must be >= 1"),
                           (["--push-model.steps", "0"], r"push_model stage \(--push-model\.\*\): --steps must"),
                           (["--grasp-data.scenes", "moon"], r"grasp_data stage .*unknown scene 'moon'"),
                           (["--evaluate.grasp-pinch", "2"], r"evaluate stage .*--grasp-pinch must lie in \[0, 1\]")]:
        with pytest.raises(SystemExit, match=message):
            pipeline.main(["--preset", "smoke", "--out", str(tmp_path / "bad")] + flags)
    assert not (tmp_path / "bad").exists()


# --------------------------------------------------------------------------- push rounds


class FakeStages:
    """collect and relay replaced by writers of tiny datasets (no simulation, nothing compiles),
    resumable as theirs are: a round's push data holds 4 values drawn from its seed; its relay
    finds `successes[push data folder name]` successes. `interrupt`: stage folders whose first
    call raises KeyboardInterrupt (a kill) before writing anything."""

    def __init__(self, successes: dict[str, int], interrupt=()):
        self.successes, self.interrupt, self.calls = successes, set(interrupt), []

    def _kill(self, folder):
        if folder.name in self.interrupt:
            self.interrupt.discard(folder.name)
            raise KeyboardInterrupt(f"killed in {folder.name}")

    def collect(self, cfg):
        self.calls.append(("collect", cfg.out.name, cfg.seed))
        self._kill(cfg.out)
        with DatasetWriter(cfg.out, cfg.dataset_key(), {"x": Column("float32")}, seed=cfg.seed) as w:
            if not w.complete:
                w.append(0, {"x": np.random.default_rng(cfg.seed).random(4)}, {})
                w.done({"stored": 4})

    def relay(self, cfg):
        self.calls.append(("relay", cfg.out.name, cfg.pregrasp.name))
        self._kill(cfg.out)
        n, k = len(open_dataset(cfg.pregrasp)), self.successes[cfg.pregrasp.name]
        with DatasetWriter(cfg.out, {"pregrasp": str(cfg.pregrasp)}, {"success": Column("bool")}, seed=cfg.seed) as w:
            if not w.complete:
                w.append(0, {"success": np.arange(n) < k}, {})
                w.done({"records": n, "valid": n, "successes": k})
            return w.summary


def _rounds_config(out, target: int, rounds: int, stages=("push_data", "relay")) -> pipeline.PipelineConfig:
    return pipeline.PipelineConfig(out=out, stages=stages, push_rounds=rounds,
                                   push_model=TrainRunConfig(task="pregrasp", push_successes=target))


def _fake(monkeypatch, **kw) -> FakeStages:
    fake = FakeStages(**kw)
    monkeypatch.setattr(pipeline.collect, "collect", fake.collect)
    monkeypatch.setattr(pipeline.relaying, "relay", fake.relay)
    return fake


ROUND_SUCCESSES = {"push_data": 2, "push_data_round2": 1, "push_data_round3": 3, "push_data_round4": 9}


def test_push_rounds_run_until_the_relays_find_the_target_or_the_cap(tmp_path, monkeypatch):
    assert pipeline.more_rounds([], 1, 1) and pipeline.more_rounds([2, 1], 4, 3)
    assert not pipeline.more_rounds([2, 2], 4, 3) and not pipeline.more_rounds([0, 0, 0], 4, 3)
    assert pipeline.round_seed(7, 1) == 7 and len({pipeline.round_seed(7, r) for r in (1, 2, 3)}) == 3
    assert pipeline.round_seed(7, 2) == pipeline.round_seed(7, 2) != pipeline.round_seed(8, 2)
    fake, log = _fake(monkeypatch, successes=ROUND_SUCCESSES), []
    pipeline.run(_rounds_config(tmp_path, target=5, rounds=4), log=log.append)  # 2 + 1 + 3 >= 5 after round 3
    seeds = [pipeline.round_seed(0, r) for r in (1, 2, 3)]
    assert fake.calls == [("collect", "push_data", seeds[0]), ("relay", "relay", "push_data"),
                          ("collect", "push_data_round2", seeds[1]), ("relay", "relay_round2", "push_data_round2"),
                          ("collect", "push_data_round3", seeds[2]), ("relay", "relay_round3", "push_data_round3")]
    s = json.loads((tmp_path / "push_rounds.json").read_text())
    assert [r["successes"] for r in s["rounds"]] == [2, 1, 3] and s["records"] == 12 and s["reached"]
    assert s["stopped"] == "target reached" and s["complete"]
    assert ("== push rounds: 3 of at most 4 ran, 12 push records, 6 successes of the 5 asked "
            "(--push-model.push-successes): target reached") in log
    stages = [json.loads(x)["stage"] for x in (tmp_path / "pipeline_runs.jsonl").read_text().splitlines()]
    assert stages[::2] == ["push_data", "relay", "push_data_round2", "relay_round2", "push_data_round3", "relay_round3"]
    # The push module trains on every round.
    sub = pipeline.trained_rounds(_rounds_config(tmp_path, 5, 4).resolved(), s)
    assert sub.data == tmp_path / "push_data" and sub.relay == tmp_path / "relay"
    assert sub.more_data == (tmp_path / "push_data_round2", tmp_path / "push_data_round3")
    assert sub.more_relays == (tmp_path / "relay_round2", tmp_path / "relay_round3")
    # The cap: 2 rounds find 3 of the 50 asked, and the log says the target was missed.
    log.clear()
    pipeline.run(_rounds_config(tmp_path / "cap", target=50, rounds=2), log=log.append)
    assert log[-1].endswith("3 successes of the 50 asked (--push-model.push-successes): target not reached "
                            "(--push-rounds 2 reached)")
    assert not (tmp_path / "cap" / "push_data_round3").exists()


def test_an_interrupted_push_round_resumes_into_the_same_rounds_and_records(tmp_path, monkeypatch):
    _fake(monkeypatch, successes=ROUND_SUCCESSES)
    pipeline.run(_rounds_config(tmp_path / "a", target=5, rounds=4), log=lambda _: None)
    # Killed in round 2's relay, then between rounds 2 and 3 (before round 3's collection starts).
    fake = _fake(monkeypatch, successes=ROUND_SUCCESSES, interrupt=("relay_round2", "push_data_round3"))
    cfg = _rounds_config(tmp_path / "b", target=5, rounds=4)
    for _ in range(2):
        with pytest.raises(KeyboardInterrupt):
            pipeline.run(cfg, log=lambda _: None)
    assert json.loads((tmp_path / "b" / "push_rounds.json").read_text())["complete"] is False
    pipeline.run(cfg, log=lambda _: None)
    assert not fake.interrupt
    a, b = (json.loads((tmp_path / x / "push_rounds.json").read_text()) for x in "ab")
    assert a == b and len(a["rounds"]) == 3
    for name, col in (("push_data", "x"), ("relay", "success")):
        for r in (1, 2, 3):
            folder = pipeline.round_folders(tmp_path / "a", r)[name == "relay"].name
            np.testing.assert_array_equal(open_dataset(tmp_path / "a" / folder)[col],
                                          open_dataset(tmp_path / "b" / folder)[col])


def test_the_push_model_refuses_rounds_left_unfinished_by_a_stage_subset(tmp_path, monkeypatch):
    _fake(monkeypatch, successes=ROUND_SUCCESSES)
    record = pipeline.RunRecord(tmp_path / "pipeline_runs.jsonl")
    pipeline.run(_rounds_config(tmp_path, target=5, rounds=1), log=lambda _: None)  # round 1 alone
    # Without push_data and relay among --stages the rounds are read as they stand: round 2 is
    # missing, so a push module of this config (4 rounds allowed) is not trained on fewer rounds.
    cfg = _rounds_config(tmp_path, target=5, rounds=4, stages=("push_model",)).resolved()
    rounds = pipeline.push_rounds(cfg, lambda _: None, record)
    assert [r["round"] for r in rounds["rounds"]] == [1] and not rounds["complete"]
    with pytest.raises(pipeline.PreAffordError, match=r"round 2's push data .* not collected.*--push-rounds 1 to "
                                                      r"train on the 1 finished round"):
        pipeline.trained_rounds(cfg, rounds)
    one = _rounds_config(tmp_path, target=5, rounds=1, stages=("push_model",)).resolved()
    assert pipeline.trained_rounds(one, pipeline.push_rounds(one, lambda _: None, record)).more_data == ()
    # A relay alone goes on into the rounds already collected, no further.
    fake = _fake(monkeypatch, successes=ROUND_SUCCESSES)
    fake.collect(cfg.push_round(2)[0])
    fake.calls.clear()
    relay_only = _rounds_config(tmp_path, target=5, rounds=4, stages=("relay",)).resolved()
    rounds = pipeline.push_rounds(relay_only, lambda _: None, record)
    assert fake.calls == [("relay", "relay", "push_data"), ("relay", "relay_round2", "push_data_round2")]
    assert "round 3's push data" in rounds["stopped"] and not rounds["complete"]


def test_push_rounds_flag_errors(tmp_path):
    assert pipeline.PRESETS["smoke"].push_rounds == 1 and pipeline.PRESETS["cpu"].push_rounds == 3
    assert pipeline.PRESETS["default"].push_rounds == 5
    for flags, message in [(["--push-rounds", "0"], r"^error: --push-rounds must be >= 1 \(1: one push collection "
                                                    r"and relay\), got 0$"),
                           (["--push-model.more-data", "x"], r"--push-model.more-data is set by the pipeline"),
                           (["--push-model.more-relays", "x"], r"--push-model.more-relays is set by the pipeline")]:
        with pytest.raises(SystemExit, match=message):
            pipeline.main(["--preset", "smoke", "--out", str(tmp_path / "bad")] + flags)
    assert not (tmp_path / "bad").exists()
