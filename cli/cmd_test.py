"""`./reenact test`: ctest, pytest and every blender_tests/ file, then one closing line
`N passed, N failed[, N skipped]`; non-zero exit on any failure."""
import glob
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import xml.etree.ElementTree as ET

from cli.common import (BUILD_DIR, ROOT, SYSTEM_PYTHON, blender_command, blender_env, blender_for,
                        ensure_built, is_bpy_module, log)

STAGES = ("ctest", "pytest", "blender")
BLENDERS = ("system", "4.5", "5")


def add_parser(sub):
    p = sub.add_parser("test", help="run all tests (native, Python, Blender, GUI)",
                       description="Builds what is stale, then runs ctest, pytest (addon/tests) and "
                                   "each blender_tests/ file under each Blender (system: headless, gui_*.py under "
                                   "Xvfb; bpy 4.5 and 5.0: headless), two files at once.")
    p.add_argument("--only", choices=STAGES, action="append", help="run only this stage (repeatable)")
    p.add_argument("-k", dest="pattern", help="only blender test files / pytest tests matching this")
    p.add_argument("--timeout", type=int, default=900, help="seconds per Blender test file")
    p.add_argument("--blender", action="append", choices=BLENDERS,
                   help="run the Blender tests under this Blender only (repeatable; default: all): "
                        "system = Debian's blender (headless + GUI under Xvfb), 4.5 / 5 = PyPI's bpy "
                        "in .venv/bpy-4.5 / .venv/bpy-5.0 (made if missing; headless files only)")
    return p


class Tally:
    def __init__(self):
        self.passed = self.failed = self.skipped = 0
        self.failures = []

    def add(self, passed=0, failed=0, skipped=0, failures=()):
        self.passed += passed
        self.failed += failed
        self.skipped += skipped
        self.failures += list(failures)


def _junit_counts(path, tally, prefix):
    root = ET.parse(path).getroot()
    for case in root.iter("testcase"):
        name = f"{prefix}{case.get('classname', '')}.{case.get('name')}"
        if case.find("failure") is not None or case.find("error") is not None:
            tally.add(failed=1, failures=[name])
        elif case.find("skipped") is not None or case.get("status") in ("notrun", "disabled"):
            tally.add(skipped=1)
        else:
            tally.add(passed=1)


def run_ctest(tally):
    log("== ctest")
    xml = os.path.join(BUILD_DIR, "ctest-results.xml")
    if os.path.exists(xml):
        os.remove(xml)
    proc = subprocess.run(["ctest", "--test-dir", BUILD_DIR, "--output-on-failure", "-j", "2",
                           "--output-junit", xml], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True)
    lines = proc.stdout.splitlines()
    sys.stderr.write("\n".join(l for l in lines if "tests passed" in l or "Failed" in l or "***" in l) + "\n")
    if os.path.exists(xml):
        _junit_counts(xml, tally, "ctest:")
    if proc.returncode != 0 and not os.path.exists(xml):
        sys.stderr.write(proc.stdout[-4000:])
        tally.add(failed=1, failures=["ctest (did not run)"])


def run_pytest(tally, pattern):
    log("== pytest")
    xml = os.path.join(BUILD_DIR, "pytest-results.xml")
    cmd = [SYSTEM_PYTHON, "-m", "pytest", os.path.join(ROOT, "addon", "tests"), "-q",
           "-p", "no:cacheprovider", f"--junitxml={xml}"]
    if pattern:
        cmd += ["-k", pattern]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join((os.path.join(ROOT, "addon"), ROOT)), PYTHONDONTWRITEBYTECODE="1")
    proc = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = proc.stdout.strip().splitlines()
    if proc.returncode not in (0, 1, 5):  # 5: nothing collected
        sys.stderr.write("\n".join(out[-40:]) + "\n")
        tally.add(failed=1, failures=["pytest (did not run)"])
        return
    if proc.returncode == 1:
        sys.stderr.write("\n".join(out[-60:]) + "\n")
    elif out:
        sys.stderr.write(out[-1] + "\n")
    if os.path.exists(xml):
        _junit_counts(xml, tally, "pytest:")


