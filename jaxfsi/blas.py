"""The threads of the BLAS/LAPACK library under JAX's dense solves on the CPU.

jaxlib's CPU kernels call SciPy's LAPACK (``scipy.linalg.cython_lapack``, on the OpenBLAS
SciPy ships) for dense factorisations: the solid's Cholesky factors, its coarse space.
OpenBLAS starts one thread per core, which then compete with XLA's own threads and with
any other job on the machine (``benchmarks/blas_threads.py`` measures what that costs
the elastic gate). jaxfsi sets one thread when it is imported (``JAXFSI_BLAS_THREADS``
chooses another count; 0 leaves the library as it is).
"""

import os

import scipy.linalg.cython_lapack  # noqa: F401  (jaxlib loads it at its first solve; now, to be set)
import threadpoolctl

VARIABLE = "JAXFSI_BLAS_THREADS"


def threads_from_environment() -> int | None:
    """The BLAS thread count asked for by ``JAXFSI_BLAS_THREADS`` (default 1; None: 0,
    leave it)."""
    text = os.environ.get(VARIABLE, "1")
    try:
        count = int(text)
    except ValueError:
        raise ValueError(f"{VARIABLE} must be a whole number of threads, got {text!r}") from None
    if count < 0:
        raise ValueError(f"{VARIABLE} must be 0 (leave the library's) or more, got {count}")
    return count or None


def limit(threads: int | None) -> None:
    """Set every loaded BLAS library to ``threads`` threads (None: nothing changed)."""
    if threads is not None:
        threadpoolctl.threadpool_limits(limits=threads, user_api="blas")


def counts() -> dict:
    """The thread count of each loaded BLAS library, by its file name."""
    return {os.path.basename(i["filepath"]): i["num_threads"]
            for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"}
