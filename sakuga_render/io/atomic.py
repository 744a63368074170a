"""Atomic file output: write to a temporary name in the same folder, then rename.

A reader (an image viewer, a compositor, a render farm's next stage) never
sees a partial file: it sees the old file, or the new one, whole.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from collections.abc import Iterator

from ..errors import OutputError


def temp_name(path: Path) -> Path:
    """A hidden temporary sibling of ``path`` with the same suffix (writers pick formats by it)."""
    return path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; on success rename it onto ``path``.

    On any error the temporary file is removed and an `OutputError` naming
    ``path`` is raised for OS errors (disk full, permission denied).
    """
    path = Path(path)
    tmp = temp_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise OutputError(f"cannot write: {exc.strerror or exc}; check free space and "
                          "permissions", file=path) from None
    except BaseException:
        _remove(tmp)
        raise


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


def write_text(path: str | Path, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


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

