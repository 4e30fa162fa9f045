#!/usr/bin/env bash
# Set up the venv (if needed) and run the test suite: the bpy-free core tests
# and the Blender-layer tests with the PyPI bpy module.  Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python -m pytest -q -p no:cacheprovider tests "$@"
