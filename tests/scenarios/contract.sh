#!/usr/bin/env bash
# The API contract as every client sees it, during a real scan. TARGET is
#   laminad: the real daemon on the in-process simulated machine (demo.toml,
#            a sphere, fewer levels), serving as a user starts it;
#   fake:    protocol-fake-server, the real protocol Server over the fake
#            ScanService (tests/protocol/), which must pass the very same.
# Clients: laminactl status, scan start (with and without a plan), watch to
# the end (exit 0, each level's own hits, machine time), mesh in all four
# formats, pause, resume, abort; and a Python websockets client that checks
# every event, the status and the levels against
# protocol/schema/lamina-api.schema.json, the hits of each level against
# /levels, and a resync. A posted plan applies to its own scan only, and the
# status shows the plan in force.
#   contract.sh BUILD_DIR laminad|fake
set -u
build=${1:?usage: contract.sh BUILD_DIR laminad|fake}
target=${2:?usage: contract.sh BUILD_DIR laminad|fake}
source "$(dirname "$0")/e2e_lib.sh"
build=$(cd "$build" && pwd) || { echo "FAIL: no build folder $1"; exit 1; }
laminad=$(find "$build" -type f -name laminad -perm -u+x | head -n 1)
[ -n "$laminad" ] || { echo "FAIL: laminad not built under $build"; exit 1; }
work=$(mktemp -d /tmp/lamina-contract.XXXXXX)
schema=$source_dir/protocol/schema/lamina-api.schema.json
client=$here/contract_client.py
ctl=$(find "$build" -type f -name laminactl -perm -u+x | head -n 1)
fake=$(find "$build" -type f -name protocol-fake-server -perm -u+x | head -n 1)
[ -n "$ctl" ] || { echo "FAIL: laminactl not built under $build"; exit 1; }
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
server_pid=
stop_server() { [ -n "$server_pid" ] && kill "$server_pid" 2>/dev/null && wait "$server_pid" 2>/dev/null; server_pid=; }
trap 'stop_server; e2e_cleanup' EXIT

operator=$("$ctl" token add --role operator --tokens-file "$work/tokens" 2>/dev/null)
viewer=$("$ctl" token add --role viewer --tokens-file "$work/tokens" 2>/dev/null)
# The configured plan: 10 levels of the demo's sphere (R 40), 8 mm apart;
# machine time 200 times faster than real, so a scan lasts some seconds.
$PY "$here/e2e_config.py" "$source_dir/config/demo.toml" "$work/lamina.toml" $(e2e_common_keys) \
  'scan.z_min=3.0' 'scan.z_max=75.0' 'scan.spacing=8.0' 'sim.time_scale=200' ||
  { echo "FAIL: cannot make the config"; exit 1; }
configured_levels=10
case $target in
  laminad)
    "$laminad" --config "$work/lamina.toml" >"$work/server.log" 2>&1 &
    server_pid=$!
    pattern='s|.*serving the API on http://127.0.0.1:\([0-9]*\).*|\1|p' ;;
  fake)
    [ -n "$fake" ] || { echo "FAIL: protocol-fake-server not built under $build"; exit 1; }
    "$fake" --tokens "$work/tokens" --config "$work/lamina.toml" --levels $configured_levels --level-ms 400 \
      >"$work/server.log" 2>&1 &
    server_pid=$!
    pattern='s|.*listening on 127.0.0.1:\([0-9]*\).*|\1|p' ;;
  *) echo "FAIL: unknown target $target"; exit 1 ;;
esac
port=
for _ in $(seq 600); do
  port=$(sed -n "$pattern" "$work/server.log" | head -n 1)
  [ -n "$port" ] && break
  kill -0 "$server_pid" 2>/dev/null || break
  sleep 0.1
done
[ -n "$port" ] || { echo "FAIL: $target did not serve"; tail -20 "$work/server.log"; exit 1; }
url=http://127.0.0.1:$port
export LAMINA_URL=$url LAMINA_TOKEN=$viewer
py() { $PY "$client" "$schema" "$url" "$viewer" "$@"; }
status_field() { curl -s -H "Authorization: Bearer $viewer" "$url/api/v1/status" | $PY -c "import json,sys; s=json.load(sys.stdin); print(eval(sys.argv[1]))" "$1"; }
wait_state() {  # wait_state STATE...: up to 120 s
  local s
  for _ in $(seq 1200); do
    s=$(status_field "s['state']")
    for want in "$@"; do [ "$s" = "$want" ] && return 0; done
    sleep 0.1
  done
  echo "(state stayed $s)"; return 1
}

