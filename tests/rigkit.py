"""Tiny synthetic rigs, motions and images written into a test's temporary folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image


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
