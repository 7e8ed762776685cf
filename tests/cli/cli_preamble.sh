# Sourced by the CLI test scripts after they set `case`: a scratch folder that is removed on exit
# (the script runs inside it) and the checks every case uses.
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work" || exit 1

fail() { echo "FAIL [$case]: $*"; [ -f err.txt ] && { echo "--- stderr:"; cat err.txt; }; exit 1; }
# expect_status <status> <command...>: runs the command with stdout in out.txt, stderr in err.txt.
expect_status() {
  local want=$1; shift
  "$@" > out.txt 2> err.txt
  local got=$?
  [ "$got" -eq "$want" ] || fail "exit status $got, expected $want: $*"
}
expect_err() { grep -q -- "$1" err.txt || fail "stderr lacks '$1'"; }
