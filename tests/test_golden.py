"""Golden frames and plans: a few frames of the sample shot at quarter size, and the sample
shots' plans (JSON and CSV, as `sakuga-render plan` writes them), against tests/golden/.

Two-level tolerance (as Manim's frame tests): a pixel "differs" when any
channel differs by more than PIXEL_TOLERANCE, and the test fails when more
than FRACTION_TOLERANCE of the pixels differ. A missing reference fails;
``make golden-update`` (pytest --golden-update) rewrites the references; a
failure writes ``tests/golden/diff/<name>.png`` (reference | render | diff). A plan must
match its reference byte for byte once the repository's own path is written ``<repo>``:
any change to a timing, mouth or eye rule, a rounding or a field shows there.
"""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from sakuga_render.motion import load_motion
from sakuga_render.plan import build_plan
from sakuga_render.render import render_frame
from sakuga_render.cutout import open_rig
from sakuga_render.shot import apply_overrides, load_shot

from rigkit import LOOK, PAN, ROOT, TALK, WAVE, cli

GOLDEN = ROOT / "tests" / "golden"
PIXEL_TOLERANCE = 2        # 8-bit levels
FRACTION_TOLERANCE = 0.001  # of all pixels
SCALE = 0.25
# (mode, frame): the key pose, an inbetween of the raise, a mouth-open frame, the fast
# blink's closed frame, the slow blink's mid frame, and the same frames smooth.
CASES = [("sakuga", 0), ("sakuga", 5), ("sakuga", 22), ("sakuga", 33), ("sakuga", 73),
         ("smooth", 5), ("smooth", 33), ("smooth", 68)]


@pytest.fixture(scope="module")
def sample():
    shot = load_shot(ROOT / "rigs" / "hana" / "wave.shot.json")
    rig = open_rig(shot.rig_path)
    motion = load_motion(shot.motion_path, rig)
    plans = {"sakuga": build_plan(shot.name, rig, motion, shot.settings),
             "smooth": build_plan(shot.name, rig, motion,
                                  apply_overrides(shot.settings, smooth=True))}
    return rig, plans


def write_diff(folder: Path, name: str, ref: np.ndarray, got: np.ndarray) -> Path:
    diff = np.abs(ref.astype(np.int16) - got.astype(np.int16)).max(axis=2)
    vis = np.zeros_like(ref)
    vis[..., 0] = np.clip(diff * 16, 0, 255)
    vis[..., 3] = 255
    sheet = np.concatenate([ref, got, vis], axis=1)
    out = folder / "diff" / f"{name}.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(sheet, "RGBA").save(out)
    return out


def check_golden(folder: Path, name: str, got: np.ndarray, update: bool = False) -> None:
    """Compare ``got`` with ``folder/name.png`` under the two-level tolerance (or rewrite it)."""
    ref_path = folder / f"{name}.png"
    if update:
        folder.mkdir(parents=True, exist_ok=True)
        Image.fromarray(got, "RGBA").save(ref_path)
        return
    if not ref_path.exists():
        pytest.fail(f"missing reference {ref_path}; run `make golden-update`")
    with Image.open(ref_path) as im:
        ref = np.asarray(im.convert("RGBA"))
    if ref.shape != got.shape:
        pytest.fail(f"{name}: size {got.shape} differs from the reference {ref.shape}")
    differs = (np.abs(ref.astype(np.int16) - got.astype(np.int16)) > PIXEL_TOLERANCE).any(axis=2)
    fraction = differs.mean()
    if fraction > FRACTION_TOLERANCE:
        path = write_diff(folder, name, ref, got)
        pytest.fail(f"{name}: {fraction:.4%} of pixels differ by more than {PIXEL_TOLERANCE} "
                    f"levels (allowed {FRACTION_TOLERANCE:.2%}); diff image: {path}")


@pytest.mark.parametrize("mode,frame", CASES)
def test_golden_frame(sample, golden_update, mode, frame):
    rig, plans = sample
    got = render_frame(rig, plans[mode], frame, proxy_scale=SCALE)
    check_golden(GOLDEN, f"wave_{mode}_{frame:04d}", got, golden_update)


# the look shot (issue 27): looking off (the dart's pose), the blink on the head turn, brows up
# and the open mouth of "a" in the line, and the shout's open mouth shaken off its place
LOOK_FRAMES = [26, 51, 62, 121]


@pytest.fixture
def look(sample_shot):
    shot = sample_shot("look")
    return shot.rig, shot.plan


@pytest.mark.parametrize("frame", LOOK_FRAMES)
def test_golden_look_frame(look, golden_update, frame):
    rig, plan = look
    got = render_frame(rig, plan, frame, proxy_scale=SCALE)
    check_golden(GOLDEN, f"look_sakuga_{frame:04d}", got, golden_update)


