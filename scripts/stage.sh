# Sourced by the set-up scripts: runs one stage of the set-up with its output in a log file, and
# prints one line per stage. On failure it prints the log's last lines and where the full log is.
#   stage "installing Debian packages" "$log" command args...
# The log (one file per script run) is appended to; TENSEGRITY_VERBOSE=1 shows everything instead.
stage() {
  local label=$1 log=$2
  shift 2
  local t0=$SECONDS
  if [ "${TENSEGRITY_VERBOSE:-0}" = 1 ]; then
    echo "==> $label" >&2
    "$@"
    return
  fi
  printf '==> %s ... ' "$label" >&2
  { echo "==> $label: $*"; } >> "$log"
  if "$@" >> "$log" 2>&1; then
    echo "done ($((SECONDS - t0)) s)" >&2
  else
    local status=$?
    echo "FAILED (exit $status)" >&2
    echo "---- last lines of $log:" >&2
    tail -n 30 "$log" >&2
    echo "---- full log: $log" >&2
    exit "$status"
  fi
}
