"""The student version of the course: the notebooks without their solutions.

``python -m invpend student-version OUT [--notebooks DIR]`` reads every ``*.ipynb`` under
``DIR`` (default ``./notebooks``, else the course inside the package; subfolders such as ``lab/``
included, checkpoints skipped) and writes it to the same relative path under ``OUT/notebooks/``
with

- every cell tagged ``solution`` removed (code or markdown; nbconvert's
  ``TagRemovePreprocessor``);
- the outputs and execution count of every *exercise cell* cleared: a code cell tagged
  ``exercise`` (the cell where the student writes the answer and calls the self-check: its
  stored output would otherwise show "correct" or the expected value), or, for notebooks
  written without that tag, a code cell that calls a self-check of :mod:`invpend.course.exercises`
  (``check(``, or the older ``check_close(``, ``check_symbolic(``, ``check_shape(``, ``check_true(``);
- the outputs of every cell tagged ``prints-answer`` cleared (a lab sheet's analysis cell whose
  stored output, from the shipped recording, prints an exercise's answer);
- everything else kept as it is, outputs included. Only notebooks are written: the lecturer's
  guide and the marking guide (``notebooks/*.md``) stay behind.

``OUT`` is a students' repository, ready to push as a branch (``git -C OUT init``, commit, push
as the branch :data:`invpend.base.resources.STUDENT_REF` of the course's repository): besides
``notebooks/`` it holds ``binder/`` (what Binder installs: the course package from the full
course's repository, with the pins when the source is a clone), an empty ``data/rig/`` for the
class's recordings and a short ``README.md``. The public site's Binder links open that branch.
It never writes into its source tree: ``OUT`` may not be inside ``DIR`` nor hold it.

``python -m invpend student-version OUT --variants ROSTER.csv --secret-file FILE`` writes one such
folder per student of the roster, ``OUT/<id>/``, each with that student's own virtual rig in
``data/virtual_rig/`` (:mod:`invpend.course.exercises.variants`: SYNTHETIC recordings of a rig whose
parameters come from a keyed hash of the id and the lecturer's secret, and appear in no file).
The secret file may not be inside ``OUT`` (it would be handed out).

Authoring rules (also in ``notebooks/README.md``): tag the answer cell of each exercise
``exercise``; put the worked answer in cells tagged ``solution`` right after it; no cell that
is not tagged ``solution`` may use a name that only a solution cell defines.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

from invpend.base import resources
from invpend.base.files import check_targets, prepare_dir, write_files
from invpend.course.exercises import class_variants as _class_variants, variants as _variants
from invpend.base.resources import binder_url

import nbformat
from nbconvert.preprocessors import TagRemovePreprocessor

__all__ = [
    "SOLUTION_TAG",
    "EXERCISE_TAG",
    "PRINTS_ANSWER_TAG",
    "is_exercise_cell",
    "first_exercise_index",
    "make_student_version",
    "student_notebook",
    "notebook_paths",
    "make_variant_versions",
]

SOLUTION_TAG = "solution"
EXERCISE_TAG = "exercise"
PRINTS_ANSWER_TAG = "prints-answer"
_SELF_CHECK = re.compile(r"\bcheck(_close|_symbolic|_shape|_true)?\s*\(")
_EXERCISE_HEADING = re.compile(r"^#+[^\n]*\bExercises?\b", re.MULTILINE)


def _tags(cell) -> list:
    return list(cell.get("metadata", {}).get("tags", []))


def is_exercise_cell(cell) -> bool:
    """Whether ``cell`` is an exercise cell: a code cell tagged ``exercise``, or an untagged-as-
    solution code cell that calls a self-check of :mod:`invpend.course.exercises`."""
    if cell.get("cell_type") != "code" or SOLUTION_TAG in _tags(cell):
        return False
    return EXERCISE_TAG in _tags(cell) or bool(_SELF_CHECK.search(cell.get("source", "")))


def first_exercise_index(nb) -> int:
    """Index of the first cell where the exercises start: the first exercise cell, or the first
    markdown heading that starts with "Exercise", whichever comes first; ``len(nb.cells)`` if none."""
    for i, cell in enumerate(nb.cells):
        if is_exercise_cell(cell) or SOLUTION_TAG in _tags(cell):
            return i
        if cell.get("cell_type") == "markdown" and _EXERCISE_HEADING.search(cell.get("source", "")):
            return i
    return len(nb.cells)


def student_notebook(nb: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """A copy of ``nb`` with solution cells removed and exercise cells' outputs cleared."""
    nb = copy.deepcopy(nb)
    nb, _ = TagRemovePreprocessor(enabled=True, remove_cell_tags={SOLUTION_TAG}).preprocess(nb, {})
    for cell in nb.cells:
        if is_exercise_cell(cell) or (cell.get("cell_type") == "code" and PRINTS_ANSWER_TAG in _tags(cell)):
            cell.outputs = []
            cell.execution_count = None
    nb.metadata.setdefault("invpend", {})["student_version"] = True
    return nb


