"""Spine ``.atlas`` texture atlases and loose part images: where each region's pixels are.

The atlas is a line-based text file (the libgdx format): a page line (the
page image's file name), the page's ``key: value`` fields, then regions (a
name line and its fields); a blank line starts a new page. Both syntaxes are
read:

* 4.x: ``bounds: x, y, w, h``, ``offsets: offX, offY, origW, origH``,
  ``rotate: 90`` (or ``true``), page ``pma: true`` and ``scale: s``;
* 3.8 and before: ``xy``, ``size``, ``orig``, ``offset``, ``rotate: true``.

Meaning of a region (page pixels, origin at the page's top-left):

* ``x, y`` is the top-left of the region's footprint on the page;
  ``w, h`` is its size **as displayed** (unrotated);
* ``rotate: 90`` (``true``): the region is stored turned a quarter turn
  counter-clockwise, so its footprint is ``h`` wide and ``w`` tall; turning
  the footprint a quarter turn clockwise gives the image back;
* whitespace was trimmed: the image was ``origW x origH`` and the kept
  rectangle sits ``offX`` from its left edge and ``offY`` from its **bottom**
  edge;
* ``pma: true``: the page's colour is premultiplied by alpha (it is read as
  premultiplied directly, so nothing is lost un-premultiplying);
* ``scale``: the page was packed from images scaled by this factor. It does not
  change where anything is drawn: a region attachment's ``width``/``height``
  in the skeleton map its original frame, whatever the page's resolution.

A region's *drawing* is its original frame, ``origW x origH`` pixels, y down;
`Region.page_to_drawing` maps page pixels into it and `region_image` cuts the
region's pixels out, turned upright.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from PIL import Image

from ...errors import ImageError, SakugaError
from ...rig import MAX_IMAGE_PIXELS


@dataclass(frozen=True)
class Page:
    """An atlas page: its image file, size (px, 0 if not given), premultiplied or not, scale."""

    name: str
    image: Path
    size: tuple[int, int]
    pma: bool = False
    scale: float = 1.0


@dataclass(frozen=True)
class Region:
    """Where one region's pixels are on a page (see the module docstring for the fields)."""

    name: str
    page: Page
    x: int
    y: int
    width: int
    height: int
    rotate: int = 0  # 0 or 90
    offset_x: float = 0.0
    offset_y: float = 0.0
    original_width: float = 0.0
    original_height: float = 0.0
    index: int = -1

    @property
    def footprint(self) -> tuple[int, int, int, int]:
        """``(left, top, right, bottom)`` of the region on the page."""
        w, h = (self.height, self.width) if self.rotate == 90 else (self.width, self.height)
        return self.x, self.y, self.x + w, self.y + h

    @property
    def trim_origin(self) -> tuple[float, float]:
        """Top-left of the kept rectangle inside the drawing (y down)."""
        return self.offset_x, self.original_height - self.offset_y - self.height

    def page_to_drawing(self, px: float, py: float) -> tuple[float, float]:
        """A page pixel position -> the drawing's pixel position (y down)."""
        cx, cy = px - self.x, py - self.y
        if self.rotate == 90:
            cx, cy = self.width - cy, cx
        ox, oy = self.trim_origin
        return cx + ox, cy + oy


def loose_region(name: str, path: Path, size: tuple[int, int]) -> Region:
    """A loose PNG as a region: the whole image, nothing trimmed or turned."""
    page = Page(path.name, path, size)
    w, h = size
    return Region(name, page, 0, 0, w, h, 0, 0.0, 0.0, float(w), float(h))


def _numbers(text: str, count: tuple[int, ...], where: str, key: str, file: Path,
             kind=int) -> list:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in count:
        want = " or ".join(str(c) for c in count)
        raise SakugaError(f"{where}: '{key}' needs {want} comma-separated numbers, got "
                          f"'{text}'; fix the atlas line", file=file)
    try:
        return [kind(float(p)) if kind is int else kind(p) for p in parts]
    except ValueError:
        raise SakugaError(f"{where}: '{key}: {text}' is not a list of numbers; fix the atlas "
                          "line", file=file) from None