# --- status before any scan: the device, its kind and endpoint ---
"$ctl" status >"$work/status0" 2>&1 || fail "laminactl status: $(cat "$work/status0")"
grep -Eq '^device: +(table|arm), [a-z]+ at [^ ]+ \(idle\)' "$work/status0" || fail "status has no device kind and endpoint: $(grep device "$work/status0")"
py check status /api/v1/status || fail "the idle status breaks the schema"

# --- scan 1: a posted plan, followed by watch and the Python client ---
py events "$work/events1.json" 300 >"$work/client1.out" 2>&1 &
client_pid=$!
"$ctl" watch >"$work/watch1.out" 2>&1 &
watch_pid=$!
for _ in $(seq 300); do grep -q subscribed "$work/client1.out" 2>/dev/null && break; sleep 0.1; done
sleep 0.5  # watch subscribes too
printf '{\n  "levels": 6,\n  "point_spacing": 3\n}\n' >"$work/plan.json"
LAMINA_TOKEN=$operator "$ctl" scan start --config "$work/plan.json" >"$work/start1" 2>&1 || fail "scan start --config: $(cat "$work/start1")"
wait_state scanning refining done || fail "scan 1 did not start"
"$ctl" status >"$work/status1" 2>&1 || fail "laminactl status during the scan"
grep -Eq '^stylus: +X -?[0-9.]+ +Y -?[0-9.]+ +Z -?[0-9.]+ mm' "$work/status1" || fail "status shows no stylus: $(cat "$work/status1")"
grep -q '^plan: .* 6 levels' "$work/status1" || fail "status does not show the posted plan: $(grep plan "$work/status1")"
[ "$(status_field "s['plan']['levels'], s['plan']['point_spacing']")" = "(6, 3.0)" ] ||
  fail "status plan is not the posted one: $(status_field "s.get('plan')")"
wait $watch_pid; rc=$?
[ $rc -eq 0 ] || fail "laminactl watch exited $rc: $(tail -5 "$work/watch1.out")"
wait $client_pid || fail "the Python client: $(grep FAIL "$work/client1.out" | head -5)"
[ "$(status_field "s['state']")" = done ] || fail "scan 1 did not end done"
grep -q "scan done" "$work/watch1.out" || fail "watch did not report the end"
lines=$(grep -c '^level ' "$work/watch1.out")
[ "$lines" -ge 6 ] || fail "watch showed $lines levels, not at least 6"
grep -Eq '^level +1/[0-9]+ .* [0-9]+ hits .*machine [0-9].*, remaining [0-9]' "$work/watch1.out" ||
  fail "watch shows no per-level hits, machine time and remaining time: $(grep '^level' "$work/watch1.out" | head -2)"
# Each level's own hits: watch prints those of the events, the client checks them against /levels.
$PY - "$work/events1.json" "$work/watch1.out" <<'PYEOF' || fail "watch's hit counts are not each level's own"
import json, re, sys
seen = json.load(open(sys.argv[1]))
shown = [int(m.group(1)) for m in re.finditer(r"^level .* (\d+) hits", open(sys.argv[2]).read(), re.M)]
own = [level["hits"] for level in seen["levels"]]
sys.exit(0 if shown == own else f"watch {shown}, events {own}")
PYEOF
py levels "$work/events1.json" >"$work/levels1" || fail "levels vs events: $(cat "$work/levels1")"
cat "$work/levels1"
py check status /api/v1/status || fail "the done status breaks the schema"
py check level /api/v1/levels/0 || fail "/levels/0 breaks the schema"
for type in state level_started level_done slab mesh; do
  $PY -c "import json,sys; sys.exit(json.load(open(sys.argv[1]))['types'].get(sys.argv[2], 0) == 0)" "$work/events1.json" "$type" ||
    fail "no $type event seen"
done
py resync || fail "no valid resync for a since beyond the history"

# --- the mesh in all four formats, one revision, one triangle count ---
counts=
for format in ply stl obj off; do
  "$ctl" mesh --format $format -o "$work/mesh.$format" >"$work/mesh.out" 2>&1 || fail "laminactl mesh --format $format: $(cat "$work/mesh.out")"
  n=$($PY "$client" - - - triangles "$work/mesh.$format") || fail "$format: $n"
  counts="$counts $n"
