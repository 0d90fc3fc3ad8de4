#!/usr/bin/env bash
# One-command set-up: Debian packages, the .venv, pinned pip packages, catkin build.
# Idempotent: each step is skipped when its result is already there.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd -P)"
cd "$root"
mkdir -p .stamps

# 1. Debian packages (only the missing ones; sudo when not root).
mapfile -t wanted < <(grep -v '^\s*#' scripts/apt-packages.txt | sed '/^\s*$/d')
missing=()
for p in "${wanted[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[setup] installing ${#missing[@]} Debian packages: ${missing[*]}"
  sudo_cmd=(); [ "$(id -u)" -ne 0 ] && sudo_cmd=(sudo)
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends \
    "${missing[@]}" >/dev/null
fi

# 2. The venv: Debian's python (the one rospy lives in) with its site packages visible.
if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv from /usr/bin/python3"
  /usr/bin/python3 -m venv --system-site-packages .venv
fi
req_hash="$(cat requirements.txt constraints.txt | sha256sum | cut -c1-16)"
if [ "$(cat .stamps/pip 2>/dev/null)" != "$req_hash" ]; then
  echo "[setup] installing pinned pip packages"
  .venv/bin/pip install -q --disable-pip-version-check -r requirements.txt -c constraints.txt
  echo "$req_hash" > .stamps/pip
fi

# 3. The catkin workspace, outside the repository ($HL_WS, see scripts/workspace.sh):
#    $HL_WS/src/harness_learning -> this repository.
# shellcheck disable=SC1091
source scripts/workspace.sh
mkdir -p "$HL_WS/src"
[ "$(readlink "$HL_WS/src/harness_learning")" = "$root" ] || ln -sfn "$root" "$HL_WS/src/harness_learning"
# shellcheck disable=SC1091
source .venv/bin/activate
# ccache (scripts/apt-packages.txt): a new workspace, e.g. a fresh clone's in CI, compiles the
# C++ core, its bindings and tests (minutes on 2 cores) through it, and CCACHE_BASEDIR makes the
# paths under $HL_WS relative (every $HL_WS is ~/.cache/harness_learning/NAME-HASH, the same
# depth), so a clone elsewhere reuses the objects of the same sources (Release: no -g paths).
# An existing workspace keeps its compiler set-up (switching it would recompile everything).
launcher=()
if command -v ccache >/dev/null && [ ! -f "$HL_WS/build/CMakeCache.txt" ]; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi
export CCACHE_BASEDIR="$HL_WS"
cd "$HL_WS"
# flock: several shells (or helpers) may build at once; catkin's build tree is not re-entrant.
flock "$root/.stamps/build.lock" catkin_make -DPYTHON_EXECUTABLE="$root/.venv/bin/python" \
  -DCMAKE_BUILD_TYPE=Release -DCATKIN_ENABLE_TESTING=ON "${launcher[@]}" --make-args all tests -j2 \
  >"$root/.stamps/build.log" 2>&1 || { tail -40 "$root/.stamps/build.log"; echo "[setup] build failed (full log: .stamps/build.log)"; exit 1; }
echo "[setup] ready: source scripts/env.sh to use the workspace ($HL_WS)"
if [ -e "$root/.ws" ]; then
  echo "[setup] note: $root/.ws is the old in-tree workspace (its link back into the repository" \
    "makes find/rosrun loop); remove it: rm -rf $root/.ws"
fi
