#!/usr/bin/env bash
# The artist's-eye check: the real Blender 4.3 window (Debian trixie root, under Xvfb)
# installs the extension zip, imports the sample with Import Scan, presses Rig Scan, opens
# the sidebar on the Skelex tab with the part colours and the armature shown, and the
# screen is saved to out/ui/skelex_ui.png (ImageMagick's `import -window root`).
#
#   bash scripts/ui_screenshot.sh [ZIP] [SCAN]     # default: builds the linux zip; the sample
#
# Needs root (the trixie root, scripts/trixie_root.sh, is made on first use).
set -euo pipefail
REPO=$(cd "$(dirname "$0")/.." && pwd)
cd "$REPO"
OUT=$REPO/out/ui
mkdir -p "$OUT"
bash scripts/trixie_root.sh >/dev/null
ZIP=${1:-}
SCAN=$(realpath "${2:-samples/sample_body.ply}")
if [ -z "$ZIP" ]; then
  bash scripts/setup.sh
  .venv/bin/python scripts/build_extension.py --platforms linux-x64 --out "$OUT/dist" \
    --build-dir "$OUT/extension" >"$OUT/build.log" 2>&1 || { tail -20 "$OUT/build.log"; exit 1; }
  ZIP=$(ls "$OUT"/dist/skelex-*-linux_x64.zip)
fi
ZIP=$(realpath "$ZIP")
WORK=$(mktemp -d /tmp/skelex-ui-XXXXXX)
PNG=$OUT/skelex_ui.png
rm -f "$PNG"
t0=$(date +%s)
# a fresh user folder whose preferences only turn the splash off (a first start would show
# Quick Setup over the view); the window then starts from those preferences
bash scripts/trixie_root.sh run env BLENDER_USER_RESOURCES="$WORK/user" blender -b --factory-startup \
  --python-expr "import bpy; bpy.context.preferences.view.show_splash = False; bpy.ops.wm.save_userpref()" \
  >"$WORK/prefs.log" 2>&1
bash scripts/trixie_root.sh run env BLENDER_USER_RESOURCES="$WORK/user" \
  xvfb-run -a -s "-screen 0 1920x1080x24" /bin/sh -c '
    W=$1; blender --window-geometry 0 0 1920 1080 \
      --python scripts/ui_session.py -- "$2" "$3" "$W/ready" "$W/done" >"$W/blender.log" 2>&1 &
    pid=$!
    while [ ! -f "$W/ready" ] && kill -0 $pid 2>/dev/null; do sleep 1; done
    grep -q "^OK" "$W/ready" 2>/dev/null && import -window root "$4"
    touch "$W/done"
    wait $pid' _ "$WORK" "$ZIP" "$SCAN" "$PNG" || true
cp "$WORK/blender.log" "$OUT/blender.log"
echo "ui_screenshot: $(cat "$WORK/ready" 2>/dev/null || echo 'ERROR Blender ended without a result') ($(( $(date +%s) - t0 )) s)"
rm -rf "$WORK"
if [ ! -s "$PNG" ]; then
  echo "ui_screenshot: no screenshot; Blender's log: $OUT/blender.log" >&2
  tail -20 "$OUT/blender.log" >&2
  exit 1
fi
echo "ui_screenshot: $PNG"
