"""Grading a class's notebooks with the answer key: ``python -m invpend grade``.

Layout of SUBMISSIONS: one sub-folder per student holding the notebooks under the names they
were handed out with (``alice/05_estimation_pendulum.ipynb``, ``alice/lab/L1_pendulum_swing.ipynb``),
or files whose names start with the student's name (``alice_05_estimation_pendulum.ipynb``).

Each notebook is copied into a fresh temporary folder and run top to bottom in a fresh kernel,
cells that raise an error included (as a student's notebook may hold one), under a time limit
for the whole notebook. Then a last cell, added to the copy only, evaluates every exercise of
the notebook in the student's namespace with a freshly loaded answer key. The submissions are
only read. Every (student, notebook, exercise) gets a row of the gradebook: a notebook that
times out, cannot be read, or lacks an exercise's cell gets its rows with the reason; open
exercises and the reasons of choice exercises get 0 points and "marked by hand".

``grade --jobs N`` runs N notebooks at once; ``--shard I/N`` grades the I-th of N
deterministic shards of the (student, notebook) list, and ``grade --merge OUT_1 ... --out DIR``
joins the shards' gradebooks (the feedback files are rebuilt from the joined rows).
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import functools
import json
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

from .core import NOTEBOOKS, catalogue

__all__ = ["Job", "find_submissions", "grade_notebook", "grade", "merge", "write_outputs", "FIELDS"]

FIELDS = ("student", "notebook", "exercise", "points", "max_points", "feedback")
_MARK = "@@invpend-grade@@"
_HAND = "marked by hand"


@dataclasses.dataclass(frozen=True, order=True)
class Job:
    """One notebook of one student."""

    student: str
    notebook: str  # the course name, e.g. "lab/L1_pendulum_swing.ipynb"
    path: Path


def _by_basename() -> dict:
    return {Path(nb).name: nb for nb in NOTEBOOKS.values()}


def find_submissions(root: Path) -> list[Job]:
    """Every graded notebook under ``root``, sorted by (student, notebook).

    Raises ValueError if ``root`` is not a folder or holds no notebook of the course.
    """
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"SUBMISSIONS must be a folder, got {str(root)!r}")
    names = _by_basename()
    jobs = []
    for path in sorted(root.rglob("*.ipynb")):
        rel = path.relative_to(root)
        if ".ipynb_checkpoints" in rel.parts:
            continue
        if len(rel.parts) > 1:  # alice/05_x.ipynb or alice/lab/L1_x.ipynb
            if path.name in names:
                jobs.append(Job(rel.parts[0], names[path.name], path))
            continue
        for base, course in names.items():  # alice_05_x.ipynb
            if path.name.endswith(base) and len(path.name) > len(base):
                student = path.name[: -len(base)].rstrip("_-. ")
                if student:
                    jobs.append(Job(student, course, path))
                break
    if not jobs:
        raise ValueError(f"SUBMISSIONS {str(root)!r} holds no notebook named as the course's (e.g. alice/05_estimation_pendulum.ipynb)")
    return sorted(jobs)


def _exercises_of(notebook: str):
    return [e for e in catalogue() if e.notebook == notebook]


def evaluate_namespace(ns: dict, notebook: str, present: list) -> str:
    """Run inside the student's kernel: every exercise of ``notebook`` against a freshly loaded key.

    ``present`` lists the ids whose exercise cell is in the notebook. Returns a JSON list of
    rows (exercise, points, max_points, feedback).
    """
    import importlib

    from . import checks, core, key

    importlib.reload(checks)
    importlib.reload(core)
    core._REGISTRY.clear()
    importlib.reload(key)
    rows = []
    for ex in [e for e in core.catalogue() if e.notebook == notebook]:
        if not ex.computable:
            rows.append((ex.id, 0.0, ex.max_points, f"open exercise: {_HAND}"))
            continue
        if ex.id not in present:
            rows.append((ex.id, 0.0, ex.max_points, f'exercise cell missing: no cell calls check("{ex.id}", ...)'))
            continue
        try:
            answer = eval(ex.answer, dict(ns))  # noqa: S307 -- the key's own expression, in the student's namespace
        except NameError as exc:
            rows.append((ex.id, 0.0, ex.max_points, f"no answer: {exc}"))
            continue
        except Exception as exc:  # noqa: BLE001
            rows.append((ex.id, 0.0, ex.max_points, f"the answer could not be read: {type(exc).__name__}"))
            continue
        givens = {g: ns[g] for g in ex.givens if g in ns}
        fb = core.check(ex.id, answer, **givens)
        msg = fb.message
        if ex.reason:
            msg += f"; reason ({ex.reason}): {_HAND}, 0 of {ex.reason_points:g} until marked"
        rows.append((ex.id, fb.points, ex.max_points, msg))
    return json.dumps(rows)


def _present_ids(nb) -> list:
    ids = set()
    for cell in nb.cells:
        if cell.get("cell_type") == "code":
            ids.update(re.findall(r"""\bcheck\(\s*["']([^"']+)["']""", cell.get("source", "")))
    return sorted(ids)


def _rows(job: Job, exercises, reason: str) -> list[dict]:
    return [dict(student=job.student, notebook=job.notebook, exercise=e.id, points=0.0, max_points=e.max_points,
                 feedback=(f"open exercise: {_HAND}" if not e.computable else reason)) for e in exercises]


#: jupyter_client's message when a kernel exits before it answers (a port taken under load, most often).
KERNEL_START_FAILED = "Kernel died before replying to kernel_info"


def started_again_once(start):
    """``start`` (a call that starts a kernel) made to try once more when the kernel exits before it
    answers (:data:`KERNEL_START_FAILED`). Its ports are picked free and bound by the kernel later,
    and another process can take one in between; that says nothing of the notebook, so it is not a
    result. Any other error, or a second failure, is raised."""

    @functools.wraps(start)
    def run(*args, **kwargs):
        try:
            return start(*args, **kwargs)
        except RuntimeError as exc:
            if KERNEL_START_FAILED not in str(exc):
                raise
        return start(*args, **kwargs)

    return run


def grade_notebook(job: Job, timeout: float = 120.0, kernel_name: str = "python3") -> list[dict]:
    """Run one submission on a temporary copy and return its gradebook rows (never raises)."""
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellTimeoutError, DeadKernelError

    exercises = _exercises_of(job.notebook)
    try:
        nb = nbformat.read(job.path, as_version=4)
    except Exception as exc:  # noqa: BLE001 -- an unreadable file is a row, not a crash
        return _rows(job, exercises, f"notebook could not be read: {type(exc).__name__}")
    present = _present_ids(nb)
    src = (f"import invpend.exercises.grader as __invpend_grader\n"
           f"print({_MARK!r} + __invpend_grader.evaluate_namespace(globals(), {job.notebook!r}, {present!r}))")
    nb.cells.append(nbformat.v4.new_code_cell(src))
    with tempfile.TemporaryDirectory(prefix="invpend-grade-") as tmp:
        copy = Path(tmp) / job.path.name
        shutil.copyfile(job.path, copy)  # the notebook's own folder for relative paths; never the original
        deadline = time.monotonic() + timeout

        def run():
            client = NotebookClient(nb, timeout=timeout, kernel_name=kernel_name, allow_errors=True,
                                    resources={"metadata": {"path": tmp}})
            with client.setup_kernel():
                for index, cell in enumerate(nb.cells):
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        raise CellTimeoutError("time limit")
                    client.timeout = max(1, int(remaining) + 1) if index < len(nb.cells) - 1 else max(30, int(remaining))
                    client.execute_cell(cell, index)

        try:
            started_again_once(run)()
        except CellTimeoutError:
            return _rows(job, exercises, f"notebook timed out (limit {timeout:g} s): not graded")
        except DeadKernelError:
            return _rows(job, exercises, "the kernel died while running the notebook: not graded")
        except Exception as exc:  # noqa: BLE001
            return _rows(job, exercises, f"notebook could not be run: {type(exc).__name__}")
    text = "".join(o.get("text", "") for o in nb.cells[-1].get("outputs", []) if o.get("output_type") == "stream")
    if _MARK not in text:
        return _rows(job, exercises, "the answers could not be evaluated (the grading cell failed)")
    data = json.loads(text.split(_MARK, 1)[1].strip().splitlines()[0])
    errors = [i for i, c in enumerate(nb.cells[:-1]) if c.cell_type == "code"
              and any(o.get("output_type") == "error" for o in c.get("outputs", []))]
    note = f" [code cell(s) {', '.join(str(i) for i in errors)} raised an error]" if errors else ""
    return [dict(student=job.student, notebook=job.notebook, exercise=i, points=float(pts), max_points=float(mx),
                 feedback=msg + (note if pts == 0 and mx else "")) for i, pts, mx, msg in data]


def _shard(jobs: list, shard: tuple | None) -> list:
    if shard is None:
        return jobs
    i, n = shard
    return jobs[i - 1 :: n]


def parse_shard(text: str) -> tuple:
    """``"I/N"`` -> (I, N) with 1 <= I <= N; ValueError otherwise."""
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text or "")
    if not m or not 1 <= int(m.group(1)) <= int(m.group(2)):
        raise ValueError(f"--shard must be I/N with 1 <= I <= N, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def _check_out(out: Path) -> Path:
    out = Path(out)
    if (out / "gradebook.csv").exists() or (out / "feedback").exists():
        raise FileExistsError(f"--out {str(out)!r} already holds a gradebook: choose a new folder")
    return out


def grade(submissions: Path, out: Path, timeout: float = 120.0, jobs: int = 1, shard: tuple | None = None,
          progress=sys.stderr) -> list[dict]:
    """Grade every notebook under ``submissions``; write the gradebook and feedback into ``out``.

    Returns the gradebook rows. ValueError for bad arguments; FileExistsError if ``out``
    already holds a gradebook.
    """
    if not (isinstance(timeout, (int, float)) and timeout > 0):
        raise ValueError(f"--timeout must be a positive number of seconds, got {timeout!r}")
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"--jobs must be a positive integer, got {jobs!r}")
    out = _check_out(out)
    todo = _shard(find_submissions(submissions), shard)
    rows: list[dict] = []
    start = time.monotonic()
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(grade_notebook, job, timeout): job for job in todo}
        for k, fut in enumerate(concurrent.futures.as_completed(futures), 1):
            job = futures[fut]
            got = fut.result()
            rows.extend(got)
            pts, mx = sum(r["points"] for r in got), sum(r["max_points"] for r in got)
            if progress is not None:
                print(f"[{k}/{len(todo)}] {job.student} {job.notebook}: {pts:g}/{mx:g} points "
                      f"({time.monotonic() - start:.1f} s)", file=progress, flush=True)
    write_outputs(rows, out)
    return _sorted(rows)


def _sorted(rows):
    order = {e.id: k for k, e in enumerate(catalogue())}
    return sorted(rows, key=lambda r: (r["student"], r["notebook"], order.get(r["exercise"], 10**6), r["exercise"]))


def write_outputs(rows: list[dict], out: Path) -> list[Path]:
    """``gradebook.csv`` and ``feedback/<student>.md`` in ``out`` (which must not hold them)."""
    out = _check_out(out)
    rows = _sorted(rows)
    out.mkdir(parents=True, exist_ok=True)
    book = out / "gradebook.csv"
    with book.open("x", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({**r, "points": f"{float(r['points']):g}", "max_points": f"{float(r['max_points']):g}"})
    written = [book]
    (out / "feedback").mkdir()
    for student in sorted({r["student"] for r in rows}):
        mine = [r for r in rows if r["student"] == student]
        lines = [f"# Feedback for {student}", ""]
        total, total_max = sum(float(r["points"]) for r in mine), sum(float(r["max_points"]) for r in mine)
        lines += [f"Computed points: {total:g} of {total_max:g} (open exercises and reasons are marked by hand).", ""]
        for nbname in sorted({r["notebook"] for r in mine}):
            part = [r for r in mine if r["notebook"] == nbname]
            lines += [f"## {nbname}", "", "| exercise | points | feedback |", "|---|---|---|"]
            for r in part:
                fb = str(r["feedback"]).replace("|", "\\|")
                lines.append(f"| {r['exercise']} | {float(r['points']):g} / {float(r['max_points']):g} | {fb} |")
            lines.append("")
        path = out / "feedback" / f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', student)}.md"
        with path.open("x", encoding="utf-8") as fh:
            fh.write("\n".join(lines))
        written.append(path)
    return written


def read_gradebook(path: Path) -> list[dict]:
    """The rows of a ``gradebook.csv`` (points as floats)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no gradebook at {str(path)!r}")
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    if rows and set(rows[0]) != set(FIELDS):
        raise ValueError(f"{str(path)!r} is not a gradebook (columns {', '.join(FIELDS)})")
    return [{**r, "points": float(r["points"]), "max_points": float(r["max_points"])} for r in rows]


def merge(shard_dirs: list, out: Path) -> list[dict]:
    """Join the gradebooks of several shard outputs into ``out``; ValueError if a row repeats."""
    if not shard_dirs:
        raise ValueError("--merge needs at least one shard output folder")
    rows, seen = [], set()
    for d in shard_dirs:
        for r in read_gradebook(Path(d) / "gradebook.csv"):
            k = (r["student"], r["notebook"], r["exercise"])
            if k in seen:
                raise ValueError(f"{d}: row {k} is in more than one shard")
            seen.add(k)
            rows.append(r)
    write_outputs(rows, out)
    return _sorted(rows)


def run_cli(args) -> int:
    """The ``grade`` sub-command."""
    if args.merge:
        rows = merge([Path(p) for p in args.merge], Path(args.out))
    else:
        if args.submissions is None:
            raise ValueError("grade needs SUBMISSIONS (or --merge OUT_1 ...)")
        shard = parse_shard(args.shard) if args.shard else None
        rows = grade(Path(args.submissions), Path(args.out), timeout=args.timeout, jobs=args.jobs, shard=shard)
    print(f"{len(rows)} rows, {len({r['student'] for r in rows})} students -> {Path(args.out) / 'gradebook.csv'}")
    return 0
