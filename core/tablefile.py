"""Tables read from measured files: a CSV or ASAM MDF4 trace in place of an inline table.

A table parameter that allows it (listed in its block's ``measured_tables``: the tables of
``torque_source``, ``force_source``, ``signal_table``, ``speed_source`` and the engine's
``full_load``) may name a file instead of listing rows::

    table: {file: bench.csv, x: time, y: torque}       # CSV columns by name
    table: {file: trace.mf4, y: EngineTorque}          # MDF4: x is the channel's time axis
    table: {file: bench.csv, y: torque, y_unit: N m}   # a column without a unit

Keys: ``file`` (relative to the model file's folder, also for ``--set``), ``x`` and ``y``
(column or channel names), ``x_unit`` and ``y_unit`` (units where the file gives none;
where it gives one, they must agree with it), ``group`` (MDF4: the channel group, where a
channel name occurs in several).

**CSV**: one header row of column names, each with its unit in brackets
(``time [s],torque [N m]``: what ``rattle export --to csv`` writes; pandas reads it as it
is), then one row of numbers per line; comma, semicolon or tab separated (taken from the
header); blank lines and lines starting with ``#`` are skipped. ``x`` defaults to the first
column, ``y`` to the second where there are exactly two.

**MDF4** (needs asammdf: ``pip install 'rattle[mdf]'``): ``y`` names a channel; ``x``
defaults to its group's master channel (the time, s); another ``x`` must be a channel of
the same group, on the same time stamps. Units come from the channels.

Units are read as in the model file (``core/units.py``), with the spellings of bench
tools: ``Nm`` is N m, ``U/min`` and ``1/min`` are rpm (a speed in revolutions per minute),
``1`` is dimensionless, ``-`` (or nothing) is no unit. A unit is required: from the file,
or the model's ``x_unit`` / ``y_unit``. The values are converted to the block's SI units
(:meth:`MeasuredTable.in_si`); x must increase strictly. The file's SHA-256 is part of the
table's text form, which the result file keeps under ``/model/parameters/BLOCK``.
"""
import csv
import difflib
import functools
import hashlib
import math
from pathlib import Path

import numpy as np

KEYS = ("file", "x", "y", "x_unit", "y_unit", "group")

#: largest measured file read (bytes) and most rows of one table
MAX_FILE_BYTES = 2**30
MAX_ROWS = 10_000_000

#: unit spellings of test-bench tools, and what they mean
ALIASES = {"Nm": "N m", "U/min": "rpm", "1/min": "rpm", "-": None, "": None}


class TableFileError(ValueError):
    """A bad measured table; ``key`` is the key of the table mapping it concerns."""

    def __init__(self, key, message):
        self.key = key
        super().__init__(message)


def is_file_table(raw):
    """True if a table parameter's value names a file (``{file: ...}``)."""
    return isinstance(raw, dict) and "file" in raw


class MeasuredTable:
    """A two-column trace read from a file, in the file's units (see :meth:`in_si`).

    Its text form (file, SHA-256, columns, units, rows) is what the result file stores as
    the table parameter's attribute under ``/model/parameters/BLOCK``."""

    __slots__ = ("file", "sha256", "x_name", "y_name", "x", "y", "x_unit", "y_unit",
                 "where")

    def __init__(self, file, sha256, names, values, units, where):
        self.file = file  # as written in the model
        self.sha256 = sha256
        self.x_name, self.y_name = names
        self.x, self.y = values
        self.x_unit, self.y_unit = units  # the file's (or the model's) unit text, or None
        self.where = where  # row -> "line 12" / "sample 11", for messages

    def __repr__(self):
        return (f"{self.file} (sha256 {self.sha256}; x {self.x_name} "
                f"[{self.x_unit or '?'}], y {self.y_name} [{self.y_unit or '?'}], "
                f"{len(self.x)} rows)")

    __str__ = __repr__

    def in_si(self, x_unit, y_unit):
        """(x, y) as float64 arrays in the SI units ``x_unit`` and ``y_unit`` (pint
        strings; ``"1"`` dimensionless). Raises :class:`TableFileError`: no unit, a unit
        of another dimension, x not strictly increasing."""
        xs = _convert(self, "x", self.x_name, self.x, self.x_unit, x_unit)
        ys = _convert(self, "y", self.y_name, self.y, self.y_unit, y_unit)
        bad = np.flatnonzero(np.diff(xs) <= 0)
        if len(bad):
            i = int(bad[0])
            raise TableFileError("x", f"{self.file}: x values must increase strictly: "
                                      f"{self.x_name} = {float(self.x[i + 1])!r} at "
                                      f"{self.where(i + 1)} follows {float(self.x[i])!r} at "
                                      f"{self.where(i)}")
        return xs, ys


