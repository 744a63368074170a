"""Synthetic Live2D motions (motion3.json documents) for the converter's tests.

`talking_motion` builds the paper's experiment as a Cubism motion: the head
turns (ParamAngleX, bezier segments) and the arm swings (ParamArmLA: linear,
stepped, inverse-stepped and bezier segments) through shared keys, the mouth
flaps in two speech ranges (ParamMouthOpenY, bezier ups and downs), both eyes
blink twice, fast then slow, baked with a point every source frame (the right
eye one source frame late), a part fades (PartOpacity), the model fades in
(a Model curve), two user-data events, per-curve and global fades, and,
unless asked otherwise, **wrong** Meta counts (real files have them).
"""

from __future__ import annotations

import json
from pathlib import Path

DURATION_S = 4.0
#: Body key times (s): on both the 24 and 30 fps grids, plus the arm's off-grid key at 1.2 s.
KEYS_S = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
ARM_EXTRA_KEY_S = 1.2
SPEECH_S = ((0.6, 1.6), (2.4, 3.4))
#: (start, closing, closed, opening) of the two blinks, seconds.
FAST_BLINK = (1.0, 0.1, 2 / 30, 1 / 30)
SLOW_BLINK = (2.8, 0.15, 0.2, 0.3)
USER_DATA = ({"Time": 0.6, "Value": "voice:line1"}, {"Time": 2.4, "Value": "台詞2"})


def flatten(first, segments):
    """A flat Segments array from the first point and ``(type, point, ...)`` tuples."""
    out = [first[0], first[1]]
    for seg in segments:
        out.append(seg[0])
        for point in seg[1:]:
            out += [point[0], point[1]]
    return out


def ease_bezier(p0, p1, reach):
    """A bezier segment p0 -> p1 with flat handles at ``reach`` of the span from each end."""
    (t0, v0), (t1, v1) = p0, p1
    span = t1 - t0
    return (1, (t0 + reach * span, v0), (t1 - reach * span, v1), (t1, v1))


def angle_x(restricted):
    values = (0.0, 20.0, -10.0, 15.0, -15.0, 10.0, 0.0, 25.0, 0.0)
    reach = 1 / 3 if restricted else 0.42  # the editor's restricted handles sit at thirds
    points = list(zip(KEYS_S, values))
    return flatten(points[0], [ease_bezier(a, b, reach) for a, b in zip(points, points[1:])])


def arm_la(restricted):
    reach = 1 / 3 if restricted else 0.25
    return flatten((0.0, 0.0), [
        (0, (0.5, 30.0)),          # linear
        (0, (1.0, -20.0)),         # linear
        (2, (1.2, 10.0)),          # stepped: -20 holds until 1.2 s
        (0, (1.5, 25.0)),          # linear
        (3, (2.0, -5.0)),          # inverse stepped: -5 over the segment
        (0, (2.5, 20.0)),          # linear
        ease_bezier((2.5, 20.0), (3.0, 0.0), reach),
        (2, (3.5, 15.0)),          # stepped
        (0, (4.0, 0.0)),           # linear
    ])


def mouth(restricted, fps):
    """Lip flaps: an up (0.1 s) and a down (0.1 s) bezier per syllable inside each speech range."""
    reach = 1 / 3 if restricted else 0.3
    segs = []
    last = (0.0, 0.0)
    peaks = (0.9, 0.6, 1.0, 0.75, 0.5)
    for a, b in SPEECH_S:
        segs.append((0, (a, 0.0)))
        last = (a, 0.0)
        n = round((b - a) / 0.2)
        for k in range(n):
            up = (a + 0.2 * k + 0.1, peaks[k % len(peaks)])
            down = (a + 0.2 * (k + 1), 0.15 if k < n - 1 else 0.0)
            segs.append(ease_bezier(last, up, reach))
            segs.append(ease_bezier(up, down, reach))
            last = down
    segs.append((0, (DURATION_S, 0.0)))
    return flatten((0.0, 0.0), segs)


def eye_value(t, blinks):
    for start, closing, closed, opening in blinks:
        if start <= t < start + closing:
            return 1.0 - (t - start) / closing
        if start + closing <= t <= start + closing + closed:
            return 0.0
        end = start + closing + closed
        if end < t < end + opening:
            return (t - end) / opening
    return 1.0


def baked_eye(fps, delay_frames=0):
    """An eye curve baked with a linear segment per source frame (what exporters write)."""
    n = round(DURATION_S * fps)
    shift = delay_frames / fps
    blinks = [(s + shift, c, d, o) for s, c, d, o in (FAST_BLINK, SLOW_BLINK)]
    pts = [(i / fps, round(eye_value(i / fps, blinks), 6)) for i in range(n + 1)]
    return flatten(pts[0], [(0, p) for p in pts[1:]])


