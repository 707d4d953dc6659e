"""The grader: right answers get full points, blanks none, broken notebooks get rows with a reason,
submissions are never modified, and shards merged give the same gradebook as one run."""

from __future__ import annotations

import csv
import hashlib
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from invpend.exercises import catalogue
from invpend.exercises.grader import Job, find_submissions, grade, merge, parse_shard
from invpend.student import student_notebook

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = REPO / "notebooks"
SMALL = ["00_course_map.ipynb", "04_estimation_stacking.ipynb"]


def _read(out: Path) -> list[dict]:
    with (out / "gradebook.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def _hashes(root: Path) -> dict:
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()}


def _without(nb, ex_id):
    nb = nbformat.from_dict(nb)
    nb.cells = [c for c in nb.cells if f'check("{ex_id}"' not in c.source]
    return nb


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    root = tmp_path_factory.mktemp("grading")
    subs = root / "subs"
    for name in SMALL:
        lect = nbformat.read(NOTEBOOKS / name, as_version=4)
        for student, nb in (("alice", lect), ("bob", student_notebook(lect))):
            (subs / student).mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, subs / student / name)
    lect04 = nbformat.read(NOTEBOOKS / "04_estimation_stacking.ipynb", as_version=4)
    syntax = nbformat.from_dict(lect04)
    syntax.cells.insert(2, nbformat.v4.new_code_cell("def broken(:\n    pass"))
    nbformat.write(syntax, subs / "carol_04_estimation_stacking.ipynb")  # a file-name prefix instead of a folder
    nbformat.write(_without(lect04, "04.2"), (subs / "dave").mkdir() or subs / "dave" / "04_estimation_stacking.ipynb")
    before = _hashes(subs)
    out = root / "all"
    rows = grade(subs, out, timeout=150, jobs=2, progress=None)
    return subs, before, out, rows


def _rows_of(rows, student, notebook):
    return {r["exercise"]: r for r in rows if r["student"] == student and r["notebook"] == notebook}


def test_lecturer_version_gets_full_points_and_student_version_none(graded):
    _subs, _before, out, rows = graded
    assert _read(out)[0].keys() == {"student", "notebook", "exercise", "points", "max_points", "feedback"}
    for name in SMALL:
        exs = [e for e in catalogue() if e.notebook == name]
        a, b = _rows_of(rows, "alice", name), _rows_of(rows, "bob", name)
        assert set(a) == set(b) == {e.id for e in exs}
        for e in exs:
            if e.computable:
                assert a[e.id]["points"] == e.points, a[e.id]
                assert b[e.id]["points"] == 0 and "not answered yet" in b[e.id]["feedback"], b[e.id]
            else:
                assert a[e.id]["points"] == 0 and "marked by hand" in a[e.id]["feedback"]
    fb = (out / "feedback" / "bob.md").read_text()
    assert "not answered yet" in fb and "04.2" in fb


def test_an_endless_loop_times_out_with_its_rows(tmp_path):
    loop = nbformat.read(NOTEBOOKS / "00_course_map.ipynb", as_version=4)
    loop.cells.insert(3, nbformat.v4.new_code_cell("while True:\n    pass"))
    (tmp_path / "s" / "eve").mkdir(parents=True)
    nbformat.write(loop, tmp_path / "s" / "eve" / "00_course_map.ipynb")
    rows = grade(tmp_path / "s", tmp_path / "o", timeout=5, progress=None)
    assert {r["exercise"] for r in rows} == {e.id for e in catalogue() if e.notebook == "00_course_map.ipynb"}
    assert all("timed out" in r["feedback"] for r in rows if r["exercise"] == "00.2")
    assert all(r["points"] == 0 for r in rows)


def test_broken_notebooks_get_rows_with_the_reason(graded):
    _subs, _before, _out, rows = graded
    syntax = _rows_of(rows, "carol", "04_estimation_stacking.ipynb")
    assert syntax["04.2"]["points"] == 2  # one broken cell does not cost the rest
    assert all(r["points"] == 0 for r in _rows_of(rows, "dave", "04_estimation_stacking.ipynb").values() if r["exercise"] == "04.2")
    missing = _rows_of(rows, "dave", "04_estimation_stacking.ipynb")["04.2"]
    assert "exercise cell missing" in missing["feedback"]
    assert _rows_of(rows, "dave", "04_estimation_stacking.ipynb")["04.1"]["points"] == 2


def test_submissions_are_never_modified(graded):
    subs, before, _out, _rows = graded
    assert _hashes(subs) == before


def test_two_shards_merged_equal_one_run(tmp_path):
    subs = tmp_path / "subs"
    lect = nbformat.read(NOTEBOOKS / "00_course_map.ipynb", as_version=4)
    for student, nb in (("alice", lect), ("bob", student_notebook(lect)), ("carol", lect)):
        (subs / student).mkdir(parents=True)
        nbformat.write(nb, subs / student / "00_course_map.ipynb")
    one = tmp_path / "one"
    grade(subs, one, timeout=150, jobs=2, progress=None)
    grade(subs, tmp_path / "s1", timeout=150, jobs=2, shard=(1, 2), progress=None)
    grade(subs, tmp_path / "s2", timeout=150, jobs=2, shard=(2, 2), progress=None)
    assert _read(tmp_path / "s1") and _read(tmp_path / "s2") and _read(tmp_path / "s1") != _read(tmp_path / "s2")
    merge([tmp_path / "s1", tmp_path / "s2"], tmp_path / "merged")
    assert (tmp_path / "merged" / "gradebook.csv").read_bytes() == (one / "gradebook.csv").read_bytes()
    for f in (one / "feedback").iterdir():
        assert (tmp_path / "merged" / "feedback" / f.name).read_bytes() == f.read_bytes()
    with pytest.raises(ValueError, match="more than one shard"):
        merge([tmp_path / "s1", tmp_path / "s1"], tmp_path / "twice")


