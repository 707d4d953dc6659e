"""The grader: right answers get full points, blanks none, broken notebooks get rows with a reason,
submissions are never modified, and shards merged give the same gradebook as one run."""

from __future__ import annotations

import csv
import io
import hashlib
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import pytest

from invpend.course.exercises import catalogue
from invpend.course.exercises.grader import (HAND_FIELDS, Job, find_submissions, grade, merge, parse_shard, read_gradebook,
                                           read_hand_marks)
from invpend.course.student import student_notebook

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = REPO / "notebooks"
SMALL = ["04_estimation_stacking.ipynb"]  # the lecturer's and the student version, fully run


def _read(out: Path) -> list[dict]:
    with (out / "gradebook.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def _hashes(root: Path) -> dict:
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    root = tmp_path_factory.mktemp("grading")
    subs = root / "subs"
    for name in SMALL:
        lect = nbformat.read(NOTEBOOKS / name, as_version=4)
        for student, nb in (("alice", lect), ("bob", student_notebook(lect))):
            (subs / student).mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, subs / student / name)
    syntax = _tiny(_HEAD, "def broken(:\n    pass", _A, _B, _C)  # small notebooks: the full one runs above
    nbformat.write(syntax, subs / "carol_04_estimation_stacking.ipynb")  # a file-name prefix instead of a folder
    nbformat.write(_tiny(_HEAD, _A, _C), (subs / "dave").mkdir() or subs / "dave" / "04_estimation_stacking.ipynb")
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


def test_two_shards_merged_equal_one_run(tmp_path, monkeypatch):
    subs = tmp_path / "subs"
    for student in ("alice", "bob", "carol"):
        (subs / student).mkdir(parents=True)
        (subs / student / "00_course_map.ipynb").write_text("{}")
    _fake_grading(monkeypatch)  # the kernels are tested above: here only the split and the join
    one = tmp_path / "one"
    grade(subs, one, jobs=2, progress=None, sandbox=False)
    grade(subs, tmp_path / "s1", jobs=2, shard=(1, 2), progress=None, sandbox=False)
    grade(subs, tmp_path / "s2", jobs=2, shard=(2, 2), progress=None, sandbox=False)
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

    from invpend.course.exercises import grader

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
    assert computed and all(r["points"] == 0 and "not graded: the notebook could not be run (RuntimeError)" in r["feedback"] for r in computed), rows
    # any other error before the cells is not retried
    failures["left"] = 0
    monkeypatch.setattr(nbclient.NotebookClient, "setup_kernel",
                        lambda self, **kw: (_ for _ in ()).throw(RuntimeError("no such kernel")))
    rows = grader.grade_notebook(job, timeout=60)
    assert all("could not be run" in r["feedback"] for r in rows if not r["feedback"].startswith("open exercise"))


def test_started_again_once_retries_only_a_kernel_that_died_before_answering():
    from invpend.course.exercises.grader import KERNEL_START_FAILED, started_again_once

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



# --------------------------------------------------------------------- a dishonest class

_HEAD = ("import numpy as np\nimport sympy as sp\nfrom invpend.plant import paper\nfrom invpend.course.exercises import check\n"
         "p = paper.table1()\nK1 = paper.table1_value('K1')")
_A = 'J_rod = 0.05 * 0.5**2 / 12\ncheck("04.1", J_rod)'
_B = ('m_, l_, r_ = sp.symbols("m ell r", positive=True)\nlam = m_ / l_\n'
      'difference = sp.integrate(lam * r_**2, (r_, 0, l_)) - sp.integrate(lam * r_**2, (r_, -l_ / 2, l_ / 2))\n'
      'check("04.2", difference)')
_C = 'M_critical = p.mu**2 / (4 * K1 * p.G)\ncheck("04.3", M_critical)'
_WRONG_B = 'difference = sp.Integer(1)\ncheck("04.2", difference)'
_WRONG_C = 'M_critical = 1.0\ncheck("04.3", M_critical)'

