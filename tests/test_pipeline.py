"""`python -m mjx_preafford.pipeline` end to end at toy size (phones and books on the edge table,
phones in the evaluation): every stage writes its folder, the tables come out, and a second run
skips the finished work. Its collections build the worlds of tests/test_collect.py's TINY runs
(phones and books, 2 instances, 1 box, edge, batch 8) and its evaluation that of
tests/test_evaluate.py (phones): the run's persistent XLA cache then holds their programs."""

import dataclasses
import json

import pytest

from mjx_preafford.experiment import pipeline
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.data.dataset import open_dataset
from mjx_preafford.evaluation.evaluate import EvalConfig
from mjx_preafford.policy.relay import RelayRunConfig
from mjx_preafford.learning.train import TrainRunConfig


def _toy(out) -> pipeline.PipelineConfig:
    data = dict(categories=("phone", "book"), scenes=("edge",), instances=2, signature=1, batch=8, successes=2,
                failures=12, max_batches=2, progress=False)
    nets = dict(steps=2, resolution=64, smoke_sized_nets=True, eval_every=2, val_batches=1, checkpoint_every=2,
                log_every=1, progress=False)
    return pipeline.PipelineConfig(
        out=out, grasp_data=CollectConfig(**data), grasp_model=TrainRunConfig(batch=1, points=256, **nets),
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
    relay_n = len(open_dataset(tmp_path / "relay"))
    assert relay_n == len(open_dataset(tmp_path / "push_data"))  # one relay row per push record
    # Run again: the datasets are complete and the models trained, so nothing is added.
    before = {s: len(open_dataset(tmp_path / s)) for s in ("grasp_data", "push_data", "relay")}
    pipeline.run(dataclasses.replace(cfg, stages=("grasp_data", "push_data", "relay")), log=log.append)
    assert before == {s: len(open_dataset(tmp_path / s)) for s in before}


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
