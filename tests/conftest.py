"""The suite runs in float64 (validation and gradient checks want it; x64 is global to
the process, so it is set here once, before any array is made). Compiled programs go to
a persistent cache shared by the workers and the command-line runs they start (a step
compiled by one test is loaded, not compiled again, by the next that builds it: 8 % of
the solid tests' time)."""

import os
import tempfile

CACHE = os.path.join(tempfile.gettempdir(), "jaxfsi-tests-jax-cache")
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", CACHE)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")

import jax  # noqa: E402  (after the cache's settings)
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)


@pytest.fixture(autouse=True, scope="module")
def _compiled_code_freed():
    """Each test module's compiled programs freed after it: a worker that runs many modules
    otherwise keeps them all (the persistent cache still serves the next module)."""
    yield
    from jaxfsi import driver

    driver.clear_compiled()


def pytest_collection_modifyitems(items):
    """The longest modules first (measured on a cold cache: --durations); the suite's workers take
    modules in this order, so the longest runs start at once."""
    first = ("test_gradients", "test_koyna_dam", "test_fracturing", "test_notebooks", "test_stability",
             "test_dam_break", "test_exchange", "test_golden", "test_contact_cohesion", "test_validation",
             "test_csm3_beam", "test_benchmarks", "test_hydrostatic_tank", "test_calibrate",
             "test_elastic_gate", "test_contact", "test_docs", "test_hanging_block")

    def key(item):
        module = item.module.__name__.rsplit(".", 1)[-1]
        return first.index(module) if module in first else len(first), "dam_break" not in item.name

    items.sort(key=key)
