"""The rule for names that become file names (``NAME.0000.png``, ``NAME.manifest.json``).

A frame name must stay a plain file name inside ``--out``: no path
separators, no ``..``, no leading dot (hidden files are this project's
temporaries), no control characters, at most `MAX_NAME_BYTES` bytes.
"""

from __future__ import annotations

import os
import unicodedata
from pathlib import Path

#: Longest name in UTF-8 bytes: with ``.manifest.json``, a frame number and a temporary's
#: ``.tmpPID`` it stays below the 255-byte file-name limit of common file systems.
MAX_NAME_BYTES = 200
#: Unicode categories refused: controls (newline, tab, NUL, ...), lone surrogates (no file
#: system can store them) and the line and paragraph separators.
_REFUSED = ("Cc", "Cs", "Zl", "Zp")


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot name output files, with the fix; None when it can.

    >>> name_problem("wave") is None
    True
    >>> name_problem("../x")
    "contains '/'; give a plain file name such as 'wave'"
    """
    if not name:
        return "is empty; give a plain file name such as 'wave'"
    for sep in ("/", "\\"):
        if sep in name:
            return f"contains '{sep}'; give a plain file name such as 'wave'"
    if ".." in name:
        return "contains '..'; give a plain file name such as 'wave'"
    if name.startswith("."):
        return "starts with '.' (a hidden file); give a plain file name such as 'wave'"
    for ch in name:
        category = unicodedata.category(ch)
        if category in _REFUSED:
            what = "a lone surrogate" if category == "Cs" else "the control character"
            return f"contains {what} U+{ord(ch):04X}; give a plain file name such as 'wave'"
    if len(name.encode("utf-8")) > MAX_NAME_BYTES:
        return (f"is {len(name.encode('utf-8'))} bytes long, over the limit of {MAX_NAME_BYTES}; "
                "give a shorter name")
    return None


def is_inside(path: str | Path, folder: str | Path) -> bool:
    """True when ``path``, symlinks seen through, is ``folder`` or below it: the one test of
    "stays inside a folder" (a rig's image root, a shot's paintings, a command's output
    folders, the review server's files)."""
    real_root = os.path.normcase(os.path.realpath(folder))
    real = os.path.normcase(os.path.realpath(path))
    return os.path.commonpath([real_root, real]) == real_root


def safe_name(text: str) -> str:
    """``text`` made a name `name_problem` accepts: path separators become ``-`` (a Spine
    animation ``emotes/angry`` names ``emotes-angry``), ``..`` and refused characters go,
    a leading dot is dropped, and the name is cut to `MAX_NAME_BYTES`.

    >>> safe_name("chibi_emotes/angry")
    'chibi_emotes-angry'
    >>> safe_name("../../etc")
    '-etc'
    """
    out = "".join("-" if ch in "/\\" else ch for ch in text
                  if unicodedata.category(ch) not in _REFUSED)
    while ".." in out:
        out = out.replace("..", ".")
    while out.startswith("-.") or out.startswith("."):
        out = out[1:]
    out = out.lstrip(".")
    raw = out.encode("utf-8")[:MAX_NAME_BYTES]
    out = raw.decode("utf-8", errors="ignore")
    return out or "spine"
