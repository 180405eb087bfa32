"""Pure-Python parts of the tracking workflow: shot files, rig mapping, pose <-> bone conversion."""
import json

import numpy as np
import pytest

from reenact.core import posecurve, rig, shot

SEGMENTS = ["pelvis", "abdomen", "chest", "neck", "head", "upper_arm.L", "forearm.L", "hand.L",
            "upper_arm.R", "forearm.R", "hand.R", "thigh.L", "shin.L", "foot.L",
            "thigh.R", "shin.R", "foot.R"]


def _minimal_shot(**extra):
    d = {"camera": {"focal_px": 500, "cam_from_world": np.eye(4).tolist()},
         "keyframes": [{"frame": 1, "root_translation": [0, 0, 1], "rotations": {"pelvis": [1, 0, 0, 0]}}]}
    d.update(extra)
    return d


def test_shot_roundtrip(tmp_path):
    p = tmp_path / "a.json"
    shot.save(str(p), _minimal_shot(clip="c.mp4", constraints=[
        {"type": "floor_contact", "segment": "foot.L", "frames": [2, 5]}]))
    s = shot.load(str(p))
    assert s["clip"] == str(tmp_path / "c.mp4")
    assert s["constraints"][0]["plane"]["normal"] == [0, 0, 1]
    assert s["settings"]["mode"] == "FULL"


def test_shot_errors_name_file_and_field(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{\n "camera": {"focal_px": 500,\n}')
    with pytest.raises(shot.ShotError, match=r"bad.json:3:1"):
        shot.load(str(p))
    p.write_text(json.dumps(_minimal_shot(keyframes=[{"frame": 1.5}])))
    with pytest.raises(shot.ShotError, match=r"bad.json: keyframes\[0\].frame"):
        shot.load(str(p))
    p.write_text(json.dumps(_minimal_shot(constraints=[{"type": "fly", "segment": "x", "frames": [1, 2]}])))
    with pytest.raises(shot.ShotError, match=r"constraints\[0\].type"):
        shot.load(str(p))
    p.write_bytes(b'{"clip": "\xff"}')
    with pytest.raises(shot.ShotError, match="not UTF-8"):
        shot.load(str(p))
    with pytest.raises(shot.ShotError, match="not found"):
        shot.load(str(tmp_path / "missing.json"))
    with pytest.raises(shot.ShotError, match="NaN|finite"):
        shot.validate(_minimal_shot(camera={"focal_px": float("nan"), "cam_from_world": np.eye(4).tolist()}))


def test_expert_tracker_settings_pass_through_and_are_checked():
    s = shot.validate(_minimal_shot(settings={"interval_start": "INTERPOLATE", "tracker": {"smoothness": 0.02}}))
    assert s["settings"]["tracker"] == {"smoothness": 0.02} and s["settings"]["interval_start"] == "INTERPOLATE"
    with pytest.raises(shot.ShotError, match="settings.interval_start"):
        shot.validate(_minimal_shot(settings={"interval_start": "GUESS"}))
    with pytest.raises(shot.ShotError, match="settings.tracker"):
        shot.validate(_minimal_shot(settings={"tracker": {"smoothness": [1]}}))
    with pytest.raises(shot.ShotError, match="settings.tracker.smoothness"):
        shot.validate(_minimal_shot(settings={"tracker": {"smoothness": float("inf")}}))


def test_constraints_file_is_appended(tmp_path):
    a, c = tmp_path / "a.json", tmp_path / "c.json"
    shot.save(str(a), _minimal_shot())
    c.write_text(json.dumps([{"type": "constant_speed", "segment": "pelvis", "frames": [1, 9]}]))
    s = shot.load(str(a), clip="/x.mp4", constraints_path=str(c))
    assert s["clip"] == "/x.mp4" and s["constraints"][0]["type"] == "constant_speed"


@pytest.mark.parametrize("bones,expect", [
    (["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2", "mixamorig:Neck",
      "mixamorig:Head", "mixamorig:LeftShoulder", "mixamorig:LeftArm", "mixamorig:LeftForeArm",
      "mixamorig:LeftHand", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg", "mixamorig:LeftFoot",
      "mixamorig:RightUpLeg", "mixamorig:RightLeg", "mixamorig:RightFoot"],
     {"pelvis": "mixamorig:Hips", "upper_arm.L": "mixamorig:LeftArm", "shin.L": "mixamorig:LeftLeg",
      "thigh.L": "mixamorig:LeftUpLeg", "head": "mixamorig:Head", "forearm.L": "mixamorig:LeftForeArm"}),
    (["Hips", "lowerback", "Chest", "Neck", "Head", "LeftShoulder", "LeftElbow", "LeftWrist",
      "LeftHip", "LeftKnee", "LeftAnkle", "RightHip", "RightKnee", "RightAnkle"],
     {"pelvis": "Hips", "upper_arm.L": "LeftShoulder", "forearm.L": "LeftElbow",
      "thigh.L": "LeftHip", "shin.L": "LeftKnee", "foot.L": "LeftAnkle", "abdomen": "lowerback"}),
    (["spine", "spine.001", "spine.002", "spine.003", "spine.004", "spine.005", "spine.006",
      "shoulder.L", "upper_arm.L", "forearm.L", "hand.L", "thigh.L", "shin.L", "foot.L", "toe.L",
      "thigh.R", "shin.R", "foot.R"],
     {"pelvis": "spine", "head": "spine.006", "upper_arm.L": "upper_arm.L", "thigh.L": "thigh.L",
      "shin.R": "shin.R", "foot.L": "foot.L"}),
    (["Hips", "Spine", "Chest", "Neck", "Head", "Shoulder_L", "UpperArm_L", "LowerArm_L", "Hand_L",
      "UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"],
     {"pelvis": "Hips", "upper_arm.L": "UpperArm_L", "forearm.L": "LowerArm_L",
      "thigh.L": "UpperLeg_L", "shin.L": "LowerLeg_L", "chest": "Chest"}),
])
def test_guess_mapping(bones, expect):
    parents = {b: None for b in bones}
    m = rig.guess_mapping(SEGMENTS, bones, parents)
    for seg, bone in expect.items():
        assert m.get(seg) == bone, (seg, m)


def _chain_segments():
    # pelvis at z=1 pointing up, thigh pointing down; rest frames with +Y along the bone
    up = posecurve.rigid(np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]), [0, 0, 1.0])
    down = posecurve.rigid(np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]]), [0.1, 0, 1.0])
    return [{"name": "pelvis", "parent": -1, "world_from_segment_rest": up.tolist(), "bone": "hips"},
            {"name": "thigh.L", "parent": 0, "world_from_segment_rest": down.tolist(), "bone": "thigh"}], up, down


