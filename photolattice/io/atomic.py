"""Atomic output: write to a temporary file in the target folder, then rename.

A reader never sees half a file, and a failure leaves no partial output behind.
:class:`OutputSet` extends this to several files: nothing is renamed into place
until every file has been encoded and written.
"""

import os
import tempfile
from pathlib import Path


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_temp(path, data):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        # mkstemp creates the file private (0600); give it the mode a plain open() would.
        os.chmod(tmp, 0o666 & ~_umask())
    except BaseException:
        os.unlink(tmp)
        raise
    return tmp


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` atomically."""
    tmp = _write_temp(path, data)
    os.replace(tmp, path)


class OutputSet:
    """Stage several output files and put them in place together.

    Examples
    --------
    >>> out = OutputSet()                                     # doctest: +SKIP
    >>> out.add("result/image.png", png_bytes)                # doctest: +SKIP
    >>> out.commit()                                          # doctest: +SKIP
    """

    def __init__(self):
        self._staged = []

    def add(self, path, data):
        """Stage ``data`` (bytes) for ``path``."""
        self._staged.append((Path(path), data))

    @property
    def paths(self):
        return [p for p, _ in self._staged]

    def commit(self):
        """Write every staged file to a temporary name, then rename all into place."""
        temps = []
        try:
            for path, data in self._staged:
                temps.append((_write_temp(path, data), path))
        except BaseException:
            for tmp, _ in temps:
                os.unlink(tmp)
            raise
        for tmp, path in temps:
            os.replace(tmp, path)
        self._staged = []
