"""Measure how many automatically planted bugs the tests catch in the core (a mutation score).

`tools/plant_bugs.py` plants hand-picked plausible bugs; this tool lets a mutation-testing
tool, cosmic-ray (``pip install -e '.[mutation]'``), find the candidate changes in the core
modules itself: every number (``n`` -> ``n + 1``, ``n - 1``), comparison (``<`` -> ``<=``, ...),
arithmetic operator among ``+ - * / // %``, boolean (``and`` -> ``or``, ``True`` -> ``False``),
an added or dropped ``not``, a dropped unary minus, a loop that runs zero times, ``break`` for
``continue``. (cosmic-ray's bitwise and shift replacements are left out: no one types ``<<`` for
``+`` by mistake, and they only inflate the score with type errors.)

Running all of them (about 8 000 in the core) takes many CPU hours, so the tool runs a random
sample of each area, chosen by ``--seed``: a sampled share is an unbiased estimate of the whole
share, and the same seed on the same commit picks the same mutants. Each mutant is planted in
a copy of the tracked files (the working tree is never touched) and that area's fast tests run
against it first (``pytest -x -m "not slow"`` with the module's own doctests); a mutant those
let pass is then run against a wider suite, ``--confirm``: ``fast`` (the default) is the whole
fast loop, ``pytest -m "not slow"`` over every test and doctest, ``full`` is everything
``make test`` runs, ``area`` stops at the area's own tests (quicker, and a lower bound). Every
suite used must first pass on the unchanged code, or nothing is measured. A mutant is *killed*
when a test fails or times out, and *survives* when every test passes.

    python tools/mutation_score.py --sample 30            # 30 mutants an area, a table
    python tools/mutation_score.py --area mouth --sample 100 --report out/mouth.md

A survivor is either a gap in the tests or an *equivalent* mutant (a change no input can
observe, such as ``range(0, n)`` -> ``range(1 - 1, n)``); the report lists each survivor's diff
so that it can be told which, and docs/development.md records the last measured scores.
"""

from __future__ import annotations

import argparse
import ast
import io
import os
import random
import shlex
import sqlite3
import subprocess
import sys
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Area:
    modules: tuple[str, ...]
    tests: tuple[str, ...]


#: The core's areas: their modules and the tests each area's mutants run against.
AREAS = {
    "timing": Area(("sakuga_render/timing.py", "sakuga_render/keys.py"),
                   ("tests/test_timing_reference.py", "tests/test_timing.py", "tests/test_keys.py",
                    "tests/test_keys_stepped.py",
                    "tests/test_plan.py", "tests/test_golden.py", "tests/test_rule_edges.py")),
    "shapes": Area(("sakuga_render/shapes.py",),
                   ("tests/test_shapes_reference.py", "tests/test_shapes.py", "tests/test_plan.py",
                    "tests/test_golden.py", "tests/test_rule_edges.py")),
    "mouth": Area(("sakuga_render/face/mouth.py",),
                  ("tests/test_mouth_reference.py", "tests/test_vowels.py", "tests/test_shapes.py",
                   "tests/test_audio.py", "tests/test_audio_cases.py", "tests/test_vowel_mouths.py",
                   "tests/test_shout_shake.py",
                   "tests/test_plan.py", "tests/test_golden.py", "tests/test_rule_edges.py")),
    "eyes": Area(("sakuga_render/face/eyes.py",),
                 ("tests/test_eyes_reference.py", "tests/test_shapes.py", "tests/test_face.py", "tests/test_plan.py",
                  "tests/test_golden.py", "tests/test_rule_edges.py")),
    "raster": Area(("sakuga_render/raster.py", "sakuga_render/blend.py"),
                   ("tests/test_compositor_reference.py", "tests/test_blend.py",
                    "tests/test_raster.py", "tests/test_layers.py",
                    "tests/test_warp_reference.py", "tests/test_raster_mesh.py",
                    "tests/test_golden.py")),
    "writers": Area(("sakuga_render/io/exr.py", "sakuga_render/io/writers.py"),
                    ("tests/test_encoders.py", "tests/test_cli.py", "tests/test_golden.py")),
    "audio": Area(("sakuga_render/audio.py",),
                  ("tests/test_audio_reference.py", "tests/test_audio.py",
                   "tests/test_audio_cases.py", "tests/test_plan.py",
                   "tests/test_golden.py", "tests/test_rule_edges.py")),
    "camera": Area(("sakuga_render/camera.py", "sakuga_render/layers.py"),
                   ("tests/test_layers.py", "tests/test_raster.py", "tests/test_review.py",
                    "tests/test_golden.py", "tests/test_rule_edges.py")),
}

