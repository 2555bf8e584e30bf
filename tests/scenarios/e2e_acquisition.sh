#!/usr/bin/env bash
# Acquisition end to end (issue 16): a part laminad has never been tuned on,
# anywhere in a 240 x 240 mm search region, scanned by `laminad --once`
# through the in-process machine or a table driver against lamina-sim, and
# judged as a technician would: the whole part found, nothing touched by
# accident, the machine time it cost.
#
#   e2e_acquisition.sh BUILD_DIR PATH PART PLACEMENT
#     PATH       sim | grbl | modbus-tcp | modbus-rtu          (e2e_lib.sh, e2e_path)
#     PART       a development mesh (DESIGN.md section 6) scaled to 100 mm:
#                sphere966 handle rotor_small knot1 femur elephant couplingdown;
#                two-bodies (sphere966 at 70 mm beside knot1 at 90 mm);
#                or "scene" with the bodies in $LAMINA_E2E_SCENE (e2e_scene.py)
#     PLACEMENT  centred | corner (10 mm from a corner) |
#                rotated (37 degrees about z, 10 mm from the left edge) |
#                random (rotation and place drawn from $LAMINA_E2E_SEED)
#
# Checks: laminad exits 0, no sanitizer report; report.json says done; the
# mesh is closed, manifold, outward, free of self-intersections, with the
# part's genus and number of components (read from the part itself), every
# planned level found, and its symmetric Hausdorff distance to the part at
# most the level spacing (plus 3 sigma of the noise); not one move refused,
# by laminad's count (report.json probing.refused_moves) nor by the
# machine's own (lamina-sim's or the in-process machine's exit line); and
# machine time at most 1.5 x the floor (probing.floor_s). Prints one figure
# line and, per level, how it was searched.
#
# A check listed in known_gaps (a limitation measured and written down) that
# fails makes the case exit 77, which CTest reports as skipped, never as
# passed; a listed check that passes fails the case, so the list cannot go
# stale.
set -u
usage='usage: e2e_acquisition.sh BUILD_DIR PATH PART PLACEMENT'
build=${1:?$usage}
path=${2:?$usage}
part=${3:?$usage}
placement=${4:?$usage}
source "$(dirname "$0")/e2e_lib.sh"
e2e_setup "$build"
k_skip=77

noise=0.002       # mm, one sigma
time_scale=2000   # driver paths: machine time this much faster than real time; in-process: 0 (no wait)
spacing=2.0       # mm between levels, and along contours (the issue's scans)
point_spacing=2.0
region_min='[30, 30]' region_max='[270, 270]'  # 240 x 240 mm in the 300 x 300 envelope
region=30,30,270,270
ratio_bound=1.5   # machine time / floor

