"""The one Action adapter: every read and write of Actions and their F-curves in the add-on goes
through these few functions, and they go through compat.py, so the Action API's versions
(3.4's flat F-curve list on the Action, 4.4+'s slots / layers / channelbags) stay out of the rest.
`owner` is the ID (object) the Action animates, when known: on 4.4+ it picks the slot."""
from . import compat


def new_action(name, id_type='OBJECT'):
    """A new empty Action meant for IDs of `id_type` (an object by default)."""
    return compat.new_action(name, id_type)


def curves(action, owner=None):
    """The F-curves of an Action (a list)."""
    return compat.action_fcurves(action, owner)


def groups(action, owner=None):
    """The Action's channel groups (a list)."""
    return compat.fcurve_groups(action, owner)


def find_fcurve(action, data_path, index=0, owner=None):
    return compat.find_fcurve(action, data_path, index, owner)


def new_fcurve(action, data_path, index=0, group="", owner=None):
    """A new F-curve (the channel must not exist yet), in the channel group `group`."""
    if compat.find_fcurve(action, data_path, index, owner) is not None:
        raise RuntimeError(f"F-curve {data_path}[{index}] already exists in action {action.name}")
    return compat.ensure_fcurve(action, data_path, index, group or None, owner)


def ensure_fcurve(action, data_path, index=0, group="", owner=None):
    return compat.ensure_fcurve(action, data_path, index, group or None, owner)


def remove_fcurve(action, fcurve):
    compat.remove_fcurve(action, fcurve)


def assign_action(obj, action):
    """Make `action` (or None) the active Action of `obj`, playing the slot meant for it."""
    return compat.assign_action(obj, action)


def action_id_type(action):
    return compat.action_id_type(action)
