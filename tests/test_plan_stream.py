"""The plan's text, written as it goes (`Plan.json_chunks`, `Plan.csv_chunks`), against a
reference built here frame by frame: the documented rows (docs/cli.md, "The plan") laid out by
``json.dumps(indent=1)`` and the csv module, byte for byte, whatever the piece size."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import replace

import numpy as np
import pytest

from sakuga_render import plan as plan_module
from sakuga_render.channels import ChannelPlan
from sakuga_render.motion import Target
from sakuga_render.plan import PLAN_SCHEMA, PLAN_VERSION, Plan
from sakuga_render.shapes import Shape


def _exposure(starts: np.ndarray, is_key: np.ndarray, i: int) -> str:
    if not starts[i]:
        return "held"
    return "key" if is_key[i] else "inbetween"


def reference_rows(plan: Plan) -> list[dict]:
    """The plan's rows, one Python dict per frame, as docs/cli.md describes them."""
    tm = plan.time_map
    rows = []
    for i in range(plan.n_frames):
        row: dict = {"frame": i, "body_time": round(float(tm.tau[i]), 6),
                     "drawing": int(tm.drawing[i]), "key": bool(tm.is_key[i]),
                     "exposure": _exposure(tm.starts, tm.is_key, i)}
        if plan.mouth.shake:  # the shout's shake (a shot with a shout)
            row["shake"] = {"x": plan.mouth.shake[i][0], "y": plan.mouth.shake[i][1]}
        if plan.layers:
            row["layers"] = {name: {"drawing": int(ltm.drawing[i]),
                                    "exposure": _exposure(ltm.starts, ltm.is_key, i)}
                             for name, ltm in plan.layer_time_maps()}
        for c in plan.channels:
            if c.role != "body":
                shape = c.shapes[i] if c.shapes is not None else None
                row[c.target.label] = {"value": round(float(c.values[i]), 6),
                                       "shape": None if shape is None else shape.value}
                if c.role == "mouth" and plan.mouth.sounds:  # a shot with a line
                    row[c.target.label]["vowel"] = plan.mouth.sounds[i]
        rows.append(row)
    return rows


def reference_json(plan: Plan) -> str:
    doc = {"schema": PLAN_SCHEMA, "version": PLAN_VERSION, "shot": plan.name,
           "settings": plan.settings.to_json(), "summary": plan.summary(),
           "frames": reference_rows(plan)}
    return json.dumps(doc, indent=1, ensure_ascii=False) + "\n"


def reference_csv(plan: Plan) -> str:
    labels = [c.target.label for c in plan.channels if c.role != "body"]
    said = {c.target.label for c in plan.channels if c.role == "mouth" and plan.mouth.sounds}
    layers = [name for name, _ in plan.layer_time_maps()] if plan.layers else []
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    shake = ["shake:x", "shake:y"] if plan.mouth.shake else []
    w.writerow(["frame", "body_time", "drawing", "key", "exposure"] + shake
               + [f"{label}:{field}" for label in labels
                  for field in ("value", "shape", *(["vowel"] if label in said else []))]
               + [f"layer:{name}:{field}" for name in layers for field in ("drawing", "exposure")])
    for row in reference_rows(plan):
        w.writerow([row["frame"], f"{row['body_time']:.6f}", row["drawing"], int(row["key"]),
                    row["exposure"]]
                   + ([row["shake"]["x"], row["shake"]["y"]] if shake else [])
                   + [cell for label in labels
                      for cell in (f"{row[label]['value']:.6f}", row[label]["shape"] or "",
                                   *([row[label]["vowel"] or ""] if label in said else []))]
                   + [cell for name in layers
                      for cell in (row["layers"][name]["drawing"], row["layers"][name]["exposure"])])
    return buf.getvalue()


def awkward(plan: Plan) -> Plan:
    """``plan`` with a mouth channel of values that round awkwardly (signed zeros, ties, large
    and tiny numbers) and a label JSON, CSV and %-formatting must escape."""
    values = np.resize([0.0, -0.0, 1e-7, -1e-7, 2.5e-7, 0.1234565, 0.1234575, 1e20, -3.0000005,
                        123456.0000005, 0.5, 1 / 3], plan.n_frames)
    shapes = tuple([None, Shape.OPEN, Shape.MID, Shape.CLOSED][i % 4] for i in range(plan.n_frames))
    odd = ChannelPlan(Target("parameter", 'mouth,"é%s 100%'), "mouth", values, shapes)
    return replace(plan, channels=plan.channels + (odd,))


@pytest.mark.parametrize("name", ["wave", "talk", "pan", "look"])
def test_the_plan_text_is_its_rows_laid_out_by_json_and_csv(sample_shot, name):
    plan = sample_shot(name).plan
    assert plan.to_json() == reference_json(plan)
    assert plan.to_csv() == reference_csv(plan)
    assert plan.rows() == reference_rows(plan)
    if name == "pan":
        assert plan.layers and "layers" in plan.rows()[0]  # the layers' fields are covered
    if name == "look":
        assert plan.mouth.sounds and "vowel" in plan.rows()[0]["mouth_open"]  # and the vowels
        assert plan.mouth.shake and "shake" in plan.rows()[0]  # and the shout's shake


def test_awkward_values_and_labels_are_written_as_json_and_csv_write_them(sample_shot):
    plan = awkward(sample_shot("wave").plan)
    text = plan.to_json()
    assert text == reference_json(plan)
    assert plan.to_csv() == reference_csv(plan)
    cells = [row['mouth,"é%s 100%'] for row in json.loads(text)["frames"][:12]]
    assert [c["value"] for c in cells][:5] == [0.0, -0.0, 0.0, -0.0, 0.0]
    assert '"value": -0.0' in text and '"value": 1e+20' in text


@pytest.mark.parametrize("chunk", [1, 7, 100, 101, 4096])
def test_the_pieces_make_the_same_text_whatever_their_size(sample_shot, monkeypatch, chunk):
    plan = awkward(sample_shot("pan").plan)
    whole_json, whole_csv = reference_json(plan), reference_csv(plan)
    monkeypatch.setattr(plan_module, "CHUNK_FRAMES", chunk)
    pieces = list(plan.json_chunks())
    assert "".join(pieces) == whole_json
    # the head (settings, summary), one piece per CHUNK_FRAMES frames, the tail
    assert len(pieces) == 2 + -(-plan.n_frames // chunk)
    rows = list(plan.csv_chunks())
    assert "".join(rows) == whole_csv and len(rows) == -(-plan.n_frames // chunk)
