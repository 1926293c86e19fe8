"""Column-dict tables <-> CSV."""

import contextlib
import csv
import gc
import io as _io
from pathlib import Path

import numpy as np

from .._shared.errors import InputError
from .._shared.tables import table_length
from .atomic import atomic_write_bytes


def _format(value):
    if isinstance(value, (float, np.floating)):
        if np.isnan(value):
            return ""
        return repr(float(value))
    if isinstance(value, (np.integer,)):
        return str(int(value))
    if value is None:
        return ""
    return str(value)


#: Rows formatted at a time by :func:`encode_csv`.
ROWS_PER_BLOCK = 50_000


@contextlib.contextmanager
def _without_cyclic_gc():
    """The cyclic garbage collector paused: a table of half a million rows makes millions of
    lists and tuples, none in a cycle, and the collector's passes over them took more than half
    of reading one (6.7 s of a shear run's 85 MB contacts.csv; 2.6 s without)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def _column_text(column):
    """The CSV text of each value of one column (what :func:`_format` gives it), a column at a
    time: a shear run's tables have half a million rows."""
    kind = column.dtype.kind
    if kind == "f":
        return ["" if v != v else repr(v) for v in column.tolist()]   # v != v: NaN
    if kind in "iub":
        return [str(v) for v in column.tolist()]
    if kind == "U":
        return column.tolist()
    # Text (the usual object column: walls' names, states) as it is; anything else formatted.
    return [v if type(v) is str else _format(v.item() if hasattr(v, "item") else v) for v in column.tolist()]


def encode_csv(table, columns=None):
    """CSV text of a column-dict table; ``columns`` fixes the order (default: dict order)."""
    columns = list(table) if columns is None else list(columns)
    n = table_length({c: table[c] for c in columns})
    arrays = [np.asarray(table[c]) for c in columns]
    out = _io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    # A block of rows at a time: each column's text for the block, then its rows (the text of a
    # whole shear run's table at once held 370 MB more than the CSV itself).
    with _without_cyclic_gc():
        for start in range(0, n, ROWS_PER_BLOCK):
            block = slice(start, start + ROWS_PER_BLOCK)
            writer.writerows(zip(*(_column_text(a[block]) for a in arrays)))
    return out.getvalue()


def write_table(path, table, columns=None):
    """Write a table as CSV atomically."""
    atomic_write_bytes(Path(path), encode_csv(table, columns).encode())


def _convert(values):
    """A column of CSV fields as int64 (every field an integer), float64 (numbers, an empty
    field NaN) or object (text)."""
    empty = "" in values
    if not empty:
        try:
            return np.array(values, dtype=np.int64)
        except ValueError:
            pass
    try:
        return np.array(["nan" if v == "" else v for v in values] if empty else values, dtype=np.float64)
    except ValueError:
        return np.array(values, dtype=object)


def read_table(path):
    """Read a CSV file into a column-dict table; numeric columns become int64 or float64."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(f"table {path}: cannot read ({exc.strerror})") from None
    with _without_cyclic_gc():
        rows = list(csv.reader(_io.StringIO(text)))
        if not rows:
            raise InputError(f"table {path}: empty file; expected a header row")
        header, body = rows[0], rows[1:]
        if any(len(r) != len(header) for r in body):
            raise InputError(f"table {path}: rows have different numbers of fields than the header")
        columns = list(zip(*body)) if body else [()] * len(header)
        del rows, body
        return {name: _convert(list(values)) for name, values in zip(header, columns)}
