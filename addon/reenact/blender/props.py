"""Property groups of the tracking workflow, stored in the .blend with the artist's work.

On an armature object (`obj.reenact`): whether it is a robot model, its segment -> bone mapping,
the keyframes (aligned poses), the scene constraints and the tracker settings of that actor.
On the window manager (`wm.reenact_track`): the state of a running Track Actor (not saved).
"""
import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty,
                       FloatVectorProperty, IntProperty, PointerProperty, StringProperty)

from ..core import constraint_kinds

CONSTRAINT_KINDS = constraint_kinds.enum_items()  # the registry's (core/constraint_kinds.py)


class REENACT_PG_bone_map(bpy.types.PropertyGroup):
    # `name` (built in) is the robot-model segment
    bone: StringProperty(name="Bone", description="Bone of this armature that plays the segment")


class REENACT_PG_keyframe(bpy.types.PropertyGroup):
    frame: IntProperty(name="Frame")
    source: EnumProperty(name="Source", items=[
        ('POSE', "Posed", "Posed by hand over the clip"),
        ('MARKERS', "Markers", "Solved from 2D joint markers")], default='POSE')
    pose_json: StringProperty(name="Pose", description="Model pose at this frame (JSON)")
    error_px: FloatProperty(name="Reprojection Error", description="Mean 2D marker error (pixels)",
                            default=-1.0)


class REENACT_PG_scene_constraint(bpy.types.PropertyGroup):
    kind: EnumProperty(name="Type", items=CONSTRAINT_KINDS, default='FLOOR_CONTACT')
    segment: StringProperty(name="Segment", description="Robot-model segment constrained")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=250)
    target: PointerProperty(name="Object", type=bpy.types.Object,
                            description="Plane object (its local Z is the normal) or direction "
                                        "empty (its local Y is the walking direction)")
    weight: FloatProperty(name="Weight", default=1.0, min=0.0, soft_max=100.0)
    enabled: BoolProperty(name="Enabled", default=True)


class REENACT_PG_actor(bpy.types.PropertyGroup):
    is_robot_model: BoolProperty(name="Robot Model", default=False,
                                 description="This armature is (or is mapped to) a robot model")
    model_json: StringProperty(name="Model", description="Robot-model segments (JSON, see core/rig)")
    height: FloatProperty(name="Height", default=1.75, min=0.2, max=5.0, unit='LENGTH')
    bone_map: CollectionProperty(type=REENACT_PG_bone_map)
    bone_map_index: IntProperty()
    keyframes: CollectionProperty(type=REENACT_PG_keyframe)
    keyframe_index: IntProperty(name="Keyframe")
    constraints: CollectionProperty(type=REENACT_PG_scene_constraint)
    constraint_index: IntProperty(name="Scene Constraint")
    clip: PointerProperty(name="Clip", type=bpy.types.MovieClip,
                          description="Film clip this actor is tracked in")
    # tracker settings (defaults from the add-on preferences when the model is added)
    mode: EnumProperty(name="Keyframe Mode", items=[
        ('FULL', "Full", "All poses of a keyframe interval solved jointly"),
        ('PAPER', "Paper", "The seed's linearised keyframe constraint (eq. 13)")], default='FULL')
    pyramid_levels: IntProperty(name="Pyramid Levels", default=3, min=1, max=6)
    points_per_pixel: FloatProperty(name="Point Density", default=0.05, min=0.001, max=1.0)
    iterations: IntProperty(name="Iterations", default=4, min=1, max=50)
    silhouette: BoolProperty(name="Silhouette (Static Camera)", default=False,
                             description="Also fit the model's outline to what stands in front of the clean plate "
                                         "(the median of 60 frames over the clip): for a fixed camera and an actor "
                                         "whose clothes follow the body; not for a long coat or a moving camera")
    interval_start: EnumProperty(name="Start Intervals", items=[
        ('TRACK', "Track", "Each keyframe interval starts from frame-to-frame tracking from both of its keyframes"),
        ('INTERPOLATE', "Interpolate", "Each keyframe interval starts from the keyframes' interpolation: for low "
         "frame rates or small actors, where limbs move farther than their width from frame to frame"),
        ('AUTO', "Both", "Solve each interval from both starts and keep the one the images agree with better "
         "(twice the tracking time)")],
        default='TRACK')
    on_cancel: EnumProperty(name="On Cancel", items=[
        ('DISCARD', "Keep Nothing", "Esc leaves the armature's animation as it was"),
        ('KEEP', "Keep Frames Done", "Esc keeps the frames tracked so far")], default='DISCARD')
    last_action: StringProperty(name="Last Action", description="Action written by the last track")
    last_library_name: StringProperty(name="Library Name")


class REENACT_PG_track_state(bpy.types.PropertyGroup):
    running: BoolProperty(default=False)
    progress: FloatProperty(name="Progress", subtype='PERCENTAGE', min=0, max=100, default=0)
    status: StringProperty(name="Status", default="")


classes = (REENACT_PG_bone_map, REENACT_PG_keyframe, REENACT_PG_scene_constraint,
           REENACT_PG_actor, REENACT_PG_track_state)


def register_extra():
    bpy.types.Object.reenact = PointerProperty(type=REENACT_PG_actor)
    bpy.types.WindowManager.reenact_track = PointerProperty(type=REENACT_PG_track_state)
    # a running Detect Joints: the same three fields
    bpy.types.WindowManager.reenact_detect = PointerProperty(type=REENACT_PG_track_state)


def unregister_extra():
    del bpy.types.WindowManager.reenact_detect
    del bpy.types.WindowManager.reenact_track
    del bpy.types.Object.reenact


def actor(context):
    """The active robot-model armature (or None)."""
    obj = context.active_object if context else None
    if obj is not None and obj.type == 'ARMATURE' and obj.reenact.is_robot_model:
        return obj
    for o in (context.scene.objects if context and context.scene else ()):
        if o.type == 'ARMATURE' and o.reenact.is_robot_model:
            return o
    return None
