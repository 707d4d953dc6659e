"""pytest setup shared by the unit tests and nbval.

PYTHONHASHSEED is set before any notebook kernel starts, so that anything printed in hash
order is the same in every run (the kernels inherit this environment). OPENBLAS_NUM_THREADS=1
because the course's linear algebra is on 4x4 to 10x10 matrices, where OpenBLAS threads cost far
more than they give (scipy's expm was measured ~70x slower with them on a 2-core machine).
"""

import os

os.environ.setdefault("PYTHONHASHSEED", "0")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def pytest_configure(config):
    # nbval starts one kernel per notebook: the same second try as the grader's and the tests'
    # own kernel starts (a port picked for the kernel can be taken before it binds it)
    try:
        import nbval.kernel
    except ImportError:
        return
    from invpend.exercises.grader import started_again_once

    if not hasattr(nbval.kernel.start_new_kernel, "__wrapped__"):
        nbval.kernel.start_new_kernel = started_again_once(nbval.kernel.start_new_kernel)
