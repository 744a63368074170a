"""Curve evaluation: linear, stepped, bezier (with handles), holds outside the keys."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sakuga_render.motion import Channel, Interp, Key, Target

P = Target("parameter", "p")


def test_linear_and_holds():
    ch = Channel(P, (Key(2, 1.0), Key(6, 3.0)))
    assert ch.evaluate(np.array([0, 2, 3, 6, 9.5])).tolist() == [1.0, 1.0, 1.5, 3.0, 3.0]


def test_stepped_holds_until_next_key():
    ch = Channel(P, (Key(0, 1.0, Interp.STEPPED), Key(4, 5.0), Key(8, 0.0)))
    assert ch.evaluate(np.arange(10)).tolist() == [1, 1, 1, 1, 5, 3.75, 2.5, 1.25, 0, 0]


def test_default_bezier_is_a_symmetric_ease():
    ch = Channel(P, (Key(0, 0.0, Interp.BEZIER), Key(10, 1.0)))
    v = ch.evaluate(np.arange(11, dtype=float))
    assert v[0] == 0 and v[10] == pytest.approx(1.0)
    assert v[5] == pytest.approx(0.5, abs=1e-12)
    assert np.allclose(v + v[::-1], 1.0, atol=1e-12)  # ease in == ease out
    assert v[1] < 0.1 and np.all(np.diff(v) > 0)


def test_bezier_with_linear_handles_is_linear():
    # handles on the straight line from key to key: the curve is the line itself
    ch = Channel(P, (Key(0, 0.0, Interp.BEZIER, out_handle=(10 / 3, 1 / 3)),
                     Key(10, 1.0, in_handle=(-10 / 3, -1 / 3))))
    t = np.linspace(0, 10, 41)
    assert np.allclose(ch.evaluate(t), t / 10, atol=1e-12)


def test_overlapping_handles_keep_the_curve_a_function_of_time():
    ch = Channel(P, (Key(0, 0.0, Interp.BEZIER, out_handle=(9, 2)),
                     Key(10, 1.0, in_handle=(-9, -2))))
    v = ch.evaluate(np.linspace(0, 10, 101))
    assert np.all(np.isfinite(v))
    assert v[0] == 0 and v[-1] == pytest.approx(1)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.5, 20), st.floats(-100, 100),
                          st.sampled_from(list(Interp))), min_size=1, max_size=6))
def test_curve_passes_through_every_key(spec):
    frames = np.cumsum([s[0] for s in spec])
    keys = tuple(Key(float(f), v, i) for f, (_, v, i) in zip(frames, spec))
    ch = Channel(P, keys)
    assert np.allclose(ch.evaluate(frames), [k.value for k in keys], atol=1e-9)


def _one_segment_at_a_time(ch: Channel, t: np.ndarray) -> np.ndarray:
    """A reference: each time alone, through the two keys around it (a one-segment channel)."""
    out = []
    for x in t:
        keys = ch.keys
        if x < keys[0].frame:
            out.append(keys[0].value)
            continue
        i = int(np.searchsorted([k.frame for k in keys], x, side="right")) - 1
        if i >= len(keys) - 1:
            out.append(keys[-1].value)
            continue
        k0, k1 = keys[i], keys[i + 1]
        if k0.interp is Interp.STEPPED:
            out.append(k0.value)
        elif k0.interp is Interp.LINEAR:
            out.append(k0.value + (k1.value - k0.value) * (x - k0.frame) / (k1.frame - k0.frame))
        else:
            out.append(float(Channel(P, (k0, k1)).evaluate(np.array([x]))[0]))
    return np.array(out)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0.5, 20), st.floats(-100, 100), st.sampled_from(list(Interp)),
                          st.one_of(st.none(), st.tuples(st.floats(0, 10), st.floats(-50, 50)))),
                min_size=1, max_size=8))
def test_every_segment_at_once_is_each_segment_alone(spec):
    """issue 29: the channel is evaluated for all its times at once (numpy over the times, one
    gather per segment kind): the same bits as one segment at a time."""
    frames = np.cumsum([s[0] for s in spec])
    keys = tuple(Key(float(f), v, i, out_handle=h) for f, (_, v, i, h) in zip(frames, spec))
    ch = Channel(P, keys)
    t = np.linspace(frames[0] - 3, frames[-1] + 3, 97)
    assert ch.evaluate(t).tobytes() == _one_segment_at_a_time(ch, t).tobytes()
