"""The repository stands on its own: its docs are in it, and nothing points outside it."""

import ast
import re
from pathlib import Path

from rigkit import ROOT
DOC = ROOT / "docs" / "timing-model.md"

# the files a reader or a tool opens: top-level files and the project's folders
TOP_FILES = ("README.md", "Makefile", "pyproject.toml", "constraints.txt")
FOLDERS = ("docs", "sakuga_render", "tests", "bench", "tools", "rigs", "sample_parts", ".ci")
TEXT_SUFFIXES = {".py", ".md", ".txt", ".toml", ".cfg", ".ini", ".json", ".csv", ".yml", ".yaml", ".sh", ""}
# spelled in two pieces so that this file does not match itself
OUTSIDE = tuple("shared/" + leaf for leaf in ("docs", "seed"))

SECTIONS = ("Words", "Timeline", "Channels", "Holds", "Spacing", "Keys", "Mouth",
            "Audio-driven mouth", "Eyes", "Choices", "Invariants")


def text_files() -> list[Path]:
    files = [ROOT / name for name in TOP_FILES if (ROOT / name).is_file()]
    for folder in FOLDERS:
        for path in sorted((ROOT / folder).rglob("*")):
            if not path.is_file() or path.suffix not in TEXT_SUFFIXES:
                continue
            if any(part in ("__pycache__", ".pytest_cache", ".hypothesis") for part in path.parts):
                continue
            files.append(path)
    return files


def test_no_pointers_outside_repository():
    files = text_files()
    assert ROOT / "README.md" in files and Path(__file__).resolve() in files  # the walk sees the repo
    offenders = []
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # not a text file
        for number, line in enumerate(text.splitlines(), start=1):
            if any(pointer in line for pointer in OUTSIDE):
                offenders.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not offenders, "point to docs/timing-model.md instead:\n" + "\n".join(offenders)


def test_timing_model_doc_exists():
    text = DOC.read_text(encoding="utf-8")
    headings = re.findall(r"^## (.+)$", text, flags=re.M)
    missing = [s for s in SECTIONS if s not in headings]
    assert not missing, f"docs/timing-model.md lost its sections {missing}"
    # the formulas the code implements are stated
    for formula in ("D = max(1, L // n)", "n + L mod n", "tau_j = a + L * u_j", "s_a ** (j - D)",
                    "1 - s_b ** (-j)", "O_term = (C_end - C_start) + O_semi"):
        assert formula in text, formula
    # every test the page names exists (so a renamed test updates the page)
    named = sorted(set(re.findall(r"`(tests/[\w/]+\.py)::(\w+)`", text)))
    assert len(named) >= 40
    defined: dict[str, set[str]] = {}
    for file, func in named:
        if file not in defined:
            tree = ast.parse((ROOT / file).read_text(encoding="utf-8"))
            defined[file] = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        assert func in defined[file], f"docs/timing-model.md names {file}::{func}, which does not exist"
    # the README and the code modules point to the page
    for name in ("README.md", "sakuga_render/timing.py", "sakuga_render/shapes.py", "sakuga_render/plan.py",
                 "sakuga_render/face/mouth.py", "sakuga_render/face/eyes.py"):
        assert "docs/timing-model.md" in (ROOT / name).read_text(encoding="utf-8"), name


def test_top_level_is_the_fixed_layout():
    """The repository's top level is fixed: these files and folders, nothing else tracked."""
    import subprocess

    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
    if not tracked:  # not a git checkout (an unpacked sdist): nothing to check
        return
    top = {p.split("/", 1)[0] for p in tracked}
    assert top <= {*TOP_FILES, *FOLDERS, ".gitignore"}, sorted(top - {*TOP_FILES, *FOLDERS})
