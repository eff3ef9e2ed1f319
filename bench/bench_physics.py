"""Do the project's physics settings change the labels? The same collector episodes under the
current settings and under a reference setting, in MuJoCo C on all cores (no GPU).

The current settings are the scene XML's timestep (4 ms) and the phase times of
`sim/config.py`. The reference (`--reference long2ms`, the settings before 2026-12-15) is a
2 ms step, solref time constants of 5 ms for objects and pads (the 4 ms step's stability floor is 8 ms; the
scenery keeps MuJoCo's default 20 ms in both) and the
longer phases (push 0.4 + 1.0 + 0.2 + 0.4 s, grasp 0.4 + 0.4 + 0.5 + 0.5 s). Episodes come from
the collector's own samplers (`World.sample`), `--episodes` per (category, scene) cell; both
settings replay the same actions. Printed per cell: valid fractions, grasp success rates and
their agreement, or push displacements and how far apart the two settings leave the object.
MJX and MuJoCo C at one setting differ by about 1 mm after a push (shared/MJX-NOTES.md): a
setting change within that spread changes nothing a dataset can see.

  python bench/bench_physics.py --task grasp --episodes 48 --categories bowl mug basket phone cap
  python bench/bench_physics.py --task pregrasp --episodes 48
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cells import add_cell_args, cell_episodes, cell_worlds  # noqa: E402
from common import header, print_table, write_json  # noqa: E402

from mjx_preafford.sim.scene import OBJECT_SOLREF  # noqa: E402
from mjx_preafford.sim.config import GraspConfig, OutcomeConfig, PushConfig  # noqa: E402
from mjx_preafford.sim.reference import c_outcomes  # noqa: E402
from mjx_preafford.sim.rollout import Simulator  # noqa: E402

# name -> (timestep s, solref time constant s, PushConfig, GraspConfig)
REFERENCES = {
    "long2ms": (0.002, 0.005, PushConfig(approach_time=0.4, push_time=1.0, retreat_time=0.2, settle_time=0.4),
                GraspConfig(approach_time=0.4, close_time=0.4, lift_time=0.5, hold_time=0.5)),
    # The current phases at a 5 ms step (solref at its 10 ms floor): is 4 ms the largest step?
    "short5ms": (0.005, 0.010, PushConfig(), GraspConfig()),
    "long4ms": (0.004, 0.008, PushConfig(approach_time=0.4, push_time=1.0, retreat_time=0.2, settle_time=0.4),
                GraspConfig(approach_time=0.4, close_time=0.4, lift_time=0.5, hold_time=0.5)),
}


def with_physics(models, timestep: float, solref: float):
    """Copies of the MjModels with another timestep and another solref time constant for the
    geoms that carry the project's stiff one (objects and gripper pads, `OBJECT_SOLREF`); the
    scenery keeps MuJoCo's default, as it did before."""
    out = []
    for m in models:
        m2 = copy.copy(m)
        m2.opt.timestep = timestep
        stiff = np.isclose(m2.geom_solref[:, 0], OBJECT_SOLREF[0])
        m2.geom_solref[stiff, 0] = solref
        out.append(m2)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_cell_args(ap, episodes=48, instances=3)
    ap.add_argument("--reference", choices=sorted(REFERENCES), default="long2ms")
    args = ap.parse_args(argv)
    info = header(f"physics settings: current vs {args.reference} ({args.task})")
    cfg, cats, worlds = cell_worlds(args)
    kind = "grasp" if args.task == "grasp" else "push"
    ref_dt, ref_solref, ref_push, ref_grasp = REFERENCES[args.reference]
    rows, clock = [], {"current": 0.0, "reference": 0.0}
    t0 = time.perf_counter()
    for s, world in worlds.items():
        bank = world.sim.shared.bank
        no_unsafe = np.zeros((bank.size, world.models[0].ngeom), bool)
        ref_models = with_physics(world.models, ref_dt, ref_solref)
        sims = {"current": (world.sim, world.models),
                "reference": (Simulator(ref_models[0], bank, world.sim.index, push=ref_push, grasp=ref_grasp,
                                        outcome=OutcomeConfig(), unsafe_geoms=no_unsafe), ref_models)}
        for c in cats:
            ep = cell_episodes(world, c, args.episodes, args.seed, len(rows))
            out = {}
            for name, (sim, models) in sims.items():
                timings = {}
                out[name] = c_outcomes(sim, models, ep, kind, timings=timings)
                clock[name] += timings["rollout_s"]
            a, b = out["current"], out["reference"]
            va, vb = ~a.invalid, ~b.invalid
            both = va & vb
            row = dict(cell=f"{c}/{s}", episodes=args.episodes, valid_ref=float(vb.mean()), valid=float(va.mean()))
            if kind == "grasp":
                row.update(success_ref=float(b.success[vb].mean()), success=float(a.success[va].mean()),
                           label_agreement=float((a.success == b.success)[both].mean()))
            else:
                apart = np.linalg.norm(a.object_displacement - b.object_displacement, axis=1)[both]
                row.update(displacement_cm=float(100 * np.median(np.linalg.norm(b.object_displacement[both], axis=1))),
                           apart_median_cm=float(100 * np.median(apart)), apart_p90_cm=float(100 * np.quantile(apart, 0.9)),
                           fell_agreement=float((a.fell == b.fell)[both].mean()))
            rows.append(row)
            print(f"{row['cell']:18s} done ({time.perf_counter() - t0:.0f} s)", flush=True)
    cols = list(rows[0])
    mean = {k: float(np.nanmean([r[k] for r in rows])) for k in cols[2:]}
    print_table(rows + [dict(cell="mean", episodes=sum(r["episodes"] for r in rows), **mean)], cols)
    steps = {name: sims[name][0].settle_steps + (sims[name][0].push_steps if kind == "push" else sims[name][0].grasp_steps)
             for name in sims}
    print(f"\nsteps per episode: current {steps['current']}, reference {steps['reference']}; MuJoCo C rollout time: "
          f"current {clock['current']:.1f} s, reference {clock['reference']:.1f} s "
          f"({clock['reference'] / max(clock['current'], 1e-9):.2f}x)")
    write_json(args.json, info, rows + [dict(cell="mean", **mean, steps=steps, rollout_s=clock)])


if __name__ == "__main__":
    main()
