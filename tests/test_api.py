"""The README's Python API example runs as written, and the API agrees with the command line."""

from __future__ import annotations

import re

import pytest

from sakuga_render import api
from sakuga_render.cli import main
from sakuga_render.errors import OutputError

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


@pytest.mark.parametrize("frames", [(95, 120), (101, 101), (-1, 3), (10, 5), (0.0, 3), (True, 3)])
def test_a_frame_range_outside_the_shot_is_refused_before_anything_is_written(sample_shot, tmp_path,
                                                                              frames):
    """render_shot(frames=...) past the end (or not whole frames) is one clear error, as
    `--frames` is on the command line, and no folder, frame or manifest is written."""
    out = tmp_path / "out"
    with pytest.raises(OutputError) as err:
        api.render_shot(sample_shot("wave"), out, frames=frames, formats=("png",), scale=0.25)
    assert str(err.value) == (f"frames {frames[0]}-{frames[1]} is outside the shot (frames 0-100) "
                              "or ends before it starts")
    assert not out.exists()
    from sakuga_render.render import RenderOptions, render_range

    with pytest.raises(OutputError, match="is outside the shot"):  # the farm's task checks too
        render_range(sample_shot("wave").renderable_rig(), sample_shot("wave").plan,
                     RenderOptions(out, ("png",)), *frames)


def test_frames_past_the_end_from_the_command_line_exit_2(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["render", str(ROOT / "rigs/hana/wave.shot.json"), "--frames", "95-120",
                 "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err == ("sakuga-render: error: --frames 95-120 is outside the shot "
                                       "(frames 0-100) or ends before it starts\n")
    assert not out.exists()
