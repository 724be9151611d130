"""Atomic file output: a crash or an error never leaves a half-written result behind."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def atomic_write(path, write, binary: bool = True, shared: bool = False) -> Path:
    """Call ``write(fileobj)`` on a temporary file beside ``path``, then rename it onto ``path``.

    Parameters
    ----------
    path : str or Path
        Destination; its folder must exist.
    write : callable
        Receives the open temporary file.
    binary : bool
        Open the temporary file in binary (default) or text (UTF-8) mode.
    shared : bool
        Give the file the permissions the umask allows (``mkstemp`` makes it owner-only).

    Returns
    -------
    Path
        ``path``. On any error the temporary file is removed and the old ``path`` is intact.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8"})) as f:
            write(f)
        if shared:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
