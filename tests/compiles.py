"""Which programs XLA compiles inside a block: jit keys compiled programs on argument placement
as well as shapes, and traces only on shapes, so a trace counter misses a recompile that this sees."""

from __future__ import annotations

import contextlib


@contextlib.contextmanager
def backend_compiles():
    """Yields a list that collects the name ("jit(<fun>)") of every backend compile in the block
    (persistent-cache loads included when jax reports them as compiles)."""
    import jax

    names: list[str] = []

    def listen(event, duration, fun_name=None, **_):
        if event == "/jax/core/compile/backend_compile_duration":
            names.append(str(fun_name))

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield names
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
