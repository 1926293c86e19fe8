"""JSON reading with clear errors, and atomic JSON writing."""

import json
from pathlib import Path

import numpy as np

from .._shared.errors import InputError
from .atomic import atomic_write_bytes


def read_json(path, *, what="file"):
    """Parse a JSON file; a missing or malformed file raises :class:`InputError`."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot read ({exc.strerror})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{what} {path}: not valid JSON ({exc.msg} at line {exc.lineno}, "
                         f"column {exc.colno}); fix the syntax") from None


def _default(value):
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def encode_json(data):
    """Indented JSON bytes; numpy scalars and arrays are converted."""
    return (json.dumps(data, indent=2, default=_default) + "\n").encode()


def write_json(path, data):
    """Write ``data`` as JSON atomically."""
    atomic_write_bytes(Path(path), encode_json(data))
