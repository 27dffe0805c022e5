"""The CSV formats of the package: loads and observations in, simulated trajectories out.

Input format (:func:`read_csv`; one header row, comma-separated, UTF-8, a byte-order mark
allowed):

- ``time``: sample time, s; strictly increasing within each recording. Required.
- ``load`` (%MVC, 0 to 100) or ``torque`` (N·m, with ``--mvt``): the target load, held until
  the next row. One of the two is required. A blank cell continues the previous row's load,
  so a rating can be placed at any time.
- ``borg``: Borg CR10 rating (>= 0); ``MF``, ``MA``, ``MR``: observed compartments, %MVC.
  Optional; a blank cell (or ``NaN``) means "not observed".
- ``recording``: id of the subject or condition the row belongs to. Optional; rows with the
  same id form one recording, in file order.

Column names are case-insensitive.

Output format (:func:`format_trajectories`, :meth:`threecc.Trajectory.to_csv`, ``threecc
simulate``): ``[recording,] time, load, MA, MF, MR, borg`` with every number written exactly
(``repr``), ``borg`` being ``slope * MF``. Such a file is valid input: read back, it gives the
same times, loads and compartments, bit for bit.
"""

from __future__ import annotations

import csv
import difflib
import io
import math
import os
import stat
from dataclasses import dataclass, field

import numpy as np

from threecc.command_line import UsageError

COLUMNS = ("time", "load", "torque", "borg", "MF", "MA", "MR", "recording")
OBSERVATION_COLUMNS = ("borg", "MF", "MA", "MR")
_CANONICAL = {name.lower(): name for name in COLUMNS}


@dataclass
class CSVTable:
    """Recordings read from a CSV file by :func:`read_csv`, in order of first appearance.

    Attributes
    ----------
    path : str
        The file read.
    names : list of str
        Recording ids (``""`` for a file without a ``recording`` column).
    t, load : list of ndarray
        Per recording: sample times, s, and the load held from each, %MVC (a ``torque``
        column already converted with `mvt`).
    observations : list of dict of str to ndarray
        Per recording: the observed columns among ``borg``, ``MF``, ``MA``, ``MR``, NaN
        where a cell is blank.
    has_recording_column : bool
    """

    path: str
    names: list[str] = field(default_factory=list)
    t: list[np.ndarray] = field(default_factory=list)
    load: list[np.ndarray] = field(default_factory=list)
    observations: list[dict[str, np.ndarray]] = field(default_factory=list)
    has_recording_column: bool = False

    @property
    def observed_kinds(self) -> list[str]:
        """The observation columns holding at least one value, in the order of the format."""
        return [
            kind
            for kind in OBSERVATION_COLUMNS
            if any(np.any(~np.isnan(obs[kind])) for obs in self.observations if kind in obs)
        ]


def _suggest(name: str) -> str:
    match = difflib.get_close_matches(name.lower(), list(_CANONICAL), n=1, cutoff=0.6)
    return f" (did you mean {_CANONICAL[match[0]]!r}?)" if match else ""


