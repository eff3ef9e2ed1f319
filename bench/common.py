"""Shared helpers of the benchmarks: timing, device description, tables, JSON output.

Benchmarks print tables and never assert on time. Every run prints the device, the command
and the date, so a figure copied into BENCHMARKS.md carries its provenance.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import statistics
import sys
import time

import jax


def device_description() -> str:
    dev = jax.devices()[0]
    if dev.platform == "cpu":
        cpu = platform.processor() or platform.machine()
        try:
            with open("/proc/cpuinfo") as f:
                names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
            cpu = names[0] if names else cpu
        except OSError:
            pass
        return f"CPU: {cpu}, {os.cpu_count()} cores"
    return f"{dev.platform.upper()}: {getattr(dev, 'device_kind', dev)} x{jax.device_count()}"


def header(title: str) -> dict:
    info = {"benchmark": title, "device": device_description(), "command": " ".join(sys.argv),
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "jax": jax.__version__, "host_cores": os.cpu_count()}
    print(f"# {title}\n# device: {info['device']}\n# command: {info['command']}\n# date: {info['date']}, jax {info['jax']}")
    return info


def timed(fn, *args, repeats: int = 3) -> tuple[float, list[float]]:
    """Median wall time (s) of fn(*args) after one warm-up, blocking on the result."""
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t)
    return statistics.median(times), times


def print_table(rows: list[dict], columns: list[str]) -> None:
    widths = {c: max(len(c), *(len(_fmt(r.get(c))) for r in rows)) for c in columns} if rows else {c: len(c) for c in columns}
    print(" | ".join(c.ljust(widths[c]) for c in columns))
    print("-|-".join("-" * widths[c] for c in columns))
    for r in rows:
        print(" | ".join(_fmt(r.get(c)).ljust(widths[c]) for c in columns))


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if v >= 1000:
            return f"{v:,.0f}"
        if v >= 10:
            return f"{v:.1f}"
        return f"{v:.3g}"
    return str(v)


def write_json(path: str | None, info: dict, rows: list[dict]) -> None:
    if path:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "w") as f:
            json.dump({**info, "rows": rows}, f, indent=1, default=float)
