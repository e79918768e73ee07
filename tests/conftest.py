"""The suite runs in float64 (validation and gradient checks want it; x64 is global to
the process, so it is set here once, before any array is made)."""

import jax

jax.config.update("jax_enable_x64", True)


def pytest_collection_modifyitems(items):
    """The paper's validation runs (the longest module, the main job among them) first:
    the suite's workers take modules in this order, so the longest starts at once."""
    items.sort(key=lambda item: item.module.__name__.rsplit(".", 1)[-1] != "test_validation")
