"""Exact tests of bone and part matrices."""

import numpy as np
import pytest

from sakuga_render.motion import Target
from sakuga_render.pose import bone_world_matrices, evaluate_pose
from sakuga_render.rig import load_rig
from sakuga_render.transform import Affine, affine_matrix

from rigkit import rig_doc, solid, write_rig


def apply(m, points):
    """A 3x3 matrix applied to (N, 2) points."""
    return np.asarray(points, dtype=np.float64) @ m[:2, :2].T + m[:2, 2]


def test_quarter_turn_is_exact():
    m = affine_matrix(rotation_deg=90)
    assert np.array_equal(m[:2, :2], [[0, -1], [1, 0]])
    # clockwise on screen (y down): +x goes to +y
    assert np.array_equal(apply(m, [[1, 0]]), [[0, 1]])


def test_affine_composition_order():
    a = Affine(x=5, y=7, rotation_deg=30, scale_x=2, scale_y=3, shear_x_deg=10)
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    expected = np.array([[c, -s, 5], [s, c, 7], [0, 0, 1]]) @ \
        np.array([[1, np.tan(np.radians(10)), 0], [0, 1, 0], [0, 0, 1]]) @ np.diag([2, 3, 1])
    assert np.allclose(a.matrix(), expected, atol=1e-12)


def chain_rig(tmp_path):
    doc = rig_doc(bones=[
        {"name": "c", "parent": "b", "x": 5, "y": 0},   # listed before its parent on purpose
        {"name": "a", "parent": None, "x": 10, "y": 20},
        {"name": "b", "parent": "a", "x": 0, "y": 10, "rotation_deg": 90},
    ], parts=[{"name": "box", "bone": "c", "image": "box.png", "pivot": [0, 0]}])
    return load_rig(write_rig(tmp_path, doc))


def test_chain_of_three_bones_composes(tmp_path):
    rig = chain_rig(tmp_path)
    assert [b.name for b in rig.bones] == ["a", "b", "c"]
    world = bone_world_matrices(rig, {})
    # a at (10,20); b 10 px down in a's space, turned 90 deg; c 5 px along b's x = down on screen
    assert np.allclose(apply(world["a"], [[0, 0]]), [[10, 20]])
    assert np.allclose(apply(world["b"], [[0, 0]]), [[10, 30]])
    assert np.allclose(apply(world["c"], [[0, 0]]), [[10, 35]])
    expected = affine_matrix(10, 20) @ affine_matrix(0, 10, 90) @ affine_matrix(5, 0)
    assert np.allclose(world["c"], expected, atol=1e-12)


def test_channel_values_override_setup(tmp_path):
    rig = chain_rig(tmp_path)
    world = bone_world_matrices(rig, {Target("bone", "b", "rotation_deg"): 0.0})
    assert np.allclose(apply(world["c"], [[0, 0]]), [[15, 30]])


@pytest.mark.parametrize("angle", [0, 37.5, 90, -120, 180])
def test_pivot_stays_fixed_under_rotation(tmp_path, angle):
    doc = rig_doc(parts=[{"name": "box", "bone": "root", "image": "box.png",
                          "pivot": [3, 2], "offset": [4, -6]}])
    rig = load_rig(write_rig(tmp_path, doc))
    pose = evaluate_pose(rig, {Target("bone", "root", "rotation_deg"): angle})
    root = affine_matrix(32, 24, angle)
    # the pivot lands where the offset point of the rotated bone is
    assert np.allclose(apply(pose.parts[0].matrix, [[3, 2]]), apply(root, [[4, -6]]))


def test_pivot_defaults_to_image_centre(tmp_path):
    rig = load_rig(write_rig(tmp_path, rig_doc(), {"box.png": solid(8, 6)}))
    assert rig.parts[0].pivot == (4.0, 3.0)


def test_drawing_switch_and_deform(tmp_path):
    images = {f"{n}.png": solid(4, 4) for n in ("c", "h", "o")}
    doc = rig_doc(
        parameters=[{"name": "eye", "min": 0, "max": 1, "default": 1, "role": "eye_open"}],
        parts=[{"name": "eye", "bone": "root", "pivot": [2, 2],
                "drawings": {"parameter": "eye", "images": [
                    {"at": 0, "image": "c.png"}, {"at": 0.5, "image": "h.png"},
                    {"at": 1, "image": "o.png"}]},
                "deform": {"parameter": "eye", "keys": [
                    {"at": 0, "scale_y": 1}, {"at": 0.25, "scale_y": 1.2},
                    {"at": 0.25, "scale_y": 0.8}, {"at": 0.5, "scale_y": 1}]}}])
    rig = load_rig(write_rig(tmp_path, doc, images))
    part = rig.parts[0]
    assert [part.drawing_index(v) for v in (0, 0.2, 0.25, 0.3, 0.74, 0.76, 1)] == [0, 0, 0, 1, 1, 2, 2]
    assert part.deform(0.125).scale_y == pytest.approx(1.1)
    assert part.deform(0.25).scale_y == pytest.approx(0.8)  # the jump: the later key applies at 'at'
    assert part.deform(0.375).scale_y == pytest.approx(0.9)
    assert part.deform(0.9).scale_y == 1
    pose = evaluate_pose(rig, {Target("parameter", "eye"): 0.375})
    # scaled about the pivot: the pivot stays on the bone, the top edge moves 0.9 as far
    m = pose.parts[0].matrix
    assert np.allclose(apply(m, [[2, 2], [2, 0]]), [[32, 24], [32, 24 - 1.8]])


def test_zero_opacity_part_is_not_drawn(tmp_path):
    rig = load_rig(write_rig(tmp_path))
    pose = evaluate_pose(rig, {Target("part", "box", "opacity"): 0.0})
    assert pose.parts == ()
