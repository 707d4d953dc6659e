"""Command line of the course: ``python -m invpend COMMAND``.

Commands
--------
course             write the course (notebooks, lab sheets, guides) into a folder
replicate          print the replication summary and write a report directory
make-data          regenerate the virtual rig's logs under data/virtual_rig/
student-version    write the students' version: the notebooks without solutions, ready for Binder
export-controller  write the C controller for the rig
grade              grade a class's notebooks with the answer key
site               build the course website (static, offline) from the stored notebooks
record             record a controller's run from a serial port into a log

No command overwrites a file it did not write: each records what it writes in the output
folder's ``.invpend-manifest.json`` and refuses, naming the file, to replace anything else (or
anything edited since) unless ``--force``. A folder that cannot be written (under a file,
unwritable, read-only) ends the command with one line on stderr and exit status 2.

Default folders come from the current folder, never from where the package is installed:
``./notebooks`` (else the course inside the package, read only), ``./data/virtual_rig``,
``./report``; the rig folder is ``$INVPEND_RIG_DIR``, else the nearest ``data/rig`` in the current
folder or above it, else ``./data/rig``.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
from pathlib import Path

from invpend.base.resources import COURSE_REF, REPOSITORY, STUDENT_REF, course_files, default_notebooks

_FORCE = "replace files that invpend did not write there, or that were edited since"
_NOTEBOOKS = "the course's notebooks (default: ./notebooks, else the course inside the package)"


def _notebooks(args) -> Path:
    return Path(args.notebooks) if args.notebooks is not None else default_notebooks()


def _course(args) -> int:
    from invpend.base.files import write_files

    out = Path(args.out_dir)
    written = write_files(out, {name: src.read_bytes() for name, src in course_files().items()},
                          force=args.force, what="course folder")
    print(f"{len(written)} files in {out}; open the course map: jupyter lab {out / 'notebooks' / '00_course_map.ipynb'}")
    return 0


def _replicate(args) -> int:
    from invpend.course.replication import run_cli
    from invpend.course.replication.render import table1_from_settings

    try:
        table1 = table1_from_settings(args.set or (), args.table1)
    except (OSError, ValueError, TypeError) as exc:
        error_line("replicate", exc)
        return 2
    return run_cli(Path(args.report_dir), force=args.force, table1=table1)


def _make_data(args) -> int:
    from invpend.rig import make_data

    for path in make_data(Path(args.out_dir), force=args.force):
        print(path)
    return 0


def _student_version(args) -> int:
    from invpend.course.exercises.variants import DRAWS_FILE
    from invpend.course.student import make_student_version, make_variant_versions

    out = Path(args.out_dir)
    if (args.variants is None) != (args.secret_file is None):
        raise ValueError("--variants ROSTER.csv and --secret-file FILE go together")
    if args.variants is not None:
        folders = make_variant_versions(out, _notebooks(args), args.variants, args.secret_file, force=args.force,
                                        repository=args.binder_repo, progress=sys.stderr)
        print(f"{len(folders)} students' folders in {out}, each with its own virtual rig in data/virtual_rig/; "
              f"keep the secret file and {out / DRAWS_FILE} (each student's draw): grade --variants needs them",
              file=sys.stderr)
        return 0
    written = make_student_version(out, _notebooks(args), force=args.force, repository=args.binder_repo)
    for path in written:
        print(path)
    print(f"{len(written)} notebooks in {out / 'notebooks'}; to publish the students' Binder, push {out} as the "
          f"branch {STUDENT_REF} of {args.binder_repo}", file=sys.stderr)
    return 0


def _export_controller(args) -> int:
    from invpend.rig.export import export_controller

    options = {} if args.mode is None else {"mode": args.mode}
    if args.mode == "position":
        options.update(gains=(-args.k1, 0.0, 0.0, 0.0), step_m=args.step_m, step_time_s=args.step_time_s,
                       source=f"position loop of fig. 4, K1 = {args.k1:g} V/m")
    elif args.mode == "voltage":
        options.update(gains=(0.0, 0.0, 0.0, 0.0), voltage=args.volts, square_period_s=args.square_period_s,
                       source=f"voltage mode, {args.volts:g} V" + (f", square wave of period {args.square_period_s:g} s"
                                                                  if args.square_period_s else ""))
    for path in export_controller(Path(args.out_dir), case=args.case, dt=args.dt, force=args.force,
                                  estimator=args.estimator, baud=args.baud, **options):
        print(path)
    return 0


def _grade(args) -> int:
    from invpend.course.exercises.grader import run_cli

    return run_cli(args)


def _site(args) -> int:
    from invpend.course.site import build_site

    out = Path(args.out_dir)
    pages = build_site(out, _notebooks(args), lecturer=args.lecturer, repository=args.binder_repo,
                       ref=args.binder_ref, force=args.force)
    print(f"{len(pages)} pages in {out} (open {out / 'index.html'}; for the search, serve it: "
          f"python -m http.server -d {out})")
    return 0


def _record(args) -> int:
    import signal

    from invpend.rig.record import PortError, ProtocolError, record

    # the recorder catches these while it records and ends the run with every row kept; once it has
    # written the file, more of them (a Ctrl-C pressed again) change nothing
    for name in ("SIGINT", "SIGHUP", "SIGTERM"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    try:
        path, complete = record(args.port, args.kind, seconds=args.seconds, baud=args.baud, out_dir=args.out_dir,
                                timeout=args.timeout)
    except (PortError, ProtocolError) as exc:
        error_line("record", exc)
        return 2
    print(path)
    return 0 if complete else 1


def _plain(text: str) -> str:
    """``text`` without reStructuredText markup: ``code`` and :role:`name` become code and name."""
    return re.sub(r"(?::[\w:]+:)?`+([^`]+)`+", r"\1", text)


class _PlainHelp(argparse.HelpFormatter):
    """The help of every command, descriptions and option texts alike, without reStructuredText markup."""

    def _format_text(self, text):
        return super()._format_text(_plain(text))

    def _expand_help(self, action):
        return _plain(super()._expand_help(action))


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose help is plain text; the sub-command parsers are made of this class too."""

    def __init__(self, *args, formatter_class=_PlainHelp, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)


