"""Every Blender call whose form depends on the Blender version, in one place (issue 16).

The rest of the add-on stays version-free by calling these small functions instead of the API
directly. Each picks its branch by feature detection (what the running Blender's RNA has), not
by a version table, so an in-between release takes whichever path it supports. Two families:

- legacy (Blender 3.4 .. 4.3): an Action owns a flat list of F-curves (`action.fcurves`,
  `action.groups`) and says what it animates with `action.id_root`.
- slotted (Blender 4.4+): an Action has slots (one per animated ID), layers, keyframe strips,
  and per slot a channelbag holding the F-curves and groups. 4.4/4.5 still offer the flat
  `action.fcurves` as a proxy for the first slot; 5.0 removed it.

Breaks found in Blender's API change logs (docs.blender.org/api/<v>/change_log.html) and by
running the add-on's tests under bpy 4.5.18 and 5.0.1 (PyPI), with the function that handles each:

  5.0  Action.fcurves removed ........................ action_fcurves, find_fcurve, ensure_fcurve
  5.0  Action.groups removed ......................... fcurve_groups, ensure_fcurve (group=)
  5.0  Action.id_root removed (slot.target_id_type) .. new_action, action_id_type
  5.0  ActionFCurves.new(path, index, action_group)
       -> ActionChannelbagFCurves.new(path, index, group_name) ........... ensure_fcurve
  5.0  ActionFCurves.remove -> channelbag.fcurves.remove ............... remove_fcurve
  4.4  slotted actions: an ID animates with (action, slot); assigning an Action whose slot
       does not match leaves `animation_data.action_slot` None = nothing animates .. assign_action
  4.4  NlaStrip.action_slot: a strip whose slot is unset evaluates nothing .... new_nla_strip
  4.4  bpy_extras.anim_utils.action_get_channelbag_for_slot (4.4+),
       action_ensure_channelbag_for_slot (5.0+; on 4.4/4.5 done by hand) ..... channelbag
  4.0  built-in GPU shader '3D_UNIFORM_COLOR' removed, 'UNIFORM_COLOR' since 3.4 ... builtin_shader
  4.2  render engine 'BLENDER_EEVEE' -> 'BLENDER_EEVEE_NEXT' (and back in 5.0) ........ eevee_engine
  4.0  Principled BSDF sockets renamed ('Specular' -> 'Specular IOR Level', 'Emission' ->
       'Emission Color', 'Subsurface' -> 'Subsurface Weight', ...) ........... principled_input
  4.2  Material.blend_method replaced by surface_render_method (EEVEE Next) ... set_blend_transparent
  4.x  view_layer.objects yields None right after objects are removed/linked ... view_layer_objects
  5.0  ImageFormatSettings.file_format 'FFMPEG' needs media_type = 'VIDEO' first .. set_video_output
  5.0  ID names 63 -> 255 bytes (NLA names stay 63) ............ id_name_max_bytes, nla_name_max_bytes
  5.0  Collada (.dae) import removed (wm.collada_import) ........... has_operator, import_dae
  5.0  Material.use_nodes / World.use_nodes deprecated (warning; gone in 6.0) .. not yet needed

`REENACT_COMPAT=legacy` in the environment forces the legacy branch whatever the Blender (only
for showing in a test that the slotted branch is what makes 5.0 work).
"""
import os

import bpy

_FORCED_LEGACY = os.environ.get("REENACT_COMPAT") == "legacy"


def slotted():
    """True where Actions have slots and channelbags (Blender 4.4+)."""
    return (not _FORCED_LEGACY and hasattr(bpy.types, "ActionSlot")
            and "slots" in bpy.types.Action.bl_rna.properties
            and "action_slot" in bpy.types.AnimData.bl_rna.properties)


def describe():
    """One line for logs: which Blender and which action API this session uses."""
    return f"Blender {bpy.app.version_string} ({'slotted' if slotted() else 'legacy'} actions)"


# ---------------------------------------------------------------- slots and channelbags

def _owner_id_type(owner):
    return getattr(owner, "id_type", None) or 'OBJECT'


def new_action(name, id_type='OBJECT'):
    """A new empty Action meant for IDs of `id_type` (legacy: id_root; slotted: one slot)."""
    action = bpy.data.actions.new(name)
    if slotted():
        action.slots.new(id_type=id_type, name=name)
    else:
        action.id_root = id_type
    return action


