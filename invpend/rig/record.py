"""The recorder: a controller's run on a serial line, written as a log of the course's format.

``python -m invpend record --port DEVICE --kind KIND [--seconds S] [--baud B]`` reads the line
protocol of ``data/rig/README.md`` ("The serial line protocol"): ``S invpend-log 1``, header
lines ``H key: value``, the column line ``C ...``, data rows ``D ...`` and ``E reason``. It
validates as it goes — the header with the reader's rules when the column line arrives (its
kind must be KIND), every row as it arrives (fields, numbers, time increasing, codes of the
converter's range) — shows the progress, and writes ``<kind>_<date-time>.csv`` into the
recordings folder, never over an existing file. A run cut short (the line silent for
``timeout`` seconds or gone, Ctrl-C, a row that breaks the rules) is written with the rows
received and ``incomplete: true``.

:class:`LineParser` is the protocol without the serial port (fed line by line);
:func:`record` adds the port (pyserial), the clock and the file.
"""

from __future__ import annotations

import datetime as _dt
import math
import sys
import time
from pathlib import Path

import numpy as np

from .logs import CODE_COLUMNS, COLUMN_LABELS, KINDS, LogFormatError, converter, format_log, parse_header, parse_row
from .store import recordings_dir

__all__ = ["LineParser", "ProtocolError", "PortError", "record", "PROTOCOL_VERSION", "DEFAULT_BAUD", "MAX_ROWS"]

PROTOCOL_VERSION = 1
DEFAULT_BAUD = 115200
#: The recorder keeps at most this many rows (about 2 hours at 3.66 ms); then it stops, incomplete.
MAX_ROWS = 2_000_000
#: The longest line accepted [bytes]: a longer one is a protocol error (bounded memory).
MAX_LINE = 4096


class ProtocolError(ValueError):
    """A line that breaks the serial protocol or the log format; the message names the line."""


class PortError(OSError):
    """The serial port cannot be opened: it does not exist, is busy, or pyserial is missing."""


