"""Device placement: multi-host runs through `jax.distributed` (start-up and the host-side
collectives of the collector), committed inputs for jitted programs, and the data-parallel
shardings of training and the relay (`data_parallel`).

The collector runs SPMD on the host: every process executes the same host loop. A batch is
sampled from the same key on every process (identical values); each process simulates (and,
with --clouds, renders) its own contiguous part on its local devices (process-local programs:
no collective inside the simulation, whose compile time differs between hosts), and the parts
are gathered back to numpy on every process, so each takes the same host decisions (quotas,
next scene, objects). Only process 0 opens the dataset and writes; its resume state is
broadcast at the start, and whether each of its writes succeeded after it (`on_main`), so a
failure there stops every process.
"""

from __future__ import annotations

import json

import jax
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from mjx_preafford.core.errors import PreAffordError


def initialize(coordinator: str | None, num_processes: int = 1, process_id: int = 0) -> None:
    """Joins a multi-host run (must precede any JAX computation). coordinator: None (one
    process: nothing to do), "auto" (JAX reads SLURM / Open MPI / TPU environments) or
    "host:port" of process 0, with num_processes and process_id."""
    if coordinator is None:
        return
    if jax.distributed.is_initialized():
        return
    try:  # CPU processes need a collectives backend (CPU clusters, and the tests)
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    except (AttributeError, ValueError):
        pass
    kwargs = {} if coordinator == "auto" else dict(coordinator_address=coordinator, num_processes=num_processes,
                                                   process_id=process_id)
    try:
        jax.distributed.initialize(**kwargs)
    except (RuntimeError, ValueError) as exc:
        raise PreAffordError(f"jax.distributed.initialize(coordinator={coordinator!r}, num_processes={num_processes}, "
                             f"process_id={process_id}) failed: {exc}") from exc


def is_main() -> bool:
    """True on process 0 (the one that writes)."""
    return jax.process_index() == 0


def broadcast_json(obj=None):
    """Process 0's JSON-able `obj`, on every process (one process: `obj` itself)."""
    if jax.process_count() == 1:
        return obj
    barrier()
    data = np.frombuffer(json.dumps(obj).encode(), np.uint8) if is_main() else np.zeros(0, np.uint8)
    n = int(multihost_utils.broadcast_one_to_all(np.int32(len(data))))
    buf = np.zeros(n, np.uint8)
    buf[:len(data)] = data
    return json.loads(bytes(multihost_utils.broadcast_one_to_all(buf)).decode())


def on_main(fn, what: str):
    """fn() on process 0 only (the one that writes) -> its result there, None elsewhere. Every
    process learns whether it failed: on process 0 the exception is raised as is, on the others
    as a PreAffordError saying process 0 could not `what`, so no peer is left waiting for process
    0 at the next collective (the gloo barrier would hold it for half an hour); an interrupt
    (Ctrl-C) on process 0 is passed on the same way. One broadcast per call with several
    processes, none with one; fn itself must not enter a collective (only process 0 runs it)."""
    if jax.process_count() == 1:
        return fn()
    result = None
    if is_main():
        try:
            result = fn()
        except BaseException as exc:
            broadcast_json({"error": str(exc) if isinstance(exc, PreAffordError) else f"{type(exc).__name__}: {exc}"})
            raise
    status = broadcast_json({})
    if "error" in status:
        raise PreAffordError(f"process 0 could not {what}: {status['error']}")
    return result


def on_local_device(tree):
    """Arrays committed to this process's first device, unless already spread over several.

    jit keys its program cache on whether inputs are committed to a device: host arrays and the
    device outputs of an earlier call would otherwise compile the same program twice.
    """
    device = jax.local_devices()[0]

    def one(x):
        if isinstance(x, jax.Array) and len(x.sharding.device_set) > 1:
            return x
        return jax.device_put(x, device)
    return jax.tree_util.tree_map(one, tree)


def local_slice(n: int) -> slice:
    """This process's contiguous part of a batch of n (n divisible by the process count)."""
    k = n // jax.process_count()
    return slice(jax.process_index() * k, (jax.process_index() + 1) * k)


_BARRIERS = [0]


def barrier(timeout_s: float = 1800.0) -> None:
    """Waits until every process arrives (coordination-service barrier; no-op with one process).

    Needed before a collective that follows uneven host work: the CPU (gloo) collectives give a
    peer only 30 s to join, and the first batch compiles for longer than that on a busy host.
    The key-value barrier is reached through jax's internal distributed client, as orbax does.
    """
    if jax.process_count() == 1:
        return
    from jax._src import distributed as jax_distributed
    client = getattr(jax_distributed.global_state, "client", None)
    if client is None:
        return
    _BARRIERS[0] += 1
    client.wait_at_barrier(f"mjx_preafford_{_BARRIERS[0]}", timeout_in_ms=int(timeout_s * 1000))


def gather(tree):
    """Every process's local part (leading axis B / processes) -> the whole batch (numpy, in
    process order) on every process. Waits at a barrier first, so that no process enters the
    collective while another is still compiling or simulating."""
    if jax.process_count() == 1:
        return tree
    local = jax.tree_util.tree_map(np.asarray, tree)
    barrier()
    return multihost_utils.process_allgather(local, tiled=True)


def data_parallel(batch: int, devices=None) -> tuple[NamedSharding, NamedSharding] | None:
    """(batch-axis sharding, replicated sharding) over the local devices (1-D mesh "batch"), or
    None for one device: a jitted program given inputs split by the first and parameters placed
    by the second runs on every device, XLA adding the collectives (gradient sums). A batch the
    devices do not divide is a clear error."""
    devices = jax.local_devices() if devices is None else list(devices)
    if len(devices) == 1:
        return None
    if batch % len(devices):
        raise PreAffordError(f"--batch {batch} is not divisible by the {len(devices)} local devices that share "
                             f"every step; use a multiple of {len(devices)}")
    mesh = Mesh(np.array(devices), ("batch",))
    return NamedSharding(mesh, PartitionSpec("batch")), NamedSharding(mesh, PartitionSpec())
