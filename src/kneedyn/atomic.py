"""Every file kneedyn writes is written atomically: to a temporary file in the same directory,
flushed and fsync'ed, then renamed over the target. A write that fails (a full disk, a read-only
directory, an interrupted process) leaves the old file as it was, and never a truncated one."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import uuid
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


@contextlib.contextmanager
def _directory_lock(folder: Path) -> Iterator[None]:
    """An exclusive lock on ``folder`` while a set of files in it is replaced (writers of the
    same files, in this or another process, take turns: each set lands whole)."""
    try:
        import fcntl
    except ImportError:  # no POSIX locks (Windows): the digest still refuses a mismatched pair
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def write_files(files: dict[Path, bytes]) -> None:
    """Write several files of one folder as a unit: every file goes to a temporary file first,
    then, under a lock on the folder, each is renamed over its target; if a rename fails, the
    targets already replaced get their old content back (or are removed if they were new).

    A reader must still check that the files belong together (a content digest; a process killed
    between two renames cannot roll back): :func:`kneedyn.solve.result.write_csv` records the
    table's digest in its metadata.
    """
    paths = [Path(p) for p in files]
    folder = paths[0].parent
    if any(p.parent != folder for p in paths):
        raise ValueError("write_files writes the files of one folder")
    temps: list[Path] = []
    backups: dict[Path, Path | None] = {}
    try:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            for p in paths:
                fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp" + p.suffix, dir=folder)
                temps.append(Path(tmp))
                with os.fdopen(fd, "wb") as fh:
                    fh.write(files[p])
                    fh.flush()
                    os.fsync(fh.fileno())
                os.chmod(tmp, 0o666 & ~_umask())
        except OSError as exc:
            raise WriteError(f"{paths[len(temps) - 1] if temps else paths[0]}: cannot write here ({exc.strerror or exc}); "
                             "existing files are unchanged.") from None
        with _directory_lock(folder):
            done: list[Path] = []
            try:
                for p, tmp in zip(paths, temps):
                    if p.is_dir():
                        raise IsADirectoryError(21, "a directory is in the way", str(p))
                    backup = None
                    if p.exists():  # a second name for the old file, to put it back if a later rename fails
                        backup = backups[p] = folder / f".{p.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.old"
                        try:
                            os.link(p, backup)
                        except OSError:  # a file system without hard links: a copy
                            shutil.copy2(p, backup)
                    backups[p] = backup
                    os.replace(tmp, p)
                    done.append(p)
            except OSError as exc:
                for p in reversed(done):
                    with contextlib.suppress(OSError):
                        if backups[p] is not None:
                            os.replace(backups[p], p)
                        else:
                            p.unlink()
                raise WriteError(f"{exc.filename or p}: the write failed ({exc.strerror or exc}); the existing files are "
                                 "unchanged.") from None
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)
        for b in backups.values():
            if b is not None:
                b.unlink(missing_ok=True)
