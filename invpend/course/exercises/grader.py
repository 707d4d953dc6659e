"""Grading a class's notebooks with the answer key: ``python -m invpend grade``.

Layout of SUBMISSIONS: one sub-folder per student holding the notebooks under the names they
were handed out with (``alice/05_estimation_pendulum.ipynb``, ``alice/lab/L1_pendulum_swing.ipynb``),
or files whose names start with the student's name (``alice_05_estimation_pendulum.ipynb``).

**One identity per student.** The student is the sub-folder's name, or the file name's prefix,
folded to lower case with every run of characters other than letters and digits made one ``_``
(``Alice``, ``alice`` and ``alice_`` are one student). When one student has a notebook more than
once, the one at its handed-out path in the student's folder is graded, else the least deep, else
the first by path; the others are listed in ``duplicates.csv`` and never graded.

**Where the judgement happens.** Each notebook is copied into a fresh temporary folder and run
top to bottom in a fresh kernel inside a sandbox (:mod:`invpend.course.exercises.sandbox`), cells that
raise an error included, under a time limit for the whole notebook. A last cell, added to the
copy only, writes the answer variables as plain data to a file whose name only the grader knows
(:mod:`invpend.course.exercises.answers`). The grader reads that file as data, loads the answer key in
its own process and judges: nothing the kernel prints or sets decides points, maximum points or
which exercises exist. A control law (a function) is judged by the grader's own simulation,
which asks the kernel for the law's value at each sample. Lab sheets are judged against the
group's recordings (``--recordings DIR``, a sub-folder per student or group named as in
SUBMISSIONS), never against values from the notebook.

**Variants.** With ``--variants ROSTER.csv --secret-file FILE`` (the secret the class's folders were
written with, and the roster with each student's draw that ``student-version --variants`` wrote into
its OUT, ``_roster_draws.csv``; the roster it read works too while no row was dropped or moved) each
student's notebooks run with that
student's own virtual rig (regenerated into a temporary folder, read-only in the sandbox) and the
exercises marked ``variant`` are judged against it. A wrong answer to such an exercise that the key
of another student's variant accepts, or the key of the shipped virtual rig (whose answers the
course's stored outputs show), scores nothing and is flagged ("FLAGGED: matches the variant of
..."; also in ``flags.csv``). A student who is not on the roster is not graded.

**Key use.** A code cell that calls the key API (``expected(...)``, the key module, an
``Exercise``'s ``key``) gets the exercise it names, or every exercise of the notebook, 0 points
and "uses the answer key". In the sandbox the key module is a stub, so ``expected`` gives nothing.

**One bad submission never stops the class.** Every failure (an unreadable notebook, a crash, a
timeout, a dead kernel, answers that cannot be read, a sandbox that will not start) becomes that
submission's rows, marked "not graded: <reason>". Results go to a hidden folder beside ``--out``
as each notebook finishes and are moved into place at the end; a rerun on the same ``--out``
resumes the unfinished run, or refuses in one line.

Outputs in ``--out``: ``gradebook.csv`` (text cells that a spreadsheet would execute, those
starting with ``= + - @``, get a leading apostrophe), ``feedback/<student>.md``,
``students/<student>/<notebook>`` (the executed notebook), ``hand_marking.csv`` (every open
answer and reason with its rubric, for the lecturer to fill in the points) and, if any,
``duplicates.csv``. ``grade --merge OUT_1 ... --out DIR`` joins shards' gradebooks,
``--hand-marks FILE`` adds the filled-in hand marks while doing so.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import csv
import dataclasses
import functools
import hashlib
import io
import json
import logging
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import tokenize
from pathlib import Path

from invpend.course.exercises.core import NOTEBOOKS, catalogue
from invpend.course.exercises import class_variants as _class_variants, variants as _variants
from invpend.course.exercises.variants import identity
from invpend.rig import store as _store
from invpend.course.exercises import answers as an, core, key
from invpend.course.exercises import sandbox as _sandbox
from invpend.course.student import student_notebook
from invpend.rig.store import REPO

__all__ = ["Job", "Settings", "find_submissions", "identity", "grade_notebook", "grade", "merge", "write_outputs",
           "read_gradebook", "read_hand_marks", "key_uses", "FIELDS", "HAND_FIELDS"]

FIELDS = ("student", "notebook", "exercise", "points", "max_points", "feedback")
HAND_FIELDS = ("student", "notebook", "exercise", "item", "max_points", "points", "rubric", "answer")
_HAND = "marked by hand"
NOT_GRADED = "not graded"
USES_KEY = "uses the answer key"


@dataclasses.dataclass(frozen=True, order=True)
class Job:
    """One notebook of one student.

    ``path`` is the submitted file.
    """

    student: str
    notebook: str  # the course name, e.g. "lab/L1_pendulum_swing.ipynb"
    path: Path


@dataclasses.dataclass(frozen=True)
class Settings:
    """How each submission is run: time limit [s], sandbox or not, memory [MB], the recordings folder.

    Fields: ``timeout`` [s], ``sandbox``, ``memory_mb`` [MB], ``recordings``, ``kernel_name``, the
    Jupyter kernel, and ``variants``, each student's own virtual rig (None: the shipped rig for all).
    """

    timeout: float = 120.0
    sandbox: bool = True
    memory_mb: int = 4096
    recordings: Path | None = None
    kernel_name: str = "python3"
    variants: "_VariantRigs | None" = None


FLAGGED = "FLAGGED: matches the variant of"
#: How a flag names the shipped virtual rig (whose answers the course's stored outputs and site show).
SHIPPED_RIG = "the shipped virtual rig (the course's published outputs)"


class _VariantRigs:
    """Each student's own virtual rig (:mod:`invpend.course.exercises.variants`), written once per grading run
    into a temporary folder: whole for the student being graded (the notebooks read every log), without
    the balancing log for the keys of the others (compared with a wrong answer)."""

    def __init__(self, roster, secret_file, progress=None):
        self.by_student = _class_variants.class_variants(roster, secret_file, progress=progress)
        self._tmp = tempfile.TemporaryDirectory(prefix="invpend-variants-", ignore_cleanup_errors=True)
        self._lock = threading.Lock()

    def folder(self, student: str, whole: bool = True) -> Path:
        """The folder of ``student``'s recordings (written on first use)."""
        with self._lock:
            folder = Path(self._tmp.name) / ("whole" if whole else "keys") / _safe(student)
            if not (folder / _store.VARIANT_MARK).is_file():
                _variants.write_recordings(self.by_student[student], folder, balancing=whole)
            return folder

    def close(self):
        self._tmp.cleanup()


