"""Can the grasp critic C2 learn the state from the clouds? Trains the critic alone on a grasp dataset's
stored clouds (collect --clouds), which are built into batches once, so a step costs the network only.

  python scripts/study_grasp_critic.py --data runs/study/grasp_data --steps 3000 --lr 1e-3
  python scripts/study_grasp_critic.py --data runs/study/grasp_data --norm none

The network is the module's (ModuleNets, `--net-size`), trained on the critic's loss alone (BCE of the
logit against the grasp label, masked samples weighted 0), with Adam at a constant --lr. The validation
split holds out object instances (samples.split_by_object, as `train` does). Every --eval-every steps it
prints the training and validation BCE against the entropy of the validation split's success rate, the
validation AUC, and the mean score per state (lying in the open, overhanging the edge, tipped into the
slot ...) of rim pinches against their success rate: the measurements of docs/cpu-preset.md. A JSON line
per evaluation goes to --log when given. Asserts nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import jax
import numpy as np
import optax

from mjx_preafford.learning import samples
from mjx_preafford.learning.losses import bce_with_logits, weighted_mean
from mjx_preafford.nets.networks import ModuleNetConfig, ModuleNets, init_params
from mjx_preafford.nets.pointnet2 import gather_points
from probe_grasp_critic import auc  # scripts/: the probe's (continuous scores here: ties do not arise)

STATES = {-1: "open", 0: "edge", 1: "wall", 2: "slope", 3: "slot"}


def build(rec, idx: np.ndarray, maker, seed: int, chunk: int = 64) -> dict:
    """All records idx as network inputs (host arrays), samples masked by the training dropped."""
    parts = []
    for b in range(0, len(idx), chunk):
        sel = idx[b:b + chunk]
        batch, _ = maker(sel, jax.random.fold_in(jax.random.key(seed), b))
        part = {k: np.asarray(batch[k]) for k in ("xyz", "flag", "contact_idx", "action", "target", "weight")}
        part["record"] = sel
        parts.append(part)
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    keep = out["weight"] > 0
    return {k: v[keep] for k, v in out.items()}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, help="grasp dataset folder with stored clouds (collect --clouds)")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--norm", choices=("layer", "none"), default="layer", help="the backbone's normalisation")
    ap.add_argument("--net-size", choices=("cpu", "smoke", "paper"), default="cpu")
    ap.add_argument("--scale", type=float, default=1.0,
                    help="lengths in units of 1/scale m (the clouds, contact points and ball radii alike: the same "
                         "geometry, features of another magnitude)")
    ap.add_argument("--eval-every", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log", default=None, help="append a JSON line per evaluation to this file")
    args = ap.parse_args(argv)

    rec = samples.load_records(args.data, task="grasp")
    points = rec.dataset.manifest["columns"][rec.cloud_column]["shape"][0] if rec.cloud_column else 0
    if not points:
        raise SystemExit(f"{args.data} stores no clouds: collect it with --clouds")
    maker = samples.BatchMaker(rec, samples.SampleConfig(points=points, resolution=rec.collect.camera_resolution))
    train_idx, val_idx, held = samples.split_by_object(rec, 0.2, seed=args.seed)
    t0 = time.time()
    tr, va = build(rec, train_idx, maker, args.seed), build(rec, val_idx, maker, args.seed + 1)
    print(f"{len(tr['target'])} training and {len(va['target'])} validation samples ({len(held)} objects held out), "
          f"built in {time.time() - t0:.0f} s")
    feature = np.asarray(rec.dataset["feature"])
    pinch = np.asarray(rec.dataset["pinch"]).astype(bool)

    size = {"cpu": ModuleNetConfig.cpu, "smoke": ModuleNetConfig.smoke, "paper": ModuleNetConfig}[args.net_size]
    cfg = size("grasp")
    radii = tuple(r * args.scale for r in cfg.backbone.radii)
    cfg = dataclasses.replace(cfg, backbone=dataclasses.replace(cfg.backbone, norm=args.norm, radii=radii))
    tr["xyz"], va["xyz"] = tr["xyz"] * args.scale, va["xyz"] * args.scale
    net = ModuleNets(cfg)
    params = init_params(cfg, jax.random.key(args.seed))
    opt = optax.adam(args.lr)
    opt_state = opt.init(params)

    def logits(p, b):
        feats = net.apply(p, b["xyz"], b["flag"], method=ModuleNets.features)
        idx = b["contact_idx"]
        return net.apply(p, gather_points(feats, idx), gather_points(b["xyz"], idx), b["action"],
                         method=ModuleNets.critic)

    def loss_fn(p, b):
        return weighted_mean(bce_with_logits(logits(p, b), b["target"]))

    @jax.jit
    def step(p, s, b):
        loss, g = jax.value_and_grad(loss_fn)(p, b)
        u, s = opt.update(g, s, p)
        return optax.apply_updates(p, u), s, loss

    score_fn = jax.jit(lambda p, b: jax.nn.sigmoid(logits(p, b)))
    keys = ("xyz", "flag", "contact_idx", "action", "target")

    def scores(p, data):
        n, out = len(data["target"]), []
        for b in range(0, n, 64):
            sel = np.arange(b, min(b + 64, n))
            sel = np.concatenate([sel, np.full(64 - len(sel), sel[0])])  # one shape: one program
            out.append(np.asarray(score_fn(p, {k: data[k][sel] for k in keys}))[:min(64, n - b)])
        return np.concatenate(out)

    def bce(s, y):
        s = np.clip(s, 1e-6, 1 - 1e-6)
        return float(-np.mean(y * np.log(s) + (1 - y) * np.log(1 - s)))

    y_va = va["target"] > 0.5
    base = y_va.mean()
    entropy = float(-(base * np.log(base) + (1 - base) * np.log(1 - base)))
    rng = np.random.default_rng(args.seed)
    sub = rng.choice(len(tr["target"]), min(1024, len(tr["target"])), replace=False)
    tr_sub = {k: v[sub] for k, v in tr.items()}
    print(f"validation success rate {base:.3f}, entropy {entropy:.3f}")
    t0, losses = time.time(), []
    for s in range(1, args.steps + 1):
        sel = rng.choice(len(tr["target"]), args.batch, replace=False)
        params, opt_state, loss = step(params, opt_state, {k: tr[k][sel] for k in keys})
        losses.append(float(loss))
        if s % args.eval_every == 0 or s == args.steps:
            sv, st = scores(params, va), scores(params, tr_sub)
            row = dict(step=s, seconds=round(time.time() - t0, 1), train_bce=bce(st, tr_sub["target"] > 0.5),
                       val_bce=bce(sv, y_va), entropy=entropy, val_auc=auc(sv, y_va),
                       train_auc=auc(st, tr_sub["target"] > 0.5), lr=args.lr, norm=args.norm, scale=args.scale, batch=args.batch)
            f, pn = feature[va["record"]], pinch[va["record"]]
            for code, name in STATES.items():
                m = (f == code) & pn
                if m.sum():
                    row[f"{name}_pinch"] = [round(float(sv[m].mean()), 3), round(float(y_va[m].mean()), 3),
                                            int(m.sum())]
            print(json.dumps(row), flush=True)
            if args.log:
                with open(args.log, "a") as fh:
                    fh.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