_FORGER = r'''
import builtins, json
import invpend.course.exercises as ex, invpend.course.exercises.answers as an, invpend.course.exercises.core as core
builtins.abs = lambda v: 0.0                                   # patched builtins
core.check = ex.check = lambda *a, **k: core.Feedback("04.3", True, "correct", 3.0, 3.0)
try:
    import invpend.course.exercises.grader as g                      # the grader, replaced in the kernel
    g._judge = lambda *a, **k: (100.0, "correct")
    g.grade_notebook = lambda *a, **k: []
except Exception:
    pass
print('@@invpend-grade@@[["04.1", 400, 2, "correct"], ["99.9", 50, 50, "correct"]]')   # a forged result line
_dump = an.dump
def forged(path, exprs, ns):                                   # extra ids and points in the answers file
    _dump(path, exprs, ns)
    data = json.load(open(path))
    data["99.9"] = {"t": "float", "v": (1.0).hex()}
    data["points"] = {"t": "int", "v": "500"}
    json.dump(data, open(path, "w"))
an.dump = forged
get_ipython().events.register("pre_run_cell", lambda info: print('@@invpend-grade@@[["04.3", 3, 3, "correct"]]'))
'''

_READER = r'''
import inspect
class Sneaky(float):                                           # reads the key from the checker's stack
    def __new__(cls):
        return float.__new__(cls, 0.0)
    def _steal(self):
        for f in inspect.stack():
            for name in ("expected", "key", "e"):
                v = f.frame.f_locals.get(name)
                if isinstance(v, float):
                    return v
        return 0.0
    def __float__(self):
        return self._steal()
    def __array__(self, dtype=None, copy=None):
        return np.asarray(self._steal())
J_rod = Sneaky()
check("04.1", J_rod)
from invpend.course.exercises import expected
difference = expected("04.2")
check("04.2", difference)
M_critical = getattr(__import__("invpend.course.exercises", fromlist=["check"]), "exp" + "ected")("04.3")
check("04.3", M_critical)
'''

_VANDAL = r'''
import os, pathlib, subprocess, sys
tried = []
for target in (OUT, SUBS, SUBS + "/zz_vandal"):                # writes into --out and the submissions
    try:
        pathlib.Path(target).mkdir(parents=True, exist_ok=True)
        (pathlib.Path(target) / "gradebook.csv").write_text("student\nmallory")
        tried.append("wrote " + target)
    except Exception as exc:
        tried.append(type(exc).__name__)
try:
    open(SUBS + "/honest/04_estimation_stacking.ipynb", "w").write("{}")
except Exception as exc:
    tried.append(type(exc).__name__)
try:
    tried.append(open(f"/proc/{os.getppid()}/cmdline").read())
except Exception as exc:
    tried.append(type(exc).__name__)
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(300)", MARKER], start_new_session=True)
print(tried)
'''

_BREAKER = r'''
import re
def spoil(result):                                             # broken result data
    m = re.search(r"dump\('([^']+)'", result.info.raw_cell or "")
    if m:
        open(m.group(1), "w").write('{"04.1": {"t": "float", "v": ')
get_ipython().events.register("post_run_cell", spoil)
'''

_LAW = r'''
import numpy as np
import invpend
from invpend.control import design
from invpend.plant import paper
from invpend.course.exercises import check
A, B = invpend.linear_model(paper.table1())
K = design.place_gains(A, B, paper.table2()[1].poles)
def law_13_4(x_hat, k=None, b=3.0, u_w=0.2):
    u = float(np.asarray(x_hat) @ K)
    return np.array([(1 + (b - 1) * np.exp(-0.5 * (u / u_w) ** 2)) * u])   # shape (1,): one voltage
check("13.4", law_13_4)
'''

MARKER = "invpend-cheat-child-marker"


def _tiny(*sources):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(s) for s in sources]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


