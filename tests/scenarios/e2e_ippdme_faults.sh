#!/usr/bin/env bash
# End to end, an I++ DME controller that fails mid-scan (issue 19):
# lamina-sim --protocol ippdme serves a cylinder on loopback TCP, laminad
# scans it through the I++ DME driver, and the server
#   link-dropped  drops the link mid-scan       (--fault disconnect-commands=N)
#   garbage       answers garbage mid-scan      (--fault corrupt=P: its tags and markers)
#   severity-2    raises a severity-2 error     (--fault alarm-at=N: E0000 ! Error(2, 0006, ...))
# Each must:
#   - fault within 60 s: `laminad --once` exits 1 (not by a signal), its
#     last error names the server (host:port) and what it did: the link lost,
#     the garbage line, or the I++ error with its number and severity;
#   - leave no sanitizer report, log at most 200 lines, and no results;
#   - keep every hit the journal held for a closed level, bit for bit;
#   - resume and finish the scan: link-dropped and garbage by `laminad
#     --once` again on the same state (the link back; a healthy server),
#     severity-2 in the same daemon, serving its API, when an operator posts
#     /api/v1/scan/resume (ClearAllErrors on the same server); the mesh
#     is closed, of genus 0, within the level spacing of the cylinder.
set -u
build=${1:?usage: e2e_ippdme_faults.sh BUILD_DIR}
source "$(dirname "$0")/e2e_lib.sh"
e2e_setup "$build"
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
k_bound_s=60
object=cylinder:20,40
place=150,150,0
spacing=4.0
daemon_pid=

# An operator token (the resume is a POST) and the viewer token of e2e_lib.
e2e_tokens
operator=$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')
echo "operator $(printf '%s' "$operator" | sha256sum | cut -d' ' -f1)" >>"$work/tokens"
cleanup() { [ -n "$daemon_pid" ] && kill -9 "$daemon_pid" 2>/dev/null; e2e_cleanup; }
trap cleanup EXIT

# journal.py JOURNAL: one line per hit of a closed level (level, sequence,
# position and direction as hex bits), in journal order.
cat >"$work/journal.py" <<'EOF'
import struct, sys, zlib
data = open(sys.argv[1], 'rb').read()
assert data[:8] == b'LAMJRNL1', 'not a journal'
i, hits, closed = 8, {}, set()
while i + 8 <= len(data):
    length, crc = struct.unpack_from('<II', data, i)
    if length == 0 or i + 8 + length > len(data): break
    body = data[i + 8:i + 8 + length]
    if zlib.crc32(body, zlib.crc32(data[i:i + 4])) != crc: break
    kind = body[0]
    if kind == 2:    # LevelStart: the level (re)starts
        level = struct.unpack_from('<I', body, 1)[0]
        hits[level] = []
        closed.discard(level)
    elif kind == 3:  # Hit
        level, seq = struct.unpack_from('<II', body, 1)
        hits.setdefault(level, []).append('%d %d %s' % (level, seq, body[9:57].hex()))
    elif kind == 4:  # LevelEnd
        closed.add(struct.unpack_from('<I', body, 1)[0])
    i += 8 + length
for level in sorted(closed):
    for h in hits[level]: print(h)
