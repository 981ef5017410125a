"""One OpenBLAS thread for a block of small dense linear algebra (the nonuniform solver)."""

from __future__ import annotations

import contextlib
import ctypes
import glob
import os
from functools import cache


@cache
def _openblas_thread_setters() -> tuple:
    """``openblas_set_num_threads_local`` of the OpenBLAS builds bundled with numpy and scipy."""
    import numpy as _np
    import scipy as _sp

    out = []
    for pkg, sub in ((_np, "numpy.libs"), (_sp, "scipy.libs")):
        for path in glob.glob(os.path.join(os.path.dirname(pkg.__file__), os.pardir, sub, "*openblas*.so*")):
            try:
                fn = ctypes.CDLL(path).openblas_set_num_threads_local
            except (OSError, AttributeError):
                continue
            fn.argtypes, fn.restype = [ctypes.c_int], ctypes.c_int
            out.append(fn)
    return tuple(out)


@contextlib.contextmanager
def single_threaded_blas():
    """Run the block with one OpenBLAS thread in the calling thread (best effort, thread-local).

    The solver's dense linear algebra is small ((K+1)n ≈ 200): multithreaded OpenBLAS gains nothing
    there and, on a loaded machine, its spinning threads make a 200×200 solve hundreds of times
    slower. Uses OpenBLAS's thread-local ``openblas_set_num_threads_local`` (restored on exit); a
    no-op when it is not available.
    """
    setters = _openblas_thread_setters()
    prev = [fn(1) for fn in setters]
    try:
        yield
    finally:
        for fn, p in zip(setters, prev, strict=True):
            fn(p)
