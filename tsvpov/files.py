"""Outputs that appear whole or not at all."""

import contextlib
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path):
    """A temporary path beside ``path``, renamed to ``path`` when the block succeeds.

    The temporary name keeps ``path``'s extension, for writers that choose the format by
    it (OpenImageIO). On any failure, interruption included, it is removed.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_output(path, mode="wb"):
    """Like :func:`atomic_path`, with the temporary file opened in ``mode``."""
    with atomic_path(path) as tmp, open(tmp, mode) as f:
        yield f
