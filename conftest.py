"""pytest setup shared by the unit tests and nbval.

PYTHONHASHSEED is set before any notebook kernel starts, so that anything printed in hash
order is the same in every run (the kernels inherit this environment). OPENBLAS_NUM_THREADS=1
because the course's linear algebra is on 4x4 to 10x10 matrices, where OpenBLAS threads cost far
more than they give (scipy's expm was measured ~70x slower with them on a 2-core machine).
"""

import collections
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


# The files that take tens of seconds each (a browser, a JupyterLab server or several notebook
# kernels), longest first. pytest-xdist hands whole files to the workers in collection order
# (--no-loadscope-reorder in pyproject.toml): these go first, then the notebooks, then the other
# test files, each group with its files of most tests first (xdist's own order), so that the short
# files come last and both workers finish together instead of one waiting on the other.
LONGEST_FILES = (
    "tests/test_site_browser.py",
    "tests/test_grader.py",
    "tests/test_lab.py",
    "tests/test_lab_browser.py",
    "tests/test_replication.py",
    "tests/test_exercises.py",
    "tests/test_student.py",
)


def pytest_collection_modifyitems(config, items):
    path = lambda item: item.nodeid.split("::", 1)[0]  # noqa: E731
    count = collections.Counter(path(item) for item in items)

    def rank(item) -> tuple[int, int]:
        if path(item) in LONGEST_FILES:
            return 0, LONGEST_FILES.index(path(item))
        return (1 if path(item).startswith("notebooks/") else 2), -count[path(item)]

    items.sort(key=rank)  # stable: the order within a file, and of files of equal rank, is kept