# ------------------------------------------------------------------------- submissions


def _by_basename() -> dict:
    return {Path(nb).name: nb for nb in NOTEBOOKS.values()}


def find_submissions(root: Path, duplicates: list | None = None) -> list[Job]:
    """Every graded notebook under ``root``, one per (student, notebook), sorted.

    ``duplicates``, if a list, receives ``(student, notebook, ignored_path, graded_path)`` for every
    other copy. Raises ValueError if ``root`` is not a folder or holds no notebook of the course.
    """
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"SUBMISSIONS must be a folder, got {str(root)!r}")
    names = _by_basename()
    found: dict = {}
    for path in sorted(root.rglob("*.ipynb")):
        rel = path.relative_to(root)
        if ".ipynb_checkpoints" in rel.parts or any(part.startswith(".") for part in rel.parts):
            continue
        if len(rel.parts) > 1:  # alice/05_x.ipynb, alice/lab/L1_x.ipynb, alice/old/05_x.ipynb
            if path.name not in names:
                continue
            student, course = identity(rel.parts[0]), names[path.name]
            rank = (0 if Path(*rel.parts[1:]).as_posix() == course else 1, len(rel.parts))
        else:  # alice_05_x.ipynb
            base = next((b for b in names if path.name.endswith(b) and len(path.name) > len(b)), None)
            if base is None:
                continue
            student, course = identity(path.name[: -len(base)]), names[base]
            rank = (2, 1)
        if student:
            found.setdefault((student, course), []).append((rank, rel.as_posix(), path))
    jobs = []
    for (student, course), copies in sorted(found.items()):
        copies.sort()
        jobs.append(Job(student, course, copies[0][2]))
        if duplicates is not None:
            duplicates.extend((student, course, c[2], copies[0][2]) for c in copies[1:])
    if not jobs:
        raise ValueError(f"SUBMISSIONS {str(root)!r} holds no notebook named as the course's (e.g. alice/05_estimation_pendulum.ipynb)")
    return jobs


def _exercises_of(notebook: str):
    return [e for e in catalogue() if e.notebook == notebook]


# ------------------------------------------------------------------------- static reading


def _code_tokens(source: str) -> list:
    try:
        return [t for t in tokenize.generate_tokens(io.StringIO(source).readline)
                if t.type not in (tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT)]
    except (tokenize.TokenError, IndentationError, SyntaxError):
        return []


def key_uses(nb) -> dict:
    """Where a notebook's code cells touch the answer key: {exercise id or "*": code cell index}.

    ``expected("05.1")`` (or ``ex.expected("05.1")``) flags 05.1; ``expected`` called with a
    computed id or handed on as a value, the key module (``invpend.course.exercises.key``), an exercise's ``.key``, or the
    registry's private tables flag every exercise ("*"). Comments and strings do not count.

    ``nb`` is the notebook (``nbformat`` node).
    """
    found: dict = {}
    for index, cell in enumerate(nb.cells):
        if cell.get("cell_type") != "code":
            continue
        src = "\n".join(line for line in cell.get("source", "").splitlines() if not line.lstrip().startswith(("%", "!")))
        toks = _code_tokens(src)
        for i, t in enumerate(toks):
            if t.type != tokenize.NAME:
                continue
            prev = toks[i - 1].string if i else ""
            nxt = toks[i + 1].string if i + 1 < len(toks) else ""
            if t.string == "expected" and nxt != "=" and prev not in ("import", ",", "def"):
                after = toks[i + 2] if i + 2 < len(toks) else None
                if nxt == "(" and after is not None and after.type == tokenize.STRING:
                    try:
                        found.setdefault(str(eval(after.string, {"__builtins__": {}})), index)  # noqa: S307 -- a string literal
                    except Exception:  # noqa: BLE001
                        found.setdefault("*", index)
                else:  # called with a computed id, or handed on (f = expected)
                    found.setdefault("*", index)
            elif t.string == "key" and (prev == "." and (nxt == "(" or toks[i - 2].string == "exercises")
                                        or prev == "import" and "exercises" in src):
                found.setdefault("*", index)
            elif t.string in ("_KEYS", "_REGISTRY", "_key", "_verdict"):
                found.setdefault("*", index)
    return found


def _present_ids(nb) -> list:
    ids = set()
    for cell in nb.cells:
        if cell.get("cell_type") == "code":
            ids.update(re.findall(r"""\bcheck\(\s*["']([^"']+)["']""", cell.get("source", "")))
    return sorted(ids)


@functools.lru_cache(maxsize=None)
def _handed_out_sources(notebook: str) -> frozenset:
    """The cell sources of the student version as handed out (empty if the course's notebooks are not here)."""
    path = REPO / "notebooks" / notebook
    if not path.is_file():
        return frozenset()
    import nbformat

    return frozenset(c.get("source", "").strip() for c in student_notebook(nbformat.read(path, as_version=4)).cells)


