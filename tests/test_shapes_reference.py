"""Reference tests of sakuga_render.shapes: each public function against its docstring.

The expected values are worked out here from the docstrings (and docs/timing-model.md, Mouth
and Eyes), independently of the code: exact values at the boundaries (a value equal to an open
or closed bound, a spread exactly at the "does not move" threshold), every error's exact text.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sakuga_render.errors import SettingsError
from sakuga_render.shapes import (
    VOWELS,
    Shape,
    Vowel,
    check_curve,
    check_fraction,
    check_levels,
    levels,
    shape_value,
    three_shape,
)

C, M, O = Shape.CLOSED, Shape.MID, Shape.OPEN


def test_the_drawings_and_the_vowels_stand_in_shapes():
    assert [s.value for s in Shape] == ["closed", "mid", "open"]
    assert VOWELS == ("a", "i", "u", "e", "o", "n")
    # the three-shape convention: a / o open, i / e mid, u / n closed
    expected = {"a": O, "i": M, "u": C, "e": M, "o": O, "n": C}
    assert {v.value: v.shape for v in Vowel} == expected
    assert {v.value: three_shape(v) for v in Vowel} == expected
    assert [three_shape(s) for s in (C, M, O)] == [C, M, O]
    assert three_shape("mid") is M  # a shape's value is its shape


@pytest.mark.parametrize("low_open", [True, False])
@pytest.mark.parametrize("low, high", [(0.0, 1.0), (0.0, 0.5), (-2.0, 3.0), (0.25, 0.75)])
def test_check_fraction_against_its_docstring(low, high, low_open):
    """``low < value < high``, ``low <= value`` when the low bound is closed."""
    width = high - low
    candidates = [low - width, low - 1e-9, low, low + 1e-9, low + width / 2, high - 1e-9, high,
                  high + 1e-9, high + width, math.nan, math.inf, -math.inf]
    left = ">" if low_open else ">="
    for v in candidates:
        inside = (v > low if low_open else v >= low) and v < high
        if inside:
            got = check_fraction("x", v, low, high, low_open=low_open)
            assert got == v and type(got) is float
        else:
            with pytest.raises(SettingsError) as err:
                check_fraction("x", v, low, high, low_open=low_open)
            assert str(err.value) == f"x must be {left} {low:g} and < {high:g} (got {v})"


def test_check_fraction_boundaries_and_types():
    # a closed low bound: the bound itself passes, anything below it is refused
    assert check_fraction("tolerance", 0.0, 0.0, 0.5, low_open=False) == 0.0
    assert check_fraction("tolerance", 0, 0.0, 0.5, low_open=False) == 0.0
    for below in (-0.1, -1e-12, -1, -0.5):
        with pytest.raises(SettingsError, match=r"^tolerance must be >= 0 and < 0.5 \(got "):
            check_fraction("tolerance", below, 0.0, 0.5, low_open=False)
    with pytest.raises(SettingsError) as err:
        check_fraction("tolerance", -0.1, 0.0, 0.5, low_open=False)
    assert str(err.value) == "tolerance must be >= 0 and < 0.5 (got -0.1)"
    # an open low bound refuses the bound
    with pytest.raises(SettingsError) as err:
        check_fraction("r_mid", 0, 0.0, 1.0, low_open=True)
    assert str(err.value) == "r_mid must be > 0 and < 1 (got 0)"
    # the high bound is always open
    with pytest.raises(SettingsError) as err:
        check_fraction("tolerance", 0.5, 0.0, 0.5, low_open=False)
    assert str(err.value) == "tolerance must be >= 0 and < 0.5 (got 0.5)"
    # an int in range comes back a float; not numbers are refused, strings shown quoted
    got = check_fraction("r_mid", np.float32(0.5), 0.0, 1.0, low_open=True)
    assert got == 0.5 and type(got) is float
    for bad, shown in ((True, "True"), ("0.5", "'0.5'"), (None, "None"), ([0.5], "[0.5]")):
        with pytest.raises(SettingsError) as err:
            check_fraction("r_mid", bad, 0.0, 1.0, low_open=True)
        assert str(err.value) == f"r_mid must be > 0 and < 1 (got {shown})"


def test_check_curve_against_its_docstring():
    got = check_curve([1, 2, 3], "values")
    assert got.dtype == np.float64 and got.tolist() == [1.0, 2.0, 3.0]
    assert check_curve([], "values").shape == (0,)
    with pytest.raises(SettingsError) as err:
        check_curve(np.zeros((2, 3)), "mouth values")
    assert str(err.value) == "mouth values must be one-dimensional (got shape (2, 3))"
    with pytest.raises(SettingsError) as err:
        check_curve(1.0, "eye values")
    assert str(err.value) == "eye values must be one-dimensional (got shape ())"
    # the first bad frame is named, whichever kind of bad it is
    for bad in (np.nan, np.inf, -np.inf):
        for at in (0, 1, 4):
            x = np.zeros(5)
            x[at] = bad
            x[4] = np.nan  # a later bad frame is not the one named
            if at == 4:
                x[4] = bad
            with pytest.raises(SettingsError) as err:
                check_curve(x, "values")
            assert str(err.value) == f"values: frame {at} is {bad} (values must be finite)"


def test_check_levels_against_its_docstring():
    got = check_levels(0, 1)
    assert got == (0.0, 1.0) and all(type(v) is float for v in got)
    assert check_levels(-1.0, -0.5) == (-1.0, -0.5)
    assert check_levels(0.0, 1e-12) == (0.0, 1e-12)
    for low, high in ((1.0, 1.0), (1.0, 0.0), (math.nan, 1.0), (0.0, math.inf), (0.0, "1"),
                      (False, True)):
        with pytest.raises(SettingsError) as err:
            check_levels(low, high)
        shown_low = repr(low) if isinstance(low, str) else str(low)
        shown_high = repr(high) if isinstance(high, str) else str(high)
        assert str(err.value) == (f"high level must be above low level "
                                  f"(low {shown_low}, high {shown_high})")


def reference_levels(values, pmin, pmax, r_mid=0.5):
    x = [float(v) for v in np.ravel(values)]
    if not x or max(x) - min(x) <= 1e-6 * (pmax - pmin):
        low, high = pmin, pmax
    else:
        low, high = min(x), max(x)
    return (low, low + r_mid * (high - low), high)


def test_levels_against_a_reference_on_a_grid():
    rng = np.random.default_rng(321)
    for pmin, pmax in ((0.0, 1.0), (-1.0, 1.0), (-30.0, 30.0), (10.0, 11.0)):
        for r_mid in (0.25, 0.5, 0.75, 1e-3, 0.999):
            for n in (0, 1, 2, 3, 7):
                for spread in (0.0, 0.3, 1.0):
                    v = pmin + spread * (pmax - pmin) * rng.random(n)
                    got = levels(v, pmin, pmax, r_mid)
                    assert got == pytest.approx(reference_levels(v, pmin, pmax, r_mid), abs=0,
                                                rel=1e-12)
                    assert got[0] < got[1] < got[2]


def test_levels_does_not_move_threshold_is_inclusive():
    # max - min <= 1e-6 * (param_max - param_min) falls back; the range 2**20 makes the
    # threshold 2**20 * 1e-6 = 1.048576 exactly representable as spreads
    span = 2.0 ** 20
    threshold = 1e-6 * span
    assert levels(np.array([5.0, 5.0 + threshold]), 0.0, span) == (0.0, span / 2, span)
    above = np.nextafter(5.0 + threshold, np.inf)
    assert levels(np.array([5.0, above]), 0.0, span) == (5.0, (5.0 + above) / 2, above)
    # 1e-6 of a unit range
    assert levels(np.array([0.0, 1e-6]), 0.0, 1.0) == (0.0, 0.5, 1.0)
    assert levels(np.array([0.0, 2e-6]), 0.0, 1.0, r_mid=0.5) == (0.0, 1e-6, 2e-6)
    # a 2-D motion is read flat; the default r_mid is a half
    assert levels(np.array([[0.2, 0.4], [0.6, 0.3]]), 0.0, 1.0) == pytest.approx((0.2, 0.4, 0.6))
    got = levels([1, 3], 0, 10)
    assert got == (1.0, 2.0, 3.0) and all(type(v) is float for v in got)
    got = levels([], 0, 4, 0.25)
    assert got == (0.0, 1.0, 4.0) and all(type(v) is float for v in got)


@pytest.mark.parametrize("pmin, pmax, shown", [
    (1.0, 0.0, "min 1.0, max 0.0"), (0.0, math.nan, "min 0.0, max nan"),
    (math.inf, 1.0, "min inf, max 1.0"), ("0", 1.0, "min '0', max 1.0"),
    (0.5, 0.5, "min 0.5, max 0.5"),
])
def test_levels_parameter_range_errors(pmin, pmax, shown):
    with pytest.raises(SettingsError) as err:
        levels(np.zeros(3), pmin, pmax)
    assert str(err.value) == f"parameter range must have min < max (got {shown})"


def test_levels_r_mid_is_checked_first_and_open_at_both_ends():
    with pytest.raises(SettingsError) as err:
        levels(np.array([np.nan]), 1.0, 0.0, r_mid=0.0)
    assert str(err.value) == "r_mid must be > 0 and < 1 (got 0.0)"
    with pytest.raises(SettingsError) as err:
        levels(np.array([np.nan]), 1.0, 0.0, r_mid=0.5)
    assert str(err.value) == "parameter range must have min < max (got min 1.0, max 0.0)"
    with pytest.raises(SettingsError) as err:
        levels(np.array([0.0, np.nan]), 0.0, 1.0)
    assert str(err.value) == "values: frame 1 is nan (values must be finite)"


def test_shape_value_of_every_drawing():
    lv = (-1.0, 0.25, 2.0)
    assert [shape_value(s, lv) for s in (C, M, O)] == [-1.0, 0.25, 2.0]
    assert {v.value: shape_value(v, lv) for v in Vowel} == {
        "a": 2.0, "o": 2.0, "i": 0.25, "e": 0.25, "u": -1.0, "n": -1.0}