def action_id_type(action):
    """What kind of ID the Action animates ('OBJECT', ...), or 'UNSPECIFIED'."""
    if slotted():
        return action.slots[0].target_id_type if len(action.slots) else 'UNSPECIFIED'
    return action.id_root


def action_slot(action, owner=None, create=True):
    """The slot of `action` that `owner` (an ID) is or would be animated by. Slotted only."""
    ad = getattr(owner, "animation_data", None) if owner is not None else None
    if ad is not None and ad.action == action and ad.action_slot is not None:
        return ad.action_slot
    want = _owner_id_type(owner) if owner is not None else None
    for slot in action.slots:
        if want is None or slot.target_id_type in (want, 'UNSPECIFIED'):
            return slot
    if not create:
        return None
    return action.slots.new(id_type=want or 'OBJECT', name=owner.name if owner is not None else action.name)


def channelbag(action, slot, create=False):
    """The channelbag holding `slot`'s F-curves, or None (slotted only)."""
    from bpy_extras import anim_utils

    bag = anim_utils.action_get_channelbag_for_slot(action, slot)
    if bag is not None or not create:
        return bag
    if hasattr(anim_utils, "action_ensure_channelbag_for_slot"):  # 5.0+
        return anim_utils.action_ensure_channelbag_for_slot(action, slot)
    layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type='KEYFRAME')
    return strip.channelbag(slot, ensure=True)


def _bags(action, owner):
    """Channelbags to read: the owner's slot's, or every one when no owner is given."""
    if owner is not None:
        slot = action_slot(action, owner, create=False)
        bag = channelbag(action, slot) if slot is not None else None
        return [bag] if bag is not None else []
    return [bag for layer in action.layers for strip in layer.strips for bag in strip.channelbags]


# ---------------------------------------------------------------- F-curves and groups

def action_fcurves(action, owner=None):
    """The Action's F-curves (for `owner`'s slot if given, else all of them) as a list."""
    if not slotted():
        return list(action.fcurves)
    return [fc for bag in _bags(action, owner) for fc in bag.fcurves]


def find_fcurve(action, data_path, index=0, owner=None):
    if not slotted():
        return action.fcurves.find(data_path, index=index)
    for bag in _bags(action, owner):
        fc = bag.fcurves.find(data_path, index=index)
        if fc is not None:
            return fc
    return None


def ensure_fcurve(action, data_path, index=0, group=None, owner=None):
    """The F-curve (data_path, index), made if missing, in channel group `group` if given."""
    fc = find_fcurve(action, data_path, index, owner)
    if fc is not None:
        return fc
    if not slotted():
        if group:
            return action.fcurves.new(data_path, index=index, action_group=group)
        return action.fcurves.new(data_path, index=index)
    bag = channelbag(action, action_slot(action, owner), create=True)
    if group and "group_name" in bag.fcurves.bl_rna.functions["new"].parameters:  # 5.0+
        return bag.fcurves.new(data_path, index=index, group_name=group)
    fc = bag.fcurves.new(data_path, index=index)
    if group:  # 4.4/4.5: new() takes no group; put it in one by hand
        fc.group = bag.groups.get(group) or bag.groups.new(group)
    return fc


def remove_fcurve(action, fcurve):
    if not slotted():
        action.fcurves.remove(fcurve)
        return
    for bag in _bags(action, None):
        if any(fc == fcurve for fc in bag.fcurves):
            bag.fcurves.remove(fcurve)
            return
    raise ValueError(f"F-curve {fcurve.data_path}[{fcurve.array_index}] is not in action {action.name}")


def fcurve_groups(action, owner=None):
    """The Action's F-curve groups (channel groups) as a list."""
    if not slotted():
        return list(action.groups)
    return [g for bag in _bags(action, owner) for g in bag.groups]


# ---------------------------------------------------------------- assigning and NLA

def assign_action(id_, action):
    """Make `id_` animated by `action` (None clears). Slotted: also its slot, else it plays nothing."""
    ad = id_.animation_data or id_.animation_data_create()
    ad.action = action
    if action is not None and slotted() and ad.action_slot is None:
        ad.action_slot = action_slot(action, id_)
    return ad


