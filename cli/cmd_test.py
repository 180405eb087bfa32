"""`./reenact test`: ctest, pytest and every blender_tests/ file, then one closing line
`N passed, N failed[, N skipped]`; non-zero exit on any failure."""
import glob
import json
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

from cli.common import BUILD_DIR, ROOT, SYSTEM_PYTHON, blender_command, blender_env, ensure_built, log

STAGES = ("ctest", "pytest", "blender")


def add_parser(sub):
    p = sub.add_parser("test", help="run all tests (native, Python, Blender, GUI)",
                       description="Builds what is stale, then runs ctest, pytest (addon/tests) and "
                                   "each blender_tests/ file headless (gui_*.py under Xvfb).")
    p.add_argument("--only", choices=STAGES, action="append", help="run only this stage (repeatable)")
    p.add_argument("-k", dest="pattern", help="only blender test files / pytest tests matching this")
    p.add_argument("--timeout", type=int, default=900, help="seconds per Blender test file")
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


def run_blender_tests(tally, pattern, timeout):
    log("== blender_tests")
    files = sorted(glob.glob(os.path.join(ROOT, "blender_tests", "test_*.py")) +
                   glob.glob(os.path.join(ROOT, "blender_tests", "gui_*.py")))
    if pattern:
        files = [f for f in files if pattern in os.path.basename(f)]
    for path in files:
        name = os.path.basename(path)
        gui = name.startswith("gui_")
        fd, result = tempfile.mkstemp(prefix="reenact-test-", suffix=".json")
        os.close(fd)
        os.remove(result)
        t0 = time.monotonic()
        try:
            proc = subprocess.run(blender_command(path, gui=gui),
                                  env=blender_env({"REENACT_TEST_RESULT": result}),
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  timeout=timeout)
            rc, output = proc.returncode, proc.stdout
        except subprocess.TimeoutExpired as exc:
            rc, output = -1, (exc.stdout or b"").decode(errors="replace") + f"\nTIMEOUT after {timeout}s"
        dt = time.monotonic() - t0
        if os.path.exists(result):
            with open(result) as f:
                r = json.load(f)
            os.remove(result)
            tally.add(r["passed"], r["failed"], r["skipped"], [f"{name}:{n}" for n in r["failures"]])
            ok = r["failed"] == 0 and rc == 0
            if rc != 0 and r["failed"] == 0:
                tally.add(failed=1, failures=[f"{name} (exit {rc})"])
            log(f"   {name}: {r['passed']} passed, {r['failed']} failed, {r['skipped']} skipped ({dt:.0f}s)")
        else:
            ok = False
            tally.add(failed=1, failures=[f"{name} (no result; exit {rc})"])
            log(f"   {name}: did not report a result (exit {rc}, {dt:.0f}s)")
        if not ok:
            sys.stderr.write("".join(output.splitlines(keepends=True)[-80:]))


def run(args):
    ensure_built()
    stages = args.only or STAGES
    tally = Tally()
    if "ctest" in stages:
        run_ctest(tally)
    if "pytest" in stages:
        run_pytest(tally, args.pattern)
    if "blender" in stages:
        run_blender_tests(tally, args.pattern, args.timeout)
    for f in tally.failures:
        print(f"FAILED {f}")
    line = f"{tally.passed} passed, {tally.failed} failed"
    if tally.skipped:
        line += f", {tally.skipped} skipped"
    print(line)
    return 1 if tally.failed or tally.passed == 0 else 0
