"""The command line refuses bad input with a message and exit code 2, never a traceback."""

import os
import subprocess
import sys
from pathlib import Path

from invpend.__main__ import main

REPO = Path(__file__).resolve().parent.parent


def test_make_data_refuses_the_recordings_folder(capsys):
    assert main(["make-data", "--out-dir", str(REPO / "data" / "rig")]) == 2
    err = capsys.readouterr().err
    assert "make-data: error:" in err and "recordings" in err and "Traceback" not in err


def test_make_data_writes_where_asked(tmp_path):
    assert main(["make-data", "--out-dir", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.csv")) == sorted(p.name for p in (REPO / "data" / "virtual_rig").glob("*.csv"))


def test_unknown_command_is_a_usage_error():
    proc = subprocess.run([sys.executable, "-m", "invpend", "fly"], capture_output=True, text=True)
    assert proc.returncode == 2 and "invalid choice: 'fly'" in proc.stderr


# ---------------------------------------------------------------- never clobber, one-line errors

import errno  # noqa: E402

import nbformat  # noqa: E402
import pytest  # noqa: E402

import invpend.course.replication.render as _render  # noqa: E402


def _toy_notebooks(root: Path) -> Path:
    src = root / "course"
    src.mkdir()
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1", metadata={"tags": ["solution"]}),
                                         nbformat.v4.new_markdown_cell("# toy")])
    nbformat.write(nb, src / "01_toy.ipynb")
    return src


@pytest.fixture
def quick_replicate(monkeypatch):
    """``replicate`` without evaluating the paper: no claims, the report still written."""
    monkeypatch.setattr(_render, "_evaluate_two_cores", lambda table1=None: ([], None, {}))
    monkeypatch.setattr(_render, "format_summary", lambda outcomes, **kw: "no claims")


def _commands(tmp_path):
    """Each writing command as (argv for an output folder, a file it writes there)."""
    src = _toy_notebooks(tmp_path)
    return {
        "export-controller": (lambda out: ["export-controller", str(out)], "invpend_controller.c"),
        "student-version": (lambda out: ["student-version", str(out), "--notebooks", str(src)], "notebooks/01_toy.ipynb"),
        "replicate": (lambda out: ["replicate", "--report-dir", str(out)], "report.md"),
    }


@pytest.mark.parametrize("command", ["export-controller", "student-version", "replicate"])
def test_commands_never_overwrite_a_file_they_did_not_write(tmp_path, capsys, quick_replicate, command):
    argv, name = _commands(tmp_path)[command]
    out = tmp_path / "out"
    # a user's own file of that name is refused, named, and left as it was
    (out / name).parent.mkdir(parents=True)
    (out / name).write_text("my own work\n")
    assert main(argv(out)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"refusing to overwrite {out / name}" in err and "--force" in err
    assert (out / name).read_text() == "my own work\n"
    # --force replaces it; then a second run replaces the command's own, unedited file silently
    assert main([*argv(out), "--force"]) == 0
    assert main(argv(out)) == 0
    # once edited, it is refused again
    with open(out / name, "a") as f:
        f.write("an edit\n")
    capsys.readouterr()
    assert main(argv(out)) == 2
    assert "edited since invpend wrote it" in capsys.readouterr().err
    assert (out / name).read_text().endswith("an edit\n")


@pytest.mark.parametrize("command", ["export-controller", "student-version", "replicate", "make-data"])
def test_folder_under_a_file_exits_2_with_one_line(tmp_path, capsys, quick_replicate, command):
    (tmp_path / "afile").write_text("")
    target = tmp_path / "afile" / "sub"
    argv = ["make-data", "--out-dir", str(target)] if command == "make-data" else _commands(tmp_path)[command][0](target)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"python -m invpend {command}: error:"), err
    assert "Traceback" not in err


@pytest.mark.parametrize("failure", [PermissionError(errno.EACCES, "Permission denied"),
                                     OSError(errno.EROFS, "Read-only file system")])
@pytest.mark.parametrize("command", ["export-controller", "student-version", "replicate", "make-data"])
def test_unwritable_or_read_only_folder_exits_2_with_one_line(tmp_path, capsys, monkeypatch, quick_replicate,
                                                              command, failure):
    # chmod does not stop root, so the refusal of the file system is simulated at mkdir
    def refuse(self, *a, **k):
        raise failure

    argv = (["make-data", "--out-dir", str(tmp_path / "new")] if command == "make-data"
            else _commands(tmp_path)[command][0](tmp_path / "new"))
    monkeypatch.setattr(Path, "mkdir", refuse)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and failure.strerror in err, err


