"""The project's error types: one class per kind of bad input, under one base.

Every message is one line that names the file, the place (a JSON path or a
setting) and the fix, e.g. ``rigs/hana/rig.json: bones[3].parent 'nek' is not
a bone (bones: root, torso, neck); did you mean 'neck'?``. The CLI prints
``str(error)`` and exits with status 2; it never shows a traceback.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Iterable


class SakugaError(Exception):
    """Base of every error this project raises on purpose (exit status 2)."""

    exit_code = 2

    def __init__(self, message: str, *, file: str | os.PathLike[str] | None = None,
                 field: str | None = None):
        #: the file the bad input came from (None: a flag or a direct call)
        self.file = str(file) if file is not None else None
        #: the JSON path of the bad setting relative to the settings it belongs to
        #: (e.g. ``keys`` or ``segments``), when the raiser knows it
        self.field = field
        self.detail = one_line(message)
        text = f"{self.file}: {message}" if self.file else message
        super().__init__(one_line(text))


def one_line(text: str) -> str:
    """Escape control characters (a name may hold a newline) so a message stays one line."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii")
                   for ch in text)


class JsonSyntaxError(SakugaError):
    """The file is not valid JSON (the message gives line and column)."""


class SchemaError(SakugaError):
    """A field is missing, has the wrong type, is unknown, or is out of range."""


class ReferenceError_(SakugaError):
    """A name refers to something that does not exist (a bone, part, parameter)."""


class DuplicateNameError(SakugaError):
    """Two bones, parts or parameters share a name."""


class CycleError(SakugaError):
    """Bones form a parent cycle."""


class ImageError(SakugaError):
    """A part image is missing, unreadable, too large, or outside the allowed folder."""


class SettingsError(SakugaError):
    """Sakuga settings are invalid (koma, spacing strength, keys, seed, ...)."""


class SegmentOverrideError(SettingsError):
    """A per-segment override names a frame that does not start a segment (``frame``)."""

    def __init__(self, message: str, *, frame: int, field: str | None = "segments"):
        super().__init__(message, field=field)
        self.frame = frame


class OutputError(SakugaError):
    """The output cannot be written (folder not writable, unknown format, ...)."""


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """Return ``"; did you mean 'x'?"`` for the closest choice, or ``""``.

    >>> did_you_mean("nek", ["neck", "head"])
    "; did you mean 'neck'?"
    """
    match = difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.6)
    return f"; did you mean '{match[0]}'?" if match else ""
