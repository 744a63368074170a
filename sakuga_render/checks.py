"""The setting rules, defined once: what each sakuga setting accepts and how a bad value is told.

A setting can arrive from three places: a shot file's field (``sakuga.koma``),
a CLI flag (``--koma``) or a direct call of a pure stage
(``SegmentSpec(koma=0)``). Each `Rule` holds the one test and the one
explanation of a setting; the place only changes how the location is named:

* a field: ``shot.json: sakuga.koma is 0; koma is the frames each drawing is held, an integer >= 1``
* a flag: ``--koma 0: koma is the frames each drawing is held, an integer >= 1``
* a call: ``koma must be an integer >= 1 (got 0)``

>>> KOMA.check(3)
3
>>> KOMA.check(0, flag="--koma")
Traceback (most recent call last):
...
sakuga_render.errors.SettingsError: --koma 0: koma is the frames each drawing is held, an integer >= 1
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, SupportsFloat, SupportsIndex, TypeGuard

import numpy as np

from .errors import SettingsError

if TYPE_CHECKING:
    from .jsondoc import Node

__all__ = ["MOUTH_LANGUAGES", "QUICK", "BROW_LEAD", "TURN_DEG", "SHOUT_SHAKE",
           "Rule", "check_count", "true_runs", "KOMA", "MOUTH_KOMA", "TAME", "TSUME", "AUDIO_OFFSET",
           "KEYS_MIN_SPACING", "RATIO", "LAYER_NAME", "PARALLAX", "MOUTH_PHASE", "MOUTH_PHASES",
           "MAX_AUDIO_OFFSET", "is_int", "is_real", "finite", "show"]

#: ``|audio_offset|`` at most one second: a larger number is usually milliseconds.
MAX_AUDIO_OFFSET = 24


def is_int(value: object) -> TypeGuard[SupportsIndex]:
    """True for integers (Python or numpy), never for ``bool``."""
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def is_real(value: object) -> TypeGuard[SupportsFloat]:
    """True for real numbers (Python or numpy), never for ``bool``."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def finite(value: object) -> TypeGuard[SupportsFloat]:
    """A real, finite number (never a ``bool``)."""
    return is_real(value) and math.isfinite(float(value))


def show(value: object) -> str:
    """How a bad value appears in a message: strings quoted, numbers plain."""
    return repr(value) if isinstance(value, str) else str(value)


