"""Errors that name the bad value, raised at the host boundary before anything reaches JAX."""


class PreAffordError(ValueError):
    """Base class: bad input to mjx_preafford (a file, a category, a scene, a config value)."""


class ObjectError(PreAffordError):
    """A mesh, object record or object category that cannot be used."""


class SceneError(PreAffordError):
    """An unknown scene, or a scene model without the named parts the code relies on."""


def check_flags(cfg, **minimums) -> None:
    """Raises a PreAffordError naming the first of cfg's fields below its minimum, as its
    command-line flag (`max_pushes=0`: "--max-pushes must be >= 0, got -1")."""
    for name, low in minimums.items():
        value = getattr(cfg, name)
        if value < low:
            raise PreAffordError(f"--{name.replace('_', '-')} must be >= {low}, got {value}")


def check_unique(cfg, *names: str) -> None:
    """Raises a PreAffordError naming a value repeated in one of cfg's tuple fields (`scenes`:
    "--scenes names 'edge' twice"): a repeat would weigh a cell twice, or split a quota over a
    cell that counts once."""
    for name in names:
        values = tuple(getattr(cfg, name))
        for v in dict.fromkeys(values):
            if (k := values.count(v)) > 1:
                times = "twice" if k == 2 else f"{k} times"
                raise PreAffordError(f"--{name.replace('_', '-')} names {v!r} {times}: {' '.join(map(str, values))}")


SEED_MAX = 2**32 - 1


def check_seeds(cfg, *names: str) -> None:
    """Raises a PreAffordError naming the first of cfg's seed fields outside 0 .. 2**32 - 1
    ("--seed must lie in 0 .. 4294967295, got 4294967301"): jax.random.key keeps the low 32 bits
    of a larger seed without x64 (2**32 + 5 would give seed 5's data) and numpy refuses
    negatives, so a seed out of range would silently repeat another seed's dataset."""
    for name in names:
        value = getattr(cfg, name)
        if not 0 <= value <= SEED_MAX:
            raise PreAffordError(f"--{name.replace('_', '-')} must lie in 0 .. {SEED_MAX}, got {value}")
