#!/usr/bin/env bash
# A GRBL exchange through a plain serial terminal (socat on the pty), not
# through Lamina's driver: the replies must match GRBL 1.1's documented
# replies byte for byte (CR LF line ends, banner, unlock message, ok,
# [PRB:...:1], status report, ALARM:5 on a G38.2 miss, error:9 when locked).
set -u
build=${1:?usage: grbl_socat.sh BUILD_DIR}
sim=$(find "$build" -type f -name lamina-sim -perm -u+x | head -n 1)
[ -n "$sim" ] || { echo "FAIL: lamina-sim not built under $build"; exit 1; }
command -v socat >/dev/null || { echo "FAIL: socat is not installed (Debian package socat)"; exit 1; }
work=$(mktemp -d)
trap 'kill $sim_pid 2>/dev/null; wait $sim_pid 2>/dev/null; rm -rf "$work"' EXIT
link=$work/grbl
"$sim" --object sphere:25 --place 150,150,0 --protocol grbl --pty "$link" --time-scale 50 --log-level off \
  >"$work/ready" &
sim_pid=$!
for _ in $(seq 600); do grep -q "serving grbl on $link" "$work/ready" 2>/dev/null && break; sleep 0.05; done  # 30 s: a loaded ASan start
grep -q "serving grbl on $link" "$work/ready" || { echo "FAIL: lamina-sim did not announce its link"; exit 1; }

# Each command waits for its reply before the next is typed (motion runs 50x real time).
{
  printf '\030'; sleep 0.3
  printf '$X\n'; sleep 0.2
  printf 'G21 G90\n'; sleep 0.2
  printf '$H\n'; sleep 0.5
  printf 'G0 X150 Y150 Z100\n'; sleep 0.3
  printf 'G38.3 Z0 F600\n'; sleep 0.5
  printf '?'; sleep 0.2
  printf 'G0 Z60\n'; sleep 0.3
  printf 'G38.2 X200 F3000\n'; sleep 0.5
  printf 'G0 X0\n'; sleep 0.3
} | timeout 20 socat -t 1 - "$link,raw,echo=0" >"$work/got"

# Expected, from GRBL 1.1's interface documentation. The first banner is the
# power-on one, waiting in the pty since the sim started; ^X prints it again.
printf '\r\nGrbl 1.1h ['"'"'$'"'"' for help]\r\n[MSG:'"'"'$H'"'"'|'"'"'$X'"'"' to unlock]\r\n' >"$work/want"
printf '\r\nGrbl 1.1h ['"'"'$'"'"' for help]\r\n[MSG:'"'"'$H'"'"'|'"'"'$X'"'"' to unlock]\r\n' >>"$work/want"
printf '[MSG:Caution: Unlocked]\r\nok\r\n' >>"$work/want"
printf 'ok\r\n' >>"$work/want"                                       # G21 G90
printf 'ok\r\n' >>"$work/want"                                       # $H
printf 'ok\r\n' >>"$work/want"                                       # G0
printf '[PRB:150.000,150.000,51.000:1]\r\nok\r\n' >>"$work/want"     # top of the sphere + ball radius 1
printf '<Idle|MPos:150.000,150.000,51.000|FS:0,0>\r\n' >>"$work/want"
printf 'ok\r\n' >>"$work/want"                                       # G0 Z60
printf 'ALARM:5\r\n[PRB:200.000,150.000,60.000:0]\r\nok\r\n' >>"$work/want"
printf 'error:9\r\n' >>"$work/want"
if cmp -s "$work/got" "$work/want"; then
  echo "grbl_socat: the exchange matches byte for byte"
  exit 0
fi
echo "FAIL: the GRBL exchange differs"
echo "--- want"; cat -A "$work/want"
echo "--- got"; cat -A "$work/got"
exit 1
