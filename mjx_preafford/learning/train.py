"""`python -m mjx_preafford.train`: train one PreAfford module on a collected dataset.

Imperative shell around pure, jit-compiled pieces: batches from `samples` (render + frames),
`losses.make_train_step`, orbax checkpoints from `checkpoint`. The host picks record indices;
everything else runs on device. Two schedules (--schedule):

  joint   one backbone shared by the critic, the cVAE proposal and the affordance, all trained
          together from the first step (as where2act does);
  staged  the authors' released code: each network with its own backbone and encoders, trained
          one after the other (critic, then proposal, then affordance; --stage-steps), each stage
          with a fresh Adam and step-size schedule and the earlier networks frozen, so the
          affordance learns from a trained critic and proposal net. One program per stage.

  python -m mjx_preafford.train --task grasp --data runs/grasp --out runs/train_grasp
  python -m mjx_preafford.train --task pregrasp --data runs/pregrasp --relay runs/relay --out runs/train_push
  python -m mjx_preafford.train --preset smoke --data runs/smoke --out runs/train_smoke    # CPU, minutes

Output folder: metrics.jsonl (one JSON line per train step and per evaluation), state/ (the
two newest resumable training states), final/ (the trained module, `checkpoint.load_module`).
A run started again on the same --out resumes from its newest state, and then continues exactly
as the uninterrupted run would (same batches, same keys): step s uses fold_in(key, s) and the
sampler's numpy Generator state is part of the checkpoint. Resuming needs the same config (all
but --steps and the logging / evaluation / checkpoint cadence); --steps may grow.

Data parallel: with several local devices (GPUs of one host) every batch is split over all of
them (`distributed.data_parallel`): each renders and runs its share, the parameters are
replicated and XLA sums the gradients across devices, so a step is the one-device step on the
same samples (up to float rounding). --batch is the whole step's batch; the devices must divide
it. A run may resume on another device count. One host only (no jax.distributed here).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.learning import checkpoint, samples
from mjx_preafford.core.cache import LRUCache
from mjx_preafford.core import cli
from mjx_preafford.core.distributed import data_parallel, on_local_device
from mjx_preafford.core.errors import PreAffordError, check_flags, check_seeds
from mjx_preafford.learning.losses import (TrainConfig, init_train_state, make_loss_fn, make_optimizer, make_train_step,
                                  weighted_mean)
from mjx_preafford.nets.networks import ModuleNetConfig, ModuleNets
from mjx_preafford.nets.pointnet2 import gather_points

GPU_BATCH, CPU_BATCH = 64, 8
# Fields that change nothing in the trained parameters: free to differ on resume.
_RUN_ONLY = ("out", "steps", "eval_every", "checkpoint_every", "log_every", "val_batches", "progress")
# What a training state written before --schedule existed was trained with (it resumes as such).
# ... and before --net-size existed (the paper's sizes, or --smoke-sized-nets).
# (--push-successes / --push-failures change nothing for the grasp task.) ... and before
# --more-data existed (one dataset).
_BEFORE_SCHEDULES = {"schedule": "joint", "stage_steps": [], "stage_starts": {"all": 0}, "net_size": "paper",
                     "push_successes": 10_000, "push_failures": 30_000, "more_data": [], "more_relays": []}
_COMPILED = LRUCache(maxsize=4)  # (net, train) -> jitted (train step, eval): tests and notebooks reuse them


@dataclasses.dataclass(frozen=True)
class TrainRunConfig:
    """Train the grasp module (C2, A2, proposal) or the pre-grasp module (C1, A1, proposal)."""

    task: Literal["grasp", "pregrasp"] = "grasp"
    """grasp: success labels of a grasp dataset; pregrasp: relay targets of a pre-grasp dataset."""
    data: Path = Path("runs/grasp")
    """Dataset folder written by `python -m mjx_preafford.collect`."""
    relay: Path | None = None
    """pregrasp only: relay-target dataset written by `python -m mjx_preafford.relay`."""
    more_data: tuple[Path, ...] = ()
    """pregrasp only: further pre-grasp datasets trained on together with --data, collected with
    its settings but another seed (the pipeline's later push rounds: push_data_round2, ...)."""
    more_relays: tuple[Path, ...] = ()
    """Their relay datasets, one per --more-data, in the same order."""
    out: Path = Path("runs/train")
    """Output folder (metrics.jsonl, state/, final/); resumed if it holds a training state."""
    steps: int = 20_000
    """Optimiser steps in total (a resumed run continues up to this)."""
    batch: int = 0
    """Samples per step, over all local devices (which must divide it); 0 = 64 on a GPU, 8 on a CPU."""
    points: int = 8192
    """Points per cloud (a dataset with stored clouds must match, unless --no-stored-clouds)."""
    resolution: int = 448
    """Square camera image (px, fovy 35 deg) for rendered clouds."""
    seed: int = 0
    """Same seed, same initial parameters, batches and keys."""
    learning_rate: float = 1e-3
    """Adam step size at the start."""
    lr_decay: float = 0.9
    """The step size is multiplied by this every --lr-decay-every steps (the authors' StepLR)."""
    lr_decay_every: int = 5000
    """Steps between step-size decays (0: constant step size)."""
    schedule: Literal["joint", "staged"] = "joint"
    """joint: one shared backbone, every network trained from the first step; staged: the
    authors' order, separate backbones, critic -> proposal -> affordance (module docstring)."""
    stage_steps: tuple[int, ...] = ()
    """--schedule staged: steps of the critic stage and of the proposal stage (the affordance
    stage takes the rest of --steps); empty: --steps in thirds (the last takes the remainder)."""
    affordance_points: int = 4
    """Random object points per cloud at which the affordance also trains, besides the record's
    contact point (the authors' loader: 4)."""
    affordance_topk: int = 0
    """Affordance target: 0 = mean critic score over all proposals at the point (eq. 10);
    k > 0 = over the k best of them (the authors' code's --topk; at most the 100 proposals
    drawn, 20 with --net-size cpu, 8 with smoke)."""
    push_successes: int = 10_000
    """pregrasp: at most this many successful pushes (the relay's `success`) in the training
    set, and ... (the paper's balance, Sec. III-F; `samples.balance`)."""
    push_failures: int = 30_000
    """... at most this many other pushes; with fewer successes than asked, as many as keep the
    asked ratio. The proposal network learns from the successes alone."""
    contact_tolerance: float = 0.02
    """m: samples whose contact point is farther from every object point are masked out."""
    val_fraction: float = 0.2
    """Share of each category's object instances held out for validation."""
    split_seed: int = 0
    """Fixes the held-out objects (independent of --seed)."""
    stored_clouds: bool = True
    """Use the dataset's stored clouds when it has them (else render)."""
    smoke_sized_nets: bool = False
    """Tiny networks (networks.ModuleNetConfig.smoke, losses.TrainConfig.smoke) for pipeline
    checks; the same as --net-size smoke."""
    net_size: Literal["paper", "cpu", "smoke"] = "paper"
    """Network sizes: paper (PointNet++ of 1024/256/64/16 centres, 160-d features, 100 proposals
    per affordance target: a GPU's), cpu (256/64/16/8 centres, 64-d, 20 proposals: ~25 samples/s
    on 2 cores, for ~1024-point clouds), smoke (tiny: checks the chain, learns nothing)."""
    eval_every: int = 500
    """Validation loss and critic accuracy (grasp) / L1 (pregrasp) every this many steps."""
    val_batches: int = 32
    """At most this many validation batches per evaluation (0 = the whole validation split)."""
    checkpoint_every: int = 1000
    """Save a resumable training state every this many steps (and at the end)."""
    log_every: int = 10
    """Write metrics.jsonl and update the progress bar every this many steps."""
    progress: bool = True
    """Show a tqdm progress bar."""

    def validate(self) -> "TrainRunConfig":
        check_flags(self, steps=1, eval_every=1, checkpoint_every=1, log_every=1, batch=0, val_batches=0)
        check_seeds(self, "seed", "split_seed")
        if not self.learning_rate > 0:
            raise PreAffordError(f"--learning-rate must be > 0, got {self.learning_rate}")
        if not 0 < self.lr_decay <= 1:
            raise PreAffordError(f"--lr-decay must lie in (0, 1], got {self.lr_decay}")
        check_flags(self, lr_decay_every=0, affordance_points=0, push_successes=0, push_failures=0)
        if self.push_successes + self.push_failures == 0:
            raise PreAffordError("--push-successes and --push-failures are both 0: no push to train on")
        size = "smoke" if self.smoke_sized_nets else self.net_size
        n = {"smoke": TrainConfig.smoke, "cpu": TrainConfig.cpu, "paper": TrainConfig}[size]().n_affordance_samples
        if not 0 <= self.affordance_topk <= n:
            raise PreAffordError(f"--affordance-topk must lie in 0 .. {n} (the proposals drawn per point), "
                                 f"got {self.affordance_topk}")
        if self.task == "grasp" and self.relay is not None:
            raise PreAffordError("--relay is only for --task pregrasp")
        if self.task == "grasp" and self.more_data:
            raise PreAffordError("--more-data is only for --task pregrasp (the push rounds of the pipeline)")
        if len(self.more_relays) != len(self.more_data):
            raise PreAffordError(f"--more-relays names {len(self.more_relays)} relay dataset(s) for the "
                                 f"{len(self.more_data)} of --more-data: give one per dataset, in the same order")
        if self.task == "pregrasp" and self.relay is None:
            raise PreAffordError("--task pregrasp needs relay targets: run `python -m mjx_preafford.relay` on the "
                                 "pre-grasp dataset first and pass its output with --relay")
        given = " ".join(map(str, self.stage_steps))
        if self.schedule == "joint" and self.stage_steps:
            raise PreAffordError(f"--stage-steps {given} is only for --schedule staged")
        if self.schedule == "staged":
            if len(self.stage_steps) not in (0, 2) or any(n < 1 for n in self.stage_steps):
                raise PreAffordError("--stage-steps takes two step counts >= 1 (critic, proposal), got "
                                     f"{given or 'none'}")
            if self.steps < 3 or sum(self.stage_steps) >= self.steps:
                raise PreAffordError(f"--steps {self.steps} leaves no step to the affordance stage after "
                                     f"--stage-steps {given or '(thirds)'}")
        self.sample_config()  # its own checks
        return self

    def stage_starts(self) -> dict[str, int]:
        """The step at which each stage begins: {"all": 0} (joint), else critic / proposal /
        affordance (staged)."""
        if self.schedule == "joint":
            return {"all": 0}
        critic, proposal = self.stage_steps or (self.steps // 3, self.steps // 3)
        return {"critic": 0, "proposal": critic, "affordance": critic + proposal}

    def stage_of(self, step: int) -> str:
        """The stage that step `step` (counted from 0) belongs to (a key of `stage_starts`)."""
        starts = self.stage_starts()
        return max((k for k in starts if starts[k] <= step), key=starts.get)

    def sample_config(self) -> samples.SampleConfig:
        return samples.SampleConfig(points=self.points, resolution=self.resolution,
                                    contact_tolerance=self.contact_tolerance, val_fraction=self.val_fraction,
                                    split_seed=self.split_seed, stored_clouds=self.stored_clouds)

    def nets(self) -> tuple[ModuleNetConfig, TrainConfig]:
        action = samples.KINDS[self.task]
        opt = dict(learning_rate=self.learning_rate, lr_decay=self.lr_decay, lr_decay_every=self.lr_decay_every,
                   affordance_topk=self.affordance_topk, affordance_points=self.affordance_points)
        separate = self.schedule == "staged"
        size = "smoke" if self.smoke_sized_nets else self.net_size
        if size == "smoke":
            return ModuleNetConfig.smoke(action, separate_backbones=separate), TrainConfig.smoke(**opt)
        if size == "cpu":
            return ModuleNetConfig.cpu(action, separate_backbones=separate), TrainConfig.cpu(**opt)
        return ModuleNetConfig(action=action, separate_backbones=separate), TrainConfig(**opt)


PRESETS = {
    "default": TrainRunConfig(),
    # Minutes on a 2-core CPU, on the collector's smoke dataset.
    "smoke": TrainRunConfig(data=Path("runs/smoke"), out=Path("runs/train_smoke"), steps=40, batch=4, points=512,
                            resolution=96, smoke_sized_nets=True, eval_every=20, val_batches=4,
                            checkpoint_every=20, log_every=5),
}


def default_batch() -> int:
    return GPU_BATCH if jax.default_backend() in ("gpu", "cuda", "rocm") else CPU_BATCH


def make_eval_fn(net: ModuleNetConfig, train: TrainConfig):
    """`eval_fn(params, batch, key) -> metrics`: the loss terms plus critic accuracy (grasp:
    logit > 0 vs success) or critic L1 (push), weighted by `batch["weight"]`, and `weight` (its
    sum) and `proposal_weight` (the sum of the cVAE terms' weights, `geometric` and `kl`: usable
    samples with a positive target), by which a validation pass weighs each batch's terms. An
    optional `valid (B, N)` padding mask is honoured as the loss honours it."""
    loss_fn, model = make_loss_fn(net, train), ModuleNets(net)

    def eval_fn(params, batch, key):
        _, m = loss_fn(params, batch, key)
        xyz, idx, w = batch["xyz"], batch["contact_idx"], batch["weight"]
        feats = model.apply(params, xyz, batch["flag"], batch.get("valid"), method=ModuleNets.features)
        out = model.apply(params, gather_points(feats, idx), gather_points(xyz, idx), batch["action"],
                          method=ModuleNets.critic)
        if net.action == "grasp":
            m["accuracy"] = weighted_mean(((out > 0) == (batch["target"] > 0.5)).astype(jnp.float32), w)
        else:
            m["l1"] = weighted_mean(jnp.abs(out - batch["target"]), w)
        pw = batch.get("proposal_weight", jnp.ones_like(w)) * w  # as the loss weighs its cVAE terms
        return dict(m, weight=jnp.sum(w), proposal_weight=jnp.sum(pw))

    return eval_fn


def aggregate_validation(rows: list[dict]) -> dict:
    """The validation pass's metrics from eval_fn's rows, one per batch: each row's value is a
    mean over its own samples, so the cVAE terms (`geometric`, `kl`: samples with a positive
    target; a batch without any reports 0 for them) are weighed by `proposal_weight` and the
    others by `weight` (usable samples); `loss` is the batches' objective, weighed as they are.
    None (JSON null) where no batch has a sample of the kind; `samples`: the usable samples in all."""
    agg = {}
    for k in rows[0]:
        if k in ("weight", "proposal_weight"):
            continue
        wk = "proposal_weight" if k in ("geometric", "kl") else "weight"
        n = sum(float(r[wk]) for r in rows)
        agg[k] = sum(float(r[k]) * float(r[wk]) for r in rows) / n if n > 0 else None
    return dict(agg, samples=sum(float(r["weight"]) for r in rows))


def compiled(net: ModuleNetConfig, train: TrainConfig):
    """Jitted (train step with params / opt_state donated, eval fn), built once per config
    (a stage of --schedule staged is its own `train`: its terms, the others frozen)."""
    key = (net, train)
    if key not in _COMPILED:
        _COMPILED[key] = (jax.jit(make_train_step(net, train), donate_argnums=(0, 1)),
                          jax.jit(make_eval_fn(net, train)))
    return _COMPILED[key]


def resume_key(cfg: TrainRunConfig, rec: samples.Records, batch: int) -> dict:
    """What a resumed run must share with the checkpoint (JSON)."""
    d = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg) if f.name not in _RUN_ONLY}
    relay = str(Path(cfg.relay).resolve()) if cfg.relay else None
    d.update(batch=batch, data=str(Path(cfg.data).resolve()), relay=relay, dataset_records=len(rec),
             more_data=[str(Path(p).resolve()) for p in cfg.more_data],
             more_relays=[str(Path(p).resolve()) for p in cfg.more_relays],
             relay_records=rec.relay_records, stage_starts=cfg.stage_starts())  # thirds move with --steps
    return json.loads(json.dumps(d, default=str))


