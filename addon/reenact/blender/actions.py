"""The one Action adapter: every read and write of Actions and their F-curves in the add-on goes
through these few functions, so a Blender version that changes the Action API (4.4+ slotted
actions, where F-curves live in layers/strips/channel bags) changes this file only.
Today's API (Blender 3.4): `action.fcurves`, groups by name."""


def fcurves(action):
    """The F-curves of an Action (an iterable)."""
    return action.fcurves


def find_fcurve(action, data_path, index=0):
    return action.fcurves.find(data_path, index=index)


def new_fcurve(action, data_path, index=0, group=""):
    """A new F-curve (the channel must not exist yet), in the action group `group`."""
    return action.fcurves.new(data_path, index=index, action_group=group or "")


def ensure_fcurve(action, data_path, index=0, group=""):
    return find_fcurve(action, data_path, index) or new_fcurve(action, data_path, index, group)


def remove_fcurve(action, fcurve):
    action.fcurves.remove(fcurve)


def assign_action(obj, action):
    """Make `action` the active Action of `obj` (creating its animation data)."""
    if obj.animation_data is None:
        obj.animation_data_create()
    obj.animation_data.action = action
