"""Issue 17, bad input on real footage: a video with nobody in it, a person leaving the frame and
two people crossing, through `./reenact detect` and `./reenact track --detect` (the real
detector in .venv/detect). Each gives one warning (or error) line naming the clip and the frames;
the frames with the person are kept; at a crossing the detector does not go over to the other
person. The clips are cut from vtest.avi (Debian's opencv-doc) with ffmpeg, losslessly (FFV1):
grass.avi, its bottom-left corner (lawn, nobody walks there in frames 1-12), and right.avi, its
right part, which the man in the black coat walks out of at frame ~24."""
import json
import os
import re
import shutil
import subprocess

import pytest

from reenact.core import keypoints as K

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REENACT = os.path.join(ROOT, "reenact")
VTEST = "/usr/share/doc/opencv-doc/examples/data/vtest.avi"
VTEST_SHOT = os.path.join(ROOT, "sample_scenes", "monster_and_heroine", "vtest_walk.align.json")
DETECT_PY = os.path.join(ROOT, ".venv", "detect", "bin", "python")
# the man in the black coat: a box around him at frame 1 of vtest, of right.avi and at frame 15
ROI_VTEST, ROI_RIGHT, ROI_VTEST_15 = "630,235,65,90", "190,105,65,90", "488,233,65,90"


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    if not os.path.isfile(VTEST):
        pytest.skip(f"needs {VTEST} (Debian's opencv-doc)")
    if not os.path.isfile(DETECT_PY):
        pytest.skip(f"no detector venv at {DETECT_PY}: run requirements/ensure_venv.sh detect")
    if not shutil.which("ffmpeg"):
        pytest.skip("needs ffmpeg (Debian package) to cut the clips")
    d = tmp_path_factory.mktemp("bad_footage")
    for name, frames, crop in (("grass.avi", 12, "384:256:0:320"), ("right.avi", 36, "328:300:440:130")):
        subprocess.run(["ffmpeg", "-loglevel", "error", "-y", "-i", VTEST, "-frames:v", str(frames),
                        "-vf", f"crop={crop}", "-c:v", "ffv1", str(d / name)], check=True)
    return {"dir": d, "XDG_CACHE_HOME": str(d / "cache")}


def reenact(env, *args):
    p = subprocess.run([REENACT, *args], capture_output=True, text=True, timeout=900,
                       env=dict(os.environ, XDG_CACHE_HOME=env["XDG_CACHE_HOME"]))
    assert "Traceback" not in p.stderr, p.stderr
    return p.returncode, p.stdout, p.stderr


def warnings(err):
    return [l for l in err.splitlines() if l.startswith("reenact: warning:")]


def with_person(kp):
    return sorted(f for f, js in kp["frames"].items() if js)


def test_detect_video_with_nobody(env):
    out = env["dir"] / "grass.kp.json"
    rc, so, se = reenact(env, "detect", str(env["dir"] / "grass.avi"), "--out", str(out))
    assert rc == 0, se
    assert warnings(se) == ["reenact: warning: grass.avi: nobody found in frames 1–12; those frames "
                            "have no joints, no frame has the person"]
    kp = K.read_keypoints(str(out))
    assert sorted(kp["frames"]) == list(range(1, 13)) and with_person(kp) == []
    assert kp["unfound"] == {f: "nobody" for f in range(1, 13)}


def test_detect_person_leaving_the_frame(env):
    """He walks out of right.avi's left edge at ~24 (a couple walks in from the right later):
    the frames with him are kept, the rest said in one line."""
    out = env["dir"] / "right.kp.json"
    rc, so, se = reenact(env, "detect", str(env["dir"] / "right.avi"), "--out", str(out), "--roi", ROI_RIGHT)
    assert rc == 0, se
    kp = K.read_keypoints(str(out))
    seen = with_person(kp)
    assert seen == list(range(1, seen[-1] + 1)) and 20 <= seen[-1] <= 26, seen
    assert sorted(kp["frames"]) == list(range(1, 37))
    assert warnings(se) == [f"reenact: warning: {K.gap_message(kp, 'right.avi')}"]
    assert warnings(se)[0].startswith(f"reenact: warning: right.avi: nobody found in frames {seen[-1] + 1}–")
    assert warnings(se)[0].endswith(f"those frames have no joints, 1–{seen[-1]} kept")