def notebook_paths(src_dir: Path, exclude: Path | None = None) -> list[Path]:
    """The notebooks under ``src_dir`` in sorted order, without checkpoints or anything under ``exclude``."""
    src = Path(src_dir)
    found = []
    for path in sorted(src.rglob("*.ipynb")):
        if ".ipynb_checkpoints" in path.parts:
            continue
        if exclude is not None and path.resolve().is_relative_to(exclude.resolve()):
            continue
        found.append(path)
    return found


_STUDENT_README = """# {title}: the students' version

The course's notebooks without their solutions, ready to run. Open the course map:

[![launch in Binder](https://mybinder.org/badge_logo.svg)]({binder})

or on your own machine (Python 3.10 to 3.13), in this folder:

```
python -m venv .venv
.venv/bin/pip install -r binder/requirements.txt        (Windows: .venv\\Scripts\\pip ...)
.venv/bin/jupyter lab notebooks/00_course_map.ipynb     (Windows: .venv\\Scripts\\jupyter ...)
```

Your own rig recordings go into `data/rig/`. Course text and figures: CC BY 4.0; code: MIT
(<https://github.com/{repository}>).
"""


def _binder_files(src: Path, repository: str) -> dict:
    """``binder/`` of a students' repository: the package from the full course's repository and,
    when ``src`` is a clone's ``notebooks/``, the clone's pins (``environment.txt``) with it."""
    pins = src.parent / "environment.txt"
    lines = ["# What Binder (repo2docker) installs for the students' version: the course package from the",
             "# full course's repository, written by python -m invpend student-version."]
    if pins.is_file():
        lines += ["# The pins the stored outputs were made with:"]
        lines += [ln for ln in pins.read_text(encoding="utf-8").splitlines()
                  if ln.strip() and not ln.startswith("#") and not ln.startswith("-e ")]
    lines.append(f"invpend[course] @ git+https://github.com/{repository}")
    readme = _STUDENT_README.format(title="invpend", repository=repository,
                                    binder=binder_url("00_course_map.ipynb", repository, resources.STUDENT_REF))
    return {"binder/requirements.txt": "\n".join(lines) + "\n", "binder/runtime.txt": "python-3.11\n",
            "README.md": readme}


def make_student_version(out_dir: Path, src_dir: Path, force: bool = False,
                         repository: str = resources.REPOSITORY) -> list[Path]:
    """Write the students' version of the course into ``out_dir``: every notebook under ``src_dir``
    without its solutions under ``out_dir/notebooks/``, and the files that make ``out_dir`` a
    students' repository (``binder/``, ``README.md``, ``data/rig/``).

    Parameters
    ----------
    out_dir : Path
        Where to write (created if missing); the folder structure of ``src_dir`` is kept under
        ``notebooks/``.
    src_dir : Path
        The course's notebooks (with solutions).
    force : bool
        Replace files in ``out_dir`` that invpend did not write (or that were edited since);
        without it they are refused (see :mod:`invpend.base.files`).
    repository : str
        GitHub ``owner/name`` of the full course (Binder installs the package from there).

    Returns
    -------
    list of Path
        The notebooks written, in sorted order.

    Raises
    ------
    ValueError
        If ``src_dir`` is not a directory or holds no notebook, or if ``out_dir`` is inside
        ``src_dir`` or holds it (that would write into the course, or over the solutions).
    FileExistsError
        If a file to write exists in ``out_dir`` and invpend did not write it (or it was
        edited since), unless ``force``; nothing is written then.
    OSError
        If ``out_dir`` is under a file, cannot be created or is not writable.
    """
    src = Path(src_dir)
    out = Path(out_dir)
    if not src.is_dir():
        raise ValueError(f"src_dir must be a directory of notebooks, got {str(src)!r}")
    if out.resolve().is_relative_to(src.resolve()) or src.resolve().is_relative_to(out.resolve()):
        raise ValueError(f"out_dir {str(out)!r} must be outside the course's notebooks {str(src)!r} and not "
                         "hold them: the student version never writes into its source")
    paths = notebook_paths(src)
    if not paths:
        raise ValueError(f"src_dir {str(src)!r} holds no .ipynb notebook")

    contents = {}
    for path in paths:
        text = nbformat.writes(student_notebook(nbformat.read(path, as_version=4)))
        contents["notebooks/" + path.relative_to(src).as_posix()] = text if text.endswith("\n") else text + "\n"
    written = write_files(out, {**contents, **_binder_files(src, repository)}, force=force,
                          what="student-version folder")
    (out / "data" / "rig").mkdir(parents=True, exist_ok=True)
    return [p for p in written if p.suffix == ".ipynb"]


