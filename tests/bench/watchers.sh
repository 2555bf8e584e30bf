#!/usr/bin/env bash
# Benchmark (prints figures, asserts nothing): how much 100 WebSocket
# watchers slow a scan (issue 7: at most 5 %). One laminad, the in-process
# simulated machine with no machine time (time_scale 0: the scan is as fast
# as the CPU allows, so any cost of the watchers shows), the demo part. Scans
# alternate without and with 100 watchers on /api/v1/events; the figure is
# the ratio of the median scan times, measured in one run.
#   tests/bench/watchers.sh BUILD_DIR [ROUNDS]    (a Release build: build/release)
set -u
build=${1:?usage: watchers.sh BUILD_DIR [ROUNDS]}
rounds=${2:-3}
source "$(dirname "$0")/../scenarios/e2e_lib.sh"
e2e_setup "$build"
token=$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')
echo "operator $(printf '%s' "$token" | sha256sum | cut -d' ' -f1)" >"$work/tokens"
$PY "$here/../scenarios/e2e_config.py" "$source_dir/config/demo.toml" "$work/lamina.toml" $(e2e_common_keys) \
  'daemon.log_level="warn"' 'sim.time_scale=0' 'http.max_connections=128' 'http.max_connections_per_address=128' || { echo "FAIL: cannot make the config"; exit 1; }
"$laminad" --config "$work/lamina.toml" --log-level info >"$work/laminad.log" 2>&1 &
daemon_pid=$!
port=
for _ in $(seq 600); do
  port=$(sed -n 's|.*serving the API on http://127.0.0.1:\([0-9]*\).*|\1|p' "$work/laminad.log" | head -n 1)
  [ -n "$port" ] && break
  sleep 0.1
done
[ -n "$port" ] || { echo "FAIL: laminad did not serve"; cat "$work/laminad.log"; exit 1; }

$PY - "$port" "$token" "$rounds" <<'PYEOF'
import asyncio, json, statistics, sys, threading, time, urllib.request
import websockets

port, token, rounds = int(sys.argv[1]), sys.argv[2], int(sys.argv[3])
base = "http://127.0.0.1:%d/api/v1" % port
auth = {"Authorization": "Bearer " + token}

def call(method, path):
    request = urllib.request.Request(base + path, method=method, headers=auth, data=b"" if method == "POST" else None)
    with urllib.request.urlopen(request, timeout=30) as reply:
        return json.loads(reply.read() or b"null")

def scan():
    """Seconds from POST /scan to state done."""
    start = time.monotonic()
    call("POST", "/scan")
    while True:
        state = call("GET", "/status")["state"]
        if state == "done": return time.monotonic() - start
        if state in ("fault", "aborted"): sys.exit("FAIL: the scan ended " + state)
        time.sleep(0.02)

class Watchers:
    def __init__(self, n):
        self.n, self.events, self.ready = n, [0] * n, threading.Event()
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()
        self.stop = asyncio.run_coroutine_threadsafe(self.start(), self.loop).result(60)

    async def start(self):
        stop = asyncio.Event()
        connected = []
        async def watch(i):
            async with websockets.connect("ws://127.0.0.1:%d/api/v1/events" % port, extra_headers=auth,
                                          max_size=None) as ws:
                connected.append(i)
                while not stop.is_set():
                    try:
                        await asyncio.wait_for(ws.recv(), 0.5)
                        self.events[i] += 1
                    except asyncio.TimeoutError:
                        pass
        self.tasks = [asyncio.ensure_future(watch(i)) for i in range(self.n)]
        while len(connected) < self.n:
            for t in self.tasks:
                if t.done() and t.exception(): raise t.exception()
            await asyncio.sleep(0.05)
        return stop

    def close(self):
        async def finish():
            self.stop.set()
            await asyncio.gather(*self.tasks, return_exceptions=True)
        asyncio.run_coroutine_threadsafe(finish(), self.loop).result(60)
        self.loop.call_soon_threadsafe(self.loop.stop)

scan()  # warm-up: the part's tree, the first allocations
alone, watched, per_watcher = [], [], []
for _ in range(rounds):
    alone.append(scan())
    w = Watchers(100)
    before = list(w.events)
    watched.append(scan())
    time.sleep(0.5)
    w.close()
    per_watcher.append(statistics.median(e - b for e, b in zip(w.events, before)))
alone.append(scan())
a, b = statistics.median(alone), statistics.median(watched)
print("scans without watchers: %s s" % ", ".join("%.2f" % t for t in alone))
print("scans with 100 watchers: %s s (median events per watcher per scan: %s)" %
      (", ".join("%.2f" % t for t in watched), ", ".join("%d" % e for e in per_watcher)))
print("figure: 100 watchers slow the scan by %+.1f %% (median %.2f s vs %.2f s; target at most 5 %%)" %
      (100 * (b / a - 1), b, a))
PYEOF
code=$?
kill -TERM "$daemon_pid"; wait "$daemon_pid"
exit $code
