"""report.py: the stage table from pipeline_runs.jsonl and the learning curves, on a hand-made run folder."""

import json

import pytest

from mjx_preafford.experiment import report
from mjx_preafford.core.errors import PreAffordError


def _run(tmp_path):
    run = tmp_path / "run"
    events = [dict(time="2026-12-22T06:42:00Z", event="start", stage="grasp_data", command="python -m x --preset cpu",
                   commit="0123456789abcdef", dirty=False, cpu="AMD EPYC", cores=2, device="cpu:0"),
              dict(time="2026-12-22T06:45:19Z", event="done", stage="grasp_data", seconds=199.4),
              dict(time="2026-12-22T06:45:20Z", event="start", stage="grasp_model", command="python -m x --preset cpu",
                   commit="0123456789abcdef", dirty=True, cpu="AMD EPYC", cores=2, device="cpu:0")]
    run.mkdir()
    (run / "pipeline_runs.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    for name, metric in (("grasp_model", "accuracy"), ("push_model", "l1")):
        (run / name).mkdir()
        lines = [dict(step=s, split="train", loss=3.0 / s) for s in range(1, 41)]
        lines += [dict(step=s, split="val", loss=2.0 / s, critic=0.5, affordance=0.1, **{metric: 0.8}) for s in (20, 40)]
        (run / name / "metrics.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    return run


def test_the_stage_table_names_each_stage_its_time_commit_and_machine(tmp_path):
    text = report.run_table(_run(tmp_path))
    assert "| grasp_data | 2026-12-22T06:45:19Z" not in text  # the start time, not the end's
    assert "| grasp_data | 2026-12-22T06:42:00Z | 199 | `python -m x --preset cpu` | 0123456 | AMD EPYC, 2 cores, cpu:0 |" in text
    assert "| grasp_model | 2026-12-22T06:45:20Z | (interrupted) |" in text
    with pytest.raises(PreAffordError, match="not a pipeline run folder"):
        report.run_table(tmp_path)


def test_learning_curves_are_drawn_from_both_modules_metrics(tmp_path):
    path = tmp_path / "curves.png"
    report.curves(_run(tmp_path), path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_a_run_without_its_evaluation_is_a_clear_error(tmp_path):
    with pytest.raises(PreAffordError, match="evaluate stage has not finished"):
        report.report(report.ReportConfig(run=_run(tmp_path), out=tmp_path / "out"))


def test_the_relay_figure_counts_valid_records_and_successes(tmp_path):
    """Hand-made relay rows: 6 records, 5 valid, 2 of them successes, targets summing to 0.3."""
    import numpy as np
    from mjx_preafford.data.dataset import DatasetWriter
    from mjx_preafford.policy.relay import COLUMNS
    run = tmp_path / "run"
    run.mkdir()
    rows = dict(record=np.arange(6), target=np.array([0.0, 0.2, 0.15, -0.05, 0.0, 9.0]),
                score_before=np.array([0.1, 0.1, 0.3, 0.5, 0.2, 0.0]),
                score_after=np.array([0.1, 0.4, 0.5, 0.45, 0.2, 0.0]),
                p_d=np.ones(6), p_r=np.ones(6), p_s=np.ones(6),
                success=np.array([False, True, True, False, False, True]),
                valid=np.array([True, True, True, True, True, False]))
    with DatasetWriter(run / "relay", {"relay": True}, COLUMNS, seed=0) as w:
        w.append(0, {k: np.asarray(v, COLUMNS[k].dtype) for k, v in rows.items()}, {})
    path = tmp_path / "relay.png"
    line = report.relay_figure(run, path)
    assert line == ("Relay: 6 push records, 5 valid, 2 successes (40.0 % of valid); target mean 0.0600, "
                    "2 above 0; c2_before mean 0.240.")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_md_says_how_many_push_rounds_ran_and_what_they_found(tmp_path):
    """push_rounds.json (the pipeline's push rounds) -> run.md's line; the relay figure counts
    every round's relay rows."""
    import numpy as np
    from mjx_preafford.data.dataset import DatasetWriter
    from mjx_preafford.experiment import pipeline
    from mjx_preafford.policy.relay import COLUMNS
    run = tmp_path / "run"
    assert report.rounds_line(tmp_path).startswith("Push rounds: no push_rounds.json")
    done = [dict(round=1, push_data="push_data", relay="relay", records=4, valid=4, successes=1),
            dict(round=2, push_data="push_data_round2", relay="relay_round2", records=4, valid=3, successes=1)]
    pipeline.write_rounds(run, pipeline.rounds_summary(done, 5, 2, "--push-rounds 2 reached", complete=True))
    assert report.rounds_line(run) == (
        "Push rounds: 2 of at most 2 (`--push-rounds`), 8 push records, 2 relay successes of the 5 asked "
        "(`--push-model.push-successes`): target not reached (--push-rounds 2 reached).\n"
        "- round 1 (`push_data`, `relay`): 4 records, 4 valid, successes: 1\n"
        "- round 2 (`push_data_round2`, `relay_round2`): 4 records, 3 valid, successes: 1")
    for name, valid in (("relay", [True] * 4), ("relay_round2", [True, True, True, False])):
        rows = dict(record=np.arange(4), target=np.array([0.0, 0.2, 0.1, 0.0]), score_before=np.full(4, 0.1),
                    score_after=np.array([0.1, 0.4, 0.2, 0.1]), p_d=np.ones(4), p_r=np.ones(4), p_s=np.ones(4),
                    success=np.array([False, True, False, False]), valid=np.array(valid))
        with DatasetWriter(run / name, {"relay": name}, COLUMNS, seed=0) as w:
            w.append(0, {k: np.asarray(v, COLUMNS[k].dtype) for k, v in rows.items()}, {})
    line = report.relay_figure(run, tmp_path / "relay.png")
    assert line.startswith("Relay: 8 push records in 2 push rounds, 7 valid, 2 successes")
