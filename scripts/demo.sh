#!/usr/bin/env bash
# Set up the venv (if needed) and rig the bundled sample body into out/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python scripts/demo.py "$@"