def test_a_write_refused_half_way_exits_2(tmp_path, capsys, monkeypatch):
    def refuse(self, *a, **k):
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(Path, "write_bytes", refuse)
    assert main(["export-controller", str(tmp_path / "x")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_replicate_refuses_before_it_evaluates(tmp_path, capsys, monkeypatch):
    def evaluated():
        raise AssertionError("the claims were evaluated before the refusal")
    monkeypatch.setattr(_render, "_evaluate_two_cores", evaluated)
    (tmp_path / "report.md").write_text("my notes\n")
    assert main(["replicate", "--report-dir", str(tmp_path)]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    (tmp_path / "afile").write_text("")
    assert main(["replicate", "--report-dir", str(tmp_path / "afile" / "sub")]) == 2


# ---------------------------------------------------------------- Ctrl-C, one error form, plain help

import invpend.__main__ as _main  # noqa: E402


def test_ctrl_c_ends_a_command_in_one_line_with_status_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(_main, "_site", interrupted)
    assert main(["site", "out"]) == 130
    assert capsys.readouterr().err == "python -m invpend site: error: interrupted (Ctrl-C)\n"


_INTERRUPTIBLE = """
import concurrent.futures, multiprocessing, signal, sys, time
import invpend.__main__ as m
signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal, whatever started this test

def slow(args):  # a command that works on two processes, as replicate does
    pool = concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))
    future = pool.submit(time.sleep, 60)
    time.sleep(0.5)
    print("ready", flush=True)
    return future.result()

m._make_data = slow
sys.exit(m.main(["make-data"]))
"""


def test_ctrl_c_from_the_terminal_ends_a_command_and_its_workers_in_one_line():
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-c", _INTERRUPTIBLE], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        assert proc.stdout.readline() == "ready\n"
        time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C does: the whole foreground group
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130
    assert err == "python -m invpend make-data: error: interrupted (Ctrl-C)\n"


def test_every_error_has_one_form(capsys):
    _main.error_line("grade", ValueError("no such\nfolder:  x"))
    assert capsys.readouterr().err == "python -m invpend grade: error: no such folder: x\n"
    # argparse's own errors of a command take the same prefix
    with pytest.raises(SystemExit):
        main(["export-controller", "out", "--case", "two"])
    assert "python -m invpend export-controller: error: argument --case" in capsys.readouterr().err


def test_help_shows_no_restructuredtext_markup(capsys):
    import argparse

    parser = _main.build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for argv in ([], *([name] for name in commands)):
        with pytest.raises(SystemExit):
            main([*argv, "--help"])
        text = capsys.readouterr().out
        assert "usage: python -m invpend" in text and "`" not in text, argv
    # the markup that a plain argparse parser would show
    raw = argparse.ArgumentParser(prog="x", description="Run ``python -m invpend`` (see :func:`invpend.simulate`).")
    assert "``python -m invpend``" in raw.format_help()
    plain = _main._Parser(prog="x", description=raw.description)
    plain.add_argument("--dt", help="the period of :func:`invpend.plant.paper.sampling_period` or ``--dt``")
    assert "Run python -m invpend (see invpend.simulate)." in plain.format_help()
    assert "invpend.plant.paper.sampling_period or --dt" in " ".join(plain.format_help().split())


def test_export_controller_writes_the_voltage_mode_and_refuses_a_square_wave_too_fast(tmp_path, capsys):
    assert main(["export-controller", str(tmp_path / "v"), "--mode", "voltage", "--volts", "2",
                 "--square-period", "0.5"]) == 0
    header = (tmp_path / "v" / "invpend_controller.h").read_text()
    assert "#define INVPEND_VOLTAGE_MODE 1" in header and "#define INVPEND_VOLTAGE (2.0)" in header
    assert "#define INVPEND_SQUARE_PERIOD_S (0.5)" in header
    capsys.readouterr()
    assert main(["export-controller", str(tmp_path / "w"), "--mode", "voltage", "--square-period", "0.001"]) == 2
    assert "square_period_s" in capsys.readouterr().err


def test_a_command_that_ignores_ctrl_c_keeps_it_ignored_while_the_process_ends(monkeypatch):
    import signal

    import invpend.__main__ as cli

    before = signal.getsignal(signal.SIGINT)

    def ignores(args):  # as the recorder does once its file is written
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        return 0

    monkeypatch.setattr(cli, "_make_data", ignores)
    try:
        assert cli.main(["make-data"]) == 0
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)
    monkeypatch.setattr(cli, "_make_data", lambda args: 0)
    assert cli.main(["make-data"]) == 0 and signal.getsignal(signal.SIGINT) == before


def test_a_bad_table1_setting_has_the_one_error_form(tmp_path, capsys):
    """``replicate --set`` and ``--table1`` refusals print the same one line as every command's errors (they printed
    ``replicate: error:`` before)."""
    assert main(["replicate", "--set", "J=-1", "--report-dir", str(tmp_path / "r")]) == 2
    assert capsys.readouterr().err == "python -m invpend replicate: error: J must be positive, got -1.0\n"
    assert main(["replicate", "--table1", str(tmp_path / "none.csv"), "--report-dir", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err == f"python -m invpend replicate: error: --table1 {tmp_path / 'none.csv'}: cannot read it (No such file or directory)\n"
    assert not (tmp_path / "r").exists()
