"""What every `python -m mjx_preafford.<tool>` shares: tyro parsing with `--preset NAME`,
JAX's persistent compilation cache (`compile_cache`), and PreAffordError turned into a one-line
`error: ...` exit instead of a traceback."""

from __future__ import annotations

import dataclasses
import sys
from typing import Annotated, Callable, Literal, TypeVar

from mjx_preafford.core.errors import PreAffordError

T = TypeVar("T")


def preset_of(argv: list[str], presets: dict) -> str:
    """The preset named by `--preset NAME` or `--preset=NAME` in argv (the last one wins, as
    with any flag; "default" if none). An unknown or missing name is a one-line SystemExit."""
    preset = "default"
    for i, arg in enumerate(argv):
        if arg == "--preset":
            name = argv[i + 1] if i + 1 < len(argv) else None
        elif arg.startswith("--preset="):
            name = arg.split("=", 1)[1]
        else:
            continue
        if name not in presets:
            raise SystemExit(f"--preset needs one of {', '.join(presets)}" + ("" if name is None else f", got {name!r}"))
        preset = name
    return preset


def preset_help(names) -> str:
    """The --preset flag's help: what the presets `names` are sized for."""
    sizes = {"default": "the paper's sizes, a GPU's work (the bare defaults)",
             "smoke": "CPU-sized: minutes, to check the chain (too small to learn)",
             "cpu": "a real, smaller experiment for a 2-core CPU (hours)"}
    return ("Defaults to start from; every other flag overrides them. "
            + "; ".join(f"{n}: {sizes[n]}" if n in sizes else n for n in names) + ".")


def parse(config_type: type[T], presets: dict[str, T], argv, *, prog: str, doc: str, note: str = "") -> T:
    """`--preset NAME` (one of `presets`, default "default") picks the defaults; every other
    flag overrides them. doc: the module docstring (its first paragraph becomes the help);
    note: a line added to the help's description."""
    import tyro
    argv = list(sys.argv[1:] if argv is None else argv)
    preset = preset_of(argv, presets)
    # The preset is a flag of its own in the help: a wrapper holds it and the config, whose
    # flags keep their names (name="" drops the wrapper's one level of prefix, no deeper one).
    names = tuple(presets)
    wrapper = dataclasses.make_dataclass("Command", [
        ("preset", Annotated[Literal[names], tyro.conf.arg(help=preset_help(names))],  # type: ignore[valid-type]
         dataclasses.field(default=preset)),
        ("config", Annotated[config_type, tyro.conf.arg(name="")], dataclasses.field(default=presets[preset])),
    ], frozen=True)
    description = doc.split("\n\n")[0] + (f" {note}" if note else "")
    return tyro.cli(wrapper, default=wrapper(preset, presets[preset]), args=argv, prog=prog,
                    description=description).config


def run(fn: Callable[[], object]) -> object:
    """Calls fn() with the compilation cache on; a PreAffordError (bad input, named) exits with
    `error: <message>`, and so does an OSError about a named file (a disk that filled up, a
    folder we may not read): what the user must fix is the file system, not the code."""
    from mjx_preafford.core import compile_cache
    compile_cache.enable()
    try:
        return fn()
    except PreAffordError as exc:
        raise SystemExit(f"error: {exc}") from None
    except OSError as exc:
        if exc.filename is None:
            raise
        raise SystemExit(f"error: {exc.filename}: {exc.strerror or exc}") from None