#: cosmic-ray operators that make plausible bugs (prefixes of its operator names).
PLAUSIBLE = (
    "core/NumberReplacer", "core/ReplaceComparisonOperator_", "core/AddNot",
    "core/ReplaceUnaryOperator_Delete_", "core/ReplaceTrueWithFalse", "core/ReplaceFalseWithTrue",
    "core/ReplaceAndWithOr", "core/ReplaceOrWithAnd", "core/ZeroIterationForLoop",
    "core/ReplaceBreakWithContinue", "core/ReplaceContinueWithBreak",
) + tuple(f"core/ReplaceBinaryOperator_{a}_{b}"
          for a in ("Add", "Sub", "Mul", "Div", "FloorDiv", "Mod")
          for b in ("Add", "Sub", "Mul", "Div", "FloorDiv", "Mod") if a != b)


def _function_rows(copy: Path, modules: tuple[str, ...], names: tuple[str, ...]
                   ) -> dict[str, set[int]]:
    """The source rows of the named functions (or methods) in each module: ``--function``."""
    rows: dict[str, set[int]] = {}
    found = set()
    for module in modules:
        tree = ast.parse((copy / module).read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name in names:
                found.add(node.name)
                end = node.end_lineno or node.lineno
                rows.setdefault(module, set()).update(range(node.lineno, end + 1))
    missing = sorted(set(names) - found)
    if missing:
        raise SystemExit(f"--function: no function {', '.join(missing)} in {', '.join(modules)}")
    return rows


def _is_keyword_marker(copy: Path, module: str, row: int, col: int) -> bool:
    """A bare ``*`` in a parameter list (keyword-only marker) that cosmic-ray takes for ``*``.

    Turning it into ``/`` is no operator change anyone makes by mistake, so it is not planted.
    """
    lines = (copy / module).read_text(encoding="utf-8").splitlines()
    rest = lines[row - 1][col + 1:].lstrip() if row <= len(lines) else ""
    return lines[row - 1][col:col + 1] == "*" and rest.startswith(",")


def _copy_head(dest: Path) -> str:
    """The tracked files of HEAD into ``dest``; returns the commit."""
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True, check=True).stdout.strip()
    tar = subprocess.run(["git", "archive", "--format=tar", commit], cwd=ROOT,
                         capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as archive:
        archive.extractall(dest, filter="data")
    # a repository of its own, for the tests that read the tracked files (tests/test_repo.py)
    git = ["git", "-c", "user.name=mutation", "-c", "user.email=mutation@localhost"]
    for args in (["init", "-q"], ["add", "-A"], ["commit", "-q", "-m", commit]):
        subprocess.run([*git, *args], cwd=dest, check=True, capture_output=True)
    return commit


_PYTEST = f"{shlex.quote(sys.executable)} -m pytest -x -q -p no:cacheprovider"

#: The wider suite a mutant that passes its area's tests runs against (see the module docstring).
CONFIRM = {"area": None, "fast": f"{_PYTEST} -m 'not slow'", "full": _PYTEST}


def _area_command(area: Area) -> str:
    tests = " ".join(shlex.quote(p) for p in (*area.modules, *area.tests))
    return f"{_PYTEST} -m 'not slow' {tests}"


def _baseline(label: str, command: str, copy: Path, env: dict[str, str]) -> None:
    """A suite must pass on the unchanged code, or every mutant would count as killed."""
    proc = subprocess.run(shlex.split(command), cwd=copy, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = "\n".join(proc.stdout.strip().splitlines()[-5:])
        raise SystemExit(f"{label}: the tests fail without any mutant (is `make install` current?); "
                         f"nothing measured:\n{tail}")


def _config(name: str, area: Area, copy: Path, confirm: str, timeout: float) -> str:
    # the area's tests, then (only if they all pass) the wider suite: the first failure kills
    script = copy / f"mutant-tests-{name}.sh"
    wider = CONFIRM[confirm]
    script.write_text("set -e\n" + _area_command(area) + "\n" + (f"{wider}\n" if wider else ""),
                      encoding="utf-8")
    command = f"sh {shlex.quote(str(script))}"
    modules = ", ".join(f'"{m}"' for m in area.modules)
    return (f"[cosmic-ray]\nmodule-path = [{modules}]\ntimeout = {timeout}\n"
            f"excluded-modules = []\ntest-command = \"{command}\"\n\n"
            "[cosmic-ray.distributor]\nname = \"local\"\n")


def _cosmic_ray(*args: str, cwd: Path, env: dict[str, str]) -> None:
    exe = Path(sys.executable).with_name("cosmic-ray")
    subprocess.run([str(exe), *args], cwd=cwd, env=env, check=True,
                   stdout=subprocess.DEVNULL)


def run_area(name: str, copy: Path, sample: int | None, seed: int, confirm: str, timeout: float,
             functions: tuple[str, ...] = ()) -> list[tuple[str, str, str]]:
    """Sample ``sample`` plausible mutants of one area (every one when None), optionally only
    those inside ``functions``, run them; (outcome, operator, diff) each."""
    area = AREAS[name]
    env = {**os.environ, "PYTHONPATH": str(copy)}
    config = copy / f"cosmic-ray-{name}.toml"
    db = copy / f"cosmic-ray-{name}.sqlite"
    if confirm == "area":  # (a wider suite, checked once in main, holds these tests too)
        _baseline(name, _area_command(area), copy, env)
    config.write_text(_config(name, area, copy, confirm, timeout), encoding="utf-8")
    _cosmic_ray("init", str(config), str(db), cwd=copy, env=env)
    with sqlite3.connect(db) as con:
        specs = con.execute("SELECT job_id, operator_name, module_path, start_pos_row, "
                            "start_pos_col FROM mutation_specs ORDER BY module_path, "
                            "start_pos_row, start_pos_col, operator_name, occurrence").fetchall()
        plausible = [s for s in specs if s[1].startswith(PLAUSIBLE)
                     and not (s[1].startswith("core/ReplaceBinaryOperator_Mul_")
                              and _is_keyword_marker(copy, s[2], s[3], s[4]))]
        if functions:
            rows = _function_rows(copy, area.modules, functions)
            plausible = [s for s in plausible if s[3] in rows.get(s[2], set())]
        count = len(plausible) if sample is None else min(sample, len(plausible))
        chosen = {s[0] for s in random.Random(f"{seed}:{name}").sample(plausible, count)}
        con.executemany("INSERT INTO work_results (worker_outcome, output, test_outcome, diff, "
                        "job_id) VALUES ('skipped', 'not sampled', NULL, NULL, ?)",
                        [(s[0],) for s in specs if s[0] not in chosen])
    print(f"{name}: {len(chosen)} of {len(plausible)} plausible mutants "
          f"({len(specs)} in all) in {', '.join(area.modules)}", flush=True)
    _cosmic_ray("exec", str(config), str(db), cwd=copy, env=env)
    with sqlite3.connect(db) as con:
        rows = con.execute("SELECT r.test_outcome, r.worker_outcome, s.operator_name, r.diff "
                           "FROM work_results r JOIN mutation_specs s USING (job_id) "
                           "WHERE r.worker_outcome != 'skipped'").fetchall()
    return [((test or worker).lower(), op, diff or "") for test, worker, op, diff in rows]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--area", action="append", choices=sorted(AREAS),
                        help="an area to run (repeatable; default: every area)")
    parser.add_argument("--sample", type=int, default=30, help="mutants an area (default 30)")
    parser.add_argument("--all", action="store_true",
                        help="run every plausible mutant of the selection, not a sample")
    parser.add_argument("--function", action="append", default=[],
                        help="only the mutants inside this function or method of the area's "
                             "modules (repeatable): to check a reference test exhaustively")
    parser.add_argument("--seed", type=int, default=1, help="chooses the sample (default 1)")
    parser.add_argument("--confirm", choices=sorted(CONFIRM), default="fast",
                        help="the suite a mutant that passes its area's tests must also pass to "
                             "survive: fast (every not-slow test, the default), full (make test), "
                             "area (none)")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds a mutant")
    parser.add_argument("--report", type=Path, help="write the table and every survivor's diff here")
    args = parser.parse_args(argv)
    names = args.area or list(AREAS)
    lines = []
    totals = {"killed": 0, "survived": 0, "other": 0}
    with tempfile.TemporaryDirectory(prefix="mutation-") as tmp:
        copy = Path(tmp)
        commit = _copy_head(copy)
        wider = CONFIRM[args.confirm]
        if wider:
            _baseline(f"--confirm {args.confirm}", wider, copy,
                      {**os.environ, "PYTHONPATH": str(copy)})
        lines.append(f"mutation score at {commit[:12]}, seed {args.seed}, "
                     f"{args.sample} sampled mutants an area, survivors confirmed against "
                     f"--confirm {args.confirm}\n")
        lines.append("| area | killed | survived | other | score |\n|---|---:|---:|---:|---:|")
        survivors = []
        for name in names:
            results = run_area(name, copy, None if args.all else args.sample, args.seed,
                               args.confirm, args.timeout, tuple(args.function))
            killed = sum(o == "killed" for o, _, _ in results)
            survived = sum(o == "survived" for o, _, _ in results)
            other = len(results) - killed - survived
            totals["killed"] += killed
            totals["survived"] += survived
            totals["other"] += other
            score = 100 * killed / max(1, killed + survived)
            lines.append(f"| {name} | {killed} | {survived} | {other} | {score:.0f} % |")
            survivors += [(name, op, diff) for o, op, diff in results if o == "survived"]
            print(lines[-1], flush=True)
        k, s = totals["killed"], totals["survived"]
        lines.append(f"| all | {k} | {s} | {totals['other']} | {100 * k / max(1, k + s):.1f} % |")
        lines.append("\n('other': the mutant could not run, e.g. it broke the module's import.)\n")
        for name, op, diff in survivors:
            lines.append(f"### survived in {name}: {op}\n\n```diff\n{diff.strip()}\n```\n")
    text = "\n".join(lines)
    if args.report:
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(text + "\n", encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
