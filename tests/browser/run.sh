#!/usr/bin/env bash
# The dashboard in a real browser: headless Chromium over WebDriver (chromedriver).
#
#   tests/browser/run.sh BINARY          # e.g. target/debug/landmark-registry
#
# Starts BINARY serve on a temp database (free ports), seeds it the way the demo robots
# do (demo frames, then `ingest` over gRPC), and runs tests/browser/test_dashboard.py.
# BROWSER_DEMO_OUT=DIR takes the frames of an earlier `demo --out DIR` (4 landmarks or
# fewer are enough) instead of rendering them.
# DASHBOARD_VIA=devserver (default) opens the page through tests/browser/devserver.py in
# front of the server; DASHBOARD_VIA=server opens the service's own `/`.
# Screenshots go to target/browser/; UPDATE_SCREENSHOTS=1 also refreshes docs/screenshots/.
# Needs chromium and chromium-driver (tests/browser/install.sh, as root).
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${1:?usage: tests/browser/run.sh BINARY}
bin=$(realpath "$bin")
via=${DASHBOARD_VIA:-devserver}
case "$via" in devserver|server) ;; *) echo "DASHBOARD_VIA must be devserver or server" >&2; exit 2 ;; esac

if [[ ! -x /usr/bin/chromium && ! -x "$(command -v chromium || true)" ]] || [[ ! -x "$(command -v chromedriver || echo /usr/bin/chromedriver)" ]]; then
  echo "chromium / chromedriver missing: run tests/browser/install.sh as root" >&2
  exit 1
fi
venv=.venv-browser
if ! "$venv/bin/python" -c 'import selenium' 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check "selenium==4.51.0"
fi

# shellcheck source=../procs.sh
source tests/procs.sh

# wait_for FILE PATTERN: the address after PATTERN in FILE, once it is there
wait_for() {
  local i
  for i in $(seq 1 150); do
    if grep -q "^$2 " "$1" 2>/dev/null; then
      sed -n "s/^$2 //p" "$1" | head -n1
      return 0
    fi
    sleep 0.1
  done
  echo "no '$2' in $1:" >&2
  cat "$1" "${1%.out}.err" >&2 2>/dev/null || true
  return 1
}

started=$(date +%s)
# the demo renders the frames (with its own embedded server) while ours starts;
# BROWSER_DEMO_OUT=DIR reuses a demo's output (e.g. the one .ci/run rendered)
demo=$(realpath -m "${BROWSER_DEMO_OUT:-$work/demo}")  # the browser needs absolute paths
if [[ -n "${BROWSER_DEMO_OUT:-}" ]]; then
  [[ -d "$demo/frames/robot_a" ]] || { echo "BROWSER_DEMO_OUT=$demo has no frames/robot_a" >&2; exit 1; }
  true & demo_pid=$!
else
  "$bin" demo --out "$demo" --landmarks 3 > "$work/demo.log" 2>&1 &
  demo_pid=$!
fi
pids+=("$demo_pid")
# no keys configured, whatever the environment says: the test turns auth on itself
env -u LANDMARK_API_KEY "$bin" serve --db "$work/browser.db" --http 127.0.0.1:0 --grpc 127.0.0.1:0 \
  > "$work/server.out" 2> "$work/server.err" &
pids+=($!)
http=$(wait_for "$work/server.out" "http listening on")
grpc=$(wait_for "$work/server.out" "grpc listening on")
echo "server: http $http, grpc $grpc"
if ! wait "$demo_pid"; then
  echo "demo failed:" >&2
  tail -n 20 "$work/demo.log" >&2
  exit 1
fi
env -u LANDMARK_API_KEY "$bin" ingest "$demo/frames/robot_a" --server "http://$grpc" > "$work/ingest.log" 2>&1 || {
  echo "ingest failed:" >&2
  cat "$work/ingest.log" >&2
  exit 1
}
echo "seeded: $(grep -c . "$work/ingest.log" || true) lines of ingest output, $(( $(date +%s) - started )) s"

if [[ "$via" == devserver ]]; then
  python3 tests/browser/devserver.py --upstream "http://$http" --listen 127.0.0.1:0 --quiet \
    > "$work/devserver.out" 2> "$work/devserver.err" &
  pids+=($!)
  base="http://$(wait_for "$work/devserver.out" "devserver listening on")"
else
  base="http://$http"
fi
echo "dashboard: $base (via $via)"

# In its own process group, so that chromedriver and Chromium go with it whatever
# happens (cleanup kills the group); the browser profile lives in $work.
TMPDIR="$work" setsid "$venv/bin/python" tests/browser/test_dashboard.py --base "$base" --api "http://$http" \
  --grpc "$grpc" --binary "$bin" --frames "$demo/frames" --out target/browser &
test_pid=$!
groups+=("$test_pid")
wait "$test_pid"
echo "browser test done in $(( $(date +%s) - started )) s"