def _open_answers(nb, notebook: str, exercises) -> dict:
    """{exercise id: the text of the cells after its statement that the student wrote or changed}."""
    handed = _handed_out_sources(notebook)
    ids = {e.id for e in exercises}
    statement = re.compile(r"\*\*Exercise\s+([0-9A-Z]+\.\d+)\*\*")
    out: dict = {}
    current = None
    for cell in nb.cells:
        src = cell.get("source", "")
        m = statement.search(src) if cell.get("cell_type") == "markdown" else None
        if m:
            current = m.group(1) if m.group(1) in ids else None
            continue
        if current is None or not src.strip() or src.strip() in handed:
            continue
        out.setdefault(current, []).append(src.strip())
    return {k: "\n\n".join(v)[:5000] for k, v in out.items()}


@functools.lru_cache(maxsize=None)
def _rubrics() -> dict:
    """{(exercise id, "answer" | "reason"): its rubric lines} from the marking guide."""
    path = REPO / "notebooks" / "marking_guide.md"
    if not path.is_file():
        return {}
    found, current = {}, None
    for line in path.read_text(encoding="utf-8").splitlines():
        m = re.match(r"^###\s+([0-9A-Z]+\.\d+)(\s+reason)?\s*\(", line)
        if m:
            current = (m.group(1), "reason" if m.group(2) else "answer")
            found[current] = []
        elif line.startswith("#"):
            current = None
        elif current and line.startswith("- ("):
            found[current].append(line[2:].strip())
    return {k: " / ".join(v) for k, v in found.items()}


# ------------------------------------------------------------------------- rows


def _row(job: Job, ex, points: float, feedback: str) -> dict:
    return dict(student=job.student, notebook=job.notebook, exercise=ex.id, points=float(points),
                max_points=ex.max_points, feedback=feedback)


def _not_graded(job: Job, exercises, reason: str) -> list[dict]:
    return [_row(job, e, 0.0, f"open exercise: {_HAND}" if not e.computable else f"{NOT_GRADED}: {reason}")
            for e in exercises]


def _hand_items(job: Job, exercises, answers: dict, reasons: dict) -> list[dict]:
    """The hand-marking sheet's rows of one submission: every open answer and every reason."""
    rub = _rubrics()
    items = []
    for e in exercises:
        if not e.computable:
            items.append(dict(student=job.student, notebook=job.notebook, exercise=e.id, item="answer",
                              max_points=e.points, points="", rubric=rub.get((e.id, "answer"), ""),
                              answer=answers.get(e.id, "")))
        if e.reason:
            items.append(dict(student=job.student, notebook=job.notebook, exercise=e.id, item="reason",
                              max_points=e.reason_points, points="", rubric=rub.get((e.id, "reason"), ""),
                              answer=reasons.get(e.id, "")))
    return items


# ------------------------------------------------------------------------- judging

_JUDGE = threading.Lock()  # the key's caches and the recordings folder are per process


@contextlib.contextmanager
def _recordings_of(job: Job, settings: Settings):
    """The key computes lab sheets' answers from this group's recordings (the lock held)."""
    with _JUDGE:
        with _env(_store.VIRTUAL_DIR_ENV, None if settings.variants is None else settings.variants.folder(job.student)):
            if settings.recordings is None or not job.notebook.startswith("lab/"):
                yield
                return
            with _group_recordings(job, settings):
                yield


@contextlib.contextmanager
def _env(name: str, value):
    """Environment variable ``name`` set to ``value`` while the block runs (``value`` None: unchanged)."""
    if value is None:
        yield
        return
    old = os.environ.get(name)
    os.environ[name] = str(value)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


@contextlib.contextmanager
def _group_recordings(job: Job, settings: Settings):
    """The group's recordings of ``--recordings`` for a lab sheet (``_JUDGE`` held)."""
    with _env("INVPEND_RIG_DIR", Path(settings.recordings) / job.student):
        # the calibration fits are cached per process; the other keys by where recordings are looked up
        key.lab_l0._calibration_fits.cache_clear()
        try:
            yield
        finally:
            key.lab_l0._calibration_fits.cache_clear()


def _judge(ex, value, job: Job | None = None, settings: Settings | None = None) -> tuple[float, str]:
    """(points, feedback) for one decoded answer, by the key in this process (``_JUDGE`` held).

    With variants, a wrong answer to a variant exercise is also judged by the key of every other
    student's variant: one that it accepts is named (flagged)."""
    if isinstance(value, an.Unreadable):
        return 0.0, (f"no answer: {value.what}" if value.kind == "error" else f"your answer is a {value.what}, which cannot be checked")
    fb = core.check(ex.id, value)
    if fb.ok or settings is None or settings.variants is None or not ex.variant or ex.kind not in ("numeric", "array"):
        return fb.points, fb.message
    others = [s for s in settings.variants.by_student if s != job.student
              and _accepted_by(ex, value, settings.variants.folder(s, whole=False))]
    if _accepted_by(ex, value, _store.shipped_virtual_dir()):  # the course's published outputs show these
        others.append(SHIPPED_RIG)
    if others:
        return 0.0, f"{FLAGGED} {', '.join(others[:5])}{' ...' if len(others) > 5 else ''}, not your own: 0 points"
    return fb.points, fb.message


def _accepted_by(ex, value, folder: Path) -> bool:
    """Whether the key computed from the recordings in ``folder`` accepts ``value``."""
    with _env(_store.VIRTUAL_DIR_ENV, folder):
        return core.check(ex.id, value).ok


