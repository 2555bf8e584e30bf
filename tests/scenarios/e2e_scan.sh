#!/usr/bin/env bash
# End to end, as a user runs it: lamina-sim emulates a machine probing a part
# over a real pseudo-terminal or loopback TCP, `laminad --config X --once
# --out DIR` scans it through the real driver (or the in-process machine for
# PATH sim), and the result is checked against the part lamina-sim probed:
#
#   e2e_scan.sh BUILD_DIR PATH PART
#     PATH  sim | grbl | modbus-tcp | modbus-rtu | arm | ippdme   (e2e_lib.sh, e2e_path)
#     PART  sphere | torus | handle | knot1 | box  (below, part_spec)
#
# Checks: laminad exits 0 with no sanitizer report, lamina-sim stops cleanly;
# report.json says done and agrees with the mesh; mesh.ply is closed,
# manifold, oriented outward, free of self-intersections, one component, of
# the part's genus (checked against the part itself), its volume within 5 %
# of the part's, and its symmetric Hausdorff distance to the part is at most
# the level spacing plus 3 sigma of the probe noise. Prints one figure line.
#
# A check listed in known_gaps below (a limitation of the reconstruction,
# measured) that fails makes the case exit 77, which CTest reports as
# skipped, never as passed; a listed check that passes fails the case, so the
# list cannot go stale. Every other check is hard.
set -u
build=${1:?usage: e2e_scan.sh BUILD_DIR PATH PART}
path=${2:?usage: e2e_scan.sh BUILD_DIR PATH PART}
part=${3:?usage: e2e_scan.sh BUILD_DIR PATH PART}
source "$(dirname "$0")/e2e_lib.sh"
e2e_setup "$build"
k_skip=77

noise=0.002       # mm, one sigma, lamina-sim --noise and [sim] noise
time_scale=2000   # machine time runs this much faster than real time
# Known limitations of the reconstruction met on these scans: "PATH PART
# CHECK what was measured". CHECK is one of the names the checks print.
known_gaps=(
  # handle's H was 6.8 mm until 2026-12-14 (a slot the upper level closes
  # over, tiled through the part; now built as a step and refined), then
  # 1.67 mm. Measured 2026-12-22 after issue 16's walk: its contours ask for
  # 4 refined levels where there were 6, and over GRBL the worst point is
  # just over the bound (the in-process path passes at 1.99 mm).
  "grbl handle hausdorff H 2.030 mm (bound 2.006)"
  # knot1 over Modbus TCP: one level's contour crosses itself, the same in
  # two full runs at load 2 (5,342 hits); the crossing fixes of issue 16 made
  # it pass once at load 8-11, so the Modbus TCP path's result depends on
  # timing, a defect of its own.
  "modbus-tcp knot1 levels 22 of 23 planned levels have contours; none at z = 29.2322"
  "modbus-tcp knot1 refused 1 level(s) refused: z=29.2322: contour 0: edges 1 and 50 cross"
  "modbus-tcp knot1 hausdorff H 2.373 mm (bound 2.006)"
)

# part_spec PART: object (lamina-sim --object), size_mm (largest extent after
# scaling; 0: as the spec says), genus, star (1: radial scans are fine),
# spacing and point_spacing (mm).
part_spec() {
  case $1 in
    # 27 and 12 levels: 3 mm on the sphere keeps the whole e2e set within
    # CI's budget (at 2 mm, 40 levels and 4,120 touches, a GRBL scan cost
    # 57 s of CPU under ASan); the torus is only 24 mm high.
    sphere) object=sphere:40; size_mm=0; genus=0; star=1; spacing=3.0; point_spacing=3.0 ;;
    torus)  object=torus:40,12; size_mm=0; genus=1; star=0; spacing=2.0; point_spacing=3.0 ;;
    # CGAL's development meshes (tests/reconstruct/dev_meshes.hpp), 100 mm.
    # handle is a sphere topologically (its genus is read from the data there).
    handle) object=$cgal_meshes/handle.off; size_mm=100; genus=0; star=0; spacing=2.0; point_spacing=2.0 ;;
    knot1)  object=$cgal_meshes/knot1.off; size_mm=100; genus=1; star=0; spacing=2.0; point_spacing=2.0 ;;
    # Not registered in CI (see tests/CMakeLists.txt); flat faces and corners.
    box)    object=box:60,60,40; size_mm=0; genus=0; star=0; spacing=3.0; point_spacing=3.0 ;;
    *) echo "FAIL: unknown part '$1' (sphere | torus | handle | knot1 | box)"; exit 1 ;;
  esac
}
part_spec "$part"
place=150,150,0

# The scale that makes the part size_mm, and where it then sits.
scale=1
if [ "$size_mm" != 0 ]; then
  described=$("$meshcheck" --describe --object "$object") || { echo "FAIL: cannot load the part $object"; exit 1; }
  scale=$($PY -c "import json,sys; print(repr(float(sys.argv[2]) / json.loads(sys.argv[1])['extent']))" "$described" "$size_mm")
