"""Build hooks (pyproject.toml ``[tool.setuptools.cmdclass]``): the wheel carries the sample.

The sample lives once in the repository (``rigs/hana/*.json``, ``*.wav`` and
``sample_parts/*.png``, its README); building copies it into ``sakuga_render/sample_data/``
inside the build, where ``sakuga_render.sample`` finds it after ``pip
install``; a source distribution carries the same files and this module, so a wheel built
from it has them too. Everything else is configured in pyproject.toml.
"""

import shutil
from pathlib import Path

from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

ROOT = Path(__file__).resolve().parent.parent


def sample_files():
    """(source, path inside the package) of every sample file."""
    for src in sorted((ROOT / "rigs" / "hana").iterdir()):
        if src.is_file() and src.suffix in (".json", ".wav"):
            yield src, Path("sample_data") / "hana" / src.name
    for src in sorted((ROOT / "sample_parts").iterdir()):
        if src.is_file() and src.suffix in (".png", ".md"):
            yield src, Path("sample_data") / "parts" / src.name


class BuildWithSample(build_py):
    def run(self):
        super().run()
        for src, rel in sample_files():
            dest = Path(self.build_lib) / "sakuga_render" / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dest)


class SdistWithSample(sdist):
    def make_distribution(self):
        # the files egg_info listed, plus this module (pyproject.toml names it) and the sample
        self.filelist.extend(["tools/sample_build.py",
                              *(src.relative_to(ROOT).as_posix() for src, _ in sample_files())])
        super().make_distribution()
