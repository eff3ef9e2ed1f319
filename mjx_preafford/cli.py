"""What every `python -m mjx_preafford.<tool>` shares: tyro parsing with `--preset NAME`,
JAX's persistent compilation cache (`compile_cache`), and PreAffordError turned into a one-line
`error: ...` exit instead of a traceback."""

from __future__ import annotations

import sys
from typing import Callable, TypeVar

from mjx_preafford.errors import PreAffordError

T = TypeVar("T")


def parse(config_type: type[T], presets: dict[str, T], argv, *, prog: str, doc: str) -> T:
    """`--preset NAME` (one of `presets`, default "default") picks the defaults; every other
    flag overrides them. doc: the module docstring (its first paragraph becomes the help)."""
    import tyro
    argv = list(sys.argv[1:] if argv is None else argv)
    preset = "default"
    if "--preset" in argv:
        i = argv.index("--preset")
        if i + 1 >= len(argv) or argv[i + 1] not in presets:
            raise SystemExit(f"--preset needs one of {', '.join(presets)}")
        preset = argv[i + 1]
        del argv[i:i + 2]
    return tyro.cli(config_type, default=presets[preset], args=argv, prog=prog,
                    description=doc.split("\n\n")[0] + f" Presets (--preset): {', '.join(presets)}.")


def run(fn: Callable[[], object]) -> object:
    """Calls fn() with the compilation cache on; a PreAffordError (bad input, named) exits with
    `error: <message>`, and so does an OSError about a named file (a disk that filled up, a
    folder we may not read): what the user must fix is the file system, not the code."""
    from mjx_preafford import compile_cache
    compile_cache.enable()
    try:
        return fn()
    except PreAffordError as exc:
        raise SystemExit(f"error: {exc}") from None
    except OSError as exc:
        if exc.filename is None:
            raise
        raise SystemExit(f"error: {exc.filename}: {exc.strerror or exc}") from None
