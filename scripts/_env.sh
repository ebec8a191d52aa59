# shellcheck shell=bash
# Sourced by every script: makes or refreshes the project's virtual environment from the pinned
# constraints, builds the colcon workspace when its sources changed, and puts the workspace and the
# `ros2` command on PATH. A second run with nothing changed costs about a second.
# The scripts run it with `set -euo pipefail`; an interactive shell that sources it keeps its own
# options (errexit there would close the terminal on the first failing command).
case $- in
  *i*) _agv_opts="$(set +o)" ;;
  *) _agv_opts=''; set -euo pipefail ;;
esac
AGV_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export AGV_ROOT
VENV="${AGV_VENV:-$AGV_ROOT/.venv}"
WS="$AGV_ROOT/ros2_ws"

_agv_python() {
  local c
  for c in "${AGV_PYTHON:-}" python3.11 python3.12 python3.13 python3; do
    [ -n "$c" ] || continue
    command -v "$c" >/dev/null 2>&1 || continue
    if "$c" -c 'import sys; sys.exit(not ((3, 11) <= sys.version_info[:2] <= (3, 13)))' 2>/dev/null; then
      echo "$c"; return 0
    fi
  done
  echo "scripts: need Python 3.11 to 3.13 (the ROS 2 Jazzy wheels are cp310-cp313)" >&2
  return 1
}

_agv_hash() { cat "$@" | sha256sum | cut -d' ' -f1; }

_agv_venv() {
  local want have
  want=$(_agv_hash "$AGV_ROOT/requirements.txt" "$AGV_ROOT/constraints.txt")
  have=$(cat "$VENV/.agv-stamp" 2>/dev/null || true)
  [ "$want" = "$have" ] && [ -x "$VENV/bin/python" ] && return 0
  echo "scripts: installing the virtual environment in $VENV (first run, or the pins changed)" >&2
  [ -x "$VENV/bin/python" ] || "$(_agv_python)" -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
    -r "$AGV_ROOT/requirements.txt" -c "$AGV_ROOT/constraints.txt" >&2 \
    || { echo "scripts: pip install failed" >&2; return 1; }
  echo "$want" > "$VENV/.agv-stamp"
}

# tf2_msgs has no wheel, so the workspace builds its interface package (ros2_ws/src/tf2_msgs, an
# ament_cmake package: a C build of 1-2 minutes on 2 cores, redone only when ros2_ws/src changes).
# Where a ROS install already provides tf2_msgs (/opt/ros/jazzy or another underlay sourced before
# this script, so a prefix in AMENT_PREFIX_PATH outside this workspace has it in its ament index,
# or its module is on PYTHONPATH or in the venv), colcon skips the workspace copy (--packages-skip)
# and a copy that an earlier build installed is removed, so the install's own is the one found.
# AGV_WS_SKIP names the skipped packages for tests/test_workspace.py.
_agv_provided_outside() {
  local pkg=$1 dir IFS=:
  for dir in ${AMENT_PREFIX_PATH:-} "$VENV"; do
    case "$dir" in '' | "$WS"/*) continue ;; esac
    [ -e "$dir/share/ament_index/resource_index/packages/$pkg" ] && return 0
  done
  for dir in ${PYTHONPATH:-} "$VENV"/lib/python3*/site-packages; do
    case "$dir" in '' | "$WS"/*) continue ;; esac
    [ -f "$dir/$pkg/__init__.py" ] && return 0
  done
  return 1
}

_agv_build() {
  local want have skip='' pkg
  _agv_provided_outside tf2_msgs && skip='tf2_msgs'
  AGV_WS_SKIP=$skip
  export AGV_WS_SKIP
  want=$( (cd "$WS/src" && find . -type f ! -name '*.pyc' ! -path '*/__pycache__/*' -print0 \
    | sort -z | xargs -0 sha256sum; echo "skip: $skip") | sha256sum | cut -d' ' -f1)
  have=$(cat "$WS/install/.agv-stamp" 2>/dev/null || true)
  [ "$want" = "$have" ] && [ -f "$WS/install/setup.bash" ] && return 0
  echo "scripts: colcon build of $WS${skip:+ (skipping $skip: provided by the ROS install)}" >&2
  for pkg in $skip; do rm -rf "${WS:?}/install/$pkg"; done
  # The venv is a ROS prefix too: ament_cmake finds the rosidl typesupports through the ament index
  # of AMENT_PREFIX_PATH, which the wheels do not set.
  (cd "$WS" && AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VENV" \
      "$VENV/bin/colcon" build --event-handlers console_cohesion- summary- \
      ${skip:+--packages-skip $skip} >"$WS/build.log" 2>&1) \
    || { cat "$WS/build.log" >&2; echo "scripts: colcon build failed" >&2; return 1; }
  echo "$want" > "$WS/install/.agv-stamp"
}

_agv_venv || return 1
export PATH="$VENV/bin:$PATH"
export VIRTUAL_ENV="$VENV"
_agv_build || return 1
# colcon's setup scripts read unset variables.
set +u
# shellcheck disable=SC1091
source "$WS/install/setup.bash"
[ -n "$_agv_opts" ] || set -u
# Where no ROS 2 CLI is installed, the project's runner answers `ros2 run <pkg> <executable>`.
command -v ros2 >/dev/null 2>&1 || export PATH="$AGV_ROOT/tools/bin:$PATH"
[ -z "$_agv_opts" ] || eval "$_agv_opts"
unset _agv_opts