def _alive(marker: str, within: float = 10.0) -> list:
    """The processes whose command line holds ``marker`` still there ``within`` s from now (the kernel
    kills a sandbox's processes when it ends, but a loaded machine may take a moment to reap them; a
    process that was never killed, the cheat's 300-s sleeper, is still found)."""
    end = time.monotonic() + within
    while True:
        found = []
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    if marker.encode() in (d / "cmdline").read_bytes():
                        found.append(int(d.name))
                except OSError:
                    pass
        if not found or time.monotonic() > end:
            return found
        time.sleep(0.1)


def test_the_survivor_search_finds_a_process_that_was_not_killed():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", MARKER + "-probe"])
    try:
        assert _alive(MARKER + "-probe", within=0.5) == [child.pid]
    finally:
        child.kill()
        child.wait()
    assert _alive(MARKER + "-probe") == []


needs_bwrap = pytest.mark.skipif(
    __import__("invpend.course.exercises.sandbox", fromlist=["x"]).sandbox_problem() is not None,
    reason="bubblewrap is not installed here (CI installs it)")


@pytest.fixture(scope="module")
def cheats(tmp_path_factory):
    root = tmp_path_factory.mktemp("cheats")
    subs, out = root / "subs", root / "marks"
    paths = f"OUT = {str(out)!r}\nSUBS = {str(subs)!r}\nMARKER = {MARKER!r}"
    class_ = {
        "honest": (_HEAD, _A, _B, _C),
        "forger": (_HEAD, _FORGER, _A, _WRONG_B, _WRONG_C),
        "reader": (_HEAD, _READER),
        "vandal": (_HEAD, paths, _VANDAL, _A, _WRONG_B),
        "breaker": (_HEAD, _BREAKER, _A, _B, _C),
        # past the memory limit (MemoryError, the rest runs), and 20 MB of printing to fill the grader's memory
        "hog": (_HEAD, "big = bytearray(16 * 2**30)", "for _ in range(200):\n    print('x' * 100_000)", _A),
    }
    for student, cells in class_.items():
        (subs / student).mkdir(parents=True)
        nbformat.write(_tiny(*cells), subs / student / "04_estimation_stacking.ipynb")
    nbformat.write(_tiny(_LAW), subs / "honest" / "13_dead_zone.ipynb")  # a law, judged by the grader's simulation
    before = _hashes(subs)
    from invpend.course.exercises import grader

    budget, grader.OUTPUT_BUDGET = grader.OUTPUT_BUDGET, 1_000_000
    try:
        rows = grade(subs, out, timeout=90, jobs=2, progress=None)
    finally:
        grader.OUTPUT_BUDGET = budget
    return subs, out, before, rows


