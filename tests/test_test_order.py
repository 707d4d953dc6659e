"""The suite's own scheduling (conftest.py): the files it sends to the workers first exist, and
they, then the notebooks, then the other test files (each group's files of most tests first) come
in that order."""

from pathlib import Path
from types import SimpleNamespace

import conftest

REPO = Path(__file__).resolve().parent.parent


def test_the_longest_files_exist():
    missing = [f for f in conftest.LONGEST_FILES if not (REPO / f).is_file()]
    assert not missing, f"conftest.LONGEST_FILES names files that do not exist: {missing}"


def test_longest_files_first_then_notebooks_then_the_rest_each_of_most_tests_first():
    ids = ["tests/test_model.py::test_a", "notebooks/01_newton_euler.ipynb::Cell 0", "tests/test_grader.py::test_b",
           "tests/test_site_browser.py::test_c", "tests/test_params.py::test_e", "tests/test_params.py::test_f",
           "tests/test_model.py::test_d", "tests/test_params.py::test_g"]
    items = [SimpleNamespace(nodeid=i) for i in ids]
    conftest.pytest_collection_modifyitems(None, items)
    assert [i.nodeid for i in items] == [ids[k] for k in (3, 2, 1, 4, 5, 7, 0, 6)]
