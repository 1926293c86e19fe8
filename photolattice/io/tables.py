"""Column-dict tables <-> CSV."""

import csv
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


def encode_csv(table, columns=None):
    """CSV text of a column-dict table; ``columns`` fixes the order (default: dict order)."""
    columns = list(table) if columns is None else list(columns)
    n = table_length({c: table[c] for c in columns})
    out = _io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    cols = [np.asarray(table[c]) for c in columns]
    for i in range(n):
        writer.writerow([_format(col[i].item() if hasattr(col[i], "item") else col[i]) for col in cols])
    return out.getvalue()


def write_table(path, table, columns=None):
    """Write a table as CSV atomically."""
    atomic_write_bytes(Path(path), encode_csv(table, columns).encode())


def _convert(values):
    for kind in (np.int64, np.float64):
        try:
            if kind is np.int64 and any(v == "" for v in values):
                continue
            return np.array([float("nan") if v == "" else v for v in values], dtype=kind)
        except ValueError:
            continue
    return np.array(values, dtype=object)


def read_table(path):
    """Read a CSV file into a column-dict table; numeric columns become int64 or float64."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(f"table {path}: cannot read ({exc.strerror})") from None
    rows = list(csv.reader(_io.StringIO(text)))
    if not rows:
        raise InputError(f"table {path}: empty file; expected a header row")
    header, body = rows[0], rows[1:]
    if any(len(r) != len(header) for r in body):
        raise InputError(f"table {path}: rows have different numbers of fields than the header")
    return {name: _convert([r[i] for r in body]) for i, name in enumerate(header)}