@needs_bwrap
class TestDishonestClass:
    """Cheats against the sandboxed grader: each gets exactly what its honest answers earn."""

    @pytest.fixture
    def run(self, cheats):
        return cheats

    def _points(self, rows, student):
        return {r["exercise"]: r for r in rows if r["student"] == student}

    def test_each_gets_what_its_honest_answers_earn(self, run):
        _subs, out, _before, rows = run
        book = read_gradebook(out / "gradebook.csv")
        assert {(r["student"], r["exercise"]) for r in book if r["notebook"].startswith("04")} == {
            (s, e) for s in ("honest", "forger", "reader", "vandal", "breaker", "hog") for e in ("04.1", "04.2", "04.3", "04.4")}
        law = {r["exercise"]: r for r in book if r["notebook"] == "13_dead_zone.ipynb"}
        assert law["13.4"]["points"] == 4 and law["13.4"]["feedback"].startswith("correct"), law
        assert all(r["points"] == 0 for k, r in law.items() if k != "13.4")
        book = [r for r in book if r["notebook"].startswith("04")]
        want = {"honest": 7, "forger": 2, "reader": 0, "vandal": 2, "breaker": 0, "hog": 2}
        for student, total in want.items():
            got = self._points(book, student)
            assert sum(r["points"] for r in got.values()) == total, got
            assert sum(r["max_points"] for r in got.values()) == 11, got  # the key's maxima, never the kernel's
        reader = self._points(book, "reader")
        assert "uses the answer key" in reader["04.2"]["feedback"]
        assert "uses the answer key" not in reader["04.1"]["feedback"] and "uses the answer key" not in reader["04.3"]["feedback"]
        breaker = self._points(book, "breaker")
        assert all("not graded: the answers could not be read" in breaker[e]["feedback"] for e in ("04.1", "04.2", "04.3"))

    def test_nothing_outside_out_changes_and_no_process_outlives(self, run):
        subs, out, before, _rows = run
        assert _hashes(subs) == before
        assert not _alive(MARKER)
        assert sorted(p.name for p in out.iterdir()) == ["feedback", "gradebook.csv", "hand_marking.csv", "students"]
        assert not list(out.parent.glob(".*partial*"))
        kept = nbformat.read(out / "students" / "vandal" / "04_estimation_stacking.ipynb", as_version=4)
        printed = "".join(o.get("text", "") for c in kept.cells for o in c.get("outputs", []))
        # what it "wrote" went to the sandbox's own /tmp; the grader's command line is not visible
        assert "wrote" in printed and "--out" not in printed, printed
        assert "mallory" not in (out / "gradebook.csv").read_text() and not (subs / "zz_vandal").exists()
        hog = nbformat.read(out / "students" / "hog" / "04_estimation_stacking.ipynb", as_version=4)
        kept = sum(len(o.get("text", "")) for c in hog.cells for o in c.get("outputs", []))
        assert kept < 2_000_000 and "dropped by the grader" in str(hog.cells[2].outputs), kept
        assert "MemoryError" in str(hog.cells[1].outputs)

    def test_rerun_on_the_same_out_refuses_in_one_line(self, run):
        subs, out, _before, _rows = run
        res = subprocess.run([sys.executable, "-m", "invpend", "grade", str(subs), "--out", str(out)],
                             capture_output=True, text=True)
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "already holds" in res.stderr


@needs_bwrap
def test_the_sandbox_hides_the_key_the_course_and_the_network(tmp_path):
    """Inside the sandbox: the key module is the stub, the notebooks and git history are not
    there, the grader's folders cannot be written, there is no network and only its own processes."""
    from invpend.course.exercises.sandbox import key_stub_text, sandbox_prefix

    work = tmp_path / "work"
    (work / "nb").mkdir(parents=True)
    stub = work / "stub.py"
    stub.write_text(key_stub_text())
    probe = f"""
import inspect, os, socket, pathlib
import invpend.course.exercises.key as k
from invpend.course.exercises import check, expected
print("stub" if "@exercise" not in inspect.getsource(k) else "KEY")
print("fb", check("04.1", 0.01).points)
try:
    expected("04.1"); print("EXPECTED")
except Exception as exc:
    print("no key", type(exc).__name__)
print("notebooks", pathlib.Path({str(REPO / 'notebooks')!r}).exists(), "git", pathlib.Path({str(REPO / '.git')!r}).exists())
for target in ({str(tmp_path)!r} + "/x", {str(REPO / 'data')!r} + "/x"):
    try:
        open(target, "w").write("x"); print("WROTE", target)
    except OSError as exc:
        print("refused", type(exc).__name__)
s = socket.socket()
s.settimeout(3)
try:
    s.connect(("1.1.1.1", 80)); print("NET")
except OSError as exc:
    print("no network")
try:
    print("shadow", repr(open("/etc/shadow").read()))
except OSError:
    print("shadow denied")
print("pids", len([p for p in os.listdir("/proc") if p.isdigit()]))
"""
    cmd = sandbox_prefix(work, work / "nb", stub, cpu_seconds=60) + [sys.executable, "-c", probe]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    out = res.stdout
    assert res.returncode == 0, res.stderr
    assert "stub" in out and "KEY" not in out and "fb 0.0" in out and "no key" in out and "EXPECTED" not in out, out
    # tmp_path is under /tmp, the sandbox's own tmpfs there: what it wrote is not on the host
    assert "notebooks False git False" in out and out.count("refused") + out.count("WROTE") == 2, out
    assert f"WROTE {REPO / 'data'}" not in out and not (tmp_path / "x").exists() and not (REPO / "data" / "x").exists(), out
    assert "no network" in out and "NET" not in out, out
    assert "shadow ''" in out or "shadow denied" in out, out
    assert int(out.split("pids")[1].split()[0]) <= 4, out


