"""The README's sentence on when bench/results/speed.json was measured, generated, not typed.

`/usr/bin/python3 bench/speed_note.py` prints it; `--write README.md` puts it between the
`<!-- speed-note -->` markers. The commit and date come from speed.json itself (`bench speed`
writes them) or, for a file written before it did, from git: the last commit that changed the
file. Tracker commits after that one are listed, so a table older than the tracker says so."""
import argparse
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SPEED = os.path.join(ROOT, "bench", "results", "speed.json")
TRACKER = ("native/src", "native/include")
BEGIN, END = "<!-- speed-note -->", "<!-- /speed-note -->"


def git(*args):
    r = subprocess.run(["git", "-C", ROOT, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.exit(f"speed_note: git {' '.join(args)}: {r.stderr.strip()}")
    return r.stdout.strip()


def note(path=SPEED):
    with open(path) as f:
        data = json.load(f)
    commit = data.get("commit")
    if commit:
        when, load = data.get("measured_at", "")[:10], data.get("load_average")
    else:  # written before speed.json recorded its commit
        commit = git("log", "-1", "--format=%H", "--", os.path.relpath(path, ROOT))
        when, load = git("log", "-1", "--format=%cs", commit), None
    later = git("log", "--format=%h", f"{commit}..HEAD", "--", *TRACKER).split()
    text = f"Measured at commit {commit[:7]} ({when}"
    text += f", load average {load[0]:.1f} on {data.get('cpu_count', '?')} cores, so pessimistic)" if load else ")"
    if later:
        text += (f"; the tracker has changed since ({len(later)} commit{'s' if len(later) > 1 else ''} to "
                 f"`{'`, `'.join(TRACKER)}`, latest {later[0]}), so the table is older than the tracker.")
    else:
        text += "; the tracker has not changed since."
    return text


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", metavar="README", help="replace the text between the speed-note markers")
    a = p.parse_args()
    text = note()
    if not a.write:
        print(text)
        return 0
    with open(a.write) as f:
        doc = f.read()
    if doc.count(BEGIN) != 1 or doc.count(END) != 1:
        sys.exit(f"speed_note: {a.write}: expected one {BEGIN} ... {END} pair")
    head, rest = doc.split(BEGIN)
    _, tail = rest.split(END)
    with open(a.write + ".tmp", "w") as f:
        f.write(head + BEGIN + text + END + tail)
    os.replace(a.write + ".tmp", a.write)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
