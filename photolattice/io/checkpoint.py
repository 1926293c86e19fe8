"""Checkpoints of long analyses: a dict of arrays in one ``.npz`` file, written atomically.

The lattice's vertical-load analysis hands its state after every area iteration to a
callback (``solve_vertical_load(..., checkpoint=)``); written here, it is the ``resume``
of a later run, which then continues to the same result as an uninterrupted one. A
1e5-disk packing takes hours: an interruption costs one iteration, not the run.
"""

import io
import zipfile
from pathlib import Path

import numpy as np

from .._shared.errors import InputError
from .atomic import atomic_write_bytes


def write_checkpoint(path, data):
    """Write ``data`` (a dict of arrays and numbers) to ``path`` (.npz) atomically.

    The file in place is always a whole checkpoint: the last one, or the one before it if
    the writing is interrupted.
    """
    buffer = io.BytesIO()
    np.savez(buffer, **{str(k): np.asarray(v) for k, v in data.items()})
    atomic_write_bytes(Path(path), buffer.getvalue())


def read_checkpoint(path):
    """The dict of arrays written by :func:`write_checkpoint`.

    Raises
    ------
    InputError
        ``path`` missing, or not a checkpoint file.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"checkpoint {path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {name: archive[name] for name in archive.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"checkpoint {path}: not a checkpoint file ({exc}); delete it to start afresh") from None