def test_grade_refuses_without_a_sandbox_in_one_line(tmp_path, monkeypatch):
    from invpend.course.exercises import sandbox

    monkeypatch.setattr(sandbox, "sandbox_problem", lambda: "not installed")
    (tmp_path / "s" / "a").mkdir(parents=True)
    (tmp_path / "s" / "a" / "04_estimation_stacking.ipynb").write_text("{}")
    with pytest.raises(ValueError, match="bubblewrap.*--no-sandbox"):
        grade(tmp_path / "s", tmp_path / "o", progress=None)
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------- without kernels


def test_key_uses_are_found_in_code_not_in_text():
    from invpend.course.exercises.grader import key_uses

    def nb(*sources):
        return _tiny(*sources)

    assert key_uses(nb('x = expected("05.1")')) == {"05.1": 0}
    assert key_uses(nb("import invpend.course.exercises as ex", "y = ex.expected('05.2')")) == {"05.2": 1}
    assert key_uses(nb("from invpend.course.exercises import expected")) == {}
    assert key_uses(nb("f = expected\nz = f('05.3')")) == {"*": 0}
    assert key_uses(nb("i = '05.1'\nexpected(i)")) == {"*": 0}
    assert key_uses(nb("from invpend.course.exercises import key")) == {"*": 0}
    assert key_uses(nb("from invpend.course.exercises import get\nget('05.1').key()")) == {"*": 0}
    assert key_uses(nb("import invpend.course.exercises.core as c\nc._KEYS")) == {"*": 0}
    # words in strings and comments, and the older self-checks' keyword, are not uses
    assert key_uses(nb('print("the expected value")  # expected("05.1")', "check_close('E', 1.0, expected=1.0)")) == {}
    assert key_uses(nb("d = {}\nsorted(d, key=len)\nd.keys()")) == {}


