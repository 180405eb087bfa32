# The one_actor sample's action library: the walk of the man in the black coat, tracked from
# vtest.avi with the monster_and_heroine sample's alignment (2D joint markers at 4 frames, floor
# and straight-walk constraints), saved as the action "walk" in out/one_actor/actions.blend.
#   blender -b --factory-startup --addons reenact --python sample_scenes/one_actor/make_library.py
# (run with BLENDER_USER_SCRIPTS=build/blender_scripts, as ./reenact does; `./reenact demo`
# caches the same tracking, so this is quick after it).
import os

import bpy

from reenact.blender import library
from reenact.blender import armature
from demo import steps as D
from reenact.core import trackjob

HEIGHT = 1.75  # the walker in scene.toml
S = D.SCENE_DIR
shot = D.walk_shot(os.path.join(S, "vtest_walk.align.json"), os.path.join(S, "vtest_walk.constraints.json"))
result = D.track("walk", shot)
poses = D.retarget(D.resample(result["frames"], result["fps"]), None, 1.78, HEIGHT)
out = os.path.join(D.ROOT, "out", "one_actor", "actions.blend")
os.makedirs(os.path.dirname(out), exist_ok=True)
if os.path.exists(out):
    os.remove(out)  # the content follows from the inputs: write it fresh
rig = armature.create_robot_armature(bpy.context, trackjob.standard_model(HEIGHT), "library_rig")
action = armature.action_from_samples(rig, {i + 1: {"pose": p, "residual": 0.0} for i, p in enumerate(poses)}, "walk")
name = library.save_action(action, out, tags=("tracked", "walk"), name="walk",
                           metadata={"source": "vtest.avi frames 1-22", "method": result["method"],
                                     "tracked_frames": result.get("solved_frames", [])},
                           description="the man in the black coat, vtest.avi")
print(f"reenact: one_actor: '{name}' ({len(poses)} frames, {result['method']}) -> {out}", flush=True)
