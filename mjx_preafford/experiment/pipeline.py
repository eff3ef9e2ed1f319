"""`python -m mjx_preafford.pipeline`: the whole of PreAfford in one command, from nothing to
Tables II and IV.

Stages, each a module of its own with its own folder under --out (and each resumable: run the
same command again after an interruption and every finished stage is skipped, an unfinished
one continues):

  1. grasp_data   python -m mjx_preafford.collect --task grasp      -> OUT/grasp_data
  2. grasp_model  python -m mjx_preafford.train --task grasp        -> OUT/grasp_model
  3. push_data    python -m mjx_preafford.collect --task pregrasp   -> OUT/push_data
  4. relay        python -m mjx_preafford.relay                     -> OUT/relay
                 (3 and 4 in push rounds, below: OUT/push_data_round2, OUT/relay_round2, ...)
  5. push_model   python -m mjx_preafford.train --task pregrasp     -> OUT/push_model
  6. evaluate     python -m mjx_preafford.evaluate (tables II, IV)  -> OUT/evaluate/tables.md

Push rounds. The push module trains on a set balanced to --push-model.push-successes successful
pushes (and --push-model.push-failures others), but a push's label comes from the relay, after
its collection. So stages 3 and 4 run in rounds: round 1 collects --push-data's records into
OUT/push_data and relays them into OUT/relay; while the relay's successes over all rounds so far
are fewer than --push-model.push-successes and fewer than --push-rounds rounds ran, round r
collects as many records again, with the same settings and another seed (`round_seed`), into
OUT/push_data_round{r} and relays them into OUT/relay_round{r}. The push module trains on every
round (train --more-data / --more-relays): each round stays a dataset of its own, so collect and
relay run and resume a round as any run of theirs, and no round's records or relay rows are
rewritten when another is added (one growing dataset would change the collection's quotas, which
its dataset key holds, and the relay's batches, which its resume key counts). The rule reads only
the finished relays' summaries, so a run interrupted anywhere resumes into the same rounds and
records. OUT/push_rounds.json, the log and the report's run.md say how many rounds ran, their
records and successes, and whether the target was reached.

Each stage's settings are that module's own config, nested here (`--grasp-data.batch 4096`,
`--grasp-model.steps 50000`, `--evaluate.episodes 100`, ...); the folders that link the stages
(out, data, relay, grasp, push, pregrasp), the seed and the evaluation's object representation
(the push data's) are set by the pipeline and cannot be overridden. The evaluation takes the
push data's --shapenet-root unless given its own. `--stages` runs a subset (their inputs must exist).

  python -m mjx_preafford.pipeline --preset smoke --out runs/pipeline_smoke    # CPU: checks the chain, minutes
  python -m mjx_preafford.pipeline --preset cpu --out runs/cpu                  # CPU: a real result, ~2 h on 2 cores
  python -m mjx_preafford.pipeline --out runs/preafford                         # GPU defaults
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import time
from typing import Callable, Literal, Sequence

from mjx_preafford.data import collect
from mjx_preafford.evaluation import evaluate as evaluation
from mjx_preafford.policy import relay as relaying
from mjx_preafford.learning import train as training
from mjx_preafford.data.config import PRESETS as COLLECT_PRESETS
from mjx_preafford.data.config import CollectConfig
from mjx_preafford.core.errors import PreAffordError
from mjx_preafford.core import cli
from mjx_preafford.evaluation.evaluate import EvalConfig
from mjx_preafford.policy.relay import RelayRunConfig
from mjx_preafford.learning.train import TrainRunConfig

STAGES = ("grasp_data", "grasp_model", "push_data", "relay", "push_model", "evaluate")
Stage = Literal["grasp_data", "grasp_model", "push_data", "relay", "push_model", "evaluate"]


@dataclasses.dataclass(frozen=True)
class PipelineConfig:
    """Collect, train, relay, train, evaluate (module docstring)."""

    out: pathlib.Path = pathlib.Path("runs/preafford")
    """Root folder; every stage writes a sub-folder."""
    stages: tuple[Stage, ...] = STAGES
    """Stages to run, in the pipeline's order whatever the order given (their inputs must exist)."""
    seed: int = 0
    """Seed of every stage (each stage derives its own streams from it)."""
    push_rounds: int = 5
    """At most this many push rounds (module docstring): rounds of the push data's size (its
    successes + failures records) go on until the relay has found --push-model.push-successes
    successful pushes over all of them, or this many ran; 1: one collection and relay."""
    grasp_data: CollectConfig = CollectConfig(task="grasp")
    """Stage 1, python -m mjx_preafford.collect --task grasp (task, out and seed set by the pipeline)."""
    grasp_model: TrainRunConfig = TrainRunConfig(task="grasp")
    """Stage 2, python -m mjx_preafford.train --task grasp (task, data, relay, out, seed set by the pipeline)."""
    push_data: CollectConfig = CollectConfig(task="pregrasp")
    """Stage 3, python -m mjx_preafford.collect --task pregrasp (task, out and seed set by the pipeline)."""
    relay: RelayRunConfig = RelayRunConfig()
    """Stage 4, python -m mjx_preafford.relay (pregrasp, grasp, out, seed set by the pipeline)."""
    push_model: TrainRunConfig = TrainRunConfig(task="pregrasp")
    """Stage 5, python -m mjx_preafford.train --task pregrasp (task, data, relay, out, seed set by the pipeline)."""
    evaluate: EvalConfig = EvalConfig()
    """Stage 6, python -m mjx_preafford.evaluate (grasp, push, random-init, out, seed, representation and
    signature set by the pipeline)."""

    def resolved(self) -> "PipelineConfig":
        # Every field set here is listed in LINKED: `parse` refuses its flag by name.
        """The stage configs with their linking folders and the seed set from --out / --seed."""
        o, r = self.out, dataclasses.replace
        return r(self,
                 grasp_data=r(self.grasp_data, task="grasp", out=o / "grasp_data", seed=self.seed),
                 grasp_model=r(self.grasp_model, task="grasp", data=o / "grasp_data", relay=None,
                               out=o / "grasp_model", seed=self.seed),
                 push_data=r(self.push_data, task="pregrasp", out=o / "push_data", seed=self.seed),
                 relay=r(self.relay, pregrasp=o / "push_data", grasp=o / "grasp_model" / "final", out=o / "relay",
                         seed=self.seed),
                 push_model=r(self.push_model, task="pregrasp", data=o / "push_data", relay=o / "relay",
                              more_data=(), more_relays=(), out=o / "push_model", seed=self.seed),
                 evaluate=r(self.evaluate, grasp=o / "grasp_model" / "final", push=o / "push_model" / "final",
                            random_init=False, out=o / "evaluate", seed=self.seed,
                            representation=self.push_data.representation, signature=self.push_data.signature,
                            # Modules trained on ShapeNet models are scored on ShapeNet models.
                            shapenet_root=self.evaluate.shapenet_root or self.push_data.shapenet_root))

    def push_round(self, r: int) -> tuple[CollectConfig, RelayRunConfig]:
        """Push round r's (1, 2, ...) collection and relay, of a `resolved` config: round 1's
        are the push_data and relay stages as set; a later round's collect the same settings
        with `round_seed(seed, r)` into its own folders (`round_folders`)."""
        data, relay = round_folders(self.out, r)
        return (dataclasses.replace(self.push_data, out=data, seed=round_seed(self.seed, r)),
                dataclasses.replace(self.relay, pregrasp=data, out=relay))