def read_atlas(path: str | Path) -> tuple[tuple[Page, ...], tuple[Region, ...]]:
    """Parse a Spine ``.atlas`` file; page images are resolved next to it (and must exist)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise SakugaError("atlas file not found; check the --atlas path", file=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SakugaError(f"cannot read the atlas ({type(exc).__name__}); export it again "
                          "from Spine", file=path) from None
    pages: list[Page] = []
    regions: list[Region] = []
    page_fields: dict | None = None
    page_name = ""
    region: dict | None = None
    new_page = True

    def flush_region() -> None:
        nonlocal region
        if region is None:
            return
        r = region
        region = None
        if "bounds" not in r:
            raise SakugaError(f"line {r['line']}: region '{r['name']}' has no bounds (or xy and "
                              "size); export the atlas again from Spine", file=path)
        x, y, w, h = r["bounds"]
        ox, oy, ow, oh = r.get("offsets", (0, 0, 0, 0))
        if ow == 0 and oh == 0:
            ow, oh = w, h
        rot = r.get("rotate", 0)
        regions.append(Region(r["name"], pages[-1], int(x), int(y), int(w), int(h), rot,
                              float(ox), float(oy), float(ow), float(oh), r.get("index", -1)))

    def flush_page() -> None:
        nonlocal page_fields
        if page_fields is None:
            return
        f = page_fields
        page_fields = None
        image = path.parent / page_name
        if Path(page_name).is_absolute() or ".." in Path(page_name).parts:
            raise ImageError(f"line {f['line']}: page image '{page_name}' is outside the atlas's "
                             "folder; keep the pages next to the atlas", file=path)
        if not image.is_file():
            raise ImageError(f"line {f['line']}: page image '{page_name}' does not exist next to "
                             "the atlas; copy it there", file=path)
        pages[-1] = Page(page_name, image, f.get("size", (0, 0)), f.get("pma", False),
                         f.get("scale", 1.0))

    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            flush_region()
            new_page = True
            continue
        where = f"line {lineno}"
        if ":" not in line:
            if new_page:
                flush_region()
                flush_page()
                page_name = line
                page_fields = {"line": lineno}
                pages.append(Page(line, path.parent / line, (0, 0)))
                new_page = False
            else:
                flush_region()
                flush_page()
                region = {"name": line, "line": lineno}
            continue
        if new_page:
            raise SakugaError(f"{where}: '{line}' comes before any page name; an atlas starts "
                              "with the page image's file name", file=path)
        key, _, value = (s.strip() for s in line.partition(":"))
        if region is None:  # a page field
            assert page_fields is not None
            if key == "size":
                page_fields["size"] = tuple(_numbers(value, (2,), where, key, path))
            elif key == "pma":
                page_fields["pma"] = value.lower() == "true"
            elif key == "scale":
                page_fields["scale"] = _numbers(value, (1,), where, key, path, float)[0]
            continue  # format, filter, repeat: not needed to read the pixels
        if key == "bounds":
            region["bounds"] = tuple(_numbers(value, (4,), where, key, path))
        elif key == "xy":
            x, y = _numbers(value, (2,), where, key, path)
            region["bounds"] = (x, y, *region.get("bounds", (0, 0, 0, 0))[2:])
        elif key == "size":
            w, h = _numbers(value, (2,), where, key, path)
            region["bounds"] = (*region.get("bounds", (0, 0, 0, 0))[:2], w, h)
        elif key == "offsets":
            region["offsets"] = tuple(_numbers(value, (4,), where, key, path, float))
        elif key == "offset":
            ox, oy = _numbers(value, (2,), where, key, path, float)
            region["offsets"] = (ox, oy, *region.get("offsets", (0, 0, 0, 0))[2:])
        elif key == "orig":
            ow, oh = _numbers(value, (2,), where, key, path, float)
            region["offsets"] = (*region.get("offsets", (0, 0, 0, 0))[:2], ow, oh)
        elif key == "rotate":
            v = value.lower()
            rot = {"true": 90, "false": 0}.get(v)
            if rot is None:
                rot = _numbers(value, (1,), where, key, path)[0] % 360
            if rot not in (0, 90):
                raise SakugaError(f"{where}: region '{region['name']}' is rotated {rot} degrees; "
                                  "region attachments support 0 and 90 (pack the atlas again "
                                  "with rotation off or at 90)", file=path)
            region["rotate"] = rot
        elif key == "index":
            region["index"] = _numbers(value, (1,), where, key, path)[0]
    flush_region()
    flush_page()
    if not pages:
        raise SakugaError("the atlas has no pages; export it again from Spine", file=path)
    return tuple(pages), tuple(regions)


def decode_page(page: Page) -> Image.Image:
    """The page's pixels as premultiplied ``RGBa`` (a ``pma`` page is taken as it is)."""
    try:
        with Image.open(page.image) as im:
            w, h = im.size
            if w * h > MAX_IMAGE_PIXELS:
                raise ImageError(f"image is {w}x{h} pixels, over the limit of {MAX_IMAGE_PIXELS}; "
                                 "scale it down", file=page.image)
            im.load()
            rgba = im.convert("RGBA")
    except ImageError:
        raise
    except Exception as exc:  # Pillow raises many types for broken files
        raise ImageError(f"cannot decode the image ({type(exc).__name__}: {str(exc)[:80]}); "
                         "export it again as PNG", file=page.image) from None
    if page.pma:
        # the stored colour already is premultiplied: reinterpret, do not multiply again
        return Image.frombytes("RGBa", rgba.size, rgba.tobytes())
    return rgba.convert("RGBa")


def _outside(region: Region, size: tuple[int, int]) -> ImageError | None:
    """The refusal of a region that does not lie inside its page of ``size``, or None."""
    left, top, right, bottom = region.footprint
    pw, ph = size
    if left < 0 or top < 0 or right > pw or bottom > ph:
        return ImageError(f"region '{region.name}' ({left},{top})-({right},{bottom}) lies outside "
                          f"its page ({pw}x{ph}); export the atlas again", file=region.page.image)
    return None


def check_region(region: Region) -> None:
    """Refuse a region outside its page, from the page image's header (read once per page),
    while the skeleton loads: before any output (a page that does not decode at all is
    refused with the other images before the render starts)."""
    path = Path(region.page.image)
    try:
        stamp = path.stat()
        key = (str(path), stamp.st_mtime_ns, stamp.st_size)
        size = _PAGE_SIZES.get(key)
        if size is None:
            with Image.open(path) as im:
                size = _PAGE_SIZES[key] = im.size
    except (OSError, ValueError, Image.DecompressionBombError):
        return
    problem = _outside(region, size)
    if problem is not None:
        raise problem


_PAGE_SIZES: dict[tuple[str, int, int], tuple[int, int]] = {}


def region_image(region: Region, page_image: Image.Image) -> Image.Image:
    """The region's kept rectangle, upright, ``width x height`` premultiplied pixels."""
    left, top, right, bottom = region.footprint
    problem = _outside(region, page_image.size)
    if problem is not None:
        raise problem
    crop = page_image.crop((left, top, right, bottom))
    if region.rotate == 90:
        # stored a quarter turn counter-clockwise: a quarter turn clockwise brings it back
        crop = crop.transpose(Image.Transpose.ROTATE_270)
    return crop