class _LawService:
    """The grader's end of :func:`invpend.course.exercises.answers.serve_laws`: a law as a local callable."""

    def __init__(self, conn: socket.socket, deadline: float):
        self.f = conn.makefile("rwb")
        self.conn = conn
        self.deadline = deadline

    def law(self, ex_id: str):
        def call(e, k):
            left = self.deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("the law took longer than the time limit")
            self.conn.settimeout(left)
            import numpy as np

            self.f.write(json.dumps({"id": ex_id, "e": [float(v) for v in np.ravel(e)], "k": int(k)}).encode() + b"\n")
            self.f.flush()
            line = self.f.readline(10_000)
            try:
                reply = json.loads(line)
                if isinstance(reply, dict) and "v" in reply and isinstance(reply["v"], (int, float)):
                    return float(reply["v"])
                err = str(reply.get("error", "no value"))[:120] if isinstance(reply, dict) else "no value"
            except ValueError:
                err = "an unreadable reply"
            raise RuntimeError(f"your law raised {err}")

        return call

    def close(self):
        with contextlib.suppress(OSError):
            self.f.write(b'{"done": true}\n')
            self.f.flush()
        with contextlib.suppress(OSError):
            self.conn.close()


# ------------------------------------------------------------------------- running one notebook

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


_QUIET = logging.getLogger("invpend.grade.kernel")
_QUIET.addHandler(logging.NullHandler())
_QUIET.propagate = False


#: bytes of outputs kept per notebook; a notebook that prints more (to fill the grader's memory) keeps a note
OUTPUT_BUDGET = 50_000_000


@functools.lru_cache(maxsize=1)
def _bounded_client_class():
    import nbformat
    from nbclient import NotebookClient

    class BoundedClient(NotebookClient):
        """A NotebookClient that keeps at most :data:`OUTPUT_BUDGET` bytes of outputs."""

        def output(self, outs, msg, display_id, cell_index):
            self._spent = getattr(self, "_spent", 0) + len(json.dumps(msg.get("content", {}), default=str))
            if self._spent > OUTPUT_BUDGET:
                if not getattr(self, "_noted", False):
                    self._noted = True
                    outs.append(nbformat.v4.new_output("stream", name="stderr",
                                                       text=f"[outputs beyond {OUTPUT_BUDGET / 1e6:.0f} MB dropped by the grader]\n"))
                return None
            return super().output(outs, msg, display_id, cell_index)

    return BoundedClient


def _answer_expressions(exercises) -> dict:
    exprs = {}
    for e in exercises:
        if e.computable:
            exprs[e.id] = e.answer
        if e.reason:
            exprs[f"reason:{e.id}"] = e.reason
    return exprs


def grade_notebook(job: Job, timeout: float | Settings = 120.0, kernel_name: str = "python3",
                   keep: Path | None = None) -> list[dict]:
    """Run one submission on a temporary copy and return its gradebook rows (never raises).

    ``timeout`` may be a :class:`Settings`; ``keep``, a file to write the executed notebook to.
    The hand-marking items are in the rows' ``_hand`` entry of the first row (see :func:`grade`).

    ``job`` is the submission, ``kernel_name`` the Jupyter kernel to run it.
    """
    settings = timeout if isinstance(timeout, Settings) else Settings(timeout=float(timeout), kernel_name=kernel_name,
                                                                     sandbox=False)
    rows, _hand = _grade_one(job, settings, keep)
    return rows


def _grade_one(job: Job, settings: Settings, keep: Path | None) -> tuple[list, list]:
    exercises = _exercises_of(job.notebook)
    try:
        import nbformat

        nb = nbformat.read(job.path, as_version=4)
        nbformat.validate(nb)
    except Exception as exc:  # noqa: BLE001 -- an unreadable file is a row, not a crash
        return _not_graded(job, exercises, f"the notebook could not be read ({type(exc).__name__})"), \
            _hand_items(job, exercises, {}, {})
    if settings.variants is not None and job.student not in settings.variants.by_student:
        return _not_graded(job, exercises, f"{job.student} is not on the roster of --variants"), \
            _hand_items(job, exercises, _open_answers(nb, job.notebook, exercises), {})
    if settings.recordings is not None and job.notebook.startswith("lab/") \
            and not (Path(settings.recordings) / job.student).is_dir():
        return _not_graded(job, exercises, f"no recordings for {job.student} in --recordings"), \
            _hand_items(job, exercises, _open_answers(nb, job.notebook, exercises), {})
    try:
        return _run_and_judge(job, nb, exercises, settings, keep)
    except Exception as exc:  # noqa: BLE001 -- whatever happens, this submission's rows
        return _not_graded(job, exercises, f"the grader failed on this notebook ({type(exc).__name__})"), \
            _hand_items(job, exercises, _open_answers(nb, job.notebook, exercises), {})