def round_folders(out: pathlib.Path, r: int) -> tuple[pathlib.Path, pathlib.Path]:
    """(push data, relay) folders of push round r: OUT/push_data and OUT/relay for round 1 (the
    folders of a run of one round), OUT/push_data_round{r} and OUT/relay_round{r} after it."""
    if r < 1:
        raise PreAffordError(f"push rounds count from 1, got {r}")
    return (out / "push_data", out / "relay") if r == 1 else (out / f"push_data_round{r}", out / f"relay_round{r}")


def round_seed(seed: int, r: int) -> int:
    """The collection seed of push round r: --seed for round 1 (a run of one round collects what
    it always did), else a 32-bit seed drawn from (seed, r) by numpy's SeedSequence, so no round
    repeats another's episodes (seed + r would repeat round 1 of a run with --seed seed + r)."""
    import numpy as np
    return seed if r == 1 else int(np.random.SeedSequence([seed, r, 0x9A5E]).generate_state(1)[0])


def more_rounds(successes: Sequence[int], target: int, max_rounds: int) -> bool:
    """The push rounds' rule: after rounds whose relays found `successes` (one count per round),
    another round runs while their sum is below `target` (--push-model.push-successes) and
    fewer than `max_rounds` (--push-rounds) ran."""
    return sum(successes) < target and len(successes) < max_rounds


