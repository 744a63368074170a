"""The render manifest: which shot and settings a folder's frames belong to, and which are done.

``<out>/<name>.manifest.json`` is rewritten (atomically) as frames complete,
so an interrupted render can be resumed (``--resume``) by skipping the frames
already complete for the same inputs, and a folder holding another shot's
frames is recognised (and refused unless ``--force``).
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import OutputError
from ..limits import MAX_FRAMES
from .atomic import write_text

MANIFEST_SCHEMA = "sakuga_render.manifest"
MANIFEST_VERSION = 1
SEQUENCE_RE = re.compile(r"^(?P<name>.+)\.(?P<frame>\d{4,})\.(?P<ext>png|exr)$")


def manifest_path(folder: Path, name: str) -> Path:
    return Path(folder) / f"{name}.manifest.json"


def inputs_hash(rig, plan, options: dict) -> str:
    """A digest of everything the frames' bytes depend on.

    The rig's files (its JSON and every part image, as bytes), the plan's per-frame channel
    values (so any setting that changes the timing changes the hash), the
    output options, and this package's version.
    """
    h = hashlib.sha256()
    h.update(f"sakuga_render {__version__}\n".encode())
    for path in rig.input_files():
        h.update(Path(path).read_bytes())
    for bg in plan.settings.backgrounds:  # the paintings a camera shot is drawn over
        h.update(json.dumps(bg.to_json(), sort_keys=True).encode() + Path(bg.image).read_bytes())
    for c in plan.channels:
        h.update(c.target.label.encode() + b"\0")
        h.update(np.ascontiguousarray(c.values, dtype=np.float64).tobytes())
    h.update(json.dumps(options, sort_keys=True).encode())
    return h.hexdigest()


def to_ranges(frames: set[int]) -> list[list[int]]:
    """``{0, 1, 2, 5}`` -> ``[[0, 2], [5, 5]]``."""
    out: list[list[int]] = []
    for f in sorted(frames):
        if out and f == out[-1][1] + 1:
            out[-1][1] = f
        else:
            out.append([f, f])
    return out


def from_ranges(ranges) -> set[int]:
    """``[[0, 2], [5, 5]]`` -> ``{0, 1, 2, 5}``; a `ValueError` for anything else (a range
    that is not two integers ``0 <= a <= b``, or more frames than a shot may have)."""
    frames: set[int] = set()
    for pair in ranges:
        if not (isinstance(pair, list) and len(pair) == 2
                and all(type(v) is int and 0 <= v < MAX_FRAMES for v in pair)
                and pair[0] <= pair[1]):
            raise ValueError(f"not a range of frames: {str(pair)[:40]}")
        frames.update(range(pair[0], pair[1] + 1))
        if len(frames) > MAX_FRAMES:
            raise ValueError("more frames than a shot may have")
    return frames


@dataclass
class Manifest:
    """A folder's record of one shot's render."""

    source: str
    name: str
    inputs: str
    frames: list[int]
    formats: list[str]
    completed: set[int] = field(default_factory=set)

    def to_json(self) -> str:
        return json.dumps({
            "schema": MANIFEST_SCHEMA, "version": MANIFEST_VERSION, "source": self.source,
            "name": self.name, "inputs": self.inputs, "frames": self.frames,
            "formats": self.formats, "completed": to_ranges(self.completed)}, indent=1) + "\n"

    def save(self, folder: Path) -> None:
        write_text(manifest_path(folder, self.name), self.to_json())

    @classmethod
    def load(cls, path: Path) -> Manifest | None:
        """Read a manifest; None when it is missing or not readable (then it is ignored)."""
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            if doc.get("schema") != MANIFEST_SCHEMA:
                return None
            return cls(str(doc["source"]), str(doc["name"]), str(doc["inputs"]),
                       list(doc["frames"]), list(doc["formats"]), from_ranges(doc["completed"]))
        except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
            return None


def other_shots(folder: Path, name: str, source: str) -> list[str]:
    """Describe what in ``folder`` belongs to another shot (other sequences or manifests)."""
    found: list[str] = []
    if not folder.is_dir():
        return found
    for p in sorted(folder.iterdir()):
        m = SEQUENCE_RE.match(p.name)
        if m and m["name"] != name:
            found.append(f"{m['name']}.{'#' * len(m['frame'])}.{m['ext']}")
        elif p.name.endswith(".manifest.json"):
            man = Manifest.load(p)
            if man is not None and man.name == name and man.source != source:
                found.append(f"{p.name} (frames of {man.source})")
    return list(dict.fromkeys(found))


def check_folder(folder: Path, name: str, source: str, force: bool) -> None:
    """Refuse a folder that holds another shot's frames, unless ``force``."""
    if force:
        return
    others = other_shots(folder, name, source)
    if others:
        raise OutputError(f"holds another shot's frames ({', '.join(others[:3])}); choose "
                          "another --out, or add --force to render into it anyway", file=folder)


def stale_temporaries(folder: Path, name: str) -> list[Path]:
    """Temporary files an interrupted (killed) render of ``name`` left behind: its frames'
    (``.NAME.0012.tmpPID.png``) and its manifest's (``.NAME.manifest.tmpPID.json``)."""
    if not folder.is_dir():
        return []
    pattern = re.compile(rf"^\.{re.escape(name)}\.(\d{{4,}}\.tmp\d+\.(png|exr)|manifest\.tmp\d+"
                         r"\.json)$")
    return [p for p in folder.iterdir() if pattern.match(p.name)]
