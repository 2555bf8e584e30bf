#!/usr/bin/env bash
# lamina-reconstruct as a user runs it (DESIGN.md 4.1): a good contour file
# gives a closed mesh in every format and a report; each bad file gives a
# non-zero exit and exactly one line on stderr naming the file and line.
set -u
build=${1:?usage: reconstruct_cli.sh BUILD_DIR}
bin=$(find "$build" -type f -name lamina-reconstruct -perm -u+x | head -n 1)
[ -n "$bin" ] || { echo "FAIL: lamina-reconstruct not built under $build"; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# A cylinder of radius 20 mm, 5 levels, 48 points per contour, levels in any order.
{
  echo "lamina-contours 1"
  echo "# a cylinder"
  for z in 10 0 30 20 40; do
    echo "level $z"
    echo "contour 48"
    awk -v n=48 'BEGIN { for (i = 0; i < n; i++) printf "%.6f %.6f\n", 20 * cos(6.283185307179586 * i / n), 20 * sin(6.283185307179586 * i / n) }'
  done
} > "$work/cylinder.contours"
sed 's/$/\r/' "$work/cylinder.contours" > "$work/cylinder-crlf.contours"

for ext in ply off obj stl; do
  out=$("$bin" "$work/cylinder.contours" "$work/c.$ext" 2>"$work/err"); rc=$?
  [ $rc -eq 0 ] || fail "good file to .$ext: exit $rc: $(cat "$work/err")"
  [ -s "$work/c.$ext" ] || fail "good file to .$ext: no output file"
  [ -s "$work/err" ] && fail "good file to .$ext: stderr not empty: $(cat "$work/err")"
  echo "$out" | grep -q "closed manifold" || fail "good file to .$ext: summary says: $out"
done
head -c 3 "$work/c.ply" | grep -q ply || fail "PLY output has no ply magic"
grep -q "^format binary_little_endian 1.0" "$work/c.ply" || fail "PLY output is not binary little endian"
[ "$(head -n 1 "$work/c.off")" = "OFF" ] || fail "OFF output has no OFF header"

"$bin" "$work/cylinder-crlf.contours" "$work/crlf.ply" --report "$work/r.json" >/dev/null 2>"$work/err" \
  || fail "CRLF file: $(cat "$work/err")"
[ -s "$work/r.json" ] || fail "no report written"
if command -v python3 >/dev/null; then
  python3 - "$work/r.json" <<'PY' || fail "report content"
import json, sys
r = json.load(open(sys.argv[1]))
t = r["topology"]
assert t["closed"] and t["manifold"] and t["genus"] == 0 and t["components"] == 1, t
assert t["self_intersections"] == 0, t
assert len(r["levels"]) == 5 and len(r["slabs"]) == 4, (len(r["levels"]), len(r["slabs"]))
assert all(s["transitions"] and s["transitions"][0]["kind"] for s in r["slabs"]), r["slabs"]
assert r["ambiguous_slabs"] == [], r["ambiguous_slabs"]
# The form laminad's report.json shares (reconstruct/report_json.hpp).
for i, s in enumerate(r["slabs"]):
    assert s["index"] == i and not s["ambiguous"], s
for l in r["levels"]:
    assert isinstance(l["repairs"], int) and l["repairs"] == sum(l["repair_details"].values()), l
assert r["finished"] and r["triangles"] == r["mesh"]["triangles"] > 0, r
import math
v = math.pi * 20 * 20 * 40
assert 0.97 * v < r["volume_mm3"] <= v * 1.0001, (r["volume_mm3"], v)
assert r["area_mm2"] > 0 and r["timings_ms"]["total"] >= 0
PY
else
  for key in '"slabs"' '"ambiguous_slabs"' '"genus"' '"closed": true' '"volume_mm3"' '"timings_ms"'; do
    grep -q "$key" "$work/r.json" || fail "report lacks $key"
  done
fi

# bad NAME EXPECTED_STDERR_FRAGMENT ARGS...: non-zero exit, one stderr line with the fragment.
bad() {
  local name=$1 fragment=$2; shift 2
  local rc lines
  "$bin" "$@" >"$work/out" 2>"$work/err"; rc=$?
  lines=$(wc -l < "$work/err")
  [ $rc -ne 0 ] || fail "$name: exit 0"
  [ "$lines" -eq 1 ] || fail "$name: $lines stderr lines: $(cat "$work/err")"
  grep -qF -- "$fragment" "$work/err" || fail "$name: stderr lacks '$fragment': $(cat "$work/err")"
}
write() { printf "$2" > "$work/$1"; }

write header.contours 'lamina-contour 1\nlevel 0\n'
bad "bad header" "header.contours:1: expected the header" "$work/header.contours" "$work/o.ply"
write nan.contours 'lamina-contours 1\nlevel 0\ncontour 3\n0 0\n1 nan\n0 1\n'
bad "NaN" "nan.contours:5: y coordinate 'nan' is not a finite number" "$work/nan.contours" "$work/o.ply"
write short.contours 'lamina-contours 1\nlevel 0\ncontour 4\n0 0\n1 0\n0 1\n'
bad "truncated" "short.contours:6: the input ends inside the contour of line 3" "$work/short.contours" "$work/o.ply"
write count.contours 'lamina-contours 1\nlevel 0\ncontour 4\n0 0\n1 0\n0 1\nlevel 1\n'
bad "wrong count" "count.contours:7: the contour of line 3 declares 4 points" "$work/count.contours" "$work/o.ply"
write dup.contours 'lamina-contours 1\nlevel 1\ncontour 3\n0 0\n1 0\n0 1\nlevel 1\n'
bad "duplicate z" "dup.contours:7: level z = 1 repeats the level of line 2" "$work/dup.contours" "$work/o.ply"
write garbage.contours 'lamina-contours 1\nlevel 0\ncontour 3\n0 0\n1 0\n0 1 2\n'
bad "trailing garbage" "garbage.contours:6: unexpected '2'" "$work/garbage.contours" "$work/o.ply"
write bowtie.contours 'lamina-contours 1\nlevel 0\ncontour 4\n0 0\n1 1\n1 0\n0 1\nlevel 1\ncontour 3\n0 0\n1 0\n0 1\n'
bad "self-intersecting contour" "bowtie.contours:3:" "$work/bowtie.contours" "$work/o.ply"
write one.contours 'lamina-contours 1\nlevel 0\ncontour 3\n0 0\n1 0\n0 1\n'
bad "one level" "one.contours" "$work/one.contours" "$work/o.ply"
bad "missing input" "missing.contours: cannot open" "$work/missing.contours" "$work/o.ply"
bad "unknown output format" "unknown mesh format '.vtk'" "$work/cylinder.contours" "$work/o.vtk"
bad "unwritable output" "no/such/dir/o.ply" "$work/cylinder.contours" "$work/no/such/dir/o.ply"
bad "no arguments" "expected IN.contours"
bad "report without file" "--report needs a file name" "$work/cylinder.contours" "$work/o.ply" --report
[ -e "$work/o.ply" ] && fail "a failed run left an output file"

echo "reconstruct_cli: $failures failure(s)"
[ $failures -eq 0 ]