# The stage fields `PipelineConfig.resolved` sets, and what from: their flags
# (--grasp-data.out, ...) would be replaced silently, so `parse` refuses them by name.
OUT, SEED = "from --out", "from --seed"
LINKED = {
    "grasp_data": {"task": "grasp", "out": OUT, "seed": SEED},
    "grasp_model": {"task": "grasp", "data": OUT, "relay": "none: grasps need no relay", "out": OUT, "seed": SEED},
    "push_data": {"task": "pregrasp", "out": OUT, "seed": SEED},
    "relay": {"pregrasp": OUT, "grasp": OUT, "out": OUT, "seed": SEED},
    "push_model": {"task": "pregrasp", "data": OUT, "relay": OUT, "more_data": "the push rounds' folders",
                   "more_relays": "the push rounds' folders", "out": OUT, "seed": SEED},
    "evaluate": {"grasp": OUT, "push": OUT, "random_init": "off: the trained modules are evaluated", "out": OUT,
                 "seed": SEED, "representation": "from --push-data.representation",
                 "signature": "from --push-data.signature"},
}


def linked_flag(arg: str) -> str | None:
    """The error for a command-line word that sets a LINKED field (`--grasp-data.out`,
    `--grasp_data.out=x`, `--evaluate.no-random-init`, ...), else None."""
    if not arg.startswith("--"):
        return None
    stage, _, field = arg[2:].split("=", 1)[0].replace("_", "-").partition(".")
    for f, source in LINKED.get(stage.replace("-", "_"), {}).items():
        flag = f.replace("_", "-")
        if field in (flag, f"no-{flag}"):
            return f"--{stage}.{flag} is set by the pipeline ({source}); leave it out"
    return None


def _smoke() -> PipelineConfig:
    data = dict(batch=16, successes=8, failures=24, scenes=("edge", "wall"), instances=2, max_batches=6)
    nets = dict(steps=40, batch=4, points=512, resolution=96, smoke_sized_nets=True, eval_every=20, val_batches=4,
                checkpoint_every=20, log_every=5)
    return PipelineConfig(
        push_rounds=1,  # checks the chain: one push collection and relay
        grasp_data=dataclasses.replace(COLLECT_PRESETS["smoke"], task="grasp", **data),
        grasp_model=TrainRunConfig(task="grasp", **nets),
        push_data=CollectConfig(task="pregrasp", **data),
        relay=relaying.PRESETS["smoke"],
        push_model=TrainRunConfig(task="pregrasp", **nets),
        evaluate=dataclasses.replace(evaluation.PRESETS["smoke"], scenes=("edge", "wall"), instances=2,
                                     points=0, resolution=0))  # the clouds the modules were trained on


def _cpu() -> PipelineConfig:
    """A real, smaller experiment for a 2-core CPU (docs/cpu-preset.md gives the measurements
    that sized it): MuJoCo C physics, the edge and slot scenes, the hard categories, CPU-sized
    networks on 1024-point clouds, 10 evaluation episodes per object instance (200-250 per
    (method, scene, split))."""
    from mjx_preafford.objects import categories
    scenes = ("edge", "slot")
    hard = tuple(categories("train", "hard"))
    data = dict(scenes=scenes, categories=hard, engine="c", batch=256, successes=1500, failures=4500)
    nets = dict(net_size="cpu", points=1024, resolution=128, batch=16, steps=2000, lr_decay_every=1000,
                eval_every=250, val_batches=16, checkpoint_every=250, log_every=10)
    return PipelineConfig(
        # Rounds of 12,000 random pushes until the relay has found 1,000 successes (graspability
        # up by > 40 %), at most 3: a round took 20 minutes on 2 cores (push data 127 s, relay
        # 1,054 s: docs/cpu-preset.md), so the search costs at most 40 minutes more than one
        # round. The push module trains on up to 1,000 successes and 3 failures each.
        push_rounds=3,
        # The clouds are stored (1,024 points at 128 px, the networks'): the grasp module's training
        # then costs the network alone, about half of a step that renders its clouds.
        grasp_data=CollectConfig(task="grasp", clouds=True, cloud_points=1024, camera_resolution=128, **data),
        grasp_model=TrainRunConfig(task="grasp", **nets),
        push_data=CollectConfig(task="pregrasp", **dict(data, successes=3000, failures=9000)),
        relay=RelayRunConfig(batch=32),
        push_model=TrainRunConfig(task="pregrasp", push_successes=1000, push_failures=3000, **nets),
        # 10 episodes per object instance: 250 per (method, scene) on the 25 seen objects, 200 on
        # the 20 unseen ones.
        evaluate=EvalConfig(scenes=scenes, splits=("seen", "unseen"), tables=("2",), episodes=10, batch=50,
                            engine="c", points=0, resolution=0))


