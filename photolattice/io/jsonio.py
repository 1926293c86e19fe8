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


def _finite(value):
    """``value`` with every NaN or infinite float (numpy's too) as None: JSON has no NaN, and
    other readers (JavaScript, jq, R's jsonlite) refuse Python's bare ``NaN``."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, np.ndarray):
        return _finite(value.tolist())
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value


def encode_json(data):
    """Indented JSON bytes, standard JSON: numpy scalars and arrays are converted, and a NaN or
    infinite number is written as null."""
    return (json.dumps(_finite(data), indent=2, default=_default, allow_nan=False) + "\n").encode()


def write_json(path, data):
    """Write ``data`` as JSON atomically."""
    atomic_write_bytes(Path(path), encode_json(data))
