#!/usr/bin/env bash
# ensure_venv.sh NAME: makes (or refreshes) the project venv .venv/NAME from requirements/NAME.txt
# (pinned versions) and prints its python's path. pip goes only here, never into the system
# Python or Blender's. The venv is remade when its requirements file changes (stamp = sha256).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
name="${1:?usage: ensure_venv.sh NAME}"
req="$here/requirements/$name.txt"
venv="$here/.venv/$name"
[ -f "$req" ] || { echo "reenact: error: $req: no such requirements file" >&2; exit 2; }
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ -x "$venv/bin/python" ] && [ "$(cat "$venv/.stamp" 2>/dev/null)" = "$want" ]; then
  echo "$venv/bin/python"; exit 0
fi
# The wheels we pin (bpy 4.5/5.0, mediapipe) are built for CPython 3.11: find one with venv.
py=""
for cand in /usr/bin/python3.11 "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.11*/bin/python3.11; do
  [ -x "$cand" ] || continue
  if "$cand" -c "import ensurepip, venv" 2>/dev/null; then py="$cand"; break; fi
done
[ -n "$py" ] || { echo "reenact: error: $req: needs CPython 3.11 with venv (apt-get install python3.11-venv)" >&2; exit 2; }
echo "reenact: making .venv/$name (pinned in requirements/$name.txt) ..." >&2
rm -rf "$venv"
"$py" -m venv "$venv" >&2
"$venv/bin/python" -m pip install -q --no-input --disable-pip-version-check -r "$req" >&2 \
  || { echo "reenact: error: $req: pip install failed (see above); .venv/$name removed" >&2; rm -rf "$venv"; exit 2; }
echo "$want" > "$venv/.stamp"
echo "$venv/bin/python"