def _prepare_out(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise PreAffordError(f"cannot write to --out {out}: {exc.strerror or exc}") from None


def _truncate_metrics(path: Path, step: int) -> None:
    """Keep the lines of steps <= step (a run killed after its last checkpoint logged more)."""
    if not path.exists():
        return
    keep = []
    for line in path.read_text().splitlines():
        try:
            if json.loads(line)["step"] <= step:
                keep.append(line)
        except (ValueError, KeyError, TypeError):
            pass  # a torn last line
    path.write_text("".join(f"{x}\n" for x in keep))


def train(cfg: TrainRunConfig) -> dict:
    """Train to cfg.steps (resuming from cfg.out). -> params, opt_state, step, net_config,
    final (module folder), val (last validation metrics), history (this call's train metrics),
    masked (samples masked out so far, by reason)."""
    cfg = cfg.validate()
    rec = samples.load_records(cfg.data, cfg.relay, task=cfg.task, more=tuple(zip(cfg.more_data, cfg.more_relays)))
    train_idx, val_idx, held = samples.split_by_object(rec, cfg.val_fraction, cfg.split_seed)
    if cfg.task == "pregrasp":  # validation keeps the same balance, so its losses read like training's
        train_idx, balanced = samples.balance(rec, train_idx, cfg.push_successes, cfg.push_failures, cfg.split_seed)
        val_idx, _ = samples.balance(rec, val_idx, cfg.push_successes, cfg.push_failures, cfg.split_seed + 1)
        print(f"push training set: {balanced['successes']} successes of {balanced['available_successes']}, "
              f"{balanced['failures']} failures of {balanced['available_failures']} (asked "
              f"{cfg.push_successes}/{cfg.push_failures}); validation {len(val_idx)} records", file=sys.stderr)
    batch = cfg.batch or default_batch()
    if batch > len(train_idx):
        raise PreAffordError(f"--batch {batch} is larger than the {len(train_idx)} usable training records of "
                             f"{cfg.data} ({len(rec)} records, {len(val_idx)} held out for validation, excluded: "
                             f"{rec.excluded or 'none'}); use a smaller --batch")
    net, tcfg = cfg.nets()
    if cfg.points < net.backbone.n_centres[0]:
        raise PreAffordError(f"--points {cfg.points} is below the {net.backbone.n_centres[0]} centres of the "
                             "backbone's first level; use more points or a smaller --net-size")
    shardings = data_parallel(batch)
    out = Path(cfg.out)
    _prepare_out(out)
    maker = samples.BatchMaker(rec, cfg.sample_config(), sharding=shardings and shardings[0])
    sampler = samples.Sampler(train_idx, batch, cfg.seed)
    _, eval_fn = compiled(net, tcfg)  # validation: every term
    starts = cfg.stage_starts()
    step_fns = {stage: compiled(net, tcfg if stage == "all" else
                                dataclasses.replace(tcfg, terms=(stage,), only_terms_networks=True))[0]
                for stage in starts}
    k_init, k_step, k_cloud, k_val, k_eval = jax.random.split(jax.random.key(cfg.seed), 5)
    key = resume_key(cfg, rec, batch)
    metrics_path = out / "metrics.jsonl"
    masked = {"samples": 0, "invalid_cloud": 0, "far_contact": 0}
    latest = checkpoint.latest_train_state(out / "state")
    if latest is not None:
        info = checkpoint.read_train_state_info(latest)
        stored = {**_BEFORE_SCHEDULES, **info["config"]}
        if diffs := [f"{k}: checkpoint {stored.get(k)!r}, now {key.get(k)!r}"
                     for k in sorted(set(key) | set(stored)) if stored.get(k) != key.get(k)]:
            raise PreAffordError(f"{out} holds a training state of another config ({latest}); differing fields: "
                                 + "; ".join(diffs) + ". Use another --out, or the same settings to resume")
        like = jax.eval_shape(lambda k: init_train_state(net, k, tcfg), k_init)
        state = checkpoint.load_train_state(latest, like)
        params, opt_state, step = state.params, state.opt_state, state.step
        sampler.restore(state.host["sampler"])
        masked = dict(state.host["masked"])
        _truncate_metrics(metrics_path, step)
    else:
        params, opt_state = init_train_state(net, k_init, tcfg)
        step = 0
        metrics_path.write_text("")

    def place(tree):
        if shardings is not None:  # every device holds the whole state; steps keep it replicated
            return jax.device_put(tree, shardings[1])
        # Committed, as a checkpoint restores it: jit keys programs on placement, so a resumed
        return on_local_device(tree)  # run reuses a fresh run's program

    params, opt_state = place((params, opt_state))
    print(f"{cfg.task}: {len(rec)} records{f' of {1 + len(cfg.more_data)} datasets' if cfg.more_data else ''} "
          f"({len(train_idx)} train, {len(val_idx)} validation on held-out "
          f"{held}; excluded {rec.excluded or 'none'}), clouds {'stored' if maker.stored else 'rendered'}, "
          f"batch {batch}{f' over {jax.local_device_count()} devices' if shardings else ''}, {cfg.schedule} "
          f"schedule{'' if cfg.schedule == 'joint' else ' (stages from steps ' + str(starts) + ')'}, "
          f"{'resuming at step ' + str(step) if step else 'from scratch'} -> {out}")
    if step < cfg.steps:  # the first step's compile is a silence of minutes on a CPU: say what it is
        print(f"compiling the training step{'s' if len(step_fns) > 1 else ''} and the cloud renderer for batches of "
              f"{batch} (minutes on a CPU) ...", file=sys.stderr, flush=True)

    log = open(metrics_path, "a")
    bar = _progress(cfg, step)
    history, pending, last_val = [], [], None
    t_flush, n_flush = time.perf_counter(), 0

    def flush():
        nonlocal t_flush, n_flush
        if not pending:
            return
        rate = n_flush * batch / max(time.perf_counter() - t_flush, 1e-9)
        rows = [{"step": s, "split": "train", **({"stage": cfg.stage_of(s - 1)} if cfg.schedule == "staged" else {}),
                 **{k: float(v) for k, v in m.items()}} for s, m in jax.device_get(pending)]
        rows[-1]["samples_per_s"] = rate  # over the steps since the last flush
        for row in rows:
            masked["samples"] += batch
            masked["invalid_cloud"] += int(row["n_invalid_cloud"])
            masked["far_contact"] += int(row["n_far_contact"])
            log.write(json.dumps(row) + "\n")
        history.extend(rows)
        log.flush()
        if bar is not None:
            bar.update(pending[-1][0] - bar.n)
            bar.set_postfix(samples_s=f"{rate:.1f}", **{k: f"{history[-1][k]:.3f}" for k in ("loss", "critic")
                                                        if k in history[-1]})  # a stage logs its own terms
        pending.clear()
        t_flush, n_flush = time.perf_counter(), 0

    def evaluate():
        rows = [eval_fn(params, maker(idx, jax.random.fold_in(k_val, j), real)[0], k_eval)
                for j, (idx, real) in enumerate(samples.eval_batches(val_idx, batch, cfg.val_batches))]
        return {"step": step, "split": "val", **aggregate_validation(jax.device_get(rows))}

    try:
        while step < cfg.steps:
            stage = cfg.stage_of(step)
            if step == starts[stage] and step > 0:  # a new stage: a fresh optimiser (also on a resume here)
                opt_state = place(make_optimizer(tcfg).init(params))
            step_fn = step_fns[stage]
            idx = sampler.next()
            b, info = maker(idx, jax.random.fold_in(k_cloud, step))
            params, opt_state, m = step_fn(params, opt_state, b, jax.random.fold_in(k_step, step))
            step += 1
            n_flush += 1
            m = dict(m, n_invalid_cloud=info["n_invalid_cloud"], n_far_contact=info["n_far_contact"])
            pending.append((step, m))  # fetched at the next flush: no device sync per step
            if step % cfg.log_every == 0 or step == cfg.steps:
                flush()
            if len(val_idx) and (step % cfg.eval_every == 0 or step == cfg.steps):
                flush()
                last_val = evaluate()
                log.write(json.dumps(last_val) + "\n")
                log.flush()
            if step % cfg.checkpoint_every == 0 or step == cfg.steps:
                flush()
                checkpoint.save_train_state(out / "state", step=step, params=params, opt_state=opt_state,
                                            host={"sampler": sampler.state(), "masked": masked}, config=key)
    finally:
        log.close()
        if bar is not None:
            bar.close()
    if last_val is None and len(val_idx):
        last_val = evaluate()
    meta = {"task": cfg.task, "train_config": json.loads(json.dumps(dataclasses.asdict(cfg), default=str)),
            "optimiser": dataclasses.asdict(tcfg), "data": key["data"], "relay": key["relay"],
            "held_out_objects": held, "trained_objects": trained_objects(rec, train_idx),
            "masked": masked, "val": last_val}
    final = checkpoint.save_module(out / "final", params, net, step=step, meta=meta)
    print(f"step {step}: masked {masked['invalid_cloud']} (no object in cloud) + {masked['far_contact']} (contact > "
          f"{cfg.contact_tolerance} m off the cloud) of {masked['samples']} samples; validation {last_val}; -> {final}")
    return dict(params=params, opt_state=opt_state, step=step, net_config=net, final=final, val=last_val,
                history=history, masked=masked)


def trained_objects(rec, train_idx) -> list[str]:
    """Names of the objects with records among the training indices (evaluation refuses them)."""
    return sorted({rec.objects[i].name for i in np.unique(rec.columns["object"][train_idx])})


def _progress(cfg: TrainRunConfig, step: int):
    if not cfg.progress:
        return None
    from tqdm import tqdm
    return tqdm(total=cfg.steps, initial=step, unit="step", desc=f"train {cfg.task} -> {cfg.out}", file=sys.stderr)


def parse(argv=None) -> TrainRunConfig:
    """`--preset NAME` picks the defaults (default, smoke); every other flag overrides them."""
    return cli.parse(TrainRunConfig, PRESETS, argv, prog="python -m mjx_preafford.train", doc=__doc__)


def main(argv=None) -> None:
    cli.run(lambda: train(parse(argv)))


if __name__ == "__main__":
    main()
