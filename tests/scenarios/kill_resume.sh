#!/usr/bin/env bash
# Journal and resume (DESIGN.md section 5, daemon issue): a simulated
# contour-follow scan of a sphere (7 levels) is killed with SIGKILL at 20 random moments;
# each restart of `laminad --once` resumes it from the journal. Then:
#   - the scan finishes;
#   - no accepted hit is lost: every hit of a level the journal had closed
#     at any kill is still in the journal at the end, bit for bit;
#   - the final mesh is byte-identical to that of an uninterrupted scan with
#     the same seed, with the same hit count and the same levels (z,
#     contours, points).
# The kill moments come from LAMINA_KILL_SEED (printed, so a failure can be
# replayed).
set -u
build=${1:?usage: kill_resume.sh BUILD_DIR}
PY=/usr/bin/python3
laminad=$(find "$build" -type f -name laminad -perm -u+x | head -n 1)
[ -n "$laminad" ] || { echo "FAIL: laminad not built under $build"; exit 1; }
work=$(mktemp -d)
pid=
cleanup() { [ -n "$pid" ] && kill -9 "$pid" 2>/dev/null; wait 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
seed=${LAMINA_KILL_SEED:-$(date +%s)}
echo "kill moments from LAMINA_KILL_SEED=$seed"
RANDOM=$seed

config() {  # config STATE_DIR
  cat <<EOF
[daemon]
listen = "127.0.0.1:0"
state_dir = "$1"
log_level = "warn"
[machine]
driver = "sim"
envelope_min = [0, 0, 0]
envelope_max = [300, 300, 200]
clearance_z = 150
timeout_s = 10
home_on_start = true
[probe]
stylus_radius = 1.0
[scan]
z_min = 2.0
z_max = 38.0
spacing = 6.0
strategy = "contour-follow"
point_spacing = 4.0
region_min = [110, 110]
region_max = [190, 190]
adaptive = true
max_refine_depth = 2
[sim]
object = "sphere:20"
place = [150, 150, 0]
noise = 0.002
seed = 7
time_scale = 500
EOF
}

# journal.py JOURNAL: one line per hit of a closed level, "level seq x y z dx dy dz"
# (doubles as hex bits), in journal order; the last record that parses ends it.
# journal.py JOURNAL --ended: exit 0 when the journal holds a ScanEnd.
# journal.py JOURNAL --progress: the hits of closed levels and of the open one.
cat >"$work/journal.py" <<'EOF'
import struct, sys, zlib
data = open(sys.argv[1], 'rb').read()
assert data[:8] == b'LAMJRNL1', 'not a journal'
i, hits, closed, ended = 8, {}, set(), False
while i + 8 <= len(data):
    length, crc = struct.unpack_from('<II', data, i)
    if length == 0 or i + 8 + length > len(data): break
    body = data[i + 8:i + 8 + length]
    if zlib.crc32(body, zlib.crc32(data[i:i + 4])) != crc: break
    kind = body[0]
    if kind == 2:    # LevelStart: a level (re)starts, its earlier hits are void
        level = struct.unpack_from('<I', body, 1)[0]
        hits[level] = []
        closed.discard(level)
    elif kind == 3:  # Hit
        level, seq = struct.unpack_from('<II', body, 1)
        hits.setdefault(level, []).append('%d %d %s' % (level, seq, body[9:57].hex()))
    elif kind == 4:  # LevelEnd
        closed.add(struct.unpack_from('<I', body, 1)[0])
    elif kind == 8:  # ScanEnd
        ended = True
    i += 8 + length
if '--ended' in sys.argv: sys.exit(0 if ended else 1)
if '--progress' in sys.argv:
    print(sum(len(h) for h in hits.values()))
    sys.exit(0)
for level in sorted(closed):
    for h in hits[level]: print(h)
EOF

run() {  # run STATE OUT: laminad --once in the background
  config "$1" >"$work/lamina.toml"
  "$laminad" --config "$work/lamina.toml" --once --out "$2" >>"$work/laminad.log" 2>&1 &
  pid=$!
}
journal_of() { ls "$1"/*/journal.lj 2>/dev/null | head -n 1; }
alive() { [ -r "/proc/$1/stat" ] && ! grep -q '^[0-9]* (.*) Z' "/proc/$1/stat" 2>/dev/null; }  # not a zombie

# --- the uninterrupted scan ---
start=$(date +%s%N)
run "$work/ref-state" "$work/ref"
wait "$pid"; status=$?; pid=
took_ms=$((($(date +%s%N) - start) / 1000000))
[ $status -eq 0 ] || { echo "FAIL: the uninterrupted scan exited $status"; tail -20 "$work/laminad.log"; exit 1; }
[ -s "$work/ref/mesh.ply" ] || { echo "FAIL: no mesh from the uninterrupted scan"; exit 1; }
echo "uninterrupted scan: ${took_ms} ms"

# --- 20 kills at random moments of the same scan ---
: >"$work/closed-at-kills"
kills=0
# Machine time runs 500 times faster than real time (time_scale), so the
# scan lasts ~15 s under ASan and 0.1 s polls resolve about one hit.
# Kill k lands once the scan's progress (hits of closed levels plus those of
# the open one) reaches the k-th of 20 sorted random points of the
# uninterrupted scan's hits, or at once if a restart is already past it: so
# the kills spread over the whole scan, at start-up, between and inside
# levels. A point past the end of the scan is never reached.
ref_hits=$($PY "$work/journal.py" "$(journal_of "$work/ref-state")" --progress)
# Points anywhere in the scan, up to its last hit: a kill after the last
# level lands while the skin is finished and the results are written, which
# happens before the journal's ScanEnd, so a restart writes them again.
targets=$($PY -c "import random,sys; random.seed(int(sys.argv[1])); print(' '.join(str(t) for t in sorted(random.randrange(1, int(sys.argv[2]) + 1) for _ in range(20))))" "$seed" "$ref_hits")
echo "kill points (of $ref_hits hits): $targets"
scan_ended() { local j; j=$(journal_of "$work/state"); [ -n "$j" ] && $PY "$work/journal.py" "$j" --ended; }
progress() { local j; j=$(journal_of "$work/state"); [ -n "$j" ] && $PY "$work/journal.py" "$j" --progress || echo 0; }
for target in $targets; do
  scan_ended && break
  run "$work/state" "$work/out"
  # Polled every 0.1 s: each poll is a python3 start, and faster polling
  # took most of a core from the tests running beside this one.
  while alive "$pid" && [ "$(progress)" -lt "$target" ]; do sleep 0.1; done
  if kill -9 "$pid" 2>/dev/null; then kills=$((kills + 1)); echo "kill $kills at $(progress) hits (point $target)"; else echo "the run ended before point $target"; fi
  wait "$pid" 2>/dev/null; pid=
  j=$(journal_of "$work/state")
  [ -n "$j" ] && $PY "$work/journal.py" "$j" >>"$work/closed-at-kills"
done
echo "killed $kills times"
[ $kills -ge 15 ] || fail "only $kills of 20 kills landed while the scan ran (the scan ended too early)"

# --- the restart that finishes it (unless a run of the loop got there) ---
if ! scan_ended; then
  run "$work/state" "$work/out"
  wait "$pid"; status=$?; pid=
  [ $status -eq 0 ] || { fail "the resumed scan exited $status"; tail -20 "$work/laminad.log"; }
fi
[ "$(ls -d "$work"/state/*/ | wc -l)" -eq 1 ] || fail "the restarts made more than one scan folder"
j=$(journal_of "$work/state")
$PY "$work/journal.py" "$j" | sort -u >"$work/closed-final"
sort -u "$work/closed-at-kills" >"$work/closed-kills-sorted"
lost=$(comm -23 "$work/closed-kills-sorted" "$work/closed-final" | wc -l)
[ "$lost" -eq 0 ] || fail "$lost hits of closed levels were lost across the restarts"
echo "hits of closed levels seen at the kills: $(wc -l <"$work/closed-kills-sorted"), all in the final journal: $((lost == 0))"

if cmp -s "$work/ref/mesh.ply" "$work/out/mesh.ply"; then
  echo "final mesh identical to the uninterrupted scan's ($(stat -c %s "$work/out/mesh.ply") bytes)"
else
  fail "the final mesh differs from the uninterrupted scan's"
fi
levels() { $PY -c "import json,sys; r=json.load(open(sys.argv[1])); print(r['hits'], [(round(l['z'],6), l['contours'], l['points']) for l in r['levels']])" "$1"; }
ref_levels=$(levels "$work/ref/report.json" 2>&1); out_levels=$(levels "$work/out/report.json" 2>&1)
[ "$ref_levels" = "$out_levels" ] || fail "hits and levels (z, contours, points) differ: uninterrupted $ref_levels; resumed $out_levels"

if [ $failures -gt 0 ]; then
  echo "--- laminad log (tail) ---"; tail -30 "$work/laminad.log"
  echo "$failures failure(s); replay with LAMINA_KILL_SEED=$seed"
  exit 1
fi
echo "PASS"