def check_count(name: str, value: object, minimum: int = 1) -> int:
    """Validate an integer ``>= minimum`` given to a pure stage and return it as ``int``.

    >>> check_count("n_frames", 3)
    3
    >>> check_count("n_frames", 0)
    Traceback (most recent call last):
    ...
    sakuga_render.errors.SettingsError: n_frames must be an integer >= 1 (got 0)
    """
    if not is_int(value) or int(value) < minimum:
        raise SettingsError(f"{name} must be an integer >= {minimum} (got {show(value)})")
    return int(value)


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as inclusive ``(first, last)`` index pairs.

    >>> true_runs(np.array([0, 1, 1, 0, 1], dtype=bool))
    [(1, 2), (4, 4)]
    """
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(s), int(e) - 1) for s, e in zip(edges[::2], edges[1::2])]


def _flag_value(value: object) -> str:
    return f"{value:g}" if isinstance(value, float) else show(value)


@dataclass(frozen=True)
class Rule:
    """One setting's test and explanation.

    ``valid(value)`` tests a value; ``explain`` follows the value in a field
    or flag message (it says what the setting means and how to fix it);
    ``requirement`` completes ``NAME must be ...`` in a call's message, and
    ``fix`` (optional) is appended to it.
    """

    name: str
    valid: Callable[[Any], bool]
    explain: str
    requirement: str
    fix: str = ""
    #: a call's message for a value of the wrong kind (e.g. not finite), if it differs
    kind_valid: Callable[[Any], bool] | None = None
    kind_requirement: str = ""
    #: joins the value and ``explain`` in a field message ("; " or ", expected ")
    joiner: str = "; "

    def message(self, value: object, *, flag: str | None = None) -> str:
        """The message for a bad ``value`` given by ``flag`` (or by a call when ``flag`` is None)."""
        if flag is not None:
            return f"{flag} {_flag_value(value)}: {self.explain}"
        if self.kind_valid is not None:
            if not self.kind_valid(value):
                return f"{self.name} must be {self.kind_requirement} (got {show(value)})"
            value = float(value)  # type: ignore[arg-type]  # kind_valid: a real number; of the right kind is shown as the float it is read as
        fix = f"; {self.fix}" if self.fix else ""
        return f"{self.name} must be {self.requirement} (got {show(value)}){fix}"

    def check(self, value: Any, *, flag: str | None = None) -> Any:
        """Return ``value`` if valid, else raise `SettingsError` (named by ``flag`` or as a call)."""
        if not self.valid(value):
            raise SettingsError(self.message(value, flag=flag))
        return value

    def check_field(self, node: Node, key: str, value: Any) -> Any:
        """Return ``value`` (read from ``node[key]``) if valid, else a field error naming the file."""
        from .jsondoc import Node

        if not self.valid(value):
            raise Node(value, node.file, node.child_path(key)).error(
                f"is {value}{self.joiner}{self.explain}", SettingsError)
        return value


def _count(minimum: int) -> Callable[[Any], bool]:
    return lambda v: is_int(v) and int(v) >= minimum


def _strength(v: Any) -> bool:
    return finite(v) and float(v) > 1.0


def _strength_rule(name: str) -> Rule:
    return Rule(f"{name} strength", _strength,
                f"a {name} strength must be > 1 (2 halves each step); use spacing 'even' for "
                "evenly spaced inbetweens",
                "> 1", "use spacing 'even' for evenly spaced inbetweens",
                kind_valid=finite, kind_requirement="a finite number > 1")


KOMA = Rule("koma", _count(1), "koma is the frames each drawing is held, an integer >= 1",
            "an integer >= 1")
MOUTH_KOMA = Rule("mouth koma", _count(1), KOMA.explain, "an integer >= 1")
TAME = _strength_rule("tame")
TSUME = _strength_rule("tsume")
AUDIO_OFFSET = Rule(
    "audio offset", lambda v: is_int(v) and abs(int(v)) <= MAX_AUDIO_OFFSET,
    f"give frames the mouth leads the sound by, from -{MAX_AUDIO_OFFSET} to {MAX_AUDIO_OFFSET} "
    "(1 or 2 is usual; not milliseconds)",
    f"an integer from -{MAX_AUDIO_OFFSET} to {MAX_AUDIO_OFFSET}")
KEYS_MIN_SPACING = Rule("keys_min_spacing", _count(1), "an integer >= 1", "an integer >= 1",
                        joiner=", expected ")
RATIO = Rule("ratio", lambda v: is_real(v) and 0.0 < float(v) < 1.0,
             "a fraction strictly between 0 and 1", "a fraction strictly between 0 and 1",
             joiner=", expected ")
#: Where the mouth's changes fall: on the body's drawing frames, or from each line's start.
MOUTH_PHASES = ("speech", "body")
MOUTH_PHASE = Rule("mouth phase", lambda v: v in MOUTH_PHASES,
                   "give one of speech, body (body: the mouth changes on the body's drawing "
                   "frames)", "one of speech, body", joiner=", ")
LAYER_NAME = Rule(
    "layer name", lambda v: isinstance(v, str) and re.fullmatch(r"[A-Za-z][A-Za-z0-9_-]*", v)
    is not None and v != "body",
    "a layer name is a letter then letters, digits, '_' or '-', and not 'body' (the default "
    "layer, timed by the shot-wide settings)",
    "a letter then letters, digits, '_' or '-', not 'body'")
PARALLAX = Rule("parallax", lambda v: finite(v) and float(v) >= 0.0,
                "parallax is how far the painting moves with the camera (1: with the character, "
                "0.5: half as far, 0: fixed), a number >= 0", "a finite number >= 0")
#: The languages a line of dialogue may be in (``mouth.language``; ``auto``: by its characters).
MOUTH_LANGUAGES = ("auto", "ja", "en")
#: Frames a quick move (a dart of the gaze or a brow snap) takes at most in the motion.
QUICK = Rule("quick", _count(1), "a move of at most this many frames is a dart (snapped in at "
             "most two drawings), an integer >= 1 (12: half a second)", "an integer >= 1")
#: The brows lead the mouth by this many frames (0: on the mouth's frame).
BROW_LEAD = Rule("brow lead", lambda v: is_int(v) and 0 <= int(v) <= 6,
                 "the frames a brow change leads the mouth's onset by, an integer from 0 to 6 "
                 "(1 or 2 is usual)", "an integer from 0 to 6")
#: The shout's shake (ブレ): how far the character moves on each frame of a shout, canvas px.
MAX_SHOUT_SHAKE = 8
SHOUT_SHAKE = Rule("shout shake", lambda v: is_int(v) and 0 <= int(v) <= MAX_SHOUT_SHAKE,
                   "the pixels a shout shakes the character by on every frame (ブレ on 1s), an "
                   f"integer from 0 to {MAX_SHOUT_SHAKE} (0: no shake; 1 or 2 is usual)",
                   f"an integer from 0 to {MAX_SHOUT_SHAKE}")
#: A head turn of at least this many degrees gets a blink.
TURN_DEG = Rule("turn", lambda v: finite(v) and float(v) > 0.0,
                "a head turn of at least this many degrees gets a blink, a number > 0",
                "a finite number > 0")
FADE = Rule("fade", lambda v: finite(v) and float(v) >= 0.0,
            "give the fade in seconds, a number >= 0 (0: no fade, the first drawing shows at once)",
            "a finite number of seconds >= 0", "0 means no fade")
