"""The drawings of a face part and their levels: closed / mid / open (三枚).

Pure functions over numpy arrays and immutable values, no I/O. A face part
(the mouth, an eye) is repainted with three drawings, :class:`Shape`;
:func:`levels` finds the three parameter values a channel shows them with
and :func:`shape_value` turns a shape into its value. The timing of each
part (when which drawing shows) is `sakuga_render.face`: the mouth
(`sakuga_render.face.mouth`), the eyes (`sakuga_render.face.eyes`); the
model is ``docs/timing-model.md``, Mouth and Eyes.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from sakuga_render.checks import finite, show
from sakuga_render.errors import SettingsError

__all__ = [
    "Shape",
    "Vowel",
    "VOWELS",
    "Drawn",
    "three_shape",
    "levels",
    "shape_value",
    "check_fraction",
    "check_curve",
    "check_levels",
]


class Shape(str, enum.Enum):
    """The three drawings of a mouth (閉じ口/中口/開き口) or an eye (閉じ目/中目/開き目)."""

    CLOSED = "closed"
    MID = "mid"
    OPEN = "open"


class Vowel(str, enum.Enum):
    """A vowel mouth drawing (母音の口: あ い う え お, ``n`` the lips closed on ん / m b p).

    A rig whose mouth has vowel drawings (``docs/formats.md``, "Vowel mouths") shows
    the said vowel's own drawing; a rig without them stands in its three-shape drawing,
    :attr:`shape` (the three-shape convention: a / o open, i / e mid, u / n closed).
    """

    A = "a"
    I = "i"  # noqa: E741 (the vowel's name)
    U = "u"
    E = "e"
    O = "o"  # noqa: E741
    N = "n"

    @property
    def shape(self) -> Shape:
        """The three-shape drawing that stands in for this vowel on a three-shape rig."""
        return _VOWEL_SHAPE[self.value]


_VOWEL_SHAPE = {"a": Shape.OPEN, "o": Shape.OPEN, "i": Shape.MID, "e": Shape.MID,
                "u": Shape.CLOSED, "n": Shape.CLOSED}
#: The vowel drawings a vowel mouth can have, in their order (``n`` optional in a rig).
VOWELS = tuple(v.value for v in Vowel)
#: What a face channel shows on a frame: one of its three shapes or a vowel drawing.
Drawn = Shape | Vowel


def three_shape(drawn: Drawn) -> Shape:
    """The three-shape level of a drawing: a shape itself, a vowel its :attr:`Vowel.shape`.

    >>> three_shape(Vowel.E), three_shape(Shape.OPEN)
    (<Shape.MID: 'mid'>, <Shape.OPEN: 'open'>)
    """
    return drawn.shape if isinstance(drawn, Vowel) else Shape(drawn)


# ---------------------------------------------------------------------------
# checks shared by the face modules (sakuga_render.face)


def check_fraction(name: str, value: object, low: float, high: float, *, low_open: bool) -> float:
    """Validate ``low < value < high`` (``low <= value`` when not ``low_open``)."""
    f = float(value) if finite(value) else math.nan
    if not ((f > low if low_open else f >= low) and f < high):
        left = ">" if low_open else ">="
        raise SettingsError(f"{name} must be {left} {low:g} and < {high:g} (got {show(value)})")
    return f


def check_curve(v: object, what: str) -> np.ndarray:
    """A one-dimensional array of finite values (``what`` names it in the error)."""
    x = np.asarray(v, dtype=np.float64)
    if x.ndim != 1:
        raise SettingsError(f"{what} must be one-dimensional (got shape {x.shape})")
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise SettingsError(f"{what}: frame {int(bad[0])} is {x[bad[0]]} (values must be finite)")
    return x


def check_levels(low: object, high: object) -> tuple[float, float]:
    """Validate ``low < high`` (both finite)."""
    if finite(low) and finite(high) and float(high) > float(low):
        return float(low), float(high)
    raise SettingsError(f"high level must be above low level (low {show(low)}, high {show(high)})")


# ---------------------------------------------------------------------------
# levels


def levels(
    values: np.ndarray, param_min: float, param_max: float, r_mid: float = 0.5
) -> tuple[float, float, float]:
    """The three parameter values ``(low, mid, high)`` a feature is repainted with.

    ``low``/``high`` are the minimum and maximum of the motion's values
    (``M_min``/``M_max``, ``E_min``/``E_max``). When the motion does not move
    (``max - min <= 1e-6 * (param_max - param_min)``, or no values) they fall
    back to the parameter's range ``param_min``/``param_max``.
    ``mid = low + r_mid * (high - low)``.

    Parameters
    ----------
    values : numpy.ndarray
        The smooth channel sampled per frame (finite).
    param_min, param_max : float
        The rig parameter's range, ``param_min < param_max``.
    r_mid : float
        Where the mid drawing sits between low and high, ``0 < r_mid < 1``.

    Returns
    -------
    tuple of float
        ``(low, mid, high)`` with ``low < mid < high``.

    Raises
    ------
    SettingsError
        ``r_mid must be > 0 and < 1 (got 1.5)``, or an empty parameter range.

    Examples
    --------
    >>> levels(np.array([0.0, 0.2, 0.8, 0.1]), 0.0, 1.0)
    (0.0, 0.4, 0.8)
    >>> levels(np.zeros(5), 0.0, 1.0, r_mid=0.25)
    (0.0, 0.25, 1.0)
    """
    r_mid = check_fraction("r_mid", r_mid, 0.0, 1.0, low_open=True)
    pmin, pmax = param_min, param_max
    if not (finite(pmin) and finite(pmax) and float(pmax) > float(pmin)):
        raise SettingsError(
            f"parameter range must have min < max (got min {show(pmin)}, max {show(pmax)})"
        )
    pmin, pmax = float(pmin), float(pmax)
    x = check_curve(np.ravel(values), "values")
    if not x.size or float(x.max() - x.min()) <= 1e-6 * (pmax - pmin):
        low, high = pmin, pmax
    else:
        low, high = float(x.min()), float(x.max())
    return (low, low + r_mid * (high - low), high)


def shape_value(shape: Drawn, level: tuple[float, float, float]) -> float:
    """The parameter value of a shape: closed -> low, mid -> mid, open -> high (a vowel
    drawing: the value of its three-shape level, `three_shape`).

    Examples
    --------
    >>> shape_value(Shape.MID, (0.0, 0.4, 0.8))
    0.4
    """
    low, mid, high = level
    return {Shape.CLOSED: low, Shape.MID: mid, Shape.OPEN: high}[three_shape(shape)]