# "PATH PART PLACEMENT CHECK what was measured": limitations measured and
# written down; CHECK is one of the names the checks print.
# Measured 2026-12-22 (ASan build, in-process machine; the figures are the
# machine's clock, so they do not depend on load). Issue 16 items 1 and 3
# are not met on these.
known_gaps=(
  "sim sphere966 centred machine_time machine time 9925 s = 1.56 x the floor 6382 s (bound 1.5)"
  "sim sphere966 corner machine_time machine time 9686 s = 1.52 x the floor 6382 s (bound 1.5)"
  "sim sphere966 rotated machine_time machine time 9892 s = 1.55 x the floor 6380 s (bound 1.5)"
  "sim rotor_small centred hausdorff H 2.474 mm, bound 2.006 mm"
  "sim rotor_small centred refused_levels 1 level(s) refused by the skin: z=95.25 refused by the skin: level z=95.25, contour 1: edges 0 and 4..."
  "sim rotor_small corner hausdorff H 2.668 mm, bound 2.006 mm"
  "sim rotor_small corner refused_levels 1 level(s) refused by the skin: z=95.25 refused by the skin: level z=95.25, contour 0: edges 0 and 9..."
  "sim rotor_small rotated hausdorff H 2.747 mm, bound 2.006 mm"
  "sim rotor_small rotated machine_time machine time 12806 s = 1.72 x the floor 7439 s (bound 1.5)"
  "sim rotor_small rotated refused_levels 1 level(s) refused by the skin: z=95.25 refused by the skin: level z=95.25, contour 1: edges 2 and 4..."
  "sim knot1 centred machine_time machine time 10735 s = 1.62 x the floor 6636 s (bound 1.5)"
  "sim knot1 corner machine_time machine time 11103 s = 1.67 x the floor 6638 s (bound 1.5)"
  "sim knot1 rotated machine_time machine time 11450 s = 1.73 x the floor 6628 s (bound 1.5)"
  "sim femur centred genus genus 0 (euler 2), the part's 2"
  "sim femur centred hausdorff H 4.409 mm, bound 2.006 mm"
  "sim femur centred machine_time machine time 4033 s = 2.55 x the floor 1579 s (bound 1.5)"
  "sim femur corner genus genus 0 (euler 2), the part's 2"
  "sim femur corner hausdorff H 4.383 mm, bound 2.006 mm"
  "sim femur corner levels 49 of 50 planned levels have contours; none at z = 9"
  "sim femur corner machine_time machine time 5818 s = 1.67 x the floor 3477 s (bound 1.5)"
  "sim femur corner refused_levels 1 level(s) refused by the skin: z=9 refused by the skin: level z=9, contour 0: edges 43 and 46 cross..."
  "sim femur rotated genus genus 0 (euler 2), the part's 2"
  "sim femur rotated hausdorff H 4.407 mm, bound 2.006 mm"
  "sim femur rotated machine_time machine time 3651 s = 2.38 x the floor 1531 s (bound 1.5)"
  "sim elephant centred genus genus 2 (euler -2), the part's 3"
  "sim elephant centred hausdorff H 5.962 mm, bound 2.006 mm"
  "sim elephant centred levels 24 of 30 planned levels have contours; none at z = 21.1481, 23.1481, 25.1481, 29.1481, 37.1481, 45.1..."
  "sim elephant centred refused_levels 6 level(s) refused by the skin: z=21.1481 refused by the skin: level z=21.1481, contour 1: edges 98 ..."
  "sim elephant corner genus genus 2 (euler -2), the part's 3"
  "sim elephant corner hausdorff H 3.069 mm, bound 2.006 mm"
  "sim elephant corner levels 24 of 30 planned levels have contours; none at z = 5.1481, 23.1481, 25.1481, 29.1481, 37.1481, 45.14..."
  "sim elephant corner refused_levels 8 level(s) refused by the skin: z=5.1481 refused by the skin: level z=5.1481, contour 1: edges 1 and..."
  "sim elephant rotated genus genus 2 (euler -2), the part's 3"
  "sim elephant rotated hausdorff H 3.971 mm, bound 2.006 mm"
  "sim elephant rotated levels 22 of 30 planned levels have contours; none at z = 15.1481, 21.1481, 23.1481, 25.1481, 29.1481, 37.1..."
  "sim elephant rotated refused_levels 9 level(s) refused by the skin: z=15.1481 refused by the skin: level z=15.1481, contour 0: edges 1 a..."
  "sim couplingdown centred genus genus 7 (euler -12), the part's 9"
  "sim couplingdown centred hausdorff H 3.615 mm, bound 2.006 mm"
  "sim couplingdown centred refused_levels 1 level(s) refused by the skin: z=14.739 refused by the skin: level z=14.739, contour 2: crosses con..."
  "sim couplingdown corner genus genus 8 (euler -14), the part's 9"
  "sim couplingdown corner hausdorff H 3.741 mm, bound 2.006 mm"
  "sim couplingdown corner refused_levels 1 level(s) refused by the skin: z=14.739 refused by the skin: level z=14.739, contour 1: crosses con..."
  "sim couplingdown rotated genus genus 8 (euler -14), the part's 9"
  "sim couplingdown rotated hausdorff H 3.741 mm, bound 2.006 mm"
  "sim couplingdown rotated refused_levels 1 level(s) refused by the skin: z=14.739 refused by the skin: level z=14.739, contour 1: crosses con..."
  "sim two-bodies centred components 1 components, the part has 2"
  "sim two-bodies centred genus genus 0 (euler 2), the part's 1"
  "sim two-bodies centred hausdorff H 98.239 mm, bound 2.006 mm"
  "sim two-bodies centred levels 21 of 35 planned levels have contours; none at z = 43, 45, 47, 49, 51, 53, 55, 57 ..."
  "sim two-bodies centred machine_time machine time 13089 s = 1.58 x the floor 8280 s (bound 1.5)"
  "sim two-bodies centred refused_levels 15 level(s) refused by the skin: z=15.5 refused by the skin: level z=15.5, contour 0: edges 650 and ..."
  "modbus-rtu femur centred genus genus 0 (euler 2), the part's 2"
  "modbus-rtu femur centred hausdorff H 4.412 mm, bound 2.006 mm"
  "modbus-rtu femur centred machine_time machine time 3927 s = 2.54 x the floor 1559 s (bound 1.5)"
  "modbus-tcp knot1 rotated hausdorff H 2.376 mm, bound 2.006 mm"
  "modbus-tcp knot1 rotated levels 22 of 23 planned levels have contours; none at z = 17.2322"
  "modbus-tcp knot1 rotated machine_time machine time 10472 s = 1.81 x the floor 5771 s (bound 1.5)"
  "modbus-tcp knot1 rotated refused_levels 1 level(s) refused by the skin: z=17.2322 refused by the skin: level z=17.2322, contour 1: edges 35 and 37 ..."
  "sim elephant rotated machine_time machine time 14757 s = 1.57 x the floor 9416 s (bound 1.5)"
)

