"""Writing result files so that an interrupted run never leaves half a file.

Every file is written under a temporary name in the same folder and renamed into place,
which is atomic on POSIX file systems.
"""

import contextlib
import os
from pathlib import Path

__all__ = ["atomic_output"]


@contextlib.contextmanager
def atomic_output(path, mode: str = "wb"):
    """Open a temporary file next to ``path``; on success rename it to ``path``.

    If the block raises (or is interrupted), the temporary file is removed and ``path``
    is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.partial")
    try:
        with open(partial, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(partial, path)
    finally:
        if partial.exists():
            partial.unlink()