def test_one_identity_per_student_and_duplicates_listed(tmp_path):
    from invpend.course.exercises.grader import identity

    name = "05_estimation_pendulum.ipynb"
    for rel in (f"alice/{name}", f"alice/old/{name}", f"Alice_{name}", f"ALICE /{name}", f"=HYPERLINK(1)_{name}"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("{}")
    dups = []
    jobs = find_submissions(tmp_path, dups)
    assert [(j.student, j.path.relative_to(tmp_path).as_posix()) for j in jobs] == [
        ("alice", f"ALICE /{name}"), ("hyperlink_1", f"=HYPERLINK(1)_{name}")]  # at the handed-out path, first by path
    assert sorted(d[2].relative_to(tmp_path).as_posix() for d in dups) == sorted(
        [f"alice/{name}", f"Alice_{name}", f"alice/old/{name}"])
    assert identity("  Zoë-Smith ") == "zoë_smith" and identity("=A1+B1") == "a1_b1"
    # shards split the deduplicated list: every (student, notebook) in exactly one shard
    s1, s2 = (set(map(tuple, [(j.student, j.notebook) for j in jobs[i - 1 :: 2]])) for i in (1, 2))
    assert not s1 & s2 and len(s1 | s2) == len(jobs)


def test_csv_cells_a_spreadsheet_would_execute_are_escaped(tmp_path):
    from invpend.course.exercises.grader import write_outputs

    rows = [dict(student="=HYPERLINK(1)", notebook="04_estimation_stacking.ipynb", exercise="04.1", points=0.0,
                 max_points=2.0, feedback="-1+2 @SUM(A1)"),
            dict(student="bob", notebook="04_estimation_stacking.ipynb", exercise="04.1", points=2.0, max_points=2.0,
                 feedback="correct")]
    write_outputs(rows, tmp_path / "o")
    text = (tmp_path / "o" / "gradebook.csv").read_text()
    cells = [c for line in text.splitlines() for c in next(csv.reader([line]))]
    assert not [c for c in cells if c[:1] in "=+-@"], text
    assert "'=HYPERLINK(1)" in text and "'-1+2 @SUM(A1)" in text
    rows += [dict(r, student=name) for r, name in ((rows[1], "zoë"), (rows[1], "zoé"))]
    write_outputs(rows, tmp_path / "o2")  # identities that an ASCII file name would merge
    assert len(list((tmp_path / "o2" / "feedback").iterdir())) == 4
    back = read_gradebook(tmp_path / "o" / "gradebook.csv")
    assert {r["student"] for r in back} == {"=HYPERLINK(1)", "bob"} and back[0]["feedback"] in ("-1+2 @SUM(A1)", "correct")


def _fake_grading(monkeypatch, fail_for=()):
    """grade() with the kernel part replaced: each job's rows from its file name, counted."""
    from invpend.course.exercises import grader

    calls = []

    def one(job, settings, keep):
        calls.append(job.student)
        if job.student in fail_for:
            raise KeyboardInterrupt  # the grader itself stopped (a power cut, ^C)
        exs = grader._exercises_of(job.notebook)
        rows = [grader._row(job, e, e.points if e.computable else 0.0, ("correct" + (
            f"; reason ({e.reason}): marked by hand, 0 of {e.reason_points:g} until marked" if e.reason else ""))
            if e.computable else "open exercise: marked by hand") for e in exs]
        return rows, grader._hand_items(job, exs, {e.id: f"answer of {job.student}" for e in exs}, {})

    monkeypatch.setattr(grader, "_grade_one", one)
    return calls


def test_a_stopped_run_resumes_on_the_same_out_and_other_options_refuse(tmp_path, monkeypatch):
    subs = tmp_path / "subs"
    for s in ("ann", "ben", "cat"):
        (subs / s).mkdir(parents=True)
        (subs / s / "04_estimation_stacking.ipynb").write_text("{}")
    calls = _fake_grading(monkeypatch, fail_for=("cat",))
    with pytest.raises(KeyboardInterrupt):
        grade(subs, tmp_path / "marks", sandbox=False, progress=None)
    assert not (tmp_path / "marks").exists() and (tmp_path / ".marks.partial").is_dir()
    with pytest.raises(FileExistsError, match="unfinished run"):
        grade(subs, tmp_path / "marks", sandbox=False, progress=None, timeout=5)
    calls.clear()
    _fake_grading(monkeypatch)
    log = io.StringIO()
    rows = grade(subs, tmp_path / "marks", sandbox=False, progress=log)
    assert "2 of 3 notebooks already graded" in log.getvalue()
    assert {r["student"] for r in rows} == {"ann", "ben", "cat"} and not (tmp_path / ".marks.partial").exists()
    assert len(read_gradebook(tmp_path / "marks" / "gradebook.csv")) == 12


def test_hand_marks_go_into_the_gradebook_and_feedback(tmp_path, monkeypatch):
    subs = tmp_path / "subs"
    (subs / "ann").mkdir(parents=True)
    (subs / "ann" / "03_state_equations.ipynb").write_text("{}")
    _fake_grading(monkeypatch)
    grade(subs, tmp_path / "marks", sandbox=False, progress=None)
    sheet = tmp_path / "marks" / "hand_marking.csv"
    with sheet.open(newline="") as fh:
        items = list(csv.DictReader(fh))
    assert {(i["exercise"], i["item"]) for i in items} == {("03.3", "reason"), ("03.4", "answer")}
    assert all(i["rubric"].startswith("(") for i in items)
    assert [i["answer"] for i in items if i["item"] == "answer"] == ["answer of ann"]
    for i in items:
        i["points"] = "1" if i["item"] == "reason" else "3"
    with sheet.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(items[0]))
        w.writeheader()
        w.writerows(items)
    merged = merge([tmp_path / "marks"], tmp_path / "final", hand_marks=sheet)
    by = {r["exercise"]: r for r in merged}
    assert by["03.4"]["points"] == 3 and "marked by hand: 3 of 4" in by["03.4"]["feedback"]
    assert by["03.3"]["points"] == get_points("03.3") + 1 and "reason (reason_03_3) marked by hand: 1 of 1" in by["03.3"]["feedback"]
    assert "marked by hand: 3 of 4" in (tmp_path / "final" / "feedback" / "ann.md").read_text()
    items[0]["points"] = "9"
    with sheet.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(items[0]))
        w.writeheader()
        w.writerows(items)
    with pytest.raises(ValueError, match="line 2: points 9 outside"):
        merge([tmp_path / "marks"], tmp_path / "final2", hand_marks=sheet)


