"""The array Motion of core.motion: numpy FK == native robot-model FK; legs found by name."""
import numpy as np
import pytest

from reenact.core import quat
from reenact.core.motion import find_legs, forward_kinematics, local_from_world, rest_forward, skeleton_from_model


def _native():
    from reenact import native

    if not native.available():
        pytest.skip(native.status())
    return native.require()


def test_fk_matches_the_native_robot_model():
    N = _native()
    model = N.standard_human()
    skel = skeleton_from_model(model)
    rng = np.random.default_rng(3)
    pose = N.Pose(model)
    q = quat.normalize(np.asarray(pose.rotations) + rng.normal(scale=0.3, size=(len(skel), 4)))
    pose.rotations = q
    pose.root_translation = np.array([0.4, -0.2, 1.1])
    world = np.asarray(N.forward_kinematics(model, pose))
    wr, wp = forward_kinematics(skel, q[None], pose.root_translation[None])
    assert np.abs(world[:, :3, 3] - wp[0]).max() < 1e-12
    assert np.abs(np.abs(np.sum(quat.from_matrix(world[:, :3, :3]) * wr[0], -1)) - 1).max() < 1e-12
    back = local_from_world(skel, wr)
    assert np.abs(np.abs(np.sum(back[0] * q, -1)) - 1).max() < 1e-12
    legs = find_legs(skel)
    assert [skel.names[l.foot] for l in legs] == ["foot.L", "foot.R"]
    assert np.allclose(rest_forward(skel), [0, -1, 0])


@pytest.mark.parametrize("names,feet", [
    (["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"],
     ("LeftFoot", "RightFoot")),
    (["Hips", "UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L", "UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R"],
     ("Foot_L", "Foot_R")),
])
def test_find_legs_by_name(names, feet):
    from reenact.core.motion import Skeleton

    parents = [-1, 0, 1, 2, 3, 0, 5, 6, 7]
    offsets = np.array([[0, 0, 0], [0.1, 0, -0.05], [0, 0, -0.4], [0, 0, -0.4], [0, -0.12, -0.05],
                        [-0.1, 0, -0.05], [0, 0, -0.4], [0, 0, -0.4], [0, -0.12, -0.05]], float)
    skel = Skeleton(names, parents, offsets)
    legs = find_legs(skel)
    assert tuple(names[l.foot] for l in legs) == feet
    assert all(l.toe >= 0 for l in legs)
    assert np.allclose(rest_forward(skel), [0, -1, 0])
    with pytest.raises(ValueError, match="no left"):
        find_legs(Skeleton(["Hips", "Spine"], [-1, 0], np.zeros((2, 3))))


def test_rebase_keeps_world_positions(shared_data):
    from reenact.core.motion import Skeleton, rebase

    from _modify_data import load_walk

    m = load_walk(shared_data)
    rng = np.random.default_rng(5)
    rest = quat.normalize(rng.normal(size=(len(m.skeleton), 4)))
    # same rest joint positions, other rest frames: offsets expressed in the new parent frames
    ident = quat.identity((1, len(m.skeleton)))
    _, pos = forward_kinematics(m.skeleton, ident, np.zeros((1, 3)))
    world_rest = [rest[0]]
    offsets = [np.zeros(3)]
    for k in range(1, len(m.skeleton)):
        p = m.skeleton.parents[k]
        offsets.append(quat.rotate(quat.conj(world_rest[p]), pos[0, k] - pos[0, p]))
        world_rest.append(rest[k])
    local_rest = [rest[0]] + [quat.mul(quat.conj(world_rest[m.skeleton.parents[k]]), rest[k])
                              for k in range(1, len(m.skeleton))]
    other = Skeleton(m.skeleton.names, m.skeleton.parents, np.array(offsets), np.array(local_rest))
    moved = rebase(m, other)
    assert np.abs(moved.fk()[1] - m.fk()[1]).max() < 1e-9
