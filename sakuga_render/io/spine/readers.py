"""The skeleton readers, chosen by the file: every reader makes the same `SkeletonData`.

A reader is a function ``path -> SkeletonData`` (`sakuga_render.spine.model`)
whose ``animation_reader`` parses an animation on demand. `read_skeleton`
picks it by the file's suffix (`READERS`); a suffix it does not know is read
as JSON, the Spine export every version writes.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ...spine.model import SkeletonData
from . import json_reader

#: suffix (lower case) -> the reader of that format
READERS: dict[str, Callable[[Path], SkeletonData]] = {".json": json_reader.read_skeleton}


def read_skeleton(path: str | Path) -> SkeletonData:
    """The skeleton in ``path``, read by the reader of its format."""
    path = Path(path)
    return READERS.get(path.suffix.lower(), json_reader.read_skeleton)(path)