class LineParser:
    """The serial protocol of ``data/rig/README.md``, one line at a time.

    Parameters
    ----------
    kind : str
        The log kind expected (one of :data:`invpend.rig.KINDS`).
    seconds : float, optional
        Stop after this many seconds of data (the ``t`` column); None: until ``E``.
    source : str
        Names the line source in error messages (e.g. the port).
    max_rows : int

    Attributes
    ----------
    started, finished : bool
    header : dict or None
        The validated header (after the ``C`` line).
    names : tuple or None
        The columns' short names.
    rows : list of list of float
    end : str or None
        The ``E`` line's reason, or ``"seconds"``.
    lineno : int
        Lines received.
    """

    def __init__(self, kind: str, seconds: float | None = None, source: str = "serial line", max_rows: int = MAX_ROWS):
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}; got {kind!r}")
        if seconds is not None:
            if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not math.isfinite(seconds) \
                    or seconds <= 0:
                raise ValueError(f"seconds must be a positive number, got {seconds!r}")
        self.kind, self.seconds, self.source, self.max_rows = kind, seconds, source, int(max_rows)
        self.started = self.finished = False
        self.header_lines: list[str] = []
        self.header = None
        self.names = None
        self.rows: list[list[float]] = []
        self.end = None
        self.lineno = 0
        self._levels = {}
        self.start_date = None

    def _error(self, message: str) -> ProtocolError:
        return ProtocolError(f"{self.source}: line {self.lineno}: {message}")

    def feed(self, line: str) -> bool:
        """Take one line (without its newline); True once the run is over.

        Raises
        ------
        ProtocolError
            For a line that breaks the protocol or the log format (the rows before it are kept).
        """
        self.lineno += 1
        line = line.rstrip("\r")
        if self.finished:
            return True
        if not line.strip() or line.startswith("#"):
            return False
        tag, _, rest = line.partition(" ")
        if not self.started:
            if tag == "S":
                if rest.strip() != f"invpend-log {PROTOCOL_VERSION}":
                    raise self._error(f"unknown protocol {rest.strip()!r}; this recorder speaks 'invpend-log "
                                      f"{PROTOCOL_VERSION}'")
                self.started = True
                self.start_date = _dt.datetime.now().isoformat(timespec="seconds")
            return False  # anything before S is ignored
        if tag == "S":
            raise self._error("a new run started before this one ended")
        if tag == "H":
            if self.header is not None:
                raise self._error("header line after the column line")
            self.header_lines.append("# " + rest)
            return False
        if tag == "C":
            if self.header is not None:
                raise self._error("a second column line")
            self._take_header(rest)
            return False
        if tag == "D":
            if self.header is None:
                raise self._error("data row before the column line")
            return self._take_row(rest)
        if tag == "E":
            self.end = rest.strip() or "stop"
            self.finished = True
            return True
        raise self._error(f"unknown line {line[:40]!r}: lines start with S, H, C, D, E or #")

    def _take_header(self, column_line):
        lines = list(self.header_lines)
        keys = {ln[2:].partition(":")[0].strip() for ln in lines}
        if "format_version" not in keys:
            lines.insert(0, "# format_version: 1")
        if "date" not in keys:
            lines.append(f"# date: {self.start_date}")
        try:
            header, names = parse_header(lines + [column_line], f"{self.source} (header)")
        except LogFormatError as exc:
            raise self._error(f"the header is not valid: {exc.reason}") from None
        if header["kind"] != self.kind:
            raise self._error(f"the controller sends kind {header['kind']!r}, --kind asks for {self.kind!r}")
        for name in names:
            if name in CODE_COLUMNS:
                self._levels[names.index(name)] = converter(header, "dac" if name == "v_code" else "adc").levels
        self.header, self.names = header, names

    def _take_row(self, text) -> bool:
        try:
            row = parse_row(text, self.names, self.source, self.lineno)
        except LogFormatError as exc:
            raise self._error(exc.reason) from None
        if self.rows and not row[0] > self.rows[-1][0]:
            raise self._error(f"time not strictly increasing: t = {row[0]!r} after {self.rows[-1][0]!r}")
        for j, levels in self._levels.items():
            if row[j] != round(row[j]) or not 0 <= row[j] < levels:
                raise self._error(f"{COLUMN_LABELS[self.names[j]]}: {row[j]!r} is not a word of the converter "
                                  f"(an integer 0..{levels - 1})")
        self.rows.append(row)
        if self.seconds is not None and row[0] - self.rows[0][0] >= self.seconds:
            self.end, self.finished = "seconds", True
        elif len(self.rows) >= self.max_rows:
            raise self._error(f"more than {self.max_rows} rows: stopped to bound the memory")
        return self.finished

    @property
    def duration(self) -> float:
        """Seconds of data received."""
        return self.rows[-1][0] - self.rows[0][0] if self.rows else 0.0

    def log(self, incomplete: bool) -> tuple[dict, dict]:
        """The header and columns of what was received (for :func:`invpend.rig.format_log`).

        Raises
        ------
        ProtocolError
            If no row arrived (nothing to keep).
        """
        if self.header is None or not self.rows:
            raise ProtocolError(f"{self.source}: nothing to keep: " +
                                ("no run started" if not self.started else
                                 "no column line received" if self.header is None else "no data rows received"))
        header = dict(self.header)
        if self.end is not None:
            header["end"] = self.end
        if incomplete:
            header["incomplete"] = True
        data = np.array(self.rows, dtype=float)
        return header, {name: data[:, j] for j, name in enumerate(self.names)}


def _open_port(port: str, baud: int):
    try:
        import serial
    except ImportError:
        raise PortError("the recorder needs pyserial: pip install pyserial (or the course's environment.txt)") from None
    try:
        return serial.Serial(port, baud, timeout=0.05, exclusive=True)
    except serial.SerialException as exc:
        errno = getattr(exc, "errno", None)
        text = str(exc)
        if errno == 2 or "No such file" in text or "could not open port" in text and "FileNotFound" in text:
            raise PortError(f"port {port}: no such device (is the cable plugged in? on Linux the port is e.g. "
                            "/dev/ttyUSB0, on Windows COM3)") from None
        if errno in (16, 11) or "busy" in text.lower() or "lock" in text.lower() or "Access is denied" in text:
            raise PortError(f"port {port} is busy: another program (a terminal, another recorder) has it open") from None
        raise PortError(f"port {port}: cannot open it: {text}") from None
    except (OSError, ValueError) as exc:
        raise PortError(f"port {port}: cannot open it: {exc}") from None


def _free_path(folder: Path, kind: str, when: str) -> tuple[Path, object]:
    """A new file ``<kind>_<when>.csv`` (``_2``, ``_3``, ... if taken), created exclusively."""
    stem = f"{kind}_{when.replace(':', '-')}"
    for n in range(1, 10_000):
        path = folder / (f"{stem}.csv" if n == 1 else f"{stem}_{n}.csv")
        try:
            return path, path.open("x", encoding="utf-8", newline="\n")
        except FileExistsError:
            continue
    raise FileExistsError(f"{folder}: no free file name for {stem}")


def _write(parser: LineParser, out_dir: Path, incomplete: bool) -> Path:
    header, columns = parser.log(incomplete)
    text = format_log(header, columns)
    path, f = _free_path(out_dir, parser.kind, header["date"] if header["date"] != "synthetic" else parser.start_date)
    with f:
        f.write(text)
    return path