def _number(cell: str, line: int, column: str, path: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise UsageError(
            f"{path}, line {line}, column {column!r}: {cell!r} is not a number"
        ) from None
    if not math.isfinite(value):
        raise UsageError(f"{path}, line {line}, column {column!r}: {cell!r} is not finite")
    return value


def read_csv(path: str | os.PathLike, *, mvt: float | None = None) -> CSVTable:
    """Read and validate a CSV file of loads and observations (the format of ``threecc fit``).

    Parameters
    ----------
    path : str or os.PathLike
    mvt : float, optional
        Maximum torque, N·m, for a file with a ``torque`` column (load = 100 torque / mvt).

    Returns
    -------
    CSVTable

    Raises
    ------
    ValueError
        For every problem, with the file, line and column in the message (a
        :class:`threecc.command_line.UsageError`, the command line's one-line message).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from threecc import Recording, read_csv
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "ratings.csv"
    >>> _ = path.write_text("time,load,borg\\n0,30,\\n60,0,3.5\\n90,30,1\\n")
    >>> table = read_csv(path)
    >>> table.t[0].tolist(), table.load[0].tolist()
    ([0.0, 60.0, 90.0], [30.0, 0.0, 30.0])
    >>> recording = Recording(table.t[0], table.load[0], **table.observations[0])
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as handle:
            raw = handle.read()
    except OSError as error:
        raise UsageError(f"cannot read {path!r}: {error.strerror}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise UsageError(
            f"{path}: not UTF-8 text (byte 0x{raw[error.start]:02x} at offset {error.start})"
        ) from None
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as error:
        raise UsageError(f"{path}: not valid CSV: {error}") from None
    numbered = [(i + 1, row) for i, row in enumerate(rows) if any(c.strip() for c in row)]
    if not numbered:
        raise UsageError(f"{path}: the file is empty; it needs a header row and data rows")
    header_line, header = numbered[0]
    columns = []
    for cell in header:
        name = cell.strip()
        canonical = _CANONICAL.get(name.lower())
        if canonical is None:
            shown = name if name else "(blank)"
            raise UsageError(
                f"{path}, line {header_line}: unknown column {shown!r}{_suggest(name)}; "
                f"columns are {', '.join(COLUMNS)}"
            )
        if canonical in columns:
            raise UsageError(f"{path}, line {header_line}: column {canonical!r} appears twice")
        columns.append(canonical)
    if "time" not in columns:
        raise UsageError(f"{path}: missing column 'time' (s)")
    if "load" in columns and "torque" in columns:
        raise UsageError(f"{path}: give either a 'load' or a 'torque' column, not both")
    if "load" not in columns and "torque" not in columns:
        raise UsageError(f"{path}: missing column 'load' (%MVC) or 'torque' (N·m, with --mvt)")
    load_column = "load" if "load" in columns else "torque"
    if load_column == "torque" and mvt is None:
        raise UsageError(f"{path}: a 'torque' column needs --mvt (the maximum torque, N·m)")
    if load_column == "load" and mvt is not None:
        raise UsageError(f"{path}: --mvt applies to a 'torque' column; this file has 'load'")
    data_rows = numbered[1:]
    if not data_rows:
        raise UsageError(f"{path}: no data rows after the header")

    table = CSVTable(path=path, has_recording_column="recording" in columns)
    index_of: dict[str, int] = {}
    collected: list[dict] = []
    for line, row in data_rows:
        if len(row) != len(columns):
            raise UsageError(
                f"{path}, line {line}: {len(row)} cells, but the header has {len(columns)}"
            )
        cells = {name: cell.strip() for name, cell in zip(columns, row, strict=True)}
        name = cells.get("recording", "")
        if table.has_recording_column and not name:
            raise UsageError(f"{path}, line {line}: blank 'recording' id")
        if name not in index_of:
            index_of[name] = len(collected)
            collected.append({"t": [], "load": [], "lines": [], "obs": {}})
        rec = collected[index_of[name]]
        label = f" of recording {name!r}" if name else ""
        if not cells["time"]:
            raise UsageError(f"{path}, line {line}: blank 'time'")
        time = _number(cells["time"], line, "time", path)
        if rec["t"] and not time > rec["t"][-1]:
            raise UsageError(
                f"{path}, line {line}: time {cells['time']} does not increase (the previous "
                f"row{label}, line {rec['lines'][-1]}, has {rec['t'][-1]:g} s)"
            )
        cell = cells[load_column]
        if not cell:
            if not rec["load"]:
                raise UsageError(
                    f"{path}, line {line}: blank {load_column!r} in the first row{label}; "
                    "a blank load continues the previous one, so the first needs a value"
                )
            load = rec["load"][-1]
        else:
            value = _number(cell, line, load_column, path)
            if load_column == "torque":
                load = 100.0 * value / mvt
                if not 0.0 <= load <= 100.0:
                    raise UsageError(
                        f"{path}, line {line}: torque {cell} N·m is {load:.4g} %MVC of --mvt "
                        f"{mvt:g} N·m, outside [0, 100]"
                    )
            else:
                load = value
                if not 0.0 <= load <= 100.0:
                    raise UsageError(f"{path}, line {line}: load {cell} is outside [0, 100] %MVC")
        for kind in OBSERVATION_COLUMNS:
            if kind not in columns:
                continue
            cell = cells[kind]
            if not cell or cell.lower() == "nan":
                value = math.nan
            else:
                value = _number(cell, line, kind, path)
                if kind == "borg" and value < 0.0:
                    raise UsageError(f"{path}, line {line}: borg rating {cell} is negative")
                if kind != "borg" and not 0.0 <= value <= 100.0:
                    raise UsageError(f"{path}, line {line}: {kind} {cell} is outside [0, 100] %MVC")
            rec["obs"].setdefault(kind, []).append(value)
        rec["t"].append(time)
        rec["load"].append(load)
        rec["lines"].append(line)
    for name, rec in zip(index_of, collected, strict=True):
        if len(rec["t"]) < 2:
            which = f"recording {name!r}" if name else "the file"
            raise UsageError(f"{path}: {which} has a single row; it needs at least two times")
        table.names.append(name)
        table.t.append(np.array(rec["t"]))
        table.load.append(np.array(rec["load"]))
        table.observations.append({k: np.array(v) for k, v in rec["obs"].items()})
    return table


OUTPUT_COLUMNS = ("time", "load", "MA", "MF", "MR", "borg")


def format_trajectories(trajectories, *, names=None, slope: float = 0.3) -> str:
    """CSV text of simulated trajectories in the output format of this module's docstring.

    Parameters
    ----------
    trajectories : sequence of Trajectory
    names : sequence of str, optional
        One id per trajectory: adds a first ``recording`` column.
    slope : float, default 0.3
        Of the ``borg`` column, ``slope * MF``.
    """
    if names is not None and len(names) != len(trajectories):
        raise ValueError(f"{len(names)} names for {len(trajectories)} trajectories")
    header = ["recording", *OUTPUT_COLUMNS] if names is not None else list(OUTPUT_COLUMNS)
    lines = [",".join(header)]
    for i, trajectory in enumerate(trajectories):
        table = trajectory.as_table(slope=slope)
        prefix = _csv_cell(names[i]) + "," if names is not None else ""
        for row in zip(*(table[name] for name in OUTPUT_COLUMNS), strict=True):
            lines.append(prefix + ",".join(repr(float(v)) for v in row))
    return "\n".join(lines) + "\n"


def _csv_cell(text: str) -> str:
    if any(c in text for c in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


def same_file(a: str, b: str) -> bool:
    """Whether two paths name the same file (existing or not)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_output(path: str, inputs: list[str], option: str) -> None:
    """Refuse outputs that would overwrite an input or cannot be written."""
    for source in inputs:
        if same_file(path, source):
            raise UsageError(f"{option} {path!r} is an input file; refusing to overwrite it")
    if os.path.isdir(path):
        raise UsageError(f"{option} {path!r} is a directory")
    if os.path.exists(path) and not stat.S_ISREG(os.stat(path).st_mode):
        # A device or pipe is written in place (threecc.files), so its own permission counts.
        if not os.access(path, os.W_OK):
            raise UsageError(f"{option} {path!r} is not writable")
        return
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UsageError(f"{option} {path!r}: the directory {folder!r} does not exist")
    if not os.access(folder, os.W_OK):
        raise UsageError(f"{option} {path!r}: the directory {folder!r} is not writable")
