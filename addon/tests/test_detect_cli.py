"""Issue 17 part 1 through the real CLI: `./reenact detect` on real frames (the detector in its
venv, the second run cached), `./reenact track --keypoints` with an OpenPose folder, a shot file
without a camera (the camera estimated and printed), the shot's "keypoints" field, and bad
inputs as one `reenact: error:` line. Each case runs ./reenact as a subprocess."""
import json
import os
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REENACT = os.path.join(ROOT, "reenact")
VIDEO = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "video",
                                      "mmhuman3d_single_person_demo.mp4"))
VTEST_SHOT = os.path.join(ROOT, "sample_scenes", "monster_and_heroine", "vtest_walk.align.json")
DETECT_PY = os.path.join(ROOT, ".venv", "detect", "bin", "python")
# OpenPose BODY_25 index of each robot joint the vtest markers give
BODY25 = {"neck": 1, "right_shoulder": 2, "right_wrist": 4, "left_shoulder": 5, "left_wrist": 7,
          "right_hip": 9, "right_knee": 10, "right_ankle": 11, "left_hip": 12, "left_knee": 13,
          "left_ankle": 14, "left_toe": 19, "right_toe": 22}


def reenact(*args, env=None, timeout=900):
    p = subprocess.run([REENACT, *args], capture_output=True, text=True, timeout=timeout,
                       env=dict(os.environ, **(env or {})))
    return p.returncode, p.stdout, p.stderr


def one_error_line(rc, err, *names):
    assert rc != 0
    assert "Traceback" not in err
    lines = [l for l in err.splitlines() if l.startswith("reenact: error:")]
    assert len(lines) == 1, err
    for n in names:
        assert n in lines[0], lines[0]
    return lines[0]


def need_video():
    if not os.path.isfile(VIDEO):
        pytest.skip(f"needs {VIDEO} (../shared/data)")


def need_vtest():
    clip = json.load(open(VTEST_SHOT))["clip"]
    if not os.path.isfile(clip):
        pytest.skip(f"needs {clip} (Debian's opencv-doc)")
    return clip


def test_detect_five_real_frames_then_cached(tmp_path):
    need_video()
    if not os.path.isfile(DETECT_PY):
        pytest.skip(f"no detector venv at {DETECT_PY}: run requirements/ensure_venv.sh detect")
    env = {"XDG_CACHE_HOME": str(tmp_path / "cache")}     # a cold cache: the first run detects
    out = tmp_path / "kp.json"
    rc, so, se = reenact("detect", VIDEO, "--out", str(out), "--range", "3:7", env=env)
    assert rc == 0, se
    assert "reenact: detected: 5 of 5 frames with the person" in so
    assert "detect frame 5/5 (100%)" in se
    data = json.load(open(out))
    assert sorted(int(f) for f in data["frames"]) == [3, 4, 5, 6, 7]
    w, h = data["resolution"]
    for joints in data["frames"].values():
        assert {"left_knee", "right_hip", "neck", "pelvis"} <= set(joints)
        for x, y, c in joints.values():
            assert 0 <= c <= 1 and -w < x < 2 * w and -h < y < 2 * h
    first = out.read_bytes()
    out.unlink()
    rc, so, se = reenact("detect", VIDEO, "--out", str(out), "--range", "3:7", env=env)
    assert rc == 0, se
    assert "reenact: cached: 5 of 5 frames" in so and "detect frame" not in se
    assert json.loads(out.read_bytes())["frames"] == json.loads(first)["frames"]


@pytest.mark.parametrize("args,names", [
    (["/nonexistent/clip.mp4", "--out", "{tmp}/kp.json"], ["/nonexistent/clip.mp4", "no such video"]),
    (["{video}", "--out", "/nonexistent/dir/kp.json"], ["/nonexistent/dir/kp.json", "folder"]),
    (["{video}", "--out", "{tmp}/kp.json", "--range", "9:2"], ["--range", "before first frame"]),
    (["{video}", "--out", "{tmp}/kp.json", "--roi", "1,2,3"], ["--roi 1,2,3", "x,y,w,h"]),
    (["{video}", "--out", "{tmp}/kp.json", "--every", "0"], ["--every 0"]),
    (["{tmp}/notavideo.mp4", "--out", "{tmp}/kp.json"], ["notavideo.mp4", "cannot read this video"]),
])
def test_detect_bad_input_one_line(tmp_path, args, names):
    need_video()
    (tmp_path / "notavideo.mp4").write_text("not a video\n")
    args = [a.format(tmp=tmp_path, video=VIDEO) for a in args]
    rc, so, se = reenact("detect", *args)
    one_error_line(rc, se, *names)
    assert not (tmp_path / "kp.json").exists()


