#!/usr/bin/env bash
# A Debian trixie root with the Python 3.13 Blenders: Debian's real `blender` 4.3 binary
# (Python 3.13, Debian's numpy) and a venv with the PyPI bpy 5.3 module.
#
#   bash scripts/trixie_root.sh              # build or top up the root (idempotent)
#   bash scripts/trixie_root.sh run CMD ...  # run CMD inside it (as root, cwd kept if bound)
#   bash scripts/trixie_root.sh path         # print the root's directory
#
# Root directory: $TRIXIE_ROOT, default <repo>/.cache/trixie.  CMD runs through chroot in a
# private mount namespace (unshare) with /proc, /sys, /dev, /dev/shm, /tmp, /work and the
# folder holding the repository bind mounted, so those paths are the same files inside and
# out, wherever the clone is (CI clones elsewhere than /work); the mounts vanish
# when CMD exits.  Inside: /usr/bin/blender (Debian's 4.3), /opt/bpy53/bin/python
# (Python 3.13 venv: bpy 5.3, numpy 2.3.5 and the zip's cp313 pins of scipy, numba,
# fast-simplification, plus trimesh and pytest), /opt/bpy53-bare/bin/python (bpy 5.3 and
# numpy only), /opt/blender-site (the same pins without numpy, for `blender --python-expr
# "import sys; sys.path.append('/opt/blender-site')" --python SCRIPT`), and xvfb-run +
# ImageMagick for the UI screenshot.  Needs root (debootstrap, chroot, mount).
set -euo pipefail
REPO=$(cd "$(dirname "$0")/.." && pwd)
ROOT=${TRIXIE_ROOT:-$REPO/.cache/trixie}
VENV=/opt/bpy53
BARE=/opt/bpy53-bare
SITE=/opt/blender-site
# Apt packages inside the root: the bpy module's X11/GL runtime, Debian's Blender (and
# python3-numpy: the blender package does not depend on it, Blender needs it), and
# Xvfb + ImageMagick for the UI check.
PKGS="libx11-6 libxrender1 libxxf86vm1 libxfixes3 libxi6 libxkbcommon0 libsm6 libgl1 libegl1
      blender python3-numpy xvfb xauth imagemagick"

log() { echo "trixie_root: $*" >&2; }

uniq_words() { echo "$*" | tr ' ' '\n' | awk 'NF && !seen[$0]++' | tr '\n' ' ' | sed 's/ $//'; }

test_reqs() {  # what the tests and scripts need beside the core: requirements.txt's pins, and pytest
  echo "$(grep -E '^(trimesh|matplotlib)==' "$REPO/requirements.txt" | tr '\n' ' ')pytest"
}

mirror() {  # the Debian mirror the host's apt uses (deb822 or one-line sources)
  local m=""
  if [ -f /etc/apt/sources.list.d/debian.sources ]; then
    m=$(awk '/^URIs:/ {print $2; exit}' /etc/apt/sources.list.d/debian.sources)
  fi
  if [ -z "$m" ] && [ -f /etc/apt/sources.list ]; then
    m=$(awk '$1 == "deb" && $0 !~ /security/ {for (i = 2; i <= NF; i++) if ($i ~ /^https?:/) {print $i; exit}}' /etc/apt/sources.list)
  fi
  echo "${m:-http://deb.debian.org/debian}"
}

# Host folders seen at the same path inside the root: /tmp, /work when it exists, and the
# folder holding this repository (so a clone anywhere, with ../shared beside it, works).
host_binds() {
  local d out="/tmp"
  for d in /work "$(dirname "$REPO")"; do
    [ -d "$d" ] || continue
    case "$d" in /) continue ;; esac
    case " $out " in *" $d "*) continue ;; esac
    out="$out $d"
  done
  echo "$out"
}