def record(port: str, kind: str, seconds: float | None = None, baud: int = DEFAULT_BAUD, out_dir=None,
           timeout: float = 2.0, wait: float = 30.0, progress=None) -> tuple[Path, bool]:
    """Record one run of a controller on a serial port into a new log file.

    Parameters
    ----------
    port : str
        The serial device (``/dev/ttyUSB0``, ``COM3``, a pseudo-terminal).
    kind : str
        The log kind expected (the controller's header must say the same).
    seconds : float, optional
        Stop after this many seconds of data.
    baud : int
    out_dir : str or Path, optional
        Where to write; default the recordings folder (``INVPEND_RIG_DIR``, else ``data/rig/``).
    timeout : float
        Seconds of silence after the run started that count as a dropped line.
    wait : float
        Seconds to wait for the run to start.
    progress : file, optional
        Where the progress goes (default stderr); None-like ``False`` for silence.

    Returns
    -------
    path : Path
        The log written.
    complete : bool
        False when the run was cut short (``incomplete: true`` in the file).

    Raises
    ------
    PortError
        If the port does not exist, is busy, or pyserial is missing.
    ProtocolError
        If nothing can be kept (no run, no header, no rows) or a line broke the protocol
        (then the rows before it are written first and the message names the file).
    ValueError
        For a bad argument.
    """
    parser = LineParser(kind, seconds, source=str(port))
    _check_port_args(baud, timeout, wait)
    folder = recordings_dir(out_dir)
    if not folder.is_dir():
        raise FileNotFoundError(f"the recordings folder {folder} does not exist")
    out = sys.stderr if progress is None else progress
    ser = _open_port(port, baud)
    try:
        cut, problem = _read_run(ser, parser, port, timeout, wait, out)
    finally:
        ser.close()
    complete = cut is None and problem is None
    if problem is not None and not parser.rows:
        raise problem  # nothing received that could be kept: the reason is the bad line
    path = _write(parser, folder, incomplete=not complete)
    if out:
        state = "complete" if complete else f"INCOMPLETE ({cut or 'a bad line'})"
        out.write(f"\rrecorded {kind}: {parser.duration:.1f} s, {len(parser.rows)} rows, {state}: {path}\n")
        out.flush()
    if problem is not None:
        raise ProtocolError(f"{problem} (the {len(parser.rows)} rows before it are kept in {path})")
    return path, complete


def _check_port_args(baud, timeout, wait):
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise ValueError(f"baud must be a positive integer, got {baud!r}")
    for name, value in (("timeout", timeout), ("wait", wait)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")


def _read_run(ser, parser: LineParser, port, timeout, wait, out):
    """Read the port into ``parser`` until the run ends; returns (cut, problem): why the run was cut
    short (None if it was not) and the ProtocolError of a bad line (None if there was none)."""
    buf = b""
    started_at = last_data = time.monotonic()
    last_report = 0.0
    try:
        while not parser.finished:
            try:
                chunk = ser.read(4096)
            except Exception as exc:  # the device went away (pyserial raises SerialException, OSError)
                return f"the line dropped ({exc})", None
            now = time.monotonic()
            if chunk:
                last_data = now
                buf, problem = _feed_lines(parser, buf + chunk, port)
                if problem is not None:
                    return None, problem
            elif not parser.started and now - started_at > wait:
                raise ProtocolError(f"{port}: no run started within {wait:g} s (no 'S invpend-log 1' line)")
            elif parser.started and now - last_data > timeout:
                return f"the line was silent for {timeout:g} s", None
            if out and parser.rows and now - last_report > 0.5:
                last_report = now
                out.write(f"\rrecording {parser.kind}: {parser.duration:6.1f} s, {len(parser.rows)} rows")
                out.flush()
    except KeyboardInterrupt:
        return "interrupted", None
    return None, None


def _feed_lines(parser: LineParser, buf: bytes, port):
    """Feed the whole lines of ``buf`` to ``parser``; returns (the rest of buf, ProtocolError or None)."""
    while b"\n" in buf and not parser.finished:
        raw, buf = buf.split(b"\n", 1)
        try:
            parser.feed(raw.decode("ascii"))
        except UnicodeDecodeError:
            parser.lineno += 1
            return buf, ProtocolError(f"{port}: line {parser.lineno}: not ASCII text")
        except ProtocolError as exc:
            return buf, exc
    if len(buf) > MAX_LINE:
        return buf, ProtocolError(f"{port}: line {parser.lineno + 1}: longer than {MAX_LINE} bytes")
    return buf, None
