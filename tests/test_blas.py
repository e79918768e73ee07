"""The BLAS under JAX's dense CPU solves runs on the threads jaxfsi sets when imported
(:mod:`jaxfsi.blas`): one, whatever the caller's environment, unless
``JAXFSI_BLAS_THREADS`` asks otherwise; a bad value refused with its name."""

import os
import subprocess
import sys

import pytest

import jaxfsi

COUNTS = "import jaxfsi, json; print(json.dumps(jaxfsi.blas.counts()))"


def _counts(**env):
    clean = {k: v for k, v in os.environ.items() if k != jaxfsi.blas.VARIABLE}
    done = subprocess.run([sys.executable, "-c", COUNTS], capture_output=True, text=True, timeout=120,
                          env={**clean, **env})
    return done


def test_the_lapack_jax_calls_runs_on_one_thread_once_jaxfsi_is_imported():
    counts = jaxfsi.blas.counts()
    assert any("openblas" in name for name in counts)  # SciPy's, that jaxlib's kernels call
    assert set(counts.values()) == {1}
    # a caller's OpenBLAS setting does not change it
    import json

    done = _counts(OPENBLAS_NUM_THREADS="2")
    assert done.returncode == 0, done.stderr
    assert set(json.loads(done.stdout).values()) == {1}


def test_the_thread_count_is_chosen_by_its_variable_and_a_bad_one_refused():
    import json

    done = _counts(JAXFSI_BLAS_THREADS="0", OPENBLAS_NUM_THREADS="2")  # 0: the library's own
    assert done.returncode == 0, done.stderr
    assert set(json.loads(done.stdout).values()) == {2}
    for bad, message in (("two", "a whole number of threads, got 'two'"), ("-1", "0 (leave the library's)")):
        done = _counts(JAXFSI_BLAS_THREADS=bad)
        assert done.returncode != 0 and f"JAXFSI_BLAS_THREADS must be {message}" in done.stderr


@pytest.mark.parametrize("threads", [1, 2])
def test_limit_sets_every_loaded_blas(threads):
    assert set(jaxfsi.blas.counts().values()) == {1}
    try:
        jaxfsi.blas.limit(threads)
        assert set(jaxfsi.blas.counts().values()) == {threads}
    finally:
        jaxfsi.blas.limit(1)
