"""The action database (seed §5.1): a library `.blend` of actions marked as assets.

The tracking workflow calls `save_action(action, library_path, metadata)`; schedules and the
library panel read with `list_actions`, `load_actions`. Every write rebuilds the library in a
temporary file and renames it over the old one (core/library.py), so a failure at any point
leaves the previous library as it was; a name the library holds already gets a new version name.
"""
from dataclasses import dataclass, field
import json
import os

import bpy

from ..core.library import (LibraryError, LibraryLock, check_writable, commit_temp, discard_temp,
                           next_version_name, temp_path_for)
from . import prefs

META_KEY = "reenact"            # action[META_KEY]: the metadata dict
SOURCE_KEY = "reenact_library"  # set on actions loaded from a library: "path::name"
DEFAULT_NAME = "reenact_actions.blend"

__all__ = ("LibraryError", "ActionInfo", "resolve_path", "library_names", "list_actions",
           "save_action", "load_actions", "rename_action")


@dataclass
class ActionInfo:
    name: str
    tags: list = field(default_factory=list)
    description: str = ""
    metadata: dict = field(default_factory=dict)
    frame_range: tuple = (0.0, 0.0)


def resolve_path(path=None, context=None):
    """The library file: `path`, else the preferences' library path, else
    `reenact_actions.blend` beside the current .blend (per project)."""
    if path:
        return os.path.abspath(bpy.path.abspath(path))

    p = prefs.get(context)
    if p is not None and p.library_path:
        return os.path.abspath(bpy.path.abspath(p.library_path))
    if bpy.data.filepath:
        return os.path.join(os.path.dirname(bpy.data.filepath), DEFAULT_NAME)
    raise LibraryError("no action library set: choose one in the add-on preferences "
                       "(Action Library) or save the .blend first")


def _readable(path):
    if not os.path.exists(path):
        raise LibraryError(f"{path}: action library not found")
    if os.path.isdir(path):
        raise LibraryError(f"{path}: is a folder, not a library .blend")


def library_names(path):
    """Names of the actions in the library (nothing is loaded into the session)."""
    _readable(path)
    try:
        with bpy.data.libraries.load(path, link=False) as (src, _dst):
            return list(src.actions)
    except OSError as exc:
        raise LibraryError(f"{path}: not a readable .blend library ({exc})") from None


def _append_all(path, names):
    """Append `names` from the library; returns datablocks in the same order."""
    if not names:
        return []
    with bpy.data.libraries.load(path, link=False) as (_src, dst):
        dst.actions = list(names)
    return list(dst.actions)


def _info(name, action):
    meta = action.get(META_KEY)
    meta = meta.to_dict() if hasattr(meta, "to_dict") else {}
    asset = action.asset_data
    return ActionInfo(name=name,
                      tags=[t.name for t in asset.tags] if asset else [],
                      description=asset.description if asset else "",
                      metadata=meta,
                      frame_range=tuple(action.frame_range))


def list_actions(path):
    """ActionInfo for each library action (loaded briefly, then removed from the session)."""
    names = library_names(path)
    blocks = _append_all(path, names)
    try:
        return [_info(n, a) for n, a in zip(names, blocks)]
    finally:
        for a in blocks:
            bpy.data.actions.remove(a)


def _idprop_safe(value):
    """Metadata as ID properties accept it: dicts, strings, numbers, homogeneous number lists."""
    if isinstance(value, dict):
        return {str(k): _idprop_safe(v) for k, v in value.items() if v is not None}
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return [float(v) for v in value] if any(isinstance(v, float) for v in value) else list(value)
        if value and all(isinstance(v, str) for v in value):
            return json.dumps(list(value))
        return json.dumps(value, default=str)
    return str(value)


def _write_blend(tmp, blocks):
    """The one call that writes library bytes (kept apart so a fault can be injected in tests)."""
    bpy.data.libraries.write(tmp, set(blocks), fake_user=True, compress=True)