def _run_and_judge(job, nb, exercises, settings: Settings, keep):
    import nbformat
    from nbclient.exceptions import CellTimeoutError, DeadKernelError

    present = _present_ids(nb)
    touched = key_uses(nb)
    open_text = _open_answers(nb, job.notebook, exercises)
    n_cells = len(nb.cells)
    token = secrets.token_hex(16)
    exprs = _answer_expressions(exercises)
    timeout = settings.timeout
    with tempfile.TemporaryDirectory(prefix="invpend-grade-", ignore_cleanup_errors=True) as tmp:
        work = Path(tmp)
        nbdir, run = work / "notebook", work / "run"
        nbdir.mkdir()
        run.mkdir()
        answers_path = run / f"answers-{token}.json"
        law_path = run / f"law-{token}.sock"
        nb.cells.append(nbformat.v4.new_code_cell(
            f"import invpend.course.exercises.answers as __invpend_answers\n"
            f"__invpend_answers.dump({str(answers_path)!r}, {exprs!r}, globals())"))
        (nbdir / job.path.name).write_bytes(job.path.read_bytes())  # the notebook's own folder for relative paths
        own_rig = None if settings.variants is None else settings.variants.folder(job.student).resolve()
        kernel_env = {} if own_rig is None or settings.sandbox else {"env": {**os.environ, _store.VIRTUAL_DIR_ENV: str(own_rig)}}
        if settings.sandbox:
            stub = work / "key_stub.py"
            stub.write_text(_sandbox.key_stub_text())
            rig = None  # the rig folder the sheet reads, as the key in this process does
            if job.notebook.startswith("lab/") and settings.recordings is not None:
                rig = (Path(settings.recordings) / job.student).resolve()
            elif os.environ.get("INVPEND_RIG_DIR") and Path(os.environ["INVPEND_RIG_DIR"]).is_dir():
                rig = Path(os.environ["INVPEND_RIG_DIR"]).resolve()
            prefix = _sandbox.sandbox_prefix(work, nbdir, stub, rig_dir=rig, memory_mb=settings.memory_mb,
                                             cpu_seconds=int(timeout) + 30, virtual_dir=own_rig)
            km = _sandbox.SandboxedKernelManager(kernel_name=settings.kernel_name, transport="ipc", ip=str(run / "k"),
                                                 connection_file=str(run / "kernel.json"), sandbox=prefix, log=_QUIET)
        else:
            km = None
        deadline = time.monotonic() + timeout
        laws = {}  # exercise id -> (points, feedback) of a law judged while the kernel is up

        def run_cells():
            kwargs = {"km": km} if km is not None else {}
            client = _bounded_client_class()(nb, timeout=timeout, kernel_name=settings.kernel_name, allow_errors=True,
                                    resources={"metadata": {"path": str(nbdir)}}, log=_QUIET, **kwargs)
            with client.setup_kernel(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kernel_env):
                for index, cell in enumerate(nb.cells):
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        raise CellTimeoutError("time limit")
                    client.timeout = max(1, int(remaining) + 1) if index < n_cells else 60
                    client.execute_cell(cell, index)
                _serve_laws(client, answers_path, law_path, exercises, laws, deadline + 60)

        try:
            started_again_once(run_cells)()
            failure = None
        except CellTimeoutError:
            failure = f"the notebook timed out (limit {timeout:g} s)"
        except DeadKernelError:
            failure = "the kernel died while running the notebook (a crash, or the memory or CPU limit)"
        except Exception as exc:  # noqa: BLE001
            failure = f"the notebook could not be run ({type(exc).__name__})"
        if keep is not None:
            kept = nbformat.from_dict(nb)
            kept.cells = kept.cells[:n_cells]
            keep.parent.mkdir(parents=True, exist_ok=True)
            nbformat.write(kept, keep)
        reasons_text: dict = {}
        if failure is None:
            try:
                data = an.load(answers_path)
            except an.AnswerDataError as exc:
                failure = f"the answers could not be read: {exc}"
    if failure is not None:
        return _not_graded(job, exercises, failure), _hand_items(job, exercises, open_text, {})
    errors = [i for i, c in enumerate(nb.cells[:n_cells]) if c.cell_type == "code"
              and any(o.get("output_type") == "error" for o in c.get("outputs", []))]
    note = f" [code cell(s) {', '.join(str(i) for i in errors)} raised an error]" if errors else ""
    rows = []
    with _recordings_of(job, settings):
        for e in exercises:
            if e.reason:
                try:
                    r = an.decode(data.get(f"reason:{e.id}", {"t": "error", "v": "NameError"}))
                except an.AnswerDataError:
                    r = None
                reasons_text[e.id] = r[:5000] if isinstance(r, str) else ""
            if not e.computable:
                rows.append(_row(job, e, 0.0, f"open exercise: {_HAND}"))
                continue
            if e.id in touched or "*" in touched:
                cell = touched.get(e.id, touched.get("*"))
                rows.append(_row(job, e, 0.0, f"{USES_KEY} (code cell {cell}): 0 points"))
                continue
            if e.id not in present:
                rows.append(_row(job, e, 0.0, f'exercise cell missing: no cell calls check("{e.id}", ...)'))
                continue
            if e.id in laws:
                pts, msg = laws[e.id]
            else:
                try:
                    value = an.decode(data.get(e.id, {"t": "error", "v": "no answer was written"}))
                except an.AnswerDataError as exc:
                    pts, msg = 0.0, f"{NOT_GRADED}: the answer could not be read ({exc})"
                else:
                    pts, msg = _judge(e, value, job, settings) if value is not an.FUNCTION else (0.0, "a function was given where a value is asked")
            if e.reason:
                msg += f"; reason ({e.reason}): {_HAND}, 0 of {e.reason_points:g} until marked"
            rows.append(_row(job, e, pts, msg + (note if pts == 0 else "")))
    return rows, _hand_items(job, exercises, open_text, reasons_text)


def _serve_laws(client, answers_path: Path, law_path: Path, exercises, laws: dict, deadline: float) -> None:
    """Judge the answers that are functions (control laws) while the kernel is up: the grader
    simulates, the kernel's :func:`serve_laws` gives the law's value at each sample."""
    import nbformat

    try:
        data = an.load(answers_path)
    except an.AnswerDataError:
        return
    wanted = {e.id: e.answer for e in exercises if e.kind == "design" and data.get(e.id, {}).get("t") == "function"}
    if not wanted:
        return
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(str(law_path))
    server.listen(1)
    server.settimeout(30)
    cell = nbformat.v4.new_code_cell(f"__invpend_answers.serve_laws({str(law_path)!r}, {wanted!r}, globals())")
    client.timeout = max(30, int(deadline - time.monotonic()))
    worker = threading.Thread(target=lambda: _quietly(client.execute_cell, cell, len(client.nb.cells)), daemon=True)
    worker.start()
    try:
        conn, _ = server.accept()
    except OSError:
        for k in wanted:
            laws[k] = (0.0, "your law could not be called (the law service did not start)")
        return
    service = _LawService(conn, deadline)
    try:
        with _JUDGE:
            for k in wanted:
                fb = core.check(k, service.law(k))
                laws[k] = (fb.points, fb.message)
    finally:
        service.close()
        server.close()
        worker.join(timeout=30)