run_in_root() {  # run "$@" inside the root, cwd kept when it is under a bound folder
  local cwd=/ binds d
  binds=$(host_binds)
  for d in $binds; do
    case "$PWD" in "$d"|"$d"/*) cwd=$PWD ;; esac
  done
  unshare --mount --propagation private /bin/bash -euc '
    R=$1; cwd=$2; binds=$3; shift 3
    mkdir -p "$R/proc" "$R/sys" "$R/dev" "$R/tmp"
    mount --bind "$R" "$R"  # the root a mount point: unshare/mount work inside too
    mount -t proc proc "$R/proc"
    mount --rbind /sys "$R/sys"
    mount --rbind /dev "$R/dev"
    mountpoint -q "$R/dev/shm" || { mkdir -p "$R/dev/shm"; mount -t tmpfs shm "$R/dev/shm"; }
    for d in $binds; do mkdir -p "$R$d"; mount --bind "$d" "$R$d"; done
    exec chroot "$R" /usr/bin/env -i PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
      HOME=/root LANG=C.UTF-8 TERM="${TERM:-dumb}" DEBIAN_FRONTEND=noninteractive \
      SSL_CERT_FILE=/etc/ssl/certs/ca-certificates.crt PIP_CERT=/etc/ssl/certs/ca-certificates.crt \
      PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_DEFAULT_TIMEOUT=180 \
      /bin/sh -c "cd \"\$0\" && exec \"\$@\"" "$cwd" "$@"
  ' _ "$ROOT" "$cwd" "$binds" "$@"
}

ensure_venv() {  # ensure_venv DIR STAMP "REQS": a venv at DIR in the root holding REQS (re-made when REQS change)
  local dir=$1 stamp=$2 reqs=$3 want
  want=$(echo "$reqs" | sha1sum | cut -d' ' -f1)
  if [ "$(cat "$ROOT/$stamp" 2>/dev/null)" != "$want" ]; then
    log "venv $dir in the root: $reqs"
    [ -x "$ROOT$dir/bin/python" ] || run_in_root python3 -m venv "$dir"
    # shellcheck disable=SC2086
    run_in_root "$dir/bin/python" -m pip install -q $reqs
    echo "$want" >"$ROOT/$stamp"
  fi
}

copy_cas() {  # the host's CA bundle (and its local CAs, which survive update-ca-certificates)
  mkdir -p "$ROOT/usr/local/share/ca-certificates" "$ROOT/etc/ssl/certs"
  if compgen -G "/usr/local/share/ca-certificates/*.crt" >/dev/null; then
    cp /usr/local/share/ca-certificates/*.crt "$ROOT/usr/local/share/ca-certificates/"
  fi
  cp /etc/ssl/certs/ca-certificates.crt "$ROOT/etc/ssl/certs/ca-certificates.crt"
}

build() {
  [ "$(id -u)" = 0 ] || { log "needs root (debootstrap, chroot, mount)"; exit 1; }
  if ! command -v debootstrap >/dev/null 2>&1; then
    log "installing debootstrap on the host"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null
  fi
  if [ ! -f "$ROOT/.skelex-base" ]; then
    rm -rf "$ROOT"  # a half-made root from an interrupted run
    mkdir -p "$ROOT"
    local m
    m=$(mirror)
    log "debootstrap trixie into $ROOT from $m (about 3 minutes)"
    debootstrap --variant=minbase --include=python3,python3-venv,python3-pip,ca-certificates \
      trixie "$ROOT" "$m" >"$ROOT.debootstrap.log" 2>&1 || { tail -20 "$ROOT.debootstrap.log" >&2; exit 1; }
    touch "$ROOT/.skelex-base"
  fi
  copy_cas
  cp /etc/resolv.conf "$ROOT/etc/resolv.conf" 2>/dev/null || true
  [ -e "$ROOT/etc/mtab" ] || ln -s /proc/self/mounts "$ROOT/etc/mtab"  # Blender lists mounts
  local want
  want=$(echo $PKGS | sha1sum | cut -d' ' -f1)
  if [ "$(cat "$ROOT/.skelex-apt" 2>/dev/null)" != "$want" ]; then
    log "apt-get install in the root: $(echo $PKGS)"
    run_in_root sh -c "apt-get update -qq && apt-get install -y -qq --no-install-recommends $(echo $PKGS) >/dev/null"
    run_in_root sh -c "update-ca-certificates >/dev/null 2>&1" || true
    run_in_root sh -c "command -v blender >/dev/null && command -v xvfb-run >/dev/null && command -v import >/dev/null"
    copy_cas
    echo "$want" >"$ROOT/.skelex-apt"
  fi
  # the venv: bpy 5.3 and the core's runtime for Python 3.13 (pins from build_extension.py)
  local reqs
  reqs=$(python3 "$REPO/scripts/build_extension.py" --print-requirements 3.13)
  reqs=$(uniq_words "bpy==5.3.* numpy==2.3.5 $reqs $(test_reqs)")
  ensure_venv "$VENV" .skelex-venv "$reqs"
  # a bare bpy 5.3 venv (bpy and numpy only): the zip's install check runs there, so the
  # extension's own cp313 wheels are what it imports
  ensure_venv "$BARE" .skelex-bare "bpy==5.3.* numpy==2.3.5"
  # the real Blender's extra site folder, for the repository's scripts and tests run inside
  # it (rig.py, tests/run_in_blender.py): the same cp313 pins, numpy left to Debian's
  reqs=$(uniq_words "$(python3 "$REPO/scripts/build_extension.py" --print-requirements 3.13) $(test_reqs)")
  want=$(echo "$reqs" | sha1sum | cut -d' ' -f1)
  if [ "$(cat "$ROOT/.skelex-site" 2>/dev/null)" != "$want" ]; then
    log "$SITE in the root (for blender --python): $reqs"
    rm -rf "$ROOT$SITE"
    # shellcheck disable=SC2086
    run_in_root "$VENV/bin/python" -m pip install -q --target "$SITE" $reqs
    rm -rf "$ROOT$SITE"/numpy "$ROOT$SITE"/numpy-*.dist-info "$ROOT$SITE"/numpy.libs "$ROOT$SITE"/bin
    echo "$want" >"$ROOT/.skelex-site"
  fi
  run_in_root "$VENV/bin/python" -c 'import bpy, numpy, numba, scipy; print("trixie_root: bpy", bpy.app.version_string, "numpy", numpy.__version__, "numba", numba.__version__, "scipy", scipy.__version__)' 2>/dev/null | grep trixie_root >&2
  run_in_root blender -b --factory-startup --python-expr "import sys; sys.path.append('$SITE'); import numpy, numba, scipy; print('trixie_root: blender', __import__('bpy').app.version_string, 'python', sys.version.split()[0], 'numpy', numpy.__version__, 'numba', numba.__version__)" 2>/dev/null | grep trixie_root >&2
}

case "${1:-build}" in
  build) build ;;
  run) shift; run_in_root "$@" ;;
  path) echo "$ROOT" ;;
  *) echo "usage: $0 [build | run CMD ... | path]" >&2; exit 2 ;;
esac
