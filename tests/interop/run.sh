#!/usr/bin/env bash
# Interoperability from outside Rust, with the Python client package:
#
#   tests/interop/run.sh [BINARY]     # default ./target/debug/landmark-registry (not built here)
#
# Installs clients/python[numpy] into a fresh venv, checks the committed stubs against
# proto/ (generate.sh --check), runs the package's unit tests, then runs
# tests/interop/client.py against the binary three times: no keys (loopback admin; the
# full tour with real demo frames), API keys created with `keys create --db` before
# `serve`, and mTLS with the `certs` output. Temp dirs and servers go on exit.
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
bin=${1:-./target/debug/landmark-registry}
if [ ! -x "$bin" ]; then
  echo "no server binary at $bin: build it first (cargo build), or pass its path" >&2
  exit 1
fi
bin=$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin")
started=$SECONDS

# shellcheck source=../procs.sh
source tests/procs.sh

step() { printf '== interop: %s (%ds)\n' "$1" $((SECONDS - started)); }

# Demo frames (the renderer is the slow part) and the stubs check run while pip installs.
# INTEROP_DEMO_OUT=DIR reuses a demo's output (e.g. the one .ci/run rendered) instead.
demo=${INTEROP_DEMO_OUT:-$work/demo}
if [ -n "${INTEROP_DEMO_OUT:-}" ]; then
  [ -d "$demo/frames/robot_a" ] || { echo "INTEROP_DEMO_OUT=$demo has no frames/robot_a" >&2; exit 1; }
  true & demo_pid=$!
else
  "$bin" demo --out "$demo" --landmarks 3 > "$work/demo.log" 2>&1 &
  demo_pid=$!
fi
pids+=("$demo_pid")
bash clients/python/generate.sh --check > "$work/generate.log" 2>&1 &
generate_pid=$!
pids+=("$generate_pid")

step "fresh venv, pip install ./clients/python[numpy]"
python3 -m venv "$work/venv"
py="$work/venv/bin/python"
# installed from a copy, so the build leaves no build/ or *.egg-info in the tree
mkdir "$work/pkg"
cp -r clients/python/. "$work/pkg/"
rm -rf "$work/pkg/build" "$work/pkg"/*.egg-info
"$py" -m pip install --quiet --disable-pip-version-check --no-compile "$work/pkg[numpy]"
"$py" -c 'import grpc, google.protobuf, numpy, landmark_registry_client as l; print("   landmark-registry-client", l.__version__, "grpcio", grpc.__version__, "protobuf", google.protobuf.__version__, "numpy", numpy.__version__)'

step "generate.sh --check"
if ! wait "$generate_pid"; then
  cat "$work/generate.log" >&2
  exit 1
fi
sed 's/^/   /' "$work/generate.log"

step "unit tests"
# from $work, so `import landmark_registry_client` is the installed package
if ! (cd "$work" && "$py" -m unittest discover -s "$root/clients/python/tests" > "$work/unit.log" 2>&1); then
  cat "$work/unit.log" >&2
  exit 1
fi
grep -E '^(Ran|OK)' "$work/unit.log" | sed 's/^/   /'

# start_server NAME [serve flags...]: a server on free ports; sets $addr and $server_pid
start_server() {
  local name=$1
  shift
  "$bin" serve --db "$work/$name.db" --http 127.0.0.1:0 --grpc 127.0.0.1:0 "$@" \
    > "$work/$name.out" 2> "$work/$name.err" &
  server_pid=$!
  pids+=("$server_pid")
  for _ in $(seq 1 100); do
    grep -q '^grpc listening on' "$work/$name.out" 2>/dev/null && break
    kill -0 "$server_pid" 2>/dev/null || break
    sleep 0.1
  done
  addr=$(sed -n 's/^grpc listening on //p' "$work/$name.out")
  if [ -z "$addr" ]; then
    echo "server $name did not start:" >&2
    cat "$work/$name.err" >&2
    exit 1
  fi
}

# run_client NAME ARGS...: client.py against server NAME; its log tail on failure
run_client() {
  local name=$1
  shift
  if ! "$py" tests/interop/client.py "$@" 2>&1 | sed 's/^/   /'; then
    echo "-- server log ($name):" >&2
    tail -n 30 "$work/$name.err" >&2
    exit 1
  fi
  kill "$server_pid" 2>/dev/null || true
  wait "$server_pid" 2>/dev/null || true
}

step "demo frames"
if ! wait "$demo_pid"; then
  cat "$work/demo.log" >&2
  exit 1
fi

step "no keys (loopback admin), tuned recipe, real frames"
start_server plain --config docker/landmark-registry.toml
INTEROP_BIN="$bin" run_client plain plain "$addr" "$demo/frames"

step "API keys created before serve"
secret() { "$bin" keys create --db "$work/keys.db" "$@" | grep -o 'lmk_[A-Za-z0-9_]*' | tail -n 1; }
robot_key=$(secret --role robot --robot rover-1 --name rover-1)
viewer_key=$(secret --role viewer --name dashboard)
start_server keys
run_client keys keys "$addr" "$robot_key" "$viewer_key"

step "mTLS with the certs output"
"$bin" certs --out "$work/certs" --host localhost --client rover-1 > /dev/null
start_server tls --tls-cert "$work/certs/server.pem" --tls-key "$work/certs/server.key" \
  --tls-client-ca "$work/certs/ca.pem"
# (grpc core logs the handshakes the test expects to fail; keep them out of the output)
GRPC_VERBOSITY=NONE run_client tls tls "$addr" "$work/certs"

step "done"