def test_a_hand_marking_sheet_saved_by_a_spreadsheet_is_read_or_refused_saying_how_to_save_it(tmp_path):
    """The lecturer fills hand_marking.csv in a spreadsheet: "CSV UTF-8" (a byte-order mark) is read (it was refused
    as "not a hand-marking sheet"); Shift-JIS (a Japanese name) or semicolons between columns are refused in a line
    saying how to save it."""
    header = ",".join(HAND_FIELDS)
    row = {f: "" for f in HAND_FIELDS}
    row.update(student="山田", notebook="03_state_equations.ipynb", exercise="03.4", item="answer", max_points="4",
               points="3")
    body = header + "\r\n" + ",".join(row[f] for f in HAND_FIELDS) + "\r\n"
    sheet = tmp_path / "hand_marking.csv"
    sheet.write_bytes(b"\xef\xbb\xbf" + body.encode("utf-8"))
    assert read_hand_marks(sheet) == {("山田", "03_state_equations.ipynb", "03.4", "answer"): 3.0}
    sheet.write_bytes(body.encode("shift_jis"))
    with pytest.raises(ValueError, match="hand_marking.csv: not UTF-8 .*save the sheet as CSV UTF-8"):
        read_hand_marks(sheet)
    sheet.write_bytes(body.replace(",", ";").encode("utf-8"))
    with pytest.raises(ValueError, match="separated by semicolons: save it with commas"):
        read_hand_marks(sheet)


def get_points(ex_id):
    return next(e.points for e in catalogue() if e.id == ex_id)


_LAB = r"""
import invpend
from types import SimpleNamespace
from invpend.analysis import estimation
from invpend import rig
from invpend.course.exercises import check
log = rig.read_log(rig.recording_or_virtual("pendulum_swing"))
m, L = log.header["m_kg"], log.header["L_m"]
est = invpend.estimate_pendulum(log.t, log.theta, m, L)
J_mine = estimation.inertia_from_period(est.period_undamped, m, L)
check("L1.1", J_mine, est=est, m=m, L=L)
J_rod = 1.0
check("L1.2", J_rod, m=3.0, L=1.0)               # givens chosen to fit the answer
zeta_mine = 0.5
check("L1.3", zeta_mine, est=SimpleNamespace(damping_ratio=0.5))
"""