# the look shot's mouth at half size, cut around it: each vowel said on its own drawing
# (o, a, n on the closed drawing, i, e); at quarter size a mouth is too few pixels to tell
LOOK_MOUTH_FRAMES = [62, 66, 81, 86, 106]


def mouth_crop(rig, plan, frame: int, scale: float = 0.5) -> np.ndarray:
    """The frame at ``scale``, cut to 80x56 pixels around the mouth part's pivot."""
    img = render_frame(rig, plan, frame, proxy_scale=scale)
    part = rig.data.part("mouth")
    pose = rig.pose(plan.values_at(frame), None, plan.shapes_at(frame))
    m = next(p for p in pose.parts if p.name == "mouth").matrix
    x, y = (np.asarray(m)[:2] @ np.array([part.pivot[0], part.pivot[1], 1.0])) * scale
    x, y = int(round(x)), int(round(y))
    return img[y - 28:y + 28, x - 40:x + 40]


@pytest.mark.parametrize("frame", LOOK_MOUTH_FRAMES)
def test_golden_look_mouth(look, golden_update, frame):
    rig, plan = look
    check_golden(GOLDEN, f"look_mouth_{frame:04d}", mouth_crop(rig, plan, frame), golden_update)


def test_harness_fails_on_missing_and_changed_references(tmp_path):
    img = np.zeros((20, 30, 4), np.uint8)
    img[..., 3] = 255
    with pytest.raises(pytest.fail.Exception, match="missing reference"):
        check_golden(tmp_path, "a", img)
    check_golden(tmp_path, "a", img, update=True)
    check_golden(tmp_path, "a", img)  # equal: passes
    tweaked = img.copy()
    tweaked[0, 0, 0] = 2  # within the per-pixel tolerance: passes
    check_golden(tmp_path, "a", tweaked)
    tweaked[:5, :5, 1] = 200  # 25 of 600 pixels: fails, writes a diff image
    with pytest.raises(pytest.fail.Exception, match="of pixels differ"):
        check_golden(tmp_path, "a", tweaked)
    with Image.open(tmp_path / "diff" / "a.png") as im:
        assert im.size == (90, 20)


#: (shot, format): the sample's four shots as JSON, the talk and look shots (their mouths) as
#: CSV too
PLAN_CASES = [(WAVE, "json"), (TALK, "json"), (PAN, "json"), (LOOK, "json"), (TALK, "csv"),
              (LOOK, "csv")]


def check_golden_text(path: Path, got: str, update: bool = False) -> None:
    """Compare ``got`` with the text file ``path`` exactly (or rewrite it)."""
    if update:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(got, encoding="utf-8")
        return
    if not path.exists():
        pytest.fail(f"missing reference {path}; run `make golden-update`")
    ref = path.read_text(encoding="utf-8")
    if got != ref:
        ref_lines, got_lines = ref.splitlines(), got.splitlines()
        at = next((i for i, (a, b) in enumerate(zip(ref_lines, got_lines)) if a != b),
                  min(len(ref_lines), len(got_lines)))
        pytest.fail(f"{path.name} differs from line {at + 1}: reference "
                    f"{ref_lines[at] if at < len(ref_lines) else '<end>'!r}, now "
                    f"{got_lines[at] if at < len(got_lines) else '<end>'!r}; if the change is "
                    "meant, run `make golden-update`")


@pytest.mark.parametrize("shot,fmt", PLAN_CASES, ids=lambda v: getattr(v, "stem", v))
def test_golden_plan(tmp_path, capsys, golden_update, shot, fmt):
    out = tmp_path / f"plan.{fmt}"
    code, _, err = cli(["plan", shot, "--format", fmt, "-o", out], capsys)
    assert code == 0, err
    text = out.read_text(encoding="utf-8").replace(str(ROOT), "<repo>")
    check_golden_text(GOLDEN / "plans" / f"{shot.name.split('.')[0]}.plan.{fmt}", text,
                      golden_update)


def test_text_harness_fails_on_missing_and_changed_references(tmp_path):
    ref = tmp_path / "a.txt"
    with pytest.raises(pytest.fail.Exception, match="missing reference"):
        check_golden_text(ref, "x\ny\n")
    check_golden_text(ref, "x\ny\n", update=True)
    check_golden_text(ref, "x\ny\n")
    with pytest.raises(pytest.fail.Exception, match=r"differs from line 2: reference 'y', now 'z'"):
        check_golden_text(ref, "x\nz\n")
    with pytest.raises(pytest.fail.Exception, match=r"line 3: reference '<end>', now 'w'"):
        check_golden_text(ref, "x\ny\nw\n")
