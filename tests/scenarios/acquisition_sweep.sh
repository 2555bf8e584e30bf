#!/usr/bin/env bash
# Parts, places and turns nobody tuned the acquisition on (issue 16): N scans
# of a part drawn at random (a development mesh at a random size, or a torus,
# a box, a cylinder, stood up or lying), turned by a random angle about z
# (and, for a third of them, 90 degrees about x first) and put anywhere in
# the 240 x 240 mm region, sometimes beside a second part. Each goes through
# e2e_acquisition.sh with the in-process machine and is judged the same way;
# one line per scan, then the tally. Not run by CI (it has no fixed answer):
#
#   tests/scenarios/acquisition_sweep.sh BUILD_DIR [N] [FIRST_SEED]
set -u
build=${1:?usage: acquisition_sweep.sh BUILD_DIR [N] [FIRST_SEED]}
count=${2:-10}
first=${3:-1000}
here=$(cd "$(dirname "$0")" && pwd)
meshes=$(cd "$build" && pwd)/cgal-data/data/meshes
pass=0 fail=0 skip=0
for ((seed = first; seed < first + count; ++seed)); do
  scene=$(/usr/bin/python3 - "$seed" "$meshes" <<'EOF'
import random, sys
r = random.Random(int(sys.argv[1])); meshes = sys.argv[2]
def body(where, sizes=(50, 70, 90, 110)):
    kind = r.choice(['mesh', 'mesh', 'mesh', 'torus', 'box', 'cylinder'])
    if kind == 'mesh':
        name = r.choice(['sphere966', 'handle', 'rotor_small', 'knot1', 'femur', 'elephant', 'couplingdown'])
        spec, size = f'{meshes}/{name}.off', r.choice(sizes)
    elif kind == 'torus':
        R = r.uniform(15, 35 if len(sizes) > 2 else 25); spec, size = f'torus:{R:.1f},{r.uniform(5, R * 0.6):.1f}', 0
    elif kind == 'box':
        spec, size = f'box:{r.uniform(10, 60):.1f},{r.uniform(10, 60):.1f},{r.uniform(10, 50):.1f}', 0 if len(sizes) > 2 else 0
    else:
        spec, size = f'cylinder:{r.uniform(5, 30):.1f},{r.uniform(10, 60):.1f}', 0
    turn = f'{r.uniform(0, 360):.1f}'
    if r.random() < 0.33:
        turn = f'x90+{turn}'
    return f'{spec}:{size}:{turn}:{where}'
if r.random() < 0.3:
    print(body('85,150', (50, 70)), body('205,150', (50, 70)))
else:
    print(body('random'))
EOF
)
  out=$(LAMINA_E2E_SEED=$seed LAMINA_E2E_SCENE="$scene" bash "$here/e2e_acquisition.sh" "$build" sim scene random 2>&1)
  status=$?
  line=$(echo "$out" | grep -m 1 '^acquisition:')
  fails=$(echo "$out" | grep '^FAIL' | tr '\n' ' ')
  case $status in
    0) pass=$((pass + 1)); verdict=PASS ;;
    77) skip=$((skip + 1)); verdict=SKIP ;;
    *) fail=$((fail + 1)); verdict=FAIL ;;
  esac
  echo "seed $seed $verdict: $scene"
  echo "  $line"
  [ -n "$fails" ] && echo "  $fails"
done
echo "sweep: $pass passed, $fail failed, $skip skipped of $count"
[ "$fail" -eq 0 ]
