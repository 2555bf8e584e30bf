#!/usr/bin/env bash
# What scripts/demo runs without --once: laminad --start on the demo config
# (config/demo.toml with its paths in a temporary folder and a free port).
#  - The scan starts at once, no client asking, and at --time-scale 800 it is
#    paced: its machine time never runs ahead of 800 times the wall time
#    (without the pacing this config's ~13 h of machine time take a few
#    seconds), and levels keep coming.
#  - SIGINT stops laminad with exit 0, the scan unfinished.
#  - laminad --start --time-scale 0 then resumes that scan rather than
#    starting another, finishes it, writes mesh.ply and report.json to --out,
#    and keeps serving after it: the status still answers, "done".
#  - SIGTERM then stops it with exit 0, and no sanitizer report.
#  - --time-scale on a config without the in-process sim, and --once with
#    --start, are refused with exit 2 and a line naming the flag.
#   demo_start.sh BUILD_DIR
set -u
build=${1:?usage: demo_start.sh BUILD_DIR}
source "$(dirname "$0")/e2e_lib.sh"
e2e_setup "$build"
daemon_pid=
trap '[ -n "$daemon_pid" ] && kill -9 "$daemon_pid" 2>/dev/null; e2e_cleanup' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

e2e_tokens
token=$(cat "$work/token")
$PY "$here/e2e_config.py" "$source_dir/config/demo.toml" "$work/lamina.toml" $(e2e_common_keys) ||
  { echo "FAIL: cannot make the config"; exit 1; }

# start_daemon LOG ARGS...: laminad in the background; sets port (empty if it did not serve).
start_daemon() {
  local log=$1; shift
  "$laminad" --config "$work/lamina.toml" "$@" >"$log" 2>&1 &
  daemon_pid=$!
  port=
  for _ in $(seq 600); do
    port=$(sed -n 's|.*serving the API on http://127.0.0.1:\([0-9]*\).*|\1|p' "$log" | head -n 1)
    [ -n "$port" ] && break
    kill -0 "$daemon_pid" 2>/dev/null || break
    sleep 0.1
  done
}
status_json() { curl -s --max-time 5 -H "Authorization: Bearer $token" "http://127.0.0.1:$port/api/v1/status"; }
# field JSON KEY: one field of the status (empty when missing)
field() { $PY -c "import json,sys; v=json.loads(sys.argv[1]).get(sys.argv[2]); print('' if v is None else v)" "$1" "$2" 2>/dev/null; }
stop_daemon() {  # SIGNAL: sets code
  kill "-$1" "$daemon_pid"
  wait "$daemon_pid"
  code=$?
  daemon_pid=
}

# ---- paced: --start --time-scale 800
started_at=$(date +%s.%N)
start_daemon "$work/paced.log" --start --time-scale 800 --out "$work/out"
[ -n "$port" ] || { echo "FAIL: laminad --start did not serve"; tail -n 20 "$work/paced.log"; exit 1; }
state=
for _ in $(seq 100); do
  state=$(field "$(status_json)" state)
  case $state in homing|scanning) break ;; esac
  sleep 0.1
done
echo "paced: state $state right after start, no client asked"
case $state in homing|scanning) ;; *) fail "laminad --start: state '$state', not homing or scanning" ;; esac
scan_id=$(field "$(status_json)" scan_id)

first_levels=
for _ in $(seq 300); do   # up to 30 s for two levels (ASan, a loaded machine)
  s=$(status_json)
  levels=$(field "$s" levels_done)
  [ -z "$first_levels" ] && [ "${levels:-0}" -ge 1 ] && first_levels=$levels
  [ -n "$first_levels" ] && [ "$levels" -gt "$first_levels" ] && break
  sleep 0.1
