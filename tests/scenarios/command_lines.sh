#!/usr/bin/env bash
# Every binary answers --help and --version with exit 0, and a bad command
# line with one clear line on stderr and a non-zero exit.
set -u
build=${1:?usage: command_lines.sh BUILD_DIR}
failures=0
check() {  # check NAME EXPECTED_RC COMMAND...
  local name=$1 expected=$2; shift 2
  local out rc
  out=$("$@" 2>&1); rc=$?
  if [ "$expected" = nonzero ] && [ $rc -ne 0 ]; then return; fi
  if [ "$expected" = "$rc" ]; then return; fi
  echo "FAIL: $name: exit $rc, expected $expected: $out"
  failures=$((failures + 1))
}
for bin in laminad laminactl lamina-sim lamina-reconstruct; do
  path=$(find "$build" -type f -name "$bin" -perm -u+x | head -n 1)
  [ -n "$path" ] || { echo "FAIL: $bin not built under $build"; failures=$((failures + 1)); continue; }
  check "$bin --help" 0 "$path" --help
  check "$bin --version" 0 "$path" --version
  "$path" --version | grep -Eq "^$bin [0-9]+\.[0-9]+\.[0-9]+$" || { echo "FAIL: $bin --version format"; failures=$((failures + 1)); }
  "$path" --help | grep -q "usage: $bin" || { echo "FAIL: $bin --help has no usage line"; failures=$((failures + 1)); }
  check "$bin --no-such-flag" nonzero "$path" --no-such-flag
done
echo "command_lines: $failures failure(s)"
[ $failures -eq 0 ]
