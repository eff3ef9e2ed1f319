"""What a new user meets first at the command line: `--preset` (spelled either way, shown in
every help), help text on every flag, the pipeline refusing the flags it sets itself, and no
"Failed to import warp" lines."""

import ast
import dataclasses
import inspect
import pathlib
import subprocess
import sys
import textwrap
import typing

import pytest

from mjx_preafford.core import cli
from mjx_preafford.data import collect
from mjx_preafford.evaluation import evaluate
from mjx_preafford.experiment import pipeline, report
from mjx_preafford.policy import relay
from mjx_preafford.learning import train
from mjx_preafford.core.warp_quiet import DROPPED, drop_warp_lines

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_preset_is_read_in_both_spellings_and_a_bad_one_is_named():
    presets = {"default": 0, "smoke": 1}
    assert cli.preset_of(["--preset=smoke", "--batch", "3"], presets) == "smoke"
    assert cli.preset_of(["--batch", "3", "--preset", "smoke"], presets) == "smoke"
    assert cli.preset_of(["--batch", "3"], presets) == "default"
    assert cli.preset_of(["--preset", "smoke", "--preset=default"], presets) == "default"  # the last one wins
    with pytest.raises(SystemExit, match="--preset needs one of default, smoke, got 'huge'"):
        cli.preset_of(["--preset=huge"], presets)
    with pytest.raises(SystemExit, match="--preset needs one of default, smoke$"):
        cli.preset_of(["--preset"], presets)
    assert collect.parse(["--preset=smoke", "--batch", "4"]) == dataclasses.replace(collect.PRESETS["smoke"], batch=4)
    assert relay.parse(["--preset=smoke"]) == relay.PRESETS["smoke"] != relay.PRESETS["default"]
    assert relay.parse([]) == relay.RelayRunConfig()
    # Nested flags keep their names under the preset wrapper.
    assert relay.parse(["--penalty.rotation"]).penalty.rotation
    assert pipeline.parse(["--preset=smoke", "--grasp-data.batch", "32"]).grasp_data.batch == 32


@pytest.mark.parametrize("module", [collect, train, relay, evaluate, pipeline])
def test_every_help_offers_the_presets(module, capsys):
    with pytest.raises(SystemExit) as exit_:
        module.parse(["--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert "--preset {" + ",".join(module.PRESETS) + "}" in text
    assert "the paper's sizes, a GPU's work" in " ".join(text.split()).replace("│ ", "")


def _undocumented(cls, seen: set) -> list[str]:
    """Fields of dataclass `cls` (and of the dataclasses nested in it) without a docstring
    under them, which tyro shows as flags without help text."""
    if cls in seen:
        return []
    seen.add(cls)
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
    documented = {a.target.id for a, b in zip(body, body[1:]) if isinstance(a, ast.AnnAssign)
                  and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str)}
    hints = typing.get_type_hints(cls)
    out = [f"{cls.__name__}.{f.name}" for f in dataclasses.fields(cls) if f.name not in documented]
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            out += _undocumented(hints[f.name], seen)
    return out


def test_every_flag_has_help_text():
    seen: set = set()
    missing = [name for cls in (pipeline.PipelineConfig, report.ReportConfig) for name in _undocumented(cls, seen)]
    assert missing == []
    # The pipeline nests every other tool's config: all of them were read.
    assert {collect.CollectConfig, train.TrainRunConfig, relay.RelayRunConfig, relay.RelayConfig,
            evaluate.EvalConfig} <= seen


def _perturbed(value):
    """Another value of a simple field's type (None where there is no obvious one)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, pathlib.Path) or value is None:
        return pathlib.Path("elsewhere")
    return None


def test_the_pipeline_refuses_exactly_the_flags_it_sets(tmp_path):
    cfg = pipeline.PipelineConfig(out=tmp_path)
    resolved = cfg.resolved()
    for stage in pipeline.STAGES:
        sub, linked = getattr(cfg, stage), pipeline.LINKED[stage]
        for field in dataclasses.fields(sub):
            new = _perturbed(getattr(sub, field.name))
            if new is None:
                continue
            changed = dataclasses.replace(cfg, **{stage: dataclasses.replace(sub, **{field.name: new})}).resolved()
            kept = getattr(getattr(changed, stage), field.name) == new
            # A field the pipeline sets ignores the flag; every other one keeps it.
            assert kept != (field.name in linked), (stage, field.name)
        for name in linked:
            assert getattr(getattr(resolved, stage), name) is not None or name == "relay"
            flag = f"--{stage.replace('_', '-')}.{name.replace('_', '-')}"
            with pytest.raises(SystemExit, match=rf"^error: {flag} is set by the pipeline \(.+\); leave it out$"):
                pipeline.parse(["--preset", "smoke", flag, "x"])
            with pytest.raises(SystemExit, match=rf"^error: {flag} is set"):  # --a.b=x and --a_b.c spellings
                pipeline.parse([f"--{stage}.{name}=x"])
    with pytest.raises(SystemExit, match=r"^error: --evaluate.random-init is set by the pipeline \(off"):
        pipeline.parse(["--evaluate.no-random-init"])
    assert pipeline.parse(["--grasp-data.batch", "8"]).grasp_data.batch == 8  # a stage's own flag stays


def test_the_warp_lines_and_only_they_are_dropped():
    printed = "".join(line + "\n" for line in ("a", *DROPPED, "Failed to import warp: DLL load failed", "b"))
    assert drop_warp_lines(printed) == "a\nFailed to import warp: DLL load failed\nb\n"
    assert drop_warp_lines("no newline at the end") == "no newline at the end"


def test_a_help_prints_no_warp_lines():
    """In a fresh process (mujoco.mjx not yet imported), as a user runs it."""
    run = subprocess.run([sys.executable, "-m", "mjx_preafford.relay", "--help"], capture_output=True, text=True,
                         cwd=ROOT, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "Failed to import" not in run.stdout + run.stderr
    assert "--preset {default,smoke}" in run.stdout