def _openpose_folder(folder, shot, frames):
    """OpenPose BODY_25 files at `frames`, the joints linearly between the shot's markers."""
    marks = {m["frame"]: m["joints"] for m in shot["markers"]}
    keys = sorted(marks)
    folder.mkdir()
    for f in frames:
        a = max(k for k in keys if k <= f)
        b = min(k for k in keys if k >= f)
        t = 0.0 if a == b else (f - a) / (b - a)
        pts = [0.0] * 75
        for name, i in BODY25.items():
            if name in marks[a] and name in marks[b]:
                xa, ya = marks[a][name]
                xb, yb = marks[b][name]
                pts[3 * i: 3 * i + 3] = [xa + t * (xb - xa), ya + t * (yb - ya), 0.9]
        (folder / f"vtest_{f - 1:012d}_keypoints.json").write_text(
            json.dumps({"people": [{"pose_keypoints_2d": pts}]}))


def test_track_shot_without_camera_with_openpose_keypoints(tmp_path):
    clip = need_vtest()
    shot = json.load(open(VTEST_SHOT))
    shot.pop("camera")
    shot["frame_range"] = [1, 4]
    (tmp_path / "shot.json").write_text(json.dumps(shot))
    _openpose_folder(tmp_path / "openpose", shot, range(1, 5))
    out = tmp_path / "track.json"
    rc, so, se = reenact("track", "--clip", clip, "--alignment", str(tmp_path / "shot.json"),
                         "--keypoints", str(tmp_path / "openpose"), "--keypoints-format", "openpose",
                         "--json", str(out))
    assert rc == 0, se
    assert "reenact: keypoints: 4 frames with joints (openpose-body_25)" in se
    line = [l for l in so.splitlines() if l.startswith("reenact: camera estimated: f = ")]
    assert len(line) == 1, so
    assert "m above the floor, tilt" in line[0] and "from keyframes 1, 4, 8, 11, 15, 18, 22" in line[0]
    res = json.load(open(out))
    assert res["camera_estimate"]["focal_px"] > 0
    assert res["keypoints"]["detector"]["name"] == "openpose-body_25"
    assert [f["frame"] for f in res["frames"]] == [1, 2, 3, 4]


def test_shot_keypoints_field_and_bad_keypoints_one_line(tmp_path):
    clip = need_vtest()
    shot = json.load(open(VTEST_SHOT))
    shot["keypoints"] = "missing_kp.json"
    (tmp_path / "shot.json").write_text(json.dumps(shot))
    rc, so, se = reenact("track", "--clip", clip, "--alignment", str(tmp_path / "shot.json"))
    one_error_line(rc, se, "shot.json: keypoints: missing_kp.json: no such keypoints file")
    # a KP.json that is bad at a frame: named with the frame
    (tmp_path / "missing_kp.json").write_text(json.dumps(
        {"reenact_keypoints": 1, "resolution": [768, 576], "frames": {"3": {"left_knee": [1, 2, 1.5]}}}))
    rc, so, se = reenact("track", "--clip", clip, "--alignment", str(tmp_path / "shot.json"))
    one_error_line(rc, se, "missing_kp.json: frame 3: left_knee: confidence 1.5 is outside [0, 1]")
    # keypoints of another video size
    (tmp_path / "missing_kp.json").write_text(json.dumps(
        {"reenact_keypoints": 1, "resolution": [640, 480], "frames": {"3": {"left_knee": [1, 2, 0.5]}}}))
    rc, so, se = reenact("track", "--clip", clip, "--alignment", str(tmp_path / "shot.json"))
    one_error_line(rc, se, "missing_kp.json: keypoints are for 640x480 pixels but the clip is 768x576")
    shot["keypoints"] = 12
    (tmp_path / "shot.json").write_text(json.dumps(shot))
    rc, so, se = reenact("track", "--clip", clip, "--alignment", str(tmp_path / "shot.json"))
    one_error_line(rc, se, "shot.json: keypoints: expected the path of a keypoints file")
    rc, so, se = reenact("track", "--clip", clip, "--alignment", VTEST_SHOT, "--keypoints",
                         str(tmp_path), "--keypoints-format", "reenact")
    one_error_line(rc, se, "a folder; for OpenPose output add --keypoints-format openpose")
    rc, so, se = reenact("track", "--clip", clip, "--alignment", VTEST_SHOT, "--detect",
                         "--keypoints", str(tmp_path / "missing_kp.json"))
    one_error_line(rc, se, "--detect or --keypoints, not both")


