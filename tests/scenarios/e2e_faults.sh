#!/usr/bin/env bash
# End to end, when things are wrong: `laminad --config X --once --out DIR`
# with a bad config, with the machine unplugged (a pty link or a TCP port
# with nothing behind it), with something that prints garbage on the line,
# and with a machine that starts well and then fails mid-scan (lamina-sim
# --fault: corrupted bytes on GRBL, a Modbus device that falls silent, a
# GRBL cable pulled; I++ DME's mid-scan faults and their resume are in
# e2e_ippdme_faults.sh). Each must:
#   - exit non-zero (2 for a config error), not by a signal, within 60 s;
#   - say what is wrong, naming the device (its path or host:port) or the
#     config option and its line;
#   - leave no sanitizer report, and no mesh.ply or report.json in DIR;
#   - log at most 200 lines.
set -u
build=${1:?usage: e2e_faults.sh BUILD_DIR}
source "$(dirname "$0")/e2e_lib.sh"
e2e_setup "$build"
command -v socat >/dev/null || { echo "FAIL: socat is not installed (Debian package socat)"; exit 1; }
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
k_bound_s=60
e2e_tokens
peer_pid=

# make_config NAME PATH KEY=VALUE...: $work/NAME.toml from PATH's shipped
# config, with a small scan of a cylinder (R 20, 40 high: ~900 triangles, lamina-sim starts
# at once; the faults after the start need a few levels to happen in) and
# the given keys.
make_config() {
  local name=$1 path=$2
  shift 2
  e2e_path "$path" ""
  $PY "$here/e2e_config.py" "$path_base" "$work/$name.toml" $(e2e_common_keys "$name") \
    'machine.clearance_z=60' 'scan.z_min=1.0' 'scan.z_max=39.0' 'scan.levels=' 'scan.spacing=4.0' \
    'scan.point_spacing=3.0' 'scan.region_min=[110, 110]' 'scan.region_max=[190, 190]' \
    'sim.object="cylinder:20,40"' 'sim.time_scale=2000' "$@" ||
    { fail "$name: cannot make the config"; return 1; }
}

# expect_failure NAME WORD [STATUS]: runs laminad on $work/NAME.toml and
# checks the rules above; WORD must appear in the last error laminad
# printed; STATUS, when given, is the exit status wanted.
expect_failure() {
  local name=$1 word=$2 want=${3:-} out=$work/out-$1 said
  # An earlier run's results in --out must not pass for this one's.
  mkdir -p "$out" && echo stale >"$out/mesh.ply" && echo stale >"$out/report.json"
  e2e_run_daemon "$work/$name.toml" "$out" $((k_bound_s + 30))
  cp "$work/laminad.log" "$work/laminad-$name.log"
  said=$(grep -a -E 'error|laminad:' "$work/laminad.log" | tail -n 1 | cat -v)
  echo "fault: $name: exit $daemon_status in $wall_s s: ${said:0:300}"
  if [ "$daemon_status" -eq 0 ]; then fail "$name: laminad exited 0"
  elif [ "$daemon_status" -eq 124 ] || [ "$daemon_status" -eq 137 ]; then fail "$name: laminad did not stop within $((k_bound_s + 30)) s"
  elif [ "$daemon_status" -gt 128 ]; then fail "$name: laminad died of signal $((daemon_status - 128))"
  elif [ -n "$want" ] && [ "$daemon_status" -ne "$want" ]; then fail "$name: exit $daemon_status, want $want"
  fi
  $PY -c "import sys; sys.exit(float(sys.argv[1]) > float(sys.argv[2]))" "$wall_s" "$k_bound_s" ||
    fail "$name: took $wall_s s (bound $k_bound_s s)"
  # The last error is what the operator reads: it must name the culprit itself.
  case $said in *"$word"*) ;; *) fail "$name: its last error does not name '$word'" ;; esac
  # A device that babbles must not fill the disk with one log line per bad line.
  local lines; lines=$(wc -l <"$work/laminad.log")
  [ "$lines" -le 200 ] || fail "$name: $lines log lines (bound 200)"
  local report; report=$(sanitizer_report "$work/laminad.log")
  [ -z "$report" ] || fail "$name: sanitizer report: $report"
  [ ! -e "$out/mesh.ply" ] || fail "$name: left $out/mesh.ply (an earlier run's)"
  [ ! -e "$out/report.json" ] || fail "$name: left $out/report.json (an earlier run's)"
}

# line_of NAME KEY: the line of KEY's assignment in $work/NAME.toml.
line_of() { grep -n -m 1 "^$2 *=" "$work/$1.toml" | cut -d: -f1; }

