# Shared by the end-to-end scenarios (e2e_scan.sh, e2e_faults.sh); sourced,
# not run. laminad and lamina-sim run as separate processes, as a user runs
# them: lamina-sim on a real pseudo-terminal or loopback TCP, laminad --once
# on a config made from the shipped config/sim-*.toml (e2e_config.py).
#
# A path (how laminad reaches the machine) is a few lines in e2e_path below:
# the shipped config it starts from, the lamina-sim protocol and link, and the
# config keys that point laminad at that link.

PY=/usr/bin/python3
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
source_dir=${LAMINA_SOURCE_DIR:-$(cd "$here/../.." && pwd)}
sim_pid=

# e2e_setup BUILD: the binaries, a work folder, the cleanup trap.
e2e_setup() {
  local build b
  build=$(cd "$1" && pwd) || { echo "FAIL: no build folder $1"; exit 1; }
  for b in laminad lamina-sim lamina-meshcheck; do
    local found
    found=$(find "$build" -type f -name "$b" -perm -u+x | head -n 1)
    [ -n "$found" ] || { echo "FAIL: $b not built under $build"; exit 1; }
    case $b in
      laminad) laminad=$found ;;
      lamina-sim) sim=$found ;;
      lamina-meshcheck) meshcheck=$found ;;
    esac
  done
  cgal_meshes=$build/cgal-data/data/meshes
  work=$(mktemp -d /tmp/lamina-e2e.XXXXXX)
  trap e2e_cleanup EXIT
}

e2e_cleanup() {
  [ -n "$sim_pid" ] && kill -9 "$sim_pid" 2>/dev/null
  wait 2>/dev/null
  if [ -n "${LAMINA_E2E_KEEP:-}" ]; then echo "kept $work"; else rm -rf "$work"; fi
}

# sanitizer_report FILE...: the first lines of an ASan/UBSan/LSan report, if any.
sanitizer_report() {
  grep -a -h -m 3 -E 'ERROR: (AddressSanitizer|LeakSanitizer)|runtime error:|SUMMARY: (Address|Undefined|Leak)' "$@" 2>/dev/null
}

# e2e_start_sim ARGS...: starts lamina-sim ARGS in the background and waits
# (60 s: an ASan start on a loaded machine) for its "serving PROTOCOL on
# ENDPOINT" line; sets sim_endpoint. Output in $work/sim.out, sim.err.
e2e_start_sim() {
  "$sim" "$@" >"$work/sim.out" 2>"$work/sim.err" &
  sim_pid=$!
  local line=
  # Up to 240 s: under ASan, loading sphere:40 (327,680 triangles) takes
  # ~17 s of CPU, and the arm emulator then plans every traced level (~4 s
  # more since 2026-12-14; wall time is longer on a loaded machine).
  for _ in $(seq 2400); do
    line=$(grep -a -m 1 '^lamina-sim: serving ' "$work/sim.out" 2>/dev/null)
    [ -n "$line" ] && break
    kill -0 "$sim_pid" 2>/dev/null || break
    sleep 0.1
  done
  if [ -z "$line" ]; then
    echo "FAIL: lamina-sim $* did not announce that it serves; stderr:"
    tail -5 "$work/sim.err"
    return 1
  fi
  sim_endpoint=${line##* on }
}

# e2e_stop_sim: SIGTERM, then its exit status in sim_status (0: a clean
# stop) and the CPU it used in sim_cpu_s (user + system, read just before).
e2e_stop_sim() {
  sim_status=0 sim_cpu_s=
  [ -n "$sim_pid" ] || return 0
  sim_cpu_s=$(awk -v hz="$(getconf CLK_TCK)" '{ sub(/.*\) /, ""); printf "%.1f", ($12 + $13) / hz }' "/proc/$sim_pid/stat" 2>/dev/null)
  kill -TERM "$sim_pid" 2>/dev/null
  wait "$sim_pid"; sim_status=$?
  sim_pid=
}

# e2e_path PATH LINK: for PATH (sim | grbl | modbus-tcp | modbus-rtu | arm | ippdme) sets
# (after the scan's z_min, z_max and spacing are known, for paths that need them)
#   path_base      the shipped config the scan's config is made from
#   path_protocol  lamina-sim --protocol (empty: the in-process machine)
#   path_link      lamina-sim's link arguments (LINK: a pty link to make)
# and, once lamina-sim serves ($sim_endpoint), e2e_path_keys prints the
# config keys that point laminad at it.
e2e_path() {
  local path=$1 link=$2
  path_link=()
  case $path in
    sim)        path_base=$source_dir/config/demo.toml; path_protocol= ;;
    grbl)       path_base=$source_dir/config/sim-grbl.toml; path_protocol=grbl; path_link=(--pty "$link") ;;
    modbus-tcp) path_base=$source_dir/config/sim-modbus-tcp.toml; path_protocol=modbus-tcp
                path_link=(--listen 127.0.0.1:0) ;;  # the port it binds is in its "serving" line
    modbus-rtu) path_base=$source_dir/config/sim-modbus-rtu.toml; path_protocol=modbus-rtu; path_link=(--pty "$link") ;;
    # The simulated operator traces the levels laminad plans.
    arm)        path_base=$source_dir/config/sim-arm.toml; path_protocol=arm
                path_link=(--pty "$link" --trace-levels "$z_min:$z_max:$spacing") ;;
    # A CMM controller: I++ DME on loopback TCP, probing by touch (PtMeas).
    ippdme)     path_base=$source_dir/config/ippdme.toml; path_protocol=ippdme
                path_link=(--listen 127.0.0.1:0) ;;
    *) echo "FAIL: unknown path '$path' (sim | grbl | modbus-tcp | modbus-rtu | arm | ippdme)"; exit 1 ;;
  esac
}
e2e_path_keys() {
  case $1 in
    sim)        echo 'machine.driver="sim"' ;;
    grbl)       echo "machine.serial.device=\"$sim_endpoint\"" ;;
    modbus-tcp) echo "machine.modbus.host=\"${sim_endpoint%:*}\""; echo "machine.modbus.port=${sim_endpoint##*:}" ;;
    modbus-rtu) echo "machine.serial.device=\"$sim_endpoint\"" ;;
    arm)        echo "machine.serial.device=\"$sim_endpoint\"" ;;
    ippdme)     echo "machine.ippdme.host=\"${sim_endpoint%:*}\""; echo "machine.ippdme.port=${sim_endpoint##*:}" ;;
  esac
}

