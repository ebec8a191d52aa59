# shellcheck shell=bash
# Sourced by scripts/view, scripts/demo --view and scripts/replay --view, after _env.sh: starts the
# live view (agv_view foxglove_view, with `ros2 run`) in the background, waits until its Foxglove
# WebSocket server listens, and prints where to connect. Sets AGV_VIEW_PID; agv_view_stop ends it.
# Arguments: COURSE (a course name or file, may be empty), then host, port and extra -p overrides.

agv_view_start() {
  local course="$1" host="${2:-127.0.0.1}" port="${3:-8765}"
  shift 3 || shift $#
  local share="$WS/install/agv_view/share/agv_view/config"
  local logs="${AGV_VIEW_LOGS:-$AGV_ROOT/out/view}"
  mkdir -p "$logs"
  if python -c 'import socket, sys; socket.create_connection((sys.argv[1], int(sys.argv[2])), 1)' \
    "$host" "$port" 2>/dev/null; then
    echo "view: $host:$port is in use (another view?); give another port (--port, AGV_VIEW_PORT)" >&2
    return 1
  fi
  ros2 run agv_view foxglove_view --ros-args --params-file "$share/foxglove_view.yaml" \
    -p course:="$course" -p host:="$host" -p port:="$port" "$@" >"$logs/foxglove_view.log" 2>&1 &
  AGV_VIEW_PID=$!
  # Ready when a WebSocket client can connect; give up if the node exits first (a busy port, a
  # bad course: its log says which) or after 60 s.
  if ! python - "$host" "$port" "$AGV_VIEW_PID" <<'PY'
import os, sys, time
from websockets.sync.client import connect
host, port, pid = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
deadline = time.monotonic() + 60.0
while time.monotonic() < deadline:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        sys.exit(1)
    try:  # a real client's handshake, so the server logs no failed one
        with connect(f"ws://{host}:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=1):
            sys.exit(0)
    except Exception:  # refused, timed out, or not a WebSocket server yet
        time.sleep(0.1)
sys.exit(1)
PY
  then
    echo "view: foxglove_view did not start; $logs/foxglove_view.log:" >&2
    tail -n 5 "$logs/foxglove_view.log" >&2
    agv_view_stop
    return 1
  fi
  local url="ws://$host:$port"
  echo "view: Foxglove WebSocket at $url (ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}; log $logs/foxglove_view.log)"
  echo "view: in the Foxglove app: Open connection > Foxglove WebSocket > $url, or open"
  echo "      https://app.foxglove.dev/?ds=foxglove-websocket&ds.url=ws%3A%2F%2F$host%3A$port"
  echo "view: layout: Layouts > Import from file > $share/agv_view.layout.json"
}

agv_view_stop() {
  [ -n "${AGV_VIEW_PID:-}" ] || return 0
  kill -INT "$AGV_VIEW_PID" 2>/dev/null || true
  wait "$AGV_VIEW_PID" 2>/dev/null || true
  AGV_VIEW_PID=''
}

# The course of a recorded run (the bag's agv.run), if it is one this checkout can find; else ''.
agv_view_course_of_bag() {
  python -m agv_bag.runinfo "$1" --run | python -c '
import json, sys
from agv_eval.course import find_course
from agv_eval.errors import CourseError
name = json.load(sys.stdin).get("course", "")
try:
    print(find_course(name) and name if name else "")
except CourseError as err:
    print(f"view: {err}; the view runs without a course", file=sys.stderr)
    print("")
'
}
