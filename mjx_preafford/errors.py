"""Errors that name the bad value, raised at the host boundary before anything reaches JAX."""


class PreAffordError(ValueError):
    """Base class: bad input to mjx_preafford (a file, a category, a scene, a config value)."""


class ObjectError(PreAffordError):
    """A mesh, object record or object category that cannot be used."""


class SceneError(PreAffordError):
    """An unknown scene, or a scene model without the named parts the code relies on."""
