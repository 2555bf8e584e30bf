#!/usr/bin/env bash
# lamina-inspect as a user runs it (DESIGN.md 4.1, 4.9): a skin that
# lamina-reconstruct made from the levels of a cylinder, against the
# cylinder's CAD nominal in each of STL, PLY, OFF and OBJ; the nominal moved
# off and found again by best-fit; and every kind of bad input giving a
# non-zero exit and exactly one line on stderr.
set -u
build=${1:?usage: inspect_cli.sh BUILD_DIR}
inspect=$(find "$build" -type f -name lamina-inspect -perm -u+x | head -n 1)
reconstruct=$(find "$build" -type f -name lamina-reconstruct -perm -u+x | head -n 1)
[ -n "$inspect" ] || { echo "FAIL: lamina-inspect not built under $build"; exit 1; }
[ -n "$reconstruct" ] || { echo "FAIL: lamina-reconstruct not built under $build"; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# The scan: levels of a cylinder of radius 20 mm, z 2..38, 90 points each;
# its nominal: the cylinder z 0..40 with 720 facets around, in four formats
# (ASCII STL with every vertex repeated, ASCII PLY, OFF, OBJ).
python3 - "$work" <<'EOF'
import math, sys
work = sys.argv[1]
with open(f"{work}/scan.contours", "w") as f:
    f.write("lamina-contours 1\n")
    for z in range(2, 39, 2):
        f.write(f"level {z}\ncontour 90\n")
        for i in range(90):
            a = 2 * math.pi * i / 90
            f.write(f"{20 * math.cos(a):.9f} {20 * math.sin(a):.9f}\n")
n = 720
v = [(20 * math.cos(2 * math.pi * i / n), 20 * math.sin(2 * math.pi * i / n), z) for z in (0.0, 40.0) for i in range(n)]
v += [(0.0, 0.0, 0.0), (0.0, 0.0, 40.0)]
t = []
for i in range(n):
    j = (i + 1) % n
    t += [(i, j, n + j), (i, n + j, n + i), (2 * n, j, i), (2 * n + 1, n + i, n + j)]
with open(f"{work}/nominal.off", "w") as f:
    f.write(f"OFF\n{len(v)} {len(t)} 0\n")
    f.writelines(f"{x:.9f} {y:.9f} {z:.9f}\n" for x, y, z in v)
    f.writelines(f"3 {a} {b} {c}\n" for a, b, c in t)
with open(f"{work}/nominal.obj", "w") as f:
    f.writelines(f"v {x:.9f} {y:.9f} {z:.9f}\n" for x, y, z in v)
    f.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in t)
