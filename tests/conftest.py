"""The suite runs in float64 (validation and gradient checks want it; x64 is global to
the process, so it is set here once, before any array is made)."""

import jax

jax.config.update("jax_enable_x64", True)


def pytest_collection_modifyitems(items):
    """The paper's validation runs (the longest module) first, the main job's dam break
    first among them: the suite's workers take modules in this order, so the longest run
    starts at once."""
    def key(item):
        return item.module.__name__.rsplit(".", 1)[-1] != "test_validation", "dam_break" not in item.name

    items.sort(key=key)
