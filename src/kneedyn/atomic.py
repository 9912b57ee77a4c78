"""Every file kneedyn writes is written atomically: to a temporary file in the same directory,
flushed and fsync'ed, then renamed over the target. A write that fails (a full disk, a read-only
directory, an interrupted process) leaves the old file as it was, and never a truncated one."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Callable, Iterator

from .errors import KneedynError


class WriteError(KneedynError):
    """A file could not be written; the old file, if any, is unchanged."""


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path``; renamed onto ``path`` when the block completes.

    Use for writers that want a file name (matplotlib, pyarrow, Pillow): write to the yielded
    path. On any exception the temporary file is removed and the target is untouched.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise WriteError(f"{path}: cannot write here ({exc.strerror or exc}).") from None
    tmp_path = Path(tmp)
    try:
        # mkstemp makes the file private (0600); give it what a plain open() would
        os.chmod(tmp_path, 0o666 & ~_umask())
        yield tmp_path
        with open(tmp_path, "rb+") as fh:  # the writer closed it; make its bytes durable
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp_path, path)
    except OSError as exc:
        tmp_path.unlink(missing_ok=True)
        raise WriteError(f"{path}: the write failed ({exc.strerror or exc}); an existing file is unchanged.") from None
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: str | Path, text: str) -> Path:
    """``path.write_text(text)``, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_with(path: str | Path, writer: Callable[[Path], object]) -> Path:
    """Call ``writer(tmp_path)`` and rename the result onto ``path`` (atomically)."""
    with atomic_path(path) as tmp:
        writer(tmp)
    return Path(path)