PRESETS = {"default": PipelineConfig(), "smoke": _smoke(), "cpu": _cpu()}


def run(cfg: PipelineConfig, log=print) -> list[dict]:
    """Runs the chosen stages in order, push_data and relay in push rounds (module docstring).
    -> the evaluation rows (empty if it did not run)."""
    cfg = cfg.resolved()
    check(cfg)
    rows: list[dict] = []
    record = RunRecord(cfg.out / "pipeline_runs.jsonl")
    rounds = None
    for stage in STAGES:
        if stage not in cfg.stages or (stage == "relay" and rounds is not None):
            continue  # the relay ran in push_data's rounds
        if stage in ("push_data", "relay"):
            rounds = push_rounds(cfg, log, record)
            continue
        sub = getattr(cfg, stage)
        if stage == "push_model":  # the rounds as they stand on disk when their stages are not chosen
            sub = trained_rounds(cfg, rounds or push_rounds(cfg, log, record))
        if stage == "grasp_data":
            run_stage(record, log, stage, sub.out, lambda: collect.collect(sub))
        elif stage in ("grasp_model", "push_model"):
            run_stage(record, log, stage, sub.out, lambda: training.train(sub))
        else:
            def evaluate(sub=sub):
                out = evaluation.sweep(sub)
                log(evaluation.write_results(out, sub.out))
                return out
            rows = run_stage(record, log, stage, sub.out, evaluate, note=" (its first batch compiles the renderer, "
                             "the policy and the rollouts: minutes on a CPU)")
    return rows


def run_stage(record: "RunRecord", log, stage: str, folder: pathlib.Path, fn: Callable[[], object],
              note: str = ""):
    """One stage: fn() with its start and end in pipeline_runs.jsonl and the log. -> fn()."""
    t0 = time.perf_counter()
    record.start(stage)
    log(f"== {stage} -> {folder}{note}")
    out = fn()
    record.done(stage, time.perf_counter() - t0)
    log(f"== {stage} done in {time.perf_counter() - t0:.0f} s")
    return out


ROUNDS_FILE = "push_rounds.json"


