"""Operators for the robot model: add it (reenact.add_robot_model), rebuild its solids
(reenact.update_solids), map an existing rig onto it (reenact.map_rig). The armature work is in
blender/armature.py."""
import bpy
from bpy.props import BoolProperty, FloatProperty, StringProperty

from . import run_reported
from ..blender import props
from ..core import rig
from ..blender.armature import (RigError, _copy_settings_from_prefs, _set_solid_props, _store_desc,
                                build_solids_mesh, create_robot_armature, joints_from_rig)
from ..core import trackjob

class REENACT_OT_add_robot_model(bpy.types.Operator):
    """Add the robot model: an armature whose bones are the body segments, with the solids as a
    visible mesh, scaled to a height (and optional measurements)"""
    bl_idname = "reenact.add_robot_model"
    bl_label = "Add Robot Model"
    bl_options = {'REGISTER', 'UNDO'}

    height: FloatProperty(name="Height", default=1.75, min=0.5, max=3.0, unit='LENGTH')
    shoulder_width: FloatProperty(name="Shoulder Width", default=0.0, min=0.0, max=1.0, unit='LENGTH',
                                  description="Distance between the shoulder joints (0: from height)")
    hip_width: FloatProperty(name="Hip Width", default=0.0, min=0.0, max=1.0, unit='LENGTH',
                             description="Distance between the hip joints (0: from height)")
    leg_length: FloatProperty(name="Leg Length", default=0.0, min=0.0, max=2.0, unit='LENGTH',
                              description="Hip joint to ankle (0: from height)")
    arm_length: FloatProperty(name="Arm Length", default=0.0, min=0.0, max=2.0, unit='LENGTH',
                              description="Shoulder joint to wrist (0: from height)")
    name: StringProperty(name="Name", default="Robot")

    def execute(self, context):
        return run_reported(self, lambda: self._run(context))

    def _run(self, context):
        if context.object is not None and context.object.mode != 'OBJECT':
            bpy.ops.object.mode_set(mode='OBJECT')
        measurements = {k: getattr(self, k) for k in ("shoulder_width", "hip_width", "leg_length", "arm_length")
                        if getattr(self, k) > 0}
        desc = trackjob.standard_model(self.height, measurements)
        obj = create_robot_armature(context, desc, self.name, location=context.scene.cursor.location)
        obj.reenact.height = self.height
        clip = context.scene.active_clip
        if clip is not None:
            obj.reenact.clip = clip
        self.report({'INFO'}, f"Added robot model '{obj.name}' ({len(desc['segments'])} segments, "
                              f"{self.height:.2f} m)")
        return {'FINISHED'}


class REENACT_OT_update_solids(bpy.types.Operator):
    """Rebuild the solids' display mesh from the pose bones' solid_* custom properties"""
    bl_idname = "reenact.update_solids"
    bl_label = "Update Solids"
    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        obj = props.actor(context)
        if obj is None:
            self.report({'ERROR'}, "no robot model armature")
            return {'CANCELLED'}
        return run_reported(self, lambda: (build_solids_mesh(obj), {'FINISHED'})[1])


class REENACT_OT_map_rig(bpy.types.Operator):
    """Use the active armature (Rigify meta-rig, Mixamo, BVH names) as the robot model: the bone
    for each segment is guessed from the names (editable in the panel) and stored on the armature"""
    bl_idname = "reenact.map_rig"
    bl_label = "Map Rig to Robot Model"
    bl_options = {'REGISTER', 'UNDO'}

    show_solids: BoolProperty(name="Show Solids", default=True,
                              description="Add the robot model's solids as a mesh following the rig")
    keep_mapping: BoolProperty(name="Keep Edited Mapping", default=False,
                               description="Rebuild the model from the mapping shown in the panel "
                                           "instead of guessing it again")

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and context.active_object.type == 'ARMATURE'

    def execute(self, context):
        return run_reported(self, lambda: self._run(context))

    def _run(self, context):
        obj = context.active_object
        if obj is None or obj.type != 'ARMATURE':
            raise RigError("select an armature to map")
        if obj.mode != 'OBJECT':
            bpy.ops.object.mode_set(mode='OBJECT')
        segments = trackjob.standard_segment_names()
        if self.keep_mapping and len(obj.reenact.bone_map):
            mapping = {m.name: m.bone for m in obj.reenact.bone_map if m.bone and m.bone in obj.data.bones}
        else:
            names = [b.name for b in obj.data.bones]
            parents = {b.name: b.parent.name if b.parent else None for b in obj.data.bones}
            mapping = rig.guess_mapping(segments, names, parents)
        missing = rig.missing_required(mapping, segments)
        if missing:
            raise RigError(f"armature '{obj.name}': no bone found for {', '.join(missing)}; name the bones "
                           "like Rigify/Mixamo/BVH or set them in the Bone Mapping list and map again "
                           "with Keep Edited Mapping")
        joints = joints_from_rig(obj, mapping)
        desc = trackjob.model_from_joints(joints)
        for s in desc["segments"]:
            s["bone"] = mapping.get(s["name"])
        a = obj.reenact
        a.bone_map.clear()
        for seg in segments:
            m = a.bone_map.add()
            m.name, m.bone = seg, mapping.get(seg, "")
        a.is_robot_model = True
        _store_desc(obj, desc)
        _set_solid_props(obj, desc)
        _copy_settings_from_prefs(obj, context)
        if self.show_solids:
            build_solids_mesh(obj, desc)
        for bone in mapping.values():
            obj.pose.bones[bone].rotation_mode = 'QUATERNION'
        if context.scene.active_clip is not None:
            a.clip = context.scene.active_clip
        self.report({'INFO'}, f"Mapped {len(mapping)} of {len(segments)} segments onto '{obj.name}'"
                              + (f"; unmapped: {', '.join(s for s in segments if s not in mapping)}"
                                 if len(mapping) < len(segments) else ""))
        return {'FINISHED'}


classes = (REENACT_OT_add_robot_model, REENACT_OT_update_solids, REENACT_OT_map_rig)