def test_finding_submissions_and_bad_arguments(tmp_path):
    (tmp_path / "x" / "lab").mkdir(parents=True)
    (tmp_path / "x" / "lab" / "L1_pendulum_swing.ipynb").write_text("{}")
    (tmp_path / "y-03_state_equations.ipynb").write_text("{}")
    (tmp_path / "notes.ipynb").write_text("{}")
    jobs = find_submissions(tmp_path)
    assert [(j.student, j.notebook) for j in jobs] == [("x", "lab/L1_pendulum_swing.ipynb"), ("y", "03_state_equations.ipynb")]
    with pytest.raises(ValueError, match="SUBMISSIONS"):
        find_submissions(tmp_path / "missing")
    with pytest.raises(ValueError, match="no notebook"):
        find_submissions((tmp_path / "empty").mkdir() or tmp_path / "empty")
    for bad in ("0/2", "3/2", "a/b", "1"):
        with pytest.raises(ValueError, match="--shard"):
            parse_shard(bad)
    assert parse_shard("2/3") == (2, 3)
    with pytest.raises(ValueError, match="--jobs"):
        grade(tmp_path, tmp_path / "o", jobs=0)
    with pytest.raises(ValueError, match="--timeout"):
        grade(tmp_path, tmp_path / "o", timeout=-1)


def test_an_unreadable_notebook_is_a_row(tmp_path):
    (tmp_path / "s" / "zoe").mkdir(parents=True)
    (tmp_path / "s" / "zoe" / "04_estimation_stacking.ipynb").write_text("not json")
    rows = grade(tmp_path / "s", tmp_path / "o", timeout=30, progress=None)
    assert rows and all("could not be read" in r["feedback"] or "marked by hand" in r["feedback"] for r in rows)


def test_cli_refuses_to_overwrite_and_reports_one_line(tmp_path):
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "gradebook.csv").write_text("mine")
    res = subprocess.run([sys.executable, "-m", "invpend", "grade", str(tmp_path), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "already holds a gradebook" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert (tmp_path / "o" / "gradebook.csv").read_text() == "mine"
    res = subprocess.run([sys.executable, "-m", "invpend", "grade", str(tmp_path), "--out", str(tmp_path / "n"), "--shard", "5/2"],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "--shard" in res.stderr


def test_a_kernel_that_dies_before_it_answers_is_started_again_once(monkeypatch):
    """A kernel that cannot bind its ports (taken by another process between their choice and the
    bind) exits before any cell runs: that is retried once, and a second failure is a row."""
    import nbclient

    from invpend.exercises import grader

    original = nbclient.NotebookClient.setup_kernel
    failures = {"left": 1}

    def flaky(self, **kwargs):
        if failures["left"] > 0:
            failures["left"] -= 1
            raise RuntimeError(grader.KERNEL_START_FAILED)
        return original(self, **kwargs)

    monkeypatch.setattr(nbclient.NotebookClient, "setup_kernel", flaky)
    job = Job("ann", "00_course_map.ipynb", NOTEBOOKS / "00_course_map.ipynb")
    rows = grader.grade_notebook(job, timeout=60)
    computed = [r for r in rows if not r["feedback"].startswith("open exercise")]
    assert failures["left"] == 0 and computed and all(r["points"] == r["max_points"] for r in computed), rows
    # failing on both attempts: not graded, with the reason
    failures["left"] = 2
    rows = grader.grade_notebook(job, timeout=60)
    computed = [r for r in rows if not r["feedback"].startswith("open exercise")]
    assert computed and all(r["points"] == 0 and "could not be run: RuntimeError" in r["feedback"] for r in computed), rows
    # any other error before the cells is not retried
    failures["left"] = 0
    monkeypatch.setattr(nbclient.NotebookClient, "setup_kernel",
                        lambda self, **kw: (_ for _ in ()).throw(RuntimeError("no such kernel")))
    rows = grader.grade_notebook(job, timeout=60)
    assert all("could not be run" in r["feedback"] for r in rows if not r["feedback"].startswith("open exercise"))


def test_started_again_once_retries_only_a_kernel_that_died_before_answering():
    from invpend.exercises.grader import KERNEL_START_FAILED, started_again_once

    def flaky(failures, message=KERNEL_START_FAILED):
        calls = []

        def start(x):
            calls.append(x)
            if len(calls) <= failures:
                raise RuntimeError(message)
            return x * 2
        return start, calls

    start, calls = flaky(1)
    assert started_again_once(start)(21) == 42 and calls == [21, 21]
    start, calls = flaky(2)
    with pytest.raises(RuntimeError, match="before replying"):
        started_again_once(start)(1)
    assert len(calls) == 2
    start, calls = flaky(1, "no such kernel")
    with pytest.raises(RuntimeError, match="no such kernel"):
        started_again_once(start)(1)
    assert len(calls) == 1


def test_nbval_kernel_starts_are_started_again_once():
    import nbval.kernel

    assert getattr(nbval.kernel.start_new_kernel, "__wrapped__", None) is not None, "conftest.py did not wrap nbval"

