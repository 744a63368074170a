"""Inputs are never overwritten: refuse an output path that is one of a command's inputs.

Paths are compared as directory entries (the real folder, then the name), so
``--out .`` and ``--out ./parts/..`` are the same folder and a symlinked
folder is seen through, while a rename onto a symlink (which replaces the
link, not its target) is still caught as replacing that input's entry.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from ..errors import OutputError
from ..names import is_inside
from .manifest import SEQUENCE_RE


def entry(path: str | Path) -> str:
    """``path`` as a directory entry: the real path of its folder joined with its name."""
    path = os.path.abspath(path)
    return os.path.normcase(os.path.join(os.path.realpath(os.path.dirname(path)),
                                         os.path.basename(path)))


def check_output_file(output: str | Path, inputs: Iterable[str | Path], flag: str) -> None:
    """Raise `OutputError` when the file ``output`` is one of ``inputs``."""
    target = entry(output)
    for p in inputs:
        if entry(p) == target:
            raise OutputError(f"{flag} {output} is an input of this command ({p}); writing it "
                              "would destroy it: choose another output path")


def inputs_in_folder(folder: str | Path, inputs: Iterable[str | Path]) -> list[tuple[str, str | Path]]:
    """The ``(name, input)`` pairs of the ``inputs`` that are directory entries of ``folder``
    (names case-folded where the file system folds them)."""
    real = os.path.normcase(os.path.realpath(folder))
    return [(os.path.basename(e), p) for p in inputs
            if os.path.dirname(e := entry(p)) == real]


def check_render_folder(folder: str | Path, name: str, inputs: Iterable[str | Path]) -> None:
    """Raise `OutputError` when a render named ``name`` into ``folder`` would replace an input
    (a frame ``NAME.####.png|exr`` or the manifest ``NAME.manifest.json``)."""
    for base, p in inputs_in_folder(folder, inputs):
        m = SEQUENCE_RE.match(base)
        if (m and os.path.normcase(m["name"]) == os.path.normcase(name)) or \
                base == os.path.normcase(f"{name}.manifest.json"):
            raise OutputError(f"--out {folder} holds the input {p}, which this render's files "
                              f"{name}.####.png|exr and {name}.manifest.json would replace; "
                              "choose another --out or --name")


def check_graph_folder(folder: str | Path, prefix: str, inputs: Iterable[str | Path]) -> None:
    """Raise `OutputError` when the motion graphs ``PREFIX_*.png`` written into ``folder``
    could replace an input."""
    start = os.path.normcase(f"{prefix}_")
    for base, p in inputs_in_folder(folder, inputs):
        if base.startswith(start) and base.endswith(".png"):
            raise OutputError(f"--out {folder} holds the input {p}, which the graphs "
                              f"{prefix}_*.png may replace; choose another --out or --name")


def check_stays_inside(folder: str | Path, path: str | Path, flag: str) -> None:
    """Raise `OutputError` when ``path``, a folder below the output ``folder`` that a command
    writes or removes files in, is a symlink (or lies behind one) that leads outside ``folder``.

    A file replaced by an atomic rename replaces a symlink itself, so files need no such
    check; folders do, as their files would be written through the link."""
    if os.path.lexists(path) and not is_inside(path, folder):
        raise OutputError(f"{path} leads outside {folder} (a symlink to "
                          f"{os.path.realpath(path)}), and this command writes files in it; "
                          f"remove the link, or choose another {flag}")
