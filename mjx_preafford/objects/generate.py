"""Seeded procedural instances of every category."""

from __future__ import annotations

import numpy as np

from mjx_preafford.objects.categories import CATEGORIES, get_category
from mjx_preafford.objects.record import ObjectAsset, make_asset


def make_object(category: str, seed: int) -> ObjectAsset:
    """The procedural instance `seed` of `category`: the same (category, seed), the same object.

    The random stream is keyed on both the category and the seed, so instance 3 of "bowl"
    and instance 3 of "inverted_bowl" are independent draws.
    """
    cat = get_category(category)
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    index = list(CATEGORIES).index(category)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), index]))
    visual, parts = cat.generator(rng)
    return make_asset(name=f"{category}_{int(seed):03d}", category=category, split=cat.split,
                      difficulty=cat.difficulty, visual=visual, hulls=parts, density=cat.density,
                      source=f"procedural:{category}:{int(seed)}")


def make_objects(categories: list[str], instances: int, first_seed: int = 0) -> list[ObjectAsset]:
    """`instances` objects of each category (seeds first_seed ... first_seed + instances - 1)."""
    return [make_object(c, s) for c in categories for s in range(first_seed, first_seed + instances)]