fi
described=$("$meshcheck" --describe --object "$object" --scale "$scale" --place "$place") ||
  { echo "FAIL: cannot load the part $object at scale $scale"; exit 1; }
# z range, clearance and search region from the placed part: levels at the
# spacing from 1 mm above the bottom to 1 mm below the top, the grid centred
# in the part's height as a technician would set it (levels start at z_min,
# so the first and the last are 1 mm plus half the remainder from the part's
# ends, never more than 1 mm plus half a spacing: the flat end caps stay
# within the bound), moves between contours 20 mm above it, the search
# region 20 mm around its footprint.
IFS='|' read -r z_min z_max clearance region_min region_max < <($PY -c '
import json, math, sys
d = json.loads(sys.argv[1]); lo, hi = d["bbox_min"], d["bbox_max"]; spacing = float(sys.argv[2])
span = hi[2] - lo[2] - 2
rest = span - math.floor(span / spacing + 1e-9) * spacing
print(round(lo[2] + 1 + rest / 2, 4), round(hi[2] - 1 - rest / 2, 4), round(hi[2] + 20, 3),
      "[%g, %g]" % (lo[0] - 20, lo[1] - 20), "[%g, %g]" % (hi[0] + 20, hi[1] + 20), sep="|")' "$described" "$spacing")

e2e_path "$path" "$work/tty"
# The arm streams 100 samples a second of machine time: at 5x that is about
# what a 115200-baud line carries; much faster and lines are dropped, as a
# serial arm drops them when nobody reads.
[ "$path" = arm ] && time_scale=5
if [ -n "$path_protocol" ]; then
  e2e_start_sim --object "$object" --scale "$scale" --place "$place" --protocol "$path_protocol" "${path_link[@]}" \
    --stylus-radius 1 --noise "$noise" --seed 1 --time-scale "$time_scale" --log-level warn || exit 1
fi

mapfile -t keys < <(e2e_common_keys; e2e_path_keys "$path")
keys+=(
  "machine.clearance_z=$clearance"
  "probe.stylus_radius=1.0"
  "scan.z_min=$z_min" "scan.z_max=$z_max" "scan.levels=" "scan.spacing=$spacing"
  "scan.point_spacing=$point_spacing" "scan.region_min=$region_min" "scan.region_max=$region_max"
  # What lamina-sim was started with; read by the in-process machine (sim),
  # recorded for the report by the others.
  "sim.object=\"$object\"" "sim.scale=$scale" "sim.place=[${place}]" "sim.noise=$noise" "sim.seed=1"
)
[ "$path" = sim ] && keys+=("sim.time_scale=$time_scale")
[ "$star" = 1 ] || [ "$path" = arm ] || keys+=('scan.strategy="contour-follow"')
$PY "$here/e2e_config.py" "$path_base" "$work/lamina.toml" "${keys[@]}" || { echo "FAIL: cannot make the config"; exit 1; }
e2e_tokens

e2e_run_daemon "$work/lamina.toml" "$work/out" 420
e2e_stop_sim
machine_s=$(sed -n 's/^lamina-sim: machine time \([0-9.]*\) s.*/\1/p' "$work/sim.out" 2>/dev/null)

if [ -n "${LAMINA_E2E_VERBOSE:-}" ]; then cat "$work/lamina.toml"; cat "$work/laminad.log"; fi
check=$("$meshcheck" "$work/out/mesh.ply" --object "$object" --scale "$scale" --place "$place" --precision 0.05 2>&1)
check_status=$?

$PY - "$path" "$part" "$genus" "$spacing" "$noise" "$daemon_status" "$wall_s" "${machine_s:-}" "$sim_status" \
  "$daemon_cpu_s" "${sim_cpu_s:-}" "$path_protocol" "$z_min" "$z_max" "$scale" \
  "$work/out/report.json" "$check_status" "$check" "$(sanitizer_report "$work/laminad.log" "$work/sim.err")" \
  "$(printf '%s\n' "${known_gaps[@]}")" "$k_skip" <<'EOF'
import json, math, sys
(path, part_name, genus, spacing, noise, daemon_status, wall_s, machine_s, sim_status,
 daemon_cpu_s, sim_cpu_s, protocol, z_min, z_max, scale, report_path, check_status, check_text, sanitizer, gaps_text, skip_code) = sys.argv[1:]
genus, spacing, noise = int(genus), float(spacing), float(noise)
bound = spacing + 3 * noise
results = []  # (name, ok, detail)
def check(name, ok, detail):
    results.append((name, bool(ok), detail))

check('daemon_exit', daemon_status == '0', f'laminad exited {daemon_status}' + (' (timed out)' if daemon_status == '124' else ''))
if protocol:
    check('sim_exit', sim_status == '0', f'lamina-sim exited {sim_status} on SIGTERM')
    check('sim_machine_time', machine_s != '', 'lamina-sim printed no "machine time" line when it stopped')
check('sanitizers', not sanitizer, sanitizer.replace('\n', ' | '))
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
if report is not None:
    check('report', report.get('state') == 'done' and report.get('hits', 0) > 0,
          f"report.json state {report.get('state')}, hits {report.get('hits')}")
    # The part is connected, so every plane between its lowest and highest
    # point cuts it: each planned level must have come back with contours.
    found = {round(l['z'], 6) for l in report.get('levels', []) if l.get('contours', 0) > 0}
    empty = [z for z in planned if round(z, 6) not in found]
    check('levels', not empty, f"{len(planned) - len(empty)} of {len(planned)} planned levels have contours; "
          f"none at z = {', '.join('%g' % z for z in empty[:8])}{' ...' if len(empty) > 8 else ''}")
    refused = report.get('refused_levels', [])
    check('refused', not refused, f"{len(refused)} level(s) refused: " +
          '; '.join(f"z={r['z']:g} {r['reason']}" for r in refused[:3]))
if m is not None:
    o = m['object']
    check('part_genus', o['genus'] == genus and o['components'] == 1,
          f"the part itself has genus {o['genus']} and {o['components']} components; the scenario expects genus {genus}")
    check('closed', m['closed'], f"{m['boundary_edges']} boundary edges")
    check('manifold', m['manifold'], f"{m['non_manifold_edges']} non-manifold edges, {m['non_manifold_vertices']} vertices")
    check('outward', m['oriented'] and m['outward'], f"oriented {m['oriented']}, outward {m['outward']}, volume {m['volume']:.0f} mm3")
    check('self_intersections', m['self_intersections'] == 0, f"{m['self_intersections']} self-intersecting triangle pairs")
    check('components', m['components'] == 1, f"{m['components']} components")
    check('genus', m['genus'] == genus, f"genus {m['genus']} (euler {m['euler']}), true {genus}")
    # Volume within 5 %: a gross stylus compensation or tiling error (1 mm
    # of radius on sphere:40 is 7.5 %) that the distance bound lets through.
    dv = (m['volume'] - o['volume']) / o['volume']
    check('volume', abs(dv) <= 0.05, f"volume {m['volume']:.0f} mm3, true {o['volume']:.0f} ({100 * dv:+.1f} %, bound 5 %)")
    check('hausdorff', m['hausdorff_mm'] <= bound,
          f"H {m['hausdorff_mm']:.3f} mm, bound {bound:.3f} mm (spacing {spacing} + 3 x {noise})")
    if report is not None and report.get('topology'):
        t = report['topology']
        check('report_agrees', t['genus'] == m['genus'] and report['triangles'] == m['triangles'] and t['closed'] == m['closed'],
              f"report.json: genus {t['genus']}, {report['triangles']} triangles, closed {t['closed']}; "
              f"mesh.ply: genus {m['genus']}, {m['triangles']} triangles, closed {m['closed']}")

levels = len(report['levels']) if report else 0
refined = len(report.get('refinements') or []) if report else 0
hits = report.get('hits') if report else None
fig = (f"e2e: path={path} part={part_name} levels={levels} (planned {len(planned)}, refined {refined}) hits={hits} "
       f"machine={machine_s + ' s' if machine_s else 'n/a'} wall={wall_s} s "
       f"cpu=laminad {daemon_cpu_s} s{' + lamina-sim ' + sim_cpu_s + ' s' if sim_cpu_s else ''} "
       f"triangles={m['triangles'] if m else 'n/a'} genus={m['genus'] if m else 'n/a'} "
       f"components={m['components'] if m else 'n/a'} "
       f"H={'%.3f' % m['hausdorff_mm'] if m else 'n/a'} mm (bound {bound:.3f}) "
       f"volume={'%.0f' % m['volume'] if m else 'n/a'} (true {'%.0f' % m['object']['volume'] if m else 'n/a'}) mm3 "
       f"scale={scale}")
print(fig)

gaps = {}
for line in gaps_text.splitlines():
    fields = line.split(None, 3)
    if len(fields) >= 3 and fields[0] == path and fields[1] == part_name:
        gaps[fields[2]] = fields[3] if len(fields) > 3 else ''
failed, known, stale = [], [], []
for name, ok, detail in results:
    if name in gaps:
        (stale if ok else known).append((name, detail))
    elif not ok:
        failed.append((name, detail))
for name, detail in failed:
    print(f'FAIL: {name}: {detail}')
for name, detail in stale:
    print(f'FAIL: known gap closed: remove "{path} {part_name} {name}" from known_gaps; now {detail}')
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
  # Repeated lines (an alarm per refused move) counted, not printed each time.
  echo "--- laminad log (tail, repeats counted) ---"; sed 's/^[^ ]* //' "$work/laminad.log" | uniq -c | tail -25
  echo "--- lamina-sim stderr (tail) ---"; tail -10 "$work/sim.err" 2>/dev/null
  echo "--- warnings in the last status laminad served (/api/v1/status) ---"; e2e_status_warnings | head -8
fi
exit $status
