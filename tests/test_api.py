"""The README's Python API example runs as written, and the API agrees with the command line."""

from __future__ import annotations

import re

from sakuga_render import api
from sakuga_render.cli import main

from rigkit import ROOT


def _readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## Python API"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_api_example_runs(tmp_path, capsys, monkeypatch):
    code = _readme_example()
    monkeypatch.chdir(tmp_path)  # an empty folder: the example needs no checkout
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert re.search(r"^\d+ drawings, \d+ keys$", out, re.M), out
    assert "rendered 12 frames" in out
    frames = sorted((tmp_path / "out" / "api").glob("wave.*.png"))
    assert [f.name for f in frames] == [f"wave.{i:04d}.png" for i in range(12)]
    assert (tmp_path / "out" / "api" / "wave.xdts").is_file()


def test_api_plan_equals_cli_plan(tmp_path):
    shot = api.open_shot(ROOT / "rigs/hana/wave.shot.json", koma=2, tame=3.0)
    out = tmp_path / "p.json"
    assert main(["plan", str(ROOT / "rigs/hana/wave.shot.json"), "--koma", "2", "--tame", "3",
                 "-o", str(out)]) == 0
    assert out.read_text() == shot.plan.to_json()