def part_opacity():
    return flatten((0.0, 1.0), [(2, (2.0, 0.0)), (0, (3.0, 0.0)), (0, (3.5, 1.0)),
                                (0, (DURATION_S, 1.0))])


def model_opacity():
    return flatten((0.0, 0.0), [(1, (0.1, 0.5), (0.2, 1.0), (0.3, 1.0)), (0, (DURATION_S, 1.0))])


def count(doc):
    """(curves, segments, points, user data, user data bytes): the true counts of ``doc``."""
    segments = points = 0
    for c in doc["Curves"]:
        s = c["Segments"]
        pos, points = 2, points + 1
        while pos < len(s):
            bez = s[pos] == 1
            segments += 1
            points += 3 if bez else 1
            pos += 7 if bez else 3
    ud = doc.get("UserData", [])
    return (len(doc["Curves"]), segments, points, len(ud),
            sum(len(u["Value"].encode("utf-8")) for u in ud))


def talking_motion(fps=30, restricted=False, wrong_counts=True, loop=False):
    """The test motion as a motion3.json document (a dict). Curves are deliberately out of order."""
    curves = [
        {"Target": "Parameter", "Id": "ParamAngleX", "FadeInTime": 0.3,
         "Segments": angle_x(restricted)},
        {"Target": "Model", "Id": "Opacity", "Segments": model_opacity()},
        {"Target": "PartOpacity", "Id": "PartArmLB", "FadeOutTime": 0.5,
         "Segments": part_opacity()},
        {"Target": "Parameter", "Id": "ParamArmLA", "Segments": arm_la(restricted)},
        {"Target": "Parameter", "Id": "ParamMouthOpenY", "Segments": mouth(restricted, fps)},
        {"Target": "Parameter", "Id": "ParamEyeLOpen", "Segments": baked_eye(fps)},
        {"Target": "Parameter", "Id": "ParamEyeROpen", "Segments": baked_eye(fps, 1)},
    ]
    doc = {"Version": 3,
           "Meta": {"Duration": DURATION_S, "Fps": float(fps), "Loop": loop,
                    "AreBeziersRestricted": restricted, "FadeInTime": 0.5, "FadeOutTime": 0.75,
                    "CurveCount": 0, "TotalSegmentCount": 0, "TotalPointCount": 0,
                    "UserDataCount": 0, "TotalUserDataSize": 0},
           "Curves": curves,
           "UserData": [dict(u) for u in USER_DATA]}
    n_curves, n_seg, n_pts, n_ud, size = count(doc)
    if wrong_counts:
        n_curves, n_seg, n_pts, n_ud, size = n_curves + 1, n_seg - 3, n_pts + 7, n_ud + 3, size - 2
    doc["Meta"].update({"CurveCount": n_curves, "TotalSegmentCount": n_seg,
                        "TotalPointCount": n_pts, "UserDataCount": n_ud,
                        "TotalUserDataSize": size})
    return doc


def write(path, doc):
    """Write ``doc`` as JSON (tabs, as Cubism Editor does) and return the path."""
    path = Path(path)
    path.write_text(json.dumps(doc, indent="\t", ensure_ascii=False) + "\n", encoding="utf-8")
    return path


# ---------------------------------------------------------------------------
# real-motion failure classes (issue 13), each as a small synthetic motion


def linear(points):
    """A flat Segments array through ``(t, value)`` points with linear segments."""
    return flatten(points[0], [(0, p) for p in points[1:]])


def document(curves, duration=4.0, fps=30.0, meta=None):
    """A motion3.json document from ``{id: Segments}`` Parameter curves, with exact counts."""
    doc = {"Version": 3,
           "Meta": {"Duration": duration, "Fps": fps, "Loop": False,
                    "AreBeziersRestricted": False, "CurveCount": 0, "TotalSegmentCount": 0,
                    "TotalPointCount": 0, **(meta or {})},
           "Curves": [{"Target": "Parameter", "Id": cid, "Segments": segs}
                      for cid, segs in curves.items()]}
    n_curves, n_seg, n_pts, _, _ = count(doc)
    doc["Meta"].update({"CurveCount": n_curves, "TotalSegmentCount": n_seg,
                        "TotalPointCount": n_pts})
    return doc


def blink_points(start, rest=1.0, closing=0.1, closed=0.1, opening=0.15, reopen=None):
    """The points of one blink from ``rest`` starting at ``start`` s, back to ``reopen``."""
    reopen = rest if reopen is None else reopen
    return [(start, rest), (start + closing, 0.0), (start + closing + closed, 0.0),
            (start + closing + closed + opening, reopen)]


def body_curves(duration=4.0):
    """A head and an arm keyed every half second (on the 24 and 30 fps grids)."""
    times = [i * 0.5 for i in range(int(duration / 0.5) + 1)]
    head = [(t, (-1) ** i * 10.0 * (i % 3)) for i, t in enumerate(times)]
    arm = [(t, 20.0 * ((i % 2) - 0.5)) for i, t in enumerate(times)]
    return {"ParamAngleX": linear(head), "ParamArmLA": linear(arm)}


