"""Plant plausible bugs in the core, one at a time, and count how many the tests catch.

Each `Mutant` is one small change a developer could plausibly make by mistake (a sign, a
bound, a constant, a tie-break, a dropped check) to one rule of the core: timing, keys,
the mouth, the eyes, the audio analysis, the compositor, the camera and the writers. The
tool copies the tracked files of the repository into a temporary folder, plants one bug
there, runs the tests of that area (``pytest -x -m "not slow"``), and restores the file;
a bug is *caught* when a test fails. The working tree is never touched.

    python tools/plant_bugs.py                  # every mutant, a table on stdout
    python tools/plant_bugs.py --only mouth     # the mutants whose id starts with 'mouth'
    python tools/plant_bugs.py --list           # the mutants, without running anything

Each mutant names a snippet that must occur exactly once in the package (so the list
fails loudly, naming the mutant, when the code it plants into has changed). A change that
cannot alter any result (an *equivalent* mutant, such as moving the middle drawing of
``both`` spacing to the other half, where both formulas give 1/2, or clipping a blended
colour to 1 instead of its alpha, which the compositing formulas never exceed) is not listed.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The tests each area's bugs are run against (fast ones; the slow ones add little here), plus
#: the package's docstring examples (`make test` runs them too).
DOCTESTS = "sakuga_render"
#: The edges of the rules that planted bugs showed unheld (every area runs them: they are quick).
EDGES = "tests/test_rule_edges.py"
AREAS = {
    "timing": ["tests/test_timing.py", "tests/test_plan.py", "tests/test_golden.py"],
    "keys": ["tests/test_keys.py", "tests/test_plan.py", "tests/test_timing.py"],
    "mouth": ["tests/test_shapes.py", "tests/test_audio.py", "tests/test_plan.py",
              "tests/test_golden.py"],
    "eyes": ["tests/test_shapes.py", "tests/test_plan.py", "tests/test_golden.py"],
    "audio": ["tests/test_audio.py", "tests/test_audio_cases.py"],
    "raster": ["tests/test_raster.py", "tests/test_encoders.py", "tests/test_raster_mesh.py", "tests/test_golden.py",
               "tests/test_warp_reference.py", "tests/test_layers.py"],
    "camera": ["tests/test_layers.py", "tests/test_warp_reference.py", "tests/test_review.py"],
    "writers": ["tests/test_encoders.py", "tests/test_cli.py", "tests/test_golden.py"],
}


@dataclass(frozen=True)
class Mutant:
    id: str          # area.name: the area chooses the tests
    old: str         # a snippet that occurs exactly once in sakuga_render/
    new: str
    why: str = ""

    @property
    def area(self) -> str:
        return self.id.split(".", 1)[0]


MUTANTS = [
    # timing: holds, spacing, keys
    Mutant("timing.drawings_floor", "return max(1, length // spec.koma)",
           "return max(1, -(-length // spec.koma))", "ceil instead of floor: a short last hold"),
    Mutant("timing.key_hold_remainder", "return [n + (int(length) - d * n)] + [n] * (d - 1)",
           "return [n] * (d - 1) + [n + (int(length) - d * n)]", "the remainder on the last drawing"),
    Mutant("timing.even_spacing", "        tau = a + (length * j) / d\n",
           "        tau = a + (length * j) / (d + 1)\n", "even spacing off by one drawing"),
    Mutant("timing.tame_exponent", "        tau = a + length * spec.tame ** (j - d)\n",
           "        tau = a + length * spec.tame ** (j - d + 1)\n", "tame's exponent off by one"),
    Mutant("timing.tsume_sign", "        tau = b - length * spec.tsume ** (-j)\n",
           "        tau = b - length * spec.tsume ** (-j - 1)\n", "tsume's exponent off by one"),
    Mutant("timing.last_key_tau", "    tau[last] = float(last)\n", "    tau[last] = float(last - 1)\n",
           "the last key shows the frame before"),
    Mutant("timing.key_flag_span", "        is_key[a : a + holds[0]] = True",
           "        is_key[a : a + 1] = True", "only the key's first frame is flagged a key"),
    Mutant("timing.keys_order_check", "        if after < before:\n            raise SettingsError(f\"keys must",
           "        if after < before - 1:\n            raise SettingsError(f\"keys must",
           "keys one frame out of order accepted"),
    # keys: merging point times
    Mutant("keys.gap_before", "if f - before >= gap_of(before) and after - f >= gap_of(f):",
           "if f - before >= gap_of(before) - 1 and after - f >= gap_of(f):",
           "a key one frame short of the koma after the one before"),
    Mutant("keys.gap_after", "if f - before >= gap_of(before) and after - f >= gap_of(f):",
           "if f - before >= gap_of(before) and after - f >= gap_of(before):",
           "the koma of the wrong segment"),
    Mutant("keys.tie_to_earlier", "key = lo if f - lo <= hi - f else hi",
           "key = lo if f - lo < hi - f else hi", "a tie goes to the later key"),
    Mutant("keys.extreme_first", "        return (-extreme, -swing, -count, f)",
           "        return (-swing, -extreme, -count, f)", "swing before turning"),
    Mutant("keys.extreme_sign", "                if before * after < 0:\n                    entry[0] = 1.0",
           "                if before * after <= 0:\n                    entry[0] = 1.0",
           "a rest counted as a turn"),
    # the mouth
    Mutant("mouth.pause_long", "    return n_mouth, 3 * n_mouth", "    return n_mouth, 2 * n_mouth",
           "a long pause from two holds"),
    Mutant("mouth.pause_short", "    return n_mouth, 3 * n_mouth", "    return n_mouth + 1, 3 * n_mouth",
           "a short pause one frame longer"),
    Mutant("mouth.phrase_end_tie", "end = early if early is not None and (e + 1 - early) < (late - (e + 1)) else late",
           "end = early if early is not None and (e + 1 - early) <= (late - (e + 1)) else late",
           "a tie closes early"),
    Mutant("mouth.next_change_window", "if i < len(starts) and starts[i] <= c + 2 * koma - 1:",
           "if i < len(starts) and starts[i] <= c + 2 * koma:",
           "a change two holds later"),
    Mutant("mouth.onset_order", "        for cand in (t - 1, t + 1):", "        for cand in (t + 1, t - 1):",
           "the onset prefers the later body drawing"),
    Mutant("mouth.pause_shape", "    return Shape.MID if previous is Shape.OPEN else Shape(previous)",
           "    return Shape.CLOSED if previous is Shape.OPEN else Shape(previous)",
           "a medium pause closes"),
    Mutant("mouth.levels_mid", "    return (low, low + r_mid * (high - low), high)",
           "    return (low, high - r_mid * (high - low), high)", "mid measured from the top"),
    Mutant("mouth.levels_still", "if x.size == 0 or float(x.max() - x.min()) <= 1e-6 * (pmax - pmin):",
           "if x.size == 0 or float(x.max() - x.min()) < 0:", "a still channel keeps its own levels"),
    Mutant("mouth.pick_closed", "    if loudness < mid:\n        return Shape.CLOSED",
           "    if loudness <= mid:\n        return Shape.CLOSED", "the mid threshold itself closed"),
    Mutant("mouth.pick_open", "    return Shape.MID if loudness < open_ else Shape.OPEN",
           "    return Shape.MID if loudness <= open_ else Shape.OPEN", "the open threshold itself mid"),
    Mutant("mouth.repeat_tie", "return Shape.CLOSED if (loudness - mid) < (open_ - loudness) else Shape.OPEN",
           "return Shape.CLOSED if (loudness - mid) <= (open_ - loudness) else Shape.OPEN",
           "a no-repeat tie goes to closed"),
    # the eyes
    Mutant("eyes.koma_fast", "    return 1 if o_term <= 3 else 2 if o_term <= 5 else 3",
           "    return 1 if o_term < 3 else 2 if o_term <= 5 else 3", "eq. 7's first bound"),
    Mutant("eyes.koma_slow", "    return 1 if o_term <= 3 else 2 if o_term <= 5 else 3",
           "    return 1 if o_term <= 3 else 2 if o_term < 5 else 3", "eq. 7's second bound"),
    Mutant("eyes.merge_touching", "        if out and b.closing_start <= out[-1].end:",
           "        if out and b.closing_start < out[-1].end:", "windows that touch are not merged"),
    Mutant("eyes.gap_frames", "BLINK_GAP_FRAMES = 6", "BLINK_GAP_FRAMES = 5", "a shorter gap splits a blink"),
    Mutant("eyes.closing_open",
           "        for f in range(b.closing_start, b.c_start):\n            track[f] = Shape.OPEN",
           "        for f in range(b.closing_start, b.c_start):\n            track[f] = Shape.MID",
           "a mid drawing on the way down"),
    Mutant("eyes.overlap_check", "        if previous is not None and b.closing_start <= previous.end:",
           "        if previous is not None and b.closing_start < previous.end:",
           "touching windows accepted by eye_track"),
    # audio
    Mutant("audio.hysteresis", "        talking = v >= on if not talking else v >= off",
           "        talking = v >= on if not talking else v >= on", "no hysteresis"),
    Mutant("audio.gap_join", "        if merged and s - merged[-1][1] - 1 <= gap:",
           "        if merged and s - merged[-1][1] - 1 < gap:", "a gap of exactly `gap` frames splits"),
    Mutant("audio.min_frames", "    return [(s, e) for s, e in merged if e - s + 1 >= min_frames]",
           "    return [(s, e) for s, e in merged if e - s >= min_frames]", "the shortest burst one frame longer"),
    Mutant("audio.back_reach", "            while j >= 0 and not mask[j] and env[j] >= off:",
           "            while j > 0 and not mask[j] and env[j] >= off:", "no reach back to frame 0"),
    Mutant("audio.floor_percentile", "FLOOR_PERCENTILE = 10.0", "FLOOR_PERCENTILE = 50.0",
           "the noise floor from the median"),
    Mutant("audio.voiced_db", "VOICED_DB = 20.0", "VOICED_DB = 40.0", "voiced frames down to -40 dB"),
    Mutant("audio.silence", "    if peak < 10.0 ** (SILENCE_DBFS / 20.0) or peak < gate:",
           "    if peak < 10.0 ** (SILENCE_DBFS / 20.0):", "noise only counts as speech"),
    Mutant("audio.min_speech", "MIN_SPEECH_FRAMES = 2", "MIN_SPEECH_FRAMES = 1", "a one-frame click opens the mouth"),
    # raster and colour
    Mutant("raster.srgb_knee", "return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)",
           "return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.2)", "gamma 2.2 for sRGB"),
    Mutant("raster.unpremultiply_cap", "        flat[partial, :3] = np.minimum(q, 255).astype(np.uint8)",
           "        flat[partial, :3] = np.minimum(q, 254).astype(np.uint8)", "colour capped one below white"),
    Mutant("raster.unpremultiply_round", "        q = np.floor(px[:, :3].astype(np.float32) * np.float32(255)",
           "        q = np.rint(px[:, :3].astype(np.float32) * np.float32(255)", "rounding, not Pillow's floor"),
    Mutant("raster.over_alpha", "        a = s_a + d_a * (1.0 - s_a)\n", "        a = s_a + d_a\n",
           "a blend mode's alpha adds (W3C: over)"),
    Mutant("raster.screen", "    return b + s - b * s", "    return b + s", "screen adds"),
    Mutant("raster.multiply", '"multiply": lambda b, s: b * s,', '"multiply": lambda b, s: s,',
           "multiply draws as normal"),
    Mutant("raster.backdrop_term", "rgb = s_rgb * (1.0 - d_a) + d_rgb * (1.0 - s_a) + s_a * d_a * mixed",
           "rgb = d_rgb * (1.0 - s_a) + s_a * d_a * mixed", "a mode's layer vanishes over transparency"),
    # camera
    Mutant("camera.roll_sign", "m = translate(cx, cy) @ affine_matrix(rotation_deg=-rot) @ scale_matrix(zoom)",
           "m = translate(cx, cy) @ affine_matrix(rotation_deg=rot) @ scale_matrix(zoom)",
           "the roll turns the picture with the camera"),
    Mutant("camera.parallax", "    return m @ translate(-cx - parallax * x, -cy - parallax * y)",
           "    return m @ translate(-cx - parallax * x, -cy - y)", "parallax ignored on y"),
    # writers
    Mutant("writers.exr_line_order", '"lineOrder": ("lineOrder", b"\\0"),  # increasing y',
           '"lineOrder": ("lineOrder", b"\\1"),  # increasing y', "EXR says decreasing y"),
    Mutant("writers.exr_white", "REC709_CHROMATICITIES = (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290)",
           "REC709_CHROMATICITIES = (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3127)", "a wrong white point"),
    Mutant("writers.exr_window", "    box = struct.pack(\"<4i\", 0, 0, width - 1, height - 1)",
           "    box = struct.pack(\"<4i\", 0, 0, width, height - 1)", "the data window one pixel wide"),
    Mutant("writers.exr_attr_order",
           "    head = b\"\".join(_attribute(n, *attrs[n]) for n in sorted(attrs, key=str.encode))",
           "    head = b\"\".join(_attribute(n, *attrs[n]) for n in attrs)", "attributes unsorted"),
]


def _locate(package: Path, snippet: str) -> Path:
    hits = [(p, p.read_text(encoding="utf-8").count(snippet)) for p in package.rglob("*.py")]
    found = [(p, c) for p, c in hits if c]
    if len(found) != 1 or found[0][1] != 1:
        where = ", ".join(f"{p.relative_to(package.parent)} x{c}" for p, c in found) or "nowhere"
        raise SystemExit(f"mutant snippet must occur exactly once in sakuga_render/, found {where}:\n"
                         f"{snippet}")
    return found[0][0]


def _copy_tree(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
                           ).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file():
            target = dest / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, target)


def run(mutants: list[Mutant], timeout: float) -> list[tuple[Mutant, str, float]]:
    results = []
    with tempfile.TemporaryDirectory(prefix="plant-") as tmp:
        copy = Path(tmp) / "repo"
        _copy_tree(copy)
        env = {**os.environ, "PYTHONPATH": str(copy)}
        for m in mutants:
            target = _locate(copy / "sakuga_render", m.old)
            original = target.read_text(encoding="utf-8")
            target.write_text(original.replace(m.old, m.new), encoding="utf-8")
            start = time.monotonic()
            try:
                proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-m", "not slow",
                                       "-p", "no:cacheprovider", DOCTESTS, EDGES,
                                       *AREAS[m.area]], cwd=copy, env=env,
                                      capture_output=True, text=True, timeout=timeout)
                verdict = "caught" if proc.returncode != 0 else "missed"
            except subprocess.TimeoutExpired:
                verdict = "caught (timeout)"
            finally:
                target.write_text(original, encoding="utf-8")
            took = time.monotonic() - start
            results.append((m, verdict, took))
            print(f"{m.id:32} {verdict:16} {took:6.1f} s  {m.why}", flush=True)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default="", help="run the mutants whose id starts with this")
    parser.add_argument("--list", action="store_true", help="list the mutants, run nothing")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds per mutant")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTANTS if m.id.startswith(args.only)]
    for m in chosen:
        _locate(ROOT / "sakuga_render", m.old)  # every snippet still plants somewhere
    if args.list:
        for m in chosen:
            print(f"{m.id:32} {m.why}")
        return 0
    results = run(chosen, args.timeout)
    caught = sum(v.startswith("caught") for _, v, _ in results)
    print(f"\n{caught} of {len(results)} planted bugs caught ({100 * caught / max(1, len(results)):.0f} %)")
    for m, v, _ in results:
        if v == "missed":
            print(f"  missed: {m.id} ({m.why})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
