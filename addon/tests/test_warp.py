"""Motion warping (Witkin & Popovic): exact at the keyframes, detail kept elsewhere."""
import numpy as np
import pytest

from reenact.core import quat
from reenact.core.motion import heading, rotation_detail, translation_detail
from reenact.core.warp import KeyEdit, clamped_spline, motion_from_keyframes, time_warp, transition, warp

from _modify_data import load_walk


def _edits(m):
    arm = m.skeleton.index("UpperArm_R")
    knee = m.skeleton.index("LowerLeg_L")
    arm_goal = quat.mul(quat.from_axis_angle([1.0, 0.0, 0.0], 0.9), m.rotations[60, arm])
    knee_goal = quat.mul(quat.from_axis_angle([0.0, 0.0, 1.0], -0.4), m.rotations[110, knee])
    root_goal = m.root_translation[60] + np.array([0.35, 0.1, -0.05])
    return [KeyEdit(60, rotations={"UpperArm_R": arm_goal}, root_translation=root_goal),
            KeyEdit(110, rotations={knee: knee_goal}, turn=np.radians(25.0))], arm, knee


def test_spline_passes_through_knots_with_flat_ends():
    knots = [10, 30, 55]
    values = np.array([[1.0, -2.0], [0.5, 3.0], [-1.0, 0.0]])
    t = np.arange(0, 70)
    y = clamped_spline(knots, values, t)
    assert np.allclose(y[knots], values, atol=1e-12)
    assert np.allclose(y[:10], values[0]) and np.allclose(y[55:], values[-1])
    assert np.abs(np.diff(y, 2, axis=0)).max() < 0.1  # smooth: no kink at the knots


@pytest.mark.parametrize("path_aware", [False, True])
def test_warp_meets_edits_exactly_and_keeps_detail(shared_data, path_aware):
    m = load_walk(shared_data)
    edits, arm, knee = _edits(m)
    out = warp(m, edits, anchors=[0, 170], path_aware=path_aware)
    assert out.n_frames == m.n_frames
    # exact at the edited frames (rotation angle error, root position)
    err_arm = np.linalg.norm(quat.log(quat.mul(quat.conj(out.rotations[60, arm]), edits[0].rotations["UpperArm_R"])))
    err_knee = np.linalg.norm(quat.log(quat.mul(quat.conj(out.rotations[110, knee]), edits[1].rotations[knee])))
    assert err_arm < 1e-9 and err_knee < 1e-9
    assert np.linalg.norm(out.root_translation[60] - edits[0].root_translation) < 1e-9
    dh = heading(out) - heading(m)
    assert abs(dh[110] - np.radians(25.0)) < 1e-9
    # unedited segments at the keyframes keep the original pose
    other = m.skeleton.index("Head")
    assert np.allclose(out.rotations[[60, 110], other], m.rotations[[60, 110], other], atol=1e-12)
    # anchors: the original is kept there
    assert np.allclose(out.rotations[0], m.rotations[0], atol=1e-9)
    # detail (signal minus its low-pass) unchanged: rotations and root path
    sigma = 3.0
    d_orig = rotation_detail(m.rotations, sigma)
    d_new = rotation_detail(out.rotations, sigma)
    assert np.abs(d_new - d_orig).max() < 0.1 * np.abs(d_orig).max()
    assert np.abs(d_new - d_orig).mean() < 0.002
    r_orig = translation_detail(m.root_translation, sigma)
    r_new = translation_detail(out.root_translation, sigma)
    if path_aware:  # the sway turns with the path: compare it in the heading's frame
        r_new = quat.rotate(quat.about_z(-dh), r_new)
    assert np.abs(r_new - r_orig).max() < 0.15 * np.abs(r_orig).max() + 1e-3
    # the edit really changed the motion between the keyframes
    assert np.abs(out.root_translation[85] - m.root_translation[85]).max() > 0.05


def test_turn_bends_the_path(shared_data):
    m = load_walk(shared_data)
    out = warp(m, [KeyEdit(90, turn=np.radians(40.0))])
    # the walk after the keyframe heads 40 degrees away; the keyframe's root stays put
    assert np.allclose(out.root_translation[90], m.root_translation[90])
    before = m.root_translation[-1, :2] - m.root_translation[90, :2]
    after = out.root_translation[-1, :2] - out.root_translation[90, :2]
    ang = np.arctan2(after[1], after[0]) - np.arctan2(before[1], before[0])
    assert abs(np.degrees(np.angle(np.exp(1j * ang))) - 40.0) < 1.0


def test_time_warp_retimes_between_pairs(shared_data):
    m = load_walk(shared_data)
    g = time_warp([(0, 0), (100, 60), (m.n_frames - 1 + 40, m.n_frames - 1)], m.n_frames)
    assert len(g) == m.n_frames + 40 and np.all(np.diff(g) > 0)
    assert np.isclose(g[100], 60.0) and np.isclose(g[-1], m.n_frames - 1)
    out = warp(m, [], time_pairs=[(0, 0), (100, 60), (m.n_frames - 1 + 40, m.n_frames - 1)])
    assert out.n_frames == m.n_frames + 40
    assert np.allclose(out.rotations[100], m.rotations[60], atol=1e-9)
    with pytest.raises(ValueError, match="increase"):
        time_warp([(0, 10), (50, 5)], m.n_frames)


def test_keyframed_fall_joins_a_walk_without_a_pop(shared_data):
    m = load_walk(shared_data)
    q0 = m.rotations[0]
    r0 = m.root_translation[0]
    pitch = quat.from_axis_angle([1.0, 0.0, 0.0], -1.4)
    fall = motion_from_keyframes(m.skeleton, [(0, q0, r0), (15, q0, r0 + [0, -0.3, -0.25]),
                                              (35, quat.mul(pitch[None], q0), r0 + [0, -0.8, -0.75])], fps=m.fps)
    assert fall.n_frames == 36
    out = transition(m, fall, at=100, blend=10)
    assert out.n_frames == 101 + 35
    assert np.allclose(out.rotations[:101], m.rotations[:101])
    _, pos = out.fk()
    _, pos_walk = m.fk()
    acc = np.linalg.norm(pos[2:] - 2 * pos[1:-1] + pos[:-2], axis=-1).max(axis=1)
    acc_walk = np.linalg.norm(pos_walk[2:] - 2 * pos_walk[1:-1] + pos_walk[:-2], axis=-1).max(axis=1)
    assert acc[95:115].max() < 2.0 * acc_walk.max()
    # it ends fallen: the root low and pitched forward
    assert out.root_translation[-1, 2] < m.root_translation[100, 2] - 0.6