def wide_eyed_motion():
    """Eyes resting at 1.0 blink at 0.8 s and 3.0 s; between, a wide-eyed 1.2 at 1.6-2.2 s.

    The motion's maximum (1.2) is not the eyes' open level: taken as such,
    the resting eye never counts as open, the blinks merge and the eye stays
    shut from 0.8 to 3.2 s.
    """
    eye = [(0.0, 1.0)] + blink_points(0.8) + [(1.5, 1.0), (1.6, 1.2), (2.2, 1.2), (2.4, 1.0)] \
        + blink_points(3.0) + [(4.0, 1.0)]
    return document({**body_curves(), "ParamEyeLOpen": linear(eye), "ParamEyeROpen": linear(eye)})


def reopen_wider_motion():
    """A blink from a resting 0.9 that reopens wide (1.2), and one from 1.2 that reopens to 0.9."""
    eye = [(0.0, 0.9)] + blink_points(1.0, rest=0.9, reopen=1.2) + [(2.0, 1.2)] \
        + blink_points(2.6, rest=1.2, reopen=0.9) + [(4.0, 0.9)]
    return document({**body_curves(), "ParamEyeLOpen": linear(eye), "ParamEyeROpen": linear(eye)})


def blink_at_boundary_motion(offset_frames):
    """An eased eye (0.975 just before the closing) blinking ``offset_frames`` source frames
    (30 fps) after 1.0 s, so the closing falls on every phase of the body's drawings."""
    start = 1.0 + offset_frames / 30
    eye = [(0.0, 1.0), (start - 0.2, 1.0), (start - 1 / 30, 0.975), (start, 0.95),
           (start + 0.1, 0.0), (start + 0.2, 0.0), (start + 0.3, 0.952), (start + 0.4, 1.0),
           (4.0, 1.0)]
    return document({**body_curves(), "ParamEyeLOpen": linear(eye), "ParamEyeROpen": linear(eye)})


def held_mouth_motion(kind="constant"):
    """A mouth held open: ``constant`` at 1.0 the whole motion (a surprised face), or
    ``ah``: opens at 0.5 s, held 2 s, closes at 2.7 s."""
    if kind == "constant":
        mouth = linear([(0.0, 1.0), (4.0, 1.0)])
    else:
        mouth = linear([(0.0, 0.0), (0.5, 0.0), (0.7, 1.0), (2.5, 1.0), (2.7, 0.0), (4.0, 0.0)])
    return document({**body_curves(), "ParamMouthOpenY": mouth})


def hand_keyed_motion():
    """Curves keyed a source frame or two apart (34/35, 45/46, 54/55 at 24 fps, via 30 fps
    times), as hand-keyed editor motions are: the union of their times gives 1- and 2-frame
    segments."""
    f = 1 / 24
    head = linear([(0.0, 0.0), (34 * f, 15.0), (54 * f, -10.0), (80 * f, 5.0), (4.0, 0.0)])
    body = linear([(0.0, 0.0), (35 * f, 6.0), (45 * f, -3.0), (55 * f, 4.0), (4.0, 0.0)])
    arm = linear([(0.0, 0.0), (46 * f, 30.0), (81 * f, -20.0), (95 * f, 0.0), (4.0, 0.0)])
    return document({"ParamAngleX": head, "ParamBodyAngleX": body, "ParamArmLA": arm})


def lip_sync_motion():
    """A model whose lip sync is ``ParamA`` (not ParamMouthOpenY): the vowel flaps 0.5-2 s,
    ParamMouthOpenY is a held smile-open 0.3 (a body parameter for that model)."""
    flap = [(0.0, 0.0), (0.5, 0.0)]
    for k in range(8):
        flap += [(0.5 + 0.2 * k + 0.1, 1.0 if k % 2 else 0.7), (0.5 + 0.2 * (k + 1), 0.1)]
    flap += [(2.2, 0.0), (4.0, 0.0)]
    eye = [(0.0, 1.0)] + blink_points(2.5) + [(4.0, 1.0)]
    return document({**body_curves(), "ParamA": linear(flap),
                     "ParamMouthOpenY": linear([(0.0, 0.3), (4.0, 0.3)]),
                     "ParamEyeLOpen": linear(eye), "ParamEyeROpen": linear(eye)})


def model3(lip_sync=("ParamA",), eye_blink=("ParamEyeLOpen", "ParamEyeROpen")):
    """A minimal ``.model3.json`` document with its LipSync and EyeBlink groups."""
    return {"Version": 3,
            "FileReferences": {"Moc": "m.moc3", "Textures": ["t.png"]},
            "Groups": [{"Target": "Parameter", "Name": "EyeBlink", "Ids": list(eye_blink)},
                       {"Target": "Parameter", "Name": "LipSync", "Ids": list(lip_sync)}]}