def push_rounds(cfg: PipelineConfig, log, record: "RunRecord") -> dict:
    """Stages 3 and 4 in push rounds (module docstring) of a `resolved` config: each round's
    collection (when push_data is among --stages) and relay (when relay is) run or resume in
    their own modules, each recorded in pipeline_runs.jsonl as a stage of its own (push_data,
    relay, push_data_round2, relay_round2, ...); a stage not chosen is read as it stands (a
    round's relay summary from its finished dataset). Writes OUT/push_rounds.json after every
    round. -> {target, max_rounds, rounds: [{round, push_data, relay (folder names under OUT),
    records, valid, successes}], records, successes, reached, stopped (why no more round ran),
    complete (False when the rule wants a round that --stages left missing or unfinished)}."""
    target, cap = cfg.push_model.push_successes, cfg.push_rounds
    done: list[dict] = []
    r = 1
    while True:
        data_cfg, relay_cfg = cfg.push_round(r)
        name = "" if r == 1 else f"_round{r}"
        if "push_data" in cfg.stages:
            run_stage(record, log, f"push_data{name}", data_cfg.out, lambda: collect.collect(data_cfg))
        if "relay" in cfg.stages:
            summary = run_stage(record, log, f"relay{name}", relay_cfg.out, lambda: relaying.relay(relay_cfg))
        else:
            summary = finished(relay_cfg.out, complete=True)
        if summary is None:
            out = rounds_summary(done, target, cap, f"round {r}'s relay ({relay_cfg.out}) is not finished: run "
                                 "the relay stage (--stages push_data relay)", complete=False)
            break
        done.append(dict(round=r, push_data=data_cfg.out.name, relay=relay_cfg.out.name,
                         records=int(summary["records"]), valid=int(summary["valid"]),
                         successes=int(summary.get("successes", 0))))
        found = sum(x["successes"] for x in done)
        log(f"== push round {r}: {done[-1]['records']:,} records, {done[-1]['successes']:,} successes; {found:,} "
            f"of the {target:,} asked (--push-model.push-successes) after {r} of at most {cap} round(s)")
        if not more_rounds([x["successes"] for x in done], target, cap):
            out = rounds_summary(done, target, cap, "target reached" if found >= target else
                                 f"--push-rounds {cap} reached", complete=True)
            break
        nxt = cfg.push_round(r + 1)[0].out
        if "push_data" not in cfg.stages and finished(nxt) is None:
            out = rounds_summary(done, target, cap, f"round {r + 1}'s push data ({nxt}) is not collected or not "
                                 "finished: run the push_data stage (--stages push_data relay)", complete=False)
            break
        write_rounds(cfg.out, rounds_summary(done, target, cap, None, complete=False))
        r += 1
    write_rounds(cfg.out, out)
    log(format_rounds(out))
    return out


def finished(path: pathlib.Path, complete: bool = False) -> dict | None:
    """The summary of the dataset at `path` once its last session ended (collect and relay
    store one when they complete, collect also when it stops at --max-batches), else None (no
    dataset, or one being written or interrupted). complete: only a dataset marked complete."""
    from mjx_preafford.data.dataset import DatasetError, open_dataset
    try:
        manifest = open_dataset(path).manifest
    except DatasetError:
        return None
    return manifest.get("summary") if manifest.get("complete") or not complete else None


def rounds_summary(done: list[dict], target: int, cap: int, stopped: str | None, complete: bool) -> dict:
    """The push rounds' record (`push_rounds`'s return): the rounds so far and their totals."""
    found = sum(x["successes"] for x in done)
    return dict(target=target, max_rounds=cap, rounds=done, records=sum(x["records"] for x in done),
                successes=found, reached=found >= target, stopped=stopped, complete=complete)


def write_rounds(out: pathlib.Path, summary: dict) -> None:
    """OUT/push_rounds.json, replaced whole (temp file + rename: a kill leaves the old or the new)."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f"{ROUNDS_FILE}.tmp"
    tmp.write_text(json.dumps(summary, indent=1) + "\n")
    os.replace(tmp, out / ROUNDS_FILE)


def format_rounds(s: dict) -> str:
    """One line on the push rounds: how many ran, their records and successes against the
    target, and whether it was reached (else why they stopped)."""
    return (f"== push rounds: {len(s['rounds'])} of at most {s['max_rounds']} ran, {s['records']:,} push records, "
            f"{s['successes']:,} successes of the {s['target']:,} asked (--push-model.push-successes): "
            + ("target reached" if s["reached"] else f"target not reached ({s['stopped'] or 'still running'})"))


def trained_rounds(cfg: PipelineConfig, rounds: dict) -> TrainRunConfig:
    """The push_model stage's config (of a `resolved` config) trained on every push round's
    records: --more-data and --more-relays name the rounds after the first. A round the rule
    wants that a --stages subset left missing or unfinished is an error, not a smaller set."""
    if not rounds["complete"]:
        n = len(rounds["rounds"])
        raise PreAffordError(f"push_model stage: {rounds['stopped']}" + (
            f"; or pass --push-rounds {n} to train on the {n} finished round(s)" if n else ""))
    later = [cfg.push_round(x["round"]) for x in rounds["rounds"][1:]]
    return dataclasses.replace(cfg.push_model, more_data=tuple(d.out for d, _ in later),
                               more_relays=tuple(r.out for _, r in later))


class RunRecord:
    """Appends one JSON line per stage event to `path` (what ran, where, from which commit and
    how long each stage took), so a resumed run's stages keep the record of every session."""

    def __init__(self, path: pathlib.Path):
        import platform
        import subprocess
        import sys
        from mjx_preafford.core.versions import package_versions
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        try:
            commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10,
                                    cwd=pathlib.Path(__file__).parent).stdout.strip() or None
            dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                                        text=True, timeout=10, cwd=pathlib.Path(__file__).parent).stdout.strip())
        except (OSError, subprocess.SubprocessError):
            commit, dirty = None, None
        if os.environ.get("MJX_PREAFFORD_COMMIT"):  # a copy whose git metadata is not its code's (a device call)
            commit, dirty = os.environ["MJX_PREAFFORD_COMMIT"], None
        import jax
        args = sys.argv[1:] if sys.argv[0].endswith("pipeline.py") else None  # python -m mjx_preafford.pipeline
        command = " ".join(["python -m mjx_preafford.pipeline", *args] if args is not None else sys.argv)
        self.session = dict(command=command, commit=commit, dirty=dirty, host=platform.node(),
                            cpu=_cpu_name(), cores=os.cpu_count(), device=str(jax.devices()[0]),
                            versions=package_versions(("jax", "mujoco", "mujoco-mjx", "flax")))

    def _write(self, **entry):
        import json
        with open(self.path, "a") as f:
            f.write(json.dumps(dict(time=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **entry)) + "\n")

    def start(self, stage: str):
        self._write(event="start", stage=stage, **self.session)

    def done(self, stage: str, seconds: float):
        self._write(event="done", stage=stage, seconds=round(seconds, 1))