with open(f"{work}/nominal.ply", "w") as f:
    f.write(f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face {len(t)}\nproperty list uchar int vertex_indices\nend_header\n")
    f.writelines(f"{x:.9f} {y:.9f} {z:.9f}\n" for x, y, z in v)
    f.writelines(f"3 {a} {b} {c}\n" for a, b, c in t)
with open(f"{work}/nominal.stl", "w") as f:
    f.write("solid cylinder\n")
    for a, b, c in t:
        f.write("facet normal 0 0 0\nouter loop\n")
        for k in (a, b, c):
            f.write("vertex %.9f %.9f %.9f\n" % v[k])
        f.write("endloop\nendfacet\n")
    f.write("endsolid cylinder\n")
EOF
"$reconstruct" "$work/scan.contours" "$work/scan.ply" >/dev/null 2>"$work/err" || { fail "lamina-reconstruct: $(cat "$work/err")"; exit 1; }

# Against each format: every vertex on the nominal, within 1 um.
for ext in stl ply off obj; do
  out=$("$inspect" "$work/scan.ply" "$work/nominal.$ext" --tolerance -0.01,0.01 --report "$work/r_$ext.json" \
        --out "$work/c_$ext.ply" --csv "$work/i_$ext.csv" 2>"$work/err"); rc=$?
  [ $rc -eq 0 ] || { fail "nominal.$ext: exit $rc: $(cat "$work/err")"; continue; }
  echo "$out" | grep -q "(in tolerance)" || fail "nominal.$ext: summary says: $out"
  python3 - "$work/r_$ext.json" <<'EOF' || fail "nominal.$ext: report: see above"
import json, sys
r = json.load(open(sys.argv[1]))["inspection"]
for key in ("nominal", "alignment", "transform", "fit_rms_mm", "iterations", "deviation", "tolerance",
            "within_tolerance", "levels", "not_measured_area_mm2"):
    assert key in r, key
d = r["deviation"]
assert max(abs(d["min"]), abs(d["max"])) < 0.001, d
assert r["alignment"] == "none" and r["iterations"] == 0
assert r["within_tolerance"] == 1.0 and r["tolerance"] == [-0.01, 0.01]
assert len(r["levels"]) == 19, len(r["levels"])
assert all(set(("z", "min", "max", "mean")) <= set(l) for l in r["levels"])
# The nominal's top and bottom (2 x 1257 mm2) and the wall bands below z 2 and
# above z 38 (2 x 251 mm2) are not reached by vertices within 2 mm (the level spacing).
assert 2000 < r["not_measured_area_mm2"] < 3100, r["not_measured_area_mm2"]
EOF
  rows=$(($(wc -l < "$work/i_$ext.csv") - 1))
  [ "$(head -n 1 "$work/i_$ext.csv")" = "level,x,y,z,deviation_mm" ] || fail "nominal.$ext: CSV header: $(head -n 1 "$work/i_$ext.csv")"
  [ $rows -eq 1710 ] || fail "nominal.$ext: CSV has $rows rows, want 1710 (19 levels x 90 vertices)"
  grep -q "^property float quality" "$work/c_$ext.ply" || fail "nominal.$ext: coloured PLY has no quality"
  grep -q "^property uchar red" "$work/c_$ext.ply" || fail "nominal.$ext: coloured PLY has no colour"
done

# The nominal placed 0.4 mm off in x and 0.3 mm in y (bottom centre at
# 0.4,0.3,0): with none, the deviation shows it; best-fit takes it back out
# (its height and its turn about the axis are not in the vertices' reach).
out=$("$inspect" "$work/scan.ply" "$work/nominal.stl" --place 0.4,0.3,0 --report "$work/off.json" 2>"$work/err") \
  || fail "placed off: $(cat "$work/err")"
echo "$out" | grep -q "OUT of tolerance" || fail "placed off, no alignment: summary says: $out"
out=$("$inspect" "$work/scan.ply" "$work/nominal.stl" --place 0.4,0.3,0 --align best-fit --report "$work/fit.json" 2>"$work/err") \
  || fail "placed off, best-fit: $(cat "$work/err")"
python3 - "$work/off.json" "$work/fit.json" <<'EOF' || fail "placed off: report: see above"
import json, sys
off = json.load(open(sys.argv[1]))["inspection"]
fit = json.load(open(sys.argv[2]))["inspection"]
assert abs(off["deviation"]["max"] - 0.5) < 0.01 and abs(off["deviation"]["min"] + 0.5) < 0.01, off["deviation"]
t = fit["transform"]
assert len(t) == 4 and all(len(row) == 4 for row in t) and t[3] == [0, 0, 0, 1], t
assert abs(t[0][3] - 0.4) < 0.002 and abs(t[1][3] - 0.3) < 0.002 and abs(t[2][3]) < 1e-6, t
assert max(abs(fit["deviation"]["min"]), abs(fit["deviation"]["max"])) < 0.002, fit["deviation"]
assert fit["alignment"] == "best-fit" and fit["iterations"] >= 1 and fit["fit_rms_mm"] < 0.001, fit
assert fit["fit"]["constrained_directions"] == 4, fit["fit"]
EOF

# Bad input: a non-zero exit and exactly one line on stderr that says what.
expect_error() {  # NAME EXPECTED_EXIT PATTERN ARGS...
  local name=$1 want=$2 pattern=$3
  shift 3
  "$inspect" "$@" >/dev/null 2>"$work/err"; local rc=$?
  [ $rc -eq "$want" ] || fail "$name: exit $rc, want $want ($(cat "$work/err"))"
  [ "$(wc -l < "$work/err")" -eq 1 ] || fail "$name: stderr has $(wc -l < "$work/err") lines: $(cat "$work/err")"
  grep -q -- "$pattern" "$work/err" || fail "$name: stderr does not say '$pattern': $(cat "$work/err")"
}
printf 'solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n' > "$work/broken.stl"
printf 'OFF\n3 1 0\n0 0 0\n1 0 0\n2 0 0\n3 0 1 2\n' > "$work/flat.off"
expect_error "missing mesh" 3 "no such file" "$work/none.ply" "$work/nominal.stl"
expect_error "missing nominal" 3 "no such file" "$work/scan.ply" "$work/none.stl"
expect_error "broken nominal" 3 "broken.stl" "$work/scan.ply" "$work/broken.stl"
expect_error "nominal without area" 3 "flat.off" "$work/scan.ply" "$work/flat.off"
expect_error "unknown format" 3 "unknown mesh format" "$work/scan.ply" "$work/scan.contours"
expect_error "no overlap" 3 "do not overlap" "$work/scan.ply" "$work/nominal.stl" --place 500,500,0
expect_error "no overlap, best-fit" 3 "do not overlap" "$work/scan.ply" "$work/nominal.stl" --place 500,500,0 --align best-fit
expect_error "tolerance reversed" 2 "lower bound" "$work/scan.ply" "$work/nominal.stl" --tolerance 0.1,-0.1
expect_error "tolerance one number" 2 "L,U" "$work/scan.ply" "$work/nominal.stl" --tolerance 0.1
expect_error "bad alignment" 2 "none or best-fit" "$work/scan.ply" "$work/nominal.stl" --align icp
expect_error "one argument" 2 "MESH and NOMINAL" "$work/scan.ply"
expect_error "out not ply" 2 ".ply" "$work/scan.ply" "$work/nominal.stl" --out "$work/x.stl"
expect_error "unwritable report" 4 "cannot write" "$work/scan.ply" "$work/nominal.stl" --report "$work/no/dir/r.json"

if [ $failures -ne 0 ]; then
  echo "$failures failure(s)"
  exit 1
fi
echo "inspect_cli: all passed"
