# Sourced by the test scripts (tests/interop/run.sh, tests/browser/run.sh): a temp
# dir in $work, and every process a script starts, ended when it exits in any way.
#   pids+=($!)       a background process (killed by its pid)
#   groups+=($!)     a process started with setsid, with all it started in turn
#                    (a browser driver and its browsers): killed as a process group
work=$(mktemp -d)
pids=()
groups=()
cleanup() {
  local pid
  for pid in "${groups[@]}"; do kill -- "-$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${groups[@]}" "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