done
echo "mesh triangles (ply stl obj off):$counts"
[ "$(echo $counts | tr ' ' '\n' | sort -u | wc -l)" -eq 1 ] || fail "the four formats differ in triangles:$counts"
[ "$(echo $counts | cut -d' ' -f1)" -gt 0 ] || fail "an empty mesh"

# --- bad plans: the config reader's errors, with the body's line ---
echo '{"levels": 1}' >"$work/bad1.json"
LAMINA_TOKEN=$operator "$ctl" scan start --config "$work/bad1.json" >"$work/bad1" 2>&1; rc=$?
[ $rc -eq 3 ] || fail "levels = 1: exit $rc, expected 3"
grep -q 'levels: request body:1: scan.levels: must be in \[2, 100000\] (got 1)' "$work/bad1" || fail "levels = 1: $(cat "$work/bad1")"
printf '{\n "spacnig": 2}\n' >"$work/bad2.json"
LAMINA_TOKEN=$operator "$ctl" scan start --config "$work/bad2.json" >"$work/bad2" 2>&1
grep -q "request body:2: scan.spacnig: unknown option (did you mean 'spacing'?)" "$work/bad2" || fail "typo: $(cat "$work/bad2")"
echo '{"z_max": 160}' >"$work/bad3.json"
LAMINA_TOKEN=$operator "$ctl" scan start --config "$work/bad3.json" >"$work/bad3" 2>&1
grep -q "422.*z_max.*clearance_z" "$work/bad3" || fail "z_max above the clearance: $(cat "$work/bad3")"

# --- scan 2: no plan, so the configured one; pause, resume, abort ---
py events "$work/events2.json" 300 >"$work/client2.out" 2>&1 &
client_pid=$!
for _ in $(seq 300); do grep -q subscribed "$work/client2.out" 2>/dev/null && break; sleep 0.1; done
LAMINA_TOKEN=$operator "$ctl" scan start >"$work/start2" 2>&1 || fail "scan start: $(cat "$work/start2")"
# Started after the scan: a watch started before it would see the first
# scan's done and end at once.
"$ctl" watch >"$work/watch2.out" 2>&1 &
watch_pid=$!
[ "$(status_field "s['plan'].get('levels'), s['plan'].get('spacing')")" = "(None, 8.0)" ] ||
  fail "the second scan kept the first one's plan: $(status_field "s['plan']")"
wait_state scanning refining || fail "scan 2 did not start"
for _ in $(seq 1200); do [ "$(status_field "s['levels_done']")" -ge 1 ] && break; sleep 0.1; done  # mid-scan
LAMINA_TOKEN=$operator "$ctl" pause >"$work/pause" 2>&1 || fail "pause: $(cat "$work/pause")"
wait_state paused || fail "pause did not pause"
LAMINA_TOKEN=$operator "$ctl" resume >"$work/resume" 2>&1 || fail "resume: $(cat "$work/resume")"
wait_state scanning refining || fail "resume did not resume"
LAMINA_TOKEN=$operator "$ctl" abort >"$work/abort" 2>&1 || fail "abort: $(cat "$work/abort")"
wait_state aborted || fail "abort did not abort"
wait $watch_pid; rc=$?
[ $rc -eq 7 ] || fail "watch of an aborted scan: exit $rc, expected 7"
grep -q "state: paused" "$work/watch2.out" && grep -q "state: aborted" "$work/watch2.out" ||
  fail "watch did not show pause and abort: $(grep state "$work/watch2.out")"
wait $client_pid || fail "the Python client, scan 2: $(grep FAIL "$work/client2.out" | head -5)"
$PY -c "import json,sys; s=json.load(open(sys.argv[1]))['states']; sys.exit(not {'paused','aborted'} <= set(s))" "$work/events2.json" ||
  fail "the event stream did not carry pause and abort"
planned=$(status_field "s['levels_planned']")
[ "$planned" -ge $configured_levels ] || fail "scan 2 planned $planned levels, not the configured $configured_levels"

kill -0 "$server_pid" 2>/dev/null || fail "$target died"
stop_server
report=$(sanitizer_report "$work/server.log")
[ -z "$report" ] || fail "sanitizer report: $report"
[ $failures -eq 0 ] || { echo "contract $target: $failures failure(s)"; tail -n 20 "$work/server.log"; exit 1; }
echo "contract $target: PASS"
