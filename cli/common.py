"""Paths, the build step and Blender invocation shared by the subcommands."""
import os
import shutil
import subprocess
import sys
import time
import fcntl

ROOT = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
ADDON_DIR = os.path.join(ROOT, "addon", "reenact")
BUILD_DIR = os.path.join(ROOT, "build")
OUT_DIR = os.path.join(ROOT, "out")
SHARED_DIR = os.path.normpath(os.path.join(ROOT, "..", "shared"))
BLENDER = os.environ.get("REENACT_BLENDER", "blender")
SYSTEM_PYTHON = "/usr/bin/python3"


# A user-facing failure: printed as one line, exit code 1, no traceback (the add-on's one type).
from reenact.core.errors import ReenactError  # noqa: E402,F401


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def ensure_built(quiet=False, target=None):
    """Configure once, then let CMake rebuild whatever is stale (a no-op when nothing is);
    `target` builds only that one (the demo needs the Python module, not the C++ tests).
    Serialised by a lock file so two commands never build into the same tree at once."""

    os.makedirs(BUILD_DIR, exist_ok=True)
    with open(os.path.join(BUILD_DIR, ".build.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        _ensure_built_locked(quiet, target)


def _ensure_built_locked(quiet, target=None):
    if not os.path.exists(os.path.join(BUILD_DIR, "CMakeCache.txt")):
        log("reenact: configuring the native build in build/ ...")
        cmd = ["cmake", "-S", ROOT, "-B", BUILD_DIR, "-DCMAKE_BUILD_TYPE=Release",
               f"-DREENACT_BLENDER={BLENDER}"]
        _run_quiet(cmd, "cmake configure")
    if not quiet:
        log("reenact: building native core (incremental) ...")
    _run_quiet(["cmake", "--build", BUILD_DIR, "-j", str(min(2, os.cpu_count() or 1))]
               + (["--target", target] if target else []), "native build")
    _stamp_native()


def _stamp_native():
    """addon/reenact/_native.build.json: when and from which commit the module was built (the
    add-on's native.describe() says it), rewritten only when the module file changed."""
    import glob
    import json

    for so in glob.glob(os.path.join(ADDON_DIR, "_native.*.so")):
        stamp = os.path.join(ADDON_DIR, "_native.build.json")
        mtime = int(os.path.getmtime(so))
        try:
            with open(stamp) as f:
                if json.load(f).get("mtime") == mtime:
                    return
        except (OSError, ValueError):
            pass
        git = lambda *a: subprocess.run(["git", "-C", ROOT, *a], stdout=subprocess.PIPE,
                                        stderr=subprocess.DEVNULL, text=True).stdout.strip()
        commit = git("rev-parse", "--short", "HEAD") or "no git"
        if git("status", "--porcelain", "--untracked-files=no", "--", "native", "CMakeLists.txt"):
            commit += " + uncommitted native changes"
        import hashlib

        with open(so, "rb") as f:
            sha = hashlib.sha256(f.read()).hexdigest()
        data = {"mtime": mtime, "sha256": sha, "file": os.path.basename(so), "commit": f"commit {commit}",
                "built": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(mtime))}
        from reenact.core.fileio import atomic_write

        with atomic_write(stamp) as f:
            json.dump(data, f)


def _run_quiet(cmd, what):
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout[-8000:])
        raise ReenactError(f"{what} failed (exit {proc.returncode}); output above")


def blender_user_scripts():
    """A scripts folder holding only our add-on, so headless runs never touch the user's config."""
    scripts = os.path.join(BUILD_DIR, "blender_scripts")
    addons = os.path.join(scripts, "addons")
    os.makedirs(addons, exist_ok=True)
    link = os.path.join(addons, "reenact")
    if not os.path.islink(link) or os.readlink(link) != ADDON_DIR:
        if os.path.lexists(link):
            os.remove(link)
        os.symlink(ADDON_DIR, link)
    return scripts


def blender_env(extra=None):
    env = dict(os.environ)
    env["BLENDER_USER_SCRIPTS"] = blender_user_scripts()
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.setdefault("REENACT_ROOT", ROOT)
    # the job scripts and tests Blender runs import jobs/, demo/, bench/ from the repository;
    # the add-on itself comes from the scripts folder above (Debian's Blender reads PYTHONPATH)
    env["PYTHONPATH"] = ROOT + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    if extra:
        env.update(extra)
    return env


# `--blender` names: Debian's Blender, or PyPI's bpy in a project venv (requirements/<venv>.txt)
BPY_VENVS = {"4.5": "bpy-4.5", "5": "bpy-5.0", "5.0": "bpy-5.0"}