def new_nla_strip(track, name, start, action, owner=None):
    """An NLA action strip at frame `start` (an int in Blender's range) playing `action`.
    Slotted: the strip plays the slot `owner` (the track's ID) is animated by."""
    strip = track.strips.new(name, int(start), action)
    if slotted() and getattr(strip, "action_slot", True) is None:
        strip.action_slot = action_slot(action, owner if owner is not None else track.id_data)
    return strip


def id_name_max_bytes():
    """The longest ID (Action, Object) name in bytes: 63 on 3.4 .. 4.5, 255 from 5.0 (read from
    the RNA: ID.name's length_max counts the closing NUL)."""
    return bpy.types.ID.bl_rna.properties["name"].length_max - 1


def nla_name_max_bytes():
    """NLA track and strip names: 63 bytes on 3.4 .. 5.0."""
    return bpy.types.NlaStrip.bl_rna.properties["name"].length_max - 1


# ---------------------------------------------------------------- scene

def view_layer_objects(view_layer):
    """The view layer's objects, synced first: since 4.2 the view layer's object list is resynced
    lazily, and right after objects are removed / linked it yields None for them (4.5.18)."""
    view_layer.update()
    return list(view_layer.objects)


# ---------------------------------------------------------------- drawing and materials

def builtin_shader_name(kind="UNIFORM_COLOR"):
    """The gpu.shader.from_builtin name for `kind`. The short names ('UNIFORM_COLOR',
    'POLYLINE_UNIFORM_COLOR', ...) work from 3.4 on (checked on 3.4.1 under Xvfb); 4.0 removed
    the '3D_' / '2D_' ones."""
    return kind[3:] if kind.startswith(("3D_", "2D_")) else kind


def builtin_shader(kind="UNIFORM_COLOR"):
    import gpu

    return gpu.shader.from_builtin(builtin_shader_name(kind))


_BSDF_RENAMED = {"Specular": "Specular IOR Level", "Emission": "Emission Color",
                 "Subsurface": "Subsurface Weight", "Transmission": "Transmission Weight",
                 "Clearcoat": "Coat Weight", "Sheen": "Sheen Weight"}


def principled_input(bsdf, name):
    """A Principled BSDF input socket by its 3.x name, on any Blender (4.0 renamed some)."""
    sock = bsdf.inputs.get(name)
    if sock is None and name in _BSDF_RENAMED:
        sock = bsdf.inputs.get(_BSDF_RENAMED[name])
    if sock is None:
        raise KeyError(f"Principled BSDF has no input {name!r} in Blender {bpy.app.version_string}")
    return sock


def set_blend_transparent(mat):
    """Draw `mat` alpha-blended in EEVEE/Workbench (4.2: surface_render_method)."""
    if "surface_render_method" in mat.bl_rna.properties:
        mat.surface_render_method = 'BLENDED'
    if "blend_method" in mat.bl_rna.properties:
        mat.blend_method = 'BLEND'


def has_operator(idname):
    """Whether an operator ('wm.collada_import') exists in this Blender (5.0 dropped Collada)."""
    mod, op = idname.split(".")
    try:
        getattr(getattr(bpy.ops, mod), op).get_rna_type()
    except (KeyError, AttributeError):
        return False
    return True


def import_dae(filepath):
    """Import a Collada (.dae) file into the current scene. False where this Blender has no
    Collada importer (5.0 removed it): the caller finds another way in."""
    if not has_operator("wm.collada_import"):
        return False
    if 'FINISHED' not in bpy.ops.wm.collada_import(filepath=filepath):
        raise RuntimeError(f"{filepath}: Blender's Collada importer did not finish")
    return True


def set_video_output(render, container='MPEG4', codec='H264'):
    """Render to a movie file with FFmpeg (5.0: pick the VIDEO media type before 'FFMPEG')."""
    im = render.image_settings
    if "media_type" in im.bl_rna.properties:
        im.media_type = 'VIDEO'
    im.file_format = 'FFMPEG'
    render.ffmpeg.format = container
    render.ffmpeg.codec = codec


def eevee_engine():
    """The EEVEE render engine's id: 'BLENDER_EEVEE_NEXT' in 4.2 .. 4.5, 'BLENDER_EEVEE' before and in 5.0."""
    items = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items
    return 'BLENDER_EEVEE_NEXT' if 'BLENDER_EEVEE_NEXT' in items else 'BLENDER_EEVEE'