EOF
closed_hits() { local j; j=$(ls "$1"/*/journal.lj 2>/dev/null | head -n 1); [ -n "$j" ] && $PY "$work/journal.py" "$j"; }

# make_config NAME KEY=VALUE...: $work/NAME.toml from config/ippdme.toml.
make_config() {
  local name=$1
  shift
  $PY "$here/e2e_config.py" "$source_dir/config/ippdme.toml" "$work/$name.toml" $(e2e_common_keys "$name") \
    "machine.ippdme.host=\"${sim_endpoint%:*}\"" "machine.ippdme.port=${sim_endpoint##*:}" \
    'machine.clearance_z=60' 'scan.z_min=1.0' 'scan.z_max=39.0' 'scan.levels=' "scan.spacing=$spacing" \
    'scan.point_spacing=3.0' 'scan.region_min=[110, 110]' 'scan.region_max=[190, 190]' \
    "sim.object=\"$object\"" "$@" || { fail "$name: cannot make the config"; return 1; }
}

start_sim() {  # start_sim FAULT [SEED]: lamina-sim serving the cylinder, with FAULT ("" for none)
  e2e_start_sim --object "$object" --place "$place" --protocol ippdme --listen 127.0.0.1:0 --stylus-radius 1 \
    --seed "${2:-5}" --time-scale 2000 ${1:+--fault "$1"} --log-level warn
}

# expect_fault NAME WORD...: laminad --once on $work/NAME.toml faults, and
# its last error holds the server's host:port and every WORD.
expect_fault() {
  local name=$1 out=$work/out-$1 said word
  shift
  e2e_run_daemon "$work/$name.toml" "$out" $((k_bound_s + 30))
  cp "$work/laminad.log" "$work/laminad-$name.log"
  said=$(grep -a -E 'error' "$work/laminad.log" | tail -n 1 | cat -v)
  echo "fault: $name: exit $daemon_status in $wall_s s: ${said:0:400}"
  [ "$daemon_status" -eq 1 ] || fail "$name: laminad exited $daemon_status, want 1"
  $PY -c "import sys; sys.exit(float(sys.argv[1]) > float(sys.argv[2]))" "$wall_s" "$k_bound_s" ||
    fail "$name: took $wall_s s (bound $k_bound_s s)"
  for word in "$sim_endpoint" "$@"; do
    case $said in *"$word"*) ;; *) fail "$name: its last error does not say '$word'" ;; esac
  done
  grep -aq '\] machine: ' "$work/laminad.log" || fail "$name: the machine did not open: the fault struck before the scan"
  grep -aq 'level 1/' "$work/laminad.log" || fail "$name: no level was finished before the fault"
  local lines; lines=$(wc -l <"$work/laminad.log")
  [ "$lines" -le 200 ] || fail "$name: $lines log lines (bound 200)"
  local report; report=$(sanitizer_report "$work/laminad.log")
  [ -z "$report" ] || fail "$name: sanitizer report: $report"
  [ ! -e "$out/mesh.ply" ] || fail "$name: left $out/mesh.ply"
}

# check_finished NAME MESH HITS_AT_FAULT: the scan's journal still holds
# every hit it held for a closed level at the fault, and MESH is right.
check_finished() {
  local name=$1 mesh=$2 before=$3 after check
  after=$(closed_hits "$work/state-$name")
  if [ -z "$before" ]; then fail "$name: no closed level in the journal at the fault"
  elif ! diff <(echo "$before") <(echo "$after" | head -n "$(echo "$before" | wc -l)") >/dev/null; then
    fail "$name: hits journaled before the fault were lost or changed by the resume"
  fi
  check=$("$meshcheck" "$mesh" --object "$object" --place "$place" --precision 0.05 2>&1) ||
    { fail "$name: lamina-meshcheck: $check"; return; }
  $PY - "$name" "$check" "$spacing" "$(echo "$before" | wc -l)" "$(echo "$after" | wc -l)" <<'EOF' || failures=$((failures + 1))
import json, sys
name, m, spacing = sys.argv[1], json.loads(sys.argv[2]), float(sys.argv[3])
ok = m['closed'] and m['manifold'] and m['genus'] == 0 and m['components'] == 1 and m['hausdorff_mm'] <= spacing + 0.01
print(f"resumed: {name}: {sys.argv[4]} hits of closed levels at the fault, {sys.argv[5]} at the end; "
      f"closed {m['closed']}, genus {m['genus']}, H {m['hausdorff_mm']:.3f} mm")
if not ok: print(f"FAIL: {name}: the resumed scan's mesh is wrong"); sys.exit(1)
EOF
}

# --- the link dropped mid-scan; it comes back, and a restart resumes ---
# After 4,000 commands: the first level (the way out from home and the
# search for the part) takes more than 1,500 since issue 16's walk.
start_sim "disconnect-commands=4000,reconnect-after=2" || exit 1
make_config link-dropped && expect_fault link-dropped "closed the connection"
before=$(closed_hits "$work/state-link-dropped")
e2e_run_daemon "$work/link-dropped.toml" "$work/out-link-dropped" 300
[ "$daemon_status" -eq 0 ] || fail "link-dropped: the resumed scan exited $daemon_status: $(tail -n 3 "$work/laminad.log")"
grep -aq 'resuming ' "$work/laminad.log" || fail "link-dropped: the restart did not resume the scan"
check_finished link-dropped "$work/out-link-dropped/mesh.ply" "$before"
e2e_stop_sim

# --- garbage mid-scan; a restart on a healthy server resumes ---
# corrupt= damages bytes at random (seeded): a strike before the first level
# closes leaves nothing journaled to check. With issue 16's walk the first
# level (the way out from home, the search for the part) sends far more
# than the others, so 4e-5 struck there for seeds 5 and 7; at 2e-5 seeds 3
# and 7 strike mid-scan. Any seed that does is as good.
start_sim "corrupt=0.00002" 7 || exit 1
make_config garbage && expect_fault garbage "garbage from the server"
before=$(closed_hits "$work/state-garbage")
e2e_stop_sim
start_sim "" || exit 1
make_config garbage  # the new server's port
e2e_run_daemon "$work/garbage.toml" "$work/out-garbage" 300
[ "$daemon_status" -eq 0 ] || fail "garbage: the resumed scan exited $daemon_status: $(tail -n 3 "$work/laminad.log")"
check_finished garbage "$work/out-garbage/mesh.ply" "$before"
e2e_stop_sim

# --- a severity-2 error mid-scan; the operator resumes the same daemon ---
start_sim "alarm-at=4000" || exit 1
make_config severity-2
"$laminad" --config "$work/severity-2.toml" >"$work/laminad-severity-2.log" 2>&1 &
daemon_pid=$!
url=
for _ in $(seq 600); do
  url=$(grep -a -o -m 1 'serving the API on http://[0-9.:]*' "$work/laminad-severity-2.log" | sed 's/.* on //')
  [ -n "$url" ] && break
  sleep 0.1
done
api() { curl -s -m 5 -H "Authorization: Bearer $operator" "$@"; }
state_is() {  # state_is STATE SECONDS: waits for the scan's state; the last status in $work/status.json
  for _ in $(seq $((10 * $2))); do
    api "$url/api/v1/status" -o "$work/status.json" &&
      [ "$($PY -c "import json,sys; print(json.load(open(sys.argv[1]))['state'])" "$work/status.json" 2>/dev/null)" = "$1" ] &&
      return 0
    sleep 0.1
  done
  return 1
}
if [ -z "$url" ]; then
  fail "severity-2: laminad did not serve its API"
else
  api -X POST "$url/api/v1/scan" >/dev/null
  if ! state_is fault "$k_bound_s"; then
    fail "severity-2: the scan did not fault within $k_bound_s s"
  else
    reason=$($PY -c "import json,sys; print(json.load(open(sys.argv[1])).get('fault_reason', ''))" "$work/status.json")
    echo "fault: severity-2: $reason"
    for word in "$sim_endpoint" "I++ error 0006" "severity 2"; do
      case $reason in *"$word"*) ;; *) fail "severity-2: the fault reason does not say '$word'" ;; esac
    done
    before=$(closed_hits "$work/state-severity-2")
    api -X POST "$url/api/v1/scan/resume" >/dev/null
    if ! state_is done 300; then
      fail "severity-2: the resumed scan did not finish: $(cat "$work/status.json")"
    else
      api "$url/api/v1/mesh?format=ply" -o "$work/severity-2.ply"
      check_finished severity-2 "$work/severity-2.ply" "$before"
    fi
  fi
fi
kill -TERM "$daemon_pid" 2>/dev/null
wait "$daemon_pid"; status=$?; daemon_pid=
[ $status -eq 0 ] || fail "severity-2: laminad exited $status on SIGTERM"
report=$(sanitizer_report "$work/laminad-severity-2.log" "$work/sim.err")
[ -z "$report" ] || fail "severity-2: sanitizer report: $report"
e2e_stop_sim

[ $failures -eq 0 ] || { echo "$failures failure(s)"; exit 1; }
echo PASS
