"""The shape of the code: no import cycle between the package's modules, every dependency used.

The import graph is read from the source (every ``import`` statement,
including those inside functions and under ``TYPE_CHECKING``), so an import
that only runs on some code path still counts.
"""

from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

from rigkit import ROOT
PACKAGE = ROOT / "sakuga_render"


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    base = module.split(".") if is_package else module.split(".")[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def import_graph() -> dict[str, set[str]]:
    """``module -> the package modules it imports`` (a ``from pkg import name`` of a submodule
    counts as importing that submodule; importing a package counts as importing its ``__init__``)."""
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = (_resolve(mod, is_package, node.level, node.module) if node.level
                        else node.module or "")
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            for t in targets:
                if t in mods and t != mod:
                    graph[mod].add(t)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def _package_of_module(mod: str) -> bool:
    return (PACKAGE / Path(*mod.split(".")[1:]) / "__init__.py").exists()


def test_no_import_cycle():
    graph = import_graph()
    # a package's __init__ re-exporting its submodules is not a cycle with them: a submodule
    # importing a sibling through the package is resolved to the sibling itself above
    for mod in list(graph):
        if _package_of_module(mod):
            graph[mod] = {m for m in graph[mod] if not m.startswith(mod + ".")}
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


#: the face parts, one module each (issue 27)
FACE = ["sakuga_render.face.mouth", "sakuga_render.face.eyes", "sakuga_render.face.gaze",
        "sakuga_render.face.brows"]


def test_the_face_data_flows_one_way():
    """sound analysis and shape levels -> the face parts -> the plan, never back."""
    graph = import_graph()
    face = {m for m in graph if m.startswith("sakuga_render.face")}
    assert set(FACE) <= face
    below = {"sakuga_render.audio": face | {"sakuga_render.shapes", "sakuga_render.plan"},
             "sakuga_render.shapes": face | {"sakuga_render.audio", "sakuga_render.plan"},
             **{m: {"sakuga_render.plan"} for m in face}}
    for mod, forbidden in below.items():
        bad = sorted(graph[mod] & forbidden)
        assert not bad, f"{mod} imports {bad}"
    assert set(FACE) <= graph["sakuga_render.plan"], "build_plan calls every part's plan_*"


def _imports_inside_functions(path: Path) -> list[str]:
    out = []
    for fn in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out += [f"{path.name}:{node.lineno}" for node in ast.walk(fn)
                    if isinstance(node, (ast.Import, ast.ImportFrom))]
    return out


def test_the_plan_and_the_face_import_nothing_lazily():
    """No import inside a function of the plan, the shapes, the audio analysis or the face
    parts: a lazy import there would hide a cycle from `test_no_import_cycle`'s reader."""
    mods = _modules()
    lazy = [hit for m in ["sakuga_render.plan", "sakuga_render.shapes", "sakuga_render.audio",
                          *FACE]
            for hit in _imports_inside_functions(mods[m])]
    assert not lazy, f"imports inside functions: {lazy}"


def test_the_stages_do_not_import_the_edges():
    """Pure stages import no loader, writer, CLI or API module (data flows one way)."""
    graph = import_graph()
    pure = ["sakuga_render.timing", "sakuga_render.keys", "sakuga_render.shapes", "sakuga_render.plan",
            "sakuga_render.pose", "sakuga_render.raster", "sakuga_render.rig",
            "sakuga_render.checks", "sakuga_render.timebase", *FACE,
            *sorted(m for m in graph if m.startswith("sakuga_render.spine"))]
    edges = ("sakuga_render.cli", "sakuga_render.api", "sakuga_render.formats",
             "sakuga_render.render", "sakuga_render.review", "sakuga_render.io")
    for mod in pure:
        bad = sorted(t for t in graph[mod] if t.startswith(edges))
        assert not bad, f"{mod} imports {bad}"


def test_the_spine_model_and_pose_math_do_no_io():
    """`sakuga_render.spine` (the skeleton data model every reader produces, and the pose
    math) imports no reader, loader or writer: the readers import it, never the reverse."""
    graph = import_graph()
    spine = sorted(m for m in graph if m.startswith("sakuga_render.spine"))
    assert {"sakuga_render.spine.model", "sakuga_render.spine.bones",
            "sakuga_render.spine.constraints", "sakuga_render.spine.physics",
            "sakuga_render.spine.mesh", "sakuga_render.spine.curves"} <= set(spine)
    for mod in spine:
        bad = sorted(t for t in graph[mod] if t.startswith(("sakuga_render.io", "sakuga_render.cli",
                                                             "sakuga_render.formats")))
        assert not bad, f"{mod} imports {bad}"


_IMPORT_NAMES = {"pillow": "PIL", "scikit-image": "skimage", "openimageio": "OpenImageIO",
                 "imageio-ffmpeg": "imageio_ffmpeg", "openexr": "OpenEXR",
                 "opencv-python-headless": "cv2"}


def _imported_top_names() -> set[str]:
    names: set[str] = set()
    for path in [*PACKAGE.rglob("*.py"), *(ROOT / "tests").rglob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                names.add(node.module.split(".")[0])
    return names


def test_the_edge_check_sees_lazy_imports_of_io():
    """An import inside a function counts: the check above would catch `rig` decoding through `io`."""
    graph = import_graph()
    assert "sakuga_render.part_images" in graph["sakuga_render.rig"]
    assert "sakuga_render.part_images" in graph["sakuga_render.raster"]
    assert "sakuga_render.names" in graph["sakuga_render.shot"]


def test_every_declared_dependency_is_imported():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = list(project["dependencies"])
    imported = _imported_top_names()
    unused = []
    for spec in declared:
        name = re.split(r"[<>=!~\[; ]", spec, maxsplit=1)[0].lower()
        module = _IMPORT_NAMES.get(name, name.replace("-", "_"))
        if module not in imported:
            unused.append(name)
    assert not unused, f"declared but never imported: {unused}"


def _third_party_users() -> dict[str, set[str]]:
    """``top-level module -> the package files that import it`` (inside functions too)."""
    users: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.module
                     and not node.level else [])
            for name in names:
                users.setdefault(name.split(".")[0], set()).add(path.relative_to(PACKAGE).as_posix())
    return users


def test_each_extra_serves_its_one_path_and_the_core_renders():
    """issue 29: the plain install carries what rendering needs; an extra is only imported by
    the path it serves (the farm, MP4 movies), and the test-only libraries not at all."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = {name: {re.split(r"[<>=!~\[; ]", spec, maxsplit=1)[0].lower() for spec in specs}
              for name, specs in project["optional-dependencies"].items()}
    core = {re.split(r"[<>=!~\[; ]", spec, maxsplit=1)[0].lower() for spec in project["dependencies"]}
    assert extras["farm"] == {"dask", "distributed"} and extras["movie"] == {"imageio", "imageio-ffmpeg"}
    assert {"scikit-image", "openimageio"} <= extras["test"]
    assert not core & set().union(*extras.values())
    users = _third_party_users()
    assert users.get("dask", set()) | users.get("distributed", set()) == {"farm.py"}
    assert users.get("imageio", set()) | users.get("imageio_ffmpeg", set()) == {"review/movie.py"}
    assert "skimage" not in users and "OpenImageIO" not in users


def test_the_farm_without_its_extra_names_it(monkeypatch):
    import sys

    import pytest

    from sakuga_render import farm

    monkeypatch.setitem(sys.modules, "distributed", None)  # as if Dask were not installed
    with pytest.raises(farm.FarmError, match=r"pip install 'sakuga_render\[farm\]'"):
        with farm.farm_client(None, 1):
            pass