def make_variant_versions(out_dir: Path, src_dir: Path, roster, secret_file, force: bool = False,
                          repository: str = resources.REPOSITORY, progress=None) -> list[Path]:
    """One students' version per student of ``roster``: ``out_dir/<id>/`` as :func:`make_student_version`
    writes it, with the student's own virtual rig in ``data/virtual_rig/``
    (:func:`invpend.course.exercises.variants.recording_files`).

    ``src_dir`` is the course (notebooks and lab sheets) and ``repository`` the Binder repository, as
    for :func:`make_student_version`; ``roster`` the CSV of student ids and ``secret_file`` the
    course secret; the class is drawn by :func:`invpend.course.exercises.class_variants.draw_class` (no two
    students' keys alike; the roster's ``draw`` column, if any, kept) and each student's draw written to
    ``out_dir/_roster_draws.csv`` (:data:`invpend.course.exercises.variants.DRAWS_FILE`), the roster to grade
    with. ``progress``, if given, is a text stream that gets one line per student as the student is drawn and
    as that student's folder is written. Every argument is checked before the first file is written (roster,
    secret, folders); then the students are written one by one, each folder under the manifest rule of
    :mod:`invpend.base.files` (``force`` as there).

    Returns
    -------
    list of Path
        The student folders written, in roster order.

    Raises
    ------
    ValueError
        For a bad roster or secret (one line naming the problem, :func:`invpend.course.exercises.variants.read_roster`),
        a secret file inside ``out_dir``, or the cases of :func:`make_student_version`.
    FileExistsError
        If a file to write was not written by invpend (or was edited since), unless ``force``.
    """
    out = Path(out_dir)
    secret_path = Path(secret_file)
    if secret_path.resolve().is_relative_to(out.resolve()):
        raise ValueError(f"--secret-file {str(secret_path)!r} is inside OUT {str(out)!r}: the students would get it; "
                         "keep the secret outside the folder you hand out")
    secret = _variants.read_secret(secret_path)
    ids = _variants.read_roster(roster)
    draws = _variants.read_draws(roster)
    src = Path(src_dir)
    if not src.is_dir() or not notebook_paths(src):
        raise ValueError(f"src_dir {str(src)!r} must be a directory holding the course's notebooks")
    check_targets(prepare_dir(out, "student-version folder"), {_variants.DRAWS_FILE: ""}, force)
    class_rigs = [v for v, _f in _class_variants.draw_class(ids, secret, draws, progress=progress)]
    folders = []
    for k, v in enumerate(class_rigs, 1):
        folder = out / v.student
        make_student_version(folder, src, force=force, repository=repository)
        write_files(folder / "data" / "virtual_rig", _variants.recording_files(v), force=force,
                    what="student's virtual-rig folder")
        folders.append(folder)
        if progress is not None:
            print(f"[{k}/{len(ids)}] {folder}", file=progress, flush=True)
    write_files(out, {_variants.DRAWS_FILE: _variants.format_draws(class_rigs)}, force=force, what="student-version folder")
    return folders