PROG = "python -m invpend"


def error_line(command: str, message) -> None:
    """The one form of a command's error on stderr: ``python -m invpend COMMAND: error: message``, one line."""
    print(f"{PROG} {command}: error: {' '.join(str(message).split())}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    """The command line's argument parser: one subcommand each, with its --help."""
    parser = _Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("course", help="write the course (notebooks, lab sheets, guides) into a folder, to open in JupyterLab")
    p.add_argument("out_dir", help="where (created if missing), e.g. invpend-course")
    p.add_argument("--force", action="store_true", help=_FORCE)
    p.set_defaults(func=_course)

    p = sub.add_parser("replicate", help="replication summary in the terminal and a Markdown report")
    p.add_argument("--report-dir", default="report", help="where the report goes (default: ./report)")
    p.add_argument("--force", action="store_true", help=_FORCE)
    p.add_argument("--table1", metavar="FILE", default=None,
                   help="evaluate with this Table 1: a CSV with columns symbol, value_si (as data/paper/table1.csv)")
    p.add_argument("--set", metavar="NAME=VALUE", action="append",
                   help="change one Table 1 value (m, L, J, eps, M, mu, G, g; SI units), after --table1; repeatable. "
                        "The report's header names every changed value")
    p.set_defaults(func=_replicate)

    p = sub.add_parser("make-data", help="regenerate the virtual rig's logs (synthetic, seeded)")
    p.add_argument("--out-dir", default=str(Path("data") / "virtual_rig"),
                   help="where (default: ./data/virtual_rig)")
    p.add_argument("--force", action="store_true", help=_FORCE)
    p.set_defaults(func=_make_data)

    p = sub.add_parser("student-version", help="the students' version: notebooks without solutions, a folder to "
                                               f"push as the branch {STUDENT_REF} (Binder)")
    p.add_argument("out_dir", help="a new folder outside the course's notebooks")
    p.add_argument("--notebooks", default=None, help=_NOTEBOOKS)
    p.add_argument("--binder-repo", default=REPOSITORY, metavar="OWNER/NAME",
                   help=f"the full course's GitHub repository, which Binder installs the package from (default {REPOSITORY})")
    p.add_argument("--variants", metavar="ROSTER.csv", default=None,
                   help="one folder per student of the roster (a CSV with an 'id' column), each with the student's own "
                        "virtual rig: recordings of a rig whose parameters come from the id and --secret-file")
    p.add_argument("--secret-file", default=None, metavar="FILE",
                   help="with --variants: a file holding the course secret (at least 16 characters; keep it, and "
                        "outside OUT)")
    p.add_argument("--force", action="store_true", help=_FORCE)
    p.set_defaults(func=_student_version)

    p = sub.add_parser("export-controller", help="C source of the rig's controller")
    p.add_argument("out_dir")
    p.add_argument("--case", type=int, default=2, help="Table 2 case whose gains to use (default 2)")
    p.add_argument("--dt", type=float, default=None,
                   help="sampling period [s] (default: the paper's, invpend.plant.paper.sampling_period())")
    p.add_argument("--estimator", choices=("differences", "kalman"), default="differences",
                   help="velocities by backward differences (default, section 6) or a steady-state Kalman filter "
                        "(writes invpend_kalman.c as well)")
    p.add_argument("--mode", choices=("balance", "position", "voltage"), default=None,
                   help="balance (default); position: the position loop v = K1 (r - x) of fig. 4 (lab L3); "
                        "voltage: a constant voltage or a square wave with the same guards (labs L0 and L2)")
    p.add_argument("--k1", type=float, default=50.0, help="position mode: K1 [V/m] (default 50, positive)")
    p.add_argument("--step-m", type=float, default=0.0, help="position mode: step of the set point [m]")
    p.add_argument("--step-time", dest="step_time_s", type=float, default=0.0,
                   help="position mode: time of the step [s]")
    p.add_argument("--volts", type=float, default=0.0,
                   help="voltage mode: the voltage [V] (default 0: the calibration logger of L0)")
    p.add_argument("--square-period", dest="square_period_s", type=float, default=0.0,
                   help="voltage mode: period [s] of a square wave of +/- VOLTS (default 0: constant)")
    p.add_argument("--baud", type=int, default=115200,
                   help="baud rate of the serial log line (default 115200); the log's line rate must fit in 75%% of it")
    p.add_argument("--force", action="store_true", help=_FORCE)
    p.set_defaults(func=_export_controller)

    p = sub.add_parser("grade", help="grade a class's notebooks: gradebook.csv and one feedback file per student",
                       description="Run each submission in its own sandbox (bubblewrap) and judge its answers with "
                                   "the answer key in this process; see notebooks/README.md, 'Grading a class'.")
    p.add_argument("submissions", nargs="?", help="folder with one sub-folder (or file-name prefix) per student")
    p.add_argument("--out", required=True, help="new folder for gradebook.csv, feedback/, students/ and hand_marking.csv "
                                                "(a rerun on the same folder resumes an unfinished run)")
    p.add_argument("--timeout", type=float, default=120.0, help="time limit per notebook [s] (default 120)")
    p.add_argument("--jobs", type=int, default=1, help="notebooks graded at once (default 1)")
    p.add_argument("--memory", type=int, default=4096, help="address-space limit per submission [MB] (default 4096)")
    p.add_argument("--recordings", help="folder with one sub-folder of rig recordings per student or group (named "
                                        "as in SUBMISSIONS): lab sheets are judged against the group's own")
    p.add_argument("--variants", metavar="ROSTER.csv", default=None,
                   help="the roster with the draws that student-version --variants wrote (OUT/_roster_draws.csv): "
                        "each student judged against the student's own rig; "
                        "an answer matching another student's rig is flagged (flags.csv)")
    p.add_argument("--secret-file", default=None, metavar="FILE", help="with --variants: the course secret's file")
    p.add_argument("--no-sandbox", action="store_true",
                   help="run the notebooks without a sandbox (only for notebooks you trust; no bwrap needed)")
    p.add_argument("--shard", help="grade only shard I of N of the sorted (student, notebook) list, as I/N")
    p.add_argument("--merge", nargs="+", metavar="OUT_i", help="join the gradebooks of these graded output folders instead")
    p.add_argument("--hand-marks", metavar="FILE", help="with --merge: a filled-in hand_marking.csv whose points are "
                                                        "added to the gradebook and the feedback")
    p.set_defaults(func=_grade)

    p = sub.add_parser("site", help="the course website: static HTML from the stored outputs, offline")
    p.add_argument("out_dir")
    p.add_argument("--notebooks", default=None, help=_NOTEBOOKS)
    p.add_argument("--lecturer", action="store_true", help="keep the solutions, marked (default: leave them out)")
    p.add_argument("--binder-repo", default=REPOSITORY, metavar="OWNER/NAME",
                   help=f"GitHub repository of the Binder links (default {REPOSITORY})")
    p.add_argument("--binder-ref", default=None, metavar="REF",
                   help=f"branch, tag or commit the Binder links open (default: {STUDENT_REF}, the students' "
                        f"version, for a public build; {COURSE_REF}, the full course, with --lecturer)")
    p.add_argument("--force", action="store_true", help=_FORCE)
    p.set_defaults(func=_site)

    p = sub.add_parser("record", help="record a controller's run from a serial port (protocol: data/rig/README.md)")
    p.add_argument("--port", required=True, help="serial device, e.g. /dev/ttyUSB0 or COM3")
    p.add_argument("--kind", required=True, help="the log kind the controller sends, e.g. balancing")
    p.add_argument("--seconds", type=float, default=None, help="stop after this many seconds of data")
    p.add_argument("--baud", type=int, default=115200, help="baud rate (default 115200)")
    p.add_argument("--out-dir", default=None, help="where to write (default: $INVPEND_RIG_DIR, else the nearest data/rig/ here or above, "
                        "else ./data/rig/)")
    p.add_argument("--timeout", type=float, default=2.0, help="seconds of silence that count as a dropped line")
    p.set_defaults(func=_record)
    return parser


def _interrupt_quietly():
    """On Ctrl-C, a process forked by the command (a worker) ends at once and silently, and this one
    raises KeyboardInterrupt as usual; returns the handler it replaced. A Ctrl-C that was to be ignored
    (a background job's) stays ignored."""
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        return signal.SIG_IGN
    main_pid = os.getpid()

    def on_interrupt(signum, frame):
        if os.getpid() != main_pid:
            os._exit(130)
        raise KeyboardInterrupt

    return signal.signal(signal.SIGINT, on_interrupt)


def main(argv=None) -> int:
    """Run one command; bad input, a refused file and Ctrl-C each end it with one line on stderr.

    Returns the exit status: the command's own, 2 for a ValueError or OSError (bad input from the
    user, a file it would overwrite, a folder it cannot write into), 130 for Ctrl-C.

    ``argv`` is the argument list (default ``sys.argv[1:]``).
    """
    args = build_parser().parse_args(argv)
    previous = _interrupt_quietly()
    try:
        return args.func(args)
    except KeyboardInterrupt:
        error_line(args.command, "interrupted (Ctrl-C)")
        return 130
    except (ValueError, OSError) as exc:
        error_line(args.command, exc)
        return 2
    finally:
        # a command that chose to ignore Ctrl-C (the recorder, once its file is safe) keeps it
        # ignored until the process ends: one pressed again while it exits changes nothing
        if signal.getsignal(signal.SIGINT) != signal.SIG_IGN:
            signal.signal(signal.SIGINT, previous)


if __name__ == "__main__":
    sys.exit(main())
