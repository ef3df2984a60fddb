#!/usr/bin/env bash
# Property-based API testing from the OpenAPI document: schemathesis generates
# requests for every operation and fails on any server error (5xx).
#   tests/schemathesis.sh [extra schemathesis flags, e.g. --max-examples 200]
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv-schema
if [ ! -x "$venv/bin/schemathesis" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet schemathesis
fi
work=$(mktemp -d)
trap 'kill "${server_pid:-0}" 2>/dev/null || true; rm -rf "$work"' EXIT
cargo build --locked --quiet --bin landmark-registry
./target/debug/landmark-registry serve --db "$work/schema.db" --http 127.0.0.1:0 --grpc 127.0.0.1:0 \
  > "$work/server.out" 2> "$work/server.err" &
server_pid=$!
for _ in $(seq 1 100); do
  grep -q "http listening on" "$work/server.out" 2>/dev/null && break
  sleep 0.1
done
addr=$(sed -n 's/^http listening on //p' "$work/server.out")
"$venv/bin/schemathesis" run "http://$addr/openapi.json" --checks not_a_server_error --max-examples 50 "$@"
