#!/usr/bin/env bash
# The protocol as a user's tools see it: curl for every endpoint and auth case,
# python3-websockets for the event stream and the reconnect with since,
# laminactl for its commands and exit codes, and abuse (malformed HTTP,
# oversized bodies, a trickling client, 200 connections at once, wrong
# tokens) while the server keeps serving. Runs protocol-fake-server: the real
# protocol Server over the fake ScanService of tests/protocol/.
set -u
build=${1:?usage: protocol_curl.sh BUILD_DIR}
PY=/usr/bin/python3   # Debian's, which has python3-websockets
find_bin() { find "$build" -type f -name "$1" -perm -u+x | head -n 1; }
server_bin=$(find_bin protocol-fake-server)
ctl=$(find_bin laminactl)
[ -n "$server_bin" ] && [ -n "$ctl" ] || { echo "FAIL: protocol-fake-server or laminactl not built under $build"; exit 1; }
work=$(mktemp -d)
server_pid=
cleanup() { [ -n "$server_pid" ] && kill "$server_pid" 2>/dev/null; wait 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# --- tokens: created by laminactl, printed once, stored hashed ---
operator=$("$ctl" token add --role operator --tokens-file "$work/tokens" 2>/dev/null)
viewer=$("$ctl" token add --role viewer --tokens-file "$work/tokens" 2>/dev/null)
[ ${#operator} -eq 64 ] && [ ${#viewer} -eq 64 ] || fail "token add did not print 64-digit tokens"
grep -q "$operator" "$work/tokens" && fail "the plain token is stored in the tokens file"
[ "$(wc -l < "$work/tokens")" -eq 2 ] || fail "tokens file should have 2 lines"
"$ctl" token add --role admin --tokens-file "$work/tokens" 2>/dev/null; [ $? -eq 2 ] || fail "token add --role admin: expected exit 2"

"$server_bin" --tokens "$work/tokens" --levels 8 --level-ms 400 --header-timeout-ms 1000 --idle-timeout-ms 1000 \
  --max-connections 400 --max-unauthenticated 400 --max-per-address 400 --max-body 65536 --history 256 >"$work/server.out" 2>"$work/server.err" &
server_pid=$!
for _ in $(seq 300); do grep -q listening "$work/server.out" 2>/dev/null && break; sleep 0.1; done  # 30 s: a loaded ASan start
port=$(sed -n 's/.*127\.0\.0\.1:\([0-9]*\).*/\1/p' "$work/server.out")
[ -n "$port" ] || { echo "FAIL: the server did not start"; cat "$work/server.err"; exit 1; }
url=http://127.0.0.1:$port
api=$url/api/v1

# expect CODE METHOD PATH [curl args...]: the HTTP status curl sees
expect() {
  local want=$1 method=$2 path=$3; shift 3
  local got
  got=$(curl -s -o "$work/body" -w '%{http_code}' -X "$method" "$@" "$api$path")
  [ "$got" = "$want" ] || fail "$method $path $*: got $got, expected $want: $(head -c 300 "$work/body")"
}
V=(-H "Authorization: Bearer $viewer")
O=(-H "Authorization: Bearer $operator")
json_field() { $PY -c "import json,sys; print(json.load(open('$work/body'))$1)"; }

# --- auth ---
expect 401 GET /status
expect 401 GET /status -H "Authorization: Bearer not-a-token"
expect 401 GET /status -H "Authorization: Basic dmlld2VyOg=="
expect 200 GET /status "${V[@]}"
for field in state scan_id levels_done levels_planned hits current_level_z device_state mesh_revision warnings; do
  json_field "['$field']" >/dev/null 2>&1 || fail "status has no field $field"
done
expect 403 POST /scan "${V[@]}"
expect 403 POST /scan/pause "${V[@]}"
expect 403 POST /machine/home "${V[@]}"
expect 403 POST /machine/stop "${V[@]}"
[ "$(json_field "['error']")" = forbidden ] || fail "403 body is not a JSON error"
grep -q -e "$viewer" -e "$operator" "$work/server.err" && fail "a token appears in the server log"

# --- routes and methods ---
expect 404 GET /nothing "${V[@]}"
expect 404 GET /../status "${V[@]}"
expect 405 DELETE /status "${V[@]}"
expect 405 GET /scan/abort "${V[@]}"
expect 405 PUT /mesh "${V[@]}"
expect 426 GET /events "${V[@]}"

# --- mesh, ETag, 304 ---
curl -s -D "$work/headers" -o "$work/mesh.ply" "${V[@]}" "$api/mesh?format=ply"
head -c 32 "$work/mesh.ply" | grep -q "format binary_little_endian" || fail "mesh is not a binary PLY"
revision=$(tr -d '\r' < "$work/headers" | sed -n 's/^[Xx]-[Ll]amina-[Rr]evision: //p')
etag=$(tr -d '\r' < "$work/headers" | sed -n 's/^[Ee][Tt]ag: //p')
[ -n "$revision" ] && [ -n "$etag" ] || fail "mesh lacks X-Lamina-Revision or ETag"
expect 304 GET "/mesh?format=ply" "${V[@]}" -H "If-None-Match: $etag"
expect 200 GET "/mesh?format=stl" "${V[@]}" -H "If-None-Match: $etag"
expect 200 GET "/mesh?format=obj" "${V[@]}"
head -c 3 "$work/body" | grep -q "#" || fail "obj mesh does not look like OBJ"
expect 200 GET "/mesh?format=off" "${V[@]}"
head -c 3 "$work/body" | grep -q "OFF" || fail "off mesh does not start with OFF"
expect 400 GET "/mesh?format=3mf" "${V[@]}"
[ "$(json_field "['field']")" = format ] || fail "bad format: the 400 does not name the field"

# --- levels and report ---
expect 200 GET /levels "${V[@]}"
expect 200 GET /levels/0 "${V[@]}"
expect 404 GET /levels/999 "${V[@]}"
expect 400 GET /levels/abc "${V[@]}"
expect 404 GET /report "${V[@]}"

# --- scan control with bodies validated field by field ---
expect 400 POST /scan "${O[@]}" -d '{"z_min": 5'
[ "$(json_field "['field']")" = body ] || fail "bad JSON: the 400 does not name the body"
expect 400 POST /scan "${O[@]}" -d '{"z_min": 5, "z_max": 2}'
[ "$(json_field "['field']")" = z_max ] || fail "z_max < z_min: the 400 does not name z_max"
expect 400 POST /scan "${O[@]}" -d '{"spacnig": 2}'
[ "$(json_field "['field']")" = spacnig ] || fail "unknown field not named"
# Over 1 KiB: curl sends Expect: 100-continue and waits for the server's go-ahead.
printf '{"z_max": "high"%2000s}' "" > "$work/padded.json"
expect 400 POST /scan "${O[@]}" --data-binary @"$work/padded.json" -H "Content-Type: application/json"
[ "$(json_field "['field']")" = z_max ] || fail "padded body: the 400 does not name z_max"

# --- events: a watcher collects a live scan, then reconnects with since ---
cat > "$work/events.py" <<'PYEOF'
import asyncio, json, sys, websockets
uri, token, mode = sys.argv[1], sys.argv[2], sys.argv[3]
headers = {"Authorization": "Bearer " + token}
async def main():
    if mode == "refused":
        try:
            async with websockets.connect(uri, extra_headers=headers, open_timeout=5):
                print("accepted")
        except websockets.exceptions.InvalidStatusCode as error:
            print(error.status_code)
        return
    if mode == "first":   # read until two level_done, remember the last seq, leave
        async with websockets.connect(uri, extra_headers=headers, open_timeout=5) as ws:
            done = 0
            while done < 2:
                event = json.loads(await asyncio.wait_for(ws.recv(), 10))
                assert "seq" in event, event
                done += event["type"] == "level_done"
                last = event["seq"]
            print(last)
        return
    if mode == "rest":    # since=N: the replay starts at N+1, then reads to the end of the scan
        async with websockets.connect(uri, extra_headers=headers, open_timeout=5) as ws:
            seqs, types = [], set()
            while True:
                event = json.loads(await asyncio.wait_for(ws.recv(), 10))
                seqs.append(event["seq"]); types.add(event["type"])
                if event["type"] == "state" and event["state"] == "done":
                    break
            assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "gap in " + str(seqs)
            print(seqs[0], " ".join(sorted(types)))
        return
    if mode == "resync":
        async with websockets.connect(uri, extra_headers=headers, open_timeout=5) as ws:
            print(json.loads(await asyncio.wait_for(ws.recv(), 5))["type"])
asyncio.run(main())
PYEOF
ws=ws://127.0.0.1:$port/api/v1/events
[ "$($PY "$work/events.py" "$ws" nope refused 2>&1)" = 401 ] || fail "event stream without a valid token is not 401"
$PY "$work/events.py" "$ws" "$viewer" first >"$work/first" 2>&1 &
watcher=$!
"$ctl" --url "$url" --token "$operator" watch >"$work/watch.out" 2>&1 &
watch_pid=$!
sleep 0.3
expect 202 POST /scan "${O[@]}" -d '{"levels": 8, "z_min": 1, "z_max": 15}' -H "Content-Type: application/json"
expect 200 POST /scan/pause "${O[@]}"   # at once: the checks below need a scan in progress
expect 409 POST /scan "${O[@]}"
[ "$(json_field "['error']")" = conflict ] || fail "second scan: not a conflict error"
expect 409 POST /machine/home "${O[@]}"
expect 400 POST /scan/resume "${O[@]}" -d '{"now": 1}'
expect 409 POST /scan/pause "${O[@]}"
expect 200 POST /scan/resume "${O[@]}"
wait $watcher || fail "the first websocket watcher failed: $(cat "$work/first")"
last=$(cat "$work/first")
rest=$($PY "$work/events.py" "$ws?since=$last" "$viewer" rest 2>&1) || fail "reconnect with since failed: $rest"
[ "${rest%% *}" = "$((last + 1))" ] || fail "since=$last replay started at ${rest%% *}, not $((last + 1))"
for type in level_started level_done slab mesh state; do
  echo "$rest" | grep -qw "$type" || fail "event type $type not seen after reconnect: $rest"
done
[ "$($PY "$work/events.py" "$ws?since=99999" "$viewer" resync 2>&1)" = resync ] || fail "since beyond the history: no resync"
wait $watch_pid; rc=$?
[ $rc -eq 0 ] || fail "laminactl watch exited $rc: $(cat "$work/watch.out")"
grep -q "level   8/8" "$work/watch.out" || fail "watch did not show every level: $(cat "$work/watch.out")"
grep -q "slab 6-7: tube" "$work/watch.out" || fail "watch did not show transitions"
grep -q "scan done" "$work/watch.out" || fail "watch did not report the end"
expect 200 GET /report "${V[@]}"
expect 200 POST /machine/home "${O[@]}"
expect 200 POST /machine/stop "${O[@]}" -d '{}'
expect 409 POST /scan/abort "${O[@]}"

# --- laminactl commands and exit codes ---
export LAMINA_URL=$url LAMINA_TOKEN=$viewer
"$ctl" status >"$work/out" 2>&1 || fail "laminactl status: $(cat "$work/out")"
grep -q "state: *done" "$work/out" || fail "laminactl status does not show done"
"$ctl" levels >"$work/out" 2>&1 || fail "laminactl levels failed"
[ "$(grep -c "mm" "$work/out")" -eq 8 ] || fail "laminactl levels did not list 8 levels: $(cat "$work/out")"
"$ctl" mesh --format stl -o "$work/got.stl" >/dev/null 2>&1 || fail "laminactl mesh failed"
[ -s "$work/got.stl" ] || fail "laminactl mesh wrote nothing"
"$ctl" abort >/dev/null 2>&1; rc=$?; [ $rc -eq 6 ] || fail "viewer abort: exit $rc, expected 6"
LAMINA_TOKEN=$operator "$ctl" abort >/dev/null 2>&1; rc=$?; [ $rc -eq 3 ] || fail "abort with no scan: exit $rc, expected 3"
LAMINA_TOKEN=$operator "$ctl" scan start --config /nonexistent.json >/dev/null 2>&1; rc=$?; [ $rc -eq 1 ] || fail "missing plan file: exit $rc, expected 1"
echo '{"levels": 50}' > "$work/plan.json"
LAMINA_TOKEN=$operator "$ctl" scan start --config "$work/plan.json" >/dev/null 2>&1 || fail "scan start --config failed"
LAMINA_TOKEN=$operator "$ctl" scan start >/dev/null 2>&1; rc=$?; [ $rc -eq 3 ] || fail "scan start during a scan: exit $rc, expected 3"
"$ctl" watch >"$work/watch2.out" 2>&1 &
watch_pid=$!
sleep 1
LAMINA_TOKEN=$operator "$ctl" abort >/dev/null 2>&1 || fail "operator abort failed"
wait $watch_pid; rc=$?
[ $rc -eq 7 ] || fail "watch of an aborted scan: exit $rc, expected 7: $(cat "$work/watch2.out")"
grep -q "state: aborted" "$work/watch2.out" || fail "watch did not show the abort"
LAMINA_TOKEN=wrong "$ctl" status >/dev/null 2>&1; rc=$?; [ $rc -eq 6 ] || fail "wrong token: exit $rc, expected 6"
"$ctl" --url http://127.0.0.1:1 status >/dev/null 2>&1; rc=$?; [ $rc -eq 4 ] || fail "unreachable: exit $rc, expected 4"
"$ctl" mesh >/dev/null 2>&1; rc=$?; [ $rc -eq 2 ] || fail "mesh without -o: exit $rc, expected 2"
"$ctl" frobnicate >/dev/null 2>&1; rc=$?; [ $rc -eq 2 ] || fail "unknown command: exit $rc, expected 2"
"$ctl" --help | grep -q "exit codes" || fail "--help does not document exit codes"

# --- abuse: the server answers or closes each, and keeps serving ---
head -c 200000 /dev/zero | tr '\0' 'a' > "$work/big"
expect 413 POST /scan "${O[@]}" --data-binary @"$work/big"
expect 413 POST /scan "${O[@]}" -H "Transfer-Encoding: chunked" --data-binary @"$work/big"
for _ in $(seq 20); do expect 401 GET /status -H "Authorization: Bearer guess$RANDOM"; done
cat > "$work/abuse.py" <<'PYEOF'
import socket, sys, threading, time
port = int(sys.argv[1]); token = sys.argv[2]; what = sys.argv[3]
def reply(sock):
    data = b""
    sock.settimeout(10)
    try:
        while True:
            chunk = sock.recv(65536)
            if not chunk: break
            data += chunk
    except (socket.timeout, ConnectionResetError):
        pass
    return data
if what == "malformed":
    for junk in [b"\x00\x01\x02garbage\r\n\r\n", b"GET / HTTP/1.1\r\nHost x\r\n\r\n", b"GET /api/v1/status HTTP/7.7\r\n\r\n",
                 b"POST /api/v1/scan HTTP/1.1\r\nContent-Length: -5\r\n\r\n", b"GET /api/v1/status HTTP/1.1\r\nX: " + b"a" * 40000 + b"\r\n\r\n"]:
        s = socket.create_connection(("127.0.0.1", port)); s.sendall(junk)
        status = reply(s)[:12].decode(errors="replace")
        if status not in ("HTTP/1.1 400", "HTTP/1.1 431"): print("junk answered:", repr(status), repr(junk[:30]))
        s.close()
    print("ok")
elif what == "slow":   # a byte every 300 ms: closed at the 1 s header deadline
    s = socket.create_connection(("127.0.0.1", port))
    request = b"GET /api/v1/status HTTP/1.1\r\nHost: localhost\r\nAuthorization: Bearer " + token.encode() + b"\r\n\r\n"
    start = time.time(); sent = 0
    try:
        for byte in request:
            s.sendall(bytes([byte])); sent += 1; time.sleep(0.3)
            if time.time() - start > 10: break
    except (BrokenPipeError, ConnectionResetError):
        pass
    print("closed" if sent < len(request) and time.time() - start < 5 else "still open after %d bytes" % sent)
elif what == "many":   # 200 connections at once, all answered
    socks = [socket.create_connection(("127.0.0.1", port)) for _ in range(200)]
    request = b"GET /api/v1/status HTTP/1.1\r\nHost: x\r\nConnection: close\r\nAuthorization: Bearer " + token.encode() + b"\r\n\r\n"
    for s in socks: s.sendall(request)
    results = [reply(s)[:12] for s in socks]
    ok = sum(r == b"HTTP/1.1 200" for r in results)
    print("ok" if ok == 200 else "only %d of 200 answered 200" % ok)
PYEOF
got=$($PY "$work/abuse.py" "$port" "$viewer" malformed 2>&1); [ "$got" = ok ] || fail "malformed: $got"
$PY "$work/abuse.py" "$port" "$viewer" slow >"$work/slow" 2>&1 &
slow_pid=$!
sleep 0.2
expect 200 GET /status "${V[@]}"   # served while the slow client trickles
wait $slow_pid
[ "$(cat "$work/slow")" = closed ] || fail "slow client: $(cat "$work/slow")"
got=$($PY "$work/abuse.py" "$port" "$viewer" many 2>&1); [ "$got" = ok ] || fail "200 connections: $got"
expect 200 GET /status "${V[@]}"
kill -0 "$server_pid" 2>/dev/null || fail "the server died"

kill "$server_pid"; wait "$server_pid" 2>/dev/null; server_pid=
echo "protocol_curl: $failures failure(s)"
[ $failures -eq 0 ]
