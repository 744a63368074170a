"""Every runnable command of README.md and docs/*.md runs, and writes what it names (issue 29).

A fenced block whose info string is ``sh run`` holds shell commands (one per line; a line
ending in ``\\`` continues on the next; ``#`` starts a comment). Each block runs line by line,
in order, with ``bash`` in a fresh temporary folder that holds what the docs' commands use:

- ``rigs/`` and ``sample_parts/``: copies of the checkout's sample (``rigs/hana/wave.shot.json``);
- ``HOME`` set to that folder, so ``sakuga-render sample ~/hana-sample`` works as in the README;
- ``talk.motion3.json`` / ``idle.motion3.json``: a Live2D motion (`live2d_kit.talking_motion`);
- ``kumo.json``, ``kumo.atlas``, ``kumo38.png``: a Spine skeleton (``tests/spine/kumo38.*``).

A line fails the test when it exits non-zero, or when an output it names with ``-o`` /
``--out`` / ``--output`` is not there afterwards (a path ending in ``/`` must be a folder
with files in it). Blocks whose commands take long (a movie, a review page, a farm) are
marked ``slow``: ``pytest -m "not slow"`` skips them, ``make test`` runs them.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import live2d_kit

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```sh run[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)
SLOW = re.compile(r"\bsakuga-render (movie|review|farm)\b")
OUTPUT_FLAGS = ("-o", "--out", "--output")


def runnable_blocks() -> list[tuple[str, int, list[str]]]:
    """``(file, line of the fence, commands)`` for every ``sh run`` block of the docs."""
    found = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        for m in FENCE.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            found.append((path.relative_to(ROOT).as_posix(), line, commands(m.group(1))))
    return found


def commands(block: str) -> list[str]:
    """The block's command lines, continuations joined, comments and blank lines dropped."""
    out, pending = [], ""
    for raw in block.splitlines():
        if raw.rstrip().endswith("\\"):
            pending += raw.rstrip()[:-1] + " "
            continue
        line = (pending + raw).strip()
        pending = ""
        if line and not line.startswith("#"):
            out.append(line)
    return out


def named_outputs(command: str, home: Path) -> list[str]:
    """The paths a command names after ``-o`` / ``--out`` / ``--output`` (``~`` expanded)."""
    words = shlex.split(command, comments=True)
    paths = [words[i + 1] for i, w in enumerate(words[:-1]) if w in OUTPUT_FLAGS]
    return [str(home) + p[1:] if p.startswith("~") else p for p in paths]


def _params():
    for file, line, cmds in runnable_blocks():
        marks = [pytest.mark.slow] if any(SLOW.search(c) for c in cmds) else []
        yield pytest.param(file, cmds, id=f"{file}:{line}", marks=marks)


def test_the_docs_have_runnable_blocks():
    blocks = runnable_blocks()
    files = {file for file, _, _ in blocks}
    assert {"README.md", "docs/cli.md"} <= files, files
    assert all(cmds for _, _, cmds in blocks)
    said = [shlex.split(c, comments=True) for _, _, cmds in blocks for c in cmds]
    for command in (["timesheet"], ["plan"], ["live2d", "convert"]):  # issue 29's "Done when"
        assert any(w[1:1 + len(command)] == command and named_outputs(" ".join(w), ROOT)
                   for w in said), command


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "rigs", tmp_path / "rigs")
    shutil.copytree(ROOT / "sample_parts", tmp_path / "sample_parts")
    doc = live2d_kit.talking_motion()
    for name in ("talk", "idle"):
        live2d_kit.write(tmp_path / f"{name}.motion3.json", doc)
    spine = ROOT / "tests" / "spine"
    shutil.copy(spine / "kumo38.json", tmp_path / "kumo.json")
    shutil.copy(spine / "kumo38.atlas", tmp_path / "kumo.atlas")
    shutil.copy(spine / "kumo38.png", tmp_path / "kumo38.png")
    return tmp_path


@pytest.mark.parametrize("file,cmds", list(_params()))
def test_documented_commands_run(file, cmds, workdir):
    env = {**os.environ, "HOME": str(workdir),
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    for command in cmds:
        run = subprocess.run(["bash", "-c", command], cwd=workdir, env=env, capture_output=True,
                             text=True, timeout=600)
        assert run.returncode == 0, f"{file}: `{command}` exited {run.returncode}:\n{run.stderr}"
        for out in named_outputs(command, workdir):
            path = workdir / out
            if out.endswith("/"):
                assert path.is_dir() and any(path.iterdir()), f"{file}: `{command}`: no {out}"
            else:
                assert path.exists(), f"{file}: `{command}` did not write {out}"


BLOCK = re.compile(r"^```[^\n]*\n(.*?)^```[ \t]*$", re.M | re.S)
INLINE = re.compile(r"(?<!`)`(sakuga-render [^`]+)`(?!`)")
OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")


def test_every_option_the_docs_show_exists():
    """In every code block and inline span of the docs (run or not), a ``sakuga-render COMMAND``
    line names only
    options that COMMAND has: a renamed option leaves no stale line behind."""
    import argparse

    from sakuga_render.cli import build_parser

    stale = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        spans = [m.replace("\n", " ") for m in INLINE.findall(BLOCK.sub("", text))]
        for block in [*BLOCK.findall(text), *spans]:
            for line in commands(block):
                words = line.split()
                while words and not words[0].endswith("sakuga-render"):
                    words.pop(0)  # e.g. `.venv/bin/sakuga-render`, `python -m ...`
                if not words:
                    continue
                parser, i = build_parser(), 1
                while i < len(words):
                    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
                    if not subs:
                        break
                    name = words[i].strip("|[]")
                    choices = subs[0].choices
                    names = [n for n in re.split(r"[|]", name) if n in choices]
                    if not names:
                        break
                    parser, i = choices[names[0]], i + 1
                known = set(parser._option_string_actions)
                for option in OPTION.findall(" ".join(words[i:]).split("#")[0]):
                    if option not in known:
                        stale.append(f"{path.relative_to(ROOT)}: `{line}`: {option}")
    assert not stale, "\n".join(stale)