def _quietly(fn, *args):
    with contextlib.suppress(Exception):
        fn(*args)


# ------------------------------------------------------------------------- a class


def _shard(jobs: list, shard: tuple | None) -> list:
    if shard is None:
        return jobs
    i, n = shard
    return jobs[i - 1 :: n]


def parse_shard(text: str) -> tuple:
    """``"I/N"`` -> (I, N) with 1 <= I <= N; ValueError otherwise.

    ``text`` is the ``--shard`` argument.
    """
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text or "")
    if not m or not 1 <= int(m.group(1)) <= int(m.group(2)):
        raise ValueError(f"--shard must be I/N with 1 <= I <= N, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def _check_out(out: Path) -> Path:
    out = Path(out)
    if (out / "gradebook.csv").exists() or (out / "feedback").exists():
        raise FileExistsError(f"--out {str(out)!r} already holds a gradebook: choose a new folder")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(f"--out {str(out)!r} exists and is not an empty folder: choose a new folder")
    return out


def _partial_dir(out: Path) -> Path:
    return out.parent / f".{out.name}.partial"


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _job_file(partial: Path, job: Job) -> Path:
    return partial / "jobs" / (hashlib.sha256(f"{job.student}\0{job.notebook}".encode()).hexdigest()[:32] + ".json")


def grade(submissions: Path, out: Path, timeout: float = 120.0, jobs: int = 1, shard: tuple | None = None,
          progress=sys.stderr, sandbox: bool = True, memory_mb: int = 4096, recordings: Path | None = None,
          variants: Path | None = None, secret_file: Path | None = None) -> list[dict]:
    """Grade every notebook under ``submissions``; write the gradebook, feedback, kept notebooks and the
    hand-marking sheet into ``out``.

    ``variants`` and ``secret_file``: the roster and the course secret of ``student-version --variants``;
    each student is judged against the student's own variant (module docstring, "Variants").

    Returns the gradebook rows. ValueError for bad arguments or a missing sandbox (unless
    ``sandbox=False``); FileExistsError if ``out`` already holds a gradebook or another run's
    unfinished results.

    ``timeout`` [s] limits each notebook, ``jobs`` is the number of notebooks run at once, ``shard`` (I, N)
    grades only the I-th of N parts, ``progress`` is the stream progress is written to (None: quiet),
    ``memory_mb`` [MB] limits each kernel and ``recordings`` is the group's recordings folder shown to the
    notebooks.
    """
    if not (isinstance(timeout, (int, float)) and timeout > 0):
        raise ValueError(f"--timeout must be a positive number of seconds, got {timeout!r}")
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"--jobs must be a positive integer, got {jobs!r}")
    if not (isinstance(memory_mb, int) and memory_mb >= 256):
        raise ValueError(f"--memory must be at least 256 MB, got {memory_mb!r}")
    if recordings is not None and not Path(recordings).is_dir():
        raise ValueError(f"--recordings must be a folder (a sub-folder per group), got {str(recordings)!r}")
    if (variants is None) != (secret_file is None):
        raise ValueError("--variants ROSTER.csv and --secret-file FILE go together")
    if variants is not None:
        _variants.read_secret(secret_file), _variants.read_draws(variants)  # a bad roster or secret: one line, at once
    out = _check_out(Path(out))
    if sandbox:
        problem = _sandbox.sandbox_problem()
        if problem is not None:
            raise ValueError(_sandbox.NO_SANDBOX.format(problem=problem))
    duplicates: list = []
    todo = _shard(find_submissions(submissions, duplicates), shard)
    rigs = _VariantRigs(variants, secret_file, progress) if variants is not None else None
    try:
        return _grade_all(submissions, out, todo, duplicates, jobs, shard, progress, sandbox, memory_mb, recordings,
                          Settings(timeout=float(timeout), sandbox=sandbox, memory_mb=memory_mb, variants=rigs,
                                   recordings=Path(recordings).resolve() if recordings is not None else None),
                          None if variants is None else [str(Path(variants).resolve()), str(Path(secret_file).resolve())])
    finally:
        if rigs is not None:
            rigs.close()


