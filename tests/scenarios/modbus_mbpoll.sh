#!/usr/bin/env bash
# mbpoll (Debian's Modbus master, not ours) reads and writes the register map
# of DESIGN.md section 4.5 over Modbus TCP and over Modbus RTU on the pty the
# emulator makes: home, a move, a probe onto a sphere, the latched touch.
#
# The server is `lamina-sim --protocol modbus-tcp|modbus-rtu` when it speaks
# Modbus, otherwise tests/sim's lamina-modbus-emulator (the same emulator
# library). Either way the part is sphere:25 placed at 150,150,0.
set -u
build=${1:?usage: modbus_mbpoll.sh BUILD_DIR}
command -v mbpoll >/dev/null || { echo "SKIP-FAIL: mbpoll not installed (apt-get install mbpoll)"; exit 1; }
work=$(mktemp -d /tmp/lamina-mbpoll.XXXXXX)
server_pid=
cleanup() {
  [ -n "$server_pid" ] && kill "$server_pid" 2>/dev/null && wait "$server_pid" 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

sim=$(find "$build" -type f -name lamina-sim -perm -u+x | head -n 1)
emulator=$(find "$build" -type f -name lamina-modbus-emulator -perm -u+x | head -n 1)

free_port() { /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }

# start_server tcp PORT | rtu LINK: lamina-sim if it serves Modbus, else the emulator binary.
start_server() {
  local kind=$1 where=$2 link_args
  if [ "$kind" = tcp ]; then link_args=(--listen "127.0.0.1:$where"); else link_args=(--pty "$where"); fi
  if [ -n "$sim" ]; then
    "$sim" --object sphere:25 --place 150,150,0 --stylus-radius 1 --time-scale 100 \
      --protocol "modbus-$kind" "${link_args[@]}" >"$work/server.out" 2>"$work/server.err" &
    server_pid=$!
    if wait_link "$kind" "$where"; then server="lamina-sim"; return 0; fi
    kill "$server_pid" 2>/dev/null; wait "$server_pid" 2>/dev/null; server_pid=
  fi
  [ -n "$emulator" ] || { fail "neither lamina-sim nor lamina-modbus-emulator serves Modbus"; return 1; }
  "$emulator" --time-scale 100 "${link_args[@]}" >"$work/server.out" 2>"$work/server.err" &
  server_pid=$!
  wait_link "$kind" "$where" && server="lamina-modbus-emulator"
}

wait_link() {  # up to 60 s for the port / the pty link: the server loads its part first (slow under ASan and load)
  local kind=$1 where=$2
  for _ in $(seq 600); do
    kill -0 "$server_pid" 2>/dev/null || return 1
    if [ "$kind" = tcp ]; then
      (exec 3<>"/dev/tcp/127.0.0.1/$where") 2>/dev/null && return 0
    else
      [ -L "$where" ] && return 0
    fi
    sleep 0.1
  done
  return 1
}

stop_server() {
  kill "$server_pid" 2>/dev/null; wait "$server_pid" 2>/dev/null; server_pid=
}

# mb ARGS...: one mbpoll exchange on the current link, quiet.
mb() { timeout 10 mbpoll "${link[@]}" -0 -1 -q "$@"; }
# inputs: the 15 input registers, one "index value" per line.
inputs() { mb -t 3 -r 0 -c 15 "${target[@]}" | sed -n 's/^\[\([0-9]*\)\]:[[:space:]]*\(-\{0,1\}[0-9]*\).*/\1 \2/p'; }
reg() { awk -v i="$1" '$1 == i { print $2 }'; }
# The 32-bit signed um value of input registers i, i+1 (high word first).
um() { local regs=$1 i=$2 hi lo; hi=$(echo "$regs" | reg "$i"); lo=$(echo "$regs" | reg $((i + 1)));
  local v=$(( (hi << 16) | lo )); [ $v -ge 2147483648 ] && v=$((v - 4294967296)); echo $v; }
words() { local v=$(( $1 & 0xFFFFFFFF )); echo "$(( v >> 16 )) $(( v & 0xFFFF ))"; }
wait_sequence() {  # until input 2 differs from $1; prints the inputs
  local regs
  for _ in $(seq 100); do
    regs=$(inputs)
    [ "$(echo "$regs" | reg 2)" != "$1" ] && { echo "$regs"; return 0; }
    sleep 0.05
  done
  echo "$regs"; return 1
}
go() {  # go X_UM Y_UM Z_UM FEED MODE: write target, go, wait; prints the inputs
  local seq; seq=$(inputs | reg 2)
  # shellcheck disable=SC2046
  mb -t 4 -r 0 "${target[@]}" $(words "$1") $(words "$2") $(words "$3") "$4" "$5" >/dev/null || return 1
  mb -t 4 -r 8 "${target[@]}" 1 >/dev/null || return 1
  wait_sequence "$seq"
}

exercise() {  # the same dialogue over whichever link is set
  local name=$1 regs status seq
  regs=$(inputs) || { fail "$name: cannot read the input registers"; return; }
  [ "$(echo "$regs" | wc -l)" -eq 15 ] || { fail "$name: expected 15 input registers, got: $regs"; return; }
  status=$(echo "$regs" | reg 0)
  (( status & 1 )) || fail "$name: status $status lacks 'ready'"
  (( status & 32 )) && fail "$name: status $status says homed before homing"
  seq=$(echo "$regs" | reg 2)

  mb -t 4 -r 8 "${target[@]}" 3 >/dev/null || fail "$name: write command home"
  [ "$(mb -t 4 -r 8 "${target[@]}" | sed -n 's/^\[8\]:[[:space:]]*//p')" = 0 ] || fail "$name: command register not zeroed"
  regs=$(wait_sequence "$seq") || fail "$name: homing did not end"
  status=$(echo "$regs" | reg 0)
  (( status & 32 )) || fail "$name: not homed after home (status $status)"
  [ "$(um "$regs" 7)" = 200000 ] || fail "$name: Z after home is $(um "$regs" 7) um, expected 200000"

  regs=$(go 150000 150000 100000 6000 0) || fail "$name: move did not end"
  [ "$(um "$regs" 3) $(um "$regs" 5) $(um "$regs" 7)" = "150000 150000 100000" ] ||
    fail "$name: position after the move: $(um "$regs" 3) $(um "$regs" 5) $(um "$regs" 7)"
  (( $(echo "$regs" | reg 0) & 4 )) || fail "$name: not in position after the move"

  regs=$(go 150000 150000 20000 300 1) || fail "$name: probe did not end"
  status=$(echo "$regs" | reg 0)
  (( status & 8 )) || fail "$name: the probe onto the sphere did not touch (status $status)"
  local z; z=$(um "$regs" 13)
  { [ "$z" -ge 50997 ] && [ "$z" -le 51003 ]; } || fail "$name: latched touch Z $z um, expected 51000 +- 3"

  regs=$(go 250000 250000 100000 6000 0) && regs=$(go 250000 250000 60000 300 1)
  (( $(echo "$regs" | reg 0) & 64 )) || fail "$name: a probe in free air is not flagged missed"
  echo "ok: $name ($server)"
}

port=$(free_port)
if start_server tcp "$port"; then
  link=(-m tcp -p "$port"); target=(127.0.0.1)
  exercise "modbus tcp"
  stop_server
else
  fail "tcp server did not come up: $(cat "$work/server.err")"
fi

pty="$work/ttyMODBUS"
if start_server rtu "$pty"; then
  link=(-m rtu -b 115200 -P none -d 8 -s 1 -a 1 -o 1); target=("$pty")
  exercise "modbus rtu on $pty"
  stop_server
else
  fail "rtu server did not come up: $(cat "$work/server.err")"
fi

echo "modbus_mbpoll: $failures failure(s)"
[ $failures -eq 0 ]