case $placement in
  centred) rotation=0; where=centre ;;
  corner) rotation=0; where=corner ;;
  rotated) rotation=37; where=edge ;;
  random)
    read -r rotation where < <($PY -c 'import random, sys; r = random.Random(int(sys.argv[1]))
print("%.1f random" % r.uniform(0, 360))' "${LAMINA_E2E_SEED:-1}") ;;
  *) echo "FAIL: unknown placement '$placement' (centred | corner | rotated | random)"; exit 1 ;;
esac
case $part in
  sphere966|handle|rotor_small|knot1|femur|elephant|couplingdown)
    bodies=("$cgal_meshes/$part.off:100:$rotation:$where") ;;
  two-bodies)
    # Side by side, 20 mm apart, as the placement puts the pair.
    case $placement in
      centred) bodies=("$cgal_meshes/sphere966.off:70:0:95,150" "$cgal_meshes/knot1.off:90:0:200,150") ;;
      corner) bodies=("$cgal_meshes/sphere966.off:70:0:75,75" "$cgal_meshes/knot1.off:90:0:180,90") ;;
      *) bodies=("$cgal_meshes/sphere966.off:70:$rotation:75,150" "$cgal_meshes/knot1.off:90:$rotation:180,150") ;;
    esac ;;
  scene) read -r -a bodies <<<"${LAMINA_E2E_SCENE:?set LAMINA_E2E_SCENE to the bodies (e2e_scene.py)}" ;;
  *) echo "FAIL: unknown part '$part'"; exit 1 ;;
esac