def _grade_all(submissions, out, todo, duplicates, jobs, shard, progress, sandbox, memory_mb, recordings, settings,
               variant_files):
    partial = _partial_dir(out)
    state = {"submissions": str(Path(submissions).resolve()), "shard": list(shard) if shard else None,
             "settings": {"timeout": settings.timeout, "sandbox": sandbox, "memory_mb": memory_mb,
                          "recordings": str(settings.recordings) if settings.recordings else None,
                          **({"variants": variant_files} if variant_files else {})}}
    if partial.exists():
        try:
            old = json.loads((partial / "state.json").read_text())
        except (OSError, ValueError):
            old = None
        if old != state:
            raise FileExistsError(f"{str(partial)!r} holds an unfinished run with other submissions or options: "
                                  f"rerun it as it was, or remove that folder")
    else:
        (partial / "jobs").mkdir(parents=True)
        (partial / "state.json").write_text(json.dumps(state))
    results: dict = {}
    for job in todo:
        f = _job_file(partial, job)
        if f.is_file():
            with contextlib.suppress(OSError, ValueError, KeyError):
                saved = json.loads(f.read_text())
                if saved["sha256"] == _sha256(job.path):
                    results[job] = (saved["rows"], saved["hand"])
    if results and progress is not None:
        print(f"resuming {str(out)!r}: {len(results)} of {len(todo)} notebooks already graded", file=progress, flush=True)
    start = time.monotonic()

    def one(job):
        digest = _sha256(job.path)
        keep = partial / "students" / _safe(job.student) / job.notebook
        rows, hand = _grade_one(job, settings, keep)
        _job_file(partial, job).write_text(json.dumps({"sha256": digest, "rows": rows, "hand": hand}))
        return rows, hand

    left = [j for j in todo if j not in results]
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(one, job): job for job in left}
        for k, fut in enumerate(concurrent.futures.as_completed(futures), len(results) + 1):
            job = futures[fut]
            results[job] = fut.result()
            got = results[job][0]
            pts, mx = sum(r["points"] for r in got), sum(r["max_points"] for r in got)
            if progress is not None:
                print(f"[{k}/{len(todo)}] {job.student} {job.notebook}: {pts:g}/{mx:g} points "
                      f"({time.monotonic() - start:.0f} s)", file=progress, flush=True)
    rows = [r for job in todo for r in results[job][0]]
    hand = [h for job in todo for h in results[job][1]]
    final = partial / "result"
    if final.exists():
        shutil.rmtree(final)
    write_outputs(rows, final, hand=hand, duplicates=duplicates)
    if (partial / "students").is_dir():
        shutil.move(str(partial / "students"), str(final / "students"))
    if out.exists():
        out.rmdir()  # empty (checked above)
    out.parent.mkdir(parents=True, exist_ok=True)
    os.replace(final, out)
    shutil.rmtree(partial)
    return _sorted(rows)


def _safe(name: str) -> str:
    """A file name for a student: the identity itself if it is plain ASCII, else made so and told
    apart by a short hash (``zoë`` and ``zoé`` must not share a feedback file)."""
    plain = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip(".") or "_"
    return plain if plain == name else f"{plain}-{hashlib.sha256(name.encode()).hexdigest()[:8]}"


def _sorted(rows):
    order = {e.id: k for k, e in enumerate(catalogue())}
    return sorted(rows, key=lambda r: (r["student"], r["notebook"], order.get(r["exercise"], 10**6), r["exercise"]))


_FORMULA = ("=", "+", "-", "@", "\t", "\r")


def _cell(value) -> str:
    """A CSV text cell a spreadsheet shows as text: a leading = + - @ gets an apostrophe before it."""
    s = str(value)
    return "'" + s if s.startswith(_FORMULA) else s


def _uncell(value: str) -> str:
    return value[1:] if value.startswith("'") and value[1:2] in _FORMULA and value[1:2] != "" else value


def _write_csv(path: Path, fields, rows, numeric=()) -> None:
    with path.open("x", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{float(r[k]):g}" if k in numeric and r[k] != "" else _cell(r[k])) for k in fields})


def write_outputs(rows: list[dict], out: Path, hand: list | None = None, duplicates: list | None = None) -> list[Path]:
    """``gradebook.csv``, ``feedback/<student>.md``, ``hand_marking.csv`` and ``duplicates.csv`` in ``out``.

    ``rows`` are the gradebook rows, ``hand`` the hand-marking items.
    """
    out = _check_out(out)
    rows = _sorted(rows)
    out.mkdir(parents=True, exist_ok=True)
    book = out / "gradebook.csv"
    _write_csv(book, FIELDS, rows, numeric=("points", "max_points"))
    written = [book]
    if hand is not None:
        _write_csv(out / "hand_marking.csv", HAND_FIELDS, hand, numeric=("max_points", "points"))
        written.append(out / "hand_marking.csv")
    if duplicates:
        with (out / "duplicates.csv").open("x", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["student", "notebook", "not graded (a second copy)", "graded instead"])
            for s, nbname, ignored, used in duplicates:
                w.writerow([_cell(s), _cell(nbname), _cell(ignored), _cell(used)])
        written.append(out / "duplicates.csv")
    flagged = [r for r in rows if str(r["feedback"]).startswith(FLAGGED)]
    if flagged:
        _write_csv(out / "flags.csv", ("student", "notebook", "exercise", "feedback"), flagged)
        written.append(out / "flags.csv")
    (out / "feedback").mkdir()
    for student in sorted({r["student"] for r in rows}):
        mine = [r for r in rows if r["student"] == student]
        lines = [f"# Feedback for {student}", ""]
        total, total_max = sum(float(r["points"]) for r in mine), sum(float(r["max_points"]) for r in mine)
        lines += [f"Points: {total:g} of {total_max:g} (open exercises and reasons count once marked by hand).", ""]
        for nbname in sorted({r["notebook"] for r in mine}):
            part = [r for r in mine if r["notebook"] == nbname]
            lines += [f"## {nbname}", "", "| exercise | points | feedback |", "|---|---|---|"]
            for r in part:
                fb = str(r["feedback"]).replace("|", "\\|").replace("\n", " ")
                lines.append(f"| {r['exercise']} | {float(r['points']):g} / {float(r['max_points']):g} | {fb} |")
            lines.append("")
        path = out / "feedback" / f"{_safe(student)}.md"
        with path.open("x", encoding="utf-8") as fh:
            fh.write("\n".join(lines))
        written.append(path)
    return written


def read_gradebook(path: Path) -> list[dict]:
    """The rows of a ``gradebook.csv`` (points as floats).

    ``path`` is the ``gradebook.csv``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no gradebook at {str(path)!r}")
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    if rows and set(rows[0]) != set(FIELDS):
        raise ValueError(f"{str(path)!r} is not a gradebook (columns {', '.join(FIELDS)})")
    return [{**{k: _uncell(v) for k, v in r.items()}, "points": float(r["points"]), "max_points": float(r["max_points"])}
            for r in rows]


def read_hand_marks(path: Path) -> dict:
    """The lecturer's marks from a filled-in ``hand_marking.csv``: {(student, notebook, exercise, item): points}.

    Blank points are left out. ValueError naming the line for points that are not a number from
    0 to the item's max_points; a sheet saved by a spreadsheet as CSV UTF-8 (with a byte-order mark) is read, one
    in another encoding or with semicolons between its columns is refused saying how to save it.

    ``path`` is the ``hand_marking.csv``.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"--hand-marks must be a hand_marking.csv file, got {str(path)!r}")
    try:  # a spreadsheet's "CSV UTF-8" starts with a byte-order mark
        content = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"--hand-marks {path.name}: not UTF-8 (byte {exc.object[exc.start]:#04x} at offset {exc.start}): "
                         "save the sheet as CSV UTF-8") from None
    reader = csv.DictReader(io.StringIO(content, newline=""))
    if not reader.fieldnames or not {"student", "notebook", "exercise", "item", "max_points", "points"} <= set(reader.fieldnames):
        semicolons = bool(reader.fieldnames) and ";" in reader.fieldnames[0]
        raise ValueError(f"--hand-marks {str(path)!r} is not a hand-marking sheet (columns {', '.join(HAND_FIELDS)})"
                         + ("; its columns are separated by semicolons: save it with commas" if semicolons else ""))
    marks = {}
    for line, r in enumerate(reader, 2):
        text = (r.get("points") or "").strip()
        if not text:
            continue
        try:
            pts, mx = float(text), float(r["max_points"])
        except ValueError:
            raise ValueError(f"--hand-marks {path.name} line {line}: points {text!r} is not a number") from None
        if not 0 <= pts <= mx:
            raise ValueError(f"--hand-marks {path.name} line {line}: points {pts:g} outside 0 to {mx:g}")
        marks[(_uncell(r["student"]), _uncell(r["notebook"]), _uncell(r["exercise"]), _uncell(r["item"]))] = pts
    return marks


