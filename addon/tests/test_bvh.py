"""BVH reader/writer (core/bvh.py) and joint mapping / rotation transfer (core/skeleton_map.py)."""
import os

import numpy as np
import pytest

from reenact.core import bvh as B
from reenact.core import quat as Q
from reenact.core import skeleton_map as SM

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Arm
  {
    OFFSET 10 0 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.5
0 90 0 0 0 0 0 0 0
0 90 0 90 0 0 0 0 90
1 90 0 0 0 0 0 0 0
"""


def test_parse_and_fk_by_hand():
    b = B.loads(SMALL, "small.bvh")
    assert b.names == ["Hips", "Arm"] and b.n_frames == 3 and b.fps == 2.0
    assert b.joints[1].rotation_order == "XYZ"
    R, P, E = b.forward_kinematics()
    # frame 1: hips turned 90 deg about Z, so the arm (10 along X) points along +Y
    assert np.allclose(P[1, 1], [0, 100, 0])
    # the arm itself turned 90 deg about its Z: end site (0,5,0) -> (-5,0,0) local, then hips' Z
    assert np.allclose(E[1, 1], P[1, 1] + [0, -5, 0])
    assert np.allclose(P[2, 0], [1, 90, 0])


def test_write_read_round_trip(tmp_path):
    b = B.loads(SMALL, "small.bvh")
    out = tmp_path / "x.bvh"
    B.dump(b, str(out))
    c = B.load(str(out))
    assert c.names == b.names and np.allclose(c.motion, b.motion)
    assert np.allclose(c.joints[1].end_site, [0, 5, 0])
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".tmp")]


@pytest.mark.parametrize("edit, needle", [
    (lambda s: s.rsplit("\n", 2)[0] + "\n", "small.bvh:20: truncated: 'Frames: 3'"),
    (lambda s: s.replace("0 90 0 90 0 0 0 0 90", "0 90 0 90 0 0 0 0"), "small.bvh:20: frame 1 has 8 values"),
    (lambda s: s.replace("CHANNELS 3 Xrotation", "CHANNELS 4 Xrotation"), "small.bvh:10: joint Arm: unknown channel 'End'"),
    (lambda s: s.replace("Frame Time: 0.5", "Frame Time: 0"), "small.bvh:18: frame time must be positive"),
    (lambda s: s.split("MOTION")[0].rsplit("}", 1)[0], "unexpected end of file inside joint Hips"),
    (lambda s: s.replace("1 90 0 0 0 0 0 0 0", "1 90 x 0 0 0 0 0 0"), "small.bvh:21: frame 2: not a number: 'x'"),
])
def test_errors_name_file_and_line(edit, needle):
    with pytest.raises(B.BvhError) as e:
        B.loads(edit(SMALL), "small.bvh")
    assert needle in str(e.value)


def test_euler_orders_round_trip():
    rng = np.random.default_rng(3)
    ang = rng.uniform(-1.2, 1.2, (50, 3))
    for order in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"):
        R = Q.matrix_from_euler(ang, order)
        assert np.allclose(Q.euler_from_matrix(R, order), ang, atol=1e-9), order


def test_real_files_units_and_frames(shared_data):
    walk = B.load(os.path.join(shared_data, "mocap", "bandai_dataset-1_walk_normal_001.bvh"))
    cmu = B.load(os.path.join(shared_data, "mocap", "cmu_131_01.bvh"))
    assert SM.detect_unit(walk)[0] == "cm" and abs(walk.fps - 30) < 1e-3
    assert SM.detect_unit(cmu)[0] == "cmu" and abs(cmu.fps - 120) < 1e-2
    for b in (walk, cmu):
        P, _, _, _ = B.world_positions(b)
        sk = SM.MappedSkeleton(b)
        # a standing adult: head above pelvis above ankles, 1.3-2.0 m tall, Z up
        h = np.median(sk.positions["head_top"][:, 2] - np.minimum(
            sk.positions["left_ankle"][:, 2], sk.positions["right_ankle"][:, 2]))
        assert 1.2 < h < 2.0, h
        assert np.median(sk.positions["pelvis"][:, 2]) > 0.7


def test_resample_halves_and_slerps(shared_data):
    b = B.load(os.path.join(shared_data, "mocap", "bandai_dataset-1_punch_normal_001.bvh"))
    half = b.resample(15.0)
    assert half.n_frames == (b.n_frames - 1) // 2 + 1
    _, P, _ = b.forward_kinematics()
    _, Ph, _ = half.forward_kinematics()
    assert np.abs(Ph - P[::2][:half.n_frames]).max() < 0.01  # cm: same poses every other frame
    dbl = b.resample(60.0)
    _, Pd, _ = dbl.forward_kinematics()
    mid = 0.5 * (P[:-1] + P[1:])
    # in-between frames lie near the linear midpoint (slerp, not linear: small difference)
    assert np.abs(Pd[1::2][:len(mid)] - mid).max() < 3.0
    m = min(len(Pd[0::2]), len(P))
    assert np.abs(Pd[0::2][:m] - P[:m]).max() < 0.01


def test_auto_map_schemes():
    cmu = ["Hips", "LHipJoint", "LeftHip", "LeftKnee", "LeftAnkle", "LeftToe", "RHipJoint", "RightHip",
           "RightKnee", "RightAnkle", "RightToe", "lowerback", "Chest", "Chest2", "lowerneck", "Neck",
           "Head", "LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist", "lhand", "LFingers",
           "RightCollar", "RightShoulder", "RightElbow", "RightWrist", "rhand", "RFingers"]
    m = SM.auto_map(cmu)
    assert m["left_knee"].joint == "LeftKnee" and m["chest"].joint == "Chest2"
    assert m["left_hand_tip"] == SM.Source("LFingers", True)
    mixamo = ["mixamorig:" + n for n in ("Hips", "Spine", "Spine1", "Spine2", "Neck", "Head", "HeadTop_End",
              "LeftArm", "LeftForeArm", "LeftHand", "RightArm", "RightForeArm", "RightHand",
              "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightUpLeg", "RightLeg", "RightFoot",
              "RightToeBase")]
    m = SM.auto_map(mixamo)
    assert m["right_hip"].joint == "mixamorig:RightUpLeg" and m["head_top"].joint == "mixamorig:HeadTop_End"
    daz = ["hip", "abdomenLower", "chestUpper", "neckLower", "head", "lShldrBend", "lForearmBend",
           "lHand", "rShldrBend", "rForearmBend", "rHand", "lThighBend", "lShin", "lFoot", "lToe",
           "rThighBend", "rShin", "rFoot", "rToe"]
    assert SM.auto_map(daz)["left_elbow"].joint == "lForearmBend"
    with pytest.raises(ValueError, match="missing .*left_knee"):
        SM.auto_map(["Hips", "Spine", "Head"])


def test_mapping_file(tmp_path):
    p = tmp_path / "map.txt"
    p.write_text("# mine\npelvis = Root\nhead_top = Skull:end\n")
    m = SM.load_mapping(str(p))
    assert m["head_top"] == SM.Source("Skull", True)
    assert SM.load_mapping(str(p)) == SM.load_mapping(str(p))
    p.write_text("pelvis = Root\nelbow_l = X\n")
    with pytest.raises(ValueError, match=r"map.txt:2: unknown robot joint 'elbow_l'"):
        SM.load_mapping(str(p))
    j = tmp_path / "map.json"
    j.write_text('{"pelvis": "Root", "left_toe": "T:end"}')
    assert SM.load_mapping(str(j))["left_toe"] == SM.Source("T", True)


@pytest.mark.parametrize("name, mean_mm", [("bandai_dataset-1_walk_normal_001.bvh", 3.0),
                                           ("bandai_dataset-1_punch_normal_001.bvh", 5.0),
                                           ("cmu_131_01.bvh", 20.0)])
def test_transfer_reproduces_mocap_joints(shared_data, name, mean_mm):
    """The robot model's rest (mesh directions, mocap lengths) moved by the transferred
    rotations puts its joints on the mocap joints; what is left comes from joints the model does
    not have (collar bones, CMU's lower back)."""
    sk = SM.MappedSkeleton(B.load(os.path.join(shared_data, "mocap", name)))
    rm = SM.RestModel(sk.rest_joints())
    D, root = SM.transfer(sk, rm)
    J = rm.joint_positions(D, root)
    err = np.array([np.linalg.norm(J[j] - sk.positions[j], axis=1) for j in SM.SCORED_JOINTS])
    assert err.mean() * 1000 < mean_mm
    # rest lengths are the skeleton's: the shin is as long as the mocap shin
    L = sk.bone_lengths()
    r = sk.rest_joints()
    assert abs(np.linalg.norm(r["left_ankle"] - r["left_knee"]) - L["left_ankle"]) < 1e-9
    q = rm.local_from_deltas(D)
    assert np.allclose(rm.deltas_from_local(q), D, atol=1e-9)


@pytest.mark.parametrize("name", ["bandai_dataset-1_punch_normal_001.bvh", "cmu_131_01.bvh"])
def test_hinge_projection_keeps_joints(shared_data, name):
    """Elbows and knees become rotations about their rest X only, and no joint moves."""
    sk = SM.MappedSkeleton(B.load(os.path.join(shared_data, "mocap", name)))
    rm = SM.RestModel(sk.rest_joints())
    D, root = SM.transfer(sk, rm)
    D2 = SM.hinge_project(rm, D)
    J, J2 = rm.joint_positions(D, root), rm.joint_positions(D2, root)
    assert max(np.abs(J2[j] - J[j]).max() for j in J) < 1e-9
    q = rm.local_from_deltas(D2)
    hinge = [rm.names.index(h) for h in SM.HINGES]
    assert np.abs(q[:, hinge, 2:]).max() < 1e-9
    angle = 2 * np.arctan2(q[:, hinge, 1], q[:, hinge, 0])
    assert angle.min() > -0.1 and angle.max() < 2.7
    # before projection the mocap elbows do twist: the test is not vacuous
    q0 = rm.local_from_deltas(D)
    assert np.abs(q0[:, hinge, 2:]).max() > 0.05


def test_rest_frames_match_native_model(shared_data):
    from reenact import native
    if not native.available():
        pytest.skip(native.status())
    N = native.require()
    sk = SM.MappedSkeleton(B.load(os.path.join(shared_data, "mocap", "bandai_dataset-1_walk_normal_001.bvh")))
    rest = sk.rest_joints()
    model = N.human_from_joints(list(rest), np.array(list(rest.values())))
    rm = SM.RestModel(rest)
    assert list(model.segment_names) == rm.names
    for k, n in enumerate(rm.names):
        W = np.asarray(model.world_from_segment_rest(n))
        assert np.allclose(W[:3, :3], rm.rest_rot[k], atol=1e-9), n
        assert np.allclose(W[:3, 3], rest[rm.origin[k]], atol=1e-9), n
    D, root = SM.transfer(sk, rm)
    q = rm.local_from_deltas(SM.hinge_project(rm, D))
    J = rm.joint_positions(SM.hinge_project(rm, D), root)
    p = N.Pose(model)
    p.rotations, p.root_translation = q[40], root[40]
    names, P = N.joint_positions(model, p)
    for i, j in enumerate(names):
        assert np.allclose(P[i], J[j][40], atol=1e-9), j
