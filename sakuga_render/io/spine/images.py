"""Where a Spine skeleton's images come from: an attachment loader per kind of source.

An attachment names its image by ``path`` (an image sequence by each frame's
path). `AttachmentLoader` is what `sakuga_render.io.spine.rig.load_spine`
asks for an image: the `Region` of a path, or None when the source has none
(the loader says how to fix that). Two loaders exist:

* `AtlasLoader`: a Spine ``.atlas`` and its page images (`read_atlas`);
* `FolderLoader`: a folder of loose images, ``<path>.png`` (also ``.jpg``,
  ``.jpeg``, ``.webp``), each image a whole region.

`attachment_loader` chooses the source: ``--atlas`` or ``--images`` when
given, else an atlas beside the skeleton (`atlas_candidates`), else the
skeleton's ``images`` folder, else ``images/`` beside it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Protocol

from ...errors import ImageError, SettingsError
from ...jsondoc import Node
from ...rig import probe_image
from ...spine.model import SkeletonData
from .atlas import Region, check_region, loose_region, read_atlas
from .binary import skel_stem

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".webp")


class AttachmentLoader(Protocol):
    """The images of a skeleton's attachments."""

    #: the atlas file or the images folder (named in messages)
    where: Path

    def region(self, path: str, where: str) -> Region | None:
        """The region of image ``path`` (``where``: the attachment, for messages); None when
        the source has no such image."""
        ...

    def missing(self, path: str) -> str:
        """What to tell when image ``path`` is missing (after the attachment's place)."""
        ...

    def files(self) -> list[Path]:
        """The files read so far (atlas and page images, or the loose images found)."""
        ...


class AtlasLoader:
    """Regions of a Spine atlas (the first region of each name, as the runtimes find them)."""

    def __init__(self, atlas: Path):
        self.where = atlas
        pages, regions = read_atlas(atlas)
        self._regions: dict[str, Region] = {}
        for r in regions:
            self._regions.setdefault(r.name, r)
        self._files = [atlas, *(p.image for p in pages)]

    def region(self, path: str, where: str) -> Region | None:
        region = self._regions.get(path)
        if region is not None:
            check_region(region)  # inside its page, before any output
        return region

    def missing(self, path: str) -> str:
        return (f"needs the region '{path}', which is not in {self.where.name}; pack the atlas "
                "again with that image")

    def files(self) -> list[Path]:
        return list(self._files)


class FolderLoader:
    """Loose images in a folder, each a whole region (probed when first asked for)."""

    def __init__(self, folder: Path, skeleton: Path):
        self.where, self._skeleton = folder, skeleton
        self._regions: dict[str, Region] = {}
        self._files: list[Path] = []

    def region(self, path: str, where: str) -> Region | None:
        region = self._regions.get(path)
        if region is None:
            img = find_image(self.where, path, where, self._skeleton)
            if img is None:
                return None
            size = probe_image(img, Node(path, self._skeleton, where))
            region = self._regions[path] = loose_region(path, img, size)
            self._files.append(img)
        return region

    def missing(self, path: str) -> str:
        return f"needs the image '{path}.png', which is not in {self.where}; copy it there or pass --atlas"

    def files(self) -> list[Path]:
        return list(self._files)


def find_image(folder: Path, rel: str, where: str, file: Path) -> Path | None:
    """``folder/rel`` with an image suffix; a path leaving the folder is refused."""
    if Path(rel).is_absolute() or ".." in Path(rel).parts:
        raise ImageError(f"{where}.path '{rel}' leaves the images folder; keep the images inside "
                         f"{folder}", file=file)
    for suffix in IMAGE_SUFFIXES:
        p = folder / f"{rel}{suffix}"
        if p.is_file():
            return p
    p = folder / rel
    return p if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES else None


def atlas_candidates(skeleton: Path) -> list[Path]:
    """The atlases tried for a skeleton, in order: ``NAME.atlas`` beside ``NAME.json``
    (or ``NAME.skel``),
    then, for Spine's edition suffixes (``NAME-ess.json``, ``NAME-pro.json``), ``NAME.atlas``
    and ``NAME-pma.atlas``.

    >>> [p.name for p in atlas_candidates(Path("hero-pro.json"))]
    ['hero-pro.atlas', 'hero.atlas', 'hero-pma.atlas']
    """
    stem = skel_stem(skeleton)  # NAME.json, NAME.skel, NAME.skel.bytes
    out = [skeleton.with_name(f"{stem}.atlas")]
    base = re.sub(r"-(ess|pro)$", "", stem)
    if base != stem:
        out += [skeleton.with_name(f"{base}.atlas"), skeleton.with_name(f"{base}-pma.atlas")]
    return out


def attachment_loader(skel: SkeletonData, atlas: Path | None, images: Path | None
                      ) -> AttachmentLoader:
    """The loader of ``skel``'s images: ``atlas`` or ``images`` when given (not both), else
    found next to the skeleton (see the module docstring)."""
    if atlas is not None and images is not None:
        raise SettingsError("give --atlas or --images, not both")
    if atlas is not None:
        return AtlasLoader(Path(atlas))
    if images is not None:
        folder = Path(images)
        if not folder.is_dir():
            raise SettingsError(f"--images {folder}: not a folder; point it at the folder of the "
                                "part PNGs")
        return FolderLoader(folder, skel.path)
    here = skel.path.parent
    for candidate in atlas_candidates(skel.path):
        if candidate.is_file():
            return AtlasLoader(candidate)
    # skeleton.images is written relative to the Spine project, which the export folder
    # usually sits in (the official examples: NAME/export/NAME.json, NAME/images/)
    candidates = [here / skel.images, here.parent / skel.images] if skel.images else []
    candidates.append(here / "images")
    for c in candidates:
        if c.is_dir():
            return FolderLoader(c, skel.path)
    tried = f", no images folder {skel.images!r}" if skel.images else ", no images folder"
    first = atlas_candidates(skel.path)[0].name
    raise SettingsError(f"{skel.path}: no images found (no {first}{tried}); "
                        "pass --atlas FILE.atlas or --images DIR")
