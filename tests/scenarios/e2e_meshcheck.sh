#!/usr/bin/env bash
# lamina-meshcheck, the checker of the end-to-end scans, on meshes whose
# answers are known by construction: a cube against box:20,20,20 where
# lamina-sim would put it (H = 0), the same cube raised 1.5 mm (H = 1.5), a
# coarse torus (genus 1), two cubes (2 components), a cube with a face
# missing (open), one turned inside out (not outward), two crossing cubes
# (self-intersections); and bad input (exit 2, one line naming the problem).
set -u
build=${1:?usage: e2e_meshcheck.sh BUILD_DIR}
PY=/usr/bin/python3
meshcheck=$(find "$build" -type f -name lamina-meshcheck -perm -u+x | head -n 1)
[ -n "$meshcheck" ] || { echo "FAIL: lamina-meshcheck not built under $build"; exit 1; }
work=$(mktemp -d /tmp/lamina-meshcheck.XXXXXX)
trap 'rm -rf "$work"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# Writes the OFF files: cube.off (x, y in [140, 160], z in [0, 20], outward),
# raised.off (z + 1.5), two.off (the cube and a copy 30 mm away), open.off
# (no top), inside_out.off (every triangle reversed), crossing.off (the cube
# and a copy shifted by 5 mm through it), torus.off (16 x 8 quads, R 40, r 12).
$PY - "$work" <<'EOF'
import math, sys
out = sys.argv[1]
def cube(dx=0, dy=0, dz=0):
    v = [(140 + 20 * (i & 1) + dx, 140 + 20 * (i >> 1 & 1) + dy, 20 * (i >> 2 & 1) + dz) for i in range(8)]
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]  # bottom top front back left right
    t = [tr for a, b, c, d in quads for tr in ((a, b, c), (a, c, d))]
    return v, t
def merge(*meshes):
    v, t = [], []
    for mv, mt in meshes:
        t += [tuple(i + len(v) for i in tr) for tr in mt]
        v += mv
    return v, t
def write(name, mesh):
    v, t = mesh
    with open(f'{out}/{name}.off', 'w') as f:
        f.write(f'OFF\n{len(v)} {len(t)} 0\n')
        f.writelines('%r %r %r\n' % p for p in v)
        f.writelines('3 %d %d %d\n' % tr for tr in t)
write('cube', cube())
write('raised', cube(dz=1.5))
write('two', merge(cube(), cube(dx=30)))
v, t = cube(); write('open', (v, t[:2] + t[4:]))
v, t = cube(); write('inside_out', (v, [(a, c, b) for a, b, c in t]))
write('crossing', merge(cube(), cube(5, 5, 5)))
nu, nv, R, r = 16, 8, 40.0, 12.0
v = [(150 + (R + r * math.cos(2 * math.pi * j / nv)) * math.cos(2 * math.pi * i / nu),
      150 + (R + r * math.cos(2 * math.pi * j / nv)) * math.sin(2 * math.pi * i / nu),
      12 + r * math.sin(2 * math.pi * j / nv)) for i in range(nu) for j in range(nv)]
q = lambda i, j: (i % nu) * nv + j % nv
t = [tr for i in range(nu) for j in range(nv)
     for tr in ((q(i, j), q(i + 1, j), q(i + 1, j + 1)), (q(i, j), q(i + 1, j + 1), q(i, j + 1)))]
write('torus', (v, t))
EOF

# field JSON NAME: one field of the checker's JSON ("object.genus" reaches in).
field() { $PY -c "import json,sys; d=json.loads(sys.argv[1])
for k in sys.argv[2].split('.'): d = d[k]
print(str(d).lower() if isinstance(d, bool) else d)" "$1" "$2"; }
# expect FILE OBJECT 'FIELD=VALUE ...' [ARGS...]
expect() {
  local file=$1 object=$2 wants=$3 out want name value got
  shift 3
  out=$("$meshcheck" "$work/$file.off" --object "$object" "$@" 2>&1) || { fail "$file: exit $?: $out"; return; }
  for want in $wants; do
    name=${want%%=*} value=${want#*=}
    got=$(field "$out" "$name")
    case $value in
      \~*) $PY -c "import sys; sys.exit(abs(float(sys.argv[1]) - float(sys.argv[2])) > 0.01)" "$got" "${value#\~}" ||
             fail "$file: $name $got, want ${value#\~} +- 0.01" ;;
      *) [ "$got" = "$value" ] || fail "$file: $name $got, want $value" ;;
    esac
  done
  echo "ok: $file ($wants)"
}

box=box:20,20,20   # lamina-sim puts its bounding-box bottom centre at 150,150,0
expect cube "$box" 'closed=true manifold=true oriented=true outward=true self_intersections=0 components=1 genus=0 euler=2 volume=~8000 hausdorff_mm=~0 object.genus=0 object.volume=~8000' --precision 0.001
expect raised "$box" 'hausdorff_mm=~1.5' --precision 0.001
expect raised "$box" 'hausdorff_mm=~0' --place 150,150,1.5 --precision 0.001
expect cube "$box" 'hausdorff_mm=~12.247' --scale 0.5 --precision 0.001  # box:10,10,10 inside: corner to corner sqrt(5^2 + 5^2 + 10^2)
expect two "$box" 'closed=true components=2 genus=0 volume=~16000'
expect open "$box" 'closed=false boundary_edges=4 genus=-1'
expect inside_out "$box" 'closed=true outward=false volume=~-8000'
expect crossing "$box" 'components=2'
# The crossing cubes intersect each other, so the count is positive.
out=$("$meshcheck" "$work/crossing.off" --object "$box" 2>&1)
[ "$(field "$out" self_intersections)" -gt 0 ] 2>/dev/null || fail "crossing: no self-intersections reported: $out"
expect torus torus:40,12 'closed=true manifold=true components=1 genus=1 euler=0 object.genus=1 object.components=1'

# Bad input: exit 2 and one line on stderr naming the problem.
bad() {  # bad WHAT WORD ARGS...: exit 2, stderr names WORD
  local what=$1 word=$2 err status
  shift 2
  err=$("$meshcheck" "$@" 2>&1 >/dev/null); status=$?
  [ $status -eq 2 ] || fail "$what: exit $status, want 2"
  echo "$err" | grep -q -- "$word" || fail "$what: stderr does not name '$word': $err"
  [ "$(echo "$err" | grep -c 'lamina-meshcheck:')" -eq 1 ] || fail "$what: want one 'lamina-meshcheck:' line, got: $err"
}
printf 'ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n' >"$work/broken.ply"
bad "missing mesh" "$work/none.ply" "$work/none.ply" --object "$box"
bad "broken mesh" broken.ply "$work/broken.ply" --object "$box"
bad "unknown object" nothing:1 "$work/cube.off" --object nothing:1
bad "no object" --object "$work/cube.off"
bad "bad scale" --scale "$work/cube.off" --object "$box" --scale x
bad "bad place" --place "$work/cube.off" --object "$box" --place 1,2

[ $failures -eq 0 ] || { echo "$failures failure(s)"; exit 1; }
echo PASS
