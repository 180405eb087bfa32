"""Find the compiled core (reenact._native) once and say plainly when it is missing.

The add-on registers without it, so the panels can tell the artist what to run; anything that
needs it calls `require()` and gets a NativeMissing error with the fixing command.
"""
import os
import sys

FIX_COMMAND = "./reenact build   (in the reenact source folder; or ./reenact install-addon)"

_module = None
_error = None


class NativeMissing(RuntimeError):
    pass


def _load():
    global _module, _error
    if _module is not None or _error is not None:
        return
    # OpenCV falls back to GStreamer for a file FFmpeg declines; on a corrupt clip GStreamer
    # prints screens of CRITICAL lines that would bury our one-line error naming the file.
    # OpenCV's and FFmpeg's own log lines (a backend probing a bad file: "moov atom not
    # found") likewise; --debug keeps them.
    os.environ.setdefault("OPENCV_VIDEOIO_PRIORITY_GSTREAMER", "0")
    if not os.environ.get("REENACT_DEBUG"):
        os.environ.setdefault("OPENCV_LOG_LEVEL", "SILENT")
        os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET
    try:
        from . import _native  # noqa: WPS433 (the one place it is imported)

        _module = _native
    except ImportError as exc:
        here = os.path.dirname(__file__)
        built = [f for f in os.listdir(here) if f.startswith("_native")]
        want = f"{sys.version_info.major}.{sys.version_info.minor}"
        if built:
            _error = (f"reenact native module {built[0]} does not load in this Python {want} "
                      f"({exc}); rebuild it with: {FIX_COMMAND}")
        else:
            _error = f"reenact native module is not built; build it with: {FIX_COMMAND}"


def available():
    _load()
    return _module is not None


def status():
    """One line for panels and the console."""
    _load()
    if _module is not None:
        return _module.build_info()
    return _error


def _sha256(path):
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def describe():
    """Which native module the add-on loaded: its file, Python ABI, when and from which commit it
    was built (_native.build.json beside it, written by `./reenact build`), and its libraries."""
    _load()
    if _module is None:
        return _error
    path = _module.__file__
    abi = os.path.basename(path).split(".")[1] if os.path.basename(path).count(".") >= 2 else "?"
    built, commit = None, "unknown commit"
    try:
        import json

        with open(os.path.join(os.path.dirname(path), "_native.build.json")) as f:
            stamp = json.load(f)
        if stamp.get("sha256") == _sha256(path):  # the stamp is of this very file (an unzipped copy too)
            built, commit = stamp["built"], stamp["commit"]
    except (OSError, ValueError, KeyError):
        pass
    if built is None:
        import time

        built = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(os.path.getmtime(path)))
    return (f"{_module.build_info()}; {path} (Python ABI {abi}, in Python "
            f"{sys.version_info.major}.{sys.version_info.minor}; built {built}, {commit})")


def require():
    _load()
    if _module is None:
        raise NativeMissing(_error)
    return _module


def report_status_to_console():
    _load()
    if _module is None:
        print(f"reenact: {_error}", file=sys.stderr)
    else:
        # stdout, and not "reenact:"-prefixed: the CLI passes those lines on, and its failures
        # must stay one line; Blender's console (and --debug) shows it
        print(f"Reenact native module loaded: {describe()}", flush=True)
