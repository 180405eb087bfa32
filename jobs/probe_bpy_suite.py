"""Run each blender_tests/test_*.py under one Blender and record what passes (issue 16 probe).

    /usr/bin/python3 jobs/probe_bpy_suite.py --python .venv/bpy-4.5/bin/python [-k PATTERN]
    /usr/bin/python3 jobs/probe_bpy_suite.py --blender blender

Writes out/probe/suite-<label>.json: per file the harness's counts (passed/failed/skipped, the
failing test ids), exit code and seconds; each file's full output beside it in <label>/FILE.log.
PROBE_TESTS=DIR runs the test files of another folder under the root (a scratch copy).
"""
import argparse
import glob
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--python", help="a venv python with PyPI's bpy")
    g.add_argument("--blender", help="a Blender binary (run as blender -b)")
    ap.add_argument("--label", help="name for the output (default: from the venv / 'system')")
    ap.add_argument("-k", dest="pattern", default="")
    ap.add_argument("--timeout", type=int, default=900)
    args = ap.parse_args()
    label = args.label or (os.path.basename(os.path.dirname(os.path.dirname(args.python))) if args.python
                           else "system")
    out_dir = os.path.join(ROOT, "out", "probe", label)
    os.makedirs(out_dir, exist_ok=True)
    summary = os.path.join(ROOT, "out", "probe", f"suite-{label}.json")
    results = json.load(open(summary)) if os.path.exists(summary) else {}  # -k runs add up
    for path in sorted(glob.glob(os.path.join(ROOT, os.environ.get("PROBE_TESTS", "blender_tests"), "test_*.py"))):
        name = os.path.basename(path)
        if args.pattern not in name:
            continue
        result = os.path.join(out_dir, name + ".result.json")
        if os.path.exists(result):
            os.remove(result)
        if args.python:
            cmd = [args.python, path]
        else:
            cmd = [args.blender, "-b", "--factory-startup", "--addons", "reenact",
                   "--python-exit-code", "1", "--python", path]
        env = dict(os.environ, REENACT_TEST_RESULT=result, PYTHONDONTWRITEBYTECODE="1",
                   BLENDER_USER_SCRIPTS=os.path.join(ROOT, "build", "blender_scripts"))
        t0 = time.time()
        try:
            proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  env=env, timeout=args.timeout)
            rc, text = proc.returncode, proc.stdout
        except subprocess.TimeoutExpired as exc:
            rc, text = "timeout", (exc.stdout or b"").decode(errors="replace") if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        with open(os.path.join(out_dir, name + ".log"), "w") as f:
            f.write(text)
        counts = json.load(open(result)) if os.path.exists(result) else None
        results[name] = {"rc": rc, "seconds": round(time.time() - t0, 1), "counts": counts}
        c = counts or {}
        print(f"{label} {name}: rc={rc} passed={c.get('passed')} failed={c.get('failed')} "
              f"skipped={c.get('skipped')}", flush=True)
        with open(summary, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
