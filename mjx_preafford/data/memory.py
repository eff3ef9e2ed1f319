"""Will a collection batch fit? An estimate of the memory one episode takes, from the model
sizes, against the memory there is (a GPU's, or the host's RAM), checked before anything is
compiled: a batch that cannot fit is a one-line error instead of an out-of-memory traceback
after minutes of compiling.

Per episode, what each stage holds at once (bytes):
  sampler    placement and action sampling (JAX): SAMPLER_BYTES[task] = (base, per box) bytes,
             linear in the collision boxes of the group's objects (the sampler checks every
             candidate pose and action against each box), fitted to the compiled samplers'
             working sets (below);
  simulator  mjx: SIM_BYTES = (base, per box) bytes, linear in the boxes too (contacts, and
             with them the solver's rows, grow with them), fitted likewise; warp: the same
             estimate (its own program is not measured); c: the trajectories
             MuJoCo C returns, float64, of the settle phase and the primitive (states, sensors,
             controls), twice (the labels read copies of them);
  clouds     with --clouds: the rendered clouds, float32 (cloud_points x 4 each).

The sampler and the simulator run one after the other; the clouds are added to the larger.
Calibration (XLA `memory_analysis`, temp bytes per episode, the same at batches 8 and 16; 2-core
AMD EPYC, jax 0.10, 2026-12-22; BENCHMARKS.md): the grasp sampler took 73,835 B with 1 box per
object (phones and books on the edge table) and 344,336 B with 8 (the smoke preset: edge and
wall), the pre-grasp sampler 87,687 B with 1 box (phones and books on the edge table) and 119,919 B
with 8 (smoke), measured again once toward-feature pushes aimed through the object's middle (the
aim weighs every surface point, so its bytes do not grow with the boxes); the MJX grasp program
35,997 B with 1 box and 175,564 B with 8.
(In proportion to one episode's mjx.Data, 20,968 and 36,200 B, it is not: 1.7x and 4.85x.)
XLA on a GPU fuses more, so the estimate errs on the large side there.
"""

from __future__ import annotations

import math
import os

from mjx_preafford.core.errors import PreAffordError

# Sampler bytes per episode by task: (base, per collision box of an object) (module docstring).
SAMPLER_BYTES = {"grasp": (35_192.0, 38_643.0), "pregrasp": (83_082.0, 4_605.0)}
# MJX rollout bytes per episode: (base, per collision box of an object) (module docstring).
SIM_BYTES = (16_059.0, 19_938.0)


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB"


def sampler_bytes(task: str, boxes: int) -> float:
    """Bytes per episode of the task's placement and action sampler for objects of `boxes`
    collision boxes (padded to one count per program)."""
    base, per_box = SAMPLER_BYTES[task]
    return base + per_box * boxes


def mjx_bytes(boxes: int) -> float:
    """Bytes per episode of an MJX rollout of objects of `boxes` collision boxes."""
    base, per_box = SIM_BYTES
    return base + per_box * boxes


def c_bytes(mj_model, steps: int) -> float:
    """Bytes per episode of a MuJoCo C rollout of `steps` steps (settle + primitive): the
    returned states (time + full physics), sensors and controls, float64, held twice."""
    import mujoco
    state = mujoco.mj_stateSize(mj_model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return 2 * 8 * steps * (state + mj_model.nsensordata + mj_model.nu)


def cloud_bytes(points: int, clouds: int) -> float:
    """Bytes per episode of `clouds` rendered clouds of `points` points (x, y, z, flag; float32)."""
    return clouds * points * 4 * 4


def available(device=None) -> tuple[int, str]:
    """(bytes free for one batch, the words that name them in an error): a GPU's allocator limit
    less what is in use, else the host's available RAM (/proc/meminfo MemAvailable, or the
    physical RAM)."""
    import jax
    device = device or jax.local_devices()[0]
    stats = device.memory_stats() if device.platform != "cpu" else None
    if stats and stats.get("bytes_limit"):
        return int(stats["bytes_limit"] - stats.get("bytes_in_use", 0)), f"one {device.device_kind} has"
    return host_ram(), "the host has"


def host_ram() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_batch(batch: int, per_episode: float, free: int, where: str, *, what: str = "--batch",
                share: int = 1) -> None:
    """A PreAffordError when `batch` episodes of `per_episode` bytes, split evenly over `share`
    memories of `free` bytes each (the devices), exceed one of them; it names the largest
    batch that fits."""
    need = batch / share * per_episode
    if need > free:
        fits = math.floor(free / per_episode) * share
        raise PreAffordError(f"{what} {batch:,} needs about {_gib(need)}{' per device' if share > 1 else ''} "
                             f"({per_episode / 1024:,.0f} KiB per episode, estimated from the model sizes) but "
                             f"{where} {_gib(free)} free: use --batch {fits:,} or less")


def collection_bytes(sim, task: str, clouds: int, cloud_points: int) -> dict[str, float]:
    """Bytes per episode of one collection group (sim: its shared `sim.Simulator`) by stage:
    {"sampler", "simulator", "clouds", "device", "host"}; "device" is what JAX holds at once on
    the device (sampler or MJX rollout, then the clouds), "host" what MuJoCo C holds in RAM."""
    steps = sim.settle_steps + (sim.grasp_steps if task == "grasp" else sim.push_steps)
    boxes = len(sim.index.object_geoms)  # every object of the program padded to as many
    out = {"sampler": sampler_bytes(task, boxes), "clouds": cloud_bytes(cloud_points, clouds)}
    on_device = sim.engine in ("mjx", "warp")  # a jitted rollout program (warp: MJX-JAX's fit, its own unmeasured)
    if on_device:
        out["simulator"], out["host"] = mjx_bytes(boxes), 0.0
    else:
        out["simulator"] = out["host"] = c_bytes(sim.c_models[0], steps)  # every object's model: one structure
    out["device"] = max(out["sampler"], out["simulator"] if on_device else 0.0) + out["clouds"]
    return out
