#!/usr/bin/env bash
# Create ./.venv (Python 3.11) and install what the command line, the tests and
# the bpy-module Blender tests need.  Idempotent: re-running only tops it up.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-}
if [ -z "$PY" ]; then
  for c in python3.11 python3 python; do
    if command -v "$c" >/dev/null 2>&1 && "$c" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)'; then PY=$c; break; fi
  done
fi
if [ -z "$PY" ]; then
  echo "setup: Python 3.11 is needed (Blender 4.2-5.0 and the bpy module use it); set PYTHON=/path/to/python3.11" >&2
  exit 1
fi
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=.venv/.skelex-requirements
want=$(cat requirements.txt requirements-dev.txt | sha1sum | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -r requirements-dev.txt
  echo "$want" > "$stamp"
fi
