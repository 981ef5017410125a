"""Test-suite-wide settings.

The suite runs on 2 cores with two xdist workers (README's test command); a multithreaded BLAS or
torch in each worker oversubscribes the cores and can slow small linear solves by orders of
magnitude. Each worker therefore uses one thread, unless the caller set the variables itself.
"""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