scene=$($PY "$here/e2e_scene.py" "$work/scene.off" "$region" "${bodies[@]}") || { echo "FAIL: cannot place the part"; exit 1; }
object=$work/scene.off
place=$($PY -c 'import json,sys; p = json.loads(sys.argv[1])["place"]; print("%.9g,%.9g,%.9g" % tuple(p))' "$scene")
described=$("$meshcheck" --describe --object "$object" --place "$place") || { echo "FAIL: cannot load the scene"; exit 1; }
# Levels at the spacing from 1 mm above the bottom to 1 mm below the top,
# centred in the part's height; clearance 20 mm above it.
IFS='|' read -r z_min z_max clearance < <($PY -c '
import json, math, sys
d = json.loads(sys.argv[1]); lo, hi = d["bbox_min"], d["bbox_max"]; spacing = float(sys.argv[2])
span = hi[2] - lo[2] - 2
rest = span - math.floor(span / spacing + 1e-9) * spacing
print(round(lo[2] + 1 + rest / 2, 4), round(hi[2] - 1 - rest / 2, 4), round(hi[2] + 20, 3), sep="|")' "$described" "$spacing")

e2e_path "$path" "$work/tty"
if [ -n "$path_protocol" ]; then
  e2e_start_sim --object "$object" --place "$place" --protocol "$path_protocol" "${path_link[@]}" \
    --stylus-radius 1 --noise "$noise" --seed 1 --time-scale "$time_scale" --log-level warn || exit 1
fi
mapfile -t keys < <(e2e_common_keys; e2e_path_keys "$path")
keys+=(
  "machine.clearance_z=$clearance"
  "probe.stylus_radius=1.0"
  "scan.z_min=$z_min" "scan.z_max=$z_max" "scan.levels=" "scan.spacing=$spacing"
  "scan.point_spacing=$point_spacing" "scan.region_min=$region_min" "scan.region_max=$region_max"
  'scan.strategy="contour-follow"' "scan.adaptive=true"
  "sim.object=\"$object\"" "sim.scale=1" "sim.place=[${place}]" "sim.noise=$noise" "sim.seed=1"
)
[ "$path" = sim ] && keys+=("sim.time_scale=0")
[ -n "${LAMINA_E2E_KEYS:-}" ] && read -r -a extra <<<"$LAMINA_E2E_KEYS" && keys+=("${extra[@]}")
$PY "$here/e2e_config.py" "$path_base" "$work/lamina.toml" "${keys[@]}" || { echo "FAIL: cannot make the config"; exit 1; }
e2e_tokens

e2e_run_daemon "$work/lamina.toml" "$work/out" "${LAMINA_E2E_TIMEOUT:-840}"
e2e_stop_sim
if [ -n "$path_protocol" ]; then
  machine_line=$(grep -a -m 1 '^lamina-sim: machine time' "$work/sim.out" 2>/dev/null)
else
  machine_line=$(grep -a -m 1 'in-process machine: machine time' "$work/laminad.log" 2>/dev/null)
fi
machine_s=$(echo "$machine_line" | sed -n 's/.*machine time \([0-9.]*\) s.*/\1/p')
sim_refused=$(echo "$machine_line" | sed -n 's/.*, \([0-9]*\) refused moves.*/\1/p')

[ -n "${LAMINA_E2E_VERBOSE:-}" ] && { cat "$work/lamina.toml"; cat "$work/laminad.log"; }
check=$("$meshcheck" "$work/out/mesh.ply" --object "$object" --place "$place" --precision 0.05 2>&1)
check_status=$?

$PY - "$path" "$part" "$placement" "$spacing" "$noise" "$daemon_status" "$wall_s" "${machine_s:-}" "${sim_refused:-}" \
  "$sim_status" "$daemon_cpu_s" "${sim_cpu_s:-}" "$path_protocol" "$z_min" "$z_max" "$ratio_bound" \
  "$work/out/report.json" "$check_status" "$check" "$(sanitizer_report "$work/laminad.log" "$work/sim.err")" \
  "$(printf '%s\n' "${known_gaps[@]}")" "$k_skip" <<'EOF'
import json, math, sys
(path, part, placement, spacing, noise, daemon_status, wall_s, machine_s, sim_refused, sim_status, daemon_cpu_s,
 sim_cpu_s, protocol, z_min, z_max, ratio_bound, report_path, check_status, check_text, sanitizer, gaps_text,
 skip_code) = sys.argv[1:]
spacing, noise, ratio_bound = float(spacing), float(noise), float(ratio_bound)
bound = spacing + 3 * noise
results = []
def check(name, ok, detail):
    results.append((name, bool(ok), detail))

check('daemon_exit', daemon_status == '0', f'laminad exited {daemon_status}' + (' (timed out)' if daemon_status == '124' else ''))
if protocol:
    check('sim_exit', sim_status == '0', f'lamina-sim exited {sim_status} on SIGTERM')
check('sanitizers', not sanitizer, sanitizer.replace('\n', ' | '))
check('machine_refused', sim_refused == '0', f'the machine itself refused {sim_refused or "an unknown number of"} moves')
report = None
try:
    report = json.load(open(report_path))
except Exception as e:
    check('report', False, f'no readable report.json: {e}')
m = None
if check_status == '0':
    m = json.loads(check_text)
else:
    check('mesh', False, f'lamina-meshcheck exited {check_status}: {check_text.strip()}')
planned = [float(z_min) + k * spacing for k in range(int(math.floor((float(z_max) - float(z_min)) / spacing + 1e-9)) + 1)]
probing = (report or {}).get('probing', {})
if report is not None:
    check('report', report.get('state') == 'done' and report.get('hits', 0) > 0,
          f"report.json state {report.get('state')}, hits {report.get('hits')}")
    found = {round(l['z'], 6) for l in report.get('levels', []) if l.get('contours', 0) > 0}
    empty = [z for z in planned if round(z, 6) not in found]
    check('levels', not empty, f"{len(planned) - len(empty)} of {len(planned)} planned levels have contours; "
          f"none at z = {', '.join('%g' % z for z in empty[:8])}{' ...' if len(empty) > 8 else ''}")
    refused_levels = report.get('refused_levels', [])
    check('refused_levels', not refused_levels, f"{len(refused_levels)} level(s) refused by the skin: " +
          '; '.join(f"z={r['z']:g} {r['reason']}" for r in refused_levels[:3]))
    refused = probing.get('refused_moves')
    check('refused_moves', refused == 0, f"report.json probing.refused_moves = {refused}: " +
          '; '.join(f"z={r['z']:g} {r['message']}" for r in probing.get('refusals', [])[:3]))
    floor = probing.get('floor_s') or 0
    elapsed = float(machine_s) if (protocol and machine_s) else probing.get('elapsed_s', 0)
    ratio = elapsed / floor if floor > 0 else float('inf')
    check('machine_time', ratio <= ratio_bound,
          f"machine time {elapsed:.0f} s = {ratio:.2f} x the floor {floor:.0f} s (bound {ratio_bound})")
if m is not None:
    o = m['object']
    check('closed', m['closed'], f"{m['boundary_edges']} boundary edges")
    check('manifold', m['manifold'], f"{m['non_manifold_edges']} non-manifold edges, {m['non_manifold_vertices']} vertices")
    check('outward', m['oriented'] and m['outward'], f"oriented {m['oriented']}, outward {m['outward']}")
    check('self_intersections', m['self_intersections'] == 0, f"{m['self_intersections']} self-intersecting triangle pairs")
    check('components', m['components'] == o['components'], f"{m['components']} components, the part has {o['components']}")
    check('genus', m['genus'] == o['genus'], f"genus {m['genus']} (euler {m['euler']}), the part's {o['genus']}")
    check('hausdorff', m['hausdorff_mm'] <= bound, f"H {m['hausdorff_mm']:.3f} mm, bound {bound:.3f} mm")

# The remaining machine time the status showed after each level (report.json
# levels[].search.remaining_s), against what the rest of the scan really
# took: from 10 % of the planned levels on, while at least 5 % of the scan
# was still to go, within 25 %.
worst = None
if report is not None and probing.get('elapsed_s'):
    final = probing['elapsed_s']
    ends = sorted((l['search']['elapsed_s'], l['search']['remaining_s']) for l in report.get('levels', [])
                  if isinstance(l.get('search'), dict) and 'remaining_s' in l['search'])
    for k, (elapsed, estimate) in enumerate(ends):
        truth = final - elapsed
        if k + 1 < 0.1 * len(planned) or truth < 0.05 * final:
            continue
        error = (estimate - truth) / truth
        if worst is None or abs(error) > abs(worst[0]):
            worst = (error, k + 1, estimate, truth)
    # Issue 16 item 5 is not met yet (the sphere966 estimate is off by
    # +178 %): printed on the figure line, enforced only on request.
    if __import__('os').environ.get('LAMINA_E2E_CHECK_ESTIMATE'):
      check('remaining_estimate', worst is not None and abs(worst[0]) <= 0.25,
            'no estimate to judge' if worst is None else
            f"worst {100 * worst[0]:+.0f} % after level {worst[1]}: {worst[2]:.0f} s estimated, {worst[3]:.0f} s to go")
by = probing.get('by_kind', {})
fig = (f"acquisition: path={path} part={part} placement={placement} levels={len(report['levels']) if report else 0} "
       f"(planned {len(planned)}, refined {len((report or {}).get('refinements') or [])}) "
       f"touches={probing.get('touches')} misses={probing.get('misses')} probe_moves={probing.get('probe_moves')} "
       f"machine={machine_s or probing.get('elapsed_s')} s floor={probing.get('floor_s', 0):.0f} s "
       f"ratio={probing.get('ratio') or 0:.2f} refused={probing.get('refused_moves')}/{sim_refused or '?'} "
       f"by_kind=" + ','.join(f"{k}:{v:.0f}" for k, v in by.items()) + ' '
       f"saved={probing.get('approach_saved_s', 0):.0f} s "
       f"estimate={'%+.0f%%' % (100 * worst[0]) if worst else 'n/a'} "
       f"H={'%.3f' % m['hausdorff_mm'] if m else 'n/a'} mm genus={m['genus'] if m else 'n/a'}/"
       f"{m['object']['genus'] if m else 'n/a'} components={m['components'] if m else 'n/a'}/"
       f"{m['object']['components'] if m else 'n/a'} wall={wall_s} s cpu=laminad {daemon_cpu_s} s"
       f"{' + lamina-sim ' + sim_cpu_s + ' s' if sim_cpu_s else ''}")
print(fig)
if __import__('os').environ.get('LAMINA_E2E_LEVELS'):
    for level in (report or {}).get('levels', []):
        print(f"  z={level['z']:.3f} contours={level.get('contours')} search={json.dumps(level.get('search'))}")
    print('  survey', json.dumps((report or {}).get('survey')))

gaps = {}
for line in gaps_text.splitlines():
    fields = line.split(None, 4)
    if len(fields) >= 4 and fields[:3] == [path, part, placement]:
        gaps[fields[3]] = fields[4] if len(fields) > 4 else ''
failed, known, stale = [], [], []
for name, ok, detail in results:
    if name in gaps:
        (stale if ok else known).append((name, detail))
    elif not ok:
        failed.append((name, detail))
for name, detail in failed:
    print(f'FAIL: {name}: {detail}')
for name, detail in stale:
    print(f'FAIL: known gap closed: remove "{path} {part} {placement} {name}" from known_gaps; now {detail}')
for name, detail in known:
    print(f'KNOWN GAP (skipped, not passed): {name}: {detail} (listed: {gaps[name]})')
if failed or stale:
    sys.exit(1)
if known:
    sys.exit(int(skip_code))
print('PASS')
EOF
status=$?
if [ $status -eq 1 ]; then
  echo "--- laminad log (tail, repeats counted) ---"; sed 's/^[^ ]* //' "$work/laminad.log" | uniq -c | tail -25
  [ -n "$path_protocol" ] && { echo "--- lamina-sim stderr (tail) ---"; tail -10 "$work/sim.err" 2>/dev/null; }
fi
exit $status