def _convert(table, key, name, values, unit, target):
    """``values`` (in ``unit``) in the SI unit ``target``."""
    from .units import to_si

    if unit is None:
        raise TableFileError(key, f"{table.file}: {name!r} has no unit; give it in the file "
                                  f"(a CSV header '{name} [UNIT]') or with {key}_unit")
    if unit == "1":
        if target not in ("", "1"):
            raise TableFileError(key, f"{table.file}: {name!r} is dimensionless [1], "
                                      f"expected [{target}]")
        hi, lo = 1.0, 0.0
    else:
        try:
            hi = to_si(f"1 {unit}", target)
            lo = to_si(f"0 {unit}", target)
        except ValueError as exc:
            raise TableFileError(key, f"{table.file}: {name!r} is in {unit!r}, expected "
                                      f"[{target}]: {exc}") from None
    scale = hi - lo
    if scale == 1.0 and lo == 0.0:
        return np.array(values, dtype=np.float64)  # already SI: the values as written
    return values * scale if lo == 0.0 else values * scale + lo


def _unit(text):
    """A unit as written in a file or the model, with the bench tools' spellings
    (ALIASES); None where none is given."""
    if text is None:
        return None
    text = str(text).strip()
    return ALIASES.get(text, text)


def load(raw, base_dir):
    """The :class:`MeasuredTable` that ``raw`` (``{file: ..., x: ..., y: ...}``) names,
    the file relative to ``base_dir``. Raises :class:`TableFileError`."""
    for key in raw:
        if key not in KEYS:
            close = difflib.get_close_matches(str(key), KEYS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise TableFileError(key, f"unknown key {key!r} of a table from a file{hint}; "
                                      f"keys: {', '.join(KEYS)}")
    for key in ("file", "x", "y", "x_unit", "y_unit"):
        if raw.get(key) is not None and not isinstance(raw[key], (str, int, float)) \
                or isinstance(raw.get(key), bool):
            raise TableFileError(key, f"expected text, got {raw[key]!r}")
    group = raw.get("group")
    if group is not None and (not isinstance(group, int) or isinstance(group, bool)
                              or group < 0):
        raise TableFileError("group", f"expected a channel group number (0, 1, ...), got "
                                      f"{group!r}")
    file = str(raw["file"])
    path = Path(base_dir or ".") / Path(file).expanduser()
    try:
        st = path.stat()
    except OSError as exc:
        raise TableFileError("file", f"{file}: cannot read it ({exc.strerror}; looked for "
                                     f"{str(path)!r})") from None
    if not path.is_file():
        raise TableFileError("file", f"{file}: not a regular file")
    if st.st_size > MAX_FILE_BYTES:
        raise TableFileError("file", f"{file}: {st.st_size / 2**20:.0f} MiB, more than the "
                                     f"{MAX_FILE_BYTES // 2**20} MiB a measured table may have")
    names = tuple(None if raw.get(k) is None else str(raw[k]) for k in ("x", "y"))
    sha, (names, values, units, where) = _read(str(path.resolve()), st.st_mtime_ns,
                                               st.st_size, file, names, group)
    model_units = (_unit(raw.get("x_unit")), _unit(raw.get("y_unit")))
    units = tuple(_agree(file, k, n, u, m) for k, n, u, m in
                  zip(("x", "y"), names, units, model_units))
    return MeasuredTable(file, sha, names, values, units, where)


def _agree(file, key, name, file_unit, model_unit):
    """The unit of a column: the file's or the model's; both given, they must agree."""
    if file_unit is None or model_unit is None or file_unit == model_unit:
        return file_unit or model_unit
    from .units import to_si

    try:  # the same unit in other words ("N m", "N*m"): 0 and 1 map to 0 and 1
        same = (to_si(f"0 {file_unit}", model_unit) == 0.0
                and to_si(f"1 {file_unit}", model_unit) == 1.0)
    except ValueError:
        same = False
    if not same:
        raise TableFileError(f"{key}_unit", f"{file}: the file gives {name!r} in "
                                            f"{file_unit!r}, the model says {model_unit!r}; "
                                            f"leave {key}_unit out to take the file's")
    return file_unit


@functools.lru_cache(maxsize=32)
def _read(path, mtime_ns, size, file, names, group):
    """(sha256, (names, values, units, where)) of a file; cached by its path, time and size
    (a sweep loads the same model for every run)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        head = fh.read(8)
        digest.update(head)
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    if head.startswith(b"MDF ") or head.startswith(b"UnFinMF"):
        from .mdfread import read_mdf

        out = read_mdf(path, file, names, group)
    else:
        if group is not None:
            raise TableFileError("group", f"{file}: group is for MDF4 files; this is read as "
                                          f"CSV")
        out = _read_csv(Path(path).read_bytes(), file, names)
    for v in out[1]:
        v.setflags(write=False)  # shared by every model that loads the file
    return digest.hexdigest(), out


def _header_cell(cell):
    """``'torque [N m]'`` -> ('torque', 'N m'); ``'torque'`` -> ('torque', None)."""
    cell = cell.strip()
    if cell.endswith("]") and "[" in cell:
        name, _, unit = cell[:-1].rpartition("[")
        return name.strip(), _unit(unit)
    return cell, None


def _pick(file, key, name, columns, default):
    """Index of the column ``name`` (or ``default`` where not named)."""
    if name is None:
        if default is None:
            raise TableFileError(key, f"{file}: name the {key} column ({key}: NAME); "
                                      f"columns: {', '.join(columns)}")
        return default
    if name not in columns:
        close = difflib.get_close_matches(name, columns, n=3)
        hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
        raise TableFileError(key, f"{file}: no column {name!r}{hint}; columns: "
                                  f"{', '.join(columns)}")
    return columns.index(name)


def _read_csv(data, file, names):
    """(names, (x, y), units, where) of a CSV file's two columns."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise TableFileError("file", f"{file}: not UTF-8 text (byte 0x{data[exc.start]:02x} "
                                     f"at offset {exc.start}); neither CSV nor MDF4") from None
    lines = text.splitlines()
    h = next((i for i, line in enumerate(lines)
              if line.strip() and not line.lstrip().startswith("#")), None)
    if h is None:
        raise TableFileError("file", f"{file}: no header row (names [units]) and no data")
    delim = max(",;\t", key=lines[h].count)
    cells = [_header_cell(c) for c in next(csv.reader([lines[h]], delimiter=delim))]
    columns = [c[0] for c in cells]
    if all(_is_number(c) for c in columns):
        raise TableFileError("file", f"{file}:{h + 1}: the first row holds numbers; a CSV "
                                     f"table starts with a header row of names with units, "
                                     f"e.g. 'time [s],torque [N m]'")
    dup = next((c for i, c in enumerate(columns) if c in columns[:i]), None)
    if dup is not None:
        raise TableFileError("file", f"{file}:{h + 1}: column {dup!r} appears twice")
    ix = _pick(file, "x", names[0], columns, 0)
    iy = _pick(file, "y", names[1], columns, 1 if len(columns) == 2 else None)
    xs, ys, rows = [], [], []
    need = max(ix, iy) + 1  # cells split off each line: the columns read, no more
    for lineno, line in enumerate(lines[h + 1:], start=h + 2):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        if len(rows) >= MAX_ROWS:
            raise TableFileError("file", f"{file}: more than {MAX_ROWS} rows")
        cells_ = (line.split(delim, need) if '"' not in line
                  else next(csv.reader([line], delimiter=delim)))
        xs.append(_number(file, lineno, columns[ix], cells_, ix))
        ys.append(_number(file, lineno, columns[iy], cells_, iy))
        rows.append(lineno)
    if len(rows) < 2:
        raise TableFileError("file", f"{file}: {len(rows)} data rows; a table needs at "
                                     f"least two")
    return ((columns[ix], columns[iy]), (np.array(xs), np.array(ys)),
            (cells[ix][1], cells[iy][1]), _Lines(file, np.array(rows)))


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


class _Lines:
    """Row -> 'line N of FILE' (picklable, unlike a closure)."""

    def __init__(self, file, lines):
        self.file, self.lines = file, lines

    def __call__(self, row):
        return f"line {int(self.lines[row])}"


def _number(file, lineno, column, cells, i):
    """The finite number in ``cells[i]``, or a TableFileError naming the file's line."""
    if i >= len(cells) or not cells[i].strip():
        raise TableFileError("file", f"{file}:{lineno}: no value in column {column!r}")
    cell = cells[i].strip()
    try:
        v = float(cell)
    except ValueError:
        hint = " (a decimal comma? write 1.5, not 1,5)" if "," in cell else ""
        raise TableFileError("file", f"{file}:{lineno}: column {column!r}: cannot read "
                                     f"{cell!r} as a number{hint}") from None
    if not math.isfinite(v):
        raise TableFileError("file", f"{file}:{lineno}: column {column!r}: {cell!r} is not "
                                     f"a finite number")
    return v