def test_pose_bone_roundtrip_with_offsets():
    segs, up, down = _chain_segments()
    roll = posecurve.rigid(posecurve.quat_to_matrix([np.cos(0.3), 0, np.sin(0.3), 0]), [0, 0, 0])
    # a rig whose bones have other rolls than the segments, and an extra bone in between
    bones = [("hips", None, up @ roll), ("twist", "hips", down @ roll), ("thigh", "twist", down)]
    rm = posecurve.RigMap(segs, bones)
    q1 = np.array([0.9, 0.1, -0.3, 0.2]); q1 /= np.linalg.norm(q1)
    q2 = np.array([0.8, 0.5, 0.0, 0.1]); q2 /= np.linalg.norm(q2)
    pose = {"root_translation": [0.3, -0.2, 1.1], "rotations": {"pelvis": list(q1), "thigh.L": list(q2)}}
    basis = rm.bone_pose(pose)
    # evaluate the bones as Blender does: parent_pose @ parent_rest^-1 @ rest @ basis
    mats, rest = {}, {n: m for n, _, m in bones}
    for n, p, m in bones:
        q, loc = basis[n]
        b = posecurve.rigid(posecurve.quat_to_matrix(q), loc)
        mats[n] = (mats[p] @ posecurve.inv_rigid(rest[p]) @ m if p else m) @ b
    back = rm.model_pose(mats)
    assert np.allclose(back["root_translation"], pose["root_translation"], atol=1e-9)
    for s in ("pelvis", "thigh.L"):
        assert posecurve.quat_angle(back["rotations"][s], pose["rotations"][s]) < 1e-7


def test_replace_range_and_continuity():
    merged = posecurve.replace_range({1: "a", 2: "a", 3: "a", 4: "a"}, {2: "b", 3: "b", 9: "b"}, 2, 3)
    assert merged == {1: "a", 2: "b", 3: "b", 4: "a"}
    qs = posecurve.make_continuous([[1, 0, 0, 0], [-0.99, -0.1, 0, 0]])
    assert np.dot(qs[0], qs[1]) > 0


def test_native_frame_numbers_become_the_artists():
    from reenact.core import trackjob

    msg = "tracking diverged at frame 3: the root moved too far in one frame (forward pass from frame 0; frames 2..5)"
    assert trackjob.video_frames_in(msg) == ("tracking diverged at frame 4: the root moved too far in one frame "
                                              "(forward pass from frame 1; frames 2..5)")
    assert trackjob.video_frames_in(None) == ""
