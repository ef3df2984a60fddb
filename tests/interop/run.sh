#!/usr/bin/env bash
# Interoperability from outside Rust: installs grpcio into a venv, generates a Python
# client from proto/, starts the server on free ports with a temp database, and runs
# tests/interop/client.py against it.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=.venv-interop
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet grpcio grpcio-tools
fi
work=$(mktemp -d)
trap 'kill "${server_pid:-0}" 2>/dev/null || true; rm -rf "$work"' EXIT
mkdir -p "$work/gen"
"$venv/bin/python" -m grpc_tools.protoc -Iproto --python_out="$work/gen" --grpc_python_out="$work/gen" \
  proto/landmark/v1/spatiogram.proto proto/landmark/v1/registry.proto
touch "$work/gen/landmark/__init__.py" "$work/gen/landmark/v1/__init__.py"

cargo build --locked --quiet --bin landmark-registry
./target/debug/landmark-registry serve --db "$work/interop.db" --http 127.0.0.1:0 --grpc 127.0.0.1:0 \
  > "$work/server.out" 2> "$work/server.err" &
server_pid=$!
for _ in $(seq 1 100); do
  grep -q "grpc listening on" "$work/server.out" 2>/dev/null && break
  sleep 0.1
done
addr=$(sed -n 's/^grpc listening on //p' "$work/server.out")
if [ -z "$addr" ]; then
  echo "server did not start:" >&2
  cat "$work/server.err" >&2
  exit 1
fi
"$venv/bin/python" tests/interop/client.py "$addr" "$work/gen"