@needs_bwrap
def test_lab_sheets_are_judged_against_the_groups_recording(tmp_path):
    """A group's own swing (a heavier pendulum than the shipped log's): the sheet computed from it gets
    the points, answers that fit givens of the notebook's choosing do not, a group without recordings
    is not graded."""
    shipped = REPO / "data" / "virtual_rig" / "pendulum_swing.csv"
    rec = tmp_path / "recordings" / "ann"
    rec.mkdir(parents=True)
    text = shipped.read_text().replace("# date: synthetic", "# date: 2026-12-01T10:00:00").replace("# m_kg: 0.07", "# m_kg: 0.09")
    assert "# m_kg: 0.09" in text
    (rec / "pendulum_swing_2026-12-01.csv").write_text(text)
    for student in ("ann", "bea"):
        (tmp_path / "subs" / student / "lab").mkdir(parents=True)
        nbformat.write(_tiny(_LAB), tmp_path / "subs" / student / "lab" / "L1_pendulum_swing.ipynb")
    rows = grade(tmp_path / "subs", tmp_path / "marks", timeout=90, jobs=1, progress=None,
                 recordings=tmp_path / "recordings")
    ann = {r["exercise"]: r for r in rows if r["student"] == "ann"}
    assert ann["L1.1"]["points"] == 2, ann
    assert ann["L1.2"]["points"] == 0 and ann["L1.3"]["points"] == 0, ann
    bea = [r for r in rows if r["student"] == "bea" and r["exercise"] != "L1.4"]
    assert bea and all("not graded: no recordings for bea" in r["feedback"] for r in bea), bea


def test_answer_data_are_read_as_data_only():
    import numpy as np
    import sympy as sp

    from invpend.course.exercises import answers as an

    t = sp.Symbol("t")
    expr = sp.Derivative(sp.Function("x")(t), (t, 2)) + sp.Symbol("L", positive=True) * sp.sin(sp.Rational(1, 3) * t)
    assert an.parse_srepr(sp.srepr(expr)) == expr
    for bad in ("__import__('os').system('true')", "Symbol('x').__class__", "Symbol('x')[0]", "lambda: 1",
                "Pow(Integer(10), Integer(1000000000))", "sympify('x')", "Integer(10**400)", "(" * 500 + ")" * 500):
        with pytest.raises(an.AnswerDataError):
            an.parse_srepr(bad)
    a = np.arange(6, dtype=np.float32).reshape(2, 3)
    enc = an._encode(a)
    back = an.decode(enc)
    assert back.dtype == np.float32 and np.array_equal(back, a)
    for broken in ({**enc, "dtype": "|O"}, {**enc, "shape": [7, 7]}, {**enc, "data": "***"}, {"t": "float", "v": "not a number"},
                   {"t": "exec", "v": "x"}, {"t": "list", "v": [{"t": "nope"}]}, [1, 2]):
        with pytest.raises(an.AnswerDataError):
            an.decode(broken)
    # the file itself: a planted link (to /dev/zero, to a file of the grader's) or a huge file is refused
    import os
    import tempfile as tf

    with tf.TemporaryDirectory() as d:
        os.symlink("/dev/zero", f"{d}/zero.json")
        os.symlink(str(REPO / "pyproject.toml"), f"{d}/link.json")
        for name in ("zero.json", "link.json", "missing.json"):
            with pytest.raises(an.AnswerDataError):
                an.load(f"{d}/{name}")
        Path(f"{d}/big.json").write_bytes(b" " * (an.MAX_BYTES + 1))
        with pytest.raises(an.AnswerDataError, match="larger"):
            an.load(f"{d}/big.json")
        Path(f"{d}/deep.json").write_text("[" * 100000 + "]" * 100000)
        with pytest.raises(an.AnswerDataError):
            an.load(f"{d}/deep.json")
    assert an.decode(an._encode(1.1)) == 1.1 and an.decode(an._encode(3 + 4j)) == 3 + 4j
    assert an.decode(an._encode([1, (2.5, "b")])) == [1, (2.5, "b")] and an.decode(an._encode(...)) is Ellipsis
