"""The one way the add-on and its commands write a file: into a temporary file beside it, renamed
over the target only once complete (os.replace is atomic on one filesystem). A failure (a full
disk, an interrupted render) leaves the previous file as it was and no temporary file behind."""
import contextlib
import os

from .errors import ReenactError


def commit(tmp, path):
    """Flush the finished temporary file `tmp` to disk and rename it over `path`."""
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    try:  # the rename itself on disk (not possible on every filesystem)
        dfd = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def discard(tmp):
    """Remove a temporary file and the one Blender may leave beside it (`tmp@`)."""
    for junk in (tmp, tmp + "@"):
        if os.path.exists(junk):
            os.remove(junk)


def temp_path(path, suffix=""):
    folder, name = os.path.split(os.path.abspath(path))
    return os.path.join(folder, f".{name}.{os.getpid()}.tmp{suffix}")


@contextlib.contextmanager
def atomic_path(path, suffix="", error=ReenactError):
    """Yield a temporary path beside `path` to write by any means (Blender's save, cv2, ffmpeg);
    it replaces `path` when the block ends without error. `suffix` keeps the extension a writer
    needs (".blend", ".png"). An OSError becomes one line naming `path` (as `error`)."""
    tmp = temp_path(path, suffix)
    try:
        yield tmp
        if not os.path.exists(tmp):
            raise error(f"{path}: writing failed (nothing was written); the previous file is unchanged")
        commit(tmp, path)
    except OSError as exc:
        raise error(f"{path}: writing failed ({exc.strerror or exc}); the previous file is unchanged") from None
    finally:
        discard(tmp)


@contextlib.contextmanager
def atomic_write(path, mode="w", encoding="utf-8", error=ReenactError):
    """`with atomic_write(path) as f: f.write(...)`: atomic_path for a file written here."""
    with atomic_path(path, error=error) as tmp:
        with open(tmp, mode, encoding=None if "b" in mode else encoding) as f:
            yield f
