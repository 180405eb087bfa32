"""The action library's file rules, without bpy: version names, the lock, atomic replacement.

A library is one `.blend` holding actions. Writing it never leaves a half-written file: the new
library is written beside the old one under a temporary name, flushed to disk, then renamed over
it (os.replace is atomic on one filesystem). A save under a name the library already holds gets
the next version name (`walk` -> `walk.v2` -> `walk.v3`), never an overwrite.
"""
import errno
import os
import re
import fcntl

from . import fileio
from .errors import ReenactError

_VERSION = re.compile(r"^(?P<base>.*?)\.v(?P<n>\d+)$")


class LibraryError(ReenactError):
    """A library problem in one line that names the file."""


def base_name(name):
    m = _VERSION.match(name)
    return m.group("base") if m else name


def next_version_name(name, existing):
    """`name` if free, else `BASE.vN` with the smallest N >= 2 not in `existing`."""
    existing = set(existing)
    if name not in existing:
        return name
    base = base_name(name)
    n = 2
    while f"{base}.v{n}" in existing:
        n += 1
    return f"{base}.v{n}"


def check_writable(path):
    """Raise LibraryError unless `path` (a library .blend, existing or not) can be replaced."""
    folder = os.path.dirname(os.path.abspath(path)) or "."
    if not os.path.isdir(folder):
        raise LibraryError(f"{path}: the library's folder does not exist")
    if os.path.exists(path):
        if os.path.isdir(path):
            raise LibraryError(f"{path}: is a folder, not a library .blend")
        # Mode bits, not os.access: root may write anything, but a read-only library is the
        # artist's way of saying "do not touch".
        if not os.stat(path).st_mode & 0o222 or not os.access(path, os.W_OK):
            raise LibraryError(f"{path}: the library is read-only; nothing was changed")
    if not os.stat(folder).st_mode & 0o222 or not os.access(folder, os.W_OK):
        raise LibraryError(f"{path}: the library's folder is read-only; nothing was changed")


class LibraryLock:
    """An exclusive, non-blocking lock on `.<library>.lock` beside it, so two Blender sessions
    never write the same library at once; the second one gets a clear 'locked' error instead of
    waiting. (The empty lock file stays: removing it would race with a second writer.)"""

    def __init__(self, path):
        self.path = path
        folder, name = os.path.split(os.path.abspath(path))
        self.lock_path = os.path.join(folder, f".{name}.lock")
        self._fd = None

    def __enter__(self):
        try:
            self._fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise LibraryError(f"{self.path}: cannot create the lock file ({exc.strerror}); "
                               f"nothing was changed") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(self._fd)
            self._fd = None
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise LibraryError(f"{self.path}: the library is locked by another session "
                                   f"({self.lock_path}); nothing was changed") from None
            raise
        return self

    def __exit__(self, *exc):
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None
        return False


def temp_path_for(path):
    return fileio.temp_path(path, ".blend")


def commit_temp(tmp, path):
    """Flush `tmp` to disk and rename it over `path` (core.fileio); on failure remove `tmp`,
    keep `path`. The caller has read the new file back first (a full disk truncates silently)."""
    try:
        if not os.path.exists(tmp) or os.path.getsize(tmp) == 0:
            raise LibraryError(f"{path}: writing the new library failed (empty temporary file); "
                               f"the previous library is intact")
        fileio.commit(tmp, path)
    except BaseException:
        discard_temp(tmp)
        raise


def discard_temp(tmp):
    fileio.discard(tmp)