def blender_for(name):
    """The REENACT_BLENDER value for a `--blender` name: 'system' -> the blender binary, '4.5' /
    '5' -> the venv's python (the venv made first if missing, by requirements/ensure_venv.sh)."""
    if name == "system":
        return os.environ.get("REENACT_SYSTEM_BLENDER", "blender")
    if name not in BPY_VENVS:
        raise ReenactError(f"--blender {name}: expected one of system, {', '.join(BPY_VENVS)}")
    proc = subprocess.run([os.path.join(ROOT, "requirements", "ensure_venv.sh"), BPY_VENVS[name]],
                          stdout=subprocess.PIPE, text=True)
    if proc.returncode != 0:
        raise ReenactError(f"--blender {name}: could not make .venv/{BPY_VENVS[name]} (see above)")
    return proc.stdout.strip().splitlines()[-1]


def is_bpy_module(blender):
    """A venv python running Blender as a module, rather than a Blender binary."""
    return os.path.basename(blender).startswith("python")


def blender_command(script, script_args=(), gui=False, factory=True, blender=None):
    blender = blender or os.environ.get("REENACT_BLENDER", BLENDER)
    if shutil.which(blender) is None and not os.path.exists(blender):
        raise ReenactError(f"Blender not found ('{blender}'); install Debian's 'blender' or set REENACT_BLENDER")
    if is_bpy_module(blender):  # bpy: no GUI, no command line of Blender's own
        if gui:
            raise ReenactError(f"{script}: needs Blender's GUI; Blender as a Python module ({blender}) has none")
        return [blender, os.path.join(ROOT, "jobs", "bpy_module.py"), script, "--", *script_args]
    cmd = [blender]
    if not gui:
        cmd.append("-b")
    if factory:
        cmd.append("--factory-startup")
    cmd += ["--addons", "reenact", "--python-exit-code", "1", "--python", script]
    if script_args:
        cmd += ["--", *script_args]
    if gui:
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24"] + cmd
    return cmd


def run_blender(script, script_args=(), gui=False, env=None, echo_prefix="reenact:"):
    """Run a Blender script headless, passing through lines our scripts print (progress, errors)
    and hiding Blender's own chatter. Returns the exit code."""
    cmd = blender_command(script, script_args, gui=gui)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=blender_env(env), bufsize=1)
    tail = []
    for line in proc.stdout:
        tail = (tail + [line])[-60:]
        if line.startswith(echo_prefix) or os.environ.get("REENACT_VERBOSE"):
            sys.stderr.write(line)
    rc = proc.wait()
    if rc != 0 and os.environ.get("REENACT_DEBUG"):
        sys.stderr.write("".join(tail))
    return rc, "".join(tail)


class Stopwatch:
    def __init__(self):
        self.stages = []
        self._t = time.monotonic()

    def lap(self, name):
        now = time.monotonic()
        self.stages.append((name, now - self._t))
        self._t = now


def detector_python(quiet=False):
    """The detector venv's python (.venv/detect), made from requirements/detect.txt when missing
    or stale (requirements/ensure_venv.sh: pinned versions, pip only into that venv)."""
    script = os.path.join(ROOT, "requirements", "ensure_venv.sh")
    proc = subprocess.run(["bash", script, "detect"], stdout=subprocess.PIPE, stderr=None if not quiet
                          else subprocess.PIPE, text=True)
    if proc.returncode != 0:
        lines = [l for l in (proc.stderr or "").splitlines() if l.startswith("reenact: error:")]
        raise ReenactError(lines[-1][len("reenact: error:"):].strip() if lines else
                           f"{script} detect failed (exit {proc.returncode})")
    return proc.stdout.strip().splitlines()[-1]


def parse_roi(text):
    """'x,y,w,h' (pixels) -> a tuple of 4 ints, for --roi."""
    try:
        x, y, w, h = (int(round(float(v))) for v in text.split(","))
    except ValueError:
        raise ReenactError(f"--roi {text}: expected x,y,w,h in pixels, e.g. 100,40,120,300") from None
    if w <= 0 or h <= 0 or x < 0 or y < 0:
        raise ReenactError(f"--roi {text}: expected x, y >= 0 and a positive width and height")
    return x, y, w, h


def run_detection(video, out, frame_range=None, roi=None, every=1, label="detect"):
    """core.keypoints.run_detector with a progress line per ~10 % on stderr (a \\r line on a
    terminal); returns the keypoints dict ("cached" tells whether it ran). Ctrl-C kills the
    worker and writes nothing."""
    from reenact.core import keypoints as K
    python = detector_python()
    tty = sys.stderr.isatty()
    step = [0]

    def progress(done, total):
        pct = 100 * done // max(1, total)
        if tty:
            sys.stderr.write(f"\rreenact: {label} frame {done}/{total} ({pct}%)")
            sys.stderr.flush()
            if done >= total:
                sys.stderr.write("\n")
        elif pct >= step[0] or done >= total:
            log(f"reenact: {label} frame {done}/{total} ({pct}%)")
            step[0] = (pct // 10 + 1) * 10

    try:
        data = K.run_detector(video, out, frame_range=frame_range, roi=roi, python=python,
                              progress=progress, every=every)
    except BaseException:
        if tty and step[0]:
            sys.stderr.write("\n")
        raise
    return data