def _cpu_name() -> str | None:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def check(cfg: PipelineConfig) -> None:
    """Every chosen stage's settings, before the first stage starts: a bad evaluation flag would
    otherwise surface after the collections and trainings. The folders a stage reads are checked
    when it starts (the stages before it write them)."""
    if cfg.push_rounds < 1:
        raise PreAffordError(f"--push-rounds must be >= 1 (1: one push collection and relay), got {cfg.push_rounds}")
    for stage in cfg.stages:
        sub = getattr(cfg, stage)
        try:
            sub.validate(paths=False) if stage == "evaluate" else sub.validate()
        except PreAffordError as exc:
            raise PreAffordError(f"{stage} stage (--{stage.replace('_', '-')}.*): {exc}") from None
    if "evaluate" in cfg.stages and not cfg.evaluate.allow_trained_objects:
        check_evaluation_objects(cfg)


def check_evaluation_objects(cfg: PipelineConfig) -> None:
    """The evaluation's instances must not be the collections' (evaluate.check_unseen_objects
    would say so only after both trainings): same source, overlapping index ranges."""
    e = cfg.evaluate
    for name in ("grasp_data", "push_data"):
        d = getattr(cfg, name)
        if (d.shapenet_root is None) != (e.shapenet_root is None):
            continue  # procedural against ShapeNet objects: no object in common
        count = d.shapenet_limit if d.shapenet_root is not None else d.instances
        if max(d.first_instance, e.first_instance) < min(d.first_instance + count, e.first_instance + e.instances):
            raise PreAffordError(
                f"evaluate stage: instances {e.first_instance} .. {e.first_instance + e.instances - 1} overlap the "
                f"{name} stage's {d.first_instance} .. {d.first_instance + count - 1}, so the seen split would be "
                f"scored on training objects: set --evaluate.first-instance {d.first_instance + count} "
                "(or --evaluate.allow-trained-objects)")


def parse(argv=None) -> PipelineConfig:
    """`--preset NAME` picks the defaults (default, smoke, cpu); every other flag overrides them,
    except those of the folders, seeds and settings that link the stages (LINKED): refused by name."""
    import sys
    argv = list(sys.argv[1:] if argv is None else argv)
    for arg in argv:
        if message := linked_flag(arg):
            raise SystemExit(f"error: {message}")
    return cli.parse(PipelineConfig, PRESETS, argv, prog="python -m mjx_preafford.pipeline", doc=__doc__,
                     note="The stages' --out, --seed, --task and the folders that link them (--grasp-data.out, "
                          "--relay.grasp, --evaluate.push, ...) are set by the pipeline and refused.")


def main(argv=None) -> None:
    cli.run(lambda: run(parse(argv)))


if __name__ == "__main__":
    main()