# --- bad configs: exit 2, "FILE:LINE: table.key: ..." ---
config_case() {  # config_case NAME OPTION AT_KEY KEY=VALUE...: the error names OPTION at AT_KEY's line
  local name=$1 option=$2 at=$3
  shift 3
  make_config "$name" sim "$@" || return
  expect_failure "$name" "$name.toml:$(line_of "$name" "$at"): $option" 2
}
config_case bad-spacing scan.spacing spacing 'scan.spacing=-2'
config_case both-spacing-and-levels scan.levels levels 'scan.levels=10'
config_case misspelt-key scan.spacng spacng 'scan.spacng=2'
# A clash of two options is reported at the line of the second one read.
config_case clearance-below-scan machine.clearance_z z_max 'machine.clearance_z=30'
config_case region-outside-envelope scan.region_max region_max 'scan.region_max=[400, 190]'
make_config bad-baud grbl 'machine.serial.device="/dev/ttyLAMINA0"' 'machine.serial.baud=12345' &&
  expect_failure bad-baud "bad-baud.toml:$(line_of bad-baud baud): machine.serial.baud" 2
make_config syntax sim && printf '[scan\n' >>"$work/syntax.toml" &&
  expect_failure syntax "syntax.toml:$(wc -l <"$work/syntax.toml")" 2

# --- unplugged: the pty link or TCP port has nothing behind it ---
make_config grbl-unplugged grbl "machine.serial.device=\"$work/absent-grbl\"" &&
  expect_failure grbl-unplugged "$work/absent-grbl" 1
make_config rtu-unplugged modbus-rtu "machine.serial.device=\"$work/absent-rtu\"" &&
  expect_failure rtu-unplugged "$work/absent-rtu" 1
port=$($PY -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
make_config tcp-unplugged modbus-tcp 'machine.modbus.host="127.0.0.1"' "machine.modbus.port=$port" &&
  expect_failure tcp-unplugged "127.0.0.1:$port" 1
make_config ippdme-unplugged ippdme 'machine.ippdme.host="127.0.0.1"' "machine.ippdme.port=$port" &&
  expect_failure ippdme-unplugged "127.0.0.1:$port" 1

# --- garbage: something that is not the machine prints garbage ---
start_peer() {  # start_peer READY SOCAT_ADDRESS: socat ADDRESS SYSTEM:'yes garbage'
  socat "$2" SYSTEM:'yes garbage' 2>/dev/null &
  peer_pid=$!
  for _ in $(seq 100); do eval "$1" && return 0; sleep 0.1; done
  fail "socat $2 did not come up"; return 1
}
stop_peer() { [ -n "$peer_pid" ] && kill "$peer_pid" 2>/dev/null && wait "$peer_pid" 2>/dev/null; peer_pid=; }
trap 'stop_peer; e2e_cleanup' EXIT
for path in grbl modbus-rtu; do
  link=$work/garbage-$path
  make_config "$path-garbage" "$path" "machine.serial.device=\"$link\"" &&
    start_peer "[ -L '$link' ]" "PTY,link=$link,raw,echo=0" &&
    expect_failure "$path-garbage" "$link" 1
  stop_peer
done
port=$($PY -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
make_config tcp-garbage modbus-tcp 'machine.modbus.host="127.0.0.1"' "machine.modbus.port=$port" &&
  start_peer "(exec 3<>/dev/tcp/127.0.0.1/$port) 2>/dev/null" "TCP-LISTEN:$port,bind=127.0.0.1,reuseaddr,fork" &&
  expect_failure tcp-garbage "127.0.0.1:$port" 1
stop_peer
port=$($PY -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
make_config ippdme-garbage ippdme 'machine.ippdme.host="127.0.0.1"' "machine.ippdme.port=$port" &&
  start_peer "(exec 3<>/dev/tcp/127.0.0.1/$port) 2>/dev/null" "TCP-LISTEN:$port,bind=127.0.0.1,reuseaddr,fork" &&
  expect_failure ippdme-garbage "127.0.0.1:$port" 1
stop_peer

# --- after the start: lamina-sim opens and homes well, then its --fault strikes ---
midscan() {  # midscan NAME PATH FAULT
  local name=$1 path=$2 fault=$3
  e2e_path "$path" "$work/$name"
  e2e_start_sim --object cylinder:20,40 --protocol "$path_protocol" "${path_link[@]}" --stylus-radius 1 --seed 5 \
    --time-scale 2000 --fault "$fault" --log-level warn || { fail "$name: lamina-sim did not start"; return; }
  make_config "$name" "$path" $(e2e_path_keys "$path") && expect_failure "$name" "${sim_endpoint}" 1
  grep -aq '\] machine: ' "$work/laminad-$name.log" || fail "$name: the machine did not open: the fault struck before the scan"
  e2e_stop_sim
}
midscan grbl-corrupt grbl corrupt=0.002
midscan grbl-cable-pulled grbl disconnect-commands=300
midscan tcp-silent modbus-tcp silence-after=400
midscan rtu-silent modbus-rtu silence-after=400

[ $failures -eq 0 ] || { echo "$failures failure(s)"; exit 1; }
echo PASS