# e2e_common_keys [NAME]: the keys every e2e config replaces: everything
# laminad writes goes into $work (state-NAME: a run of its own, never one
# that resumes another's unfinished scan), and its API listens on a free port.
e2e_common_keys() {
  echo 'daemon.listen="127.0.0.1:0"'
  echo "daemon.state_dir=\"$work/state${1:+-$1}\""
  echo "daemon.log_level=\"${LAMINA_E2E_LOG_LEVEL:-info}\""
  echo "auth.tokens_file=\"$work/tokens\""
}

# e2e_tokens: a tokens file with one viewer token ($work/token holds it).
e2e_tokens() {
  local token
  token=$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')
  echo "$token" >"$work/token"
  echo "viewer $(printf '%s' "$token" | sha256sum | cut -d' ' -f1)" >"$work/tokens"
}

# e2e_run_daemon CONFIG OUT SECONDS: laminad --config CONFIG --once --out OUT,
# killed after SECONDS; sets daemon_status (124: timed out), wall_s and
# daemon_cpu_s (user + system); the log is $work/laminad.log. Meanwhile, as
# a user with a viewer token would, the API's status is fetched every second
# into $work/status.json (the last one fetched stays): what the scan said
# that the log does not (levels refused by the skin are warnings there).
e2e_run_daemon() {
  local TIMEFORMAT='%R %U %S' times watcher
  : >"$work/laminad.log"
  rm -f "$work/status.json"
  e2e_watch_status &
  watcher=$!
  { time timeout -k 10 "$3" "$laminad" --config "$1" --once --out "$2" >"$work/laminad.log" 2>&1; } 2>"$work/laminad.time"
  daemon_status=$?
  kill "$watcher" 2>/dev/null; wait "$watcher" 2>/dev/null
  read -r wall_s times < <(tail -n 1 "$work/laminad.time")
  daemon_cpu_s=$(echo "$times" | awk '{ printf "%.1f", $1 + $2 }')
}
e2e_watch_status() {
  local url= token
  token=$(cat "$work/token" 2>/dev/null) || return 0
  while :; do
    [ -n "$url" ] || url=$(grep -a -o -m 1 'serving the API on http://[0-9.:]*' "$work/laminad.log" | sed 's/.* on //')
    [ -n "$url" ] && curl -s -m 2 -H "Authorization: Bearer $token" "$url/api/v1/status" -o "$work/status.part" &&
      mv "$work/status.part" "$work/status.json"
    sleep 1
  done
}
# e2e_status_warnings: the warnings of the last status fetched, one a line.
e2e_status_warnings() {
  $PY -c "import json,sys; [print(w) for w in json.load(open(sys.argv[1])).get('warnings', [])]" "$work/status.json" 2>/dev/null
}
