"""Column-dict tables <-> CSV."""

import contextlib
import csv
import gc
import io as _io
import itertools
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


def _open(path):
    try:
        return open(path, newline="")
    except OSError as exc:
        raise InputError(f"table {path}: cannot read ({exc.strerror})") from None


def _row_blocks(path, width):
    """The rows after the header, ROWS_PER_BLOCK at a time, each block as its columns (tuples of
    fields); the file streamed, not held whole."""
    with _open(path) as handle:
        reader = csv.reader(handle)
        next(reader, None)
        while True:
            block = list(itertools.islice(reader, ROWS_PER_BLOCK))
            if not block:
                return
            if any(len(r) != width for r in block):
                raise InputError(f"table {path}: rows have different numbers of fields than the header")
            yield list(zip(*block))


def read_table(path):
    """Read a CSV file into a column-dict table; numeric columns become int64 or float64.

    A column is int64 when every field is an integer, float64 when every field is a number (an
    empty field NaN), else text (object). The file is streamed a block of rows at a time and each
    block's columns converted at once, so that neither the file's text nor its fields' strings
    all live together (a shear run's 85 MB contacts.csv peaked at 887 MB read whole); a column
    whose blocks turn out numeric in some and text in others is read again for its text.
    """
    path = Path(path)
    with _without_cyclic_gc():
        with _open(path) as handle:
            header = next(csv.reader(handle), None)
        if header is None:
            raise InputError(f"table {path}: empty file; expected a header row")
        blocks = [[] for _ in header]
        for columns in _row_blocks(path, len(header)):
            for parts, values in zip(blocks, columns):
                parts.append(_convert(list(values)))
        table = {}
        mixed = []
        for k, (name, parts) in enumerate(zip(header, blocks)):
            kinds = {part.dtype.kind for part in parts}
            if not parts:
                table[name] = np.array([], dtype=np.int64)
            elif kinds == {"i"}:
                table[name] = np.concatenate(parts)
            elif kinds <= {"i", "f"}:
                table[name] = np.concatenate([part.astype(np.float64) for part in parts])
            elif kinds == {"O"}:
                table[name] = np.concatenate(parts)
            else:
                mixed.append(k)
            blocks[k] = None
        if mixed:
            # Text in some blocks, numbers in others: the column is text, every field as written.
            fields = {k: [] for k in mixed}
            for columns in _row_blocks(path, len(header)):
                for k in mixed:
                    fields[k].extend(columns[k])
            for k in mixed:
                table[header[k]] = np.array(fields[k], dtype=object)
        return {name: table[name] for name in header}