class _Rewrite:
    """Load a library's actions into the session under their own names (local actions of the
    same names step aside meanwhile), let the caller change the set, write it atomically, and
    always put the session back as it was."""

    def __init__(self, path, reserve=()):
        self.path = path
        self.reserve = set(reserve)
        self.lock = LibraryLock(path)
        self.names = []
        self.blocks = []
        self.extra = []
        self._renamed = []

    def __enter__(self):
        check_writable(self.path)
        self.lock.__enter__()
        try:
            self.names = library_names(self.path) if os.path.exists(self.path) else []
            clash = set(self.names) | self.reserve
            for i, a in enumerate(list(bpy.data.actions)):
                if a.name in clash and a.library is None:
                    self._renamed.append((a, a.name))
                    a.name = f"__reenact_aside_{i}"
            self.blocks = _append_all(self.path, self.names)
            for n, a in zip(self.names, self.blocks):
                if a.name != n:
                    raise LibraryError(f"{self.path}: could not load action '{n}' under its name")
        except BaseException:
            self._restore()
            self.lock.__exit__(None, None, None)
            raise
        return self

    def write(self):
        tmp = temp_path_for(self.path)
        discard_temp(tmp)
        try:
            _write_blend(tmp, self.blocks + self.extra)
        except (OSError, RuntimeError) as exc:
            discard_temp(tmp)
            raise LibraryError(f"{self.path}: writing the library failed ({exc}); "
                               f"the previous library is intact") from None
        except BaseException:
            discard_temp(tmp)
            raise
        # Blender does not report a write that ran out of space: read the new file back and
        # check it holds every action before it may replace the old library.
        wanted = {blk.name for blk in self.blocks + self.extra}
        try:
            with bpy.data.libraries.load(tmp, link=False) as (src, _dst):
                written = set(src.actions)
        except (OSError, RuntimeError):
            written = set()
        if not wanted <= written:
            discard_temp(tmp)
            raise LibraryError(f"{self.path}: writing the library failed (the new file is incomplete: "
                               f"disk full?); the previous library is intact")
        commit_temp(tmp, self.path)

    def _restore(self):
        for a in self.blocks + self.extra:
            try:
                bpy.data.actions.remove(a)
            except (ReferenceError, RuntimeError):
                pass
        self.blocks, self.extra = [], []
        for a, name in reversed(self._renamed):
            a.name = name
        self._renamed = []

    def __exit__(self, *exc):
        try:
            self._restore()
        finally:
            self.lock.__exit__(None, None, None)
        return False


def save_action(action, library_path=None, metadata=None, tags=(), name=None, description=""):
    """Store a copy of `action` in the library as an asset; returns the name it was stored under
    (`name` or the action's name, or its next version when the library has that name)."""
    if action is None or not isinstance(action, bpy.types.Action):
        raise LibraryError("save_action needs a bpy.types.Action")
    path = resolve_path(library_path)
    wanted = name or action.name
    if os.path.exists(path):
        stored = next_version_name(wanted, library_names(path))
    else:
        stored = wanted
    with _Rewrite(path, reserve={stored}) as rw:
        copy = action.copy()
        rw.extra.append(copy)
        copy.name = stored
        if copy.name != stored:
            raise LibraryError(f"{path}: cannot store an action named '{stored}'")
        for key in list(copy.keys()):
            if key == SOURCE_KEY:
                del copy[key]
        if metadata:
            copy[META_KEY] = _idprop_safe(dict(metadata))
        copy.use_fake_user = True
        copy.asset_mark()
        for t in tags:
            copy.asset_data.tags.new(str(t), skip_if_exists=True)
        if description:
            copy.asset_data.description = description
        try:
            copy.asset_generate_preview()  # needs a GPU context; headless it is a no-op
        except (RuntimeError, AttributeError):
            pass
        rw.write()
    return stored


def rename_action(library_path, old, new):
    """Rename an action inside the library (the new name must be free: no overwrite)."""
    path = resolve_path(library_path)
    names = library_names(path)
    if old not in names:
        raise LibraryError(f"{path}: no action '{old}' in the library")
    if not new or new in names:
        raise LibraryError(f"{path}: the library already has an action '{new}'; "
                           f"choose another name (nothing was changed)")
    with _Rewrite(path, reserve={new}) as rw:
        block = rw.blocks[rw.names.index(old)]
        block.name = new
        if block.name != new:
            raise LibraryError(f"{path}: cannot name an action '{new}'")
        rw.write()


def load_actions(library_path, names, link=False):
    """Actions `names` from the library into this file (appended, or linked when `link`):
    {name: bpy.types.Action}. An action appended earlier from the same library is reused."""
    path = resolve_path(library_path)
    have = library_names(path)
    missing = [n for n in names if n not in have]
    if missing:
        raise LibraryError(f"{path}: no action {', '.join(repr(m) for m in missing)} in the library")
    result, todo = {}, []
    for n in dict.fromkeys(names):
        tag = f"{path}::{n}"
        found = next((a for a in bpy.data.actions if a.get(SOURCE_KEY) == tag and a.library is None
                      and not link), None)
        if link:
            found = next((a for a in bpy.data.actions if a.library is not None and a.name == n
                          and os.path.abspath(bpy.path.abspath(a.library.filepath)) == path), None)
        if found is not None:
            result[n] = found
        else:
            todo.append(n)
    if todo:
        with bpy.data.libraries.load(path, link=link) as (_src, dst):
            dst.actions = list(todo)
        for n, a in zip(todo, dst.actions):
            if a is None:
                raise LibraryError(f"{path}: could not load action '{n}'")
            if not link:
                a[SOURCE_KEY] = f"{path}::{n}"
                a.use_fake_user = True
            result[n] = a
    return result
