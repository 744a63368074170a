"""Tiny synthetic rigs, motions and images written into a test's temporary folder."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

#: The repository (the sample character is in ``ROOT / "rigs" / "hana"``).
ROOT = Path(__file__).resolve().parent.parent
#: The sample's shots.
WAVE = ROOT / "rigs" / "hana" / "wave.shot.json"
TALK = ROOT / "rigs" / "hana" / "talk.shot.json"
PAN = ROOT / "rigs" / "hana" / "pan.shot.json"
LOOK = ROOT / "rigs" / "hana" / "look.shot.json"


def run(*args, cwd=None) -> tuple[int, str, str]:
    """Run the console entry point in a subprocess (a real process: exit code, streams)."""
    proc = subprocess.run([sys.executable, "-m", "sakuga_render.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)
    return proc.returncode, proc.stdout, proc.stderr


def cli(argv, capsys) -> tuple[int, str, str]:
    """Run the CLI's ``main`` in this process: (exit code, stdout, stderr)."""
    from sakuga_render.cli import main

    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def write_png(path: Path, rgba: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.asarray(rgba, dtype=np.uint8), "RGBA").save(path)
    return path


def solid(w: int, h: int, rgba=(255, 255, 255, 255)) -> np.ndarray:
    a = np.zeros((h, w, 4), dtype=np.uint8)
    a[...] = rgba
    return a


def rig_doc(**over) -> dict:
    """A one-bone, one-part rig document (canvas 64x48, transparent)."""
    doc = {
        "schema": "sakuga_render.rig", "version": 1, "name": "tiny",
        "canvas": {"width": 64, "height": 48, "fps": 24, "background": "transparent"},
        "bones": [{"name": "root", "parent": None, "x": 32, "y": 24}],
        "parameters": [],
        "parts": [{"name": "box", "bone": "root", "image": "box.png", "order": 0}],
    }
    doc.update(over)
    return doc


def write_rig(folder: Path, doc: dict | None = None, images: dict | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    images = images if images is not None else {"box.png": solid(8, 6)}
    for name, arr in images.items():
        write_png(folder / name, arr)
    path = folder / "rig.json"
    path.write_text(json.dumps(doc if doc is not None else rig_doc(), indent=1))
    return path


def motion_doc(channels: list, n_frames: int = 10, **over) -> dict:
    doc = {"schema": "sakuga_render.motion", "version": 1, "name": "m", "fps": 24,
           "duration_frames": n_frames, "channels": channels}
    doc.update(over)
    return doc


def write_json(path: Path, doc) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1))
    return path


def mini_character(folder: Path, n_frames: int = 24) -> tuple[Path, Path, Path]:
    """A small rig with an arm, a mouth (3 drawings) and two eyes (3 drawings), a motion
    that swings the arm, talks and blinks, and a shot; returns (rig, motion, shot) paths."""
    images = {"body.png": solid(20, 30, (200, 120, 90, 255)),
              "arm.png": solid(6, 16, (90, 160, 220, 255))}
    for i, name in enumerate(("closed", "mid", "open")):
        mouth = np.zeros((8, 8, 4), np.uint8)
        mouth[4 - i - 1:4 + i + 1, :] = (150, 30, 40, 255)
        eye = np.zeros((6, 5, 4), np.uint8)
        eye[3 - i:3 + i + 1, :] = (30, 30, 60, 255)
        images[f"mouth_{name}.png"] = mouth
        images[f"eye_{name}.png"] = eye
    params = [{"name": "mouth_open", "min": 0, "max": 1, "default": 0, "role": "mouth_open"},
              {"name": "eye_l_open", "min": 0, "max": 1, "default": 1, "role": "eye_open"},
              {"name": "eye_r_open", "min": 0, "max": 1, "default": 1, "role": "eye_open"}]

    def switch(param, stem, bone, offset, order):
        return {"name": param.replace("_open", ""), "bone": bone, "offset": offset, "order": order,
                "drawings": {"parameter": param, "images": [
                    {"at": v, "image": f"{stem}_{n}.png"}
                    for v, n in ((0, "closed"), (0.5, "mid"), (1, "open"))]}}

    doc = rig_doc(
        canvas={"width": 64, "height": 48, "fps": 24, "background": "#e0e8f0"},
        bones=[{"name": "root", "parent": None, "x": 32, "y": 26},
               {"name": "arm", "parent": "root", "x": 10, "y": -12}],
        parameters=params,
        parts=[{"name": "body", "bone": "root", "image": "body.png", "order": 0},
               {"name": "arm", "bone": "arm", "image": "arm.png", "pivot": [3, 2], "order": 1},
               switch("mouth_open", "mouth", "root", [0, 6], 2),
               switch("eye_l_open", "eye", "root", [-4, -6], 3),
               switch("eye_r_open", "eye", "root", [4, -6], 3)])
    rig = write_rig(folder, doc, images)
    last = n_frames - 1
    arm = {"bone": "arm", "property": "rotation_deg", "keys": [
        {"frame": 0, "value": 0, "interp": "bezier"}, {"frame": last // 2, "value": -120,
                                                      "interp": "bezier"},
        {"frame": last, "value": -30}]}
    mouth = {"parameter": "mouth_open", "keys": [
        {"frame": 0, "value": 0}, {"frame": 3, "value": 0}, {"frame": 6, "value": 1},
        {"frame": 9, "value": 0.2}, {"frame": 12, "value": 0.9}, {"frame": 15, "value": 0}]}
    eye = [{"frame": 0, "value": 1}, {"frame": 4, "value": 1}, {"frame": 6, "value": 0},
           {"frame": 8, "value": 1}]
    motion = write_json(folder / "m.motion.json", motion_doc(
        [arm, mouth, {"parameter": "eye_l_open", "keys": eye},
         {"parameter": "eye_r_open", "keys": eye}], n_frames=n_frames))
    shot = write_json(folder / "m.shot.json", {
        "schema": "sakuga_render.shot", "version": 1, "name": "mini", "rig": "rig.json",
        "motion": "m.motion.json", "sakuga": {"koma": 3, "spacing": "both", "seed": 3}})
    return rig, motion, shot


def frames_in(folder):
    """The frame files (PNG, EXR) of a render folder, sorted; not the hidden temporaries a
    killed render leaves (``.NAME.####.tmpPID.png``)."""
    return sorted(p for p in folder.iterdir()
                  if p.suffix in (".png", ".exr") and not p.name.startswith("."))