def _apply_hand_marks(rows: list[dict], marks: dict) -> list[dict]:
    known = {(r["student"], r["notebook"], r["exercise"]) for r in rows}
    unknown = [k for k in marks if k[:3] not in known]
    if unknown:
        raise ValueError(f"--hand-marks: {len(unknown)} mark(s) for no row of the gradebook, e.g. {unknown[0][:3]}")
    outrows = []
    for r in rows:
        r = dict(r)
        k = (r["student"], r["notebook"], r["exercise"])
        if (*k, "answer") in marks:
            p = marks[(*k, "answer")]
            r["points"], r["feedback"] = p, f"marked by hand: {p:g} of {r['max_points']:g}"
        if (*k, "reason") in marks:
            p = marks[(*k, "reason")]
            r["points"] = float(r["points"]) + p
            r["feedback"] = re.sub(r"; reason \(([^)]*)\): marked by hand, 0 of ([0-9.]+) until marked",
                                   lambda m: f"; reason ({m.group(1)}) marked by hand: {p:g} of {m.group(2)}", r["feedback"])
        outrows.append(r)
    return outrows


def merge(shard_dirs: list, out: Path, hand_marks: Path | None = None) -> list[dict]:
    """Join the gradebooks of several shard outputs into ``out``; ValueError if a row repeats.

    ``hand_marks``, a filled-in ``hand_marking.csv``, adds the lecturer's marks to the rows.

    ``shard_dirs`` are the ``out`` folders of the shards.
    """
    if not shard_dirs:
        raise ValueError("--merge needs at least one graded output folder")
    marks = read_hand_marks(hand_marks) if hand_marks is not None else {}
    out = _check_out(Path(out))
    rows, seen, hand = [], set(), []
    for d in shard_dirs:
        for r in read_gradebook(Path(d) / "gradebook.csv"):
            k = (r["student"], r["notebook"], r["exercise"])
            if k in seen:
                raise ValueError(f"{d}: row {k} is in more than one shard")
            seen.add(k)
            rows.append(r)
        sheet = Path(d) / "hand_marking.csv"
        if sheet.is_file():
            with sheet.open(newline="", encoding="utf-8") as fh:
                hand.extend({k: _uncell(v) for k, v in r.items()} for r in csv.DictReader(fh))
    rows = _apply_hand_marks(rows, marks)
    for h in hand:
        p = marks.get((h["student"], h["notebook"], h["exercise"], h["item"]))
        if p is not None:
            h["points"] = p
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))  # beside out: moved in one rename
    try:
        write_outputs(rows, tmp / "result", hand=hand or None)
        if out.exists():
            out.rmdir()
        os.replace(tmp / "result", out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return _sorted(rows)


def run_cli(args) -> int:
    """The ``grade`` sub-command.

    ``args`` is the parsed ``argparse.Namespace``.
    """
    if args.merge:
        rows = merge([Path(p) for p in args.merge], Path(args.out), hand_marks=args.hand_marks)
    else:
        if args.hand_marks:
            raise ValueError("--hand-marks goes with --merge OUT (the graded output folder(s))")
        if args.submissions is None:
            raise ValueError("grade needs SUBMISSIONS (or --merge OUT_1 ...)")
        shard = parse_shard(args.shard) if args.shard else None
        rows = grade(Path(args.submissions), Path(args.out), timeout=args.timeout, jobs=args.jobs, shard=shard,
                     sandbox=not args.no_sandbox, memory_mb=args.memory, recordings=args.recordings,
                     variants=args.variants, secret_file=args.secret_file)
    print(f"{len(rows)} rows, {len({r['student'] for r in rows})} students -> {Path(args.out) / 'gradebook.csv'}")
    return 0
