"""What a grasp dataset's clouds show near each grasp, and what a trained grasp critic makes of it.

Two probes of the measurements in docs/cpu-preset.md ("The second run"), on records drawn at
random (seeded) from a grasp dataset, with the clouds the training renders (same points,
resolution and crop):

  python scripts/probe_grasp_critic.py --data runs/cpu/grasp_data                      # clouds only
  python scripts/probe_grasp_critic.py --data runs/cpu/grasp_data --module runs/cpu/grasp_model/final

Clouds: per state (record's `feature`: -1 lying in the open, 0 edge, 1 wall, 2 slope, 3 slot)
the success rate, the mean number of environment points within 5 cm of the contact point, and
the AUC with which that count (fewer: likelier success) separates successes from failures; the
share of samples the training masks (no object point within --contact-tolerance). Module: the
critic's mean score (C2) per state and per sampling mode (rim pinch or not) against the true
success rate. Prints tables; asserts nothing.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

from mjx_preafford.learning import samples
from mjx_preafford.learning.checkpoint import load_module, trained_cloud
from mjx_preafford.nets.networks import ModuleNets
from mjx_preafford.perception.pointcloud import CloudConfig

NEAR = 0.05  # m: the neighbourhood of the contact point whose environment points are counted


def auc(score: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of `score` for the boolean labels `positive` (ties: by order)."""
    order = np.argsort(score, kind="stable")
    rank = np.empty(len(order))
    rank[order] = np.arange(len(order))
    n_pos, n_neg = positive.sum(), (~positive).sum()
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    return float((rank[positive].sum() - n_pos * (n_pos - 1) / 2) / (n_pos * n_neg))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, help="grasp dataset folder")
    ap.add_argument("--module", default=None, help="a trained grasp module (its final/ folder); its clouds' size")
    ap.add_argument("--points", type=int, default=1024, help="cloud size without --module")
    ap.add_argument("--resolution", type=int, default=128, help="image size (px) without --module")
    ap.add_argument("--crop", type=float, default=0.0,
                    help="edge (m) of the cube kept around the object; 0 = the training's (CloudConfig.for_points)")
    ap.add_argument("--records", type=int, default=640, help="records drawn (a multiple of 16)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    net = params = None
    points, resolution = args.points, args.resolution
    if args.module:
        config, params, meta = load_module(args.module)
        points, resolution = trained_cloud(meta)
        net = ModuleNets(config)
    rec = samples.load_records(args.data, task="grasp")
    maker = samples.BatchMaker(rec, samples.SampleConfig(points=points, resolution=resolution, stored_clouds=False))
    if args.crop:
        maker.cloud = CloudConfig.for_points(points, crop=args.crop)  # what another crop would show
    forward = None if net is None else jax.jit(
        lambda p, b, k: jax.nn.sigmoid(net.apply(p, b["xyz"], b["flag"], b["contact_idx"], b["action"], k)["critic"]))

    idx_all = np.random.default_rng(args.seed).choice(len(rec), args.records, replace=False)
    feature = np.asarray(rec.dataset["feature"])[idx_all]
    pinch = np.asarray(rec.dataset["pinch"])[idx_all].astype(bool)
    near, success, weight, score = [], [], [], []
    for b in range(0, len(idx_all), 16):
        batch, _ = maker(idx_all[b:b + 16], jax.random.fold_in(jax.random.key(args.seed), b))
        xyz, flag, ci = (np.asarray(batch[k]) for k in ("xyz", "flag", "contact_idx"))
        for i in range(len(xyz)):
            env = xyz[i][flag[i] < 0.5]
            near.append(int(np.sum(np.linalg.norm(env - xyz[i, ci[i]], axis=1) < NEAR)))
        success += list(np.asarray(batch["target"]) > 0.5)
        weight += list(np.asarray(batch["weight"]) > 0)
        if forward is not None:
            score += list(np.asarray(forward(params, batch, jax.random.key(0))))
    near, success, ok = np.array(near), np.array(success), np.array(weight)

    print(f"{args.data}: {len(idx_all)} records, clouds of {points} points from {resolution} px; "
          f"{(~ok).sum()} masked ({(~ok).mean():.0%}: no object point near the contact)")
    print(f"{'state':>8} {'n':>5} {'success':>8} {'env pts < 5 cm':>15}")
    for v in np.unique(feature):
        m = ok & (feature == v)
        print(f"{int(v):>8} {m.sum():>5} {success[m].mean():>8.3f} {near[m].mean():>15.1f}")
    print(f"AUC of (fewer environment points near the contact) for success: {auc(-near[ok], success[ok]):.3f}")
    if forward is not None:
        score = np.array(score)
        print(f"critic C2: mean {score[ok].mean():.3f}, sd {score[ok].std():.3f}; AUC for success "
              f"{auc(score[ok], success[ok]):.3f}")
        print(f"{'state':>8} {'pinch':>6} {'n':>5} {'success':>8} {'mean C2':>8}")
        for v in np.unique(feature):
            for p in (True, False):
                m = ok & (feature == v) & (pinch == p)
                if m.any():
                    print(f"{int(v):>8} {str(p):>6} {m.sum():>5} {success[m].mean():>8.3f} {score[m].mean():>8.3f}")


if __name__ == "__main__":
    main()
