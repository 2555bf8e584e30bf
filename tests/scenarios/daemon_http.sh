#!/usr/bin/env bash
# laminad's own HTTP limits, as its config sets them (protocol_curl.sh tests
# the server over a fake service; this is the daemon wired up): laminad runs
# as a service on the in-process simulated machine with
# http.header_timeout_s = 1 and http.max_connections = 8, and
#  - a client that trickles its header a byte every 300 ms is closed at the
#    1 s deadline while curl is served;
#  - with 8 kept-alive connections held open, a 9th is answered 503 and,
#    once they close, curl is served again;
#  - SIGTERM stops it with exit 0 and no sanitizer report.
#   daemon_http.sh BUILD_DIR
set -u
build=${1:?usage: daemon_http.sh BUILD_DIR}
source "$(dirname "$0")/e2e_lib.sh"
e2e_setup "$build"
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

e2e_tokens
$PY "$here/e2e_config.py" "$source_dir/config/demo.toml" "$work/lamina.toml" $(e2e_common_keys) \
  'http.header_timeout_s=1' 'http.max_connections=8' || { echo "FAIL: cannot make the config"; exit 1; }
"$laminad" --config "$work/lamina.toml" >"$work/laminad.log" 2>&1 &
daemon_pid=$!
port=
for _ in $(seq 600); do
  port=$(sed -n 's|.*serving the API on http://127.0.0.1:\([0-9]*\).*|\1|p' "$work/laminad.log" | head -n 1)
  [ -n "$port" ] && break
  kill -0 "$daemon_pid" 2>/dev/null || break
  sleep 0.1
done
[ -n "$port" ] || { echo "FAIL: laminad did not serve"; cat "$work/laminad.log"; exit 1; }
token=$(cat "$work/token")
status() { curl -s -o /dev/null -w '%{http_code}' --max-time 5 -H "Authorization: Bearer $token" "http://127.0.0.1:$port/api/v1/status"; }

cat >"$work/clients.py" <<'PYEOF'
import socket, sys, time
port, token, what = int(sys.argv[1]), sys.argv[2], sys.argv[3]
if what == "slow":  # a byte every 300 ms; prints when the server closed it
    s = socket.create_connection(("127.0.0.1", port))
    request = b"GET /api/v1/status HTTP/1.1\r\nHost: localhost\r\nAuthorization: Bearer " + token.encode() + b"\r\n\r\n"
    start, sent = time.time(), 0
    s.settimeout(0.3)
    try:
        for byte in request:
            s.sendall(bytes([byte])); sent += 1
            try:
                if s.recv(1) == b"":
                    break  # closed by the server
            except socket.timeout:
                pass
            if time.time() - start > 10: break
    except (BrokenPipeError, ConnectionResetError):
        pass
    print("closed %.1f s %d of %d bytes" % (time.time() - start, sent, len(request)))
elif what == "hold":  # 8 kept-alive connections (each served once), then a 9th that must be refused
    request = b"GET /api/v1/status HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + token.encode() + b"\r\n\r\n"
    def first_line(s):
        s.settimeout(5)
        try:
            return s.recv(4096).split(b"\r\n")[0].decode(errors="replace")
        except socket.timeout:
            return "(no reply)"
    held = []
    for _ in range(8):
        s = socket.create_connection(("127.0.0.1", port))
        s.sendall(request)
        line = first_line(s)
        if not line.startswith("HTTP/1.1 200"):
            print("held connection %d got '%s'" % (len(held), line)); sys.exit()
        held.append(s)
    extra = socket.create_connection(("127.0.0.1", port))
    extra.sendall(request)
    print(first_line(extra))
    for s in held + [extra]: s.close()
PYEOF

# --- the header deadline ---
$PY "$work/clients.py" "$port" "$token" slow >"$work/slow" 2>&1 &
slow_pid=$!
sleep 0.5
served=$(status)
wait $slow_pid
read -r word seconds _ <"$work/slow"
echo "slow client: $(cat "$work/slow"); /status meanwhile: $served"
[ "$served" = 200 ] || fail "/status answered $served while the slow client trickled"
[ "$word" = closed ] && $PY -c "import sys; sys.exit(not 0.8 <= float(sys.argv[1]) <= 3.0)" "$seconds" ||
  fail "the trickling client was not closed near the 1 s header deadline: $(cat "$work/slow")"

# --- the connection cap ---
refused=$($PY "$work/clients.py" "$port" "$token" hold 2>&1)
echo "9th connection with 8 held: $refused"
case $refused in "HTTP/1.1 503"*) ;; *) fail "a 9th connection over max_connections = 8 got '$refused', not 503" ;; esac
sleep 0.5
served=$(status)
[ "$served" = 200 ] || fail "/status answered $served once the held connections closed"

# --- a clean stop ---
kill -TERM "$daemon_pid"
wait "$daemon_pid"
code=$?
[ "$code" -eq 0 ] || fail "laminad exited $code after SIGTERM"
report=$(sanitizer_report "$work/laminad.log")
[ -z "$report" ] || fail "sanitizer report: $report"

[ $failures -eq 0 ] || { echo "$failures failure(s)"; tail -n 20 "$work/laminad.log"; exit 1; }
echo PASS