done
sleep 2
s=$(status_json)
now=$(date +%s.%N)
machine=$(field "$s" machine_time_s) levels=$(field "$s" levels_done) planned=$(field "$s" levels_planned)
ratio=$($PY -c "import sys; print('%.0f' % (float(sys.argv[1]) / (float(sys.argv[3]) - float(sys.argv[2]))))" "$machine" "$started_at" "$now")
echo "paced: $levels of $planned levels, machine time ${machine} s after $($PY -c "import sys; print('%.1f' % (float(sys.argv[2]) - float(sys.argv[1])))" "$started_at" "$now") s of wall time: ${ratio}x"
[ "$(field "$s" state)" = scanning ] || fail "paced: state $(field "$s" state) after ${levels} levels, not scanning"
[ "${levels:-0}" -ge 2 ] && [ "$levels" -lt "$planned" ] || fail "paced: $levels of $planned levels done"
# Machine time moves at most 800 times as fast as the wall clock since
# laminad started (2 % for the clocks' reading), and it does move. (No lower
# bound: under ASan on a loaded machine making the sim's part takes a minute.)
$PY -c "import sys; sys.exit(not 0 < float(sys.argv[1]) <= 816)" "$ratio" ||
  fail "paced: machine time ran ${ratio} times faster than real time, not at most 800"

stop_daemon INT
echo "paced: SIGINT -> exit $code"
[ "$code" = 0 ] || fail "SIGINT during the scan: exit $code, not 0"
grep -q 'resumes on the next start' "$work/paced.log" || fail "SIGINT: no word that the scan resumes on the next start"
[ ! -e "$work/out/mesh.ply" ] || fail "an interrupted scan left $work/out/mesh.ply"

# ---- the same scan resumed unpaced, and served after it is done
start_daemon "$work/resumed.log" --start --time-scale 0 --out "$work/out"
[ -n "$port" ] || { echo "FAIL: laminad --start did not serve again"; tail -n 20 "$work/resumed.log"; exit 1; }
for _ in $(seq 1200); do   # up to 120 s
  s=$(status_json)
  case $(field "$s" state) in done|fault|aborted) break ;; esac
  sleep 0.1
done
echo "resumed: scan $(field "$s" scan_id) (was $scan_id): $(field "$s" state), $(field "$s" levels_done) of $(field "$s" levels_planned) levels"
[ "$(field "$s" scan_id)" = "$scan_id" ] || fail "--start after SIGINT started scan $(field "$s" scan_id), not resumed $scan_id"
[ "$(field "$s" state)" = done ] || fail "the resumed scan ended '$(field "$s" state)', not done"
for f in mesh.ply report.json; do [ -s "$work/out/$f" ] || fail "no $f in --out after the scan"; done
sleep 1
s=$(status_json)
[ "$(field "$s" state)" = done ] && kill -0 "$daemon_pid" 2>/dev/null ||
  fail "laminad --start did not keep serving after the scan (status: ${s:-no answer})"
stop_daemon TERM
echo "served after done: SIGTERM -> exit $code"
[ "$code" = 0 ] || fail "SIGTERM after the scan: exit $code, not 0"
report=$(sanitizer_report "$work/paced.log" "$work/resumed.log")
[ -z "$report" ] || fail "sanitizer report: $report"

# ---- refused flags
$PY "$here/e2e_config.py" "$source_dir/config/sim-grbl.toml" "$work/grbl.toml" $(e2e_common_keys grbl) ||
  { echo "FAIL: cannot make the grbl config"; exit 1; }
for args in "--config $work/grbl.toml --time-scale 10" "--config $work/lamina.toml --once --start"; do
  # shellcheck disable=SC2086  # the arguments split on purpose
  err=$("$laminad" $args 2>&1 >/dev/null); code=$?
  echo "laminad $args -> exit $code: $err"
  [ "$code" = 2 ] || fail "laminad $args: exit $code, not 2"
  case $err in *--time-scale*|*--start*) ;; *) fail "laminad $args: the error does not name the flag: $err" ;; esac
done

if [ "$failures" -eq 0 ]; then echo "demo_start: all checks passed"; exit 0; fi
echo "demo_start: $failures check(s) failed"
exit 1
