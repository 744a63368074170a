"""The bundled sample character ``hana``, written anywhere (``sakuga-render sample DIR``).

The sample is the repository's ``rigs/hana/*.json`` and ``*.wav`` (the rigs,
motions, shots and dialogue) and ``sample_parts/*.png`` and ``README.md``
(the part images and their description). A wheel carries them as package data in
``sakuga_render/sample_data/hana/`` and ``sakuga_render/sample_data/parts/``
(copied there by ``tools/sample_build.py`` when the wheel is built, so the repository
holds them once); a checkout reads them from ``rigs/`` and ``sample_parts/``.

`write_sample` writes ``DIR/hana/`` as a **self-contained** folder: the rigs'
``image_root`` and the shots' background paintings point at ``parts/``
inside it (in the repository they point at ``../../sample_parts``), so the
folder renders wherever it is copied. The rule that an ``image_root`` may not
leave the rig's project (`sakuga_render.rig.project_folder`) is unchanged.
"""

from __future__ import annotations

import os
import shlex
from dataclasses import dataclass
from pathlib import Path

from .errors import OutputError, SakugaError
from .io.atomic import write_bytes
from .io.overwrite import check_stays_inside

__all__ = ["SAMPLE_NAME", "PARTS_FOLDER", "SampleResult", "sample_sources", "write_sample"]

SAMPLE_NAME = "hana"
#: The part images' folder inside the written sample.
PARTS_FOLDER = "parts"
#: How the repository's rigs and shots reach the part images (rewritten to `PARTS_FOLDER`).
_REPO_PARTS = "../../sample_parts"
_RIG_SUFFIXES = (".json", ".wav")
_PART_SUFFIXES = (".png", ".md")  # the images and their README (not the scripts that drew them)
_PACKAGED = Path(__file__).resolve().parent / "sample_data"


def sample_sources() -> tuple[list[Path], list[Path]]:
    """The sample's files: ``(rig folder files, part files)``, from the package or the checkout."""
    packaged = _PACKAGED / SAMPLE_NAME
    if (packaged / "rig.json").is_file():
        rigs, parts = packaged, _PACKAGED / PARTS_FOLDER
    else:
        root = Path(__file__).resolve().parent.parent
        rigs, parts = root / "rigs" / SAMPLE_NAME, root / "sample_parts"
        if not (rigs / "rig.json").is_file():
            raise SakugaError(f"the sample data is not installed (no {packaged}); reinstall "
                              "sakuga_render from its wheel or a checkout")
    return (sorted(p for p in rigs.iterdir() if p.suffix in _RIG_SUFFIXES and p.is_file()),
            sorted(p for p in parts.iterdir() if p.is_file() and p.suffix in _PART_SUFFIXES))


@dataclass(frozen=True)
class SampleResult:
    """What `write_sample` wrote: the character's folder and its files."""

    folder: Path
    files: list[Path]

    def shots(self) -> list[Path]:
        return sorted(p for p in self.files if p.name.endswith(".shot.json"))

    def lines(self) -> list[str]:
        """The summary and the commands to run next."""
        shots = self.shots()
        wave = shlex.quote(str(self.folder / "wave.shot.json"))
        out = shlex.quote(str(self.folder.parent / "out"))
        return [
            f"wrote the sample character {SAMPLE_NAME} to {self.folder}/ ({len(self.files)} "
            f"files: shots {', '.join(p.name for p in shots)}, their rigs and motions, "
            f"the dialogue WAVs, the part images in {PARTS_FOLDER}/)",
            "next:",
            f"  sakuga-render render {wave} --out {out}/wave",
            f"  sakuga-render movie {wave} -o {out}/",
            f"  sakuga-render review {wave} -o {out}/review",
            f"  sakuga-render timesheet {wave} -o {out}/xdts/",
        ]


def _check_dest(dest: Path, force: bool) -> Path:
    if os.path.islink(dest) and not dest.exists():
        raise OutputError(f"{dest} is a symlink to {os.readlink(dest)}, which does not exist; "
                          "create that folder, or give another folder for the sample")
    if dest.exists() and not dest.is_dir():
        raise OutputError(f"{dest} is a file; give a folder for the sample")
    if dest.is_dir() and any(dest.iterdir()) and not force:
        raise OutputError(f"{dest} is not empty; give a new or empty folder, or --force to write "
                          f"the sample's files ({SAMPLE_NAME}/) into it")
    folder = dest / SAMPLE_NAME
    for sub in (folder, folder / PARTS_FOLDER):
        check_stays_inside(dest, sub, "folder")
        if sub.exists() and not sub.is_dir():
            raise OutputError(f"{sub} is a file where the sample's folder goes; move it")
    return folder


def write_sample(dest: str | Path, *, force: bool = False) -> SampleResult:
    """Write the sample character into ``dest/hana/`` (see the module docstring).

    Refuses a ``dest`` that is a file, or a non-empty folder unless ``force``
    (which replaces the sample's own files there and leaves every other file
    alone). Every file is written atomically.
    """
    dest = Path(dest)
    folder = _check_dest(dest, force)
    rig_files, part_files = sample_sources()
    try:
        (folder / PARTS_FOLDER).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the sample's folder {folder / PARTS_FOLDER} "
                          f"({exc.strerror}); give a folder you can write") from None
    written = []
    for src in rig_files:
        data = src.read_bytes()
        if src.suffix == ".json":
            data = data.replace(f'"{_REPO_PARTS}"'.encode(), f'"{PARTS_FOLDER}"'.encode())
            data = data.replace(f'"{_REPO_PARTS}/'.encode(), f'"{PARTS_FOLDER}/'.encode())
        write_bytes(folder / src.name, data)
        written.append(folder / src.name)
    for src in part_files:
        write_bytes(folder / PARTS_FOLDER / src.name, src.read_bytes())
        written.append(folder / PARTS_FOLDER / src.name)
    return SampleResult(folder, written)
