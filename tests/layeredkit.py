"""Layered test files: OpenRaster written here (a zip with stack.xml), and the sample
character hana laid out as a layered drawing with named face groups."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent


def layer(name, image=None, x=0, y=0, **attrs):
    """A layer node: ``image`` a PIL RGBA image (None for an empty layer)."""
    return {"name": name, "image": image, "x": x, "y": y, **attrs}


def stack(name, children, **attrs):
    """A group node; ``children`` top first (as stack.xml lists them)."""
    return {"name": name, "children": children, **attrs}


def _xml(node, files, out):
    attrs = {k: v for k, v in node.items() if k not in ("name", "image", "children", "x", "y")}
    extra = "".join(f" {k.replace('_', '-')}={quoteattr(str(v))}" for k, v in attrs.items())
    if "children" in node:
        out.append(f"<stack name={quoteattr(node['name'])}{extra}>")
        for child in node["children"]:
            _xml(child, files, out)
        out.append("</stack>")
        return
    src = node.get("src") or f"data/layer{len(files)}.png"
    if "src" not in node:
        files[src] = node["image"]
    out.append(f"<layer name={quoteattr(node['name'])} src={quoteattr(src)} x=\"{node['x']}\" "
               f"y=\"{node['y']}\"{extra if 'src' not in node else ''}/>")


def flatten_normal(nodes, size):
    """The tree composited source-over with Pillow (every node normal, visible ones only)."""
    canvas = Image.new("RGBA", size)
    for node in reversed(nodes):
        if node.get("visibility") == "hidden" or "[ignore]" in node["name"] \
                or "[origin]" in node["name"]:
            continue
        if "children" in node:
            canvas = Image.alpha_composite(canvas, flatten_normal(node["children"], size))
        elif node["image"] is not None:
            piece = Image.new("RGBA", size)
            piece.paste(node["image"], (node["x"], node["y"]))
            canvas = Image.alpha_composite(canvas, piece)
    return canvas


def write_ora(path: Path, size, nodes, merged: Image.Image | None = None) -> Path:
    """An .ora of ``nodes`` (top first) on a ``size`` canvas, mergedimage.png from Pillow."""
    files: dict[str, Image.Image] = {}
    xml = [f'<?xml version="1.0" encoding="UTF-8"?>\n<image w="{size[0]}" h="{size[1]}" '
           'version="0.0.5"><stack>']
    for node in nodes:
        _xml(node, files, xml)
    xml.append("</stack></image>")
    merged = merged if merged is not None else flatten_normal(nodes, size)
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr(zipfile.ZipInfo("mimetype"), "image/openraster")
        zf.writestr("stack.xml", "".join(xml))
        for name, image in files.items():
            buf = io.BytesIO()
            image.save(buf, format="PNG")
            zf.writestr(name, buf.getvalue())
        buf = io.BytesIO()
        merged.save(buf, format="PNG")
        zf.writestr("mergedimage.png", buf.getvalue())
    return path


def hana_layers(scale: float = 0.25):
    """The sample character's parts at rest as a layered drawing: ``(size, nodes)``.

    Groups: ``body``, ``head`` holding ``口`` (閉じ / 半開き / 開き, only the closed one
    shown), ``目`` with ``左目`` / ``右目`` (open / half / closed, GIMP-style ``#2``
    copies on the right eye), a ``[ignore]`` guide layer and an ``[origin]`` in the head.
    """
    rig = json.loads((ROOT / "rigs/hana/rig.json").read_text())
    parts_dir = ROOT / "sample_parts"
    bones = {b["name"]: b for b in rig["bones"]}

    def world(name):
        x = y = 0.0
        while name is not None:
            b = bones[name]
            x, y, name = x + b.get("x", 0), y + b.get("y", 0), b["parent"]
        return x, y

    def placed(part, image_name):
        im = Image.open(parts_dir / image_name).convert("RGBA")
        bx, by = world(part["bone"])
        ox, oy = part.get("offset", [0, 0])
        px, py = part["pivot"]
        left, top = bx + ox - px, by + oy - py
        w, h = max(1, round(im.width * scale)), max(1, round(im.height * scale))
        small = im.resize((w, h), Image.Resampling.LANCZOS)
        if part.get("opacity", 1) < 1:
            a = np.asarray(small).copy()
            a[..., 3] = np.rint(a[..., 3] * part["opacity"]).astype(np.uint8)
            small = Image.fromarray(a, "RGBA")
        return small, round(left * scale), round(top * scale)

    parts = {p["name"]: p for p in rig["parts"]}

    def plain(name):
        p = parts[name]
        im, x, y = placed(p, p["image"])
        return layer(name, im, x, y)

    def drawings(name, labels, visible):
        p = parts[name]
        out = []
        for d, label in zip(p["drawings"]["images"], labels):
            im, x, y = placed(p, d["image"])
            out.append(layer(label, im, x, y,
                             **({} if label == visible else {"visibility": "hidden"})))
        return out[::-1]  # top first

    size = (round(rig["canvas"]["width"] * scale), round(rig["canvas"]["height"] * scale))
    mouth = stack("口", drawings("mouth", ["閉じ", "半開き", "開き"], "閉じ"))
    eye_l = stack("左目", drawings("eye_l", ["closed", "half", "open"], "open"))
    eye_r = stack("右目", drawings("eye_r", ["closed #2", "half #2", "open #2"], "open #2"))
    guide = Image.new("RGBA", (8, 8), (255, 0, 255, 255))
    origin = Image.new("RGBA", (2, 2), (0, 255, 0, 255))
    hx, hy = world("head")
    head = stack("head", [plain("bangs"), plain("brow_l"), plain("brow_r"),
                          stack("目", [eye_l, eye_r]), mouth, plain("nose"), plain("blush"),
                          plain("face"),
                          layer("[origin]", origin, round(hx * scale) - 1, round(hy * scale) - 1)])
    body = stack("body", [plain("hand_l"), plain("hand_r"), plain("arm_l_fore"),
                          plain("arm_r_fore"), plain("arm_l_upper"), plain("arm_r_upper"),
                          plain("torso"), plain("neck")])
    nodes = [layer("guide [ignore]", guide, 0, 0), head, body, plain("hair_back")]
    return size, nodes
