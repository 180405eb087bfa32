"""One tracker path (issue 14): the product calls the native tracker in one place
(core.trackjob.run_tracker), cameras have one dialect (the shot's), and the shot's crop is checked
and carried into the tracker's camera."""
import ast
import os

import numpy as np
import pytest

from reenact.core import shot as S
from reenact.core import trackjob as TJ

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PRODUCT = ("addon/reenact", "cli", "jobs", "demo", "bench")


def native_track_calls():
    """(file, line) of every `<x>.track(` call whose receiver is the native module or a name for
    it (N, n, _n(), native.require(), _native)."""
    found = []
    for top in PRODUCT:
        for folder, _dirs, files in os.walk(os.path.join(ROOT, top)):
            for f in files:
                if not f.endswith(".py"):
                    continue
                path = os.path.join(folder, f)
                for node in ast.walk(ast.parse(open(path, encoding="utf-8").read(), path)):
                    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                            and node.func.attr == "track"):
                        recv = ast.unparse(node.func.value)
                        if recv in ("N", "n", "_n()", "native.require()", "_native", "N_", "self._n()"):
                            found.append((os.path.relpath(path, ROOT), node.lineno))
    return found


def test_only_trackjob_calls_the_native_tracker():
    calls = native_track_calls()
    assert [f for f, _ in calls] == ["addon/reenact/core/trackjob.py"], calls


def _native():
    try:
        return TJ._n()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"native module not built: {exc}")


def test_film_camera_is_the_shot_camera():
    N = _native()
    film = {"f": 622.5, "cx": 319.5, "cy": 241.0, "width": 640, "height": 480}
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 3.0]
    direct = N.Camera(film["f"], film["cx"], film["cy"], film["width"], film["height"], T)
    via = TJ.native_camera(S.camera_from_film(film, T), T)
    P = np.array([[0.0, 0.0, 0.0], [0.3, 0.5, 0.2], [-0.4, 0.1, 1.0]])
    np.testing.assert_allclose(via.project(P)[0], direct.project(P)[0], atol=1e-12)


def test_crop_camera_maps_video_pixels_into_the_crop():
    N = _native()

    class Clip:  # the crop's output size, as the native Clip reports it
        width, height = 300, 150

    camera = {"focal_px": 800.0, "principal": [384.0, 288.0], "size": [768, 576],
              "cam_from_world": np.eye(4).tolist(), "cam_from_world_per_frame": {}}
    crop = {"rect": [380, 200, 100, 50], "scale": 3.0}
    full = TJ.native_camera(camera, camera["cam_from_world"])
    inside = TJ.native_camera(TJ.camera_in_crop(camera, crop, Clip), camera["cam_from_world"])
    P = np.array([[0.05, -0.05, 5.0], [0.01, 0.02, 4.0]])
    p_full, p_crop = full.project(P)[0], inside.project(P)[0]
    # pixel centres at integers: u' = (u - x0 + 0.5) s - 0.5
    np.testing.assert_allclose(p_crop, (p_full - [380, 200] + 0.5) * 3.0 - 0.5, atol=1e-9)
    assert N is not None


def test_shot_crop_validated_in_one_line():
    base = {"camera": {"focal_px": 800, "size": [768, 576], "cam_from_world": np.eye(4).tolist()},
            "keyframes": [{"frame": 1, "root_translation": [0, 0, 1], "rotations": {}}]}
    shot = S.validate(dict(base, crop={"rect": [380, 200, 340, 145], "scale": 3}), "walk.json")
    assert shot["crop"] == {"rect": [380, 200, 340, 145], "scale": 3.0}
    for crop, needle in (({"rect": [700, 0, 100, 10]}, "crop.rect: reaches past the camera's 768x576"),
                         ({"rect": [0, 0, 0, 10]}, "crop.rect: expected whole pixels"),
                         ({"rect": [0, 0, 10]}, "crop.rect: expected a list of 4 numbers"),
                         ({"rect": [0, 0, 10, 10], "scale": 0}, "crop.scale: expected a scale in (0, 16]"),
                         ("big", "crop: expected")):
        with pytest.raises(S.ShotError) as err:
            S.validate(dict(base, crop=crop), "walk.json")
        assert str(err.value).startswith("walk.json: " + needle), str(err.value)
        assert "\n" not in str(err.value)