def test_detect_crossing_does_not_go_over_to_the_other_person(env):
    """vtest: the man in the black coat passes behind the sign's pole at 24-26, where a man stands;
    from frame 27 the network finds that man in the box (before: followed him to the end)."""
    out = env["dir"] / "vtest.kp.json"
    rc, so, se = reenact(env, "detect", VTEST, "--range", "1:30", "--roi", ROI_VTEST, "--out", str(out))
    assert rc == 0, se
    kp = K.read_keypoints(str(out))
    assert with_person(kp) == list(range(1, 24))
    assert {kp["unfound"][f] for f in range(27, 31)} == {"other_person"}
    assert warnings(se) == ["reenact: warning: vtest.avi: nobody found in frames 24, 26; someone else in the "
                            "person's box in frames 25, 27–30 (not followed); those frames have no joints, 1–23 kept"]


def test_track_detect_through_a_crossing_keeps_the_frames_before(env, tmp_path):
    """`./reenact track --detect` past the last keyframe (22) into the crossing: the frames after
    the last detection (23) are left unsolved and said so, the frames before tracked and written
    (without the handling the detections went over to the man at the pole and were tracked)."""
    out = tmp_path / "track.json"
    rc, so, se = reenact(env, "track", "--clip", VTEST, "--alignment", VTEST_SHOT, "--range", "15:30",
                         "--detect", "--roi", ROI_VTEST_15, "--json", str(out))
    assert rc == 0, se
    line = [w for w in warnings(se) if "vtest.avi: nobody found in frames 24" in w]
    assert len(line) == 1, se
    assert re.fullmatch(r"reenact: warning: vtest.avi: nobody found in frames 24[–, 0-9]*; someone else in the "
                        r"person's box in frames [–, 0-9]*27–30 \(not followed\); no detection and no keyframe "
                        r"after frame 23: frames 24–30 left unsolved, 15–23 kept", line[0]), line[0]
    res = json.load(open(out))
    frames = [f["frame"] for f in res["frames"]]
    assert frames == list(range(15, frames[-1] + 1)) and 22 <= frames[-1] <= 23, frames


def test_track_detect_video_with_nobody_is_one_line(env, tmp_path):
    """No keyframe, and the detector finds nobody to align the first frame from."""
    shot = json.load(open(VTEST_SHOT))
    for k in ("markers", "crop", "_comment"):
        shot.pop(k)
    shot["clip"] = str(env["dir"] / "grass.avi")
    shot["frame_range"] = [1, 12]
    shot["camera"]["size"], shot["camera"]["principal"] = [384, 256], [192.0, 128.0]
    (tmp_path / "grass.align.json").write_text(json.dumps(shot))
    rc, so, se = reenact(env, "track", "--clip", shot["clip"], "--alignment", str(tmp_path / "grass.align.json"),
                         "--detect")
    assert rc != 0
    lines = [l for l in se.splitlines() if l.startswith("reenact: error:")]
    assert lines == ["reenact: error: grass.avi: nobody found in frames 1–12; nothing to align; no frame of "
                     "1–12 has 6 confident joints to align the first pose from: give the shot a keyframe"], se


def test_track_without_keyframes_starts_where_the_person_is_found(env, tmp_path):
    """No keyframe, the first frames without him (his real detections there taken out, as where
    he is hidden): the first pose is aligned at the first frame with him, the frames before are
    left unsolved and said so, the rest tracked (before: an error at frame 1, nothing kept)."""
    kp_path = env["dir"] / "vtest.kp.json"
    rc, so, se = reenact(env, "detect", VTEST, "--range", "1:30", "--roi", ROI_VTEST, "--out", str(kp_path))
    assert rc == 0, se
    kp = json.load(open(kp_path))
    for f in ("1", "2", "3"):
        kp["frames"][f] = {}
        kp.setdefault("unfound", {})[f] = "nobody"
    (tmp_path / "kp.json").write_text(json.dumps(kp))
    shot = json.load(open(VTEST_SHOT))
    shot.pop("markers")
    shot["frame_range"], shot["keypoints"] = [1, 8], "kp.json"
    (tmp_path / "shot.json").write_text(json.dumps(shot))
    out = tmp_path / "track.json"
    rc, so, se = reenact(env, "track", "--clip", VTEST, "--alignment", str(tmp_path / "shot.json"), "--json", str(out))
    assert rc == 0, se
    assert ("reenact: warning: vtest.avi: frames 1–3 left unsolved: fewer than 6 confident joints detected "
            "there; the first pose is aligned at frame 4") in warnings(se), se
    frames = [f["frame"] for f in json.load(open(out))["frames"]]
    assert frames[0] == 4 and frames == list(range(4, frames[-1] + 1)), frames