def _one_file(path, label, blender, timeout):
    """Run one test file under one Blender; (counts dict or None, rc, output, seconds)."""
    name = os.path.basename(path)
    fd, result = tempfile.mkstemp(prefix="reenact-test-", suffix=".json")
    os.close(fd)
    os.remove(result)
    t0 = time.monotonic()
    env = {"REENACT_TEST_RESULT": result}
    if is_bpy_module(blender):
        env["REENACT_BLENDER"] = blender  # `./reenact` run by a test uses the same Blender
    try:
        proc = subprocess.run(blender_command(path, gui=name.startswith("gui_"), blender=blender)
                              if not is_bpy_module(blender) else [blender, path],
                              env=blender_env(env), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, timeout=timeout)
        rc, output = proc.returncode, proc.stdout
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout or ""
        rc, output = -1, (out.decode(errors="replace") if isinstance(out, bytes) else out) + f"\nTIMEOUT after {timeout}s"
    counts = None
    if os.path.exists(result):
        with open(result) as f:
            counts = json.load(f)
        os.remove(result)
    return counts, rc, output, time.monotonic() - t0


def run_blender_tests(tally, pattern, timeout, blenders):
    """Every blender_tests/ file under each Blender: headless test_*.py everywhere, gui_*.py on
    the system Blender only (bpy has no GUI). Two files run at once, never two of one Blender
    (a Blender's files share its config folder and out/tests/blender-<version>/)."""
    log("== blender_tests (" + ", ".join(blenders) + ")")
    files = sorted(glob.glob(os.path.join(ROOT, "blender_tests", "test_*.py")) +
                   glob.glob(os.path.join(ROOT, "blender_tests", "gui_*.py")))
    if pattern:
        files = [f for f in files if pattern in os.path.basename(f)]
    exe = {label: blender_for(label) for label in blenders}
    queues = {label: [f for f in files if label == "system" or not os.path.basename(f).startswith("gui_")]
              for label in blenders}
    per = {label: Tally() for label in blenders}
    busy, lock = set(), threading.Condition()

    def take():
        with lock:
            while True:
                free = [l for l in blenders if queues[l] and l not in busy]
                if free:  # the Blender with the most files left first: the lanes end together
                    label = max(free, key=lambda l: len(queues[l]))
                    busy.add(label)
                    return label, queues[label].pop(0)
                if not any(queues.values()):
                    return None
                lock.wait()

    def worker():
        while True:
            job = take()
            if job is None:
                return
            label, path = job
            name = os.path.basename(path)
            counts, rc, output, dt = _one_file(path, label, exe[label], timeout)
            with lock:
                t = per[label]
                tag = f"[{label}] {name}"
                if counts is not None:
                    t.add(counts["passed"], counts["failed"], counts["skipped"],
                          [f"{tag}:{n}" for n in counts["failures"]])
                    ok = counts["failed"] == 0 and rc == 0
                    if rc != 0 and counts["failed"] == 0:
                        t.add(failed=1, failures=[f"{tag} (exit {rc})"])
                    log(f"   {tag}: {counts['passed']} passed, {counts['failed']} failed, "
                        f"{counts['skipped']} skipped ({dt:.0f}s)")
                else:
                    ok = False
                    t.add(failed=1, failures=[f"{tag} (no result; exit {rc})"])
                    log(f"   {tag}: did not report a result (exit {rc}, {dt:.0f}s)")
                if not ok:
                    sys.stderr.write("".join(f"[{label}] {l}" for l in output.splitlines(keepends=True)[-80:]))
                busy.discard(label)
                lock.notify_all()

    threads = [threading.Thread(target=worker) for _ in range(min(2, len(blenders)))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for label in blenders:
        t = per[label]
        log(f"   Blender {label}: {t.passed} passed, {t.failed} failed, {t.skipped} skipped")
        tally.add(t.passed, t.failed, t.skipped, t.failures)


def run(args):
    ensure_built()
    stages = args.only or STAGES
    tally = Tally()
    if "ctest" in stages:
        run_ctest(tally)
    if "pytest" in stages:
        run_pytest(tally, args.pattern)
    if "blender" in stages:
        blenders = [b for b in BLENDERS if b in (args.blender or BLENDERS)]
        run_blender_tests(tally, args.pattern, args.timeout, blenders)
    for f in tally.failures:
        print(f"FAILED {f}")
    line = f"{tally.passed} passed, {tally.failed} failed"
    if tally.skipped:
        line += f", {tally.skipped} skipped"
    print(line)
    return 1 if tally.failed or tally.passed == 0 else 0