def test_detect_ctrl_c_kills_worker_writes_nothing(tmp_path):
    need_video()
    if not os.path.isfile(DETECT_PY):
        pytest.skip(f"no detector venv at {DETECT_PY}: run requirements/ensure_venv.sh detect")
    import signal
    cache = tmp_path / "cache"
    out = tmp_path / "kp.json"
    p = subprocess.Popen([REENACT, "detect", VIDEO, "--out", str(out)], stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ, XDG_CACHE_HOME=str(cache)),
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines = []
    for line in p.stderr:
        lines.append(line)
        if "detect frame 1/" in line:
            os.kill(p.pid, signal.SIGINT)      # what Ctrl-C in the terminal sends
    assert p.wait() == 130, "".join(lines)
    assert lines[-1].strip() == "reenact: interrupted"
    assert not out.exists()
    assert not any(n.endswith(".json") for n in os.listdir(cache / "reenact" / "keypoints"))
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert str(cache) not in ps, "the detector worker is still running"


def test_shot_keypoints_path_relative_to_the_shot(tmp_path):
    from reenact.core import shot as shotfmt
    (tmp_path / "kp").mkdir()
    (tmp_path / "kp" / "walk.json").write_text(json.dumps(
        {"reenact_keypoints": 1, "resolution": [768, 576], "frames": {"2": {"neck": [10, 20, 0.75]}}}))
    shot = json.load(open(VTEST_SHOT))
    shot["keypoints"] = "kp/walk.json"
    (tmp_path / "shot.json").write_text(json.dumps(shot))
    s = shotfmt.load(str(tmp_path / "shot.json"))
    assert s["keypoints"]["frames"] == {2: {"neck": [10.0, 20.0, 0.75]}}
    assert s["keypoints"]["path"] == str(tmp_path / "kp" / "walk.json")


def test_keypoint_error_is_a_reenact_error_also_when_loaded_by_path(tmp_path):
    """The detector worker loads core/keypoints.py by file path: its errors and its atomic write
    are still the package's (core.errors, core.fileio)."""
    import importlib.util
    from reenact.core import errors, keypoints
    assert issubclass(keypoints.KeypointError, errors.ReenactError)
    spec = importlib.util.spec_from_file_location("kp_by_path", keypoints.__file__)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert [c.__name__ for c in mod.KeypointError.__mro__[1:3]] == ["ReenactError", "ValueError"]
    assert mod._fileio.__file__ == os.path.join(os.path.dirname(keypoints.__file__), "fileio.py")
    mod.write_atomic(str(tmp_path / "a" / "kp.json"), {"x": 1})
    assert json.load(open(tmp_path / "a" / "kp.json")) == {"x": 1}
    assert os.listdir(tmp_path / "a") == ["kp.json"]        # no temporary file left
    (tmp_path / "a" / "isdir.json").mkdir()     # the rename fails: core.fileio's one line
    with pytest.raises(mod.KeypointError, match=r"isdir\.json: writing failed .* the previous file is unchanged"):
        mod.write_atomic(str(tmp_path / "a" / "isdir.json"), {"x": 1})
    assert sorted(os.listdir(tmp_path / "a")) == ["isdir.json", "kp.json"]
