"""Atomic file output: write to a temporary name in the same folder, then rename.

A reader (an image viewer, a compositor, a render farm's next stage) never
sees a partial file: it sees the old file, or the new one, whole.

With ``durable=True`` (the default) the file's data is flushed to the disk
(``fsync``) before the rename, and the folder after it, where the platform
allows it (POSIX; Windows cannot open a folder, so only the file is synced
there): after a power cut a frame name holds the whole frame or nothing.
"""

from __future__ import annotations

import errno
import os
from contextlib import contextmanager
from pathlib import Path
from collections.abc import Iterable, Iterator

from ..errors import OutputError


def temp_name(path: Path) -> Path:
    """A hidden temporary sibling of ``path`` with the same suffix (writers pick formats by it)."""
    return path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")


@contextmanager
def atomic_path(path: str | Path, *, durable: bool = True) -> Iterator[Path]:
    """Yield a temporary path to write; on success rename it onto ``path``.

    On any error the temporary file is removed and an `OutputError` naming
    ``path`` is raised for OS errors (disk full, permission denied).
    ``durable``: fsync the written file before the rename and its folder after.
    """
    path = Path(path)
    tmp = temp_name(path)
    try:
        yield tmp
        if durable:
            sync_file(tmp)
        os.replace(tmp, path)
        if durable:
            sync_folder(path.parent)
    except OSError as exc:
        _remove(tmp)
        raise OutputError(f"cannot write: {exc.strerror or exc}; check free space and "
                          "permissions", file=path) from None
    except BaseException:
        _remove(tmp)
        raise


def sync_file(path: str | Path) -> None:
    """Flush a written file's data to the disk (``fsync``)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def sync_folder(folder: str | Path) -> None:
    """Flush a folder's entries (a rename into it) to the disk, where the platform allows."""
    flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0)
    try:
        fd = os.open(folder, flags)
    except OSError:  # Windows: a folder cannot be opened, its entries need no sync
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.EBADF, errno.ENOTSUP):
            raise  # EINVAL and the like: this file system cannot sync folders
    finally:
        os.close(fd)


def write_bytes(path: str | Path, data: bytes, *, durable: bool = True) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path, durable=durable) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


def write_text(path: str | Path, text: str | Iterable[str], *, durable: bool = True) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically: a string, or its pieces in order (each
    written as it comes, so a long text is never held whole; e.g. `Plan.json_chunks`)."""
    with atomic_path(path, durable=durable) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            for piece in [text] if isinstance(text, str) else text:
                fh.write(piece)


def _remove(p: Path) -> None:
    try:
        os.unlink(p)
    except FileNotFoundError:
        pass


def make_folder(folder: str | Path, flag: str = "--out") -> Path:
    """Create ``folder`` (and its parents) for a command's output; a file in the way is one error.

    Every command calls this after its inputs and settings are checked, so a bad
    input still writes nothing, and ``-o new/folder/`` works for every command.
    """
    from ..errors import OutputError

    folder = Path(folder)
    for p in (folder, *folder.parents):
        if p.exists():
            if not p.is_dir():
                raise OutputError(f"'{p}' is a file, not a folder; choose another {flag}",
                                  file=folder)
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the folder ({exc.strerror}); choose another {flag}",
                          file=folder) from None
    return folder

